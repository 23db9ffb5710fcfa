"""gr_foxglove_bridge over real DDS and a real Foxglove WebSocket client.

The client side is the official one (tools/ts-verify/ws_client.js: @foxglove/ws-protocol, the
schemas parsed with @foxglove/rosmsg and the CDR decoded with @foxglove/rosmsg2-serialization, as
the Foxglove app does): what it decodes must equal, field for field, what was published on DDS.
"""
from __future__ import annotations

import itertools
import json
import math
import pathlib
import re
import subprocess
import threading

import pytest

from grstab import diagnostics, outputs
from ros_helpers import DdsPeer, isolated_ros_env, start_node, stop_node, wait_until

ROOT = pathlib.Path(__file__).resolve().parents[1]
WS_CLIENT = ROOT / "tools" / "ts-verify" / "ws_client.js"
DOMAINS = itertools.count(70)  # this file: 70-74
NAMESPACE = "/rotor1"
EXTRA_TOPIC = "gr_test/extra"  # outside the topic table: served once a publisher appears
DECIMATION = 3
ROTOR_SAMPLES = 10
SERVED = outputs.MONITOR_OUTPUTS
"""The table keys of the bridge's default topics (the monitor's outputs)."""

STOP_TIMEOUT_S = 30.0  # SIGINT to exit: the server's shutdown took over 10 s twice on a loaded 2-core machine


def _bridge_module():
    from gr_monitor import foxglove_bridge
    return foxglove_bridge


def as_plain(msg):
    """An rclpy message as plain Python values (nested dicts, lists), as the JS client prints it."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: as_plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, bytes):  # a byte field
        return msg[0] if len(msg) == 1 else list(msg)
    if hasattr(msg, "tolist"):
        return msg.tolist()
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [as_plain(v) for v in msg]
    return msg


class Client:
    """ws_client.js in a subprocess; its JSON lines collected by a thread."""

    def __init__(self, url: str, *args: str):
        subprocess.run([str(ROOT / "tools" / "setup_node.sh")], check=True, capture_output=True, timeout=300)
        self.proc = subprocess.Popen(["node", str(WS_CLIENT), url, *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.events: list[dict] = []
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            with self.lock:
                self.events.append(json.loads(line))

    def of(self, kind: str) -> list[dict]:
        with self.lock:
            return [e for e in self.events if e["event"] == kind]

    def finish(self, timeout: float = 60.0) -> int:
        """Wait for the client to exit by itself (it does after --messages); its exit code."""
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self.thread.join(5.0)
        self.stderr = self.proc.stderr.read()
        return code


class Publishers(DdsPeer):
    """The test's DDS side: one publisher per served topic, in the bridge's namespace, with the
    QoS the suite's publishers offer."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "gr_foxglove_bridge_test")
        import rclpy
        from std_msgs.msg import String

        from grstab.ros.topics import message_class, rclpy_qos

        self.ns_node = rclpy.create_node("gr_test_publisher", namespace=NAMESPACE, context=self.context)
        self.pubs = {}
        for key in (*SERVED, outputs.ROTOR_STATE):  # keyed by the table's key, named as the nodes name them
            topic = outputs.TOPICS[key]
            self.pubs[key] = self.ns_node.create_publisher(message_class(topic.type_name), topic.name,
                                                           rclpy_qos(topic.qos))
        self.pubs[EXTRA_TOPIC] = self.ns_node.create_publisher(String, EXTRA_TOPIC, 10)
        self.resolved = {key: pub.topic_name for key, pub in self.pubs.items()}

    def all_matched(self) -> bool:
        return all(pub.get_subscription_count() >= 1 for pub in self.pubs.values())

    def close(self):
        self.ns_node.destroy_node()
        super().close()


