"""The ground-resonance rotor (spec 01) as one implementation of the system protocol.

``RotorSystem(rotor, omega)`` wraps :mod:`grstab.model` at constant speed ``omega`` (rad/s), on
``airframe`` when given (:class:`grstab.model.Airframe`: state ``[q, z, q', z']``, the coupled
model's equations, Jacobian and uncertain part):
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
from ..model import Airframe, Rotor
from .base import scalar_or_stack


class RotorSystem:
    """``rotor`` at speed ``omega`` (rad/s); ``uncertain`` (``"stiffness"``, ``"damping"``, ``"both"``
    or None) and ``blades`` (0-based, None: all) select the uncertain part as in
    :class:`grstab.lft.UncertainLTP`; ``airframe`` None (the rotor alone) or an
    :class:`grstab.model.Airframe`."""

    time_unit = "s"

    def __init__(self, rotor: Rotor, omega: float | None = None, uncertain: str | None = None, blades=None,
                 airframe: Airframe | None = None):
        self.rotor = rotor
        self.airframe = Airframe() if airframe is None else airframe
        self.omega = rotor.omega_nominal if omega is None else float(omega)
        self.period = 2.0 * np.pi / self.omega
        n_modes = self.airframe.n_modes
        self.n_states = rotor.n_states + 2 * n_modes
        self.name = rotor.name
        # the hardening gear is nonlinear too (its Jacobian depends on the state)
        self.linear = all(law == "linear" for law in rotor.damper_law) and not self.airframe.gear_hardening.any()
        self._ltp = None if uncertain is None else UncertainLTP(rotor, self.omega, uncertain, blades, airframe=airframe)
        self.channels = () if self._ltp is None else tuple(f"{p}{k + 1}" for p, k in self._ltp.channels)
        scale, n = rotor_state_scale(rotor, self.omega), rotor.n_dof
        # a mode's displacement scaled by sqrt(k_j), its rate by sqrt(m_j), as the rotor's coordinates
        modes = self.airframe.modes
        self.state_scale = np.concatenate([scale[:n], np.sqrt([m.stiffness for m in modes]),
                                           scale[n:], np.sqrt([m.mass for m in modes])])
        self.initial_state = np.zeros(self.n_states)
        self.initial_state[2] = np.deg2rad(0.01)
        self._alone = self.airframe.adds_nothing  # the rotor model's own functions

    def state_matrix(self, t) -> np.ndarray:
        if self._alone:
            return scalar_or_stack(t, lambda ts: model.state_matrix(self.rotor, self.omega * ts, self.omega))
        return scalar_or_stack(t, lambda ts: model.coupled_state_matrix(self.rotor, self.airframe, self.omega * ts,
                                                                        self.omega))

    def rhs(self, t, x) -> np.ndarray:
        if self._alone:
            return model.state_derivative(self.rotor, x, self.omega * float(t), self.omega)
        return model.coupled_state_derivative(self.rotor, self.airframe, x, self.omega * float(t), self.omega)

    def jacobian(self, t, x) -> np.ndarray:
        psi = self.omega * np.asarray(t, dtype=float)
        if self._alone:
            return model.jacobian(self.rotor, x, psi, self.omega)
        return model.coupled_jacobian(self.rotor, self.airframe, x, psi, self.omega)

    def lft_matrices(self, t):
        if self._ltp is None:
            raise ValueError(f"rotor {self.name!r}: no uncertain part (give uncertain=...)")
        return self._ltp.matrices(self.omega * np.atleast_1d(np.asarray(t, dtype=float)))
