"""Cramér–Rao bounds of the per-blade stiffness and damper deviations ``dK, dC`` for a window of
motion, an excitation and a sensor model (``bench/identification.py`` compares the identifier
against them; docs/sensors.md has the table).

Each blade's equation (:mod:`grstab.identify`) is a linear second-order system driven by the
hub accelerations: ``A_k(s) phi_k = -u_k`` with ``A_k(s) = J s^2 + C_k (1 + dC_k) s + K_k (1 + dK_k)
+ e S Omega^2`` and ``u_k = S (-x'' sin psi_k + y'' cos psi_k)``. Two bounds:

- :func:`model_bound` — **from the channels**: in the frequency domain every lag channel observes
  ``Phi_k(w) = G_k(w) U_k(w)``, ``G_k = -1 / A_k`` (the lag rate as ``i w Phi``, the acceleration as
  ``-w^2 Phi``), with white noise of the sensors' density (``noise_std^2 + quantum^2 / 12`` per
  sample; the anti-alias filter is flat over the rotor's frequencies); ``U_k`` is measured with the
  hub accelerometers' noise (errors in variables). With the lag channels combined by their inverse
  variances, ``sigma_phi^-2(w) = sum_c w^(2 d_c) / sigma_c^2``, and the input noise through ``G``, the
  Fisher information per DFT bin is ``2 Re(D_i^* D_j) / (M (sigma_phi^2 + |G|^2 sigma_u^2))`` with
  ``D_i = dG/dtheta_i U`` (Pintelon & Schoukens, *System Identification: a frequency domain
  approach*, 2012, ch. 7 and 10). This bounds any unbiased estimator from those channels.
- :func:`equation_error_bound` — **of the regression** ``y = Phi theta + e`` the identifier solves on
  measured lag angles, rates and accelerations (:meth:`grstab.identify.BladeEquations.regression`)
  with the true regressors known and white equation errors of the propagated channel noise,
  ``sigma_e^2 = J^2 s_acc^2 + C^2 s_rate^2 + K_eff^2 s_angle^2 + S^2 s_hub^2``: information
  ``sum Phi^T Phi / sigma_e^2``. A bound for the measured-channel identification input only.

Both use the true motion (simulation), are asymptotic (the DFT of a finite window leaks a
little) and count a linear damper's ``dC`` only (``chi_bar`` has no column for linear dampers).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Rotor, blade_azimuths
from .sensors import SensorModel


@dataclass(frozen=True)
class Bound:
    """Cramér–Rao standard deviations (N,) of ``dK`` and ``dC`` per blade (dimensionless) and the
    Fisher information (N, 2, 2) they come from (order ``[dK, dC]``)."""

    stiffness_std: np.ndarray
    damping_std: np.ndarray
    fisher: np.ndarray


def _channel_variance(sensors: SensorModel, channel: str) -> float:
    """Per-sample white-noise variance of a channel (noise plus quantisation); inf when absent."""
    sensor = sensors.channels[channel]
    if not sensor.present:
        return np.inf
    return sensor.noise_std**2 + sensor.quantum**2 / 12.0


def _bound(fisher: np.ndarray) -> Bound:
    cov = np.linalg.inv(fisher)
    return Bound(np.sqrt(cov[:, 0, 0]), np.sqrt(cov[:, 1, 1]), fisher)


def _blade_inputs(rotor: Rotor, psi, hub_acceleration) -> np.ndarray:
    """``u_k = S_k (-x'' sin psi_k + y'' cos psi_k)`` (m, N), N m."""
    psi_k = blade_azimuths(rotor, np.asarray(psi, dtype=float))
    return rotor.static_moment * (-hub_acceleration[:, :1] * np.sin(psi_k) + hub_acceleration[:, 1:2] * np.cos(psi_k))


def model_bound(rotor: Rotor, sensors: SensorModel, dt: float, psi, omega: float, hub_acceleration,
                stiffness_deviation=None, damping_deviation=None) -> Bound:
    """The bound from the measured channels (module docstring) for one window of true motion.

    ``dt`` (s) sample interval; ``psi`` (m,) true blade-1 azimuth, rad; ``omega`` rad/s (constant);
    ``hub_acceleration`` (m, 2) true, m/s^2; ``stiffness_deviation``, ``damping_deviation`` (N,)
    the true deviations (default 0). Linear dampers only.
    """
    if rotor.saturated.any():
        raise ValueError("model_bound: linear dampers only")
    n = rotor.n_blades
    dk = np.zeros(n) if stiffness_deviation is None else np.asarray(stiffness_deviation, dtype=float)
    dc = np.zeros(n) if damping_deviation is None else np.asarray(damping_deviation, dtype=float)
    u = _blade_inputs(rotor, psi, np.asarray(hub_acceleration, dtype=float))
    m = u.shape[0]
    spectrum = np.fft.rfft(u - u.mean(axis=0), axis=0)[1:-1]  # (F, N), the DC and Nyquist bins left out
    w = 2.0 * np.pi * np.fft.rfftfreq(m, dt)[1:-1, None]
    k_nom, c_nom = rotor.lag_stiffness, rotor.lag_damping
    a = (-rotor.inertia * w**2 + 1j * w * c_nom * (1.0 + dc) + k_nom * (1.0 + dk)
         + rotor.hinge_offset * rotor.static_moment * omega**2)
    g = -1.0 / a
    derivatives = np.stack([k_nom / a**2 * spectrum, 1j * w * c_nom / a**2 * spectrum], axis=-1)  # dG/dtheta U
    precision = sum(w ** (2 * d) / _channel_variance(sensors, c)
                    for d, c in enumerate(("lag_angle", "lag_rate", "lag_acceleration")))
    if not np.all(precision > 0):
        raise ValueError("model_bound: no lag channel is measured")
    hub = _channel_variance(sensors, "hub_acceleration")
    if not np.isfinite(hub):
        raise ValueError("model_bound: the hub accelerations are not measured")
    variance = m * (1.0 / precision + np.abs(g) ** 2 * rotor.static_moment**2 * hub)  # (F, N) per bin
    fisher = 2.0 * np.einsum("fki,fkj->kij", np.conj(derivatives), derivatives / variance[..., None]).real
    return _bound(fisher)


def equation_error_bound(rotor: Rotor, sensors: SensorModel, state, omega: float) -> Bound:
    """The bound of the identifier's regression on measured channels (module docstring).

    ``state`` (m, 2(N+2)) true ``[q, q']``; ``omega`` rad/s (constant). The hub noise enters as
    ``S^2 sigma^2`` (equal axes: ``sin^2 + cos^2 = 1``)."""
    n = rotor.n_blades
    lag, rate = state[:, 2:2 + n], state[:, rotor.n_dof + 2:]
    regressors = np.stack([rotor.lag_stiffness * lag, rotor.lag_damping * rate], axis=-1)  # (m, N, 2), N m
    variances = {c: _channel_variance(sensors, c) for c in ("lag_angle", "lag_rate", "lag_acceleration",
                                                            "hub_acceleration")}
    if not all(np.isfinite(v) for v in variances.values()):
        raise ValueError("equation_error_bound: needs measured lag angles, rates, accelerations and hub accelerations")
    return _bound(np.einsum("mki,mkj->kij", regressors, regressors)
                  / _equation_error_variance(rotor, variances, omega)[:, None, None])


def _equation_error_variance(rotor: Rotor, variances: dict, omega: float) -> np.ndarray:
    """Per-blade variance (N,) of the blade-equation error from white channel noise, (N m)^2."""
    k_eff = rotor.lag_stiffness + rotor.hinge_offset * rotor.static_moment * omega**2
    return (rotor.inertia**2 * variances["lag_acceleration"] + rotor.lag_damping**2 * variances["lag_rate"]
            + k_eff**2 * variances["lag_angle"] + rotor.static_moment**2 * variances["hub_acceleration"])
