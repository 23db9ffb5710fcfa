"""Seeded, streaming excitation and measurement noise for the simulator.

- :class:`HubExcitation`: hub force ``[F_x, F_y]`` (N) on a fixed sample grid, the sum of a
  band-limited random force (independent white noise per axis through a Butterworth low-pass,
  scaled so that its stationary standard deviation is ``force_std`` N) and periodic rectangular
  kicks (``kick_amplitude`` N along ``kick_direction`` rad from the x axis, ``kick_duration`` s
  long, starting at ``t = kick_period, 2 kick_period, ...``).
- :class:`MeasurementNoise`: independent Gaussian noise with one standard deviation per channel.

Both stream: ``next(n)`` returns the next ``n`` samples and carries the filter state and the
random generator, so ``next(a)`` followed by ``next(b)`` equals ``next(a + b)``. The same seed
gives the same sequence. Settings can change between calls (:meth:`HubExcitation.configure`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import signal


class ExcitationError(ValueError):
    """An excitation or noise setting is invalid; the message names the field."""


@dataclass(frozen=True)
class ExcitationSettings:
    """Hub excitation settings (SI units). ``force_std = 0`` and ``kick_amplitude = 0`` switch the parts off."""

    force_std: float = 0.0  # N, per axis
    cutoff_hz: float = 20.0  # Butterworth -3 dB frequency, Hz
    filter_order: int = 4
    kick_amplitude: float = 0.0  # N
    kick_period: float = 5.0  # s
    kick_duration: float = 0.02  # s
    kick_direction: float = np.pi / 4  # rad from the x axis

    def validate(self, sample_rate_hz: float) -> None:
        checks = [
            ("force_std", self.force_std >= 0.0),
            ("cutoff_hz", 0.0 < self.cutoff_hz < 0.5 * sample_rate_hz),
            ("filter_order", isinstance(self.filter_order, (int, np.integer)) and 1 <= self.filter_order <= 10),
            ("kick_amplitude", self.kick_amplitude >= 0.0),
            ("kick_period", self.kick_period > 0.0),
            ("kick_duration", 0.0 < self.kick_duration <= self.kick_period),
            ("kick_direction", True),
        ]
        for name, ok in checks:
            value = getattr(self, name)
            if not (np.isfinite(value) and ok):
                bounds = {"cutoff_hz": f"in (0, {0.5 * sample_rate_hz:g}) Hz (below Nyquist)",
                          "kick_duration": "in (0, kick_period]", "filter_order": "an integer in [1, 10]",
                          "kick_period": "positive", "kick_direction": "finite"}.get(name, "finite and non-negative")
                raise ExcitationError(f"{name}: must be {bounds}, got {value}")
        lowpass_sos(self.cutoff_hz, sample_rate_hz, int(self.filter_order))  # a usable design, or ExcitationError


def lowpass_sos(cutoff_hz: float, sample_rate_hz: float, order: int) -> tuple[np.ndarray, float]:
    """Digital Butterworth low-pass (second-order sections) and its white-noise gain.

    Returns ``(sos, rms_gain)``: ``rms_gain`` is the stationary output standard deviation for
    unit-variance white input, ``sqrt(1/pi int_0^pi |H(e^jw)|^2 dw)`` (Parseval), integrated on a
    grid that is logarithmic from a thousandth of the cutoff up: evaluated section by section, it
    stays accurate where a state-space Lyapunov solution of the whole filter does not (order 6 at
    5 Hz of 1 kHz read a gain 16 times too small, order 10 near Nyquist 3e5 times too large).
    Raises :class:`ExcitationError` when the design is not a usable filter (a cutoff far too low
    for the order in double precision).
    """
    sos = signal.butter(order, cutoff_hz, fs=sample_rate_hz, output="sos")
    cutoff_rad = 2.0 * np.pi * cutoff_hz / sample_rate_hz
    w = np.r_[0.0, np.geomspace(1e-3 * cutoff_rad, np.pi, 20001)]
    _, response = signal.sosfreqz(sos, worN=w)
    gain = float(np.sqrt(np.trapezoid(np.abs(response) ** 2, w) / np.pi))
    poles = signal.sos2zpk(sos)[1]
    if not (np.all(np.isfinite(sos)) and np.isfinite(gain) and gain > 0.0 and np.all(np.abs(poles) < 1.0)):
        raise ExcitationError(f"cutoff_hz: {cutoff_hz:g} Hz at {sample_rate_hz:g} Hz gives no usable "
                              f"order-{order} Butterworth filter (raise the cutoff)")
    return sos, gain


class HubExcitation:
    """Streaming hub force on the grid ``t = t0 + k dt``.

    ``dt`` is the sample interval in s; the random part comes from ``np.random.default_rng(seed)``.
    """

    def __init__(self, dt: float, settings: ExcitationSettings = ExcitationSettings(), seed=0, t0: float = 0.0):
        if not (np.isfinite(dt) and dt > 0.0):
            raise ExcitationError(f"dt: must be positive, got {dt}")
        self.dt = float(dt)
        self._rng = np.random.default_rng(seed)
        self._index = 0
        self._t0 = float(t0)
        self.settings = None
        self.configure(settings)

    def configure(self, settings: ExcitationSettings) -> None:
        """New settings from the next sample on. A new cutoff or order redesigns the filter and
        restarts it from rest; a new ``force_std`` only rescales it (the filter state is kept)."""
        settings.validate(1.0 / self.dt)
        old = self.settings
        if old is None or (old.cutoff_hz, old.filter_order) != (settings.cutoff_hz, settings.filter_order):
            self._sos, self._gain = lowpass_sos(settings.cutoff_hz, 1.0 / self.dt, settings.filter_order)
            self._zi = np.zeros((self._sos.shape[0], 2, 2))  # (sections, 2 filter delays, 2 axes)
        self.settings = settings

    def update(self, **changes) -> None:
        """:meth:`configure` with some fields of the current settings changed."""
        self.configure(replace(self.settings, **changes))

    @property
    def time(self) -> float:
        """Time of the next sample, s."""
        return self._t0 + self._index * self.dt

    def next(self, n: int) -> np.ndarray:
        """Forces ``[F_x, F_y]`` in N for the next ``n`` samples, shape ``(n, 2)``."""
        s = self.settings
        white = self._rng.standard_normal((n, 2))  # drawn even when force_std = 0: the stream stays aligned
        filtered, self._zi = signal.sosfilt(self._sos, white, axis=0, zi=self._zi)
        force = (s.force_std / self._gain) * filtered
        if s.kick_amplitude > 0.0:
            t = self._t0 + (self._index + np.arange(n)) * self.dt
            # Half a sample of slack so that rounding in t never moves a kick edge by one sample.
            u = t + 0.5 * self.dt
            on = (np.mod(u, s.kick_period) < s.kick_duration) & (u >= s.kick_period)
            force += np.outer(on * s.kick_amplitude, [np.cos(s.kick_direction), np.sin(s.kick_direction)])
        self._index += n
        return force


class MeasurementNoise:
    """Independent zero-mean Gaussian noise, standard deviation ``std[j]`` on channel ``j``."""

    def __init__(self, std, seed=0):
        self._rng = np.random.default_rng(seed)
        self.std = None
        self.set_std(std)

    def set_std(self, std) -> None:
        """New standard deviations, shape ``(channels,)``, each finite and >= 0."""
        std = np.asarray(std, dtype=float)
        if std.ndim != 1 or (self.std is not None and std.shape != self.std.shape):
            raise ExcitationError(f"noise std: expected shape {None if self.std is None else self.std.shape}, "
                                  f"got {std.shape}")
        if not np.all(np.isfinite(std)) or np.any(std < 0.0):
            raise ExcitationError(f"noise std: must be finite and non-negative, got {std.tolist()}")
        self.std = std.copy()

    def next(self, n: int) -> np.ndarray:
        """Noise for the next ``n`` samples, shape ``(n, channels)``."""
        return self._rng.standard_normal((n, self.std.size)) * self.std
