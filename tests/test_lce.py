"""Discrete-QR Lyapunov exponents (spec 03): the method on systems with independent references.

References: eigenvalues (LTI), Floquet exponents from a monodromy integrated here with
scipy's DOP853 (LTP blade flapping), the Lorenz-63 spectrum and the ``lyapynov`` library.
"""
import lyapynov
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from grstab import lce


def block_lti(real_parts_and_freqs, seed=0):
    """A well-conditioned non-normal LTI matrix with prescribed eigenvalues: ``(sigma, omega)``
    gives a complex pair ``sigma +- j omega`` (a real eigenvalue if omega = 0)."""
    blocks = []
    for sigma, omega in real_parts_and_freqs:
        blocks.append(np.array([[sigma, omega], [-omega, sigma]]) if omega else np.array([[sigma]]))
    n = sum(b.shape[0] for b in blocks)
    d = np.zeros((n, n))
    i = 0
    for b in blocks:
        d[i:i + b.shape[0], i:i + b.shape[0]] = b
        i += b.shape[0]
    v = np.eye(n) + 0.3 * np.random.default_rng(seed).standard_normal((n, n))
    return v @ d @ np.linalg.inv(v)


def floquet_reference(a_of_t, period, n):
    """``log|mu_i| / T`` (descending) from a monodromy integrated with DOP853."""
    sol = solve_ivp(lambda t, y: (a_of_t(t) @ y.reshape(n, n)).ravel(), (0.0, period), np.eye(n).ravel(),
                    method="DOP853", rtol=1e-12, atol=1e-13)
    mu = np.linalg.eigvals(sol.y[:, -1].reshape(n, n))
    return np.sort(np.log(np.abs(mu)) / period)[::-1]


# --- LTI ---------------------------------------------------------------------------------------

LTI_SPECTRUM = [(0.4, 0.0), (-0.3, 2.0), (-1.0, 0.0), (-2.5, 5.0)]


@pytest.mark.parametrize("method,dt,tol", [("expm", 0.05, 2e-3), ("cn", 0.005, 2e-3)])
def test_lti_exponents_are_real_parts_of_eigenvalues(method, dt, tol):
    a = block_lti(LTI_SPECTRUM)
    expected = np.sort(np.linalg.eigvals(a).real)[::-1]
    result = lce.lce_linear(lambda t: a, 400.0, dt, method=method, transient=20.0)
    np.testing.assert_allclose(result.exponents, expected, atol=tol)
    # the complex pair -0.3 +- 2j is averaged and said so; the real eigenvalues are not
    assert result.paired_with.tolist() == [-1, 2, 1, -1, 5, 4]


def test_exponent_sum_is_mean_trace():
    # Liouville: sum of all exponents = trace(A) for any time span, whatever the alignment.
    a = block_lti(LTI_SPECTRUM, seed=3)
    result = lce.lce_linear(lambda t: a, 5.0, 0.05, method="expm")
    assert result.log_sums.sum() / result.time == pytest.approx(np.trace(a), abs=1e-10)


def test_economy_finds_the_leading_exponent_of_a_decoupled_system():
    # With the identity as start basis, e_1 would stay in its own coordinate and give -1.
    a = np.diag([-1.0, -2.0, 3.0])
    result = lce.lce_linear(lambda t: a, 20.0, 0.1, 1, method="expm", transient=5.0)
    assert result.exponents[0] == pytest.approx(3.0, abs=1e-9)


