"""Lyapunov characteristic exponents (LCE) by the discrete QR method (spec 03).

For a fiducial trajectory ``x(t)`` of ``x' = f(x, t)``, the perturbations obey ``y' = J(t) y``.
Each step ``j`` (length ``h_j``) propagates an orthonormal basis ``Q`` (shape ``(n, q)``) with the
step's state transition matrix ``Y_j``, re-orthonormalises it with a thin QR whose signs are
fixed so that ``diag(R) > 0``, and accumulates ``log r_ii``; ``lambda_i = sum_j log r_jii / t``.
``q < n`` (economy size) gives the ``q`` leading exponents.

Step propagators (``method``):

- ``"cn"``: Crank-Nicolson, ``Y = (I - h/2 J)^-1 (I + h/2 J)``, the form of Tamer and Masarati
  (2016); second order, A-stable.
- ``"expm"``: ``Y = expm(J h)``.

``J`` is held constant over the step. Evaluating it at the end of the step (as the 2016 paper
does) or at its midpoint gives the same exponents to second order: the end-point choice is the
midpoint rule applied to the trajectory shifted by ``h/2``, and a time shift leaves Lyapunov
exponents unchanged.

Underdamped modes give pairs of exponents with equal values whose individual estimates converge
slowly and erratically; their average converges fast. Estimates closer than ``pair_tol`` (1/s)
are reported averaged, and ``paired_with`` says which were paired.

Units: time in s, exponents in 1/s (the time unit of ``dt``; nondimensional time gives
nondimensional exponents).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

from .floquet import expm_stack
from .model import Rotor, jacobian, ltp_matrices
from .simulate import RotorSimulator, SpeedProfile

METHODS = ("cn", "expm")
REGIMES = ("stable", "limit_cycle", "unstable", "unknown")

_GEQRF, _ORGQR, _GESV = lapack.get_lapack_funcs(("geqrf", "orgqr", "gesv"), dtype=np.float64)


# --- results ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class LCEResult:
    """Exponents accumulated over ``time`` seconds.

    ``exponents`` (q,) 1/s, descending, pair-averaged. ``raw_exponents`` (q,) 1/s, the same
    estimates before averaging, in the same (descending) order. ``paired_with`` (q,) int: the
    index of the partner an entry was averaged with, -1 if unpaired. ``log_sums`` (q,) and
    ``basis`` (n, q) are the accumulator state in basis-column order (pass the result as
    ``continue_from`` to carry on). ``history`` (m, q): the running raw estimates after each
    step, in basis-column order, when asked for.
    """

    exponents: np.ndarray
    raw_exponents: np.ndarray
    paired_with: np.ndarray
    time: float
    steps: int
    method: str
    log_sums: np.ndarray
    basis: np.ndarray
    history: np.ndarray | None = None


@dataclass(frozen=True)
class WindowEstimate:
    """The sliding-window reading of :class:`SlidingWindowLCE`.

    ``exponents``, ``raw_exponents``, ``paired_with`` as in :class:`LCEResult`, over the last
    ``window_s`` seconds (``sample_count`` steps). ``convergence_change`` (1/s): how much the
    largest exponent moved over the last quarter of the window (``|lambda_1(whole window) -
    lambda_1(its first three quarters)|``); ``converged`` is true once the window is full and that
    change is at most ``convergence_tol``. ``regime``: ``"unstable"`` if ``lambda_1 >
    zero_tol``, ``"stable"`` if ``lambda_1 < -zero_tol``, ``"limit_cycle"`` in between (a neutral
    direction: a limit cycle of a nonlinear system, or a marginal linear one), ``"unknown"``
    until converged. A bounded chaotic motion also reads ``"unstable"``: boundedness is not
    known here.
    """

    exponents: np.ndarray
    raw_exponents: np.ndarray
    paired_with: np.ndarray
    window_s: float
    sample_count: int
    converged: bool
    convergence_change: float
    regime: str
    zero_tol: float


# --- building blocks -------------------------------------------------------------------------

def step_propagators(jacobians, dt, method: str = "cn") -> np.ndarray:
    """One-step state transition matrices of ``y' = J y`` with ``J`` held over each step.

    ``jacobians`` (m, n, n) or (n, n); ``dt`` scalar or (m,) in s. Returns the same shape as
    ``jacobians``: ``(I - h/2 J)^-1 (I + h/2 J)`` for ``"cn"``, ``expm(J h)`` for ``"expm"``.
    """
    jac = np.asarray(jacobians, dtype=float)
    if jac.ndim not in (2, 3) or jac.shape[-1] != jac.shape[-2]:
        raise ValueError(f"jacobians: expected shape (m, n, n) or (n, n), got {jac.shape}")
    h = np.asarray(dt, dtype=float)
    if h.ndim > 1 or (h.ndim == 1 and (jac.ndim != 3 or h.shape[0] != jac.shape[0])):
        raise ValueError(f"dt: expected a scalar or one value per Jacobian, got shape {h.shape}")
    if not np.all(np.isfinite(h)) or np.any(h <= 0):
        raise ValueError("dt: time steps must be finite and positive")
    if not np.all(np.isfinite(jac)):
        raise ValueError("jacobians: must be finite")
    h = h[..., None, None] if h.ndim == 1 else h
    if method == "cn":
        # (I - cJ)^-1 (I + cJ) = 2 (I - cJ)^-1 - I: one inverse instead of a solve with a product.
        eye = np.eye(jac.shape[-1])
        return 2.0 * np.linalg.inv(eye - 0.5 * h * jac) - eye
    if method == "expm":
        # grstab's batched exponential: scipy's expm on a stack is far slower when BLAS is threaded
        return expm_stack(h * jac)
    raise ValueError(f"method: {method!r} is not one of {METHODS}")


def positive_qr(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thin QR of ``z`` (n, q), ``q <= n``, with ``diag(R) > 0``: returns ``Q`` (n, q), ``R`` (q, q)."""
    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or z.shape[1] > z.shape[0]:
        raise ValueError(f"z: expected a tall (n, q) matrix, got shape {z.shape}")
    q_mat, diag, r_mat = _householder(z.copy(), with_r=True)
    return q_mat, r_mat


