"""dashboards/: the Foxglove layout and the diagnostic_aggregator analyzers.

The layout must name only topics of the suite and message paths that exist in the installed
message definitions (gr_stability_msgs' .msg files and diagnostic_msgs' as installed in the venv,
parsed here), its reference lines must be the monitor's default thresholds, and its status
filters the names the monitor publishes. The aggregator YAML must parse as the aggregator node's
parameters, and its matchers (GenericAnalyzer semantics, ported below from diagnostic_aggregator's
generic_analyzer.cpp / status_item.hpp) must put each rotor's statuses, and only those, in its group.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
import typing
from dataclasses import dataclass

import pytest
import yaml

from dashboards import make_layout
from grstab import diagnostics, outputs
from gr_monitor.monitor_node import default_hardware_id
from grstab.bag.schemas import PRIMITIVE_TYPES, interface_file, split_type_name

AGGREGATOR_YAML = make_layout.ROOT / "dashboards" / "diagnostic_aggregator.yaml"
NUMERIC = PRIMITIVE_TYPES - {"string", "wstring", "bool"}


# --- message definitions ---------------------------------------------------------------------

@dataclass(frozen=True)
class Field:
    type: str  # a primitive, or "pkg/msg/Type"
    array: bool


_FIELD = re.compile(r"^([A-Za-z0-9_/]+)(<=\d+)?(\[(?:<=)?\d*\])?\s+([a-z][a-z0-9_]*)(\s+.*)?$")


def msg_fields(type_name: str) -> dict[str, Field]:
    """The fields of an installed message type, parsed from its .msg file (constants skipped)."""
    package, _, _ = split_type_name(type_name)
    fields = {}
    for raw in interface_file(type_name, ".msg").read_text(encoding="utf-8").splitlines():
        line = raw.split("#", 1)[0].strip()
        parts = line.split(None, 1)
        if len(parts) < 2 or "=" in parts[1]:  # blank, or a constant ("byte OK=0")
            continue
        match = _FIELD.match(line)
        assert match, f"{type_name}: cannot parse {raw!r}"
        base, _, array, name, _ = match.groups()
        if base not in PRIMITIVE_TYPES:
            pkg, _, msg = split_type_name(base if "/" in base else f"{package}/{base}")
            base = f"{pkg}/msg/{msg}"
        fields[name] = Field(base, array is not None)
    return fields


def test_msg_parser_reads_the_definitions():
    health = msg_fields("gr_stability_msgs/msg/BladeHealth")
    assert health["header"] == Field("std_msgs/msg/Header", False)
    assert health["stiffness_deviation"] == Field("float64", True) and health["worst_blade"] == Field("uint8", False)
    status = msg_fields("diagnostic_msgs/msg/DiagnosticStatus")
    assert set(status) == {"level", "name", "message", "hardware_id", "values"}  # the OK=0 ... constants skipped
    assert status["values"] == Field("diagnostic_msgs/msg/KeyValue", True)
    assert msg_fields("gr_stability_msgs/msg/RotorState")["hub_displacement"] == Field("float64", True)


# --- Foxglove message paths ------------------------------------------------------------------

_TOPIC = re.compile(r"^(/[A-Za-z0-9_/]*[A-Za-z0-9_])")
_NAME = re.compile(r"^\.([A-Za-z0-9_]+)")
_SLICE = re.compile(r"^\[(-?\d*)(:?)(-?\d*)\]")
_FILTER = re.compile(r"""^\{([A-Za-z0-9_.]+)==(-?\d+|"[^"]*"|'[^']*'|true|false)\}""")


class PathError(ValueError):
    pass


