"""``grstab bag info|check|recover BAG``: :mod:`grstab.bag`'s own command (``python -m grstab.bag``) under the
``grstab`` command."""
from __future__ import annotations

from ..bag.__main__ import main as bag_main


def register(subparsers) -> None:
    parser = subparsers.add_parser("bag", help="inspect (info), verify (check) or salvage (recover) a bag",
                                   description="Bag tools (the same as python -m grstab.bag).")
    commands = parser.add_subparsers(dest="bag_command", required=True, metavar="{info,check,recover}")
    info = commands.add_parser("info", help="topics, types, QoS durability, message counts, time range, integrity "
                                            "(exit code 1: damaged)")
    info.add_argument("bag", help="a bag directory or one .mcap file")
    info.add_argument("--json", action="store_true", help="print the result as JSON")
    check = commands.add_parser("check", help="verify every chunk CRC, the data-section and summary CRCs and "
                                              "metadata.yaml; say what is damaged (exit code 1: damaged)")
    check.add_argument("bag", help="a bag directory or one .mcap file")
    check.add_argument("--json", action="store_true", help="print the result as JSON")
    recover = commands.add_parser("recover", help="salvage every intact chunk of a damaged or killed recording "
                                                  "into a readable file and rebuild metadata.yaml")
    recover.add_argument("bag", help="a bag directory or one .mcap file")
    parser.set_defaults(func=run)


def run(args) -> int:
    argv = [args.bag_command, args.bag] + (["--json"] if getattr(args, "json", False) else [])
    return bag_main(argv)