@pytest.mark.parametrize("q", [1, 2, 4])
def test_economy_equals_leading_block_of_full(q):
    a = block_lti(LTI_SPECTRUM, seed=5)
    full = lce.lce_linear(lambda t: a, 50.0, 0.02)
    econ = lce.lce_linear(lambda t: a, 50.0, 0.02, q)
    assert econ.basis.shape == (6, q)
    np.testing.assert_allclose(econ.log_sums, full.log_sums[:q], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(econ.basis, full.basis[:, :q], atol=1e-9)


# --- LTP: blade flapping (nondimensional time = azimuth, period 2 pi) ---------------------------

LOCK, NU = 12.0, 1.0


def flapping_matrix(t, mu):
    t = np.asarray(t, dtype=float)
    a = np.zeros(t.shape + (2, 2))
    a[..., 0, 1] = 1.0
    a[..., 1, 0] = -(NU**2 + LOCK / 8.0 * (4.0 / 3.0 * mu * np.cos(t) + mu**2 * np.sin(2.0 * t)))
    a[..., 1, 1] = -LOCK / 8.0 * (1.0 + 4.0 / 3.0 * mu * np.sin(t))
    return a


# mu = 0, 0.1: a complex pair (double value -g/16); 0.5, 0.8, 1.2, 1.5: split into two real
# values; 1.0 lies in a narrow band (about 0.955..1.025) where the pair merges again.
@pytest.mark.parametrize("mu,paired", [(0.0, True), (0.1, True), (0.5, False), (0.8, False),
                                       (1.0, True), (1.2, False), (1.5, False)])
def test_blade_flapping_matches_floquet(mu, paired):
    period = 2.0 * np.pi
    expected = floquet_reference(lambda t: flapping_matrix(t, mu), period, 2)
    # Whole periods: the bounded periodic part of log|y| then cancels between start and end.
    result = lce.lce_linear(lambda t: flapping_matrix(t, mu), 20 * period, period / 400, vectorized=True,
                            transient=5 * period)
    np.testing.assert_allclose(result.exponents, expected, atol=1e-3)
    assert (result.paired_with.tolist() == [1, 0]) == paired
    if paired:
        assert expected[0] == pytest.approx(-LOCK / 16.0, abs=1e-9)
    else:
        assert expected[0] - expected[1] > 0.1


def test_cn_and_expm_converge_at_second_order():
    mu, period = 1.5, 2.0 * np.pi
    expected = floquet_reference(lambda t: flapping_matrix(t, mu), period, 2)
    errors = {}
    for method in lce.METHODS:
        for steps in (100, 200):
            result = lce.lce_linear(lambda t: flapping_matrix(t, mu), 10 * period, period / steps,
                                    vectorized=True, transient=5 * period, method=method)
            errors[method, steps] = np.abs(result.exponents - expected).max()
        assert 3.0 < errors[method, 100] / errors[method, 200] < 5.0


# --- Lorenz-63 vs lyapynov and the reference spectrum ---------------------------------------------

SIGMA, RHO, BETA = 10.0, 28.0, 8.0 / 3.0


def lorenz(x, t=0.0):
    return np.array([SIGMA * (x[1] - x[0]), x[0] * (RHO - x[2]) - x[1], x[0] * x[1] - BETA * x[2]])


def lorenz_jacobian(x, t=0.0):
    x = np.asarray(x, dtype=float)
    j = np.zeros(x.shape[:-1] + (3, 3))
    j[..., 0, 0], j[..., 0, 1] = -SIGMA, SIGMA
    j[..., 1, 0], j[..., 1, 1], j[..., 1, 2] = RHO - x[..., 2], -1.0, -x[..., 0]
    j[..., 2, 0], j[..., 2, 1], j[..., 2, 2] = x[..., 1], x[..., 0], -BETA
    return j


def test_lorenz_against_lyapynov_and_reference():
    dt, n_forward, n_compute = 0.005, 2000, 20000
    system = lyapynov.ContinuousDS(np.array([1.0, 1.0, 1.0]), 0.0, lorenz, lorenz_jacobian, dt)
    # The same RK4 trajectory for both: lyapynov's own integrator, on a copy.
    trajectory = system.copy()
    trajectory.forward(n_forward, False)
    states = trajectory.forward(n_compute, True)  # (n_compute + 1, 3), from the start of the average
    theirs = np.sort(lyapynov.LCE(system, 3, n_forward, n_compute, False))[::-1]
    # lyapynov starts from the identity and holds J over each step (RK4 of y' = J y); so do we,
    # with J at the step's end. expm is exact for the held J, RK4 nearly so: same answer.
    jac = lorenz_jacobian(states[1:])
    same = lce.lce_along_trajectory(jac, dt, basis=np.eye(3), method="expm")
    np.testing.assert_allclose(same.exponents, theirs, atol=2e-3)
    assert same.exponents.sum() == pytest.approx(-(SIGMA + 1.0 + BETA), abs=1e-9)  # Liouville
    # Crank-Nicolson's own O(h^2) error is visible on the fast stable direction (h lambda_3 ~ 0.07).
    cn = lce.lce_along_trajectory(jac, dt, basis=np.eye(3), method="cn")
    np.testing.assert_allclose(cn.exponents, theirs, atol=0.02)
    # 100 s of a chaotic trajectory: the finite-time spread about the reference is ~0.01
    for exponents in (theirs, same.exponents, cn.exponents):
        np.testing.assert_allclose(exponents, [0.906, 0.0, -14.572], atol=0.03)
    assert same.paired_with.tolist() == [-1, -1, -1]


# --- the sliding window ---------------------------------------------------------------------------

def sliding(n, **kwargs):
    kwargs.setdefault("window_steps", 400)
    return lce.SlidingWindowLCE(n, **kwargs)


def test_window_is_the_continuous_run_over_its_last_steps():
    # The basis runs on across windows: the window sums equal the difference of the running
    # sums of one uninterrupted batch run.
    a = block_lti(LTI_SPECTRUM, seed=7)
    jac = np.broadcast_to(a, (1000, 6, 6))
    dt = 0.01
    window = sliding(6, window_steps=300)
    window.push_many(jac, dt)
    batch = lce.lce_along_trajectory(jac, dt, history=True)
    running_sums = batch.history * (dt * np.arange(1, 1001))[:, None]
    expected = (running_sums[-1] - running_sums[-301]) / (300 * dt)
    estimate = window.estimate()
    np.testing.assert_allclose(estimate.raw_exponents, np.sort(expected)[::-1], rtol=1e-9, atol=1e-12)
    assert estimate.sample_count == 300 and estimate.window_s == pytest.approx(3.0)
    np.testing.assert_allclose(window.basis, batch.basis, atol=1e-10)


def test_push_push_many_and_push_propagator_agree():
    a = block_lti(LTI_SPECTRUM, seed=2)
    jac = a + 0.1 * np.sin(np.arange(50))[:, None, None] * np.eye(6)
    dts = 0.01 + 0.001 * np.cos(np.arange(50))
    for method in lce.METHODS:
        one, many, stm = sliding(6, method=method), sliding(6, method=method), sliding(6, method=method)
        for j, h in zip(jac, dts):
            assert one.push(j, h)
            assert stm.push_propagator(lce.step_propagators(j, h, method), h)
        assert many.push_many(jac, dts) == 50
        for other in (many, stm):
            np.testing.assert_allclose(one.estimate().raw_exponents, other.estimate().raw_exponents, rtol=1e-10)
            np.testing.assert_allclose(one.basis, other.basis, atol=1e-12)


def test_window_tracks_an_lti_step_within_one_window():
    # A 2-state oscillator whose damping changes at the step; the window reading moves from one
    # real part to the other within about one window, and is right on both sides.
    def oscillator(sigma, omega=3.0):
        return np.array([[sigma, omega], [-omega, sigma]])

    dt, w = 0.01, 500
    window = sliding(2, window_steps=w, zero_tol=0.02, method="expm")  # expm: exact for LTI
    window.push_many(np.broadcast_to(oscillator(-0.2), (3 * w, 2, 2)), dt)
    before = window.estimate()
    assert before.exponents == pytest.approx([-0.2, -0.2], abs=1e-6)
    assert before.paired_with.tolist() == [1, 0] and before.converged and before.regime == "stable"
    readings = []
    for _ in range(2 * w):
        window.push(oscillator(0.3), dt)
        readings.append(window.estimate().exponents[0])
    readings = np.array(readings)
    assert readings[w - 1] == pytest.approx(0.3, abs=1e-6)  # one window after the step
    assert window.estimate().regime == "unstable"
    crossed_half = np.argmax(readings > 0.05)
    assert 0.4 * w < crossed_half < 0.6 * w  # a boxcar window: half-way after half a window


def test_regime_reading():
    def reading(sigma):
        window = sliding(2, window_steps=200, zero_tol=0.01)
        window.push_many(np.broadcast_to(np.array([[sigma, 2.0], [-2.0, sigma]]), (400, 2, 2)), 0.01)
        return window.estimate()

    assert lce.REGIMES == ("stable", "limit_cycle", "unstable", "unknown")
    assert reading(-0.1).regime == "stable"
    assert reading(0.1).regime == "unstable"
    assert reading(0.0).regime == "limit_cycle"
    assert reading(0.005).regime == "limit_cycle"
    fresh = sliding(2, window_steps=200)
    assert fresh.estimate().regime == "unknown" and fresh.estimate().sample_count == 0
    fresh.push_many(np.broadcast_to(np.array([[-0.1, 2.0], [-2.0, -0.1]]), (100, 2, 2)), 0.01)
    half = fresh.estimate()
    assert not half.converged and half.regime == "unknown" and half.sample_count == 100


def test_convergence_change_sees_a_moving_estimate():
    dt, w = 0.01, 400
    window = sliding(1, window_steps=w, method="expm")
    window.push_many(np.full((w, 1, 1), -1.0), dt)
    assert window.estimate().convergence_change == pytest.approx(0.0, abs=1e-12)
    window.push_many(np.full((w // 4, 1, 1), 1.0), dt)
    # the newest quarter has +1, the older three quarters -1: whole window -0.5, early part -1
    estimate = window.estimate()
    assert estimate.exponents[0] == pytest.approx(-0.5, abs=1e-9)
    assert estimate.convergence_change == pytest.approx(0.5, abs=1e-9)
    assert not estimate.converged and estimate.regime == "unknown"


def test_gap_empties_the_window_and_keeps_the_basis():
    a = block_lti(LTI_SPECTRUM, seed=1)
    window = sliding(6, window_steps=100)
    window.push_many(np.broadcast_to(a, (150, 6, 6)), 0.01)
    basis = window.basis
    assert window.push(a, 0.2) is False  # 20 nominal steps: a gap
    assert window.gap_count == 1 and window.sample_count == 0
    np.testing.assert_array_equal(window.basis, basis)
    assert window.estimate().regime == "unknown"
    # in a batch: the gap splits it, only the steps after it remain in the window
    dts = np.full(120, 0.01)
    dts[30] = 1.0
    assert window.push_many(np.broadcast_to(a, (120, 6, 6)), dts) == 119
    assert window.gap_count == 2 and window.sample_count == 89


# --- building blocks and bad input ----------------------------------------------------------------

def test_positive_qr():
    z = np.random.default_rng(4).standard_normal((7, 3))
    q, r = lce.positive_qr(z)
    np.testing.assert_allclose(q @ r, z, atol=1e-12)
    np.testing.assert_allclose(q.T @ q, np.eye(3), atol=1e-12)
    assert np.all(np.diag(r) > 0) and np.allclose(r, np.triu(r))


def test_step_propagators_against_expm_and_cn_formula():
    j = block_lti(LTI_SPECTRUM, seed=6)
    h = 0.01
    cn = lce.step_propagators(j, h, "cn")
    eye = np.eye(6)
    np.testing.assert_allclose(cn, np.linalg.solve(eye - h / 2 * j, eye + h / 2 * j), atol=1e-13)
    np.testing.assert_allclose(lce.step_propagators(j[None], [h], "expm")[0], expm(j * h), atol=1e-13)


def test_pair_average():
    averaged, raw, paired = lce.pair_average([-1.0, 0.5, 0.49, -1.005, -1.01, -3.0], 0.02)
    assert raw.tolist() == [0.5, 0.49, -1.0, -1.005, -1.01, -3.0]
    assert paired.tolist() == [1, 0, 3, 2, -1, -1]  # greedy from the top: -1.01 is left alone
    np.testing.assert_allclose(averaged, [0.495, 0.495, -1.0025, -1.0025, -1.01, -3.0])


def test_state_scale_leaves_exponents_and_changes_coordinates_only():
    a = block_lti(LTI_SPECTRUM, seed=8)
    scale = np.array([1.0, 10.0, 0.1, 3.0, 1.0, 100.0])
    plain = lce.lce_linear(lambda t: a, 200.0, 0.05, method="expm", transient=20.0)
    scaled = lce.lce_linear(lambda t: a, 200.0, 0.05, method="expm", transient=20.0, state_scale=scale)
    np.testing.assert_allclose(scaled.exponents, plain.exponents, atol=5e-3)


@pytest.mark.parametrize("call,match", [
    (lambda: lce.step_propagators(np.zeros((3, 2)), 0.1), "jacobians"),
    (lambda: lce.step_propagators(np.zeros((2, 2)), -0.1), "dt"),
    (lambda: lce.step_propagators(np.zeros((2, 2)), 0.1, "rk4"), "method"),
    (lambda: lce.step_propagators(np.full((2, 2), np.nan), 0.1), "finite"),
    (lambda: lce.lce_along_trajectory(np.zeros((5, 2, 2)), 0.1, 3), "n_exponents"),
    (lambda: lce.lce_along_trajectory(np.zeros((5, 2, 2)), 0.1, basis=np.eye(3)), "basis"),
    (lambda: lce.lce_from_propagators(np.zeros((5, 2, 2)), 0.1), "lost rank"),
    (lambda: lce.lce_linear(lambda t: np.eye(2), 0.0, 0.1), "duration"),
    (lambda: lce.lce_linear(lambda t: np.eye(2), 1.0, 0.1, transient=-1.0), "transient"),
    (lambda: lce.lce_along_trajectory(np.zeros((5, 2, 2)), 0.1, state_scale=[1.0, 0.0]), "state_scale"),
    (lambda: lce.pair_average([1.0], -0.1), "pair_tol"),
    (lambda: lce.SlidingWindowLCE(4, window_steps=2), "window_steps"),
    (lambda: lce.SlidingWindowLCE(4, 5), "n_exponents"),
    (lambda: lce.SlidingWindowLCE(4, method="euler"), "method"),
    (lambda: lce.SlidingWindowLCE(4, gap_factor=1.0), "gap_factor"),
    (lambda: lce.SlidingWindowLCE(4, zero_tol=np.nan), "zero_tol"),
    (lambda: lce.SlidingWindowLCE(2).push(np.eye(3), 0.1), "jacobian"),
    (lambda: lce.SlidingWindowLCE(2).push(np.eye(2), 0.0), "dt"),
    (lambda: lce.SlidingWindowLCE(2).push_many(np.zeros((3, 2, 2)), [0.1, 0.1]), "dts"),
])
def test_bad_input_is_a_clear_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_non_finite_jacobian_leaves_the_window_untouched():
    window = sliding(2)
    window.push(np.array([[-0.1, 1.0], [-1.0, -0.1]]), 0.01)
    basis, count = window.basis, window.sample_count
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="finite"):
            window.push(np.full((2, 2), bad), 0.01)
        with pytest.raises(ValueError, match="finite"):
            window.push_many(np.full((3, 2, 2), bad), 0.01)
    np.testing.assert_array_equal(window.basis, basis)
    assert window.sample_count == count
