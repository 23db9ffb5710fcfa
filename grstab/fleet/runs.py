"""Many bags through the monitor pipeline on Dask distributed: one task per bag, a summary row each.

:func:`find_bags` lists the bags under the given paths; :func:`analyze_one` (what a worker runs)
analyses one of them exactly as ``grstab analyze-bag`` does (:func:`grstab.analyze.analyze_bag`)
and returns a :class:`BagRow`, never raising: a bag that cannot be analysed is a row with
``status`` ``"failed"`` and its one-line reason. :func:`run_fleet` submits one task per bag to a
``distributed.Client`` (a LocalCluster or any scheduler) and collects the rows as they complete.

Re-runs skip what was done: next to each results bag a record ``<results bag>.fleet.json`` keeps
the content hash of the input bag (its files' bytes and the monitor parameters) and the row; a
bag whose hash matches its record is not analysed again (``cached``). A results bag is written
under a temporary name and moved into place when complete, so a killed worker leaves no half
results bag behind that a later run would take for done.
"""
from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import math
import os
import pathlib
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from ..analyze import OUTPUT_SUFFIX, analyze_bag, default_output
from ..bag import BagReader, metadata
from ..bag.errors import BagError
from ..pipeline import MonitorConfig
from ..report import summarize

ROTOR_ID_KEY = "grstab.rotor_id"
"""``custom_data`` key of a bag's metadata.yaml naming its rotor (else the rotor is its directory's name)."""
RECORD_SUFFIX = ".fleet.json"
PARTIAL_PREFIX = ".fleet-partial-"
HASH_BLOCK = 1 << 20


def _is_bag_dir(path: pathlib.Path) -> bool:
    """A rosbag2 directory: metadata.yaml, or .mcap files and no subdirectory (an unfinished recording)."""
    if (path / metadata.FILE_NAME).is_file():
        return True
    entries = list(path.iterdir())
    return any(p.suffix == ".mcap" and p.is_file() for p in entries) and not any(p.is_dir() for p in entries)


def find_bags(paths: Iterable[str | os.PathLike], exclude: Iterable[str | os.PathLike] = ()) -> list[tuple[pathlib.Path, pathlib.Path]]:
    """The bags under ``paths``: ``(bag, root)`` pairs, sorted, ``root`` the given path it was found under.

    A bag is a directory holding ``metadata.yaml``, or ``.mcap`` files and no subdirectory (not
    searched further), or a ``.mcap`` file in a directory that is not a bag. Results bags (``*_analysis``), their
    temporary directories and anything under ``exclude`` (the ``--output`` directory) are left
    out. A given path that does not exist raises FileNotFoundError.
    """
    skip = {pathlib.Path(p).resolve() for p in exclude}
    found: dict[pathlib.Path, pathlib.Path] = {}
    for given in map(pathlib.Path, paths):
        if not given.exists():
            raise FileNotFoundError(f"{given} does not exist")
        if given.is_file() or _is_bag_dir(given):
            found.setdefault(given, given.parent)
            continue
        for folder, dirs, files in os.walk(given):
            here = pathlib.Path(folder)
            dirs[:] = sorted(d for d in dirs if not d.endswith(OUTPUT_SUFFIX) and not d.startswith(PARTIAL_PREFIX)
                             and (here / d).resolve() not in skip)
            for d in list(dirs):
                if _is_bag_dir(here / d):
                    found.setdefault(here / d, given)
                    dirs.remove(d)
            for name in sorted(files):
                if name.endswith(".mcap"):
                    found.setdefault(here / name, given)
    return sorted(found.items())


def rotor_id(bag: pathlib.Path, root: pathlib.Path) -> str:
    """The rotor of a bag: ``custom_data[ROTOR_ID_KEY]`` of its metadata.yaml, else the name of the
    directory holding it (``fleet/rotor07/run_0012`` -> ``rotor07``; a bag directly under the given
    root: the root's name)."""
    if bag.is_dir():
        try:
            custom = metadata.read(bag).get("custom_data") or {}
        except BagError:
            custom = {}
        if custom.get(ROTOR_ID_KEY):
            return str(custom[ROTOR_ID_KEY])
    parent = bag.parent
    return parent.name or str(parent.resolve().name) or str(root)


