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
  excitation stops.
- **Trend (lag compensation).** The window mean lags a drifting parameter by half the window.
  The blocks also hold the sums of the *augmented* regression ``theta(t) = theta_0 + theta_1 (t - c)``
  (regressors ``[phi, phi tau]``, instruments ``[z, z tau]``, ``tau = t - block start``; shifting
  each block to the common reference ``c`` is the congruence ``T S T^T`` with
  ``T = [[I, 0], [delta I, I]]``), so the same 2SLS gives the value at the newest sample and the
  rate ``theta_1``, with their covariance (prior on the rate: ``prior_std / window_s`` per s).
  Each deviation is reported as whichever of the two has the smaller estimated mean square error:
  the trend's value at the newest sample (unbiased under a drift, larger variance) where the lag
  bias of the window mean, ``(rate^2 - var_rate) (t_newest - t_centroid)^2``, exceeds the variance
  the trend adds (``var_trend - var_mean``) and the rate is beyond 2 standard deviations; the
  window mean otherwise. The rates are always reported, with
  their standard deviations (the forecast judges their significance). The trend is fitted over the newer half of the window (``TREND_FRACTION``): a drift that began
  inside the window bends a line fitted over all of it (the flat part holds the rate down), and
  a margin that falls at 1 %/s leaves no time for that lag.
