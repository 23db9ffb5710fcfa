"""Checking an MCAP file record by record, and finding what of a damaged one is intact.

:func:`scan_file` walks a file front to back (the record framing of the MCAP specification: opcode,
length, content) and checks everything that can be checked: the magic, the header, every chunk's
CRC (decompressed with a bound on the size it may inflate to), the message indexes after each chunk
against the chunk's messages, the data-section CRC of the ``DataEnd`` record (when the writer stored
one), the summary CRC of the footer, and the summary's chunk indexes against the chunks found.
When the framing is broken (a damaged length, a hole), it searches forward for the next chunk whose
CRC is valid, so that one damaged byte costs one chunk, not the rest of the file. The result
(:class:`FileScan`) says which chunks are intact, which are lost with their log-time ranges and
message counts where these are known, and whether the summary can be trusted.

Used by :mod:`grstab.bag.check` (``grstab bag check``, ``grstab bag info``) and
:mod:`grstab.bag.recover`. Parsing uses the record classes of the ``mcap`` package (``Chunk.read``,
``Schema.read``, ...); the decompression is zstandard's and lz4's.
"""
from __future__ import annotations

import collections
import dataclasses
import io
import mmap
import pathlib
import struct
import zlib
from collections.abc import Iterator
from typing import Any

import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message,
                          MessageIndex, Metadata, MetadataIndex, Schema, Statistics, SummaryOffset)

from .. import yaml12
from .errors import BagError

MAGIC = b"\x89MCAP0\r\n"
RECORD_PREFIX = 9
"""Opcode (1 byte) and content length (8 bytes) in front of every record."""
FOOTER_RECORD = RECORD_PREFIX + 8 + 8 + 4
MAX_INFLATE = 1 << 30
"""A chunk that claims to decompress to more than this many bytes is treated as damaged."""
COMPRESSIONS = ("", "zstd", "lz4")
_MESSAGE_FIELDS = struct.Struct("<HIQQ")
"""A Message record's fields before its data: channel id, sequence, log time, publish time."""
_READERS = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read, Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.ATTACHMENT: Attachment.read, Opcode.ATTACHMENT_INDEX: AttachmentIndex.read,
    Opcode.STATISTICS: Statistics.read, Opcode.METADATA: Metadata.read, Opcode.METADATA_INDEX: MetadataIndex.read,
    Opcode.SUMMARY_OFFSET: SummaryOffset.read, Opcode.DATA_END: DataEnd.read,
}


_DATA_DAMAGE = ("chunk", "data", "record", "message index", "header", "magic")
"""Kinds of damage inside the data section (which the data-section CRC covers)."""
_SUMMARY_RECORDS = (Footer, Statistics, ChunkIndex, SummaryOffset, MetadataIndex, AttachmentIndex)


class _Bad(Exception):
    """A record that does not parse (internal)."""


class _Short(_Bad):
    """A record whose fields end before its length field says (internal): ``end`` where they end."""

    def __init__(self, end: int, record: Any) -> None:
        super().__init__("the record's length field disagrees with its fields")
        self.end, self.record = end, record


@dataclasses.dataclass
class ChunkScan:
    """One chunk found in the data section."""

    offset: int
    end: int
    """Offset just after the chunk record."""
    start_ns: int | None
    end_ns: int | None
    """Log-time range of its messages (from a trusted chunk index, else the chunk's own fields; None when
    those are implausible)."""
    intact: bool
    problem: str = ""
    message_count: int | None = None
    """Messages in the chunk: counted when intact; from the message indexes after it when damaged
    (None when those are damaged too)."""
    channel_counts: dict[int, int] = dataclasses.field(default_factory=dict)
    """Messages per channel id of an intact chunk."""


