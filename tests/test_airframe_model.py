"""The rotor on its airframe (grstab.model.Airframe): rotated gear, gear hardening, airframe modes.

Checked against what was derived without the model: the linearised matrices against a
computer-algebra Lagrangian (the blades' part from tests/test_model_speed_change.py, the gear and
the modes' energies written here), the hardening force against the gradient of its potential,
the hub-and-mode eigenfrequencies against the closed-form 2-DOF formula; ``Airframe()`` is the
rotor model exactly; and a mode near the regressing lag frequency moves the mu margin.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from test_model_speed_change import lagrangian_equations, random_rotor

from grstab import floquet
from grstab.lft import UncertainLTP
from grstab.margin import mu_margin
from grstab.model import (Airframe, AirframeCoupling, AirframeMode, Rotor, RotorDescriptionError, coupled_accelerations,
                          coupled_jacobian, coupled_ltp_matrices, coupled_state_derivative, coupled_state_matrix,
                          ltp_matrices, state_matrix)
from grstab.presets import sanches2013
from grstab.systems.rotor import RotorSystem


def airframe_lagrangian(n_blades: int, n_modes: int):
    """The equations of the rotor (test_model_speed_change's Lagrangian with its diagonal gear
    removed) plus a gear of stiffnesses ``G0, G1`` and dampers ``D0, D1`` along axes rotated by
    ``theta``, and ``n_modes`` masses ``mz_j`` on springs ``kz_j`` and dampers ``cz_j`` between
    the hub (along the direction ``alpha_j``) and the mass: Lagrange's equations are additive,
    so the airframe's energies add their derivatives to the hub rows and give one row per mode."""
    equations, sym = lagrangian_equations(n_blades)
    equations = [e.subs({sym["kx"]: 0, sym["ky"]: 0, sym["cx"]: 0, sym["cy"]: 0}) for e in equations]
    theta = sp.Symbol("theta")
    gear_k, gear_c = sp.symbols("G0:2"), sp.symbols("D0:2")
    z, zd, zdd = sp.symbols(f"z0:{n_modes}"), sp.symbols(f"zd0:{n_modes}"), sp.symbols(f"zdd0:{n_modes}")
    mz, kz, cz, alpha = (sp.symbols(f"{p}0:{n_modes}") for p in ("mz", "kz", "cz", "alpha"))
    x, y = sym["q"][:2]
    xd, yd = sym["qd"][:2]
    axes = [(sp.cos(theta), sp.sin(theta)), (-sp.sin(theta), sp.cos(theta))]
    potential = sum(g / 2 * (e[0] * x + e[1] * y) ** 2 for g, e in zip(gear_k, axes))
    rayleigh = sum(c / 2 * (e[0] * xd + e[1] * yd) ** 2 for c, e in zip(gear_c, axes))
    kinetic = 0
    for j in range(n_modes):
        along, along_rate = sp.cos(alpha[j]) * x + sp.sin(alpha[j]) * y, sp.cos(alpha[j]) * xd + sp.sin(alpha[j]) * yd
        potential += kz[j] / 2 * (along - z[j]) ** 2
        rayleigh += cz[j] / 2 * (along_rate - zd[j]) ** 2
        kinetic += mz[j] / 2 * zd[j] ** 2
    for i, (qi, qdi) in enumerate(((x, xd), (y, yd))):
        equations[i] += sp.diff(potential, qi) + sp.diff(rayleigh, qdi)
    for j in range(n_modes):  # d/dt dT/dz' = mz z''
        equations.append(mz[j] * zdd[j] + sp.diff(potential, z[j]) + sp.diff(rayleigh, zd[j]))
    coordinates = dict(q=(*sym["q"], *z), qd=(*sym["qd"], *zd), qdd=(*sym["qdd"], *zdd))
    airframe = dict(theta=theta, gear_k=gear_k, gear_c=gear_c, mz=mz, kz=kz, cz=cz, alpha=alpha)
    return equations, sym, coordinates, airframe