- **Rates from a longer window.** A trend over a few seconds reads a slow drift's rate poorly
  (the rate's variance falls as the baseline^-3). A second identifier over a longer window, fed
  the same regression rows (:meth:`SlidingWindowIdentifier.add_regression`), gives its trend's
  rates (:meth:`SlidingWindowIdentifier.rates`); passed as ``rate_hint`` to
  :meth:`SlidingWindowIdentifier.estimate`, where more precise than the window's own trend and
  consistent with it, they are the reported rates, and each deviation is this window's fit with
  the rate known (its value at the newest sample: no lag bias, about the window mean's variance).
  Where the window's own trend disagrees with them (beyond 3 standard deviations of the difference:
  a drift that began or bent inside the longer window), its own trend is reported instead, but only
  once the disagreement has lasted ``bend_hold_s`` of data time without a break (a quarter of the
  window: half the trend's span). A burst of noise entering the trend's newest end pulls its slope
  for at most that long before it moves past the middle of the span; on low-SNR data (lag angles
  at 0.02 deg) such one-second swings to 3-6 of their standard deviations came a few times an
  hour, and each made a forecast WARN (docs/sensors.md). A real bend persists.
- **Restart** (:meth:`SlidingWindowIdentifier.restart`): after an abrupt change (found by
  :mod:`grstab.changepoint` on these block sums) a blade's window starts at the change, so the new
  state is learnt from post-change data only. Instruments need ``delay`` consecutive samples: after a gap
  (:meth:`SlidingWindowIdentifier.break_continuity`) the first ``delay`` samples only prime them.
  Coloured sensor noise must decorrelate within the delay.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .model import Rotor, blade_azimuths, damper_moment, ltp_matrices, speed_change_moment

N_PARAMETERS = 3  # dK, dC (C_k or C_L), dchi (chi_bar; saturated dampers only)
TREND_FRACTION = 0.5  # the trend (rate) is fitted over this newest part of the window
N_INPUTS = 3  # what drives a blade's equation: the hub's x'' and y'' moments, the speed change's
MIN_SCORE_BLOCKS = 8  # blocks the batch-means covariance needs (2 s of the default 0.25 s blocks)
INPUT_LAG_S = 0.05  # the input-residual test's lag: beyond the sensor noise's correlation (coloured noise)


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
    ``*_rate`` and ``*_rate_std`` (1/s): the trend of each deviation over the window and its
    1-sigma uncertainty (``inf``: not estimated). Where the rate is significant, the deviation is
    the trend's value at the newest sample instead of the window mean (lag-compensated).

    ``stiffness_std``, ``damping_std`` assume white equation errors: what the alarm rules (the
    significance of a deviation, the trend, the forecast) allow for noise. Under the lag-angle
    prefilter the errors are coloured and that allowance is wider than the estimate's actual
    spread; ``*_std_calibrated`` is the 1-sigma of the estimate itself (:meth:`calibrated`; the
    same as ``*_std`` where no factor is known), what the monitor publishes.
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
    stiffness_rate: np.ndarray = None
    stiffness_rate_std: np.ndarray = None
    damping_rate: np.ndarray = None
    damping_rate_std: np.ndarray = None
    stiffness_std_calibrated: np.ndarray = None
    damping_std_calibrated: np.ndarray = None

    def __post_init__(self):
        n = self.stiffness_deviation.shape
        for name in ("stiffness_rate", "damping_rate"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(n))
        for name in ("stiffness_rate_std", "damping_rate_std"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, np.inf))
        for name in ("stiffness_std", "damping_std"):
            if getattr(self, name + "_calibrated") is None:
                object.__setattr__(self, name + "_calibrated", getattr(self, name))

    def calibrated(self, variance_factor) -> "IdentificationResult":
        """This result with ``*_std_calibrated = *_std * sqrt(factor)``; ``variance_factor`` (N, 2)
        for ``dK``, ``dC`` (:meth:`grstab.estimate.ChannelReconstruction.variance_factor`), None:
        unchanged."""
        if variance_factor is None:
            return self
        root = np.sqrt(np.asarray(variance_factor, dtype=float))
        return replace(self, stiffness_std_calibrated=self.stiffness_std * root[:, 0],
                                   damping_std_calibrated=self.damping_std * root[:, 1])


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

    def regression(self, psi, omega, q, qd, qdd, omega_rate=0.0):
        """Regressors and targets at the nominal rotor.

        ``psi`` (m,) blade-1 azimuth in rad, ``omega`` (m,) rotor speed in rad/s, ``q, qd, qdd``
        (m, N+2) coordinates ``[x, y, phi_1..phi_N]`` and their first two derivatives (m, rad),
        ``omega_rate`` (m,) the speed's rate in rad/s^2 (0: constant speed).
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
                    + damper_moment(rotor, lag_rate)
                    + speed_change_moment(rotor, np.broadcast_to(omega_rate, omega.shape)))
        phi = np.stack([rotor.lag_stiffness * lag_angle, damper_moment(self.slope_only, lag_rate),
                        damper_moment(self.chi_only, lag_rate)], axis=-1)
        return phi, -residual


    def inputs(self, psi, qdd, omega_rate=0.0) -> np.ndarray:
        """The inputs that drive each blade's equation, (m, N, 3) in N m: the hub accelerations'
        moments (x'' and y'' terms of the blade row, from ``qdd`` (m, N+2)) and the speed change's
        (``omega_rate`` (m,) rad/s^2; 0 at a constant speed). The model-adequacy test correlates
        the blade residuals with them (:mod:`grstab.adequacy`)."""
        psi_k = blade_azimuths(self.rotor, psi)
        qdd = np.asarray(qdd, dtype=float)
        # the blade rows' hub terms of the mass matrix, S_k (-sin psi_k, cos psi_k) (grstab.model.ltp_matrices)
        moment = self.rotor.static_moment
        hub_x, hub_y = -moment * np.sin(psi_k) * qdd[:, :1], moment * np.cos(psi_k) * qdd[:, 1:2]
        speed = speed_change_moment(self.rotor, np.broadcast_to(omega_rate, psi_k.shape[:1]))
        return np.stack([hub_x, hub_y, speed], axis=-1)


class SlidingWindowIdentifier:
    """Sliding-window instrumental-variable estimate of ``theta_k = [dK_k, dC_k, dchi_k]`` per
    blade and of its rate, with a zero-mean Gaussian prior (see the module docstring).

    ``window_s`` (s) of data time, held in a ring of ``blocks`` blocks of ``window_s / blocks`` s
    (plus the one being filled); ``prior_std``: 1-sigma width of the prior on each relative
    deviation; ``delay``: instrument delay in samples; ``model_sigma``: significance a deviation
    needs to enter :attr:`IdentificationResult.rotor`.
    """

    def __init__(self, rotor: Rotor, window_s: float, prior_std: float = 1.0, delay: int = 5,
                 model_sigma: float = 3.0, blocks: int = 40):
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
        self.rate_prior_std = self.prior_std / self.window_s
        self._trend_prior = np.r_[np.full(N_PARAMETERS, self.prior_std), np.full(N_PARAMETERS, self.rate_prior_std)]
        self.delay = int(delay)
        self.block_s = self.window_s / blocks
        slots, n, q = blocks + 2, rotor.n_blades, 2 * N_PARAMETERS
        # per block, per blade, augmented ([., . tau], tau from the block start): units N m and products
        self._sums = {"zphi": np.zeros((slots, n, q, q)), "zy": np.zeros((slots, n, q)), "zz": np.zeros((slots, n, q, q)),
                      "phiphi": np.zeros((slots, n, q, q)), "phiy": np.zeros((slots, n, q)), "yy": np.zeros((slots, n)),
                      # the inputs INPUT_LAG_S earlier against the target and the augmented regressors
                      "uy": np.zeros((slots, n, N_INPUTS)), "uphi": np.zeros((slots, n, N_INPUTS, q)),
                      # plain sums, for the equation's constant (sensor biases): see centred()
                      "sz": np.zeros((slots, n, q)), "sp": np.zeros((slots, n, q)), "sy": np.zeros((slots, n)),
                      "su": np.zeros((slots, n, N_INPUTS))}
        self._count = np.zeros(slots, dtype=np.int64)
        self._index = np.full(slots, -1, dtype=np.int64)  # block index floor(stamp / block_s); -1: empty
        self._t_first = np.zeros(slots)
        self._t_last = np.zeros(slots)
        self._newest = -np.inf
        self._start = np.full(n, -np.inf)  # per blade: data before this stamp is forgotten (restart)
        self.bend_hold_s = 0.5 * TREND_FRACTION * self.window_s
        self._disagree_since = np.full((n, N_PARAMETERS), np.nan)  # data time the trend began to disagree with the hint
        self._recent = np.zeros((0, n, N_PARAMETERS))  # regressors of the last `delay` samples: the next instruments
        self._recent_inputs = np.zeros((0, n, N_INPUTS))  # inputs of the last input_lag samples
        self.input_lag = None  # samples: INPUT_LAG_S at the rows' rate, from the first rows given inputs

    def reset(self) -> None:
        """Forget all data (after a time reset of the stream)."""
        self._index[:] = -1
        self._count[:] = 0
        self._newest = -np.inf
        self._start[:] = -np.inf
        self._disagree_since[:] = np.nan
        self.break_continuity()

    def break_continuity(self) -> None:
        """The next sample does not follow the last one (a gap): restart the instruments."""
        self._recent = self._recent[:0]
        self._recent_inputs = self._recent_inputs[:0]

    def restart(self, stamp: float, blades) -> None:
        """Forget the data of ``blades`` (0-based) before ``stamp`` (s; a block boundary, see
        :meth:`block_sums`): their window starts again at an abrupt change."""
        blades = np.asarray(blades, dtype=int)
        self._start[blades] = float(stamp)
        self._disagree_since[blades] = np.nan

    def update(self, stamps, psi, omega, q, qd, qdd, omega_rate=0.0) -> None:
        """Add m consecutive samples (stamps (m,) in s, increasing across calls; other arrays as in
        :meth:`BladeEquations.regression`)."""
        stamps = np.asarray(stamps, dtype=float)
        if stamps.size == 0:
            return
        self.add_regression(stamps, *self.equations.regression(psi, omega, q, qd, qdd, omega_rate))

    def add_regression(self, stamps, phi, y, inputs=None) -> None:
        """Add m consecutive samples as regression rows: ``stamps`` (m,) s, ``phi`` (m, N, 3) and
        ``y`` (m, N) from :meth:`BladeEquations.regression` (so that several identifiers of one
        rotor, e.g. windows of different lengths, share one regression); ``inputs`` (m, N, 3) from
        :meth:`BladeEquations.inputs` for the model-adequacy test (None: not tested)."""
        stamps = np.asarray(stamps, dtype=float)
        if stamps.size == 0:
            return
        lagged = self._lagged_inputs(stamps, inputs)
        history = np.concatenate([self._recent, phi])
        self._recent = history[-self.delay:]
        primed = history.shape[0] - phi.shape[0]  # instruments available for samples primed.. on
        first = max(self.delay - primed, 0)
        z = history[first + primed - self.delay: history.shape[0] - self.delay]
        phi, y, stamps = phi[first:], y[first:], stamps[first:]
        lagged = lagged[first:] if lagged is not None else None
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
            tau = (stamps[lo:hi] - index[lo] * self.block_s)[:, None, None]
            zs = np.concatenate([z[lo:hi], z[lo:hi] * tau], axis=2)
            ps = np.concatenate([phi[lo:hi], phi[lo:hi] * tau], axis=2)
            ys = y[lo:hi]
            self._sums["zphi"][slot] += np.einsum("mki,mkj->kij", zs, ps)
            self._sums["zy"][slot] += np.einsum("mki,mk->ki", zs, ys)
            self._sums["zz"][slot] += np.einsum("mki,mkj->kij", zs, zs)
            self._sums["phiphi"][slot] += np.einsum("mki,mkj->kij", ps, ps)
            self._sums["phiy"][slot] += np.einsum("mki,mk->ki", ps, ys)
            self._sums["yy"][slot] += np.einsum("mk,mk->k", ys, ys)
            self._sums["sz"][slot] += zs.sum(axis=0)
            self._sums["sp"][slot] += ps.sum(axis=0)
            self._sums["sy"][slot] += ys.sum(axis=0)
            if lagged is not None:
                self._sums["uy"][slot] += np.einsum("mki,mk->ki", lagged[lo:hi], ys)
                self._sums["uphi"][slot] += np.einsum("mki,mkj->kij", lagged[lo:hi], ps)
                self._sums["su"][slot] += lagged[lo:hi].sum(axis=0)
            self._count[slot] += hi - lo
            self._t_last[slot] = stamps[hi - 1]
        if stamps.size:
            self._newest = stamps[-1]

    def _lagged_inputs(self, stamps, inputs) -> np.ndarray:
        """The inputs ``input_lag`` samples before each row (m, N, 3); zero where not yet that many
        consecutive samples; None without inputs."""
        if inputs is None:
            return None
        m, n = stamps.size, self.rotor.n_blades
        lagged = np.zeros((m, n, N_INPUTS))
        if self.input_lag is None:
            if m < 2:
                return lagged
            self.input_lag = max(int(round(INPUT_LAG_S / float(np.median(np.diff(stamps))))), self.delay)
        history = np.concatenate([self._recent_inputs, inputs])
        source = np.arange(m) + self._recent_inputs.shape[0] - self.input_lag
        known = source >= 0
        lagged[known] = history[source[known]]
        self._recent_inputs = history[-self.input_lag:]
        return lagged

    def _live(self) -> np.ndarray:
        """Mask (slots, N) of the blocks inside each blade's window: newest sample within
        ``window_s``, first sample not before the blade's restart."""
        in_window = (self._index >= 0) & (self._t_last > self._newest - self.window_s)
        return in_window[:, None] & (self._t_first[:, None] >= self._start[None, :])

    @property
    def newest_block(self) -> int:
        """Index ``floor(stamp / block_s)`` of the block holding the newest sample (-1: none)."""
        return int(np.floor(self._newest / self.block_s)) if np.isfinite(self._newest) else -1

    @property
    def sample_count(self) -> int:
        """Samples in the window (of the blade with the most, after a restart)."""
        return int((self._count[:, None] * self._live()).sum(axis=0).max(initial=0))

    def block_sums(self) -> BlockSums:
        """The window's blocks in time order, constant-model sums only (see :class:`BlockSums`)."""
        in_window = (self._index >= 0) & (self._t_last > self._newest - self.window_s)
        order = np.flatnonzero(in_window)[np.argsort(self._index[in_window])]
        p = N_PARAMETERS
        sums = {name: _constant_model(name, self._sums[name][order]) for name in self._sums}
        live = self._t_first[order][:, None] >= self._start[None, :]
        return BlockSums(self._index[order] * self.block_s, self._t_last[order], self._count[order], live, sums)

    def _windows(self, with_inputs: bool = False):
        """The live mask (slots, N), the samples per blade (N,) and ``window(mask) -> (sums, counts,
        blocks)``: the augmented block sums over ``mask``, every block's moments shifted to the newest
        sample, centred (:func:`centred`), and the per-block ``zphi``, ``zy`` behind them (zero
        outside ``mask``); ``with_inputs``: the input sums ``uy``, ``uphi`` too."""
        live = self._live()
        counts = (self._count[:, None] * live).sum(axis=0)
        # u(t - c) = T(delta) u(t - b), delta = b - c: block start b, newest sample c
        delta = self._index * self.block_s - (self._newest if np.isfinite(self._newest) else 0.0)
        shifted = {name: _shift_columns(_shift_rows(self._sums[name], delta), delta) for name in ("zphi", "zz", "phiphi")}
        shifted.update({name: _shift_rows(self._sums[name], delta) for name in ("zy", "phiy", "sz", "sp")})
        shifted["yy"], shifted["sy"] = self._sums["yy"], self._sums["sy"]
        if with_inputs:
            shifted["uy"], shifted["su"] = self._sums["uy"], self._sums["su"]
            shifted["uphi"] = _shift_columns(self._sums["uphi"], delta)

        def window(mask):
            w = mask.astype(float)
            blocks = {name: arr * w.reshape(w.shape + (1,) * (arr.ndim - 2)) for name, arr in shifted.items()
                      if name in ("zphi", "zy", "uphi", "uy", "sz", "su")}
            counts = (self._count[:, None] * mask).sum(axis=0)
            sums, blocks = centred({name: np.einsum("sk,sk...->k...", w, arr) for name, arr in shifted.items()},
                                   counts, blocks)
            return sums, counts, blocks

        return live, counts, window

    def _trend(self, live, counts, window):
        """The trend fitted over the newest ``TREND_FRACTION`` of the window (a drift that began
        inside the window bends a line fitted over all of it: the flat part holds the rate down):
        value at the newest sample and its std, rate and its std (``inf`` where a parameter has no
        signal), each (N, 3)."""
        p = N_PARAMETERS
        recent = live & (self._t_first[:, None] >= self._newest - TREND_FRACTION * self.window_s)
        recent_sums, recent_counts, recent_blocks = window(recent)
        trend, trend_cov, _ = iv_posterior(recent_sums, recent_counts, self._trend_prior, recent_blocks)
        trend_std = np.sqrt(np.einsum("kii->ki", trend_cov))
        informative = np.einsum("kii->ki", recent_sums["phiphi"])[:, :p] > 0.0
        # a rate from fewer blocks than the batch-means covariance needs has only the white-error
        # sigma, too small under coloured noise (a 60 s window's first 12 s read a nominal
        # blade's damping rate at 4.6 sigma): no rate yet
        covered = ((self._count[:, None] > 0) & recent).sum(axis=0) >= MIN_SCORE_BLOCKS
        rate_std = np.where(informative & (counts[:, None] > 0) & covered[:, None], trend_std[:, p:], np.inf)
        return trend[:, :p], trend_std[:, :p], trend[:, p:], rate_std

    def _constant_fits(self, sums, blocks, counts, rate=None, rate_std=None):
        """The window's constant-model IV fit (from the augmented sums ``sums``, shifted to the
        newest sample, and their ``blocks``): its mean (N, 3), covariance (N, 3, 3) and residual
        variance (N,). With the rates known (``rate`` (N, 3) 1/s and their ``rate_std``), also the
        deviations at the newest sample: the fit of ``theta(t) = theta_now + rate (t - t_newest)``,
        i.e. the constant model on the targets ``y - phi . rate tau``, so the excitation's
        weighting of the samples is the fit's own; its value and std (N, 3): the fit's std plus
        ``rate_std`` propagated through the (linear) dependence on the rate (the two added, as
        for fully correlated errors: the rates' window holds this one's data), None, None without
        rates. All are one batched solve (the plain fit is the one at rate 0): the systems share
        their instruments and regressors."""
        p = N_PARAMETERS
        zero = np.zeros((1,) + sums["zy"][..., :p].shape)
        # the plain fit, the rate and, per parameter, the rate one std higher: the value's sensitivity to each
        rates = zero if rate is None else np.concatenate(
            [zero, rate[None], rate[None] + np.eye(p)[:, None, :] * rate_std[None]], axis=0)
        cross_z, cross_phi = sums["zphi"][..., :p, p:], sums["phiphi"][..., :p, p:]
        moved = {
            "zy": sums["zy"][..., :p] - np.einsum("kij,bkj->bki", cross_z, rates),
            "phiy": sums["phiy"][..., :p] - np.einsum("kij,bkj->bki", cross_phi, rates),
            "yy": (sums["yy"] - 2.0 * np.einsum("bki,ki->bk", rates, sums["phiy"][..., p:])
                   + np.einsum("bki,kij,bkj->bk", rates, sums["phiphi"][..., p:, p:], rates)),
        }
        moved.update({name: sums[name][..., :p, :p] for name in ("zphi", "zz", "phiphi")})
        moved_blocks = {"zy": blocks["zy"][:, None, ..., :p] - np.einsum("skij,bkj->sbki", blocks["zphi"][..., :p, p:], rates),
                        "zphi": blocks["zphi"][..., :p, :p]}
        theta, cov, noise_var = iv_posterior(moved, counts, np.full(p, self.prior_std), moved_blocks)
        if rate is None:
            return theta[0], cov[0], noise_var[0], None, None
        spread = theta[2:] - theta[1]  # (p, N, p): parameter j's rate error moves every value
        # the rates come from a longer window that holds this one's data: their errors and the
        # fit's are correlated (noise that lifts the newest samples lifts the longer window's slope
        # too), by an amount these sums do not hold; the stds add (Cauchy-Schwarz: the bound for
        # any correlation; as independent, the ideal sensors' z of the deviations had rms 1.15, 1.02
        # without the rates)
        value_std = np.sqrt(np.einsum("kii->ki", cov[1])) + np.sqrt(np.sum(spread**2, axis=0))
        return theta[0], cov[0], noise_var[0], theta[1], value_std

    def residual_blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What the model-adequacy tests (:mod:`grstab.adequacy`) judge, per block of the window in
        time order, at the window's fit of a deviation and its trend (augmented, over the whole
        window): the constant-model instrument scores ``sum z e`` (b, N, 3), the lagged inputs'
        correlation with the residual ``sum u e`` (b, N, 3), the live mask (b, N), and the
        residual's rms relative to that of the stiffness moment ``K_nom phi`` (N,) (tiny: exact data)."""
        live, counts, window = self._windows(with_inputs=True)
        p = N_PARAMETERS
        sums, _, blocks = window(live)
        theta, _, noise_var = iv_posterior(sums, counts, self._trend_prior, blocks)
        order = np.argsort(np.where(self._index >= 0, self._index, np.iinfo(np.int64).max))
        order = order[live[order].any(axis=1)]
        scores = blocks["zy"][..., :p] - np.einsum("skij,kj->ski", blocks["zphi"][..., :p, :], theta)
        cross = blocks["uy"] - np.einsum("skij,kj->ski", blocks["uphi"], theta)
        signal = sums["phiphi"][:, 0, 0] / np.maximum(counts, 1)
        known = np.isfinite(noise_var) & (signal > 0.0)
        relative = np.sqrt(np.where(known, noise_var, 0.0) / np.where(known, signal, 1.0))
        return scores[order], cross[order], live[order], relative

    def rates(self) -> tuple[np.ndarray, np.ndarray]:
        """The trend's rates of ``[dK, dC, dchi]`` per blade and their standard deviations, each
        (N, 3) in 1/s (``inf`` std: not estimated); the ``rate_hint`` a longer window gives
        :meth:`estimate`."""
        live, counts, window = self._windows()
        _, _, rate, rate_std = self._trend(live, counts, window)
        return rate, rate_std

    def estimate(self, rate_hint=None) -> IdentificationResult:
        """The posterior mean and standard deviation over the current window.

        ``rate_hint``: ``(rate, rate_std)``, each (N, 3) in 1/s, the deviations' rates from a
        longer window (:class:`RateTracker`). Where the hint is more precise than this window's own
        trend and consistent with it (within 3 standard deviations of their difference), or has
        disagreed for less than ``bend_hold_s`` (a drift that bends, e.g. one that began inside the
        longer window, keeps the short trend once that has lasted), the deviation is the window
        mean moved by ``rate * lag`` to the newest sample, with variance ``var_mean + lag^2
        rate_std^2``, and the hint is the reported rate. Each call records since when the trend has
        disagreed (calls at the same newest sample agree).
        """
        live, counts, window = self._windows()
        count = int(counts.max(initial=0))
        any_live = live.any(axis=1)
        span = float(self._t_last[any_live].max() - self._t_first[any_live].min()) if count else 0.0
        p = N_PARAMETERS
        sums, _, blocks = window(live)
        trend, trend_std, rate, rate_std = self._trend(live, counts, window)
        finite_rate = np.where(np.isfinite(rate_std), rate, 0.0)
        finite_std = np.where(np.isfinite(rate_std), rate_std, 0.0)
        if rate_hint is None:
            theta, cov, noise_var, _, _ = self._constant_fits(sums, blocks, counts)
        else:
            hint, hint_std = (np.asarray(a, dtype=float) for a in rate_hint)
            precise = np.isfinite(hint_std) & np.isfinite(rate_std) & (hint_std < finite_std)
            disagree = precise & (np.abs(hint - finite_rate) > 3.0 * np.sqrt(hint_std**2 + finite_std**2))
            self._disagree_since = np.where(disagree, np.fmin(self._disagree_since, self._newest), np.nan)
            bent = disagree & (self._newest - self._disagree_since >= self.bend_hold_s)
            use = precise & ~bent
            theta, cov, noise_var, value, value_std = self._constant_fits(
                sums, blocks, counts, np.where(use, hint, 0.0), np.where(use, hint_std, 0.0))
        std = np.sqrt(np.einsum("kii->ki", cov))
        # the window mean lags by (newest - centroid of the data): its bias under the trend
        weight = self._count[:, None] * live
        centroid = (weight * (0.5 * (self._t_first + self._t_last))[:, None]).sum(axis=0) / np.maximum(weight.sum(axis=0), 1)
        lag = np.where(counts > 0, self._newest - centroid, 0.0)[:, None]
        # the squared rate is inflated by its own variance: subtract it (an unbiased bias^2), and
        # ask for a rate of at least 2 sigma, so that nominal data keep the steadier mean
        bias2 = np.maximum(finite_rate**2 - finite_std**2, 0.0) * lag**2
        drifting = (bias2 > trend_std ** 2 - std ** 2) & (np.abs(finite_rate) > 2.0 * finite_std)
        theta = np.where(drifting, trend, theta)
        std = np.where(drifting, trend_std, std)
        if rate_hint is not None:
            theta, std = np.where(use, value, theta), np.where(use, value_std, std)
            finite_rate, rate_std = np.where(use, hint, finite_rate), np.where(use, hint_std, rate_std)
        known = np.isfinite(noise_var)
        return self._result(theta, std, finite_rate, rate_std,
                            np.where(known, np.sqrt(noise_var), np.nan), span, count)

    def _result(self, theta, std, rate, rate_std, residual_std, span, count) -> IdentificationResult:
        nominal = self.rotor
        deviation = np.maximum(theta, -1.0)  # a property cannot go negative
        slope_known = nominal.lag_damping > 0.0
        damping = np.where(slope_known, deviation[:, 1], deviation[:, 2])
        damping_std = np.where(slope_known, std[:, 1], std[:, 2])
        damping_rate = np.where(slope_known, rate[:, 1], rate[:, 2])
        damping_rate_std = np.where(slope_known, rate_std[:, 1], rate_std[:, 2])
        applied = np.where(np.abs(deviation) > self.model_sigma * std, deviation, 0.0)
        # nothing significant: the nominal rotor itself (the same values; validating a rotor is not free)
        identified = nominal.replace(
            lag_stiffness=nominal.lag_stiffness * (1.0 + applied[:, 0]),
            lag_damping=nominal.lag_damping * (1.0 + applied[:, 1]),
            damper_chi_bar=nominal.damper_chi_bar * (1.0 + applied[:, 2]),
        ) if applied.any() else nominal
        return IdentificationResult(
            stiffness_deviation=deviation[:, 0], stiffness_std=std[:, 0],
            damping_deviation=damping, damping_std=damping_std,
            chi_bar_deviation=deviation[:, 2], chi_bar_std=std[:, 2],
            residual_std=residual_std, window_s=float(span), sample_count=int(count), rotor=identified,
            stiffness_rate=rate[:, 0], stiffness_rate_std=rate_std[:, 0],
            damping_rate=damping_rate, damping_rate_std=damping_rate_std,
        )


