"""The rotor's Floquet-grid and lifting speed of this tree against an older one, in one process.

    git archive 7293107 | (mkdir -p /tmp/before && tar -x -C /tmp/before)
    python bench/before_after.py /tmp/before [--repeat 20]

The older tree's ``grstab`` package is copied under the name ``grstab_before`` (its imports are
relative) so both run in the same process, interleaved, best of ``--repeat`` each: on a shared
machine that compares the code, not the load at two different moments. sanches2013 at
Omega = 10 pi, the four blade stiffnesses uncertain (the cases of bench_floquet_grid.py and
bench_lifting.py at small sizes).
"""
from __future__ import annotations

from machine import machine_info  # first: it fixes the BLAS thread count before numpy loads

import argparse  # noqa: E402
import importlib
import pathlib
import shutil
import sys
import tempfile
import time

import numpy as np


def cases(package: str, deltas) -> dict:
    lft = importlib.import_module(f"{package}.lft")
    lifting = importlib.import_module(f"{package}.lifting")
    floquet = importlib.import_module(f"{package}.floquet")
    presets = importlib.import_module(f"{package}.presets")
    ltp = lft.UncertainLTP(presets.sanches2013(), 10 * np.pi)
    disc = lifting.discretize_ltp(ltp, 30, "foh")
    return {
        f"switched grid, {len(deltas)} points, n_h = 100": lambda: floquet.max_multiplier(ltp.switched_monodromy(deltas, 100)),
        "lifted model build (discretize + lift), foh, n_h = 30": lambda: lifting.lifted_lft(lifting.discretize_ltp(ltp, 30)),
        f"prod A_dp, {len(deltas)} deltas, foh, n_h = 30": lambda: lifting.closed_loop_product(disc, deltas),
        "accurate monodromy (floquet.monodromy)": lambda: floquet.monodromy(presets.sanches2013(), 10 * np.pi),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", help="the older tree (a directory holding grstab/)")
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--points", type=int, default=500)
    args = parser.parse_args()
    scratch = pathlib.Path(tempfile.mkdtemp())
    shutil.copytree(pathlib.Path(args.before) / "grstab", scratch / "grstab_before")
    sys.path.insert(0, str(scratch))
    deltas = np.random.default_rng(0).uniform(-0.2, 0.2, size=(args.points, 4))
    runs = {"before": cases("grstab_before", deltas), "after": cases("grstab", deltas)}
    best = {tag: dict.fromkeys(runs[tag], np.inf) for tag in runs}
    for rep in range(args.repeat):
        for tag in ("before", "after") if rep % 2 else ("after", "before"):
            for name, run in runs[tag].items():
                start = time.perf_counter()
                run()
                best[tag][name] = min(best[tag][name], time.perf_counter() - start)
    shutil.rmtree(scratch)
    print(machine_info() + "\n")
    print(f"best of {args.repeat}, interleaved, one process\n")
    print("| benchmark | before s | after s | after / before |")
    print("|---|---|---|---|")
    for name in runs["before"]:
        print(f"| {name} | {best['before'][name]:.4f} | {best['after'][name]:.4f} | "
              f"{best['after'][name] / best['before'][name]:.2f} |")


if __name__ == "__main__":
    main()
