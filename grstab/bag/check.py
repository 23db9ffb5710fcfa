"""Checking a whole bag: every file record by record (:mod:`grstab.bag.scan`), and metadata.yaml against them.

:func:`check` is what ``grstab bag check`` and ``grstab bag info`` run: it reads every chunk (CRCs),
the data-section and summary CRCs, and compares metadata.yaml with the files; :class:`BagCheck`
says what is damaged in words, with the log-time ranges that are lost.
"""
from __future__ import annotations

import dataclasses
import pathlib

from . import metadata
from .errors import BagError
from .reader import BagReader, bag_files
from .scan import FileScan, scan_file


@dataclasses.dataclass
class BagCheck:
    """The result of :func:`check`: one :class:`~grstab.bag.scan.FileScan` per file, and the bag's own problems."""

    path: pathlib.Path
    files: list[FileScan]
    problems: list[str]
    """Problems of the bag as a whole (metadata.yaml missing, invalid, or disagreeing with the files)."""
    expected_counts: dict[str, int]
    """Messages per file name as a valid metadata.yaml states them (empty when it is missing or invalid)."""

    @property
    def intact(self) -> bool:
        return not self.problems and all(f.intact for f in self.files)

    def lines(self) -> list[str]:
        """The report in words, one line per finding."""
        out = []
        for scan in self.files:
            if scan.intact:
                out.append(f"{scan.path}: ok ({_verified(scan)})")
                continue
            out.append(f"{scan.path}: DAMAGED ({scan.salvaged_count} messages in intact chunks"
                       + (f" of {scan.original_count}" if scan.original_count is not None else "") + ")")
            if not scan.finished:
                tail = f", {scan.tail_bytes} bytes at the end hold no complete record" if scan.tail_bytes else ""
                out.append(f"  no footer or summary: an unfinished recording{tail}")
            for damage in scan.damage:
                out.append(f"  {damage.describe()}")
            if scan.unknown_channel_count:
                out.append(f"  {scan.unknown_channel_count} messages in intact chunks are on channels whose "
                           f"channel or schema record is lost")
        out.extend(f"{self.path}: {p}" for p in self.problems)
        if self.intact:
            out.append(f"{self.path}: ok")
        else:
            damaged = sum(not f.intact for f in self.files)
            what = [f"{damaged} of {len(self.files)} file(s)"] if damaged else []
            what += ["metadata.yaml"] if self.problems else []
            out.append(f"{self.path}: damaged ({', '.join(what)}); `grstab bag recover {self.path}` salvages every "
                       f"intact chunk and rebuilds metadata.yaml")
        return out

    def to_dict(self) -> dict:
        return {
            "path": str(self.path), "intact": self.intact, "problems": self.problems,
            "files": [{
                "path": str(s.path), "intact": s.intact, "finished": s.finished, "summary": s.summary_state,
                "data_crc": s.data_crc, "chunks": len(s.chunks), "intact_chunks": sum(c.intact for c in s.chunks),
                "salvageable_messages": s.salvaged_count, "original_messages": s.original_count,
                "unreadable_tail_bytes": s.tail_bytes,
                "damage": [dataclasses.asdict(d) for d in s.damage]} for s in self.files],
        }


def _verified(scan: FileScan) -> str:
    parts = [f"{len(scan.chunks)} chunk CRC{'' if len(scan.chunks) == 1 else 's'}",
             "summary CRC" if scan.summary_state == "ok" else "summary (no CRC)"]
    if scan.data_crc == "ok":
        parts.insert(1, "data-section CRC")
    return f"{scan.salvaged_count} messages; " + ", ".join(parts) + " checked"


def check(path) -> BagCheck:
    """Check a bag directory or one .mcap file (BagError only when there is nothing to check)."""
    path = pathlib.Path(path)
    if path.is_file():
        return BagCheck(path, [scan_file(path)], [], {})
    if not path.is_dir():
        raise BagError(f"{path} does not exist")
    files = bag_files(path)
    problems: list[str] = []
    expected: dict[str, int] = {}
    try:
        info = metadata.read(path)
    except BagError as exc:
        info = None
        problems.append(str(exc).removeprefix(f"{path}: "))
    if not files:
        if info is None:
            raise BagError(f"{path} is not a bag: it has no {metadata.FILE_NAME} and no .mcap file")
        problems.append("it holds no .mcap file")
    scans = [scan_file(f, lenient=True) for f in files]
    if info is not None:
        listed = [pathlib.PurePath(p).name for p in info["relative_file_paths"]]
        counts = [f.get("message_count") for f in info.get("files") or []]
        names = [f.name for f in files]
        if len(counts) == len(listed):
            if listed == names or len(listed) == len(names):
                expected = dict(zip(names, counts))
        unlisted = [n for n in names if n not in listed]
        if unlisted and len(names) != len(listed):
            problems.append(f"it holds {', '.join(unlisted)}, which metadata.yaml does not list; "
                            f"`grstab bag recover {path}` rewrites metadata.yaml")
        elif all(s.intact for s in scans):
            try:
                with BagReader(path) as reader:
                    if reader.renamed:
                        problems.append(f"metadata.yaml names {', '.join(reader.renamed)}, the directory holds "
                                        f"{', '.join(reader.renamed.values())} (renamed?); grstab reads it, rosbag2 "
                                        f"does not: `grstab bag recover {path}` rewrites metadata.yaml")
            except BagError as exc:
                problems.append(str(exc).removeprefix(f"{path}: "))
    return BagCheck(path, scans, problems, expected)
