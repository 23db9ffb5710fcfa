"""The rotor model against independent references: the normalised Sanches form, analytic
oscillators, periodicity, energy and symplecticity, the Coleman transform, the nonlinear damper
and the Jacobian; and the simulator's fast path (AgedDynamics) against the model."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import grstab.model as model
from grstab.model import (AgedDynamics, accelerations, damper_moment, damper_slope, force_input_matrix, jacobian,
                          mechanical_energy, state_derivative, state_matrix)
from grstab.presets import hammond1974, sanches2013
from grstab.simulate import SpeedProfile, integrate

RNG = np.random.default_rng(2024)


def dissimilar_sanches():
    return sanches2013().aged([0.0, 0.1, -0.2, 0.3], [0.0, -0.5, 0.2, -1.0])


def sanches_normalised_state_matrix(psi, omega):
    """Sanches et al. 2013, normalised by the hub mass (hub rows) and J (blade rows), written from
    the paper's parameters only: r_m = S/M_t, r_b = S/J, r_a^2 = a r_b, omega_b^2 = K/J, r_c = C/J."""
    m_f, m_b, b, i_zb, a = 2902.9, 31.9, 2.5, 259.0, 0.2
    m_t = m_f + 4 * m_b
    s, j = m_b * b, i_zb + m_b * b**2
    r_m, r_b, r_c = s / m_t, s / j, 432.0 / j
    r_a2, omega_b2 = a * s / j, (3.0 * np.pi) ** 2
    omega_x2, omega_y2 = (6.0 * np.pi) ** 2, (8.0 * np.pi) ** 2
    zx, zy = 5.71e3 / m_t, 7.62e3 / m_t  # C_x / M_t, C_y / M_t
    mass, damp, stiff = np.eye(6), np.zeros((6, 6)), np.zeros((6, 6))
    damp[0, 0], damp[1, 1], stiff[0, 0], stiff[1, 1] = zx, zy, omega_x2, omega_y2
    for k in range(4):
        p, c = psi + 2 * np.pi * k / 4, 2 + k
        # x'' + .. - r_m sum [phi'' sin + 2 Omega phi' cos - Omega^2 phi sin] = F_x / M_t
        mass[0, c], damp[0, c], stiff[0, c] = -r_m * np.sin(p), -2 * r_m * omega * np.cos(p), r_m * omega**2 * np.sin(p)
        # y'' + .. + r_m sum [phi'' cos - 2 Omega phi' sin - Omega^2 phi cos] = F_y / M_t
        mass[1, c], damp[1, c], stiff[1, c] = r_m * np.cos(p), -2 * r_m * omega * np.sin(p), -r_m * omega**2 * np.cos(p)
        # phi'' + r_c phi' + (omega_b^2 + r_a^2 Omega^2) phi + r_b (-x'' sin + y'' cos) = 0
        mass[c, 0], mass[c, 1] = -r_b * np.sin(p), r_b * np.cos(p)
        damp[c, c], stiff[c, c] = r_c, omega_b2 + r_a2 * omega**2
    minv = np.linalg.inv(mass)
    a_mat = np.block([[np.zeros((6, 6)), np.eye(6)], [-minv @ stiff, -minv @ damp]])
    b_force = np.vstack([np.zeros((6, 2)), minv[:, :2] / m_t])
    return a_mat, b_force


@pytest.mark.parametrize("omega", [0.0, 5.0 * np.pi, 10.0 * np.pi, 14.0 * np.pi])
def test_normalised_sanches_form_agrees(omega):
    rotor = sanches2013()
    for psi in RNG.uniform(0, 2 * np.pi, 5):
        a_ref, b_ref = sanches_normalised_state_matrix(psi, omega)
        assert np.allclose(state_matrix(rotor, psi, omega), a_ref, rtol=1e-12, atol=1e-10 * np.abs(a_ref).max())
        assert np.allclose(force_input_matrix(rotor, psi), b_ref, rtol=1e-12, atol=1e-16)


