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

Estimation: **instrumental variables** over a sliding window, with a Bayesian prior.

- Ordinary least squares would be biased: the regressors are built from *measured* lag angles
  and rates, and their noise also sits in the target (errors in variables). With a signal at the
  noise floor (a decayed motion, a tiny limit cycle) it drives ``dC`` towards -1, a false "damper
  lost". The instruments are the same regressors ``delay`` samples earlier, ``z_i = phi_{i-delay}``:
  correlated with the true regressor (the motion changes little in a few ms) but not with the
  sample's white measurement noise, so ``E[z (y - phi theta)] = 0`` holds at the true ``theta``.
  Two-stage least squares: ``theta_IV = (A^T S^-1 A)^-1 A^T S^-1 b`` with ``A = sum z phi^T``,
  ``b = sum z y``, ``S = sum z z^T``; its covariance ``sigma_e^2 (A^T S^-1 A)^-1``, with the
  residual variance ``sigma_e^2 = RSS / (n - p)`` of the window.
- Prior ``theta ~ N(0, prior_std^2 I)`` (relative deviations; nominal is 0), combined with the IV
  estimate as a Gaussian measurement: precision ``A^T S^-1 A / sigma_e^2 + I / prior_std^2``.
  Where the data say little (no excitation: ``A`` is noise) the estimate stays near nominal with
  about the prior's uncertainty; a parameter whose nominal is 0 (no column) is exactly the prior.
