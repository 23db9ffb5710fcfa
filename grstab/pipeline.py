"""The monitor pipeline: ingest validation, online identification, sliding-window LCE, μ scheduling.

Shared by the ROS node ``gr_monitor_node`` (which only converts messages) and offline analysis
(``grstab analyze-bag``, the tests, the benchmark). Everything runs on *data time* (sample
stamps), so an offline run over recorded data gives the same reports as the node did online.

Flow per accepted sample (see ``docs/gr_monitor.md``):

1. **Ingest** (:mod:`grstab.ingest`: samples wait in a :class:`SampleStage` until a report is
   due, then a :class:`SampleValidator` judges them): each sample is validated in order. Rejected,
   with a counter per reason (:data:`REJECT_REASONS`): a message whose bytes are not a RotorState
   (``undecodable``, counted by the node, which receives them serialized), arrays whose lengths do
   not match the rotor (``wrong_length``), any
   non-finite value (``not_finite``), a magnitude above :data:`MAX_ABS_VALUE` (``implausible``),
   ``Omega`` outside ``[omega_min_fraction, omega_max_fraction] * omega_nominal``
   (``omega_out_of_range``), a stamp not later than the last accepted one
   (``stamp_not_increasing``: out-of-order samples are dropped, there is no reorder buffer).
   ``reset_after_samples`` consecutive backwards stamps that increase among themselves are a
   **time reset** (a restarted simulator, a looped bag): all state is cleared and the stream is
   followed from there. A step longer than ``gap_s`` between accepted samples is a **gap**: the
   LCE window is emptied (its basis kept) and refills; the identification keeps its window (the
   blade equations hold sample by sample, so data on both sides of a gap stay valid; a gap
   longer than ``id_window_s`` empties it by itself).
2. **Identification** (:class:`grstab.identify.SlidingWindowIdentifier`) of every accepted sample.
3. **LCE** (:class:`grstab.lce.SlidingWindowLCE`): every ``lce_decimation``-th accepted sample
   pushes the model Jacobian (:func:`grstab.model.jacobian`) at the identified rotor, the measured
   state, azimuth and speed; the identified rotor is refreshed at every report.
4. **Reports** every ``1 / lce_rate_hz`` s of data time (the first sample at or past each
   multiple of the period): the LCE window estimate and the blade health.
5. **μ margin** every ``margin_period_s`` s of data time: the identified rotor and the current
   Omega go to ``margin_executor`` (stiffness and damping deviations of every blade whose nominal
   value is nonzero, one job); a check that comes due while the previous one still runs is
   skipped and counted; :meth:`MonitorPipeline.request_margin_check` asks for one at the next
   report (the node's ``~/check_margin``). The executor is injected: a single-worker process pool
   in the node, a :class:`SynchronousExecutor` offline (deterministic: the check runs at the data time it is due).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from . import adequacy, diagnostics
from .changepoint import ChangeDetector
from .diagnostics import Status, Thresholds
from .divergence import GrowthMonitor
from .estimate import ChannelReconstruction
from .forecast import MarginForecast, forecast, has_significant_change, trajectory_check
from .gear_identify import GearIdentifier
from .identify import IdentificationResult, SlidingWindowIdentifier
from .ingest import (MAX_ABS_VALUE, MAX_STAMP_S, REJECT_REASONS, STAGE_CAPACITY, SampleBatch,  # noqa: F401 (re-exported)
                     SampleStage, SampleValidator)
from .lce import METHODS as LCE_METHODS
from .lce import SlidingWindowLCE, WindowEstimate, rotor_state_scale
from .model import Rotor, jacobian
from .scheduling import (SCHEDULE_REASONS, CheckedMargin, DataTimeExecutor, MarginRequest,  # noqa: F401 (re-exported)
                         MarginScheduler, SynchronousExecutor, UnstableNominal, check_margins, compute_margins,
                         margin_worker_init)

DISCRETIZATIONS = ("foh", "zoh", "tustin")
TIME_EPS = 1e-9  # s: stamps this close to a report time count as on it (float rounding of k * period)


# --- parameters ------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParameterSpec:
    """One monitor parameter: default, unit, valid range (or choices) and description.

    ``read_only`` parameters shape the pipeline's buffers and are fixed at start; the others
    can change at run time.
    """

    name: str
    default: object
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def check(self, value) -> None:
        """Raise ValueError with the reason if ``value`` is not valid for this parameter."""
        if self.choices:
            if value not in self.choices:
                raise ValueError(f"{self.name}: must be one of {list(self.choices)}, got {value!r}")
            return
        if isinstance(self.default, int) and not (isinstance(value, int) and not isinstance(value, bool)):
            raise ValueError(f"{self.name}: must be an integer, got {value!r}")
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ValueError(f"{self.name}: must be a finite number, got {value!r}")
        if not self.low <= value <= self.high:
            unit = f" {self.unit}" if self.unit != "-" else ""
            raise ValueError(f"{self.name}: must be in [{self.low:g}, {self.high:g}]{unit}, got {value!r}")


_TH = Thresholds()
LCE_COORDINATES = ("si", "energy")

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("sample_rate_hz", 1000.0, "Hz", "expected rotor-state rate; sizes the LCE ring buffer",
                  10.0, 100000.0, read_only=True),
    ParameterSpec("window_s", 10.0, "s", "LCE sliding window length W (several rotor periods)",
                  0.5, 600.0, read_only=True),
    ParameterSpec("lce_exponents", 4, "-", "number of leading exponents computed (economy QR), at most 2(N+2)",
                  1, 64, read_only=True),
    ParameterSpec("lce_method", "cn", "-", "one-step propagator of the QR method", choices=LCE_METHODS,
                  read_only=True),
    ParameterSpec("lce_coordinates", "si", "-",
                  "coordinates of the QR: si (raw SI state) or energy (grstab.lce.rotor_state_scale; steadier "
                  "for windows under 5 s, slower to settle after a start)", choices=LCE_COORDINATES, read_only=True),
    ParameterSpec("lce_decimation", 2, "-", "push every k-th accepted sample to the LCE (QR step = k samples)",
                  1, 100, read_only=True),
    ParameterSpec("lce_pair_tol", 0.02, "1/s", "exponents closer than this are reported pair-averaged",
                  0.0, 10.0, read_only=True),
    ParameterSpec("lce_zero_tol", 0.02, "1/s", "|largest LCE| at most this reads as a limit cycle",
                  0.0, 10.0, read_only=True),
    ParameterSpec("lce_convergence_tol", 0.01, "1/s",
                  "largest change of the largest LCE over the last quarter of a full window to call it converged",
                  0.0, 10.0, read_only=True),
    ParameterSpec("lce_rate_hz", 10.0, "Hz", "LCE and blade-health reports per second of data time",
                  0.1, 100.0),
    ParameterSpec("id_window_s", 10.0, "s", "identification sliding window (data time)", 0.5, 600.0,
                  read_only=True),
    ParameterSpec("id_rate_window_s", 60.0, "s",
                  "longer window whose trend gives the deviations' rates where it is more precise than the "
                  "identification window's own (forecast, lag compensation; 0: off)", 0.0, 3600.0, read_only=True),
    ParameterSpec("id_prior_std", 1.0, "-", "1-sigma width of the zero-mean prior on each relative deviation",
                  0.01, 100.0, read_only=True),
    ParameterSpec("id_instrument_delay", 5, "-", "instrumental variables: the regressors this many samples earlier",
                  1, 1000, read_only=True),
    ParameterSpec("id_model_sigma", 3.0, "-",
                  "an identified deviation enters the LCE/margin model when beyond this many standard deviations",
                  0.0, 100.0, read_only=True),
    ParameterSpec("id_input", "auto", "-",
                  "what the identification runs on (docs/sensors.md): auto = the measured lag rates and accelerations, "
                  "or the lag angles through the model prefilter where either is absent; lag_angle = the prefilter "
                  "always, on the angles fused with any measured lag rates and accelerations (better with real sensors)", choices=("auto", "lag_angle"), read_only=True),
    ParameterSpec("sensor_delay_s", 0.0, "s",
                  "group delay of the acquisition's anti-alias filters, compensated in the azimuth", 0.0, 0.1,
                  read_only=True),
    ParameterSpec("forecast_sigma", 5.0, "-",
                  "the forecast counts a margin as falling when its rate (from the identified trends) is beyond "
                  "this many standard deviations", 0.0, 100.0,
                  read_only=True),
    ParameterSpec("change_threshold", 60.0, "-",
                  "GLR statistic of an abrupt change of a blade's parameters (the blade's identification "
                  "window then restarts at the change)", 1.0, 1e6, read_only=True),
    ParameterSpec("gear_window_s", 60.0, "s",
                  "landing-gear identification window (data time; grstab.gear_identify): the hub stiffness and damping "
                  "per axis, and the order test for an airframe mode on its newest continuous part", 10.0, 3600.0,
                  read_only=True),
    ParameterSpec("gear_mode_false_rate", 1e-4, "-",
                  "false-detection probability of the airframe-mode order test (run with a mu check once half of "
                  "gear_window_s is new data) on data without a mode", 1e-9, 0.1),
    ParameterSpec("margin_period_s", 10.0, "s", "data time between regular mu margin checks (0: no checks)",
                  0.0, 3600.0),
    ParameterSpec("margin_min_spacing_s", 2.0, "s",
                  "least data time between event-triggered mu checks (moved rotor, low margin)", 0.0, 3600.0),
    ParameterSpec("margin_event_sigma", 4.0, "-",
                  "a mu check is triggered when an identified deviation has moved by this many standard "
                  "deviations since the last check", 0.1, 100.0),
    ParameterSpec("margin_deviation_hold_s", 2.0, "s",
                  "an identified blade deviation enters the mu check's rotor once beyond margin_deviation_sigma for "
                  "this long without a break (data time; at once on a blade the change detector found changed)",
                  0.0, 3600.0),
    ParameterSpec("margin_deviation_sigma", 4.0, "-",
                  "standard deviations an identified blade deviation must exceed to enter the mu checks and the "
                  "first-order margins (and id_model_sigma: it must be in the identified model)", 0.0, 100.0),
    ParameterSpec("n_h", 30, "-", "lifting: sub-intervals per rotor period", 4, 400),
    ParameterSpec("discretization", "foh", "-", "lifting: discretisation of each sub-interval",
                  choices=DISCRETIZATIONS),
    ParameterSpec("gap_s", 0.05, "s", "a step between accepted samples longer than this is a gap",
                  0.0005, 60.0),
    ParameterSpec("omega_min_fraction", 0.2, "-", "lowest plausible Omega as a fraction of the nominal speed",
                  0.0, 10.0),
    ParameterSpec("omega_max_fraction", 2.0, "-", "highest plausible Omega as a fraction of the nominal speed",
                  0.0, 10.0),
    ParameterSpec("reset_after_samples", 200, "-",
                  "consecutive backwards (self-consistent) stamps taken as a time reset", 1, 1000000),
    ParameterSpec("margin_warn", _TH.margin_warn, "-", "WARN when the smallest mu margin is below this",
                  0.0, 10.0),
    ParameterSpec("margin_error", _TH.margin_error, "-", "ERROR when the smallest mu margin is below this",
                  0.0, 10.0),
    ParameterSpec("lce_warn", _TH.lce_warn, "1/s", "WARN when the converged largest LCE exceeds -lce_warn",
                  0.0, 100.0),
    ParameterSpec("lce_error", _TH.lce_error, "1/s", "ERROR when the converged largest LCE exceeds +lce_error",
                  0.0, 100.0),
    ParameterSpec("blade_deviation_warn", _TH.blade_deviation_warn, "-",
                  "blade WARN at a significant relative deviation of at least this", 0.0, 10.0),
    ParameterSpec("blade_deviation_error", _TH.blade_deviation_error, "-",
                  "blade ERROR at a significant relative deviation of at least this", 0.0, 10.0),
    ParameterSpec("blade_sigma", _TH.blade_sigma, "-",
                  "a deviation is significant beyond this many standard deviations", 0.0, 100.0),
    ParameterSpec("blade_warn_hold_s", _TH.blade_warn_hold_s, "s",
                  "blade WARN once its finding has held this long without a break (data time)", 0.0, 3600.0),
    ParameterSpec("stale_timeout_s", _TH.stale_timeout_s, "s", "STALE after this long without input",
                  0.01, 3600.0),
    ParameterSpec("input_hold_s", _TH.input_hold_s, "s",
                  "input WARN holds this long (data time) after a rejection, gap or time reset", 0.0, 3600.0),
    ParameterSpec("forecast_warn_s", _TH.forecast_warn_s, "s",
                  "WARN when the forecast puts a margin at 0 within this much time", 0.0, 1e6),
    ParameterSpec("forecast_error_s", _TH.forecast_error_s, "s",
                  "ERROR when the forecast puts a margin at 0 within this much time", 0.0, 1e6),
    ParameterSpec("margin_max_age_s", _TH.margin_max_age_s, "s",
                  "WARN when the newest margin is older than this (data time): checks failing", 0.0, 1e6),
    ParameterSpec("gear_deviation_warn", _TH.gear_deviation_warn, "-",
                  "landing-gear WARN at a significant relative stiffness or damping deviation of an axis of at least this",
                  0.0, 10.0),
    ParameterSpec("gear_sigma", _TH.gear_sigma, "-",
                  "a landing-gear deviation is significant beyond this many standard deviations", 0.0, 100.0),
)
PARAMETER_SPECS = {spec.name: spec for spec in PARAMETERS}
THRESHOLD_NAMES = tuple(f.name for f in dataclasses.fields(Thresholds))


def _default(name):
    return PARAMETER_SPECS[name].default


@dataclass(frozen=True)
class MonitorConfig:
    """Pipeline settings (see :data:`PARAMETERS` for units, ranges and meaning)."""

    sample_rate_hz: float = _default("sample_rate_hz")
    window_s: float = _default("window_s")
    lce_exponents: int = _default("lce_exponents")
    lce_method: str = _default("lce_method")
    lce_coordinates: str = _default("lce_coordinates")
    lce_decimation: int = _default("lce_decimation")
    lce_pair_tol: float = _default("lce_pair_tol")
    lce_zero_tol: float = _default("lce_zero_tol")
    lce_convergence_tol: float = _default("lce_convergence_tol")
    lce_rate_hz: float = _default("lce_rate_hz")
    id_window_s: float = _default("id_window_s")
    id_rate_window_s: float = _default("id_rate_window_s")
    id_prior_std: float = _default("id_prior_std")
    id_instrument_delay: int = _default("id_instrument_delay")
    id_model_sigma: float = _default("id_model_sigma")
    id_input: str = _default("id_input")
    sensor_delay_s: float = _default("sensor_delay_s")
    forecast_sigma: float = _default("forecast_sigma")
    change_threshold: float = _default("change_threshold")
    gear_window_s: float = _default("gear_window_s")
    gear_mode_false_rate: float = _default("gear_mode_false_rate")
    margin_period_s: float = _default("margin_period_s")
    margin_min_spacing_s: float = _default("margin_min_spacing_s")
    margin_event_sigma: float = _default("margin_event_sigma")
    margin_deviation_hold_s: float = _default("margin_deviation_hold_s")
    margin_deviation_sigma: float = _default("margin_deviation_sigma")
    n_h: int = _default("n_h")
    discretization: str = _default("discretization")
    gap_s: float = _default("gap_s")
    omega_min_fraction: float = _default("omega_min_fraction")
    omega_max_fraction: float = _default("omega_max_fraction")
    reset_after_samples: int = _default("reset_after_samples")
    thresholds: Thresholds = field(default_factory=Thresholds)

    def __post_init__(self):
        for spec in PARAMETERS:
            if spec.name not in THRESHOLD_NAMES:
                spec.check(getattr(self, spec.name))
        if self.omega_min_fraction >= self.omega_max_fraction:
            raise ValueError(f"omega_min_fraction: must be below omega_max_fraction ({self.omega_max_fraction}), "
                             f"got {self.omega_min_fraction}")
        steps = self.window_steps
        if steps < 4:
            raise ValueError(f"window_s: {self.window_s} s holds only {steps} LCE steps at {self.sample_rate_hz} Hz "
                             f"and lce_decimation {self.lce_decimation}; need at least 4")

    @property
    def window_steps(self) -> int:
        """LCE ring-buffer length in QR steps."""
        return int(round(self.window_s * self.sample_rate_hz / self.lce_decimation))

    @classmethod
    def from_parameters(cls, values: dict) -> "MonitorConfig":
        """Build from a flat name -> value mapping (missing names take their defaults); raises
        ValueError naming the first invalid parameter."""
        unknown = sorted(set(values) - set(PARAMETER_SPECS))
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown monitor parameter")
        for name, value in values.items():
            PARAMETER_SPECS[name].check(value)
        flat = {f.name: getattr(cls(), f.name) for f in dataclasses.fields(cls) if f.name != "thresholds"}
        flat.update({k: v for k, v in values.items() if k not in THRESHOLD_NAMES})
        th = {k: values.get(k, getattr(Thresholds(), k)) for k in THRESHOLD_NAMES}
        return cls(**flat, thresholds=Thresholds(**{k: float(v) for k, v in th.items()}))

    def parameters(self) -> dict:
        """The flat name -> value mapping (inverse of :meth:`from_parameters`)."""
        flat = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "thresholds"}
        flat.update(dataclasses.asdict(self.thresholds))
        return flat


# --- reports ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class LceReport:
    """A sliding-window LCE reading; ``stamp`` (s): newest sample in the window."""

    stamp: float
    estimate: WindowEstimate


@dataclass(frozen=True)
class HealthReport:
    """Identified blade health; ``stamp`` (s): newest sample used; ``worst_blade`` 1-based, 0: none."""

    stamp: float
    result: IdentificationResult
    worst_blade: int


@dataclass(frozen=True)
class MarginReport:
    """One μ margin result; ``stamp`` (s): newest sample the nominal was identified from;
    ``blades`` 0-based; ``nominal_*_deviation`` (N,) the identified deviations used as nominal."""

    stamp: float
    uncertain: str
    blades: tuple[int, ...]
    result: object  # grstab.margin.MarginResult
    omega: float
    n_h: int
    discretization: str
    nominal_stiffness_deviation: np.ndarray
    nominal_damping_deviation: np.ndarray
    forecast: MarginForecast | None = None
    reason: str = "period"

    @property
    def time_to_instability_s(self) -> float:
        """Forecast time until this margin is gone (s): 0 for an unstable nominal, ``inf`` when
        the margin is not falling."""
        if self.result.floquet_max_multiplier_nominal >= 1.0:
            return 0.0
        return self.forecast.time_to_instability_s if self.forecast else math.inf

    @property
    def time_to_instability_std_s(self) -> float:
        if self.result.floquet_max_multiplier_nominal >= 1.0:
            return 0.0
        return self.forecast.time_to_instability_std_s if self.forecast else math.inf


@dataclass(frozen=True)
class MarginView:
    """The latest margin of one set as the levels see it (:func:`grstab.diagnostics.stability_status`):
    ``margin`` now (first order since the check), the check's nominal multiplier, the forecast and
    ``age_s`` (data time since the check's data)."""

    margin: float
    floquet_max_multiplier_nominal: float
    forecast: MarginForecast | None
    age_s: float


@dataclass(frozen=True)
class EventReport:
    """A stream event: ``kind`` ``"gap"`` (``value``: its length in s), ``"time_reset"``
    (``value``: the backwards jump in s), ``"lce_failure"``, ``"trajectory_failure"`` or
    ``"change_detection_failure"`` (``detail``: the error), ``"change"`` (an abrupt change: ``value`` its time in s,
    ``detail`` the blades) or ``"identification_reset"`` (:meth:`MonitorPipeline.reset_identification`;
    ``value`` NaN, ``detail`` who asked)."""

    stamp: float
    kind: str
    value: float
    detail: str = ""


@dataclass(frozen=True)
class InputStats:
    """Ingest counters; ``rate_hz`` of accepted samples (recent); ``fault_age_s`` data time since
    the last rejection, gap or reset (inf: none)."""

    accepted: int
    rejected: dict
    gaps: int
    last_gap_s: float
    time_resets: int
    rate_hz: float
    fault_age_s: float
    last_fault: str


class MarginCheckUnavailable(RuntimeError):
    """A μ check asked for (:meth:`MonitorPipeline.request_margin_check`) cannot run now; the
    message says why, on one line."""


# --- the pipeline ----------------------------------------------------------------------------

class MonitorPipeline:
    """Ingest, identification, LCE and margin scheduling for one rotor (see the module docstring).

    ``margin_executor``: anything with ``submit(fn, *args) -> Future``; default
    :class:`SynchronousExecutor`.
    """

    def __init__(self, rotor: Rotor, config: MonitorConfig = MonitorConfig(), margin_executor=None):
        if not rotor.omega_nominal > 0.0:
            raise ValueError(f"rotor: omega_nominal must be positive to judge plausible speeds, got {rotor.omega_nominal}")
        if config.lce_exponents > rotor.n_states:
            raise ValueError(f"lce_exponents: at most {rotor.n_states} for a {rotor.n_blades}-blade rotor, "
                             f"got {config.lce_exponents}")
        self.rotor = rotor
        self.config = config
        self.executor = margin_executor if margin_executor is not None else SynchronousExecutor()
        self.stage = SampleStage(rotor.n_dof)
        self.validator = SampleValidator(rotor, config)
        self._out: list = []  # reports not yet handed out, in time order
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)
        self.accepted = 0
        self.gaps = 0
        self.last_gap_s = 0.0
        self.time_resets = 0
        self.margin_skipped = 0
        self.margin_failures = 0
        self.margin_checks = 0
        self.margin_reasons = {reason: 0 for reason in SCHEDULE_REASONS}
        self.changes = 0
        self.identification_resets = 0
        self.scheduler = MarginScheduler(config.margin_period_s, config.margin_min_spacing_s, config.margin_event_sigma,
                                         first_check_after_s=min(2.0, 0.5 * config.id_window_s))
        self.last_margin_error = ""
        self._last_fault_stamp = -math.inf
        self._fault_pending = False
        self._last_fault = "none"
        self._rate_hz = math.nan
        self._margin_future = None
        self._margin_meta = None
        self._generation = 0  # bumped by a time reset: checks started before it are discarded
        self._clear_stream()

    # -- state ------------------------------------------------------------------------------

    def _clear_stream(self) -> None:
        """Forget the stream (start, time reset): identification, LCE, schedules."""
        cfg = self.config
        self._generation += 1
        self._margin_future = None  # a check still running belongs to the old stream (generation check)
        self.identifier = SlidingWindowIdentifier(self.rotor, cfg.id_window_s, cfg.id_prior_std,
                                                  cfg.id_instrument_delay, cfg.id_model_sigma)
        # the rates of a slow drift need a longer baseline than its current value (rate std ~ T^-1.5)
        self.rate_identifier = SlidingWindowIdentifier(self.rotor, cfg.id_rate_window_s, cfg.id_prior_std,
                                                       cfg.id_instrument_delay, cfg.id_model_sigma) \
            if cfg.id_rate_window_s > cfg.id_window_s else None
        self._rate_hint, self._rate_hint_block = None, -1
        self.trajectory, self._trajectory_block = None, -1
        self.running_speed = math.nan  # rad/s, the speed the margins are computed at (_update_running_speed)
        self._speed_first_stage = math.nan  # rad/s, its first exponential mean
        self._running_speed_stamp = math.nan
        self.blade_hold = diagnostics.BladeWarnHold(self.rotor.n_blades)
        # since when (data time) each blade's stiffness and damping deviation has been significant (N, 2)
        self._significant_since = np.full((self.rotor.n_blades, 2), np.nan)
        self.detector = ChangeDetector(threshold=cfg.change_threshold, prior_std=cfg.id_prior_std)
        self.growth = GrowthMonitor(min_rate=cfg.thresholds.lce_error)
        self.validator.reset_stream()
        self.reconstruction = ChannelReconstruction(self.rotor, cfg.sample_rate_hz, prefilter_always=cfg.id_input != "auto",
                                                    sensor_delay_s=cfg.sensor_delay_s)
        self.latest_growth = None
        self._tested_block = -1
        self.model_fit, self._fit_block = None, -1  # grstab.adequacy on the identification window, once per block
        self.scheduler.reset()
        self.lce = SlidingWindowLCE(self.rotor.n_states, cfg.lce_exponents, cfg.window_steps, method=cfg.lce_method,
                                    pair_tol=cfg.lce_pair_tol, zero_tol=cfg.lce_zero_tol,
                                    convergence_tol=cfg.lce_convergence_tol, gap_factor=1e12,
                                    state_scale=rotor_state_scale(self.rotor) if cfg.lce_coordinates == "energy" else None)
        self.identified: IdentificationResult = self._estimate()
        # the landing gear from the hub rows, and the order test's latest outcome (with a mu check, :meth:`_mode_test_due`)
        self.gear = GearIdentifier(self.rotor, cfg.sample_rate_hz, cfg.gear_window_s, cfg.id_prior_std,
                                   model_sigma=cfg.id_model_sigma)
        self.gear_identified, self._gear_block = self.gear.estimate(), -1
        self.mode_fit, self._mode_test_stamp = None, -math.inf
        self.latest_lce: WindowEstimate | None = None
        self.latest_margins = {}
        self.planes = {}  # uncertain set -> BoundaryPlane of its latest check
        self.forecasts = {}  # uncertain set -> MarginForecast now
        self._last_stamp = -math.inf
        self._segment_count = 0  # accepted samples since the last gap/reset
        self._lce_last_stamp = math.nan
        self._next_report = -math.inf

    def reset_identification(self, requested_by: str = "") -> None:
        """Forget what was identified and start over from the design rotor on the samples that
        follow (after maintenance: a damper or a blade replaced, whose old identification would
        otherwise take a window to wash out): the identification and rate windows, the LCE window,
        the margins, their forecasts and the schedule (the first check comes as at the start), the
        change detector, the blade WARN holds; a running μ check is discarded. Samples staged
        before the call are processed first. The stream goes on: the last stamp (no gap, no time
        reset) and the input counters stay. An :class:`EventReport` ``"identification_reset"``
        (``detail``: ``requested_by``) marks the data time; ``identification_resets`` counts them."""
        self._flush()
        stamp = self._last_stamp
        self._clear_stream()
        self._last_stamp = stamp  # the next sample continues the stream (gap and order checks as before)
        self.identification_resets += 1
        self._out.append(EventReport(stamp, "identification_reset", math.nan, requested_by))

    def reconfigure(self, config: MonitorConfig) -> None:
        """Apply new run-time settings; the read-only ones (buffer shapes) must not change."""
        for spec in PARAMETERS:
            if spec.read_only and config.parameters()[spec.name] != self.config.parameters()[spec.name]:
                raise ValueError(f"{spec.name}: read-only, fixed at start")
        self.scheduler.period_s = config.margin_period_s
        self.scheduler.min_spacing_s = config.margin_min_spacing_s
        self.scheduler.event_sigma = config.margin_event_sigma
        self.growth.min_rate = config.thresholds.lce_error  # as in _clear_stream
        self.validator.reconfigure(config)
        self.config = config

    # -- ingest -----------------------------------------------------------------------------

    def append(self, stamp, azimuth, omega, lag_angle, lag_rate, lag_acceleration, hub_displacement,
               hub_velocity, hub_acceleration) -> bool:
        """Stage one sample (message fields, SI units). Returns True when :meth:`process` is due
        (a report time is reached or the stage is full)."""
        n = self.rotor.n_blades
        # an empty per-blade array is an absent channel: staged as NaN, never as 0 (grstab.estimate)
        lag_angle, lag_rate, lag_acceleration = (values if len(values) else np.full(n, np.nan)
                                                 for values in (lag_angle, lag_rate, lag_acceleration))
        if not (len(lag_angle) == len(lag_rate) == len(lag_acceleration) == n
                and len(hub_displacement) == len(hub_velocity) == len(hub_acceleration) == 2):
            self._reject("wrong_length", 1, self._newest_stamp())
            return False
        self.stage.put(stamp=stamp, azimuth=azimuth, omega=omega, hub_displacement=hub_displacement,
                       lag_angle=lag_angle, hub_velocity=hub_velocity, lag_rate=lag_rate,
                       hub_acceleration=hub_acceleration, lag_acceleration=lag_acceleration)
        if self.stage.full:
            self._flush()
            return True
        return bool(stamp >= self._next_report - TIME_EPS)

    def extend(self, batch: SampleBatch) -> bool:
        """Stage a batch of samples (of this rotor's shape), as many calls of :meth:`append`.
        Returns True when :meth:`process` is due (a report time is reached or the stage filled up
        and was processed)."""
        flushed, lo = False, 0
        while lo < len(batch):
            lo = self.stage.put_batch(batch, lo)
            if self.stage.full:
                self._flush()
                flushed = True
        return flushed or bool(np.nanmax(batch.stamps, initial=-math.inf) >= self._next_report - TIME_EPS)

    def reject_undecodable(self) -> None:
        """Count a message whose bytes did not decode as a RotorState (dated with the newest stamp
        seen, as every rejection outside validation)."""
        self._reject("undecodable", 1, self._newest_stamp())

    def process(self) -> list:
        """Process the staged samples; returns the reports (LCE, health, margin, events) in time order."""
        self._flush()
        return self.poll()

    def ingest(self, batch: SampleBatch) -> list:
        """Validate and process a whole batch of samples (offline); returns the reports."""
        self._flush()
        for lo in range(0, len(batch), STAGE_CAPACITY):
            self._run(batch.take(slice(lo, lo + STAGE_CAPACITY)))
        return self.poll()

    def poll(self) -> list:
        """Hand out the reports so far, with those of a margin check that has finished."""
        self._collect()
        reports, self._out = self._out, []
        return reports

    def _flush(self) -> None:
        batch = self.stage.drain()
        if batch is not None:
            self._run(batch)

    def _newest_stamp(self) -> float:
        """The newest stamp accepted or staged (s): what a rejection outside validation is dated with."""
        return float(np.fmax(self._last_stamp, self.stage.newest_stamp()))

    def _reject(self, reason: str, count: int, stamp: float) -> None:
        self.rejected[reason] += count
        self._fault(f"rejected {reason}", stamp)

    def _fault(self, text: str, stamp: float) -> None:
        """Remember the latest fault and its data time: the newest valid stamp when it happened
        (before any valid sample: the next accepted one's, see :meth:`_run_accepted`)."""
        self._last_fault = text
        self._last_fault_stamp = stamp
        self._fault_pending = stamp == -math.inf

    def _run(self, batch: SampleBatch) -> None:
        batch, accepted, resets, faults = self.validator.validate(batch, self._last_stamp)
        for reason, count, stamp in faults:
            self._reject(reason, count, stamp)
        reset_at = set(np.searchsorted(accepted, resets).tolist())
        bounds = sorted(reset_at | {0, len(accepted)})
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            part = batch.take(accepted[lo:hi])
            if lo in reset_at:
                self._time_reset(float(part.stamps[0]))
            self._run_accepted(part)

    def _time_reset(self, stamp: float) -> None:
        jump = self._last_stamp - stamp
        self.time_resets += 1
        self._clear_stream()
        self._fault(f"time reset ({jump:.3f} s back)", stamp)
        self._out.append(EventReport(stamp, "time_reset", jump))

    def _run_accepted(self, part: SampleBatch) -> None:
        """Process accepted, strictly increasing samples: split at gaps and report times."""
        m = len(part)
        if m == 0:
            return
        prev = np.r_[self._last_stamp, part.stamps[:-1]]
        dt = part.stamps - prev
        gap_at = np.flatnonzero(dt > self.config.gap_s)
        gap_at = gap_at[np.isfinite(prev[gap_at])]  # the very first sample is not a gap
        ok = dt[np.isfinite(dt) & (dt <= self.config.gap_s)]
        if ok.size:
            self._rate_hz = 1.0 / float(np.mean(ok))
        self.accepted += m
        if self._fault_pending:
            self._last_fault_stamp, self._fault_pending = float(part.stamps[0]), False
        if not math.isfinite(self._next_report):
            self._next_report = part.stamps[0]
        # chunk ends: gaps (before the gap sample) and the first sample at/after each report time
        lo = 0
        while lo < m:
            if lo in gap_at:
                self._gap(float(part.stamps[lo]), float(dt[lo]))
            later_gaps = gap_at[gap_at > lo]
            hi = int(later_gaps[0]) if later_gaps.size else m
            due = np.flatnonzero(part.stamps[lo:hi] >= self._next_report - TIME_EPS)
            report_here = due.size > 0
            if report_here:
                hi = lo + int(due[0]) + 1
            self._consume(part.take(slice(lo, hi)))
            if report_here:
                self._report()
            lo = hi

    def _gap(self, stamp: float, length: float) -> None:
        self.gaps += 1
        self.last_gap_s = length
        self._last_stamp = stamp
        self._fault(f"gap of {length:.3f} s", stamp)
        self.lce.reset()
        self._identifiers(lambda identifier: identifier.break_continuity())
        self.reconstruction.reset()
        self.gear.break_continuity()
        self.growth.reset()
        self._segment_count = 0
        self._lce_last_stamp = math.nan
        self._out.append(EventReport(stamp, "gap", length))

    def _consume(self, chunk: SampleBatch) -> None:
        """Identification and LCE for accepted, gap-free samples."""
        used = self.reconstruction.process(chunk)  # what is measured, and what is estimated from it
        if used.restart:
            self._identifiers(lambda identifier: identifier.break_continuity())
        ident = used.identification
        if ident is not None and len(ident):
            rows = self.identifier.equations.regression(ident.azimuth, ident.omega, ident.q, ident.qd, ident.qdd,
                                                        ident.omega_rate)
            inputs = self.identifier.equations.inputs(ident.azimuth, ident.qdd, ident.omega_rate)
            self._identifiers(lambda identifier: identifier.add_regression(  # only the window that is tested
                ident.stamps, *rows, inputs if identifier is self.identifier else None), new_samples_only=True)
        chunk = used.states
        self.gear.update(chunk)
        if not np.isnan(chunk.q[:, 2:]).any():
            self.growth.update(chunk.stamps, chunk.q[:, 2:])
        d = self.config.lce_decimation
        index = np.arange(len(chunk))
        pushed = index[(self._segment_count + index) % d == 0]
        self._segment_count += len(chunk)
        self._update_running_speed(chunk.stamps, chunk.omega)
        self._last_stamp = float(chunk.stamps[-1])
        if pushed.size == 0:
            return
        stamps = chunk.stamps[pushed]
        dts = np.diff(np.r_[self._lce_last_stamp, stamps])
        self._lce_last_stamp = float(stamps[-1])
        use = np.isfinite(dts)  # the first sample of a segment only starts it
        if not use.any():
            return
        sel = pushed[use]
        states = np.concatenate([chunk.q[sel], chunk.qd[sel]], axis=1)
        try:
            jac = jacobian(self.identified.rotor, states, chunk.azimuth[sel], chunk.omega[sel, None],
                           chunk.omega_rate[sel, None])
            self.lce.push_many(jac, dts[use])
        except (ValueError, np.linalg.LinAlgError) as exc:
            self._out.append(EventReport(self._last_stamp, "lce_failure", math.nan, str(exc)))
            self._fault(f"LCE failure: {exc}", self._last_stamp)
            self.lce.reset(restart_basis=True)
            self._lce_last_stamp = math.nan

    def _update_running_speed(self, stamps, omega) -> None:
        """The speed the rotor runs at, :attr:`running_speed` (rad/s): the measured speed averaged
        over the identification window, the speed the margins and trajectory checks are computed
        at. Two exponential means in cascade, each of time constant ``id_window_s / 4`` in data
        time: a ramp (a run-up) lags by ``id_window_s / 2``, as the window's centre does, and a
        governor's hunting is attenuated by 1 / (1 + (2 pi f id_window_s / 4)^2) instead of one mean's
        1 / sqrt(1 + (2 pi f id_window_s / 2)^2) (at 0.3 Hz: 1/23 instead of 1/9.5). It matters on a
        weak rotor: sanches2013 on a 3 Hz airframe mode moves by 0.9 points of stiffness margin per
        0.1 % of speed (``bench/healthy_rotor.py --offsets -0.001 0 0.001``), and one mean's ±0.1 %
        residual of a ±1 % hunting at 0.3 Hz swung its checks by as much."""
        mean = float(np.mean(omega))
        if not math.isfinite(self.running_speed):
            self._speed_first_stage = self.running_speed = mean
        else:
            keep = math.exp(-max(float(stamps[-1]) - self._running_speed_stamp, 0.0) / (0.25 * self.config.id_window_s))
            self._speed_first_stage = keep * self._speed_first_stage + (1.0 - keep) * mean
            self.running_speed = keep * self.running_speed + (1.0 - keep) * self._speed_first_stage
        self._running_speed_stamp = float(stamps[-1])

    def _report(self) -> None:
        stamp = self._last_stamp
        period = 1.0 / self.config.lce_rate_hz
        self._next_report = (math.floor(stamp / period + TIME_EPS) + 1) * period
        self.identified = self._estimate()
        if self.gear.newest_block != self._gear_block:  # the gear moves slowly: once per block of its window
            self.gear_identified, self._gear_block = self.gear.estimate(), self.gear.newest_block
        self._detect_change(stamp)
        self._check_model_fit()
        self.blade_hold.update(stamp, self.identified, self.config.thresholds)
        self._update_significance(stamp)
        estimate = self.lce.estimate()
        if estimate.sample_count > 0:
            self.latest_lce = estimate
            self._out.append(LceReport(stamp, estimate))
        self.latest_growth = self.growth.estimate()
        self._out.append(HealthReport(stamp, self.identified,
                                      diagnostics.worst_blade(self.identified, self.config.thresholds)))
        self._collect()
        self._update_forecasts()
        self._check_trajectory()
        self._schedule_margin(stamp)

    def _identifiers(self, action, new_samples_only: bool = False) -> None:
        """Apply ``action`` to the identification window and the longer rate window (if any); unless
        it only adds samples, the rate hint is recomputed at the next report (a restart or a break
        changes the rate window at once; new samples change it by a block's worth per block)."""
        action(self.identifier)
        if self.rate_identifier is not None:
            action(self.rate_identifier)
        if not new_samples_only:
            self._rate_hint = None

    def _estimate(self) -> IdentificationResult:
        """The identification now, its rates from the longer window where those are more precise
        (computed once per block of that window: they change slowly, and a report comes 10 times a second)."""
        factor = self.reconstruction.variance_factor()  # the published sigma's, under the prefilter
        if self.rate_identifier is None:
            return self.identifier.estimate().calibrated(factor)
        block = self.rate_identifier.newest_block
        if self._rate_hint is None or block != self._rate_hint_block:
            self._rate_hint, self._rate_hint_block = self.rate_identifier.rates(), block
        return self.identifier.estimate(rate_hint=self._rate_hint).calibrated(factor)

    def _check_model_fit(self) -> None:
        """The model-adequacy tests (:mod:`grstab.adequacy`) on the identification window, once per
        block (its sums change no faster)."""
        block = self.identifier.newest_block
        if block == self._fit_block:
            return
        self._fit_block = block
        self.model_fit = adequacy.check(*self.identifier.residual_blocks())

    def _detect_change(self, stamp: float) -> None:
        """An abrupt change restarts the changed blades' identification window there (post-change
        data only) and asks for a margin check at once."""
        block = self.identifier.newest_block
        if self.identified.sample_count == 0 or block == self._tested_block:
            return  # the candidates are block boundaries: test once per block (0.25 s), not per report
        self._tested_block = block
        try:
            change = self.detector.test(self.identifier.block_sums())
        except (ValueError, np.linalg.LinAlgError) as exc:  # a numerical failure: no test this block, keep monitoring
            self._out.append(EventReport(stamp, "change_detection_failure", math.nan, str(exc)))
            self._fault(f"change detection failure: {exc}", stamp)
            return
        if change is None:
            return
        for blade in change.blades:  # each at its own most likely change time
            self._identifiers(lambda identifier: identifier.restart(change.stamps[blade], [blade]))
        self.identified = self._estimate()
        self._significant_since[list(change.blades)] = -math.inf  # a detected change enters the checks at once
        self.changes += 1
        self.scheduler.change_detected()
        blades = ", ".join(str(k + 1) for k in change.blades)
        self._out.append(EventReport(stamp, "change", change.stamp, f"blade {blades}"))

    def _update_significance(self, stamp: float) -> None:
        """Since when each blade's stiffness and damping deviation has been beyond
        ``margin_deviation_sigma`` (and in the identified rotor: beyond ``id_model_sigma``)
        without a break (NaN: it is not now). The margins' gate is wider than the model's: the 2N
        deviations are tested at every report and their estimates stay correlated for about a
        window, so at 3 sigma a healthy rotor's estimates pass it somewhere several times an hour
        (sanches2013 under coloured sensors, hunting and a hardening gear: a nominal damper read
        -33 % +- 9 % for 5 s, and its stiffness margin 1.4 %: ERROR); at 4 sigma about once in
        five hours (docs/detection.md)."""
        found = self.identified
        beyond = self.config.margin_deviation_sigma
        strong = np.stack([np.abs(found.stiffness_deviation) > beyond * found.stiffness_std,
                           (np.abs(found.damping_deviation) > beyond * found.damping_std)
                           | (np.abs(found.chi_bar_deviation) > beyond * found.chi_bar_std)], axis=1)
        significant = np.stack(self._deviated(found.rotor), axis=1) & strong  # the identified rotor has them
        since = self._significant_since
        self._significant_since = np.where(significant, np.where(np.isnan(since), stamp, since), np.nan)

    def _held(self, stamp: float) -> np.ndarray:
        """Which blade deviations (N, 2: stiffness, damping) the margins take now: those beyond
        ``margin_deviation_sigma`` for ``margin_deviation_hold_s`` (or since a detected change,
        :meth:`_update_significance`). Under coloured noise one of a
        rotor's eight estimates passes ``id_model_sigma`` for a second every minute or two: taken at
        once, such an excursion (a nominal blade's damper at -39 %) read a 9.4 % stiffness margin as
        4.0 % in a check (WARN), and a 13.6 % damping margin as 1.3 % to first order (ERROR)."""
        return stamp - self._significant_since >= self.config.margin_deviation_hold_s - TIME_EPS  # NaN: False

    def _margin_rotor(self, stamp: float) -> Rotor:
        """The identified rotor a μ check is made around: each blade deviation :meth:`_held`, the
        design value elsewhere."""
        held = self._held(stamp)
        identified, nominal = self.identified.rotor, self.rotor
        if held.all() or identified is nominal:
            return identified
        return nominal.replace(lag_stiffness=np.where(held[:, 0], identified.lag_stiffness, nominal.lag_stiffness),
                               lag_damping=np.where(held[:, 1], identified.lag_damping, nominal.lag_damping),
                               damper_chi_bar=np.where(held[:, 1], identified.damper_chi_bar, nominal.damper_chi_bar))

    def _margin_identified(self, stamp: float) -> IdentificationResult:
        """The identified rotor the first-order margins read (:mod:`grstab.forecast`): the
        deviations not :meth:`_held` at 0, as in a μ check made now (their sigma and rates as
        identified)."""
        held = self._held(stamp)
        found = self.identified
        if held.all():
            return found
        return dataclasses.replace(found, stiffness_deviation=np.where(held[:, 0], found.stiffness_deviation, 0.0),
                                   damping_deviation=np.where(held[:, 1], found.damping_deviation, 0.0))

    def _deviated(self, rotor: Rotor) -> tuple[np.ndarray, np.ndarray]:
        """Which blades of ``rotor`` have a stiffness, a damping other than the design's ((N,) bool each)."""
        nominal = self.rotor
        return (rotor.lag_stiffness != nominal.lag_stiffness,
                (rotor.lag_damping != nominal.lag_damping) | (rotor.damper_chi_bar != nominal.damper_chi_bar))

    # -- margin -----------------------------------------------------------------------------

    def request_margin_check(self) -> None:
        """Ask for a full μ check now: it starts at the next report (within ``1 / lce_rate_hz`` s
        of data), on the rotor identified there, as the scheduled checks do (reason
        ``"request"``, :class:`grstab.scheduling.MarginScheduler`; also with margin_period_s 0),
        and its :class:`MarginReport` s come out of :meth:`poll` / :meth:`process` like theirs.
        :class:`MarginCheckUnavailable` when it cannot: nothing identified yet, no uncertain set,
        or a check already running (never two at once)."""
        if self.identified.sample_count == 0:
            raise MarginCheckUnavailable("no rotor identified yet (no samples since the start or the last "
                                         "identification reset)")
        if not self.margin_sets(self.rotor):
            raise MarginCheckUnavailable(f"{self.rotor.name} has no nonzero lag stiffness or damping to check")
        if self.margin_busy:
            raise MarginCheckUnavailable(f"a mu check is running (on the data at t = {self._margin_meta[0]:.3f} s); "
                                         "ask again when it is done")
        self.scheduler.request()

    def margin_sets(self, rotor: Rotor) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """Uncertain sets of a check: every blade whose nominal value is nonzero (a zero
        stiffness or damper slope cannot deviate relatively)."""
        sets = []
        for uncertain, values in (("stiffness", rotor.lag_stiffness), ("damping", rotor.lag_damping)):
            blades = tuple(int(k) for k in np.flatnonzero(values > 0.0))
            if blades:
                sets.append((uncertain, blades))
        return tuple(sets)

    def _update_forecasts(self) -> None:
        """The first-order margin and forecast of every set with a boundary plane, for the rotor
        identified now (its held deviations, :meth:`_margin_identified`)."""
        margin_error = self.config.thresholds.margin_error
        identified = self._margin_identified(self._last_stamp)
        self.forecasts = {name: forecast(plane, identified, margin_error, self.config.forecast_sigma)
                          for name, plane in self.planes.items()}

    def _check_trajectory(self) -> None:
        """Accurate Floquet of the identified rotor and of it moved along its rates, once per block
        of the rate window (they change no faster), while a deviation or rate is significant (about
        30 ms per Floquet: a nominal rotor costs nothing); not with saturated dampers, whose
        linearisation at rest does not decide their stability (the LCE does)."""
        block = self.rate_identifier.newest_block if self.rate_identifier is not None else self.identifier.newest_block
        if self.rotor.saturated.any() or self.identified.sample_count == 0 or block == self._trajectory_block \
                or not math.isfinite(self.running_speed):
            return
        self._trajectory_block = block
        if not has_significant_change(self.identified, self.config.forecast_sigma):
            self.trajectory = None
            return
        th = self.config.thresholds
        try:
            self.trajectory = trajectory_check(self.rotor, self.identified, self.running_speed,
                                               (th.forecast_error_s, th.forecast_warn_s), self.config.forecast_sigma)
        except (ValueError, np.linalg.LinAlgError) as exc:
            self.trajectory = None
            self._out.append(EventReport(self._last_stamp, "trajectory_failure", math.nan, str(exc)))

    def _schedule_margin(self, stamp: float) -> None:
        """Start a full check when :class:`grstab.scheduling.MarginScheduler` says one is due."""
        low = any(f.margin < self.config.thresholds.margin_warn for f in self.forecasts.values())
        margin_rotor = self._margin_rotor(stamp)
        # a deviation that has just held long enough moves the check's rotor: an event check
        moved = self._margin_meta is not None and any(
            not np.array_equal(now, then) for now, then in zip(self._deviated(margin_rotor), self._deviated(self._margin_meta[1].rotor)))
        reason = self.scheduler.due(stamp, self.identified, low, moved)
        if reason is None:
            return
        if self._margin_future is not None:  # one check at a time: events wait, a period is skipped
            if reason == "period":
                self.margin_skipped += 1
                self.scheduler.skipped(stamp)
            return
        # the identified landing gear (its significant deviations, its principal axes)
        rotor, airframe = self.gear_identified.model(margin_rotor)
        deviations = (("stiffness", self.identified.stiffness_deviation * (rotor.lag_stiffness != self.rotor.lag_stiffness)),
                      ("damping", self.identified.damping_deviation * (rotor.lag_damping != self.rotor.lag_damping)))
        # around the identified rotor, in fractions of the design values (self.rotor): a blade's
        # margin does not grow as its own property shrinks, and a lost damper keeps its channel;
        # the worker runs the hub model's tests first: with a mode it checks the coupled model, on a
        # misfit (or before the test can run) the nominal gear (grstab.gear_identify.ModeFit.hub_model)
        mode_test = self.gear.mode_test_input(self.config.gear_mode_false_rate) if self._mode_test_due(stamp) else None
        request = MarginRequest(rotor, self.running_speed, self.margin_sets(self.rotor), self.config.n_h,
                                self.config.discretization, deviations, reference=self.rotor, airframe=airframe,
                                mode_test=mode_test, mode_fit=self.mode_fit)
        self.scheduler.started(stamp, self.identified)
        if not request.sets:
            return
        self.margin_checks += 1
        self.margin_reasons[reason] += 1
        self._margin_meta = (stamp, request, self.identified, self._generation, reason)
        self._margin_future = self.executor.submit(check_margins, request)

    def _mode_test_due(self, stamp: float) -> bool:
        """Whether the next check runs the landing gear's tests: when none has run
        yet (or the last had too little data), and once half the gear window is new data since the
        last (the airframe does not change faster; a test on mostly the same data says the same)."""
        return (self.mode_fit is None or bool(self.mode_fit.reason)
                or stamp - self._mode_test_stamp >= 0.5 * self.config.gear_window_s)

    def _collect(self) -> None:
        """Take the result of a finished margin check (if any) into the reports."""
        future = self._margin_future
        if future is None or not future.done():
            return
        self._margin_future = None
        stamp, request, identified, generation, reason = self._margin_meta
        try:
            checked = future.result()
        except Exception as exc:  # the μ code failed on this rotor: count it, keep monitoring
            self.margin_failures += 1
            self.last_margin_error = f"{type(exc).__name__}: {exc}"
            return
        if generation != self._generation:  # started before a time reset: another stream's rotor
            return
        for gone in set(self.latest_margins) - {uncertain for uncertain, _ in request.sets}:
            self.latest_margins.pop(gone)  # a set no check covers any more (its blades' nominal is 0)
            self.planes.pop(gone, None)
        for (uncertain, _), outcome in zip(request.sets, checked):
            if outcome.plane is None:
                self.planes.pop(uncertain, None)
            else:
                self.planes[uncertain] = outcome.plane
        self._update_forecasts()  # each report carries its set's forecast from the new plane
        reports = [MarginReport(stamp, uncertain, blades, outcome.result, request.omega, request.n_h, request.method,
                                identified.stiffness_deviation, identified.damping_deviation,
                                forecast=self.forecasts.get(uncertain) if outcome.plane is not None else None,
                                reason=reason)
                   for (uncertain, blades), outcome in zip(request.sets, checked)]
        self.latest_margins.update({r.uncertain: r for r in reports})
        if checked and request.mode_test is not None:
            self.mode_fit, self._mode_test_stamp = checked[0].mode_fit, stamp
        self._out += reports

    def named_blade(self) -> int:
        """The blade (1-based, 0: none) an alarm names: the one whose identified deviation stands
        out most (:func:`grstab.diagnostics.worst_blade`), else the one whose change takes the
        most margin (the forecast with the smallest margin)."""
        if self.identified.sample_count:
            worst = diagnostics.worst_blade(self.identified, self.config.thresholds)
            if worst:
                return worst
        if not self.forecasts:
            return 0
        return min(self.forecasts.values(), key=lambda f: f.margin).driving_blade

    @property
    def held(self) -> int:
        """Samples held back, not yet accepted or rejected (a stamp jump waiting for the next sample)."""
        return self.validator.held

    @property
    def data_time(self) -> float:
        """Stamp of the newest accepted sample (s; ``-inf`` before any): the pipeline's clock."""
        return self._last_stamp

    @property
    def margin_busy(self) -> bool:
        return self._margin_future is not None and not self._margin_future.done()

    # -- health -----------------------------------------------------------------------------

    def input_stats(self) -> InputStats:
        return InputStats(accepted=self.accepted, rejected=dict(self.rejected), gaps=self.gaps,
                          last_gap_s=self.last_gap_s, time_resets=self.time_resets, rate_hz=self._rate_hz,
                          fault_age_s=max(self._last_stamp - self._last_fault_stamp, 0.0), last_fault=self._last_fault)

    def model_fit_status(self) -> str | None:
        """The model-adequacy verdict of the blade rows (:mod:`grstab.adequacy`) and the hub rows
        (the landing gear's J test, :class:`grstab.gear_identify.ModeFit`): ``"ok"``, ``"misfit:
        <failing tests>"``, or None while the blade rows are not tested yet. A hub misfit leaves
        the margins on the nominal gear, which may be optimistic: the margins are not trusted
        either way."""
        blade = self.model_fit.status if self.model_fit is not None else None
        hub = self.mode_fit.misfit if self.mode_fit is not None else ""
        if not hub:
            return blade
        failing = ([blade.removeprefix("misfit: ")] if blade not in (None, "ok") else []) + [f"hub rows: {hub}"]
        return "misfit: " + "; ".join(failing)

    def statuses(self, message_age_s: float = 0.0, valid_age_s: float = 0.0) -> list[Status]:
        """The diagnostics statuses now: stability, one per blade, landing gear, input. Ages in s (the node
        measures them on the steady clock; offline they are 0)."""
        th = self.config.thresholds
        fit = self.model_fit_status()
        margins = {}
        for name, report in self.latest_margins.items():
            now = self.forecasts.get(name)
            margin = report.result.margin if now is None else now.margin
            # with checks off (margin_period_s 0) no newer margin is due: it does not age
            age = max(self._last_stamp - report.stamp, 0.0) if self.config.margin_period_s > 0.0 else 0.0
            margins[name] = MarginView(margin, report.result.floquet_max_multiplier_nominal, now, age)
        stability = diagnostics.stability_status(self.latest_lce, margins, valid_age_s, th,
                                                 saturated_dampers=bool(self.rotor.saturated.any()),
                                                 growth=self.latest_growth,
                                                 worst_blade=self.named_blade(), trajectory=self.trajectory,
                                                 model_identified=self.reconstruction.mode != "none" and fit in (None, "ok"),
                                                 model_fit=fit)
        extra = (("data_stamp_s", f"{self._last_stamp:.3f}"),  # the newest data behind these levels
                 ("margin_checks", str(self.margin_checks)), ("margin_skipped", str(self.margin_skipped)),
                 ("margin_failures", str(self.margin_failures)), ("margin_busy", str(self.margin_busy)),
                 ("changes_detected", str(self.changes)),
                 ("identification_resets", str(self.identification_resets)))
        if self.last_margin_error:
            extra += (("last_margin_error", self.last_margin_error),)
        for name, report in sorted(self.latest_margins.items()):
            extra += ((f"margin_{name}_stamp", f"{report.stamp:.3f}"),
                      (f"margin_{name}_compute_time_s", f"{report.result.seconds:.3f}"))
        stability = dataclasses.replace(stability, values=stability.values + extra)
        blades = diagnostics.blade_statuses(self.identified if self.identified.sample_count else None,
                                            self.rotor.n_blades, th, self.blade_hold.held_s(self._last_stamp))
        inputs = diagnostics.input_status(self.input_stats(), message_age_s, valid_age_s, th)
        inputs = dataclasses.replace(inputs, values=inputs.values + tuple(self.reconstruction.channels().items()))
        gear = diagnostics.gear_status(self.gear_identified, self.mode_fit, self.gear.paused, th)
        return [stability, *blades, gear, inputs]