def _householder(z: np.ndarray, with_r: bool = False):
    """LAPACK thin QR of ``z`` (n, q; overwritten), signs fixed: ``(Q, diag(R) > 0, R or None)``.

    Flipping column k of Q together with row k of R leaves ``Q R`` unchanged; it keeps the basis
    continuous from step to step (``diag(R)`` would otherwise flip sign at random).
    """
    a, tau, _, info = _GEQRF(z, overwrite_a=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"geqrf failed (info={info})")
    q = a.shape[1]
    signs = np.copysign(1.0, a.diagonal())
    diag = a.diagonal() * signs
    r_mat = np.triu(a[:q]) * signs[:, None] if with_r else None
    q_mat, _, info = _ORGQR(a, tau, overwrite_a=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"orgqr failed (info={info})")
    q_mat *= signs
    return q_mat, diag, r_mat


def _qr_sweep(propagators: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Propagate ``basis`` (n, q) through ``propagators`` (m, n, n) with a QR after every step.

    Returns the final basis and ``diag(R_j)`` of every step, shape (m, q).
    """
    diags = np.empty((propagators.shape[0], basis.shape[1]))
    for j, y in enumerate(propagators):
        # Fortran order lets geqrf work in place instead of copying.
        basis, diags[j], _ = _householder(np.asfortranarray(y @ basis))
    return basis, diags


def _logs(diags: np.ndarray, first_step: int) -> np.ndarray:
    """``log diag(R)`` (m, q); a zero, NaN or infinite diagonal means the step was unusable."""
    if not (diags.min() > 0.0 and diags.max() < np.inf):  # also False for NaN
        bad = ~((diags > 0.0) & (diags < np.inf))
        raise ValueError(f"step {first_step + int(np.argmax(np.atleast_2d(bad).any(axis=1)))}: the propagated basis "
                         "lost rank or overflowed (singular or non-finite step propagator or Jacobian)")
    return np.log(diags)


def initial_basis(n_states: int, n_exponents: int | None = None) -> np.ndarray:
    """A fixed, generic orthonormal start basis, shape (n, q).

    Not the identity: with a decoupled (e.g. diagonal) system, ``e_1 .. e_q`` would never leave
    their own coordinates and the economy method would miss a larger exponent elsewhere.
    """
    q = _n_exponents(n_states, n_exponents)
    rng = np.random.default_rng(20160201)
    basis, _ = positive_qr(rng.standard_normal((n_states, n_states)))
    # The first q columns of the full basis: the thin QR of those columns is exactly the leading
    # block of the full QR, so economy and full runs agree to round-off on the leading exponents.
    return np.asfortranarray(basis[:, :q])


def _n_exponents(n_states, n_exponents) -> int:
    if int(n_states) != n_states or n_states < 1:
        raise ValueError(f"n_states: must be a positive integer, got {n_states}")
    if n_exponents is None:
        return int(n_states)
    if int(n_exponents) != n_exponents or not 1 <= n_exponents <= n_states:
        raise ValueError(f"n_exponents: must be an integer in 1..{n_states}, got {n_exponents}")
    return int(n_exponents)


def _scale_ratio(state_scale, n: int) -> np.ndarray | None:
    """``d_i / d_j`` (n, n) for the similarity ``D M D^-1``, ``D = diag(state_scale)``; None if unscaled."""
    if state_scale is None:
        return None
    d = np.asarray(state_scale, dtype=float)
    if d.shape != (n,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ValueError(f"state_scale: expected {n} finite positive values, got {d.tolist()}")
    return d[:, None] / d[None, :]


def rotor_state_scale(rotor: Rotor, omega: float | None = None) -> np.ndarray:
    """Energy-like diagonal scaling of the rotor state, shape (2n,), units sqrt(J) per state unit.

    Position ``i`` is scaled by ``sqrt(K_ii)`` (hub spring; blade ``K_k + a S_k Omega^2``), rate
    ``i`` by ``sqrt(M_ii)``, so every scaled component is in sqrt(J) and an undamped mode keeps a
    nearly constant norm. Exponents do not depend on a constant change of coordinates, but the
    finite-window estimates do: in raw SI units (m next to rad, rates ~Omega times the angles) a
    vector's norm swings by large factors over each cycle and short windows are dominated by
    it. A coordinate with no stiffness takes ``M_ii Omega^2`` (``Omega`` or 1 rad/s if 0).
    """
    omega = rotor.omega_nominal if omega is None else float(omega)
    mass, _, stiffness = ltp_matrices(rotor, 0.0, omega)
    k, m = np.diag(stiffness), np.diag(mass)
    k = np.where(k > 0.0, k, m * (omega if omega > 0 else 1.0) ** 2)
    return np.sqrt(np.concatenate([k, m]))


def pair_average(estimates, pair_tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sort ``estimates`` (q,) descending and average neighbours closer than ``pair_tol`` (1/s).

    Pairs are taken greedily from the top (of three near-equal values the first two are paired).
    Returns ``(averaged, sorted_raw, paired_with)``, all (q,); ``paired_with[i]`` is the index of
    i's partner in the sorted order, -1 if unpaired.
    """
    if not np.isfinite(pair_tol) or pair_tol < 0:
        raise ValueError(f"pair_tol: must be finite and >= 0, got {pair_tol}")
    raw = np.sort(np.asarray(estimates, dtype=float))[::-1]
    averaged = raw.copy()
    paired_with = np.full(raw.shape[0], -1, dtype=int)
    i = 0
    while i < raw.shape[0] - 1:
        if raw[i] - raw[i + 1] <= pair_tol:
            averaged[i] = averaged[i + 1] = 0.5 * (raw[i] + raw[i + 1])
            paired_with[i], paired_with[i + 1] = i + 1, i
            i += 2
        else:
            i += 1
    return averaged, raw, paired_with


# --- batch forms -----------------------------------------------------------------------------

DEFAULT_PAIR_TOL = 0.02  # 1/s


def lce_from_propagators(propagators, dt, n_exponents: int | None = None, *, basis=None,
                         continue_from: LCEResult | None = None, pair_tol: float = DEFAULT_PAIR_TOL,
                         history: bool = False, state_scale=None, method: str = "stm") -> LCEResult:
    """Exponents from precomputed one-step STMs ``propagators`` (m, n, n), ``dt`` scalar or (m,) s.

    ``basis`` (n, q) is the start basis (orthonormalised; default :func:`initial_basis`); to
    discard an alignment transient, pass the ``basis`` of a run over the first steps.
    ``continue_from`` carries on an earlier result (its basis, sums and time). ``state_scale``
    (n,): run the QR in the coordinates ``D y``, ``D = diag(state_scale)`` (same exponents,
    smaller finite-time fluctuations; see :func:`rotor_state_scale`); ``basis`` is in them.
    """
    ys = np.asarray(propagators, dtype=float)
    if ys.ndim != 3 or ys.shape[1] != ys.shape[2]:
        raise ValueError(f"propagators: expected shape (m, n, n), got {ys.shape}")
    m, n = ys.shape[0], ys.shape[1]
    ratio = _scale_ratio(state_scale, n)
    if ratio is not None:
        ys = ys * ratio
    h = np.asarray(dt, dtype=float)
    if h.shape not in ((), (m,)):
        raise ValueError(f"dt: expected a scalar or {m} values, got shape {h.shape}")
    h = np.broadcast_to(h, (m,))
    if not np.all(np.isfinite(h)) or np.any(h <= 0):
        raise ValueError("dt: time steps must be finite and positive")
    if continue_from is not None:
        if basis is not None:
            raise ValueError("basis: give either basis or continue_from, not both")
        if continue_from.basis.shape[0] != n:
            raise ValueError(f"continue_from: basis has {continue_from.basis.shape[0]} states, propagators {n}")
        q_mat, sums = continue_from.basis, continue_from.log_sums.copy()
        t0, steps0 = continue_from.time, continue_from.steps
    else:
        if basis is None:
            q_mat = initial_basis(n, n_exponents)
        else:
            b = np.asarray(basis, dtype=float)
            if b.ndim != 2 or b.shape[0] != n or b.shape[1] > n:
                raise ValueError(f"basis: expected shape ({n}, q) with q <= {n}, got {b.shape}")
            q_mat, _ = positive_qr(b)
        sums, t0, steps0 = np.zeros(q_mat.shape[1]), 0.0, 0
    q_mat, diags = _qr_sweep(ys, q_mat)
    logs = _logs(diags, steps0)
    sums = sums + logs.sum(axis=0)
    time = t0 + float(h.sum())
    running = None
    if history:
        running = (continue_from.log_sums if continue_from is not None else 0.0) + np.cumsum(logs, axis=0)
        running = running / (t0 + np.cumsum(h))[:, None]
    averaged, raw, paired = pair_average(sums / time, pair_tol)
    return LCEResult(exponents=averaged, raw_exponents=raw, paired_with=paired, time=time,
                     steps=steps0 + m, method=method, log_sums=sums, basis=q_mat, history=running)


def lce_along_trajectory(jacobians, dt, n_exponents: int | None = None, *, method: str = "cn",
                         basis=None, continue_from: LCEResult | None = None,
                         pair_tol: float = DEFAULT_PAIR_TOL, history: bool = False,
                         state_scale=None) -> LCEResult:
    """Exponents along a trajectory given by its Jacobians ``jacobians`` (m, n, n), one per step
    (e.g. ``grstab.model.jacobian`` at each step's end), ``dt`` scalar or (m,) in s. Other
    arguments as in :func:`lce_from_propagators`."""
    return lce_from_propagators(step_propagators(jacobians, dt, method), dt, n_exponents, basis=basis,
                                continue_from=continue_from, pair_tol=pair_tol, history=history,
                                state_scale=state_scale, method=method)


def lce_linear(a_of_t, duration: float, dt: float, n_exponents: int | None = None, *,
               t0: float = 0.0, transient: float = 0.0, method: str = "cn", vectorized: bool = False,
               pair_tol: float = DEFAULT_PAIR_TOL, history: bool = False, state_scale=None,
               chunk_steps: int = 4096) -> LCEResult:
    """Exponents of the linear time-varying system ``y' = A(t) y``, averaged over
    ``[t0 + transient, t0 + transient + duration]`` (s).

    ``a_of_t(t)`` returns ``A`` (n, n) at time ``t`` (s), or (m, n, n) for an array ``t`` when
    ``vectorized``; it is sampled at step midpoints. During the first ``transient`` seconds the
    basis only aligns itself with the leading directions (nothing is accumulated), which removes
    the ``O(1/t)`` start-up bias. The work goes in chunks of ``chunk_steps`` steps.
    """
    n_steps, n_transient = _step_counts(duration, transient, dt)

    def jacobians(start, stop):
        mid = t0 + dt * (np.arange(start, stop) + 0.5)
        return np.asarray(a_of_t(mid) if vectorized else [a_of_t(t) for t in mid], dtype=float)

    return _lce_chunked(jacobians, n_transient, n_transient + n_steps, dt, n_exponents, method=method,
                        pair_tol=pair_tol, history=history, state_scale=state_scale, chunk_steps=chunk_steps)


def _step_counts(duration: float, transient: float, dt: float) -> tuple[int, int]:
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(duration) and duration >= dt):
        raise ValueError(f"duration, dt: need 0 < dt <= duration, got duration={duration}, dt={dt}")
    if not (np.isfinite(transient) and transient >= 0):
        raise ValueError(f"transient: must be finite and >= 0, got {transient}")
    return int(round(duration / dt)), int(round(transient / dt))


