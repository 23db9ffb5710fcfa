"""Property-based fuzzing of damaged bags (hypothesis): small bags written by grstab's BagWriter get random
damage (truncation at any byte, bit flips anywhere, in a chunk, in the summary, zeroed stretches,
metadata.yaml flipped, cut or deleted) and go through the reader, the checker and recover.

Invariants:
- nothing but BagError (one line) escapes the reader, the checker or recover;
- recover loses nothing intact: every message of a chunk whose bytes are untouched comes back byte for
  byte (when its channel is still known: the chunk that defined it or the summary is untouched), and it
  invents nothing (every recovered message is an original one);
- the recovered bag reads in full, byte for byte the same, with grstab's BagReader and with rosbags'
  rosbag2 Reader (its own metadata.yaml and MCAP parsers: independent; the CDR inside is untouched
  bytes, so decoding is test_bag_writer's business);
- the counts add up: salvaged + lost = the original count wherever recover states one, and that
  count is the true one.

``GRSTAB_FUZZ_EXAMPLES=N`` runs N examples instead of 120 (docs/bags.md has the times). The ground
truth (chunk extents, the messages of each chunk) comes from the mcap library's own readers on the
undamaged files, not from grstab's scanner.
"""
import functools
import io
import os
import pathlib
import shutil
import tempfile
from collections import Counter

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader as Rosbag2Reader

from bag_samples import write_sample
from grstab.bag import BagError, BagReader, BagWriter, recover
from grstab.bag.check import check

BAG = "fz"
_ROOTS: list[pathlib.Path] = []  # the base bags' directories, removed at the end


@functools.lru_cache(maxsize=None)
def base_bag(compression: str) -> tuple[pathlib.Path, list]:
    """A two-file bag of small chunks and, per file, its ground truth (see :func:`_truth`)."""
    root = pathlib.Path(tempfile.mkdtemp(prefix=f"fuzzbase_{compression}_"))
    _ROOTS.append(root)
    with BagWriter(root / BAG, compression=compression, chunk_size=1500, max_file_duration_s=0.3) as writer:
        write_sample(writer, duration_s=0.6)
    files = sorted((root / BAG).glob(f"{BAG}_*.mcap"))
    assert len(files) == 2
    return root / BAG, [_truth(f) for f in files]


def _truth(path: pathlib.Path) -> dict:
    """Chunk extents and messages of an intact file, read with the mcap library."""
    data = path.read_bytes()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        footer_start = len(data) - 8 - 29
    topics = {c.id: c.topic for c in summary.channels.values()}
    chunks = []
    for index in summary.chunk_indexes:
        start, end = index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
        messages, defines = [], set()
        try:
            for record in StreamReader(io.BytesIO(data[start:end]), skip_magic=True, validate_crcs=True).records:
                if isinstance(record, Message):
                    messages.append((topics[record.channel_id], record.log_time, record.publish_time, record.data))
                elif isinstance(record, Channel):
                    defines.add(record.topic)
        except EndOfFile:
            pass
        chunks.append({"start": start, "end": end, "messages": messages, "defines": defines})
    with open(path, "rb") as f:
        f.seek(footer_start + 9)
        summary_start = int.from_bytes(f.read(8), "little")
    return {"name": path.name, "size": len(data), "chunks": chunks, "summary": (summary_start, len(data)),
            "count": summary.statistics.message_count}


def _flip(data: bytearray, position: int, bit: int) -> None:
    data[position] ^= 1 << bit


@st.composite
def damage(draw):
    """(file index or None for metadata.yaml, kind, parameters)."""
    compression = draw(st.sampled_from(["zstd", "lz4", "none"]))
    _, truth = base_bag(compression)
    index = draw(st.integers(0, 1))
    t = truth[index]
    kind = draw(st.sampled_from(["truncate", "flips", "chunk", "summary", "zeros", "metadata"]))
    if kind == "truncate":
        params = draw(st.integers(0, t["size"] - 1))
    elif kind == "flips":
        params = draw(st.lists(st.tuples(st.integers(0, t["size"] - 1), st.integers(0, 7)), min_size=1, max_size=3))
    elif kind == "chunk":
        chunk = draw(st.sampled_from(t["chunks"]))
        params = [(draw(st.integers(chunk["start"], chunk["end"] - 1)), draw(st.integers(0, 7)))]
    elif kind == "summary":
        start, end = t["summary"]
        params = draw(st.lists(st.tuples(st.integers(start, end - 1), st.integers(0, 7)), min_size=1, max_size=2))
    elif kind == "zeros":
        start = draw(st.integers(0, t["size"] - 1))
        params = (start, min(t["size"], start + draw(st.integers(1, 600))))
    else:
        params = draw(st.one_of(st.just("delete"), st.tuples(st.just("cut"), st.integers(0, 2000)),
                                st.tuples(st.just("flip"), st.integers(0, 10**6), st.integers(0, 7))))
    return compression, index, kind, params


