"""Offline analysis of a recorded bag: the monitor pipeline on its rotor-state topic, without DDS.

:func:`analyze_bag` reads ``/gr/rotor_state`` from a bag (:class:`grstab.bag.BagReader`), feeds
the decoded samples to :class:`grstab.pipeline.MonitorPipeline` exactly as the node does
(``append`` / ``process``), with the μ checks run by a :class:`~grstab.pipeline.SynchronousExecutor`
(each check at the data time it is due, so a run is deterministic), and writes a new bag
(:class:`grstab.bag.BagWriter`) holding:

- the input's ``/gr/rotor_state`` and ``/gr/sim/truth`` as recorded (raw bytes, schemas, QoS), so
  the output is self-contained;
- the results on the node's topics (:data:`grstab.outputs.RESULT_TOPICS`): LCE and blade health at
  every report, one margin message per uncertain set per check, and ``/diagnostics`` every
  :data:`DIAGNOSTICS_PERIOD_S` of data time (and once at the end of the data).

Results are stamped with the data time they describe and logged at the log time of the newest
rotor-state message processed when they came out (diagnostics in a gap: that log time advanced by
the data time since). Diagnostics ages (``message_age_s``, ``valid_age_s``) are measured in data
time; in a gap the 1 Hz statuses continue until the input reads STALE, then resume with the data.
"""
from __future__ import annotations

import json
import math
import pathlib
import shutil
import time
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .bag import BagReader, BagWriter, MessageDefinition
from .bag.errors import BagError
from .bag.rotor_state_cdr import decode_rotor_states
from .model import Rotor
from .outputs import (DIAGNOSTICS, RESULT_TOPICS, ROTOR_STATE, SIM_TRUTH, TOPICS, diagnostics_fields, report_messages,
                      stamp_seconds)
from .pipeline import (STAGE_CAPACITY, TIME_EPS, InputStats, MonitorConfig, MonitorPipeline, SampleBatch,
                       SynchronousExecutor)
from .presets import PRESETS, preset
from .report import PLOT_SAMPLES, SERIES_TOPICS, BagSeries, series_from_messages

DIAGNOSTICS_PERIOD_S = 1.0
"""Data time between two ``/diagnostics`` arrays (REP-107: about 1 Hz, as the node)."""
COPIED_TOPICS = (ROTOR_STATE, SIM_TRUTH)
OUTPUT_SUFFIX = "_analysis"
DECODE_BLOCK = 1000
"""Rotor-state messages decoded together (at most; a message of another topic ends a block)."""


@dataclass(frozen=True)
class AnalysisResult:
    """What :func:`analyze_bag` did: the output bag, the rotor and settings used, the messages
    read and written, the pipeline's input counters at the end, the data time covered (s) and the
    wall-clock time it took (s)."""

    output: pathlib.Path
    rotor: Rotor
    config: MonitorConfig
    rotor_state_messages: int
    written: dict
    input: InputStats
    margin_checks: int
    margin_skipped: int
    margin_failures: int
    data_s: float
    wall_s: float
    rotor_mismatch: str = ""  # what the forced rotor contradicts in the bag's sim truth ("" if nothing)
    series: BagSeries | None = None
    """The output bag's suite topics as :func:`grstab.report.read_series` reads them, from the
    messages as they were written (the output is not read again)."""

    @property
    def real_time_factor(self) -> float:
        """Data seconds analysed per wall-clock second."""
        return self.data_s / self.wall_s if self.wall_s > 0 else math.inf


def default_output(bag) -> pathlib.Path:
    """``<BAG>_analysis`` next to the bag (a bag directory or a single .mcap file)."""
    path = pathlib.Path(bag)
    name = path.stem if path.suffix == ".mcap" else path.name
    return path.parent / f"{name}{OUTPUT_SUFFIX}"


