"""``grstab analyze-bag BAG``: the monitor pipeline over a recorded bag, offline and deterministic.

Writes the results into a new bag (``-o``, default ``<BAG>_analysis``), prints the summary of
:func:`grstab.report.summarize` with the analysis counters and speed, and with ``--report`` draws
the report figure. Every monitor parameter of :data:`grstab.pipeline.PARAMETERS` is an option
(``window_s`` -> ``--window-s``; ``--nh`` and ``--method`` are aliases of ``--n-h`` and
``--discretization``, as in ``grstab mu``). See docs/analysis.md.
"""
from __future__ import annotations

import argparse

from ..analyze import analyze_bag
from ..model import DAMPER_LAWS
from ..pipeline import PARAMETERS, MonitorConfig
from ..report import format_summary, plot_report, summarize, true_max_multiplier
from . import CliError
from .common import add_json_argument, add_rotor_arguments, emit, load_rotor_arg, parse_float

ALIASES = {"n_h": ("--nh",), "discretization": ("--method",)}


def option_name(name: str) -> str:
    """``--window-s`` for the parameter ``window_s``."""
    return "--" + name.replace("_", "-")


def add_monitor_arguments(parser: argparse.ArgumentParser) -> None:
    """One option per monitor parameter (default: the parameter's default)."""
    group = parser.add_argument_group("monitor parameters (as the node's; see docs/gr_monitor.md)")
    for spec in PARAMETERS:
        unit = "" if spec.unit == "-" else f", {spec.unit}"
        valid = f"one of {', '.join(spec.choices)}" if spec.choices else f"{spec.low:g}..{spec.high:g}{unit}"
        group.add_argument(option_name(spec.name), *ALIASES.get(spec.name, ()), dest=f"param_{spec.name}",
                           metavar="X" if not spec.choices else "NAME",
                           help=f"{spec.description} ({valid}; default {spec.default})")


def config_from_args(args) -> MonitorConfig:
    """The :class:`MonitorConfig` of the given options (the rest at their defaults)."""
    values = {}
    for spec in PARAMETERS:
        text = getattr(args, f"param_{spec.name}")
        if text is None:
            continue
        option = option_name(spec.name)
        if spec.choices:
            values[spec.name] = text
        elif isinstance(spec.default, int):
            try:
                values[spec.name] = int(text)
            except ValueError:
                raise CliError(f"{option}: expected an integer, got {text!r}") from None
        else:
            values[spec.name] = parse_float(text, option)
    return MonitorConfig.from_parameters(values)  # ValueError naming the parameter


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "analyze-bag", help="run the monitor pipeline over a bag offline; results into a new bag, summary, figure",
        description="Reads the bag's /gr/rotor_state, runs the monitor pipeline on it (identification, "
                    "sliding-window LCE, mu margin checks at the data time they are due, diagnostics at 1 Hz "
                    "of data time) and writes the results, with the input's rotor state and sim truth, into a "
                    "new bag. The rotor: --preset/--rotor, default the preset named in the bag's /gr/sim/truth.")
    parser.add_argument("bag", help="the bag: a rosbag2 directory or a single .mcap file")
    parser.add_argument("-o", "--output", metavar="OUT_BAG",
                        help="the new bag (default: <BAG>_analysis next to BAG; never overwritten)")
    parser.add_argument("--report", metavar="PNG", help="also draw the report figure into this file")
    add_rotor_arguments(parser, omega=False, aging=False)
    for action in parser._actions:  # the default differs from the other subcommands'
        if action.dest == "preset":
            action.help = action.help.replace("(default: sanches2013)", "(default: the one in /gr/sim/truth)")
    parser.add_argument("--damper", choices=DAMPER_LAWS, help="give every blade this damper law (as the node's "
                                                              "damper_law parameter; default: the rotor's own)")
    parser.add_argument("--cl-ratio", metavar="R", help="saturated damper: C_L / C_d, 0..1 (required with "
                                                        "--damper saturated)")
    parser.add_argument("--force-rotor", action="store_true",
                        help="analyse with --preset/--rotor even when it contradicts the rotor the bag's "
                             "/gr/sim/truth records (refused otherwise); the summary and the report say so")
    parser.add_argument("--hardware-id", default="", help="hardware_id of the statuses (default: the rotor's name)")
    add_monitor_arguments(parser)
    add_json_argument(parser)
    parser.set_defaults(func=run)


def _damper(args) -> tuple[str, float]:
    if args.cl_ratio is not None and args.damper != "saturated":
        raise CliError("--cl-ratio: only meaningful with --damper saturated")
    if args.damper == "saturated" and args.cl_ratio is None:
        raise CliError("--cl-ratio: required with --damper saturated (C_L / C_d, 0..1)")
    return args.damper or "", 1.0 if args.cl_ratio is None else parse_float(args.cl_ratio, "--cl-ratio")


def run(args) -> int:
    config = config_from_args(args)
    damper_law, cl_ratio = _damper(args)
    rotor = load_rotor_arg(args) if args.preset or args.rotor else None
    result = analyze_bag(args.bag, args.output, rotor=rotor, damper_law=damper_law, cl_ratio=cl_ratio,
                         config=config, hardware_id=args.hardware_id, force_rotor=args.force_rotor)
    series = result.series  # the output's topics as written: the output bag is not read again
    truth = true_max_multiplier(series)
    summary = summarize(series, truth=truth)
    stats = result.input
    summary["analysis"] = {
        "input_bag": str(args.bag), "output_bag": str(result.output), "rotor": result.rotor.name,
        "rotor_state_messages": result.rotor_state_messages, "accepted": stats.accepted,
        "rejected": sum(stats.rejected.values()), "gaps": stats.gaps, "time_resets": stats.time_resets,
        "margin_checks": result.margin_checks, "margin_skipped": result.margin_skipped,
        "margin_failures": result.margin_failures,
    }
    if result.rotor_mismatch:
        summary["warning"] = f"rotor forced (--force-rotor): {result.rotor_mismatch}"
    summary["timing"] = {"data_s": result.data_s, "wall_s": result.wall_s,
                         "real_time_factor": result.real_time_factor}
    if args.report:
        title = f"grstab analyze-bag {args.bag}" + (f"\nWARNING: {summary['warning']}" if result.rotor_mismatch else "")
        summary["report"] = str(plot_report(series, args.report, title=title, truth=truth))
    emit(args, summary, format_summary(summary))
    return 0