@pytest.mark.parametrize("n_blades, n_modes", [(3, 1), (4, 2)])
def test_coupled_matrices_match_a_computer_algebra_lagrangian(n_blades, n_modes):
    equations, sym, coords, air = airframe_lagrangian(n_blades, n_modes)
    rest = {v: 0 for v in (*coords["q"], *coords["qd"], *coords["qdd"])}
    eq = sp.Matrix(equations)
    parts = [eq.jacobian(sp.Matrix(coords[name])).subs(rest) for name in ("qdd", "qd", "q")]
    args = [sym["psi"], sym["omega"], sym["d_omega"], sym["m"], sym["b"], sym["icg"], sym["a"], sym["mx"], sym["my"],
            *sym["k_lag"], *sym["c_lag"], air["theta"], *air["gear_k"], *air["gear_c"], *air["mz"], *air["kz"],
            *air["cz"], *air["alpha"]]
    mass_f, damping_f, stiffness_f = (sp.lambdify(args, p, "numpy") for p in parts)
    rng = np.random.default_rng(27 + n_blades)
    for _ in range(3):
        rotor, params = random_rotor(rng, n_blades)
        m, b, icg, a, mx, my, kx, ky, cx, cy = params[:10]
        modes = tuple(AirframeMode(rng.uniform(1.0, 8.0), rng.uniform(0.0, 0.1), rng.uniform(50.0, 900.0),
                                   rng.uniform(-np.pi, np.pi)) for _ in range(n_modes))
        airframe = Airframe(gear_axis_angle=rng.uniform(-np.pi, np.pi), gear_hardening=rng.uniform(0, 50, 2),
                            modes=modes)
        psi, omega, omega_rate = rng.uniform(0, 2 * np.pi), rng.uniform(5, 40), rng.uniform(-20, 20)
        values = [psi, omega, omega_rate, m, b, icg, a, mx, my, *params[10:], airframe.gear_axis_angle, kx, ky, cx, cy,
                  *[j.mass for j in modes], *[j.stiffness for j in modes], *[j.damping for j in modes],
                  *[j.direction for j in modes]]
        for ours, theirs in zip(coupled_ltp_matrices(rotor, airframe, psi, omega, omega_rate),
                                (mass_f, damping_f, stiffness_f)):
            expected = np.asarray(theirs(*values), dtype=float)
            np.testing.assert_allclose(ours, expected, rtol=1e-11, atol=1e-10 * np.abs(expected).max())
        # the rotated gear and the modes are really there: the rotor's own matrices differ
        assert np.abs(coupled_ltp_matrices(rotor, airframe, psi, omega)[2][:2, :2]
                      - ltp_matrices(rotor, psi, omega)[2][:2, :2]).max() > 1e-3 * min(kx, ky)


def test_hardening_force_is_the_gradient_of_the_gear_potential():
    """``K_i (r_i + h_i r_i^3)`` along rotated axes: minus the gradient of
    ``sum_i K_i (r_i^2 / 2 + h_i r_i^4 / 4)`` from sympy, the linear gear part removed."""
    x, y, theta = sp.symbols("x y theta")
    k, h = sp.symbols("K0:2"), sp.symbols("h0:2")
    axes = [(sp.cos(theta), sp.sin(theta)), (-sp.sin(theta), sp.cos(theta))]
    quartic = sum(k[i] * h[i] * (e[0] * x + e[1] * y) ** 4 / 4 for i, e in enumerate(axes))
    force_f = sp.lambdify([x, y, theta, *k, *h], [-sp.diff(quartic, x), -sp.diff(quartic, y)], "numpy")
    tangent_f = sp.lambdify([x, y, theta, *k, *h], sp.hessian(quartic, (x, y)), "numpy")
    rotor = sanches2013()
    rng = np.random.default_rng(5)
    for _ in range(5):
        airframe = Airframe(gear_axis_angle=rng.uniform(-3, 3), gear_hardening=rng.uniform(1, 100, 2))
        hub = rng.uniform(-0.05, 0.05, 2)
        coupling = AirframeCoupling(rotor, airframe)
        hub_force, modes = coupling.forces(np.concatenate([hub, [0.0, 0.0]]))
        args = [*hub, airframe.gear_axis_angle, *rotor.hub_stiffness, *airframe.gear_hardening]
        linear_part = coupling.forces(np.concatenate([hub, [0.0, 0.0]]) * 1e-6)[0] * 1e6  # cubic term vanishes
        np.testing.assert_allclose(hub_force - linear_part, force_f(*args), rtol=1e-6)
        np.testing.assert_allclose(coupling.hardening_stiffness(hub), np.asarray(tangent_f(*args), float), rtol=1e-10)
        assert modes.shape == (0,)


