"""Recovering a damaged bag or one whose recording was killed, and rebuilding metadata.yaml (``ros2 bag reindex``).

A recorder killed without closing leaves ``<bag>_<n>.mcap`` files without summary and footer, and no
metadata.yaml; a damaged disk or copy leaves chunks whose CRC fails, a broken summary, a broken
metadata.yaml. :func:`recover` checks every file record by record (:func:`grstab.bag.scan.scan_file`:
chunk CRCs, data-section and summary CRCs, message indexes). A file that is intact is kept as it is.
Any other file is rewritten from everything intact in it: every chunk whose CRC checks out (found
through the framing, or by searching for the next valid chunk past a damaged stretch), with the
schemas and channels from the data section and from the summary when its CRC checks out; the
original is kept as ``<file>.damaged`` (or ``<file>.unfinished`` when it had no footer). Each
:class:`FileRecovery` says how many messages were salvaged, how many were lost (when a trusted count
of the original exists: its summary's statistics, or metadata.yaml) and which log-time ranges. Finally
metadata.yaml is rebuilt from the files' summaries.
"""
from __future__ import annotations

import contextlib
import dataclasses
import errno
import os
import pathlib

from mcap.records import Message
from mcap.writer import CompressionType, Writer

from . import metadata
from .check import check
from .errors import BagError
from .qos import parse_profiles
from .reader import McapSource, bag_files
from .scan import Damage, FileScan, record_at, stored_metadata, with_bytes
from .writer import DEFAULT_CHUNK_SIZE, LIBRARY, PROFILE

UNFINISHED_SUFFIX = ".unfinished"
DAMAGED_SUFFIX = ".damaged"


@dataclasses.dataclass(frozen=True)
class FileRecovery:
    """What :func:`recover` did with one file."""

    path: pathlib.Path
    rewritten: bool
    """True when the file was unfinished or damaged and has been rebuilt (the original kept beside it)."""
    message_count: int
    """Messages in the file now."""
    dropped_bytes: int
    """Bytes at the end of an unfinished file that held no complete record (0 for a finished file)."""
    original_count: int | None = None
    """Messages the file held when written, when a trusted source says (summary statistics, metadata.yaml)."""
    lost: tuple[Damage, ...] = ()
    """What was damaged, with the lost log-time ranges where known."""
    kept: pathlib.Path | None = None
    """Where the original was kept."""
    lost_after_ns: int | None = None
    """An unfinished file: the log time of the last salvaged message (later ones were in the lost tail)."""

    @property
    def lost_count(self) -> int | None:
        """original_count - message_count (None when the original count is not known)."""
        if self.original_count is None or self.original_count < self.message_count:
            return None
        return self.original_count - self.message_count

    def describe(self) -> str:
        if not self.rewritten:
            return f"{self.path}: {self.message_count} messages (complete): every CRC checks out, kept as it is"
        lost = self.lost_count
        text = f"{self.path}: rebuilt, {self.message_count} messages salvaged"
        if lost is not None:
            text += f", {lost} lost"
        elif self.lost or self.dropped_bytes:
            text += ", an unknown number lost"
        stretches = [d for d in self.lost if d.what in ("chunk", "data")]
        ranges = [d.times() for d in stretches if d.times()]
        if ranges and lost != 0:  # (a damaged stretch may have held message indexes only)
            text += "; lost " + ", ".join(ranges)
        if len(stretches) > len(ranges) and lost != 0:
            text += f"; {len(stretches) - len(ranges)} damaged stretch(es) of unknown log time"
        others = sorted({d.what for d in self.lost} - {"chunk", "data", "data section"})
        if others:
            text += f"; also damaged, and rebuilt: {', '.join(others)}"
        if self.dropped_bytes:
            text += f"; {self.dropped_bytes} unreadable bytes at the end dropped"
            if self.lost_after_ns is not None:
                text += f" (messages after log time {self.lost_after_ns / 1e9:.3f} s)"
        return text + (f"; original kept as {self.kept.name}" if self.kept else "")


def recover(path: str | os.PathLike) -> list[FileRecovery]:
    """Make every file of a bag directory (or one .mcap file) readable, salvaging every intact chunk,
    then rewrite metadata.yaml (for a single file: when its directory is a bag that lists it)."""
    path = pathlib.Path(path)
    if path.is_file():
        bag_dir, files, scans = path.parent, [path], check(path).files
        try:  # the count metadata.yaml of the file's bag gives it, if any
            expected = {pathlib.PurePath(f["path"]).name: f["message_count"]
                        for f in metadata.read(bag_dir).get("files") or []}
        except BagError:
            expected = {}
    elif path.is_dir():
        bag_dir, files = path, bag_files(path)
        if not files:
            raise BagError(f"{path} holds no .mcap files: nothing to recover")
        found = check(path)
        scans, expected = found.files, found.expected_counts
    else:
        raise BagError(f"{path} does not exist")
    report = []
    for scan in scans:
        if scan.intact:
            report.append(FileRecovery(scan.path, False, scan.salvaged_count, 0, scan.original_count))
        else:
            report.append(_rebuild(scan, expected.get(scan.path.name)))
    if path.is_dir():
        metadata.write(bag_dir, reindex(files))
    elif (bag_dir / metadata.FILE_NAME).exists() and path in bag_files(bag_dir):
        try:
            metadata.write(bag_dir, reindex(bag_files(bag_dir)))
        except BagError as exc:
            raise BagError(f"{path} is recovered, but metadata.yaml of {bag_dir} cannot be rebuilt ({exc}); "
                           f"`grstab bag recover {bag_dir}` recovers the whole bag") from None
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
            custom_data = metadata.custom_data_of(source.stored_metadata()) or custom_data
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


