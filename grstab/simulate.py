"""Time integration of the nonlinear rotor model (fixed step, classical 4th-order Runge-Kutta).

Used by the simulator node (through :class:`RotorSimulator`), the LCE checks and the tests. The step is fixed so that samples
come out on a regular grid (the monitor's 1 kHz stream); ``substeps`` RK4 steps are taken per
output sample. The saturated damper is only piecewise smooth, so near ``|phi'| = v_L`` the
local order drops; the error against a tight adaptive reference is measured in the tests.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .aging import AgingProfile, AgingProfileError, Constant, blade_deviations
from .excitation import ExcitationSettings, HubExcitation
from .model import AgedDynamics, Airframe, AirframeCoupling, Rotor, accelerations
from .sensors import CHANNELS, IDEAL_NOISE_STD, PRESETS, SensorFaults, SensorModel, SensorStage, channel_slices
from .sensors import preset as preset_sensors


@dataclass(frozen=True)
class SpeedVariation:
    """Rotor-speed variation about the governed speed, from ``start_s`` (s) on: a governor's
    hunting and random speed fluctuations, as fractions of the governed speed.

    - hunting: ``hunting_fraction * sin(2 pi hunting_hz (t - start_s))``;
    - random: a sum of ``components`` sines of random frequencies, uniform in
      ``[random_low_hz, random_high_hz]``, and random signs (``seed``), each starting at 0 at
      ``start_s``, scaled so that the sum's mean square is ``random_fraction^2`` (aperiodic:
      the frequencies are not commensurate).

    Both start at zero at ``start_s``, so a variation switched on while the rotor runs leaves the
    speed continuous (only its rate steps). Speed, azimuth and rate are exact (sums of sines
    and their integrals and derivatives).
    """

    hunting_fraction: float = 0.0
    hunting_hz: float = 0.3
    random_fraction: float = 0.0
    random_low_hz: float = 0.05
    random_high_hz: float = 2.0
    seed: int = 0
    start_s: float = 0.0
    components: int = 32

    MAX_FRACTION = 0.1  # beyond +-10 % the rotor is not running at a speed but starting or stopping

    def __post_init__(self):
        for name in ("hunting_fraction", "random_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= self.MAX_FRACTION):
                raise ValueError(f"{name}: must be in [0, {self.MAX_FRACTION:g}] (a fraction of the speed), got {value!r}")
        for name in ("hunting_hz", "random_low_hz", "random_high_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 50.0):
                raise ValueError(f"{name}: must be in (0, 50] Hz, got {value!r}")
        if not self.random_low_hz < self.random_high_hz:
            raise ValueError(f"random_low_hz: must be below random_high_hz ({self.random_high_hz:g}), "
                             f"got {self.random_low_hz:g}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ValueError(f"start_s: must be finite and >= 0, got {self.start_s!r}")
        if int(self.components) != self.components or self.components < 1:
            raise ValueError(f"components: must be an integer >= 1, got {self.components!r}")

    @cached_property
    def _sines(self) -> tuple[np.ndarray, np.ndarray]:
        """Amplitudes (fractions of the speed) and angular frequencies (rad/s) of every sine."""
        amplitude, frequency = [], []
        if self.hunting_fraction > 0.0:
            amplitude.append(self.hunting_fraction)
            frequency.append(self.hunting_hz)
        if self.random_fraction > 0.0:
            rng = np.random.default_rng(self.seed)
            hz = rng.uniform(self.random_low_hz, self.random_high_hz, self.components)
            signs = rng.choice([-1.0, 1.0], self.components)
            amplitude += list(signs * self.random_fraction * math.sqrt(2.0 / self.components))
            frequency += list(hz)
        return np.array(amplitude), 2.0 * math.pi * np.array(frequency)

    def _phase(self, t):
        amplitude, w = self._sines
        tau = np.maximum(np.asarray(t, dtype=float) - self.start_s, 0.0)[..., None]
        return amplitude, w, tau * w, tau[..., 0] > 0.0

    def fraction(self, t):
        """The speed's deviation from the governed speed at ``t`` (s), a fraction."""
        amplitude, _, phase, _ = self._phase(t)
        return np.sin(phase) @ amplitude

    def fraction_integral(self, t):
        """``integral_0^t fraction dt`` in s (the azimuth's share, per rad/s of governed speed)."""
        amplitude, w, phase, _ = self._phase(t)
        return (1.0 - np.cos(phase)) @ (amplitude / w) if w.size else np.zeros(np.shape(t))

    def fraction_rate(self, t):
        """``d fraction / dt`` in 1/s (0 before ``start_s``)."""
        amplitude, w, phase, running = self._phase(t)
        return np.where(running, np.cos(phase) @ (amplitude * w), 0.0)


