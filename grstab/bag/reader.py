"""Reading rosbag2-layout MCAP bags: topics, QoS, counts, and messages decoded from the stored schemas.

No rclpy is needed: messages are decoded with ``mcap_ros2``'s decoder from the ``ros2msg`` schema each
file stores, so a bag stays readable without the packages that recorded it. Every file is read
through its summary index (chunk CRCs checked); a bag that cannot be read (not a bag, truncated,
corrupt, unknown schema, missing topic) raises :class:`~grstab.bag.errors.BagError` with a one-line
message, never a hang.
"""
from __future__ import annotations

import contextlib
import heapq
import io
import os
import pathlib
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from mcap.reader import SeekingReader
from mcap.records import Channel, Schema
from mcap_ros2.decoder import DecoderFactory

from . import metadata
from .errors import BagError
from .qos import parse_profiles
from .scan import looks_like_mcap, stored_metadata, summary_problem
from .schemas import SCHEMA_ENCODING

MESSAGE_ENCODING = "cdr"


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag, in log-time order."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    """The serialized (CDR) bytes as recorded."""
    message: Any
    """The decoded message (attributes named like the .msg fields), or None when not decoded."""


def bag_files(bag_dir: pathlib.Path) -> list[pathlib.Path]:
    """The MCAP files of a bag directory, in split order: ``<bag>_<n>.mcap``; in a renamed directory the
    ``<name>_<n>.mcap`` files of one other name; else any ``*.mcap`` (by name). BagError when the
    directory holds the numbered files of more than one bag."""
    numbered: dict[str, list[tuple[int, pathlib.Path]]] = {}
    plain = []
    for p in bag_dir.iterdir():
        if not p.is_file() or p.suffix != ".mcap":
            continue
        m = re.match(r"^(.*)_(\d+)\.mcap$", p.name)
        if m:
            numbered.setdefault(m.group(1), []).append((int(m.group(2)), p))
        else:
            plain.append(p)
    if bag_dir.name in numbered:
        return [p for _, p in sorted(numbered[bag_dir.name])]
    if len(numbered) > 1:
        raise BagError(f"{bag_dir} holds the MCAP files of more than one bag "
                       f"({', '.join(f'{n}_*.mcap' for n in sorted(numbered))})")
    if numbered:
        return [p for _, p in sorted(next(iter(numbered.values())))]
    return sorted(plain)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


class McapSource:
    """One .mcap file of a bag, opened through its summary (BagError when it has none or is not a
    ROS 2 MCAP file). Used by :class:`BagReader` and by :mod:`grstab.bag.recover`."""

    def __init__(self, path: pathlib.Path, bag: pathlib.Path | None = None) -> None:
        """``bag``: the path the user gave (the bag directory or this file), named in the hints."""
        self.path = path
        self._bag = bag = bag or path
        try:
            self._stream = open(path, "rb")
        except FileNotFoundError:
            raise BagError(f"bag file {path} does not exist") from None
        except IsADirectoryError:
            raise BagError(f"{path} is a directory, not an MCAP file") from None
        if not looks_like_mcap(self._stream.read(17)):
            self.close()
            raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic), so not a "
                           f"ROS 2 bag file")
        try:
            self._stream.seek(0)
            self._reader = SeekingReader(self._stream, validate_crcs=True)
            header = self._reader.get_header()
            problem = summary_problem(self._stream)
            summary = self._reader.get_summary() if problem is None else None
        except Exception as exc:  # noqa: BLE001 - any failure to parse untrusted bytes is a bad file
            self.close()
            raise BagError(f"{path} is not a complete MCAP file ({_one_line(exc)}); if a recording was "
                           f"killed, `grstab bag recover {bag}` restores it") from None
        if problem is not None:
            self.close()
            raise BagError(f"{path}: {problem}; `grstab bag check {path}` says what is damaged, "
                           f"`grstab bag recover {bag}` rebuilds the file from its intact chunks")
        if header.profile != "ros2":
            self.close()
            raise BagError(f"{path} is an MCAP file of profile {header.profile!r}, not a ROS 2 bag ('ros2')")
        if summary is None or summary.statistics is None:
            self.close()
            raise BagError(f"{path} has no summary (unfinished recording?); "
                           f"`grstab bag recover {bag}` restores it")
        self.summary = summary
        self.statistics = summary.statistics
        self.channels: dict[str, Channel] = {}
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            if channel.message_encoding != MESSAGE_ENCODING or schema is None or schema.encoding != SCHEMA_ENCODING:
                self.close()
                raise BagError(f"{path}: topic {channel.topic} is not '{MESSAGE_ENCODING}' with a "
                               f"'{SCHEMA_ENCODING}' schema (encoding {channel.message_encoding!r}, schema "
                               f"{schema.encoding if schema else None!r})")
            if channel.topic in self.channels:
                self.close()
                raise BagError(f"{path}: topic {channel.topic} has more than one channel")
            self.channels[channel.topic] = channel
        self._decoders: dict[int, Callable[[bytes], Any]] = {}

    def schema_of(self, topic: str) -> Schema:
        return self.summary.schemas[self.channels[topic].schema_id]

    def count(self, topic: str) -> int:
        return self.statistics.channel_message_counts.get(self.channels[topic].id, 0)

    def decoder(self, topic: str) -> Callable[[bytes], Any]:
        """The decoder of a topic's schema, built on first use (BagError when the schema is bad)."""
        channel = self.channels[topic]
        decoder = self._decoders.get(channel.schema_id)
        if decoder is None:
            schema = self.schema_of(topic)
            try:  # the vendored .msg parser prints its complaints to stderr: keep them out of ours
                with contextlib.redirect_stderr(io.StringIO()):
                    decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
            except Exception as exc:  # noqa: BLE001 - the schema text is untrusted input
                raise BagError(f"{self.path}: the schema of {schema.name} (topic {topic}) cannot be "
                               f"parsed ({_one_line(exc)})") from None
            self._decoders[channel.schema_id] = decoder
        return decoder

    def messages(self, topics: list[str], decode: bool) -> Iterator[BagMessage]:
        wanted = [t for t in topics if t in self.channels]
        if not wanted:
            return
        decoders = {t: self.decoder(t) for t in wanted} if decode else {}
        iterator = self._reader.iter_messages(topics=wanted, log_time_order=True)
        while True:
            try:
                _, channel, record = next(iterator)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - corrupt chunks surface as many exception types
                raise BagError(f"{self.path} is corrupt ({_one_line(exc)}); `grstab bag check {self.path}` "
                               f"says what is damaged, `grstab bag recover {self._bag}` salvages the "
                               f"intact chunks") from None
            message = None
            if decode:
                try:
                    message = decoders[channel.topic](record.data)
                except Exception as exc:  # noqa: BLE001 - bytes that do not match the schema
                    raise BagError(f"{self.path}: a message on {channel.topic} at log time {record.log_time} "
                                   f"does not decode with its schema {self.schema_of(channel.topic).name} "
                                   f"({_one_line(exc)})") from None
            yield BagMessage(channel.topic, record.log_time, record.publish_time, bytes(record.data), message)

    def stored_metadata(self) -> dict[str, Any] | None:
        """The bag metadata stored in the file's ``rosbag2`` metadata record (None when absent or unreadable)."""
        try:
            for record in self._reader.iter_metadata():
                stored = stored_metadata(record)
                if stored is not None:
                    return stored
        except Exception:  # noqa: BLE001 - optional information from untrusted bytes
            return None
        return None

    def close(self) -> None:
        self._stream.close()


