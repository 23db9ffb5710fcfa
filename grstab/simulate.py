"""Time integration of the nonlinear rotor model (fixed step, classical 4th-order Runge-Kutta).

Used by the simulator node, the LCE checks and the tests. The step is fixed so that samples
come out on a regular grid (the monitor's 1 kHz stream); ``substeps`` RK4 steps are taken per
output sample. The saturated damper is only piecewise smooth, so near ``|phi'| = v_L`` the
local order drops; the error against a tight adaptive reference is measured in the tests.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Rotor, accelerations


@dataclass(frozen=True)
class SpeedProfile:
    """Rotor speed: ``omega_start`` (rad/s) until ``ramp_start`` (s), then linear to ``omega_end``
    over ``ramp_duration`` (s), constant after. A constant speed is ``SpeedProfile(omega)``.
    Speed changes are quasi-steady in the model (no ``Omega'`` terms)."""

    omega_start: float
    omega_end: float | None = None
    ramp_start: float = 0.0
    ramp_duration: float = 0.0
    azimuth_start: float = 0.0

    def _end(self) -> float:
        return self.omega_start if self.omega_end is None else self.omega_end

    def omega(self, t):
        """Rotor speed in rad/s at time ``t`` (s)."""
        if self.ramp_duration <= 0.0:
            return np.where(np.asarray(t) >= self.ramp_start, self._end(), self.omega_start) * 1.0
        frac = np.clip((np.asarray(t, dtype=float) - self.ramp_start) / self.ramp_duration, 0.0, 1.0)
        return self.omega_start + frac * (self._end() - self.omega_start)

    def azimuth(self, t):
        """Blade-1 azimuth ``psi(t) = psi_0 + integral of Omega`` in rad (not wrapped)."""
        t = np.asarray(t, dtype=float)
        w0, w1, t0 = self.omega_start, self._end(), self.ramp_start
        dur = max(self.ramp_duration, 0.0)
        before = np.minimum(t, t0)
        during = np.clip(t - t0, 0.0, dur)
        after = np.maximum(t - t0 - dur, 0.0)
        ramp = w0 * during + (0.5 * (w1 - w0) * during**2 / dur if dur > 0 else 0.0)
        return self.azimuth_start + w0 * before + ramp + w1 * after


def rk4_step(rotor: Rotor, state: np.ndarray, t: float, dt: float, speed: SpeedProfile,
             force=(0.0, 0.0)) -> np.ndarray:
    """One RK4 step of ``s' = f(s, t)`` from ``t`` to ``t + dt`` with the hub force held constant."""
    n = rotor.n_dof

    def deriv(s, tau):
        return np.concatenate([s[n:], accelerations(rotor, s, speed.azimuth(tau), speed.omega(tau), force)])

    half = 0.5 * dt
    k1 = deriv(state, t)
    k2 = deriv(state + half * k1, t + half)
    k3 = deriv(state + half * k2, t + half)
    k4 = deriv(state + dt * k3, t + dt)
    return state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate(rotor: Rotor, state0, speed: SpeedProfile, duration: float, dt: float,
              substeps: int = 1, force=None, t0: float = 0.0):
    """Integrate from ``t0`` for ``duration`` s, sampling every ``dt`` s.

    ``force``: ``None`` (no excitation) or an array ``(n_samples, 2)`` of hub forces in N, held
    over each sample interval. Returns ``(t, states)``, shapes ``(m+1,)`` and ``(m+1, 2n)``,
    including the initial state.
    """
    n_samples = int(round(duration / dt))
    states = np.empty((n_samples + 1, rotor.n_states))
    states[0] = np.asarray(state0, dtype=float)
    h = dt / substeps
    t = t0
    s = states[0]
    for i in range(n_samples):
        f = (0.0, 0.0) if force is None else force[i]
        for j in range(substeps):
            s = rk4_step(rotor, s, t + j * h, h, speed, f)
        t = t0 + (i + 1) * dt
        states[i + 1] = s
    return t0 + dt * np.arange(n_samples + 1), states