@dataclass(frozen=True)
class SpeedProfile:
    """Rotor speed: ``omega_start`` (rad/s) until ``ramp_start`` (s), then linear to ``omega_end``
    over ``ramp_duration`` (s), constant after (a run-up, or a run-down to a lower
    ``omega_end``), plus ``variation`` about the governed speed ``omega_end`` (hunting, random
    fluctuations; :class:`SpeedVariation`). A constant speed is ``SpeedProfile(omega)``.
    The model feels the speed's rate (:meth:`omega_rate`, the ``Omega'`` terms of
    :mod:`grstab.model`)."""

    omega_start: float
    omega_end: float | None = None
    ramp_start: float = 0.0
    ramp_duration: float = 0.0
    azimuth_start: float = 0.0
    variation: SpeedVariation = SpeedVariation()

    def _end(self) -> float:
        return self.omega_start if self.omega_end is None else self.omega_end

    def governed(self, t):
        """The governed speed in rad/s at time ``t`` (s): the ramp without the variation."""
        if self.ramp_duration <= 0.0:
            return np.where(np.asarray(t) >= self.ramp_start, self._end(), self.omega_start) * 1.0
        frac = np.clip((np.asarray(t, dtype=float) - self.ramp_start) / self.ramp_duration, 0.0, 1.0)
        return self.omega_start + frac * (self._end() - self.omega_start)

    def omega(self, t):
        """Rotor speed in rad/s at time ``t`` (s)."""
        return self.governed(t) + self._end() * self.variation.fraction(t)

    def omega_rate(self, t):
        """The speed's rate ``Omega'`` in rad/s^2 at time ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        ramp = 0.0
        if self.ramp_duration > 0.0:
            during = (t >= self.ramp_start) & (t < self.ramp_start + self.ramp_duration)
            ramp = np.where(during, (self._end() - self.omega_start) / self.ramp_duration, 0.0)
        return ramp + self._end() * self.variation.fraction_rate(t)

    def azimuth(self, t):
        """Blade-1 azimuth ``psi(t) = psi_0 + integral of Omega`` in rad (not wrapped)."""
        t = np.asarray(t, dtype=float)
        w0, w1, t0 = self.omega_start, self._end(), self.ramp_start
        dur = max(self.ramp_duration, 0.0)
        before = np.minimum(t, t0)
        during = np.clip(t - t0, 0.0, dur)
        after = np.maximum(t - t0 - dur, 0.0)
        ramp = w0 * during + (0.5 * (w1 - w0) * during**2 / dur if dur > 0 else 0.0)
        return self.azimuth_start + w0 * before + ramp + w1 * after + w1 * self.variation.fraction_integral(t)

    def continued(self, t: float, **changes) -> "SpeedProfile":
        """This profile with ``changes`` (fields of :class:`SpeedProfile`) from time ``t`` (s) on,
        the azimuth continuous at ``t``."""
        new = dataclasses.replace(self, **changes)
        shift = float(self.azimuth(t)) - float(new.azimuth(t))
        return dataclasses.replace(new, azimuth_start=new.azimuth_start + shift)


def _rk4(deriv, state: np.ndarray, dt: float, k1: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step; ``deriv(s, stage)`` evaluates ``s'`` at the step's start
    (``stage`` 0), midpoint (1) or end (2). ``k1`` may be passed when already known."""
    half = 0.5 * dt
    k1 = deriv(state, 0) if k1 is None else k1
    k2 = deriv(state + half * k1, 1)
    k3 = deriv(state + half * k2, 1)
    k4 = deriv(state + dt * k3, 2)
    return state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step(rotor: Rotor, state: np.ndarray, t: float, dt: float, speed: SpeedProfile,
             force=(0.0, 0.0), force_end=None) -> np.ndarray:
    """One RK4 step of ``s' = f(s, t)`` from ``t`` to ``t + dt``; the hub force (N) goes linearly
    from ``force`` at ``t`` to ``force_end`` at ``t + dt`` (``None``: held at ``force``)."""
    n = rotor.n_dof
    taus = (t, t + 0.5 * dt, t + dt)
    start = np.asarray(force, dtype=float)
    end = start if force_end is None else np.asarray(force_end, dtype=float)
    forces = (start, 0.5 * (start + end), end)

    def deriv(s, stage):
        tau = taus[stage]
        return np.concatenate([s[n:], accelerations(rotor, s, speed.azimuth(tau), speed.omega(tau), forces[stage],
                                                    speed.omega_rate(tau))])

    return _rk4(deriv, state, dt)


