"""Property-based fuzzing (hypothesis) of what users type: aging profiles, ``--aging``, rotor files
and every analysis subcommand's options, in-process.

Invariants: no exception escapes (``grstab.cli.main`` returns an exit code), every error is one
``grstab: ...`` line with exit code 2, and nothing is accepted that should not be (a deviation
below -1, a non-finite or non-positive number where a positive one is needed). The subcommands
run with ``--max-seconds 1e-9``, so an accepted set of options ends in the resource-limit refusal
before anything is computed: that refusal is how a test tells "accepted" from "rejected".
"""
import contextlib
import io
import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from grstab.aging import AgingProfileError, blade_deviations, parse_blade_profiles, parse_profile
from grstab.cli import CliError, main
from grstab.cli.common import parse_aging
from grstab.model import RotorDescriptionError
from grstab.presets import load_rotor

FUZZ = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
CLI_FUZZ = settings(FUZZ, max_examples=120)
REFUSED_FOR_TIME = "over the limit of 1e-09 s"

# numbers as users write them, with the value they mean (None: not a finite number)
SPECIAL = st.sampled_from([("nan", None), ("inf", None), ("-inf", None), ("1e999", None), ("", None), ("abc", None),
                           ("1e308", 1e308), ("-1e308", -1e308), ("5e-324", 5e-324), ("0", 0.0), ("-0", -0.0),
                           ("-1", -1.0), ("-1.0000001", -1.0000001), ("pi", math.pi), ("-pi", -math.pi),
                           ("2pi", 2 * math.pi), ("9" * 400, None), ("0x10", None), ("1_0", 10.0)])


@st.composite
def numbers(draw, low=-1e6, high=1e6):
    """``(text, value)``: a finite float written plainly or as a multiple of pi, or a special spelling."""
    if draw(st.integers(0, 7)) == 0:
        return draw(SPECIAL)
    value = draw(st.floats(low, high, allow_nan=False))
    if draw(st.booleans()):
        return repr(value), value
    return f"{value}pi", value * math.pi