def _lce_chunked(jacobians, n_transient: int, n_total: int, dt: float, n_exponents, *, method, pair_tol,
                 history, state_scale, chunk_steps, propagators=None) -> LCEResult:
    """Drive :func:`lce_along_trajectory` over steps ``[0, n_total)`` in chunks, the first
    ``n_transient`` steps only aligning the basis. ``jacobians(start, stop)`` -> (stop-start, n, n);
    or, with ``propagators(start, stop)`` (the steps' STMs), :func:`lce_from_propagators`."""
    if int(chunk_steps) != chunk_steps or chunk_steps < 1:
        raise ValueError(f"chunk_steps: must be a positive integer, got {chunk_steps}")

    def run(start, stop, **options):
        if propagators is not None:
            return lce_from_propagators(propagators(start, stop), dt, n_exponents, method=method, **options)
        return lce_along_trajectory(jacobians(start, stop), dt, n_exponents, method=method, **options)

    basis, result, runs = None, None, []
    for start in range(0, n_transient, chunk_steps):
        part = run(start, min(start + chunk_steps, n_transient), basis=basis, state_scale=state_scale)
        basis = part.basis
    for start in range(n_transient, n_total, chunk_steps):
        result = run(start, min(start + chunk_steps, n_total), basis=basis if result is None else None,
                     continue_from=result, pair_tol=pair_tol, history=history, state_scale=state_scale)
        runs.append(result.history)
    if history and len(runs) > 1:
        result = LCEResult(**{**result.__dict__, "history": np.concatenate(runs)})
    return result


