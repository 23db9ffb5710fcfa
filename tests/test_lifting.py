"""grstab.lifting: discretisation against scipy and quadrature, the lifted model against a step-by-step
recursion, the closure identity, the inverse Tustin map and the error table of spec 2.3."""
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from grstab import floquet, lifting
from grstab.lft import UncertainLTP
from grstab.model import state_matrix
from grstab.presets import hammond1974, sanches2013

OMEGA = 10.0 * np.pi


@pytest.fixture(scope="module")
def ltp():
    return UncertainLTP(sanches2013(), OMEGA)


def sub_interval(ltp, n_h, k):
    a, b, c, d = ltp.matrices(ltp.sample_azimuths(n_h))
    return a[k], b[k], c[k], d[k]


@pytest.mark.parametrize("method, scipy_method", [("zoh", "zoh"), ("tustin", "bilinear")])
def test_zoh_and_tustin_match_scipy_cont2discrete(ltp, method, scipy_method):
    n_h = 12
    disc = lifting.discretize_ltp(ltp, n_h, method)
    for k in (0, 5, 11):
        expected = scipy.signal.cont2discrete(sub_interval(ltp, n_h, k), ltp.period / n_h, method=scipy_method)[:4]
        for got, ref in zip((disc.ad[k], disc.bd[k], disc.cd[k], disc.dd[k]), expected):
            np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_foh_integrals_match_quadrature_with_a_singular_a():
    # hammond1974 has no lag spring: at rest (Omega = 0) nothing restores the blade angles, A is singular.
    singular = state_matrix(hammond1974(), 0.4, 0.0)
    assert np.linalg.matrix_rank(singular) < 12
    _, b, c, d = (x[None] for x in UncertainLTP(hammond1974(), 20.7, "damping").matrices(0.4))
    h = 0.01
    disc = lifting.discretize(singular[None], b, c, d, h, "foh")
    # 20-point Gauss-Legendre quadrature: the integrands are entire, so it is exact to round-off.
    nodes, weights = np.polynomial.legendre.leggauss(20)
    s_nodes, s_weights = h * (nodes + 1) / 2, h * weights / 2
    expms = np.array([scipy.linalg.expm(singular * s) for s in s_nodes])
    g0 = np.einsum("k,kij->ij", s_weights, expms)
    g1 = np.einsum("k,kij->ij", s_weights * (h - s_nodes), expms)
    np.testing.assert_allclose(disc.ad[0], scipy.linalg.expm(singular * h), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(disc.bd[0], g0 @ b[0] / h, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(disc.cd[0], c[0] @ g0, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(disc.dd[0], c[0] @ g1 @ b[0] / h, rtol=1e-8, atol=1e-14)


def test_foh_product_of_ad_is_exactly_the_nominal_switched_monodromy(ltp):
    disc = lifting.discretize_ltp(ltp, 100, "foh")
    np.testing.assert_allclose(floquet.ordered_product(disc.ad), ltp.switched_monodromy(np.zeros(4), 100),
                               rtol=0, atol=1e-13)
    tustin = lifting.discretize_ltp(ltp, 100, "tustin")
    gap = np.abs(floquet.ordered_product(tustin.ad) - ltp.switched_monodromy(np.zeros(4), 100)).max()
    assert 1e-8 < gap < 1e-2  # Tustin only approximates it


@pytest.mark.parametrize("method", lifting.METHODS)
def test_lifted_model_reproduces_the_step_by_step_recursion(ltp, method):
    n_h, rng = 7, np.random.default_rng(4)
    disc = lifting.discretize_ltp(ltp, n_h, method)
    lifted = lifting.lifted_lft(disc)
    x0, w = rng.normal(size=12), rng.normal(size=(n_h, 4))
    x, z = x0.copy(), np.empty((n_h, 4))
    for k in range(n_h):
        z[k] = disc.cd[k] @ x + disc.dd[k] @ w[k]
        x = disc.ad[k] @ x + disc.bd[k] @ w[k]
    # V ordering: entry i n_h + k is channel i on interval k.
    w_lifted, z_expected = w.T.ravel(), z.T.ravel()
    np.testing.assert_allclose(lifted.a_ @ x0 + lifted.b_ @ w_lifted, x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lifted.c_ @ x0 + lifted.d_ @ w_lifted, z_expected, rtol=1e-12, atol=1e-12)
    assert lifted.b_.shape == (12, 28) and lifted.d_.shape == (28, 28) and lifted.period == pytest.approx(0.2)


@pytest.mark.parametrize("method", lifting.METHODS)
def test_lifted_closure_equals_the_product_of_closed_loops(ltp, method):
    disc = lifting.discretize_ltp(ltp, 30, method)
    lifted = lifting.lifted_lft(disc)
    deltas = np.vstack([np.full(4, 0.085), np.random.default_rng(5).uniform(-1, 1, size=(3, 4))])
    product = lifting.closed_loop_product(disc, deltas)
    closed = lifted.close(deltas)
    np.testing.assert_allclose(closed, product, rtol=0, atol=1e-13 * np.abs(product).max() * 30)
    # and the product matches a per-delta loop of A_dp(k, Delta) built by hand
    for delta, got in zip(deltas, product):
        r = np.eye(12)
        for k in range(30):
            gain = np.diag(delta) @ np.linalg.inv(np.eye(4) - disc.dd[k] @ np.diag(delta))
            r = (disc.ad[k] + disc.bd[k] @ gain @ disc.cd[k]) @ r
        np.testing.assert_allclose(got, r, rtol=0, atol=1e-12)


def test_discretisation_error_table_is_within_the_spec_ranges():
    blade4 = UncertainLTP(sanches2013(), OMEGA, "stiffness", (3,))
    deltas = np.linspace(-1.0, 1.0, 21)[:, None]
    table = lifting.discretisation_errors(blade4, deltas)
    assert table.nominal_margin == pytest.approx(1 - 0.982, abs=2e-4)
    spec_ranges = {  # spec 2.3, percent of the nominal margin
        "zoh": [(300, 345), (105, 125), (32, 38)],
        "foh": [(15, 18), (1.4, 1.9), (0.0, 0.5)],
        "tustin": [(115, 135), (13.5, 15.5), (1.35, 1.65)],
    }
    for method, row in zip(table.methods, table.error_percent):
        for value, (low, high) in zip(row, spec_ranges[method]):
            assert low <= value <= high, (method, row)


def test_frequency_response_and_inverse_tustin_agree(ltp):
    lifted = lifting.lifted_lft(lifting.discretize_ltp(ltp, 5, "foh"))
    theta = np.array([0.3, 1.1, 2.9])
    response = lifted.frequency_response(theta)
    assert response.shape == (3, 20, 20)
    for t, m in zip(theta, response):
        explicit = lifted.d_ + lifted.c_ @ np.linalg.inv(np.exp(1j * t) * np.eye(12) - lifted.a_) @ lifted.b_
        np.testing.assert_allclose(m, explicit, rtol=1e-10, atol=1e-12)
    a_c, b_c, c_c, d_c = lifting.inverse_tustin(lifted)
    omega_c = lifting.omega_c_from_theta(theta, lifted.period)
    np.testing.assert_allclose(lifting.theta_from_omega_c(omega_c, lifted.period), theta, rtol=1e-14)
    for w, m in zip(omega_c, response):
        continuous = d_c + c_c @ np.linalg.solve(1j * w * np.eye(12) - a_c, b_c)
        np.testing.assert_allclose(continuous, m, rtol=1e-8, atol=1e-10 * np.abs(m).max())
    # Stability is preserved: |eig(A_)| < 1 iff Re eig(A_c) < 0.
    assert np.all(np.linalg.eigvals(a_c).real < 0) == np.all(np.abs(np.linalg.eigvals(lifted.a_)) < 1)


def test_errors_name_the_argument(ltp):
    disc = lifting.discretize_ltp(ltp, 4, "zoh")
    a, b, c, d = ltp.matrices(ltp.sample_azimuths(4))
    with pytest.raises(ValueError, match=r"^method:"):
        lifting.discretize(a, b, c, d, 0.05, "euler")
    with pytest.raises(ValueError, match=r"^h:"):
        lifting.discretize(a, b, c, d, 0.0)
    with pytest.raises(ValueError, match=r"^c:"):
        lifting.discretize(a, b, c[:, :, :5], d, 0.05)
    with pytest.raises(ValueError, match=r"^b:"):
        lifting.discretize(a, b[0], c, d, 0.05)
    with pytest.raises(ValueError, match=r"^delta:"):
        lifting.closed_loop_product(disc, [0.1, 0.2])
    with pytest.raises(ValueError, match=r"^n_h:"):
        lifting.discretize_ltp(ltp, 0)
    flip = lifting.LiftedLFT(a_=-np.eye(2), b_=np.ones((2, 1)), c_=np.ones((1, 2)), d_=np.zeros((1, 1)),
                             n_h=1, p=1, period=1.0, method="zoh")
    with pytest.raises(ValueError, match=r"^lifted:"):
        lifting.inverse_tustin(flip)
