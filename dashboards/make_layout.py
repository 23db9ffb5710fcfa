#!/usr/bin/env python3
"""Write the Foxglove layout of the grstab monitor (``dashboards/grstab.foxglove-layout.json``).

The layout is the Foxglove app's layout JSON (``configById`` + ``layout`` mosaic, as the app's
``Export layout`` writes it, importable with ``Import layout``). It is generated, so that its topic
names come from the suite's topic table (:data:`grstab.outputs.TOPICS`), its status names from
the monitor's diagnostics (``"<fully qualified node name>: <task>"``) and its WARN/ERROR reference
lines from the default thresholds (:class:`grstab.diagnostics.Thresholds`, the monitor's
``margin_warn`` ... parameters); ``tests/test_dashboards.py`` fails when the committed file is out
of date or names a topic or message field that does not exist.

    python dashboards/make_layout.py                        # the committed layout (root namespace)
    python dashboards/make_layout.py --namespace /rotor1 -o rotor1.json   # a monitor in /rotor1

Two tabs: **Stability** (level indicator and state transitions of every status, μ margins and
the largest LCEs with their thresholds, per-blade deviations, the Diagnostics panels) and
**Rotor motion** (hub displacement and blade lag angles from the rotor state: live, serve it with
``gr_foxglove_bridge -p rotor_state_decimation:=10``).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from grstab import diagnostics, outputs  # noqa: E402

LAYOUT_PATH = ROOT / "dashboards" / "grstab.foxglove-layout.json"
TITLE = "foxglovePanelTitle"
"""The config key under which the Foxglove app keeps a panel's title."""
MONITOR_NODE = "gr_monitor"
BLADE_COLORS = ("#4e98e2", "#f5774d", "#61cbff", "#b881ff", "#f7df71", "#5cd6a9", "#ff7faa", "#a0a0a0")
WARN_COLOR, ERROR_COLOR, OK_COLOR, STALE_COLOR = "#f7b500", "#e5484d", "#3bb273", "#8a8a8a"
LEVELS = ((diagnostics.OK, "OK", OK_COLOR), (diagnostics.WARN, "WARN", WARN_COLOR),
          (diagnostics.ERROR, "ERROR", ERROR_COLOR), (diagnostics.STALE, "STALE", STALE_COLOR))


def topic_name(key: str, namespace: str) -> str:
    """The fully qualified name of the table's topic ``key`` for nodes in ``namespace``."""
    name = outputs.TOPICS[key].name
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def node_name(namespace: str, node: str = MONITOR_NODE) -> str:
    """The monitor's fully qualified node name in ``namespace``."""
    return f"{namespace.rstrip('/')}/{node}"


def status_name(namespace: str, task: str, legacy: bool = False) -> str:
    """A status name as the monitor publishes it: ``"<fully qualified node name>: <task>"``; with
    ``legacy``, as recordings made before the names carried the node name have it
    (``"gr_monitor: <task>"``, the committed sample bags)."""
    return f"{MONITOR_NODE}: {task}" if legacy else f"{node_name(namespace)}: {task}"


def status_tasks(blades: int) -> list[str]:
    """The monitor's status tasks (what follows ``"gr_monitor: "`` in :mod:`grstab.diagnostics`)."""
    names = [diagnostics.STABILITY, *(diagnostics.blade_status_name(k) for k in range(blades)), diagnostics.INPUT]
    return [name.partition(": ")[2] for name in names]


