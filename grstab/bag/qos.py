"""QoS profiles as rosbag2 stores them, without rclpy.

rosbag2 (metadata version 9, Jazzy) writes each topic's offered QoS profiles twice: in
``metadata.yaml`` as a YAML list of mappings, and in the MCAP channel metadata entry
``offered_qos_profiles`` as the same list dumped to a YAML string. Policies are the lower-case
rmw names (``keep_last``, ``reliable``, ``transient_local``, ...); durations are ``{sec, nsec}``
with RMW_DURATION_INFINITE stored as ``sec: 9223372036, nsec: 854775807``. Versions up to 8 stored
the policies as the rmw enum integers, which :func:`parse_profiles` also accepts.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml

from .. import yaml12

INFINITE_NS = 2**63 - 1
"""RMW_DURATION_INFINITE in nanoseconds."""

# Index = rmw enum value (what metadata versions <= 8 store); entry = the version-9 name.
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available")

_POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY, "liveliness": LIVELINESS}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
# "Infinite" as Foxy-era RMW implementations reported it; rosbag2 reads them as infinite.
_LEGACY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile (defaults: rclpy's ``QoSProfile(depth=10)``)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in _POLICIES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"QoS {name} must be one of {', '.join(allowed)}, not {getattr(self, name)!r}")
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 0:
            raise ValueError(f"QoS depth must be an integer >= 0, not {self.depth!r}")
        for name in _DURATIONS:
            value = getattr(self, f"{name}_ns")
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= INFINITE_NS:
                raise ValueError(f"QoS {name} must be an integer number of ns in [0, 2^63), not {value!r}")
        if not isinstance(self.avoid_ros_namespace_conventions, bool):
            raise ValueError("QoS avoid_ros_namespace_conventions must be a bool")

    def to_dict(self) -> dict[str, Any]:
        """The version-9 mapping, keys in rosbag2's order."""
        out: dict[str, Any] = {"history": self.history, "depth": self.depth, "reliability": self.reliability,
                               "durability": self.durability}
        out["deadline"] = _duration_dict(self.deadline_ns)
        out["lifespan"] = _duration_dict(self.lifespan_ns)
        out["liveliness"] = self.liveliness
        out["liveliness_lease_duration"] = _duration_dict(self.liveliness_lease_duration_ns)
        out["avoid_ros_namespace_conventions"] = self.avoid_ros_namespace_conventions
        return out

    @classmethod
    def from_dict(cls, item: Mapping[str, Any]) -> "QosProfile":
        """Parse one stored profile (policy names or, from metadata <= 8, rmw enum integers).

        Every key rosbag2's parser reads is required; a missing or malformed one raises ValueError.
        """
        if not isinstance(item, Mapping):
            raise ValueError(f"a QoS profile must be a mapping, not {type(item).__name__}")
        try:
            kwargs: dict[str, Any] = {name: _policy(name, item[name], allowed) for name, allowed in _POLICIES.items()}
            kwargs["depth"] = item["depth"]
            for name in _DURATIONS:
                kwargs[f"{name}_ns"] = _duration_ns(name, item[name])
            kwargs["avoid_ros_namespace_conventions"] = item["avoid_ros_namespace_conventions"]
        except KeyError as exc:
            raise ValueError(f"QoS profile lacks the key {exc.args[0]!r}") from None
        return cls(**kwargs)


def _duration_dict(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _duration_ns(name: str, value: Any) -> int:
    if not isinstance(value, Mapping) or not {"sec", "nsec"} <= set(value):
        raise ValueError(f"QoS {name} must be a mapping with sec and nsec")
    sec, nsec = value["sec"], value["nsec"]
    if any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in (sec, nsec)):
        raise ValueError(f"QoS {name} sec and nsec must be integers >= 0")
    if (sec, nsec) in _LEGACY_INFINITE:
        return INFINITE_NS
    return min(sec * 1_000_000_000 + nsec, INFINITE_NS)


def _policy(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if isinstance(value, int) and not isinstance(value, bool):
        if not 0 <= value < len(allowed):
            raise ValueError(f"QoS {name} enum value {value} is out of range")
        return allowed[value]
    return value


def dump_profiles(profiles: Iterable[QosProfile]) -> str:
    """The YAML string rosbag2 puts in the MCAP channel metadata ``offered_qos_profiles``."""
    return yaml12.dump([p.to_dict() for p in profiles], sort_keys=False, default_flow_style=False)


def parse_profiles(value: str | list | None) -> tuple[QosProfile, ...]:
    """Profiles from a channel-metadata YAML string or a metadata.yaml list; ValueError when malformed."""
    if value is None or value == "":
        return ()
    if isinstance(value, str):
        try:
            value = yaml12.load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f"offered_qos_profiles is not valid YAML: {str(exc).splitlines()[0]}") from None
        if value is None:
            return ()
    if not isinstance(value, list):
        raise ValueError("offered_qos_profiles must be a list of QoS profiles")
    return tuple(QosProfile.from_dict(item) for item in value)
