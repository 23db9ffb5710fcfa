"""When the monitor runs a full μ margin check, and the check itself (run in a worker).

A full check (:func:`compute_margins`: Floquet of the identified rotor, then the μ margin of each
uncertain set, then the linearised boundary of each, :func:`grstab.forecast.boundary_plane`)
takes about half a second; between checks the monitor reads the margin to first order
(:mod:`grstab.forecast`). :class:`MarginScheduler` decides when a new full check is worth it:

- ``first``: ``first_check_after_s`` of data time after the stream started;
- ``period``: ``period_s`` of data time after the last check started;
- ``change``: an abrupt change was detected (:mod:`grstab.changepoint`): at once;
- ``moved``: a deviation the last check was made around has moved by more than
  ``event_sigma`` combined standard deviations, and by at least ``min_move`` (1 %), since;
- ``low_margin``: the first-order margin is below the WARN threshold (the linearisation is least
  trustworthy where it matters most);
- ``request``: asked for (the node's ``~/check_margin``,
  :meth:`grstab.pipeline.MonitorPipeline.request_margin_check`): at the next report, before any
  other reason, also with ``period_s`` 0.

Event checks (all but ``period``, ``change`` and ``request``) keep ``min_spacing_s`` of data time between
check starts. At most one check runs at a time: one that comes due meanwhile waits (events) or
is skipped and counted (period), see :class:`grstab.pipeline.MonitorPipeline`.

The executor is injected: a single-worker process pool in the node, :class:`SynchronousExecutor`
offline (the check runs at the data time it is due), or :class:`DataTimeExecutor` offline with
the check's latency modelled in data time (a node in real time sees the result only once the
check has run: the detection benchmark uses it).
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import signal
import time
from dataclasses import dataclass

import numpy as np

from .model import Rotor

SCHEDULE_REASONS = ("first", "period", "change", "moved", "low_margin", "request")


@dataclass(frozen=True)
class MarginRequest:
    """What one margin check needs (picklable, sent to the worker process).

    ``sets``: (uncertain, 0-based blades) pairs, e.g. ``(("stiffness", (0, 1, 2, 3)), ...)``;
    ``deviations``: uncertain set name -> (N,) the identified deviations the rotor was built from
    (for the boundary planes); empty: the rotor's own nominal. ``reference``: the rotor whose values
    are the unit of the margin's deviations (the design rotor: the monitor's margins are fractions
    of the design values); None: ``rotor``'s own. ``airframe``: what the hub sits on
    (:class:`grstab.model.Airframe`; None: the rotor alone). ``mode_test``: the landing gear's
    tests to run first (:class:`grstab.gear_identify.ModeTestInput`; None: none): they choose the
    hub model the check is made on (:func:`check_margins`), a found mode pooled with the earlier
    tests' of ``mode_fit``, the last outcome (:class:`grstab.gear_identify.ModeFit`); without them,
    ``mode_fit`` chooses it (None: the hub model as it comes).
    """

    rotor: Rotor
    omega: float
    sets: tuple[tuple[str, tuple[int, ...]], ...]
    n_h: int
    method: str
    deviations: tuple[tuple[str, np.ndarray], ...] = ()
    reference: Rotor | None = None
    airframe: object = None
    mode_test: object = None
    mode_fit: object = None


@dataclass(frozen=True)
class UnstableNominal:
    """The margin result when the identified rotor itself is unstable (the μ margin is defined
    around a stable nominal only): no deviation is needed to destabilise it. Same fields as
    :class:`grstab.margin.MarginResult` that the monitor reports: ``margin = 0``,
    ``mu_upper = mu_lower = inf``, ``worst_delta = 0`` (p,), both multipliers the nominal's."""

    floquet_max_multiplier_nominal: float
    worst_delta: np.ndarray
    seconds: float
    margin: float = 0.0
    mu_upper: float = math.inf
    mu_lower: float = math.inf
    bound_gap: float = 0.0
    critical_frequency_rad_s: float = math.nan
    critical_angle_rad: float = math.nan
    floquet_confirmed: bool = True

    @property
    def floquet_max_multiplier_at_worst(self) -> float:
        return self.floquet_max_multiplier_nominal


