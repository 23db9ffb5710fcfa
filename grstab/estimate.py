"""What the monitor does with what is measured: the identification input and the LCE states
when channels are absent or noisy.

**Channels.** A ``RotorState`` channel is absent when its per-blade array is empty or its fixed-size
hub array is NaN; the pipeline stages an absent channel as NaN (never 0) and
:func:`channel_presence` tells it apart from a corrupted value (some elements NaN).

**Identification from lag angles and hub accelerations only** (:class:`LagAnglePrefilter`). The
blade equation (:mod:`grstab.identify`) needs ``phi, phi', phi''`` and the hub accelerations; a
real rotor measures ``phi`` and ``x'', y''``. Differentiating a 0.02 deg-noise angle twice makes an
acceleration noisier than the signal, so the monitor does what the refined instrumental-variable
method for continuous-time models does (Young's SRIVC; Garnier & Young, *Identification of
continuous-time models from sampled data*, 2008): every term of the blade equation goes through
the same linear prefilter ``F(s)``, and the prefiltered derivatives come exactly from the
filter's states (``s F``, ``s^2 F`` applied to ``phi``: no differentiation of noise). With
constant coefficients (constant Omega, linear dampers) the equation holds for the prefiltered
signals as it does for the true ones::

    J (s^2 F phi) + C (s F phi) + K_eff (F phi) + S (F [-x'' sin psi_k + y'' cos psi_k]) = 0

The hub term is filtered in blade 1's rotating frame (``a_t = -x'' sin psi + y'' cos psi``,
``a_r = x'' cos psi + y'' sin psi``; blade ``k`` sees ``a_t cos d_k - a_r sin d_k``, ``d_k`` its
azimuth offset), so one filter serves every blade, and rotated back into hub accelerations that
give exactly the filtered term in :meth:`grstab.identify.BladeEquations.regression`.

``F(s) = omega_f^2 s / ((s^2 + 2 zeta_f omega_f s + omega_f^2)(s + omega_hp)) L(s)``:

- ``omega_f^2 / (s^2 + 2 zeta_f omega_f s + omega_f^2)`` at the nominal lag frequency ``omega_f =
  sqrt(K_eff / J)``: SRIVC's ``1 / A(s)``, which makes the equation error ``A F n_phi`` of a white
  angle noise ``n_phi`` nearly white again (the weighting of maximum likelihood). ``zeta_f``
  (default 0.2, above the rotor's few per cent) shortens the filter's memory (its settling after a
  start or gap) for a small loss of efficiency;
- ``s / (s + omega_hp)`` removes a constant lag-angle bias (``omega_hp = 0.3 omega_f``);
- ``L(s)``: an 8th-order Butterworth low-pass at ``lowpass_hz`` (default 40 Hz, far above the
  rotor's lag motion and far below the sensors' anti-alias filter), after which the samples are
  **decimated** by ``decimation`` (default 10: 100 Hz): the equation errors of the decimated
  samples are then close to uncorrelated, which the identifier's covariance assumes (a 1 kHz
  stream of low-passed errors would make it report sigmas three times too small).

**Measured lag rates and accelerations are fused with the angle** before the prefilter, where
they are there (:class:`LagAngleFusion`): near the lag frequency, where the identification's
information is, ``phi' / (j omega_f)`` and ``phi'' / (j omega_f)^2`` are further measurements of
the angle. With the band-pass ``B(s) = 2 zeta_f omega_f s / (s^2 + 2 zeta_f omega_f s +
omega_f^2)`` (1 at ``omega_f``) the differences ``d_j = B^j (x_j / s^j) - B^j phi`` of the
derivative channels ``x_1 = phi'``, ``x_2 = phi''`` hold only noise (the true parts cancel), so
``phi + sum_j k_j d_j`` is the true angle plus noise for any weights (``B^j / s^j`` has no
integrator: a channel's bias is a constant, removed by the prefilter's high-pass). Near
``omega_f`` its noise is ``(1 - sum k_j) n_phi + sum k_j n_j / (j omega_f)^j``, least for weights
in proportion to the inverse noise densities ``N_phi``, ``N_j / omega_f^(2 j)``. The densities are
estimated from the channels themselves: their variance above ``NOISE_BAND_HZ`` (far above the
rotor's motion; every channel passes the same anti-alias filter, so the ratios hold), averaged
over the last ``FUSION_MEMORY_S`` (exponential forgetting, so that a sensor that fails during a
run is judged on its recent data). A channel that disagrees with the angle (``d_j`` with more than
``FUSION_GATE`` times the variance the densities predict: a stuck or wrong sensor) is not fused.

**The prefiltered identification's sigma** (:func:`prefilter_variance_factor`). The identifier's
covariance assumes white equation errors. The prefiltered error ``F (A n_phi + S n_u)`` is not
white when ``zeta_f`` is above the rotor's damping: it dips at the lag frequency, where the
regressors hold their power, so the white-error sigma is wider than the estimate's spread
(about 2.6x on 0.02 deg lag-angle sensors). The factor that corrects the variance comes from the
design alone: the error's and the regressors' spectra from the nominal blade, the prefilter, the
fusion weights and the noise levels the channels show above ``NOISE_BAND_HZ``. The monitor
publishes the corrected sigma; its alarm rules keep the white-error sigma as their noise
allowance (:class:`grstab.identify.IdentificationResult`).

Discretisation: the bilinear transform of each of ``F, s F, s^2 F`` (a linear map, so the
prefiltered equation holds with the filters' own discretisation error), prewarped at
``omega_f`` so that the discrete ``s`` is the exact derivative at the lag frequency (plain, it
overstates it by ``(omega T)^2 / 12``, which biased dK by +3e-5); the fusion's band-passes alike.
After a reset (start, gap, a change of the measured channels) the filters start at rest; the first ``settle_s`` (five of the slowest time constants)
are not identified from (7 time constants: the start-up transient down to 1e-3).

A varying speed adds ``(J + a S) Omega'`` to each blade equation (:mod:`grstab.model`); its
prefiltered form is ``F Omega' = s F Omega``, the measured speed through the derivative filter
(:class:`SpeedRate` gives the unfiltered rate for measured channels and the LCE; a speed measured
once per revolution is smoothed first, :class:`SpeedForRate`).

Limits: saturated dampers are nonlinear in ``phi'`` (the prefilter does not commute with them):
without a measured lag rate they are not identified. A varying speed changes ``K_eff`` with
Omega^2, which the prefilter does not commute with either; the identity then holds to the order of
the speed change over the filter memory.

**LCE states.** The Jacobian of the model depends on the state only through the lag rates (the
saturated dampers' slopes); an absent lag rate is estimated by a band-limited differentiator of
the measured lag angle (``s w^2 / (s^2 + sqrt2 w s + w^2)``, ``w`` = 2 pi 20 Hz). Absent hub
displacements and velocities stay NaN: neither the Jacobian, the identification nor the growth
monitor reads them.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from .model import Rotor

CHANNEL_NAMES = ("hub_displacement", "lag_angle", "hub_velocity", "lag_rate", "hub_acceleration", "lag_acceleration")
NEEDED_FOR_IDENTIFICATION = ("lag_angle", "hub_acceleration")
MAY_BE_ABSENT = ("hub_displacement", "hub_velocity", "lag_rate", "lag_acceleration")
"""Channels a sample may lack; a NaN lag angle or hub acceleration is a bad sample (``not_finite``)."""
DIFFERENTIATOR_HZ = 20.0  # LCE lag-rate estimate: bandwidth of the differentiator, Hz
NOISE_BAND_HZ = 80.0  # channel noise densities from the variance above this (far above the rotor's motion)
FUSION_GATE = 10.0  # a derivative channel whose disagreement with the angle exceeds its predicted variance this much is not fused
VARIANCE_FACTOR_POINTS = 20000  # frequency grid of the prefilter's variance factor (0.014 rad/s steps at 1 kHz)
STEPPED_SPEED_HZ = 0.2  # a speed held between updates (once per rev) is low-passed here before its rate is taken
FUSION_MEMORY_S = 10.0  # time constant of the fusion's noise and agreement statistics, s (one identification window)


def channel_presence(q, qd, qdd) -> np.ndarray:
    """Per sample, which of :data:`CHANNEL_NAMES` are measured: (m, 6) bool, False where every
    element of the channel is NaN (absent). ``q, qd, qdd`` (m, N+2) as a SampleBatch holds them."""
    blocks = []
    for values in (q, qd, qdd):
        values = np.asarray(values, dtype=float)
        blocks += [~np.all(np.isnan(values[:, :2]), axis=1), ~np.all(np.isnan(values[:, 2:]), axis=1)]
    return np.stack(blocks, axis=1)


def checkable_values(q, qd, qdd) -> np.ndarray:
    """``[q, qd, qdd]`` (m, 3 (N+2)) with the absent channels of :data:`MAY_BE_ABSENT` set to 0,
    for the ingest's range and finiteness checks only (nothing downstream reads these zeros)."""
    presence = channel_presence(q, qd, qdd)
    parts = []
    for block, values in enumerate((q, qd, qdd)):
        values = np.asarray(values, dtype=float)
        for column, where in ((2 * block, slice(0, 2)), (2 * block + 1, slice(2, None))):
            absent = ~presence[:, column, None] if CHANNEL_NAMES[column] in MAY_BE_ABSENT else False
            parts.append(np.where(absent, 0.0, values[:, where]))
    return np.concatenate(parts, axis=1)


