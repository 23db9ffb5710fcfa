"""gr_monitor_node: the online ground-resonance stability monitor.

A thin ROS 2 adapter around :class:`grstab.pipeline.MonitorPipeline` (ingest validation, blade
identification, sliding-window LCE, μ scheduling and the diagnostics levels all live in the
``grstab`` core; see docs/gr_monitor.md). This node converts messages, declares the parameters
and runs the μ checks in a single worker process.

Topics and QoS (names and QoS from the one table, :data:`grstab.outputs.TOPICS`: ``gr/...``
names are relative, resolved in the node's namespace; ``/diagnostics`` is absolute, as REP-107
defines it, and the status names say which monitor: ``"<fully qualified node name>: <task>"``):

- in ``gr/rotor_state`` (gr_stability_msgs/RotorState): **reliable, keep_all**, volatile: every
  sample matters to the identification and the LCE. The simulator publishes keep_all in bursts
  (one batch per tick); a keep_all reader that falls behind holds the writer back (back-pressure)
  instead of losing samples, so bursts and a slow moment never cost data. (A keep_last publisher
  bounds what is kept by its own depth.)
- out ``gr/stability/lce`` (LyapunovSpectrum) every ``1 / lce_rate_hz`` s of data time:
  **reliable, volatile, depth 10** (a stream; a late subscriber waits for the next one).
- out ``gr/stability/margin`` (StabilityMargin), one per uncertain set per check:
  **reliable, transient_local, depth 2** (one per set, so a late dashboard gets the latest
  stiffness *and* damping margin).
- out ``gr/blade_health`` (BladeHealth) with every LCE report: **reliable, transient_local, depth 1**.
- out ``gr/monitor/config`` (std_msgs/String, JSON: :func:`grstab.ros.params.configuration`) at
  start and after every accepted parameter change: **reliable, transient_local, depth 1** (a
  recorder or dashboard that starts late gets what the monitor runs on).
- out ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) at 1 Hz: **reliable, volatile, depth 10**
  (the REP-107 convention, what diagnostic_aggregator and rqt_robot_monitor subscribe to), and
  the same array latched on ``gr/monitor/diagnostics``: **reliable, transient_local, depth 1**
  (a dashboard that starts late sees the last levels at once).

Services (names and types from :data:`grstab.outputs.SERVICES`; ``~/`` is under the node's fully
qualified name, ``/rotor1/gr_monitor/check_margin`` for the monitor in ``/rotor1``):

- ``~/check_margin`` (gr_stability_msgs/CheckMargin): a full μ check now, on the rotor identified
  at the next report, in the worker like the periodic ones; the callback is a coroutine that
  awaits the check's result, in a reentrant callback group of its own, so the single-threaded
  executor goes on taking samples meanwhile (rclpy runs an awaiting callback as a task, resumed
  at each executor wake-up; one in the default group would hold that group until done). Answered
  ``success = false`` with the reason when no check can run (nothing identified yet, one already
  running, no input) or none comes back (failed, time reset, input stopped, ``margin_timeout_s``).
- ``~/reset_identification`` (std_srvs/Trigger): forget the identification and start over
  (:meth:`grstab.pipeline.MonitorPipeline.reset_identification`), logged.

The 1 Hz diagnostics timer runs on the steady clock, so that STALE is reported when input (and
with it a simulator's ``/clock``) stops. Report stamps are the stamps of the data used.
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import time
from concurrent.futures.process import BrokenProcessPool

from diagnostic_msgs.msg import DiagnosticArray
from gr_stability_msgs.msg import RotorState
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from std_msgs.msg import String

from grstab import outputs, pipeline
from grstab.model import DAMPER_LAWS, RotorDescriptionError
from grstab.diagnostics import STABILITY
from grstab.pipeline import (EventReport, MarginCheckUnavailable, MarginReport, MonitorConfig, MonitorPipeline,
                             ParameterSpec, margin_worker_init)
from grstab.presets import load_rotor
from grstab.rotor_state_input import stage_serialized
from grstab.ros import node_main, params, topics
from grstab.ros.waiting import WAIT_LOG_PERIOD_S, WaitLog, node_names

DIAGNOSTICS_PERIOD_S = 1.0  # REP-107: about 1 Hz
MAX_SAMPLES_PER_WAKEUP = 250  # a quarter of a second of 1 kHz input per executor wake-up
POLL_PERIOD_S = 0.2  # steady clock: process samples left staged, collect finished margin checks


class MarginWorker:
    """A single worker process for the μ checks (the μ code holds the GIL for seconds).

    ``submit`` returns a ``concurrent.futures.Future``. A worker that dies (killed, out of
    memory) fails its running check with ``BrokenProcessPool`` (the pipeline counts it as a
    margin failure) and is replaced at the next submit, so later checks go on. ``close``
    terminates the worker at once (a running check is abandoned): Ctrl-C never waits for μ.
    """

    def __init__(self):
        self.restarts = 0
        self._executor = self._new_executor()
        self._running: tuple[concurrent.futures.Future, float] | None = None  # (future, time.monotonic() at submit)

    @staticmethod
    def _new_executor() -> concurrent.futures.ProcessPoolExecutor:
        return concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                                      initializer=margin_worker_init)

    def submit(self, fn, *args) -> concurrent.futures.Future:
        try:
            future = self._executor.submit(fn, *args)
        except BrokenProcessPool:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = self._new_executor()
            self.restarts += 1
            future = self._executor.submit(fn, *args)
        self._running = (future, time.monotonic())
        return future

    def abandon_if_older_than(self, timeout_s: float) -> bool:
        """Stop the worker when the running check has taken more than ``timeout_s`` (a hung
        check would otherwise block every later one); the check then fails with
        ``BrokenProcessPool`` and the next submit starts a new worker. True if it did."""
        if self._running is None:
            return False
        future, started = self._running
        if future.done():
            self._running = None
            return False
        if time.monotonic() - started <= timeout_s:
            return False
        self._terminate()
        self._running = None
        return True

    def _terminate(self) -> None:
        # ProcessPoolExecutor has no public terminate: stop its (private) worker processes directly
        for process in list((self._executor._processes or {}).values()):
            process.terminate()

    def close(self) -> None:
        self._terminate()
        self._executor.shutdown(wait=False, cancel_futures=True)


NODE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("preset", "sanches2013", "-", "Rotor description: a preset name (sanches2013, hammond1974) or "
                  "the path of a YAML rotor description; the blade count follows from it", read_only=True),
    ParameterSpec("damper_law", "", "-", "Lag damper law of every blade; empty = as in the rotor description",
                  choices=("", *DAMPER_LAWS), read_only=True),
    ParameterSpec("cl_ratio", 1.0, "-", "Saturated damper: zero-rate slope C_L as a fraction of the linear C_d",
                  0.0, 1.0, read_only=True),
    ParameterSpec("hardware_id", "", "-", "hardware_id of the diagnostics statuses (which rotor); empty = the "
                  "node's namespace (rotor1 for /rotor1), in the root namespace the rotor description's name",
                  read_only=True),
    ParameterSpec("margin_timeout_s", 120.0, "s", "Wall time after which a running mu check is abandoned (its "
                  "worker process restarted)", 1.0, 3600.0),
    ParameterSpec("input_period_s", 0.1, "s", "Shortest wall time between two takes of the rotor-state input: "
                  "samples that arrive meanwhile wait in the subscription and are processed together (fewer "
                  "executor wake-ups; reports leave up to about this much later); 0 = no wait between takes; "
                  "at most half of stale_timeout_s", 0.0, 0.25),
    ParameterSpec(params.STRICT_PARAMETERS, True, "-", "Refuse to start on a parameter override (-p or a params "
                  "file) of a name the node does not declare, which would otherwise run on that parameter's default; "
                  "false: warn and start", read_only=True),
)
"""The node's own parameters (the rotor, the diagnostics' hardware_id, the worker's timeout, its input pacing,
what an unknown parameter does)."""
PARAMETERS = NODE_PARAMETERS + pipeline.PARAMETERS
"""Everything the node declares: its own parameters and the pipeline's (:data:`grstab.pipeline.PARAMETERS`)."""