@dataclasses.dataclass
class Damage:
    """Something damaged in a file, in words (``what``: chunk, header, message index, data, summary, ...)."""

    what: str
    offset: int
    problem: str
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int | None = None

    between: bool = False
    """The times are not the stretch's own but those of the intact chunks around it (either may be None)."""

    def times(self) -> str:
        """The lost log times in words ("" when unknown)."""
        start = None if self.start_ns is None else f"{self.start_ns / 1e9:.3f}"
        end = None if self.end_ns is None else f"{self.end_ns / 1e9:.3f}"
        if not self.between:
            return f"log time {start}-{end} s" if start and end else ""
        if start and end:
            return f"log time between {start} and {end} s"
        return f"log time after {start} s" if start else f"log time before {end} s" if end else ""

    def describe(self) -> str:
        times = f", {self.times()}" if self.times() else ""
        count = f", {self.message_count} messages" if self.message_count is not None else ""
        return f"{self.what} at byte {self.offset}{times}{count}: {self.problem}"


@dataclasses.dataclass
class Summary:
    """A summary section whose CRC checked out (or that had none and parsed)."""

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    statistics: Statistics | None
    chunk_indexes: list[ChunkIndex]
    verified: bool
    """True when the footer's summary CRC was present and matched."""


@dataclasses.dataclass
class FileScan:
    """What :func:`scan_file` found in one file (see the module docstring)."""

    path: pathlib.Path
    size: int
    header: Header | None = None
    schemas: dict[int, Schema] = dataclasses.field(default_factory=dict)
    channels: dict[int, Channel] = dataclasses.field(default_factory=dict)
    chunks: list[ChunkScan] = dataclasses.field(default_factory=list)
    top_level_messages: dict[int, int] = dataclasses.field(default_factory=dict)
    """Offset -> channel id of the messages written outside chunks."""
    metadata: list[Metadata] = dataclasses.field(default_factory=list)
    damage: list[Damage] = dataclasses.field(default_factory=list)
    summary: Summary | None = None
    summary_state: str = "absent"
    """"ok" (CRC checked), "unverified" (no CRC stored), "absent" (no footer: unfinished) or "damaged: ..."."""
    data_crc: str = "absent"
    """"ok", "absent" (not stored, or no DataEnd) or "mismatch"."""
    data_end: int | None = None
    """Offset of the DataEnd record (None: not found)."""
    tail_bytes: int = 0
    """Bytes at the end of the data section that hold no complete record (an unfinished recording)."""
    salvaged_count: int = 0
    """Messages on known channels in intact chunks (and outside chunks)."""
    unknown_channel_count: int = 0
    """Messages in intact chunks whose channel (or its schema) is not known: they cannot be salvaged."""
    summary_start: int = 0
    """Where the footer says the summary starts (0: no usable footer)."""
    footer_at: int = 0
    """Offset of a footer record that parses (0: none)."""

    def known_channels(self) -> set[int]:
        """Ids of the channels whose record and schema are known."""
        return {cid for cid, c in self.channels.items() if c.schema_id in self.schemas}

    @property
    def finished(self) -> bool:
        return self.summary_state != "absent"

    @property
    def intact(self) -> bool:
        """Nothing damaged, finished, and the summary trustworthy."""
        return (not self.damage and self.summary_state in ("ok", "unverified") and not self.tail_bytes
                and not self.unknown_channel_count)

    @property
    def original_count(self) -> int | None:
        """How many messages the file held when written, when a trusted source says so: the summary's
        statistics, else the file's rosbag2 metadata record when the data-section CRC checked out."""
        if self.summary is not None and self.summary.statistics is not None:
            return self.summary.statistics.message_count
        if self.data_crc == "ok":
            for record in self.metadata:
                count = stored_file_count(record, self.path.name)
                if count is not None:
                    return count
        return None

    def chunk_records(self, chunk: ChunkScan, data: bytes | mmap.mmap) -> list[Any]:
        """The Schema, Channel and Message records of an intact chunk (``data``: the file's bytes)."""
        return [r for _, r in _chunk_records(_parse(data, chunk.offset, len(data), strict=False)[1])]


