"""``grstab bag info BAG`` and ``grstab bag recover BAG``: :mod:`grstab.bag`'s own command
(``python -m grstab.bag``) under the ``grstab`` command."""
from __future__ import annotations

from ..bag.__main__ import main as bag_main


def register(subparsers) -> None:
    parser = subparsers.add_parser("bag", help="inspect a bag (info) or make a killed recording readable (recover)",
                                   description="Bag tools (the same as python -m grstab.bag).")
    commands = parser.add_subparsers(dest="bag_command", required=True, metavar="{info,recover}")
    info = commands.add_parser("info", help="topics, types, QoS durability, message counts, time range")
    info.add_argument("bag")
    info.add_argument("--json", action="store_true", help="print the result as JSON")
    recover = commands.add_parser("recover", help="make a killed recording readable and rebuild metadata.yaml")
    recover.add_argument("bag")
    parser.set_defaults(func=run)


def run(args) -> int:
    argv = [args.bag_command, args.bag] + (["--json"] if getattr(args, "json", False) else [])
    return bag_main(argv)
