"""The tail-rotor blade with delta_3 and pitch-link freeplay (grstab.systems.tail_rotor): a limit
cycle (zero largest LCE) with freeplay for delta_3 = 15, 30, 45 deg, exponential stability without
it (checked against numpy's eigenvalues of the linear system), the same orbit from several
initial conditions, and its amplitude against a long scipy solve_ivp (DOP853) simulation.

The model and its parameters are assumptions (docs/systems.md): the numbers pinned here that are
not checked against an independent computation are marked as regression pins.
"""
import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from grstab import lce
from grstab.systems.tail_rotor import TailRotorFreeplay, freeplay_force, freeplay_slope

T = 2 * np.pi


@functools.lru_cache(maxsize=None)
def lco_run(delta3_deg, delta_fp_deg=0.1, steps=256, periods=100, transient=150, x0=None, method="rk4"):
    system = TailRotorFreeplay(delta3_deg=delta3_deg, delta_fp_deg=delta_fp_deg)
    start = system.initial_state if x0 is None else np.deg2rad(np.array(x0))
    run = lce.system_lce(system, start, periods * T, T / steps, transient=transient * T, method=method)
    return system, run


def link_amplitude_deg(system, states):
    return float(np.rad2deg(np.abs(states[:, 1] + system.k_p * states[:, 0]).max()))


def test_freeplay_law_and_jacobian():
    delta, eps = np.deg2rad(0.1), np.deg2rad(0.01)
    u = np.deg2rad(np.array([-1.0, -0.3, 0.0, 0.05, 0.3, 1.0]))
    f = freeplay_force(u, delta, eps)
    np.testing.assert_allclose(f[[0, 1, 4, 5]], u[[0, 1, 4, 5]] - np.sign(u[[0, 1, 4, 5]]) * delta, rtol=2e-3)
    assert abs(f[2]) < 1e-15 and abs(f[3]) < 0.02 * u[3]  # the dead band
    h = 1e-9
    np.testing.assert_allclose(freeplay_slope(u, delta, eps),
                               (freeplay_force(u + h, delta, eps) - freeplay_force(u - h, delta, eps)) / (2 * h),
                               atol=1e-6)
    np.testing.assert_array_equal(freeplay_force(u, 0.0, 0.0), u)
    system = TailRotorFreeplay(delta3_deg=30, mu=0.3)
    x, t = np.array([0.002, 0.001, -0.003, 0.004]), 0.9
    jac = system.jacobian(np.array([t]), x[None])[0]
    numeric = np.column_stack([(system.rhs(t, x + 1e-7 * e) - system.rhs(t, x - 1e-7 * e)) / 2e-7 for e in np.eye(4)])
    np.testing.assert_allclose(jac, numeric, atol=1e-7)
    np.testing.assert_allclose(system.rhs(t, x), system.rhs(t, x[None])[0], atol=1e-15)  # scalar and batched paths


@pytest.mark.parametrize("delta3_deg", [0, 15, 30, 45])
def test_without_freeplay_the_blade_is_exponentially_stable(delta3_deg):
    system, run = lco_run(delta3_deg, delta_fp_deg=0.0, periods=40, transient=10)
    assert system.linear
    # hover: an LTI system, whose exponents are the real parts of numpy's eigenvalues
    reference = np.sort(np.linalg.eigvals(system.state_matrix(0.0)).real)[::-1]
    np.testing.assert_allclose(run.lce.exponents, reference, atol=2e-3)
    assert run.lce.exponents[0] < -0.1


@pytest.mark.parametrize("delta3_deg", [15, 30, 45])
def test_with_freeplay_the_largest_exponent_is_zero_a_limit_cycle(delta3_deg):
    system, run = lco_run(delta3_deg)
    exponents = run.lce.exponents
    # the tangents of the RK4 steps themselves: zero up to the finite averaging time (1e-5 here)
    assert abs(exponents[0]) < 3e-4 and exponents[1] < -0.05
    amplitude = link_amplitude_deg(system, run.states[-run.lce.steps:])
    assert 0.1 < amplitude < 0.2  # the link swings just past the freeplay (delta_FP = 0.1 deg)


