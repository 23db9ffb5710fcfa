"""The monitor's outputs as message fields: one conversion from pipeline reports, shared by the
node (``gr_monitor_node``) and offline analysis (``grstab analyze-bag``).

Each ``*_fields`` function returns plain Python values (dicts, lists, floats, ints, strings) keyed
exactly by the ``.msg`` field names, with stamps as ``{"sec", "nanosec"}``. Such a dict is what
:meth:`grstab.bag.BagWriter.write_message` serializes, and :func:`fill_message` copies it into a
generated ROS message (without this module importing rclpy).

:data:`TOPICS` is the suite's topic table, the one place that names the topics: key -> :class:`Topic`
(the name every node uses, type, QoS offered by the publisher, what it carries); the nodes create
their publishers and subscriptions from it (:mod:`grstab.ros.topics`). Names are **relative**
(``gr/rotor_state``), so each node resolves them in its namespace (``/rotor1/gr/rotor_state`` for
a node in ``/rotor1``) and every one can be remapped; ``/diagnostics`` and ``/clock`` are absolute,
as ROS defines them. The keys (``ROTOR_STATE = "/gr/rotor_state"``, ...) are the names resolved in
the root namespace: what a bag recorded there holds (the sample bags in ``bags/``), which is how
``grstab analyze-bag`` and the report read bags. Report stamps are the data times of the samples
used (s).

Diagnostics status names are ``"<fully qualified node name>: <task>"`` (:func:`status_name`).

:data:`SERVICES` is the service table likewise (key -> :class:`Service`: name, type, what it does),
and :func:`margin_check_fields` the ``~/check_margin`` response.
"""
from __future__ import annotations

import importlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from . import diagnostics
from .bag import QosProfile
from .diagnostics import Status
from .pipeline import HealthReport, LceReport, MarginReport

FRAME_ID = "rotor_hub"

ROTOR_STATE = "/gr/rotor_state"
SIM_TRUTH = "/gr/sim/truth"
LCE = "/gr/stability/lce"
MARGIN = "/gr/stability/margin"
BLADE_HEALTH = "/gr/blade_health"
DIAGNOSTICS = "/diagnostics"
DIAGNOSTICS_LATCHED = "/gr/monitor/diagnostics"
MONITOR_CONFIG = "/gr/monitor/config"
CLOCK = "/clock"
GLOBAL_TOPICS = (DIAGNOSTICS, CLOCK)
"""Topics ROS defines as absolute names: every node publishes them at the root, whatever its namespace."""


@dataclass(frozen=True)
class Topic:
    """One topic of the suite: ``name`` as the nodes use it (relative, or absolute for the
    :data:`GLOBAL_TOPICS`), ``type_name`` (``pkg/msg/Type``), the QoS its publisher offers
    (:class:`grstab.bag.QosProfile`: rosbag2's representation, rclpy-free) and what it carries."""

    name: str
    type_name: str
    qos: QosProfile
    description: str

    @property
    def key(self) -> str:
        """The name resolved in the root namespace (the :data:`TOPICS` key)."""
        return self.resolved("/")

    def resolved(self, namespace: str) -> str:
        """The fully qualified name in ``namespace`` (``/rotor1`` -> ``/rotor1/gr/rotor_state``)."""
        if self.name.startswith("/"):
            return self.name
        return f"{namespace.rstrip('/')}/{self.name}"


def _reliable(depth: int, durability: str) -> QosProfile:
    return QosProfile(history="keep_last", depth=depth, reliability="reliable", durability=durability)


