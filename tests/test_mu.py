"""grstab.mu: real repeated-scalar mu bounds on plain matrices, against independent references.

References: a cvxpy LMI oracle of the D-G upper bound (Clarabel, bisection on beta^2), a 1-D
brute-force root search over the inf-norm circle for two scalars, the LP of a rank-one matrix,
diagonal and real matrices whose mu is known in closed form.
"""
import warnings

import cvxpy as cp
import numpy as np
import scipy.linalg
import pytest
import scipy.optimize

from grstab.mu import (_Scalings, certify_scalings, minimize_inf_norm, mu_lower_bound, mu_upper_bound,
                       singularity_residual, structured_delta)


def random_matrix(seed, n, real=False):
    rng = np.random.default_rng(seed)
    m = rng.standard_normal((n, n))
    return m if real else m + 1j * rng.standard_normal((n, n))


def lmi_upper_bound(m, blocks, rtol=1e-7):
    """inf beta such that M^H D M + j (G M - M^H G) - beta^2 D <= t I with t < 0, D >= 0,
    tr D = n (D, G block diagonal, full Hermitian blocks): bisection on beta, one SDP each."""
    n, k = m.shape[0], len(blocks)
    ds = [cp.Variable((b, b), hermitian=True) for b in blocks]
    gs = [cp.Variable((b, b), hermitian=True) for b in blocks]
    t, level = cp.Variable(), cp.Parameter(nonneg=True)

    def block_diag(parts):
        return cp.bmat([[parts[i] if i == j else np.zeros((blocks[i], blocks[j])) for j in range(k)] for i in range(k)])

    d, g = block_diag(ds), block_diag(gs)
    x = m.conj().T @ d @ m + 1j * (g @ m - m.conj().T @ g) - level * d
    problem = cp.Problem(cp.Minimize(t), [(x + x.H) / 2 << t * np.eye(n), d >> 0, cp.real(cp.trace(d)) == n, t >= -1])
    low, high = 0.0, np.linalg.norm(m, 2) * 1.001
    while high - low > rtol * high:
        level.value = (0.5 * (low + high)) ** 2
        with warnings.catch_warnings():  # "may be inaccurate" near the boundary: t decides
            warnings.simplefilter("ignore")
            problem.solve(solver=cp.CLARABEL)
        feasible = t.value is not None and t.value < -1e-9
        low, high = (low, 0.5 * (low + high)) if feasible else (0.5 * (low + high), high)
    return high


def perimeter(s):
    """The unit inf-norm circle of R^2, parametrised by arc length s in [0, 8)."""
    s = s % 8.0
    if s < 2:
        return np.array([1.0, -1.0 + s])
    if s < 4:
        return np.array([3.0 - s, 1.0])
    if s < 6:
        return np.array([-1.0, 5.0 - s])
    return np.array([s - 7.0, -1.0])


def brute_force_mu_two_scalars(m, blocks, samples=2000):
    """Real mu for two repeated scalars: along the circle ||d||_inf = 1, every sign change of the
    imaginary part of an eigenvalue of M Delta(d) is refined by Brent; mu is the largest |lambda|
    of the real eigenvalues found (delta = d / lambda)."""
    s = np.linspace(0.0, 8.0, samples + 1)
    values = [np.linalg.eigvals(m * np.repeat(perimeter(x), blocks)) for x in s]
    best = 0.0
    for i in range(samples):
        for start in values[i]:
            end = values[i + 1][np.argmin(np.abs(values[i + 1] - start))]
            if start.imag * end.imag >= 0 or abs(start.real) < 1e-6:
                continue

            def tracked(x, start=start, end=end, i=i):
                e = np.linalg.eigvals(m * np.repeat(perimeter(x), blocks))
                return e[np.argmin(np.abs(e - (start + (end - start) * (x - s[i]) / (s[i + 1] - s[i]))))]

            root = scipy.optimize.brentq(lambda x: tracked(x).imag, s[i], s[i + 1], xtol=1e-14)
            best = max(best, abs(tracked(root).real))
    return best


CASES = [([2, 2], 0), ([3, 1], 1), ([2, 3], 2), ([1, 1, 2], 3), ([2, 2, 2], 4), ([3, 3], 5)]


@pytest.mark.parametrize("blocks, seed", CASES)
def test_upper_bound_agrees_with_the_lmi_oracle(blocks, seed):
    m = random_matrix(seed, sum(blocks))
    oracle = lmi_upper_bound(m, blocks)
    result = mu_upper_bound(m, blocks)
    assert result.beta >= oracle * (1 - 1e-5)  # never below the LMI optimum
    assert result.beta <= oracle * (1 + 1e-3)