@dataclass(frozen=True)
class BlockSums:
    """The identification window's blocks in time order (b blocks), for change detection.

    ``start`` (b,) s: block start times (block boundaries); ``end`` (b,) s: newest sample of each;
    ``count`` (b,) samples; ``live`` (b, N): the block is in that blade's window (not before its
    restart); ``sums``: the constant-model IV sums per block and blade, as
    :func:`iv_posterior` takes them with a leading block axis (``zphi`` (b, N, 3, 3), ...), and
    the plain sums ``sz``, ``sp``, ``sy`` for :func:`centred`.
    """

    start: np.ndarray
    end: np.ndarray
    count: np.ndarray
    live: np.ndarray
    sums: dict


def _shift_rows(arr, delta) -> np.ndarray:
    """``T(delta) arr`` per block for augmented sums ``arr`` (slots, N, 2P[, ...]), ``T = [[I, 0],
    [delta I, I]]`` (``delta`` (slots,)): the lower half plus delta times the upper (what the
    product with T's zeros and ones gives, without them)."""
    p = N_PARAMETERS
    out = arr.copy()
    scale = delta.reshape((-1,) + (1,) * (arr.ndim - 1))
    out[:, :, p:] += scale * arr[:, :, :p]
    return out


def _shift_columns(arr, delta) -> np.ndarray:
    """``arr T(delta)^T`` per block (the last axis of ``arr`` (slots, N, ..., 2P) augmented)."""
    p = N_PARAMETERS
    out = arr.copy()
    out[..., p:] += delta.reshape((-1,) + (1,) * (arr.ndim - 1)) * arr[..., :p]
    return out


