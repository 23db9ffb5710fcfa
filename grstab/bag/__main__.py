"""``python -m grstab.bag info BAG`` (topics, types, counts, time range) and ``recover BAG``.

``recover`` makes a recording that was killed before it was closed readable again and rebuilds its
metadata.yaml (see :mod:`grstab.bag.recover`). Errors are printed as one line; exit code 2.
"""
from __future__ import annotations

import argparse
import json
import sys

from .errors import BagError
from .reader import BagReader
from .recover import recover


def info(path: str, as_json: bool) -> None:
    with BagReader(path) as reader:
        summary = {
            "files": [str(p) for p in reader.files],
            "message_count": reader.message_count,
            "start_ns": reader.start_ns,
            "end_ns": reader.end_ns,
            "topics": {name: {"type": t.type, "count": t.message_count,
                              "qos": [q.to_dict() for q in t.offered_qos_profiles]}
                       for name, t in reader.topics.items()},
        }
    if as_json:
        print(json.dumps(summary, indent=2))
        return
    span = (summary["end_ns"] - summary["start_ns"]) / 1e9 if reader.message_count else 0.0
    print(f"{path}: {summary['message_count']} messages over {span:.3f} s in {len(summary['files'])} file(s)")
    for name, t in summary["topics"].items():
        durability = ",".join(q["durability"] for q in t["qos"]) or "-"
        print(f"  {name:<28} {t['type']:<40} {t['count']:>8}  {durability}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m grstab.bag", description="Inspect or recover a grstab bag.")
    sub = parser.add_subparsers(dest="command", required=True)
    p_info = sub.add_parser("info", help="topics, types, QoS durability, message counts")
    p_info.add_argument("bag")
    p_info.add_argument("--json", action="store_true")
    p_recover = sub.add_parser("recover", help="make a killed recording readable and rebuild metadata.yaml")
    p_recover.add_argument("bag")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            info(args.bag, args.json)
        else:
            for f in recover(args.bag):
                state = f"rebuilt, {f.dropped_bytes} unreadable bytes dropped" if f.rewritten else "complete"
                print(f"{f.path}: {f.message_count} messages ({state})")
    except (BagError, OSError) as exc:
        print(f"grstab.bag: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
