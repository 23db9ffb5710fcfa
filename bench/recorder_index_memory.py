"""How much memory a recording's MCAP index takes per minute, without DDS (not in make bench).

    python bench/recorder_index_memory.py                 # 20 min of log time at the soak's rates
    python bench/recorder_index_memory.py --minutes 60
    python bench/recorder_index_memory.py --minutes 60 --rss   # the resident set instead

An MCAP file ends with a summary that indexes every chunk, so a writer keeps one chunk index entry
(with its per-channel message-index offsets) in memory per chunk until the file is closed; the
recorder closes a chunk at least every ``flush_interval_s`` (2 s: the crash-loss bound), so this
memory grows with the recording's length. This script feeds :class:`grstab.bag.BagWriter` the
topic mix of ``bench/soak.py`` (``/gr/rotor_state`` at 1 kHz, ``/gr/stability/lce`` at 10 Hz,
``/gr/sim/truth`` at 4 Hz, ``/diagnostics`` and ``/gr/blade_health`` at 1 Hz; 120-byte payloads)
at its default settings, in log time as fast as it can, and reports the growth of the
Python-traced memory (``tracemalloc``) per minute of log time after the first 5 minutes: the part of
a recorder's RSS slope that is the index, against the soak's measured slope. With ``--rss``, instead
(tracemalloc's own bookkeeping would be in it), the growth of this process's resident set
(``VmRSS``) over the same log time: the writer's whole footprint, allocator included, without DDS.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile
import tracemalloc

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

from grstab.bag import BagWriter  # noqa: E402

# topic, type, messages per second of log time
TOPICS = (("/gr/rotor_state", "gr_stability_msgs/msg/RotorState", 1000),
          ("/gr/stability/lce", "gr_stability_msgs/msg/LyapunovSpectrum", 10),
          ("/gr/sim/truth", "gr_stability_msgs/msg/SimTruth", 4),
          ("/gr/blade_health", "gr_stability_msgs/msg/BladeHealth", 1),
          ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", 1))
PAYLOAD = bytes(120)
WARMUP_S = 300


def rss_bytes() -> int:
    """This process's resident set size (bytes), from /proc."""
    for line in pathlib.Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise OSError("no VmRSS in /proc/self/status")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=20.0, help="minutes of log time to write")
    parser.add_argument("--rss", action="store_true", help="measure the resident set, not the traced memory")
    args = parser.parse_args()
    seconds = int(args.minutes * 60)
    if seconds <= WARMUP_S:
        parser.error(f"--minutes: must exceed the {WARMUP_S / 60:g} min warm-up")
    with tempfile.TemporaryDirectory() as tmp:
        writer = BagWriter(pathlib.Path(tmp) / "bag")
        for topic, type_name, _ in TOPICS:
            writer.add_topic(topic, type_name)
        memory = rss_bytes if args.rss else lambda: tracemalloc.get_traced_memory()[0]
        if not args.rss:
            tracemalloc.start()
        at_warmup = 0.0
        for second in range(seconds):
            for i in range(1000):
                t_ns = (second * 1000 + i) * 1_000_000
                for topic, _, rate in TOPICS:
                    if i % (1000 // rate) == 0:
                        writer.write(topic, PAYLOAD, t_ns)
            if second + 1 == WARMUP_S:
                at_warmup = memory()
        growth = memory() - at_warmup
        tracemalloc.stop()
        writer.close()
    minutes = (seconds - WARMUP_S) / 60.0
    print(machine_info())
    what = "the resident set" if args.rss else "the traced memory"
    print(f"{args.minutes:g} min of log time, default BagWriter settings: {what} grew by "
          f"{growth / 2**20:.3f} MiB over the {minutes:g} min after the warm-up = "
          f"{growth / 2**20 / minutes:.4f} MiB/min ({growth / 1024 / (seconds - WARMUP_S):.2f} KiB per second of log time)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