@dataclass(frozen=True)
class TrajectoryLCE:
    """Exponents along a simulated trajectory: ``lce`` plus the trajectory itself, ``t`` (m+1,)
    (s for the rotor) and ``states`` (m+1, n), transient included."""

    lce: LCEResult
    t: np.ndarray
    states: np.ndarray


RotorLCE = TrajectoryLCE  # the rotor's name for it


def rotor_lce(rotor: Rotor, state0, duration: float, dt: float, n_exponents: int | None = None, *,
              omega: float | None = None, transient: float = 0.0, substeps: int = 1, method: str = "cn",
              pair_tol: float = DEFAULT_PAIR_TOL, history: bool = False,
              chunk_steps: int = 4096) -> RotorLCE:
    """Simulate the nonlinear model (:class:`grstab.simulate.RotorSimulator`: RK4, ``substeps``
    per ``dt``, no excitation or noise) at constant speed ``omega`` (default
    ``rotor.omega_nominal``) from ``state0`` (2n,) for ``transient + duration`` s, and accumulate
    the exponents over the last ``duration`` s with the model Jacobian at the end of each step,
    in the coordinates of :func:`rotor_state_scale`."""
    omega = rotor.omega_nominal if omega is None else float(omega)
    n_steps, n_transient = _step_counts(duration, transient, dt)
    speed = SpeedProfile(omega)
    simulator = RotorSimulator(rotor, dt, speed=speed, substeps=substeps, initial_state=state0)
    states = simulator.step(n_transient + n_steps + 1).state
    t = dt * np.arange(states.shape[0])

    def jacobians(start, stop):  # step j ends at sample j + 1
        return jacobian(rotor, states[start + 1:stop + 1], speed.azimuth(t[start + 1:stop + 1]), omega)

    result = _lce_chunked(jacobians, n_transient, n_transient + n_steps, dt, n_exponents, method=method,
                          pair_tol=pair_tol, history=history, state_scale=rotor_state_scale(rotor, omega),
                          chunk_steps=chunk_steps)
    return RotorLCE(lce=result, t=t, states=states)


