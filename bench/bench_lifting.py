"""Lifted-model build time (discretisation + lifting) and closed-loop throughput.

    python bench/bench_lifting.py [--repeat 5]

sanches2013 at Omega = 10 pi, the four blade stiffnesses uncertain (p = 4). Build = discretize_ltp
(the per-interval Van Loan exponentials) + lifted_lft (the lifted A_, B_, C_, D_ with V); 2013
MATLAB (Sanches et al., ltp2lti.m): 0.39 / 1.98 / 17.7 s for n_h = 10 / 30 / 100. Also timed: the
lifted closure with one Delta, and the batched prod_k A_dp(k, Delta) over 1000 Deltas (what the
frequency-free mu lower bound evaluates).
"""
from __future__ import annotations

from machine import machine_info  # first: it fixes the BLAS thread count before numpy loads

import argparse  # noqa: E402
import time

import numpy as np

from grstab.lft import UncertainLTP
from grstab.lifting import closed_loop_product, discretize_ltp, lifted_lft
from grstab.presets import sanches2013

MATLAB_2013_S = {10: 0.39, 30: 1.98, 100: 17.7}


def best_of(repeat: int, func) -> float:
    """Smallest wall time of ``repeat`` calls (s): the least disturbed by other load."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    ltp = UncertainLTP(sanches2013(), 10 * np.pi)
    deltas = np.random.default_rng(0).uniform(-0.2, 0.2, size=(1000, ltp.p))
    print("## Lifted model build (`bench/bench_lifting.py`)\n")
    print(machine_info() + "\n")
    print(f"sanches2013, Omega = 10 pi, p = {ltp.p} uncertain stiffnesses, best of {args.repeat}\n")
    print("| n_h | method | build (discretize + lift) s | 2013 MATLAB s | speed-up | close(Delta) ms "
          "| prod A_dp, 1000 Deltas, s | Deltas/s |")
    print("|---|---|---|---|---|---|---|---|")
    for n_h in (10, 30, 100):
        for method in ("zoh", "foh", "tustin"):
            build = best_of(args.repeat, lambda: lifted_lft(discretize_ltp(ltp, n_h, method)))
            disc = discretize_ltp(ltp, n_h, method)
            lifted = lifted_lft(disc)
            close = best_of(args.repeat, lambda: lifted.close(deltas[0]))
            product = best_of(args.repeat, lambda: closed_loop_product(disc, deltas))
            matlab = MATLAB_2013_S[n_h]
            print(f"| {n_h} | {method} | {build:.4f} | {matlab:g} | {matlab / build:,.0f}x | {1e3 * close:.2f} "
                  f"| {product:.3f} | {len(deltas) / product:,.0f} |")


if __name__ == "__main__":
    main()