TOPICS: dict[str, Topic] = {t.key: t for t in (
    Topic("gr/rotor_state", "gr_stability_msgs/msg/RotorState",
          QosProfile(history="keep_all", depth=0, reliability="reliable", durability="volatile"),
          "measured rotor motion, lossless: keep_all, a slow reader holds the simulator back"),
    Topic("gr/sim/truth", "gr_stability_msgs/msg/SimTruth", _reliable(1, "transient_local"),
          "simulator ground truth (tests and plots only; the monitor never uses it)"),
    Topic("gr/stability/lce", "gr_stability_msgs/msg/LyapunovSpectrum", _reliable(10, "volatile"),
          "sliding-window LCE every 1 / lce_rate_hz s of data time"),
    Topic("gr/stability/margin", "gr_stability_msgs/msg/StabilityMargin", _reliable(2, "transient_local"),
          "mu margin, one message per uncertain set per check (latched: the latest stiffness and damping)"),
    Topic("gr/blade_health", "gr_stability_msgs/msg/BladeHealth", _reliable(1, "transient_local"),
          "identified blade deviations with every LCE report (latched)"),
    Topic(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", _reliable(10, "volatile"),
          "REP-107 statuses at 1 Hz: stability, one per blade, landing gear, input"),
    Topic("gr/monitor/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", _reliable(1, "transient_local"),
          "the same array latched, for dashboards that start late"),
    Topic("gr/monitor/config", "std_msgs/msg/String", _reliable(1, "transient_local"),
          "the monitor's effective parameters as JSON (suite version, node, namespace, every parameter, the "
          "non-default ones), latched; published at start and after every accepted change"),
    Topic(CLOCK, "rosgraph_msgs/msg/Clock",
          QosProfile(history="keep_last", depth=1, reliability="best_effort", durability="volatile"),
          "sim time (simulator with real_time:=false, player with publish_clock:=true); the profile ROS time "
          "sources subscribe with"),
)}
RESULT_TOPICS = (LCE, MARGIN, BLADE_HEALTH, DIAGNOSTICS)
"""The topics ``grstab analyze-bag`` writes (the node's outputs, without the latched copy)."""
RECORDED_TOPICS = (ROTOR_STATE, SIM_TRUTH, *RESULT_TOPICS, MONITOR_CONFIG)
"""What ``gr_recorder_node`` records by default (its ``topics``: these names, resolved in its namespace)."""
MONITOR_OUTPUTS = (LCE, MARGIN, BLADE_HEALTH, DIAGNOSTICS, DIAGNOSTICS_LATCHED, MONITOR_CONFIG)
"""What ``gr_monitor_node`` publishes."""
SIM_OUTPUTS = (ROTOR_STATE, SIM_TRUTH, CLOCK)
"""What ``gr_sim_node`` publishes (``/clock`` only in sim time)."""


@dataclass(frozen=True)
class Service:
    """One service of the suite: ``name`` as the node creates it (``~/...``, private: under the
    node's fully qualified name, ``/rotor1/gr_monitor/check_margin`` for the monitor in
    ``/rotor1``), the ``node`` that offers it (its default name), ``type_name`` (``pkg/srv/Type``)
    and what it does."""

    name: str
    node: str
    type_name: str
    description: str

    @property
    def key(self) -> str:
        """The name for the node under its default name in the root namespace (the :data:`SERVICES` key)."""
        return self.resolved("/" + self.node)

    def resolved(self, node_name: str) -> str:
        """The fully qualified name for the node whose fully qualified name is ``node_name``."""
        return f"{node_name.rstrip('/')}/{self.name.removeprefix('~/')}"


CHECK_MARGIN = "/gr_monitor/check_margin"
RESET_IDENTIFICATION = "/gr_monitor/reset_identification"
SERVICES: dict[str, Service] = {s.key: s for s in (
    Service("~/check_margin", "gr_monitor", "gr_stability_msgs/srv/CheckMargin",
            "run a full mu check now on the identified rotor (as the periodic ones, in the worker, at most "
            "margin_timeout_s) and return its margins, mu bounds, data time and the stability status"),
    Service("~/reset_identification", "gr_monitor", "std_srvs/srv/Trigger",
            "after maintenance: forget the identification (windows, margins, forecasts, schedule) and start over "
            "from the design rotor on the samples that follow"),
)}
"""The suite's services, the one place that names them (keys: :attr:`Service.key`)."""
MONITOR_SERVICES = (CHECK_MARGIN, RESET_IDENTIFICATION)
"""What ``gr_monitor_node`` offers (besides the parameter services every node has)."""


def status_name(node_name: str, name: str) -> str:
    """A pipeline status name (``"gr_monitor: stability"``, :mod:`grstab.diagnostics`) as the node
    publishes it: ``"<fully qualified node name>: <task>"`` (``"/rotor1/gr_monitor: stability"``)."""
    _, _, task = name.partition(": ")
    return f"{node_name}: {task or name}"