def stored_metadata(record: Metadata) -> dict[str, Any] | None:
    """The bag metadata a ``rosbag2`` metadata record stores (None when it is another record or unreadable)."""
    if record.name != "rosbag2" or "serialized_metadata" not in record.metadata:
        return None
    try:
        stored = yaml12.load(record.metadata["serialized_metadata"])
    except yaml.YAMLError:
        return None
    return stored if isinstance(stored, dict) else None


def stored_file_count(record: Metadata, file_name: str) -> int | None:
    """The message count a ``rosbag2`` metadata record gives for ``file_name`` (None when it has none)."""
    files = (stored_metadata(record) or {}).get("files")
    for entry in files if isinstance(files, list) else []:
        if isinstance(entry, dict) and entry.get("path") == file_name and isinstance(entry.get("message_count"), int):
            return entry["message_count"]
    return None


def record_at(data, offset: int) -> Any:
    """The record at ``offset`` of a file's bytes (BagError when it does not parse)."""
    try:
        return _parse(data, offset, len(data), strict=False)[1]
    except _Bad as exc:
        raise BagError(f"no record at byte {offset} ({exc})") from None


def open_bytes(path: pathlib.Path) -> tuple[Any, bytes | mmap.mmap]:
    """The file object and its bytes (memory-mapped; BagError when it cannot be opened)."""
    try:
        stream = open(path, "rb")
    except FileNotFoundError:
        raise BagError(f"bag file {path} does not exist") from None
    except IsADirectoryError:
        raise BagError(f"{path} is a directory, not an MCAP file") from None
    size = path.stat().st_size
    return stream, (mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) if size else b"")


def looks_like_mcap(data: bytes | mmap.mmap) -> bool:
    """The MCAP magic, or one damaged by at most two flipped bits, followed by a header record."""
    if len(data) < len(MAGIC) + RECORD_PREFIX:
        return bytes(data[:len(MAGIC)]) == MAGIC[:len(data)] and len(data) > 0
    flipped = sum(bin(a ^ b).count("1") for a, b in zip(data[:len(MAGIC)], MAGIC))
    return flipped == 0 or (flipped <= 2 and data[len(MAGIC)] == Opcode.HEADER)


def summary_problem(stream) -> str | None:
    """What is wrong with the summary of an open MCAP file whose footer parses: its offset or its CRC
    (None: fine, or no footer to judge by; the caller's reader then reports that)."""
    size = stream.seek(0, io.SEEK_END)
    footer_at = size - len(MAGIC) - FOOTER_RECORD
    if footer_at < len(MAGIC):
        return None
    stream.seek(footer_at)
    raw = stream.read(FOOTER_RECORD)
    opcode, length, summary_start, _, crc = struct.unpack("<BQQQI", raw)
    if opcode != Opcode.FOOTER or length != FOOTER_RECORD - RECORD_PREFIX:
        return None
    if summary_start and not len(MAGIC) < summary_start <= footer_at:
        return "the summary section is damaged (the footer's summary offset is out of range)"
    if summary_start and crc:
        stream.seek(summary_start)
        if zlib.crc32(stream.read(footer_at - summary_start) + raw[:-4]) != crc:
            return "the summary section is damaged (summary CRC mismatch)"
    stream.seek(0)
    return None


def scan_file(path: str | pathlib.Path, lenient: bool = False) -> FileScan:
    """Check every record of one MCAP file. A file that is not MCAP at all (no magic, no valid chunk) is a
    BagError, or with ``lenient`` (a file of a bag directory) a scan that finds nothing but that damage."""
    path = pathlib.Path(path)
    stream, data = open_bytes(path)
    try:
        try:
            return _scan(path, data)
        except BagError:
            if not lenient:
                raise
            scan = FileScan(path, len(data))
            scan.damage.append(Damage("file", 0, "not an MCAP file (no MCAP magic, no valid chunk)"))
            return scan
    finally:
        if isinstance(data, mmap.mmap):
            data.close()
        stream.close()


