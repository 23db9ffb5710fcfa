"""Presets and rotor descriptions: the documented values and clear errors for invalid input."""
import numpy as np
import pytest

from grstab.model import RotorDescriptionError
from grstab.presets import hammond1974, load_rotor, preset, rotor_from_dict, sanches2013


def test_sanches_derived_quantities():
    r = sanches2013()
    assert r.inertia[0] == pytest.approx(458.375)
    assert r.hub_mass[0] == pytest.approx(3030.5)
    assert r.lag_stiffness[0] == pytest.approx((3 * np.pi) ** 2 * 458.375)
    assert r.n_states == 12


def test_hammond_lag_frequency_per_rev():
    r = hammond1974()
    assert np.sqrt(r.hinge_offset * r.static_moment[0] / r.inertia[0]) == pytest.approx(0.285, abs=1e-3)


@pytest.mark.parametrize("field, value", [
    ("inertia", -1.0), ("static_moment", 0.0), ("hub_mass", [10.0, 10.0]), ("lag_damping", np.nan),
])
def test_invalid_description_names_the_field(field, value):
    with pytest.raises(RotorDescriptionError, match=field):
        rotor_from_dict({"preset": "sanches2013", field: value})


def test_zero_blades_rejected():
    with pytest.raises(RotorDescriptionError, match="static_moment"):
        rotor_from_dict({"preset": "sanches2013", "static_moment": [], "inertia": [], "lag_stiffness": [],
                         "lag_damping": []})


def test_yaml_overrides(tmp_path):
    path = tmp_path / "aged.yaml"
    path.write_text("preset: hammond1974\nomega_nominal: 25.0\ndamper: {law: saturated, cl_ratio: 0.5}\n")
    r = load_rotor(path)
    assert r.name == "aged" and r.omega_nominal == 25.0
    assert r.damper_law == ("saturated",) * 4
    assert r.lag_damping[0] == pytest.approx(0.5 * 4067.5)


def test_unknown_preset_and_field():
    with pytest.raises(RotorDescriptionError, match="unknown preset"):
        preset("nope")
    with pytest.raises(RotorDescriptionError, match="blade_colour"):
        rotor_from_dict({"preset": "sanches2013", "blade_colour": "red"})