class _StreamingFilter:
    """A discrete filter (second-order sections) applied column-wise, keeping its state between
    calls; :meth:`reset` starts it at rest."""

    def __init__(self, sos: np.ndarray, columns: int):
        self.sos = sos
        self.columns = columns
        self.reset()

    def reset(self) -> None:
        self._zi = np.zeros((self.sos.shape[0], 2, self.columns))

    def start_steady(self, x0) -> None:
        """Start in the steady state of a constant input ``x0`` (columns,), not at rest."""
        self._zi = signal.sosfilt_zi(self.sos)[:, :, None] * np.asarray(x0, dtype=float)[None, None, :]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y, self._zi = signal.sosfilt(self.sos, x, axis=0, zi=self._zi)
        return y


class SpeedForRate:
    """The measured speed as its rate is taken of (rad/s), sample by sample: as measured where it
    changes from sample to sample (an encoder, a simulator's truth); low-passed at
    :data:`STEPPED_SPEED_HZ` (2nd-order Butterworth) where it is held between updates (a
    once-per-rev pulse: over the last two seconds of samples it changed, but never at two
    consecutive samples). A held speed's steps hold the pulse timing's jitter more than any speed
    change: 2e-5 s of jitter at 5 Hz, differentiated, made an 8 s window of the ``minimal`` sensors
    read dK from -16 % to +20 % on a rotor at a constant speed. The low-pass delays it by about
    1.1 s: such a speed follows run-ups, not a governor's hunting (docs/model.md). A constant speed
    that starts to change (a run-up) is not held: it changes at consecutive samples at once.
    ``fs``: the sample rate (Hz). Kept between calls; :meth:`reset` after a gap (the low-pass then
    starts again in the steady state of the next speed)."""

    def __init__(self, fs: float):
        self._smooth = _StreamingFilter(signal.butter(2, STEPPED_SPEED_HZ, fs=fs, output="sos"), 1)
        self._memory_samples = 2.0 * fs
        self._since_change = self._since_consecutive = math.inf  # samples since the last (consecutive) change
        self.stepped = False  # the speed is held between updates
        self.reset()

    def reset(self) -> None:
        self._last = np.full(2, math.nan)
        self._restart = True

    def __call__(self, omega) -> np.ndarray:
        """``omega`` (m,) rad/s as measured -> (m,) rad/s to take the rate of."""
        omega = np.asarray(omega, dtype=float)
        if omega.size == 0:
            return omega
        history = np.concatenate([self._last, omega])
        changed = np.diff(history) != 0.0  # NaN before the first samples: not a change
        changed &= np.isfinite(history[:-1])
        consecutive = changed[1:] & changed[:-1]
        m = omega.size
        self._since_change = m - 1 - np.flatnonzero(changed[1:])[-1] if changed[1:].any() else self._since_change + m
        self._since_consecutive = (m - 1 - np.flatnonzero(consecutive)[-1] if consecutive.any()
                                   else self._since_consecutive + m)
        self._last = history[-2:]
        stepped = self._since_change < self._memory_samples <= self._since_consecutive
        if stepped and (self._restart or not self.stepped):
            self._smooth.start_steady(omega[:1])
        self.stepped, self._restart = stepped, False
        return self._smooth(omega[:, None])[:, 0] if stepped else omega


