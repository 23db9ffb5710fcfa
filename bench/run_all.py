"""Run every benchmark in one go and write docs/performance.md from their outputs.

    make bench                      # = python bench/run_all.py
    python bench/run_all.py --only lifting,mu

Each ``bench/bench_<topic>.py`` prints a markdown section (with the machine line) on stdout
(``bench_fleet.py``: analyze-bag's real-time factor with the μ checks, the fleet serial against 2
workers, the cost against bag length; ``python bench/bench_fleet.py --quick`` alone is a few minutes);
this script runs them one after the other in one process tree on the same machine, so the ratios
in each section are measured side by side, and collects them under one header that names the
command, the date and the machine. Then ``bench/detection.py`` measures the detection quality into
``docs/detection.md`` (``--no-detection`` skips it).
"""
from __future__ import annotations

import argparse
import datetime
import pathlib
import subprocess
import sys

from machine import machine_info

BENCH = pathlib.Path(__file__).resolve().parent
OUTPUT = BENCH.parent / "docs" / "performance.md"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="comma-separated topics (bench_<topic>.py); default: all")
    parser.add_argument("-o", "--output", type=pathlib.Path, default=OUTPUT)
    parser.add_argument("--no-detection", action="store_true",
                        help="skip bench/detection.py (detection quality, docs/detection.md; the longest part)")
    args = parser.parse_args()
    scripts = sorted(BENCH.glob("bench_*.py"))
    if args.only:
        wanted = set(args.only.split(","))
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in wanted]
    sections, failed = [], []
    for script in scripts:
        print(f"run_all: {script.name} ...", file=sys.stderr, flush=True)
        proc = subprocess.run([sys.executable, str(script)], cwd=BENCH, capture_output=True, text=True)
        if proc.returncode != 0:
            failed.append(script.name)
            sections.append(f"## {script.stem}\n\nFAILED (exit {proc.returncode}):\n\n```\n{proc.stderr[-2000:]}\n```\n")
        else:
            sections.append(proc.stdout.strip() + "\n")
    if not args.only and not args.no_detection:  # its own document: docs/detection.md
        print("run_all: detection.py ...", file=sys.stderr, flush=True)
        if subprocess.run([sys.executable, str(BENCH / "detection.py")], cwd=BENCH).returncode != 0:
            failed.append("detection.py")
    header = (
        "# Performance\n\n"
        f"Produced by `make bench` (`python bench/run_all.py`) on {datetime.date.today().isoformat()}.\n"
        f"{machine_info()}.\n\n"
        "Every number below comes from that one run; each section names the script that measures it. "
        "Timings on this 2-core machine vary with other load; ratios within a section were measured "
        "side by side in the same run.\n\n"
    )
    # the soak section is written by bench/soak.py (an hour on its own, not part of this run): keep it
    previous = args.output.read_text() if args.output.exists() else ""
    begin, end = previous.find("<!-- soak:begin -->"), previous.find("<!-- soak:end -->")
    soak = previous[begin:end + len("<!-- soak:end -->")] + "\n" if 0 <= begin < end else ""
    args.output.write_text(header + "\n".join(sections) + ("\n" + soak if soak else ""))
    print(f"run_all: wrote {args.output}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
