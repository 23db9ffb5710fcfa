"""grstab.floquet: accurate and switched monodromies, checked against analytic cases, scipy and spec 02."""
import numpy as np
import pytest
import scipy.linalg

from grstab import floquet, presets
from grstab.model import state_matrix
from grstab.presets import sanches2013

OMEGA = 10.0 * np.pi
PERIOD = 0.2

# Spec 01, all four blade stiffnesses +8.5 %: the 12 multipliers, in conjugate pairs.
SPEC_MULTIPLIERS_8_5 = [0.1836 + 0.7602j, -0.6978 + 0.7166j, -0.5908 + 0.4743j, -0.7086 + 0.5469j,
                        -0.5959 + 0.6878j, -0.5959 + 0.6878j]


def loop_switched_monodromy(a_stack, h):
    """Naive reference: scipy.linalg.expm per interval, multiplied in time order."""
    r = np.eye(a_stack.shape[-1])
    for a in a_stack:
        r = scipy.linalg.expm(a * h) @ r
    return r


@pytest.fixture(scope="module")
def nominal_monodromy():
    return floquet.monodromy(sanches2013(), OMEGA)


def test_expm_stack_matches_scipy_over_a_range_of_norms():
    rng = np.random.default_rng(1)
    scales = np.geomspace(1e-4, 40.0, 30)[:, None, None]
    stack = rng.normal(size=(30, 12, 12)) * scales
    expected = np.array([scipy.linalg.expm(a) for a in stack])
    got = floquet.expm_stack(stack)
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-13 * np.abs(expected).max())
    z = rng.normal(size=(3, 5, 5)) + 1j * rng.normal(size=(3, 5, 5))
    np.testing.assert_allclose(floquet.expm_stack(z), [scipy.linalg.expm(m) for m in z], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(floquet.expm_stack(stack[0]), expected[0], rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("m", [1, 2, 7, 16])
def test_ordered_product_is_the_time_ordered_product(m):
    rng = np.random.default_rng(m)
    stack = rng.normal(size=(2, m, 4, 4))
    expected = []
    for batch in stack:
        r = np.eye(4)
        for factor in batch:
            r = factor @ r
        expected.append(r)
    np.testing.assert_allclose(floquet.ordered_product(stack), expected, rtol=1e-12, atol=1e-12)


def test_lti_monodromy_is_expm_a_t():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(6, 6)) - 1.5 * np.eye(6)
    expected = scipy.linalg.expm(a * 1.7)
    np.testing.assert_allclose(floquet.ltp_monodromy(lambda t: a, 1.7, 6), expected, rtol=1e-8, atol=1e-10)
    # The switched approximation of a constant A is exact for any n_h.
    np.testing.assert_allclose(floquet.switched_monodromy(np.broadcast_to(a, (13, 6, 6)), 1.7 / 13), expected,
                               rtol=1e-11, atol=1e-13)


def test_commuting_ltp_has_the_closed_form_monodromy():
    # A(t) = (1 + 0.8 sin t) A0 commutes with itself at all times: Phi(2 pi) = expm(2 pi A0),
    # since the sine integrates to zero over the period.
    rng = np.random.default_rng(3)
    a0 = rng.normal(size=(4, 4)) * 0.3
    expected = scipy.linalg.expm(2 * np.pi * a0)
    got = floquet.ltp_monodromy(lambda t: (1.0 + 0.8 * np.sin(t)) * a0, 2 * np.pi, 4)
    np.testing.assert_allclose(got, expected, rtol=1e-8, atol=1e-10)


def test_magnus_monodromy_of_analytic_cases():
    # Constant A: every Magnus step is exp(A h) exactly. Commuting A(t) = (1 + 0.8 sin t) A0: expm(2 pi A0).
    rng = np.random.default_rng(2)
    a = rng.normal(size=(6, 6)) - 1.5 * np.eye(6)
    got = floquet.magnus_monodromy(lambda t: np.broadcast_to(a, (len(t), 6, 6)), 1.7)
    np.testing.assert_allclose(got, scipy.linalg.expm(a * 1.7), rtol=1e-11, atol=1e-13)
    a0 = np.random.default_rng(3).normal(size=(4, 4)) * 0.3
    got = floquet.magnus_monodromy(lambda t: (1.0 + 0.8 * np.sin(t))[:, None, None] * a0, 2 * np.pi)
    np.testing.assert_allclose(got, scipy.linalg.expm(2 * np.pi * a0), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("preset_name", ["sanches2013", "hammond1974"])
def test_rotor_monodromy_agrees_with_tight_dop853_on_aged_rotors_and_off_speeds(preset_name):
    # floquet.monodromy (Magnus, step doubling) against the independent adaptive integrator at a
    # tolerance 1000x tighter, on rotors aged per blade and at speeds far from nominal.
    nominal = presets.preset(preset_name)
    rng = np.random.default_rng(11)
    for k in range(4):
        rotor = nominal.aged(rng.uniform(-0.4, 0.2, 4), rng.uniform(-1.0, 0.5, 4)) if k else nominal
        omega = nominal.omega_nominal * (rng.uniform(0.3, 1.5) if k > 1 else 1.0)
        reference = floquet.ltp_monodromy(lambda t: state_matrix(rotor, omega * t, omega), 2 * np.pi / omega,
                                          rotor.n_states, rtol=1e-13)
        got = floquet.monodromy(rotor, omega)
        assert np.abs(got - reference).max() <= 1e-9 * max(1.0, np.abs(reference).max()), (k, omega)
        assert floquet.max_multiplier(got) == pytest.approx(floquet.max_multiplier(reference), abs=1e-10)


def test_magnus_integrator_is_sixth_order():
    # Halving the step divides the error by ~2^6 = 64 (the step doubling's error estimate relies on it).
    rotor, omega = sanches2013(), OMEGA
    a_of_times = lambda t: state_matrix(rotor, omega * t, omega)  # noqa: E731
    reference = floquet.ltp_monodromy(lambda t: a_of_times(np.atleast_1d(t))[0], PERIOD, rotor.n_states, rtol=1e-13)
    errors = [np.abs(floquet._magnus6_product(a_of_times, 0.0, PERIOD, steps) - reference).max() for steps in (16, 32)]
    assert 40.0 < errors[0] / errors[1] < 90.0, errors


@pytest.mark.parametrize("omega, adaptive", [(OMEGA, False), (0.01, True)])
def test_rotor_monodromy_integrates_adaptively_only_where_fixed_steps_do_not_converge(monkeypatch, omega, adaptive):
    # At 0.01 rad/s one period holds ~1e4 radians of the hub's motion: the fixed steps give up,
    # and the result is the adaptive integrator's.
    calls = []
    solve = floquet.solve_ivp
    monkeypatch.setattr(floquet, "solve_ivp", lambda *a, **k: calls.append(1) or solve(*a, **k))
    rotor = sanches2013()
    got = floquet.monodromy(rotor, omega)
    assert bool(calls) is adaptive
    if adaptive:
        reference = floquet.ltp_monodromy(lambda t: state_matrix(rotor, omega * t, omega), 2 * np.pi / omega,
                                          rotor.n_states)
        np.testing.assert_array_equal(got, reference)


def test_magnus_monodromy_refuses_a_tolerance_it_cannot_reach():
    a = np.array([[0.0, 1.0], [-1.0, -0.1]])
    with pytest.raises(RuntimeError, match="no convergence to rtol"):
        floquet.magnus_monodromy(lambda t: (1.0 + 0.5 * np.cos(t))[:, None, None] * a + np.sin(t)[:, None, None] * a.T,
                                 2 * np.pi, rtol=1e-17)


def test_nominal_sanches2013_largest_multiplier(nominal_monodromy):
    largest = floquet.max_multiplier(nominal_monodromy)
    assert round(largest, 3) == 0.982
    assert largest == pytest.approx(0.98199, abs=5e-5)
    # Tightening the tolerance does not move it: the reference is converged.
    tight = floquet.max_multiplier(floquet.monodromy(sanches2013(), OMEGA, rtol=1e-12))
    assert tight == pytest.approx(largest, abs=1e-9)


def test_symmetric_stiffness_plus_8_5_percent_gives_the_spec_multipliers():
    mu = floquet.multipliers(floquet.monodromy(sanches2013().aged(stiffness_deviation=0.085), OMEGA))
    expected = np.array(SPEC_MULTIPLIERS_8_5 + [np.conj(v) for v in SPEC_MULTIPLIERS_8_5])
    remaining = list(mu)
    for value in expected:  # match each spec value to its nearest computed multiplier
        nearest = int(np.argmin(np.abs(np.array(remaining) - value)))
        assert abs(remaining.pop(nearest) - value) < 1.5e-4, value
    assert np.abs(mu[0]) == pytest.approx(1.0002, abs=1e-4)
    assert np.abs(mu[0]) > 1.0  # marginally unstable


def test_switched_converges_to_accurate(nominal_monodromy):
    rotor = sanches2013()
    reference = np.sort_complex(floquet.multipliers(nominal_monodromy))
    matrix_errors, multiplier_errors = [], []
    for n_h in (25, 50, 100, 200):
        psi = 2 * np.pi * np.arange(n_h) / n_h
        approx = floquet.switched_monodromy(state_matrix(rotor, psi, OMEGA), PERIOD / n_h)
        matrix_errors.append(np.abs(approx - nominal_monodromy).max() / np.abs(nominal_monodromy).max())
        multiplier_errors.append(np.abs(np.sort_complex(floquet.multipliers(approx)) - reference).max())
    # The matrix converges at first order (holding A at the interval start is a half-step time
    # shift, a similarity transform of order h); its eigenvalues, which the shift cannot change,
    # at second order.
    matrix_orders = np.log2(np.array(matrix_errors[:-1]) / np.array(matrix_errors[1:]))
    multiplier_orders = np.log2(np.array(multiplier_errors[:-1]) / np.array(multiplier_errors[1:]))
    assert np.all(matrix_orders > 0.9), matrix_orders
    assert np.all(multiplier_orders > 1.8), multiplier_orders
    assert multiplier_errors[-1] < 1e-5


def test_batched_switched_equals_per_point_loop():
    rotor = sanches2013()
    n_h = 8
    psi = 2 * np.pi * np.arange(n_h) / n_h
    omegas = np.array([[25.0, 30.0, 35.0], [OMEGA, 40.0, 20.0]])
    stack = np.stack([[state_matrix(rotor.aged(0.05 * j), psi, w) for j, w in enumerate(row)] for row in omegas])
    steps = 2 * np.pi / omegas / n_h
    batched = floquet.switched_monodromy(stack, steps)
    assert batched.shape == (2, 3, 12, 12)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(batched[i, j], loop_switched_monodromy(stack[i, j], steps[i, j]),
                                       rtol=1e-10, atol=1e-12)


def test_multipliers_exponents_and_max_are_consistent(nominal_monodromy):
    mu = floquet.multipliers(nominal_monodromy)
    assert np.all(np.diff(np.abs(mu)) <= 1e-12)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(np.linalg.eigvals(nominal_monodromy)))
    exponents = floquet.floquet_exponents(nominal_monodromy, PERIOD)
    np.testing.assert_allclose(np.exp(exponents * PERIOD), mu, rtol=1e-12)
    assert exponents[0].real == pytest.approx(np.log(0.98199) / PERIOD, abs=5e-4)  # spec 3: about -0.091 1/s
    stack = np.stack([nominal_monodromy, 2 * nominal_monodromy])
    np.testing.assert_allclose(floquet.max_multiplier(stack), [abs(mu[0]), 2 * abs(mu[0])])


@pytest.mark.parametrize("call, name", [
    (lambda: floquet.switched_monodromy(np.zeros((4, 3)), 0.1), "a_stack"),
    (lambda: floquet.switched_monodromy(np.zeros((2, 4, 3, 3)), -0.1), "h"),
    (lambda: floquet.switched_monodromy(np.zeros((2, 4, 3, 3)), [0.1, 0.2, 0.3]), "h"),
    (lambda: floquet.ltp_monodromy(lambda t: np.eye(2), 0.0, 2), "period"),
    (lambda: floquet.ltp_monodromy(lambda t: np.eye(2), 1.0, 2, rtol=0.0), "rtol"),
    (lambda: floquet.magnus_monodromy(lambda t: np.zeros((len(t), 2, 2)), np.inf), "period"),
    (lambda: floquet.magnus_monodromy(lambda t: np.zeros((len(t), 2, 2)), 1.0, rtol=1.0), "rtol"),
    (lambda: floquet.magnus_monodromy(lambda t: np.zeros((2, 2)), 1.0), "a_of_times"),
    (lambda: floquet.magnus_monodromy(lambda t: np.zeros((len(t), 2, 2)), 1.0, max_steps=100), "max_steps"),
    (lambda: floquet.monodromy(sanches2013(), -1.0), "omega"),
    (lambda: floquet.multipliers(np.zeros((3, 2))), "r"),
    (lambda: floquet.expm_stack(np.full((2, 2), np.nan)), "a"),
])
def test_bad_input_raises_value_error_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        call()