@pytest.mark.parametrize("blocks, seed", [([2, 3], 1), ([1, 2], 2), ([3, 1], 3)])
def test_returned_scalings_certify_beta(blocks, seed):
    m = random_matrix(seed, sum(blocks))
    result = mu_upper_bound(m, blocks)
    # reproduced to the round-off of an eigensolve with cond(D) (mu_upper_bound's docstring): this
    # case's D has cond 4e6, and the certificate moved by 1.3e-8 between two CPUs' LAPACK builds
    round_off = 1e-14 * np.linalg.cond(scipy.linalg.block_diag(*result.d))
    assert certify_scalings(m, blocks, result.d, result.g) == pytest.approx(result.beta, rel=max(1e-8, round_off))
    for d, g, size in zip(result.d, result.g, blocks):
        assert d.shape == g.shape == (size, size)
        np.testing.assert_allclose(d, d.conj().T, atol=1e-12)
        assert np.linalg.eigvalsh(d)[0] > 0.0


@pytest.mark.parametrize("seed", range(6))
def test_lower_bound_agrees_with_brute_force_for_two_scalars(seed):
    blocks = [2, 3] if seed % 2 == 0 else [1, 4]
    m = random_matrix(100 + seed, 5)
    reference = brute_force_mu_two_scalars(m, blocks)
    result = mu_lower_bound(m, blocks)
    assert reference > 0.1  # these matrices have a real destabilising Delta
    assert result.beta == pytest.approx(reference, rel=1e-7)
    assert result.residual <= 1e-8 * (1 + np.linalg.norm(m * structured_delta(result.delta, blocks), 2))
    assert singularity_residual(m, blocks, result.delta) == pytest.approx(result.residual, abs=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_lower_bound_never_exceeds_the_upper_bound(seed):
    rng = np.random.default_rng(500 + seed)
    blocks = list(rng.integers(1, 3, size=rng.integers(2, 5)))
    m = random_matrix(600 + seed, sum(blocks), real=seed % 3 == 0)
    lower, upper = mu_lower_bound(m, blocks), mu_upper_bound(m, blocks)
    assert lower.beta <= upper.beta * (1 + 1e-8)


def test_one_repeated_block_of_a_real_matrix_is_its_largest_real_eigenvalue():
    m = random_matrix(7, 6, real=True)
    eigenvalues = np.linalg.eigvals(m)
    exact = np.abs(eigenvalues[np.abs(eigenvalues.imag) < 1e-12].real).max()
    lower = mu_lower_bound(m, [6])
    assert lower.beta == pytest.approx(exact, rel=1e-12)
    assert mu_upper_bound(m, [6]).beta >= exact * (1 - 1e-9)


def test_diagonal_matrix_with_scalar_blocks():
    # 1 - m delta = 0 has a real root only for real m: mu = max |real diagonal entries|.
    m = np.diag([2.0 + 1.0j, -1.5, 0.5, 1.0j])
    assert mu_upper_bound(m, [1, 1, 1, 1]).beta == pytest.approx(1.5, rel=1e-6)
    lower = mu_lower_bound(m, [1, 1, 1, 1])
    assert lower.beta == pytest.approx(1.5, rel=1e-12)
    np.testing.assert_allclose(np.abs(lower.delta[1]), 1 / 1.5, rtol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_rank_one_matrix_against_its_linear_program(seed):
    # det(I - a b^H Delta) = 1 - sum_i delta_i c_i with c_i = b_i^H a_i: mu = 1 / min s subject
    # to sum delta_i c_i = 1 (real and imaginary parts), |delta_i| <= s, an LP. The D-G bound is
    # exact for rank one, but its infimum can need D_i -> 0 (seed 3): there the Dinkelbach steps
    # converge linearly and stop about 0.5 % above, hence the 1 % tolerance.
    rng = np.random.default_rng(seed)
    blocks, n = [2, 1, 2], 5
    a, b = (rng.standard_normal(n) + 1j * rng.standard_normal(n) for _ in range(2))
    spans = np.split(np.arange(n), np.cumsum(blocks)[:-1])
    c = np.array([np.vdot(b[s], a[s]) for s in spans])
    lp = scipy.optimize.linprog(np.r_[0.0, 0.0, 0.0, 1.0],
                                A_ub=np.vstack([np.c_[np.eye(3), -np.ones(3)], np.c_[-np.eye(3), -np.ones(3)]]),
                                b_ub=np.zeros(6), A_eq=np.array([np.r_[c.real, 0.0], np.r_[c.imag, 0.0]]),
                                b_eq=[1.0, 0.0], bounds=[(None, None)] * 4)
    exact = 1.0 / lp.x[-1]
    m = np.outer(a, b.conj())
    assert mu_lower_bound(m, blocks).beta == pytest.approx(exact, rel=1e-9)
    upper = mu_upper_bound(m, blocks).beta
    assert exact * (1 - 1e-9) <= upper <= exact * (1 + 1e-2)


def test_zero_matrix_and_target_and_warm_start():
    assert mu_upper_bound(np.zeros((3, 3)), [1, 2]).beta == 0.0
    m = random_matrix(11, 6)
    full = mu_upper_bound(m, [3, 3])
    early = mu_upper_bound(m, [3, 3], target=1.2 * full.beta)
    assert early.reached_target and full.beta * (1 - 1e-9) <= early.beta <= 1.2 * full.beta
    assert early.evaluations < full.evaluations
    nearby = m + 1e-3 * random_matrix(12, 6)
    warm = mu_upper_bound(nearby, [3, 3], warm_start=full)
    cold = mu_upper_bound(nearby, [3, 3])
    assert warm.beta == pytest.approx(cold.beta, rel=1e-3)
    assert certify_scalings(nearby, [3, 3], full.d, full.g) >= warm.beta * (1 - 1e-3)


def test_gradient_of_the_smoothed_objective_matches_finite_differences():
    m = random_matrix(1, 5)
    problem = _Scalings(m, np.array([2, 3]))
    problem.osborne_start()
    x = np.random.default_rng(2).standard_normal(problem.size) * 0.3
    _, grad = problem.value_and_gradient(x, 2.0, 3.0, False)
    step = 1e-6
    numeric = [(problem.value_and_gradient(x + step * e, 2.0, 3.0, False)[0]
                - problem.value_and_gradient(x - step * e, 2.0, 3.0, False)[0]) / (2 * step)
               for e in np.eye(problem.size)]
    np.testing.assert_allclose(grad, numeric, atol=1e-6 * np.abs(grad).max())


@pytest.mark.parametrize("temperature", [200.0, 2.0])
def test_objective_from_the_top_eigenpairs_matches_the_full_spectrum(temperature):
    # 4 blocks of 10: the subset eigensolve (top 8, doubled while the softmax weights need more;
    # at the low temperature every eigenvalue counts and it falls back to the full eigensolve).
    m = random_matrix(7, 40)
    problem = _Scalings(m, np.array([10, 10, 10, 10]))
    problem.osborne_start()
    rng = np.random.default_rng(8)
    x = problem.pack(np.eye(40), np.zeros((40, 40))) + 0.05 * rng.standard_normal(problem.size)
    gamma = 1.5
    value, grad = problem.value_and_gradient(x, gamma, temperature, False)
    ell, g, c = problem.unpack(x)
    d = c * ell @ ell.conj().T + 1e-6 * np.eye(40)
    mc = problem.mc
    w = np.linalg.eigvalsh(mc.conj().T @ d @ mc + 1j * (g @ mc - mc.conj().T @ g) - gamma * d)
    assert value == pytest.approx(w[-1] + np.log(np.exp(temperature * (w - w[-1])).sum()) / temperature, rel=1e-10)
    step = 1e-6
    for i in rng.choice(problem.size, 40, replace=False):
        e = np.zeros(problem.size)
        e[i] = step
        numeric = (problem.value_and_gradient(x + e, gamma, temperature, False)[0]
                   - problem.value_and_gradient(x - e, gamma, temperature, False)[0]) / (2 * step)
        assert grad[i] == pytest.approx(numeric, abs=1e-5 * np.abs(grad).max()), i


def test_minimize_inf_norm_on_a_line():
    # delta_1 + 2 delta_2 = 3: smallest inf-norm point is delta_1 = delta_2 = 1.
    delta = minimize_inf_norm(lambda d: np.array([d[0] + 2 * d[1] - 3]), lambda d: np.array([[1.0, 2.0]]),
                              np.array([3.0, 0.0]))
    np.testing.assert_allclose(delta, [1.0, 1.0], atol=1e-9)


@pytest.mark.parametrize("call, fragment", [
    (lambda: mu_upper_bound(np.eye(3), [1, 1]), "add up to 2"),
    (lambda: mu_upper_bound(np.eye(3), [0, 3]), "positive integers"),
    (lambda: mu_upper_bound(np.eye(3), [1.5, 1.5]), "positive integers"),
    (lambda: mu_upper_bound(np.ones((2, 3)), [2]), "square"),
    (lambda: mu_upper_bound(np.full((2, 2), np.nan), [2]), "finite"),
    (lambda: mu_upper_bound(np.eye(2), [2], target=np.inf), "target"),
    (lambda: mu_lower_bound(np.eye(2), [], ), "non-empty"),
    (lambda: certify_scalings(np.eye(2), [1, 1], (np.eye(1), -np.eye(1)), (np.zeros((1, 1)),) * 2), "positive definite"),
    (lambda: certify_scalings(np.eye(2), [1, 1], (np.eye(2),), (np.zeros((1, 1)),)), "2 blocks"),
    (lambda: mu_upper_bound(np.eye(4), [2, 2], warm_start=mu_upper_bound(np.eye(4), [1, 3])), "warm_start"),
    (lambda: singularity_residual(np.eye(2), [1, 1], [0.5]), "one value per block"),
])
def test_bad_input_gives_a_clear_error(call, fragment):
    with pytest.raises(ValueError, match=fragment):
        call()