TRAJECTORY_METHODS = METHODS + ("rk4",)
"""Step propagators of :func:`system_lce`: ``"rk4"`` is the exact derivative of the RK4 step that
makes the trajectory (the stages' Jacobians chained), so the exponents are those of the discrete
trajectory itself: a limit cycle's zero exponent is zero at any step, where ``"cn"`` and
``"expm"`` (the Jacobian held over the step) carry a second-order bias."""


def _rk4_tangents(system, t, states, stages, dt) -> np.ndarray:
    """``d x_{j+1} / d x_j`` of RK4 steps from ``t`` (m,), ``states`` (m, n) with the stage states
    ``stages`` (m, 3, n) (``x + h k1/2``, ``x + h k2/2``, ``x + h k3``); shape (m, n, n)."""
    eye = np.eye(states.shape[-1])
    k1 = system.jacobian(t, states)
    k2 = system.jacobian(t + 0.5 * dt, stages[:, 0]) @ (eye + 0.5 * dt * k1)
    k3 = system.jacobian(t + 0.5 * dt, stages[:, 1]) @ (eye + 0.5 * dt * k2)
    k4 = system.jacobian(t + dt, stages[:, 2]) @ (eye + dt * k3)
    return eye + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def system_lce(system, state0, duration: float, dt: float, n_exponents: int | None = None, *,
               transient: float = 0.0, method: str = "rk4", pair_tol: float = DEFAULT_PAIR_TOL,
               history: bool = False, state_scale=None, chunk_steps: int = 4096) -> TrajectoryLCE:
    """Exponents along a trajectory of any system ``x' = f(t, x)`` (the protocol of
    :mod:`grstab.systems`: ``n_states``, ``rhs(t, x)`` and ``jacobian(t, x)``, vectorised over a
    leading axis of ``x`` with ``t`` of shape (m,)).

    The trajectory is integrated by fixed-step RK4 (``dt``, in the system's time unit) from
    ``state0`` (n,) at ``t = 0`` for ``transient + duration``; the exponents (1 / time unit) are
    accumulated over the last ``duration``. ``method`` (:data:`TRAJECTORY_METHODS`): ``"rk4"``
    (default) propagates with the derivative of each RK4 step; ``"cn"``/``"expm"`` with the
    Jacobian at the end of each step, as :func:`rotor_lce`. ``state_scale`` (n,): QR coordinates
    ``D y`` (default: the system's own ``state_scale`` attribute if it has one, else none).
    """
    if method not in TRAJECTORY_METHODS:
        raise ValueError(f"method: {method!r} is not one of {TRAJECTORY_METHODS}")
    n_steps, n_transient = _step_counts(duration, transient, dt)
    state = np.asarray(state0, dtype=float)
    if state.shape != (system.n_states,) or not np.all(np.isfinite(state)):
        raise ValueError(f"state0: expected {system.n_states} finite values, got shape {state.shape}")
    total = n_transient + n_steps
    states = np.empty((total + 1, state.shape[0]))
    stages = np.empty((total, 3, state.shape[0])) if method == "rk4" else None
    states[0] = state
    half = 0.5 * dt
    for j in range(total):  # classical RK4 (grstab.simulate), keeping the stage states
        t = j * dt
        k1 = system.rhs(t, state)
        x2 = state + half * k1
        k2 = system.rhs(t + half, x2)
        x3 = state + half * k2
        k3 = system.rhs(t + half, x3)
        x4 = state + dt * k3
        state = state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + system.rhs(t + dt, x4))
        states[j + 1] = state
        if stages is not None:
            stages[j] = (x2, x3, x4)
    if not np.all(np.isfinite(states[-1])):
        raise ValueError(f"system {system.name!r}: the trajectory diverged (non-finite state); reduce dt or the "
                         "initial state")
    t_all = dt * np.arange(total + 1)

    def jacobians(start, stop):  # step j ends at sample j + 1
        return system.jacobian(t_all[start + 1:stop + 1], states[start + 1:stop + 1])

    def tangents(start, stop):
        return _rk4_tangents(system, t_all[start:stop], states[start:stop], stages[start:stop], dt)

    if state_scale is None:
        state_scale = getattr(system, "state_scale", None)
    result = _lce_chunked(jacobians, n_transient, total, dt, n_exponents, method=method, pair_tol=pair_tol,
                          history=history, state_scale=state_scale, chunk_steps=chunk_steps,
                          propagators=tangents if method == "rk4" else None)
    return TrajectoryLCE(lce=result, t=t_all, states=states)