@dataclass(frozen=True)
class CheckedMargin:
    """One uncertain set's result of a full check: the margin ``result`` and its linearised
    boundary ``plane`` (:class:`grstab.forecast.BoundaryPlane`; None without a worst case);
    ``mode_fit``: the order test's outcome the check ran after (:class:`grstab.gear_identify.ModeFit`,
    run for it or an earlier one; None: none yet)."""

    result: object
    plane: object = None
    mode_fit: object = None


def compute_margins(request: MarginRequest) -> list:
    """The margin of each uncertain set, in order: :func:`grstab.margin.mu_margin` (on
    ``request.airframe`` when there is one), or :class:`UnstableNominal` when the accurate Floquet
    multiplier of the nominal is >= 1."""
    from . import floquet
    from .lft import UncertainLTP
    from .margin import mu_margin  # heavy; imported in the worker

    start = time.perf_counter()
    uncertain, blades = request.sets[0]  # any set has the nominal's monodromy (hammond1974 has no stiffness set)
    monodromy = UncertainLTP(request.rotor, request.omega, uncertain, list(blades), request.reference,
                             request.airframe).rotor_monodromy()
    largest = float(floquet.max_multiplier(monodromy))
    if largest >= 1.0:
        seconds = time.perf_counter() - start
        return [UnstableNominal(largest, np.zeros(len(blades)), seconds) for _, blades in request.sets]
    return [mu_margin(request.rotor, request.omega, uncertain=uncertain, blades=list(blades),
                      n_h=request.n_h, method=request.method, reference=request.reference, airframe=request.airframe)
            for uncertain, blades in request.sets]


def check_margins(request: MarginRequest) -> list[CheckedMargin]:
    """A full check (the worker's job): the landing gear's order and goodness-of-fit tests when
    asked for (``request.mode_test``, pooled with the earlier outcome ``request.mode_fit``; else that outcome; the check's hub model is then
    :meth:`grstab.gear_identify.ModeFit.hub_model`: a found mode puts it on the coupled model with
    the gear fitted jointly with the mode, a hub model that does not fit (or could not be tested
    yet) leaves it on the nominal gear), :func:`compute_margins`, then each set's boundary plane."""
    from .forecast import boundary_plane

    mode_fit = request.mode_test.run(request.mode_fit) if request.mode_test is not None else request.mode_fit
    if mode_fit is not None:
        rotor, airframe = mode_fit.hub_model(request.rotor, request.airframe)
        request = dataclasses.replace(request, rotor=rotor, airframe=airframe)
    deviations = dict(request.deviations)
    checked = []
    for (uncertain, blades), result in zip(request.sets, compute_margins(request)):
        plane = None
        if not isinstance(result, UnstableNominal):
            plane = boundary_plane(request.rotor, request.omega, uncertain, blades, request.n_h, request.method,
                                   result, deviations.get(uncertain, np.zeros(request.rotor.n_blades)),
                                   request.reference, request.airframe)
        checked.append(CheckedMargin(result, plane, mode_fit))
    return checked


def margin_worker_init() -> None:
    """Initializer of the margin worker process: ignore Ctrl-C (the parent shuts the worker down).
    Nothing else may fail here (a pool restarts a worker whose initializer raised, forever)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class SynchronousExecutor:
    """A ``concurrent.futures``-like executor that runs each job at once, in the caller's thread
    (offline analysis: checks happen exactly at the data time they are due)."""

    def submit(self, fn, *args) -> concurrent.futures.Future:
        future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args))
        except Exception as exc:  # delivered through the future, like a pool would
            future.set_exception(exc)
        return future


class _DataTimeFuture:
    """A finished job that reports ``done()`` only once the data clock has passed its ready time."""

    def __init__(self, future: concurrent.futures.Future, ready_s: float, clock):
        self._future, self._ready_s, self._clock = future, ready_s, clock

    def done(self) -> bool:
        return self._clock() >= self._ready_s

    def result(self):
        return self._future.result()


class DataTimeExecutor:
    """Offline executor with the node's latency: each job runs at once (in this thread), but
    its result is delivered only when the data clock ``clock()`` (s) has advanced by the job's
    CPU time times ``time_scale`` (the data seconds that pass per second of computing while a
    node in real time computes; ``time_scale = 1``: real time) plus ``extra_s``. CPU time, not
    wall time: the node's μ worker has a core of its own, and a benchmark on a machine loaded by
    other work must not read its own slowness as the monitor's (checks "failing" on age)."""

    def __init__(self, clock, time_scale: float = 1.0, extra_s: float = 0.0):
        if not (time_scale >= 0.0 and extra_s >= 0.0):
            raise ValueError(f"time_scale and extra_s: must be >= 0, got {time_scale}, {extra_s}")
        self.clock, self.time_scale, self.extra_s = clock, float(time_scale), float(extra_s)

    def submit(self, fn, *args) -> _DataTimeFuture:
        submitted = self.clock()
        start = time.process_time()
        future = SynchronousExecutor().submit(fn, *args)
        latency = (time.process_time() - start) * self.time_scale + self.extra_s
        return _DataTimeFuture(future, submitted + latency, self.clock)