@dataclasses.dataclass(frozen=True)
class PendingCheck:
    """A ``~/check_margin`` call being answered: the future its callbacks await (the response's
    fields) and the pipeline's counters when it was asked, which tell what became of its check."""

    answer: Future
    asked_s: float  # time.monotonic()
    started: int  # pipeline.margin_reasons["request"]
    failures: int  # pipeline.margin_failures
    time_resets: int  # pipeline.time_resets


def check_input_period(input_period_s: float, config: MonitorConfig) -> None:
    """ValueError unless ``input_period_s`` is at most half of ``stale_timeout_s``: the input is
    taken once per period, so the age of the newest message reaches a period between two takes."""
    if 2.0 * input_period_s > config.thresholds.stale_timeout_s:
        raise ValueError(f"input_period_s: must be at most half of stale_timeout_s "
                         f"({config.thresholds.stale_timeout_s:g} s), got {input_period_s:g}")


def default_hardware_id(namespace: str, rotor_name: str) -> str:
    """The rotor a monitor in ``namespace`` watches: the namespace without its leading slash
    (``/rotor1`` -> ``rotor1``), or the rotor description's name in the root namespace."""
    return namespace.strip("/") or rotor_name


class MonitorNode(Node):
    """Subscribes the measured rotor state, publishes stability, margin, blade health, diagnostics."""

    NODE_NAME = "gr_monitor"
    EXECUTABLE = "gr_monitor_node"
    PARAMETERS = PARAMETERS
    SUMMARY = ("The ground-resonance stability monitor: subscribes gr/rotor_state, publishes gr/stability/lce, "
               "gr/stability/margin, gr/blade_health, /diagnostics, gr/monitor/diagnostics and gr/monitor/config.")

    def __init__(self):
        super().__init__(self.NODE_NAME)
        params.declare(self, self.PARAMETERS)
        law = self.get_parameter("damper_law").value
        try:
            rotor = load_rotor(self.get_parameter("preset").value)
            if law:
                rotor = rotor.with_damper(law, self.get_parameter("cl_ratio").value)
        except RotorDescriptionError as exc:
            raise ValueError(f"preset: {exc}") from None
        config = MonitorConfig.from_parameters({s.name: self.get_parameter(s.name).value for s in pipeline.PARAMETERS})
        check_input_period(self.get_parameter("input_period_s").value, config)
        self.hardware_id = self.get_parameter("hardware_id").value or default_hardware_id(self.get_namespace(),
                                                                                          rotor.name)
        self.node_name = self.get_fully_qualified_name()
        self.worker = MarginWorker()
        self.pipeline = MonitorPipeline(rotor, config, margin_executor=self.worker)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # names and QoS from grstab.outputs.TOPICS (the same table the bags record)
        self.publishers_by_topic = {
            topic: topics.publisher(self, topic, event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
            for topic in outputs.MONITOR_OUTPUTS}
        self.message_types = {key: topics.message_class(outputs.TOPICS[key].type_name)
                              for key in (outputs.LCE, outputs.MARGIN, outputs.BLADE_HEALTH)}
        # No default QoS-event handlers (incompatible QoS warnings): each is one more waitable that
        # rclpy's executor re-adds to its wait set for every message, which at 1 kHz costs more
        # CPU than the monitor's own work (bench/bench_monitor.py).
        self.state_sub = topics.subscription(
            self, outputs.ROTOR_STATE, self._on_state, raw=True,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=steady)
        self.create_timer(POLL_PERIOD_S, self._process, clock=steady)
        self._margin_request: PendingCheck | None = None
        # Not in the default (mutually exclusive) group, which stays taken while a callback awaits:
        # the samples and timers that bring the check's result must run meanwhile. Under rclpy.spin
        # (node_main.run) the awaiting task is resumed once per executor wake-up; a loop of
        # rclpy.spin_once(node) would busy-wait on it (ros2/rclpy#1405).
        topics.service(self, outputs.CHECK_MARGIN, self._on_check_margin, callback_group=ReentrantCallbackGroup())
        self.reset_service = topics.service(self, outputs.RESET_IDENTIFICATION, self._on_reset_identification)
        self._last_message = -math.inf  # time.monotonic() of the last message / accepted sample
        self._last_valid = -math.inf
        self._logged_rejections = 0
        self._accepted = 0  # pipeline.accepted when last looked at
        self._undecodable = ""  # why the last undecodable message did not decode
        self._input_wait = WaitLog(self.get_logger(), grace_s=WAIT_LOG_PERIOD_S)  # None once input and clock came
        self._publish_config()
        self.add_post_set_parameters_callback(lambda _changed: self._publish_config())
        self.get_logger().info(
            f"monitoring {rotor.name} ({rotor.n_blades} blades, {', '.join(sorted(set(rotor.damper_law)))} dampers): "
            f"LCE window {config.window_s:g} s, margin every {config.margin_period_s:g} s of data "
            f"(n_h {config.n_h}, {config.discretization})")

    # --- parameters -------------------------------------------------------------------------

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate run-time changes with the core; apply all of them or none (with the reason)."""
        changes = {p.name: p.value for p in params}
        values = {**self.pipeline.config.parameters(), **{k: v for k, v in changes.items() if k in
                                                          self.pipeline.config.parameters()}}
        try:
            config = MonitorConfig.from_parameters(values)
            check_input_period(changes.get("input_period_s", self.get_parameter("input_period_s").value), config)
            self.pipeline.reconfigure(config)
        except ValueError as exc:
            self.get_logger().warning(f"rejected parameter change: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # --- input ------------------------------------------------------------------------------

    def _on_state(self, data: bytes) -> None:
        """One executor wake-up: this message and every other one already queued (the simulator
        publishes in batches; taking them here instead of one wait-set round per sample keeps
        rclpy's executor overhead per batch, not per sample). At most MAX_SAMPLES_PER_WAKEUP, so
        that a backlog is worked off in pieces. Between two wake-ups the callback waits out
        ``input_period_s``: timers and parameter services wait up to that long too.
        The subscription is raw: messages arrive serialized and those of one layout are decoded
        together (:func:`grstab.rotor_state_input.stage_serialized`), at a fraction of the cost of
        rclpy's deserialisation into a Python object per message; bytes that are not a
        RotorState are counted (``rejected_undecodable``), not dropped unseen."""
        woke_s = time.monotonic()
        serialized = [data]
        while len(serialized) < MAX_SAMPLES_PER_WAKEUP:
            with self.state_sub.handle:
                taken = self.state_sub.handle.take_message(RotorState, True)
            if taken is None:
                break
            serialized.append(taken[0])
        self._last_message = time.monotonic()
        staged = stage_serialized(self.pipeline, serialized, lambda data: deserialize_message(data, RotorState))
        self._undecodable = staged.undecodable_error or self._undecodable
        if staged.due:
            self._process()
        # Wait out the rest of input_period_s here (the input queues up in the subscription
        # meanwhile): an rclpy executor wake-up costs about a millisecond of CPU, and a 1 kHz
        # publisher would otherwise wake the node for every sample (bench/bench_monitor.py).
        pause_s = woke_s + self.get_parameter("input_period_s").value - time.monotonic()
        if pause_s > 0 and len(serialized) < MAX_SAMPLES_PER_WAKEUP:
            time.sleep(pause_s)

    def _process(self) -> None:
        """Process the staged samples (at each report time, and on the steady poll timer so that
        the last samples before a pause are not held back) and publish what comes out."""
        reports = self.pipeline.process()
        if self.pipeline.accepted > self._accepted:
            self._accepted, self._last_valid = self.pipeline.accepted, time.monotonic()
        self._publish(reports)

    # --- output -----------------------------------------------------------------------------

    def _publish(self, reports) -> None:
        for topic, fields in outputs.report_messages(reports):
            self.publishers_by_topic[topic].publish(outputs.fill_message(self.message_types[topic](), fields))
        for report in reports:
            if isinstance(report, MarginReport):
                self.get_logger().info(f"{report.uncertain} margin {report.result.margin:.2%} at t = {report.stamp:.2f} s "
                                       f"(computed in {report.result.seconds:.2f} s)")
            elif isinstance(report, EventReport) and report.kind == "identification_reset":
                self.get_logger().info(f"identification reset at t = {report.stamp:.3f} s ({report.detail}): "
                                       "starting over from the design rotor")
            elif isinstance(report, EventReport):
                self.get_logger().warning(f"input {report.kind.replace('_', ' ')} at t = {report.stamp:.3f} s: "
                                          f"{report.detail or f'{report.value:.3f} s'}")
        self._answer_margin_request(reports)

    def _publish_config(self) -> None:
        """What the node runs on, latched on gr/monitor/config (at start and after each accepted change)."""
        text = json.dumps(params.configuration(self, self.PARAMETERS))
        self.publishers_by_topic[outputs.MONITOR_CONFIG].publish(String(data=text))

    def _statuses(self) -> list:
        """The pipeline's diagnostics statuses now (input ages on the steady clock)."""
        now = time.monotonic()
        return self.pipeline.statuses(message_age_s=now - self._last_message, valid_age_s=now - self._last_valid)

    def _log_waiting(self) -> None:
        """Until the first rotor state (and, with use_sim_time, the first /clock) arrives: what is
        missing and who publishes it, every few seconds (grstab.ros.waiting)."""
        missing = [self.state_sub.topic_name] if self._last_message == -math.inf else []
        if self.get_parameter("use_sim_time").value and self.get_clock().now().nanoseconds == 0:
            missing.append(outputs.CLOCK)
        if not missing:
            self._input_wait.done(f"input on {self.state_sub.topic_name}")
            self._input_wait = None
            return
        publishers = tuple((topic, tuple(node_names(self.get_publishers_info_by_topic(topic)))) for topic in missing)
        hint = ("start gr_sim_node (real_time:=false publishes /clock) or gr_player_node (publish_clock:=true)"
                if not all(names for _, names in publishers) else
                "nothing sent yet (a publisher that waits for subscribers logs what it waits for)")
        self._input_wait.waiting(publishers, lambda: "waiting for the first message on " + " and on ".join(
            f"{topic} (publishers: {', '.join(names) or 'none'})" for topic, names in publishers) + f"; {hint}")

    def _publish_diagnostics(self) -> None:
        if self._input_wait is not None:
            self._log_waiting()
        timeout_s = self.get_parameter("margin_timeout_s").value
        if self.worker.abandon_if_older_than(timeout_s):
            self.get_logger().error(f"a mu check ran longer than margin_timeout_s = {timeout_s:g} s: abandoned, "
                                    "its worker restarts with the next check")
        self._publish(self.pipeline.poll())
        statuses = self._statuses()
        stamp = self.get_clock().now().nanoseconds * 1e-9
        msg = outputs.fill_message(DiagnosticArray(), outputs.diagnostics_fields(statuses, stamp, self.hardware_id,
                                                                                  self.node_name))
        self.publishers_by_topic[outputs.DIAGNOSTICS].publish(msg)
        self.publishers_by_topic[outputs.DIAGNOSTICS_LATCHED].publish(msg)
        rejected = sum(self.pipeline.rejected.values())
        if rejected > self._logged_rejections:
            counts = ", ".join(f"{k} {v}" for k, v in self.pipeline.rejected.items() if v)
            why = f"; the last undecodable message: {self._undecodable}" if self._undecodable else ""
            self.get_logger().warning(f"rejected {rejected - self._logged_rejections} samples in the last second "
                                      f"(in total: {counts}){why}")
            self._logged_rejections, self._undecodable = rejected, ""

    # --- services ---------------------------------------------------------------------------

    async def _on_check_margin(self, _request, response):
        """``~/check_margin``: ask the pipeline for a check, then await its result. A coroutine:
        rclpy's executor runs it as a task and goes on with the other callbacks (samples, timers)
        while it waits; :meth:`_answer_margin_request` completes the future from them. A call
        while another is being answered waits for the same check."""
        if self._margin_request is None:
            refusal = self._ask_for_margin_check()
            if refusal:
                self.get_logger().info(f"check_margin: no check: {refusal}")
                return outputs.fill_message(response, outputs.margin_check_fields((), self._stability_fields(),
                                                                                   refusal))
        fields = await self._margin_request.answer
        return outputs.fill_message(response, fields)

    def _ask_for_margin_check(self) -> str:
        """Ask the pipeline for a check (a check that has finished is taken first, its result
        published as usual); '' when asked, else why not."""
        self._publish(self.pipeline.poll())
        try:
            self.pipeline.request_margin_check()
        except MarginCheckUnavailable as exc:
            return str(exc)
        p = self.pipeline
        self._margin_request = PendingCheck(Future(), time.monotonic(), p.margin_reasons["request"],
                                            p.margin_failures, p.time_resets)
        self.get_logger().info("check_margin: a mu check starts at the next report")
        return ""

    def _answer_margin_request(self, reports) -> None:
        """Complete a pending ``~/check_margin`` call: with its check's margin reports (reason
        ``request``) when they are among ``reports``, or with why none will come (at the latest
        at the next 1 Hz diagnostics, so a call never waits much longer than margin_timeout_s)."""
        pending = self._margin_request
        if pending is None:
            return
        checked = [r for r in reports if isinstance(r, MarginReport) and r.reason == "request"]
        failure = "" if checked else self._margin_request_failure(pending)
        if checked or failure:
            self._finish_margin_request(checked, failure)

    def _finish_margin_request(self, checked, failure: str) -> None:
        if failure:
            self.get_logger().warning(f"check_margin: no result: {failure}")
        answer, self._margin_request = self._margin_request.answer, None
        answer.set_result(outputs.margin_check_fields(checked, self._stability_fields(), failure))

    def _margin_request_failure(self, pending: PendingCheck) -> str:
        """Why the pending call's check will give no result ('' while it still may)."""
        p, now = self.pipeline, time.monotonic()
        if p.margin_failures > pending.failures:
            return f"the mu check failed: {p.last_margin_error}"
        if p.time_resets > pending.time_resets:
            return "a time reset (the stream restarted): the check's data were discarded"
        stale_s = p.config.thresholds.stale_timeout_s
        if p.margin_reasons["request"] == pending.started and now - self._last_valid > stale_s:
            return f"no valid input for more than stale_timeout_s = {stale_s:g} s: the check starts at a report, " \
                   "which needs samples"
        timeout_s = self.get_parameter("margin_timeout_s").value
        if now - pending.asked_s > timeout_s:
            return f"no result within margin_timeout_s = {timeout_s:g} s"
        return ""

    def _stability_fields(self) -> dict:
        """The stability status now, as /diagnostics carries it."""
        stability = next(s for s in self._statuses() if s.name == STABILITY)
        return outputs.status_fields(stability, self.hardware_id, self.node_name)

    def _on_reset_identification(self, _request, response):
        """``~/reset_identification``: the pipeline starts over from the design rotor (an event, logged)."""
        self.pipeline.reset_identification(requested_by=self.reset_service.service_name)
        if self._margin_request is not None:
            self._finish_margin_request([], "the identification was reset before the check came back")
        self._publish(self.pipeline.poll())
        stamp = self.pipeline.data_time
        at = f"at t = {stamp:.3f} s of data" if math.isfinite(stamp) else "before any sample"
        response.success = True
        response.message = f"identification reset {at}: starting over from the design rotor on the samples that follow"
        return response

    def close(self, code: int) -> int:
        self.worker.close()
        return code


def main(args=None):
    return node_main.run(MonitorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