def integrate(rotor: Rotor, state0, speed: SpeedProfile, duration: float, dt: float,
              substeps: int = 1, force=None, t0: float = 0.0):
    """Integrate from ``t0`` for ``duration`` s, sampling every ``dt`` s.

    ``force``: ``None`` (no excitation) or an array ``(m + 1, 2)`` of hub forces in N at the
    ``m + 1`` sample times, linear in between (as :class:`RotorSimulator` makes it). Returns
    ``(t, states)``, shapes ``(m+1,)`` and ``(m+1, 2n)``, including the initial state.
    """
    n_samples = int(round(duration / dt))
    states = np.empty((n_samples + 1, rotor.n_states))
    states[0] = np.asarray(state0, dtype=float)
    if force is None:
        force = np.zeros((n_samples + 1, 2))
    force = np.asarray(force, dtype=float)
    if force.shape != (n_samples + 1, 2):
        raise ValueError(f"force: expected shape ({n_samples + 1}, 2), got {force.shape}")
    h = dt / substeps
    s = states[0]
    for i in range(n_samples):
        for j in range(substeps):
            fraction = np.array([j, j + 1]) / substeps
            f0, f1 = (force[i] + fr * (force[i + 1] - force[i]) for fr in fraction)
            s = rk4_step(rotor, s, t0 + i * dt + j * h, h, speed, f0, f1)
        states[i + 1] = s
    return t0 + dt * np.arange(n_samples + 1), states


# Measured channels (CHANNELS, channel_slices: grstab.sensors), in the order of the measurement
# vector [q, q', q''] (length 3 (N + 2)). The simulator's defaults (the gr_sim node's parameters
# take them): the ideal sensor preset (white noise only, 1-sigma per channel in SI units; the
# default, so that every committed sample and benchmark stays as it was) and a band-limited random
# hub force of 200 N per axis below 20 Hz.
DEFAULT_SENSORS = "ideal"
DEFAULT_NOISE_STD = IDEAL_NOISE_STD
DEFAULT_EXCITATION = ExcitationSettings(force_std=200.0, cutoff_hz=20.0)
DEFAULT_INITIAL_LAG_RAD = 0.01  # blade 1 (breaks the symmetry, so every mode starts moving)
# Validity of the small-angle (linearised) equations of motion: lag angles up to 0.1 rad (5.7 deg:
# sin and cos within 0.17 % and 0.5 % of phi and 1) and hub displacements up to 0.1 m (an assumed
# linear range of the landing gear; the presets give none). Beyond them the simulator keeps
# integrating the same equations, which no longer describe a real rotor.
SMALL_ANGLE_LAG_RAD = 0.1
SMALL_ANGLE_HUB_M = 0.1


