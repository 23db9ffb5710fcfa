"""Writing rosbag2-layout MCAP bags (no rclpy needed: messages are CDR bytes as received).

A bag is a directory ``<name>/`` holding ``<name>_0.mcap``, ``<name>_1.mcap``, ... and, once
closed, ``metadata.yaml`` (see :mod:`grstab.bag.metadata`). Each MCAP file follows what rosbag2's MCAP
storage plugin writes: profile ``ros2``; one ``ros2msg`` schema per type with the full dependency
text (:mod:`grstab.bag.schemas`); one ``cdr`` channel per topic whose metadata holds
``offered_qos_profiles`` (YAML string) and ``topic_type_hash`` (RIHS01); chunked, compressed
(zstd by default) chunks with CRCs and message indexes; a data-section CRC; a summary (schemas,
channels, statistics, chunk and metadata indexes) with its CRC; and a ``rosbag2`` metadata record
whose ``serialized_metadata`` is the bag's metadata at the time the file was closed.

Crash safety: a chunk is written out (and the file flushed to the OS) when it reaches
``chunk_size`` bytes or when its oldest message is ``flush_interval_s`` old (checked on every write
and by :meth:`BagWriter.flush_if_due`, which a recorder calls from a timer). A process killed
without closing the bag loses only the open chunk; :func:`grstab.bag.recover.recover` makes the rest
readable again.
"""
from __future__ import annotations

import contextlib
import errno
import importlib.metadata
import os
import pathlib
import struct
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer
from mcap_ros2._dynamic import serialize_dynamic

from . import metadata
from .errors import BagError
from .qos import QosProfile, dump_profiles
from .schemas import MessageDefinition, message_definition

PROFILE = "ros2"
LIBRARY = f"grstab-bag {importlib.metadata.version('grstab')}; {LIBRARY_IDENTIFIER}"
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 768 * 1024
"""Bytes of (uncompressed) records per chunk: the MCAP C++ writer's default, which rosbag2 uses."""
DEFAULT_FLUSH_INTERVAL_S = 2.0
"""A chunk whose oldest message is this old (log time) is written out even when not full. It bounds
what a killed recorder loses, and it sets how many chunks a long recording has: the writer keeps
an index entry of about 0.7 KiB per chunk in memory until the file is closed (0.021 MiB per minute
at 2 s; ``bench/recorder_index_memory.py``). At the 1 kHz topic mix a 2 s chunk holds about 0.5 MB,
near :data:`DEFAULT_CHUNK_SIZE`."""
MESSAGE_OVERHEAD = 31 + 16
"""Bytes a message adds besides its payload: its Message record's fields (opcode, length, channel,
sequence, two times) and its entry in the chunk's message index."""


def _to_os_error(exc: OSError, action: str, path: pathlib.Path) -> OSError:
    """The same OS error, saying what was being done and to which file."""
    return OSError(exc.errno, f"cannot {action}: {exc.strerror or exc}", str(path))


def _mcap_file_name(bag_dir: pathlib.Path, index: int) -> str:
    return f"{bag_dir.name}_{index}.mcap"


class _Fields:
    """A message as the CDR encoder reads it: field by name (key or attribute), arrays as lists.

    Generated ROS messages hold numpy or ``array.array`` arrays, which the encoder does not take; a
    missing field is an error (the encoder itself would silently write a default).
    """

    __slots__ = ("_message",)

    def __init__(self, message: Any) -> None:
        self._message = message

    def __getitem__(self, name: str) -> Any:
        message = self._message
        if isinstance(message, Mapping) and name in message:
            return _encodable(message[name])
        if not isinstance(message, Mapping) and hasattr(message, name):
            return _encodable(getattr(message, name))
        raise BagError(f"the message ({type(message).__name__}) has no field {name!r}")


