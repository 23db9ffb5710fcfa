"""``grstab mu``: JSON and text output, options, and one-line errors."""
import json
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from grstab import floquet
from grstab.cli import main
from grstab.margin import mu_margin
from grstab.presets import preset

REQUIRED_KEYS = {
    "mu_upper", "mu_lower", "margin", "bound_gap", "worst_delta", "critical_frequency_rad_s", "critical_angle_rad",
    "floquet_max_multiplier_nominal", "floquet_max_multiplier_at_worst", "floquet_confirmed", "n_h", "method",
    "seconds", "timings_s",
}


def run_cli(capsys, *argv):
    code = main(["mu", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv):
    code, out, err = run_cli(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_json_sanches2013_four_stiffnesses(capsys):
    result = run_json(capsys, "--preset", "sanches2013", "--omega", "10pi", "--uncertain", "stiffness")
    assert REQUIRED_KEYS <= set(result)
    assert result["rotor"] == "sanches2013" and result["omega_rad_s"] == pytest.approx(10 * math.pi)
    assert result["blades"] == [1, 2, 3, 4] and result["n_h"] == 30 and result["method"] == "foh"
    assert result["channels"] == [{"parameter": "stiffness", "blade": k} for k in (1, 2, 3, 4)]
    # spec 2.5: mu ~ 12, lower ~ upper, Delta_worst ~ 0.085 on every blade, Floquet ~ 1.0002-1.0003
    assert 11.4 <= result["mu_upper"] <= 12.3
    assert result["mu_lower"] <= result["mu_upper"] and result["bound_gap"] < 1e-4
    assert result["margin"] == pytest.approx(1.0 / result["mu_upper"])
    assert len(result["worst_delta"]) == 4
    np.testing.assert_allclose(result["worst_delta"], 0.085, atol=1.5e-3)
    assert max(map(abs, result["worst_delta"])) == pytest.approx(1.0 / result["mu_lower"])
    assert 0.0 < result["critical_angle_rad"] < math.pi
    assert result["critical_frequency_rad_s"] == pytest.approx(10.0 * math.tan(result["critical_angle_rad"] / 2))
    assert 1.0001 <= result["floquet_max_multiplier_at_worst"] <= 1.0005 and result["floquet_confirmed"] is True
    assert result["floquet_max_multiplier_nominal"] == pytest.approx(0.98199, abs=5e-5)
    timings = result["timings_s"]
    assert set(timings) == {"lifting", "lower_bound", "upper_bound", "floquet"}
    assert all(t >= 0.0 for t in timings.values()) and sum(timings.values()) <= result["seconds"] * (1 + 1e-9)
    # the same numbers as the library call
    direct = mu_margin(preset("sanches2013"), 10 * math.pi, "stiffness")
    assert result["mu_upper"] == pytest.approx(direct.mu_upper, rel=1e-12)
    np.testing.assert_allclose(result["worst_delta"], direct.worst_delta, rtol=1e-12)


def test_json_options_reach_the_computation(capsys):
    result = run_json(capsys, "--uncertain", "damping", "--blades", "2,4", "--nh", "20", "--method", "tustin")
    assert result["uncertain"] == "damping" and result["blades"] == [2, 4]
    assert result["channels"] == [{"parameter": "damping", "blade": 2}, {"parameter": "damping", "blade": 4}]
    assert result["n_h"] == 20 and result["method"] == "tustin" and len(result["worst_delta"]) == 2
    direct = mu_margin(preset("sanches2013"), preset("sanches2013").omega_nominal, "damping", (1, 3), n_h=20,
                       method="tustin")
    assert result["mu_upper"] == pytest.approx(direct.mu_upper, rel=1e-12)
    assert result["mu_lower"] == pytest.approx(direct.mu_lower, rel=1e-12)


def test_aging_sets_the_nominal(capsys):
    result = run_json(capsys, "--aging", "dK=0,0,0,0.5", "--blades", "1-3")
    aged = preset("sanches2013").aged(stiffness_deviation=[0, 0, 0, 0.5])
    assert result["aging"] == "dK=0,0,0,0.5" and result["blades"] == [1, 2, 3]
    assert result["floquet_max_multiplier_nominal"] == pytest.approx(
        float(floquet.max_multiplier(floquet.monodromy(aged, 10 * math.pi))), rel=1e-9)
    assert result["floquet_max_multiplier_nominal"] < 0.95  # not the new rotor's 0.982
    assert result["mu_lower"] <= result["mu_upper"] and result["floquet_confirmed"] is True


def test_no_worst_case_gives_json_nulls(capsys):
    result = run_json(capsys, "--blades", "4", "--search-limit", "0.5")
    assert result["mu_lower"] == 0.0 and result["bound_gap"] == 1.0 and result["margin"] >= 0.5
    assert result["worst_delta"] == [None] and result["critical_angle_rad"] is None
    assert result["floquet_max_multiplier_at_worst"] is None and result["floquet_confirmed"] is False
    code, out, _ = run_cli(capsys, "--blades", "4", "--search-limit", "0.5")
    assert code == 0 and "no destabilising perturbation with max|delta| <= 0.5" in out


def test_text_output_names_the_numbers(capsys):
    code, out, err = run_cli(capsys, "--preset", "sanches2013", "--omega", "10pi", "--blades", "4")
    assert code == 0 and err == ""
    result = mu_margin(preset("sanches2013"), 10 * math.pi, "stiffness", (3,))
    assert out.startswith("sanches2013 at Omega = 31.4159 rad/s (T = 0.2 s): mu margin for stiffness of blade(s) 4")
    assert f"mu upper bound   {result.mu_upper:.6g}" in out
    assert f"mu lower bound   {result.mu_lower:.6g}" in out
    assert f"stable for every |delta_i| < {result.margin:.6g}" in out
    assert f"K4 {result.worst_delta[0]:+.6f}" in out
    assert f"at the worst case {result.floquet_max_multiplier_at_worst:.6f}" in out and ": confirmed" in out
    assert "time " in out and "lower bound" in out and "upper bound" in out


@pytest.mark.parametrize("argv, fragment", [
    (["--preset", "nope"], "preset: unknown preset"),
    (["--blades", "0"], "--blades"),
    (["--blades", "5"], "--blades"),
    (["--blades", "x"], "--blades"),
    (["--uncertain", "mass"], "--uncertain"),
    (["--nh", "0"], "--nh"),
    (["--nh", "-3"], "--nh"),
    (["--nh", "ten"], "--nh"),
    (["--method", "euler"], "--method"),
    (["--grid", "2"], "--grid"),
    (["--search-limit", "0"], "--search-limit"),
    (["--aging", "dK=1,2"], "--aging"),
    (["--omega", "35"], "not stable"),  # unstable nominal: no margin around it
    (["--preset", "hammond1974"], "nominal stiffness"),  # no lag spring to be uncertain
])
def test_errors_are_one_line_with_a_non_zero_exit(capsys, argv, fragment):
    code, out, err = run_cli(capsys, *argv)
    assert code != 0 and out == ""
    assert err.count("\n") == 1 and err.startswith("grstab: ") and fragment in err


def test_console_script_prints_no_traceback():
    script = pathlib.Path(sys.executable).parent / "grstab"  # the console script of the venv
    for argv, fragment in ((["--nh", "x"], "--nh"), (["--preset", "hammond1974"], "nominal stiffness")):
        proc = subprocess.run([str(script), "mu", *argv], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stdout == ""
        assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1 and fragment in proc.stderr
    proc = subprocess.run([str(script), "mu", "--preset", "hammond1974", "--uncertain", "damping", "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["mu_lower"] <= result["mu_upper"] and result["floquet_confirmed"] is True
