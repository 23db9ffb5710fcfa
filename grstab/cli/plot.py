"""``grstab plot BAG``: the report figure of a recorded or analysed bag (:func:`grstab.report.plot_report`)."""
from __future__ import annotations

import pathlib

from ..report import plot_report, read_series


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "plot", help="draw the report figure of a bag (traces, LCE, margin, identified aging, stability level)",
        description="Reads the grstab topics of a bag (rotor state, sim truth, LCE, margin, blade health, "
                    "diagnostics; any subset) and draws the report figure; the truth is overlaid when the bag "
                    "has /gr/sim/truth.")
    parser.add_argument("bag", help="the bag: a rosbag2 directory or a single .mcap file")
    parser.add_argument("-o", "--output", default="report.png", metavar="PNG", help="the figure (default report.png)")
    parser.add_argument("--title", default="", help="figure title (default: the bag's name)")
    parser.set_defaults(func=run)


def run(args) -> int:
    series = read_series(args.bag)
    path = plot_report(series, args.output, title=args.title or f"grstab report: {pathlib.Path(args.bag).name}")
    print(path)
    return 0
