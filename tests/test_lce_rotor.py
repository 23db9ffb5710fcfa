"""Lyapunov exponents of the ground-resonance rotor (spec 03 checks on the spec 01 presets).

Floquet references come from a monodromy integrated here with scipy's DOP853 (independent of
grstab.floquet and of the QR method).
"""
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from grstab import lce, model, presets
from grstab.cli import main


def floquet_exponents(rotor, omega):
    """``log|mu_i| / T`` of the linear LTP model, descending."""
    period, n = 2.0 * np.pi / omega, rotor.n_states
    sol = solve_ivp(lambda t, y: (model.state_matrix(rotor, omega * t, omega) @ y.reshape(n, n)).ravel(),
                    (0.0, period), np.eye(n).ravel(), method="DOP853", rtol=1e-11, atol=1e-12)
    mu = np.linalg.eigvals(sol.y[:, -1].reshape(n, n))
    return np.sort(np.log(np.abs(mu)) / period)[::-1]


def lag_perturbation(rotor, degrees):
    state = np.zeros(rotor.n_states)
    state[2] = np.deg2rad(degrees)
    return state


def test_sanches2013_spectrum_is_log_multipliers_over_period():
    rotor = presets.sanches2013()
    omega = rotor.omega_nominal
    expected = floquet_exponents(rotor, omega)
    assert expected[0] == pytest.approx(np.log(0.982) / 0.2, abs=5e-4)  # the spec's 0.982
    # 100 periods to align the basis, then 50 whole periods averaged
    result = lce.lce_linear(lambda t: model.state_matrix(rotor, omega * t, omega), 10.0, 1e-3, vectorized=True,
                            transient=20.0, state_scale=lce.rotor_state_scale(rotor))
    assert result.exponents[0] == pytest.approx(expected[0], abs=5e-4)
    np.testing.assert_allclose(result.exponents, expected, atol=0.01)
    # every exponent comes from a complex pair here (the -C_b/2J block is four-fold)
    assert result.paired_with.tolist() == [1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10]
    # Liouville: the sum is the period-mean trace, whatever the alignment (to Crank-Nicolson's
    # O(h^2) error in the determinant, ~1e-4 relative here)
    mean_trace = np.trace(model.state_matrix(rotor, np.linspace(0, 2 * np.pi, 400, endpoint=False), omega),
                          axis1=1, axis2=2).mean()
    assert result.log_sums.sum() / result.time == pytest.approx(mean_trace, rel=3e-4)


def test_sanches2013_economy_leading_pair():
    rotor = presets.sanches2013()
    omega = rotor.omega_nominal
    full = lce.lce_linear(lambda t: model.state_matrix(rotor, omega * t, omega), 4.0, 1e-3, vectorized=True)
    econ = lce.lce_linear(lambda t: model.state_matrix(rotor, omega * t, omega), 4.0, 1e-3, 2, vectorized=True)
    np.testing.assert_allclose(econ.log_sums, full.log_sums[:2], rtol=1e-9)


def test_sliding_window_on_sanches2013_reads_the_floquet_margin_and_a_stiffening_step():
    # 2 s window (10 revolutions) at 1 kHz in energy coordinates: converges to the largest
    # Floquet exponent, then follows the +8.5 % stiffness step (spec 01: |mu| ~ 1.0002) within
    # about one window.
    nominal = presets.sanches2013()
    stiff = nominal.aged(stiffness_deviation=0.085)
    omega, dt, w = nominal.omega_nominal, 1e-3, 2000
    window = lce.SlidingWindowLCE(12, 2, w, state_scale=lce.rotor_state_scale(nominal), zero_tol=0.01)
    t = dt * np.arange(1, 8 * w + 1)  # the basis aligns at the spectral gap, ~0.38 1/s
    window.push_many(model.state_matrix(nominal, omega * t, omega), dt)
    before = window.estimate()
    assert before.converged and before.regime == "stable"
    assert before.exponents[0] == pytest.approx(floquet_exponents(nominal, omega)[0], abs=2e-3)
    t2 = t[-1] + dt * np.arange(1, int(1.25 * w) + 1)
    window.push_many(model.state_matrix(stiff, omega * t2, omega), dt)
    after = window.estimate()
    target = floquet_exponents(stiff, omega)[0]
    assert abs(target) < 2e-3  # marginal
    assert after.exponents[0] == pytest.approx(target, abs=5e-3)
    assert after.regime == "limit_cycle"  # a neutral direction within zero_tol


def test_hammond_saturated_small_cl_is_a_limit_cycle():
    rotor = presets.hammond1974().with_damper("saturated", 0.0)
    dt = 2.0 * np.pi / rotor.omega_nominal / 64
    run = lce.rotor_lce(rotor, lag_perturbation(rotor, 0.01), 15.0, dt, transient=15.0)
    exponents = run.lce.exponents
    assert abs(exponents[0]) < 5e-3  # the neutral direction along the cycle
    assert run.lce.paired_with[0] == -1
    assert np.all(exponents[1:] < -0.3)
    # bounded, of a few hundredths of a degree (Tamer and Masarati: 0.015 deg)
    amplitude = np.rad2deg(np.abs(run.states[-run.lce.steps:, 2:6]).max())
    assert 0.01 < amplitude < 0.02
    # the equilibrium itself is unstable: its linearisation (C = C_L = 0) grows
    assert floquet_exponents(presets.hammond1974().aged(damping_deviation=-1.0), rotor.omega_nominal)[0] > 0.5