def check_path(path: str, topics: dict[str, str], *, multi: bool = False) -> tuple[str, str]:
    """Check a Foxglove message path (``/topic{f==v}.field[0].sub[:]{name=="x"}.level``) against
    the message definitions; ``topics``: topic -> type. Returns (topic, primitive type at the end).
    The path must end at a primitive; an unfiltered slice (several values) only when ``multi``."""
    match = _TOPIC.match(path)
    if not match:
        raise PathError(f"{path!r}: no topic name")
    topic, rest = match.group(1), path[match.end():]
    if topic not in topics:
        raise PathError(f"{path!r}: unknown topic {topic}")
    current, array, sliced = topics[topic], False, False
    while rest:
        if (m := _NAME.match(rest)):
            if array or current in PRIMITIVE_TYPES:
                raise PathError(f"{path!r}: .{m.group(1)} on {'an array' if array else current}")
            fields = msg_fields(current)
            if m.group(1) not in fields:
                raise PathError(f"{path!r}: {current} has no field {m.group(1)}")
            field = fields[m.group(1)]
            current, array = field.type, field.array
        elif (m := _SLICE.match(rest)):
            if not array:
                raise PathError(f"{path!r}: slice of {current}, not an array")
            array = False
            sliced = sliced or bool(m.group(2))
        elif (m := _FILTER.match(rest)):
            if array or current in PRIMITIVE_TYPES:
                raise PathError(f"{path!r}: filter on {'an array' if array else current}")
            kind = current
            for part in m.group(1).split("."):
                fields = msg_fields(kind) if kind not in PRIMITIVE_TYPES else {}
                if part not in fields or fields[part].array:
                    raise PathError(f"{path!r}: filter field {m.group(1)} not in {current}")
                kind = fields[part].type
            value = m.group(2)
            is_string = value[0] in "\"'"
            if is_string != (kind in ("string", "wstring")) or (value in ("true", "false")) != (kind == "bool"):
                raise PathError(f"{path!r}: filter value {value} does not fit {m.group(1)} ({kind})")
            sliced = False  # a filter on a unique field selects one element
        else:
            raise PathError(f"{path!r}: cannot read {rest!r}")
        rest = rest[m.end():]
    if array or current not in PRIMITIVE_TYPES:
        raise PathError(f"{path!r}: ends at {'an array' if array else current}, not a primitive")
    if sliced and not multi:
        raise PathError(f"{path!r}: several values where the panel shows one")
    return topic, current


def table_topics(namespace: str) -> dict[str, str]:
    """Every topic of the suite, resolved for nodes in ``namespace`` -> its type."""
    return {make_layout.topic_name(key, namespace): t.type_name for key, t in outputs.TOPICS.items()}


def layout_paths(layout: dict):
    """(panel id, path, numeric, multi) for every topic or message path the layout names."""
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!")[0]
        if kind in ("Plot", "StateTransitions"):
            index_mode = config.get("xAxisVal") == "index"
            for series in config["paths"]:
                yield panel_id, series["value"], kind == "Plot", index_mode
        elif kind == "Indicator":
            yield panel_id, config["path"], False, False
        elif kind in ("DiagnosticSummary", "DiagnosticStatusPanel"):
            yield panel_id, config["topicToRender"], None, False
        elif kind == "RawMessages":
            yield panel_id, config["topicPath"], None, False


def is_reference_line(value: str) -> bool:
    """The Foxglove app draws a plot series whose value parses as a number as a horizontal line."""
    try:
        float(value)
        return True
    except ValueError:
        return False


def check_layout(layout: dict, namespace: str) -> set[str]:
    """Check every path of ``layout`` for nodes in ``namespace``; the topics it names."""
    topics = table_topics(namespace)
    named = set()
    for panel_id, path, numeric, multi in layout_paths(layout):
        if numeric and is_reference_line(path):
            continue
        if numeric is None:  # a panel that takes a topic
            assert path in topics, f"{panel_id}: unknown topic {path}"
            if panel_id.startswith("Diagnostic"):
                assert topics[path] == "diagnostic_msgs/msg/DiagnosticArray", panel_id
            named.add(path)
            continue
        topic, kind = check_path(path, topics, multi=multi)
        if numeric:
            assert kind in NUMERIC or kind == "bool", f"{panel_id}: {path} is {kind}, not plottable"
        named.add(topic)
    return named


def layout_panel_ids(node) -> list[str]:
    """Panel ids in a mosaic tree (a panel id, or {first, second, direction, splitPercentage})."""
    if isinstance(node, str):
        return [node]
    assert set(node) <= {"first", "second", "direction", "splitPercentage"}, node
    assert node["direction"] in ("row", "column") and 0 < node.get("splitPercentage", 50) < 100
    return layout_panel_ids(node["first"]) + layout_panel_ids(node["second"])


def test_path_checker_rejects_what_does_not_exist():
    topics = table_topics("/")
    good = [f'{outputs.MARGIN}{{uncertain=="damping"}}.margin', f"{outputs.BLADE_HEALTH}.damping_deviation[3]",
            f'{outputs.DIAGNOSTICS}.status[:]{{name=="/gr_monitor: input"}}.level',
            f"{outputs.LCE}.header.stamp.sec"]
    for path in good:
        check_path(path, topics)
    bad = [f"{outputs.MARGIN}.marg1n",                                       # no such field
           f"{outputs.MARGIN}.margin[0]",                                    # not an array
           f"{outputs.BLADE_HEALTH}.stiffness_deviation",                    # an array, not a value
           f"{outputs.BLADE_HEALTH}.stiffness_deviation[:]",                 # several values
           f"{outputs.LCE}.header",                                          # a message, not a value
           f'{outputs.MARGIN}{{margin=="x"}}.margin',                        # string compared with a float
           f'{outputs.DIAGNOSTICS}.status[:]{{nam=="x"}}.level',             # no such filter field
           f'{outputs.DIAGNOSTICS}.status.level',                            # field of an array
           "/gr/stability/lce_typo.exponents[0]",                            # no such topic
           f"{outputs.LCE}.exponents[0].value"]                              # field of a primitive
    for path in bad:
        with pytest.raises(PathError):
            check_path(path, topics)
    check_path(f"{outputs.BLADE_HEALTH}.stiffness_deviation[:]", topics, multi=True)


