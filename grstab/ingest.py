"""The monitor's ingest: staging, validation, and checks that judge a sample against the recent signal.

Fixed absolute limits cannot tell a corrupted sample from a rotor in ground resonance: both are
large. What tells them apart is whether the sample *fits the model*: each blade's equation of
motion (:class:`grstab.identify.BladeEquations`) ties the lag angle, rate and acceleration, the hub
acceleration, the azimuth and the speed of one sample together, so its residual at the nominal
rotor ``y`` is of the size of the aging terms and the noise, and it changes smoothly: a diverging
motion makes it grow by a fraction of a per cent per sample, a hub kick moves every term together.
A corrupted value (a 5e5 rad lag spike, a dropped bit) puts one term far from the others.

:class:`ResidualOutlierTest` keeps the ``|y|`` of the last ``history`` accepted samples per blade;
a sample whose ``|y|`` exceeds ``factor`` times that blade's median is an outlier (rejected and
counted as ``outlier``). After ``accept_after`` consecutive outliers the signal has really
changed level: the history is cleared and the stream is followed from there, as a time reset is
for stamps. A sample with an absent channel of the blade equations (lag rate or acceleration not
measured, :mod:`grstab.estimate`) has no residual to judge: it is never an outlier here and does
not join the history (only the ingest's finiteness and range checks apply to it). Channels outside the blade equations (hub displacement and velocity) do not enter the
identification, and enter the LCE only through the model's Jacobian, which does not depend on
them.

The other two pieces of the monitor's ingest live here too, ahead of the pipeline's processing:
:class:`SampleStage`, the buffer samples wait in between two processing calls, and
:class:`SampleValidator`, which decides for each staged sample whether it is accepted, rejected
(and why) or the start of a time reset (module docstring of :mod:`grstab.pipeline`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .estimate import SpeedForRate, SpeedRate, checkable_values
from .identify import BladeEquations
from .model import Rotor

CHUNK = 64  # samples judged together against the history before them
REJECT_REASONS = ("undecodable", "wrong_length", "not_finite", "implausible", "bad_stamp", "azimuth_out_of_range",
                  "omega_out_of_range", "outlier", "stamp_jump", "stamp_not_increasing")
MAX_STAMP_S = 2**31 - 1  # builtin_interfaces/Time seconds are int32: the largest is a sentinel, not a time
# Largest magnitude of any sample value (rad, m, their rates, SI) that is still a motion: a diverging
# rotor's samples are evidence, not bad input; beyond this the identification's sums of squares
# could overflow (1e100^2 * 1e5 samples stays far below 1.8e308).
MAX_ABS_VALUE = 1e100
STAGE_CAPACITY = 4096  # samples staged between process() calls before they are processed anyway


@dataclass(frozen=True)
class SampleBatch:
    """``m`` rotor-state samples as arrays: ``stamps`` (m,) s, ``azimuth`` (m,) rad, ``omega``
    (m,) rad/s, ``q, qd, qdd`` (m, N+2): ``[x, y, phi_1..phi_N]`` in m and rad and their rates;
    ``omega_rate`` (m,) rad/s^2, the speed's rate, which no sensor measures: None in the input,
    estimated from ``omega`` by :class:`grstab.estimate.ChannelReconstruction`."""

    stamps: np.ndarray
    azimuth: np.ndarray
    omega: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    omega_rate: np.ndarray | None = None

    def __len__(self) -> int:
        return self.stamps.shape[0]

    @classmethod
    def from_measured(cls, stamps, azimuth, omega, measured) -> "SampleBatch":
        """From a measurement matrix ``measured`` (m, 3 (N+2)) ``[q, q', q'']`` (the layout of
        :class:`grstab.simulate.SimulatorSamples`)."""
        measured = np.asarray(measured, dtype=float)
        n = measured.shape[1] // 3
        return cls(np.asarray(stamps, dtype=float), np.asarray(azimuth, dtype=float), np.asarray(omega, dtype=float),
                   measured[:, :n], measured[:, n:2 * n], measured[:, 2 * n:])

    @classmethod
    def concat(cls, *batches: "SampleBatch") -> "SampleBatch":
        """One batch of ``batches`` in turn (``omega_rate`` None unless every batch has it)."""
        def joined(name):
            parts = [getattr(b, name) for b in batches]
            return None if any(p is None for p in parts) else np.concatenate(parts)
        return cls(*(joined(f.name) for f in dataclasses.fields(cls)))

    def take(self, index) -> "SampleBatch":
        return SampleBatch(*(None if getattr(self, f.name) is None else getattr(self, f.name)[index]
                             for f in dataclasses.fields(self)))

    def with_speed(self, azimuth=None, omega_rate=None) -> "SampleBatch":
        """This batch with another ``azimuth`` and/or ``omega_rate`` (None keeps the current)."""
        return dataclasses.replace(self, azimuth=self.azimuth if azimuth is None else azimuth,
                                   omega_rate=self.omega_rate if omega_rate is None else omega_rate)


class ResidualOutlierTest:
    """Per-sample outlier test on the blade-equation residuals (see the module docstring).

    ``factor``: multiple of the recent median ``|y|`` that makes an outlier; ``history``: accepted
    samples the median is taken over; ``min_history``: samples needed before anything is judged;
    ``accept_after``: consecutive outliers taken as a new level.
    """

    def __init__(self, rotor: Rotor, factor: float = 50.0, history: int = 1000, min_history: int = 50,
                 accept_after: int = 200, sample_rate_hz: float = 1000.0):
        self.equations = BladeEquations.of(rotor)
        self.factor = float(factor)
        self.history = int(history)
        self.min_history = int(min_history)
        self.accept_after = int(accept_after)
        # the residual holds the speed change's moment: its rate as the reconstruction takes it (a
        # run-up's start steps the residual by (J + a S) Omega', hundreds of N m, not an outlier)
        self._speed = SpeedForRate(sample_rate_hz)
        self._speed_rate = SpeedRate()
        self.reset()

    def reset(self) -> None:
        """Forget the recent signal (start, time reset, a new level)."""
        self._recent = np.zeros((0, self.equations.rotor.n_blades))
        self._run = 0

    def restart(self) -> None:
        """A time reset: the recent signal and the speed's history are forgotten."""
        self.reset()
        self._speed.reset()
        self._speed_rate.reset()

    def outliers(self, psi, omega, q, qd, qdd, stamps=None) -> np.ndarray:
        """Mask (m,) of the outliers among m consecutive samples (arrays as in
        :meth:`grstab.identify.BladeEquations.regression`; ``stamps`` (m,) s, for the speed's rate,
        None: a constant speed); the others join the history. Judged in runs of ``CHUNK`` samples,
        each against the history before it."""
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        judged = ~(np.isnan(q[:, 2:]).all(axis=1) | np.isnan(qd[:, 2:]).all(axis=1) | np.isnan(qdd[:, 2:]).all(axis=1)
                   | np.isnan(qdd[:, :2]).all(axis=1))
        out = np.zeros(len(judged), dtype=bool)
        if not judged.all():
            out[judged] = self.outliers(psi[judged], omega[judged], q[judged], qd[judged], qdd[judged],
                                        None if stamps is None else stamps[judged]) if judged.any() else out[judged]
            return out
        omega_rate = 0.0
        if stamps is not None and len(stamps):
            with np.errstate(divide="ignore", invalid="ignore"):  # repeated stamps: judged at a constant speed
                omega_rate = self._speed_rate(stamps, self._speed(omega))
            omega_rate = np.where(np.isfinite(omega_rate), omega_rate, 0.0)
        _, y = self.equations.regression(psi, omega, q, qd, qdd, omega_rate)
        size = np.abs(y)
        for lo in range(0, size.shape[0], CHUNK):
            part = size[lo:lo + CHUNK]
            if self._recent.shape[0] >= self.min_history:
                bad = np.any(part > self.factor * np.median(self._recent, axis=0), axis=1)
            else:
                bad = np.zeros(part.shape[0], dtype=bool)
            out[lo:lo + CHUNK] = bad
            good = np.flatnonzero(~bad)
            self._run = part.shape[0] - 1 - good[-1] if good.size else self._run + part.shape[0]
            self._recent = np.concatenate([self._recent, part[good]])[-self.history:]
            if self._run >= self.accept_after:
                self.reset()
        return out