class SpeedRate:
    """The rotor speed's rate ``Omega'`` (rad/s^2) from the measured speed, sample by sample: the
    derivative at the newest sample of the parabola through the last three (exact for a speed
    that is quadratic over two sample intervals, and without delay: a delayed rate puts a
    lag-rate-like error into the blade equation and biases ``dC``). Kept between calls;
    :meth:`reset` after a gap. The first two samples after a reset use what they have (a
    straight line through two samples; 0 for a lone one)."""

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self._t = np.zeros(0)
        self._w = np.zeros(0)

    def __call__(self, stamps, omega) -> np.ndarray:
        """``stamps`` (m,) s (increasing), ``omega`` (m,) rad/s -> ``Omega'`` (m,) rad/s^2."""
        t = np.concatenate([self._t, np.asarray(stamps, dtype=float)])
        w = np.concatenate([self._w, np.asarray(omega, dtype=float)])
        kept = len(self._t)
        self._t, self._w = t[-2:], w[-2:]
        rate = np.zeros(len(t))
        if len(t) >= 2:  # in differences: a speed that does not change has a rate of exactly 0
            slope = np.diff(w) / np.diff(t)
            rate[1:] = slope
            if len(t) >= 3:
                h1, h2 = np.diff(t)[:-1], np.diff(t)[1:]
                rate[2:] = slope[1:] + h2 / (h1 + h2) * (slope[1:] - slope[:-1])
        return rate[kept:]


def _bilinear_sos(zeros, poles, gain, fs, exact_at: float | None = None) -> np.ndarray:
    """Second-order sections of the analog ``zeros, poles, gain`` by the bilinear transform at
    ``fs`` (Hz); with ``exact_at`` (rad/s) prewarped there: ``s`` then maps to an operator that is
    exactly ``j exact_at`` at that frequency. The prefilter's identity needs its ``s F`` to be the
    derivative of its ``F``; the plain transform's ``(2/T) tan(w T/2)`` overstates it by
    ``(w T)^2 / 12``, which biased dK by +3e-5 (about 1.4 sigma on ideal sensors)."""
    if exact_at is not None:
        fs = exact_at / (2.0 * math.tan(exact_at / (2.0 * fs)))
    z, p, k = signal.bilinear_zpk(np.asarray(zeros, dtype=complex), np.asarray(poles, dtype=complex), gain, fs)
    return signal.zpk2sos(z, p, k)


