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