class SampleStage:
    """Samples waiting to be processed: a buffer of ``capacity`` samples of ``n_dof`` coordinates."""

    def __init__(self, n_dof: int, capacity: int = STAGE_CAPACITY):
        self.capacity = capacity
        self._arrays = {name: np.empty((capacity,) + shape) for name, shape in
                        (("stamps", ()), ("azimuth", ()), ("omega", ()), ("q", (n_dof,)), ("qd", (n_dof,)),
                         ("qdd", (n_dof,)))}
        self._count = 0

    def __len__(self) -> int:
        return self._count

    @property
    def full(self) -> bool:
        return self._count == self.capacity

    def put(self, *, stamp, azimuth, omega, hub_displacement, lag_angle, hub_velocity, lag_rate, hub_acceleration,
            lag_acceleration) -> None:
        """Stage one sample (not full): hub (2,) and per-blade (N,) values of ``q, q', q''`` (keywords:
        the hub and blade halves of each are easily swapped)."""
        i, st = self._count, self._arrays
        st["stamps"][i], st["azimuth"][i], st["omega"][i] = stamp, azimuth, omega
        st["q"][i, :2], st["q"][i, 2:] = hub_displacement, lag_angle
        st["qd"][i, :2], st["qd"][i, 2:] = hub_velocity, lag_rate
        st["qdd"][i, :2], st["qdd"][i, 2:] = hub_acceleration, lag_acceleration
        self._count += 1

    def put_batch(self, batch: SampleBatch, start: int = 0) -> int:
        """Stage samples ``start:`` of ``batch`` while there is room; returns the index of the
        first one not staged (``len(batch)`` when all are)."""
        take = min(len(batch) - start, self.capacity - self._count)
        for name, staged in self._arrays.items():
            staged[self._count:self._count + take] = getattr(batch, name)[start:start + take]
        self._count += take
        return start + take

    def newest_stamp(self) -> float:
        """The largest staged stamp (s; ``-inf`` when none, NaN stamps ignored)."""
        return float(np.nanmax(self._arrays["stamps"][:self._count], initial=-math.inf))

    def drain(self) -> SampleBatch | None:
        """The staged samples (a copy), the stage emptied; None when it was empty."""
        if self._count == 0:
            return None
        batch = SampleBatch(**{name: arr[:self._count].copy() for name, arr in self._arrays.items()})
        self._count = 0
        return batch