class BagReader:
    """A bag opened for reading: a rosbag2 directory (with metadata.yaml) or a single .mcap file.

    ``topics`` maps each topic name to its :class:`~grstab.bag.metadata.TopicInfo` (type, offered
    QoS, type hash, message count); :meth:`messages` yields the messages in log-time order.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = pathlib.Path(path)
        if self.path.is_dir():
            if not (self.path / metadata.FILE_NAME).exists() and not bag_files(self.path):
                raise BagError(f"{self.path} is not a bag: it has no {metadata.FILE_NAME} and no .mcap file")
            info = metadata.read(self.path)
            if info["storage_identifier"] != metadata.STORAGE_IDENTIFIER:
                raise BagError(f"{self.path} uses storage {info['storage_identifier']!r}; only "
                               f"{metadata.STORAGE_IDENTIFIER!r} bags are supported")
            files = self._listed_files([pathlib.PurePath(p).name for p in info["relative_file_paths"]])
            listed = {t.name: t for t in metadata.topics_of(info)}
        elif self.path.is_file():
            files, listed = [self.path], None
            self.renamed = {}
        else:
            raise BagError(f"{self.path} does not exist")
        self._sources: list[McapSource] = []
        try:
            for file in files:
                self._sources.append(McapSource(file, self.path))
            self.topics = self._topics(listed)
        except BaseException:
            self.close()
            raise

    def _listed_files(self, names: list[str]) -> list[pathlib.Path]:
        """The files metadata.yaml names; in a bag whose files were all renamed consistently (same count, same
        split numbers), the renamed ones (``renamed`` maps the old names to them; the topics and counts
        are still checked against metadata.yaml)."""
        self.renamed: dict[str, str] = {}
        files = [self.path / n for n in names]
        missing = [f.name for f in files if not f.exists()]
        if not missing:
            return files
        try:
            present = bag_files(self.path)
        except BagError:
            present = []
        numbers = [re.findall(r"_(\d+)\.mcap$", p.name) for p in (*files, *present)]
        if len(missing) == len(files) == len(present) and numbers[:len(files)] == numbers[len(files):] and all(numbers):
            self.renamed = dict(zip(names, (p.name for p in present)))
            return present
        holds = ", ".join(p.name for p in present) or "no .mcap file"
        raise BagError(f"{self.path}: metadata.yaml names {', '.join(missing)}, which "
                       f"{'does' if len(missing) == 1 else 'do'} not exist in the bag directory (it holds {holds}); "
                       f"`grstab bag recover {self.path}` rebuilds metadata.yaml from the files there")

    def _topics(self, listed: dict[str, metadata.TopicInfo] | None) -> dict[str, metadata.TopicInfo]:
        """Topics of the files' summaries, checked against metadata.yaml when there is one."""
        found: dict[str, metadata.TopicInfo] = {}
        for source in self._sources:
            for name, channel in source.channels.items():
                schema = source.schema_of(name)
                count = source.count(name) + (found[name].message_count if name in found else 0)
                try:
                    qos = parse_profiles(channel.metadata.get("offered_qos_profiles"))
                except ValueError as exc:
                    raise BagError(f"{source.path}: topic {name}: {exc}") from None
                if name in found and found[name].type != schema.name:
                    raise BagError(f"topic {name} changes type between files ({found[name].type}, {schema.name})")
                found[name] = metadata.TopicInfo(name, schema.name, qos, channel.metadata.get("topic_type_hash", ""),
                                                 channel.message_encoding, count)
        if listed is None:
            return found
        for name, topic in listed.items():
            if name not in found:
                raise BagError(f"{self.path}: metadata.yaml lists topic {name}, which no bag file has")
            actual = found[name]
            if (topic.type, topic.message_count) != (actual.type, actual.message_count):
                raise BagError(f"{self.path}: metadata.yaml says {name} has {topic.message_count} messages of "
                               f"{topic.type}, the bag files hold {actual.message_count} of {actual.type}")
        unlisted = sorted(set(found) - set(listed))
        if unlisted:
            raise BagError(f"{self.path}: topics {', '.join(unlisted)} are in the bag files but not in metadata.yaml")
        return listed

    @property
    def files(self) -> list[pathlib.Path]:
        return [s.path for s in self._sources]

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    @property
    def start_ns(self) -> int | None:
        """Log time of the first message (None for an empty bag)."""
        times = [s.statistics.message_start_time for s in self._sources if s.statistics.message_count]
        return min(times) if times else None

    @property
    def end_ns(self) -> int | None:
        """Log time of the last message (None for an empty bag)."""
        times = [s.statistics.message_end_time for s in self._sources if s.statistics.message_count]
        return max(times) if times else None

    def schema(self, topic: str) -> str:
        """The stored ros2msg schema text of a topic."""
        self._require([topic])
        source = next(s for s in self._sources if topic in s.channels)
        return source.schema_of(topic).data.decode("utf-8", errors="replace")

    def decoder(self, topic: str) -> Callable[[bytes], Any]:
        """The dynamic decoder (``mcap_ros2``) of a topic's stored schema: CDR bytes -> message
        (BagError when the schema cannot be parsed)."""
        self._require([topic])
        return next(s for s in self._sources if topic in s.channels).decoder(topic)

    def messages(self, topics: Iterable[str] | str | None = None, *, decode: bool = True) -> Iterator[BagMessage]:
        """Messages of ``topics`` (default: all) in log-time order; decoded unless ``decode`` is False.

        BagError when a requested topic is not in the bag (checked before anything is yielded) or
        when the bag turns out to be corrupt while reading.
        """
        names = list(self.topics) if topics is None else [topics] if isinstance(topics, str) else list(topics)
        self._require(names)
        streams = [s.messages(names, decode) for s in self._sources]
        return heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def _require(self, names: list[str]) -> None:
        missing = [n for n in names if n not in self.topics]
        if missing:
            raise BagError(f"{self.path} has no topic {', '.join(missing)} (it has: {', '.join(self.topics) or 'none'})")

    def close(self) -> None:
        for source in self._sources:
            source.close()
        self._sources = []

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
