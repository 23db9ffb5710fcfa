"""The rotor's mu robustness margin (spec 02, section 2.5): lifted model, bounds, Floquet check.

:func:`mu_margin` builds the lifted LTI model of the uncertain rotor (:mod:`grstab.lifting`) and
brackets ``sup_theta mu(M(e^{j theta}))`` for the real repeated-scalar structure
``diag(delta_1 I_nh, ..., delta_p I_nh)``:

- **lower bound, frequency-free.** Closing the lifted model with ``Delta`` gives exactly the
  ``n x n`` product ``R(Delta) = prod_k A_dp(k, Delta)``, and ``det(I - M(z) Delta) = 0`` at
  ``|z| = 1`` exactly when ``R(Delta)`` has an eigenvalue on the unit circle. So the smallest
  ``||delta||_inf`` with ``max|eig R(delta)| = 1`` is ``1 / sup_theta mu``, with no frequency grid
  to miss a peak: first crossings along directions of the inf-norm sphere (a batched scan of
  ``t`` then Brent), then SLSQP over directions (:func:`grstab.mu.minimize_inf_norm`, analytic
  gradient of the spectral radius). It yields ``Delta_worst`` and the critical angle, the
  argument of that eigenvalue, and is checked on the frequency response:
  ``sigma_min(I - M(e^{j theta}) Delta_worst) ~ 0``.
- **upper bound**, D-G scalings (:func:`grstab.mu.mu_upper_bound`), at the critical angle(s) and
  on a grid over ``[0, pi]`` (the response at ``-theta`` is the conjugate) with a refinement
  around the grid's peak and around the critical angles. Each frequency is optimised only
  until its certified bound falls to the running maximum (then it cannot be the peak), and a
  frequency whose cheap bound ``||D_|| + ||C_ (zI - A_)^-1 B_||`` (the low-rank structure of
  ``M(z)``) is already below it needs no eigensolve at all. Real mu is discontinuous: along a
  repeated direction it can be nonzero only at isolated frequencies, which is why the peak is
  taken from the lower bound's angle and never from a grid alone.
- **Floquet verification** of ``Delta_worst`` on the original, non-lifted model: the accurate
  monodromy of the perturbed rotor must have its largest multiplier at 1, within
  :data:`FLOQUET_TOLERANCE` of the nominal stability margin.

:func:`lft_margin` does the same for any uncertain periodic system of :mod:`grstab.systems`
(a :class:`grstab.lft.PeriodicLFT`); its Floquet check integrates the LFT closed loop.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from . import floquet
from .floquet import ordered_product
from .lft import PeriodicLFT, UncertainLTP
from .lifting import DiscreteLTP, LiftedLFT, closed_loop_product, discretize_ltp, lifted_lft, omega_c_from_theta
from .model import Airframe, Rotor
from .mu import MuUpperBound, minimize_inf_norm, mu_upper_bound, singularity_residual

# Floquet confirmation: |max multiplier at Delta_worst - 1| <= FLOQUET_TOLERANCE (1 - nominal),
# i.e. the accurate model agrees that Delta_worst closes the nominal margin to within 5 % of it.
# foh with n_h = 30 has a 1.4-1.9 % error on this scale (spec 2.3), zoh 115 %, Tustin 14.5 %.
FLOQUET_TOLERANCE = 0.05
# At the critical angle the upper bound is optimised until within this of the lower bound.
GAP_RTOL = 1e-6
# Crossing scan: |delta| from search_limit * _SCAN_FLOOR to search_limit, geometric.
_SCAN_POINTS = 40
_SCAN_FLOOR = 1e-3
# Directions refined by SLSQP (the best first crossings, distinct).
_REFINED_DIRECTIONS = 3
# mu_lower <= mu_upper is checked to this relative round-off (the certificate's eigensolve).
_BOUND_ROUNDOFF = 1e-8


@dataclass(frozen=True)
class MarginTimings:
    """Wall-clock split of one :func:`mu_margin` call, s."""

    lifting: float
    lower_bound: float
    upper_bound: float
    floquet: float


@dataclass(frozen=True)
class MarginResult:
    """The mu robustness margin of a rotor at one speed.

    The rotor is stable for every ``|delta_i| < margin = 1 / mu_upper`` (relative deviations of
    the uncertain parameters ``channels``) and is destabilised by ``worst_delta`` (shape (p,),
    ``max|worst_delta| = 1 / mu_lower``), which puts an eigenvalue of the lifted closed loop at
    ``exp(j critical_angle_rad)`` on the unit circle (``critical_frequency_rad_s`` is that angle
    through the inverse-Tustin map, ``(2/T) tan(theta/2)``). ``bound_gap = (mu_upper -
    mu_lower) / mu_upper``. ``floquet_max_multiplier_*``: largest multiplier modulus of the
    accurate (non-lifted) model, nominal and at ``worst_delta``; ``floquet_confirmed`` when the
    latter is within ``floquet_tolerance`` of 1. ``peak_angle_rad``: where ``mu_upper`` was
    certified; ``angles_rad`` / ``upper_bounds``: every angle evaluated and its certified bound
    (optimised only until it fell to the running peak). Without any destabilising
    ``|delta| <= search_limit``: ``mu_lower = 0``, the worst-case fields are NaN, and each angle's
    bound is optimised only until it falls to ``1 / search_limit`` (then ``margin >= search_limit``
    when every angle gets there; the bound is not pushed further towards the true mu).
    """

    mu_upper: float
    mu_lower: float
    margin: float
    bound_gap: float
    worst_delta: np.ndarray
    critical_frequency_rad_s: float
    critical_angle_rad: float
    floquet_max_multiplier_nominal: float
    floquet_max_multiplier_at_worst: float
    floquet_confirmed: bool
    floquet_tolerance: float
    n_h: int
    method: str
    seconds: float
    omega: float
    blades: tuple[int, ...]
    uncertain: str
    channels: tuple[tuple[str, int], ...]
    peak_angle_rad: float
    angles_rad: np.ndarray
    upper_bounds: np.ndarray
    timings: MarginTimings


def spectral_radius(disc: DiscreteLTP, deltas) -> np.ndarray:
    """``max|eig prod_k A_dp(k, Delta)|`` for ``deltas`` (..., p) -> (...)."""
    return np.abs(np.linalg.eigvals(closed_loop_product(disc, deltas))).max(axis=-1)


def spectral_radius_gradient(disc: DiscreteLTP, delta) -> tuple[float, np.ndarray]:
    """Spectral radius of ``R(Delta) = prod_k A_dp(k, Delta)`` and its gradient in ``delta`` (p,).

    With ``U_k = B_d (I - Delta D_d)^-1`` and ``W_k = (I - D_d Delta)^-1 C_d``,
    ``d A_dp(k) / d delta_i = U_k e_i e_i^T W_k``, so for the dominant eigenvalue ``lambda``
    (right ``x``, left ``y``): ``d lambda / d delta_i = sum_k (y^H S_k U_k e_i)(e_i^T W_k Q_k x)
    / (y^H x)`` with ``S_k``, ``Q_k`` the products after and before interval ``k``.
    """
    delta = np.asarray(delta, dtype=float)
    eye = np.eye(disc.p)
    w = np.linalg.solve(eye - disc.dd * delta, disc.cd)  # (n_h, p, n); D_d Delta scales columns
    u = np.swapaxes(np.linalg.solve(np.swapaxes(eye - delta[:, None] * disc.dd, 1, 2), np.swapaxes(disc.bd, 1, 2)), 1, 2)
    factors = disc.ad + (disc.bd * delta) @ w
    values, left, right = scipy.linalg.eig(ordered_product(factors), left=True, right=True)
    k = np.argmax(np.abs(values))
    value, y, x = values[k], left[:, k], right[:, k]
    before = np.empty((disc.n_h, disc.n), complex)  # Q_k x
    after = np.empty((disc.n_h, disc.n), complex)  # y^H S_k
    state, costate = x, y.conj()
    for i in range(disc.n_h):
        before[i] = state
        state = factors[i] @ state
    for i in range(disc.n_h - 1, -1, -1):
        after[i] = costate
        costate = costate @ factors[i]
    grad = np.einsum("kn,knp,kpm,km->p", after, u, w, before) / np.vdot(y, x)
    return float(abs(value)), (np.conj(value) * grad).real / abs(value)


def _crossing_along(disc: DiscreteLTP, direction, low: float, high: float) -> float:
    return scipy.optimize.brentq(lambda t: spectral_radius(disc, t * direction) - 1.0, low, high, xtol=1e-15, rtol=1e-15)


def _directions(p: int) -> np.ndarray:
    """Vertices of the unit inf-norm cube (all of them up to p = 6, else the two diagonals and a
    fixed pseudo-random sample of 62) and the 2 p axis directions."""
    if p <= 6:
        vertices = np.array([[1.0 - 2.0 * ((k >> i) & 1) for i in range(p)] for k in range(2**p)])
    else:
        sample = np.random.default_rng(0).choice([-1.0, 1.0], size=(62, p))
        vertices = np.vstack([np.ones(p), -np.ones(p), sample])
    return np.vstack([vertices, np.eye(p), -np.eye(p)])


def worst_perturbations(disc: DiscreteLTP, search_limit: float = 2.0) -> list[np.ndarray]:
    """Destabilising perturbations of the discrete model, smallest ``||delta||_inf`` first: each
    ``delta`` (p,) has ``max|eig R(delta)| = 1`` to round-off. Empty if none with
    ``||delta||_inf <= search_limit`` is found (see the module docstring for the search)."""
    directions = _directions(disc.p)
    ts = search_limit * np.geomspace(_SCAN_FLOOR, 1.0, _SCAN_POINTS)
    radius = spectral_radius(disc, directions[:, None, :] * ts[None, :, None])
    unstable = radius >= 1.0
    first = np.where(unstable.any(axis=1), unstable.argmax(axis=1), -1)
    # Brent on the brackets that can still hold the smallest crossing, best bracket first.
    crossings = []
    best = np.inf
    for j in sorted(np.nonzero(first >= 0)[0], key=lambda j: ts[first[j]]):
        low = ts[first[j] - 1] if first[j] > 0 else 0.0
        if low >= best:
            continue
        t = _crossing_along(disc, directions[j], low, ts[first[j]])
        crossings.append(t * directions[j])
        best = min(best, t)
    crossings.sort(key=lambda d: np.abs(d).max())
    refined = []
    for start in crossings[:_REFINED_DIRECTIONS]:
        delta = minimize_inf_norm(lambda d: np.array([spectral_radius(disc, d) - 1.0]),
                                  lambda d: spectral_radius_gradient(disc, d)[1][None, :], start)
        refined.append(start if delta is None or np.abs(delta).max() >= np.abs(start).max() else delta)
    return sorted(refined + crossings[_REFINED_DIRECTIONS:], key=lambda d: np.abs(d).max())


def _critical_angle(disc: DiscreteLTP, delta) -> float:
    """``|arg|`` of the eigenvalue of ``R(delta)`` of largest modulus, rad in [0, pi]."""
    values = np.linalg.eigvals(closed_loop_product(disc, delta))
    return float(abs(np.angle(values[np.argmax(np.abs(values))])))


class _FrequencySweep:
    """Certified upper bounds of mu(M(e^{j theta})) over angles, sharing warm starts; each angle
    is optimised until its bound falls to the running maximum (or the lower bound ``floor``)."""

    def __init__(self, lifted: LiftedLFT, floor: float):
        self.lifted, self.blocks, self.floor = lifted, [lifted.n_h] * lifted.p, floor
        self.values: dict[float, float] = {}
        self.scalings: dict[float, MuUpperBound] = {}
        # ||M(z)|| <= ||D_|| + ||Rc (zI - A_)^-1 Rb^T|| with C_ = Qc Rc and B_ = Rb^T Qb^T.
        self.d_norm = np.linalg.norm(lifted.d_, 2)
        self.rc = np.linalg.qr(lifted.c_, mode="r")
        self.rb = np.linalg.qr(lifted.b_.T, mode="r")

    @property
    def target(self) -> float:
        return max(self.floor, max(self.values.values(), default=0.0))

    def peak(self) -> tuple[float, float]:
        """The largest certified bound and its angle."""
        angle = max(self.values, key=self.values.get)
        return self.values[angle], angle

    def cheap_bounds(self, theta) -> np.ndarray:
        z = np.exp(1j * np.asarray(theta, dtype=float))[:, None, None]
        resolvent = np.linalg.inv(z * np.eye(self.lifted.n) - self.lifted.a_)
        return self.d_norm + np.linalg.norm(self.rc @ resolvent @ self.rb.T, 2, axis=(1, 2))

    def evaluate(self, theta: float, target: float | None = None) -> float:
        theta = float(theta)
        if theta not in self.values:
            nearest = min(self.scalings, key=lambda a: abs(a - theta), default=None)
            result = mu_upper_bound(self.lifted.frequency_response(theta), self.blocks,
                                    warm_start=None if nearest is None else self.scalings[nearest],
                                    target=self.target if target is None else target)
            self.scalings[theta] = result
            self.values[theta] = result.beta
        return self.values[theta]

    def refine(self, low: float, high: float):
        """Bounded maximisation of the certified bound on ``[low, high]``."""
        scipy.optimize.minimize_scalar(lambda t: -self.evaluate(t), bounds=(low, high), method="bounded",
                                       options={"xatol": 1e-4, "maxiter": 12})


def _upper_bound(lifted: LiftedLFT, critical_angles, mu_lower: float, grid_points: int):
    sweep = _FrequencySweep(lifted, mu_lower)
    for theta in critical_angles:
        sweep.evaluate(theta, target=mu_lower * (1.0 + GAP_RTOL))
    grid = np.linspace(0.0, np.pi, grid_points)
    cheap = sweep.cheap_bounds(grid)
    for j in np.argsort(-cheap, kind="stable"):
        if cheap[j] <= sweep.target:
            sweep.values.setdefault(float(grid[j]), float(cheap[j]))
        else:
            sweep.evaluate(grid[j])
    top = int(np.argmax([sweep.values[float(t)] for t in grid]))
    step = grid[1] - grid[0]
    brackets = [(grid[max(top - 1, 0)], grid[min(top + 1, grid_points - 1)])]
    for theta in critical_angles:
        if all(theta + step < low or theta - step > high for low, high in brackets):  # not refined yet
            brackets.append((max(theta - step, 0.0), min(theta + step, np.pi)))
    for low, high in brackets:
        sweep.refine(low, high)
    peak, peak_angle = sweep.peak()
    angles = np.array(sorted(sweep.values))
    return peak, peak_angle, angles, np.array([sweep.values[a] for a in angles])


def _accurate_max_multiplier(ltp: UncertainLTP, delta) -> float:
    """Largest multiplier modulus of the original model perturbed by ``delta``: the rotor rebuilt
    with the perturbed parameters, or (a property pushed below zero) the LFT closed loop."""
    if ltp.is_physical(delta):
        return float(floquet.max_multiplier(ltp.rotor_monodromy(delta)))
    return float(floquet.max_multiplier(ltp.monodromy(delta)))


def mu_margin(rotor: Rotor, omega: float, uncertain: str = "stiffness", blades=None, n_h: int = 30,
              method: str = "foh", grid_points: int = 64, search_limit: float = 2.0,
              reference: Rotor | None = None, airframe: Airframe | None = None) -> MarginResult:
    """The mu margin of ``rotor`` at speed ``omega`` (rad/s) for relative deviations of the
    ``uncertain`` parameter (``"stiffness"``, ``"damping"`` or ``"both"``) of ``blades``
    (0-based tuple, ``None``: all), each an independent real scalar, around the given (possibly
    aged) rotor; lifted model with ``n_h`` sub-intervals discretised by ``method``.

    ``grid_points``: angles of the coarse upper-bound grid on ``[0, pi]``; ``search_limit``:
    largest ``||delta||_inf`` searched for a destabilising perturbation. ``reference``: a rotor
    whose values are the unit of each deviation (``K_k -> K_k + delta K_k^ref``; the monitor
    passes the design rotor, so the margin of an aged rotor is a fraction of the design values);
    None: ``rotor``'s own (relative deviations). ``airframe`` (:class:`grstab.model.Airframe`;
    None: the rotor alone): the margin of the rotor on that airframe (the coupled model of
    :class:`grstab.lft.UncertainLTP`, its Floquet check on the coupled monodromy). Raises ValueError for
    bad arguments or an unstable nominal rotor (the margin is defined around a stable one).
    Deterministic; prints nothing. See :class:`MarginResult` and the module docstring.
    """
    start = time.perf_counter()
    _check_search(grid_points, search_limit)
    ltp = UncertainLTP(rotor, omega, uncertain, blades, reference, airframe)
    return _margin(ltp, n_h, method, grid_points, search_limit, start,
                   lambda: float(floquet.max_multiplier(ltp.rotor_monodromy())),
                   lambda delta: _accurate_max_multiplier(ltp, delta),
                   f"rotor: the nominal rotor is not stable at omega = {ltp.omega:g} rad/s")


def lft_margin(ltp: PeriodicLFT, n_h: int = 30, method: str = "foh", grid_points: int = 64,
               search_limit: float = 2.0) -> MarginResult:
    """The mu margin of any uncertain periodic system (``ltp``, a :class:`grstab.lft.PeriodicLFT`)
    for its channels ``delta_j`` (independent real scalars, in the units the system gives them);
    the same lifted model, bounds and Floquet check as :func:`mu_margin`, the accurate check by
    integrating the LFT closed loop (``ltp.monodromy``). In the result, ``omega`` is ``2 pi / T``,
    ``blades`` is empty, ``uncertain`` is ``"lft"`` and ``channels`` are ``(name, j)``."""
    start = time.perf_counter()
    _check_search(grid_points, search_limit)
    return _margin(ltp, n_h, method, grid_points, search_limit, start,
                   lambda: float(floquet.max_multiplier(ltp.monodromy(np.zeros(ltp.p)))),
                   lambda delta: float(floquet.max_multiplier(ltp.monodromy(delta))),
                   f"system: the nominal system {ltp.system.name!r} is not stable")


def _check_search(grid_points, search_limit) -> None:
    if int(grid_points) != grid_points or grid_points < 3:
        raise ValueError(f"grid_points: expected an integer >= 3, got {grid_points}")
    if not (np.isfinite(search_limit) and search_limit > 0.0):
        raise ValueError(f"search_limit: must be finite and positive, got {search_limit}")


def _margin(ltp, n_h, method, grid_points, search_limit, start, nominal_max_multiplier, accurate_max_multiplier,
            label) -> MarginResult:
    """The body of :func:`mu_margin` for any LFT with the interface of :class:`UncertainLTP`;
    ``nominal_max_multiplier()`` and ``accurate_max_multiplier(delta)`` are the accurate Floquet checks."""
    disc = discretize_ltp(ltp, n_h, method)
    lifted = lifted_lft(disc)
    t_lift = time.perf_counter()

    nominal = nominal_max_multiplier()
    nominal_discrete = float(spectral_radius(disc, np.zeros(ltp.p)))
    if max(nominal, nominal_discrete) >= 1.0:
        raise ValueError(f"{label} (largest multiplier "
                         f"{nominal:.6g}, lifted model {nominal_discrete:.6g}); the mu margin needs a stable nominal")
    t_nominal = time.perf_counter()

    candidates = worst_perturbations(disc, search_limit)
    critical_angles = sorted({_critical_angle(disc, d) for d in candidates[:_REFINED_DIRECTIONS]})
    if candidates:
        worst = candidates[0]
        mu_lower = float(1.0 / np.abs(worst).max())
        angle = _critical_angle(disc, worst)
        residual = singularity_residual(lifted.frequency_response(angle), [lifted.n_h] * lifted.p, worst)
        if residual > 1e-6:
            raise RuntimeError(f"mu_margin: Delta_worst does not make I - M Delta singular (sigma_min {residual:.3g})")
    else:
        worst, mu_lower, angle = np.full(ltp.p, np.nan), 0.0, np.nan
    t_lower = time.perf_counter()

    # Without a destabilising perturbation, each angle is optimised until its bound certifies
    # ||delta||_inf < search_limit (1 / search_limit) rather than towards 0.
    floor = mu_lower if candidates else 1.0 / search_limit
    mu_upper, peak_angle, angles, bounds = _upper_bound(lifted, critical_angles, floor, int(grid_points))
    if mu_lower > mu_upper * (1.0 + _BOUND_ROUNDOFF):
        raise RuntimeError(f"mu_margin: lower bound {mu_lower:.12g} above the certified upper bound {mu_upper:.12g}")
    t_upper = time.perf_counter()

    at_worst = accurate_max_multiplier(worst) if candidates else np.nan
    tolerance = FLOQUET_TOLERANCE * (1.0 - nominal)
    t_end = time.perf_counter()
    return MarginResult(
        mu_upper=float(mu_upper), mu_lower=mu_lower, margin=float(1.0 / mu_upper) if mu_upper > 0 else np.inf,
        bound_gap=float(max(0.0, mu_upper - mu_lower) / mu_upper) if mu_upper > 0 else 0.0,
        worst_delta=worst, critical_frequency_rad_s=float(omega_c_from_theta(angle, ltp.period)),
        critical_angle_rad=angle, floquet_max_multiplier_nominal=nominal,
        floquet_max_multiplier_at_worst=at_worst, floquet_confirmed=bool(abs(at_worst - 1.0) <= tolerance),
        floquet_tolerance=tolerance, n_h=disc.n_h, method=method, seconds=t_end - start, omega=ltp.omega,
        blades=ltp.blades, uncertain=ltp.uncertain, channels=ltp.channels, peak_angle_rad=peak_angle,
        angles_rad=angles, upper_bounds=bounds,
        timings=MarginTimings(lifting=t_lift - start, lower_bound=t_lower - t_nominal, upper_bound=t_upper - t_lower,
                              floquet=(t_nominal - t_lift) + (t_end - t_upper)))