def _apply(bag: pathlib.Path, truth: list, index: int, kind: str, params) -> set[int] | None:
    """Damage the copy; returns the damaged byte positions of file ``index`` (None: the file is untouched)."""
    if kind == "metadata":
        meta = bag / "metadata.yaml"
        if params == "delete":
            meta.unlink()
        elif params[0] == "cut":
            meta.write_bytes(meta.read_bytes()[:params[1]])
        else:
            text = bytearray(meta.read_bytes())
            _flip(text, params[1] % len(text), params[2])
            meta.write_bytes(bytes(text))
        return None
    path = bag / truth[index]["name"]
    data = bytearray(path.read_bytes())
    if kind == "truncate":
        path.write_bytes(bytes(data[:params]))
        return set(range(params, len(data)))
    if kind == "zeros":
        start, end = params
        changed = {p for p in range(start, end) if data[p] != 0}
        data[start:end] = bytes(end - start)
        path.write_bytes(bytes(data))
        return changed
    for position, bit in params:
        _flip(data, position, bit)
    original = path.read_bytes()
    path.write_bytes(bytes(data))
    return {p for p in range(len(data)) if data[p] != original[p]}


def _expected(t: dict, damaged: set[int] | None) -> Counter:
    """The messages recover must bring back from one file."""
    if damaged is None:
        return Counter(m for c in t["chunks"] for m in c["messages"])

    def untouched(start, end):
        return not any(start <= p < end for p in damaged)

    summary_ok = untouched(*t["summary"])
    known = {topic for c in t["chunks"] if untouched(c["start"], c["end"]) for topic in c["defines"]}
    out = Counter()
    for c in t["chunks"]:
        if untouched(c["start"], c["end"]):
            out.update(m for m in c["messages"] if summary_ok or m[0] in known)
    return out


def _one_line_bag_error(call):
    try:
        return call()
    except BagError as exc:
        assert "\n" not in str(exc) and str(exc), repr(exc)
        return exc


def _read_all(path):
    with BagReader(path) as reader:
        return [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in reader.messages(decode=False)]


@settings(max_examples=int(os.environ.get("GRSTAB_FUZZ_EXAMPLES", "120")), deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(damage())
def test_damaged_bags_read_check_and_recover(case):
    compression, index, kind, params = case
    base, truth = base_bag(compression)
    work = pathlib.Path(tempfile.mkdtemp(prefix="fuzz_"))
    try:
        bag = work / BAG
        shutil.copytree(base, bag)
        damaged = _apply(bag, truth, index, kind, params)
        before = _one_line_bag_error(lambda: _read_all(bag))
        verdict = check(bag)
        if damaged or isinstance(before, BagError):  # every damage that matters is seen
            assert not verdict.intact, (kind, params)
        report = recover(bag)
        assert check(bag).intact

        recovered = _read_all(bag)
        original = Counter(m for t in truth for c in t["chunks"] for m in c["messages"])
        got = Counter(recovered)
        assert not got - original, "recover made up messages"
        for i, t in enumerate(truth):
            missing = _expected(t, damaged if i == index else None) - Counter(_read_all(bag / t["name"]))
            assert not missing, f"{sum(missing.values())} intact messages of {t['name']} lost ({kind} {params})"
        with Rosbag2Reader(bag) as reader:  # rosbags' own metadata.yaml and MCAP parsers
            seen = Counter((c.topic, t, raw) for c, t, raw in reader.messages())
            assert reader.message_count == len(recovered)
        assert seen == Counter((topic, t, raw) for topic, t, _, raw in recovered)
        for file_report, t in zip(report, truth):
            assert file_report.path.name == t["name"]
            if file_report.original_count is not None:
                assert file_report.original_count == t["count"]
                assert file_report.message_count + file_report.lost_count == t["count"]
            assert file_report.message_count == len(_read_all(file_report.path))
    finally:
        shutil.rmtree(work, ignore_errors=True)


def teardown_module():
    for root in _ROOTS:
        shutil.rmtree(root, ignore_errors=True)


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_the_ground_truth_sees_several_chunks_per_file(compression):
    _, truth = base_bag(compression)
    assert all(len(t["chunks"]) >= 4 for t in truth)
    assert all(sum(len(c["messages"]) for c in t["chunks"]) == t["count"] for t in truth)