def with_bytes(path: pathlib.Path, use):
    """``use(data)`` with the file's bytes mapped."""
    stream, data = open_bytes(path)
    try:
        return use(data)
    finally:
        if isinstance(data, mmap.mmap):
            data.close()
        stream.close()


# --- parsing ------------------------------------------------------------------------------------

def _parse(data, offset: int, limit: int, strict: bool = True) -> tuple[int, Any]:
    """The record at ``offset`` (it must end by ``limit``): (end offset, record); _Bad when it does not parse."""
    if offset + RECORD_PREFIX > limit:
        raise _Bad("truncated record")
    opcode = data[offset]
    (length,) = struct.unpack_from("<Q", data, offset + 1)
    end = offset + RECORD_PREFIX + length
    if end > limit:
        raise _Bad(f"record of {length} bytes runs past the end")
    if opcode == Opcode.MESSAGE_INDEX and length >= 6:  # one per channel and chunk, long: read directly
        channel_id, entries = struct.unpack_from("<HI", data, offset + RECORD_PREFIX)
        if entries % 16 or 6 + entries > length:
            raise _Bad("a message index of a broken length")
        at = offset + RECORD_PREFIX + 6
        record = MessageIndex(channel_id=channel_id, records=list(struct.iter_unpack("<QQ", data[at:at + entries])))
        if strict and 6 + entries < length:
            raise _Short(at + entries, record)
        return end, record
    content = bytes(data[offset + RECORD_PREFIX:end])
    stream = io.BytesIO(content)
    try:
        if opcode == Opcode.MESSAGE:
            record = Message.read(ReadDataStream(stream), length)
        elif opcode in _READERS:
            record = _READERS[opcode](ReadDataStream(stream))
        else:
            return end, None  # unknown record types are skipped, as the specification says
    except Exception as exc:  # noqa: BLE001 - untrusted bytes fail in many ways
        raise _Bad(f"{type(exc).__name__}") from None
    if stream.tell() > length:
        raise _Bad("record fields run past its length")
    if strict and stream.tell() < length:  # the writers pad nothing: a length field grown by damage would skip records
        raise _Short(offset + RECORD_PREFIX + stream.tell(), record)
    return end, record


def _inflate(chunk: Chunk) -> bytes:
    """The chunk's records, decompressed and CRC-checked (_Bad otherwise)."""
    if chunk.compression not in COMPRESSIONS:
        raise _Bad(f"unknown compression {chunk.compression!r}")
    if chunk.uncompressed_size > MAX_INFLATE:
        raise _Bad(f"claims {chunk.uncompressed_size} uncompressed bytes")
    try:
        if chunk.compression == "zstd":
            import zstandard

            declared = zstandard.frame_content_size(chunk.data)
            if declared not in (-1, chunk.uncompressed_size):
                raise _Bad("compressed frame size disagrees with the chunk")
            if declared == -1 and chunk.uncompressed_size > 1024 * len(chunk.data) + (1 << 20):
                raise _Bad(f"claims {chunk.uncompressed_size} uncompressed bytes from {len(chunk.data)}")
            records = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame

            declared = lz4.frame.get_frame_info(chunk.data).get("content_size") or 0
            if declared not in (0, chunk.uncompressed_size):
                raise _Bad("compressed frame size disagrees with the chunk")
            records = lz4.frame.decompress(chunk.data)
        else:
            records = chunk.data
    except _Bad:
        raise
    except Exception as exc:  # noqa: BLE001 - damaged compressed data
        raise _Bad(f"does not decompress ({type(exc).__name__})") from None
    if len(records) != chunk.uncompressed_size:
        raise _Bad(f"decompresses to {len(records)} bytes, not {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(records) != chunk.uncompressed_crc:
        raise _Bad("CRC mismatch")
    return records


def _chunk_records(chunk: Chunk) -> Iterator[tuple[int, Any]]:
    """(offset in the decompressed records, record) of a chunk's Schema, Channel and Message records."""
    records = _inflate(chunk)
    offset, size = 0, len(records)
    while offset < size:
        if records[offset] == Opcode.MESSAGE and offset + RECORD_PREFIX + _MESSAGE_FIELDS.size <= size:
            # the bulk of a bag: the Message layout of the specification, read directly (Message.read is slow)
            (length,) = struct.unpack_from("<Q", records, offset + 1)
            end = offset + RECORD_PREFIX + length
            if length < _MESSAGE_FIELDS.size or end > size:
                raise _Bad("a message record runs past the end of its chunk")
            channel_id, sequence, log_time, publish_time = _MESSAGE_FIELDS.unpack_from(records, offset + RECORD_PREFIX)
            data = records[offset + RECORD_PREFIX + _MESSAGE_FIELDS.size:end]
            yield offset, Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                                  publish_time=publish_time, data=data)
            offset = end
            continue
        end, record = _parse(records, offset, len(records))
        if isinstance(record, (Schema, Channel, Message)):
            yield offset, record
        elif record is not None:
            raise _Bad(f"a {type(record).__name__} record inside a chunk")
        offset = end