def _constant_model(name: str, arr) -> np.ndarray:
    """The constant-model part of an augmented sum (its first ``N_PARAMETERS`` regressors/instruments)."""
    p = N_PARAMETERS
    if name in ("zphi", "zz", "phiphi"):
        return arr[..., :p, :p]
    if name == "uphi" or name in ("zy", "phiy", "sz", "sp"):
        return arr[..., :p]
    return arr


def centred(sums: dict, count, blocks: dict | None = None):
    """The moment sums (and per-block ``zphi``, ``zy``, ``uphi``, ``uy``) of the regression with a
    constant in the equation (regressor and instrument 1): each moment about the window's means,
    from the plain sums ``sz``, ``sp``, ``sy``, ``su`` (and the blocks' ``sz``, ``su``); ``count``
    (...) samples. A sensor bias on a lag rate or acceleration or a hub acceleration is a constant
    equation error; with a nonzero-mean instrument it would bias the estimate, and it would
    inflate the block scores. Returns ``(sums, blocks)``."""
    n = np.maximum(np.asarray(count, dtype=float), 1.0)
    mean_z, mean_phi = sums["sz"] / n[..., None], sums["sp"] / n[..., None]
    mean_y = sums["sy"] / n
    out = dict(sums)
    out["zphi"] = sums["zphi"] - sums["sz"][..., :, None] * mean_phi[..., None, :]
    out["zz"] = sums["zz"] - sums["sz"][..., :, None] * mean_z[..., None, :]
    out["phiphi"] = sums["phiphi"] - sums["sp"][..., :, None] * mean_phi[..., None, :]
    out["zy"] = sums["zy"] - sums["sz"] * mean_y[..., None]
    out["phiy"] = sums["phiy"] - sums["sp"] * mean_y[..., None]
    out["yy"] = sums["yy"] - sums["sy"] * mean_y
    if "uy" in sums:
        out["uy"] = sums["uy"] - sums["su"] * mean_y[..., None]
        out["uphi"] = sums["uphi"] - sums["su"][..., :, None] * mean_phi[..., None, :]
    if blocks is None:
        return out, None
    centred_blocks = {"zphi": blocks["zphi"] - blocks["sz"][..., :, None] * mean_phi[None, ..., None, :],
                      "zy": blocks["zy"] - blocks["sz"] * mean_y[None, ..., None]}
    if "uy" in blocks:
        centred_blocks["uy"] = blocks["uy"] - blocks["su"] * mean_y[None, ..., None]
        centred_blocks["uphi"] = blocks["uphi"] - blocks["su"][..., :, None] * mean_phi[None, ..., None, :]
    return out, centred_blocks


