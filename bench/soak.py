"""Soak benchmark: sim + monitor + recorder at 1 kHz in real time for a long time (not in make test).

    . ros2_ws/env.sh && python bench/soak.py                     # 1 h (default)
    python bench/soak.py --minutes 25 --warmup-minutes 3        # shorter, as run for docs/performance.md
    python bench/soak.py --minutes 2 --no-write                 # a smoke run, docs untouched

``gr_sim_node`` (real time, 1 kHz, ``duration_s`` = the soak length), ``gr_monitor_node`` (defaults,
wall-clock time) and ``gr_recorder_node`` (the suite's topics) run as separate processes on an own
DDS domain (85) with localhost discovery and the loopback Fast DDS profile
(``tests/ros_helpers.isolated_ros_env``). Every ``--interval`` seconds this script samples each
process's resident set size (``VmRSS`` of ``/proc/<pid>/status``; psutil is not in the lock) and its
CPU time (utime + stime of ``/proc/<pid>/stat``); the monitor's μ worker (a child process) is
sampled on its own. It also subscribes ``/diagnostics`` and keeps every status level it sees.

Results, after a warm-up (``--warmup-minutes``; the first chunk files, DDS histories, the
identification window and the μ worker's caches fill up during it):

- the RSS slope of each process in MiB/min (least squares over the samples after the warm-up),
  against the target of at most 0.05 MiB/min (``--target``);
- each process's CPU share of one core over the measured interval;
- diagnostics: every non-OK status after the warm-up (name, level, message, time), target none;
- the bag: every ``/gr/rotor_state`` sample the simulator published recorded (count = duration x
  rate, stamps 1 ms apart without a gap).

The markdown section goes into ``docs/performance.md`` between the ``soak:begin`` / ``soak:end``
markers (``bench/run_all.py`` keeps that block when ``make bench`` rewrites the file), the samples
into ``out/soak/<name>/samples.csv``. Exit code 0 when every target is met, 1 otherwise.
"""
from __future__ import annotations

import argparse
import csv
import datetime
import os
import pathlib
import re
import shlex
import struct
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from ros_helpers import DdsPeer, isolated_ros_env, start_node, stop_node, wait_until  # noqa: E402

DOMAIN_ID = 85
RATE_HZ = 1000.0
TICKS = os.sysconf("SC_CLK_TCK")
PERFORMANCE_MD = ROOT / "docs" / "performance.md"
BEGIN, END = "<!-- soak:begin -->", "<!-- soak:end -->"
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def rss_mib(pid: int) -> float | None:
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def cpu_seconds(pid: int) -> float | None:
    try:
        fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICKS


def children(pid: int) -> list[int]:
    out = []
    try:
        for task in pathlib.Path(f"/proc/{pid}/task").iterdir():
            try:
                out += [int(c) for c in (task / "children").read_text().split()]
            except OSError:
                pass
    except OSError:
        pass
    return sorted(set(out))


def slope_mib_per_min(t_s: np.ndarray, rss: np.ndarray) -> float:
    """Least-squares slope of RSS (MiB) over time (s), in MiB/min."""
    if t_s.size < 2 or np.ptp(t_s) == 0.0:
        return float("nan")
    return float(np.polyfit(t_s / 60.0, rss, 1)[0])


class DiagnosticsWatcher(DdsPeer):
    """Keeps (monotonic time, name, level, message) of every status on /diagnostics."""

    def __init__(self, domain_id: int):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        super().__init__(domain_id, "soak_diagnostics")
        self.statuses: list = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_array,
                                      QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.start()

    def _on_array(self, msg):
        now = time.monotonic()
        with self.lock:
            for status in msg.status:
                level = status.level if isinstance(status.level, int) else int.from_bytes(status.level, "little")
                self.statuses.append((now, status.name, level, status.message))