def _namespace(value):
    """Message fields (nested dicts and lists) as attribute objects, like a decoded message."""
    if isinstance(value, dict):
        return SimpleNamespace(**{k: _namespace(v) for k, v in value.items()})
    if isinstance(value, list):
        return [_namespace(v) for v in value]
    return value


def _stamp_s(msg) -> float:
    return stamp_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec)


def rotor_from_truth(reader: BagReader, check_dampers: bool = True) -> Rotor:
    """The preset named by the bag's first ``/gr/sim/truth`` message; BagError (asking for
    ``--preset``/``--rotor``) when the bag does not say, and with ``check_dampers`` when the
    simulator's damper laws are not the preset's (asking for ``--damper``)."""
    if SIM_TRUTH not in reader.topics or reader.topics[SIM_TRUTH].message_count == 0:
        raise BagError(f"{reader.path} has no {SIM_TRUTH} to take the rotor from: give --preset NAME or --rotor YAML")
    truth = next(iter(reader.messages(SIM_TRUTH))).message
    try:
        name, laws = truth.preset, tuple(truth.damper_law)
    except AttributeError as exc:
        raise BagError(f"{reader.path}: {SIM_TRUTH} is not a SimTruth message ({exc}); give --preset or --rotor") from None
    if name not in PRESETS:
        raise BagError(f"{reader.path}: the simulator ran the rotor {name!r}, which is not a preset "
                       f"({', '.join(sorted(PRESETS))}): give --rotor YAML")
    rotor = preset(name)
    if check_dampers and laws != rotor.damper_law:
        raise BagError(f"{reader.path}: the simulator ran {name} with {', '.join(sorted(set(laws)))} dampers, the "
                       f"preset has {', '.join(sorted(set(rotor.damper_law)))} ones: give --damper LAW (and "
                       f"--cl-ratio, the simulator's)")
    return rotor


TRUTH_CHECKED_FIELDS = ("static_moment", "inertia", "lag_stiffness", "hinge_offset", "hub_mass", "hub_damping",
                        "hub_stiffness")
"""The fields of a given rotor compared with the preset a bag's sim truth names (rtol 1e-6)."""


def rotor_contradiction(reader: BagReader, rotor: Rotor) -> str:
    """What ``rotor`` contradicts in the bag's first ``/gr/sim/truth`` message, as one phrase; ""
    when nothing does (or the bag has no usable truth: a real rotor's recording).

    Compared: the blade count, the damper laws, the nominal damper slopes (the truth's
    ``damper_slope / (1 + damping_deviation)``, blades with a damper left) and, when the truth
    names a preset, the fields of :data:`TRUTH_CHECKED_FIELDS` of that preset. A rotor equal to the
    simulated one under another name (a YAML copy of a preset) contradicts nothing."""
    if SIM_TRUTH not in reader.topics or reader.topics[SIM_TRUTH].message_count == 0:
        return ""
    truth = next(iter(reader.messages(SIM_TRUTH))).message
    try:
        name, laws = str(truth.preset), tuple(truth.damper_law)
        slope = np.asarray(truth.damper_slope, dtype=float)
        remaining = 1.0 + np.asarray(truth.damping_deviation, dtype=float)
    except (AttributeError, TypeError, ValueError):
        return ""
    if len(laws) != rotor.n_blades:
        return (f"the simulator ran {name} with {len(laws)} blades ({SIM_TRUTH}), the given rotor {rotor.name} "
                f"has {rotor.n_blades}")
    differ = []
    if name in PRESETS:
        reference = preset(name)
        differ = [f for f in TRUTH_CHECKED_FIELDS
                  if not np.allclose(getattr(rotor, f), getattr(reference, f), rtol=1e-6, atol=0.0)]
    if slope.shape == remaining.shape == (rotor.n_blades,):
        left = remaining > 1e-9
        if not np.allclose(slope[left] / remaining[left], rotor.lag_damping[left], rtol=1e-6, atol=1e-9):
            differ.append("lag_damping")
    if laws != rotor.damper_law:
        differ.append(f"damper_law (the simulator's: {', '.join(sorted(set(laws)))})")
    if not differ:
        return ""
    return f"the simulator ran {name} ({SIM_TRUTH}); the given rotor {rotor.name} differs in {', '.join(differ)}"