- Window: a ring of per-block sums (``A, b, S, Phi^T Phi, Phi^T y, y^T y``, count; one block per
  ``window_s / blocks`` s of data time), so old data leave exactly and nothing winds up when
  excitation stops. Instruments need ``delay`` consecutive samples: after a gap
  (:meth:`SlidingWindowIdentifier.break_continuity`) the first ``delay`` samples only prime them.
  Coloured sensor noise must decorrelate within the delay.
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
    std. ``rotor`` is the model for the LCE and the margin: the nominal rotor with each identified
    deviation applied where it is significant (``|d| > model_sigma * std``) and the nominal value
    elsewhere (a posterior mean that the data barely moved from the prior is no evidence).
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
    """Sliding-window instrumental-variable estimate of ``theta_k = [dK_k, dC_k, dchi_k]`` per
    blade, with a zero-mean Gaussian prior (see the module docstring).

    ``window_s`` (s) of data time, held in a ring of ``blocks`` blocks of ``window_s / blocks`` s
    (plus the one being filled); ``prior_std``: 1-sigma width of the prior on each relative
    deviation; ``delay``: instrument delay in samples; ``model_sigma``: significance a deviation
    needs to enter :attr:`IdentificationResult.rotor`.
    """

    def __init__(self, rotor: Rotor, window_s: float, prior_std: float = 1.0, delay: int = 5,
                 model_sigma: float = 3.0, blocks: int = 20):
        if not window_s > 0.0:
            raise ValueError(f"window_s: must be positive, got {window_s}")
        if not prior_std > 0.0:
            raise ValueError(f"prior_std: must be positive, got {prior_std}")
        if int(delay) != delay or delay < 1:
            raise ValueError(f"delay: must be an integer >= 1 (samples), got {delay}")
        if not model_sigma >= 0.0:
            raise ValueError(f"model_sigma: must be >= 0, got {model_sigma}")
        if blocks < 2:
            raise ValueError(f"blocks: need at least 2, got {blocks}")
        self.rotor = rotor
        self.model_sigma = float(model_sigma)
        self.equations = BladeEquations.of(rotor)
        self.window_s = float(window_s)
        self.prior_std = float(prior_std)
        self.delay = int(delay)
        self.block_s = self.window_s / blocks
        slots, n, p = blocks + 2, rotor.n_blades, N_PARAMETERS
        # per block, per blade (units N m and products of them)
        self._sums = {"zphi": np.zeros((slots, n, p, p)), "zy": np.zeros((slots, n, p)), "zz": np.zeros((slots, n, p, p)),
                      "phiphi": np.zeros((slots, n, p, p)), "phiy": np.zeros((slots, n, p)), "yy": np.zeros((slots, n))}
        self._count = np.zeros(slots, dtype=np.int64)
        self._index = np.full(slots, -1, dtype=np.int64)  # block index floor(stamp / block_s); -1: empty
        self._t_first = np.zeros(slots)
        self._t_last = np.zeros(slots)
        self._newest = -np.inf
        self._recent = np.zeros((0, n, p))  # regressors of the last `delay` samples: the next instruments

    def reset(self) -> None:
        """Forget all data (after a time reset of the stream)."""
        self._index[:] = -1
        self._count[:] = 0
        self._newest = -np.inf
        self.break_continuity()

    def break_continuity(self) -> None:
        """The next sample does not follow the last one (a gap): restart the instruments."""
        self._recent = self._recent[:0]

    def update(self, stamps, psi, omega, q, qd, qdd) -> None:
        """Add m consecutive samples (stamps (m,) in s, increasing across calls; other arrays as in
        :meth:`BladeEquations.regression`)."""
        stamps = np.asarray(stamps, dtype=float)
        if stamps.size == 0:
            return
        phi, y = self.equations.regression(psi, omega, q, qd, qdd)
        history = np.concatenate([self._recent, phi])
        self._recent = history[-self.delay:]
        primed = history.shape[0] - phi.shape[0]  # instruments available for samples primed.. on
        first = max(self.delay - primed, 0)
        z = history[first + primed - self.delay: history.shape[0] - self.delay]
        phi, y, stamps = phi[first:], y[first:], stamps[first:]
        index = np.floor(stamps / self.block_s).astype(np.int64)
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]]) if stamps.size else []
        for lo, hi in zip(starts, np.r_[starts[1:], stamps.size]):
            slot = int(index[lo] % self._index.shape[0])
            if self._index[slot] != index[lo]:
                self._index[slot] = index[lo]
                for arr in self._sums.values():
                    arr[slot] = 0.0
                self._count[slot] = 0
                self._t_first[slot] = stamps[lo]
            zs, ps, ys = z[lo:hi], phi[lo:hi], y[lo:hi]
            self._sums["zphi"][slot] += np.einsum("mki,mkj->kij", zs, ps)
            self._sums["zy"][slot] += np.einsum("mki,mk->ki", zs, ys)
            self._sums["zz"][slot] += np.einsum("mki,mkj->kij", zs, zs)
            self._sums["phiphi"][slot] += np.einsum("mki,mkj->kij", ps, ps)
            self._sums["phiy"][slot] += np.einsum("mki,mk->ki", ps, ys)
            self._sums["yy"][slot] += np.einsum("mk,mk->k", ys, ys)
            self._count[slot] += hi - lo
            self._t_last[slot] = stamps[hi - 1]
        if stamps.size:
            self._newest = stamps[-1]

    def _live(self) -> np.ndarray:
        """Mask of the blocks inside the window (their newest sample is within ``window_s``)."""
        return (self._index >= 0) & (self._t_last > self._newest - self.window_s)

    @property
    def sample_count(self) -> int:
        return int(self._count[self._live()].sum())

    def estimate(self) -> IdentificationResult:
        """The posterior mean and standard deviation over the current window."""
        live = self._live()
        sums = {name: arr[live].sum(axis=0) for name, arr in self._sums.items()}
        count = int(self._count[live].sum())
        span = float(self._t_last[live].max() - self._t_first[live].min()) if count else 0.0
        n = self.rotor.n_blades
        informative = np.einsum("kii->ki", sums["phiphi"]) > 0.0  # (N, 3): columns with any signal
        dof = count - informative.sum(axis=1)
        # 2SLS normal equations, A^T S^-1 A and A^T S^-1 b; columns without signal get S = 1 there
        zz = sums["zz"] + np.einsum("ki,ij->kij", (~informative).astype(float), np.eye(N_PARAMETERS))
        weight = np.einsum("kji,kjl->kil", sums["zphi"], np.linalg.solve(zz, np.eye(N_PARAMETERS)[None]))
        normal = np.einsum("kij,kjl->kil", weight, sums["zphi"])
        rhs = np.einsum("kij,kj->ki", weight, sums["zy"])
        known = dof > 0
        theta = np.zeros((n, N_PARAMETERS))
        floor = np.maximum(1e-24 * sums["yy"] / max(count, 1), 1e-300)  # exact (noise-free) data
        for _ in range(2):  # residual variance at nominal first, then at the estimate
            rss = (sums["yy"] - 2.0 * np.einsum("ki,ki->k", theta, sums["phiy"])
                   + np.einsum("ki,kij,kj->k", theta, sums["phiphi"], theta))
            noise_var = np.where(known, np.maximum(rss / np.maximum(dof, 1), floor), np.inf)
            precision = normal / noise_var[:, None, None] + np.eye(N_PARAMETERS) / self.prior_std**2
            cov = np.linalg.inv(precision)
            theta = np.einsum("kij,kj->ki", cov, rhs / noise_var[:, None])
        std = np.sqrt(np.einsum("kii->ki", cov))
        return self._result(theta, std, np.where(known, np.sqrt(noise_var), np.nan), span, count)

    def _result(self, theta, std, residual_std, span, count) -> IdentificationResult:
        nominal = self.rotor
        deviation = np.maximum(theta, -1.0)  # a property cannot go negative
        slope_known = nominal.lag_damping > 0.0
        damping = np.where(slope_known, deviation[:, 1], deviation[:, 2])
        damping_std = np.where(slope_known, std[:, 1], std[:, 2])
        applied = np.where(np.abs(deviation) > self.model_sigma * std, deviation, 0.0)
        identified = nominal.replace(
            lag_stiffness=nominal.lag_stiffness * (1.0 + applied[:, 0]),
            lag_damping=nominal.lag_damping * (1.0 + applied[:, 1]),
            damper_chi_bar=nominal.damper_chi_bar * (1.0 + applied[:, 2]),
        )
        return IdentificationResult(
            stiffness_deviation=deviation[:, 0], stiffness_std=std[:, 0],
            damping_deviation=damping, damping_std=damping_std,
            chi_bar_deviation=deviation[:, 2], chi_bar_std=std[:, 2],
            residual_std=residual_std, window_s=float(span), sample_count=int(count), rotor=identified,
        )