def _plausible_chunk_at(data, offset: int, limit: int) -> tuple[int, Chunk] | None:
    """A chunk record at ``offset`` with consistent fields and a valid, non-zero CRC (resynchronisation)."""
    if data[offset] != Opcode.CHUNK or offset + RECORD_PREFIX + 40 > limit:
        return None
    (length,) = struct.unpack_from("<Q", data, offset + 1)
    if offset + RECORD_PREFIX + length > limit:
        return None
    (compression_length,) = struct.unpack_from("<I", data, offset + RECORD_PREFIX + 28)
    if compression_length > 4:
        return None
    at = offset + RECORD_PREFIX + 32 + compression_length
    if at + 8 > limit:
        return None
    (records_length,) = struct.unpack_from("<Q", data, at)
    if 32 + compression_length + 8 + records_length != length:
        return None
    try:
        end, chunk = _parse(data, offset, limit)
        if not chunk.uncompressed_crc:
            return None
        list(_chunk_records(chunk))
    except _Bad:
        return None
    return end, chunk


def _intact(chunk: Chunk) -> bool:
    try:
        list(_chunk_records(chunk))
    except _Bad:
        return False
    return True


_KNOWN_OPCODES = frozenset(int(o) for o in Opcode)


def _known_record_at(data, offset: int, limit: int, summary_start: int) -> bool:
    """Whether a record of a known type that fits starts at ``offset`` (or the data section ends there):
    records of unknown types are skipped only then, so that damage to an opcode does not skip data."""
    if offset in (limit, summary_start):
        return True
    if offset + RECORD_PREFIX > limit or data[offset] not in _KNOWN_OPCODES:
        return False
    (length,) = struct.unpack_from("<Q", data, offset + 1)
    return offset + RECORD_PREFIX + length <= limit


def _resync(data, offset: int, limit: int) -> tuple[int, int, Chunk] | None:
    """The next CRC-valid chunk at or after ``offset``: (its offset, its end, the chunk)."""
    opcode = bytes([Opcode.CHUNK])
    while True:
        offset = data.find(opcode, offset, limit)
        if offset < 0:
            return None
        found = _plausible_chunk_at(data, offset, limit)
        if found is not None:
            return offset, found[0], found[1]
        offset += 1


# --- the scan -----------------------------------------------------------------------------------