def test_zero_exponent_bias_is_second_order_in_the_step():
    """With the Jacobian held over each step (Crank-Nicolson) the zero exponent carries a bias of
    second order in the step; with the RK4 step's own derivative it has none."""
    _, coarse = lco_run(30, steps=128, periods=60, method="cn")
    _, fine = lco_run(30, steps=256, periods=60, method="cn")
    ratio = coarse.lce.exponents[0] / fine.lce.exponents[0]
    assert 3.0 < ratio < 5.0 and fine.lce.exponents[0] > 1e-3  # so the extrapolated exponent is ~0:
    assert abs((4 * fine.lce.exponents[0] - coarse.lce.exponents[0]) / 3) < 1e-3
    _, rk4 = lco_run(30, steps=128, periods=60)
    assert abs(rk4.lce.exponents[0]) < 3e-4
    np.testing.assert_allclose(rk4.lce.exponents[1:], fine.lce.exponents[1:], atol=3e-3)


def test_rk4_tangents_are_the_derivative_of_the_rk4_step():
    system, dt = TailRotorFreeplay(delta3_deg=45, mu=0.3), 2 * np.pi / 64
    x = np.deg2rad(np.array([0.05, 0.08, 0.3, -0.2]))
    run = lce.system_lce(system, x, 4 * dt, dt, method="rk4")  # the first step's stages, recomputed
    k1 = system.rhs(0.0, x)
    stages = np.array([[x + 0.5 * dt * k1, x + 0.5 * dt * system.rhs(0.5 * dt, x + 0.5 * dt * k1), x]])

    def step(x0):
        return lce.system_lce(system, x0, dt, dt, method="cn").states[1]

    np.testing.assert_allclose(step(x), run.states[1], atol=1e-16)
    numeric = np.column_stack([(step(x + 1e-8 * e) - step(x - 1e-8 * e)) / 2e-8 for e in np.eye(4)])
    x2, x3 = stages[0, 0], stages[0, 1]
    x4 = x + dt * system.rhs(0.5 * dt, x3)
    tangent = lce._rk4_tangents(system, np.array([0.0]), x[None], np.array([[x2, x3, x4]]), dt)[0]
    np.testing.assert_allclose(tangent, numeric, atol=1e-7)


def test_dead_band_without_coupling_is_stable():
    # delta_3 = 0 (regression pin of this model: no flutter band for an uncoupled link)
    _, run = lco_run(0)
    assert run.lce.exponents[0] < -0.03


def test_the_same_orbit_from_several_initial_conditions():
    amplitudes = []
    for x0 in [None, (0.0, 3.0, 0.0, 0.0), (0.05, 0.1, 0.0, 0.2)]:
        system, run = lco_run(30, x0=x0)
        assert abs(run.lce.exponents[0]) < 3e-4
        tail = run.states[-run.lce.steps:]
        amplitudes.append((link_amplitude_deg(system, tail), np.rad2deg(np.abs(tail[:, 0]).max())))
    np.testing.assert_allclose(amplitudes, [amplitudes[0]] * 3, rtol=2e-3)


def test_lco_amplitude_against_a_long_direct_simulation():
    system, run = lco_run(30)
    tail = run.states[-run.lce.steps:]
    sol = solve_ivp(system.rhs, (0.0, 400 * T), np.deg2rad([0.0, 1.0, 0.0, 0.0]), method="DOP853",
                    rtol=1e-10, atol=1e-13, t_eval=np.linspace(350 * T, 400 * T, 20001))
    assert sol.success
    reference = np.abs(sol.y.T).max(axis=0)
    np.testing.assert_allclose(np.abs(tail).max(axis=0), reference, rtol=5e-3)
    assert link_amplitude_deg(system, sol.y.T) == pytest.approx(link_amplitude_deg(system, tail), rel=5e-3)
