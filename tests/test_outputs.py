"""grstab.outputs: pipeline reports -> message fields, fill_message into the generated classes, topic table."""
import importlib

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gr_stability_msgs.msg import BladeHealth, LyapunovSpectrum, StabilityMargin
from rclpy.serialization import serialize_message

from grstab import outputs
from grstab.bag import BagReader, BagWriter, message_definition
from grstab.bag.schemas import split_type_name
from grstab.excitation import ExcitationSettings
from grstab.pipeline import (EventReport, HealthReport, LceReport, MarginReport, MarginRequest, MonitorConfig,
                             MonitorPipeline, SampleBatch, compute_margins)
from grstab.presets import sanches2013
from grstab.simulate import RotorSimulator

ROTOR = sanches2013()
CLASSES = {outputs.LCE: LyapunovSpectrum, outputs.BLADE_HEALTH: BladeHealth, outputs.MARGIN: StabilityMargin,
           outputs.DIAGNOSTICS: DiagnosticArray}


def plain(value):
    """A message decoded by BagReader (mcap_ros2 classes with __slots__) as dicts and lists."""
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    slots = getattr(type(value), "__slots__", None)
    if isinstance(slots, (list, tuple)) and slots and not isinstance(value, (str, int, float)):
        return {name: plain(getattr(value, name)) for name in slots}
    return value


@pytest.fixture(scope="module")
def reports():
    """Real reports of a short excited run, and one margin check (damping of blades 1 and 3, n_h 4)."""
    sim = RotorSimulator(ROTOR, 1e-3, excitation=ExcitationSettings(force_std=2000.0), seed=3)
    s = sim.step(1500)
    pipe = MonitorPipeline(ROTOR, MonitorConfig(window_s=1.0, id_window_s=1.0, margin_period_s=0.0))
    out = pipe.ingest(SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured))
    lce = [r for r in out if isinstance(r, LceReport)][-1]
    health = [r for r in out if isinstance(r, HealthReport)][-1]
    request = MarginRequest(health.result.rotor, ROTOR.omega_nominal, (("damping", (0, 2)),), 4, "foh")
    margin = MarginReport(health.stamp, "damping", (0, 2), compute_margins(request)[0], request.omega, 4, "foh",
                          health.result.stiffness_deviation, health.result.damping_deviation)
    return {"lce": lce, "health": health, "margin": margin, "statuses": pipe.statuses(), "stamp": health.stamp}


@pytest.fixture(scope="module")
def fields(reports):
    """topic -> fields dict of every result type."""
    messages = dict(outputs.report_messages([reports["lce"], reports["health"], reports["margin"]]))
    messages[outputs.DIAGNOSTICS] = outputs.diagnostics_fields(reports["statuses"], 12.25, "rotor-7")
    return messages


def test_fields_carry_the_report_values(reports, fields):
    e, h, m = reports["lce"].estimate, reports["health"], reports["margin"]
    lce = fields[outputs.LCE]
    assert lce["exponents"] == e.exponents.tolist() and lce["paired_with"] == e.paired_with.tolist()
    ns = round(reports["lce"].stamp * 1e9)
    assert lce["header"] == {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "rotor_hub"}
    assert lce["sample_count"] == e.sample_count and lce["regime"] == e.regime
    health = fields[outputs.BLADE_HEALTH]
    assert health["stiffness_deviation_std"] == h.result.stiffness_std.tolist()
    assert health["damping_deviation"] == h.result.damping_deviation.tolist() and health["worst_blade"] == h.worst_blade
    margin = fields[outputs.MARGIN]
    r = m.result
    assert margin["blades"] == [1, 3] and margin["uncertain"] == "damping"  # 1-based in messages
    assert margin["margin"] == r.margin and margin["worst_delta"] == r.worst_delta.tolist()
    assert margin["critical_frequency"] == r.critical_frequency_rad_s and margin["critical_angle"] == r.critical_angle_rad
    assert margin["compute_time"] == r.seconds and margin["n_h"] == 4 and margin["discretization"] == "foh"
    diag = fields[outputs.DIAGNOSTICS]
    assert diag["header"]["stamp"] == {"sec": 12, "nanosec": 250_000_000}
    assert [s["name"] for s in diag["status"]] == [s.name for s in reports["statuses"]]
    assert [s["level"] for s in diag["status"]] == [s.level for s in reports["statuses"]]
    assert {s["hardware_id"] for s in diag["status"]} == {"rotor-7"}
    assert diag["status"][0]["values"][0] == dict(zip(("key", "value"), reports["statuses"][0].values[0]))