def _encodable(value: Any) -> Any:
    if value is None or isinstance(value, (str, bytes, bool, int, float)):
        return value
    if hasattr(value, "tolist"):  # numpy arrays and scalars, array.array
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_encodable(v) for v in value]
    return _Fields(value)


class _McapFile:
    """One open ``<bag>_<n>.mcap`` of a bag being written."""

    def __init__(self, path: pathlib.Path, compression: CompressionType, chunk_size: int) -> None:
        self.path = path
        self.info = metadata.FileInfo(path.name)
        self.channel_ids: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self.chunk_start_ns: int | None = None
        """Log time of the oldest message in the chunk being built (None: no message in it)."""
        self._pending_bytes = 0
        self._stream = open(path, "xb")
        self._mcap = Writer(self._stream, chunk_size=chunk_size, compression=compression, enable_crcs=True,
                           enable_data_crcs=True)
        self._mcap.start(profile=PROFILE, library=LIBRARY)

    @property
    def size(self) -> int:
        """Bytes written so far plus the uncompressed bytes of the open chunk (an upper bound)."""
        return self._stream.tell() + self._pending_bytes

    def add_channel(self, topic: metadata.TopicInfo, definition: MessageDefinition) -> None:
        schema_id = self._schema_ids.get(definition.type_name)
        if schema_id is None:
            schema_id = self._mcap.register_schema(definition.type_name, definition.encoding,
                                                   definition.text.encode("utf-8"))
            self._schema_ids[definition.type_name] = schema_id
        self.channel_ids[topic.name] = self._mcap.register_channel(
            topic.name, topic.serialization_format, schema_id,
            {"offered_qos_profiles": dump_profiles(topic.offered_qos_profiles),
             "topic_type_hash": topic.type_description_hash})

    def add(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int, sequence: int) -> None:
        written = self._stream.tell()
        self._mcap.add_message(self.channel_ids[topic], log_time_ns, data, publish_time_ns, sequence)
        self.info.add(log_time_ns)
        if self._stream.tell() != written:  # the chunk filled up and went out, this message with it
            self.chunk_start_ns, self._pending_bytes = None, 0
        else:
            self.chunk_start_ns = log_time_ns if self.chunk_start_ns is None else self.chunk_start_ns
            self._pending_bytes += len(data) + MESSAGE_OVERHEAD

    def flush(self) -> None:
        """Write the open chunk (if it has messages) and hand everything to the OS."""
        self._mcap.flush()
        self.chunk_start_ns, self._pending_bytes = None, 0

    def finish(self, serialized_metadata: str) -> None:
        """Close the file properly: last chunk, ``rosbag2`` metadata record, summary, footer, fsync."""
        self._mcap.flush()
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata})
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()

    def abandon(self) -> None:
        """Close the file descriptor without writing anything more (after an I/O error)."""
        with contextlib.suppress(OSError):
            self._stream.close()


