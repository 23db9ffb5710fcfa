"""rosbag2 ``metadata.yaml`` (format version 9, ROS 2 Jazzy): building, writing, reading, validating.

The layout follows rosbag2_storage's YAML converters (``rosbag2_storage/yaml.hpp``)::

    rosbag2_bagfile_information:
      version: 9
      storage_identifier: mcap
      duration: {nanoseconds: N}
      starting_time: {nanoseconds_since_epoch: N}
      message_count: N
      topics_with_message_count:
        - topic_metadata:
            name: /topic
            type: pkg/msg/Type
            serialization_format: cdr
            offered_qos_profiles: [ {history, depth, reliability, durability, deadline: {sec, nsec},
                                     lifespan, liveliness, liveliness_lease_duration,
                                     avoid_ros_namespace_conventions}, ... ]
            type_description_hash: RIHS01_...
          message_count: N
      compression_format: ""
      compression_mode: ""
      relative_file_paths: [<bag>_0.mcap, ...]
      files: [ {path, starting_time: {nanoseconds_since_epoch}, duration: {nanoseconds}, message_count} ]
      custom_data: {key: value} or null
      ros_distro: jazzy

:func:`validate` checks every key rosbag2's parser reads for the file's version (and that the counts
and file lists agree); :func:`read` refuses a file that fails it. MCAP chunk compression is internal
to the storage plugin, so ``compression_format``/``compression_mode`` (rosbag2's own file or
message compression) are always empty here.
"""
from __future__ import annotations

import os
import pathlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml

from .. import yaml12
from .errors import BagError
from .qos import QosProfile, parse_profiles

FILE_NAME = "metadata.yaml"
ROOT_KEY = "rosbag2_bagfile_information"
VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
NO_MESSAGES_START_NS = 2**63 - 1
"""``starting_time`` rosbag2 writes for a bag (or file) without messages."""


def ros_distro() -> str:
    """``$ROS_DISTRO`` as rosbag2 records it; this project is built on Jazzy when it is unset."""
    return os.environ.get("ROS_DISTRO") or "jazzy"


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag, as metadata.yaml describes it."""

    name: str
    type: str
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ""
    serialization_format: str = SERIALIZATION_FORMAT
    message_count: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The ``topics_with_message_count`` entry."""
        return {
            "topic_metadata": {
                "name": self.name,
                "type": self.type,
                "serialization_format": self.serialization_format,
                "offered_qos_profiles": [p.to_dict() for p in self.offered_qos_profiles],
                "type_description_hash": self.type_description_hash,
            },
            "message_count": self.message_count,
        }


@dataclass
class FileInfo:
    """One storage file of a bag and the log-time range of its messages (ns)."""

    path: str
    message_count: int = 0
    start_ns: int = NO_MESSAGES_START_NS
    end_ns: int = 0

    def add(self, log_time_ns: int) -> None:
        """Account for one more message logged at ``log_time_ns``."""
        self.message_count += 1
        self.start_ns = min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns if self.message_count else 0

    def to_dict(self) -> dict[str, Any]:
        """The ``files`` entry."""
        return {"path": self.path, "starting_time": {"nanoseconds_since_epoch": self.start_ns},
                "duration": {"nanoseconds": self.duration_ns}, "message_count": self.message_count}


