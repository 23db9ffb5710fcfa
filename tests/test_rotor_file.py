"""Rotor description files (``--rotor FILE``, the nodes' ``preset`` parameter): every invalid file is
one RotorDescriptionError line naming the file and the field, and a huge file is refused before
it is parsed."""
import pytest
import yaml

from grstab import presets
from grstab.cli import main
from grstab.model import RotorDescriptionError
from grstab.presets import MAX_DESCRIPTION_BYTES, load_rotor


def write(tmp_path, text, name="rotor.yaml"):
    path = tmp_path / name
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return path


def error_of(path) -> str:
    with pytest.raises(RotorDescriptionError) as info:
        load_rotor(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"rotor file {path}: ")
    return message


@pytest.mark.parametrize("text, fragment", [
    ("- 1\n- 2\n", "expected a mapping of field names to values, got [1, 2]"),
    ("5\n", "expected a mapping of field names to values, got 5"),
    ("just words\n", "expected a mapping"),
    ("preset: sanches2013\nhub_mass: abc\n", "hub_mass: expected a number or a list of numbers, got 'abc'"),
    ("preset: sanches2013\nhinge_offset: true\n", "hinge_offset: expected a number, got True"),
    ("preset: sanches2013\nhub_mass: [3000, yes]\n", "hub_mass[1]: expected a number, got True"),
    ("preset: sanches2013\nomega_nominal: 2020-01-01\n", "omega_nominal: expected a number"),
    ("preset: sanches2013\nlag_stiffness: [[1, 2], [3, 4]]\n", "lag_stiffness[0]: expected a number, got [1, 2]"),
    ("preset: sanches2013\nname: [1]\n", "name: expected a string"),
    ("preset: 7\n", "preset: expected a string, got 7"),
    ("preset: nope\n", "preset: unknown preset 'nope'"),
    ("preset: sanches2013\nhub_mass: [1, \n", "not valid YAML: "),
    ("preset: sanches2013\nhub_mass: " + "9" * 5000 + "\n", "not valid YAML: "),
    ("preset: sanches2013\nhub_mass: .nan\n", "hub_mass: must be finite and positive"),
    ("preset: sanches2013\ndamper: {law: saturated, cl_ratio: x}\n", "damper.cl_ratio: expected a number, got 'x'"),
    ("preset: sanches2013\ndamper: {law: saturated, cl_ratio: 0.5, colour: red}\n", "damper.colour: unknown key"),
    ("preset: sanches2013\ndamper: linear\n", "damper: expected a mapping with 'law'"),
    ("preset: sanches2013\ndamper_law: wobbly\n", "damper_law: 'wobbly' is not one of"),
    ("preset: sanches2013\n? [1, 2]\n: 3\n", "not valid YAML: "),
    ("preset: sanches2013\n\"two\\nlines\": 3\n", "'two\\nlines': unknown field"),
    ("!!python/object:os.system ls\n", "not valid YAML: could not determine a constructor"),
    ("[" * 5000, "not valid YAML: "),
    ("name: x\nstatic_moment: 80\n", "inertia, lag_stiffness, lag_damping, hinge_offset, hub_mass, hub_damping, "
                                    "hub_stiffness, omega_nominal: missing"),
    ("", "static_moment, inertia"),
])
def test_invalid_file_is_one_line_naming_file_and_field(tmp_path, text, fragment):
    assert fragment in error_of(write(tmp_path, text))


def test_aliases_cannot_blow_up_a_per_blade_field(tmp_path):
    # a "billion laughs" structure: nested aliases that a naive conversion would expand 9^3-fold
    level = "[1, 2]"
    for name in "abc":
        level = f"[&{name} {level}" + f", *{name}" * 8 + "]"
    message = error_of(write(tmp_path, f"preset: sanches2013\nlag_stiffness: {level}\n"))
    assert "lag_stiffness[0]: expected a number, got [[[1, 2]" in message


def test_binary_file_is_refused(tmp_path):
    assert "not UTF-8 text" in error_of(write(tmp_path, b"\xff\xfe\x00\x01"))


def test_oversized_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = write(tmp_path, "preset: sanches2013\nname: '" + "x" * MAX_DESCRIPTION_BYTES + "'\n")

    def no_parse(*args, **kwargs):
        raise AssertionError("the oversized file was parsed")

    monkeypatch.setattr(presets.yaml, "load", no_parse)
    message = error_of(path)
    assert f"{path.stat().st_size} bytes" in message and "64 KiB" in message


def test_file_at_the_bound_is_read(tmp_path):
    head = "preset: sanches2013\nname: small\n# "
    path = write(tmp_path, head + "x" * (MAX_DESCRIPTION_BYTES - len(head) - 1) + "\n")
    assert path.stat().st_size == MAX_DESCRIPTION_BYTES
    assert load_rotor(path).name == "small"


def test_valid_files_still_load(tmp_path):
    r = load_rotor(write(tmp_path, "preset: sanches2013\nhinge_offset: 1\nhub_mass: 4000\ndamper_law: linear\n",
                         name="mine.yaml"))
    assert r.name == "mine" and r.hinge_offset == 1.0 and list(r.hub_mass) == [4000.0, 4000.0]
    assert r.damper_law == ("linear",) * 4
    full = presets.sanches2013()
    fields = {name: getattr(full, name).tolist() for name in
              ("static_moment", "inertia", "lag_stiffness", "lag_damping", "hub_mass", "hub_damping", "hub_stiffness")}
    fields.update(hinge_offset=full.hinge_offset, omega_nominal=full.omega_nominal)
    r = load_rotor(write(tmp_path, yaml.safe_dump(fields), name="copy.yaml"))
    assert r.name == "copy" and r.lag_stiffness.tolist() == full.lag_stiffness.tolist()


def test_missing_path_is_one_line(tmp_path):
    with pytest.raises(RotorDescriptionError, match="neither a preset .* nor a YAML file"):
        load_rotor(tmp_path / "absent.yaml")
    with pytest.raises(RotorDescriptionError, match="neither a preset"):
        load_rotor(tmp_path)  # a directory


@pytest.mark.parametrize("command", [["floquet"], ["mu"], ["lce"], ["lift-check"],
                                     ["map", "--omega-range", "30:31:2", "--delta-range", "0:0.1:2", "-o", "x.png"]])
def test_every_command_reports_the_file_and_field_in_one_line(tmp_path, capsys, command):
    path = write(tmp_path, "preset: sanches2013\nhub_mass: abc\n")
    assert main([*command, "--rotor", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == f"grstab: rotor file {path}: hub_mass: expected a number or a list of numbers, got 'abc'\n"
