"""The ground-resonance rotor (spec 01) as one implementation of the system protocol.

``RotorSystem(rotor, omega)`` wraps :mod:`grstab.model` at constant speed ``omega`` (rad/s):
time in s, period ``2 pi / omega``, blade-1 azimuth ``omega t``; the state, the equations and the
uncertain part (:class:`grstab.lft.UncertainLTP`, when ``uncertain`` is given) are the rotor's
own. The rotor's dedicated paths (``floquet.monodromy``, ``lce.rotor_lce``, ``margin.mu_margin``)
stay what the monitor and the rotor commands use; this adapter shows that the general paths give
the same answers (``tests/test_systems_protocol.py``).
"""
from __future__ import annotations

import numpy as np

from .. import model
from ..lce import rotor_state_scale
from ..lft import UncertainLTP
from ..model import Rotor
from .base import scalar_or_stack


class RotorSystem:
    """``rotor`` at speed ``omega`` (rad/s); ``uncertain`` (``"stiffness"``, ``"damping"``, ``"both"``
    or None) and ``blades`` (0-based, None: all) select the uncertain part as in
    :class:`grstab.lft.UncertainLTP`."""

    time_unit = "s"

    def __init__(self, rotor: Rotor, omega: float | None = None, uncertain: str | None = None, blades=None):
        self.rotor = rotor
        self.omega = rotor.omega_nominal if omega is None else float(omega)
        self.period = 2.0 * np.pi / self.omega
        self.n_states = rotor.n_states
        self.name = rotor.name
        self.linear = all(law == "linear" for law in rotor.damper_law)
        self._ltp = None if uncertain is None else UncertainLTP(rotor, self.omega, uncertain, blades)
        self.channels = () if self._ltp is None else tuple(f"{p}{k + 1}" for p, k in self._ltp.channels)
        self.state_scale = rotor_state_scale(rotor, self.omega)
        self.initial_state = np.zeros(self.n_states)
        self.initial_state[2] = np.deg2rad(0.01)

    def state_matrix(self, t) -> np.ndarray:
        return scalar_or_stack(t, lambda ts: model.state_matrix(self.rotor, self.omega * ts, self.omega))

    def rhs(self, t, x) -> np.ndarray:
        return model.state_derivative(self.rotor, x, self.omega * float(t), self.omega)

    def jacobian(self, t, x) -> np.ndarray:
        return model.jacobian(self.rotor, x, self.omega * np.asarray(t, dtype=float), self.omega)

    def lft_matrices(self, t):
        if self._ltp is None:
            raise ValueError(f"rotor {self.name!r}: no uncertain part (give uncertain=...)")
        return self._ltp.matrices(self.omega * np.atleast_1d(np.asarray(t, dtype=float)))
