"""Sensor models of the simulator: what an instrumented rotor measures of its true motion.

A :class:`SensorModel` turns the true samples ``[q, q', q'']`` (m, 3 (N+2)), azimuth and speed
into what the acquisition delivers, per channel of :data:`grstab.simulate.CHANNELS`:

1. an analog anti-alias filter (Butterworth low-pass, ``anti_alias_hz``, order ``anti_alias_order``)
   on the sensor output (signal plus its white noise), evaluated on the sample grid;
2. noise (``noise_std``, 1-sigma per sample): white over the sample rate's Nyquist band, or
   coloured (``noise_corner_hz`` > 0: white noise through a first-order low-pass at that corner,
   scaled to the same 1-sigma, i.e. correlated over ``1 / (2 pi corner)`` s), a constant bias drawn
   once per element (``bias_std``) and a random-walk bias drift (``bias_walk_std``, per sqrt(s));
3. the ADC: uniform quantisation over ``±full_scale`` with ``bits`` bits (saturating at full scale);
4. absent channels (``present=False``) are NaN: the node publishes them empty (per-blade arrays)
   or NaN (the fixed-size hub arrays of ``RotorState``), never zero.

The azimuth and speed come from a **once-per-rev pulse** when ``azimuth_jitter_s > 0``: each
pulse time (blade 1 passing psi = 0) is off by Gaussian jitter, the speed is ``2 pi`` over the
last pulse interval and the azimuth ``2 pi (t - t_pulse) / interval`` (wrapped). With 0 they are
the true values.

Faults (:class:`SensorFaults`, switchable while running): a **stuck** element holds the value it
had when the fault came on, a **dropped** channel becomes absent, a **bias drift** ramps an
element's bias at a constant rate from when it was switched on.

Presets (:data:`PRESETS`): ``ideal`` (the simulator's historic default: small white noise on every
channel, nothing else), ``typical`` and ``minimal``; their figures and sources are in
docs/sensors.md.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

CHANNELS = ("hub_displacement", "lag_angle", "hub_velocity", "lag_rate", "hub_acceleration", "lag_acceleration")
"""Measured channels in the order of the measurement vector ``[q, q', q'']`` (as grstab.simulate)."""
CHANNEL_UNITS = {"hub_displacement": "m", "lag_angle": "rad", "hub_velocity": "m/s", "lag_rate": "rad/s",
                 "hub_acceleration": "m/s^2", "lag_acceleration": "rad/s^2"}


class SensorError(ValueError):
    """An invalid sensor model, preset name or fault description."""


def channel_slices(n_blades: int) -> dict[str, slice]:
    """Where each of :data:`CHANNELS` sits in a measurement vector ``[q, q', q'']`` (3 (N+2),)."""
    n = n_blades + 2
    slices = {}
    for block in range(3):
        hub, blades = CHANNELS[2 * block], CHANNELS[2 * block + 1]
        slices[hub] = slice(block * n, block * n + 2)
        slices[blades] = slice(block * n + 2, (block + 1) * n)
    return slices


@dataclass(frozen=True)
class ChannelSensor:
    """One channel's sensors (every element alike), in the channel's SI unit (:data:`CHANNEL_UNITS`).

    ``noise_std``: noise, 1-sigma per sample; ``noise_corner_hz``: the noise is white (0) or
    first-order low-pass coloured with this corner (Hz, below the Nyquist frequency);
    ``bias_std``: 1-sigma of the constant bias drawn per element at start; ``bias_walk_std``: random-walk bias drift, 1-sigma growth per
    sqrt(s); ``full_scale``: ± range of the ADC (0: no ADC, no quantisation); ``bits``: ADC
    resolution; ``present``: the channel is measured at all.
    """

    noise_std: float = 0.0
    noise_corner_hz: float = 0.0
    bias_std: float = 0.0
    bias_walk_std: float = 0.0
    full_scale: float = 0.0
    bits: int = 16
    present: bool = True

    def __post_init__(self):
        for name in ("noise_std", "noise_corner_hz", "bias_std", "bias_walk_std", "full_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise SensorError(f"{name}: must be finite and >= 0, got {value!r}")
        if not 2 <= self.bits <= 32:
            raise SensorError(f"bits: must be in [2, 32], got {self.bits!r}")

    @property
    def quantum(self) -> float:
        """ADC step in the channel's unit (0: not quantised)."""
        return 2.0 * self.full_scale / 2**self.bits if self.full_scale > 0.0 else 0.0


@dataclass(frozen=True)
class SensorModel:
    """The instrumentation of a rotor: one :class:`ChannelSensor` per channel of :data:`CHANNELS`,
    an anti-alias filter (``anti_alias_hz`` cutoff, 0: none; Butterworth of ``anti_alias_order``)
    on every analog channel, and the azimuth pulse jitter ``azimuth_jitter_s`` (1-sigma, s; 0:
    the true azimuth and speed)."""

    name: str
    channels: dict
    anti_alias_hz: float = 0.0
    anti_alias_order: int = 2
    azimuth_jitter_s: float = 0.0

    def __post_init__(self):
        if set(self.channels) != set(CHANNELS):
            raise SensorError(f"sensor model {self.name!r}: needs exactly the channels {list(CHANNELS)}")
        if not (math.isfinite(self.anti_alias_hz) and self.anti_alias_hz >= 0.0):
            raise SensorError(f"anti_alias_hz: must be finite and >= 0, got {self.anti_alias_hz!r}")
        if not 1 <= self.anti_alias_order <= 8:
            raise SensorError(f"anti_alias_order: must be in [1, 8], got {self.anti_alias_order!r}")
        if not (math.isfinite(self.azimuth_jitter_s) and self.azimuth_jitter_s >= 0.0):
            raise SensorError(f"azimuth_jitter_s: must be finite and >= 0, got {self.azimuth_jitter_s!r}")

    def validate(self, dt: float) -> None:
        """:class:`SensorError` unless the anti-alias filter and every noise corner lie below the
        Nyquist frequency of sample interval ``dt`` (s)."""
        nyquist = 0.5 / dt
        if self.anti_alias_hz >= nyquist:
            raise SensorError(f"anti_alias_hz: must be below the Nyquist frequency {nyquist:g} Hz, "
                              f"got {self.anti_alias_hz:g}")
        for c in CHANNELS:
            if self.channels[c].noise_corner_hz >= nyquist:
                raise SensorError(f"noise_corner_hz of {c}: must be below the Nyquist frequency {nyquist:g} Hz, "
                                  f"got {self.channels[c].noise_corner_hz:g}")

    def anti_alias_delay_s(self, dt: float) -> float:
        """Low-frequency group delay (s) of the anti-alias filter at sample interval ``dt`` (0: none)."""
        if self.anti_alias_hz <= 0.0:
            return 0.0
        sos = signal.butter(self.anti_alias_order, self.anti_alias_hz, fs=1.0 / dt, output="sos")
        b, a = signal.sos2tf(sos)
        _, delay = signal.group_delay((b, a), w=[1e-4], fs=1.0 / dt)
        return float(delay[0]) * dt

    @property
    def present(self) -> tuple[str, ...]:
        """Names of the measured channels."""
        return tuple(c for c in CHANNELS if self.channels[c].present)

    def with_noise_std(self, noise_std: dict[str, float]) -> "SensorModel":
        """This model with the noise 1-sigma of the named channels replaced."""
        return self._with_channel_values("noise_std", noise_std)

    def with_noise_corner_hz(self, corner_hz: dict[str, float]) -> "SensorModel":
        """This model with the noise corner (Hz, 0: white) of the named channels replaced."""
        return self._with_channel_values("noise_corner_hz", corner_hz)

    def _with_channel_values(self, field: str, values: dict[str, float]) -> "SensorModel":
        unknown = sorted(set(values) - set(CHANNELS))
        if unknown:
            raise SensorError(f"{field.replace('_', ' ')}: unknown channel {unknown[0]!r}; known: {list(CHANNELS)}")
        channels = {c: dataclasses.replace(s, **{field: float(values.get(c, getattr(s, field)))})
                    for c, s in self.channels.items()}
        return dataclasses.replace(self, channels=channels)


# The simulator's historic default (every channel, white noise only), 1-sigma in SI units.
IDEAL_NOISE_STD = {"hub_displacement": 1e-6, "lag_angle": 1e-5, "hub_velocity": 1e-5, "lag_rate": 1e-4,
                   "hub_acceleration": 1e-3, "lag_acceleration": 1e-2}
_DEG = math.pi / 180.0
_G = 9.80665

# Figures of the realistic presets (docs/sensors.md gives the sources).
_LAG_ANGLE = ChannelSensor(noise_std=0.02 * _DEG, bias_std=0.05 * _DEG, full_scale=15.0 * _DEG, bits=16)
_HUB_ACCELERATION = ChannelSensor(noise_std=5e-3, bias_std=1e-2, bias_walk_std=1e-4, full_scale=5.0 * _G, bits=16)
_ABSENT = ChannelSensor(present=False)

PRESETS: dict[str, SensorModel] = {
    "ideal": SensorModel("ideal", {c: ChannelSensor(noise_std=s) for c, s in IDEAL_NOISE_STD.items()}),
    "typical": SensorModel("typical", {
        "lag_angle": _LAG_ANGLE,
        "hub_acceleration": _HUB_ACCELERATION,
        # no standard sensors: assumed figures (docs/sensors.md)
        "hub_displacement": ChannelSensor(noise_std=1e-5, bias_std=1e-5, full_scale=0.05, bits=16),
        "hub_velocity": ChannelSensor(noise_std=1e-3, full_scale=1.0, bits=16),
        "lag_rate": ChannelSensor(noise_std=4e-3, bias_std=1e-3, full_scale=2.0, bits=16),
        "lag_acceleration": ChannelSensor(noise_std=0.1, bias_std=0.02, full_scale=50.0, bits=16),
    }, anti_alias_hz=200.0, anti_alias_order=2, azimuth_jitter_s=2e-5),
    "minimal": SensorModel("minimal", {
        "lag_angle": _LAG_ANGLE, "hub_acceleration": _HUB_ACCELERATION,
        "hub_displacement": _ABSENT, "hub_velocity": _ABSENT, "lag_rate": _ABSENT, "lag_acceleration": _ABSENT,
    }, anti_alias_hz=200.0, anti_alias_order=2, azimuth_jitter_s=2e-5),
}
"""The named sensor presets (``gr_sim`` parameter ``sensors``)."""


COLOURED_NOISE_FACTOR = 3.0
COLOURED_CORNERS_HZ = {"hub_displacement": 20.0, "lag_angle": 30.0, "hub_velocity": 25.0, "lag_rate": 40.0,
              "hub_acceleration": 50.0, "lag_acceleration": 35.0}


def coloured_sensors(corner_scale: float = 1.0) -> SensorModel:
    """Realistic sensors on every channel (issue 27's case, bench/coloured_noise.py): the ``ideal``
    levels times 3, first-order low-pass coloured at 20-50 Hz (times ``corner_scale``), a constant
    bias of one noise sigma, the ``typical`` preset's random walk and 16 bits over its full scales."""
    typical = PRESETS["typical"].channels
    channels = {c: dataclasses.replace(typical[c], noise_std=COLOURED_NOISE_FACTOR * IDEAL_NOISE_STD[c],
                                       noise_corner_hz=corner_scale * COLOURED_CORNERS_HZ[c],
                                       bias_std=COLOURED_NOISE_FACTOR * IDEAL_NOISE_STD[c],
                                       bias_walk_std=typical[c].bias_walk_std)
                for c in IDEAL_NOISE_STD}
    return SensorModel("coloured", channels)


def preset(name: str) -> SensorModel:
    """The sensor preset ``name`` (:data:`PRESETS`)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise SensorError(f"sensors: unknown preset {name!r}; known: {sorted(PRESETS)}") from None


def monitor_settings(name: str, sample_interval_s: float = 1e-3) -> dict:
    """Monitor parameters (names of :class:`grstab.pipeline.MonitorConfig`) that the sensor preset
    ``name`` asks for, on top of the defaults: on realistic sensors identification from the lag
    angles (``id_input``: their measured rates and accelerations are biased and noisy) with the
    anti-alias filter's group delay at ``sample_interval_s`` compensated (``sensor_delay_s``);
    nothing for ``ideal``."""
    model = preset(name)
    if name == "ideal":
        return {}
    return {"id_input": "lag_angle", "sensor_delay_s": model.anti_alias_delay_s(sample_interval_s)}


# --- faults ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Element:
    """One element of a channel: ``channel`` name and 0-based ``index`` (None: every element)."""

    channel: str
    index: int | None = None

    @classmethod
    def parse(cls, text: str, n_blades: int) -> "Element":
        """``'lag_angle'`` (every element) or ``'lag_angle/2'`` (1-based: blade 2; hub: 1 = x, 2 = y)."""
        name, _, number = text.strip().partition("/")
        if name not in CHANNELS:
            raise SensorError(f"sensor element {text!r}: unknown channel {name!r}; known: {list(CHANNELS)}")
        if not number:
            return cls(name)
        size = 2 if name.startswith("hub") else n_blades
        if not (number.isdigit() and 1 <= int(number) <= size):
            raise SensorError(f"sensor element {text!r}: index must be 1..{size}")
        return cls(name, int(number) - 1)

    def columns(self, n_blades: int) -> np.ndarray:
        """Columns of the measurement vector this element covers."""
        where = channel_slices(n_blades)[self.channel]
        cols = np.arange(where.start, where.stop)
        return cols if self.index is None else cols[[self.index]]


@dataclass(frozen=True)
class SensorFaults:
    """Faults on: ``stuck`` elements hold their value from when the fault came on, ``dropped``
    channels are absent, ``bias_drift`` elements' biases ramp at ``rate`` (channel unit per s)."""

    stuck: tuple[Element, ...] = ()
    dropped: tuple[str, ...] = ()
    bias_drift: tuple[tuple[Element, float], ...] = ()

    @classmethod
    def parse(cls, stuck=(), dropped=(), bias_drift=(), n_blades: int = 4) -> "SensorFaults":
        """From strings: ``stuck`` and ``dropped`` element names (see :meth:`Element.parse`;
        ``dropped`` whole channels), ``bias_drift`` ``'element:rate'`` (rate in the channel's
        unit per s). Empty strings are ignored."""
        stuck_elements = tuple(Element.parse(s, n_blades) for s in stuck if s.strip())
        dropped_channels = []
        for s in dropped:
            if s.strip():
                element = Element.parse(s, n_blades)
                if element.index is not None:
                    raise SensorError(f"dropped {s!r}: a whole channel drops (no /index)")
                dropped_channels.append(element.channel)
        drifts = []
        for s in bias_drift:
            if not s.strip():
                continue
            name, sep, rate = s.rpartition(":")
            try:
                value = float(rate)
            except ValueError:
                value = math.nan
            if not sep or not math.isfinite(value):
                raise SensorError(f"bias drift {s!r}: expected 'channel[/index]:rate' with a finite rate")
            drifts.append((Element.parse(name, n_blades), value))
        return cls(stuck_elements, tuple(dropped_channels), tuple(drifts))


# --- the streaming measurement stage ---------------------------------------------------------

@dataclass(frozen=True)
class Measurement:
    """``m`` measured samples: ``values`` (m, 3 (N+2)) with NaN columns for absent channels,
    ``azimuth`` (m,) rad in [0, 2 pi), ``omega`` (m,) rad/s, ``present`` the measured channels."""

    values: np.ndarray
    azimuth: np.ndarray
    omega: np.ndarray
    present: tuple[str, ...]


class SensorStage:
    """Applies a :class:`SensorModel` and :class:`SensorFaults` to consecutive true samples.

    ``n_blades``; ``dt`` sample interval (s); ``seed`` (int or SeedSequence) of the noise,
    biases and jitter. Streaming: filter states, biases, pulse times and stuck values carry over
    between :meth:`measure` calls; :meth:`configure` switches model or faults from the next sample.
    """

    def __init__(self, model: SensorModel, n_blades: int, dt: float, seed=0, faults: SensorFaults = SensorFaults()):
        self.n_blades = int(n_blades)
        self.dt = float(dt)
        self.slices = channel_slices(self.n_blades)
        self.width = 3 * (self.n_blades + 2)
        seed = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        # the white noise from the seed itself (the ideal preset draws what the simulator always drew),
        # biases, their random walk and the pulse jitter from independent children
        self._noise_rng = np.random.default_rng(seed)
        bias_seed, walk_seed, jitter_seed = seed.spawn(3)
        self._walk_rng = np.random.default_rng(walk_seed)
        self._jitter_rng = np.random.default_rng(jitter_seed)
        self._unit_bias = np.random.default_rng(bias_seed).standard_normal(self.width)  # scaled by bias_std
        self._walk = np.zeros(self.width)  # random-walk bias so far
        self._drift = np.zeros(self.width)  # bias-drift fault so far
        self._stuck_value = {}  # column -> held value
        self._colour_state = {}  # column -> last coloured unit noise
        self._time = 0.0  # time of the next sample, s
        self._last_pulse = None  # (pulse index, measured pulse time, measured interval)
        self.model = None
        self.faults = SensorFaults()
        self.configure(model, faults)

    def configure(self, model: SensorModel | None = None, faults: SensorFaults | None = None) -> None:
        """New model and/or faults (None keeps the current one), from the next sample on."""
        if model is not None:
            model.validate(self.dt)
            if self.model is None or (model.anti_alias_hz, model.anti_alias_order) != (
                    self.model.anti_alias_hz, self.model.anti_alias_order):
                self._filter = None
                if model.anti_alias_hz > 0.0:
                    sos = signal.butter(model.anti_alias_order, model.anti_alias_hz, fs=1.0 / self.dt, output="sos")
                    self._filter = (sos, None)
            self.model = model
            sensors = [model.channels[c] for c in CHANNELS]
            self._per_column = {name: np.concatenate(
                [np.full(self.slices[c].stop - self.slices[c].start, getattr(s, name)) for c, s in zip(CHANNELS, sensors)])
                for name in ("noise_std", "noise_corner_hz", "bias_std", "bias_walk_std", "quantum", "full_scale")}
            # first-order low-pass per column, y_n = a y_(n-1) + sqrt(1 - a^2) w_n: 1-sigma kept
            self._colour_pole = np.exp(-2.0 * math.pi * self._per_column["noise_corner_hz"] * self.dt)
        if faults is not None:
            stuck_now = {int(c) for e in faults.stuck for c in e.columns(self.n_blades)}
            self._stuck_value = {c: v for c, v in self._stuck_value.items() if c in stuck_now}
            self._stuck_columns = stuck_now
            self._drift_rate = np.zeros(self.width)
            for element, rate in faults.bias_drift:
                self._drift_rate[element.columns(self.n_blades)] = rate
            kept = {e for e, _ in faults.bias_drift}
            old = {e for e, _ in self.faults.bias_drift}
            for element in old - kept:  # a drift switched off: its bias goes back to none
                self._drift[element.columns(self.n_blades)] = 0.0
            self.faults = faults

    @property
    def present(self) -> tuple[str, ...]:
        """The channels measured now (the model's, minus dropped ones)."""
        return tuple(c for c in self.model.present if c not in self.faults.dropped)

    def measure(self, true_values, unwrapped_azimuth, omega) -> Measurement:
        """Measure ``m`` consecutive true samples: ``true_values`` (m, 3 (N+2)) ``[q, q', q'']``,
        ``unwrapped_azimuth`` (m,) rad (not wrapped), ``omega`` (m,) rad/s."""
        true_values = np.asarray(true_values, dtype=float)
        m = true_values.shape[0]
        cols = self._per_column
        noise = self._noise_rng.standard_normal((m, self.width))
        coloured = np.flatnonzero(cols["noise_corner_hz"] > 0.0)
        if coloured.size and m:
            noise[:, coloured] = self._colour(noise[:, coloured], coloured)
        x = true_values + noise * cols["noise_std"]
        if self._filter is not None:
            sos, zi = self._filter
            if zi is None:  # start in the steady state of the first sample (no start-up transient)
                zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
            x, zi = signal.sosfilt(sos, x, axis=0, zi=zi)
            self._filter = (sos, zi)
        if np.any(cols["bias_walk_std"] > 0.0):
            steps = self._walk_rng.standard_normal((m, self.width)) * cols["bias_walk_std"] * math.sqrt(self.dt)
            walk = self._walk + np.cumsum(steps, axis=0)
        else:
            walk = np.broadcast_to(self._walk, (m, self.width))
        drift = self._drift + self.dt * np.arange(1, m + 1)[:, None] * self._drift_rate
        if np.any(cols["bias_std"] > 0.0) or np.any(walk) or np.any(drift):
            x = x + self._unit_bias * cols["bias_std"] + walk + drift
        if m:
            self._walk, self._drift = walk[-1], drift[-1]
        quantum = cols["quantum"]
        q = quantum > 0.0
        x[:, q] = np.clip(np.round(x[:, q] / quantum[q]) * quantum[q], -cols["full_scale"][q], cols["full_scale"][q])
        for c in sorted(self._stuck_columns):
            if m:
                value = self._stuck_value.setdefault(c, float(x[0, c]))
                x[:, c] = value
        for c in CHANNELS:
            if c not in self.present:
                x[:, self.slices[c]] = np.nan
        azimuth, measured_omega = self._azimuth(np.asarray(unwrapped_azimuth, dtype=float), np.asarray(omega, dtype=float))
        self._time += m * self.dt
        return Measurement(x, azimuth, measured_omega, self.present)

    def _colour(self, white, columns) -> np.ndarray:
        """Unit white noise (m, c) of ``columns`` through their first-order low-passes; the state
        carries over between calls (a column's first sample starts it in its stationary state)."""
        out = np.empty_like(white)
        for j, c in enumerate(columns):
            pole = self._colour_pole[c]
            gain = math.sqrt(1.0 - pole**2)
            previous = self._colour_state.get(c)
            # lfilter's state is the output's memory: y_0 = gain w_0 + state
            state = (1.0 - gain) * white[0, j] if previous is None else pole * previous
            out[:, j], _ = signal.lfilter([gain], [1.0, -pole], white[:, j], zi=[state])
            self._colour_state[c] = out[-1, j]
        return out

    def _azimuth(self, psi, omega) -> tuple[np.ndarray, np.ndarray]:
        """Azimuth and speed from the once-per-rev pulse (true ones without jitter)."""
        two_pi = 2.0 * math.pi
        if self.model.azimuth_jitter_s <= 0.0 or psi.size == 0:
            return np.mod(psi, two_pi), omega.copy()
        t = self._time + self.dt * np.arange(psi.size)
        rev = np.floor(psi / two_pi).astype(np.int64)
        if self._last_pulse is None:  # as if the previous pulse had been seen exactly
            interval = two_pi / omega[0]
            self._last_pulse = (int(rev[0]), float(t[0] - np.mod(psi[0], two_pi) / omega[0]), interval)
        pulse_rev, pulse_t, interval = self._last_pulse
        out_psi, out_omega = np.empty(psi.size), np.empty(psi.size)
        for i in range(psi.size):
            if rev[i] > pulse_rev:  # blade 1 passed psi = 0 since the last sample: a pulse
                crossing = t[i] - (psi[i] - rev[i] * two_pi) / omega[i]
                measured = crossing + self.model.azimuth_jitter_s * self._jitter_rng.standard_normal()
                interval, pulse_rev, pulse_t = measured - pulse_t, int(rev[i]), measured
            out_omega[i] = two_pi / interval
            out_psi[i] = two_pi * (t[i] - pulse_t) / interval
        self._last_pulse = (pulse_rev, pulse_t, interval)
        wrapped = np.mod(out_psi, two_pi)
        return np.where(wrapped >= two_pi, 0.0, wrapped), out_omega

