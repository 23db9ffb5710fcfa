"""Offline throughput: ``grstab analyze-bag`` on the sample bags and ``grstab fleet`` on a generated fleet.

    . ros2_ws/env.sh && python bench/bench_fleet.py [--quick] [--only analyze,fleet,cost]
    python bench/bench_fleet.py --only analyze --before /tmp/before --repeat 3   # against an older tree

1. ``grstab analyze-bag`` at its defaults (μ checks included) on the committed bags: the real-time
   factor of the analysis (data time / its wall time, as the command reports it) and of the whole
   command (imports and start-up included), one core; and the same without μ checks.
2. A generated fleet (:mod:`grstab.fleet.generate`: 8 rotors of different aging, 5 runs each = 40
   bags of 20 s; ``--quick``: 6 s) through ``grstab fleet`` serially (``--workers 0``, this
   process, no Dask), on a LocalCluster of 2 workers, and as two plain serial processes on half
   the rotors each (the machine's own ceiling for two cores): bags per minute, data-hours per
   CPU-hour (CPU time of the command and its workers, from wait4), the speed-up, and the largest
   resident set of any process of the run.
3. The cost against bag length: one bag per length analysed in a fresh process (wall time, best
   of two, and peak resident set, from wait4), with a straight-line fit of the time.

Every command runs as a subprocess with one BLAS thread; the numbers are of this machine at the
time (its load average is printed).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import pathlib
import shutil
import resource
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from grstab.fleet.generate import default_fleet, write_run  # noqa: E402

GRSTAB = str(pathlib.Path(sys.executable).with_name("grstab"))
SAMPLE_BAGS = ("nominal", "stiffness_drift")
REPEATS = 2  # cost curve: the best of this many runs per length (the machine is shared)


def timed(*args, tree: pathlib.Path | None = None) -> dict:
    """Run ``grstab ARGS`` to the end (with ``tree``: the ``grstab`` package of that source tree, first
    on PYTHONPATH): wall time (s), CPU time of it and its waited-for children (s), the largest
    resident set of any of them (MiB), exit code and stdout."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), env.get("PYTHONPATH", "")])
    started = time.perf_counter()
    proc = subprocess.Popen([GRSTAB, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env=env)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return {"wall_s": time.perf_counter() - started, "cpu_s": usage.ru_utime + usage.ru_stime,
            "max_rss_mib": usage.ru_maxrss / 1024.0, "code": proc.returncode, "stdout": out}


def timed_together(*commands) -> dict:
    """Run several ``grstab`` commands at once, each as :func:`timed` would: the wall time until the
    last ends, the CPU time of all and their children, the largest resident set of any, the worst
    exit code and their stdouts."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)  # what earlier children used
    started = time.perf_counter()
    procs = [subprocess.Popen([GRSTAB, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                              env=env) for args in commands]
    outs = [proc.communicate()[0] for proc in procs]
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "max_rss_mib": after.ru_maxrss / 1024.0,
            "code": max(proc.returncode for proc in procs), "stdouts": outs}


def analyze_bag_section(tmp: pathlib.Path, args) -> list[str]:
    trees = [("this tree", None)] + ([(f"before (`{args.before}`)", args.before)] if args.before else [])
    lines = ["### `grstab analyze-bag` on the sample bags, one core", "",
             "Real-time factor = data time / wall time; 'analysis' is the command's own `timing` (read, pipeline, "
             "μ checks, write), 'command' the whole process (imports, start-up, summary). Default monitor "
             f"parameters (a μ check of both sets every 10 s of data), and with `--margin-period-s 0` (no μ checks); "
             f"best of {args.repeat}" + (", the trees interleaved" if args.before else "") + ". 'μ s': the checks' own "
             "time (the sum over the sets of checks x their mean compute time, from the summary); 'μ ceiling': data "
             "time / μ s, the real-time factor if everything but the μ checks cost nothing.", "",
             "| code | bag | data s | μ checks | μ s | μ ceiling | analysis s | analysis x real time | command s | "
             "command x real time |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name in SAMPLE_BAGS[:1] if args.quick else SAMPLE_BAGS:
        for extra, label in (((), "default"), (("--margin-period-s", "0"), "off")):
            best: dict = {}
            for repeat in range(args.repeat):
                for k, (tree_label, tree) in enumerate(trees):
                    out = tmp / f"{name}_{label}_{repeat}_{k}"
                    run = timed("analyze-bag", ROOT / "bags" / name, "-o", out, "--json", *extra, tree=tree)
                    summary = json.loads(run["stdout"])
                    row = (summary["timing"]["wall_s"], run["wall_s"], summary["timing"]["data_s"],
                           summary["analysis"]["margin_checks"], margin_seconds(summary))
                    if tree_label not in best or row[1] < best[tree_label][1]:
                        best[tree_label] = row
                    shutil.rmtree(out)
            for tree_label, (wall, command, data, checks, mu_s) in best.items():
                mu = f"{mu_s:.2f} | {data / mu_s:.1f}x" if mu_s else "- | -"
                lines.append(f"| {tree_label} | `bags/{name}` | {data:.1f} | {checks if not extra else 'off'} | {mu} | "
                             f"{wall:.2f} | {data / wall:.1f}x | {command:.2f} | {data / command:.1f}x |")
    return lines


def margin_seconds(summary: dict) -> float:
    """The μ checks' own time in an ``analyze-bag --json`` summary: checks x mean compute time, summed over the sets."""
    sets = [v for k, v in summary.items() if k.startswith("margin_") and isinstance(v, dict)]
    return sum(v["checks"] * v["mean_compute_s"] for v in sets if v.get("checks") and v.get("mean_compute_s"))


def _generate(args) -> str:
    path, aging, run, duration, seed = args
    return str(write_run(path, aging, run, duration, seed=seed))


def generate(root: pathlib.Path, runs: int, duration_s: float) -> list[str]:
    fleet = default_fleet(8)
    work = [(root / a.name / f"run_{r:04d}", a, r, duration_s, 1000 * k + r)
            for k, a in enumerate(fleet) for r in range(runs)]
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        return list(pool.map(_generate, work))


def fleet_section(tmp: pathlib.Path, args) -> list[str]:
    runs, duration = 5, 6.0 if args.quick else 20.0
    root = tmp / "fleet"
    started = time.perf_counter()
    bags = generate(root, runs, duration)
    made = time.perf_counter() - started
    results = {}
    for label, workers in (("serial (`--workers 0`, no Dask)", "0"), ("LocalCluster, 2 workers", "2")):
        run = timed("fleet", root, "--output", tmp / f"out_{workers}", "--workers", workers, "--json")
        results[label] = {**run, **_fleet_counts([run["stdout"]])}
    # the machine's own ceiling: two independent serial processes, half the rotors each, no Dask
    rotors = sorted(path for path in root.iterdir() if path.is_dir())
    run = timed_together(*(("fleet", *half, "--output", tmp / f"out_plain_{k}", "--workers", "0", "--json")
                           for k, half in enumerate((rotors[0::2], rotors[1::2]))))
    results["2 plain processes (`--workers 0`, half the rotors each, no Dask)"] = {**run, **_fleet_counts(run["stdouts"])}
    lines = [f"### `grstab fleet` on a generated fleet: 8 rotors x {runs} runs = {len(bags)} bags of {duration:g} s",
             "", f"(generated by `grstab.fleet.generate` in {made:.0f} s, two processes; not part of the timings)", "",
             "| run | bags ok | wall s | bags/min | CPU s | cores used (CPU s / wall s) | data-hours per CPU-hour | "
             "data x real time (wall) | largest process RSS (MiB) |", "|---|---|---|---|---|---|---|---|---|"]
    for label, r in results.items():
        lines.append(f"| {label} | {r['ok']}/{r['bags']} | {r['wall_s']:.1f} | {60 * r['bags'] / r['wall_s']:.1f} | "
                     f"{r['cpu_s']:.1f} | {r['cpu_s'] / r['wall_s']:.2f} | {r['hours'] / (r['cpu_s'] / 3600):.1f} | "
                     f"{r['hours'] * 3600 / r['wall_s']:.1f}x | {r['max_rss_mib']:.0f} |")
    serial, parallel, plain = results.values()
    lines += ["", f"speed-up 2 workers / serial (wall): **{serial['wall_s'] / parallel['wall_s']:.2f}x** "
                  f"(target >= 1.8x on 2 cores); 2 plain processes / serial: {serial['wall_s'] / plain['wall_s']:.2f}x "
                  f"(what two cores of this machine give without Dask)"]
    return lines


def _fleet_counts(stdouts) -> dict:
    """Bags, bags ok and data-hours of the ``grstab fleet --json`` outputs ``stdouts``."""
    bags = [b for out in stdouts for b in json.loads(out)["bags"]]
    ok = [b for b in bags if b["status"] == "ok"]
    return {"ok": len(ok), "hours": sum(b["duration_s"] for b in ok) / 3600.0, "bags": len(bags)}


def cost_section(tmp: pathlib.Path, args) -> list[str]:
    lengths = (5.0, 10.0, 20.0) if args.quick else (10.0, 20.0, 40.0, 80.0)
    aging = default_fleet(8)[3]
    rows = []
    for length in lengths:
        bag = write_run(tmp / "lengths" / f"run_{int(length)}s", aging, 2, length, seed=5)
        runs = []
        for repeat in range(REPEATS):
            out = tmp / "lengths" / f"out_{int(length)}s_{repeat}"
            runs.append(timed("analyze-bag", bag, "-o", out, "--json"))
            shutil.rmtree(out)
        best = min(runs, key=lambda r: r["wall_s"])
        summary = json.loads(best["stdout"])
        rows.append((length, best["wall_s"], summary["analysis"]["margin_checks"], margin_seconds(summary),
                     max(r["max_rss_mib"] for r in runs)))
    x = np.array([r[0] for r in rows])
    lines = [f"### Cost against bag length (`grstab analyze-bag`, default parameters, a fresh process each, best of "
             f"{REPEATS})", "",
             "The μ checks are event-triggered (a drifting rotor is checked more often), so their number is not "
             "proportional to the length; the rest of the command ('without μ') is the streaming part.", "",
             "| bag length s | wall s | s per data s | μ checks | μ s | without μ s | peak RSS (MiB) |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {length:g} | {wall:.2f} | {wall / length:.3f} | {checks} | {mu_s:.2f} | {wall - mu_s:.2f} | {rss:.0f} |"
              for length, wall, checks, mu_s, rss in rows]
    for label, y in (("wall", np.array([r[1] for r in rows])), ("without μ", np.array([r[1] - r[3] for r in rows]))):
        slope, intercept = np.polyfit(x, y, 1)
        residual = float(np.max(np.abs(y - (intercept + slope * x)) / y))
        lines += ["", f"{label}: straight line {intercept:.2f} s + {slope:.3f} s per data second (largest deviation "
                      f"from it {100 * residual:.0f} %)"]
    lines += ["", f"peak RSS from {rows[0][4]:.0f} to {rows[-1][4]:.0f} MiB over {lengths[-1] / lengths[0]:g}x the length"]
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter bags and fewer of the sample bags (minutes)")
    parser.add_argument("--only", default="analyze,fleet,cost", help="comma-separated sections (default: all)")
    parser.add_argument("--before", type=pathlib.Path, metavar="TREE",
                        help="analyze-bag section: also an older source tree (e.g. `git archive REV grstab | tar -x -C "
                             "TREE`), interleaved with this one")
    parser.add_argument("--repeat", type=int, default=1, help="analyze-bag section: best of this many runs")
    args = parser.parse_args()
    command = " ".join(["python bench/bench_fleet.py", *sys.argv[1:]])
    sections = {"analyze": analyze_bag_section, "fleet": fleet_section, "cost": cost_section}
    load = os.getloadavg()
    out = [f"## Offline throughput: analyze-bag and the fleet (`bench/bench_fleet.py`)", "", f"command: `{command}`", "",
           f"{machine_info()}; load average at start {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (other sessions share "
           f"this machine)", ""]
    with tempfile.TemporaryDirectory(prefix="bench_fleet_") as tmp:
        tmp = pathlib.Path(tmp)
        for name in args.only.split(","):
            section = sections[name]
            out += section(tmp, args) + [""]
            print(f"bench_fleet: {section.__name__} done", file=sys.stderr, flush=True)
    load = os.getloadavg()
    out.append(f"load average at end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