def pipeline_status_name(name: str) -> str:
    """The inverse of :func:`status_name`: ``"/rotor1/gr_monitor: blade 3"`` -> ``"gr_monitor: blade 3"``
    (names recorded before statuses carried the node name pass unchanged)."""
    head, sep, task = name.rpartition(": ")
    if not sep or not head.rsplit("/", 1)[-1] == "gr_monitor":
        return name
    return f"gr_monitor: {task}"


# --- fields ----------------------------------------------------------------------------------

def stamp_seconds(sec: int, nanosec: int) -> float:
    """A ``builtin_interfaces/Time`` in s; -1 (an invalid stamp, which the monitor rejects as
    ``bad_stamp``) when ``nanosec`` is outside [0, 1e9)."""
    return sec + 1e-9 * nanosec if 0 <= nanosec < 1_000_000_000 else -1.0


def stamp_fields(seconds: float) -> dict:
    """A ``builtin_interfaces/Time`` as ``{"sec", "nanosec"}`` (rounded to the nanosecond)."""
    ns = round(seconds * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def header_fields(seconds: float, frame_id: str = FRAME_ID) -> dict:
    """A ``std_msgs/Header`` stamped ``seconds``."""
    return {"stamp": stamp_fields(seconds), "frame_id": frame_id}


def _floats(values) -> list[float]:
    return [float(v) for v in values]


def lce_fields(report: LceReport) -> dict:
    """``gr_stability_msgs/LyapunovSpectrum`` of an LCE report."""
    e = report.estimate
    return {"header": header_fields(report.stamp), "exponents": _floats(e.exponents),
            "raw_exponents": _floats(e.raw_exponents), "paired_with": [int(i) for i in e.paired_with],
            "window_s": float(e.window_s), "sample_count": int(e.sample_count), "converged": bool(e.converged),
            "convergence_change": float(e.convergence_change), "regime": str(e.regime)}


def health_fields(report: HealthReport) -> dict:
    """``gr_stability_msgs/BladeHealth`` of a blade-health report."""
    r = report.result
    return {"header": header_fields(report.stamp),
            "stiffness_deviation": _floats(r.stiffness_deviation),
            "stiffness_deviation_std": _floats(r.stiffness_std_calibrated),
            "damping_deviation": _floats(r.damping_deviation), "damping_deviation_std": _floats(r.damping_std_calibrated),
            "window_s": float(r.window_s), "sample_count": int(r.sample_count), "worst_blade": int(report.worst_blade)}


def margin_fields(report: MarginReport) -> dict:
    """``gr_stability_msgs/StabilityMargin`` of one margin report (blades 1-based)."""
    r = report.result
    return {"header": header_fields(report.stamp), "uncertain": report.uncertain,
            "blades": [int(k) + 1 for k in report.blades],
            "mu_upper": float(r.mu_upper), "mu_lower": float(r.mu_lower), "margin": float(r.margin),
            "bound_gap": float(r.bound_gap), "worst_delta": _floats(r.worst_delta),
            "critical_frequency": float(r.critical_frequency_rad_s), "critical_angle": float(r.critical_angle_rad),
            "floquet_max_multiplier_nominal": float(r.floquet_max_multiplier_nominal),
            "floquet_max_multiplier_at_worst": float(r.floquet_max_multiplier_at_worst),
            "floquet_confirmed": bool(r.floquet_confirmed), "n_h": int(report.n_h),
            "discretization": report.discretization, "omega": float(report.omega),
            "nominal_stiffness_deviation": _floats(report.nominal_stiffness_deviation),
            "nominal_damping_deviation": _floats(report.nominal_damping_deviation),
            "compute_time": float(r.seconds),
            "time_to_instability_s": float(report.time_to_instability_s),
            "time_to_instability_std_s": float(report.time_to_instability_std_s)}


def status_fields(status: Status, hardware_id: str, node_name: str | None = None) -> dict:
    """``diagnostic_msgs/DiagnosticStatus`` of a :class:`grstab.diagnostics.Status` (``level`` as
    an int; :func:`fill_message` makes it the ``byte`` rclpy wants). With ``node_name`` (fully
    qualified) the status name is its :func:`status_name`."""
    name = status.name if node_name is None else status_name(node_name, status.name)
    return {"level": int(status.level), "name": name, "message": status.message, "hardware_id": hardware_id,
            "values": [{"key": k, "value": v} for k, v in status.values]}


def diagnostics_fields(statuses: Iterable[Status], stamp_s: float, hardware_id: str,
                       node_name: str | None = None) -> dict:
    """``diagnostic_msgs/DiagnosticArray`` of :class:`grstab.diagnostics.Status` es stamped
    ``stamp_s`` (each as :func:`status_fields`)."""
    return {"header": header_fields(stamp_s, ""),
            "status": [status_fields(s, hardware_id, node_name) for s in statuses]}


def margin_check_fields(reports: Sequence[MarginReport], stability: dict, failure: str = "") -> dict:
    """``gr_stability_msgs/srv/CheckMargin`` response: the margin reports of one check (one per
    uncertain set), or none and the one-line ``failure`` (why there is no result); ``stability``
    the stability status' fields (:func:`status_fields`) when the response is made."""
    if failure:
        return {"success": False, "message": failure, "margins": [], "stability": stability}
    sets = ", ".join(f"{r.uncertain} {r.result.margin:.2%} (mu in [{r.result.mu_lower:.4g}, {r.result.mu_upper:.4g}])"
                     for r in reports)
    first = reports[0]
    level = diagnostics.LEVEL_NAMES[stability["level"]]
    message = (f"margins {sets} on the data at t = {first.stamp:.3f} s, computed in {first.result.seconds:.2f} s; "
               f"stability {level}: {stability['message']}")
    return {"success": True, "message": message, "margins": [margin_fields(r) for r in reports],
            "stability": stability}


_REPORT_TOPICS = ((LceReport, LCE, lce_fields), (HealthReport, BLADE_HEALTH, health_fields),
                  (MarginReport, MARGIN, margin_fields))


def report_messages(reports: Iterable) -> list[tuple[str, dict]]:
    """``(topic, fields)`` for every report that is published, in order (events are not)."""
    out = []
    for report in reports:
        for kind, topic, convert in _REPORT_TOPICS:
            if isinstance(report, kind):
                out.append((topic, convert(report)))
    return out


# --- into generated messages -----------------------------------------------------------------

class FieldError(ValueError):
    """A fields dict does not fit a message (unknown field, value of the wrong type)."""


def fill_message(msg: Any, fields: Mapping[str, Any]) -> Any:
    """Copy ``fields`` (as made here: nested dicts and lists) into the generated ROS message
    ``msg`` (any rosidl-generated Python class); returns ``msg``.

    Nested messages are filled recursively, sequences of messages are built from the element
    class named by the field's type, an int for a ``byte`` field becomes the one-byte ``bytes``
    rclpy requires. A name that is not a field of ``msg`` or a value rclpy refuses raises
    :class:`FieldError` (a ValueError) naming the field.
    """
    if not isinstance(fields, Mapping):
        raise FieldError(f"{type(msg).__name__}: expected a mapping of field values, got {fields!r}")
    names = list(msg.get_fields_and_field_types())
    for name, value in fields.items():
        if name not in names:
            raise FieldError(f"{type(msg).__name__} has no field {name!r}")
        slot = msg.SLOT_TYPES[names.index(name)]
        element = getattr(slot, "value_type", None)
        try:
            if getattr(slot, "namespaces", None):
                fill_message(getattr(msg, name), value)
            elif element is not None and getattr(element, "namespaces", None):
                cls = getattr(importlib.import_module(".".join(element.namespaces)), element.name)
                setattr(msg, name, [fill_message(cls(), item) for item in value])
            elif getattr(slot, "typename", None) == "octet" and isinstance(value, int):
                setattr(msg, name, bytes([value]))
            else:
                setattr(msg, name, value)
        except FieldError:
            raise
        except (AssertionError, TypeError, ValueError) as exc:  # rclpy's setters assert the types
            raise FieldError(f"{type(msg).__name__}.{name}: cannot take {value!r} "
                             f"({exc or type(exc).__name__})") from None
    return msg