def small_angle_excess(n_blades: int, states) -> str | None:
    """Why ``states`` (m, 2(N+2)) leave the small-angle model's validity, or None while they do not."""
    states = np.asarray(states, dtype=float)
    lag = float(np.max(np.abs(states[:, 2:2 + n_blades]), initial=0.0))
    hub = float(np.max(np.abs(states[:, :2]), initial=0.0))
    if lag > SMALL_ANGLE_LAG_RAD:
        return f"a lag angle reached {lag:.3g} rad (> {SMALL_ANGLE_LAG_RAD} rad)"
    if hub > SMALL_ANGLE_HUB_M:
        return f"the hub moved {hub:.3g} m (> {SMALL_ANGLE_HUB_M} m)"
    return None


def noise_std_vector(n_blades: int, channel_std: dict[str, float]) -> np.ndarray:
    """Per-entry noise standard deviations (shape ``(3 (N+2),)``) from one value per channel name
    (units of the channel: m, rad, m/s, rad/s, m/s^2, rad/s^2); missing channels get 0."""
    unknown = sorted(set(channel_std) - set(CHANNELS))
    if unknown:
        raise ValueError(f"noise std: unknown channel {unknown[0]!r}; known: {list(CHANNELS)}")
    std = np.zeros(3 * (n_blades + 2))
    for name, where in channel_slices(n_blades).items():
        std[where] = channel_std.get(name, 0.0)
    if not np.all(np.isfinite(std)) or np.any(std < 0.0):
        raise ValueError(f"noise std: must be finite and non-negative, got {std.tolist()}")
    return std


@dataclass(frozen=True)
class SimulatorSamples:
    """``m`` consecutive samples of the simulated rotor (N blades, n = N + 2).

    Sample ``i`` is the state at ``time[i]``; the hub force is linear between its values at the
    samples, aging is held over the interval that starts there, and ``acceleration[i]`` is
    ``q''`` at ``time[i]`` with that force and aging.
    """

    time: np.ndarray  # (m,) s
    azimuth: np.ndarray  # (m,) true blade-1 azimuth, rad, wrapped to [0, 2 pi)
    omega: np.ndarray  # (m,) true rad/s
    state: np.ndarray  # (m, 2n) true [q, q']
    acceleration: np.ndarray  # (m, n) true q''
    measured: np.ndarray  # (m, 3n) [q, q', q''] as the sensors measure them (NaN: channel absent)
    force: np.ndarray  # (m, 2) hub force, N
    stiffness_deviation: np.ndarray  # (m, N)
    damping_deviation: np.ndarray  # (m, N)
    measured_azimuth: np.ndarray = None  # (m,) rad in [0, 2 pi), as measured (once-per-rev pulse)
    measured_omega: np.ndarray = None  # (m,) rad/s, as measured
    present: tuple = CHANNELS  # the measured channels
    omega_rate: np.ndarray = None  # (m,) true rad/s^2
    airframe_state: np.ndarray = None  # (m, 2M) true [z, z'] of the airframe modes (m, m/s; not measured)

    def channel(self, name: str) -> np.ndarray:
        """Measured values of one of :data:`CHANNELS`, shape ``(m, 2)`` or ``(m, N)``."""
        return self.measured[:, channel_slices(self.stiffness_deviation.shape[1])[name]]


@dataclass(frozen=True)
class SimulatorTruth:
    """What the simulator is running at ``time`` (s): speed (rad/s), per-blade deviations (N,),
    damper laws and the aged dampers' zero-rate slopes (N,) in N m s/rad."""

    time: float
    omega: float
    stiffness_deviation: np.ndarray
    damping_deviation: np.ndarray
    damper_law: tuple[str, ...]
    damper_slope: np.ndarray