# --- streaming form --------------------------------------------------------------------------

class SlidingWindowLCE:
    """Exponents over a sliding window of the last ``window_steps`` steps, one step per push.

    The QR basis runs continuously from the first push (it is never restarted per window, or
    the alignment transient would dominate every window); each step's ``log r_ii`` goes into a
    ring buffer and :meth:`estimate` reports ``sum over the window / window length``.

    Parameters: ``n_states`` n; ``n_exponents`` q (None: all n); ``window_steps`` W; ``method``
    ``"cn"`` or ``"expm"``; ``pair_tol`` (1/s, see :func:`pair_average`); ``zero_tol`` (1/s):
    ``|lambda_1| <= zero_tol`` reads as a neutral direction (``"limit_cycle"``);
    ``convergence_tol`` (1/s) for ``converged``; ``gap_factor``: a step longer than
    ``gap_factor`` times the nominal step (``nominal_dt``, default the first pushed ``dt``) is a
    gap in the data: it is not propagated (the Jacobian over it is unknown), the window is
    emptied and refills from the next step on, and the basis is kept. ``state_scale`` (n,): run
    in the coordinates ``D y`` (:func:`rotor_state_scale` for the rotor; short windows need it).
    """

    def __init__(self, n_states: int, n_exponents: int | None = None, window_steps: int = 2000, *,
                 method: str = "cn", pair_tol: float = DEFAULT_PAIR_TOL, zero_tol: float = 0.01,
                 convergence_tol: float = 0.01, gap_factor: float = 5.0, nominal_dt: float | None = None,
                 state_scale=None, basis=None):
        q = _n_exponents(n_states, n_exponents)
        if int(window_steps) != window_steps or window_steps < 4:
            raise ValueError(f"window_steps: must be an integer >= 4, got {window_steps}")
        if method not in METHODS:
            raise ValueError(f"method: {method!r} is not one of {METHODS}")
        pair_average(np.zeros(1), pair_tol)  # validates pair_tol
        for name, value in (("zero_tol", zero_tol), ("convergence_tol", convergence_tol)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name}: must be finite and >= 0, got {value}")
        if not np.isfinite(gap_factor) or gap_factor <= 1.0:
            raise ValueError(f"gap_factor: must be finite and > 1, got {gap_factor}")
        if nominal_dt is not None and (not np.isfinite(nominal_dt) or nominal_dt <= 0):
            raise ValueError(f"nominal_dt: must be finite and positive, got {nominal_dt}")
        self.n_states, self.n_exponents, self.window_steps = int(n_states), q, int(window_steps)
        self.method, self.pair_tol, self.zero_tol = method, float(pair_tol), float(zero_tol)
        self.convergence_tol, self.gap_factor = float(convergence_tol), float(gap_factor)
        self.nominal_dt = None if nominal_dt is None else float(nominal_dt)
        if basis is None:
            self._basis = initial_basis(self.n_states, q)
        else:
            b = np.asarray(basis, dtype=float)
            if b.shape != (self.n_states, q):
                raise ValueError(f"basis: expected shape ({self.n_states}, {q}), got {b.shape}")
            self._basis, _ = positive_qr(b)
        self._ratio = _scale_ratio(state_scale, self.n_states)
        self._eye = np.eye(self.n_states)
        self._square = (self.n_states, self.n_states)
        self._logs = np.zeros((self.window_steps, q))
        self._dts = np.zeros(self.window_steps)
        self._head = 0  # next slot to write
        self._count = 0
        self.total_steps = 0
        self.gap_count = 0

    @property
    def basis(self) -> np.ndarray:
        """The current orthonormal basis, (n, q) (a copy)."""
        return self._basis.copy()

    @property
    def sample_count(self) -> int:
        return self._count

    def reset(self, restart_basis: bool = False) -> None:
        """Empty the window (and, if ``restart_basis``, go back to the start basis)."""
        self._head = self._count = 0
        if restart_basis:
            self._basis = initial_basis(self.n_states, self.n_exponents)

    def _accept(self, dt: float) -> bool:
        """Validate ``dt``; False (and the window emptied) if the step is a gap."""
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt: must be finite and positive, got {dt}")
        if self.nominal_dt is None:
            self.nominal_dt = float(dt)
        if dt > self.gap_factor * self.nominal_dt:
            self.gap_count += 1
            self.reset()
            return False
        return True

    def push(self, jacobian, dt: float) -> bool:
        """Advance one step of ``dt`` s with the Jacobian ``jacobian`` (n, n) held over it.

        Returns False if the step was a gap (see the class docstring), True otherwise. A
        non-finite Jacobian raises ValueError and leaves the state untouched.
        """
        jac = np.asarray(jacobian, dtype=float)
        if jac.shape != self._square:
            raise ValueError(f"jacobian: expected shape {self._square}, got {jac.shape}")
        if not self._accept(dt):
            return False
        if self._ratio is not None:
            jac = jac * self._ratio
        if self.method == "cn":
            # Y Q = 2 (I - h/2 J)^-1 Q - Q: one LU solve, no product with J.
            _, _, z, info = _GESV(self._eye - (0.5 * dt) * jac, self._basis)
            if info < 0:
                raise np.linalg.LinAlgError(f"gesv failed (info={info})")
            z *= 2.0
            z -= self._basis
        else:
            z = np.asfortranarray(scipy.linalg.expm(dt * jac) @ self._basis)
        self._step(z, dt)
        return True

    def push_propagator(self, propagator, dt: float) -> bool:
        """Advance one step of ``dt`` s with a precomputed one-step STM ``propagator`` (n, n)."""
        y = np.asarray(propagator, dtype=float)
        if y.shape != self._square:
            raise ValueError(f"propagator: expected shape {self._square}, got {y.shape}")
        if not self._accept(dt):
            return False
        if self._ratio is not None:
            y = y * self._ratio
        self._step(np.asfortranarray(y @ self._basis), dt)
        return True

    def _step(self, z: np.ndarray, dt: float) -> None:
        """QR of the propagated basis ``z`` (n, q), then record the step (ring buffer slot)."""
        basis, diag, _ = _householder(z)
        logs = _logs(diag, self.total_steps)
        self._basis = basis
        self._logs[self._head] = logs
        self._dts[self._head] = dt
        self._head = (self._head + 1) % self.window_steps
        self._count = min(self._count + 1, self.window_steps)
        self.total_steps += 1

    def push_many(self, jacobians, dts) -> int:
        """Advance ``m`` steps at once: ``jacobians`` (m, n, n), ``dts`` scalar or (m,) s.

        The same as ``m`` calls of :meth:`push` (gaps included), with the step propagators built
        in one vectorised call. Returns the number of steps used (gaps excluded).
        """
        jac = np.asarray(jacobians, dtype=float)
        if jac.ndim != 3 or jac.shape[1:] != (self.n_states, self.n_states):
            raise ValueError(f"jacobians: expected shape (m, {self.n_states}, {self.n_states}), got {jac.shape}")
        h = np.asarray(dts, dtype=float)
        if h.shape not in ((), (jac.shape[0],)):
            raise ValueError(f"dts: expected a scalar or {jac.shape[0]} values, got shape {h.shape}")
        h = np.broadcast_to(h, (jac.shape[0],))
        if not np.all(np.isfinite(h)) or np.any(h <= 0):
            raise ValueError("dts: time steps must be finite and positive")
        if jac.shape[0] == 0:
            return 0
        if self._ratio is not None:
            jac = jac * self._ratio
        if self.nominal_dt is None:
            self.nominal_dt = float(h[0])
        used = 0
        # Split at gaps: each gap empties the window and is skipped.
        gaps = np.flatnonzero(h > self.gap_factor * self.nominal_dt)
        for start, stop in zip(np.r_[0, gaps + 1], np.r_[gaps, jac.shape[0]]):
            if stop < jac.shape[0]:
                self.gap_count += 1
            if stop > start:
                ys = step_propagators(jac[start:stop], h[start:stop], self.method)
                basis, diags = _qr_sweep(ys, self._basis)
                logs = _logs(diags, self.total_steps)
                self._basis = basis
                self._record(logs, h[start:stop])
                used += stop - start
            if stop < jac.shape[0]:
                self.reset()
        return used

    def _record(self, logs: np.ndarray, dts: np.ndarray) -> None:
        """Write per-step ``log r_ii`` (k, q) and step lengths (k,) into the ring buffer."""
        k, w = logs.shape[0], self.window_steps
        self.total_steps += k
        if k >= w:
            logs, dts, k = logs[-w:], dts[-w:], w
        slots = (self._head + np.arange(k)) % w
        self._logs[slots] = logs
        self._dts[slots] = dts
        self._head = (self._head + k) % w
        self._count = min(self._count + k, w)

    def estimate(self) -> WindowEstimate:
        """The current window reading (see :class:`WindowEstimate`)."""
        q, count, w = self.n_exponents, self._count, self.window_steps
        if count == 0:
            nan = np.full(q, np.nan)
            return WindowEstimate(nan, nan.copy(), np.full(q, -1), 0.0, 0, False, np.nan, "unknown",
                                  self.zero_tol)
        # Valid slots are [0, count) until the buffer first wraps, then all of it; the order does
        # not matter for the sums, only the newest quarter has to be picked out.
        log_sum = self._logs[:count].sum(axis=0)
        window_s = float(self._dts[:count].sum())
        k = count - (3 * count) // 4
        stop = self._head if self._head > 0 else count
        if stop >= k:
            recent = np.s_[stop - k:stop]
            recent_logs, recent_s = self._logs[recent].sum(axis=0), self._dts[recent].sum()
        else:  # the newest quarter wraps around the end of the buffer
            recent_logs = self._logs[:stop].sum(axis=0) + self._logs[w - (k - stop):].sum(axis=0)
            recent_s = self._dts[:stop].sum() + self._dts[w - (k - stop):].sum()
        averaged, raw, paired = pair_average(log_sum / window_s, self.pair_tol)
        if k < count:
            # the older part of the window, in the full window's order and pairing: a double
            # exponent's two columns trade growth as the basis turns within the pair, so only
            # their mean is comparable between sub-windows
            order = np.argsort(-log_sum, kind="stable")
            early = ((log_sum - recent_logs) / (window_s - recent_s))[order]
            partner = paired[0]
            leading = early[0] if partner < 0 else 0.5 * (early[0] + early[partner])
            change = float(abs(averaged[0] - leading))
        else:
            change = np.nan
        converged = bool(count == w and change <= self.convergence_tol)
        return WindowEstimate(exponents=averaged, raw_exponents=raw, paired_with=paired, window_s=window_s,
                              sample_count=count, converged=converged, convergence_change=change,
                              regime=self._regime(averaged[0], converged), zero_tol=self.zero_tol)

    def _regime(self, largest: float, converged: bool) -> str:
        if not converged:
            return "unknown"
        if largest > self.zero_tol:
            return "unstable"
        if largest < -self.zero_tol:
            return "stable"
        return "limit_cycle"
