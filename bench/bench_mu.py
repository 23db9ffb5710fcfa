"""The full mu robustness check (grstab.margin.mu_margin) timed phase by phase.

    python bench/bench_mu.py [--repeat 5] [--repeat-large 2]

One call = the lifted model (discretize_ltp + lifted_lft), the frequency-free lower bound with
Delta_worst, the D-G upper bound over the unit circle, and the Floquet checks (accurate monodromy
of the nominal and of the rotor at Delta_worst). Cases: sanches2013 at Omega = 10 pi, foh, the four
blade stiffnesses and the four dampers at n_h = 30, the stiffnesses at n_h = 10 and 100, and
hammond1974 at its nominal speed with its four dampers (its stiffness is 0, not a relative
uncertainty) if its nominal is stable. Best of N wall times, per phase (each phase's own minimum;
the total is the minimum of the totals, so the phases need not add up to it); one BLAS thread.

2013 MATLAB (Sanches et al., four stiffnesses, n_h = 30): lifted model + mu upper bound 8.3 s, lower
bound on 51 frequencies 35 s, 43.3 s in all; target here: the full check in <= 2 s.
"""
from __future__ import annotations

from machine import machine_info  # first: it fixes the BLAS thread count before numpy loads

import argparse  # noqa: E402
import time

import numpy as np

from grstab import floquet
from grstab.margin import mu_margin
from grstab.presets import hammond1974, sanches2013

MATLAB_2013_S = {"lifting + upper bound": 8.3, "lower bound": 35.0}
TARGET_S = 2.0


def timed(repeat: int, func):
    """(result of the last call, best total s, best of each phase s)."""
    totals, phases, result = [], [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = func()
        totals.append(time.perf_counter() - start)
        t = result.timings
        phases.append((t.lifting, t.lower_bound, t.upper_bound, t.floquet))
    return result, min(totals), np.min(np.array(phases), axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="calls per case, best kept (default 5)")
    parser.add_argument("--repeat-large", type=int, default=2, help="calls for the n_h = 100 case (default 2)")
    args = parser.parse_args()
    sanches, hammond = sanches2013(), hammond1974()
    cases = [
        ("sanches2013", sanches, 10 * np.pi, "stiffness", 30),
        ("sanches2013", sanches, 10 * np.pi, "damping", 30),
        ("sanches2013", sanches, 10 * np.pi, "stiffness", 10),
        ("sanches2013", sanches, 10 * np.pi, "stiffness", 100),
    ]
    hammond_nominal = float(floquet.max_multiplier(floquet.monodromy(hammond, hammond.omega_nominal)))
    if hammond_nominal < 1.0:
        cases.append(("hammond1974", hammond, hammond.omega_nominal, "damping", 30))

    print("## mu robustness margin (bench_mu)\n")
    print(machine_info() + "\n")
    print(f"Full mu check (lifted model + lower bound + upper bound + Floquet), best of {args.repeat} "
          f"({args.repeat_large} for n_h = 100), `python bench/bench_mu.py`: foh, all four blades uncertain (independent scalars), default "
          "`mu_margin` settings (64-angle grid, search limit 2). hammond1974 nominal max multiplier "
          f"{hammond_nominal:.4f} at {hammond.omega_nominal:g} rad/s"
          + ("." if hammond_nominal < 1.0 else ": unstable, not benchmarked.") + "\n")
    print("| rotor | uncertain | n_h | mu_upper | mu_lower | gap | margin | max\\|delta_worst\\| | Floquet at worst "
          "| total s | lifting s | lower bound s | upper bound s | Floquet s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    reference = None
    for name, rotor, omega, uncertain, n_h in cases:
        repeat = args.repeat_large if n_h >= 100 else args.repeat
        result, total, phases = timed(repeat, lambda: mu_margin(rotor, omega, uncertain, n_h=n_h))
        confirmed = "confirmed" if result.floquet_confirmed else "NOT confirmed"
        print(f"| {name} | {uncertain} | {n_h} | {result.mu_upper:.5f} | {result.mu_lower:.5f} | "
              f"{result.bound_gap:.1e} | {100 * result.margin:.3f} % | {np.abs(result.worst_delta).max():.5f} | "
              f"{result.floquet_max_multiplier_at_worst:.6f} ({confirmed}) | {total:.3f} | {phases[0]:.4f} | "
              f"{phases[1]:.3f} | {phases[2]:.3f} | {phases[3]:.3f} |")
        if (name, uncertain, n_h) == ("sanches2013", "stiffness", 30):
            reference = (total, phases)

    total, phases = reference
    ours = {"lifting + upper bound": phases[0] + phases[2], "lower bound": phases[1]}
    print("\nAgainst the 2013 MATLAB figures (sanches2013, four stiffnesses, n_h = 30; Sanches et al. 2013):\n")
    print("| phase | 2013 MATLAB s | grstab s | speed-up |")
    print("|---|---|---|---|")
    for phase, matlab in MATLAB_2013_S.items():
        print(f"| {phase} | {matlab:g} | {ours[phase]:.3f} | {matlab / ours[phase]:,.0f}x |")
    matlab_total = sum(MATLAB_2013_S.values())
    print(f"| full check (+ Floquet verification) | {matlab_total:g} (without Floquet) | {total:.3f} | "
          f"{matlab_total / total:,.0f}x |")
    print(f"\nTarget <= {TARGET_S:g} s for the full check: {'met' if total <= TARGET_S else 'NOT met'} "
          f"({total:.3f} s).")


if __name__ == "__main__":
    main()
