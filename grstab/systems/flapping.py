"""Rigid blade flapping in forward flight (a linear time-periodic system).

Source: spec 03 (the blade-flapping check) after Tamer and Masarati (JAHS 2016, their Figs. 1-2),
the classical rigid flapping blade of Johnson, *Helicopter Theory* (1980), section 5.21 /
*Rotorcraft Aeromechanics* (2013) ch. 16: hinged blade, uniform inflow, no root cutout, no reverse
flow region, nondimensional time = azimuth ``psi`` (period ``2 pi``, exponents per radian)::

    beta'' + (g/8) (1 + (4/3) mu sin psi) beta'
           + (nu^2 + (g/8) ((4/3) mu cos psi + mu^2 sin 2 psi)) beta = 0

``g`` = gamma, the Lock number; ``nu`` = nu_beta, the rotating flap frequency per rev; ``mu`` the
advance ratio. State ``[beta, beta']``.

Uncertain part (``D = 0``): relative changes of the Lock number and of ``nu_beta^2``,
``gamma -> (1 + delta_gamma) gamma``, ``nu^2 -> (1 + delta_nu2) nu^2``::

    z_gamma = (g/8) [((4/3) mu cos psi + mu^2 sin 2 psi) beta + (1 + (4/3) mu sin psi) beta'],  z_nu2 = nu^2 beta
    beta'' = ... - w_gamma - w_nu2,      B = [[0, 0], [-1, -1]]
"""
from __future__ import annotations

import numpy as np

from .base import LinearPeriodicSystem, SystemDescriptionError, scalar_or_stack

PARAMETERS = {
    "gamma": (12.0, "Lock number"),
    "nu_beta": (1.0, "rotating flap frequency, per rev"),
    "mu": (0.3, "advance ratio"),
}


class BladeFlapping(LinearPeriodicSystem):
    """The flapping equation above as ``x' = A(psi) x``, ``x = [beta, beta']``, period ``2 pi``."""

    n_states = 2
    period = 2.0 * np.pi
    time_unit = "rad (azimuth)"
    channels = ("gamma", "nu_beta_sq")

    def __init__(self, gamma: float = 12.0, nu_beta: float = 1.0, mu: float = 0.3):
        for key, value in (("gamma", gamma), ("nu_beta", nu_beta), ("mu", mu)):
            if not np.isfinite(value):
                raise SystemDescriptionError(f"{key}: must be finite, got {value}")
        if gamma <= 0.0 or nu_beta <= 0.0 or mu < 0.0:
            raise SystemDescriptionError(f"gamma, nu_beta: must be positive, mu >= 0; got gamma={gamma}, "
                                         f"nu_beta={nu_beta}, mu={mu}")
        self.gamma, self.nu_beta, self.mu = float(gamma), float(nu_beta), float(mu)
        self.parameters = {"gamma": self.gamma, "nu_beta": self.nu_beta, "mu": self.mu}
        self.name = f"blade_flapping(gamma={self.gamma:g}, nu_beta={self.nu_beta:g}, mu={self.mu:g})"
        self.lce_settings = {"periods": 40, "transient_periods": 5, "steps_per_period": 400}

    def _coefficients(self, psi):
        g8, mu = self.gamma / 8.0, self.mu
        damping = g8 * (1.0 + 4.0 / 3.0 * mu * np.sin(psi))
        aero_stiffness = g8 * (4.0 / 3.0 * mu * np.cos(psi) + mu**2 * np.sin(2.0 * psi))
        return damping, aero_stiffness

    def state_matrix(self, t) -> np.ndarray:
        def build(psi):
            damping, aero_stiffness = self._coefficients(psi)
            out = np.zeros(psi.shape + (2, 2))
            out[:, 0, 1] = 1.0
            out[:, 1, 0] = -(self.nu_beta**2 + aero_stiffness)
            out[:, 1, 1] = -damping
            return out
        return scalar_or_stack(t, build)

    def lft_matrices(self, t):
        psi = np.atleast_1d(np.asarray(t, dtype=float))
        damping, aero_stiffness = self._coefficients(psi)
        b = np.broadcast_to(np.array([[0.0, 0.0], [-1.0, -1.0]]), psi.shape + (2, 2)).copy()
        c = np.zeros(psi.shape + (2, 2))
        c[:, 0, 0], c[:, 0, 1] = aero_stiffness, damping
        c[:, 1, 0] = self.nu_beta**2
        return self.state_matrix(psi), b, c, np.zeros(psi.shape + (2, 2))


def make(**parameters) -> BladeFlapping:
    return BladeFlapping(**parameters)