@dataclass(frozen=True)
class PrefilterDesign:
    """The prefilter's figures: lag frequency ``omega_f`` (rad/s) and damping ``zeta_f`` of its
    ``1 / A`` part, high-pass corner ``omega_hp`` (rad/s), low-pass ``lowpass_hz`` (8th-order
    Butterworth), ``decimation`` (samples kept: one in this many), sample rate ``fs`` (Hz)."""

    omega_f: float
    zeta_f: float
    omega_hp: float
    lowpass_hz: float
    decimation: int
    fs: float
    settle_time_constants: float = 7.0

    @property
    def settle_s(self) -> float:
        """Data not identified from after a reset: ``settle_time_constants`` of the slowest, s."""
        return self.settle_time_constants * max(1.0 / (self.zeta_f * self.omega_f), 1.0 / self.omega_hp)

    def sections(self, derivative: int) -> np.ndarray:
        """Second-order sections of ``s^derivative F(s)``, bilinear at ``fs``."""
        w, z = self.omega_f, self.zeta_f
        lp_z, lp_p, lp_k = signal.butter(8, 2 * math.pi * self.lowpass_hz, analog=True, output="zpk")
        resonance = np.roots([1.0, 2 * z * w, w * w])
        poles = np.r_[resonance, -self.omega_hp, lp_p]
        zeros = np.r_[np.zeros(1 + derivative), lp_z]
        return _bilinear_sos(zeros, poles, w * w * lp_k, self.fs, exact_at=w)


def prefilter_variance_factor(rotor: Rotor, design: PrefilterDesign, w: np.ndarray, angle_noise_psd: np.ndarray,
                              hub_noise_var: float) -> np.ndarray:
    """(N, 2) factor on the white-error variance of the prefiltered identification's ``dK``, ``dC``
    per blade that makes it the estimate's actual variance (the sandwich ``H^-1 W V W^T H^-1`` over
    the white ``sigma_e^2 H^-1``), from the design alone.

    The prefiltered blade equation's error is ``F (A n_phi + S n_u)`` (``A = J s^2 + C s + K_eff``,
    the blade's nominal lag operator; ``n_phi`` the fused angle noise of spectrum
    ``angle_noise_psd`` (N, len(w)); ``n_u`` the hub acceleration noise, white of variance
    ``hub_noise_var`` per sample), not white: it dips at the lag frequency, where the regressors
    ``F phi``, ``s F phi`` (``phi = -S U / A``, the hub term ``U`` flat near the lag frequency)
    hold their power. For a scalar regressor of spectrum ``R`` and an error of spectrum ``S_e``
    the factor is ``mean(R S_e) / (mean(R) mean(S_e))`` over the uniform grid ``w`` (rad/s) of the
    decimated band. Scale-free: only the shapes and the ratio of the two noises count.
    """
    s = 1j * w
    lowpass = signal.freqs_zpk(*signal.butter(8, 2 * math.pi * design.lowpass_hz, analog=True, output="zpk"),
                               worN=w)[1]
    prefilter = design.omega_f**2 * s / ((s**2 + 2 * design.zeta_f * design.omega_f * s + design.omega_f**2)
                                         * (s + design.omega_hp)) * lowpass
    moment = np.asarray(rotor.static_moment, dtype=float)[:, None]
    k_eff = (rotor.lag_stiffness + rotor.hinge_offset * rotor.static_moment * rotor.omega_nominal**2)[:, None]
    lag = np.asarray(rotor.inertia, dtype=float)[:, None] * s**2 + rotor.lag_damping[:, None] * s + k_eff
    error = np.abs(prefilter) ** 2 * (np.abs(lag) ** 2 * angle_noise_psd + moment**2 * hub_noise_var)
    regressor = np.abs(prefilter / lag) ** 2
    factors = [np.sum(r * error, axis=1) * w.size / (np.sum(r, axis=1) * np.sum(error, axis=1))
               for r in (regressor, w**2 * regressor)]
    return np.stack(factors, axis=1)


def _white_gain(sos: np.ndarray, length: int) -> float:
    """Output variance of the filter ``sos`` for a unit-variance white input (its impulse
    response's energy over ``length`` samples)."""
    impulse = np.zeros(length)
    impulse[0] = 1.0
    return float(np.sum(signal.sosfilt(sos, impulse) ** 2))


