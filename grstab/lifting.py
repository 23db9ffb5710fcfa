"""Discretisation of the uncertain LTP system and its lifting to one LTI model per period (spec 02,
sections 2.3 and 2.4).

Each of the ``n_h`` sub-intervals of length ``h = T / n_h`` is discretised with ``A, B, C, D``
taken at its start (zoh, foh or Tustin; the integrals by Van Loan augmented exponentials, never
with ``A^-1``: hammond1974's ``A`` is singular). The per-interval closed loop is
``A_dp(k, Delta) = A_d + B_d Delta (I - D_d Delta)^-1 C_d``, and ``prod_k A_dp(k, Delta)``
approximates the monodromy ``R(Delta)``.

Lifting stacks the ``n_h`` discrete systems into one LTI system from ``x(k)`` to ``x(k + n_h)``
whose uncertainty, after the reordering V, is ``diag(delta_1 I_nh, ..., delta_p I_nh)``; closing
it with ``Delta`` gives exactly ``prod_k A_dp(k, Delta)`` (:meth:`LiftedLFT.close`).

Frequencies: the lifted model is sampled once per period ``T``; a discrete angle ``theta`` on the
unit circle and a continuous frequency ``omega_c`` of the inverse-Tustin model correspond by
``theta = 2 atan(omega_c T / 2)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .floquet import BATCH_CHUNK_MATRICES, expm_stack, max_multiplier, ordered_product
from .lft import UncertainLTP

METHODS = ("zoh", "foh", "tustin")


@dataclass(frozen=True)
class DiscreteLTP:
    """The ``n_h`` discrete sub-interval systems of one period.

    ``ad`` (n_h, n, n), ``bd`` (n_h, n, p), ``cd`` (n_h, p, n), ``dd`` (n_h, p, p); ``h`` the
    sub-interval (s); ``method`` one of :data:`METHODS`.
    """

    ad: np.ndarray
    bd: np.ndarray
    cd: np.ndarray
    dd: np.ndarray
    h: float
    method: str

    @property
    def n_h(self) -> int:
        return self.ad.shape[0]

    @property
    def n(self) -> int:
        return self.ad.shape[-1]

    @property
    def p(self) -> int:
        return self.bd.shape[-1]

    @property
    def period(self) -> float:
        return self.n_h * self.h


def discretize(a, b, c, d, h: float, method: str = "foh") -> DiscreteLTP:
    """Discretise ``(A, B, C, D)`` held constant over a step ``h`` (s), one system per interval.

    ``a`` (m, n, n), ``b`` (m, n, p), ``c`` (m, p, n), ``d`` (m, p, p). With
    ``G0 = int_0^h e^{As} ds`` and ``G1 = int_0^h (h - s) e^{As} ds``:

    - ``zoh``: ``A_d = e^{Ah}``, ``B_d = G0 B``, ``C_d = C``, ``D_d = D``;
    - ``foh``: ``A_d = e^{Ah}``, ``B_d = G0 B / h``, ``C_d = C G0``, ``D_d = D + C G1 B / h``;
    - ``tustin``: ``L = (I - h A / 2)^-1``, ``A_d = (I + h A / 2) L``, ``B_d = h L B``, ``C_d = C L``,
      ``D_d = D + h C L B / 2``.

    ``e^{Ah}``, ``G0 B``, ``G0`` and ``G1`` come from the exponential of the block upper
    triangular Van Loan matrices ``[[A, B], [0, 0]] h`` (zoh) and ``[[A, I, 0], [0, 0, I], [0, 0, 0]] h``
    (foh), which stay valid for a singular ``A``.
    """
    if method not in METHODS:
        raise ValueError(f"method: {method!r} is not one of {METHODS}")
    if not (np.isfinite(h) and h > 0.0):
        raise ValueError(f"h: the step must be finite and positive, got {h}")
    a, b, c, d = (np.asarray(x, dtype=float) for x in (a, b, c, d))
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        raise ValueError(f"a: expected shape (m, n, n), got {a.shape}")
    m, n = a.shape[:2]
    if b.ndim != 3 or b.shape[:2] != (m, n) or b.shape[2] < 1:
        raise ValueError(f"b: expected shape ({m}, {n}, p >= 1) to match a {a.shape}, got {b.shape}")
    p = b.shape[2]
    for name, x, shape in (("c", c, (m, p, n)), ("d", d, (m, p, p))):
        if x.shape != shape:
            raise ValueError(f"{name}: expected shape {shape} to match a {a.shape} and b {b.shape}, got {x.shape}")
    eye = np.eye(n)
    if method == "zoh":
        aug = np.zeros((m, n + p, n + p))
        aug[:, :n, :n], aug[:, :n, n:] = a, b
        e = expm_stack(aug * h)
        ad, bd, cd, dd = e[:, :n, :n], e[:, :n, n:], c.copy(), d.copy()
    elif method == "foh":
        aug = np.zeros((m, 3 * n, 3 * n))
        aug[:, :n, :n] = a
        aug[:, :n, n:2 * n] = eye
        aug[:, n:2 * n, 2 * n:] = eye
        e = expm_stack(aug * h)
        ad, g0, g1 = e[:, :n, :n], e[:, :n, n:2 * n], e[:, :n, 2 * n:]
        bd = g0 @ b / h
        cd = c @ g0
        dd = d + c @ g1 @ b / h
    else:
        lower = np.linalg.solve(eye - 0.5 * h * a, np.broadcast_to(eye, a.shape))
        ad = (eye + 0.5 * h * a) @ lower
        bd = h * lower @ b
        cd = c @ lower
        dd = d + 0.5 * h * c @ lower @ b
    return DiscreteLTP(ad=ad, bd=bd, cd=cd, dd=dd, h=float(h), method=method)


def discretize_ltp(ltp: UncertainLTP, n_h: int, method: str = "foh") -> DiscreteLTP:
    """Discretise the uncertain rotor LTP (or any :class:`grstab.lft.PeriodicLFT`) on ``n_h`` equal
    sub-intervals of one period, ``A, B, C, D`` taken at the start ``k h`` of each."""
    return discretize(*ltp.matrices(ltp.sample_azimuths(n_h)), ltp.period / n_h, method)


def closed_loop_product(disc: DiscreteLTP, delta) -> np.ndarray:
    """``prod_{k = n_h-1 .. 0} A_dp(k, Delta)``, the discrete approximation of ``R(Delta)``.

    ``delta``: shape ``(p,)`` or batched ``(..., p)``; returns ``delta.shape[:-1] + (n, n)``.
    Raises ValueError where ``I - D_d Delta`` is singular (the LFT is ill-posed there).
    """
    delta = np.asarray(delta, dtype=float)
    if delta.ndim == 0 or delta.shape[-1] != disc.p:
        raise ValueError(f"delta: expected shape (..., {disc.p}), got {delta.shape}")
    lead, n = delta.shape[:-1], disc.n
    flat = delta.reshape(-1, 1, disc.p)  # (q, 1 interval axis, p)
    out = np.empty((flat.shape[0], n, n))
    has_feedthrough = np.any(disc.dd)
    per_chunk = max(1, BATCH_CHUNK_MATRICES // disc.n_h)
    for start in range(0, flat.shape[0], per_chunk):
        d_chunk = flat[start:start + per_chunk, :, None, :]  # (q, 1, 1, p): scales columns
        feedback = disc.cd
        if has_feedthrough:
            try:
                feedback = np.linalg.solve(np.eye(disc.p) - disc.dd * d_chunk, disc.cd)
            except np.linalg.LinAlgError:
                raise ValueError("delta: I - D_d Delta is singular for some delta (ill-posed LFT)") from None
        out[start:start + per_chunk] = ordered_product(disc.ad + (disc.bd * d_chunk) @ feedback)
    return out.reshape(lead + (n, n))


@dataclass(frozen=True)
class LiftedLFT:
    """The lifted LTI model over one period, ``x(k + n_h) = a_ x(k) + b_ w_``, ``z_ = c_ x(k) + d_ w_``,
    with ``w_ = diag(delta_1 I_nh, ..., delta_p I_nh) z_`` (the V reordering applied: entry
    ``i n_h + k`` of ``w_``/``z_`` is channel ``i`` on sub-interval ``k``).

    ``a_`` (n, n), ``b_`` (n, p n_h), ``c_`` (p n_h, n), ``d_`` (p n_h, p n_h) block lower
    triangular in the interval order; ``period`` T (s), the sampling time of the lifted model.
    """

    a_: np.ndarray
    b_: np.ndarray
    c_: np.ndarray
    d_: np.ndarray
    n_h: int
    p: int
    period: float
    method: str

    @property
    def n(self) -> int:
        return self.a_.shape[0]

    def repeated_delta(self, delta) -> np.ndarray:
        """The diagonal of the lifted uncertainty, ``repeat(delta, n_h)``: (..., p) -> (..., p n_h)."""
        delta = np.asarray(delta, dtype=float)
        if delta.ndim == 0 or delta.shape[-1] != self.p:
            raise ValueError(f"delta: expected shape (..., {self.p}), got {delta.shape}")
        return np.repeat(delta, self.n_h, axis=-1)

    def close(self, delta) -> np.ndarray:
        """``a_ + b_ Delta_ (I - d_ Delta_)^-1 c_``: the closed loop over one period; ``delta``
        (..., p) -> (..., n, n). Equal to :func:`closed_loop_product` to round-off."""
        diag = self.repeated_delta(delta)[..., None, :]
        try:
            feedback = np.linalg.solve(np.eye(self.d_.shape[0]) - self.d_ * diag, self.c_)
        except np.linalg.LinAlgError:
            raise ValueError("delta: I - d_ Delta_ is singular (ill-posed lifted LFT)") from None
        return self.a_ + (self.b_ * diag) @ feedback

    def frequency_response(self, theta) -> np.ndarray:
        """``M(e^{j theta}) = d_ + c_ (e^{j theta} I - a_)^-1 b_`` for angles ``theta`` (rad, shape
        ``(f,)`` or scalar); complex, shape ``theta.shape + (p n_h, p n_h)``."""
        theta = np.asarray(theta, dtype=float)
        z = np.exp(1j * theta)[..., None, None]
        resolvent_b = np.linalg.solve(z * np.eye(self.n) - self.a_, np.broadcast_to(self.b_, theta.shape + self.b_.shape))
        return self.d_ + self.c_ @ resolvent_b


def lifted_lft(disc: DiscreteLTP) -> LiftedLFT:
    """Lift the ``n_h`` discrete systems over one period (spec 2.4) and reorder the channels by V.

    Built by forward propagation only (no inverses): ``T_i = [Phi_1^{i-1} B_d(0), ..., B_d(i-1)]``
    (the state at interval ``i`` per unit input on earlier intervals), ``T_{i+1} = [A_d(i) T_i, B_d(i)]``,
    gives the lower block rows of ``D_`` as ``C_d(i) T_i`` and ``B_ = T_{n_h}``.
    """
    n_h, n, p = disc.n_h, disc.n, disc.p
    b_packed = np.zeros((n, n_h * p))  # columns in packed order k p + i; filled as T_i
    c_packed = np.zeros((n_h * p, n))
    d_packed = np.zeros((n_h * p, n_h * p))
    prefix = np.eye(n)  # Phi_0^{i-1}
    for i in range(n_h):
        rows = slice(i * p, (i + 1) * p)
        c_packed[rows] = disc.cd[i] @ prefix
        d_packed[rows, :i * p] = disc.cd[i] @ b_packed[:, :i * p]
        d_packed[rows, rows] = disc.dd[i]
        b_packed[:, :i * p] = disc.ad[i] @ b_packed[:, :i * p]
        b_packed[:, rows] = disc.bd[i]
        prefix = disc.ad[i] @ prefix
    # V: packed index k p + i -> reordered index i n_h + k.
    order = (np.arange(n_h)[None, :] * p + np.arange(p)[:, None]).ravel()
    return LiftedLFT(a_=prefix, b_=b_packed[:, order], c_=c_packed[order], d_=d_packed[np.ix_(order, order)],
                     n_h=n_h, p=p, period=disc.period, method=disc.method)


class ContinuousLTI(NamedTuple):
    """A continuous-time LTI model ``(a, b, c, d)``; unpacks as a tuple."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray


