"""``python -m grstab.bag info BAG`` (topics, types, counts, time range, integrity), ``check BAG`` and ``recover BAG``.

``check`` reads every record of every file (chunk CRCs, data-section and summary CRCs, message
indexes, metadata.yaml against the files) and says what is damaged; exit code 0 when the bag is
intact, 1 when something is damaged (like ``cmp``). ``info`` prints the topics and the same verdict
in one line, with the same exit codes. ``recover`` salvages every intact chunk of a damaged or
killed recording into a readable file and rebuilds metadata.yaml (see :mod:`grstab.bag.recover`).
Errors are printed as one line; exit code 2.
"""
from __future__ import annotations

import argparse
import json
import sys

from .check import check
from .errors import BagError
from .reader import BagReader
from .recover import recover

INTACT = "ok (every record checked: chunk CRCs, data-section and summary CRCs where stored, metadata.yaml)"
DAMAGED = 1
"""Exit code of ``check`` and ``info`` for a bag that is damaged (2 is an error: nothing could be checked)."""


def info(path: str, as_json: bool) -> int:
    verdict = check(path)
    try:
        reader = BagReader(path)
    except BagError:
        if verdict.intact:
            raise
        if as_json:
            print(json.dumps({"intact": False, "integrity": verdict.to_dict()}, indent=2))
        else:  # what cannot be read, and why
            print("\n".join(verdict.lines()))
        return DAMAGED
    with reader:
        summary = {
            "files": [str(p) for p in reader.files],
            "message_count": reader.message_count,
            "start_ns": reader.start_ns,
            "end_ns": reader.end_ns,
            "topics": {name: {"type": t.type, "count": t.message_count,
                              "qos": [q.to_dict() for q in t.offered_qos_profiles]}
                       for name, t in reader.topics.items()},
            "intact": verdict.intact,
            "integrity": verdict.to_dict(),
        }
    if as_json:
        print(json.dumps(summary, indent=2))
        return 0 if verdict.intact else DAMAGED
    span = (summary["end_ns"] - summary["start_ns"]) / 1e9 if reader.message_count else 0.0
    print(f"{path}: {summary['message_count']} messages over {span:.3f} s in {len(summary['files'])} file(s)")
    for name, t in summary["topics"].items():
        durability = ",".join(q["durability"] for q in t["qos"]) or "-"
        print(f"  {name:<28} {t['type']:<40} {t['count']:>8}  {durability}")
    if verdict.intact:
        print(f"integrity: {INTACT}")
        return 0
    print(f"integrity: DAMAGED: {'; '.join(line.strip() for line in verdict.lines()[:-1])}")
    print(f"  `grstab bag check {path}` says what in detail, `grstab bag recover {path}` salvages the intact chunks")
    return DAMAGED


def run_check(path: str, as_json: bool) -> int:
    verdict = check(path)
    if as_json:
        print(json.dumps(verdict.to_dict(), indent=2))
    else:
        print("\n".join(verdict.lines()))
    return 0 if verdict.intact else DAMAGED


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m grstab.bag", description="Inspect, check or recover a grstab bag.")
    sub = parser.add_subparsers(dest="command", required=True)
    p_info = sub.add_parser("info", help="topics, types, QoS durability, message counts, integrity (exit 1: damaged)")
    p_info.add_argument("bag")
    p_info.add_argument("--json", action="store_true")
    p_check = sub.add_parser("check", help="verify every CRC and metadata.yaml, say what is damaged (exit 1: damaged)")
    p_check.add_argument("bag")
    p_check.add_argument("--json", action="store_true")
    p_recover = sub.add_parser("recover", help="salvage every intact chunk of a damaged or killed recording and "
                                               "rebuild metadata.yaml")
    p_recover.add_argument("bag")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            return info(args.bag, args.json)
        if args.command == "check":
            return run_check(args.bag, args.json)
        for f in recover(args.bag):
            print(f.describe())
    except (BagError, OSError) as exc:
        print(f"grstab.bag: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