def _scan(path: pathlib.Path, data) -> FileScan:
    scan = FileScan(path, len(data))
    if not looks_like_mcap(data) and _resync(data, len(MAGIC), len(data)) is None:
        raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
    if bytes(data[:len(MAGIC)]) != MAGIC:
        scan.damage.append(Damage("magic", 0, "damaged MCAP magic"))
    _read_summary(scan, data)
    limit = scan.footer_at or len(data)
    _walk(scan, data, limit)
    if scan.header is not None and scan.header.profile != "ros2" and scan.data_crc == "mismatch":
        # no CRC covers the header alone: with the data-section CRC failing, a foreign profile is damage
        scan.damage.append(Damage("header", len(MAGIC), f"profile {scan.header.profile!r} instead of 'ros2'"))
        scan.header = dataclasses.replace(scan.header, profile="ros2")
    if scan.data_crc == "mismatch" and any(d.what in _DATA_DAMAGE for d in scan.damage):
        scan.damage = [d for d in scan.damage if d.what != "data section"]  # the CRC only confirms what was found
    if scan.summary_state.startswith("damaged"):
        scan.damage.append(Damage("summary", scan.summary_start or scan.footer_at,
                                  scan.summary_state.split(": ", 1)[1]))
    _bound(scan)
    _count(scan)
    return scan


def _bound(scan: FileScan) -> None:
    """Damaged stretches of unknown times get the times of the intact chunks around them."""
    intact = [c for c in scan.chunks if c.intact and c.start_ns is not None]
    for damage in scan.damage:
        if damage.what in ("chunk", "data") and (damage.start_ns is None or damage.end_ns is None):
            before = [c.end_ns for c in intact if c.offset < damage.offset]
            after = [c.start_ns for c in intact if c.offset > damage.offset]
            damage.start_ns = max(before) if before else None
            damage.end_ns = min(after) if after else None
            damage.between = True


def _read_summary(scan: FileScan, data) -> None:
    """Footer, summary CRC and summary records (the summary is trusted only when its CRC matches)."""
    size = len(data)
    footer_at = size - len(MAGIC) - FOOTER_RECORD
    if footer_at < len(MAGIC) or data[footer_at] != Opcode.FOOTER:
        return
    tail_magic = bytes(data[size - len(MAGIC):]) == MAGIC
    try:
        end, footer = _parse(data, footer_at, size - len(MAGIC))
    except _Bad:
        return
    if not isinstance(footer, Footer) or end != size - len(MAGIC):
        return
    scan.footer_at = footer_at
    if not tail_magic:
        scan.damage.append(Damage("footer", footer_at, "damaged closing magic"))
    if footer.summary_start == 0:
        scan.summary_state = "damaged: the footer points to no summary"
        return
    if not len(MAGIC) < footer.summary_start <= footer_at:
        scan.summary_state = "damaged: the footer's summary offset is out of range"
        return
    scan.summary_start = footer.summary_start
    if footer.summary_crc and zlib.crc32(data[footer.summary_start:size - len(MAGIC) - 4]) != footer.summary_crc:
        scan.summary_state = "damaged: summary CRC mismatch"
        return
    summary = Summary({}, {}, None, [], verified=bool(footer.summary_crc))
    offset = footer.summary_start
    try:
        while offset < footer_at:
            offset, record = _parse(data, offset, footer_at)
            if isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, Statistics):
                summary.statistics = record
            elif isinstance(record, ChunkIndex):
                summary.chunk_indexes.append(record)
    except _Bad as exc:
        scan.summary_state = f"damaged: a summary record does not parse ({exc})"
        return
    scan.summary = summary
    scan.summary_state = "ok" if summary.verified else "unverified"
    scan.schemas.update(summary.schemas)
    scan.channels.update(summary.channels)


def _chunk_times(indexes: dict[int, ChunkIndex], offset: int, chunk: Chunk | None) -> tuple[int | None, int | None]:
    """A chunk's log-time range: from the trusted summary's chunk index, else its own fields if plausible."""
    if offset in indexes:
        return indexes[offset].message_start_time, indexes[offset].message_end_time
    if chunk is not None and chunk.message_start_time <= chunk.message_end_time:
        return chunk.message_start_time, chunk.message_end_time
    return None, None


