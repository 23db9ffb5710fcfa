"""grstab.systems: the protocol, YAML systems, the Mathieu equation and blade flapping against
independent references (scipy.special.mathieu_a/b, Hill's infinite determinant written here,
Liouville's formula, an analytic LFT), the rotor as one implementation, and the CLI.
"""
import json

import numpy as np
import pytest
import scipy.optimize
import scipy.special

from grstab import floquet, lce, lifting
from grstab.cli import main
from grstab.lft import PeriodicLFT, UncertainLTP
from grstab.margin import lft_margin
from grstab.presets import sanches2013
from grstab.systems import SystemDescriptionError, get_system, load_system, uncertain_ltp
from grstab.systems.flapping import BladeFlapping
from grstab.systems.mathieu import Mathieu
from grstab.systems.rotor import RotorSystem
from grstab.systems.sweep import boundaries, parameter_map


# --- an independent reference: Hill's method ---------------------------------------------------

def hill_exponents(system, harmonics=40, samples=256):
    """Real parts of the Floquet exponents of ``x' = A(t) x`` by Hill's infinite determinant:
    with ``A(t) = sum_k A_k e^{i k w t}`` (coefficients by FFT of ``A`` sampled over the period),
    ``(lambda + i n w) c_n = sum_k A_k c_{n-k}``; the eigenvalues of the truncated matrix whose
    eigenvectors sit most in the central harmonics are the exponents."""
    n, period = system.n_states, system.period
    w = 2.0 * np.pi / period
    t = period * np.arange(samples) / samples
    coefficients = np.fft.fft(system.state_matrix(t), axis=0) / samples  # A_k at index k (mod samples)
    size = 2 * harmonics + 1
    h = np.zeros((size * n, size * n), complex)
    for i, ni in enumerate(range(-harmonics, harmonics + 1)):
        for j, nj in enumerate(range(-harmonics, harmonics + 1)):
            if abs(ni - nj) < samples // 2:
                h[i * n:(i + 1) * n, j * n:(j + 1) * n] = coefficients[(ni - nj) % samples]
        h[i * n:(i + 1) * n, i * n:(i + 1) * n] -= 1j * ni * w * np.eye(n)
    values, vectors = np.linalg.eig(h)
    weights = np.abs(vectors.reshape(size, n, -1)) ** 2
    central = weights[harmonics - 2:harmonics + 3].sum(axis=(0, 1)) / weights.sum(axis=(0, 1))
    chosen = []
    for k in np.argsort(-central):  # skip the copies lambda + i m w of an exponent already taken
        shifts = [(values[k] - values[c]).imag / w for c in chosen if abs((values[k] - values[c]).real) < 1e-7]
        if not any(abs(s - round(s)) < 1e-6 for s in shifts):
            chosen.append(k)
        if len(chosen) == n:
            break
    return np.sort(values[chosen].real)[::-1]


# --- the protocol: the rotor as one implementation -------------------------------------------

def test_rotor_through_the_system_protocol_gives_the_rotor_results():
    rotor, omega = sanches2013(), 10 * np.pi
    system = RotorSystem(rotor, omega, uncertain="stiffness")
    np.testing.assert_allclose(floquet.system_monodromy(system), floquet.monodromy(rotor, omega), atol=1e-9)
    general, own = PeriodicLFT(system), UncertainLTP(rotor, omega, "stiffness")
    deltas = np.random.default_rng(1).uniform(-0.2, 0.2, size=(5, 4))
    np.testing.assert_allclose(general.switched_monodromy(deltas, 30), own.switched_monodromy(deltas, 30), atol=1e-12)
    a, b = lifting.discretize_ltp(general, 20), lifting.discretize_ltp(own, 20)
    np.testing.assert_allclose(a.bd, b.bd, atol=1e-14)
    assert system.channels == ("stiffness1", "stiffness2", "stiffness3", "stiffness4")


def test_closed_loops_equal_the_systems_rebuilt_with_the_perturbed_parameters():
    t = np.linspace(0.0, 2 * np.pi, 7)
    mathieu = Mathieu(a=2.5, q=0.5, c=0.1)
    np.testing.assert_allclose(PeriodicLFT(mathieu).closed_loop(2.0 * t, [0.3, -0.2]),  # phase = 2 pi t / pi
                               Mathieu(a=2.8, q=0.3, c=0.1).state_matrix(t), atol=1e-13)
    flap = BladeFlapping(gamma=12.0, nu_beta=1.0, mu=0.7)
    np.testing.assert_allclose(PeriodicLFT(flap).closed_loop(t, [0.1, 0.44]),
                               BladeFlapping(gamma=13.2, nu_beta=1.2, mu=0.7).state_matrix(t), atol=1e-13)