@pytest.mark.parametrize("cl_ratio", [0.5, 1.0])
def test_hammond_saturated_large_cl_is_stable_with_the_linear_rate(cl_ratio):
    # Past the transition (C_L/C_d ~ 0.36) the motion decays to the equilibrium, where the
    # Jacobian is the linear rotor with C = C_L: the largest exponent is its Floquet exponent.
    base = presets.hammond1974()
    rotor = base.with_damper("saturated", cl_ratio)
    dt = 2.0 * np.pi / rotor.omega_nominal / 64
    run = lce.rotor_lce(rotor, lag_perturbation(rotor, 0.01), 15.0, dt, transient=15.0)
    assert np.all(run.lce.exponents < 0.0)
    linear = floquet_exponents(base.aged(damping_deviation=cl_ratio - 1.0), rotor.omega_nominal)
    assert run.lce.exponents[0] == pytest.approx(linear[0], abs=5e-3)


def test_hammond_one_damper_removed_large_cl_is_stable():
    base = presets.hammond1974()
    rotor = base.with_damper("saturated", 1.0).aged(damping_deviation=[-1.0, 0.0, 0.0, 0.0])
    dt = 2.0 * np.pi / rotor.omega_nominal / 64
    # a tiny perturbation keeps the damper on its zero-rate slope: the linear dissimilar rotor
    run = lce.rotor_lce(rotor, lag_perturbation(rotor, 1e-4), 15.0, dt, transient=15.0)
    assert np.all(run.lce.exponents < 0.0)
    linear = floquet_exponents(base.aged(damping_deviation=[-1.0, 0.0, 0.0, 0.0]), rotor.omega_nominal)
    assert run.lce.exponents[0] == pytest.approx(linear[0], abs=5e-3)


def test_rotor_state_scale():
    rotor = presets.hammond1974()
    scale = lce.rotor_state_scale(rotor)
    omega = rotor.omega_nominal
    assert scale[0] == pytest.approx(np.sqrt(rotor.hub_stiffness[0]))
    assert scale[2] == pytest.approx(np.sqrt(rotor.hinge_offset * rotor.static_moment[0] * omega**2))
    assert scale[6] == pytest.approx(np.sqrt(rotor.hub_mass[0]))
    assert scale[8] == pytest.approx(np.sqrt(rotor.inertia[0]))
    # no stiffness at all (K = 0, Omega = 0): mass times (1 rad/s)^2
    assert lce.rotor_state_scale(rotor, 0.0)[2] == pytest.approx(np.sqrt(rotor.inertia[0]))


# --- the CLI ----------------------------------------------------------------------------------------

def run_cli(capsys, *argv):
    code = main(["lce", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_linear_case_reports_the_floquet_comparison(capsys):
    code, out, _ = run_cli(capsys, "--preset", "sanches2013", "--duration", "4", "--transient", "16",
                           "--steps-per-rev", "64", "--json")
    assert code == 0
    payload = json.loads(out)
    assert len(payload["exponents"]) == 12 and len(payload["paired_with"]) == 12
    assert payload["floquet"]["max_abs_difference"] < 0.05
    assert payload["largest"] == pytest.approx(np.log(0.982) / 0.2, abs=5e-3)
    assert payload["regime"] == "stable"


def test_cli_saturated_one_damper_removed(capsys):
    code, out, _ = run_cli(capsys, "--preset", "hammond1974", "--damper", "saturated", "--cl-ratio", "1",
                           "--remove-damper", "1", "--duration", "3", "--transient", "3",
                           "--steps-per-rev", "32", "--exponents", "4", "--json")
    assert code == 0
    payload = json.loads(out)
    assert payload["floquet"] is None and payload["removed_damper_blade"] == 1
    assert payload["damper_law"] == ["saturated"] * 4 and payload["lag_damping_n_m_s_rad"][0] == 0.0
    assert len(payload["exponents"]) == 4


def test_cli_text_output(capsys):
    code, out, _ = run_cli(capsys, "--preset", "sanches2013", "--duration", "1", "--transient", "0",
                           "--steps-per-rev", "32")
    assert code == 0 and "log|mu|/T" in out and "paired with" in out


@pytest.mark.parametrize("argv,message", [
    (["--damper", "saturated"], "--cl-ratio: required"),
    (["--cl-ratio", "0.5"], "--cl-ratio: only meaningful"),
    (["--damper", "saturated", "--cl-ratio", "2"], "--cl-ratio: must be within"),
    (["--remove-damper", "5"], "--remove-damper: must be within 1..4"),
    (["--remove-damper", "x"], "--remove-damper: expected an integer"),
    (["--duration", "-1"], "--duration: must be positive"),
    (["--transient", "-1"], "--transient: must be >= 0"),
    (["--exponents", "13"], "--exponents: must be within 1..12"),
    (["--preset", "nope"], "unknown preset"),
])
def test_cli_bad_arguments_give_one_line(capsys, argv, message):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith("grstab: ") and message in err and err.count("\n") == 1
