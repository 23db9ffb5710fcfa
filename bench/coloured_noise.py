"""The monitor on a healthy rotor measured through coloured, biased, quantised sensors (issue 27).

    . ros2_ws/env.sh && python bench/coloured_noise.py [--seconds 300] [--seeds 1 2 3] [--jobs 2]

The sensors (:func:`grstab.sensors.coloured_sensors`): the ``ideal`` preset's noise levels times 3
on every channel, each through a first-order low-pass (``noise_corner_hz`` 20-50 Hz, a different
corner per channel), a constant bias of one noise sigma per element, the hub accelerometers' random
walk of the ``typical`` preset, and 16-bit quantisation over the ``typical`` preset's full scales. A
healthy sanches2013 rotor, the simulator's default excitation, the monitor at its defaults
(``MonitorConfig()``), μ checks synchronous in data time, levels read once per second of data.
Counted after the 12 s warm-up: alarm status-seconds (stability or blade WARN/ERROR), seconds the
stability status reads the model misfit, and the share of converged reports whose every identified
deviation lies within 3 of its published sigmas of the truth (0), and how often some deviation
stays beyond 3 and 4 of the sigmas the margins' gate uses (``margin_deviation_sigma``) for 2 s.
``--mismatch`` (the physics
the monitor's model lacks, as in ``bench/detection.py``: an airframe mode, a hardening gear, turned
gear axes) and ``--speed-hunting`` (a governor's hunting at 0.3 Hz) add the rest of issue 27's
physics to the run: the blades stay healthy, so the truth stays 0.

Writes ``docs/coloured-noise.md`` (the table, the machine noted) and prints it.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from grstab import diagnostics  # noqa: E402
from grstab.pipeline import MonitorConfig, MonitorPipeline, SampleBatch  # noqa: E402
from grstab.presets import preset  # noqa: E402
from grstab.scheduling import DataTimeExecutor  # noqa: E402
from grstab.sensors import PRESETS, coloured_sensors  # noqa: E402
from grstab.simulate import (DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator,  # noqa: E402
                             SpeedProfile, SpeedVariation)

from detection import MISMATCHES, airframe_of  # noqa: E402

WARM_UP_S = 12.0  # the identification window and the first μ check


SENSORS = {"coloured": coloured_sensors, "ideal": lambda: PRESETS["ideal"].with_noise_std(DEFAULT_NOISE_STD)}
"""The sensors of a run: the issue's coloured ones, and the simulator's default white noise for comparison."""


def largest_z(found, calibrated: bool = True) -> float:
    """The largest identified deviation over its sigma (the truth is 0): the published one
    (``calibrated``), or the white-error allowance the margins' gate (``margin_deviation_sigma``)
    reads it against."""
    suffix = "_calibrated" if calibrated else ""
    return float(max(np.max(np.abs(found.stiffness_deviation) / getattr(found, "stiffness_std" + suffix)),
                     np.max(np.abs(found.damping_deviation) / getattr(found, "damping_std" + suffix))))


def excursions(z_per_s, beyond: float, hold_s: int) -> int:
    """Stretches of at least ``hold_s`` consecutive seconds whose ``z`` is beyond ``beyond``."""
    count, run = 0, 0
    for z in z_per_s:
        run = run + 1 if z > beyond else 0
        count += run == hold_s
    return count


def run(seed: int, seconds: float, rotor_name: str = "sanches2013", sensors: str = "coloured", mismatch=(),
        speed_hunting: float = 0.0) -> dict:
    """One healthy run: alarm seconds, misfit seconds, the tests' smallest p-values, 3-sigma
    coverage, the first alarm's message. ``mismatch``: :data:`detection.MISMATCHES` but the
    sensors'; ``speed_hunting``: the hunting's fraction of the speed (at 0.3 Hz)."""
    rotor = preset(rotor_name)
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    speed = SpeedProfile(rotor.omega_nominal, variation=SpeedVariation(hunting_fraction=speed_hunting, seed=seed))
    sim = RotorSimulator(rotor, 1e-3, speed=speed, excitation=DEFAULT_EXCITATION, seed=seed, initial_state=state0,
                         sensors=SENSORS[sensors](), airframe=airframe_of(mismatch))
    pipeline = None
    executor = DataTimeExecutor(lambda: pipeline.data_time)
    pipeline = MonitorPipeline(rotor, MonitorConfig(), margin_executor=executor)
    rows, monitor_s, smallest_p = [], 0.0, [1.0, 1.0]
    for _ in range(int(seconds)):
        step = sim.step(1000)
        batch = SampleBatch.from_measured(step.time, step.measured_azimuth, step.measured_omega, step.measured)
        started = time.perf_counter()
        pipeline.ingest(batch)
        stability, *blades = pipeline.statuses()[:1 + rotor.n_blades]
        monitor_s += time.perf_counter() - started
        stamp, fit = float(step.time[-1]), pipeline.model_fit
        if stamp > WARM_UP_S and fit is not None:
            smallest_p = [min(smallest_p[0], float(np.nanmin(fit.whiteness_p, initial=1.0))),
                          min(smallest_p[1], float(np.nanmin(fit.input_p, initial=1.0)))]
        rows.append((stamp, stability.level, max(st.level for st in blades), stability.message,
                     largest_z(pipeline.identified), dict(stability.values).get("model_fit", "ok") != "ok",
                     largest_z(pipeline.identified, calibrated=False)))
    judged = [r for r in rows if r[0] > WARM_UP_S]
    alarm = [r for r in judged if max(r[1], r[2]) in (diagnostics.WARN, diagnostics.ERROR)]
    return {"seed": seed, "rotor": rotor_name, "sensors": sensors, "seconds": seconds, "alarm_s": len(alarm),
            "min_whiteness_p": smallest_p[0], "min_input_p": smallest_p[1],
            "error_s": sum(1 for r in alarm if max(r[1], r[2]) == diagnostics.ERROR),
            "blade_alarm_s": sum(1 for r in judged if r[2] in (diagnostics.WARN, diagnostics.ERROR)),
            "misfit_s": sum(1 for r in judged if r[5]),
            "within_3_sigma": float(np.mean([r[4] <= 3.0 for r in judged])),
            # the margins' gate: stretches of 2 s with some deviation beyond 3 / 4 sigma (margin_deviation_hold_s)
            "excursions": [excursions([r[6] for r in judged], beyond, 2) for beyond in (3.0, 4.0)],
            "first_alarm": alarm[0][3] if alarm else "", "realtime_factor": seconds / monitor_s}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=300.0, help="data per run, s")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--rotors", nargs="+", default=["sanches2013"])
    parser.add_argument("--sensors", nargs="+", default=list(SENSORS), choices=list(SENSORS))
    parser.add_argument("--mismatch", nargs="+", default=[], choices=[m for m in MISMATCHES if m != "coloured-noise"],
                        help="physics the monitor's model lacks, in the simulator only (bench/detection.py)")
    parser.add_argument("--speed-hunting", type=float, default=0.0, metavar="FRACTION",
                        help="the rotor speed hunts by this fraction at 0.3 Hz (0.01: +-1 %%)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--output", default=str(ROOT / "docs" / "coloured-noise.md"))
    args = parser.parse_args(argv)
    start = time.perf_counter()
    cases = [(seed, rotor, sensors) for sensors in args.sensors for rotor in args.rotors for seed in args.seeds]
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run, *zip(*[(seed, args.seconds, rotor, sensors, tuple(args.mismatch), args.speed_hunting)
                                            for seed, rotor, sensors in cases])))
    command = "python bench/coloured_noise.py --seconds {:g} --seeds {} --rotors {} --sensors {}".format(
        args.seconds, " ".join(map(str, args.seeds)), " ".join(args.rotors), " ".join(args.sensors))
    if args.mismatch:
        command += " --mismatch " + " ".join(args.mismatch)
    if args.speed_hunting:
        command += f" --speed-hunting={args.speed_hunting:g}"
    physics = [f"the rotor speed hunting by ±{args.speed_hunting:.2%} at 0.3 Hz"] if args.speed_hunting else []
    physics += [f"`--mismatch {m}`" for m in args.mismatch]
    physics = (" Also, in the simulator only: " + ", ".join(physics) + " (as in [detection.md](detection.md)).") if physics else ""
    lines = [
        "# The monitor on a healthy rotor under coloured sensor noise",
        "",
        f"`{command}` ({time.perf_counter() - start:.0f} s on {machine_info()}). "
        "The `coloured` sensors: the `ideal` levels times 3, first-order low-pass coloured at 20-50 Hz per channel, a bias "
        "of one noise sigma, the hub accelerometers' random walk, 16 bits ([sensors.md](sensors.md#coloured-noise)); `ideal`: the simulator's default white noise; the monitor "
        f"at its defaults; alarms counted after the {WARM_UP_S:g} s warm-up. Within 3 sigma: the share of "
        "reports whose every identified deviation lies within 3 published sigmas of the truth (0)." + physics,
        "",
        "| sensors | rotor | seed | s of data | alarm s (ERROR s) | blade alarm s | misfit s | smallest p: whiteness "
        "/ input | within 3 sigma | 2 s beyond 3 / 4 sigma | real-time factor |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(f"| {r['sensors']} | {r['rotor']} | {r['seed']} | {r['seconds']:g} | {r['alarm_s']} ({r['error_s']}) | "
                     f"{r['blade_alarm_s']} | {r['misfit_s']} | {r['min_whiteness_p']:.1e} / {r['min_input_p']:.1e} | "
                     f"{r['within_3_sigma'] * 100:.0f} % | {r['excursions'][0]} / {r['excursions'][1]} | "
                     f"{r['realtime_factor']:.1f}x |")
    total = sum(r["seconds"] - WARM_UP_S for r in results)
    hours = total / 3600.0
    lines += ["", f"Misfit seconds in all {total:g} s judged: {sum(r['misfit_s'] for r in results)}; "
              f"alarm seconds: {sum(r['alarm_s'] for r in results)}. The margins' gate (`margin_deviation_sigma`, "
              "held `margin_deviation_hold_s` = 2 s): stretches of at least 2 s with some identified deviation beyond "
              f"3 sigma, {sum(r['excursions'][0] for r in results) / hours:.1f} per hour; beyond 4 sigma, "
              f"{sum(r['excursions'][1] for r in results) / hours:.1f} per hour (all runs, {hours:.2f} h)."]
    lines += [""] + [f"- first alarm, {r['sensors']} sensors, {r['rotor']} seed {r['seed']}: {r['first_alarm']}"
                     for r in results if r["first_alarm"]]
    pathlib.Path(args.output).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