def _walk(scan: FileScan, data, limit: int) -> None:
    """The data section front to back; damaged stretches are skipped to the next CRC-valid chunk."""
    offset = len(MAGIC)
    last: ChunkScan | None = None
    last_messages: list[tuple[int, int, int]] = []  # (channel, log time, offset) of the last intact chunk
    indexed: dict[int, list] = {}  # message index entries after the last chunk
    index_ok = True
    indexed_chunks = {i.chunk_start_offset: i for i in (scan.summary.chunk_indexes if scan.summary else [])}

    def close_chunk(complete: bool = True):
        """The last chunk's message indexes are all read (``complete``: not cut short by damage)."""
        nonlocal indexed, index_ok, last
        if last is not None:
            entries = sorted((c, t, o) for c, recs in indexed.items() for t, o in recs)
            if complete and last.intact and indexed and sorted(last_messages) != entries:  # (indexes are optional)
                scan.damage.append(Damage("message index", last.end, "the message indexes after the chunk at byte "
                                          f"{last.offset} do not match its messages"))
            elif not last.intact and index_ok and indexed:
                last.message_count = len(entries)
        indexed, index_ok, last = {}, True, None

    def damaged_stretch(start: int, problem: str) -> int | None:
        """Record a damaged stretch from ``start``; the offset to go on from (None: nothing more)."""
        nonlocal last
        close_chunk(complete=False)
        found = _resync(data, start + 1, limit)
        stop = found[0] if found else limit
        # a chunk the trusted summary lists inside the stretch is damaged itself: say which
        listed = [o for o in sorted(indexed_chunks) if start <= o < stop]
        if found is None and scan.summary_state == "absent" and not listed:
            scan.tail_bytes = limit - start
            return None
        if listed:
            for o in listed:
                index = indexed_chunks[o]
                chunk = ChunkScan(o, o + index.chunk_length, index.message_start_time, index.message_end_time,
                                  False, problem if o == start else "damaged")
                scan.chunks.append(chunk)
                scan.damage.append(Damage("chunk", o, chunk.problem, chunk.start_ns, chunk.end_ns))
            last = None
        else:
            scan.damage.append(Damage("data", start, f"{problem}; {stop - start} bytes skipped"))
        return stop

    if offset >= limit:
        scan.damage.append(Damage("header", 0, "the file ends before its header"))
        return
    while offset < limit:
        if offset == scan.summary_start:
            break  # the summary begins here (checked on its own)
        problem = None
        try:
            end, record = _parse(data, offset, limit)
        except _Short as short:  # a chunk whose CRC checks out is kept; anything else is broken framing
            end, record = short.end, short.record
            if isinstance(record, Chunk) and _intact(record):
                scan.damage.append(Damage("record", offset, "the chunk's length field disagrees with its fields"))
            else:
                problem = f"a {type(record).__name__} record's length field disagrees with its fields"
        except _Bad as exc:
            problem = f"record framing broken ({exc})"
        if problem is None and record is None and not _known_record_at(data, end, limit, scan.summary_start):
            problem = f"an unknown record (opcode {data[offset]:#04x}) not followed by a known one"
        if problem is None and isinstance(record, _SUMMARY_RECORDS + (Header,)) and not (
                isinstance(record, Header) and offset == len(MAGIC)):
            problem = f"a {type(record).__name__} record inside the data section"
        if problem is not None:
            if scan.summary_state == "absent" and _resync(data, offset + 1, limit) is None:
                close_chunk(complete=False)
                scan.tail_bytes = limit - offset  # an unfinished recording ends in a partial record
                return
            if scan.header is None and offset == len(MAGIC):
                scan.damage.append(Damage("header", offset, problem))
            next_offset = damaged_stretch(offset, problem)
            if next_offset is None:
                return
            offset = next_offset
            continue
        if offset == len(MAGIC):
            if isinstance(record, Header):
                scan.header = record
            else:
                scan.damage.append(Damage("header", offset, "the file does not start with a header record"))
        if isinstance(record, Chunk):
            close_chunk()
            try:
                inner = list(_chunk_records(record))
            except _Bad as exc:
                start_ns, end_ns = _chunk_times(indexed_chunks, offset, record)
                last = ChunkScan(offset, end, start_ns, end_ns, False, str(exc))
                scan.chunks.append(last)
                last_messages = []
            else:
                start_ns, end_ns = _chunk_times(indexed_chunks, offset, record)
                last_messages = [(r.channel_id, r.log_time, o) for o, r in inner if isinstance(r, Message)]
                last = ChunkScan(offset, end, start_ns, end_ns, True, "", len(last_messages),
                                 dict(collections.Counter(c for c, _, _ in last_messages)))
                scan.chunks.append(last)
                for _, r in inner:
                    if isinstance(r, Schema):
                        scan.schemas.setdefault(r.id, r)
                    elif isinstance(r, Channel):
                        scan.channels.setdefault(r.id, r)
        elif isinstance(record, MessageIndex):
            if record.channel_id in indexed:
                index_ok = False
            indexed[record.channel_id] = record.records
        else:
            close_chunk()
            last = None
            if isinstance(record, Schema):
                scan.schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                scan.channels.setdefault(record.id, record)
            elif isinstance(record, Message):
                scan.top_level_messages[offset] = record.channel_id
            elif isinstance(record, Metadata):
                scan.metadata.append(record)
            elif isinstance(record, DataEnd):
                scan.data_end = offset
                if record.data_section_crc:
                    scan.data_crc = "ok" if zlib.crc32(data[:offset]) == record.data_section_crc else "mismatch"
                    if scan.data_crc == "mismatch":
                        scan.damage.append(Damage("data section", 0, "data-section CRC mismatch"))
                break
        offset = end
    close_chunk()
    if scan.data_end is None and scan.summary_state != "absent":
        scan.damage.append(Damage("data end", offset, "no DataEnd record before the summary"))
    if scan.summary is not None:  # every chunk the summary lists must have been found intact or damaged
        found = {c.offset for c in scan.chunks}
        for o, index in sorted(indexed_chunks.items()):
            if o not in found:
                scan.chunks.append(ChunkScan(o, o + index.chunk_length, index.message_start_time,
                                             index.message_end_time, False, "not found where the summary says"))
                scan.damage.append(Damage("chunk", o, "not found where the summary says", index.message_start_time,
                                          index.message_end_time))
        scan.chunks.sort(key=lambda c: c.offset)
    for chunk in scan.chunks:
        if not chunk.intact and not any(d.what == "chunk" and d.offset == chunk.offset for d in scan.damage):
            scan.damage.append(Damage("chunk", chunk.offset, chunk.problem, chunk.start_ns, chunk.end_ns,
                                      chunk.message_count))
        elif not chunk.intact:
            for d in scan.damage:
                if d.what == "chunk" and d.offset == chunk.offset:
                    d.message_count = chunk.message_count
    scan.damage.sort(key=lambda d: d.offset)


def _count(scan: FileScan) -> None:
    """Salvageable messages: those of intact chunks (and outside chunks) whose channel and schema are known."""
    known = scan.known_channels()
    if scan.top_level_messages and scan.chunks and scan.data_crc != "ok":
        # a chunked file holds no message outside chunks unless damage made one up (a message index whose opcode
        # lost a bit reads as a message): without a data-section CRC to vouch for them they are not kept
        scan.damage.append(Damage("data", min(scan.top_level_messages), f"{len(scan.top_level_messages)} message "
                                  f"record(s) outside the chunks of a chunked file, of unverifiable integrity"))
        scan.top_level_messages = {}
    for chunk in scan.chunks:
        for channel_id, n in chunk.channel_counts.items():
            if channel_id in known:
                scan.salvaged_count += n
            else:
                scan.unknown_channel_count += n
    for channel_id in scan.top_level_messages.values():
        if channel_id in known:
            scan.salvaged_count += 1
        else:
            scan.unknown_channel_count += 1