def _rebuild(scan: FileScan, expected_count: int | None) -> FileRecovery:
    """Rewrite a damaged or unfinished file from its intact records; the original is kept beside it."""
    path = scan.path
    kept = path.with_name(path.name + (DAMAGED_SUFFIX if scan.finished else UNFINISHED_SUFFIX))
    tmp = path.with_name(path.name + ".recovering")
    for existing in (kept, tmp):
        if existing.exists():
            raise FileExistsError(errno.EEXIST, "refusing to overwrite an earlier recovery's file", str(existing))
    try:
        with open(tmp, "xb") as out:
            count, last_ns = with_bytes(path, lambda data: _write_salvaged(scan, data, out))
            out.flush()
            os.fsync(out.fileno())
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    os.replace(path, kept)
    os.replace(tmp, path)
    original = scan.original_count if scan.original_count is not None else expected_count
    return FileRecovery(path, True, count, scan.tail_bytes, original, tuple(scan.damage), kept,
                        last_ns if scan.tail_bytes else None)


def _write_salvaged(scan: FileScan, data, out) -> tuple[int, int | None]:
    """Write a finished MCAP file of every salvageable record of ``scan`` to ``out``: (messages, last log time)."""
    header = scan.header
    writer = Writer(out, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD, enable_crcs=True,
                    enable_data_crcs=True)
    writer.start(profile=PROFILE, library=header.library if header is not None else LIBRARY)
    if header is not None and header.profile != PROFILE:
        raise BagError(f"{scan.path} is an MCAP file of profile {header.profile!r}, not a ROS 2 bag")
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}  # old id -> new id (one channel per topic: the first one known)
    by_topic: dict[str, tuple[int, str]] = {}  # topic -> (new id, type name)
    topics: dict[str, metadata.TopicInfo] = {}
    for old_id in sorted(scan.known_channels()):
        channel = scan.channels[old_id]
        schema = scan.schemas[channel.schema_id]
        if channel.topic in by_topic:
            if by_topic[channel.topic][1] == schema.name:
                channel_ids[old_id] = by_topic[channel.topic][0]
            continue  # a second channel of another type on the same topic: its messages are not kept
        try:
            qos = parse_profiles(channel.metadata.get("offered_qos_profiles"))
        except ValueError:
            continue  # a damaged channel record (from an unverified place): not kept
        if channel.schema_id not in schema_ids:
            schema_ids[channel.schema_id] = writer.register_schema(schema.name, schema.encoding, schema.data)
        new_id = writer.register_channel(channel.topic, channel.message_encoding, schema_ids[channel.schema_id],
                                         channel.metadata)
        channel_ids[old_id] = new_id
        by_topic[channel.topic] = (new_id, schema.name)
        topics[channel.topic] = metadata.TopicInfo(channel.topic, schema.name, qos,
                                                   channel.metadata.get("topic_type_hash", ""),
                                                   channel.message_encoding)
    counts = {name: 0 for name in topics}
    names = {new_id: topic for topic, (new_id, _) in by_topic.items()}
    info = metadata.FileInfo(scan.path.name)
    stored_custom = None
    pieces = [(c.offset, c) for c in scan.chunks if c.intact] + [(o, None) for o in scan.top_level_messages]
    for offset, chunk in sorted(pieces, key=lambda p: p[0]):
        for record in scan.chunk_records(chunk, data) if chunk else [record_at(data, offset)]:
            if isinstance(record, Message) and record.channel_id in channel_ids:
                new_id = channel_ids[record.channel_id]
                writer.add_message(new_id, record.log_time, record.data, record.publish_time, record.sequence)
                counts[names[new_id]] += 1
                info.add(record.log_time)
    for record in scan.metadata:
        stored_custom = metadata.custom_data_of(stored_metadata(record)) or stored_custom
    described = [dataclasses.replace(t, message_count=counts[name]) for name, t in topics.items()]
    writer.add_metadata("rosbag2", {"serialized_metadata": metadata.dumps(
        metadata.build(described, [info], stored_custom), wrap=False)})
    writer.finish()
    return info.message_count, (info.end_ns if info.message_count else None)
