"""Recovering a bag whose recording was killed, and rebuilding metadata.yaml (``ros2 bag reindex``).

A recorder killed without closing leaves ``<bag>_<n>.mcap`` files without summary and footer, and no
metadata.yaml. :func:`recover` reads each unfinished file front to back with MCAP's non-indexed
stream reader, keeps every record up to the last complete chunk (each chunk's CRC is checked), and
writes them to a new, properly finished file under the original name; the original is kept as
``<file>.unfinished`` (its unreadable tail is lost, nothing else). Finished files are kept as they
are. Finally metadata.yaml is (re)built from the files' summaries.
"""
from __future__ import annotations

import contextlib
import dataclasses
import errno
import os
import pathlib
import re

from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from . import metadata
from .errors import BagError
from .qos import parse_profiles
from .reader import McapSource
from .writer import DEFAULT_CHUNK_SIZE

UNFINISHED_SUFFIX = ".unfinished"


@dataclasses.dataclass(frozen=True)
class FileRecovery:
    """What :func:`recover` did with one file."""

    path: pathlib.Path
    rewritten: bool
    """True when the file was unfinished and has been rebuilt (the original kept as .unfinished)."""
    message_count: int
    dropped_bytes: int
    """Bytes at the end of an unfinished file that held no complete record (0 for a finished file)."""


def bag_files(bag_dir: pathlib.Path) -> list[pathlib.Path]:
    """The ``<bag>_<n>.mcap`` files of a bag directory, in split order."""
    pattern = re.compile(rf"^{re.escape(bag_dir.name)}_(\d+)\.mcap$")
    numbered = [(int(m.group(1)), p) for p in bag_dir.iterdir() if (m := pattern.match(p.name))]
    return [p for _, p in sorted(numbered)]


def recover(bag_dir: str | os.PathLike) -> list[FileRecovery]:
    """Make every file of ``bag_dir`` readable through its summary, then rewrite metadata.yaml."""
    bag_dir = pathlib.Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f"{bag_dir} is not a bag directory")
    files = bag_files(bag_dir)
    if not files:
        raise BagError(f"{bag_dir} holds no {bag_dir.name}_<n>.mcap files")
    report = []
    for path in files:
        dropped = None
        try:
            McapSource(path).close()
        except BagError:
            dropped = _rebuild(path)
        source = McapSource(path)
        try:
            report.append(FileRecovery(path, dropped is not None, source.statistics.message_count, dropped or 0))
        finally:
            source.close()
    metadata.write(bag_dir, reindex(files))
    return report


def reindex(files: list[pathlib.Path]) -> dict:
    """The metadata.yaml mapping of a bag made of the finished ``files`` (``custom_data`` from the last
    file whose rosbag2 metadata record has some)."""
    topics: dict[str, metadata.TopicInfo] = {}
    infos = []
    custom_data = None
    for path in files:
        source = McapSource(path)
        try:
            stored = (source.stored_metadata() or {}).get("custom_data")
            if isinstance(stored, dict) and stored and all(
                    isinstance(k, str) and isinstance(v, str) for k, v in stored.items()):
                custom_data = stored
            stats = source.statistics
            infos.append(metadata.FileInfo(path.name, stats.message_count,
                                           stats.message_start_time if stats.message_count else metadata.NO_MESSAGES_START_NS,
                                           stats.message_end_time))
            for name, channel in source.channels.items():
                previous = topics.get(name)
                topics[name] = metadata.TopicInfo(
                    name, source.schema_of(name).name, parse_profiles(channel.metadata.get("offered_qos_profiles")),
                    channel.metadata.get("topic_type_hash", ""), channel.message_encoding,
                    source.count(name) + (previous.message_count if previous else 0))
        except ValueError as exc:
            raise BagError(f"{path}: {exc}") from None
        finally:
            source.close()
    return metadata.build(topics.values(), infos, custom_data)


def _rebuild(path: pathlib.Path) -> int:
    """Rewrite an unfinished MCAP file from its readable records; returns the bytes dropped at its end."""
    kept = path.with_name(path.name + UNFINISHED_SUFFIX)
    tmp = path.with_name(path.name + ".recovering")
    for existing in (kept, tmp):
        if existing.exists():
            raise FileExistsError(errno.EEXIST, "refusing to overwrite an earlier recovery's file", str(existing))
    size = path.stat().st_size
    try:
        with open(path, "rb") as src, open(tmp, "xb") as out:
            good_end = _copy_records(src, out, path)
            out.flush()
            os.fsync(out.fileno())
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    os.replace(path, kept)
    os.replace(tmp, path)
    return size - good_end


def _copy_records(src, out, path: pathlib.Path) -> int:
    """Copy header, schemas, channels and messages from ``src`` until the first unreadable record into
    a finished MCAP file written to ``out`` (with its ``rosbag2`` metadata record); returns the offset
    just after the last record read."""
    records = StreamReader(src, validate_crcs=True).records
    writer: Writer | None = None
    schemas: dict[int, tuple[int, str]] = {}  # old id -> (new id, type name)
    channels: dict[int, tuple[int, str]] = {}  # old id -> (new id, topic)
    topics: dict[str, metadata.TopicInfo] = {}
    counts: dict[str, int] = {}
    info = metadata.FileInfo(path.name)
    good_end = 0
    while True:
        try:
            record = next(records)
        except StopIteration:
            break
        except Exception:  # noqa: BLE001 - the unfinished tail ends in an arbitrary partial record
            break
        if isinstance(record, Header):
            if record.profile != "ros2":
                raise BagError(f"{path} is an MCAP file of profile {record.profile!r}, not a ROS 2 bag")
            writer = Writer(out, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD, enable_crcs=True)
            writer.start(profile=record.profile, library=record.library)
        elif writer is None:
            break
        elif isinstance(record, Schema):
            schemas[record.id] = (writer.register_schema(record.name, record.encoding, record.data), record.name)
        elif isinstance(record, Channel) and record.schema_id in schemas:
            schema_id, type_name = schemas[record.schema_id]
            try:
                qos = parse_profiles(record.metadata.get("offered_qos_profiles"))
            except ValueError as exc:
                raise BagError(f"{path}: topic {record.topic}: {exc}") from None
            channels[record.id] = (writer.register_channel(record.topic, record.message_encoding, schema_id,
                                                           record.metadata), record.topic)
            topics[record.topic] = metadata.TopicInfo(record.topic, type_name, qos,
                                                      record.metadata.get("topic_type_hash", ""),
                                                      record.message_encoding)
            counts.setdefault(record.topic, 0)
        elif isinstance(record, Message) and record.channel_id in channels:
            channel_id, topic = channels[record.channel_id]
            writer.add_message(channel_id, record.log_time, record.data, record.publish_time, record.sequence)
            counts[topic] += 1
            info.add(record.log_time)
        good_end = src.tell()
    if writer is None:
        raise BagError(f"{path} does not start with an MCAP header: nothing to recover")
    described = [dataclasses.replace(t, message_count=counts[name]) for name, t in topics.items()]
    writer.add_metadata("rosbag2", {"serialized_metadata": metadata.dumps(metadata.build(described, [info]),
                                                                          wrap=False)})
    writer.finish()
    return good_end
