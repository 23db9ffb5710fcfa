"""The rotor model under a varying rotor speed, checked against an independent derivation.

The ``Omega'`` terms of :mod:`grstab.model` (the inertial lag moment ``(J_k + a S_k) Omega'`` of
every blade and the hub rows' ``-Omega' S_k phi_k cos/sin psi_k``) were derived by hand
(docs/model.md). Here the equations of motion are derived again by computer algebra from the
kinetic energy of rigid blades on hinges at offset ``a`` from a hub on springs, with the azimuth a
prescribed function of time, and linearised at rest; every coefficient must match the model's
matrices and forcing, at random azimuth, speed, speed rate and blade properties, for 3, 4 and 5
blades. A second check is dynamic: the model's nonlinear simulation against the Lagrangian's own
equations integrated by scipy, under a governor's hunting.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from grstab.model import Rotor, accelerations, ltp_matrices, speed_change_moment
from grstab.presets import preset
from grstab.simulate import RotorSimulator, SpeedProfile, SpeedVariation


def lagrangian_equations(n_blades: int):
    """The rotor's equations of motion ``E(q'', q', q, psi, Omega, Omega') = 0`` from Lagrange's
    equations, derived here without the model: hub ``(x, y)`` of masses ``Mx - N m``, ``My - N m``
    (the model's hub masses include the blades), blade ``k`` a rigid body of mass ``m``, centre of
    mass at ``b`` from its hinge and inertia ``Icg`` about it, the hinge at ``a`` from the rotor
    axis at azimuth ``psi + 2 pi k / N``; hinge springs and linear dampers, gear springs and
    dampers. ``psi`` is prescribed: ``d/dt`` of a function of ``(q, q', psi, Omega)`` is its
    chain rule with ``psi' = Omega``, ``Omega' = dOmega``."""
    t_psi, omega, d_omega = sp.symbols("psi Omega dOmega")
    m, b, icg, a, mx, my, kx, ky, cx, cy = sp.symbols("m b Icg a Mx My Kx Ky Cx Cy")
    k_lag = sp.symbols(f"K0:{n_blades}")
    c_lag = sp.symbols(f"C0:{n_blades}")
    x, y = sp.symbols("x y")
    phis = sp.symbols(f"phi0:{n_blades}")
    q = (x, y, *phis)
    qd = sp.symbols(f"qd0:{n_blades + 2}")
    qdd = sp.symbols(f"qdd0:{n_blades + 2}")
    speed = dict(zip(q, qd))

    def velocity(expr):  # d/dt of a position that depends on q and psi
        return sum(sp.diff(expr, qi) * qdi for qi, qdi in speed.items()) + sp.diff(expr, t_psi) * omega

    kinetic = sp.Rational(1, 2) * ((mx - n_blades * m) * qd[0] ** 2 + (my - n_blades * m) * qd[1] ** 2)
    potential = sp.Rational(1, 2) * (kx * x**2 + ky * y**2)
    rayleigh = sp.Rational(1, 2) * (cx * qd[0] ** 2 + cy * qd[1] ** 2)
    for k, phi in enumerate(phis):
        psi_k = t_psi + 2 * sp.pi * k / n_blades
        cg_x = x + a * sp.cos(psi_k) + b * sp.cos(psi_k + phi)
        cg_y = y + a * sp.sin(psi_k) + b * sp.sin(psi_k + phi)
        heading_rate = omega + qd[2 + k]
        kinetic += sp.Rational(1, 2) * (m * (velocity(cg_x) ** 2 + velocity(cg_y) ** 2) + icg * heading_rate**2)
        potential += sp.Rational(1, 2) * k_lag[k] * phi**2
        rayleigh += sp.Rational(1, 2) * c_lag[k] * qd[2 + k] ** 2
    lagrangian = kinetic - potential

    def time_derivative(expr):  # of a function of (q, q', psi, Omega)
        return (sum(sp.diff(expr, qi) * qdi for qi, qdi in zip(q, qd))
                + sum(sp.diff(expr, qdi) * qddi for qdi, qddi in zip(qd, qdd))
                + sp.diff(expr, t_psi) * omega + sp.diff(expr, omega) * d_omega)

    equations = [time_derivative(sp.diff(lagrangian, qdi)) - sp.diff(lagrangian, qi) + sp.diff(rayleigh, qdi)
                 for qi, qdi in zip(q, qd)]
    symbols = dict(psi=t_psi, omega=omega, d_omega=d_omega, m=m, b=b, icg=icg, a=a, mx=mx, my=my, kx=kx, ky=ky,
                   cx=cx, cy=cy, k_lag=k_lag, c_lag=c_lag, q=q, qd=qd, qdd=qdd)
    return equations, symbols


def linearised(equations, sym):
    """``M, G, K`` (Jacobians at rest) and the forcing at rest, as functions of the parameters."""
    rest = {v: 0 for v in (*sym["q"], *sym["qd"], *sym["qdd"])}
    eq = sp.Matrix(equations)
    parts = [eq.jacobian(sp.Matrix(sym[name])).subs(rest) for name in ("qdd", "qd", "q")] + [eq.subs(rest)]
    args = [sym["psi"], sym["omega"], sym["d_omega"], sym["m"], sym["b"], sym["icg"], sym["a"], sym["mx"],
            sym["my"], sym["kx"], sym["ky"], sym["cx"], sym["cy"], *sym["k_lag"], *sym["c_lag"]]
    return [sp.lambdify(args, p, "numpy") for p in parts]


def random_rotor(rng, n_blades: int):
    """A rotor of ``n_blades`` equal blades (mass m, cg at b, inertia Icg), dissimilar hinge
    properties, and the arguments of :func:`linearised` for it."""
    m, b, icg, a = rng.uniform(20, 100), rng.uniform(1.0, 3.0), rng.uniform(100, 500), rng.uniform(0.1, 0.4)
    mx, my = rng.uniform(2000, 8000, 2)
    kx, ky, cx, cy = rng.uniform(1e5, 1e6), rng.uniform(1e5, 1e6), rng.uniform(1e3, 5e4), rng.uniform(1e3, 5e4)
    k_lag, c_lag = rng.uniform(0, 5e4, n_blades), rng.uniform(100, 4000, n_blades)
    rotor = Rotor(name="random", static_moment=m * b, inertia=icg + m * b * b, lag_stiffness=k_lag,
                  lag_damping=c_lag, hinge_offset=a, hub_mass=[mx, my], hub_damping=[cx, cy],
                  hub_stiffness=[kx, ky], omega_nominal=30.0)
    return rotor, [m, b, icg, a, mx, my, kx, ky, cx, cy, *k_lag, *c_lag]


@pytest.mark.parametrize("n_blades", [3, 4, 5])
def test_linearised_equations_match_a_computer_algebra_lagrangian(n_blades):
    mass_f, damping_f, stiffness_f, forcing_f = linearised(*lagrangian_equations(n_blades))
    rng = np.random.default_rng(n_blades)
    for _ in range(4):
        rotor, params = random_rotor(rng, n_blades)
        psi, omega, omega_rate = rng.uniform(0, 2 * np.pi), rng.uniform(5, 40), rng.uniform(-20, 20)
        args = [psi, omega, omega_rate, *params]
        mass, damping, stiffness = ltp_matrices(rotor, psi, omega, omega_rate)
        scale = np.abs(stiffness).max()
        np.testing.assert_allclose(mass, mass_f(*args), rtol=1e-12, atol=1e-9 * np.abs(mass).max())
        np.testing.assert_allclose(damping, damping_f(*args), rtol=1e-12, atol=1e-9 * np.abs(damping).max())
        np.testing.assert_allclose(stiffness, stiffness_f(*args), rtol=1e-12, atol=1e-9 * scale)
        # forcing at rest: the blades' inertial lag moment; the hub's is zero for equal blades
        forcing = np.asarray(forcing_f(*args), dtype=float).ravel()
        np.testing.assert_allclose(forcing[2:], speed_change_moment(rotor, omega_rate), rtol=1e-12)
        np.testing.assert_allclose(forcing[:2], 0.0, atol=1e-9 * np.abs(forcing[2:]).max())
        # the speed-rate terms are really there: without them the stiffness differs
        assert np.abs(stiffness - ltp_matrices(rotor, psi, omega)[2]).max() > 1e-6 * scale


def test_simulation_under_hunting_follows_the_lagrangian():
    """The model's nonlinear RK4 simulation (small lag angles) against the computer-algebra
    Lagrangian's equations integrated by scipy, under +-2 % hunting at 1 Hz: the two agree to the
    small-angle error, and the lag response to the speed change is far larger than that."""
    rotor = preset("sanches2013")
    n = rotor.n_blades
    equations, sym = lagrangian_equations(n)
    qdd = sp.Matrix(sym["qdd"])
    eq = sp.Matrix(equations)
    mass_sym = eq.jacobian(qdd)
    rest_sym = eq.subs({v: 0 for v in sym["qdd"]})
    m_b, b = 31.9, 2.5  # sanches2013's blade: S = m b, J = Icg + m b^2
    values = {sym["m"]: m_b, sym["b"]: b, sym["icg"]: rotor.inertia[0] - m_b * b * b, sym["a"]: rotor.hinge_offset,
              sym["mx"]: rotor.hub_mass[0], sym["my"]: rotor.hub_mass[1], sym["kx"]: rotor.hub_stiffness[0],
              sym["ky"]: rotor.hub_stiffness[1], sym["cx"]: rotor.hub_damping[0], sym["cy"]: rotor.hub_damping[1],
              **dict(zip(sym["k_lag"], rotor.lag_stiffness)), **dict(zip(sym["c_lag"], rotor.lag_damping))}
    assert np.isclose(m_b * b, rotor.static_moment[0])
    args = [sym["psi"], sym["omega"], sym["d_omega"], *sym["q"], *sym["qd"]]
    mass_f = sp.lambdify(args, mass_sym.subs(values), "numpy")
    rest_f = sp.lambdify(args, rest_sym.subs(values), "numpy")
    speed = SpeedProfile(rotor.omega_nominal, variation=SpeedVariation(hunting_fraction=0.02, hunting_hz=1.0))

    def lagrange_rhs(t, s):
        a = [float(speed.azimuth(t)), float(speed.omega(t)), float(speed.omega_rate(t)), *s]
        return np.concatenate([s[n + 2:], np.linalg.solve(np.asarray(mass_f(*a), float),
                                                          -np.asarray(rest_f(*a), float).ravel())])

    state0 = np.zeros(rotor.n_states)
    state0[2] = 1e-3
    duration = 2.0
    reference = solve_ivp(lagrange_rhs, (0.0, duration), state0, method="DOP853", rtol=1e-10, atol=1e-13,
                          t_eval=np.arange(0.0, duration, 0.01))
    sim = RotorSimulator(rotor, 1e-3, speed=speed, substeps=2, initial_state=state0)
    model = sim.step(int(duration * 1000)).state[::10]
    lag_ref, lag_model = reference.y.T[:, 2:n + 2], model[:, 2:n + 2]
    response = np.abs(lag_ref).max()
    assert response > 3e-3  # the hunting drives the lag well beyond the 1e-3 rad start
    assert np.abs(lag_model - lag_ref).max() < 0.02 * response  # small-angle error: ~phi^2
    # without the speed-rate terms (quasi-steady speed) the model misses the forced response
    quasi_steady = [accelerations(rotor, s, float(speed.azimuth(t)), float(speed.omega(t))) for t, s in
                    zip(reference.t[:50], reference.y.T[:50])]
    exact = [lagrange_rhs(t, s)[n + 2:] for t, s in zip(reference.t[:50], reference.y.T[:50])]
    assert np.abs(np.array(quasi_steady) - np.array(exact)).max() > 10 * np.abs(
        np.array([accelerations(rotor, s, float(speed.azimuth(t)), float(speed.omega(t)), omega_rate=float(speed.omega_rate(t)))
                  for t, s in zip(reference.t[:50], reference.y.T[:50])]) - np.array(exact)).max()
