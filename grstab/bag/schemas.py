"""ros2msg schemas with full dependency text, and type hashes, from the installed interfaces.

The text is built the way rosbag2's ``LocalMessageDefinitionSource`` builds it, so a bag written here
carries the same schema a ``ros2 bag record`` of the same type would: the top-level ``.msg`` file as
installed (``share/<pkg>/msg/<Type>.msg``, found through the ament index), then, for every
dependency in depth-first order (each level's dependencies sorted, each type once)::

    \\n================================================================================
    MSG: <pkg>/<Type>
    <the dependency's .msg text>

where ``<pkg>/<Type>`` is the name as the referring field spells it (``std_msgs/Header``), or with
the referring package prepended when the field names a type of its own package. The type hash is
the ``RIHS01_...`` string of the installed type description (``share/<pkg>/msg/<Type>.json``), the
same value rclpy reports as ``TopicEndpointInfo.topic_type_hash``.
"""
from __future__ import annotations

import functools
import json
import pathlib
import re
from dataclasses import dataclass

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from .errors import BagError

SCHEMA_ENCODING = "ros2msg"
DELIMITER = "=" * 80 + "\n"
MAX_DEPTH = 50
"""How deep dependencies may nest (rosbag2 uses the same limit)."""

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
})
# A field's type at the start of a line ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), as rosbag2 matches it.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")


@dataclass(frozen=True)
class MessageDefinition:
    """What a bag stores about a message type: its schema and its type hash."""

    type_name: str
    """``pkg/msg/Type``."""
    text: str
    """The ros2msg text with every dependency appended."""
    type_hash: str
    """``RIHS01_<sha256 hex>``, or "" when unknown."""
    encoding: str = SCHEMA_ENCODING


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, "msg", Type); BagError for anything else."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise BagError(f"invalid message type name {type_name!r} (expected pkg/msg/Type)")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def interface_file(type_name: str, suffix: str) -> pathlib.Path:
    """The installed ``share/<pkg>/<ns>/<Type><suffix>`` of a type, found through the ament index."""
    package, namespace, name = split_type_name(type_name)
    try:
        share = pathlib.Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise BagError(f"message package {package!r} of {type_name} is not installed "
                       f"(not in the ament index; is the workspace sourced?)") from None
    path = share / namespace / f"{name}{suffix}"
    if not path.is_file():
        raise BagError(f"no {suffix} file for {type_name}: {path} does not exist")
    return path


def msg_dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text, sorted, same-package ones made ``package/Type``."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def full_text(type_name: str) -> str:
    """The ros2msg schema of ``type_name`` with the full dependency text (see the module doc)."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message dependencies of {type_name} nest deeper than {MAX_DEPTH} levels")
        text = interface_file(name, ".msg").read_text(encoding="utf-8")
        result = text
        for dep in msg_dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(type_name, MAX_DEPTH)


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from its installed type description (.json)."""
    path = interface_file(type_name, ".json")
    package, namespace, name = split_type_name(type_name)
    canonical = f"{package}/{namespace}/{name}"
    try:
        hashes = json.loads(path.read_text(encoding="utf-8"))["type_hashes"]
        return next(h["hash_string"] for h in hashes if h["type_name"] == canonical)
    except (ValueError, KeyError, TypeError, StopIteration):
        raise BagError(f"{path} holds no type hash for {canonical}") from None


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> MessageDefinition:
    """Schema text and type hash of an installed message type (cached per process)."""
    package, namespace, name = split_type_name(type_name)
    canonical = f"{package}/{namespace}/{name}"
    return MessageDefinition(canonical, full_text(canonical), type_hash(canonical))
