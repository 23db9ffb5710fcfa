"""Growth of the measured motion: an exponentially growing rotor is diverging, whatever the model says.

The LCE and the μ margin judge the *identified model*; a rotor that is already in ground resonance
also shows it directly: the lag motion grows exponentially. :class:`GrowthMonitor` keeps the mean
square of the measured lag angles per block of data time and fits a line to its logarithm over the
last ``fit_s`` (8 s): for an exponential ``phi ~ exp(lambda t)`` the slope is ``2 lambda``. The motion is
**diverging** when ``lambda`` exceeds ``min_rate`` (1/s), is significant (``> sigma`` standard
errors of the fit), the fit is good (``R^2 >= min_r2``: forced or decaying motion, a kick, a
saturating limit cycle are not straight lines in log scale), the newer half of the fit grows as
fast as the older (a ramp or power law of the amplitude slows down), the fit spans all of
``fit_s``, and the amplitude grew by at least
``exp(min_growth)`` (1.8 times) over the fit. A randomly forced rotor whose margin shrinks also
responds more and more, but not along a clean exponential for 8 s; where a converged LCE still
reads clearly stable, the growth is reported as a WARN, not an ERROR
(:func:`grstab.diagnostics.stability_status`). Large values are evidence here, not bad input: the monitor accepts
them (it rejects only what cannot be a motion at all, :mod:`grstab.pipeline`).

**Held growth.** Growth that stops while the motion stays large is no recovery: a stable rotor's
motion decays back after it, and one that stays up is held by something nonlinear (saturated
dampers in a limit cycle, or sensors at their full scale). The monitor remembers the level the last
diverging fit started from (the lowest block of the diverging fits); once the growth no longer reads
diverging, the motion is **held** while its newest block's amplitude stays at least
``exp(min_growth)`` (1.8 times) that level, and released when it falls below. Held motion is
**clipped** when in the newest block at least ``CLIPPED_FRACTION`` of some blade's samples sit at
one extreme value (a sensor at its full scale: a sampled sine repeats its peak value in a sample
or two per peak, 2 % of a block at the most; a pegged sensor in most of them): the motion may then
be much larger than what is measured.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

CLIPPED_FRACTION = 0.1  # of a block's samples at one extreme value: the sensor is at its full scale


@dataclass(frozen=True)
class Growth:
    """The measured growth: ``rate`` (1/s, of the amplitude) and its standard error
    ``rate_std``, ``r2`` of the log-linear fit, ``span_s`` of data it covers, ``diverging``;
    ``held``: the growth has stopped but the motion stays grown (module docstring), and
    ``held_ratio``: its amplitude now over the level the growth started from (nan when not held);
    ``clipped``: held at a lag-angle sensor's full scale (module docstring)."""

    rate: float
    rate_std: float
    r2: float
    span_s: float
    diverging: bool
    held: bool = False
    held_ratio: float = math.nan
    clipped: bool = False


