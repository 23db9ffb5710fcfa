"""Aging profiles: values over time, the compact string grammar, and clear errors."""
import numpy as np
import pytest

from grstab.aging import (AgingProfileError, Constant, Drift, Step, blade_deviations, parse_blade_profiles,
                          parse_profile)


def test_constant_drift_step_values_are_vectorised():
    t = np.array([[0.0, 5.0], [10.0, 40.0]])
    assert np.array_equal(Constant(0.05).value(t), np.full((2, 2), 0.05))
    assert np.allclose(Drift(rate=0.001, start=10.0).value(t), [[0.0, 0.0], [0.0, 0.03]])
    assert np.array_equal(Step(time=30.0, deviation=-1.0).value(t), [[0.0, 0.0], [0.0, -1.0]])
    assert Step(time=30.0, deviation=-1.0).value(30.0) == -1.0  # the step is on at its time
    assert np.shape(Drift(rate=0.1).value(3.0)) == ()


def test_negative_drift_stops_at_lost():
    d = Drift(rate=-0.1, start=2.0, initial=0.2)
    assert d.value(2.0) == pytest.approx(0.2)
    assert d.value(8.0) == pytest.approx(-0.4)
    assert d.value(100.0) == -1.0


@pytest.mark.parametrize("text, expected", [
    ("0.05", Constant(0.05)),
    ("const:-0.2", Constant(-0.2)),
    (" drift: start = 10 , rate=0.001 ", Drift(rate=0.001, start=10.0)),
    ("drift:rate=-1e-3", Drift(rate=-1e-3)),
    ("drift:rate=0.01,from=0.1,start=5", Drift(rate=0.01, start=5.0, initial=0.1)),
    ("step:t=30,value=-1", Step(time=30.0, deviation=-1.0)),
    ("STEP:value=0.1,t=2,from=-0.05", Step(time=2.0, deviation=0.1, initial=-0.05)),
])
def test_parse(text, expected):
    assert parse_profile(text) == expected


@pytest.mark.parametrize("text, match", [
    ("ramp:rate=1", "unknown kind 'ramp'"),
    ("drift:start=3", "missing rate"),
    ("step:t=3", "missing value"),
    ("step:t=3,value=abc", "'abc' is not a number"),
    ("step:t=3,value=-2", ">= -1"),
    ("const:-1.5", ">= -1"),
    ("drift:rate=0.1,rate=0.2", "given twice"),
    ("drift:rate", "key=number"),
    ("drift:speed=1", "key=number"),
    ("const:nan", "finite"),
    ("", "not a number"),
])
def test_parse_errors(text, match):
    with pytest.raises(AgingProfileError, match=match):
        parse_profile(text)


def test_blade_profiles_one_for_all_or_one_each():
    assert parse_blade_profiles(["const:0.1"], 4) == (Constant(0.1),) * 4
    profiles = parse_blade_profiles(["0", "0", "0", "step:t=1,value=-1"], 4)
    dev = blade_deviations(profiles, np.array([0.0, 2.0]))
    assert dev.shape == (2, 4)
    assert np.array_equal(dev, [[0, 0, 0, 0], [0, 0, 0, -1]])
    with pytest.raises(AgingProfileError, match="damping_aging: expected 1 or 4 profiles"):
        parse_blade_profiles(["0", "0"], 4, name="damping_aging")
    with pytest.raises(AgingProfileError, match="stiffness_aging: aging profile 'x'"):
        parse_blade_profiles(["x"], 4, name="stiffness_aging")
