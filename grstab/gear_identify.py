"""Online identification of the landing gear (the hub's symmetric stiffness and damping matrices,
reported along their principal axes), an order test for an unmodelled airframe mode and a
goodness-of-fit test of the hub model, from the hub rows of the rotor model.

**The hub rows.** The two hub equations of :func:`grstab.model.ltp_matrices` (x and y) are linear
in the gear once the measured motion ``q, q', q'', psi, Omega, Omega'`` is given::

    M r'' + (blade terms in phi, phi', phi'') + C r' + K r = F        (r = [x, y])

with the gear's symmetric 2x2 matrices ``K``, ``C`` (gear axes need not be along x/y): each sample
gives two linear equations in ``theta = [dK_xx, dK_xy, dK_yy, dC_xx, dC_xy, dC_yy]``
(:func:`gear_regressors`)::

    (K - K_nom) r + (C - C_nom) r'  =  phi theta  =  -e(nominal) + F

``e(nominal)`` is the hub rows' residual at the nominal rotor (:class:`HubEquations`). Unlike
the blade rows, the hub rows hold the **unmeasured hub force** ``F`` (ground reaction, wind,
rotor aerodynamics; the simulator's random excitation): it is the equation error, it is large
(the force is what moves the hub) and it is coloured (the simulator's is a 20 Hz low-pass).
Ordinary least squares would be biased twice: by the sensor noise in the regressors (errors in
variables) and because the hub motion is the force's response, so ``r`` and ``F`` are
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

    H0:  y = Phi beta                              (beta = theta, the gear matrices)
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
at 18.5.) Once a mode is found, later tests also **confirm** it where the earlier tests' pool puts it: when
the grid's best fit is not found (``D`` short, the band's edge, a negative mass, a misfit), ``D`` at that one point (fixed by earlier data: chi-square(1), 15.1 at
1e-4) decides, and the fit is refined from there (sanches2013's 3 Hz mode on 60 s stretches: the
grid's ``D`` hovers about its 29.6, and a missed test had put the margin back on the gear alone).
The refinement moves the estimate, not the decision; a refinement that ends at
:data:`MODE_DAMPING_FLOOR` is not taken (noise in the moments drives a sharp mode's damping
there), the grid's best point is.

**The goodness of fit.** The same fit gives Hansen's J test: ``J`` of the chosen model (H0, or H1
with the found mode) with the weight re-estimated at its own residual is chi-square(64 - 6), or
chi-square(64 - 7 - 3), when the model holds; the hub model ``fits`` below the quantile at
``false_rate``. A mode that leaves the model misfitting is not found; a hub model that does not
fit is not used (:meth:`ModeFit.hub_model`: the nominal gear). The mode's parameters and the gear refitted with it come with the GMM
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
MODE_DAMPING_FLOOR = 0.01  # the refinement's least damping ratio: a mode refined down to it is at the edge
MODE_DIRECTIONS = 12  # directions in [0, pi) on the grid
MODE_FREQUENCIES = 40
MODE_SETTLE_S = 3.0  # the mode filter's start-up, left out of the moments (a 1.5 Hz, zeta 0.05 mode: 2 time constants)
INSTRUMENT_DELAYS = (1.0, 1.5, 2.0)  # the order test's instruments, in units of delay_s
INSTRUMENT_BANK_HZ = tuple(np.geomspace(1.5, 11.0, 10))  # band-passed delayed hub displacements, Hz
INSTRUMENT_BANK_DAMPING = 0.1  # of each band-pass (its half-power width is 20 % of its frequency)
TEST_BLOCK_S = 0.1  # clusters of the order test's moment covariance (the force's correlation is 1e-2 at 0.1 s)
GRID_POINTS = MODE_DIRECTIONS * MODE_FREQUENCIES * len(MODE_DAMPING_GRID)  # the Bonferroni count of the test
GEAR_PARAMETERS = 6  # [dK_xx, dK_xy, dK_yy, dC_xx, dC_xy, dC_yy]: the symmetric gear matrices
MIN_BLOCKS = 12  # blocks of data before the robust covariance means anything (2 per parameter)
# the found mode's fits pooled over the order tests (ModeEvidence) forget with this time constant
# (data s): an airframe mode moves with fuel and payload, over minutes to hours; two successive fits
# inconsistent with the pool and consistent with each other (a changed gear, another mode) start it again
MODE_MEMORY_S = 300.0
MODE_CONSISTENCY_RATE = 1e-3  # the chi-square test of a fit against the pool, its false-rejection probability


def gear_regressors(r, rd, hub_stiffness, hub_damping) -> np.ndarray:
    """The hub rows' regressors (m, 2, 6) in N of ``theta = [dK_xx, dK_xy, dK_yy, dC_xx, dC_xy, dC_yy]``
    from the hub displacement ``r`` (m, 2) in m and velocity ``rd`` (m, 2) in m/s: the gear
    matrices ``K = diag(K_nom) + [[K_x dK_xx, s_K dK_xy], [s_K dK_xy, K_y dK_yy]]`` (``s_K =
    sqrt(K_x K_y)``), the damping ``C`` alike."""
    phi = np.zeros(r.shape[:1] + (2, GEAR_PARAMETERS))
    for offset, nominal, motion in ((0, hub_stiffness, r), (3, hub_damping, rd)):
        cross = math.sqrt(nominal[0] * nominal[1])
        phi[:, 0, offset], phi[:, 0, offset + 1] = nominal[0] * motion[:, 0], cross * motion[:, 1]
        phi[:, 1, offset + 1], phi[:, 1, offset + 2] = cross * motion[:, 0], nominal[1] * motion[:, 1]
    return phi


@dataclass(frozen=True)
class GearEstimate:
    """A landing gear as the coupled model takes it (:class:`grstab.model.Airframe`): the
    principal axes of the identified stiffness matrix, ``axis_angle`` (rad, from x towards y, in
    (-pi/4, pi/4]: axis 1 is the one nearer x) and its 1-sigma, and along those axes (along x/y
    when the angle is within ``model_sigma`` of 0, as :meth:`model` takes it) the relative
    deviations of the stiffness and damping from the nominal rotor's ``hub_stiffness`` /
    ``hub_damping`` ``[axis 1, axis 2]`` and their 1-sigma ((2,) each). The model shares one pair
    of principal axes for stiffness and damping; the stiffness's are taken (the better identified:
    ±1-2 % against ±10-20 %) and the damping is the identified damping matrix's diagonal in them.
    ``hub_stiffness``/``hub_damping`` (N/m, N s/m): the nominal gear; ``model_sigma``: the
    significance a deviation (or the angle) needs to enter :meth:`model`."""

    stiffness_deviation: np.ndarray
    stiffness_std: np.ndarray
    damping_deviation: np.ndarray
    damping_std: np.ndarray
    axis_angle: float
    axis_angle_std: float
    hub_stiffness: np.ndarray
    hub_damping: np.ndarray
    model_sigma: float

    @classmethod
    def from_fit(cls, theta, cov, hub_stiffness, hub_damping, model_sigma) -> "GearEstimate":
        """From ``theta`` (6,) of :func:`gear_regressors` and its covariance (6, 6)."""
        k, c = (_gear_matrix(theta[offset:offset + 3], nominal)
                for offset, nominal in ((0, hub_stiffness), (3, hub_damping)))
        # principal axes of K: 0.5 atan2(2 K_xy, K_xx - K_yy) (the stiffer axis), brought into (-pi/4, pi/4]
        spread = (k[0, 0] - k[1, 1]) ** 2 + 4.0 * k[0, 1] ** 2
        angle = 0.5 * math.atan2(2.0 * k[0, 1], k[0, 0] - k[1, 1])
        angle = math.remainder(angle, 0.5 * math.pi)
        cross = math.sqrt(hub_stiffness[0] * hub_stiffness[1])
        gradient = np.array([-k[0, 1] * hub_stiffness[0], (k[0, 0] - k[1, 1]) * cross, k[0, 1] * hub_stiffness[1]])
        gradient = gradient / spread if spread > 0.0 else np.full(3, math.inf)
        angle_std = float(math.sqrt(max(gradient @ cov[:3, :3] @ gradient, 0.0))) if spread > 0.0 else math.inf
        # the deviations along the axes the model turns the gear to (:meth:`model`): x/y when the angle
        # is not significant (a nearly isotropic stiffness has arbitrary principal axes, and the
        # damping along them would mix x's and y's: hammond1974's nominal gear read dC_x -25 % +- 5 %)
        model_angle = angle if abs(angle) > model_sigma * angle_std else 0.0
        values = []
        for offset, nominal, matrix in ((0, hub_stiffness, k), (3, hub_damping, c)):
            along, along_std = _along_axes(matrix, nominal, model_angle, cov[offset:offset + 3, offset:offset + 3])
            values += [np.maximum(along / nominal - 1.0, -1.0), along_std / nominal]  # a gear cannot go negative
        return cls(*values, float(angle), angle_std, np.asarray(hub_stiffness, float), np.asarray(hub_damping, float),
                   float(model_sigma))

    def model(self, rotor: Rotor, airframe: Airframe | None = None) -> tuple[Rotor, Airframe]:
        """``rotor`` with this gear (each deviation beyond ``model_sigma`` standard deviations; the
        nominal elsewhere) and ``airframe`` (None: ``Airframe()``) with the axis angle when it is
        significant (else 0, and the deviations are those along x/y)."""
        gear = []
        for nominal, deviation, std in ((self.hub_stiffness, self.stiffness_deviation, self.stiffness_std),
                                        (self.hub_damping, self.damping_deviation, self.damping_std)):
            gear.append(nominal * (1.0 + np.where(np.abs(deviation) > self.model_sigma * std, deviation, 0.0)))
        angle = self.axis_angle if abs(self.axis_angle) > self.model_sigma * self.axis_angle_std else 0.0
        return (rotor.replace(hub_stiffness=gear[0], hub_damping=gear[1]),
                (airframe or Airframe()).replace(gear_axis_angle=angle))


def _gear_matrix(theta3, nominal) -> np.ndarray:
    """The gear matrix (2, 2) of ``theta3 = [d_xx, d_xy, d_yy]`` around ``diag(nominal)``."""
    cross = math.sqrt(nominal[0] * nominal[1])
    return np.array([[nominal[0] * (1.0 + theta3[0]), cross * theta3[1]],
                     [cross * theta3[1], nominal[1] * (1.0 + theta3[2])]])


def _along_axes(matrix, nominal, angle, cov3):
    """``e_i^T matrix e_i`` along the axes at ``angle`` (2,) and their 1-sigma from ``cov3`` (3, 3)
    of ``[d_xx, d_xy, d_yy]`` (the angle held: to first order the principal values' sigma)."""
    c, s = math.cos(angle), math.sin(angle)
    cross = math.sqrt(nominal[0] * nominal[1])
    axes = np.array([[c, s], [-s, c]])
    along = np.einsum("ai,ij,aj->a", axes, matrix, axes)
    gradient = np.stack([nominal[0] * axes[:, 0] ** 2, 2.0 * cross * axes[:, 0] * axes[:, 1], nominal[1] * axes[:, 1] ** 2],
                        axis=1)
    return along, np.sqrt(np.maximum(np.einsum("ap,pq,aq->a", gradient, cov3, gradient), 0.0))


@dataclass(frozen=True)
class GearResult(GearEstimate):
    """The sliding window's gear (:meth:`GearIdentifier.estimate`): a :class:`GearEstimate`, the
    data span ``window_s`` (s) and ``sample_count``, the decimated rows in the window (0: nothing
    identified, the prior)."""

    window_s: float = 0.0
    sample_count: int = 0


@dataclass(frozen=True)
class ModeEvidence:
    """The found mode's H1 fits pooled over successive order tests: ``parameters`` (10,) ``[theta
    (6, the gear's, :func:`gear_regressors`), mass (kg), direction (rad), frequency (Hz), damping
    ratio]``, their ``information`` (10, 10) (the inverse covariance), ``stamp`` (s) the data time
    of the newest test's last row and ``window_s`` (s) its span; ``suspect``: a fit inconsistent
    with the pool, held out until the next one says whether the mode or the gear changed (:meth:`pooled`).

    One test's mode is uncertain enough to move a weak rotor's margin by points (sanches2013 on a
    3 Hz mode: a damping ratio of 0.013 +- 0.015 against 0.05 and a gear 1.7 % stiffer along x on
    one 60 s stretch, where +0.3 % costs it a point of margin, ``bench/healthy_rotor.py
    --gear-offsets 0.003``), while the mode itself changes slowly: :meth:`pooled` averages the
    tests in information form."""

    parameters: np.ndarray
    information: np.ndarray
    stamp: float
    window_s: float
    suspect: "ModeEvidence | None" = None  # the last fit inconsistent with this pool, held out

    def covariance(self) -> np.ndarray:
        return np.linalg.pinv(self.information)

    @property
    def location(self) -> tuple[float, float, float]:
        """The pooled mode's ``(direction rad, frequency Hz, damping ratio)``: where a later order
        test confirms it (:meth:`ModeTest.run`)."""
        return tuple(float(v) for v in self.parameters[GEAR_PARAMETERS + 1:])

    def consistent(self, newer: "ModeEvidence", memory_s: float = MODE_MEMORY_S,
                   consistency_rate: float = MODE_CONSISTENCY_RATE) -> bool:
        """Whether ``newer`` agrees with this pool (its information decayed to ``newer``'s stamp):
        the chi-square test of their difference (10 degrees of freedom) at ``consistency_rate``."""
        dt = max(newer.stamp - self.stamp, 0.0)
        difference = newer.parameters - self.parameters
        difference[7] = math.remainder(difference[7], math.pi)  # the direction is an axis (mod pi)
        spread = np.linalg.pinv(self.information * math.exp(-dt / memory_s)) + newer.covariance()
        return float(difference @ np.linalg.pinv(spread) @ difference) <= stats.chi2.isf(consistency_rate, difference.size)

    def pooled(self, newer: "ModeEvidence", memory_s: float = MODE_MEMORY_S,
               consistency_rate: float = MODE_CONSISTENCY_RATE) -> "ModeEvidence":
        """This pool with ``newer`` added: this pool's information decays by ``exp(-dt / memory_s)``
        (``dt`` the data time between their stamps), ``newer``'s counts with the fraction of its
        window that is new data (``min(1, dt / window_s)``: the tests' stretches overlap, their
        shared data counted once). When the two disagree (:meth:`consistent`), a changed gear or
        another mode is not averaged with the old one, and one test alone does not replace it: the
        first such fit is held out as the pool's ``suspect`` (the pool stays as it was), and the
        pool starts again from the next fit only when that one disagrees with the pool too and
        agrees with the suspect (sanches2013 under all the physics: one 60 s test read the 3 Hz
        mode at 2.82 Hz, damping ratio 0.18 +- 0.05, against a pool of 3.03 Hz, 0.048 +- 0.008,
        and, taken alone, put the margin at 4.2 %: a WARN on a healthy rotor)."""
        if not self.consistent(newer, memory_s, consistency_rate):
            if self.suspect is not None and self.suspect.consistent(newer, memory_s, consistency_rate):
                return self.suspect.pooled(newer, memory_s, consistency_rate)  # a fresh pool: no suspect
            return dataclasses.replace(self, suspect=newer)
        dt = max(newer.stamp - self.stamp, 0.0)
        parameters = newer.parameters.copy()
        # the direction is an axis (mod pi): taken nearest the pool's
        parameters[7] = self.parameters[7] + math.remainder(parameters[7] - self.parameters[7], math.pi)
        old = self.information * math.exp(-dt / memory_s)
        new = newer.information * min(1.0, dt / newer.window_s) if newer.window_s > 0.0 else newer.information
        information = old + new
        mean = np.linalg.lstsq(information, old @ self.parameters + new @ parameters, rcond=None)[0]
        return ModeEvidence(mean, information, newer.stamp, newer.window_s)  # a consistent fit clears a suspect


@dataclass(frozen=True)
class ModeFit:
    """The order test's outcome and the hub model's goodness of fit.

    ``statistic`` ``D = J0 - J1`` against ``threshold`` (the grid's Bonferroni bound, or with
    ``confirmed`` the chi-square(1) quantile of the test at the earlier tests' pooled mode, see
    :meth:`ModeTest.run`); ``found``: H1 chosen (a mode the data hold,
    inside the searched band and damping range, that makes the hub model fit). The mode's parameters
    (those of :class:`grstab.model.AirframeMode`: Hz, -, kg, rad) and their 1-sigma, and the gear
    fitted jointly with it (``gear``, a :class:`GearEstimate`), are those of the best H1 fit, NaN
    / None when no test ran (``reason`` says why: too little continuous data). ``fit_statistic``
    (Hansen's J of the chosen model) against ``fit_threshold``: ``fits`` when below; ``misfit`` names
    the failing test (empty when the model fits or no test ran)."""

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
    gear: GearEstimate | None = None
    window_s: float = 0.0
    reason: str = ""
    fits: bool = False
    fit_statistic: float = math.nan
    fit_threshold: float = math.nan
    misfit: str = ""
    hub_stiffness: np.ndarray = None  # the nominal gear a misfit falls back to, N/m (2,)
    hub_damping: np.ndarray = None  # N s/m (2,)
    evidence: ModeEvidence | None = None
    confirmed: bool = False  # found at the earlier tests' pooled mode (chi-square(1)), not by the grid's test

    def mode(self) -> AirframeMode:
        """The found mode as the coupled model takes it."""
        if not self.found:
            raise ValueError("no airframe mode was found")
        return AirframeMode(self.frequency_hz, self.damping_ratio, self.mass, self.direction)

    def with_evidence(self, evidence: ModeEvidence, hub_stiffness, hub_damping, model_sigma: float) -> "ModeFit":
        """This outcome with the mode's parameters, their sigma and the gear of ``evidence`` (the
        nominal gear ``hub_stiffness``, ``hub_damping``, and ``model_sigma`` as in
        :meth:`GearEstimate.from_fit`)."""
        p, cov = evidence.parameters, evidence.covariance()
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        gear = GearEstimate.from_fit(p[:GEAR_PARAMETERS], cov[:GEAR_PARAMETERS, :GEAR_PARAMETERS], hub_stiffness,
                                     hub_damping, model_sigma)
        return dataclasses.replace(self, mass=float(p[6]), mass_std=float(std[6]), direction=float(np.mod(p[7], math.pi)),
                                   direction_std=float(std[7]), frequency_hz=float(p[8]), frequency_std=float(std[8]),
                                   damping_ratio=float(p[9]), damping_ratio_std=float(std[9]), gear=gear, evidence=evidence)

    def pooled_with(self, previous: "ModeFit | None") -> "ModeFit":
        """This test's outcome with the earlier tests' pool (``previous.evidence``; None: none):
        a found mode's parameters, sigma and gear are those of the pool with this test added
        (:meth:`ModeEvidence.pooled`); a test that does not find it carries the pool on unchanged."""
        pool = previous.evidence if previous is not None else None
        if not self.found:
            return dataclasses.replace(self, evidence=pool)
        if pool is None or self.evidence is None:
            return self
        return self.with_evidence(pool.pooled(self.evidence), self.gear.hub_stiffness, self.gear.hub_damping,
                                  self.gear.model_sigma)

    def hub_model(self, rotor: Rotor, airframe: Airframe | None) -> tuple[Rotor, Airframe]:
        """The hub model the margin is computed on: with a found mode, ``rotor`` with the gear
        fitted jointly with it (:meth:`GearEstimate.model`) on an airframe of that mode; without
        one, when the gear alone fits, ``rotor`` on ``airframe`` as they come (the sliding window's
        gear); when the hub model does not fit or was not tested, ``rotor`` with the nominal gear
        (``hub_stiffness``, ``hub_damping``) on ``Airframe()``: a misfit must not move the margin."""
        if self.found:
            return self.gear.model(rotor, Airframe(modes=(self.mode(),)))
        if self.fits:
            return rotor, airframe if airframe is not None else Airframe()
        return rotor.replace(hub_stiffness=self.hub_stiffness, hub_damping=self.hub_damping), Airframe()


class HubEquations:
    """The hub rows of ``rotor`` as one regression in the symmetric gear matrices' deviations."""

    def __init__(self, rotor: Rotor):
        self.rotor = rotor

    def regression(self, psi, omega, q, qd, qdd, omega_rate):
        """Regressors ``phi`` (m, 2, 6) in N (:func:`gear_regressors`) and targets ``y`` (m, 2) in N
        (``-e(nominal)``), such that ``phi . theta = y + F`` for the rotor whose gear matrices are
        those of ``theta``. Inputs as in :meth:`grstab.identify.BladeEquations.regression` (m,
        rad, rad/s, rad/s^2)."""
        rotor = self.rotor
        mass, damping, stiffness = ltp_matrices(rotor, psi, np.asarray(omega)[:, None],
                                                np.asarray(omega_rate)[:, None])
        residual = (np.einsum("mij,mj->mi", mass[:, :2], qdd) + np.einsum("mij,mj->mi", damping[:, :2], qd)
                    + np.einsum("mij,mj->mi", stiffness[:, :2], q))
        return gear_regressors(q[:, :2], qd[:, :2], rotor.hub_stiffness, rotor.hub_damping), -residual


def robust_iv(zphi, zy, prior_std: float):
    """Just-identified IV with a block-robust covariance and a zero-mean prior: ``zphi`` (b, P, P)
    and ``zy`` (b, P), the blocks' instrument sums. Returns the posterior mean (P,) and covariance
    (P, P); the prior when fewer than :data:`MIN_BLOCKS` blocks hold data."""
    b, p = zy.shape
    eye = np.eye(p)
    prior_precision = eye / prior_std**2
    estimate, cov = np.zeros(p), prior_std**2 * eye
    if np.any(zy != 0.0, axis=-1).sum() < MIN_BLOCKS:
        return estimate, cov
    a, rhs = zphi.sum(axis=0), zy.sum(axis=0)
    for _ in range(2):  # the scores at nominal first, then at the estimate
        scores = zy - zphi @ estimate  # (b, P)
        spread = scores.T @ scores + 1e-12 * np.trace(scores.T @ scores) * eye
        weight = a.T @ np.linalg.inv(spread)
        cov = np.linalg.inv(weight @ a + prior_precision)
        estimate = cov @ (weight @ rhs)
    return estimate, cov


class GearIdentifier:
    """Sliding-window identification of the gear and the order test (see the module docstring).

    ``rotor``: the monitor's nominal rotor; ``window_s`` (s) of data time; ``prior_std`` the prior
    1-sigma of each relative deviation; ``delay_s`` (s) the instruments' delay; ``decimation_hz``
    the rate of the hub rows (Hz; the input's rate divided by an integer); ``block_s`` (s) the
    blocks of the window (clusters of the robust covariance); ``model_sigma``: significance a
    deviation needs to enter the margin's model (:meth:`GearEstimate.model`); ``sample_rate_hz``
    the input's rate.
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
        self._zphi = np.zeros((slots, GEAR_PARAMETERS, GEAR_PARAMETERS))
        self._zy = np.zeros((slots, GEAR_PARAMETERS))
        self._count = np.zeros(slots, dtype=np.int64)
        self._index = np.full(slots, -1, dtype=np.int64)
        self._t_first, self._t_last = np.zeros(slots), np.zeros(slots)
        # the decimated rows of the window, for the order test: stamp, segment, y (2), r (2), r' (2), r'' (2)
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
        self._recent = np.zeros((0, 2, GEAR_PARAMETERS))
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
        self._remember(take.stamps, y, take.q[:, :2], take.qd[:, :2], take.qdd[:, :2])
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
            self._zphi[slot] += np.einsum("mki,mkj->ij", z[lo:hi], phi[lo:hi])
            self._zy[slot] += np.einsum("mki,mk->i", z[lo:hi], y[lo:hi])
            self._count[slot] += hi - lo
            self._t_last[slot] = stamps[hi - 1]
        self._newest = float(stamps[-1])

    def _remember(self, stamps, y, r, rd, rdd) -> None:
        rows = np.column_stack([stamps, np.full(stamps.size, float(self._segment)), y, r, rd, rdd])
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
        """The posterior mean and 1-sigma of the gear over the window (its principal axes)."""
        live = self._live()
        theta, cov = robust_iv(self._zphi[live], self._zy[live], self.prior_std)
        count = int(self._count[live].sum())
        span = float(self._t_last[live].max() - self._t_first[live].min()) if count else 0.0
        gear = GearResult.from_fit(theta, cov, self.rotor.hub_stiffness, self.rotor.hub_damping, self.model_sigma)
        return dataclasses.replace(gear, window_s=span, sample_count=count)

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
        picklable, for the margin worker); ``false_rate``: the false-detection probability on data
        the model fits, of the order test (Bonferroni over the grid) and of the goodness-of-fit
        test each; ``min_s`` (s): the least continuous data they run on."""
        rows = self._stretch()
        return ModeTestInput(np.zeros((0, 10)) if rows is None else rows, self.rate_hz, self.delay, float(false_rate),
                             float(min_s), self.rotor.hub_stiffness.copy(), self.rotor.hub_damping.copy(),
                             self.model_sigma)


@dataclass(frozen=True)
class ModeTestInput:
    """One order test's data and settings (:meth:`GearIdentifier.mode_test_input`): the decimated
    rows (n, 10), their rate (Hz), the instrument delay (rows), the false-detection rate, the
    least span (s), the nominal gear (N/m, N s/m, (2,) each) the deviations are relative to, and
    the significance a deviation needs to enter the model (:meth:`GearEstimate.model`)."""

    rows: np.ndarray
    rate_hz: float
    delay: int
    false_rate: float
    min_s: float
    hub_stiffness: np.ndarray
    hub_damping: np.ndarray
    model_sigma: float

    def run(self, previous: ModeFit | None = None) -> ModeFit:
        """The order test and the goodness-of-fit test (see the module docstring), a found mode
        pooled with the earlier tests' (``previous``: the last outcome, :meth:`ModeFit.pooled_with`)."""
        threshold = float(stats.chi2.isf(self.false_rate / GRID_POINTS, 1))
        span = float(self.rows[-1, 0] - self.rows[0, 0]) if self.rows.shape[0] else 0.0
        if span < self.min_s + MODE_SETTLE_S:
            fit = ModeFit(False, math.nan, threshold, window_s=span,
                          reason=f"needs {self.min_s + MODE_SETTLE_S:g} s of continuous data, has {span:.1f} s")
        else:
            pool = previous.evidence if previous is not None else None
            fit = ModeTest(self.rows, self.rate_hz, self.delay, self.hub_stiffness, self.hub_damping).run(
                threshold, span, self.false_rate, self.model_sigma,
                confirm_at=None if pool is None else pool.location)
        return dataclasses.replace(fit.pooled_with(previous), hub_stiffness=self.hub_stiffness, hub_damping=self.hub_damping)


class ModeTest:
    """The order test's GMM fits on one continuous stretch of decimated rows (see the module
    docstring): ``rows`` (n, 10) as :class:`GearIdentifier` buffers them, the nominal gear
    ``hub_stiffness`` (N/m), ``hub_damping`` (N s/m)."""

    def __init__(self, rows: np.ndarray, rate_hz: float, delay: int, hub_stiffness, hub_damping):
        self.rate_hz = rate_hz
        self.hub_stiffness, self.hub_damping = hub_stiffness, hub_damping
        lags = [int(round(f * delay)) for f in INSTRUMENT_DELAYS]
        start = max(max(lags), int(round(MODE_SETTLE_S * rate_hz)))
        self.start = start
        self.stamp = float(rows[-1, 0])  # data time of the stretch's last row, s
        y, motion, self.acceleration = rows[:, 2:4], rows[:, 4:8], rows[:, 8:10]  # motion: r (2), r' (2)
        n = rows.shape[0] - start
        # instruments (n, 32): the hub displacements and velocities at each delay, and the
        # displacements through a bank of band-passes, delayed
        columns = [motion[start - lag:start - lag + n] for lag in lags]
        for frequency in INSTRUMENT_BANK_HZ:
            b, a = _band_pass(frequency, INSTRUMENT_BANK_DAMPING, rate_hz)
            columns.append(signal.lfilter(b, a, motion[:, :2], axis=0)[start - lags[0]:start - lags[0] + n])
        # demeaned over the stretch: a constant per axis in the hub rows, among the instruments too
        # (sensor biases; one sigma of them lifted hammond1974's J from ~58 to 80-100 on 120 s)
        self.z = np.concatenate(columns, axis=1)
        self.z -= self.z.mean(axis=0)
        self.y = y[start:]
        self.gear = gear_regressors(motion[start:, :2], motion[start:, 2:], hub_stiffness, hub_damping)  # (n, 2, 6)
        self.blocks = np.floor((rows[start:, 0] - rows[start, 0]) / TEST_BLOCK_S).astype(int)
        self.h = np.einsum("nl,nk->lk", self.z, self.y).reshape(-1)  # (64,) sum Z (x) y
        self.h_gear = np.einsum("nl,nkp->lkp", self.z, self.gear).reshape(-1, GEAR_PARAMETERS)
        beta0, _ = self._gmm(self.h_gear, np.eye(self.h.size))  # first step: identity weight
        self.weight = np.linalg.inv(self._moment_spread(self.y - self.gear @ beta0))
        self.beta0, self.j0 = self._gmm(self.h_gear, self.weight)
        self._misfit0 = self.h - self.h_gear @ self.beta0  # the gear-only fit's, in the moments
        self._weighted_gear = self.h_gear.T @ self.weight  # (6, 64), with its normal matrix (6, 6)
        self._gear_normal = self._weighted_gear @ self.h_gear

    def _added_column_criteria(self, columns) -> np.ndarray:
        """``J1`` of the gear with each one of ``columns`` (64, k) added, in closed form: the gear
        partialled out in the weight's metric, ``J1 = J0 - (c' W e0)^2 / (c' W c)`` with ``c`` the
        column's part the gear does not explain and ``e0`` the gear-only misfit (the same as a
        :meth:`_gmm` per column, for all of them at once)."""
        partial = columns - self.h_gear @ np.linalg.solve(self._gear_normal, self._weighted_gear @ columns)
        weighted = partial.T @ self.weight  # (k, 64)
        spread = np.einsum("km,mk->k", weighted, partial)
        return self.j0 - np.where(spread > 0.0, (weighted @ self._misfit0) ** 2 / np.where(spread > 0.0, spread, 1.0), 0.0)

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

    def _mode_rows(self, direction, frequency_hz, damping_ratio) -> np.ndarray:
        """The mode's regressor per row (n, 2): ``d G d.r''`` (its coefficient is the mass)."""
        d = np.array([math.cos(direction), math.sin(direction)])
        return np.outer(self._mode_filtered(frequency_hz, damping_ratio) @ d, d)

    def _columns(self, direction, frequency_hz, damping_ratio) -> np.ndarray:
        """H1's moment columns (64, 7): the gear's and the mode's ``d m G d.r''``."""
        mode = (self.z.T @ self._mode_rows(direction, frequency_hz, damping_ratio)).reshape(-1, 1)
        return np.concatenate([self.h_gear, mode], axis=1)

    def _criterion(self, parameters) -> float:
        direction, log_f, zeta = parameters
        if not (MODE_DAMPING_FLOOR <= zeta <= 1.0 and MODE_BAND_HZ[0] <= math.exp(log_f) <= MODE_BAND_HZ[1]):
            return math.inf
        return self._gmm(self._columns(direction, math.exp(log_f), zeta), self.weight)[1]

    def _hansen_j(self, residual, columns, estimated: int) -> tuple[float, float]:
        """Hansen's J of a model with this row ``residual`` (n, 2) and moment ``columns``, the
        weight re-estimated at its residual, and its degrees of freedom (moments - parameters;
        ``estimated`` nonlinear ones besides the columns')."""
        j = self._gmm(columns, np.linalg.inv(self._moment_spread(residual)))[1]
        return j, float(self.h.size - columns.shape[1] - estimated)

    def run(self, threshold: float, span: float, false_rate: float, model_sigma: float,
            confirm_at: tuple[float, float, float] | None = None) -> ModeFit:
        """The order test (the grid's largest ``D`` against ``threshold``) and the goodness-of-fit
        test. ``confirm_at``: ``(direction rad, frequency Hz, damping ratio)`` of a mode found by
        earlier tests (the pool's): where the grid's best fit is not found (its ``D`` falls short,
        or it lies at the band's edge, has a negative mass or leaves the hub model misfitting),
        ``D`` at that one point, chi-square(1) under H0, against its ``false_rate`` quantile (15.1
        at 1e-4) confirms the mode is still there, and its fit is refined from that point."""
        fs_grid = np.geomspace(*MODE_BAND_HZ, MODE_FREQUENCIES)
        directions = np.arange(MODE_DIRECTIONS) * math.pi / MODE_DIRECTIONS
        best, best_j = None, math.inf
        unit = np.stack([np.cos(directions), np.sin(directions)])  # (2, directions)
        for f in fs_grid:
            for zeta in MODE_DAMPING_GRID:
                filtered = self._mode_filtered(f, zeta)  # (n, 2)
                zf = self.z.T @ filtered  # (32, 2): sum Z G r''_i
                # the mode's moment column d m G d.r'' per direction (64, directions), as h's layout
                modes = ((zf @ unit)[:, None, :] * unit[None, :, :]).reshape(-1, directions.size)
                j = self._added_column_criteria(modes)
                k = int(np.argmin(j))
                if j[k] < best_j:
                    best, best_j = (directions[k], math.log(f), zeta), float(j[k])
        # the decision is the grid's (the Bonferroni bound holds for it)
        fit = self._outcome(best, best_j, threshold, span, false_rate, model_sigma, fs_grid)
        if fit.found or confirm_at is None:
            return fit
        # a mode the pool holds, tested where the pool puts it: one point fixed by earlier data, so
        # chi-square(1) at false_rate, not the grid's Bonferroni bound (sanches2013's 3 Hz mode on
        # 60 s stretches: the grid's D read 25-66 against 29.6, and once its best fit sat at 13.8 Hz,
        # the band's edge; a test that missed the mode had put the margin back on the gear alone)
        pooled = (confirm_at[0], math.log(confirm_at[1]), confirm_at[2])
        pooled_j = self._criterion(pooled)
        confirm_threshold = float(stats.chi2.isf(false_rate, 1))
        if not (math.isfinite(pooled_j) and self.j0 - pooled_j > confirm_threshold):
            return fit
        confirmed = self._outcome(pooled, pooled_j, confirm_threshold, span, false_rate, model_sigma, fs_grid)
        return dataclasses.replace(confirmed, confirmed=True) if confirmed.found else fit

    def _outcome(self, best, best_j, threshold, span, false_rate, model_sigma, fs_grid) -> ModeFit:
        """The test's outcome from its best point ``best`` ``(direction, log frequency, damping
        ratio)`` with criterion ``best_j``: the fit refined from there, the decision (``D = J0 -
        best_j`` against ``threshold``, a positive mass, a frequency off the band's edge, a hub
        model that fits) and the goodness of fit."""
        statistic = self.j0 - best_j
        refined = optimize.minimize(self._criterion, np.array(best), method="Nelder-Mead",
                                    options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 400})
        # a refinement down to the damping floor is not trusted (noise in the moments drives a
        # sharp mode's damping there: sanches2013's 0.05 read 0.01): the start point stays
        trusted = refined.fun <= best_j and refined.x[2] > 1.05 * MODE_DAMPING_FLOOR
        direction, log_f, zeta = refined.x if trusted else best
        frequency = math.exp(log_f)
        columns = self._columns(direction, frequency, zeta)
        theta, _ = self._gmm(columns, self.weight)
        information = self._information(np.array([direction, frequency, zeta]), theta)
        fit_threshold = lambda dof: float(stats.chi2.isf(false_rate, dof))  # noqa: E731
        # the goodness of fit of the gear alone, and of the gear with the best mode
        j0, dof0 = self._hansen_j(self.y - self.gear @ self.beta0, self.h_gear, 0)
        residual1 = self.y - self.gear @ theta[:GEAR_PARAMETERS] - theta[-1] * self._mode_rows(direction, frequency, zeta)
        j1, dof1 = self._hansen_j(residual1, columns, 3)
        edge = not (fs_grid[1] <= frequency <= fs_grid[-2])
        candidate = statistic > threshold and theta[-1] > 0.0 and not edge
        found = bool(candidate and j1 <= fit_threshold(dof1))
        reason = "" if found else (
            f"D = {statistic:.3g} <= {threshold:.3g}" if statistic <= threshold else
            f"the best fit's mass {theta[-1]:.3g} kg is not positive" if theta[-1] <= 0.0 else
            f"the best fit ({frequency:.3g} Hz) is at the edge of the band {MODE_BAND_HZ} Hz" if edge else
            f"the best fit ({frequency:.3g} Hz) leaves the hub model misfitting")
        j, dof = (j1, dof1) if found else (j0, dof0)
        fits = j <= fit_threshold(dof)
        misfit = "" if fits else (f"J test of the gear{' and the mode' if found else ''}: J = {j:.4g} > "
                                  f"{fit_threshold(dof):.4g} (chi-square({dof:g}) at {false_rate:g})")
        evidence = ModeEvidence(np.concatenate([theta, [direction, frequency, zeta]]), information, self.stamp, span)
        return ModeFit(found, statistic, threshold, window_s=span, reason=reason, fits=bool(fits), fit_statistic=j,
                       fit_threshold=fit_threshold(dof), misfit=misfit).with_evidence(
            evidence, self.hub_stiffness, self.hub_damping, model_sigma)

    def _information(self, nonlinear, theta) -> np.ndarray:
        """GMM information ``Gamma^T W Gamma`` (the inverse covariance) of ``[beta (6), m, a, f, zeta]``."""
        fitted = self._columns(*nonlinear)
        jac = [fitted]  # d (columns theta) / d theta, then / d [a, f, zeta] (numerical)
        for i, step in enumerate((1e-4, 1e-4 * nonlinear[1], 1e-4)):
            moved = nonlinear.copy()
            moved[i] += step
            jac.append(((self._columns(*moved) - fitted) @ theta / step)[:, None])
        gamma = np.concatenate(jac, axis=1)
        return gamma.T @ self.weight @ gamma