def test_decoupled_free_response_matches_analytic_oscillators():
    """S -> tiny: blades and hub are independent damped oscillators with known solutions."""
    rotor = sanches2013().replace(static_moment=np.full(4, 1e-9))
    omega = 0.0
    lag0, x0, y0 = np.array([0.01, -0.02, 0.005, 0.0]), 1e-3, -2e-3
    state0 = np.zeros(12)
    state0[:6] = [x0, y0, *lag0]
    t, states = integrate(rotor, state0, SpeedProfile(omega), 2.0, 1e-3)

    def oscillator(mass, damping, stiffness, q0):
        wn, zeta = np.sqrt(stiffness / mass), damping / (2 * np.sqrt(stiffness * mass))
        wd = wn * np.sqrt(1 - zeta**2)
        return np.exp(-zeta * wn * t) * q0 * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))

    r = rotor
    assert np.allclose(states[:, 0], oscillator(r.hub_mass[0], r.hub_damping[0], r.hub_stiffness[0], x0), atol=1e-9)
    assert np.allclose(states[:, 1], oscillator(r.hub_mass[1], r.hub_damping[1], r.hub_stiffness[1], y0), atol=1e-9)
    for k in range(4):
        expected = oscillator(r.inertia[k], r.lag_damping[k], r.lag_stiffness[k], lag0[k])
        assert np.allclose(states[:, 2 + k], expected, atol=1e-9)
    # and the eigenvalues of A are the oscillators' roots
    roots = [np.roots([m, c, k]) for m, c, k in [(r.hub_mass[0], r.hub_damping[0], r.hub_stiffness[0]),
                                                 (r.hub_mass[1], r.hub_damping[1], r.hub_stiffness[1]),
                                                 *[(r.inertia[k], r.lag_damping[k], r.lag_stiffness[k]) for k in range(4)]]]
    eig = np.linalg.eigvals(state_matrix(rotor, 0.7, omega))
    expected = np.concatenate(roots)
    # every computed eigenvalue is a root and vice versa (roots repeat: match both ways)
    assert max(np.abs(expected - e).min() for e in eig) < 1e-6 * np.abs(expected).max()
    assert max(np.abs(eig - e).min() for e in expected) < 1e-6 * np.abs(expected).max()


def cyclic_blade_permutation(n_blades):
    """P with (P s) placing blade k+1's entries where blade k's were (q and q' blocks)."""
    n = n_blades + 2
    perm = np.eye(n)[[0, 1, *[2 + (k + 1) % n_blades for k in range(n_blades)]]]
    return np.kron(np.eye(2), perm)


@pytest.mark.parametrize("rotor", [sanches2013(), hammond1974(), dissimilar_sanches()], ids=lambda r: r.name)
def test_ltp_matrices_are_periodic(rotor):
    omega = rotor.omega_nominal
    speed = SpeedProfile(omega)
    period = 2 * np.pi / omega
    t = RNG.uniform(0, period, 4)
    assert np.allclose(state_matrix(rotor, speed.azimuth(t + period), omega), state_matrix(rotor, speed.azimuth(t), omega),
                       rtol=1e-10, atol=1e-8)
    # a quarter turn later the blades have swapped places: the same matrices up to relabelling,
    # which holds only for identical blades
    psi = speed.azimuth(t)
    a, a_quarter = state_matrix(rotor, psi, omega), state_matrix(rotor, psi + np.pi / 2, omega)
    p = cyclic_blade_permutation(4)
    symmetric = np.allclose(a_quarter, p @ a @ p.T, rtol=1e-10, atol=1e-8)
    assert symmetric == (rotor.name != "sanches2013" or np.ptp(rotor.lag_stiffness) == 0)
    assert not np.allclose(a_quarter, a, atol=1e-3)  # not periodic without the relabelling


def test_energy_decays_with_damping_and_is_conserved_without_non_rotating():
    rotor = sanches2013()
    state0 = np.zeros(12)
    state0[[0, 1, 2, 4]] = [1e-3, -1e-3, 0.02, -0.01]
    state0[6 + 3] = 0.1
    for r, damped in [(rotor, True), (rotor.replace(lag_damping=np.zeros(4), hub_damping=np.zeros(2)), False)]:
        _, states = integrate(r, state0, SpeedProfile(0.0), 3.0, 1e-3)
        energy = np.array([mechanical_energy(r, s, 0.0, 0.0) for s in states])
        if damped:
            assert np.all(np.diff(energy) <= 1e-12 * energy[0]) and energy[-1] < 0.2 * energy[0]
        else:
            assert np.ptp(energy) < 1e-7 * energy[0]


