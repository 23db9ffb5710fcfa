"""``grstab fleet PATH...``: every bag under the paths through the monitor pipeline on Dask
distributed, a summary row per bag, per-rotor trends and forecasts, tables and the fleet figure.

A LocalCluster of ``--workers`` processes (default: the machine's cores; 0: in this process,
without Dask) or the scheduler at ``--scheduler ADDRESS`` (any Dask cluster whose workers see the
same file system). Results bags next to each bag or under ``--output DIR``; the tables
(``fleet_runs``, ``fleet_trends``: CSV and Parquet) and the figure ``fleet_report.png`` into
``--output DIR``, or the first PATH. Exit code 0 when every bag was analysed, 1 when some failed
(listed), 2 for a usage error. See docs/fleet.md.
"""
from __future__ import annotations

import pathlib
import sys
import time

from ..fleet.cluster import client_for, cores_of
from ..fleet.runs import BagRow, data_hours, jobs_for, run_fleet, run_serial
from ..fleet.trend import plot_fleet, rotor_summaries, run_rows, trend_rows, write_table
from . import CliError
from .analyze_bag import add_monitor_arguments, config_from_args
from .common import add_cluster_arguments, add_json_argument, check_cluster_arguments, emit

BAR_WIDTH = 30


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "fleet", help="analyse many bags in parallel on Dask; per-rotor trends, forecasts, tables, figure",
        description="Finds the bags under each PATH, runs the monitor pipeline over each (as analyze-bag) on a "
                    "Dask LocalCluster or an existing scheduler, skips bags analysed before (content hash), and "
                    "fits per-rotor trends of the margins and identified deviations with the forecast of the "
                    "WARN/ERROR thresholds and 0. See docs/fleet.md.")
    parser.add_argument("paths", nargs="+", metavar="PATH", help="a directory of bags (searched recursively) or a bag")
    parser.add_argument("-o", "--output", metavar="DIR",
                        help="results bags under DIR (the bags' relative paths), and the tables and figure "
                             "(default: results next to each bag, tables and figure into the first PATH)")
    add_cluster_arguments(parser, "the machine's cores; 0: this process, no Dask")
    add_monitor_arguments(parser)
    add_json_argument(parser)
    parser.set_defaults(func=run)


class ProgressBar:
    """A one-line progress bar on ``stream`` (redrawn in place on a terminal, else one line per bag)."""

    def __init__(self, stream=sys.stderr):
        self.stream, self.failed, self.cached = stream, 0, 0
        self.tty = stream.isatty()
        self.started = time.perf_counter()

    def __call__(self, row: BagRow, done: int, total: int) -> None:
        self.failed += row.status != "ok"
        self.cached += row.cached
        elapsed = time.perf_counter() - self.started
        filled = BAR_WIDTH * done // max(total, 1)
        bar = f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {done}/{total} bags, {self.failed} failed, " \
              f"{self.cached} skipped, {elapsed:.0f} s"
        if self.tty:
            self.stream.write("\r" + bar + ("\n" if done == total else ""))
        else:
            self.stream.write(f"{bar}: {row.path} {row.status}{' (skipped)' if row.cached else ''}\n")
        self.stream.flush()


def _analyse(jobs, args, parameters) -> tuple[list[BagRow], int]:
    progress = ProgressBar()
    if args.scheduler is None and args.workers == 0:  # the serial reference: no Dask
        return run_serial(jobs, parameters, progress), 1
    with client_for(args.scheduler, args.workers) as client:
        return run_fleet(jobs, client, parameters, progress), cores_of(client)


def run(args) -> int:
    check_cluster_arguments(args)
    config = config_from_args(args)
    parameters = config.parameters()
    report_dir = pathlib.Path(args.output) if args.output else pathlib.Path(args.paths[0])
    if not args.output and not report_dir.is_dir():  # a bag file given: the tables go next to it
        report_dir = report_dir.parent
    try:
        jobs = jobs_for(args.paths, args.output)
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    if not jobs:
        raise CliError(f"no bag under {', '.join(args.paths)} (a bag: a directory with metadata.yaml or .mcap files)")
    started = time.perf_counter()
    rows, cores = _analyse(jobs, args, parameters)
    wall = time.perf_counter() - started
    report_dir.mkdir(parents=True, exist_ok=True)
    runs_csv, runs_parquet = write_table(run_rows(rows), report_dir / "fleet_runs")
    trends_csv, trends_parquet = write_table(trend_rows(rows, config.thresholds), report_dir / "fleet_trends")
    figure = plot_fleet(rows, report_dir / "fleet_report.png", config.thresholds)
    rotors = rotor_summaries(rows, config.thresholds)
    failed = [r for r in rows if r.status != "ok"]
    analysed = [r for r in rows if r.status == "ok" and not r.cached]
    payload = {
        "bags": [r.to_dict() for r in rows], "rotors": rotors,
        "tables": {"runs": [str(runs_csv), str(runs_parquet)], "trends": [str(trends_csv), str(trends_parquet)]},
        "report": str(figure),
        "run": {"bags": len(rows), "analysed": len(analysed), "skipped": sum(r.cached for r in rows),
                "failed": len(failed), "cores": cores, "seconds": wall,
                "data_hours_analysed": data_hours(analysed)},
    }
    lines = [f"{len(rows)} bags of {len(rotors)} rotors in {wall:.1f} s on {cores} cores: {len(analysed)} analysed, "
             f"{payload['run']['skipped']} skipped (analysed before), {len(failed)} failed"]
    lines.append("rotor        runs  last level  min margin  margin 0 forecast (date +- days)")
    for entry in rotors:
        zero = entry["forecast"].get("zero")
        when = f"{zero['date'][:10]} +- {zero['days_std']:.1f}" if zero and zero.get("days_std") is not None else \
            (zero["date"][:10] if zero else "-")
        margin = entry.get("last_min_margin")
        lines.append(f"{entry['rotor']:<12} {entry['runs']:>4}  {entry.get('last_level') or '-':<10}  "
                     f"{'-' if margin is None else f'{100 * margin:.2f} %':>10}  {when}")
    for row in failed:
        lines.append(f"FAILED {row.path}: {row.error}")
    lines.append(f"wrote {runs_csv}, {trends_csv} (and .parquet), {figure}")
    emit(args, payload, "\n".join(lines))
    return 1 if failed else 0