def check_rotor_state(reader: BagReader) -> None:
    """BagError unless the bag has ``/gr/rotor_state`` messages of the RotorState type."""
    expected = TOPICS[ROTOR_STATE].type_name
    if ROTOR_STATE not in reader.topics:
        raise BagError(f"{reader.path} has no {ROTOR_STATE} (it has: {', '.join(reader.topics) or 'no topics'})")
    topic = reader.topics[ROTOR_STATE]
    if topic.type != expected:
        raise BagError(f"{reader.path}: {ROTOR_STATE} holds {topic.type}, not {expected}")
    if topic.message_count == 0:
        raise BagError(f"{reader.path}: {ROTOR_STATE} has no messages")
    first = next(iter(reader.messages(ROTOR_STATE))).message
    missing = [name for name in ROTOR_STATE_FIELDS if not hasattr(first, name)]
    if missing:
        raise BagError(f"{reader.path}: the {ROTOR_STATE} messages do not have the RotorState fields "
                       f"{', '.join(missing)} (their stored schema is not this suite's)")


ROTOR_STATE_FIELDS = ("header", "azimuth", "omega", "lag_angle", "lag_rate", "lag_acceleration",
                      "hub_displacement", "hub_velocity", "hub_acceleration")


class _Run:
    """One pass over a bag: feeds the pipeline, writes copies and results, ticks diagnostics.

    Rotor-state samples are gathered into :class:`~grstab.pipeline.SampleBatch` chunks (up to a
    diagnostics tick or :data:`~grstab.pipeline.STAGE_CAPACITY` samples) for
    :meth:`~grstab.pipeline.MonitorPipeline.ingest`; a sample whose arrays do not fit the rotor
    goes through :meth:`~grstab.pipeline.MonitorPipeline.append`, which rejects and counts it
    as the node would. The copies of a chunk's messages are written after it is processed, each
    followed by the results whose stamp is that sample's, so the output is in log-time order.
    """

    def __init__(self, reader: BagReader, writer: BagWriter, pipeline: MonitorPipeline, hardware_id: str):
        self.reader, self.writer, self.pipeline, self.hardware_id = reader, writer, pipeline, hardware_id
        self.period = DIAGNOSTICS_PERIOD_S
        self.n_blades = pipeline.rotor.n_blades
        self.tick = None  # index of the next diagnostics time (tick * period), set by the first sample
        self.pending: list[tuple] = []  # (message, stamp or None, values row or None), not yet written
        self.rows = 0  # rotor-state rows in pending
        self.last_stamp = -math.inf  # stamp of the last rotor-state message read (s)
        self.last_log_ns = 0  # its log time
        self.last_valid = -math.inf  # newest stamp when accepted samples last grew
        self.time_resets = 0
        self.samples = 0
        self.first_stamp = math.nan
        # the suite topics as written, for the summary (report.series_from_messages)
        self.series_rows: dict[str, list] = {t: [] for t in SERIES_TOPICS}
        self.state_total = reader.topics[ROTOR_STATE].message_count
        self.stride = max(1, math.ceil(self.state_total / PLOT_SAMPLES))  # as report.read_series
        self.decoders = {t: reader.decoder(t) for t in (ROTOR_STATE, SIM_TRUTH) if t in reader.topics}

    def run(self, topics) -> None:
        """Read the bag once, raw; rotor-state messages are decoded in blocks (:meth:`_samples`)."""
        block: list = []
        for item in self.reader.messages(topics, decode=False):
            if item.topic == ROTOR_STATE:
                block.append(item)
                if len(block) >= DECODE_BLOCK:
                    self._samples(block)
                    block = []
                continue
            if block:  # the samples before this message first: the output stays in log-time order
                self._samples(block)
                block = []
            if item.topic == SIM_TRUTH:
                self.series_rows[SIM_TRUTH].append(self._decode(item.data, SIM_TRUTH))
            self.pending.append((item, None, None))
        self._samples(block)
        self._flush()
        if self.samples:
            self._diagnostics(self.last_stamp, self.last_log_ns)

    def _samples(self, items: list) -> None:
        """Decode consecutive rotor-state messages in bulk (:func:`~grstab.bag.rotor_state_cdr.decode_rotor_states`)
        and take each one in order; a message of another layout goes through the schema's decoder."""
        if not items:
            return
        arrays, index = decode_rotor_states([item.data for item in items], self.n_blades)
        if arrays is not None:
            sec, nanosec = arrays.sec, arrays.nanosec
            rows = np.column_stack([arrays.stamps_s, arrays.azimuth, arrays.omega, arrays.measured()])
        for item, k in zip(items, index.tolist()):
            if k < 0:
                try:
                    msg = self._decode(item.data)
                except BagError:  # bytes that are not a RotorState: counted, as the node counts them
                    self._write_alone(item)
                    self.pipeline.reject_undecodable()
                    continue
                fields = self._fields(msg)
                self._sample(item, fields, (msg.header.stamp.sec, msg.header.stamp.nanosec))
                continue
            row = rows[k]
            fields = (float(row[0]), row[1], row[2], arrays.lag_angle[k], arrays.lag_rate[k],
                      arrays.lag_acceleration[k], arrays.hub_displacement[k], arrays.hub_velocity[k],
                      arrays.hub_acceleration[k])
            self._sample(item, fields, (int(sec[k]), int(nanosec[k])), row)

    def _fields(self, msg) -> tuple:
        """The sample's values in the order of :meth:`MonitorPipeline.append`."""
        try:
            return (_stamp_s(msg), msg.azimuth, msg.omega, msg.lag_angle, msg.lag_rate, msg.lag_acceleration,
                    msg.hub_displacement, msg.hub_velocity, msg.hub_acceleration)
        except AttributeError as exc:
            raise BagError(f"{self.reader.path}: {ROTOR_STATE} messages do not have the RotorState fields "
                           f"({exc}); its stored schema is not gr_stability_msgs/msg/RotorState's") from None

    def _decode(self, data: bytes, topic: str = ROTOR_STATE):
        """One message decoded with its stored schema (BagError when its bytes do not match it)."""
        try:
            return self.decoders[topic](data)
        except Exception as exc:  # noqa: BLE001 - bytes that do not match the schema
            raise BagError(f"{self.reader.path}: a message on {topic} does not decode with its schema "
                           f"({type(exc).__name__}: {exc})") from None

    def _sample(self, item, fields: tuple, sec_ns: tuple[int, int], row=None) -> None:
        """One rotor-state sample: ``fields`` as :meth:`_fields`, ``sec_ns`` its header stamp's
        (sec, nanosec); ``row`` its measurement row (stamp, azimuth, omega, [q, q', q'']) when the
        arrays fit the rotor (else built or rejected here)."""
        stamp, _, _, lag, lag_rate, lag_acc, hub, hub_rate, hub_acc = fields
        if self.tick is None:
            self.first_stamp = stamp
            self.tick = math.floor(stamp / self.period + TIME_EPS) + 1
        self._ticks_before(stamp, item.log_time_ns)
        if self.samples % self.stride == 0:
            header = SimpleNamespace(stamp=SimpleNamespace(sec=sec_ns[0], nanosec=sec_ns[1]))
            self.series_rows[ROTOR_STATE].append(SimpleNamespace(header=header, lag_angle=lag, hub_displacement=hub))
        self.samples += 1
        self.last_stamp, self.last_log_ns = stamp, item.log_time_ns
        n = self.n_blades
        # an empty lag rate or acceleration is an absent channel (docs/sensors.md): NaN, as the pipeline stages it
        lag_rate, lag_acc = (values if len(values) else [math.nan] * n for values in (lag_rate, lag_acc))
        if row is None and not (len(lag) == len(lag_rate) == len(lag_acc) == n
                                and len(hub) == len(hub_rate) == len(hub_acc) == 2):
            self._write_alone(item)
            self.pipeline.append(*fields)  # rejected (wrong_length) and counted by the pipeline
            return
        if row is None:  # the measurement layout [q, q', q''] of SampleBatch.from_measured, q = [hub x, y, lag 1..N]
            row = [stamp, fields[1], fields[2], *hub, *lag, *hub_rate, *lag_rate, *hub_acc, *lag_acc]
        self.pending.append((item, stamp, row))
        self.rows += 1
        if self.rows >= STAGE_CAPACITY:
            self._flush()

    def _write_alone(self, item) -> None:
        """Write a rotor-state message the pipeline rejects before staging, after the samples
        before it, so that the output stays in log-time order."""
        self._flush()
        self.pending.append((item, None, None))
        self._flush()

    def _ticks_before(self, stamp: float, log_ns: int) -> None:
        """Diagnostics at every tick up to ``stamp`` (the samples before each one processed first)."""
        stale_after = self.pipeline.config.thresholds.stale_timeout_s + self.period
        while stamp >= self.tick * self.period - TIME_EPS:
            t = self.tick * self.period
            if t > self.last_stamp + stale_after and stamp > t + self.period:  # deep in a gap: skip ahead
                self.tick = math.floor(stamp / self.period + TIME_EPS)
                t = self.tick * self.period
            self._flush()
            gap_log = self.last_log_ns + max(0, round((t - self.last_stamp) * 1e9))
            self._diagnostics(t, min(gap_log, log_ns))
            self.tick += 1

    def _flush(self) -> None:
        """Process the pending samples; write the pending messages, each followed by its results."""
        pending, self.pending, self.rows = self.pending, [], 0
        rows = [row for _, _, row in pending if row is not None]
        accepted = self.pipeline.accepted
        by_stamp: dict[float, list] = {}
        if rows:
            try:
                values = np.array(rows, dtype=float)
            except (TypeError, ValueError) as exc:
                raise BagError(f"{self.reader.path}: {ROTOR_STATE} messages do not hold RotorState values "
                               f"({exc})") from None
            batch = SampleBatch.from_measured(values[:, 0], values[:, 1], values[:, 2], values[:, 3:])
            for report in self.pipeline.ingest(batch):
                by_stamp.setdefault(report.stamp, []).append(report)
        for item, stamp, _ in pending:
            self.writer.write(item.topic, item.data, item.log_time_ns, item.publish_time_ns)
            self._write_results(by_stamp.pop(stamp, ()), item.log_time_ns)
        for reports in by_stamp.values():  # stamps of no pending sample (none expected)
            self._write_results(reports, self.last_log_ns)
        if self.pipeline.accepted > accepted:
            self.last_valid = self.last_stamp
        if self.pipeline.time_resets > self.time_resets:  # a looped or restarted stream: new schedule
            self.time_resets = self.pipeline.time_resets
            self.last_valid = self.last_stamp
            self.tick = math.floor(self.last_stamp / self.period + TIME_EPS) + 1

    def _write_results(self, reports, log_ns: int) -> None:
        for topic, fields in report_messages(reports):
            self._write(topic, fields, log_ns)

    def _write(self, topic: str, fields: dict, log_ns: int) -> None:
        self.writer.write_message(topic, fields, log_ns)
        self.series_rows[topic].append(_namespace(fields))

    def series(self) -> BagSeries:
        """The output's suite topics (:class:`~grstab.report.BagSeries`) from the messages written."""
        return series_from_messages(self.series_rows, self.state_total)

    def _diagnostics(self, t: float, log_ns: int) -> None:
        statuses = self.pipeline.statuses(message_age_s=max(t - self.last_stamp, 0.0),
                                          valid_age_s=max(t - self.last_valid, 0.0))
        self._write(DIAGNOSTICS, diagnostics_fields(statuses, t, self.hardware_id), log_ns)