def _second_order(frequency_hz: float, damping_ratio: float, rate_hz: float, numerator):
    """Bilinear discretisation (prewarped at ``frequency_hz``) of ``(n1 w s + n0 w^2) / (s^2 + 2
    zeta w s + w^2)``, ``numerator = [n1, n0]``: ``(b, a)`` for :func:`scipy.signal.lfilter`."""
    w = 2.0 * rate_hz * math.tan(math.pi * frequency_hz / rate_hz)
    # s = k (1 - 1/z) / (1 + 1/z), k = 2 rate_hz, in (b1 s + b0) / (s^2 + a1 s + a0) (what
    # scipy.signal.bilinear does, written out for second order: it runs for every grid point)
    k, b1, b0, a1, a0 = 2.0 * rate_hz, numerator[0] * w, numerator[1] * w * w, 2.0 * damping_ratio * w, w * w
    a = np.array([k * k + a1 * k + a0, 2.0 * (a0 - k * k), k * k - a1 * k + a0])
    b = np.array([b1 * k + b0, 2.0 * b0, b0 - b1 * k])
    return b / a[0], a / a[0]


def _band_pass(frequency_hz: float, damping_ratio: float, rate_hz: float):
    """The band-pass ``2 zeta w s / (s^2 + 2 zeta w s + w^2)`` (1 at ``frequency_hz``)."""
    return _second_order(frequency_hz, damping_ratio, rate_hz, [2.0 * damping_ratio, 0.0])
