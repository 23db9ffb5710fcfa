"""Sample messages and independent bag readers shared by the bag tests.

Messages are serialized with mcap_ros2's CDR encoder from the installed schemas (no rclpy), and bags
are read back with the independent tools the issue names: rosbags (AnyReader, which decodes through
the schemas stored in the bag) and the TypeScript stack (tools/ts-verify/verify.js).
"""
from __future__ import annotations

import dataclasses
import functools
import json
import pathlib
import subprocess

from mcap_ros2._dynamic import serialize_dynamic
from rosbags.highlevel import AnyReader

from grstab.bag import QosProfile, message_definition

ROOT = pathlib.Path(__file__).resolve().parents[1]
TS_VERIFY = ROOT / "tools" / "ts-verify" / "verify.js"

ROTOR_STATE = "gr_stability_msgs/msg/RotorState"
SIM_TRUTH = "gr_stability_msgs/msg/SimTruth"
LCE = "gr_stability_msgs/msg/LyapunovSpectrum"
MARGIN = "gr_stability_msgs/msg/StabilityMargin"
BLADE_HEALTH = "gr_stability_msgs/msg/BladeHealth"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"

SENSOR_QOS = QosProfile(history="unknown", depth=0, reliability="best_effort")
LATCHED_QOS = QosProfile(history="unknown", depth=0, durability="transient_local")


@functools.lru_cache(maxsize=None)
def encoder(type_name: str):
    """dict -> CDR bytes for an installed message type."""
    definition = message_definition(type_name)
    return serialize_dynamic(definition.type_name, definition.text)[definition.type_name]