def test_yaml_harmonic_system_equals_the_builtin_and_rejects_bad_files(tmp_path):
    path = tmp_path / "damped_mathieu.yaml"
    path.write_text("period: 3.141592653589793\nA:\n  const: [[0, 1], [-2.5, -0.1]]\n  cos1: [[0, 0], [1.0, 0]]\n"
                    "channels: [a, q]\nB: {const: [[0, 0], [-1, 1]]}\nC: {const: [[1, 0], [0, 0]], cos1: [[0, 0], [2, 0]]}\n")
    system, builtin = load_system(path), Mathieu(a=2.5, q=0.5, c=0.1)
    assert system.name == "damped_mathieu" and system.n_states == 2
    t = np.linspace(0.0, 4.0, 9)
    np.testing.assert_allclose(system.state_matrix(t), builtin.state_matrix(t), atol=1e-14)
    for x, y in zip(system.lft_matrices(t), builtin.lft_matrices(t)):
        np.testing.assert_allclose(x, y, atol=1e-14)
    for text, message in [("period: 1\nA: {const: [[0, 1]]}\n", "square"),
                          ("A: {const: [[0]]}\n", "period, omega"),
                          ("period: 1\nA: {cos0: [[0]]}\n", "harmonic number"),
                          ("period: 1\nA: {tan1: [[0]]}\n", "unknown term"),
                          ("period: 1\nA: {const: [[0]]}\nB: {const: [[1]]}\n", "channels"),
                          ("period: 1\nA: {const: [[0]]}\nspeed: 3\n", "unknown field")]:
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(SystemDescriptionError, match=message):
            load_system(bad)


def test_lft_margin_of_an_analytic_case_with_feedthrough(tmp_path):
    """x' = (-1 + 0.5 cos t) x + w, z = x - 0.25 w, w = delta z: the closed loop adds
    delta / (1 + 0.25 delta), the Floquet exponent is its mean -1 + delta / (1 + 0.25 delta), zero at
    delta = 4/3 (negative deltas never destabilise before the LFT's pole at -4)."""
    path = tmp_path / "scalar.yaml"
    path.write_text("period: 6.283185307179586\nA: {const: [[-1.0]], cos1: [[0.5]]}\nchannels: [k]\n"
                    "B: {const: [[1.0]]}\nC: {const: [[1.0]]}\nD: {const: [[-0.25]]}\n")
    ltp = uncertain_ltp(load_system(path))
    np.testing.assert_allclose(ltp.closed_loop(np.linspace(0, 6, 5), [0.8]).ravel(),
                               -1 + 0.5 * np.cos(np.linspace(0, 6, 5)) + 0.8 / (1 + 0.2), atol=1e-14)
    result = lft_margin(ltp)
    assert result.worst_delta[0] == pytest.approx(4.0 / 3.0, rel=2e-3)
    assert result.mu_lower <= result.mu_upper * (1 + 1e-8) and result.bound_gap < 1e-4
    assert result.floquet_confirmed and result.channels == (("k", 0),)


# --- Mathieu --------------------------------------------------------------------------------

def transition_curves(q):
    """a_m(q), m = 0..4, and b_m(q), m = 1..4 (scipy), with the multiplier sign (-1)^m."""
    return ([(scipy.special.mathieu_a(m, q), (-1) ** m) for m in range(5)]
            + [(scipy.special.mathieu_b(m, q), (-1) ** m) for m in range(1, 5)])


def test_ince_strutt_map_boundaries_are_scipys_transition_curves():
    a = np.linspace(-2.0, 12.0, 141)  # cells of 0.1
    q = np.array([0.5, 1.0, 2.0, 3.0, 4.0])
    pmap = parameter_map(lambda **p: Mathieu(**p), "a", a, "q", q, n_h=200)
    for j, qj in enumerate(q):
        curves = np.array([value for value, _ in transition_curves(qj)])
        found = boundaries(a, pmap.stable[:, j])
        expected = [value for value in curves if a[0] < value < a[-1]]
        # every stability change of the map has a curve inside its cell, and every cell holding one
        # curve (not two of a narrow tongue) changes stability
        for boundary in found:
            assert np.min(np.abs(curves - boundary)) <= 0.05 + 1e-9, (qj, boundary, curves)
        for value in expected:
            cell = np.searchsorted(a, value)
            if np.sum((curves > a[cell - 1]) & (curves < a[cell])) == 1:
                assert min(abs(np.array(found) - value)) <= 0.05 + 1e-9, (qj, value, found)
    assert not pmap.stable[np.searchsorted(a, 1.0), 0] and pmap.stable[np.searchsorted(a, 2.5), 0]