def test_hub_and_mode_eigenfrequencies_match_the_two_dof_formula():
    """Blades decoupled (tiny static moments, non-rotating): a mode along the gear's first
    principal axis (rotated by 35 deg) makes with the hub a 2-DOF system of frequencies
    ``w^2 = (b -+ sqrt(b^2 - 4 K k / (M m))) / 2``, ``b = (K + k) / M + k / m``; the second axis
    keeps ``sqrt(K_2 / M)``."""
    hub_mass, gear = 3000.0, np.array([1.1e6, 1.9e6])
    rotor = Rotor(name="decoupled", static_moment=1e-9, inertia=400.0, lag_stiffness=np.full(4, 4e4), lag_damping=0.0,
                  hinge_offset=0.0, hub_mass=[hub_mass, hub_mass], hub_damping=[0.0, 0.0], hub_stiffness=gear,
                  omega_nominal=30.0)
    angle = math.radians(35.0)
    mode = AirframeMode(frequency_hz=3.3, damping_ratio=0.0, mass=700.0, direction=angle)
    eigenvalues = np.linalg.eigvals(coupled_state_matrix(rotor, Airframe(gear_axis_angle=angle, modes=(mode,)), 0.3, 0.0))
    found = np.sort(np.abs(eigenvalues.imag[eigenvalues.imag > 0]))
    k_axis, k_mode = gear[0], mode.stiffness
    b = (k_axis + k_mode) / hub_mass + k_mode / mode.mass
    root = math.sqrt(b * b - 4 * k_axis * k_mode / (hub_mass * mode.mass))
    expected = [math.sqrt((b - root) / 2), math.sqrt((b + root) / 2), math.sqrt(gear[1] / hub_mass)]
    blades = math.sqrt(4e4 / 400.0)
    assert all(abs(f - blades) > 1.0 for f in expected)  # well apart from the blades' frequency
    for w in expected:
        assert np.min(np.abs(found - w)) < 1e-9 * w, (w, found)
    assert np.allclose(eigenvalues.real, 0.0, atol=1e-9)  # undamped
    # the mode along the other axis would couple to the other gear spring: different frequencies
    other = Airframe(gear_axis_angle=angle, modes=(AirframeMode(3.3, 0.0, 700.0, angle + np.pi / 2),))
    eig_other = np.linalg.eigvals(coupled_state_matrix(rotor, other, 0.3, 0.0))
    assert np.min(np.abs(np.abs(eig_other.imag) - expected[0])) > 1e-3 * expected[0]


def test_default_airframe_is_exactly_the_rotor_model():
    rotor = sanches2013()
    psi = np.linspace(0, 2 * np.pi, 7)
    for ours, theirs in zip(coupled_ltp_matrices(rotor, Airframe(), psi, 31.0, 2.0), ltp_matrices(rotor, psi, 31.0, 2.0)):
        assert np.array_equal(ours, theirs)
    assert np.array_equal(coupled_state_matrix(rotor, Airframe(), psi, 31.0), state_matrix(rotor, psi, 31.0))
    for a, b in zip(UncertainLTP(rotor, 31.0, "both").matrices(psi),
                    UncertainLTP(rotor, 31.0, "both", airframe=Airframe()).matrices(psi)):
        assert np.array_equal(a, b)
    assert np.array_equal(UncertainLTP(rotor, 31.0).rotor_monodromy(), floquet.monodromy(rotor, 31.0))
    alone, default = RotorSystem(rotor), RotorSystem(rotor, airframe=Airframe())
    assert alone.n_states == default.n_states == rotor.n_states
    assert np.array_equal(alone.state_matrix(0.01), default.state_matrix(0.01))


def test_nonlinear_coupled_equations_linearise_to_the_coupled_matrices():
    """At small amplitude the nonlinear accelerations (hardening on) follow the linear model,
    and the Jacobian is the finite difference of the state derivative at a large amplitude."""
    rotor = sanches2013()
    airframe = Airframe(gear_axis_angle=0.4, gear_hardening=[30.0, 60.0],
                        modes=(AirframeMode(3.0, 0.03, 400.0, 1.2), AirframeMode(6.0, 0.02, 250.0, 0.1)))
    rng = np.random.default_rng(1)
    state = rng.standard_normal(2 * (rotor.n_dof + 2))
    a = coupled_state_matrix(rotor, airframe, 0.7, rotor.omega_nominal)
    small = 1e-7 * state
    np.testing.assert_allclose(coupled_state_derivative(rotor, airframe, small, 0.7, rotor.omega_nominal), a @ small,
                               rtol=1e-6, atol=1e-9 * np.abs(a @ small).max())
    large = 0.05 * state
    eps = 1e-7
    numeric = np.array([(coupled_state_derivative(rotor, airframe, large + eps * e, 0.7, rotor.omega_nominal)
                         - coupled_state_derivative(rotor, airframe, large - eps * e, 0.7, rotor.omega_nominal))
                        / (2 * eps) for e in np.eye(large.size)]).T
    jacobian = coupled_jacobian(rotor, airframe, large, 0.7, rotor.omega_nominal)
    np.testing.assert_allclose(jacobian, numeric, rtol=1e-5, atol=1e-6 * np.abs(numeric).max())
    assert np.abs(jacobian - a).max() > 1e-3 * np.abs(a).max()  # the hardening's tangent is in it
    # the hub force of the excitation enters the hub rows as for the rotor alone
    pushed = coupled_accelerations(rotor, airframe, large, 0.7, rotor.omega_nominal, force=(100.0, 0.0))
    assert not np.allclose(pushed, coupled_accelerations(rotor, airframe, large, 0.7, rotor.omega_nominal))