# --- the layout ------------------------------------------------------------------------------

def committed_layout() -> dict:
    return json.loads(make_layout.LAYOUT_PATH.read_text(encoding="utf-8"))


def test_committed_layout_is_up_to_date():
    assert make_layout.LAYOUT_PATH.read_text(encoding="utf-8") == make_layout.render(make_layout.build()), \
        "dashboards/grstab.foxglove-layout.json is out of date: run python dashboards/make_layout.py"


def test_layout_is_a_foxglove_app_layout():
    layout = committed_layout()
    assert set(layout) == {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    referenced = layout_panel_ids(layout["layout"])
    for panel_id in list(referenced):
        if panel_id.startswith("Tab!"):
            tabs = layout["configById"][panel_id]["tabs"]
            assert [t["title"] for t in tabs] == ["Stability", "Rotor motion"]
            for tab in tabs:
                referenced += layout_panel_ids(tab["layout"])
    assert len(referenced) == len(set(referenced)), "a panel appears twice"
    assert set(referenced) == set(layout["configById"]), "every panel is placed once, every placed panel configured"
    kinds = {panel_id.split("!")[0] for panel_id in referenced}
    assert {"Plot", "StateTransitions", "DiagnosticSummary", "DiagnosticStatusPanel", "Indicator"} <= kinds
    assert all(make_layout.TITLE in config for pid, config in layout["configById"].items() if not pid.startswith("Tab!"))


def _camel(name: str) -> str:
    first, *rest = name.split("_")
    return first + "".join(word.capitalize() for word in rest)


def _check_against_model(where: str, config: dict, model) -> None:
    """Every key of ``config`` is a field of the foxglove-sdk layout dataclass ``model`` (camelCase,
    as the app stores it), and every value of an enumerated field is one of its values."""
    hints = typing.get_type_hints(model)
    fields = {_camel(f.name): f.name for f in dataclasses.fields(model)}
    for key, value in config.items():
        if key == make_layout.TITLE:
            continue
        assert key in fields, f"{where}: {key!r} is not a {model.__name__} key"
        allowed = [a for arg in typing.get_args(hints[fields[key]]) or [hints[fields[key]]]
                   if typing.get_origin(arg) is typing.Literal for a in typing.get_args(arg)]
        assert not allowed or value in allowed, f"{where}.{key}: {value!r} not one of {allowed}"


def test_panel_configs_are_the_apps_panel_schemas():
    # the foxglove-sdk package ships the app's panel schemas (foxglove.layouts); the layout file is
    # the app's exported format, whose panel ids name the app's panel types
    import foxglove.layouts as fl

    models = {"Plot": (fl.PlotConfig, "paths", fl.PlotSeries),
              "StateTransitions": (fl.StateTransitionsConfig, "paths", fl.StateTransitionsSeries),
              "Indicator": (fl.IndicatorConfig, "rules", fl.IndicatorRule),
              "DiagnosticSummary": (fl.DiagnosticsSummaryConfig, None, None),
              "DiagnosticStatusPanel": (fl.DiagnosticsDetailConfig, None, None)}
    for panel_id, config in committed_layout()["configById"].items():
        kind = panel_id.split("!")[0]
        if kind == "Tab":
            assert set(config) == {"activeTabIdx", "tabs"}
            continue
        model, items, item_model = models[kind]
        _check_against_model(panel_id, {k: v for k, v in config.items() if k != items}, model)
        for i, item in enumerate(config.get(items, []) if items else []):
            _check_against_model(f"{panel_id}.{items}[{i}]", item, item_model)
    with pytest.raises(AssertionError, match="not one of"):
        _check_against_model("x", {"style": "lamp"}, fl.IndicatorConfig)
    with pytest.raises(AssertionError, match="not a PlotConfig key"):
        _check_against_model("x", {"referenceLines": []}, fl.PlotConfig)


@pytest.mark.parametrize("namespace", ["/", "/rotor1", "/fleet/rotor7"])
def test_every_topic_and_message_path_exists(namespace):
    layout = committed_layout() if namespace == "/" else make_layout.build(namespace)
    named = check_layout(layout, namespace)
    want = {make_layout.topic_name(key, namespace)
            for key in (outputs.LCE, outputs.MARGIN, outputs.BLADE_HEALTH, outputs.DIAGNOSTICS, outputs.ROTOR_STATE)}
    assert named == want  # the monitor's outputs, and the rotor state for the hub/lag plots


def test_a_wrong_path_in_the_layout_fails_the_check():
    layout = make_layout.build()
    layout["configById"]["Plot!lce"]["paths"][0]["value"] = f"{outputs.LCE}.exponent[0]"
    with pytest.raises(PathError, match="no field exponent"):
        check_layout(layout, "/")


def test_reference_lines_are_the_monitor_thresholds():
    th = diagnostics.Thresholds()
    config = committed_layout()["configById"]

    def lines(panel_id):
        return sorted(float(s["value"]) for s in config[panel_id]["paths"] if is_reference_line(s["value"]))

    assert lines("Plot!margin") == sorted([th.margin_warn, th.margin_error])
    assert lines("Plot!lce") == sorted([-th.lce_warn, th.lce_error])
    assert lines("Plot!stiffness") == sorted([th.blade_deviation_warn, -th.blade_deviation_warn,
                                              th.blade_deviation_error, -th.blade_deviation_error])
    assert lines("Plot!damping") == sorted([-th.blade_deviation_warn, -th.blade_deviation_error])
    assert all(math.isfinite(v) for pid in config if pid.startswith("Plot!") for v in lines(pid))


def published_status_names(namespace: str, blades: int = 4) -> list[str]:
    """The status names a monitor in ``namespace`` publishes (the node's one conversion)."""
    statuses = [diagnostics.Status(diagnostics.STABILITY, diagnostics.STALE, ""),
                *diagnostics.blade_statuses(None, blades, diagnostics.Thresholds()),
                diagnostics.Status(diagnostics.INPUT, diagnostics.STALE, "")]
    fields = outputs.diagnostics_fields(statuses, 0.0, "sanches2013", node_name=make_layout.node_name(namespace))
    return [s["name"] for s in fields["status"]]


@pytest.mark.parametrize("namespace", ["/", "/rotor1"])
def test_status_filters_are_the_names_the_monitor_publishes(namespace):
    layout = committed_layout() if namespace == "/" else make_layout.build(namespace)
    filtered = [re.search(r'\{name=="([^"]*)"\}', path).group(1)
                for _, path, _, _ in layout_paths(layout) if "{name==" in path]
    published = published_status_names(namespace)
    transitions = [re.search(r'\{name=="([^"]*)"\}', s["value"]).group(1)
                   for s in layout["configById"]["StateTransitions!levels"]["paths"]]
    assert sorted(transitions) == sorted(published)  # every status has its row
    assert set(filtered) <= set(published)
    detail = layout["configById"]["DiagnosticStatusPanel!detail"]
    assert detail["selectedName"] in published
    assert detail["selectedHardwareId"] == default_hardware_id(namespace, "sanches2013")


def test_legacy_status_names_are_the_pipeline_names():
    # bags recorded before the status names carried the node name (bags/*) have the pipeline's names
    layout = make_layout.build(legacy_status_names=True)
    check_layout(layout, "/")
    transitions = [re.search(r'\{name=="([^"]*)"\}', s["value"]).group(1)
                   for s in layout["configById"]["StateTransitions!levels"]["paths"]]
    assert transitions == [diagnostics.STABILITY, *(diagnostics.blade_status_name(k) for k in range(4)),
                           diagnostics.INPUT]
    assert all(outputs.pipeline_status_name(name) == name for name in transitions)


# --- the diagnostic_aggregator analyzers -----------------------------------------------------

def output_name(name: str) -> str:
    """status_item.hpp getOutputName: slashes become spaces."""
    return name.replace("/", " ")


def remove_leading_name_chaff(name: str, chaff: str) -> str:
    """status_item.hpp removeLeadingNameChaff."""
    if not chaff:
        return name
    last_slash = name.rfind("/")
    start = name[:last_slash] + "/"
    if name.find(chaff) == last_slash + 1:
        name = name[:last_slash + 1] + name[last_slash + 1 + len(chaff):]
    if name.find(":", last_slash) == last_slash + 1:
        name = start + name[last_slash + 2:]
    while name.find(" ", last_slash) == last_slash + 1:
        name = start + name[last_slash + 2:]
    return name


@dataclass
class GenericAnalyzer:
    """diagnostic_aggregator/GenericAnalyzer: init (parameters), match and the output names."""

    path: str
    params: dict

    def __post_init__(self):
        p = self.params
        self.chaff = list(p.get("find_and_remove_prefix", p.get("remove_prefix", [])))
        self.startswith = list(p.get("find_and_remove_prefix", p.get("startswith", [])))
        self.contains = list(p.get("contains", []))
        self.expected = list(p.get("expected", []))
        self.regex = [re.compile(r) for r in p.get("regex", [])]
        assert self.startswith or self.contains or self.expected or self.regex, f"{self.path}: no matcher"
        self.chaff = [output_name(c) for c in self.chaff]

    def match(self, name: str) -> bool:
        return (any(r.fullmatch(name) for r in self.regex) or name in self.expected
                or any(name.startswith(s) for s in self.startswith) or any(s in name for s in self.contains))

    def report_name(self, name: str) -> str:
        out = f"{self.path}/{output_name(name)}"
        for chaff in self.chaff:
            out = remove_leading_name_chaff(out, chaff)
        return out


def load_analyzers(tree: dict, path: str) -> list[GenericAnalyzer]:
    """Every GenericAnalyzer of an analyzers mapping, with its full path (analyzer_group.cpp)."""
    found = []
    for key, spec in tree.items():
        if key == "path":
            continue
        assert isinstance(spec, dict) and {"type", "path"} <= set(spec), f"{key}: needs type and path"
        full = f"{path}/{spec['path']}"
        if spec["type"] == "diagnostic_aggregator/AnalyzerGroup":
            found += load_analyzers(spec["analyzers"], full)
        else:
            assert spec["type"] == "diagnostic_aggregator/GenericAnalyzer", spec["type"]
            for name in ("startswith", "contains", "expected", "regex", "remove_prefix", "find_and_remove_prefix"):
                assert name not in spec or (isinstance(spec[name], list)
                                            and all(isinstance(v, str) for v in spec[name])), f"{key}.{name}"
            assert isinstance(spec.get("timeout", 5.0), float)
            found.append(GenericAnalyzer(full, spec))
    return found


def aggregator() -> list[GenericAnalyzer]:
    params = yaml.safe_load(AGGREGATOR_YAML.read_text(encoding="utf-8"))
    assert list(params) == ["analyzers"] and list(params["analyzers"]) == ["ros__parameters"]
    root = params["analyzers"]["ros__parameters"]
    return load_analyzers(root, "/" + root["path"])


def test_aggregator_yaml_is_the_aggregator_parameters():
    analyzers = aggregator()
    assert [a.path for a in analyzers] == ["/Aggregation/Ground resonance"]
    # namespace-agnostic: no rotor (namespace) is named in the file
    assert "rotor1" not in yaml.dump(yaml.safe_load(AGGREGATOR_YAML.read_text(encoding="utf-8")))


NAMESPACES = ["/", "/rotor1", "/rotor2", "/rotor7", "/fleet/rotor1"]


@pytest.mark.parametrize("namespace", NAMESPACES)
def test_every_monitor_lands_in_the_group_under_its_namespace(namespace):
    (analyzer,) = aggregator()
    names = published_status_names(namespace)
    assert all(analyzer.match(name) for name in names)
    # the status name with its slashes as spaces and the leading one removed:
    # ".../Ground resonance/rotor1 gr_monitor: blade 1", ".../Ground resonance/gr_monitor: stability"
    words = namespace.strip("/").replace("/", " ")
    tasks = make_layout.status_tasks(4)
    assert [analyzer.report_name(n) for n in names] == [
        f"/Aggregation/Ground resonance/{words + ' ' if words else ''}gr_monitor: {task}" for task in tasks]


def test_the_monitors_of_different_namespaces_stay_apart():
    (analyzer,) = aggregator()
    reported = [analyzer.report_name(n) for ns in NAMESPACES for n in published_status_names(ns)]
    assert len(set(reported)) == len(reported)


def test_other_nodes_statuses_are_not_taken():
    analyzers = aggregator()
    for name in ("/gr_sim: stability", "/rotor1/gr_recorder: input", "gr_monitor_extra: stability",
                 "/rotor1/other_node: blade 1", "/my_gr_monitor: stability"):
        assert not any(a.match(name) for a in analyzers), name


def test_removing_prefix_follows_the_aggregator():
    # the example of status_item.hpp: "/PREFIX/base_hokuyo_node: Connection Status" -> "/PREFIX/Connection Status"
    assert remove_leading_name_chaff("/PREFIX/base_hokuyo_node: Connection Status", "base_hokuyo_node") == \
        "/PREFIX/Connection Status"