class SampleValidator:
    """Which samples of a batch are accepted, which are rejected and why, where a time reset starts.

    ``config`` is read at each call (its ``omega_min_fraction``, ``omega_max_fraction``, ``gap_s``
    and ``reset_after_samples``; the pipeline's :class:`~grstab.pipeline.MonitorConfig`). Kept
    between batches: the outlier test's recent residuals, the run of backwards stamps and a sample
    held back because its stamp jumped ahead (see :meth:`validate`).
    """

    def __init__(self, rotor: Rotor, config):
        self.rotor = rotor
        self.config = config
        self.outliers = ResidualOutlierTest(rotor, accept_after=config.reset_after_samples,
                                            sample_rate_hz=config.sample_rate_hz)
        self._back_run = 0
        self._back_last = -math.inf
        self._held: SampleBatch | None = None  # a sample whose stamp jumped ahead, waiting for the next one

    def reconfigure(self, config) -> None:
        self.config = config
        self.outliers.accept_after = config.reset_after_samples

    def reset_stream(self) -> None:
        """Forget the recent signal (a time reset): the outlier test starts over."""
        self.outliers.restart()

    @property
    def held(self) -> int:
        """Samples held back, not yet accepted or rejected (a stamp jump waiting for the next sample)."""
        return 0 if self._held is None else len(self._held)

    def validate(self, batch: SampleBatch, last_stamp: float) -> tuple[SampleBatch, np.ndarray, list[int], list]:
        """Judge ``batch`` after the last accepted stamp ``last_stamp`` (s).

        Returns ``(batch, accepted, resets, faults)``: the batch judged (a sample held back from
        the previous call first), the accepted indices into it (ascending), the indices at which a
        time reset happens, and the rejections in the order they were found as
        ``(reason, count, stamp)``, ``stamp`` the newest valid stamp when it happened.
        """
        if self._held is not None:
            batch, self._held = SampleBatch.concat(self._held, batch), None
        faults = []
        values = np.column_stack([batch.stamps, batch.azimuth, batch.omega, checkable_values(batch.q, batch.qd, batch.qdd)])
        finite = np.all(np.isfinite(values), axis=1)
        plausible = np.all(np.abs(np.where(np.isfinite(values), values, 0.0))[:, 1:] <= MAX_ABS_VALUE, axis=1)
        stamp_ok = (batch.stamps >= 0.0) & (batch.stamps < MAX_STAMP_S)
        azimuth_ok = (batch.azimuth >= 0.0) & (batch.azimuth < 2.0 * math.pi)
        w0 = self.rotor.omega_nominal
        in_range = (batch.omega >= self.config.omega_min_fraction * w0) & (batch.omega <= self.config.omega_max_fraction * w0)
        valid = finite & plausible & stamp_ok & azimuth_ok & in_range
        # newest valid stamp up to each sample: the data time a fault there is dated with
        seen = np.maximum.accumulate(np.r_[last_stamp, np.where(valid, batch.stamps, -math.inf)])[1:]
        flagged = sorted((int(np.flatnonzero(bad)[-1]), reason, int(bad.sum())) for reason, bad in
                         (("not_finite", ~finite), ("implausible", finite & ~plausible),
                          ("bad_stamp", finite & plausible & ~stamp_ok),
                          ("azimuth_out_of_range", finite & plausible & stamp_ok & ~azimuth_ok),
                          ("omega_out_of_range", finite & plausible & stamp_ok & azimuth_ok & ~in_range)) if bad.any())
        faults += [(reason, count, float(seen[last])) for last, reason, count in flagged]
        candidates = np.flatnonzero(valid)
        if candidates.size:
            outlier = self.outliers.outliers(batch.azimuth[candidates], batch.omega[candidates], batch.q[candidates],
                                             batch.qd[candidates], batch.qdd[candidates], batch.stamps[candidates])
            if outlier.any():
                faults.append(("outlier", int(outlier.sum()), float(seen[candidates[np.flatnonzero(outlier)[-1]]])))
                candidates = candidates[~outlier]
        candidates = self._drop_stamp_jumps(batch, candidates, seen, last_stamp, faults)
        stamps = batch.stamps[candidates]
        if stamps.size == 0 or (stamps[0] > last_stamp and np.all(np.diff(stamps) > 0.0)):
            self._back_run = 0
            return batch, candidates, [], faults
        accepted, resets, last = [], [], last_stamp
        for i, t in zip(candidates, stamps):
            if t > last:
                accepted.append(i)
                last, self._back_run = t, 0
                continue
            self._back_run = self._back_run + 1 if (self._back_run and t > self._back_last) else 1
            self._back_last = t
            if self._back_run >= self.config.reset_after_samples:
                resets.append(i)
                accepted.append(i)
                last, self._back_run = t, 0
            else:
                faults.append(("stamp_not_increasing", 1, last))
        return batch, np.asarray(accepted, dtype=int), resets, faults

    def _drop_stamp_jumps(self, batch: SampleBatch, candidates: np.ndarray, seen: np.ndarray, last_stamp: float,
                          faults: list) -> np.ndarray:
        """An isolated stamp far ahead (a forward jump past ``gap_s`` after which the stream comes
        back between the stamps around it) is one bad sample, not a gap followed by a stream of
        backwards stamps: it is dropped (``stamp_jump``). A jump at the end of the batch waits for
        the next sample to tell (it is held and judged with the next batch)."""
        stamps = batch.stamps[candidates]
        if stamps.size == 0:
            return candidates
        prev = np.r_[last_stamp, stamps[:-1]]
        jumps = np.flatnonzero((stamps - prev > self.config.gap_s) & np.isfinite(prev))
        if jumps.size == 0:
            return candidates
        drop = [j for j in jumps if j + 1 < stamps.size and prev[j] < stamps[j + 1] < stamps[j]]
        if drop:
            faults.append(("stamp_jump", len(drop), float(seen[candidates[drop[-1]]])))
        if jumps[-1] == stamps.size - 1:
            self._held = batch.take(candidates[-1:])
            drop.append(stamps.size - 1)
        return np.delete(candidates, drop)