def monodromy(rotor, omega):
    n = rotor.n_states
    rhs = lambda t, y: (state_matrix(rotor, omega * t, omega) @ y.reshape(n, n)).ravel()
    sol = solve_ivp(rhs, (0.0, 2 * np.pi / omega), np.eye(n).ravel(), method="DOP853", rtol=1e-11, atol=1e-13)
    return sol.y[:, -1].reshape(n, n)


@pytest.mark.parametrize("make", [sanches2013, hammond1974, dissimilar_sanches])
def test_rotating_undamped_is_conservative_and_damping_dissipates(make):
    """Rotating frame, no dampers: the flow is Hamiltonian (time-periodic), so the monodromy is
    symplectic: det = 1 and multipliers come in pairs mu, 1/conj(mu). With dampers: det < 1."""
    rotor = make()
    omega = rotor.omega_nominal
    undamped = rotor.replace(lag_damping=np.zeros(4), hub_damping=np.zeros(2))
    phi = monodromy(undamped, omega)
    mu = np.linalg.eigvals(phi)
    assert np.linalg.det(phi) == pytest.approx(1.0, abs=1e-9)
    assert max(np.abs(mu - 1 / np.conj(m)).min() for m in mu) < 1e-8
    assert np.linalg.det(monodromy(rotor, omega)) < 0.5


def test_sanches_nominal_largest_multiplier_spec_value():
    rotor = sanches2013()
    assert np.abs(np.linalg.eigvals(monodromy(rotor, rotor.omega_nominal))).max() == pytest.approx(0.98199, abs=5e-5)


