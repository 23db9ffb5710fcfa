"""Floquet analysis of linear time-periodic systems ``s' = A(t) s`` (spec 02, section 2.2).

The monodromy matrix ``R = Phi(T, 0)`` is computed three ways:

- :func:`ltp_monodromy`: accurate adaptive integration of ``Phi' = A(t) Phi`` over one period
  (DOP853; any ``A(t)`` given one time at a time: the general reference);
- :func:`magnus_monodromy`, behind :func:`monodromy` for the rotor: the same accuracy from a
  sixth-order Magnus integrator on fixed steps, ``A(t)`` evaluated at all the steps' Gauss
  nodes at once, the step doubled until two results agree (about 5x faster than DOP853 for the
  12-state rotor: the monitor's Floquet checks);
- :func:`switched_monodromy`: the switched approximation ``R_a = prod_{k = n_h-1 .. 0} expm(A_k h)``
  with ``A`` held constant on each sub-interval, batched over any leading dimensions (many
  parameter points at once) with a numpy scaling-and-squaring Taylor exponential on stacks
  (:func:`expm_stack`).

The characteristic multipliers are the eigenvalues of ``R``; the system is exponentially stable
iff all have modulus < 1. Floquet exponents are ``log(mu) / T`` (1/s); their real parts are the
Lyapunov exponents of the linear system.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from .model import Rotor, state_matrix

# Taylor polynomial of degree 12, applied where ||x||_1 <= theta: there the truncation error
# ||x||^13 / 13! is below the unit roundoff 2^-53.
_TAYLOR_DEGREE = 12
_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(_TAYLOR_DEGREE + 1))
_TAYLOR_THETA = (math.factorial(_TAYLOR_DEGREE + 1) * 2.0**-53) ** (1.0 / (_TAYLOR_DEGREE + 1))  # 0.336

# Matrices per batched chunk in switched_monodromy (and grstab.lifting.closed_loop_product): a few
# hundred keep the temporaries of the Taylor evaluation in cache (0.3 MB per array for 256
# blocks of 12 x 12) while amortising numpy's per-call overhead; the whole stack of a large grid
# would take gigabytes. Measure with `python bench/bench_floquet_grid.py --chunk N`.
BATCH_CHUNK_MATRICES = 256


def expm_stack(a) -> np.ndarray:
    """Matrix exponential of every matrix of a stack ``a`` (shape ``(..., n, n)``, real or complex).

    Scaling and squaring with a degree-12 Taylor polynomial: each matrix is scaled by ``2^-s`` (``s``
    per matrix, from its 1-norm) into the range where the polynomial is exact to the unit roundoff,
    the polynomial is evaluated by Paterson-Stockmeyer (5 matrix products), then squared ``s`` times.
    Only batched matrix products: numpy's batched ``solve``, which a Pade approximant needs, costs
    more than the whole Taylor evaluation for 12 x 12 blocks (bench/bench_floquet_grid.py).
    """
    a = np.asarray(a)
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"a: expected a stack of square matrices (..., n, n), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("a: matrices must be finite")
    if a.ndim == 2:
        return expm_stack(a[None])[0]
    norm1 = np.abs(a).sum(axis=-2).max(axis=-1)
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norm1, 1e-300) / _TAYLOR_THETA))).astype(int)
    x = a / np.ldexp(1.0, squarings)[..., None, None]
    c, diag = _TAYLOR, np.arange(a.shape[-1])
    x2 = x @ x
    x3 = x2 @ x
    x4 = x2 @ x2

    def block(j):  # c[4j] I + c[4j+1] x + c[4j+2] x^2 + c[4j+3] x^3
        out = c[4 * j + 1] * x + c[4 * j + 2] * x2 + c[4 * j + 3] * x3
        out[..., diag, diag] += c[4 * j]
        return out

    r = block(0) + x4 @ (block(1) + x4 @ (block(2) + c[12] * x4))
    for i in range(int(squarings.max(initial=0))):
        todo = squarings > i
        r = r @ r if todo.all() else np.where(todo[..., None, None], r @ r, r)
    return r


def ordered_product(stack) -> np.ndarray:
    """``stack[..., m-1, :, :] @ ... @ stack[..., 0, :, :]`` for a stack of shape ``(..., m, n, n)``.

    The time-ordered product (later factors on the left), by pairwise reduction: ``log2(m)``
    batched matrix products instead of ``m`` sequential ones.
    """
    stack = np.asarray(stack)
    if stack.ndim < 3 or stack.shape[-1] != stack.shape[-2] or stack.shape[-3] < 1:
        raise ValueError(f"stack: expected shape (..., m >= 1, n, n), got {stack.shape}")
    while stack.shape[-3] > 1:
        m = stack.shape[-3]
        even = m - m % 2
        pairs = stack[..., 1:even:2, :, :] @ stack[..., 0:even:2, :, :]
        stack = np.concatenate([pairs, stack[..., even:, :, :]], axis=-3) if m % 2 else pairs
    return stack[..., 0, :, :]


def switched_monodromy(a_stack, h) -> np.ndarray:
    """Switched approximation of the monodromy, ``prod_{k = n_h-1 .. 0} expm(A_k h)``.

    ``a_stack``: shape ``(..., n_h, n, n)``, the state matrix held on each of the ``n_h``
    sub-intervals (1/s). ``h``: the sub-interval length (s), a scalar or an array broadcastable
    to the leading dimensions ``a_stack.shape[:-3]`` (one step per parameter point, e.g. when the
    rotor speed, hence the period, varies). Returns shape ``(..., n, n)``.
    """
    a_stack = np.asarray(a_stack, dtype=float)
    if a_stack.ndim < 3 or a_stack.shape[-1] != a_stack.shape[-2]:
        raise ValueError(f"a_stack: expected shape (..., n_h, n, n), got {a_stack.shape}")
    lead = a_stack.shape[:-3]
    try:
        h = np.broadcast_to(np.asarray(h, dtype=float), lead)
    except ValueError:
        raise ValueError(f"h: shape {np.shape(h)} does not broadcast to the leading dimensions {lead}") from None
    if not np.all(np.isfinite(h)) or np.any(h <= 0.0):
        raise ValueError("h: the sub-interval length must be finite and positive")
    n_h, n = a_stack.shape[-3], a_stack.shape[-1]
    flat_a = a_stack.reshape((-1, n_h, n, n))
    flat_h = h.reshape(-1)
    out = np.empty((flat_a.shape[0], n, n))
    per_chunk = max(1, BATCH_CHUNK_MATRICES // n_h)
    for start in range(0, flat_a.shape[0], per_chunk):
        part = slice(start, start + per_chunk)
        out[part] = ordered_product(expm_stack(flat_a[part] * flat_h[part, None, None, None]))
    return out.reshape(lead + (n, n))


def ltp_monodromy(a_of_t: Callable[[float], np.ndarray], period: float, n: int, rtol: float = 1e-10,
                  t0: float = 0.0) -> np.ndarray:
    """Monodromy ``Phi(t0 + T, t0)`` of ``s' = A(t) s`` by adaptive integration (DOP853).

    ``a_of_t(t)`` returns the ``(n, n)`` state matrix at time ``t`` (s); ``period`` is ``T`` (s).
    ``rtol`` is the integrator's relative tolerance (absolute tolerance ``1e-3 rtol`` on the
    entries of ``Phi``, which start at the identity). Returns shape ``(n, n)``.
    """
    if not (np.isfinite(period) and period > 0.0):
        raise ValueError(f"period: must be finite and positive, got {period}")
    if int(n) != n or n < 1:
        raise ValueError(f"n: the state dimension must be a positive integer, got {n}")
    if not 0.0 < rtol < 1.0:
        raise ValueError(f"rtol: must be in (0, 1), got {rtol}")
    n = int(n)

    def rhs(t, phi_flat):
        return (np.asarray(a_of_t(t)) @ phi_flat.reshape(n, n)).ravel()

    sol = solve_ivp(rhs, (t0, t0 + period), np.eye(n).ravel(), method="DOP853", rtol=rtol, atol=1e-3 * rtol)
    if not sol.success:
        raise RuntimeError(f"ltp_monodromy: integration failed: {sol.message}")
    return sol.y[:, -1].reshape(n, n)


# Sixth-order Magnus integrator on the three Gauss-Legendre nodes of each step (Blanes, Casas, Oteo
# & Ros 2009, "The Magnus expansion and some of its applications", Physics Reports 470, section 5).
_GAUSS3 = np.array([0.5 - math.sqrt(15.0) / 10.0, 0.5, 0.5 + math.sqrt(15.0) / 10.0])
# Step doubling starts at this many steps per period. The rotor presets at their speeds need
# 128 (64 -> 128 agree to ~5e-10 of the entries, the sixth-order estimate of the 128-step
# error ~1e-11).
_MAGNUS_FIRST_STEPS = 64
# floquet.monodromy gives the fixed steps this many per period at most, then integrates
# adaptively: far from the design speed (0.01 or 1e12 rad/s) the motion within one period is
# too fast or too slow for fixed steps, and a failed attempt costs ~2000 steps (~0.1 s).
_MAGNUS_ROTOR_STEPS = 1024


def _magnus6_product(a_of_times: Callable[[np.ndarray], np.ndarray], t0: float, period: float,
                     steps: int) -> np.ndarray:
    """``prod_k exp(Omega_k)`` over ``steps`` equal steps of ``[t0, t0 + period]``; None when it
    overflows."""
    h = period / steps
    times = t0 + (np.arange(steps)[:, None] + _GAUSS3[None, :]) * h
    a = np.asarray(a_of_times(times.ravel()), dtype=float)
    if a.ndim != 3 or a.shape[0] != 3 * steps or a.shape[1] != a.shape[2]:
        raise ValueError(f"a_of_times: expected shape ({3 * steps}, n, n) for {3 * steps} times, got {a.shape}")
    a = a.reshape(steps, 3, a.shape[1], a.shape[2])
    b1 = h * a[:, 1]
    b2 = (math.sqrt(15.0) * h / 3.0) * (a[:, 2] - a[:, 0])
    b3 = (10.0 * h / 3.0) * (a[:, 2] - 2.0 * a[:, 1] + a[:, 0])

    def bracket(x, y):
        return x @ y - y @ x

    with np.errstate(over="ignore", invalid="ignore"):  # overflow: an A(t) far too fast for the steps
        c1 = bracket(b1, b2)
        c2 = -(1.0 / 60.0) * bracket(b1, 2.0 * b3 + c1)
        omega = b1 + b3 / 12.0 + (1.0 / 240.0) * bracket(-20.0 * b1 - b3 + c1, b2 + c2)
        if not np.all(np.isfinite(omega)):
            return None
        product = ordered_product(expm_stack(omega))
    return product if np.all(np.isfinite(product)) else None


def magnus_monodromy(a_of_times: Callable[[np.ndarray], np.ndarray], period: float, rtol: float = 1e-10,
                     t0: float = 0.0, max_steps: int = 8192) -> np.ndarray:
    """Monodromy ``Phi(t0 + T, t0)`` of ``s' = A(t) s`` by a sixth-order Magnus integrator.

    ``a_of_times(t)`` returns the state matrices at the times ``t`` (s, shape ``(m,)``) as shape
    ``(m, n, n)``; ``period`` is ``T`` (s). The period is split into 64 equal steps, then 128,
    ... until the sixth-order estimate of the finer result's error, ``|R_2k - R_k| / 63``, is at
    most ``rtol`` times ``max(1, max|R|)`` entrywise (the tolerance of :func:`ltp_monodromy`'s
    entries). Raises RuntimeError when ``max_steps`` steps do not get there (an ``A(t)`` too fast
    for fixed steps: use :func:`ltp_monodromy`). Returns shape ``(n, n)``.
    """
    if not (np.isfinite(period) and period > 0.0):
        raise ValueError(f"period: must be finite and positive, got {period}")
    if not 0.0 < rtol < 1.0:
        raise ValueError(f"rtol: must be in (0, 1), got {rtol}")
    if int(max_steps) != max_steps or max_steps < 2 * _MAGNUS_FIRST_STEPS:
        raise ValueError(f"max_steps: expected an integer >= {2 * _MAGNUS_FIRST_STEPS}, got {max_steps}")
    steps, coarse = _MAGNUS_FIRST_STEPS, None
    while steps <= max_steps:
        fine = _magnus6_product(a_of_times, t0, period, steps)
        if fine is None:
            break
        if coarse is not None and np.abs(fine - coarse).max() / 63.0 <= rtol * max(1.0, np.abs(fine).max()):
            return fine
        coarse, steps = fine, 2 * steps
    raise RuntimeError(f"magnus_monodromy: no convergence to rtol {rtol:g} within {max_steps} steps per period")


def monodromy(rotor: Rotor, omega: float, rtol: float = 1e-10) -> np.ndarray:
    """Monodromy of the rotor's LTP model at constant speed ``omega`` (rad/s) over ``T = 2 pi / omega``,
    from blade-1 azimuth 0, to ``rtol``: :func:`magnus_monodromy` (up to 1024 steps per period),
    else :func:`ltp_monodromy`. Shape ``(2(N+2), 2(N+2))``."""
    period = rotor_period(omega)

    def a_of_t(t):  # one time or an array of them
        return state_matrix(rotor, omega * np.asarray(t), omega)

    try:
        return magnus_monodromy(a_of_t, period, rtol, max_steps=_MAGNUS_ROTOR_STEPS)
    except RuntimeError:
        return ltp_monodromy(a_of_t, period, rotor.n_states, rtol)


def system_monodromy(system, rtol: float = 1e-10) -> np.ndarray:
    """Monodromy of any periodic linear system (the protocol of :mod:`grstab.systems`: ``period``,
    ``n_states``, ``state_matrix(t)``) over one period from ``t = 0``, by accurate integration;
    for a nonlinear system, of its linearisation ``state_matrix``. Shape ``(n, n)``."""
    return ltp_monodromy(system.state_matrix, system.period, system.n_states, rtol)


def rotor_period(omega) -> np.ndarray | float:
    """The LTP period ``T = 2 pi / omega`` (s) for rotor speed ``omega`` (rad/s, positive)."""
    omega = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(omega)) or np.any(omega <= 0.0):
        raise ValueError(f"omega: the rotor speed must be finite and positive, got {omega.tolist()}")
    period = 2.0 * np.pi / omega
    return float(period) if period.ndim == 0 else period


def multipliers(r) -> np.ndarray:
    """Characteristic multipliers (eigenvalues of the monodromy ``r``, shape ``(..., n, n)``),
    sorted by decreasing modulus; complex, shape ``(..., n)``."""
    r = _square_stack(r, "r")
    mu = np.linalg.eigvals(r).astype(complex)
    order = np.argsort(-np.abs(mu), axis=-1, kind="stable")
    return np.take_along_axis(mu, order, axis=-1)


def max_multiplier(r) -> np.ndarray | float:
    """Largest multiplier modulus of the monodromy ``r`` (shape ``(..., n, n)``); shape ``(...)``."""
    value = np.abs(np.linalg.eigvals(_square_stack(r, "r"))).max(axis=-1)
    return float(value) if value.ndim == 0 else value


def floquet_exponents(r, period: float) -> np.ndarray:
    """Floquet exponents ``log(mu) / T`` (1/s, complex, principal logarithm: the imaginary part is
    only defined modulo ``2 pi / T``), in the multiplier order of :func:`multipliers`."""
    if not (np.isfinite(period) and period > 0.0):
        raise ValueError(f"period: must be finite and positive, got {period}")
    with np.errstate(divide="ignore"):
        return np.log(multipliers(r)) / period


def _square_stack(r, name: str) -> np.ndarray:
    r = np.asarray(r)
    if r.ndim < 2 or r.shape[-1] != r.shape[-2]:
        raise ValueError(f"{name}: expected square matrices (..., n, n), got shape {r.shape}")
    return r