def known_messages():
    """One message per monitor output, with values that are not round in binary."""
    from diagnostic_msgs.msg import DiagnosticArray
    from gr_stability_msgs.msg import BladeHealth, LyapunovSpectrum, StabilityMargin
    from std_msgs.msg import String

    lce = outputs.fill_message(LyapunovSpectrum(), {
        "header": outputs.header_fields(12.345678901), "exponents": [-0.0917, -0.0917, -1.3, -2.1e-3],
        "raw_exponents": [-0.0911, -0.0923, -1.3, -2.1e-3], "paired_with": [1, 0, -1, -1], "window_s": 9.99,
        "sample_count": 4995, "converged": True, "convergence_change": 3.3e-4, "regime": "stable"})
    margin = outputs.fill_message(StabilityMargin(), {
        "header": outputs.header_fields(10.0), "uncertain": "stiffness", "blades": [1, 2, 3, 4],
        "mu_upper": 11.725, "mu_lower": 11.69, "margin": 1 / 11.725, "bound_gap": 0.003, "worst_delta": [0.0853] * 4,
        "critical_frequency": 7.1, "critical_angle": -math.pi / 3, "floquet_max_multiplier_nominal": 0.981987,
        "floquet_max_multiplier_at_worst": 1.0000001, "floquet_confirmed": True, "n_h": 30, "discretization": "foh",
        "omega": 10 * math.pi, "nominal_stiffness_deviation": [0.01, -0.02, 0.0, 0.003],
        "nominal_damping_deviation": [0.0, 0.0, -1.0, 0.1], "compute_time": 0.32})
    health = outputs.fill_message(BladeHealth(), {
        "header": outputs.header_fields(12.3), "stiffness_deviation": [0.01, 0.02, 0.153, -0.004],
        "stiffness_deviation_std": [0.002] * 4, "damping_deviation": [0.0, -0.999, 0.01, 0.02],
        "damping_deviation_std": [0.003] * 4, "window_s": 5.0, "sample_count": 5000, "worst_blade": 2})
    th = diagnostics.Thresholds()
    statuses = [diagnostics.Status(diagnostics.STABILITY, diagnostics.WARN, "stiffness margin 3.0 % < 5.0 %",
                                   (("margin_stiffness", "0.03"), ("largest_lce_1_s", "-0.09"))),
                *diagnostics.blade_statuses(None, 4, th)]
    diag = outputs.fill_message(DiagnosticArray(), outputs.diagnostics_fields(statuses, 12.5, "sanches2013"))
    config = String(data='{"node": "/rotor1/gr_monitor", "parameters": {"margin_period_s": 5.0}}')
    return {outputs.LCE: lce, outputs.MARGIN: margin, outputs.BLADE_HEALTH: health, outputs.DIAGNOSTICS: diag,
            outputs.DIAGNOSTICS_LATCHED: diag, outputs.MONITOR_CONFIG: config}


def rotor_states():
    from gr_stability_msgs.msg import RotorState

    return [outputs.fill_message(RotorState(), {
        "header": outputs.header_fields(1.0 + k * 1e-3), "azimuth": 0.1 * k, "omega": 10 * math.pi,
        "lag_angle": [1e-3 * k + b for b in range(4)], "lag_rate": [0.5] * 4, "lag_acceleration": [-k / 7] * 4,
        "hub_displacement": [1e-4 * k, -2e-4], "hub_velocity": [0.0, 0.1], "hub_acceleration": [k / 3, 0.0]})
        for k in range(ROTOR_SAMPLES)]


def start_bridge(tmp_path, domain_id, *params, name="bridge", ros_args=()):
    log = tmp_path / f"{name}.log"
    args = ["-r", f"__ns:={NAMESPACE}", *ros_args, "-p", "port:=0"]
    for p in params:
        args += ["-p", p]
    proc = start_node("gr_monitor", "gr_foxglove_bridge", isolated_ros_env(domain_id), *args, log_path=log)
    found = []

    def served():
        match = re.search(r"on ws://127\.0\.0\.1:(\d+)", log.read_text(errors="replace"))
        if match:
            found.append(int(match.group(1)))
        return bool(found) or proc.poll() is not None

    assert wait_until(served, 30.0), "the bridge did not start serving"
    assert found, f"the bridge exited ({proc.returncode}): {log.read_text()}"
    return proc, log, f"ws://127.0.0.1:{found[0]}"