def run(argv):
    """``(exit code, stdout, stderr)`` of ``grstab.cli.main``; no exception may escape."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def assert_one_line_error(code, out, err):
    assert code == 2 and out == "", (code, out, err)
    assert err.startswith("grstab: ") and err.endswith("\n") and err.count("\n") == 1, err


# --- aging profiles (grstab.aging) -----------------------------------------------------------

@st.composite
def profile_texts(draw):
    """Profile strings near the grammar: a kind, keys (right, wrong, repeated), numbers, junk."""
    if draw(st.integers(0, 4)) == 0:
        return draw(st.text(max_size=40))
    kind = draw(st.sampled_from(["", "const:", "drift:", "step:", "DRIFT:", "ramp:", "const"]))
    items = []
    for _ in range(draw(st.integers(0, 4))):
        key = draw(st.sampled_from(["rate", "start", "from", "t", "value", "x", "", "rate"]))
        items.append(f"{key}={draw(numbers())[0]}" if draw(st.integers(0, 5)) else key)
    body = ",".join(items) if kind not in ("", "const:", "const") else draw(numbers())[0]
    return kind + body


@FUZZ
@given(profile_texts(), st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=5))
def test_aging_profiles_parse_or_fail_with_one_line(text, times):
    try:
        profile = parse_profile(text)
    except AgingProfileError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    values = np.atleast_1d(profile.value(np.array(times)))
    assert not np.any(np.isnan(values)) and np.all(values >= -1.0), (text, values)
    for field in ("deviation", "initial", "rate", "start", "time"):
        if hasattr(profile, field):
            assert math.isfinite(getattr(profile, field)), (text, profile)


@FUZZ
@given(st.lists(profile_texts(), min_size=0, max_size=5), st.integers(1, 6))
def test_blade_profiles_count_and_bounds(texts, n_blades):
    try:
        profiles = parse_blade_profiles(texts, n_blades, "stiffness_aging")
    except AgingProfileError as exc:
        assert str(exc).startswith("stiffness_aging: ") and "\n" not in str(exc)
        return
    assert len(texts) in (1, n_blades) and len(profiles) == n_blades
    assert np.all(blade_deviations(profiles, np.linspace(0.0, 100.0, 5)) >= -1.0)


@st.composite
def aging_options(draw):
    """``--aging`` strings: keys dK/dC/others, one or several values, with the values meant."""
    parts, meant = [], []
    for _ in range(draw(st.integers(1, 2))):
        key = draw(st.sampled_from(["dK", "dC", "dK", "dC", "dX", ""]))
        size = draw(st.sampled_from([1, 4, 1, 4, 2]))
        values = draw(st.lists(numbers(-1.5, 3.0), min_size=size, max_size=size))
        parts.append(f"{key}=" + ",".join(text for text, _ in values))
        meant.extend(value for _, value in values)
    return ",".join(parts), meant


@FUZZ
@given(aging_options())
def test_cli_aging_accepts_only_deviations_of_at_least_minus_one(option):
    text, meant = option
    try:
        result = parse_aging([text], 4)
    except CliError as exc:
        assert str(exc).startswith("--aging") and "\n" not in str(exc)
        return
    assert all(value is not None and value >= -1.0 for value in meant), (text, meant)
    for values in result.values():
        assert values.shape == (4,) and np.all(np.isfinite(values)) and np.all(values >= -1.0)


# --- rotor description files ----------------------------------------------------------------

YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats() | st.text(max_size=12),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=8), children, max_size=3),
    max_leaves=12)
PLAUSIBLE = st.floats(0.01, 1e4) | st.integers(1, 10**4) | st.booleans()
FIELD_VALUES = st.one_of(PLAUSIBLE, PLAUSIBLE, st.lists(PLAUSIBLE, min_size=1, max_size=4), YAML_VALUES,
                         st.floats(), st.integers(-10, 10**400))
NUMERIC_FIELDS = {"static_moment", "inertia", "lag_stiffness", "lag_damping", "hinge_offset", "hub_mass", "hub_damping",
                  "hub_stiffness", "omega_nominal", "damper_chi_bar", "damper_v_limit"}
FIELDS = ["static_moment", "inertia", "lag_stiffness", "lag_damping", "hinge_offset", "hub_mass", "hub_damping",
          "hub_stiffness", "omega_nominal", "damper_law", "damper_chi_bar", "damper_v_limit", "name", "damper",
          "preset", "colour"]


@pytest.fixture(scope="module")
def rotor_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("rotors")


@settings(FUZZ, max_examples=300)
@given(st.booleans(), st.dictionaries(st.sampled_from(FIELDS), FIELD_VALUES, max_size=3) | YAML_VALUES)
def test_rotor_files_load_or_fail_with_one_line_naming_the_file(rotor_dir, with_preset, description):
    if with_preset and isinstance(description, dict):
        description = {"preset": "sanches2013", **description}
    path = rotor_dir / "fuzz.yaml"
    path.write_text(yaml.safe_dump(description, allow_unicode=True))
    try:
        rotor = load_rotor(path)
    except RotorDescriptionError as exc:
        assert str(exc).startswith(f"rotor file {path}: ") and "\n" not in str(exc), str(exc)
        event("refused")
        return
    event("accepted")
    assert isinstance(description, dict) or description is None
    for field in ("static_moment", "inertia", "hub_mass"):
        assert np.all(np.isfinite(getattr(rotor, field))) and np.all(getattr(rotor, field) > 0)
    for field in ("lag_stiffness", "lag_damping", "hub_damping", "hub_stiffness"):
        assert np.all(np.isfinite(getattr(rotor, field))) and np.all(getattr(rotor, field) >= 0)
    assert math.isfinite(rotor.hinge_offset) and rotor.hinge_offset >= 0
    for key, value in (description or {}).items():  # only numbers where numbers belong: no booleans, no text
        if key in NUMERIC_FIELDS:
            for item in value if isinstance(value, list) else [value]:
                assert isinstance(item, (int, float)) and not isinstance(item, bool), (key, value)


# --- every analysis subcommand's options ------------------------------------------------------

@st.composite
def ranges(draw, low, high):
    """``(text, (start, stop, count) or None)`` for START:STOP:COUNT options."""
    start, stop = draw(numbers(low, high)), draw(numbers(low, high))
    count = draw(st.sampled_from(["1", "2", "3"]) if draw(st.integers(0, 4)) else
                 st.sampled_from(["0", "-4", "x", "2.5", "10000000", "10000001", "9" * 30]))
    text = f"{start[0]}:{stop[0]}:{count}" if draw(st.integers(0, 9)) else draw(st.text(max_size=10))
    ok = start[1] is not None and stop[1] is not None and count.isdigit() and 1 <= int(count) <= 10**7
    return text, (start[1], stop[1], int(count)) if ok and text.count(":") == 2 else None


def option(name, strategy):
    """``[name, text]`` with the value meant, or nothing (the default) when the option is left out."""
    return st.one_of(st.just(([], "default")), strategy.map(lambda pair: ([name, pair[0]], pair[1])),
                     strategy.map(lambda pair: ([name, pair[0]], pair[1])))


ROTOR = st.sampled_from([[], ["--preset", "sanches2013"], ["--preset", "hammond1974"], [], ["--preset", "nope"]])
BLADES = st.sampled_from([[], [], [], ["--blades", "1"], ["--blades", "1,3-4"], ["--blades", "0"], ["--blades", "2-1"],
                          ["--blades", "5"], ["--blades", "x"], ["--blades", "all"], ["--blades", "-1"]])
TEXT = st.text(max_size=8).map(lambda text: (text, None))
INTEGER_TEXT = st.one_of(st.integers(-5, 300).map(lambda i: (str(i), i)), st.integers(1, 60).map(lambda i: (str(i), i)),
                         TEXT,
                         st.sampled_from([("1e3", None), ("9" * 40, 10**40 - 1), ("", None)]))


def assert_accepted_only_if_valid(argv, code, out, err, checks):
    """Every refusal is one line; a refusal for time (= accepted options) must satisfy ``checks``."""
    assert_one_line_error(code, out, err)
    event("accepted" if REFUSED_FOR_TIME in err else "refused")
    if REFUSED_FOR_TIME in err:
        for meant, valid in checks:
            if meant != "default":
                assert meant is not None and valid(meant), (argv, err)


def positive(value):
    return value is not None and value > 0


def deviations_ok(spec):
    return spec is not None and min(spec[0], spec[1]) >= -1.0


@CLI_FUZZ
@given(ROTOR, option("--omega", numbers(-1e3, 1e3)), option("--rtol", numbers(-1.0, 1.0)),
       st.lists(aging_options(), max_size=1))
def test_floquet_options(rotor, omega, rtol, agings):
    argv = ["floquet", *rotor, *omega[0], *rtol[0]]
    for text, _ in agings:
        argv += ["--aging", text]
    code, out, err = run(argv + ["--max-seconds", "1e-9"])
    assert_accepted_only_if_valid(argv, code, out, err, [
        (omega[1], positive), (rtol[1], lambda r: 0 < r < 1),
        *[(meant, lambda m: all(v is not None and v >= -1 for v in m)) for _, meant in agings]])


@CLI_FUZZ
@given(ROTOR, option("--omega", numbers(-1e3, 1e3)), option("--duration", numbers(-100, 100)),
       option("--transient", numbers(-100, 100)), option("--steps-per-rev", INTEGER_TEXT),
       option("--perturbation", numbers()), option("--exponents", INTEGER_TEXT),
       st.sampled_from([[], ["--damper", "linear"], ["--damper", "saturated", "--cl-ratio", "0.2"],
                        ["--damper", "saturated"], ["--cl-ratio", "0.5"], ["--damper", "x"],
                        ["--damper", "saturated", "--cl-ratio", "2"], ["--remove-damper", "2"],
                        ["--remove-damper", "0"], ["--method", "expm"], ["--method", "rk"],
                        ["--pair-tol", "-1"], ["--zero-tol", "nan"]]))
def test_lce_options(rotor, omega, duration, transient, steps, perturbation, exponents, extra):
    argv = ["lce", *rotor, *omega[0], *duration[0], *transient[0], *steps[0], *perturbation[0], *exponents[0], *extra]
    code, out, err = run(argv + ["--max-seconds", "1e-9"])
    assert_accepted_only_if_valid(argv, code, out, err, [
        (omega[1], positive), (duration[1], positive), (transient[1], lambda t: t >= 0),
        (steps[1], lambda s: 8 <= s <= 100000), (perturbation[1], math.isfinite),
        (exponents[1], lambda q: 1 <= q <= 12)])


@CLI_FUZZ
@given(ROTOR, option("--omega", numbers(-1e3, 1e3)), option("--nh", INTEGER_TEXT), option("--grid", INTEGER_TEXT),
       option("--search-limit", numbers(-5, 5)), BLADES,
       st.sampled_from([[], ["--uncertain", "damping"], ["--uncertain", "both"], ["--uncertain", "mass"],
                        ["--method", "zoh"], ["--method", "euler"]]))
def test_mu_options(rotor, omega, nh, grid, search_limit, blades, extra):
    argv = ["mu", *rotor, *omega[0], *nh[0], *grid[0], *search_limit[0], *blades, *extra]
    code, out, err = run(argv + ["--max-seconds", "1e-9"])
    assert_accepted_only_if_valid(argv, code, out, err, [
        (omega[1], positive), (nh[1], lambda n: n >= 1), (grid[1], lambda g: g >= 3), (search_limit[1], positive)])


@CLI_FUZZ
@given(ROTOR, ranges(1, 200), ranges(-3, 3), option("--nh", INTEGER_TEXT), BLADES,
       st.sampled_from([[], [], ["--uncertain", "damping"], ["--uncertain", "mass"], ["--csv", "/nonexistent/x.csv"]]))
def test_map_options(rotor, omegas, deltas, nh, blades, extra):
    argv = ["map", *rotor, "--omega-range", omegas[0], "--delta-range", deltas[0], *nh[0], *blades, *extra,
            "-o", "fuzz_map.png"]
    code, out, err = run(argv + ["--max-seconds", "1e-9"])
    assert_accepted_only_if_valid(argv, code, out, err, [
        (omegas[1], lambda spec: spec is not None and min(spec[0], spec[1]) > 0), (deltas[1], deviations_ok),
        (nh[1], lambda n: n >= 1)])


@CLI_FUZZ
@given(ROTOR, option("--omega", numbers(-1e3, 1e3)), option("--delta-range", ranges(-3, 3)),
       option("--reference-nh", INTEGER_TEXT), BLADES,
       st.sampled_from([[], ["--nh", "10,30"], ["--nh", "0"], ["--nh", "x"], ["--methods", "zoh"],
                        ["--methods", "euler"], ["--uncertain", "damping"], ["--uncertain", "mass"]]))
def test_lift_check_options(rotor, omega, deltas, reference_nh, blades, extra):
    argv = ["lift-check", *rotor, *omega[0], *deltas[0], *reference_nh[0], *blades, *extra]
    code, out, err = run(argv + ["--max-seconds", "1e-9"])
    assert_accepted_only_if_valid(argv, code, out, err, [
        (omega[1], positive), (deltas[1], deviations_ok), (reference_nh[1], lambda n: n >= 1)])


MONITOR_OPTIONS = ["--window-s", "--id-window-s", "--margin-period-s", "--n-h", "--nh", "--lce-rate-hz",
                   "--method", "--zero-tol", "--hardware-id", "--damper", "--cl-ratio", "--preset", "--force-rotor"]


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(MONITOR_OPTIONS), numbers(-1e3, 1e3) | TEXT), max_size=4))
def test_analyze_bag_options(options):
    argv = ["analyze-bag", "/nonexistent/bag"]
    for name, (text, _) in options:
        argv += [name] if name == "--force-rotor" else [name, text]
    assert_one_line_error(*run(argv))


@FUZZ
@given(st.lists(st.text(max_size=12), max_size=6))
def test_any_argv_is_handled(argv):
    code, out, err = run(argv + ["--max-seconds", "1e-9"])
    if code != 0:
        assert_one_line_error(code, out, err)


@pytest.mark.parametrize("argv", [["--v"], ["--version"], ["--h"], ["--help"], ["mu", "--help"]])
def test_help_and_version_return_zero_from_main(argv):
    """What the fuzzing found: ``--v`` (argparse's abbreviation of ``--version``) raised SystemExit
    out of ``main`` instead of returning its exit code."""
    code, out, err = run(argv)
    assert code == 0 and out and err == "", (code, out, err)