def inverse_tustin(lifted: LiftedLFT) -> ContinuousLTI:
    """The continuous model of spec 2.4 (sampling time T, V already applied)::

        A_c = (2/T) (I + A_)^-1 (A_ - I),   B_c = (2/T) (I + A_)^-1 B_,
        C_c = 2 C_ (I + A_)^-1,             D_c = D_ - C_ (I + A_)^-1 B_

    so that ``D_c + C_c (sI - A_c)^-1 B_c = M(z)`` at ``z = (1 + sT/2) / (1 - sT/2)``.
    Raises ValueError if ``A_`` has an eigenvalue at -1 (``I + A_`` singular).
    """
    t, eye = lifted.period, np.eye(lifted.n)
    plus = eye + lifted.a_
    if np.linalg.cond(plus) > 1e12:
        raise ValueError("lifted: A_ has an eigenvalue at -1, the inverse Tustin transform does not exist")
    plus_inv_b = np.linalg.solve(plus, lifted.b_)
    c_plus_inv = np.linalg.solve(plus.T, lifted.c_.T).T
    return ContinuousLTI(a=(2.0 / t) * np.linalg.solve(plus, lifted.a_ - eye), b=(2.0 / t) * plus_inv_b,
                         c=2.0 * c_plus_inv, d=lifted.d_ - lifted.c_ @ plus_inv_b)