@pytest.mark.parametrize("build, field", [
    (lambda: AirframeMode(0.0, 0.1, 100.0), "frequency_hz"),
    (lambda: AirframeMode(3.0, -0.1, 100.0), "damping_ratio"),
    (lambda: AirframeMode(3.0, 0.1, float("nan")), "mass"),
    (lambda: AirframeMode(3.0, 0.1, 100.0, float("inf")), "direction"),
    (lambda: Airframe(gear_axis_angle=float("nan")), "gear_axis_angle"),
    (lambda: Airframe(gear_hardening=[1.0, 2.0, 3.0]), "gear_hardening"),
    (lambda: Airframe(gear_hardening=[1.0, -2.0]), "gear_hardening"),
    (lambda: Airframe(modes=(3.0,)), "modes"),
])
def test_invalid_airframe_refused_naming_the_field(build, field):
    with pytest.raises(RotorDescriptionError, match=field) as info:
        build()
    assert "\n" not in str(info.value)


def test_a_mode_near_the_regressing_lag_frequency_lowers_the_margin():
    """sanches2013 (margin 8.5 %, stiffness, all blades) on a 6 Hz, 500 kg roll mode (hub along
    y): the coupled model's margin is lower, Floquet-confirmed on the coupled monodromy (a
    coarse upper-bound grid of 8 angles keeps it short: the peak is certified at the lower
    bound's critical angle, so the margin is the same as with the default 64)."""
    rotor = sanches2013()
    alone = mu_margin(rotor, rotor.omega_nominal, grid_points=8)
    roll = Airframe(modes=(AirframeMode(6.0, 0.02, 500.0, math.pi / 2),))
    coupled = mu_margin(rotor, rotor.omega_nominal, airframe=roll, grid_points=8)
    assert alone.floquet_confirmed and coupled.floquet_confirmed
    assert coupled.margin < 0.9 * alone.margin, (alone.margin, coupled.margin)
    # the worst perturbation of the coupled model destabilises the coupled rotor, not the rotor alone
    ltp = UncertainLTP(rotor, rotor.omega_nominal, airframe=roll)
    assert floquet.max_multiplier(ltp.rotor_monodromy(coupled.worst_delta)) == pytest.approx(1.0, abs=0.05 * (
        1 - coupled.floquet_max_multiplier_nominal))
    assert floquet.max_multiplier(floquet.monodromy(ltp.perturbed_rotor(coupled.worst_delta), rotor.omega_nominal)) < 1


def test_rotor_system_on_an_airframe_through_the_system_protocol():
    """RotorSystem(airframe=...) is the coupled model for the general paths: its monodromy, its
    LFT's closed loops and its Jacobian are the coupled model's own."""
    from grstab.lft import PeriodicLFT

    rotor = sanches2013()
    airframe = Airframe(gear_axis_angle=0.3, gear_hardening=[20.0, 0.0],
                        modes=(AirframeMode(6.0, 0.02, 500.0, math.pi / 2),))
    system = RotorSystem(rotor, uncertain="stiffness", airframe=airframe)
    own = UncertainLTP(rotor, rotor.omega_nominal, "stiffness", airframe=airframe)
    assert system.n_states == own.n == rotor.n_states + 2 and system.state_scale.shape == (system.n_states,)
    assert not system.linear  # the hardening gear
    np.testing.assert_allclose(floquet.system_monodromy(system), own.rotor_monodromy(), atol=1e-8)
    deltas = np.random.default_rng(3).uniform(-0.2, 0.2, size=(3, 4))
    np.testing.assert_allclose(PeriodicLFT(system).switched_monodromy(deltas, 30), own.switched_monodromy(deltas, 30),
                               atol=1e-12)
    state = np.random.default_rng(4).standard_normal(system.n_states) * 1e-2
    np.testing.assert_array_equal(system.jacobian(0.02, state),
                                  coupled_jacobian(rotor, airframe, state, rotor.omega_nominal * 0.02, rotor.omega_nominal))
    # the mode changes the Floquet multipliers: the rotor alone's are not these
    assert abs(floquet.max_multiplier(own.rotor_monodromy()) - floquet.max_multiplier(
        floquet.monodromy(rotor, rotor.omega_nominal))) > 1e-3