class MarginScheduler:
    """Decides when a full check is due (see the module docstring); all times are data time (s).

    ``period_s``: regular checks (0: none, and no event checks either); ``min_spacing_s``:
    between event-triggered check starts; ``event_sigma``: how far (in combined standard
    deviations) a deviation must move to trigger one, ``min_move`` how much at least (relative);
    ``first_check_after_s``: identification
    data needed for the first check.
    """

    def __init__(self, period_s: float, min_spacing_s: float = 2.0, event_sigma: float = 4.0,
                 first_check_after_s: float = 2.0, min_move: float = 0.01):
        self.period_s = float(period_s)
        self.min_move = float(min_move)
        self.min_spacing_s = float(min_spacing_s)
        self.event_sigma = float(event_sigma)
        self.first_check_after_s = float(first_check_after_s)
        self.reset()

    def reset(self) -> None:
        """Forget the stream (start, time reset)."""
        self.last_start = -math.inf
        self._first_stamp = math.nan
        self._checked = None  # IdentificationResult the last check was made around
        self._change_pending = False
        self.request_pending = False

    def change_detected(self) -> None:
        """An abrupt change: the next :meth:`due` asks for a check regardless of spacing."""
        self._change_pending = True

    def request(self) -> None:
        """A check asked for: the next :meth:`due` says ``"request"`` (whatever the period and spacing)."""
        self.request_pending = True

    def due(self, stamp: float, identified, low_margin: bool, rotor_moved: bool = False) -> str | None:
        """The reason a check is due at ``stamp`` for the rotor ``identified`` now, or None;
        ``rotor_moved``: the rotor a check would be made around has gained or lost a deviation."""
        if self.request_pending:
            return "request"
        if self.period_s <= 0.0:
            return None
        if math.isnan(self._first_stamp):
            self._first_stamp = float(stamp)
        if self._change_pending:
            return "change"
        if self._checked is None:
            return "first" if stamp >= self._first_stamp + self.first_check_after_s - 1e-9 else None
        if stamp >= self.last_start + self.period_s:
            return "period"
        if stamp < self.last_start + self.min_spacing_s:
            return None
        if low_margin:
            return "low_margin"
        return "moved" if rotor_moved or self._moved(identified) else None

    def started(self, stamp: float, identified) -> None:
        """A check started at ``stamp`` around ``identified``."""
        self.last_start = float(stamp)
        self._checked = identified
        self._change_pending = self.request_pending = False

    def skipped(self, stamp: float) -> None:
        """A regular check came due while one ran: the period restarts, the rotor the running
        check was made around stays the reference for ``moved``."""
        self.last_start = float(stamp)

    def _moved(self, identified) -> bool:
        before = self._checked
        for now_dev, now_std, was_dev, was_std in (
                (identified.stiffness_deviation, identified.stiffness_std, before.stiffness_deviation, before.stiffness_std),
                (identified.damping_deviation, identified.damping_std, before.damping_deviation, before.damping_std)):
            moved = np.abs(now_dev - was_dev)
            if np.any((moved > self.event_sigma * np.hypot(now_std, was_std)) & (moved >= self.min_move)):
                return True
        return False