def test_report_messages_publish_lce_health_margin_not_events(reports):
    events = [EventReport(1.0, "gap", 0.2)]
    topics = [t for t, _ in outputs.report_messages([reports["margin"], *events, reports["lce"], reports["health"]])]
    assert topics == [outputs.MARGIN, outputs.LCE, outputs.BLADE_HEALTH]


def _field_names(cls) -> set:
    return set(cls.get_fields_and_field_types())


def test_field_names_are_exactly_the_message_fields(fields):
    for topic, cls in CLASSES.items():
        assert set(fields[topic]) == _field_names(cls), topic
    status = fields[outputs.DIAGNOSTICS]["status"][0]
    assert set(status) == _field_names(DiagnosticStatus) and set(status["values"][0]) == _field_names(KeyValue)


def test_round_trip_fields_rclpy_serialize_bag_decode(fields, tmp_path):
    """fields -> fill_message -> rclpy serialize -> bag -> BagReader decode: the fields again.
    (Not compared byte for byte: Fast-CDR leaves its alignment padding uninitialised.)"""
    serialized = {topic: serialize_message(outputs.fill_message(cls(), fields[topic])) for topic, cls in CLASSES.items()}
    with BagWriter(tmp_path / "round") as writer:
        for topic, data in serialized.items():
            writer.add_topic(topic, outputs.TOPICS[topic].type_name)
            writer.write(topic, data, 1_000)
    with BagReader(tmp_path / "round") as reader:
        decoded = {item.topic: plain(item.message) for item in reader.messages()}
    assert decoded == fields


def test_fill_message_nests_and_converts_byte_levels(fields):
    msg = outputs.fill_message(DiagnosticArray(), fields[outputs.DIAGNOSTICS])
    assert msg.header.stamp.sec == 12 and msg.header.stamp.nanosec == 250_000_000
    assert [s.level for s in msg.status] == [bytes([s["level"]]) for s in fields[outputs.DIAGNOSTICS]["status"]]
    assert msg.status[0].values[0].key == fields[outputs.DIAGNOSTICS]["status"][0]["values"][0]["key"]
    margin = outputs.fill_message(StabilityMargin(), fields[outputs.MARGIN])
    assert list(margin.blades) == [1, 3] and margin.margin == fields[outputs.MARGIN]["margin"]


def test_fill_message_errors_name_the_field():
    with pytest.raises(outputs.FieldError, match="LyapunovSpectrum has no field 'exponent'"):
        outputs.fill_message(LyapunovSpectrum(), {"exponent": [1.0]})
    with pytest.raises(outputs.FieldError, match="Header: expected a mapping"):
        outputs.fill_message(LyapunovSpectrum(), {"header": 5})
    with pytest.raises(outputs.FieldError, match="Time has no field 'seconds'"):
        outputs.fill_message(BladeHealth(), {"header": {"stamp": {"seconds": 1}}})


def test_stamp_fields_round_to_the_nanosecond():
    assert outputs.stamp_fields(1.5) == {"sec": 1, "nanosec": 500_000_000}
    assert outputs.stamp_fields(2.9999999999) == {"sec": 3, "nanosec": 0}
    assert outputs.stamp_fields(-0.25) == {"sec": -1, "nanosec": 750_000_000}