def header(i: int, frame: str = "rotor_hub") -> dict:
    return {"stamp": {"sec": 100 + i // 100, "nanosec": (i % 100) * 10_000_000}, "frame_id": frame}


def rotor_state(i: int, blades: int = 4) -> dict:
    return {"header": header(i), "azimuth": (0.3 * i) % 6.28, "omega": 30.0 + 0.001 * i,
            "lag_angle": [0.01 * i + k for k in range(blades)], "lag_rate": [0.5] * blades,
            "lag_acceleration": [-1.0 * k for k in range(blades)], "hub_displacement": [0.001 * i, -0.002],
            "hub_velocity": [0.0, 0.1], "hub_acceleration": [1.5, -1.5]}


def sim_truth(i: int) -> dict:
    return {"header": header(i), "preset": "sanches2013", "omega": 30.0, "stiffness_deviation": [0.1, 0, 0, 0],
            "damping_deviation": [0.0, -1.0, 0.0, 0.0], "damper_law": ["linear", "saturated", "linear", "linear"],
            "damper_slope": [4067.0, 0.0, 4067.0, 4067.0]}


def lce(i: int) -> dict:
    return {"header": header(i), "exponents": [-0.5, -0.5, -1.25], "raw_exponents": [-0.49, -0.51, -1.25],
            "paired_with": [1, 0, -1], "window_s": 10.0, "sample_count": 1000 + i, "converged": i % 2 == 0,
            "convergence_change": 0.002, "regime": "stable"}


def margin(i: int) -> dict:
    return {"header": header(i), "uncertain": "stiffness", "blades": [1, 2, 3, 4], "mu_upper": 12.0, "mu_lower": 11.5,
            "margin": 1 / 12.0, "bound_gap": 0.04, "worst_delta": [0.08, -0.08, 0.08, -0.08],
            "critical_frequency": 12.3, "critical_angle": 0.4, "floquet_max_multiplier_nominal": 0.98,
            "floquet_max_multiplier_at_worst": 1.0, "floquet_confirmed": True, "n_h": 32, "discretization": "tustin",
            "omega": 30.0, "nominal_stiffness_deviation": [0.0] * 4, "nominal_damping_deviation": [0.0] * 4,
            "compute_time": 0.25, "time_to_instability_s": 40.0 - i, "time_to_instability_std_s": 2.5}


def blade_health(i: int) -> dict:
    return {"header": header(i), "stiffness_deviation": [0.1, 0, 0, 0], "stiffness_deviation_std": [0.01] * 4,
            "damping_deviation": [0.0] * 4, "damping_deviation_std": [0.02] * 4, "window_s": 5.0,
            "sample_count": 500, "worst_blade": 1}


def diagnostics(i: int) -> dict:
    return {"header": header(i), "status": [
        {"level": i % 3, "name": "gr_monitor: margin", "message": f"margin {i}", "hardware_id": "rotor",
         "values": [{"key": "margin", "value": "0.083"}, {"key": "lce_max", "value": "-0.5"}]}]}


# topic -> (type, QoS profiles, message factory, period in ns)
TOPICS = {
    "/gr/rotor_state": (ROTOR_STATE, (SENSOR_QOS,), rotor_state, 10_000_000),
    "/gr/sim/truth": (SIM_TRUTH, (LATCHED_QOS,), sim_truth, 500_000_000),
    "/gr/stability/lce": (LCE, (QosProfile(history="unknown", depth=0),), lce, 100_000_000),
    "/gr/stability/margin": (MARGIN, (QosProfile(history="unknown", depth=0),), margin, 1_000_000_000),
    "/gr/blade_health": (BLADE_HEALTH, (QosProfile(history="unknown", depth=0),), blade_health, 200_000_000),
    "/diagnostics": (DIAGNOSTICS, (QosProfile(history="unknown", depth=0),), diagnostics, 1_000_000_000),
}
START_NS = 1_700_000_000_000_000_000


def sample_messages(duration_s: float = 2.0) -> list[tuple[str, int, dict]]:
    """(topic, log time ns, message dict) of every sample topic over ``duration_s``, in log-time order."""
    out = []
    for topic, (_, _, factory, period) in TOPICS.items():
        for i in range(int(duration_s * 1e9) // period):
            out.append((topic, START_NS + i * period, factory(i)))
    return sorted(out, key=lambda m: (m[1], m[0]))


def write_sample(writer, duration_s: float = 2.0) -> list[tuple[str, int, dict]]:
    """Add every sample topic to ``writer`` and write ``duration_s`` of messages; returns them."""
    for topic, (type_name, qos, _, _) in TOPICS.items():
        writer.add_topic(topic, type_name, offered_qos_profiles=qos)
    messages = sample_messages(duration_s)
    for topic, log_ns, msg in messages:
        writer.write(topic, encoder(TOPICS[topic][0])(msg), log_ns)
    return messages


def rosbags_read(path: pathlib.Path) -> dict:
    """What rosbags' AnyReader sees: {topic: {"type", "qos", "count", "messages": [decoded]}}."""
    out: dict = {}
    with AnyReader([pathlib.Path(path)]) as reader:
        for c in reader.connections:
            out[c.topic] = {"type": c.msgtype, "qos": c.ext.offered_qos_profiles, "count": c.msgcount,
                            "messages": []}
        for connection, _, raw in reader.messages():
            out[connection.topic]["messages"].append(reader.deserialize(raw, connection.msgtype))
    return out


def ts_verify(*paths: pathlib.Path) -> dict:
    """Run the TypeScript verifier (installing its pinned packages first if needed); its JSON output."""
    subprocess.run([str(ROOT / "tools" / "setup_node.sh")], check=True, capture_output=True, timeout=300)
    done = subprocess.run(["node", str(TS_VERIFY), *map(str, paths)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def as_plain(value):
    """A rosbags-decoded message (or a dict) as plain Python values, to compare with what was written."""
    if dataclasses.is_dataclass(value):
        # ROS 2 field names are lower case, constant names upper case: keep the fields only
        return {f.name: as_plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != "__msgtype__" and not f.name.isupper()}
    if isinstance(value, dict):
        return {k: as_plain(v) for k, v in value.items()}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if hasattr(value, "tolist"):
        return as_plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [as_plain(v) for v in value]
    return value