def _series(value: str, label: str, color: str | None = None, **extra) -> dict:
    series = {"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label}
    if color:
        series["color"] = color
    return {**series, **extra}


def _reference(value: float, label: str, color: str) -> dict:
    """A reference line: a plot series whose value is a number (drawn as a horizontal line)."""
    return _series(repr(float(value)), label, color, lineSize=1)


def _plot(title: str, series: list[dict], y_label: str, **extra) -> dict:
    return {TITLE: title, "paths": series, "showLegend": True, "legendDisplay": "floating",
            "showPlotValuesInLegend": True, "showXAxisLabels": True, "showYAxisLabels": True, "isSynced": True,
            "xAxisVal": "timestamp", "yAxisLabel": y_label, "sidebarDimension": 240, **extra}


def _split(first, second, direction: str = "row", percent: float = 50.0) -> dict:
    return {"first": first, "second": second, "direction": direction, "splitPercentage": percent}


def build(namespace: str = "/", blades: int = 4, hardware_id: str | None = None, preset: str = "sanches2013",
          thresholds: diagnostics.Thresholds | None = None, legacy_status_names: bool = False) -> dict:
    """The layout for a monitor ``gr_monitor`` in ``namespace`` on a rotor of ``blades`` blades
    (``hardware_id``: the monitor's, by default what it uses in ``namespace`` for ``preset``;
    ``legacy_status_names``: see :func:`status_name`)."""
    th = thresholds or diagnostics.Thresholds()
    if hardware_id is None:
        from gr_monitor.monitor_node import default_hardware_id  # the monitor's own rule

        hardware_id = default_hardware_id(namespace, preset)
    diag = topic_name(outputs.DIAGNOSTICS, namespace)
    lce = topic_name(outputs.LCE, namespace)
    margin = topic_name(outputs.MARGIN, namespace)
    health = topic_name(outputs.BLADE_HEALTH, namespace)
    rotor = topic_name(outputs.ROTOR_STATE, namespace)
    tasks = status_tasks(blades)

    def level(task: str) -> str:
        return f'{diag}.status[:]{{name=="{status_name(namespace, task, legacy_status_names)}"}}.level'

    colors = [BLADE_COLORS[k % len(BLADE_COLORS)] for k in range(blades)]
    config = {
        "Indicator!stability": {
            TITLE: "Stability level", "path": level("stability"), "style": "background",
            "fallbackColor": STALE_COLOR, "fallbackLabel": "no status yet",
            "rules": [{"operator": "=", "rawValue": str(value), "color": color, "label": f"stability {name}"}
                      for value, name, color in LEVELS]},
        "StateTransitions!levels": {
            TITLE: "Status levels over time (0 OK, 1 WARN, 2 ERROR, 3 STALE)", "isSynced": True,
            "paths": [{"value": level(task), "timestampMethod": "receiveTime", "label": task} for task in tasks]},
        "Plot!margin": _plot("mu margin (guaranteed: stable for every |delta| below it)", [
            _series(f'{margin}{{uncertain=="stiffness"}}.margin', "stiffness margin", "#4e98e2"),
            _series(f'{margin}{{uncertain=="damping"}}.margin', "damping margin", "#5cd6a9"),
            _reference(th.margin_warn, f"WARN below {th.margin_warn:g}", WARN_COLOR),
            _reference(th.margin_error, f"ERROR below {th.margin_error:g}", ERROR_COLOR),
        ], "margin (relative deviation)", minYValue=0),
        "Plot!lce": _plot("Largest Lyapunov exponents (sliding window)", [
            _series(f"{lce}.exponents[0]", "largest LCE", "#f5774d"),
            _series(f"{lce}.exponents[1]", "2nd LCE", "#b881ff"),
            _reference(-th.lce_warn, f"WARN above {-th.lce_warn:g}", WARN_COLOR),
            _reference(th.lce_error, f"ERROR above {th.lce_error:g}", ERROR_COLOR),
        ], "LCE [1/s]"),
        "Plot!stiffness": _plot("Identified lag-stiffness deviation per blade", [
            *(_series(f"{health}.stiffness_deviation[{k}]", f"blade {k + 1}", colors[k]) for k in range(blades)),
            _reference(th.blade_deviation_warn, f"WARN {th.blade_deviation_warn:+g}", WARN_COLOR),
            _reference(-th.blade_deviation_warn, f"WARN {-th.blade_deviation_warn:+g}", WARN_COLOR),
            _reference(th.blade_deviation_error, f"ERROR {th.blade_deviation_error:+g}", ERROR_COLOR),
            _reference(-th.blade_deviation_error, f"ERROR {-th.blade_deviation_error:+g}", ERROR_COLOR),
        ], "dK (relative)"),
        "Plot!damping": _plot("Identified lag-damper deviation per blade (-1: damper lost)", [
            *(_series(f"{health}.damping_deviation[{k}]", f"blade {k + 1}", colors[k]) for k in range(blades)),
            _reference(-th.blade_deviation_warn, f"WARN {-th.blade_deviation_warn:+g}", WARN_COLOR),
            _reference(-th.blade_deviation_error, f"ERROR {-th.blade_deviation_error:+g}", ERROR_COLOR),
        ], "dC (relative)"),
        "Plot!blades_now": _plot("Blade health now (x: blade index, 0-based)", [
            _series(f"{health}.stiffness_deviation[:]", "stiffness dK", "#4e98e2"),
            _series(f"{health}.damping_deviation[:]", "damping dC", "#5cd6a9"),
        ], "deviation (relative)", xAxisVal="index"),
        "Indicator!worst_blade": {
            TITLE: "Worst blade (identification)", "path": f"{health}.worst_blade", "style": "bulb",
            "fallbackColor": STALE_COLOR, "fallbackLabel": "no blade health yet",
            "rules": [{"operator": "=", "rawValue": "0", "color": OK_COLOR, "label": "no blade stands out"},
                      *({"operator": "=", "rawValue": str(k + 1), "color": WARN_COLOR,
                         "label": f"blade {k + 1} stands out"} for k in range(blades))]},
        "DiagnosticSummary!summary": {
            TITLE: "Diagnostics", "topicToRender": diag, "minLevel": 0, "pinnedIds": [],
            "hardwareIdFilter": "", "sortByLevel": True},
        "DiagnosticStatusPanel!detail": {
            TITLE: "Diagnostic detail", "topicToRender": diag, "selectedHardwareId": hardware_id,
            "selectedName": status_name(namespace, "stability", legacy_status_names)},
        "Plot!hub": _plot("Hub displacement (rotor state)", [
            _series(f"{rotor}.hub_displacement[0]", "x", "#4e98e2"),
            _series(f"{rotor}.hub_displacement[1]", "y", "#f5774d"),
        ], "hub displacement [m]", followingViewWidth=10, timeWindowMode="sliding"),
        "Plot!lag": _plot("Blade lag angles (rotor state)", [
            _series(f"{rotor}.lag_angle[{k}]", f"blade {k + 1}", colors[k]) for k in range(blades)
        ], "lag angle [rad]", followingViewWidth=10, timeWindowMode="sliding"),
        "Plot!omega": _plot("Rotor speed (rotor state)", [_series(f"{rotor}.omega", "Omega", "#61cbff")],
                            "Omega [rad/s]", followingViewWidth=10, timeWindowMode="sliding"),
    }
    stability_tab = _split(
        _split(
            _split("Indicator!stability", "StateTransitions!levels", "column", 18),
            _split("Plot!margin", "Plot!lce", "column", 50), "column", 40),
        _split(
            _split(_split("Plot!stiffness", "Plot!damping", "column", 50),
                   _split("Plot!blades_now", "Indicator!worst_blade", "column", 75), "row", 60),
            _split("DiagnosticSummary!summary", "DiagnosticStatusPanel!detail", "column", 45), "column", 55),
        "row", 55)
    motion_tab = _split("Plot!hub", _split("Plot!lag", "Plot!omega", "column", 70), "column", 40)
    config["Tab!main"] = {"activeTabIdx": 0, "tabs": [{"title": "Stability", "layout": stability_tab},
                                                       {"title": "Rotor motion", "layout": motion_tab}]}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": "Tab!main"}


def render(layout: dict) -> str:
    return json.dumps(layout, indent=2, ensure_ascii=False) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--namespace", default="/", help="namespace of the monitor (default: /)")
    parser.add_argument("--blades", type=int, default=4, help="blade count of the rotor (default: 4)")
    parser.add_argument("--hardware-id", default=None,
                        help="hardware_id of the statuses, for the detail panel's first selection (default: the "
                             "monitor's: the namespace, or in the root namespace the rotor's name)")
    parser.add_argument("--preset", default="sanches2013", help="the monitor's rotor (default: sanches2013)")
    parser.add_argument("--legacy-status-names", action="store_true",
                        help="status names without the node (\"gr_monitor: stability\"), as in bags recorded "
                             "before they carried it: the committed sample bags")
    parser.add_argument("-o", "--output", type=pathlib.Path, default=LAYOUT_PATH,
                        help=f"where to write it (default: {LAYOUT_PATH.relative_to(ROOT)})")
    args = parser.parse_args(argv)
    if not args.namespace.startswith("/") or args.blades < 1:
        parser.error("--namespace must be absolute and --blades at least 1")
    layout = build(args.namespace, args.blades, args.hardware_id, args.preset,
                   legacy_status_names=args.legacy_status_names)
    args.output.write_text(render(layout), encoding="utf-8")
    print(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
