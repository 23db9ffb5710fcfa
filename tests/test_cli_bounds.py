"""CLI resource bounds and one-line errors: every size and time is estimated and checked against the
limits (--max-seconds, --max-memory-gb, $GRSTAB_MAX_SECONDS, $GRSTAB_MAX_MEMORY_GB) before anything
is computed; usage errors are one line; speeds where the model overflows are refused."""
import math

import numpy as np
import pytest
import scipy.integrate

from grstab import floquet, lce, stability_map
from grstab.cli import CliError, common, lift_check, main, map as map_cli, mu as mu_cli
from grstab.cli.common import (MAX_MEMORY_ENV, MAX_SECONDS_ENV, Cost, integration_cost, parse_range_spec, rotor_rates,
                               stepping_cost)
from grstab.model import state_matrix
from grstab.presets import hammond1974, sanches2013


@pytest.fixture
def no_compute(monkeypatch):
    """Every analysis entry point of the subcommands fails the test if it is reached."""
    def forbidden(*args, **kwargs):
        raise AssertionError("the computation started although it should have been refused")

    monkeypatch.setattr(floquet, "monodromy", forbidden)
    monkeypatch.setattr(lce, "rotor_lce", forbidden)
    monkeypatch.setattr(mu_cli, "mu_margin", forbidden)
    monkeypatch.setattr(stability_map, "stability_map", forbidden)
    monkeypatch.setattr(lift_check, "discretisation_errors", forbidden)
    monkeypatch.delenv(MAX_SECONDS_ENV, raising=False)
    monkeypatch.delenv(MAX_MEMORY_ENV, raising=False)


def one_line_error(capsys, argv) -> str:
    assert main([str(a) for a in argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.startswith("grstab: "), captured.err
    return captured.err


@pytest.mark.parametrize("argv, fragment", [
    (["mu", "--nh", "100000"], "mu: a lifted model of 4e+05 x 4e+05"),
    (["lce", "--duration", "1e9"], "lce: 6.4e+11 time steps"),
    (["lce", "--transient", "1e9"], "lce: 6.4e+11 time steps"),
    (["floquet", "--omega", "1e-9"], "floquet: 2.6e+10 integration steps"),
    (["floquet", "--rtol", "1e-300"], "integration steps"),
    (["map", "--omega-range", "30:32:10000", "--delta-range", "0:0.1:10000", "-o", "x.png"], "map: 1e+08 points"),
    (["map", "--omega-range", "30:32:2", "--delta-range", "0:0.1:2", "--nh", "10" * 30, "-o", "x.png"],
     "sub-intervals"),
    (["lift-check", "--nh", "10," + "9" * 400], "lift-check: 21 deviations x inf sub-intervals"),
    (["mu", "--grid", "100000000"], "on 1e+08 angles"),
])
def test_oversized_runs_are_refused_before_computing(capsys, no_compute, argv, fragment):
    err = one_line_error(capsys, argv)
    assert fragment in err
    assert "over the limit of 600 s (--max-seconds S or $GRSTAB_MAX_SECONDS lifts it)" in err


def test_memory_limit_names_the_option_and_the_variable(capsys, no_compute):
    err = one_line_error(capsys, ["mu", "--max-memory-gb", "0.001"])
    assert "GB of memory, over the limit of 0.001 GB (--max-memory-gb GB or $GRSTAB_MAX_MEMORY_GB lifts it)" in err
    assert "--max-seconds" not in err


def test_environment_sets_the_limits_and_the_option_wins(capsys, monkeypatch):
    monkeypatch.setenv(MAX_SECONDS_ENV, "1e-6")
    err = one_line_error(capsys, ["floquet"])
    assert "over the limit of 1e-06 s" in err
    assert main(["floquet", "--max-seconds", "100", "--json"]) == 0  # the option lifts it
    capsys.readouterr()
    monkeypatch.setenv(MAX_SECONDS_ENV, "100")
    monkeypatch.setenv(MAX_MEMORY_ENV, "1e-6")
    assert "over the limit of 1e-06 GB" in one_line_error(capsys, ["floquet"])


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "abc", ""])
def test_invalid_limits_are_one_line(capsys, no_compute, value):
    err = one_line_error(capsys, ["floquet", "--max-seconds", value])
    assert "--max-seconds" in err


