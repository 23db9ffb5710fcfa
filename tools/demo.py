"""The main job (``make demo``): the stiffness-drift scenario, recorded, summarised and plotted.

sanches2013 at 10 pi rad/s; all four lag stiffnesses drift from 0 at +0.15 %/s from t = 5 s until
past the true ground-resonance onset (about +8.3 %, t ~ 61 s). Simulator, monitor and recorder run as
separate ROS 2 processes (``tools/scenario.py``) in sim time, faster than real time. The bag
goes to ``out/demo/<name>/``, the figure to ``out/demo/report.png``, and a short summary (margin
over time, the first forecast of the time to instability, first WARN and ERROR against the true
onset, identified aging) is printed. The monitor runs at its defaults. The nodes run on
``ROS_DOMAIN_ID`` when it is set, else on domain :data:`DEFAULT_DOMAIN_ID`; the first line says which.
"""
from __future__ import annotations

import argparse
import datetime
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import scenario  # noqa: E402  (tools/scenario.py)

from grstab import report  # noqa: E402

OUT = pathlib.Path("out/demo")
DEFAULT_DOMAIN_ID = 88
"""The DDS domain of ``make demo`` when ROS_DOMAIN_ID is not set (two users on one host: set it)."""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", default=None, help="bag name (default: stiffness_drift_<date-time>)")
    parser.add_argument("--time-scale", type=float, default=None, help="sim seconds per wall second")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--sensors", choices=("ideal", "typical", "minimal"), default=None,
                        help="sensor preset of the simulator (docs/sensors.md; default ideal); the monitor then "
                             "identifies from lag angles with the anti-alias delay compensated")
    args = parser.parse_args(argv)
    name = args.name or f"stiffness_drift_{datetime.datetime.now():%Y%m%d-%H%M%S}"
    bag = OUT / name
    try:
        domain_id, which = scenario.domain_id_from_env(DEFAULT_DOMAIN_ID)
        print(f"demo: {which}", flush=True)
        scenario.run("stiffness_drift", bag, domain_id=domain_id, time_scale=args.time_scale, sensors=args.sensors)
        series = report.read_series(bag)
    except (OSError, RuntimeError, TimeoutError, ValueError) as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 1
    summary = report.summarize(series)
    figure = report.plot_report(series, OUT / "report.png", title=f"grstab demo: {name}")
    (OUT / f"{name}.summary.json").write_text(json.dumps(summary, indent=2))
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print("\n== grstab demo: symmetric lag-stiffness drift on sanches2013 ==")
    stiffness = series.margin.get("stiffness")
    if stiffness is not None:
        print("stiffness margin over time (data time s: margin %):")
        print("  " + ", ".join(f"{t:.0f}: {100 * m:.1f}" for t, m in zip(stiffness["t"], stiffness["margin"])))
    forecast = summary.get("forecast")
    if forecast:
        truth = forecast.get("true_remaining_s")
        print(f"first forecast, at {forecast['t_s']:.1f} s of data: {forecast['uncertain']} margin gone in "
              f"{forecast['time_to_instability_s']:.1f} ± {forecast['time_to_instability_std_s']:.1f} s"
              + (f" (true: {truth:.1f} s)" if truth is not None else ""))
    print(report.format_summary(summary))
    print(f"\nbag:    {bag}\nreport: {figure}\nsummary: {OUT / (name + '.summary.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