class RotorSimulator:
    """Streaming simulation of the nonlinear rotor with aging, hub excitation and measurement noise.

    Fixed-step RK4 (``substeps`` steps per sample interval ``dt`` s) of the model of
    :mod:`grstab.model`, evaluated through :class:`grstab.model.AgedDynamics`. Speed from
    ``speed`` (:class:`SpeedProfile`; :meth:`set_speed` changes it while running). ``stiffness_aging``/``damping_aging``:
    one :mod:`grstab.aging` profile per blade (default: none). ``noise_std``: one standard
    deviation per channel name of :data:`CHANNELS` (white noise only; channels not named: none);
    ``sensors``: a :class:`grstab.sensors.SensorModel` or preset name instead (not both; neither:
    white noise as ``noise_std``), ``sensor_faults`` its faults. ``seed`` seeds the random force
    and the sensors (independent streams). ``initial_state`` (2n,), default at rest.
    ``airframe`` (:class:`grstab.model.Airframe`): the hub's rotated, hardening gear and airframe
    modes; the modes' coordinates are integrated with the rotor's (:attr:`airframe_state`, from
    rest) but not measured: samples and sensors see the rotor's N + 2 coordinates only.
    :meth:`set_airframe` changes it while running.

    ``step(m)`` returns the next ``m`` samples; aging, excitation and noise settings may be
    changed between calls and apply from the next sample.
    """

    def __init__(self, rotor: Rotor, dt: float, speed: SpeedProfile | None = None, substeps: int = 1,
                 stiffness_aging=None, damping_aging=None, excitation: ExcitationSettings = ExcitationSettings(),
                 noise_std: dict[str, float] | None = None, seed: int = 0, initial_state=None,
                 sensors: SensorModel | str | None = None, sensor_faults: SensorFaults = SensorFaults(),
                 airframe: Airframe = Airframe()):
        if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
            raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
        self.rotor = rotor
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.speed = SpeedProfile(rotor.omega_nominal) if speed is None else speed
        force_seed, noise_seed = np.random.SeedSequence(seed).spawn(2)
        self.excitation = HubExcitation(self.dt, excitation, seed=force_seed)
        if sensors is not None and noise_std is not None:
            raise ValueError("RotorSimulator: give noise_std or sensors, not both")
        if isinstance(sensors, str):
            sensors = preset_sensors(sensors)
        model = sensors if sensors is not None else PRESETS["ideal"].with_noise_std(
            {c: (noise_std or {}).get(c, 0.0) for c in CHANNELS})
        noise_std_vector(rotor.n_blades, noise_std or {})  # names checked
        self.sensors = SensorStage(model, rotor.n_blades, self.dt, seed=noise_seed, faults=sensor_faults)
        self._dynamics = AgedDynamics(rotor)
        none = (Constant(0.0),) * rotor.n_blades
        self.stiffness_aging, self.damping_aging = none, none
        self.set_aging(stiffness_aging, damping_aging)
        state = np.zeros(rotor.n_states) if initial_state is None else np.array(initial_state, dtype=float)
        if state.shape != (rotor.n_states,):
            raise ValueError(f"initial_state: expected shape ({rotor.n_states},), got {state.shape}")
        self.state = state
        self.airframe, self.airframe_state, self._coupling = Airframe(), np.zeros(0), None
        self.set_airframe(airframe)
        self._index = 0
        self._force_ahead = None  # (1, 2) hub force at the next sample, N (drawn one sample ahead)

    @property
    def time(self) -> float:
        """Time of the next sample, s."""
        return self._index * self.dt

    def set_aging(self, stiffness=None, damping=None) -> None:
        """Replace the per-blade profiles (tuples of N profiles); ``None`` keeps the current ones."""
        for name, profiles in (("stiffness_aging", stiffness), ("damping_aging", damping)):
            if profiles is not None and len(profiles) != self.rotor.n_blades:
                raise AgingProfileError(f"{name}: expected {self.rotor.n_blades} profiles, got {len(profiles)}")
        self.stiffness_aging = self.stiffness_aging if stiffness is None else tuple(stiffness)
        self.damping_aging = self.damping_aging if damping is None else tuple(damping)

    def set_speed(self, **changes) -> None:
        """Change the speed profile's fields (:class:`SpeedProfile`) from the next sample on, the
        azimuth continuous; a new ``variation`` should start at :attr:`time` to keep the speed
        continuous too (:class:`SpeedVariation`)."""
        self.speed = self.speed.continued(self.time, **changes)

    def set_airframe(self, airframe: Airframe) -> None:
        """A new airframe from the next sample on: the rotor's state goes on unchanged; mode ``j``
        of the new airframe keeps the state of mode ``j`` of the old one when there was one (a
        changed mode keeps its displacement and rate), a new mode starts at rest, and a removed
        mode's state is dropped."""
        if not isinstance(airframe, Airframe):
            raise ValueError(f"airframe: expected a grstab.model.Airframe, got {type(airframe).__name__}")
        old, new = self.airframe.n_modes, airframe.n_modes
        kept = min(old, new)
        state = np.zeros(2 * new)
        state[:kept], state[new:new + kept] = self.airframe_state[:kept], self.airframe_state[old:old + kept]
        self.airframe, self.airframe_state = airframe, state
        # Airframe() changes nothing: the rotor's own equations, at their speed
        self._coupling = None if airframe.adds_nothing else AirframeCoupling(self.rotor, airframe)

    def set_noise_std(self, noise_std: dict[str, float]) -> None:
        """New white-noise standard deviation per channel (channels not named are set to 0)."""
        noise_std_vector(self.rotor.n_blades, noise_std)  # names and values checked
        self.sensors.configure(self.sensors.model.with_noise_std({c: noise_std.get(c, 0.0) for c in CHANNELS}))

    def set_sensors(self, model: SensorModel | None = None, faults: SensorFaults | None = None) -> None:
        """New sensor model and/or faults (None keeps the current one), from the next sample."""
        self.sensors.configure(model, faults)

    def step(self, m: int) -> SimulatorSamples:
        """Advance ``m`` samples; returns them (starting with the current state)."""
        n, dt, h = self.rotor.n_dof, self.dt, self.dt / self.substeps
        t = (self._index + np.arange(m)) * dt
        # The force is linear between samples (its value at the next sample is drawn one sample
        # ahead): a held force would make the hub acceleration jump at every sample, which no
        # real accelerometer shows and which biases identification from filtered signals.
        ahead = self.excitation.next(m + (self._force_ahead is None))
        if self._force_ahead is not None:
            ahead = np.vstack([self._force_ahead, ahead])
        force, self._force_ahead = ahead[:-1], ahead[-1:]
        dk = blade_deviations(self.stiffness_aging, t)
        dc = blade_deviations(self.damping_aging, t)
        # stage times of every RK4 step: (sample, substep, start/mid/end)
        stage_fraction = (np.arange(self.substeps)[:, None] + np.array([0.0, 0.5, 1.0])) / self.substeps
        taus = t[:, None, None] + dt * stage_fraction
        stage_force = (force[:, None, None, :] + stage_fraction[None, :, :, None]
                       * (ahead[1:] - force)[:, None, None, :]).tolist()
        psi, omega = self.speed.azimuth(taus).tolist(), self.speed.omega(taus).tolist()
        omega_rate = self.speed.omega_rate(taus).tolist()
        n_modes = self.airframe.n_modes
        states = np.empty((m, 2 * n))
        acc = np.empty((m, n))
        airframe_states = np.empty((m, 2 * n_modes))
        # integrated state: the rotor's [q, q'], then the airframe modes' [z, z']
        s = np.concatenate([self.state, self.airframe_state])
        deriv_at = self._derivative_factory(n)
        for i in range(m):
            dk_i, dc_i = dk[i], dc[i]
            for j in range(self.substeps):
                deriv = deriv_at(psi[i][j], omega[i][j], omega_rate[i][j], stage_force[i][j], dk_i, dc_i)
                k1 = deriv(s, 0)
                if j == 0:
                    states[i], acc[i], airframe_states[i] = s[:2 * n], k1[n:2 * n], s[2 * n:]
                s = _rk4(deriv, s, h, k1)
        if not np.all(np.isfinite(s)):
            raise FloatingPointError(f"RotorSimulator: the state diverged (non-finite) before t = {t[-1] + dt:g} s")
        self.state, self.airframe_state = s[:2 * n], s[2 * n:]
        self._index += m
        psi0, omega0 = np.array([p[0][0] for p in psi]), np.array([w[0][0] for w in omega])
        rate0 = np.array([r[0][0] for r in omega_rate])
        measurement = self.sensors.measure(np.concatenate([states, acc], axis=1), psi0, omega0)
        return SimulatorSamples(time=t, azimuth=np.mod(psi0, 2.0 * np.pi), omega=omega0, state=states,
                                acceleration=acc, measured=measurement.values, force=force, stiffness_deviation=dk,
                                damping_deviation=dc, measured_azimuth=measurement.azimuth,
                                measured_omega=measurement.omega, present=measurement.present, omega_rate=rate0,
                                airframe_state=airframe_states)

    def _derivative_factory(self, n: int):
        """``deriv_at(psi, omega, omega_rate, force, dk, dc)`` -> ``deriv(x, stage)`` of one RK4
        step (the stage values of ``psi``, ``omega``, ``omega_rate`` and ``force``; the integrated
        ``x`` is ``[q, q']`` then the modes' ``[z, z']``)."""
        accelerate = self._dynamics.accelerations
        coupling = self._coupling
        if coupling is None:
            def deriv_at(psi_j, omega_j, rate_j, f_j, dk_i, dc_i):
                def deriv(x, stage):
                    return np.concatenate([x[n:], accelerate(x, psi_j[stage], omega_j[stage], f_j[stage], dk_i, dc_i,
                                                             rate_j[stage])])
                return deriv
            return deriv_at
        n_modes = coupling.n_modes
        # [r, z, r', z'] out of [q, q', z, z'] (what AirframeCoupling.forces takes)
        hub_and_modes = np.concatenate([[0, 1], 2 * n + np.arange(n_modes), [n, n + 1],
                                        2 * n + n_modes + np.arange(n_modes)]).astype(int)
        forces = coupling.forces

        def deriv_at(psi_j, omega_j, rate_j, f_j, dk_i, dc_i):
            def deriv(x, stage):
                hub_force, mode_acceleration = forces(x[hub_and_modes])
                rotor_state = x[:2 * n]
                q_ddot = accelerate(rotor_state, psi_j[stage], omega_j[stage], np.add(f_j[stage], hub_force),
                                    dk_i, dc_i, rate_j[stage])
                return np.concatenate([rotor_state[n:], q_ddot, x[2 * n + n_modes:], mode_acceleration])
            return deriv
        return deriv_at

    def truth(self) -> SimulatorTruth:
        """The rotor's parameters at the time of the next sample."""
        t = self.time
        dk = blade_deviations(self.stiffness_aging, t)
        dc = blade_deviations(self.damping_aging, t)
        return SimulatorTruth(time=t, omega=float(self.speed.omega(t)), stiffness_deviation=dk,
                              damping_deviation=dc, damper_law=self.rotor.damper_law,
                              damper_slope=self.rotor.aged(dk, dc).lag_damping)