def iv_posterior(sums: dict, count, prior_std, blocks: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two-stage least squares with a zero-mean Gaussian prior, batched over leading axes.

    ``sums``: ``zphi, zz, phiphi`` (..., P, P), ``zy, phiy`` (..., P), ``yy`` (...) — the
    instrument/regressor/target moment sums of the window; ``count`` (...) samples in them;
    ``prior_std`` (P,) prior 1-sigma per parameter. Returns the posterior mean (..., P), its
    covariance (..., P, P) and the residual variance (...) (``inf`` where there are no data).
    Columns without signal (``phiphi`` diagonal 0) keep the prior.

    ``blocks``: the window's per-block ``zphi`` (B, ..., P, P) and ``zy`` (B, ..., P) (zero for a
    block outside the window), whose sum is ``sums`` (``zphi``, ``zz``, ``phiphi`` and the blocks'
    ``zphi`` may lack leading batch axes: systems that share them): the estimate's covariance then also holds
    for autocorrelated equation errors (:func:`block_score_covariance`), never below the
    white-error one.
    """
    return _iv_solve(sums, count, prior_std, blocks)[:3]


def noise_inflation(sums: dict, count, prior_std, blocks: dict) -> np.ndarray:
    """How much more variance (...) the window's scores have than white equation errors would give:
    the largest eigenvalue of the block-score covariance (:func:`block_score_covariance`) relative
    to the white one, at least 1 (1 where there are no data). The change detector divides its
    white-error statistic by that of the data before each candidate change."""
    return _iv_solve(sums, count, prior_std, blocks, with_inflation=True)[3]


def _iv_solve(sums, count, prior_std, blocks, with_inflation=False):
    """:func:`iv_posterior` and :func:`noise_inflation` at once."""
    prior_std = np.asarray(prior_std, dtype=float)
    n_par = prior_std.size
    eye = np.eye(n_par)
    count = np.asarray(count)
    informative = np.diagonal(sums["phiphi"], axis1=-2, axis2=-1) > 0.0
    n_informative = informative.sum(axis=-1)
    dof = count - n_informative
    # 2SLS normal equations, A^T S^-1 A and A^T S^-1 b; columns without signal get S = 1 there
    # (a few samples, e.g. a change detector's shortest candidate, leave S rank-deficient: a ridge
    # of 1e-12 of its scale keeps the solve defined without moving a well-determined estimate; a
    # sample whose instruments are still priming has regressors but S = 0: scale 1, the prior)
    scale = np.max(np.diagonal(sums["zz"], axis1=-2, axis2=-1), axis=-1, keepdims=True)[..., None]
    scale = np.where(scale > 0.0, scale, 1.0)
    zz = sums["zz"] + ((~informative)[..., None] + 1e-12 * scale) * eye
    weight = np.swapaxes(np.linalg.solve(zz, sums["zphi"]), -1, -2)  # A^T S^-1 (S symmetric)
    normal = weight @ sums["zphi"]
    rhs = (weight @ sums["zy"][..., None])[..., 0]
    known = dof > 0
    floor = np.maximum(1e-24 * sums["yy"] / np.maximum(count, 1), 1e-300)  # exact (noise-free) data
    prior_precision = eye / prior_std**2
    # at nominal first (white errors; rss = yy at theta = 0)
    noise_var = np.where(known, np.maximum(sums["yy"] / np.maximum(dof, 1), floor), np.inf)
    theta = np.linalg.solve(normal / noise_var[..., None, None] + prior_precision,
                            (rhs / noise_var[..., None])[..., None])[..., 0]
    # then at the estimate: white errors, or with the block scores' covariance
    rss = (sums["yy"] - 2.0 * np.sum(theta * sums["phiy"], axis=-1)
           + (theta[..., None, :] @ sums["phiphi"] @ theta[..., None])[..., 0, 0])
    noise_var = np.where(known, np.maximum(rss / np.maximum(dof, 1), floor), np.inf)
    if blocks is None:
        cov = np.linalg.inv(normal / noise_var[..., None, None] + prior_precision)
        return (cov @ (rhs / noise_var[..., None])[..., None])[..., 0], cov, noise_var, np.ones(rhs.shape[:-1])
    # the normal equations' score weight @ sum z e has covariance weight Omega weight^T (white:
    # noise_var * normal); data precision normal (that)^-1 normal, the prior added
    white = np.where(known[..., None, None], noise_var[..., None, None], 0.0) * normal
    robust = weight @ block_score_covariance(blocks, theta, n_informative) @ np.swapaxes(weight, -1, -2)
    excess = _positive_part(robust - white)
    score_cov = np.where(known[..., None, None], white + excess, eye)
    score_cov = score_cov + (~informative)[..., None] * eye  # zero rows and columns of normal there
    gain = np.where(known[..., None, None], normal @ np.linalg.inv(score_cov), 0.0)
    cov = np.linalg.inv(gain @ normal + prior_precision)
    theta = (cov @ (gain @ rhs[..., None]))[..., 0]
    inflation = np.ones(rhs.shape[:-1])
    if with_inflation:  # largest eigenvalue of white^-1 (white + excess): 1 + that of the excess, whitened
        ridge = 1e-12 * np.max(np.diagonal(white, axis1=-2, axis2=-1), axis=-1, keepdims=True)[..., None] * eye
        white_root = np.linalg.cholesky(np.where(known[..., None, None], white + ridge, eye)
                                        + (~informative)[..., None] * eye)
        whitened = np.linalg.solve(white_root, np.swapaxes(np.linalg.solve(white_root, excess), -1, -2))
        inflation = np.where(known, 1.0 + np.linalg.eigvalsh(whitened)[..., -1], 1.0)
    return theta, cov, noise_var, inflation


def block_score_covariance(blocks: dict, theta, n_parameters) -> np.ndarray:
    """Covariance (..., P, P) of the window's score ``sum z e`` from its blocks (batch means): the
    sum over blocks of ``g g^T``, ``g = zy_b - zphi_b theta`` each block's score at ``theta``
    (..., P), times ``B / (B - n_parameters)`` for the parameters fitted on the same data (B: the
    blocks with data; 0 with fewer than ``MIN_SCORE_BLOCKS``). Holds for equation errors correlated over much less than a block (the
    scores of different blocks then independent), whatever their spectrum."""
    zphi = blocks["zphi"]  # its batch axes may be fewer (systems sharing their regressors): broadcast
    zphi = zphi.reshape(zphi.shape[:1] + (1,) * (theta.ndim + 2 - zphi.ndim) + zphi.shape[1:])
    score = blocks["zy"] - (zphi @ theta[..., None])[..., 0]
    used = (score != 0.0).any(axis=-1).sum(axis=0)
    # too few blocks (a window just restarted at a change) cannot estimate it: 0, the white one then
    correction = np.where(used >= MIN_SCORE_BLOCKS, used / np.maximum(used - n_parameters, 1), 0.0)
    flat = score.reshape(score.shape[0], -1, score.shape[-1])  # (B, M, P): the sum over blocks as one product
    outer = (flat.transpose(1, 2, 0) @ flat.transpose(1, 0, 2)).reshape(score.shape[1:] + score.shape[-1:])
    return correction[..., None, None] * outer


def _positive_part(matrix) -> np.ndarray:
    """The positive semidefinite part of symmetric matrices (..., P, P) (negative eigenvalues cut to 0)."""
    values, vectors = np.linalg.eigh(0.5 * (matrix + np.swapaxes(matrix, -1, -2)))
    return (vectors * np.maximum(values, 0.0)[..., None, :]) @ np.swapaxes(vectors, -1, -2)