class _NoiseLevel:
    """White variance per sample of a channel's noise, from its variance above ``NOISE_BAND_HZ``
    (the high-pass's white gain divided out), forgotten over ``FUSION_MEMORY_S``; columns apart."""

    def __init__(self, fs: float, columns: int, memory_samples: int):
        self.fs = float(fs)
        highpass = signal.butter(4, NOISE_BAND_HZ, "highpass", fs=fs, output="sos")
        self._gain = _white_gain(highpass, memory_samples)
        self._filter = _StreamingFilter(highpass, columns)
        self._columns = int(columns)
        self.reset()

    def reset(self) -> None:
        self._filter.reset()
        self._sum = np.zeros(self._columns)
        self._count = 0.0

    def update(self, values: np.ndarray, settled: np.ndarray) -> None:
        """``values`` (m, columns); ``settled`` (m,) bool: the samples past the filters' start."""
        decay = math.exp(-float(settled.sum()) / (FUSION_MEMORY_S * self.fs))
        self._sum = self._sum * decay + np.sum(self._filter(values)[settled] ** 2, axis=0)
        self._count = self._count * decay + float(settled.sum())

    @property
    def ready(self) -> bool:
        return self._count > 0

    @property
    def variance(self) -> np.ndarray:
        """(columns,) white variance per sample (nan before any settled sample)."""
        return self._sum / self._count / self._gain if self._count > 0 else np.full(self._columns, np.nan)


class LagAngleFusion:
    """The measured lag rates and accelerations fused into the lag angles near the lag
    frequency (module docstring). ``omega_f`` (rad/s), ``zeta_f``: the band-pass ``B`` (the
    prefilter's resonance); ``fs`` (Hz); ``settle_samples``: samples after a reset that the
    noise and agreement statistics leave out (the filters' start transients).

    ``fuse(lag, derivatives, since_reset)`` takes the lag angles (m, N) and a dict of the measured
    derivative channels (``lag_rate``, ``lag_acceleration``: (m, N) each; absent ones left out)
    and returns the fused angles (m, N); :attr:`weights` holds each channel's weight per blade (0:
    not fused). :meth:`reset` after a gap or change of channels.
    """

    ORDERS = {"lag_rate": 1, "lag_acceleration": 2}

    def __init__(self, omega_f: float, zeta_f: float, fs: float, n_blades: int, settle_samples: int):
        self.omega_f = float(omega_f)
        self.zeta_f = float(zeta_f)
        self.fs = float(fs)
        self.settle_samples = int(settle_samples)
        self.n_blades = int(n_blades)
        poles = np.roots([1.0, 2 * zeta_f * omega_f, omega_f * omega_f])
        gain = 2 * zeta_f * omega_f
        memory = self.memory_samples = int(20 * fs / (zeta_f * omega_f))  # the band-passes' impulse responses
        self._filters, self._gains = {}, {}
        self.noise = {"lag_angle": _NoiseLevel(fs, n_blades, memory)}
        for name, order in self.ORDERS.items():
            angle = _bilinear_sos(np.zeros(order), np.tile(poles, order), gain**order, fs, exact_at=omega_f)  # B^j
            channel = _bilinear_sos([], np.tile(poles, order), gain**order, fs, exact_at=omega_f)  # B^j / s^j
            self._filters[name] = (_StreamingFilter(angle, n_blades), _StreamingFilter(channel, n_blades))
            self._gains[name] = (_white_gain(angle, memory), _white_gain(channel, memory))
            self.noise[name] = _NoiseLevel(fs, n_blades, memory)
        self.reset()

    def reset(self) -> None:
        """Filters at rest, statistics forgotten."""
        for filters in self._filters.values():
            for f in filters:
                f.reset()
        for level in self.noise.values():
            level.reset()
        zeros = {"difference": np.zeros(self.n_blades), "difference_sum": np.zeros(self.n_blades)}
        self._sums = {name: {k: v.copy() for k, v in zeros.items()} for name in self.ORDERS}
        self._count = 0.0  # samples in the statistics, exponentially weighted
        self.weights = {name: np.zeros(self.n_blades) for name in self.ORDERS}

    @property
    def ready(self) -> bool:
        """True once settled samples have given the noise statistics (weights before that are 0)."""
        return self.noise["lag_angle"].ready

    def fuse(self, lag: np.ndarray, derivatives: dict, since_reset: int) -> np.ndarray:
        """The fused lag angles (m, N); see the class docstring."""
        m = lag.shape[0]
        settled = since_reset + np.arange(m) >= self.settle_samples
        decay = math.exp(-float(settled.sum()) / (FUSION_MEMORY_S * self.fs))  # forget, per chunk
        self._count *= decay
        differences = {}
        for name, values in derivatives.items():
            band_angle, band_channel = self._filters[name]
            differences[name] = band_channel(values) - band_angle(lag)  # noise only, after settling
            sums = self._sums[name]
            for value in sums.values():
                value *= decay
            self.noise[name].update(values, settled)
            sums["difference"] += np.sum(differences[name][settled] ** 2, axis=0)
            sums["difference_sum"] += np.sum(differences[name][settled], axis=0)  # a bias: a constant there
        self.noise["lag_angle"].update(lag, settled)
        self._count += float(settled.sum())
        self.weights = {name: np.zeros(self.n_blades) for name in self.ORDERS}
        if not differences or self._count == 0:
            return lag
        angle_var = self.noise["lag_angle"].variance  # white variance per sample
        precision = {"angle": 1.0 / np.maximum(angle_var, 1e-300)}
        for name in differences:
            sums, (gain_angle, gain_channel) = self._sums[name], self._gains[name]
            var = self.noise[name].variance
            predicted = angle_var * gain_angle + var * gain_channel
            mean = sums["difference_sum"] / self._count
            agrees = sums["difference"] / self._count - mean**2 <= FUSION_GATE * predicted
            equivalent = var / self.omega_f ** (2 * self.ORDERS[name])  # as angle noise near omega_f
            precision[name] = np.where(agrees, 1.0 / np.maximum(equivalent, 1e-300), 0.0)
        total = sum(precision.values())
        fused = lag.copy()
        for name, difference in differences.items():
            self.weights[name] = precision[name] / total
            fused += self.weights[name] * difference
        return fused

    def fused_noise_psd(self, w: np.ndarray) -> np.ndarray:
        """(N, len(w)) two-sided white-equivalent spectrum of the fused angles' noise at ``w``
        (rad/s), in the channels' variance per sample: ``|1 - sum k_j B^j|^2 N_phi + sum k_j^2
        |B^j / (j w)^j|^2 N_j`` with the current weights and noise estimates (nan before they exist)."""
        band = 2 * self.zeta_f * self.omega_f * 1j * w / ((1j * w) ** 2 + 2 * self.zeta_f * self.omega_f * 1j * w
                                                             + self.omega_f**2)
        angle_gain = np.ones((self.n_blades, w.size), dtype=complex)
        psd = np.zeros((self.n_blades, w.size))
        for name, order in self.ORDERS.items():
            k = self.weights[name][:, None]
            if not k.any():
                continue
            angle_gain -= k * band**order
            psd += k**2 * np.abs(band**order / (1j * w) ** order) ** 2 * self.noise[name].variance[:, None]
        return psd + np.abs(angle_gain) ** 2 * self.noise["lag_angle"].variance[:, None]