@pytest.mark.parametrize("q", [0.5, 2.0])
def test_mathieu_multipliers_are_plus_or_minus_one_on_the_transition_curves(q):
    for a, sign in transition_curves(q):
        r = floquet.system_monodromy(Mathieu(a=a, q=q))
        assert np.trace(r) == pytest.approx(2.0 * sign, abs=1e-7)  # a double multiplier (-1)^m
        np.testing.assert_allclose(floquet.multipliers(r), [sign, sign], atol=1e-3)


def test_damped_mathieu_obeys_liouville_and_hill():
    system = Mathieu(a=2.5, q=0.5, c=0.1)
    r = floquet.system_monodromy(system)
    assert np.linalg.det(r) == pytest.approx(np.exp(-0.1 * np.pi), rel=1e-9)  # det = exp(int tr A)
    np.testing.assert_allclose(np.sort(np.log(np.abs(floquet.multipliers(r))) / np.pi)[::-1],
                               hill_exponents(system), atol=1e-8)


def test_mathieu_lifted_model_and_inverse_tustin_frequency():
    """The lifted damped Mathieu model (foh, n_h = 60): its A_ has the accurate Floquet multipliers
    (foh: prod A_d = R_a, second order), and the inverse-Tustin model's poles s map back to them by
    z = (1 + s T / 2) / (1 - s T / 2) (spec 2.4)."""
    system = Mathieu(a=2.5, q=0.5, c=0.1)
    lifted = lifting.lifted_lft(lifting.discretize_ltp(uncertain_ltp(system), 60, "foh"))
    accurate = floquet.multipliers(floquet.system_monodromy(system))
    np.testing.assert_allclose(floquet.multipliers(lifted.a_), accurate, atol=2e-4)
    poles = np.linalg.eigvals(lifting.inverse_tustin(lifted).a)
    z = (1 + poles * np.pi / 2) / (1 - poles * np.pi / 2)
    np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(np.linalg.eigvals(lifted.a_)), atol=1e-10)
    # the continuous poles of the accurate multipliers, s = (2 / T) (z - 1) / (z + 1)
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex((2 / np.pi) * (accurate - 1) / (accurate + 1)),
                               atol=1e-3)
    theta = np.abs(np.angle(accurate[0]))
    assert lifting.theta_from_omega_c(lifting.omega_c_from_theta(theta, np.pi), np.pi) == pytest.approx(theta, abs=1e-12)


# --- blade flapping (spec 03, Tamer and Masarati Fig. 1) ----------------------------------------

MUS = [0.0, 0.4, 0.8, 1.2, 1.6]


@pytest.mark.parametrize("mu", MUS)
def test_flapping_floquet_and_lce_match_hill_across_mu(mu):
    system = BladeFlapping(mu=mu)
    reference = hill_exponents(system)
    floquet_re = np.sort(np.log(np.abs(floquet.multipliers(floquet.system_monodromy(system))))
                         / system.period)[::-1]
    np.testing.assert_allclose(floquet_re, reference, atol=1e-7)
    period = system.period
    result = lce.lce_linear(system.state_matrix, 20 * period, period / 200, vectorized=True, transient=5 * period)
    np.testing.assert_allclose(result.exponents, reference, atol=3e-3)


def test_flapping_instability_onset_in_mu():
    def hill_largest(mu):
        return hill_exponents(BladeFlapping(mu=mu))[0]

    def floquet_margin(mu):
        return floquet.max_multiplier(floquet.system_monodromy(BladeFlapping(mu=mu))) - 1.0

    onset_hill = scipy.optimize.brentq(hill_largest, 1.3, 1.5, xtol=1e-10)
    onset = scipy.optimize.brentq(floquet_margin, 1.3, 1.5, xtol=1e-10)
    assert onset == pytest.approx(onset_hill, abs=1e-6)
    period = 2 * np.pi
    for mu, sign in ((onset - 0.05, -1), (onset + 0.05, +1)):
        result = lce.lce_linear(BladeFlapping(mu=mu).state_matrix, 20 * period, period / 200, vectorized=True,
                                transient=5 * period)
        assert np.sign(result.exponents[0]) == sign and abs(result.exponents[0]) > 0.005


