"""Online identification of per-blade lag stiffness and damper deviations from the measured motion.

The blade equations of the rotor model (spec 1) are linear in the blade's hinge properties once the
measured motion ``phi, phi', phi'', x'', y'', psi, Omega`` is given::

    J_k phi_k'' + f_k(phi_k') + (K_k + a S_k Omega^2) phi_k + S_k (-x'' sin psi_k + y'' cos psi_k) = 0

With the aging convention ``K_k = (1 + dK_k) K_k_nom`` and a damper moment that is linear in its
coefficients, each sample gives one linear equation per blade in the relative deviations
``theta_k = [dK_k, dC_k, dchi_k]``::

    [K_nom phi,  f_C(phi'),  f_chi(phi')] . theta_k  =  -r_k(nominal)

``r_k(nominal)`` is the blade-row residual of the model at the nominal parameters (mass, stiffness
and damper terms all from :mod:`grstab.model`). The damper moment splits into the part
proportional to the zero-rate slope ``C`` (``f_C``: the law evaluated with ``chi_bar = 0``) and
the part proportional to ``chi_bar`` (``f_chi``: the law with ``C = 0``); both come from
:func:`grstab.model.damper_moment`, which is linear in ``(C, chi_bar)`` jointly. For a linear
damper ``f_chi = 0``; for the saturated damper both ``C_L`` and ``chi_bar`` are identified.

Estimation: sliding-window least squares over the last ``window_s`` seconds of data time, kept as
a ring of per-block sufficient statistics (``Phi^T Phi``, ``Phi^T y``, ``y^T y``, count; one block
per ``window_s / blocks`` s), so that old data leaves the window exactly and the information
matrix never winds up when excitation stops. A weak Gaussian prior ``theta ~ N(0, prior_std^2)``
regularises the solve: a parameter the data say nothing about (a zero nominal, no excitation)
stays at 0 with its prior uncertainty instead of becoming singular. The 1-sigma uncertainty is
``sqrt(diag(sigma_e^2 (Phi^T Phi + sigma_e^2/prior_std^2 I)^-1))`` with the residual variance
``sigma_e^2 = RSS / (n - p)`` of the window. Noise on the lag rate biases ``dC`` towards -1 by
the factor ``var(phi') / (var(phi') + noise^2)`` (errors in variables); the tests measure it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Rotor, damper_moment, ltp_matrices

N_PARAMETERS = 3  # dK, dC (C_k or C_L), dchi (chi_bar; saturated dampers only)


@dataclass(frozen=True)
class IdentificationResult:
    """Per-blade relative deviations from the nominal rotor and their 1-sigma uncertainties.

    All arrays have shape ``(N,)`` and are dimensionless (0.1 = +10 %), except ``residual_std``
    (N m, the blade-equation residual). ``damping_deviation`` is ``dC`` of the zero-rate slope
    (``C_k`` or ``C_L``) where that slope is nonzero nominally, and the ``chi_bar`` deviation
    for a saturated blade whose nominal ``C_L`` is 0 (the only damper coefficient there is);
    ``chi_bar_deviation`` is the ``chi_bar`` deviation (0 with the prior std for linear blades).
    A parameter whose nominal value is 0 cannot deviate relatively: it stays 0 with the prior
    std. ``rotor`` is the nominal rotor with the identified values.
    """

    stiffness_deviation: np.ndarray
    stiffness_std: np.ndarray
    damping_deviation: np.ndarray
    damping_std: np.ndarray
    chi_bar_deviation: np.ndarray
    chi_bar_std: np.ndarray
    residual_std: np.ndarray
    window_s: float
    sample_count: int
    rotor: Rotor


@dataclass(frozen=True)
class BladeEquations:
    """The blade equations of ``rotor`` as a linear regression in ``[dK, dC, dchi]`` per blade.

    ``slope_only`` / ``chi_only`` are ``rotor`` with ``chi_bar = 0`` / ``C = 0``: their damper
    moments are the two parts of the damper law (built once; validating a rotor is not free).
    """

    rotor: Rotor
    slope_only: Rotor
    chi_only: Rotor

    @classmethod
    def of(cls, rotor: Rotor) -> "BladeEquations":
        zeros = np.zeros(rotor.n_blades)
        return cls(rotor, rotor.replace(damper_chi_bar=zeros), rotor.replace(lag_damping=zeros))

    def regression(self, psi, omega, q, qd, qdd):
        """Regressors and targets at the nominal rotor.

        ``psi`` (m,) blade-1 azimuth in rad, ``omega`` (m,) rotor speed in rad/s, ``q, qd, qdd``
        (m, N+2) coordinates ``[x, y, phi_1..phi_N]`` and their first two derivatives (m, rad).
        Returns ``phi`` of shape (m, N, 3) in N m (columns: ``K_nom phi``, ``f_C(phi')``,
        ``f_chi(phi')``) and ``y`` of shape (m, N) in N m, such that
        ``phi[i, k] . theta_k = y[i, k]`` holds exactly for the rotor aged by
        ``theta_k = [dK_k, dC_k, dchi_k]``.
        """
        rotor = self.rotor
        omega = np.asarray(omega, dtype=float)
        mass, damping, stiffness = ltp_matrices(rotor, np.asarray(psi, dtype=float), omega[:, None])
        blade_index = np.arange(2, rotor.n_dof)
        damping[:, blade_index, blade_index] = 0.0  # the damper law comes in below
        blades = slice(2, rotor.n_dof)
        lag_angle, lag_rate = q[:, blades], qd[:, blades]
        residual = (np.einsum("mij,mj->mi", mass[:, blades], qdd)
                    + np.einsum("mij,mj->mi", damping[:, blades], qd)
                    + np.einsum("mij,mj->mi", stiffness[:, blades], q)
                    + damper_moment(rotor, lag_rate))
        phi = np.stack([rotor.lag_stiffness * lag_angle, damper_moment(self.slope_only, lag_rate),
                        damper_moment(self.chi_only, lag_rate)], axis=-1)
        return phi, -residual


class SlidingWindowIdentifier:
    """Sliding-window regularised least squares of ``theta_k = [dK_k, dC_k, dchi_k]`` per blade.

    ``window_s`` (s) of data time, held in a ring of ``blocks`` blocks of ``window_s / blocks`` s
    (plus the one being filled); ``prior_std`` is the 1-sigma width of the zero-mean prior on
    each relative deviation.
    """

    def __init__(self, rotor: Rotor, window_s: float, prior_std: float = 1.0, blocks: int = 20):
        if not window_s > 0.0:
            raise ValueError(f"window_s: must be positive, got {window_s}")
        if not prior_std > 0.0:
            raise ValueError(f"prior_std: must be positive, got {prior_std}")
        if blocks < 2:
            raise ValueError(f"blocks: need at least 2, got {blocks}")
        self.rotor = rotor
        self.equations = BladeEquations.of(rotor)
        self.window_s = float(window_s)
        self.prior_std = float(prior_std)
        self.block_s = self.window_s / blocks
        slots, n, p = blocks + 2, rotor.n_blades, N_PARAMETERS
        self._information = np.zeros((slots, n, p, p))  # sum of phi^T phi per block, (N m)^2
        self._projection = np.zeros((slots, n, p))  # sum of phi^T y
        self._energy = np.zeros((slots, n))  # sum of y^2
        self._count = np.zeros(slots, dtype=np.int64)
        self._index = np.full(slots, -1, dtype=np.int64)  # block index floor(stamp / block_s); -1: empty
        self._t_first = np.zeros(slots)
        self._t_last = np.zeros(slots)
        self._newest = -np.inf

    def reset(self) -> None:
        """Forget all data (after a time reset of the stream)."""
        self._index[:] = -1
        self._count[:] = 0
        self._newest = -np.inf

    def update(self, stamps, psi, omega, q, qd, qdd) -> None:
        """Add m samples (stamps (m,) in s, increasing across calls; other arrays as in
        :meth:`BladeEquations.regression`)."""
        stamps = np.asarray(stamps, dtype=float)
        if stamps.size == 0:
            return
        phi, y = self.equations.regression(psi, omega, q, qd, qdd)
        index = np.floor(stamps / self.block_s).astype(np.int64)
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
        for lo, hi in zip(starts, np.r_[starts[1:], stamps.size]):
            slot = int(index[lo] % self._index.shape[0])
            if self._index[slot] != index[lo]:
                self._index[slot] = index[lo]
                self._information[slot] = 0.0
                self._projection[slot] = 0.0
                self._energy[slot] = 0.0
                self._count[slot] = 0
                self._t_first[slot] = stamps[lo]
            self._information[slot] += np.einsum("mki,mkj->kij", phi[lo:hi], phi[lo:hi])
            self._projection[slot] += np.einsum("mki,mk->ki", phi[lo:hi], y[lo:hi])
            self._energy[slot] += np.einsum("mk,mk->k", y[lo:hi], y[lo:hi])
            self._count[slot] += hi - lo
            self._t_last[slot] = stamps[hi - 1]
        self._newest = stamps[-1]

    def _live(self) -> np.ndarray:
        """Mask of the blocks inside the window (their newest sample is within ``window_s``)."""
        return (self._index >= 0) & (self._t_last > self._newest - self.window_s)

    @property
    def sample_count(self) -> int:
        return int(self._count[self._live()].sum())

    def estimate(self) -> IdentificationResult:
        """The regularised least-squares estimate over the current window."""
        live = self._live()
        eye = np.eye(N_PARAMETERS)
        info = self._information[live].sum(axis=0)
        proj = self._projection[live].sum(axis=0)
        energy = self._energy[live].sum(axis=0)
        count = int(self._count[live].sum())
        span = float(self._t_last[live].max() - self._t_first[live].min()) if count else 0.0
        informative = np.einsum("kii->ki", info) > 0.0  # (N, 3): columns the data excite at all
        dof = count - informative.sum(axis=1)
        # first pass: almost unregularised, for the residual variance
        trace = np.einsum("kii->k", info)
        scale = np.where(trace > 0.0, trace, 1.0)
        theta = np.linalg.solve(info + 1e-12 * scale[:, None, None] * eye, proj[..., None])[..., 0]
        rss = np.maximum(energy - 2.0 * np.einsum("ki,ki->k", theta, proj)
                         + np.einsum("ki,kij,kj->k", theta, info, theta), 0.0)
        known = dof > 0
        noise_var = np.where(known, rss / np.maximum(dof, 1), 0.0)
        # second pass: prior weight sigma_e^2 / prior_std^2 (pure prior where nothing is known)
        ridge = np.where(known, np.maximum(noise_var / self.prior_std**2, 1e-12 * scale), scale)
        regularised_inv = np.linalg.inv(info + ridge[:, None, None] * eye)
        theta = np.einsum("kij,kj->ki", regularised_inv, proj)
        std = np.sqrt(np.maximum(noise_var[:, None] * np.einsum("kii->ki", regularised_inv), 0.0))
        usable = informative & known[:, None]
        theta = np.where(usable, theta, 0.0)
        std = np.where(usable, std, self.prior_std)
        return self._result(theta, std, np.where(known, np.sqrt(noise_var), np.nan), span, count)

    def _result(self, theta, std, residual_std, span, count) -> IdentificationResult:
        nominal = self.rotor
        deviation = np.maximum(theta, -1.0)  # a property cannot go negative
        slope_known = nominal.lag_damping > 0.0
        damping = np.where(slope_known, deviation[:, 1], deviation[:, 2])
        damping_std = np.where(slope_known, std[:, 1], std[:, 2])
        identified = nominal.replace(
            lag_stiffness=nominal.lag_stiffness * (1.0 + deviation[:, 0]),
            lag_damping=nominal.lag_damping * (1.0 + deviation[:, 1]),
            damper_chi_bar=nominal.damper_chi_bar * (1.0 + deviation[:, 2]),
        )
        return IdentificationResult(
            stiffness_deviation=deviation[:, 0], stiffness_std=std[:, 0],
            damping_deviation=damping, damping_std=damping_std,
            chi_bar_deviation=deviation[:, 2], chi_bar_std=std[:, 2],
            residual_std=residual_std, window_s=float(span), sample_count=int(count), rotor=identified,
        )
