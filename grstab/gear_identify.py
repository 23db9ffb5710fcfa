"""Online identification of the landing gear (hub stiffness and damping per axis) and an order test
for an unmodelled airframe mode, from the hub rows of the rotor model.

**The hub rows.** The two hub equations of :func:`grstab.model.ltp_matrices` (x and y) are linear
in the gear once the measured motion ``q, q', q'', psi, Omega, Omega'`` is given::

    M_i r_i'' + (blade terms in phi, phi', phi'') + C_i r_i' + K_i r_i = F_i        (i = x, y)

With ``K_i = (1 + dK_i) K_i_nom``, ``C_i = (1 + dC_i) C_i_nom`` each sample gives, per axis, one
linear equation in ``theta_i = [dK_i, dC_i]``::

    [K_i_nom r_i,  C_i_nom r_i'] . theta_i  =  -e_i(nominal) + F_i

``e_i(nominal)`` is the hub row's residual at the nominal rotor (:class:`HubEquations`). Unlike
the blade rows, the hub rows hold the **unmeasured hub force** ``F`` (ground reaction, wind,
rotor aerodynamics; the simulator's random excitation): it is the equation error, it is large
(the force is what moves the hub) and it is coloured (the simulator's is a 20 Hz low-pass).
Ordinary least squares would be biased twice: by the sensor noise in the regressors (errors in
variables) and because the hub motion is the force's response, so ``r_i`` and ``F_i`` are
correlated. Both go with **instrumental variables** whose delay is longer than the force's
correlation time: the regressors ``delay_s`` (0.1 s) earlier, uncorrelated with the force now when
the force decorrelates within the delay (a 4th-order 20 Hz Butterworth: 1e-2 at 0.1 s), while the
lightly damped hub motion is still correlated with itself. A force that stays correlated for longer
(a periodic one, e.g. at the rotor's N/rev) biases the estimate: this identifier cannot tell it
from the gear.

- The equation error is a coloured force, not white noise, so the covariance is the
  **cluster-robust** (sandwich) one with the blocks as clusters: ``V = A^-1 (sum_b g_b g_b^T)
  A^-T`` with ``A = sum z phi^T`` and each block's score ``g_b = sum_b z (y - phi theta)``; a block
  (0.5 s) is much longer than the force's correlation time, so the blocks' scores are nearly
  independent whatever the force's spectrum. (The white-error covariance of
  :func:`grstab.identify.iv_posterior` read the stiffness sigma 1.5 times too small at 100 Hz and
  4 times at 1 kHz.) Combined with a zero-mean Gaussian prior of width ``prior_std`` as a Gaussian
  measurement: precision ``A^T S^-1 A + I / prior_std^2``, ``S = sum_b g_b g_b^T``.
- The hub motion is band-limited (a few Hz), so the rows are **decimated** to ``decimation_hz``
  (100 Hz, every k-th sample: no filter) on the per-sample path: the estimate lost nothing against
  1 kHz rows (same robust sigma), at a tenth of the cost.
- Window: a ring of per-block sums (``A``, ``z y``, count per block of ``block_s`` s), so old
  data leave exactly; ``window_s`` (60 s by default: the gear changes slowly, and the damping
  needs the baseline: ±10-20 % on it, ±1-2 % on the stiffness from 40 s of the default excitation).
- Samples without a measured hub displacement, hub velocity, hub acceleration, lag angle, lag rate
  or lag acceleration (absent channels, NaN) are not used: the hub rows need them all
  (:attr:`GearIdentifier.paused`).

**The order test** (:meth:`GearIdentifier.test_mode`). An airframe mode coupled to the hub along
``d = (cos a, sin a)`` (:class:`grstab.model.AirframeMode`) adds to the hub rows the force
``-d m z''`` with ``m z'' = k (d.r - z) + c (d.r' - z')``, i.e. ``z'' = G(s) u''`` with
``u = d . r`` and ``G(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)``, ``w = 2 pi f``: a second-order
filtered response to the hub acceleration along ``d``. The two models of the stacked hub rows are

    H0:  y = Phi beta                              (beta = [dK_x, dC_x, dK_y, dC_y] scaled)
    H1:  y = Phi beta + d m (G(s; f, zeta) d . r'')

both fitted by GMM on the decimated buffer of the window's newest continuous stretch, with the
instruments ``Z`` = the hub displacements and velocities ``delay_s``, ``1.5 delay_s`` and ``2 delay_s``
earlier, and the displacements through a bank of 10 band-passes from 1.5 to 11 Hz, ``delay_s``
earlier (32 instruments, 64 moments ``sum Z (x) e``; the band-passes give the test its power at a
sharp mode: at 300 kg the statistic below rose from 28 to 41 with them), and one weight
``W = S^-1`` for both (the robust covariance of the moments at the H0 fit, clusters of
``TEST_BLOCK_S``). For fixed ``(a, f, zeta)`` H1 is linear in
``(beta, m)``: its criterion ``J1`` is concentrated in closed form, minimised over a grid (12
directions in [0, pi), 40 frequencies from ``MODE_BAND_HZ``, 4 damping ratios) and refined
(Nelder-Mead). The statistic is the GMM distance ``D = J0 - min J1`` over the grid: at one grid
point (``a, f, zeta`` fixed) it is chi-square(1) under H0 (one more parameter, ``m``); over the grid
of :data:`GRID_POINTS` such tests the false-detection probability is at most ``false_rate`` when
each is held to ``false_rate / GRID_POINTS`` (Bonferroni: a mode is found when ``D`` exceeds the
chi-square(1) quantile there, 29.6 at the default 1e-4), the mass is positive and the frequency is
inside the band, not at its edge. (The chi-square(4) of the four extra parameters ``m, a, f, zeta``
is not the null distribution: ``a, f, zeta`` are not identified under H0, and on model data the
grid's largest ``D`` reached 14-20 on 30 s, 5-17 on 60 s, where chi-square(4) puts its 1e-3 quantile
at 18.5.) The refinement moves the estimate, not the decision. The mode's parameters and the gear refitted with it come with the GMM
covariance ``(Gamma^T W Gamma)^-1`` (``Gamma`` the moments' Jacobian, numerical in ``a, f, zeta``).

What it cannot see: a mode whose force on the hub is small against the unmeasured force's share of
the residual (a light mode, or one far from the hub motion's band), a mode that moves the hub
vertically or in pitch without horizontal hub motion, more than one extra mode (the test asks for one;
a second one biases the first), and a mode outside :data:`MODE_BAND_HZ`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal, stats

from .model import Airframe, AirframeMode, Rotor, ltp_matrices

MODE_BAND_HZ = (1.0, 15.0)  # frequencies the order test searches, Hz
MODE_DAMPING_GRID = (0.02, 0.05, 0.12, 0.3)
MODE_DIRECTIONS = 12  # directions in [0, pi) on the grid
MODE_FREQUENCIES = 40
MODE_SETTLE_S = 3.0  # the mode filter's start-up, left out of the moments (a 1.5 Hz, zeta 0.05 mode: 2 time constants)
INSTRUMENT_DELAYS = (1.0, 1.5, 2.0)  # the order test's instruments, in units of delay_s
INSTRUMENT_BANK_HZ = tuple(np.geomspace(1.5, 11.0, 10))  # band-passed delayed hub displacements, Hz
INSTRUMENT_BANK_DAMPING = 0.1  # of each band-pass (its half-power width is 20 % of its frequency)
TEST_BLOCK_S = 0.1  # clusters of the order test's moment covariance (the force's correlation is 1e-2 at 0.1 s)
GRID_POINTS = MODE_DIRECTIONS * MODE_FREQUENCIES * len(MODE_DAMPING_GRID)  # the Bonferroni count of the test
MIN_BLOCKS = 8  # blocks of data before the robust covariance means anything (P = 2 per axis)


@dataclass(frozen=True)
class GearResult:
    """Identified gear: per axis ``[x, y]`` relative deviations from the nominal rotor's
    ``hub_stiffness`` / ``hub_damping`` and their 1-sigma (dimensionless, (2,) each).
    ``rotor``: the nominal rotor with each deviation beyond ``model_sigma`` standard deviations
    applied (the margin's model); ``window_s`` (s) the data span, ``sample_count`` the decimated
    rows in the window (0: nothing identified, the prior)."""

    stiffness_deviation: np.ndarray
    stiffness_std: np.ndarray
    damping_deviation: np.ndarray
    damping_std: np.ndarray
    window_s: float
    sample_count: int
    rotor: Rotor


@dataclass(frozen=True)
class ModeFit:
    """The order test's outcome. ``statistic`` ``D = J0 - J1`` against ``threshold``; ``found``:
    H1 chosen. The mode's parameters (those of :class:`grstab.model.AirframeMode`: Hz, -, kg, rad)
    and their 1-sigma, and the gear fitted jointly with it (``stiffness_deviation``,
    ``damping_deviation`` (2,) each, their std), are those of the best H1 fit, NaN when no test ran
    (``reason`` says why: too little continuous data)."""

    found: bool
    statistic: float
    threshold: float
    frequency_hz: float = math.nan
    frequency_std: float = math.nan
    damping_ratio: float = math.nan
    damping_ratio_std: float = math.nan
    mass: float = math.nan
    mass_std: float = math.nan
    direction: float = math.nan
    direction_std: float = math.nan
    stiffness_deviation: np.ndarray = None
    stiffness_std: np.ndarray = None
    damping_deviation: np.ndarray = None
    damping_std: np.ndarray = None
    window_s: float = 0.0
    reason: str = ""
    hub_stiffness: np.ndarray = None  # the nominal gear the deviations are relative to, N/m (2,)
    hub_damping: np.ndarray = None  # N s/m (2,)
    model_sigma: float = math.inf  # significance a deviation needs to enter the coupled model

    def mode(self) -> AirframeMode:
        """The found mode as the coupled model takes it."""
        if not self.found:
            raise ValueError("no airframe mode was found")
        return AirframeMode(self.frequency_hz, max(self.damping_ratio, 0.0), self.mass, self.direction)

    def coupled(self, rotor: Rotor) -> tuple[Rotor, Airframe]:
        """``rotor`` with the gear fitted jointly with the found mode (each deviation beyond
        ``model_sigma`` standard deviations; the nominal gear elsewhere) and the airframe of that
        mode: the model the margin is computed on."""
        gear = []
        for nominal, deviation, std in ((self.hub_stiffness, self.stiffness_deviation, self.stiffness_std),
                                        (self.hub_damping, self.damping_deviation, self.damping_std)):
            significant = np.abs(deviation) > self.model_sigma * std
            gear.append(nominal * (1.0 + np.where(significant, np.maximum(deviation, -1.0), 0.0)))
        return rotor.replace(hub_stiffness=gear[0], hub_damping=gear[1]), Airframe(modes=(self.mode(),))


class HubEquations:
    """The hub rows of ``rotor`` as regressions in ``[dK_i, dC_i]`` per axis."""

    def __init__(self, rotor: Rotor):
        self.rotor = rotor

    def regression(self, psi, omega, q, qd, qdd, omega_rate):
        """Regressors ``phi`` (m, 2, 2) in N (axis i: ``[K_i_nom r_i, C_i_nom r_i']``) and targets
        ``y`` (m, 2) in N (``-e_i(nominal)``), such that ``phi[:, i] . theta_i = y[:, i] + F_i``
        for the rotor whose gear is ``(1 + theta)`` times the nominal one. Inputs as in
        :meth:`grstab.identify.BladeEquations.regression` (m, rad, rad/s, rad/s^2)."""
        rotor = self.rotor
        mass, damping, stiffness = ltp_matrices(rotor, psi, np.asarray(omega)[:, None],
                                                np.asarray(omega_rate)[:, None])
        residual = (np.einsum("mij,mj->mi", mass[:, :2], qdd) + np.einsum("mij,mj->mi", damping[:, :2], qd)
                    + np.einsum("mij,mj->mi", stiffness[:, :2], q))
        phi = np.stack([rotor.hub_stiffness * q[:, :2], rotor.hub_damping * qd[:, :2]], axis=-1)
        return phi, -residual


def robust_iv(zphi, zy, prior_std: float):
    """Just-identified IV with a block-robust covariance and a zero-mean prior, batched over a
    leading axis ``k`` (the axes x, y): ``zphi`` (b, k, P, P) and ``zy`` (b, k, P), the blocks'
    instrument sums. Returns the posterior mean (k, P) and covariance (k, P, P); the prior where
    fewer than :data:`MIN_BLOCKS` blocks hold data."""
    b, k, p = zy.shape
    eye = np.eye(p)
    prior_precision = eye / prior_std**2
    theta, cov = np.zeros((k, p)), np.broadcast_to(prior_std**2 * eye, (k, p, p)).copy()
    used = np.any(zy != 0.0, axis=-1).sum(axis=0)  # blocks with data, per axis
    a, rhs = zphi.sum(axis=0), zy.sum(axis=0)
    for axis in np.flatnonzero(used >= MIN_BLOCKS):
        estimate = np.zeros(p)
        for _ in range(2):  # the scores at nominal first, then at the estimate
            scores = zy[:, axis] - zphi[:, axis] @ estimate  # (b, P)
            spread = scores.T @ scores + 1e-12 * np.trace(scores.T @ scores) * eye
            weight = a[axis].T @ np.linalg.inv(spread)
            precision = weight @ a[axis] + prior_precision
            cov[axis] = np.linalg.inv(precision)
            estimate = cov[axis] @ (weight @ rhs[axis])
        theta[axis] = estimate
    return theta, cov


class GearIdentifier:
    """Sliding-window identification of the gear and the order test (see the module docstring).

    ``rotor``: the monitor's nominal rotor; ``window_s`` (s) of data time; ``prior_std`` the prior
    1-sigma of each relative deviation; ``delay_s`` (s) the instruments' delay; ``decimation_hz``
    the rate of the hub rows (Hz; the input's rate divided by an integer); ``block_s`` (s) the
    blocks of the window (clusters of the robust covariance); ``model_sigma``: significance a
    deviation needs to enter :attr:`GearResult.rotor`; ``sample_rate_hz`` the input's rate.
    """

    def __init__(self, rotor: Rotor, sample_rate_hz: float, window_s: float = 60.0, prior_std: float = 1.0,
                 delay_s: float = 0.1, decimation_hz: float = 100.0, block_s: float = 0.5, model_sigma: float = 4.0):
        if not window_s >= 4.0 * block_s:
            raise ValueError(f"window_s: must be at least {4.0 * block_s:g} s (4 blocks), got {window_s}")
        self.rotor = rotor
        self.equations = HubEquations(rotor)
        self.window_s, self.prior_std, self.block_s = float(window_s), float(prior_std), float(block_s)
        self.model_sigma = float(model_sigma)
        self.decimation = max(int(round(sample_rate_hz / decimation_hz)), 1)
        self.rate_hz = sample_rate_hz / self.decimation
        self.delay = max(int(round(delay_s * self.rate_hz)), 1)  # in decimated rows
        slots = int(math.ceil(self.window_s / self.block_s)) + 2
        self._zphi = np.zeros((slots, 2, 2, 2))
        self._zy = np.zeros((slots, 2, 2))
        self._count = np.zeros(slots, dtype=np.int64)
        self._index = np.full(slots, -1, dtype=np.int64)
        self._t_first, self._t_last = np.zeros(slots), np.zeros(slots)
        # the decimated rows of the window, for the order test: stamp, segment, y (2), phi (2, 2), r'' (2)
        rows = int(math.ceil(self.window_s * self.rate_hz)) + 1
        self._buffer = np.full((rows, 10), np.nan)
        self._written = 0
        self._segment = 0
        self.paused = ""
        self.reset()

    def reset(self) -> None:
        """Forget all data (start, time reset, identification reset)."""
        self._index[:] = -1
        self._count[:] = 0
        self._newest = -math.inf
        self._written = 0
        self._buffer[:] = np.nan
        self._phase = 0
        self.break_continuity()

    def break_continuity(self) -> None:
        """The next sample does not follow the last one (a gap): restart the instruments."""
        self._recent = np.zeros((0, 2, 2))
        self._segment += 1

    def update(self, chunk) -> None:
        """Add a gap-free chunk of accepted samples (a :class:`grstab.ingest.SampleBatch` with
        ``omega_rate``): every ``decimation``-th becomes a row."""
        m = len(chunk)
        keep = (self._phase + np.arange(m)) % self.decimation == 0
        self._phase = int((self._phase + m) % self.decimation)
        if not keep.any():
            return
        take = chunk.take(keep)
        measured = np.isfinite(take.q).all(axis=1) & np.isfinite(take.qd).all(axis=1) & np.isfinite(take.qdd).all(axis=1)
        if not measured.all():
            self.paused = "needs every hub and lag channel measured (displacement, rate, acceleration)"
            self.break_continuity()
            if not measured.any():
                return
            take = take.take(slice(int(np.flatnonzero(~measured)[-1]) + 1, None))  # after the last unmeasured row
            if len(take) == 0:
                return
        else:
            self.paused = ""
        phi, y = self.equations.regression(take.azimuth, take.omega, take.q, take.qd, take.qdd, take.omega_rate)
        self._remember(take.stamps, y, phi, take.qdd[:, :2])
        history = np.concatenate([self._recent, phi])
        self._recent = history[-self.delay:]
        primed = history.shape[0] - phi.shape[0]
        first = max(self.delay - primed, 0)
        z = history[first + primed - self.delay: history.shape[0] - self.delay]
        phi, y, stamps = phi[first:], y[first:], take.stamps[first:]
        if stamps.size == 0:
            return
        index = np.floor(stamps / self.block_s).astype(np.int64)
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
        for lo, hi in zip(starts, np.r_[starts[1:], stamps.size]):
            slot = int(index[lo] % self._index.shape[0])
            if self._index[slot] != index[lo]:
                self._index[slot] = index[lo]
                self._zphi[slot] = self._zy[slot] = 0.0
                self._count[slot] = 0
                self._t_first[slot] = stamps[lo]
            self._zphi[slot] += np.einsum("mki,mkj->kij", z[lo:hi], phi[lo:hi])
            self._zy[slot] += np.einsum("mki,mk->ki", z[lo:hi], y[lo:hi])
            self._count[slot] += hi - lo
            self._t_last[slot] = stamps[hi - 1]
        self._newest = float(stamps[-1])

    def _remember(self, stamps, y, phi, hub_acceleration) -> None:
        rows = np.column_stack([stamps, np.full(stamps.size, float(self._segment)), y, phi.reshape(-1, 4),
                                hub_acceleration])
        size = self._buffer.shape[0]
        where = (self._written + np.arange(rows.shape[0])) % size
        self._buffer[where[-size:]] = rows[-size:]
        self._written += rows.shape[0]

    def _live(self) -> np.ndarray:
        return (self._index >= 0) & (self._t_last > self._newest - self.window_s)

    @property
    def newest_block(self) -> int:
        """Index ``floor(stamp / block_s)`` of the block holding the newest row (-1: none)."""
        return int(math.floor(self._newest / self.block_s)) if math.isfinite(self._newest) else -1

    def estimate(self) -> GearResult:
        """The posterior mean and 1-sigma of the gear deviations over the window."""
        live = self._live()
        theta, cov = robust_iv(self._zphi[live], self._zy[live], self.prior_std)
        std = np.sqrt(np.einsum("kii->ki", cov))
        count = int(self._count[live].sum())
        span = float(self._t_last[live].max() - self._t_first[live].min()) if count else 0.0
        return self._result(theta[:, 0], std[:, 0], theta[:, 1], std[:, 1], span, count)

    def _result(self, dk, dk_std, dc, dc_std, span, count) -> GearResult:
        dk, dc = np.maximum(dk, -1.0), np.maximum(dc, -1.0)  # a gear cannot go negative
        nominal = self.rotor
        applied_k = np.where(np.abs(dk) > self.model_sigma * dk_std, dk, 0.0)
        applied_c = np.where(np.abs(dc) > self.model_sigma * dc_std, dc, 0.0)
        rotor = nominal.replace(hub_stiffness=nominal.hub_stiffness * (1.0 + applied_k),
                                hub_damping=nominal.hub_damping * (1.0 + applied_c))
        return GearResult(dk, dk_std, dc, dc_std, span, count, rotor)

    # -- the order test ---------------------------------------------------------------------

    def _stretch(self) -> np.ndarray | None:
        """The buffer's rows of the newest continuous segment inside the window, in time order."""
        size = self._buffer.shape[0]
        count = min(self._written, size)
        if count == 0:
            return None
        order = (self._written - count + np.arange(count)) % size
        rows = self._buffer[order]
        rows = rows[(rows[:, 1] == rows[-1, 1]) & (rows[:, 0] > rows[-1, 0] - self.window_s)]
        return rows

    def mode_test_input(self, false_rate: float = 1e-4, min_s: float = 20.0) -> "ModeTestInput":
        """What the order test needs (a copy of the newest continuous stretch of the window:
        picklable, for the margin worker); ``false_rate``: the test's false-detection probability
        on data without a mode (Bonferroni over the grid); ``min_s`` (s): the least continuous
        data it runs on."""
        rows = self._stretch()
        return ModeTestInput(np.zeros((0, 10)) if rows is None else rows, self.rate_hz, self.delay, float(false_rate),
                             float(min_s), self.rotor.hub_stiffness.copy(), self.rotor.hub_damping.copy(),
                             self.model_sigma)


@dataclass(frozen=True)
class ModeTestInput:
    """One order test's data and settings (:meth:`GearIdentifier.mode_test_input`): the decimated
    rows (n, 10), their rate (Hz), the instrument delay (rows), the false-detection rate, the
    least span (s), the nominal gear (N/m, N s/m, (2,) each) the deviations are relative to, and
    the significance a deviation needs to enter the model (:meth:`ModeFit.coupled`)."""

    rows: np.ndarray
    rate_hz: float
    delay: int
    false_rate: float
    min_s: float
    hub_stiffness: np.ndarray
    hub_damping: np.ndarray
    model_sigma: float

    def run(self) -> ModeFit:
        """The order test (see the module docstring)."""
        threshold = float(stats.chi2.isf(self.false_rate / GRID_POINTS, 1))
        span = float(self.rows[-1, 0] - self.rows[0, 0]) if self.rows.shape[0] else 0.0
        if span < self.min_s + MODE_SETTLE_S:
            return ModeFit(False, math.nan, threshold, window_s=span,
                           reason=f"needs {self.min_s + MODE_SETTLE_S:g} s of continuous data, has {span:.1f} s")
        fit = ModeTest(self.rows, self.rate_hz, self.delay).run(threshold, span)
        return dataclasses.replace(fit, hub_stiffness=self.hub_stiffness, hub_damping=self.hub_damping,
                                   model_sigma=self.model_sigma)


class ModeTest:
    """The order test's GMM fits on one continuous stretch of decimated rows (see the module
    docstring): ``rows`` (n, 10) as :class:`GearIdentifier` buffers them."""

    def __init__(self, rows: np.ndarray, rate_hz: float, delay: int):
        self.rate_hz = rate_hz
        lags = [int(round(f * delay)) for f in INSTRUMENT_DELAYS]
        start = max(max(lags), int(round(MODE_SETTLE_S * rate_hz)))
        self.start = start
        y, phi, self.acceleration = rows[:, 2:4], rows[:, 4:8].reshape(-1, 2, 2), rows[:, 8:10]
        n = rows.shape[0] - start
        # instruments (n, 24): the gear regressors (hub displacement and velocity, in N) at each
        # delay, and the displacement regressors through a bank of band-passes, delayed
        columns = [phi[start - lag:start - lag + n].reshape(n, 4) for lag in lags]
        for frequency in INSTRUMENT_BANK_HZ:
            b, a = _band_pass(frequency, INSTRUMENT_BANK_DAMPING, rate_hz)
            columns.append(signal.lfilter(b, a, phi[:, :, 0], axis=0)[start - lags[0]:start - lags[0] + n])
        self.z = np.concatenate(columns, axis=1)
        self.y = y[start:]
        # stacked regressors of H0: row x [Kx x, Cx x', 0, 0], row y [0, 0, Ky y, Cy y']
        gear = np.zeros((n, 2, 4))
        gear[:, 0, :2], gear[:, 1, 2:] = phi[start:, 0], phi[start:, 1]
        self.blocks = np.floor((rows[start:, 0] - rows[start, 0]) / TEST_BLOCK_S).astype(int)
        self.h = np.einsum("nl,nk->lk", self.z, self.y).reshape(-1)  # (48,) sum Z (x) y
        self.h_gear = np.einsum("nl,nkp->lkp", self.z, gear).reshape(-1, 4)
        beta0, _ = self._gmm(self.h_gear, np.eye(self.h.size))  # first step: identity weight
        residual = self.y - np.einsum("nkp,p->nk", gear, beta0)
        self.weight = np.linalg.inv(self._moment_spread(residual))
        self.beta0, self.j0 = self._gmm(self.h_gear, self.weight)

    def _moment_spread(self, residual) -> np.ndarray:
        """``S = sum_b g_b g_b^T`` of the moments per block (the clusters)."""
        per_row = np.einsum("nl,nk->nlk", self.z, residual).reshape(residual.shape[0], -1)
        per_block = np.zeros((self.blocks.max() + 1, per_row.shape[1]))
        np.add.at(per_block, self.blocks, per_row)
        spread = per_block.T @ per_block
        return spread + 1e-12 * np.trace(spread) / spread.shape[0] * np.eye(spread.shape[0])

    def _gmm(self, columns, weight):
        """Linear GMM of ``h ~ columns theta`` with ``weight``: ``theta`` and ``J``."""
        normal = columns.T @ weight @ columns
        theta = np.linalg.solve(normal, columns.T @ weight @ self.h)
        misfit = self.h - columns @ theta
        return theta, float(misfit @ weight @ misfit)

    def _mode_filtered(self, frequency_hz, damping_ratio) -> np.ndarray:
        """``G(s) r''`` per axis (n, 2): the mode's acceleration per unit hub acceleration along x, y."""
        b, a = _second_order(frequency_hz, damping_ratio, self.rate_hz, [2.0 * damping_ratio, 1.0])
        return signal.lfilter(b, a, self.acceleration, axis=0)[self.start:]

    def _columns(self, direction, frequency_hz, damping_ratio) -> np.ndarray:
        """H1's moment columns (24, 5): the gear's and the mode's ``d m G d.r''``."""
        d = np.array([math.cos(direction), math.sin(direction)])
        along = self._mode_filtered(frequency_hz, damping_ratio) @ d  # (n,)
        mode = np.einsum("nl,n,k->lk", self.z, along, d).reshape(-1, 1)
        return np.concatenate([self.h_gear, mode], axis=1)

    def _criterion(self, parameters) -> float:
        direction, log_f, zeta = parameters
        if not (0.0 <= zeta <= 1.0 and MODE_BAND_HZ[0] <= math.exp(log_f) <= MODE_BAND_HZ[1]):
            return math.inf
        return self._gmm(self._columns(direction, math.exp(log_f), zeta), self.weight)[1]

    def run(self, threshold: float, span: float) -> ModeFit:
        fs_grid = np.geomspace(*MODE_BAND_HZ, MODE_FREQUENCIES)
        directions = np.arange(MODE_DIRECTIONS) * math.pi / MODE_DIRECTIONS
        best, best_j = None, math.inf
        for f in fs_grid:
            for zeta in MODE_DAMPING_GRID:
                filtered = self._mode_filtered(f, zeta)  # (n, 2)
                zf = np.einsum("nl,ni->li", self.z, filtered)  # (12, 2): sum Z G r''_i
                for a in directions:
                    d = np.array([math.cos(a), math.sin(a)])
                    mode = np.outer(zf @ d, d).reshape(-1, 1)
                    j = self._gmm(np.concatenate([self.h_gear, mode], axis=1), self.weight)[1]
                    if j < best_j:
                        best, best_j = (a, math.log(f), zeta), j
        refined = optimize.minimize(self._criterion, np.array(best), method="Nelder-Mead",
                                    options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 400})
        direction, log_f, zeta = refined.x if refined.fun <= best_j else best
        frequency = math.exp(log_f)
        columns = self._columns(direction, frequency, zeta)
        theta, _ = self._gmm(columns, self.weight)
        statistic = self.j0 - best_j  # the decision is the grid's (the Bonferroni bound holds for it)
        cov = self._covariance(np.array([direction, frequency, zeta]), theta)
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        edge = not (fs_grid[1] <= frequency <= fs_grid[-2])
        found = bool(statistic > threshold and theta[4] > 0.0 and not edge)
        reason = "" if found else (
            f"D = {statistic:.3g} <= {threshold:.3g}" if statistic <= threshold else
            f"the best fit's mass {theta[4]:.3g} kg is not positive" if theta[4] <= 0.0 else
            f"the best fit's frequency {frequency:.3g} Hz is at the edge of the band {MODE_BAND_HZ} Hz")
        return ModeFit(found, statistic, threshold, frequency, std[6], zeta, std[7], theta[4], std[4],
                       float(np.mod(direction, math.pi)), std[5],
                       theta[[0, 2]], std[[0, 2]], theta[[1, 3]], std[[1, 3]], span, reason)

    def _covariance(self, nonlinear, theta) -> np.ndarray:
        """GMM covariance ``(Gamma^T W Gamma)^-1`` of ``[beta (4), m, a, f, zeta]``."""
        fitted = self._columns(*nonlinear)
        jac = [fitted]  # d (columns theta) / d theta, then / d [a, f, zeta] (numerical)
        for i, step in enumerate((1e-4, 1e-4 * nonlinear[1], 1e-4)):
            moved = nonlinear.copy()
            moved[i] += step
            jac.append(((self._columns(*moved) - fitted) @ theta / step)[:, None])
        gamma = np.concatenate(jac, axis=1)
        return np.linalg.pinv(gamma.T @ self.weight @ gamma)


def _second_order(frequency_hz: float, damping_ratio: float, rate_hz: float, numerator):
    """Bilinear discretisation (prewarped at ``frequency_hz``) of ``(n1 w s + n0 w^2) / (s^2 + 2
    zeta w s + w^2)``, ``numerator = [n1, n0]``: ``(b, a)`` for :func:`scipy.signal.lfilter`."""
    w = 2.0 * rate_hz * math.tan(math.pi * frequency_hz / rate_hz)
    return signal.bilinear([numerator[0] * w, numerator[1] * w * w], [1.0, 2.0 * damping_ratio * w, w * w], rate_hz)


def _band_pass(frequency_hz: float, damping_ratio: float, rate_hz: float):
    """The band-pass ``2 zeta w s / (s^2 + 2 zeta w s + w^2)`` (1 at ``frequency_hz``)."""
    return _second_order(frequency_hz, damping_ratio, rate_hz, [2.0 * damping_ratio, 0.0])