def theta_from_omega_c(omega_c, period: float):
    """Discrete angle ``theta = 2 atan(omega_c T / 2)`` (rad) of the continuous frequency ``omega_c`` (rad/s)."""
    return 2.0 * np.arctan(np.asarray(omega_c, dtype=float) * period / 2.0)


def omega_c_from_theta(theta, period: float):
    """Continuous frequency ``omega_c = (2 / T) tan(theta / 2)`` (rad/s) of the discrete angle ``theta``."""
    return (2.0 / period) * np.tan(np.asarray(theta, dtype=float) / 2.0)


@dataclass(frozen=True)
class DiscretisationErrors:
    """The table of spec 2.3: ``error_percent[i, j]`` is, for ``methods[i]`` and ``n_h[j]``, the
    largest over ``deltas`` of ``| max|mu|(prod A_dp) - max|mu|(R_a) |`` relative to the nominal
    margin ``1 - max|mu|(R_a(0))``, in percent; ``R_a`` the switched monodromy with
    ``reference_n_h`` sub-intervals. ``deltas`` (q, p), ``reference_max_multiplier`` (q,)."""

    methods: tuple[str, ...]
    n_h: tuple[int, ...]
    error_percent: np.ndarray
    deltas: np.ndarray
    reference_n_h: int
    reference_max_multiplier: np.ndarray
    nominal_margin: float
    relative: bool = True  # False: error_percent holds absolute errors of max|mu| (not percent)


