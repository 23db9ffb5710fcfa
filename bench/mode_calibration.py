"""Whether one order test's sigma for the airframe mode is right: z-scores over many seeds.

    . ros2_ws/env.sh && python bench/mode_calibration.py [--seeds 10 40] [--seconds 63] [--jobs 2]

Per seed, ``--seconds`` of sanches2013 on the benchmark's airframe mode (``detection.AIRFRAME_MODE``:
3 Hz, damping ratio 0.05, 300 kg, along y) with the simulator's default excitation and white
sensor noise, one order test on the gear identifier's 60 s window
(:meth:`grstab.gear_identify.GearIdentifier.mode_test_input`, no earlier pool). For the tests
that find the mode: each parameter's ``z = (estimate - truth) / published sigma``; calibrated
sigmas give a mean near 0 and an rms near 1. The pooling of successive tests
(:class:`grstab.gear_identify.ModeEvidence`) weighs them by these sigmas, so a test that is
over-confident moves the pool, and the margin with it, more than it should.

Prints a table per seed and the summary (the machine noted).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import math
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from detection import AIRFRAME_MODE  # noqa: E402
from grstab.gear_identify import GearIdentifier  # noqa: E402
from grstab.ingest import SampleBatch  # noqa: E402
from grstab.model import Airframe  # noqa: E402
from grstab.presets import sanches2013  # noqa: E402
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_NOISE_STD, RotorSimulator  # noqa: E402

RATE_HZ = 1000.0
PARAMETERS = (("frequency_hz", "frequency_std"), ("damping_ratio", "damping_ratio_std"), ("mass", "mass_std"))


def one_test(seed: int, seconds: float) -> dict:
    """One order test on ``seconds`` of data: found, D, and each parameter's estimate, sigma, z."""
    rotor = sanches2013()
    sim = RotorSimulator(rotor, 1.0 / RATE_HZ, excitation=DEFAULT_EXCITATION, noise_std=DEFAULT_NOISE_STD, seed=seed,
                         airframe=Airframe(modes=(AIRFRAME_MODE,)))
    s = sim.step(int(seconds * RATE_HZ))
    batch = SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured).with_speed(omega_rate=np.zeros(len(s.time)))
    gear = GearIdentifier(rotor, RATE_HZ, window_s=60.0)
    for lo in range(0, len(batch), 1000):
        gear.update(batch.take(slice(lo, lo + 1000)))
    fit = gear.mode_test_input().run()
    out = {"seed": seed, "found": fit.found, "statistic": fit.statistic}
    for value, std in PARAMETERS:
        estimate, sigma = getattr(fit, value), getattr(fit, std)
        out[value] = (estimate, sigma, (estimate - getattr(AIRFRAME_MODE, value)) / sigma)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs=2, default=[10, 40], metavar=("FIRST", "END"),
                        help="seeds FIRST..END-1")
    parser.add_argument("--seconds", type=float, default=63.0, help="data per test, s (60 s window and the 3 s settle)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    seeds = range(*args.seeds)
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(one_test, seeds, [args.seconds] * len(seeds)))
    print(f"`python bench/mode_calibration.py --seeds {args.seeds[0]} {args.seeds[1]} --seconds {args.seconds:g}` "
          f"({time.perf_counter() - start:.0f} s on {machine_info()})\n")
    print("| seed | found | D | frequency Hz (z) | damping ratio (z) | mass kg (z) |\n|---|---|---|---|---|---|")
    for r in results:
        cells = [f"{r[v][0]:.3g} ± {r[v][1]:.2g} ({r[v][2]:+.2f})" for v, _ in PARAMETERS]
        print(f"| {r['seed']} | {r['found']} | {r['statistic']:.1f} | " + " | ".join(cells) + " |")
    found = [r for r in results if r["found"]]
    print(f"\nfound in {len(found)} of {len(results)} tests (truth: {AIRFRAME_MODE})")
    for value, _ in PARAMETERS:
        z = np.array([r[value][2] for r in found])
        if z.size:
            print(f"- {value}: mean z {z.mean():+.2f}, rms z {math.sqrt(float(np.mean(z ** 2))):.2f}, "
                  f"within 2 sigma {int(np.sum(np.abs(z) < 2.0))} of {z.size}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