@dataclass(frozen=True)
class Reconstructed:
    """One gap-free chunk as the monitor uses it: ``identification`` the samples the identifier
    gets (prefiltered and decimated, raw, or None: nothing identifiable), ``states`` the samples
    for the LCE and the growth monitor (absent lag rates estimated), ``restart`` True when the
    identification input changed kind (the identifier's instruments must restart)."""

    identification: object
    states: object
    restart: bool


class ChannelReconstruction:
    """Turns accepted, gap-free chunks into the identification input and the LCE states (see the
    module docstring). ``rotor``: the nominal rotor; ``sample_rate_hz``: the stream's rate;
    ``zeta_f``, ``lowpass_hz``, ``decimation``: the prefilter; ``prefilter_always``: use the
    lag-angle prefilter even when lag rates and accelerations are measured (they are then ignored
    for the identification); ``sensor_delay_s``: the group delay of the acquisition's anti-alias
    filters (s), by which the azimuth is moved back to the time the analog channels show (the
    azimuth pulse is digital and not delayed; uncompensated, a 1.1 ms delay biases dC by several
    per cent through the hub term).

    :meth:`process` takes a SampleBatch-like chunk (``stamps, azimuth, omega, q, qd, qdd``) and
    returns a :class:`Reconstructed` of the same type; :meth:`reset` after a gap or time reset.
    """

    def __init__(self, rotor: Rotor, sample_rate_hz: float, zeta_f: float = 0.2, lowpass_hz: float = 40.0,
                 decimation: int = 10, prefilter_always: bool = False, sensor_delay_s: float = 0.0,
                 settle_time_constants: float = 7.0):
        self.rotor = rotor
        self.sensor_delay_s = float(sensor_delay_s)
        self.prefilter_always = bool(prefilter_always)
        fs = float(sample_rate_hz)
        omega = rotor.omega_nominal
        k_eff = float(np.mean(rotor.lag_stiffness + rotor.hinge_offset * rotor.static_moment * omega**2))
        omega_f = math.sqrt(k_eff / float(np.mean(rotor.inertia)))
        lowpass = min(lowpass_hz, 0.4 * fs / max(decimation, 1))
        self.design = PrefilterDesign(omega_f, zeta_f, 0.3 * omega_f, lowpass, int(decimation), fs,
                                      settle_time_constants)
        n = rotor.n_blades
        self._lag = [_StreamingFilter(self.design.sections(d), n) for d in range(3)]
        self._hub = _StreamingFilter(self.design.sections(0), 2)
        # the speed's prefiltered rate, s F Omega = F Omega' (started in the steady state of the
        # first speed: from rest, the step to the running speed would ring through the settling)
        self._speed = _StreamingFilter(self.design.sections(1), 1)
        self._speed_rate = SpeedRate()
        self._speed_for_rate = SpeedForRate(fs)
        wd = 2 * math.pi * DIFFERENTIATOR_HZ
        self._rate = _StreamingFilter(_bilinear_sos([0.0], np.roots([1.0, math.sqrt(2) * wd, wd * wd]), wd * wd, fs), n)
        self.fusion = LagAngleFusion(omega_f, zeta_f, fs, n, int(math.ceil(self.design.settle_s * fs)))
        self._hub_noise = _NoiseLevel(fs, 2, self.fusion.memory_samples)
        # the decimated band, resolving the rotor's lag resonance (a few per cent of damping)
        self._factor_grid = np.linspace(0.05, 0.9 * math.pi * fs / max(decimation, 1), VARIANCE_FACTOR_POINTS)
        self._factor_cache = (None, None)
        self.mode = "none"  # identification input of the last chunk: measured, prefiltered, none
        self.presence = np.ones(len(CHANNEL_NAMES), dtype=bool)
        self.reset()

    def reset(self) -> None:
        """The stream breaks (gap, time reset): filters at rest, settling starts again."""
        for f in (*self._lag, self._hub, self._rate, self._speed):
            f.reset()
        self._speed_rate.reset()
        self._speed_for_rate.reset()
        self._speed_started = False
        self.fusion.reset()
        self._hub_noise.reset()
        self._since_reset = 0
        self._phase = 0

    def _prefilter_mode(self, presence) -> str:
        named = dict(zip(CHANNEL_NAMES, presence))
        if not all(named[c] for c in NEEDED_FOR_IDENTIFICATION):
            return "none"
        if named["lag_rate"] and named["lag_acceleration"] and not self.prefilter_always:
            return "measured"
        return "none" if self.rotor.saturated.any() else "prefiltered"

    def process(self, chunk) -> Reconstructed:
        """The identification input and LCE states of ``chunk`` (see the class docstring); a chunk
        whose channels change part-way is split there."""
        presence = channel_presence(chunk.q, chunk.qd, chunk.qdd)
        change = np.flatnonzero(np.any(presence[1:] != presence[:-1], axis=1)) + 1
        bounds = np.r_[0, change, len(chunk)]
        parts = [self._process_run(chunk.take(slice(lo, hi)), presence[lo]) for lo, hi in zip(bounds[:-1], bounds[1:])
                 if hi > lo]
        if not parts:
            return Reconstructed(None, chunk, False)
        idents = [p.identification for p in parts if p.identification is not None]
        cls = type(chunk)
        ident = cls.concat(*idents) if idents else None
        states = cls.concat(*[p.states for p in parts])
        return Reconstructed(ident, states, any(p.restart for p in parts))

    def _process_run(self, chunk, presence) -> Reconstructed:
        if self.sensor_delay_s:  # the azimuth the delayed analog channels belong to
            psi = np.mod(chunk.azimuth - chunk.omega * self.sensor_delay_s, 2.0 * math.pi)
            chunk = chunk.with_speed(azimuth=np.where(psi >= 2.0 * math.pi, 0.0, psi))
        mode = self._prefilter_mode(presence)
        restart = mode != self.mode or not np.array_equal(presence, self.presence)
        if restart:
            self.reset()
        self.mode, self.presence = mode, presence.copy()
        speed = self._speed_for_rate(chunk.omega)
        chunk = chunk.with_speed(omega_rate=self._speed_rate(chunk.stamps, speed))
        states = self._states(chunk, presence)
        if mode == "measured":
            return Reconstructed(chunk, states, restart)
        if mode == "none":
            return Reconstructed(None, states, restart)
        return Reconstructed(self._prefiltered(chunk, speed), states, restart)

    def _states(self, chunk, presence):
        """The chunk with an absent lag rate estimated from the lag angle (LCE states)."""
        named = dict(zip(CHANNEL_NAMES, presence))
        if named["lag_rate"] or not named["lag_angle"]:
            return chunk
        qd = chunk.qd.copy()
        qd[:, 2:] = self._rate(chunk.q[:, 2:])
        return dataclasses.replace(chunk, qd=qd)

    def _prefiltered(self, chunk, speed):
        """Prefiltered, decimated samples for the identifier (settling samples left out); ``speed``
        (m,) rad/s the speed to take the rate of (:class:`SpeedForRate`)."""
        m = len(chunk)
        named = dict(zip(CHANNEL_NAMES, self.presence))
        measured = {name: values[:, 2:] for name, values in (("lag_rate", chunk.qd), ("lag_acceleration", chunk.qdd))
                    if named[name]}
        lag = self.fusion.fuse(chunk.q[:, 2:], measured, self._since_reset)
        self._hub_noise.update(chunk.qdd[:, :2], self._since_reset + np.arange(m) >= self.fusion.settle_samples)
        phi, dphi, ddphi = (f(lag) for f in self._lag)
        psi = chunk.azimuth
        s, c = np.sin(psi), np.cos(psi)
        x, y = chunk.qdd[:, 0], chunk.qdd[:, 1]
        frame = self._hub(np.column_stack([x * c + y * s, -x * s + y * c]))  # [a_r, a_t] of blade 1, filtered
        hub = np.column_stack([frame[:, 0] * c - frame[:, 1] * s, frame[:, 0] * s + frame[:, 1] * c])
        if not self._speed_started:
            self._speed.start_steady(speed[:1])
            self._speed_started = True
        speed_rate = self._speed(speed[:, None])[:, 0]
        index = self._phase + np.arange(m)
        settle = int(math.ceil(self.design.settle_s * self.design.fs))
        keep = (index % self.design.decimation == 0) & (self._since_reset + np.arange(m) >= settle)
        self._phase = int((self._phase + m) % self.design.decimation)
        self._since_reset += m
        if not keep.any():
            return None
        # hub displacement and velocity: the blade rows of the model have no terms in them (exact 0 coefficients)
        inert = np.zeros((int(keep.sum()), 2))
        return type(chunk)(chunk.stamps[keep], psi[keep], chunk.omega[keep], np.column_stack([inert, phi[keep]]),
                           np.column_stack([inert, dphi[keep]]), np.column_stack([hub[keep], ddphi[keep]]),
                           speed_rate[keep])

    def variance_factor(self) -> np.ndarray | None:
        """(N, 2) factor on the identifier's white-error variance of ``dK``, ``dC`` under the
        prefilter (:func:`prefilter_variance_factor`, with the channels' current noise estimates
        and fusion weights); None where the white variance is the estimate's (measured channels:
        their equation errors are white) or before the noise is estimated."""
        if self.mode != "prefiltered" or not (self.fusion.ready and self._hub_noise.ready):
            return None
        hub = float(np.mean(self._hub_noise.variance))  # x'' and y'' alike, rotated into each blade's frame
        # the factor depends on the spectra's shape only: recomputed (a spectrum on the whole grid)
        # when a noise ratio or a weight moves by more than a few per cent, not at every report
        ratios = np.concatenate([level.variance for level in self.fusion.noise.values()]) / max(hub, 1e-300)
        key = tuple(np.round(np.log(np.maximum(ratios, 1e-300)), 1)) + \
            tuple(np.round(w, 2) for weights in self.fusion.weights.values() for w in weights)
        if key != self._factor_cache[0]:
            psd = self.fusion.fused_noise_psd(self._factor_grid)
            factor = prefilter_variance_factor(self.rotor, self.design, self._factor_grid, psd, hub)
            self._factor_cache = (key, factor)
        return self._factor_cache[1]

    def channels(self) -> dict[str, str]:
        """For the diagnostics: which channels are measured, which estimated (and how), which
        absent and unused, and what the identification runs on."""
        named = dict(zip(CHANNEL_NAMES, self.presence))
        measured = [c for c in CHANNEL_NAMES if named[c]]
        estimated, unused = [], []
        if self.mode == "prefiltered":
            estimated.append("lag_rate and lag_acceleration (prefiltered derivatives of lag_angle, identification)")
        if not named["lag_rate"] and named["lag_angle"]:
            estimated.append("lag_rate (differentiated lag_angle, LCE)")
        if self.mode == "prefiltered":
            for name in LagAngleFusion.ORDERS:
                if not named[name]:
                    continue
                weights = self.fusion.weights[name]
                if not self.fusion.ready:
                    unused.append(f"{name} (fused once its noise is estimated, after the settling)")
                    continue
                if weights.any():
                    estimated.append(f"lag_angle fused with {name} near the lag frequency (weights per blade "
                                     f"{', '.join(f'{w:.2f}' for w in weights)})")
                if not weights.all():
                    unused.append(f"{name} (disagrees with lag_angle{' on some blades' if weights.any() else ''}: "
                                  "not fused)")
        unused += [c for c in ("hub_displacement", "hub_velocity") if not named[c]]
        absent_needed = [c for c in NEEDED_FOR_IDENTIFICATION if not named[c]]
        rates_measured = named["lag_rate"] and named["lag_acceleration"]
        saturated_why = ("paused: saturated dampers are identified only from the measured lag_rate and "
                         "lag_acceleration, which id_input: lag_angle does not use" if rates_measured
                         else "paused: saturated dampers need a measured lag_rate")
        why = {"measured": "measured channels", "prefiltered": "lag angles and hub accelerations, prefiltered",
               "none": f"paused: {', '.join(absent_needed)} absent" if absent_needed else saturated_why}[self.mode]
        return {"channels_measured": ", ".join(measured) or "none",
                "channels_estimated": "; ".join(estimated) or "none",
                "channels_absent": ", ".join(c for c in CHANNEL_NAMES if not named[c]) or "none",
                "channels_unused": ", ".join(unused) or "none",
                "identification_input": why}