# --- CLI --------------------------------------------------------------------------------------

def run_json(capsys, *argv):
    assert main(list(argv) + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_floquet_and_lce_with_a_system(capsys):
    out = run_json(capsys, "floquet", "--system", "mathieu", "--param", "a=1.2,q=0.4")
    r = floquet.system_monodromy(Mathieu(a=1.2, q=0.4))
    assert out["max_multiplier"] == pytest.approx(floquet.max_multiplier(r), rel=1e-9)
    assert {"multipliers", "floquet_exponents", "stable", "period", "system"} <= set(out) and not out["stable"]
    out = run_json(capsys, "lce", "--system", "blade_flapping", "--param", "gamma=12,nu_beta=1,mu=0.3",
                   "--periods", "10", "--steps-per-period", "200")
    reference = hill_exponents(BladeFlapping(mu=0.3))
    np.testing.assert_allclose(out["exponents"], reference, atol=5e-3)
    assert out["regime"] == "stable" and out["floquet"]["max_abs_difference"] < 5e-3


def test_cli_lift_check_map_and_mu_with_a_system(capsys, tmp_path):
    out = run_json(capsys, "lift-check", "--system", "mathieu", "--nh", "10,30")
    errors = out["error_absolute"]
    assert not out["relative"] and errors["foh"]["30"] < errors["foh"]["10"] < errors["zoh"]["10"]
    out = run_json(capsys, "lift-check", "--system", "mathieu", "--param", "a=2.5,q=0.5,c=0.1", "--nh", "10,30",
                   "--delta-range", "-0.3:0.3:7")
    assert out["relative"] and out["error_percent"]["foh"]["30"] < 1.0
    png = tmp_path / "chart.png"
    out = run_json(capsys, "map", "--system", "mathieu", "--x", "a:-1:10:23", "--y", "q:0:4:9", "-o", str(png))
    assert png.is_file() and (tmp_path / "chart.csv").is_file() and 0 < out["unstable_points"] < out["points"] == 207
    table = np.loadtxt(tmp_path / "chart.csv", delimiter=",", skiprows=1)
    assert table.shape == (207, 4)
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text("period: 6.283185307179586\nA: {const: [[-1.0]]}\nchannels: [k]\nB: {const: [[1.0]]}\n"
                      "C: {const: [[1.0]]}\n")
    out = run_json(capsys, "mu", "--system", str(scalar), "--nh", "10", "--grid", "8")
    assert out["worst_delta"] == [pytest.approx(1.0, rel=1e-3)] and out["floquet_confirmed"]  # x' = (-1 + delta) x


@pytest.mark.parametrize("argv,message", [
    (["floquet", "--param", "a=1"], "--param: only meaningful with --system"),
    (["floquet", "--system", "mathieu", "--preset", "sanches2013"], "--preset: a rotor option"),
    (["floquet", "--system", "nope"], "unknown system 'nope'"),
    (["floquet", "--system", "mathieu", "--param", "z=1"], "z: unknown parameter of mathieu"),
    (["floquet", "--system", "mathieu", "--param", "a"], "--param: expected NAME=VALUE"),
    (["floquet", "--system", "mathieu", "--param", "c=-1"], "c: the damping must be >= 0"),
    (["mu", "--system", "tail_rotor_freeplay"], "has no uncertain part"),
    (["map", "--system", "mathieu", "--x", "a:0:1:3", "-o", "/tmp/x.png"], "--y: expected NAME:START:STOP:COUNT"),
    (["map", "-o", "/tmp/x.png"], "the following arguments are required: --omega-range, --delta-range"),
])
def test_cli_system_errors_are_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_the_python_example_of_docs_systems_md_runs(capsys):
    import pathlib
    import re

    text = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "systems.md").read_text()
    exec(re.search(r"```python\n(.*?)```", text, re.S).group(1), {})
    printed = capsys.readouterr().out.split("\n")
    # its pendulum is the damped Mathieu equation a = 2.5, q = 0.5, c = 0.1: Liouville gives the modulus
    assert float(printed[0]) == pytest.approx(np.exp(-0.1 * np.pi / 2), rel=1e-8)