def test_invalid_environment_limit_names_the_variable(capsys, no_compute, monkeypatch):
    monkeypatch.setenv(MAX_MEMORY_ENV, "lots")
    assert f"${MAX_MEMORY_ENV}: expected a number" in one_line_error(capsys, ["floquet"])


def test_default_memory_limit_is_at_most_half_the_machine():
    total = common.os.sysconf("SC_PHYS_PAGES") * common.os.sysconf("SC_PAGE_SIZE")
    assert 0 < common.machine_memory_bytes() <= 0.5 * total


@pytest.mark.parametrize("argv", [
    ["floquet", "--omega", "1e308"], ["floquet", "--omega", "1e154"], ["mu", "--omega", "1e308"],
    ["lce", "--omega", "1e308"], ["lift-check", "--omega", "1e308"],
    ["map", "--omega-range", "1e300:1e308:2", "--delta-range", "0:0.1:2", "-o", "x.png"],
])
def test_overflowing_speeds_are_one_line(capsys, no_compute, argv):
    assert "the model's matrices overflow" in one_line_error(capsys, argv)


@pytest.mark.parametrize("command", ["floquet", "mu", "lce", "lift-check"])
def test_speeds_beyond_double_precision_are_one_line(capsys, no_compute, command):
    # at 1e20 rad/s the blades' centrifugal stiffness is 1e18 times the hub's: the integrator never finishes
    err = one_line_error(capsys, [command, "--omega", "1e20"])
    assert "--omega: the model's time scales span a factor" in err and "more than double precision resolves" in err


@pytest.mark.parametrize("argv, fragment", [
    (["map", "--omega-range", "30:32:2", "--delta-range", "-2:0:3", "-o", "x.png"], "--delta-range: a relative"),
    (["lift-check", "--delta-range", "-1.5:1:3"], "--delta-range: a relative deviation must be finite and >= -1"),
    (["map", "--omega-range", "30:32:2", "--delta-range", "0:1:99999999999", "-o", "x.png"], "COUNT must be at most"),
    (["floquet", "--aging", "dK=-1.01"], "--aging dK: a relative deviation must be finite and >= -1"),
])
def test_deviations_below_minus_one_are_refused_everywhere(capsys, no_compute, argv, fragment):
    assert fragment in one_line_error(capsys, argv)


def test_deviation_range_accepts_minus_one():
    assert parse_range_spec("-1:1:21", "--delta-range", deviation=True) == (-1.0, 1.0, 21)
    assert parse_range_spec("-2:0:3", "--omega-range") == (-2.0, 0.0, 3)  # not a deviation: no such rule
    with pytest.raises(CliError, match="at least 1"):
        parse_range_spec("0:1:0", "--x")


@pytest.mark.parametrize("argv, fragment", [
    (["lce", "--method", "nope"], "grstab: lce: argument --method: invalid choice: 'nope'"),
    (["lce", "--damper", "x"], "grstab: lce: argument --damper: invalid choice"),
    (["analyze-bag", "b", "--damper", "x"], "grstab: analyze-bag: argument --damper: invalid choice"),
    ([], "grstab: the following arguments are required: COMMAND; see grstab --help"),
    (["nope"], "grstab: argument COMMAND: invalid choice: 'nope'"),
    (["map"], "grstab: map: the following arguments are required: -o/--output"),
    (["floquet", "--preset", "a", "--rotor", "b"], "grstab: floquet: argument --rotor: not allowed with argument --preset"),
    (["map", "--nh", "x", "--omega-range", "1:2:2", "--delta-range", "0:1:2", "-o", "x"], "grstab: map: argument --nh: invalid int value: 'x'"),
    (["mu", "--bogus", "1"], "grstab: unrecognized arguments: --bogus 1"),
])
def test_usage_errors_are_one_line(capsys, no_compute, argv, fragment):
    err = one_line_error(capsys, argv)
    assert err.startswith(fragment) and err.rstrip().endswith("--help")