def build(topics: Iterable[TopicInfo], files: Iterable[FileInfo], custom_data: Mapping[str, str] | None = None,
          distro: str | None = None) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag made of ``files``."""
    topics, files = list(topics), list(files)
    with_messages = [f for f in files if f.message_count]
    start = min((f.start_ns for f in with_messages), default=NO_MESSAGES_START_NS)
    end = max((f.end_ns for f in with_messages), default=start)
    return {
        "version": VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [t.to_dict() for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [f.to_dict() for f in files],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": distro or ros_distro(),
    }


def custom_data_of(stored: Mapping[str, Any] | None) -> dict[str, str] | None:
    """The ``custom_data`` of a stored metadata mapping when it is a non-empty map of strings (else None)."""
    custom = stored.get("custom_data") if isinstance(stored, Mapping) else None
    if isinstance(custom, Mapping) and custom and all(isinstance(k, str) and isinstance(v, str)
                                                      for k, v in custom.items()):
        return dict(custom)
    return None


def dumps(info: Mapping[str, Any], wrap: bool = True) -> str:
    """YAML text of ``info``: the metadata.yaml document (``wrap``), or the bare mapping rosbag2 stores
    in the MCAP ``rosbag2`` metadata record (``serialized_metadata``)."""
    return yaml12.dump({ROOT_KEY: dict(info)} if wrap else dict(info), sort_keys=False, default_flow_style=False)


def write(bag_dir: pathlib.Path, info: Mapping[str, Any]) -> pathlib.Path:
    """Write ``bag_dir/metadata.yaml`` atomically (temporary file, fsync, rename); returns its path."""
    path = pathlib.Path(bag_dir) / FILE_NAME
    tmp = path.with_name(FILE_NAME + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as out:
            out.write(dumps(info))
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write bag metadata: {exc.strerror}", str(path)) from exc
    return path


def read(bag_dir: pathlib.Path) -> dict[str, Any]:
    """The validated ``rosbag2_bagfile_information`` mapping of ``bag_dir/metadata.yaml``."""
    path = pathlib.Path(bag_dir) / FILE_NAME
    try:
        doc = yaml12.load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BagError(f"{bag_dir} is not a finished bag: it has no {FILE_NAME} (if a recording was "
                       f"killed, `grstab bag recover {bag_dir}` rebuilds it)") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise BagError(f"{path} is not valid YAML: {first}; `grstab bag recover {bag_dir}` rebuilds it from the "
                       f"bag files") from None
    problems = validate(doc)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise BagError(f"{path} is not valid rosbag2 metadata: {problems[0]}{more}; `grstab bag recover {bag_dir}` "
                       f"rebuilds it from the bag files")
    return doc[ROOT_KEY]


def topics_of(info: Mapping[str, Any]) -> list[TopicInfo]:
    """The topics of a validated metadata mapping."""
    out = []
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        out.append(TopicInfo(
            name=meta["name"], type=meta["type"], serialization_format=meta["serialization_format"],
            offered_qos_profiles=parse_profiles(meta.get("offered_qos_profiles")),
            type_description_hash=meta.get("type_description_hash", ""), message_count=entry["message_count"]))
    return out


# --- validation ---------------------------------------------------------------------------------

def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


class _Checker:
    """Collects problems as "<key path>: <what is wrong>"."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def get(self, node: Any, key: str, where: str, kind: type | tuple[type, ...] | None = None) -> Any:
        """``node[key]``, recording a problem when it is missing or not of ``kind``."""
        path = f"{where}.{key}" if where else key
        if not isinstance(node, Mapping) or key not in node:
            self.problems.append(f"{path}: required key is missing")
            return None
        value = node[key]
        if kind is int and not _is_int(value):
            self.problems.append(f"{path}: must be an integer >= 0, not {value!r}")
            return None
        if kind not in (None, int) and not isinstance(value, kind):
            self.problems.append(f"{path}: must be {_kind_name(kind)}, not {type(value).__name__}")
            return None
        return value

    def nested_int(self, node: Any, key: str, inner: str, where: str) -> int | None:
        return self.get(self.get(node, key, where, Mapping), inner, f"{where}.{key}", int)


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {str: "a string", list: "a list", Mapping: "a mapping", bool: "a bool"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def _check_qos(c: _Checker, profile: Any, where: str) -> None:
    """A version-9 QoS mapping: every key rosbag2 reads, then the values (policy names, ranges)."""
    before = len(c.problems)
    for key in ("history", "depth", "reliability", "durability", "liveliness"):
        c.get(profile, key, where)
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        c.nested_int(profile, key, "sec", where)
        c.nested_int(profile, key, "nsec", where)
    c.get(profile, "avoid_ros_namespace_conventions", where, bool)
    if len(c.problems) == before:
        try:
            QosProfile.from_dict(profile)
        except ValueError as exc:
            c.problems.append(f"{where}: {exc}")


def validate(doc: Any) -> list[str]:
    """Problems of a parsed metadata.yaml document (empty list: rosbag2 can parse it).

    Checks every key rosbag2_storage's parser requires for the document's ``version`` (3: compression
    keys, 4: offered_qos_profiles, 5: files, 6: custom_data, 7: type_description_hash, 8: ros_distro,
    9: QoS as a list with policy names), their types, and that the message counts and the file lists
    agree with each other.
    """
    c = _Checker()
    info = c.get(doc, ROOT_KEY, "", Mapping)
    if info is None:
        return c.problems
    where = ROOT_KEY
    version = c.get(info, "version", where, int)
    if version is None:
        return c.problems
    if not 1 <= version <= VERSION:
        return [f"{where}.version: {version} is not a rosbag2 metadata version this reader knows (1..{VERSION})"]
    c.get(info, "storage_identifier", where, str)
    c.nested_int(info, "duration", "nanoseconds", where)
    c.nested_int(info, "starting_time", "nanoseconds_since_epoch", where)
    total = c.get(info, "message_count", where, int)
    topics = c.get(info, "topics_with_message_count", where, list) or []
    topic_total = 0
    for i, entry in enumerate(topics):
        at = f"{where}.topics_with_message_count[{i}]"
        count = c.get(entry, "message_count", at, int)
        topic_total += count or 0
        meta = c.get(entry, "topic_metadata", at, Mapping)
        if meta is None:
            continue
        at += ".topic_metadata"
        for key in ("name", "type", "serialization_format"):
            c.get(meta, key, at, str)
        if version >= 7:
            c.get(meta, "type_description_hash", at, str)
        if version >= 9:
            for j, profile in enumerate(c.get(meta, "offered_qos_profiles", at, list) or []):
                _check_qos(c, profile, f"{at}.offered_qos_profiles[{j}]")
        elif version >= 4:
            try:
                parse_profiles(c.get(meta, "offered_qos_profiles", at, str))
            except ValueError as exc:
                c.problems.append(f"{at}.offered_qos_profiles: {exc}")
    paths = c.get(info, "relative_file_paths", where, list) or []
    for i, p in enumerate(paths):
        if not isinstance(p, str):
            c.problems.append(f"{where}.relative_file_paths[{i}]: must be a string")
    if version >= 3:
        c.get(info, "compression_format", where, str)
        c.get(info, "compression_mode", where, str)
    if version >= 5:
        files = c.get(info, "files", where, list) or []
        file_total = 0
        for i, entry in enumerate(files):
            at = f"{where}.files[{i}]"
            c.get(entry, "path", at, str)
            c.nested_int(entry, "starting_time", "nanoseconds_since_epoch", at)
            c.nested_int(entry, "duration", "nanoseconds", at)
            file_total += c.get(entry, "message_count", at, int) or 0
        if [f.get("path") for f in files if isinstance(f, Mapping)] != paths:
            c.problems.append(f"{where}.files: paths differ from relative_file_paths")
        if total is not None and file_total != total:
            c.problems.append(f"{where}.files: message counts add up to {file_total}, not message_count {total}")
    if version >= 6:
        custom = c.get(info, "custom_data", where)
        if custom is not None and not (isinstance(custom, Mapping) and all(
                isinstance(k, str) and isinstance(v, str) for k, v in custom.items())):
            c.problems.append(f"{where}.custom_data: must be null or a mapping of strings to strings")
    if version >= 8:
        c.get(info, "ros_distro", where, str)
    if total is not None and topic_total != total:
        c.problems.append(f"{where}.topics_with_message_count: counts add up to {topic_total}, "
                          f"not message_count {total}")
    return c.problems