def discretisation_errors(ltp: UncertainLTP, deltas, methods=METHODS, n_h=(10, 30, 100),
                          reference_n_h: int = 100, relative: bool = True) -> DiscretisationErrors:
    """Compare ``prod_k A_dp(k, Delta)`` of each method and ``n_h`` with the switched monodromy
    ``R_a(Delta)`` over the perturbations ``deltas`` (shape (q, p)); see :class:`DiscretisationErrors`.
    ``ltp``: an :class:`UncertainLTP` or any LFT with its interface (:class:`grstab.lft.PeriodicLFT`).
    ``relative=False``: absolute errors, for a nominal without a stability margin."""
    deltas = np.atleast_2d(np.asarray(deltas, dtype=float))
    reference = max_multiplier(ltp.switched_monodromy(deltas, reference_n_h))
    margin = 1.0 - float(max_multiplier(ltp.switched_monodromy(np.zeros(ltp.p), reference_n_h)))
    if relative and margin <= 0.0:
        raise ValueError(f"rotor: the nominal rotor is not stable at omega = {ltp.omega} rad/s "
                         f"(margin {margin:.3g}); the relative error table needs a positive margin")
    errors = np.empty((len(methods), len(n_h)))
    for i, method in enumerate(methods):
        for j, count in enumerate(n_h):
            approx = max_multiplier(closed_loop_product(discretize_ltp(ltp, count, method), deltas))
            errors[i, j] = np.max(np.abs(approx - reference)) * (100.0 / margin if relative else 1.0)
    return DiscretisationErrors(methods=tuple(methods), n_h=tuple(int(c) for c in n_h), error_percent=errors,
                                deltas=deltas, reference_n_h=int(reference_n_h),
                                reference_max_multiplier=reference, nominal_margin=margin, relative=bool(relative))