def test_help_still_prints_usage_and_exits_0(capsys):
    assert main(["floquet", "--help"]) == 0  # returned, not raised: nothing escapes main
    assert "--max-seconds" in capsys.readouterr().out


def test_too_long_rk4_step_is_refused(capsys, no_compute, tmp_path):
    rotor = tmp_path / "stiff.yaml"
    rotor.write_text("preset: sanches2013\nhub_stiffness: 1.0e+12\n")
    err = one_line_error(capsys, ["lce", "--rotor", rotor, "--steps-per-rev", "8"])
    assert "--steps-per-rev: 8 steps per revolution" in err and "RK4 diverges; give at least" in err


def test_memory_error_is_a_one_line_error(capsys, monkeypatch):
    def exhausted(args):
        raise MemoryError

    monkeypatch.setattr(floquet, "monodromy", lambda *a, **k: exhausted(None))
    assert "grstab: out of memory" in one_line_error(capsys, ["floquet"])


@pytest.mark.parametrize("rotor, omega, rtol", [
    (sanches2013(), 10 * np.pi, 1e-10), (sanches2013(), np.pi, 1e-10), (sanches2013(), 0.1 * np.pi, 1e-6),
    (sanches2013(), 0.01, 1e-10), (hammond1974(), 20.7, 1e-10), (hammond1974(), 207.0, 1e-3),
    (sanches2013(), 1e12, 1e-10), (sanches2013(), 1e14, 1e-10),
])
def test_integration_estimate_is_within_a_factor_of_three_of_the_step_count(monkeypatch, rotor, omega, rtol):
    counted = {}
    solve = scipy.integrate.solve_ivp

    def counting(*args, **kwargs):
        solution = solve(*args, **kwargs)
        counted["steps"] = solution.t.size
        return solution

    monkeypatch.setattr(floquet, "solve_ivp", counting)
    # the adaptive integrator the estimate models (floquet.monodromy's fallback)
    floquet.ltp_monodromy(lambda t: state_matrix(rotor, omega * t, omega), 2 * np.pi / omega, rotor.n_states, rtol)
    fastest, slowest = rotor_rates(rotor, omega)
    estimate = integration_cost(rotor.n_states, fastest, 2 * np.pi / omega, rtol, slowest)
    steps = float(estimate.size.split()[0])
    assert counted["steps"] / 3 <= steps <= 3 * counted["steps"]


def test_stepping_estimate_counts_the_steps_and_grows_with_them():
    small, large = stepping_cost(1000, 12), stepping_cost(2000, 12)
    assert small.size == "1e+03 time steps"
    assert large.seconds > small.seconds and large.memory_bytes > small.memory_bytes
    assert math.isinf(stepping_cost(10**400, 12).seconds)


def test_costs_add_up_in_time_and_take_the_larger_memory():
    total = Cost(1.0, 5.0, "a") + Cost(2.0, 3.0, "b")
    assert total == Cost(3.0, 5.0, "b")


@pytest.mark.parametrize("extra, option", [(["-o", "/nonexistent/dir/x.png"], "-o"),
                                           (["-o", "x.png", "--csv", "/nonexistent/dir/x.csv"], "--csv")])
def test_map_output_directory_is_checked_before_computing(capsys, no_compute, extra, option):
    err = one_line_error(capsys, ["map", "--omega-range", "30:32:2", "--delta-range", "0:0.1:2", *extra])
    assert err.startswith(f"grstab: {option}: the directory of /nonexistent/dir/") and "does not exist" in err