class BagWriter:
    """Writes one bag directory; use as a context manager or call :meth:`close`.

    ``path`` must not exist (the writer never overwrites). ``compression``: "zstd", "lz4" or
    "none" (per chunk). ``max_file_size`` (bytes) and ``max_file_duration_s`` (log time) start a new
    ``<bag>_<n>.mcap`` before the message that would exceed them (0: never). The size is that of the
    data written plus the open chunk uncompressed; the summary written when a file is closed (schemas,
    channels, indexes, the rosbag2 metadata record) comes on top of it. OS errors (disk full, permissions) are raised as OSError naming the file;
    after one, the writer refuses further use and whatever was flushed before can be recovered.
    """

    def __init__(self, path: str | os.PathLike, *, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S, max_file_size: int = 0,
                 max_file_duration_s: float = 0.0, custom_data: Mapping[str, str] | None = None) -> None:
        if compression not in COMPRESSION:
            raise BagError(f"compression must be one of {', '.join(COMPRESSION)}, not {compression!r}")
        if not chunk_size > 0:
            raise BagError(f"chunk_size must be > 0 bytes, not {chunk_size}")
        if not flush_interval_s > 0:
            raise BagError(f"flush_interval_s must be > 0, not {flush_interval_s}")
        if max_file_size < 0 or max_file_duration_s < 0:
            raise BagError("max_file_size and max_file_duration_s must be >= 0 (0: no split)")
        if custom_data and not all(isinstance(k, str) and isinstance(v, str) for k, v in custom_data.items()):
            raise BagError("custom_data must map strings to strings")
        self.path = pathlib.Path(path)
        self._compression = COMPRESSION[compression]
        self._chunk_size = int(chunk_size)
        self.flush_interval_ns = int(flush_interval_s * 1e9)
        self._max_file_size = int(max_file_size)
        self._max_file_duration_ns = int(max_file_duration_s * 1e9)
        self._custom_data = dict(custom_data or {})
        self._topics: dict[str, metadata.TopicInfo] = {}
        self._definitions: dict[str, MessageDefinition] = {}
        self._encoders: dict[str, Callable[[Any], bytes]] = {}
        self._counts: dict[str, int] = {}
        self._files: list[metadata.FileInfo] = []
        self._closed = False
        self._failure: str | None = None
        if self.path.exists() or self.path.is_symlink():
            raise FileExistsError(errno.EEXIST, "refusing to overwrite an existing bag", str(self.path))
        try:
            self.path.mkdir(parents=True)
        except FileExistsError:
            raise FileExistsError(errno.EEXIST, "refusing to overwrite an existing bag", str(self.path)) from None
        except OSError as exc:
            raise _to_os_error(exc, "create the bag directory", self.path) from exc
        self._file = self._open_file()

    # --- topics and messages --------------------------------------------------------------------

    @property
    def topics(self) -> dict[str, metadata.TopicInfo]:
        """The topics added so far, with their message counts."""
        return {name: self._with_count(t) for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(self._counts.values())

    @property
    def files(self) -> list[pathlib.Path]:
        """The MCAP files of the bag so far (the last one is open until :meth:`close`)."""
        return [self.path / f.path for f in self._files]

    def add_topic(self, name: str, type_name: str, *, offered_qos_profiles: Iterable[QosProfile] = (),
                  definition: MessageDefinition | None = None) -> metadata.TopicInfo:
        """Add a topic; ``definition`` defaults to the installed interface of ``type_name``."""
        self._check_usable()
        if not name.startswith("/") or name in self._topics:
            raise BagError(f"topic {name!r} is {'already in the bag' if name in self._topics else 'not absolute'}")
        definition = definition or message_definition(type_name)
        topic = metadata.TopicInfo(name, definition.type_name, tuple(offered_qos_profiles), definition.type_hash)
        with self._io("write"):
            self._file.add_channel(topic, definition)
        self._topics[name], self._definitions[name], self._counts[name] = topic, definition, 0
        return topic

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized (CDR) message logged at ``log_time_ns``."""
        self._check_usable()
        if topic not in self._topics:
            raise BagError(f"topic {topic!r} was not added to the bag")
        if log_time_ns < 0:
            raise BagError(f"log time must be >= 0 ns, not {log_time_ns}")
        if self._should_split(log_time_ns):
            self._split()
        with self._io("write"):
            self._file.add(topic, bytes(data), log_time_ns,
                           log_time_ns if publish_time_ns is None else publish_time_ns, sequence)
            self._counts[topic] += 1
            self._flush_if_due(log_time_ns)

    def write_message(self, topic: str, message: Any, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Serialize ``message`` with the topic's schema and append it (see :meth:`write`).

        ``message`` is anything with the .msg field names as keys or attributes: a dict, a message
        decoded by :class:`~grstab.bag.BagReader`, or a generated ROS message. The CDR encoder is
        mcap_ros2's, built from the schema text stored for the topic.
        """
        if topic not in self._topics:
            raise BagError(f"topic {topic!r} was not added to the bag")
        encode = self._encoders.get(topic)
        if encode is None:
            definition = self._definitions[topic]
            encode = serialize_dynamic(definition.type_name, definition.text)[definition.type_name]
            self._encoders[topic] = encode
        try:
            data = encode(_Fields(message))
        except (AttributeError, KeyError, TypeError, ValueError, struct.error) as exc:
            raise BagError(f"cannot serialize a message for {topic} as {self._topics[topic].type}: {exc}") from None
        self.write(topic, data, log_time_ns, publish_time_ns)

    def flush_if_due(self, now_ns: int) -> bool:
        """Write the open chunk out if its oldest message is ``flush_interval_s`` older than ``now_ns``."""
        self._check_usable()
        with self._io("write"):
            return self._flush_if_due(now_ns)

    def flush(self) -> None:
        """Write the open chunk out now."""
        self._check_usable()
        with self._io("write"):
            self._file.flush()

    def close(self) -> pathlib.Path:
        """Finish the last file and write metadata.yaml (returns its path). Closing twice is a no-op."""
        if self._closed:
            return self.path / metadata.FILE_NAME
        if self._failure:
            self._closed = True
            self._file.abandon()
            raise BagError(f"{self.path} was not finalised after an I/O error ({self._failure}); "
                           f"`python -m grstab.bag recover {self.path}` restores the data flushed before it")
        with self._io("finish"):
            self._file.finish(self._serialized_metadata())
        self._closed = True
        return metadata.write(self.path, self._metadata())

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is None:
            self.close()
        else:  # the error in flight is the one to see; still finalise what can be
            with contextlib.suppress(BagError, OSError):
                self.close()

    # --- internals ------------------------------------------------------------------------------

    def _with_count(self, topic: metadata.TopicInfo) -> metadata.TopicInfo:
        return metadata.TopicInfo(topic.name, topic.type, topic.offered_qos_profiles, topic.type_description_hash,
                                  topic.serialization_format, self._counts[topic.name])

    def _metadata(self) -> dict:
        return metadata.build([self._with_count(t) for t in self._topics.values()], self._files, self._custom_data)

    def _serialized_metadata(self) -> str:
        return metadata.dumps(self._metadata(), wrap=False)

    def _check_usable(self) -> None:
        if self._closed:
            raise BagError(f"the bag writer of {self.path} is closed")
        if self._failure:
            raise BagError(f"the bag writer of {self.path} stopped after an I/O error ({self._failure})")

    @contextlib.contextmanager
    def _io(self, action: str) -> Iterator[None]:
        """Turn an OSError into one naming the file, and stop the writer."""
        try:
            yield
        except OSError as exc:
            self._failure = f"{exc.strerror or exc}"
            self._file.abandon()
            raise _to_os_error(exc, f"{action} bag file", self._file.path) from exc

    def _open_file(self) -> _McapFile:
        path = self.path / _mcap_file_name(self.path, len(self._files))
        try:
            new = _McapFile(path, self._compression, self._chunk_size)
        except OSError as exc:
            self._failure = f"{exc.strerror or exc}"
            raise _to_os_error(exc, "create bag file", path) from exc
        self._files.append(new.info)
        return new

    def _should_split(self, log_time_ns: int) -> bool:
        current = self._file.info
        if not current.message_count:
            return False
        return bool((self._max_file_size and self._file.size >= self._max_file_size) or (
            self._max_file_duration_ns and log_time_ns - current.start_ns >= self._max_file_duration_ns))

    def _split(self) -> None:
        with self._io("finish"):
            self._file.finish(self._serialized_metadata())
        self._file = self._open_file()
        with self._io("write"):
            for name, topic in self._topics.items():
                self._file.add_channel(topic, self._definitions[name])

    def _flush_if_due(self, now_ns: int) -> bool:
        start = self._file.chunk_start_ns
        if start is None or now_ns - start < self.flush_interval_ns:
            return False
        self._file.flush()
        return True
