"""Brute-force Floquet grid throughput: batched switched monodromies against a naive per-point loop.

    python bench/bench_floquet_grid.py [--points 1000] [--naive-points 5] [--repeat 5] [--nh 100] [--chunk 256]

sanches2013 at Omega = 10 pi, the four blade stiffnesses deviating independently (a 4-D grid, as
in the 2013 brute-force estimate: 20 points per parameter, 20^4 = 160000 points, estimated at
2e5 s). Batched: UncertainLTP.switched_monodromy on all points at once (closed-loop A_p on the
n_h sub-intervals, numpy Taylor-12 exponentials on stacks, pairwise time-ordered products) plus the
largest multiplier. Naive: the same points one by one with scipy.linalg.expm per sub-interval.
Both in the same run, best and median of several timed blocks (the machine is shared); the 20^4
time is extrapolated from the median batched rate.
"""
from __future__ import annotations

from machine import machine_info  # first: it fixes the BLAS thread count before numpy loads

import argparse  # noqa: E402
import time

import numpy as np
import scipy.linalg

from grstab import floquet
from grstab.floquet import max_multiplier
from grstab.lft import UncertainLTP
from grstab.presets import sanches2013

GRID_2013_POINTS, GRID_2013_ESTIMATE_S = 20**4, 2e5


def naive_max_multiplier(ltp: UncertainLTP, delta, n_h: int) -> float:
    h = ltp.period / n_h
    r = np.eye(ltp.n)
    for a in ltp.closed_loop(ltp.sample_azimuths(n_h), delta):
        r = scipy.linalg.expm(a * h) @ r
    return float(np.abs(np.linalg.eigvals(r)).max())


def rates(points: int, repeat: int, evaluate) -> tuple[float, float]:
    """(best, median) points per second over ``repeat`` timed calls of ``evaluate()`` on ``points`` points:
    the machine is shared, the best block is the least disturbed one."""
    per_second = []
    for _ in range(repeat):
        start = time.perf_counter()
        evaluate()
        per_second.append(points / (time.perf_counter() - start))
    return max(per_second), float(np.median(per_second))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000, help="grid points per batched block")
    parser.add_argument("--naive-points", type=int, default=5, help="points per naive block")
    parser.add_argument("--repeat", type=int, default=5, help="timed blocks of each")
    parser.add_argument("--nh", type=int, default=100)
    parser.add_argument("--chunk", type=int, default=floquet.BATCH_CHUNK_MATRICES,
                        help="matrices per batched chunk (grstab.floquet.BATCH_CHUNK_MATRICES)")
    args = parser.parse_args()
    floquet.BATCH_CHUNK_MATRICES = args.chunk
    ltp = UncertainLTP(sanches2013(), 10 * np.pi)
    deltas = np.random.default_rng(0).uniform(-0.2, 0.2, size=(args.points, ltp.p))
    common = deltas[:args.naive_points]
    agreement = np.abs(np.array([naive_max_multiplier(ltp, d, args.nh) for d in common])
                       - max_multiplier(ltp.switched_monodromy(common, args.nh))).max()
    batched = rates(args.points, args.repeat, lambda: max_multiplier(ltp.switched_monodromy(deltas, args.nh)))
    naive = rates(args.naive_points, args.repeat, lambda: [naive_max_multiplier(ltp, d, args.nh) for d in common])

    print("## Brute-force Floquet grid (`bench/bench_floquet_grid.py`)\n")
    print(machine_info() + "\n")
    print(f"sanches2013, Omega = 10 pi, 4 independent blade stiffnesses, switched n_h = {args.nh}, "
          f"{args.repeat} timed blocks each, chunks of {args.chunk} matrices\n")
    print("| evaluation | points per block | best monodromies/s | median monodromies/s |")
    print("|---|---|---|---|")
    print(f"| batched (grstab.floquet) | {args.points} | {batched[0]:,.0f} | {batched[1]:,.0f} |")
    print(f"| naive loop (scipy.linalg.expm per interval) | {args.naive_points} | {naive[0]:,.1f} | {naive[1]:,.1f} |")
    print(f"\nspeed-up batched / naive: {batched[0] / naive[0]:,.0f}x best, {batched[1] / naive[1]:,.0f}x median "
          f"(max |difference| of max|mu| on {len(common)} common points: {agreement:.1e})")
    grid_s = GRID_2013_POINTS / batched[1]
    print(f"20^4 = {GRID_2013_POINTS} points: {grid_s:,.0f} s extrapolated at the median batched rate "
          f"(naive loop: {GRID_2013_POINTS / naive[1]:,.0f} s; 2013 estimate: {GRID_2013_ESTIMATE_S:.0e} s, "
          f"{GRID_2013_ESTIMATE_S / grid_s:,.0f}x more)")


if __name__ == "__main__":
    main()
