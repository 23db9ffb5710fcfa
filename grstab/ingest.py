"""Ingest checks that need the rotor model: a sample is judged against the recent signal.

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
"""
from __future__ import annotations

import numpy as np

from .identify import BladeEquations
from .model import Rotor

CHUNK = 64  # samples judged together against the history before them


class ResidualOutlierTest:
    """Per-sample outlier test on the blade-equation residuals (see the module docstring).

    ``factor``: multiple of the recent median ``|y|`` that makes an outlier; ``history``: accepted
    samples the median is taken over; ``min_history``: samples needed before anything is judged;
    ``accept_after``: consecutive outliers taken as a new level.
    """

    def __init__(self, rotor: Rotor, factor: float = 50.0, history: int = 1000, min_history: int = 50,
                 accept_after: int = 200):
        self.equations = BladeEquations.of(rotor)
        self.factor = float(factor)
        self.history = int(history)
        self.min_history = int(min_history)
        self.accept_after = int(accept_after)
        self.reset()

    def reset(self) -> None:
        """Forget the recent signal (start, time reset, a new level)."""
        self._recent = np.zeros((0, self.equations.rotor.n_blades))
        self._run = 0

    def outliers(self, psi, omega, q, qd, qdd) -> np.ndarray:
        """Mask (m,) of the outliers among m consecutive samples (arrays as in
        :meth:`grstab.identify.BladeEquations.regression`); the others join the history. Judged
        in runs of ``CHUNK`` samples, each against the history before it."""
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        judged = ~(np.isnan(q[:, 2:]).all(axis=1) | np.isnan(qd[:, 2:]).all(axis=1) | np.isnan(qdd[:, 2:]).all(axis=1)
                   | np.isnan(qdd[:, :2]).all(axis=1))
        out = np.zeros(len(judged), dtype=bool)
        if not judged.all():
            out[judged] = self.outliers(psi[judged], omega[judged], q[judged], qd[judged], qdd[judged]) \
                if judged.any() else out[judged]
            return out
        _, y = self.equations.regression(psi, omega, q, qd, qdd)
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