def test_topic_table_types_are_installed_and_latched_where_late_joiners_need_it():
    for key, topic in outputs.TOPICS.items():
        assert topic.key == key and key.startswith("/")
        package, namespace, type_ = split_type_name(topic.type_name)
        assert hasattr(importlib.import_module(f"{package}.{namespace}"), type_)
        assert message_definition(topic.type_name).type_hash.startswith("RIHS01_")
        assert topic.qos.reliability == ("best_effort" if key == outputs.CLOCK else "reliable")
        assert topic.qos.depth >= 1 or topic.qos.history == "keep_all"
    assert outputs.TOPICS[outputs.ROTOR_STATE].qos.history == "keep_all"  # as the simulator offers it
    latched = {n for n, t in outputs.TOPICS.items() if t.qos.durability == "transient_local"}
    assert latched == {outputs.SIM_TRUTH, outputs.MARGIN, outputs.BLADE_HEALTH, outputs.DIAGNOSTICS_LATCHED,
                       outputs.MONITOR_CONFIG}
    assert set(outputs.RESULT_TOPICS) <= set(outputs.TOPICS)
    assert not set(outputs.RESULT_TOPICS) & {outputs.ROTOR_STATE, outputs.SIM_TRUTH}
    assert set(outputs.RECORDED_TOPICS) | set(outputs.MONITOR_OUTPUTS) | set(outputs.SIM_OUTPUTS) == set(outputs.TOPICS)


def test_topic_names_are_relative_except_the_ones_ros_defines_absolute():
    """Each node resolves the names in its namespace; /diagnostics and /clock stay at the root."""
    for key, topic in outputs.TOPICS.items():
        assert topic.name.startswith("/") == (key in outputs.GLOBAL_TOPICS), topic.name
        assert topic.resolved("/") == key
    assert outputs.TOPICS[outputs.ROTOR_STATE].name == "gr/rotor_state"
    assert outputs.TOPICS[outputs.ROTOR_STATE].resolved("/rotor1") == "/rotor1/gr/rotor_state"
    assert outputs.TOPICS[outputs.MARGIN].resolved("/fleet/rotor2/") == "/fleet/rotor2/gr/stability/margin"
    assert outputs.TOPICS[outputs.DIAGNOSTICS].resolved("/rotor1") == "/diagnostics"
    assert outputs.TOPICS[outputs.CLOCK].resolved("/rotor1") == "/clock"


def test_status_names_carry_the_fully_qualified_node_name(reports):
    fields = outputs.diagnostics_fields(reports["statuses"], 1.0, "rotor1", "/rotor1/gr_monitor")
    names = [s["name"] for s in fields["status"]]
    assert names[0] == "/rotor1/gr_monitor: stability" and names[-1] == "/rotor1/gr_monitor: input"
    assert "/rotor1/gr_monitor: blade 1" in names
    assert {s["hardware_id"] for s in fields["status"]} == {"rotor1"}
    assert [outputs.pipeline_status_name(n) for n in names] == [s.name for s in reports["statuses"]]
    assert outputs.pipeline_status_name("gr_monitor: blade 2") == "gr_monitor: blade 2"  # the sample bags' names
    assert outputs.pipeline_status_name("other_node: stability") == "other_node: stability"
    unqualified = outputs.diagnostics_fields(reports["statuses"], 1.0, "x")  # grstab analyze-bag
    assert [s["name"] for s in unqualified["status"]] == [s.name for s in reports["statuses"]]


def test_only_grstab_ros_imports_rclpy():
    """The core stays ROS-free (docs/architecture.md): rclpy only in grstab/ros/, the nodes' helpers."""
    import ast
    import pathlib

    root = pathlib.Path(outputs.__file__).resolve().parent
    offenders = []
    for path in root.rglob("*.py"):
        if path.relative_to(root).parts[0] == "ros":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n == "rclpy" or n.startswith("rclpy.") for n in names):
                offenders.append(str(path.relative_to(root)))
    assert not offenders, offenders
    assert (root / "ros" / "node_main.py").is_file()
