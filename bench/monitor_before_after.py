"""The monitor's CPU time in this tree against an older one, interleaved on one machine.

    git archive e79abd8 | (mkdir -p /tmp/before && tar -x -C /tmp/before)
    . ros2_ws/env.sh && python bench/monitor_before_after.py /tmp/before [--repeat 3]

Per tree, in a fresh process whose ``sys.path`` starts with that tree's ``grstab`` and
``bench/bench_monitor.py``: the node path and the batch path (``grstab analyze-bag``) of
``bench_monitor.offline`` on 30 s of sanches2013 data (no μ checks), and 60 s of the same stream
replayed through ``MonitorPipeline`` at its defaults with the μ checks run in the caller
(``SynchronousExecutor``): CPU seconds (``time.process_time``), one BLAS thread. The trees take
turns ``--repeat`` times; the best of each is printed with the ratio, so the load of a shared
machine weighs on both alike.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

# run in the tree under test: its own modules first on the path
MEASURE = """
import json, sys, time
sys.path[:0] = [{tree!r} + "/bench", {tree!r} + "/tests", {shim!r}]
import bench_monitor
from grstab.pipeline import MonitorConfig, MonitorPipeline, SampleBatch, SynchronousExecutor
from grstab.presets import sanches2013
out = bench_monitor.offline(30.0)
rotor = sanches2013()
samples = bench_monitor.stream(rotor, 60.0)
batch = SampleBatch.from_measured(samples.time, samples.azimuth, samples.omega, samples.measured)
pipeline = MonitorPipeline(rotor, MonitorConfig(), margin_executor=SynchronousExecutor())
start = time.process_time()
pipeline.ingest(batch)
replay = time.process_time() - start
print(json.dumps({{"node path, 30 s": out["node_path"], "batch path, 30 s": out["batched"],
                   "replay with mu checks, 60 s": replay, "mu checks": pipeline.margin_checks}}))
"""


def measure(tree: pathlib.Path) -> dict:
    # the tree's grstab alone first on the path (its root also holds the ROS package folders
    # gr_monitor/, gr_sim/, which would shadow the installed packages)
    with tempfile.TemporaryDirectory() as shim:
        (pathlib.Path(shim) / "grstab").symlink_to(tree / "grstab")
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=os.pathsep.join([shim, os.environ.get("PYTHONPATH", "")]))
        done = subprocess.run([sys.executable, "-c", MEASURE.format(tree=str(tree), shim=shim)], env=env, cwd=shim,
                              capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"measuring {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("before", type=pathlib.Path, help="the older tree (a git archive of it)")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    runs = {"before": [], "now": []}
    for _ in range(args.repeat):
        runs["before"].append(measure(args.before.resolve()))
        runs["now"].append(measure(ROOT))
    print(f"machine: {machine_info()}; load average {os.getloadavg()[0]:.1f}; best of {args.repeat}")
    print("| case | before s | now s | ratio |")
    print("|---|---|---|---|")
    for case in runs["now"][0]:
        if case == "mu checks":
            continue
        before, now = min(r[case] for r in runs["before"]), min(r[case] for r in runs["now"])
        print(f"| {case} | {before:.2f} | {now:.2f} | {now / before:.2f} |")
    print(f"μ checks in the 60 s replay: before {runs['before'][0]['mu checks']}, now {runs['now'][0]['mu checks']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