def check_bag(bag_dir: pathlib.Path, expected: int) -> dict:
    """Count the recorded rotor-state samples and look for gaps in their stamps."""
    from grstab.bag import BagReader

    stamps = []
    with BagReader(bag_dir) as reader:
        # the header stamp straight from the CDR bytes (4-byte encapsulation, then int32 sec,
        # uint32 nanosec): decoding millions of whole messages in Python would take minutes
        for m in reader.messages("/gr/rotor_state", decode=False):
            little = m.data[1] & 1
            sec, nanosec = struct.unpack_from("<iI" if little else ">iI", m.data, 4)
            stamps.append(sec * 1_000_000_000 + nanosec)
        truth = sum(1 for _ in reader.messages("/gr/sim/truth", decode=False))
        outputs = {t: sum(1 for _ in reader.messages(t, decode=False))
                   for t in ("/gr/stability/lce", "/gr/stability/margin", "/diagnostics")}
    stamps = np.sort(np.array(stamps, dtype=np.int64))
    steps = np.diff(stamps)
    period_ns = round(1e9 / RATE_HZ)
    gaps = int(np.count_nonzero(np.abs(steps - period_ns) > period_ns // 2)) if steps.size else 0
    duplicates = int(np.count_nonzero(steps == 0)) if steps.size else 0
    return {"recorded": int(stamps.size), "expected": expected, "gaps": gaps, "duplicates": duplicates,
            "truth": truth, "outputs": outputs}


def section(args, machine: str, started: datetime.datetime, load_start: str, load_end: str, table: list,
            diag: dict, bag: dict, sim_log_tail: str, passed: bool) -> str:
    cmd = "python bench/soak.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    lines = [
        BEGIN,
        "## Soak: sim + monitor + recorder at 1 kHz in real time (`bench/soak.py`)",
        "",
        f"command: `{cmd.strip()}` (run on its own, not by `make bench`), started "
        f"{started.strftime('%Y-%m-%d %H:%M')} UTC, {args.minutes:g} min of real time at {RATE_HZ:g} Hz, "
        f"warm-up {args.warmup_minutes:g} min, RSS and CPU sampled every {args.interval:g} s from /proc",
        "",
        f"{machine}; load average at start {load_start}, at end {load_end} (other sessions share this "
        "2-core machine)",
        "",
        f"| process | RSS after warm-up (MiB) | RSS at end (MiB) | RSS slope after warm-up (MiB/min) | "
        f"CPU (% of one core) | slope <= {args.target:g} MiB/min |",
        "|---|---|---|---|---|---|",
    ]
    for row in table:
        lines.append(f"| {row['name']} | {row['rss_start']:.1f} | {row['rss_end']:.1f} | {row['slope']:+.3f} | "
                     f"{row['cpu']:.1f} | {'yes' if row['ok'] else '**no**'} |")
    lines += [""]
    if diag["bad"]:
        lines.append(f"diagnostics after the warm-up: **{len(diag['bad'])} non-OK statuses** of {diag['count']} "
                     f"(first: {diag['bad'][0]})")
    else:
        lines.append(f"diagnostics after the warm-up: all {diag['count']} statuses OK ({diag['names']} status "
                     f"names; during the warm-up {diag['warmup_bad']} non-OK, e.g. while the first window fills)")
    lines.append("")
    lines.append(f"bag: {bag['recorded']} of {bag['expected']} `/gr/rotor_state` samples recorded, "
                 f"{bag['gaps']} gaps, {bag['duplicates']} duplicate stamps; {bag['truth']} `/gr/sim/truth`, "
                 + ", ".join(f"{n} `{t}`" for t, n in bag["outputs"].items()))
    if sim_log_tail:
        lines += ["", f"simulator log: {sim_log_tail}"]
    lines += ["", f"verdict: {'every target met' if passed else '**a target missed**'}", END]
    return "\n".join(lines) + "\n"


def write_section(text: str, path: pathlib.Path = PERFORMANCE_MD) -> None:
    """Replace the soak block of docs/performance.md (or append it)."""
    doc = path.read_text() if path.exists() else "# Performance\n"
    block = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END) + r"\n?", re.S)
    if block.search(doc):
        doc = block.sub(lambda _: text, doc)
    else:
        doc = doc.rstrip("\n") + "\n\n" + text
    path.write_text(doc)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="soak length in minutes of real time")
    parser.add_argument("--warmup-minutes", type=float, default=5.0, help="samples before this are not fitted")
    parser.add_argument("--interval", type=float, default=10.0, help="sampling period in s")
    parser.add_argument("--target", type=float, default=0.05, help="max RSS slope in MiB/min")
    parser.add_argument("--name", default="", help="run name (out/soak/<name>); default soak_<date-time>")
    parser.add_argument("--no-write", action="store_true", help="print the section, leave docs/performance.md")
    parser.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    args = parser.parse_args(argv)
    if args.warmup_minutes >= args.minutes:
        parser.error("--warmup-minutes must be shorter than --minutes")

    machine = machine_info()
    started = datetime.datetime.now(datetime.timezone.utc)
    name = args.name or started.strftime("soak_%Y%m%d-%H%M%S")
    out = ROOT / "out" / "soak" / name
    out.mkdir(parents=True, exist_ok=False)
    load_start = " ".join(pathlib.Path("/proc/loadavg").read_text().split()[:3])
    env = isolated_ros_env(args.domain_id)
    duration_s = args.minutes * 60.0
    expected = round(duration_s * RATE_HZ)

    watcher = DiagnosticsWatcher(args.domain_id)
    recorder = start_node("gr_monitor", "gr_recorder_node", env, "-p", f"output_dir:={out}", "-p", "bag_name:=bag",
                          log_path=out / "recorder.log")
    monitor = start_node("gr_monitor", "gr_monitor_node", env, log_path=out / "monitor.log")
    procs = {"gr_recorder_node": recorder, "gr_monitor_node": monitor}
    # the recorder subscribes to a topic when it sees its publisher: wait for the monitor's outputs
    ok = wait_until(lambda: all(watcher.node.count_subscribers(t) > 0 for t in
                                ("/diagnostics", "/gr/stability/lce", "/gr/stability/margin")), 60.0, 0.2)
    if not ok:
        print("soak: the recorder did not subscribe to the monitor's outputs", file=sys.stderr)
    sim = start_node("gr_sim", "gr_sim_node", env, "-p", "real_time:=true", "-p", f"duration_s:={duration_s!r}",
                     "-p", "wait_for_subscribers:=2", log_path=out / "sim.log")
    procs = {"gr_sim_node": sim, **procs}
    print(f"soak: {args.minutes:g} min, output {out}", file=sys.stderr, flush=True)

    samples = []  # (t_s, name, rss_mib, cpu_s), also written to samples.csv as they come
    csv_file = open(out / "samples.csv", "w", newline="")
    csv_writer = csv.writer(csv_file)
    csv_writer.writerow(["t_s", "process", "rss_mib", "cpu_s"])
    t0 = time.monotonic()
    next_sample = t0
    rc_sim = None
    sim_end = float("inf")
    written = 0
    try:
        while True:
            now = time.monotonic()
            if now >= next_sample:
                t = now - t0
                for pname, proc in procs.items():
                    rss, cpu = rss_mib(proc.pid), cpu_seconds(proc.pid)
                    if rss is not None and cpu is not None:
                        samples.append((t, pname, rss, cpu))
                for k, child in enumerate(children(monitor.pid)):  # the mu worker, multiprocessing's helper
                    rss, cpu = rss_mib(child), cpu_seconds(child)
                    if rss is not None and cpu is not None:
                        samples.append((t, f"gr_monitor_node child {k + 1}", rss, cpu))
                csv_writer.writerows(samples[written:])
                csv_file.flush()
                written = len(samples)
                next_sample += args.interval
                if len(samples) and int(t) % 300 < args.interval:
                    last = {n: r for _, n, r, _ in samples[-len(procs) - 2:]}
                    print(f"soak: {t / 60:5.1f} min " + ", ".join(f"{n} {r:.1f} MiB" for n, r in last.items()),
                          file=sys.stderr, flush=True)
            if sim.poll() is not None:
                rc_sim = sim.returncode
                sim_end = time.monotonic()  # statuses after this (STALE: no more samples) do not count
                break
            for pname in ("gr_monitor_node", "gr_recorder_node"):
                if procs[pname].poll() is not None:
                    raise RuntimeError(f"{pname} exited early with code {procs[pname].returncode} (logs in {out})")
            if now - t0 > duration_s + 600.0:
                raise TimeoutError("the simulator did not finish in time")
            time.sleep(min(1.0, max(0.05, next_sample - time.monotonic())))
        time.sleep(3.0)  # the last reports reach the recorder
    finally:
        codes = {n: stop_node(p, 30.0) for n, p in procs.items()}
        with watcher.lock:
            statuses = list(watcher.statuses)
        watcher.close()
    load_end = " ".join(pathlib.Path("/proc/loadavg").read_text().split()[:3])

    csv_writer.writerows(samples[written:])
    csv_file.close()

    warm = args.warmup_minutes * 60.0
    seen = {}
    for i, (t, n, r, c) in enumerate(samples):  # two processes under one name (older runs): tell them apart
        k = seen[(t, n)] = seen.get((t, n), 0) + 1
        if k > 1:
            samples[i] = (t, f"{n} #{k}", r, c)
    table = []
    for pname in sorted({n for _, n, _, _ in samples}, key=lambda n: list(procs).index(n.split(" ")[0]) +
                        (0.5 if " " in n else 0.0)):
        rows = np.array([(t, r, c) for t, n, r, c in samples if n == pname and t >= warm])
        if rows.shape[0] < 2:
            continue
        slope = slope_mib_per_min(rows[:, 0], rows[:, 1])
        cpu = 100.0 * (rows[-1, 2] - rows[0, 2]) / (rows[-1, 0] - rows[0, 0])
        table.append({"name": f"`{pname}`" if " " not in pname else f"`{pname.split(' ')[0]}` {pname.split(' ', 1)[1]}",
                      "rss_start": rows[0, 1], "rss_end": rows[-1, 1], "slope": slope, "cpu": cpu,
                      "ok": slope <= args.target})

    first = statuses[0][0] if statuses else t0
    names = sorted({s[1] for s in statuses})
    after = [s for s in statuses if s[0] - t0 >= warm and s[0] <= sim_end]
    bad = [f"{s[0] - t0:.0f} s: {s[1]} {LEVELS.get(s[2], s[2])} '{s[3]}'" for s in after if s[2] != 0]
    diag = {"count": len(after), "names": len(names), "bad": bad,
            "warmup_bad": sum(1 for s in statuses if s[0] - t0 < warm and s[2] != 0), "first_s": first - t0}

    bag = check_bag(out / "bag", expected)
    sim_tail = ""
    warnings = [line for line in (out / "sim.log").read_text(errors="replace").splitlines() if "WARN" in line]
    if warnings:
        sim_tail = f"{len(warnings)} warnings, the last: `{warnings[-1].split('] ', 2)[-1][:160]}`"
    passed = (all(r["ok"] for r in table) and not bad and diag["count"] > 0 and bag["recorded"] == expected
              and bag["gaps"] == 0 and rc_sim == 0 and all(c == 0 for c in codes.values()))
    text = section(args, machine, started, load_start, load_end, table, diag, bag, sim_tail, passed)
    text = text.replace(str(ROOT) + "/", "")
    print(text)
    print(f"soak: exit codes {codes}", file=sys.stderr)
    (out / "section.md").write_text(text)
    if not args.no_write:
        write_section(text)
        print(f"soak: wrote the soak section of {PERFORMANCE_MD.relative_to(ROOT)}", file=sys.stderr)
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
