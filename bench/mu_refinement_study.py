"""What the D-G upper bound's frequency refinement costs, and what it finds (a study, not in ``make bench``).

    . ros2_ws/env.sh && python bench/mu_refinement_study.py [--agings 12]

:func:`grstab.mu_margin` certifies the upper bound at the lower bound's critical angle, on a
64-angle grid, then refines it with a bounded scalar maximisation (12 steps) around the grid's
peak and the critical angles (docs/mu.md). This runs margin checks two ways:

1. the monitor's own, in ``grstab analyze-bag bags/stiffness_drift`` at the defaults;
2. the same kind of check (stiffness and damping of all four blades, n_h 30, foh, deviations in
   units of the design rotor) on both presets, nominal and randomly aged per blade (stiffness
   -25 % to +10 %, damping -60 % to +30 %, every third case at 0.8-1.1x the design speed);

each three ways:

- as shipped (12 refinement steps),
- 6 refinement steps,
- no refinement,

and prints the CPU time of each (of the whole analysis for the bag), the refinement's share of the
shipped time, how far the other two move each check's ``mu_upper`` from the shipped one (the
refinement only ever raises the certified peak), and the largest gap between the bounds
(``(mu_upper - mu_lower) / mu_upper``).
The variants replace the refinement step of :class:`grstab.margin._FrequencySweep` in this
process only.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile
import time

sys.path[:0] = [str(pathlib.Path(__file__).resolve().parent)]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402

from grstab import margin  # noqa: E402
from grstab.analyze import analyze_bag  # noqa: E402
from grstab.presets import preset  # noqa: E402

BAGS = pathlib.Path(__file__).resolve().parents[1] / "bags"

SHIPPED_REFINE = margin._FrequencySweep.refine


def refine_with(steps: int | None):
    """A replacement refinement: bounded maximisation of ``steps`` steps (None: none)."""
    def refine(sweep, low, high):
        if steps is not None:
            scipy.optimize.minimize_scalar(lambda t: -sweep.evaluate(t), bounds=(low, high), method="bounded",
                                           options={"xatol": 1e-4, "maxiter": steps})
    return refine


def cases(agings: int):
    rng = np.random.default_rng(0)
    for name in ("sanches2013", "hammond1974"):
        nominal = preset(name)
        for k in range(agings):
            rotor = nominal.aged(rng.uniform(-0.25, 0.1, 4), rng.uniform(-0.6, 0.3, 4)) if k else nominal
            omega = nominal.omega_nominal * (rng.uniform(0.8, 1.1) if k % 3 == 2 else 1.0)
            for uncertain in ("stiffness", "damping"):
                yield f"{name} #{k} {uncertain}", rotor, omega, uncertain, nominal


class Timed:
    """Within ``with``: the refinement replaced by ``refine``, its CPU time summed in ``refine_s``,
    and every :func:`grstab.margin.mu_margin` result's ``mu_upper`` and ``bound_gap`` collected in
    ``values`` and ``gaps``."""

    def __init__(self, refine):
        self.refine, self.refine_s, self.values, self.gaps = refine, 0.0, [], []

    def __enter__(self):
        shipped_margin = margin.mu_margin

        def timed_refine(sweep, low, high):
            started = time.process_time()
            self.refine(sweep, low, high)
            self.refine_s += time.process_time() - started

        def recorded_margin(*args, **kwargs):
            result = shipped_margin(*args, **kwargs)
            self.values.append(result.mu_upper)
            self.gaps.append(result.bound_gap)
            return result

        self.restore = shipped_margin
        margin._FrequencySweep.refine, margin.mu_margin = timed_refine, recorded_margin
        self.started = time.process_time()
        return self

    def __exit__(self, *exc):
        self.seconds = time.process_time() - self.started
        margin._FrequencySweep.refine, margin.mu_margin = SHIPPED_REFINE, self.restore


def on_rotors(agings: int, refine) -> Timed:
    with Timed(refine) as timed:
        for _, rotor, omega, uncertain, nominal in cases(agings):
            try:
                margin.mu_margin(rotor, omega, uncertain=uncertain, reference=nominal)
            except ValueError:  # an aging that makes the rotor itself unstable: no margin
                pass
    return timed


def on_the_drift_bag(refine) -> Timed:
    with tempfile.TemporaryDirectory() as tmp, Timed(refine) as timed:
        analyze_bag(BAGS / "stiffness_drift", pathlib.Path(tmp) / "out")
    return timed


def table(title: str, runs: dict[str, Timed]) -> list[str]:
    shipped = np.array(runs["12 steps (shipped)"].values)
    first = runs["12 steps (shipped)"]
    lines = [f"### {title}", "", f"{len(shipped)} margin checks; the shipped refinement took {first.refine_s:.1f} of "
             f"{first.seconds:.1f} CPU s ({100 * first.refine_s / first.seconds:.0f} %).", "",
             "| refinement | CPU s | checks | largest change of mu_upper from the shipped one | checks changed by > 1e-6 | "
             "largest bound gap | checks with a gap > 1 % |", "|---|---|---|---|---|---|---|"]
    for label, timed in runs.items():
        values = np.array(timed.values)
        if len(values) != len(shipped):
            change = f"other checks ({len(values)})"
            changed = "-"
        else:
            relative = np.abs(values - shipped) / shipped
            change, changed = f"{100 * relative.max():.2f} %", str(int((relative > 1e-6).sum()))
        gaps = np.array(timed.gaps)
        lines.append(f"| {label} | {timed.seconds:.1f} | {len(values)} | {change} | {changed} | "
                     f"{100 * gaps.max(initial=0.0):.1f} % | {int((gaps > 0.01).sum())} |")
    return lines + [""]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agings", type=int, default=12, help="rotors per preset: the nominal and this many - 1 aged")
    args = parser.parse_args()
    variants = {"12 steps (shipped)": SHIPPED_REFINE, "6 steps": refine_with(6), "none": refine_with(None)}
    lines = ["## The D-G upper bound's frequency refinement (`bench/mu_refinement_study.py`)", "",
             f"command: `python bench/mu_refinement_study.py --agings {args.agings}`", "", f"{machine_info()}", ""]
    lines += table("The monitor's checks in `grstab analyze-bag bags/stiffness_drift` (defaults)",
                   {label: on_the_drift_bag(refine) for label, refine in variants.items()})
    lines += table(f"Both presets, nominal and {args.agings - 1} random agings each, stiffness and damping",
                   {label: on_rotors(args.agings, refine) for label, refine in variants.items()})
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