def content_hash(bag: pathlib.Path, parameters: dict) -> str:
    """SHA-256 (hex) of the bag's files (metadata.yaml and the .mcap files, by name) and of the monitor
    ``parameters``: equal hashes give equal analyses."""
    digest = hashlib.sha256(json.dumps(parameters, sort_keys=True).encode())
    files = [bag] if bag.is_file() else sorted(p for p in bag.iterdir()
                                               if p.is_file() and (p.suffix == ".mcap" or p.name == metadata.FILE_NAME))
    for path in files:
        digest.update(path.name.encode() + b"\0")
        with open(path, "rb") as stream:
            while block := stream.read(HASH_BLOCK):
                digest.update(block)
    return digest.hexdigest()


def output_for(bag: pathlib.Path, root: pathlib.Path, output_dir: str | os.PathLike | None) -> pathlib.Path:
    """Where a bag's results go: ``<bag>_analysis`` next to it, or with ``output_dir`` the same relative
    path under it (``DIR/rotor07/run_0012_analysis``)."""
    if output_dir is None:
        return default_output(bag)
    relative = bag.relative_to(root) if bag.is_relative_to(root) else pathlib.Path(bag.name)
    return default_output(pathlib.Path(output_dir) / relative)


def _finite(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass
class BagRow:
    """The summary of one bag's analysis (JSON-ready with :meth:`to_dict`).

    ``status``: ``"ok"`` or ``"failed"`` (``error`` the one-line reason, else None); ``cached``:
    taken from the record of an earlier run (same content hash). ``seconds``: wall time of this
    run for the bag (s); ``analysis_s`` that of the analysis itself (s, the earlier run's when
    cached). ``start_time``: log time of the bag's first message (ISO 8601, UTC) and ``start_s``
    the same in s since the epoch; ``duration_s`` the data time analysed (s). ``margins``: per
    uncertain set ``{"final", "min", "checks"}`` (relative, 0.05 = 5 %); ``min_margin`` the
    smallest of any set (None without checks). ``deviations``: the final identified per-blade
    ``stiffness_deviation``, ``damping_deviation`` and their ``*_std`` (lists of N). ``first_warn_s``
    / ``first_error_s``: data time of the first WARN / ERROR stability status (None: never).
    ``forecast``: per set, the last check's ``time_to_instability_s`` and its ``std_s`` (None:
    no forecast). ``final_level``: OK/WARN/ERROR/STALE (the last level while data came in).
    """

    path: str
    rotor: str
    status: str
    error: str | None = None
    final_level: str | None = None
    min_margin: float | None = None
    seconds: float = 0.0
    cached: bool = False
    output: str | None = None
    content_hash: str | None = None
    start_time: str | None = None
    start_s: float | None = None
    duration_s: float | None = None
    analysis_s: float | None = None
    margins: dict = field(default_factory=dict)
    deviations: dict = field(default_factory=dict)
    first_warn_s: float | None = None
    first_error_s: float | None = None
    forecast: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> "BagRow":
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if isinstance(exc, (BagError, OSError, ValueError)) and text else f"{type(exc).__name__}: {text}"


def _start(bag: pathlib.Path) -> tuple[str | None, float | None]:
    with BagReader(bag) as reader:
        start_ns = reader.start_ns
    if start_ns is None:
        return None, None
    when = datetime.datetime.fromtimestamp(start_ns / 1e9, tz=datetime.timezone.utc)
    return when.isoformat(timespec="seconds"), start_ns / 1e9


def summary_row(row: BagRow, series, data_s: float) -> BagRow:
    """``row`` completed from the analysis's :class:`~grstab.report.BagSeries` (the results as written)."""
    summary = summarize(series, with_truth_floquet=False)
    margins = {}
    for name, d in sorted(series.margin.items()):
        margins[name] = {"final": float(d["margin"][-1]), "min": float(d["margin"].min()), "checks": int(d["t"].size)}
        row.forecast[name] = {"time_to_instability_s": _finite(d["time_to_instability"][-1]),
                              "std_s": _finite(d["time_to_instability_std"][-1])}
    row.margins = margins
    row.min_margin = min((m["min"] for m in margins.values()), default=None)
    row.deviations = summary.get("identified_final", {})
    row.final_level = summary.get("final_stability_level")
    row.first_warn_s = summary.get("first_warn_data_s")
    row.first_error_s = summary.get("first_error_data_s")
    row.duration_s = float(data_s)
    return row


def _read_record(path: pathlib.Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def analyze_one(bag: str | os.PathLike, output: str | os.PathLike, rotor: str,
                parameters: dict | None = None) -> BagRow:
    """Analyse one bag into ``output`` with the monitor ``parameters`` (as
    :meth:`MonitorConfig.from_parameters`; None: the defaults) unless its record says it was done.

    Never raises for a bad bag: the row says ``failed`` with the one-line reason. The results bag
    is written into a temporary directory beside ``output`` and renamed when complete; then the
    record ``<output>.fleet.json`` is written.
    """
    started = time.perf_counter()
    bag, output = pathlib.Path(bag), pathlib.Path(output)
    parameters = dict(parameters or {})
    row = BagRow(path=str(bag), rotor=rotor, status="failed", output=str(output))
    record = output.with_name(output.name + RECORD_SUFFIX)
    try:
        row.content_hash = content_hash(bag, parameters)
        previous = _read_record(record)
        if previous and previous.get("content_hash") == row.content_hash and output.exists():
            row = BagRow.from_dict(previous["row"])
            row.cached, row.seconds = True, time.perf_counter() - started
            return row
        if previous and output.exists():  # the bag or the parameters changed since: ours to replace
            shutil.rmtree(output)
        record.unlink(missing_ok=True)
        row.start_time, row.start_s = _start(bag)
        output.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=PARTIAL_PREFIX, dir=output.parent) as partial:
            result = analyze_bag(bag, pathlib.Path(partial) / output.name,
                                 config=MonitorConfig.from_parameters(parameters))
            summary_row(row, result.series, result.data_s)
            row.analysis_s = result.wall_s
            os.rename(result.output, output)  # OSError if it exists (not ours): reported as failed
        row.status = "ok"
        row.seconds = time.perf_counter() - started
        record.write_text(json.dumps({"content_hash": row.content_hash, "row": row.to_dict()}, indent=1))
    except Exception as exc:  # noqa: BLE001 - any bag problem is this bag's failure, never the fleet's
        row.status, row.error = "failed", _one_line(exc)
        row.seconds = time.perf_counter() - started
    return row


@dataclass(frozen=True)
class Job:
    """One bag to analyse: the bag, its rotor and where its results go."""

    bag: pathlib.Path
    rotor: str
    output: pathlib.Path


def jobs_for(paths: Iterable[str | os.PathLike], output_dir: str | os.PathLike | None = None) -> list[Job]:
    """A :class:`Job` for every bag :func:`find_bags` finds under ``paths``."""
    exclude = [output_dir] if output_dir is not None else []
    return [Job(bag, rotor_id(bag, root), output_for(bag, root, output_dir)) for bag, root in find_bags(paths, exclude)]


ProgressCallback = Callable[[BagRow, int, int], None]
"""Called with each finished row, the number done and the total."""


def run_serial(jobs: list[Job], parameters: dict | None = None, progress: ProgressCallback | None = None) -> list[BagRow]:
    """The jobs one after the other in this process (the reference the parallel run must equal)."""
    rows = []
    for job in jobs:
        rows.append(analyze_one(job.bag, job.output, job.rotor, parameters))
        if progress:
            progress(rows[-1], len(rows), len(jobs))
    return rows


def run_fleet(jobs: list[Job], client, parameters: dict | None = None,
              progress: ProgressCallback | None = None) -> list[BagRow]:
    """The jobs on a ``distributed.Client``: one task per bag (:func:`analyze_one`), collected with
    ``distributed.as_completed`` (``progress`` called as each finishes); rows in the jobs' order. A
    task that dies with its worker is a failed row naming the exception."""
    from distributed import as_completed

    futures = {client.submit(analyze_one, str(job.bag), str(job.output), job.rotor, parameters, pure=False,
                             key=f"grstab-bag-{i}-{hashlib.sha1(str(job.bag).encode()).hexdigest()[:10]}"): i
               for i, job in enumerate(jobs)}
    rows: list[BagRow | None] = [None] * len(jobs)
    for done, future in enumerate(as_completed(futures), start=1):
        i = futures[future]
        try:
            rows[i] = future.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker or an unpicklable result: this bag failed
            rows[i] = BagRow(path=str(jobs[i].bag), rotor=jobs[i].rotor, status="failed", error=_one_line(exc),
                             output=str(jobs[i].output))
        future.release()
        if progress:
            progress(rows[i], done, len(jobs))
    return rows


def data_hours(rows: Iterable[BagRow]) -> float:
    """Hours of data analysed in the ``ok`` rows."""
    return float(np.sum([r.duration_s or 0.0 for r in rows if r.status == "ok"])) / 3600.0