class GrowthMonitor:
    """Exponential growth of the lag motion over the last ``fit_s`` of data time (see the module
    docstring); blocks of ``block_s``."""

    def __init__(self, fit_s: float = 8.0, block_s: float = 0.25, min_rate: float = 0.05, sigma: float = 5.0,
                 min_r2: float = 0.95, min_growth: float = 0.6):
        if not 0.0 < 2.0 * block_s <= fit_s:
            raise ValueError(f"fit_s: must hold at least two blocks of {block_s} s, got {fit_s}")
        self.fit_s, self.block_s = float(fit_s), float(block_s)
        self.min_rate, self.sigma, self.min_r2, self.min_growth = float(min_rate), float(sigma), float(min_r2), float(min_growth)
        self._blocks = int(round(fit_s / block_s))
        self.reset()

    def reset(self) -> None:
        """Forget the motion (a gap, a time reset)."""
        self._times = np.full(self._blocks, np.nan)  # block mid times, ring
        self._log_ms = np.full(self._blocks, np.nan)
        self._next = 0
        self._index = None  # block being filled
        self._sum, self._count, self._t_sum = 0.0, 0, 0.0
        self._peak, self._at_peak = None, None  # per blade: the block's largest |angle| and its samples there
        self._grown_from = math.nan  # log mean square the last diverging fit started from
        self._latest = None

    def update(self, stamps, lag_angle) -> None:
        """Add consecutive samples: ``stamps`` (m,) s, ``lag_angle`` (m, N) rad."""
        stamps = np.asarray(stamps, dtype=float)
        if stamps.size == 0:
            return
        magnitude = np.abs(np.asarray(lag_angle, dtype=float))
        power = np.mean(np.square(magnitude), axis=1)
        index = np.floor(stamps / self.block_s).astype(np.int64)
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
        for lo, hi in zip(starts, np.r_[starts[1:], stamps.size]):
            if self._index is not None and index[lo] != self._index:
                self._close()
            self._index = int(index[lo])
            self._track_peak(magnitude[lo:hi])
            self._sum += float(power[lo:hi].sum())
            self._t_sum += float(stamps[lo:hi].sum())
            self._count += hi - lo

    def _track_peak(self, magnitude) -> None:
        peak = magnitude.max(axis=0)
        at_peak = (magnitude == peak).sum(axis=0)
        if self._peak is None:
            self._peak, self._at_peak = peak, at_peak
            return
        self._at_peak = np.where(peak > self._peak, at_peak, self._at_peak + np.where(peak == self._peak, at_peak, 0))
        self._peak = np.maximum(peak, self._peak)

    def _close(self) -> None:
        if self._count and self._sum > 0.0:
            self._times[self._next] = self._t_sum / self._count
            newest = self._log_ms[self._next] = math.log(self._sum / self._count)
            self._next = (self._next + 1) % self._blocks
            clipped = self._at_peak is not None and float(self._at_peak.max()) >= CLIPPED_FRACTION * self._count
            self._latest = self._held(self._fit(), newest, clipped)
        self._sum, self._count, self._t_sum = 0.0, 0, 0.0
        self._peak, self._at_peak = None, None

    def estimate(self) -> Growth | None:
        """The growth over the completed blocks of the last ``fit_s`` (None with fewer than half of
        them; diverging only once they span the whole ``fit_s``), as of the newest completed block."""
        return self._latest

    def _held(self, growth: Growth | None, newest_log_ms: float, clipped: bool) -> Growth | None:
        if growth is None:
            return None
        if growth.diverging:
            return growth
        if math.isnan(self._grown_from) or newest_log_ms < self._grown_from + 2.0 * self.min_growth:
            self._grown_from = math.nan  # decayed back (or never grew): released
            return growth
        return replace(growth, held=True, held_ratio=math.exp(0.5 * (newest_log_ms - self._grown_from)), clipped=clipped)

    def _fit(self) -> Growth | None:
        ok = np.isfinite(self._times)
        if ok.sum() < max(3, self._blocks // 2):
            return None
        t, y = self._times[ok], self._log_ms[ok]
        t = t - t.mean()
        sxx = float(t @ t)
        slope = float(t @ (y - y.mean())) / sxx
        resid = y - y.mean() - slope * t
        dof = max(t.size - 2, 1)
        se = math.sqrt(float(resid @ resid) / dof / sxx)
        total = float(np.sum((y - y.mean()) ** 2))
        r2 = 1.0 - float(resid @ resid) / total if total > 0.0 else 0.0
        rate, rate_std, span = slope / 2.0, se / 2.0, float(t.max() - t.min())
        # an exponential grows at one rate: the newer half must grow as fast as the older (a ramp
        # or power law of the amplitude, e.g. excitation rising in a run-up, slows down)
        half = t > 0.0
        halves = [float(np.polyfit(t[m], y[m], 1)[0]) / 2.0 if m.sum() >= 3 else math.nan for m in (~half, half)]
        steady = bool(np.all(np.isfinite(halves))) and halves[1] >= 0.7 * halves[0]
        diverging = (rate > self.min_rate and rate > self.sigma * rate_std and r2 >= self.min_r2 and steady
                     and span >= 0.9 * (self.fit_s - self.block_s) and rate * span >= self.min_growth)
        if diverging:  # the level it grew from: the fit's lowest block, the lowest of the whole growth
            self._grown_from = float(np.fmin(self._grown_from, y.min()))
        return Growth(rate, rate_std, r2, span, bool(diverging))