def coleman(psi, omega, n_blades):
    """Multiblade transform q = T z (z = [x, y, beta_0, beta_1c, beta_1s, ..., beta_d]) for the state
    s = Ts z, and dTs/dt; returns (Ts, Ts')."""
    psi_k = psi + 2 * np.pi * np.arange(n_blades) / n_blades
    cols, d1, d2 = [np.ones(n_blades)], [np.zeros(n_blades)], [np.zeros(n_blades)]
    for m in range(1, (n_blades - 1) // 2 + 1):
        cols += [np.cos(m * psi_k), np.sin(m * psi_k)]
        d1 += [-m * np.sin(m * psi_k), m * np.cos(m * psi_k)]
        d2 += [-(m**2) * np.cos(m * psi_k), -(m**2) * np.sin(m * psi_k)]
    if n_blades % 2 == 0:
        cols.append((-1.0) ** np.arange(n_blades))
        d1.append(np.zeros(n_blades))
        d2.append(np.zeros(n_blades))
    n = n_blades + 2

    def full(blocks):
        t = np.zeros((n, n))
        t[2:, 2:] = np.column_stack(blocks)
        return t

    t, t_psi, t_psipsi = full(cols), full(d1), full(d2)
    t[0, 0] = t[1, 1] = 1.0
    z = np.zeros((n, n))
    ts = np.block([[t, z], [omega * t_psi, t]])
    ts_dot = np.block([[omega * t_psi, z], [omega**2 * t_psipsi, omega * t_psi]])
    return ts, ts_dot


@pytest.mark.parametrize("rotor", [sanches2013(), hammond1974()], ids=lambda r: r.name)
def test_coleman_transform_makes_symmetric_rotor_time_invariant(rotor):
    omega = rotor.omega_nominal

    def a_mbc(r, psi):
        ts, ts_dot = coleman(psi, omega, 4)
        return np.linalg.solve(ts, state_matrix(r, psi, omega) @ ts - ts_dot)

    psis = RNG.uniform(0, 2 * np.pi, 6)
    reference = a_mbc(rotor, 0.0)
    scale = np.abs(reference).max()
    assert max(np.abs(a_mbc(rotor, p) - reference).max() for p in psis) < 1e-9 * scale
    # one dissimilar blade: the transformed matrix keeps varying with azimuth
    aged = rotor.aged([0, 0, 0, 0.2], [0, 0, 0, -0.5])
    assert max(np.abs(a_mbc(aged, p) - a_mbc(aged, 0.0)).max() for p in psis) > 1e-3 * scale


def test_saturated_damper_continuity_symmetry_and_slope():
    rotor = hammond1974().with_damper("saturated", cl_ratio=0.3)
    v_l, chi_bar = rotor.damper_v_limit, rotor.damper_chi_bar[0]
    eps = 1e-9
    below, above = damper_moment(rotor, np.full(4, v_l * (1 - eps))), damper_moment(rotor, np.full(4, v_l * (1 + eps)))
    assert np.allclose(above, chi_bar * v_l**2, rtol=1e-14)
    assert np.allclose(below, above, rtol=1e-8)
    v = RNG.uniform(-3 * v_l, 3 * v_l, 4)
    assert np.allclose(damper_moment(rotor, -v), -damper_moment(rotor, v))
    assert np.allclose(damper_slope(rotor, np.zeros(4)), rotor.lag_damping)  # C_L at rest
    v = v[np.abs(np.abs(v) - v_l) > 1e-3 * v_l]
    rotor_k = rotor.replace(static_moment=rotor.static_moment[:v.size], inertia=rotor.inertia[:v.size],
                            lag_stiffness=rotor.lag_stiffness[:v.size], lag_damping=rotor.lag_damping[:v.size],
                            damper_law=rotor.damper_law[:v.size], damper_chi_bar=rotor.damper_chi_bar[:v.size])
    h = 1e-7 * v_l
    fd = (damper_moment(rotor_k, v + h) - damper_moment(rotor_k, v - h)) / (2 * h)
    assert np.allclose(damper_slope(rotor_k, v), fd, rtol=1e-6)


@pytest.mark.parametrize("rotor", [sanches2013(), hammond1974().with_damper("saturated", cl_ratio=0.2),
                                   dissimilar_sanches()], ids=lambda r: r.name + "-" + r.damper_law[0])
def test_jacobian_matches_finite_differences(rotor):
    omega = rotor.omega_nominal
    for _ in range(3):
        state = RNG.standard_normal(12) * 1e-2
        state[8:] = rotor.damper_v_limit * np.array([0.3, -0.6, 1.7, -2.5])  # both damper regimes
        psi = RNG.uniform(0, 2 * np.pi)
        h = 1e-6 * np.maximum(np.abs(state), 1e-4)
        fd = np.column_stack([(state_derivative(rotor, state + e, psi, omega) - state_derivative(rotor, state - e, psi, omega))
                              / (2 * e[i]) for i, e in enumerate(np.diag(h))])
        jac = jacobian(rotor, state, psi, omega)
        assert np.allclose(jac, fd, rtol=1e-5, atol=1e-6 * np.abs(jac).max())


def mixed_dampers():
    """Blades 1 and 4 saturated, 2 and 3 linear."""
    r = hammond1974()
    return r.replace(name="mixed", damper_law=("saturated", "linear", "linear", "saturated"),
                     lag_damping=r.lag_damping * [0.3, 1.0, 1.0, 0.0], damper_chi_bar=[1.2203e6, 0.0, 0.0, 1.2203e6])


@pytest.mark.parametrize("rotor", [sanches2013(), hammond1974(), hammond1974().with_damper("saturated", cl_ratio=0.0),
                                   dissimilar_sanches().with_damper("saturated", cl_ratio=0.5), mixed_dampers()],
                         ids=lambda r: r.name + "-" + r.damper_law[0])
def test_aged_dynamics_equals_model_accelerations(rotor):
    fast = AgedDynamics(rotor)
    for _ in range(20):
        state = RNG.standard_normal(12) * RNG.choice([1e-4, 1e-2, 1.0])
        psi, omega = RNG.uniform(-50, 50), RNG.uniform(0, 2 * rotor.omega_nominal)
        force, dk, dc = RNG.standard_normal(2) * 1e3, RNG.uniform(-1, 1, 4), RNG.uniform(-1, 1, 4)
        omega_rate = RNG.choice([0.0, RNG.uniform(-5, 5)])  # a constant speed and a changing one
        reference = accelerations(rotor.aged(dk, dc), state, psi, omega, force, omega_rate)
        assert np.allclose(fast.accelerations(state, psi, omega, force, dk, dc, omega_rate), reference,
                           rtol=1e-10, atol=1e-12 * np.abs(reference).max())


def test_aged_dynamics_refuses_a_model_it_cannot_decompose(monkeypatch):
    original = model.ltp_matrices

    def with_second_harmonic(rotor, psi, omega, omega_rate=0.0):
        mass, damping, stiffness = original(rotor, psi, omega, omega_rate)
        stiffness[..., 0, 0] += 1e3 * np.cos(2 * np.asarray(psi))
        return mass, damping, stiffness

    monkeypatch.setattr(model, "ltp_matrices", with_second_harmonic)
    with pytest.raises(RuntimeError, match="no longer decomposes"):
        AgedDynamics(sanches2013())