def test_client_decodes_what_was_published(tmp_path):
    domain = next(DOMAINS)
    bridge = _bridge_module()
    topics = "topics:=[" + ", ".join(f"'{t}'" for t in (*bridge.DEFAULT_TOPICS, EXTRA_TOPIC)) + "]"
    peer = Publishers(domain)
    peer.start()
    proc, log, url = start_bridge(tmp_path, domain, topics, f"rotor_state_decimation:={DECIMATION}")
    try:
        served = {peer.resolved[key] for key in (*SERVED, outputs.ROTOR_STATE)}
        # the table's topics are advertised at start; the extra one once its publisher is seen
        assert wait_until(lambda: f"serving {peer.resolved[EXTRA_TOPIC]} (std_msgs/msg/String)" in log.read_text(),
                          30.0), log.read_text()
        sent = known_messages()
        expected_rotor = rotor_states()[::DECIMATION]
        total = len(sent) + len(expected_rotor) + 1
        client = Client(url, "--messages", str(total), "--timeout", "60")
        want = served | {peer.resolved[EXTRA_TOPIC]}
        assert wait_until(lambda: {e["topic"] for e in client.of("subscribed")} == want, 30.0), client.events
        # the server has processed every subscription, and DDS has matched every publisher
        assert wait_until(lambda: all(f"subscribed to {t}" in log.read_text() for t in want), 30.0), log.read_text()
        assert wait_until(peer.all_matched, 30.0)
        for name, msg in sent.items():
            peer.pubs[name].publish(msg)
        for msg in rotor_states():
            peer.pubs[outputs.ROTOR_STATE].publish(msg)
        from std_msgs.msg import String
        peer.pubs[EXTRA_TOPIC].publish(String(data="extra µ"))
        assert client.finish(90.0) == 0, client.stderr

        info = client.of("serverInfo")[0]
        assert info["subprotocol"] == "foxglove.sdk.v1" and info["name"] == f"{NAMESPACE}/gr_foxglove_bridge"
        by_topic = {e["topic"]: e for e in client.of("subscribed")}
        for key in (*SERVED, outputs.ROTOR_STATE):
            channel = by_topic[peer.resolved[key]]
            assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
            assert channel["schemaName"] == outputs.TOPICS[key].type_name
        received: dict[str, list] = {}
        for event in client.of("message"):
            received.setdefault(event["topic"], []).append(event["message"])
        for name, msg in sent.items():
            assert received[peer.resolved[name]] == [as_plain(msg)], name
        assert received[peer.resolved[outputs.ROTOR_STATE]] == [as_plain(m) for m in expected_rotor]
        assert received[peer.resolved[EXTRA_TOPIC]] == [{"data": "extra µ"}]

        # a client that connects later still gets the latched topics' latest messages at once
        late = Client(url, "--topic", peer.resolved[outputs.MARGIN], "--topic", peer.resolved[outputs.BLADE_HEALTH],
                      "--messages", "2", "--timeout", "60")
        assert late.finish(60.0) == 0, late.stderr
        got = {e["topic"]: e["message"] for e in late.of("message")}
        assert got == {peer.resolved[outputs.MARGIN]: as_plain(sent[outputs.MARGIN]),
                       peer.resolved[outputs.BLADE_HEALTH]: as_plain(sent[outputs.BLADE_HEALTH])}
    finally:
        code = stop_node(proc, STOP_TIMEOUT_S)
        peer.close()
    assert code == 0, log.read_text()


def test_remapped_topics_are_served_under_their_new_names(tmp_path):
    domain = next(DOMAINS)
    lce = outputs.TOPICS[outputs.LCE].name
    proc, log, url = start_bridge(tmp_path, domain, "rotor_state_decimation:=5",
                                  ros_args=["-r", f"{lce}:=/elsewhere/lce", "-r", "/diagnostics:=diag_copy"])
    try:
        client = Client(url, "--channels", "--timeout", "30")
        assert client.finish(30.0) == 0, client.stderr
        channels = {c["topic"]: c["schemaName"] for c in client.of("advertise")[0]["channels"]}
    finally:
        assert stop_node(proc, STOP_TIMEOUT_S) == 0, log.read_text()
    resolved = {key: make_resolved(outputs.TOPICS[key].name) for key in (*SERVED, outputs.ROTOR_STATE)}
    resolved[outputs.LCE] = "/elsewhere/lce"
    resolved[outputs.DIAGNOSTICS] = f"{NAMESPACE}/diag_copy"
    assert channels == {resolved[key]: outputs.TOPICS[key].type_name for key in resolved}


def make_resolved(name: str) -> str:
    """``name`` resolved in :data:`NAMESPACE` (relative names; absolute ones stay)."""
    return name if name.startswith("/") else f"{NAMESPACE}/{name}"


def test_port_in_use_is_a_one_line_error(tmp_path):
    domain = next(DOMAINS)
    first, _, url = start_bridge(tmp_path, domain, name="first")
    try:
        port = url.rsplit(":", 1)[1]
        log = tmp_path / "second.log"
        second = start_node("gr_monitor", "gr_foxglove_bridge", isolated_ros_env(domain), "-p", f"port:={port}",
                            log_path=log)
        assert second.wait(30) == 1
        errors = [line for line in log.read_text().splitlines() if "ERROR" in line]
        assert len(errors) == 1 and "Traceback" not in log.read_text(), log.read_text()
    finally:
        assert stop_node(first, STOP_TIMEOUT_S) == 0


@pytest.mark.parametrize("param", ["port:=70000", "address:=''"])
def test_bad_parameters_exit_1(tmp_path, param):
    log = tmp_path / "bad.log"
    proc = start_node("gr_monitor", "gr_foxglove_bridge", isolated_ros_env(74), "-p", param, log_path=log)
    assert proc.wait(30) == 1, log.read_text()
    assert "Traceback" not in log.read_text() and "ERROR" in log.read_text(), log.read_text()


def test_help_prints_the_parameters_and_starts_nothing(tmp_path):
    from gr_monitor.foxglove_bridge import FoxgloveBridge
    from ros_helpers import executable_path

    result = subprocess.run([str(executable_path("gr_monitor", "gr_foxglove_bridge")), "--help"],
                            env=isolated_ros_env(74), capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    listed = [line.split()[0] for line in result.stdout.splitlines() if line.startswith("  ") and
              not line.startswith("      ")]
    assert listed == [spec.name for spec in FoxgloveBridge.PARAMETERS]
    assert "[INFO]" not in result.stdout + result.stderr  # no node, no server
