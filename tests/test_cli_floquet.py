"""The shared CLI helpers (grstab.cli.common) and the floquet / lift-check / map subcommands."""
import json
import math

import numpy as np
import pytest

from grstab.cli import CliError
from grstab.cli import common


def test_parse_aging_keys_and_broadcast():
    aging = common.parse_aging(["dK=0,0,0,0.5,dC=-1"], 4)
    np.testing.assert_array_equal(aging["stiffness_deviation"], [0, 0, 0, 0.5])
    np.testing.assert_array_equal(aging["damping_deviation"], [-1, -1, -1, -1])
    aging = common.parse_aging(["dK=0.1", "dC=0;0;0;-1"], 4)
    np.testing.assert_array_equal(aging["damping_deviation"], [0, 0, 0, -1])


@pytest.mark.parametrize("text, fragment", [
    ("dX=1", "unknown key"), ("0.1", "KEY=values"), ("dK=0,0", "1 or 4 values"),
    ("dK=-2", ">= -1"), ("dK=a", "expected a number"), ("dK=1,dK=2", "twice"),
])
def test_parse_aging_errors_name_the_option(text, fragment):
    with pytest.raises(CliError, match="--aging") as err:
        common.parse_aging([text], 4)
    assert fragment in str(err.value)


def test_parse_blades_is_one_based():
    assert common.parse_blades("1,3-4", 4) == (0, 2, 3)
    assert common.parse_blades("4", 4) == (3,)
    assert common.parse_blades(None, 4) is None
    assert common.parse_blades("all", 4) is None
    for bad in ("0", "5", "2-1", "x"):
        with pytest.raises(CliError, match="--blades"):
            common.parse_blades(bad, 4)


def test_parse_float_range_and_list():
    assert common.parse_float("10pi", "--omega") == pytest.approx(10 * math.pi)
    assert common.parse_float("-pi", "--omega") == pytest.approx(-math.pi)
    assert common.parse_float("2.5*pi", "--omega") == pytest.approx(2.5 * math.pi)
    np.testing.assert_allclose(common.parse_range("0:1:5", "--delta-range"), [0, 0.25, 0.5, 0.75, 1])
    assert common.parse_list("10,30", int, "--nh") == [10, 30]
    with pytest.raises(CliError, match="--methods"):
        common.parse_list("zoh,bad", str, "--methods", allowed=("zoh", "foh"))
    for bad in ("0:1", "0:1:0", "a:1:3"):
        with pytest.raises(CliError, match="--delta-range"):
            common.parse_range(bad, "--delta-range")


def test_to_jsonable_handles_numpy_and_complex():
    out = common.to_jsonable({"a": np.arange(2), "z": np.array([1 + 2j]), "x": np.float64(0.5)})
    assert json.loads(json.dumps(out)) == {"a": [0, 1], "z": [{"re": 1.0, "im": 2.0}], "x": 0.5}


# --- the subcommands, through grstab.cli.main -----------------------------------------------------

def run_cli(capsys, *argv):
    from grstab.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_floquet_json_reports_the_nominal_multiplier(capsys):
    code, out, _ = run_cli(capsys, "floquet", "--preset", "sanches2013", "--omega", "10pi", "--json")
    assert code == 0
    result = json.loads(out)
    assert result["max_multiplier"] == pytest.approx(0.98199, abs=5e-5) and result["stable"] is True
    moduli = [abs(complex(m["re"], m["im"])) for m in result["multipliers"]]
    assert moduli[0] == pytest.approx(result["max_multiplier"]) and len(moduli) == 12
    assert result["floquet_exponents"][0]["re"] == pytest.approx(np.log(0.98199) / 0.2, abs=5e-4)


def test_floquet_aging_applies_the_symmetric_stiffness_deviation(capsys):
    code, out, _ = run_cli(capsys, "floquet", "--aging", "dK=0.085", "--json")
    assert code == 0 and json.loads(out)["max_multiplier"] == pytest.approx(1.0002, abs=1e-4)
    code, out, _ = run_cli(capsys, "floquet")
    assert code == 0 and "max |mu| = 0.981987 (stable)" in out


def test_lift_check_json_reproduces_the_spec_table_entries(capsys):
    code, out, _ = run_cli(capsys, "lift-check", "--blades", "4", "--methods", "foh,tustin", "--nh", "30", "--json")
    assert code == 0
    result = json.loads(out)
    assert result["blades"] == [4] and result["n_h"] == [30] and len(result["deltas"]) == 21
    assert 1.4 <= result["error_percent"]["foh"]["30"] <= 1.9  # spec 2.3
    assert 13.5 <= result["error_percent"]["tustin"]["30"] <= 15.5


def test_map_writes_png_and_csv(capsys, tmp_path):
    png = tmp_path / "map.png"
    code, out, _ = run_cli(capsys, "map", "--omega-range", "28:36:5", "--delta-range", "-0.1:0.1:3",
                           "--blades", "1-2", "--nh", "20", "-o", str(png), "--json")
    assert code == 0
    result = json.loads(out)
    assert result["points"] == 15 and result["blades"] == [1, 2]
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert len((tmp_path / "map.csv").read_text().splitlines()) == 16


@pytest.mark.parametrize("argv, fragment", [
    (["floquet", "--preset", "nope"], "preset: unknown preset"),
    (["floquet", "--omega", "fast"], "--omega: expected a number"),
    (["floquet", "--aging", "dK=1,2"], "--aging"),
    (["lift-check", "--preset", "hammond1974"], "blades: nominal stiffness"),
    (["lift-check", "--methods", "euler"], "--methods"),
    (["lift-check", "--blades", "7"], "--blades"),
    (["map", "--omega-range", "0:10:3", "--delta-range", "0:1:2", "-o", "x.png"], "--omega-range"),
    (["map", "--omega-range", "20:30:3", "--delta-range", "0:1", "-o", "x.png"], "--delta-range"),
])
def test_errors_are_one_line_with_a_non_zero_exit(capsys, argv, fragment):
    code, out, err = run_cli(capsys, *argv)
    assert code != 0 and out == ""
    assert err.count("\n") == 1 and err.startswith("grstab: ") and fragment in err


def test_console_entry_point_prints_no_traceback(tmp_path):
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(sys.executable).parent / "grstab"  # the console script of the venv
    proc = subprocess.run([str(script), "map", "--omega-range", "20:30:2",
                           "--delta-range", "-0.5:0.5:2", "--uncertain", "stiffness", "--preset", "hammond1974",
                           "-o", str(tmp_path / "m.png")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
    assert "nominal stiffness" in proc.stderr
