"""The structured singular value mu of a complex matrix for repeated real scalar uncertainty.

The uncertainty is ``Delta = diag(delta_1 I_m1, ..., delta_p I_mp)`` with real ``delta_i``; the
block structure is given as the list of sizes ``blocks = [m1, ..., mp]`` (``sum(blocks) = n``),
and ``mu(M) = 1 / min{ max_i |delta_i| : det(I - M Delta) = 0 }`` (0 if no such Delta).

Upper bound (mixed-mu D-G scalings, Fan, Tits and Doyle 1991): for any ``D = diag(D_i)`` with
``D_i`` Hermitian positive definite (``m_i x m_i``) and any ``G = diag(G_i)`` with ``G_i``
Hermitian, ``mu(M) <= beta`` with

    beta^2 = max(0, lambda_max of the pencil (M^H D M + j (G M - M^H G), D)).

:func:`certify_scalings` evaluates that with one generalised Hermitian eigensolve, so any
``(D, G)`` certifies its ``beta``: an inexact optimiser costs tightness, never validity (up to
the eigensolver's round-off, about ``cond(D)`` times the machine precision relative; the
optimiser bounds ``cond(D)`` by flooring the eigenvalues of D at ``1e-6`` of their mean, in the
start scaling and in the search around it). :func:`mu_upper_bound` minimises it by Dinkelbach steps on
the generalised eigenvalue: at the current certified ``gamma = beta^2``, the convex
``lambda_max(H - gamma D)`` is minimised over ``tr D = n`` (``D_i = L_i L_i^H``, full factors, so
that the singular D the LMI optimum often has are approached at finite parameters) by L-BFGS on
a log-sum-exp of the eigenvalues (analytic gradient from the eigenvectors), which lowers the
pencil's ``lambda_max``; the start is Osborne's block balancing or a previous frequency's scalings.

Lower bound: :func:`mu_lower_bound` searches for an actual destabilising real ``Delta``: from
eigenvalues of ``M Delta(d)`` near the real axis over many directions ``d``, Newton steps on the
eigenvalue's phase make it real and a rescaling makes it 1, then SLSQP lowers ``max|delta_i|``
along ``det(I - M Delta) = 0`` (:func:`minimize_inf_norm`). A ``Delta`` is returned only after
checking ``sigma_min(I - M Delta) ~ 0``; finding the global optimum is NP-hard in general, so this
is a local search from many starts.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

# Log-sum-exp temperatures, relative to the eigenvalue scale gamma: the smoothing overestimates
# lambda_max by at most log(n) gamma / c; c grows each time an outer step stalls.
_TEMPERATURES = (100.0, 1000.0, 10000.0)
# Eigenvalues whose softmax weight is below this do not enter the gradient.
_WEIGHT_FLOOR = 1e-12
_LOG_WEIGHT_FLOOR = float(np.log(_WEIGHT_FLOOR))
# Top eigenpairs asked for first (then twice those the last evaluation needed).
_SUBSET_FIRST = 8
# In centred coordinates Dt = n Lt Lt^H / ||Lt||_F^2 + _D_FLOOR I: each step keeps Dt positive
# definite and well conditioned even where the optimal D of the LMI is singular.
_D_FLOOR = 1e-6
# Outer (Dinkelbach) steps stop when gamma decreases by less than this, relatively, at the last temperature.
_RTOL = 1e-7
# L-BFGS iterations per Dinkelbach step: an inexact inner solve already lowers gamma, and
# refreshing gamma often converges in fewer eigensolves than solving each step to optimality.
_INNER_ITERATIONS = 50


def _check_blocks(blocks, n: int) -> np.ndarray:
    """Validated block sizes as an int array; ``sum(blocks)`` must equal ``n``."""
    sizes = np.asarray(blocks)
    if sizes.ndim != 1 or sizes.size == 0 or not np.issubdtype(sizes.dtype, np.number):
        raise ValueError(f"blocks: expected a non-empty list of repeated-block sizes, got {blocks!r}")
    if np.any(sizes != np.round(sizes)) or np.any(sizes < 1):
        raise ValueError(f"blocks: sizes must be positive integers, got {np.asarray(blocks).tolist()}")
    sizes = sizes.astype(int)
    if sizes.sum() != n:
        raise ValueError(f"blocks: sizes {sizes.tolist()} add up to {sizes.sum()}, but M is {n} x {n}")
    return sizes


def _check_matrix(m) -> np.ndarray:
    m = np.asarray(m)
    if m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] == 0:
        raise ValueError(f"M: expected a square matrix (n, n), got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("M: entries must be finite")
    return m.astype(complex)


def structured_delta(delta, blocks) -> np.ndarray:
    """The diagonal of ``Delta = diag(delta_i I_mi)``: ``delta`` (p,) -> (n,) real."""
    sizes = np.asarray(blocks, dtype=int)
    delta = np.asarray(delta, dtype=float)
    if delta.shape != sizes.shape:
        raise ValueError(f"delta: expected one value per block, shape {sizes.shape}, got {delta.shape}")
    return np.repeat(delta, sizes)


def singularity_residual(m, blocks, delta) -> float:
    """``sigma_min(I - M Delta)``: zero exactly when ``Delta`` (one real value per block) makes
    ``I - M Delta`` singular."""
    m = _check_matrix(m)
    _check_blocks(blocks, m.shape[0])
    diag = structured_delta(delta, blocks)
    return float(np.linalg.svd(np.eye(m.shape[0]) - m * diag, compute_uv=False)[-1])


def certify_scalings(m, blocks, d, g) -> float:
    """The upper bound ``beta`` certified by the scalings ``d`` (tuple of Hermitian positive
    definite ``D_i``, shapes ``(m_i, m_i)``) and ``g`` (tuple of Hermitian ``G_i``)::

        beta = sqrt(max(0, lambda_max(M^H D M + j (G M - M^H G), D)))

    One generalised Hermitian eigensolve (``scipy.linalg.eigh``). Raises ValueError if a
    ``D_i`` is not positive definite or a block has the wrong shape.
    """
    m = _check_matrix(m)
    sizes = _check_blocks(blocks, m.shape[0])
    if len(d) != sizes.size or len(g) != sizes.size:
        raise ValueError(f"d, g: expected {sizes.size} blocks each, got {len(d)} and {len(g)}")
    for name, mats in (("d", d), ("g", g)):
        for i, (block, size) in enumerate(zip(mats, sizes)):
            if np.shape(block) != (size, size):
                raise ValueError(f"{name}[{i}]: expected shape ({size}, {size}), got {np.shape(block)}")
    top = _pencil_top(m, scipy.linalg.block_diag(*d).astype(complex), scipy.linalg.block_diag(*g).astype(complex))
    return float(np.sqrt(max(0.0, top)))


def _hermitian(x: np.ndarray) -> np.ndarray:
    return 0.5 * (x + x.conj().T)


@dataclass(frozen=True)
class MuUpperBound:
    """A certified upper bound ``mu(M) <= beta`` and the scalings that certify it.

    ``d``, ``g``: tuples of ``(m_i, m_i)`` complex arrays (``D_i`` Hermitian positive definite,
    ``G_i`` Hermitian); ``certify_scalings(M, blocks, d, g)`` reproduces ``beta``.
    ``evaluations``: eigensolves spent; ``reached_target``: stopped early because ``beta``
    fell to the requested ``target``.
    """

    beta: float
    d: tuple
    g: tuple
    evaluations: int
    reached_target: bool


class _Scalings:
    """(D, G) for one matrix M in coordinates centred on the start scaling, and the convex
    objective ``lambda_max(Ht - gamma Dt)`` of one Dinkelbach step.

    With the block diagonal centre ``C`` (lower triangular; Osborne's diagonal or the Cholesky
    factor of a warm start's D), ``D = C Dt C^H``, ``G = C Gt C^H`` and ``Mc = C^H M C^-H``: the
    pencil ``(H, D)`` of M is congruent to ``(Ht, Dt)`` of Mc, so the search starts at ``Dt = I``.
    (Re-centring after every step, the normalised Dinkelbach method, was tried: ``Gt`` then
    grows as D turns singular and the steps stall earlier.)
    ``Dt_i = n Lt_i Lt_i^H / ||Lt||_F^2 + _D_FLOOR I`` with ``Lt_i`` a full complex factor (a
    full factor keeps the factorised convex problem free of spurious minima, and reaches
    singular D at finite parameters), ``Gt_i`` Hermitian. Parameter vector per block:
    ``Re Lt_i``, ``Im Lt_i`` (row-major), the strictly lower triangle of ``Gt_i`` (real,
    imaginary parts) and ``diag(Gt_i)``: ``3 m_i^2`` reals.
    """

    def __init__(self, m: np.ndarray, sizes: np.ndarray):
        self.m, self.sizes, self.n = m, sizes, m.shape[0]
        self.starts = np.concatenate([[0], np.cumsum(sizes)])
        self.spans = [slice(a, b) for a, b in zip(self.starts[:-1], self.starts[1:])]
        self.size = int(3 * np.sum(sizes**2))
        self.evaluations = 0
        self.subset = _SUBSET_FIRST  # eigenpairs the next evaluation asks for first (_top_eigenpairs)
        self.centre, self.mc = np.eye(self.n, dtype=complex), m
        self._index_parameters()

    def _index_parameters(self) -> None:
        """Where each parameter goes in the flattened (n, n) ``Lt`` and ``Gt``: per block ``Re Lt_i``,
        ``Im Lt_i`` (row-major), the strictly lower triangle of ``Gt_i`` (real, imaginary parts) and
        ``diag(Gt_i)``, the blocks one after the other (``3 m_i^2`` parameters each)."""
        parts = {key: [] for key in ("l_re", "l_im", "g_re", "g_im", "g_diag", "l_at", "g_low", "g_up", "g_diag_at")}
        offset = 0
        for start, size in zip(self.starts[:-1], self.sizes):
            rows, cols = np.divmod(np.arange(size * size), size)
            low_rows, low_cols = np.tril_indices(size, -1)
            k, diag = low_rows.size, np.arange(size)
            edges = offset + np.cumsum([0, size * size, size * size, k, k, size])
            for key, a, b in zip(("l_re", "l_im", "g_re", "g_im", "g_diag"), edges[:-1], edges[1:]):
                parts[key].append(np.arange(a, b))
            parts["l_at"].append((start + rows) * self.n + start + cols)
            parts["g_low"].append((start + low_rows) * self.n + start + low_cols)
            parts["g_up"].append((start + low_cols) * self.n + start + low_rows)
            parts["g_diag_at"].append((start + diag) * (self.n + 1))
            offset = edges[-1]
        for key, pieces in parts.items():
            setattr(self, f"_{key}", np.concatenate(pieces))

    def _block_product(self, blocks: np.ndarray, right: np.ndarray) -> np.ndarray:
        """``blocks @ right`` for a block-diagonal (n, n) ``blocks`` (the products of its diagonal blocks only)."""
        out = np.empty(right.shape, complex)
        for s in self.spans:
            out[s] = blocks[s, s] @ right[s]
        return out

    def _block_gram(self, ell: np.ndarray, c: float) -> np.ndarray:
        """``c Lt Lt^H + _D_FLOOR I`` (Hermitian) for a block-diagonal ``Lt``."""
        d = np.zeros((self.n, self.n), complex)
        for s in self.spans:
            d[s, s] = c * ell[s, s] @ ell[s, s].conj().T
        d = _hermitian(d)
        d.flat[::self.n + 1] += _D_FLOOR
        return d

    def unpack(self, x):
        """``x`` -> block diagonal factor ``Lt``, Hermitian ``Gt`` (both (n, n)), ``c = n / ||Lt||_F^2``."""
        ell = np.zeros(self.n * self.n, complex)
        ell[self._l_at] = x[self._l_re] + 1j * x[self._l_im]
        g = np.zeros(self.n * self.n, complex)
        g[self._g_low] = x[self._g_re] + 1j * x[self._g_im]
        g[self._g_up] = x[self._g_re] - 1j * x[self._g_im]
        g[self._g_diag_at] = x[self._g_diag]
        ell, g = ell.reshape(self.n, self.n), g.reshape(self.n, self.n)
        return ell, g, self.n / np.vdot(ell, ell).real

    def pack(self, ell, g) -> np.ndarray:
        x = np.empty(self.size)
        ell, g = np.ravel(ell), np.ravel(g)
        x[self._l_re], x[self._l_im] = ell[self._l_at].real, ell[self._l_at].imag
        x[self._g_re], x[self._g_im] = g[self._g_low].real, g[self._g_low].imag
        x[self._g_diag] = g[self._g_diag_at].real
        return x

    def centred(self, x):
        """``Dt`` and ``Gt`` at ``x``, both (n, n)."""
        ell, g, c = self.unpack(x)
        return self._block_gram(ell, c), g

    def scalings(self, x):
        """``D`` and ``G`` of the original M at ``x``, as tuples of diagonal blocks."""
        dt, gt = self.centred(x)
        d, g = self.centre @ dt @ self.centre.conj().T, self.centre @ gt @ self.centre.conj().T
        return tuple(_hermitian(d[s, s]) for s in self.spans), tuple(_hermitian(g[s, s]) for s in self.spans)

    def recentre(self, centre: np.ndarray, gt: np.ndarray) -> np.ndarray:
        """Centre on ``centre`` (block diagonal, lower triangular; normalised to a mean
        log-diagonal of 0) with the centred ``Gt``; returns the parameters of ``Dt = I``."""
        centre = centre / np.exp(np.mean(np.log(np.abs(centre.diagonal()))))
        self.centre = centre
        self.mc = scipy.linalg.solve_triangular(centre, (centre.conj().T @ self.m).conj().T, lower=True).conj().T
        return self.pack(np.eye(self.n, dtype=complex), gt)

    def from_scalings(self, d, g) -> np.ndarray:
        """Centre on given ``(D_i, G_i)`` (tuples of blocks); returns their parameters."""
        centre = np.zeros((self.n, self.n), complex)
        # The floor caps cond(D) of the centre, so that warm starts chained over frequencies do
        # not compound ill-conditioning.
        floor = _D_FLOOR * sum(np.trace(di).real for di in d) / self.n
        for i, di in enumerate(d):
            try:
                centre[self.spans[i], self.spans[i]] = np.linalg.cholesky(
                    _hermitian(np.asarray(di, complex)) + floor * np.eye(self.sizes[i]))
            except np.linalg.LinAlgError:
                raise ValueError(f"warm_start: D[{i}] is not positive definite") from None
        big_g = _hermitian(scipy.linalg.block_diag(*g).astype(complex))
        gt = scipy.linalg.solve_triangular(centre, scipy.linalg.solve_triangular(centre, big_g, lower=True).conj().T,
                                           lower=True)
        return self.recentre(centre, _hermitian(gt))  # Gt is invariant to the common scale of (D, G)

    def osborne_start(self, sweeps: int = 20) -> np.ndarray:
        """Centre on ``D_i = d_i^2 I`` from Osborne balancing of the block Frobenius norms, ``G = 0``."""
        norms = np.array([[np.linalg.norm(self.m[r, c]) for c in self.spans] for r in self.spans]) ** 2
        np.fill_diagonal(norms, 0.0)
        log_d = np.zeros(self.sizes.size)
        for _ in range(sweeps):
            for i in range(self.sizes.size):
                scale = np.exp(2.0 * log_d)
                into, out = norms[:, i] @ scale, norms[i, :] @ (1.0 / scale)
                if into > 0.0 and out > 0.0:  # an uncoupled block keeps its scale
                    log_d[i] = 0.25 * np.log(into / out)
        return self.recentre(np.diag(np.exp(np.repeat(log_d, self.sizes))).astype(complex),
                             np.zeros((self.n, self.n), complex))

    def pencil_top(self, x) -> float:
        """``lambda_max`` of the pencil at ``x``: the certified ``beta^2``."""
        self.evaluations += 1
        dt, gt = self.centred(x)
        return _generalised_top(self._pencil(dt, gt), dt)

    def _pencil(self, d: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``Mc^H D Mc + j (G Mc - Mc^H G)`` (Hermitian) for block-diagonal ``D`` and ``G``."""
        gm = self._block_product(g, self.mc)
        return _hermitian(self.mc.conj().T @ self._block_product(d, self.mc) + 1j * (gm - gm.conj().T))

    def _top_eigenpairs(self, h: np.ndarray, temperature: float):
        """The eigenpairs of the Hermitian ``h`` (ascending) whose softmax weight at ``temperature``
        can exceed ``_WEIGHT_FLOOR``: the top ``k`` by a subset eigensolve, ``k`` doubled until the
        smallest one returned is below that weight (then every other one is too), all of them once
        ``k`` would reach half of ``n``. About twice as fast as the full eigensolve on the monitor's
        120 x 120 pencils; the smoothed value then omits weights below the floor (a relative
        ``n * _WEIGHT_FLOOR`` of the sum), as the gradient always did."""
        n, k = self.n, self.subset
        while 2 * k < n:
            w, v = scipy.linalg.eigh(h, driver="evx", subset_by_index=[n - k, n - 1], check_finite=False)
            if temperature * (w[0] - w[-1]) < _LOG_WEIGHT_FLOOR:
                break
            k *= 2
        else:
            w, v = np.linalg.eigh(h)
        needed = int(np.count_nonzero(temperature * (w - w[-1]) >= _LOG_WEIGHT_FLOOR))
        self.subset = max(_SUBSET_FIRST, 2 * needed)
        return w, v

    def value_and_gradient(self, x, gamma: float, temperature: float, stop_below_zero: bool):
        """Smoothed ``lambda_max(Ht - gamma Dt)`` and its gradient; with ``stop_below_zero``,
        raises _Certified(x) as soon as ``Ht - gamma Dt < 0`` (then ``mu < sqrt(gamma)``)."""
        ell, g, c = self.unpack(x)
        m = self.mc
        d = self._block_gram(ell, c)
        w, v = self._top_eigenpairs(self._pencil(d, g) - gamma * d, temperature)
        self.evaluations += 1
        if stop_below_zero and w[-1] < 0.0:
            raise _Certified(x.copy())
        top = w[-1]
        weights = np.exp(temperature * (w - top))
        total = weights.sum()
        keep = weights > _WEIGHT_FLOOR * total
        p, v = weights[keep] / total, v[:, keep]
        mv = m @ v
        # d lambda_k = v_k^H (M^H dD M + j (dG M - M^H dG) - gamma dD) v_k; only the diagonal blocks
        # of these rank-k products enter (D and G are block diagonal).
        mvp, vp = mv * p, v * p
        s_l = np.zeros((self.n, self.n), complex)
        z = np.zeros((self.n, self.n), complex)
        for s in self.spans:
            s_l[s, s] = (mvp[s] @ mv[s].conj().T - gamma * vp[s] @ v[s].conj().T) @ ell[s, s]
            z[s, s] = 1j * (mvp[s] @ v[s].conj().T)
        # D = c L L^H with c = n / ||L||^2: the trace normalisation removes the radial component.
        radial = np.vdot(ell, s_l).real / np.vdot(ell, ell).real
        y = (2.0 * c * (s_l - radial * ell)).ravel()
        xg = (z + z.conj().T).ravel()
        grad = np.empty(self.size)
        grad[self._l_re], grad[self._l_im] = y[self._l_at].real, y[self._l_at].imag
        grad[self._g_re], grad[self._g_im] = 2.0 * xg[self._g_low].real, 2.0 * xg[self._g_low].imag
        grad[self._g_diag] = xg[self._g_diag_at].real
        return top + np.log(total) / temperature, grad


class _Certified(Exception):
    def __init__(self, x):
        super().__init__()
        self.x = x


def _pencil_top(m, d, g) -> float:
    gm = g @ m
    return _generalised_top(_hermitian(m.conj().T @ d @ m + 1j * (gm - gm.conj().T)), d)


def _generalised_top(pencil, d) -> float:
    """The largest eigenvalue of the Hermitian pencil ``(pencil, d)``."""
    try:
        return float(scipy.linalg.eigh(pencil, _hermitian(d), eigvals_only=True,
                                       subset_by_index=[pencil.shape[0] - 1] * 2)[-1])
    except np.linalg.LinAlgError:
        raise ValueError("d: the scaling D is not positive definite") from None


def mu_upper_bound(m, blocks, warm_start: MuUpperBound | None = None, target: float | None = None,
                   max_evaluations: int = 4000) -> MuUpperBound:
    """Certified upper bound of the real repeated-scalar mu of ``m`` with D-G scalings.

    ``m``: (n, n) complex; ``blocks``: sizes of the repeated real scalar blocks (sum n).
    ``warm_start``: a previous result for the same block structure (e.g. at a neighbouring
    frequency) to start from instead of Osborne balancing. ``target``: stop as soon as the
    certified bound is at most ``target`` (a known lower bound, or the peak found so far at
    other frequencies). ``max_evaluations``: eigensolves allowed.

    Generalised-eigenvalue minimisation by Dinkelbach steps: with ``gamma`` the current
    certified ``beta^2`` (coordinates centred on the start scaling), minimise the convex
    ``lambda_max(H(D, G) - gamma D)`` over ``tr D = n`` (L-BFGS on a log-sum-exp, analytic
    gradient); a negative minimum lowers the pencil's ``lambda_max`` below ``gamma``. With a
    ``target``, the first step is taken at ``gamma = target^2`` and ends as soon as
    ``H - target^2 D < 0``. ``beta`` is the certificate of the returned ``d``, ``g``
    (:func:`certify_scalings` reproduces it, to the round-off of an eigensolve with ``cond(D)``).
    """
    m = _check_matrix(m)
    sizes = _check_blocks(blocks, m.shape[0])
    if target is not None and not np.isfinite(target):
        raise ValueError(f"target: must be finite, got {target}")
    if int(max_evaluations) != max_evaluations or max_evaluations < 1:
        raise ValueError(f"max_evaluations: expected a positive integer, got {max_evaluations}")
    scale = np.linalg.norm(m) / np.sqrt(m.shape[0])
    problem = _Scalings(m / scale if scale > 0 else m, sizes)
    if warm_start is not None:
        if len(warm_start.d) != sizes.size or any(np.shape(di) != (s, s) for di, s in zip(warm_start.d, sizes)):
            raise ValueError(f"warm_start: its scalings do not match the block structure {sizes.tolist()}")
        x = problem.from_scalings(warm_start.d, [gi / scale for gi in warm_start.g] if scale > 0 else warm_start.g)
    else:
        x = problem.osborne_start()
    if scale == 0.0:  # M = 0: mu = 0, certified by any scalings
        gamma, goal = 0.0, 0.0
    else:
        gamma = problem.pencil_top(x)
        goal = -np.inf if target is None else (max(target, 0.0) / scale) ** 2
    reached = gamma <= max(goal, 0.0)

    def minimise(x, level, temperature, stop_below_zero):
        budget = max_evaluations - problem.evaluations
        result = scipy.optimize.minimize(problem.value_and_gradient, x, args=(level, temperature, stop_below_zero),
                                         jac=True, method="L-BFGS-B",
                                         options={"maxfun": budget, "maxiter": _INNER_ITERATIONS, "maxcor": 20})
        return result.x

    if not reached and goal > 0.0 and problem.evaluations < max_evaluations:
        try:  # is there (D, G) with H - target^2 D < 0?
            trial = minimise(x, goal, _TEMPERATURES[-1] / goal, True)
        except _Certified as hit:
            trial = hit.x
        top = problem.pencil_top(trial)
        if top < gamma:
            x, gamma = trial, top
        reached = gamma <= goal
    stage = 0
    while not reached and gamma > 0.0 and problem.evaluations < max_evaluations:
        trial = minimise(x, gamma, _TEMPERATURES[stage] / gamma, False)
        top = problem.pencil_top(trial)
        gain = max(0.0, (gamma - top) / gamma)
        if top < gamma:
            x, gamma = trial, top
        reached = gamma <= goal
        if gain < 1e-3:  # stalled at this smoothing: sharpen it, or stop at the sharpest
            if stage == len(_TEMPERATURES) - 1 and gain < _RTOL:
                break
            stage = min(stage + 1, len(_TEMPERATURES) - 1)
    d, g = problem.scalings(x)
    g = tuple(gi * scale for gi in g)  # G of M / scale, rescaled to M (D is scale-free)
    # gamma is lambda_max of the pencil of (M / scale, D, G / scale), computed in centred
    # coordinates: the certificate of (d, g) for M, scaled.
    return MuUpperBound(beta=float(np.sqrt(max(0.0, gamma)) * scale), d=d, g=g, evaluations=problem.evaluations,
                        reached_target=bool(target is not None and reached))


def project_onto_surface(equations, jacobian, delta0, tol: float = 1e-13, max_iterations: int = 40):
    """A point of ``equations(delta) = 0`` near ``delta0`` by Gauss-Newton with minimum-norm steps
    (halved while the residual grows); None if it does not get below ``tol``."""
    delta = np.asarray(delta0, dtype=float).copy()
    residual = np.linalg.norm(equations(delta))
    for _ in range(max_iterations):
        if residual <= tol:
            return delta
        step = np.linalg.lstsq(np.atleast_2d(jacobian(delta)), np.atleast_1d(equations(delta)), rcond=None)[0]
        for _ in range(20):
            trial = delta - step
            trial_residual = np.linalg.norm(equations(trial))
            if trial_residual < residual:
                delta, residual = trial, trial_residual
                break
            step = 0.5 * step
        else:
            return None
    return delta if residual <= tol else None


def minimize_inf_norm(equations, jacobian, delta0, max_iterations: int = 100) -> np.ndarray | None:
    """Locally smallest ``max_i |delta_i|`` on the surface ``equations(delta) = 0``.

    ``equations``: ``delta`` (p,) -> (q,) residuals; ``jacobian``: ``delta`` -> (q, p). The start
    ``delta0`` (p,) is first projected onto the surface (:func:`project_onto_surface`), then
    SLSQP solves the epigraph form ``min s  s.t.  -s <= delta_i <= s, equations(delta) = 0``
    (with ``q = p`` the surface is a set of points and the projection is the answer). Returns
    the better of the two points on the surface, or None if the projection failed; the caller
    verifies it.
    """
    projected = project_onto_surface(equations, jacobian, delta0)
    if projected is None:
        return None
    p = projected.size
    sign = np.vstack([np.hstack([-np.eye(p), np.ones((p, 1))]), np.hstack([np.eye(p), np.ones((p, 1))])])
    q = np.size(equations(projected))
    constraints = [
        {"type": "ineq", "fun": lambda z: sign @ z, "jac": lambda z: sign},
        {"type": "eq", "fun": lambda z: np.atleast_1d(equations(z[:p])),
         "jac": lambda z: np.hstack([np.atleast_2d(jacobian(z[:p])), np.zeros((q, 1))])},
    ]
    objective = np.zeros(p + 1)
    objective[-1] = 1.0
    result = scipy.optimize.minimize(lambda z: z[-1], np.append(projected, np.abs(projected).max()),
                                     jac=lambda z: objective, method="SLSQP", constraints=constraints,
                                     options={"maxiter": max_iterations, "ftol": 1e-14})
    if result.success and np.all(np.isfinite(result.x)) and np.abs(result.x[:p]).max() < np.abs(projected).max():
        polished = project_onto_surface(equations, jacobian, result.x[:p])  # SLSQP ends only near the surface
        if polished is not None and np.abs(polished).max() < np.abs(projected).max():
            return polished
    return projected


@dataclass(frozen=True)
class MuLowerBound:
    """``mu(M) >= beta = 1 / max|delta_i|``, proved by the destabilising ``delta`` (p,): a real
    structured ``Delta`` with ``sigma_min(I - M Delta) = residual ~ 0``. ``beta = 0`` and
    ``delta = None`` when no destabilising ``Delta`` was found."""

    beta: float
    delta: np.ndarray | None
    residual: float


# Start points of the lower-bound search: eigenvalues within this tangent of the real axis.
_START_ANGLE = 0.25
# ... and at least this far apart (inf-norm) in direction, so that one region does not take every start.
_START_SEPARATION = 0.25
# Starts promising a max|delta| beyond this multiple of the best found are skipped.
_START_REACH = 2.0
# A Delta is accepted as destabilising when sigma_min(I - M Delta) <= this * (1 + ||M Delta||_2).
SINGULARITY_TOL = 1e-8


def _search_directions(p: int, count: int = 256) -> np.ndarray:
    """``count`` start directions on the unit inf-norm sphere, deterministic: the 2 p axis
    directions, the vertices (all of them when they fit), then fixed pseudo-random points on the
    faces (Gaussian samples divided by their inf-norm)."""
    axes = np.vstack([np.eye(p), -np.eye(p)])
    if 2**p <= count // 2:
        vertices = np.array([[1.0 - 2.0 * ((k >> i) & 1) for i in range(p)] for k in range(2**p)])
    else:
        vertices = np.vstack([np.ones(p), -np.ones(p)])
    rng = np.random.default_rng(0)
    faces = rng.standard_normal((max(0, count - len(axes) - len(vertices)), p))
    faces /= np.abs(faces).max(axis=1, keepdims=True)
    return np.vstack([axes, vertices, faces])


def mu_lower_bound(m, blocks, max_starts: int = 64) -> MuLowerBound:
    """Lower bound of the real repeated-scalar mu of ``m`` (n, n) with an actual destabilising Delta.

    Over 256 directions ``d`` on the inf-norm sphere (axes, vertices, points on the faces), an
    eigenvalue ``lambda`` of ``M Delta(d)`` near the real axis gives ``delta = d / Re(lambda)``,
    for which ``M Delta`` has the eigenvalue ``lambda / Re(lambda)`` near 1. From the
    ``max_starts`` most promising, distinct directions, Newton steps on the phase of that
    eigenvalue (it is invariant to the scale of delta, so the steps move across directions)
    make it real, rescaling makes it exactly 1, and SLSQP (:func:`minimize_inf_norm`) lowers
    ``max|delta_i|`` along the surface ``det(I - M Delta) = 0``. A Delta counts only if
    ``sigma_min(I - M Delta) <= SINGULARITY_TOL (1 + ||M Delta||)``.
    """
    m = _check_matrix(m)
    sizes = _check_blocks(blocks, m.shape[0])
    if int(max_starts) != max_starts or max_starts < 1:
        raise ValueError(f"max_starts: expected a positive integer, got {max_starts}")
    selectors = [np.repeat(np.eye(sizes.size)[i], sizes) for i in range(sizes.size)]
    floor = 1e-10 * np.linalg.norm(m)  # eigenvalues this small would need a huge Delta (axis directions are singular)

    def verified(delta):
        scaled = m * structured_delta(delta, sizes)
        residual = np.linalg.svd(np.eye(m.shape[0]) - scaled, compute_uv=False)[-1]
        return residual if residual <= SINGULARITY_TOL * (1.0 + np.linalg.norm(scaled, 2)) else None

    def eigen_near_one(delta, near=1.0):
        """The eigenvalue of M Delta nearest ``near`` and d lambda / d delta (y^H M E_i x / y^H x)."""
        values, left, right = scipy.linalg.eig(m * structured_delta(delta, sizes), left=True, right=True)
        k = np.argmin(np.abs(values - near))
        y, x = left[:, k], right[:, k]
        return values[k], np.array([np.vdot(y, m @ (e * x)) for e in selectors]) / np.vdot(y, x)

    def equations(delta):
        value = eigen_near_one(delta)[0]
        return np.array([value.real - 1.0, value.imag])

    def jacobian(delta):
        grads = eigen_near_one(delta)[1]
        return np.vstack([grads.real, grads.imag])

    def real_root(delta):
        """Newton on Im(lambda) with delta rescaled so that Re(lambda) = 1 (lambda is homogeneous
        of degree 1 in delta, its gradient of degree 0), following the eigenvalue by its linear
        prediction; None if it does not converge."""
        value, grads = eigen_near_one(delta)
        for _ in range(40):
            if abs(value.real) <= floor:
                return None
            delta, value = delta / value.real, value / value.real
            if abs(value.imag) <= 1e-14:
                return delta
            step = value.imag * grads.imag / (grads.imag @ grads.imag)
            for _ in range(20):
                trial_value, trial_grads = eigen_near_one(delta - step, near=value - grads @ step)
                if abs(trial_value.real) > floor and abs(trial_value.imag / trial_value.real) < abs(value.imag):
                    break
                step = 0.5 * step
            else:
                return None
            delta, value, grads = delta - step, trial_value, trial_grads
        return None

    # Start points: eigenvalues of M Delta(d) within a small angle of the real axis, over many
    # directions d; ranked by the promised max|delta| inflated by the phase error (a large
    # eigenvalue far from the real axis often has no root nearby), one per neighbourhood of d.
    candidates = []
    for d in _search_directions(sizes.size):
        values = np.linalg.eigvals(m * structured_delta(d, sizes))
        near_real = values[(np.abs(values.imag) <= _START_ANGLE * np.abs(values.real)) & (np.abs(values.real) > floor)]
        candidates += [(np.abs(d / value.real).max() * (1.0 + abs(value.imag / value.real) / _START_ANGLE), d,
                        d / value.real) for value in near_real]
    candidates.sort(key=lambda c: c[0])
    best, best_residual, used = None, np.nan, []
    for _, _, delta0 in candidates:
        if len(used) == max_starts:
            break
        direction = delta0 / np.abs(delta0).max()  # d and -d with opposite eigenvalues give the same delta
        if any(np.abs(direction - u).max() <= _START_SEPARATION for u in used):
            continue
        if best is not None and np.abs(delta0).max() > _START_REACH * np.abs(best).max():
            continue  # its root would have to be much smaller than its start promises
        used.append(direction)
        root = real_root(delta0)
        if root is None:
            continue
        for delta in (root, minimize_inf_norm(equations, jacobian, root)):
            if delta is None or (best is not None and np.abs(delta).max() >= np.abs(best).max()):
                continue
            residual = verified(delta)
            if residual is not None:
                best, best_residual = delta, residual
    if best is None:
        return MuLowerBound(beta=0.0, delta=None, residual=np.nan)
    return MuLowerBound(beta=float(1.0 / np.abs(best).max()), delta=best, residual=float(best_residual))