def analyze_bag(bag, output=None, *, rotor: Rotor | None = None, damper_law: str = "", cl_ratio: float = 1.0,
                config: MonitorConfig = MonitorConfig(), hardware_id: str = "",
                force_rotor: bool = False) -> AnalysisResult:
    """Run the monitor pipeline over ``bag``'s ``/gr/rotor_state`` and write the results into the
    new bag ``output`` (default :func:`default_output`; never overwritten; removed again when the
    analysis fails).

    ``rotor``: the rotor description; None takes the preset named by the bag's ``/gr/sim/truth``.
    ``damper_law`` (non-empty) gives every blade that damper law with ``cl_ratio``, as the node's
    parameters of the same names. ``hardware_id`` of the statuses: default the rotor's name.
    A given rotor that contradicts the bag's sim truth (:func:`rotor_contradiction`) is refused
    with BagError unless ``force_rotor``; forced, the contradiction is in ``rotor_mismatch`` and
    the output bag's custom data.
    Raises BagError for a bag that cannot be analysed, OSError for I/O failures.
    """
    started = time.perf_counter()
    output = pathlib.Path(output) if output is not None else default_output(bag)
    if output.exists() or output.is_symlink():
        raise BagError(f"{output} exists: refusing to overwrite it (give another -o)")
    with BagReader(bag) as reader:
        check_rotor_state(reader)
        given = rotor is not None
        if rotor is None:
            rotor = rotor_from_truth(reader, check_dampers=not damper_law)
        if damper_law:
            rotor = rotor.with_damper(damper_law, cl_ratio)
        mismatch = rotor_contradiction(reader, rotor) if given else ""
        if mismatch and not force_rotor:
            raise BagError(f"{reader.path}: {mismatch}: drop --preset/--rotor to take the bag's rotor, or add "
                           f"--force-rotor to analyse with {rotor.name} anyway")
        pipeline = MonitorPipeline(rotor, config, margin_executor=SynchronousExecutor())
        custom = {"grstab.analyze_bag.source": str(pathlib.Path(bag).resolve()),
                  "grstab.analyze_bag.rotor": rotor.name,
                  "grstab.analyze_bag.parameters": json.dumps(config.parameters(), sort_keys=True)}
        if mismatch:
            custom["grstab.analyze_bag.rotor_mismatch"] = mismatch
        copied = [t for t in COPIED_TOPICS if t in reader.topics]
        writer = BagWriter(output, custom_data=custom)
        try:
            with writer:
                for name in copied:
                    info = reader.topics[name]
                    writer.add_topic(name, info.type, offered_qos_profiles=info.offered_qos_profiles,
                                     definition=MessageDefinition(info.type, reader.schema(name),
                                                                  info.type_description_hash))
                for name in RESULT_TOPICS:
                    writer.add_topic(name, TOPICS[name].type_name, offered_qos_profiles=(TOPICS[name].qos,))
                run = _Run(reader, writer, pipeline, hardware_id or rotor.name)
                run.run(copied)
                written = {name: topic.message_count for name, topic in writer.topics.items()}
        except BaseException:
            shutil.rmtree(output, ignore_errors=True)
            raise
    return AnalysisResult(output=output, rotor=rotor, config=config, rotor_state_messages=run.samples,
                          written=written, input=pipeline.input_stats(), margin_checks=pipeline.margin_checks,
                          margin_skipped=pipeline.margin_skipped, margin_failures=pipeline.margin_failures,
                          data_s=max(run.last_stamp - run.first_stamp, 0.0), wall_s=time.perf_counter() - started,
                          rotor_mismatch=mismatch, series=run.series())
