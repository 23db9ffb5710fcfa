"""Numbers in the suite's YAML (grstab.yaml12) as YAML 1.2 and ROS 2 params files spell them.

The reference for what a params file means is the real rcl_yaml_param_parser of this ROS install
(its public C API, ``rcl_parse_yaml_value``, through ctypes: no node, no DDS): every number the
suite reads is the number rcl reads, or a string the field that wanted a number refuses.
"""
import ast
import ctypes
import json
import math
import pathlib
import textwrap

import pytest
from ament_index_python.packages import get_package_prefix
from hypothesis import given, settings
from hypothesis import strategies as st

from grstab import presets, yaml12
from grstab.cli import main
from grstab.model import RotorDescriptionError
from grstab.presets import load_rotor
from grstab.systems import load_system

ROOT = pathlib.Path(__file__).resolve().parents[1]


class _Allocator(ctypes.Structure):
    _fields_ = [(name, ctypes.c_void_p) for name in ("allocate", "deallocate", "reallocate", "zero_allocate", "state")]


class _Variant(ctypes.Structure):  # rcl_variant_t (rcl_yaml_param_parser/types.h)
    _fields_ = [("bool_value", ctypes.POINTER(ctypes.c_bool)), ("integer_value", ctypes.POINTER(ctypes.c_int64)),
                ("double_value", ctypes.POINTER(ctypes.c_double)), ("string_value", ctypes.c_char_p)] + \
               [(name, ctypes.c_void_p) for name in ("byte_array", "bool_array", "integer_array", "double_array",
                                                     "string_array")]


def _library(package: str, name: str) -> ctypes.CDLL:
    return ctypes.CDLL(str(pathlib.Path(get_package_prefix(package)) / "lib" / f"lib{name}.so"))


class RclYaml:
    """A scalar as rcl_yaml_param_parser reads it in a params file: bool, int, float or str."""

    def __init__(self):
        self.rcutils = _library("rcutils", "rcutils")
        self.rcutils.rcutils_get_default_allocator.restype = _Allocator
        lib = self.lib = _library("rcl_yaml_param_parser", "rcl_yaml_param_parser")
        lib.rcl_yaml_node_struct_init.argtypes, lib.rcl_yaml_node_struct_init.restype = [_Allocator], ctypes.c_void_p
        lib.rcl_parse_yaml_value.argtypes = [ctypes.c_char_p] * 3 + [ctypes.c_void_p]
        lib.rcl_parse_yaml_value.restype = ctypes.c_bool
        lib.rcl_yaml_node_struct_get.argtypes = [ctypes.c_char_p] * 2 + [ctypes.c_void_p]
        lib.rcl_yaml_node_struct_get.restype = ctypes.POINTER(_Variant)
        lib.rcl_yaml_node_struct_fini.argtypes = [ctypes.c_void_p]

    def value(self, text: str):
        params = self.lib.rcl_yaml_node_struct_init(self.rcutils.rcutils_get_default_allocator())
        try:
            assert self.lib.rcl_parse_yaml_value(b"node", b"p", text.encode(), params), text
            value = self.lib.rcl_yaml_node_struct_get(b"node", b"p", params).contents
            for field in ("bool_value", "integer_value", "double_value"):
                if getattr(value, field):
                    return getattr(value, field)[0]
            return value.string_value.decode()
        finally:
            self.lib.rcl_yaml_node_struct_fini(params)


@pytest.fixture(scope="module")
def rcl():
    return RclYaml()


# spelling -> the number it is, here and in a ROS 2 params file
NUMBERS = [
    ("4.0e4", 40000.0), ("4e4", 40000.0), ("4.07e4", 40700.0), ("1.07e6", 1.07e6), ("1E6", 1e6),
    ("1e+4", 1e4), ("-1e-3", -0.001), ("+1.5", 1.5), (".5", 0.5), ("-.5", -0.5), ("+.5", 0.5), ("1.", 1.0),
    ("0.5e-3", 5e-4), ("00.5", 0.5), ("40000.0", 40000.0), (".inf", math.inf), ("+.INF", math.inf),
    ("-.Inf", -math.inf), (".nan", math.nan), (".NaN", math.nan),
    ("10", 10), ("0", 0), ("-7", -7), ("+5", 5), ("0x1F", 31),
]
# what stays a string (a number field refuses it, naming it)
STRINGS = [
    "'4e4'", '"1.5"', "1e", "e4", "1e4.5", ".", "1.2.3", "v1.2", "1_000", "1:30",
    # YAML 1.2 and rcl disagree: 10 or octal 8, octal 15 or text, text or a number to rcl
    "010", "0o17", "09", "-0x1F", "inf", "nan", "0x1p3",
]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("text, value", NUMBERS)
def test_each_spelling_is_its_number_as_in_a_ros_params_file(rcl, text, value):
    loaded = yaml12.load(f"v: {text}\n")["v"]
    assert _same(loaded, value), (text, loaded)
    assert _same(rcl.value(text), value), f"rcl reads {text!r} as {rcl.value(text)!r}"
    assert _same(yaml12.load(f"[{text}, {{k: {text}}}]")[1]["k"], value)  # in flow collections too


@pytest.mark.parametrize("text", STRINGS)
def test_what_stays_a_string(rcl, text):
    loaded = yaml12.load(f"v: {text}\n")["v"]
    assert isinstance(loaded, str) and loaded == text.strip("'\"")
    # rcl reads it as a string too, or as a number YAML 1.2 would not give (refused here, not guessed)
    other = rcl.value(text)
    assert isinstance(other, str) or text in ("010", "09", "-0x1F", "inf", "nan", "0x1p3"), (text, other)


@pytest.mark.parametrize("text, value", [("1e400", math.inf), ("5e-324", 5e-324)])
def test_beyond_the_normal_doubles_rcl_reads_text(rcl, text, value):
    # strtod's ERANGE (overflow, subnormal): rcl keeps the text; a rotor refuses inf, a subnormal is no rotor's
    assert yaml12.load(f"v: {text}")["v"] == value and rcl.value(text) == text


def test_booleans_and_null_are_as_before():
    assert yaml12.load("[true, yes, off, null, ~, 2020-01-01]")[:5] == [True, True, False, None, None]


EDGE_FLOATS = [0.1, -0.0, 1e-300, 2.2250738585072014e-308, 1.7976931348623157e308, 1e16, 123456789.123, 4e4, -1e-3, math.inf]


@pytest.mark.parametrize("value", EDGE_FLOATS)
def test_a_written_float_reads_back_the_same_here_and_in_rcl(rcl, value):
    text = yaml12.dump({"v": value})
    assert _same(yaml12.load(text)["v"], value)
    assert _same(rcl.value(text.split(":", 1)[1].strip()), value)


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=False))
def test_every_float_round_trips(value):
    assert _same(yaml12.load(yaml12.dump([value]))[0], value)


@pytest.mark.parametrize("text", [text.strip("'\"") for text in STRINGS] + [text for text, _ in NUMBERS]
                         + ["yes", "null", "1.5", "y", "N"])
def test_a_written_string_stays_a_string(rcl, text):
    written = yaml12.dump({"v": text})
    assert yaml12.load(written) == {"v": text}
    assert rcl.value(written.split(":", 1)[1].strip()) == text  # quoted where any reader would take a number


def write(tmp_path, text, name="rotor.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def floquet_json(capsys, *rotor):
    assert main(["floquet", *rotor, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_rotor_file_end_to_end(tmp_path, capsys):
    written = floquet_json(capsys, "--rotor", str(write(tmp_path, "preset: sanches2013\nlag_stiffness: 4.0e4\n")))
    decimal = floquet_json(capsys, "--rotor", str(write(tmp_path, "preset: sanches2013\nlag_stiffness: 40000.0\n")))
    preset = floquet_json(capsys, "--preset", "sanches2013")  # lag stiffness 40716 N m/rad: not the file's
    assert written["multipliers"] == decimal["multipliers"] != preset["multipliers"]


@pytest.mark.parametrize("text, field, value", [
    ("lag_stiffness: 4e4", "lag_stiffness", [4e4] * 4),
    ("hub_damping: [5.71e3, 7.62E3]", "hub_damping", [5710.0, 7620.0]),
    ("hinge_offset: .2", "hinge_offset", 0.2),
    ("lag_damping: +4.32e+2", "lag_damping", [432.0] * 4),
])
def test_rotor_fields_take_every_spelling(tmp_path, text, field, value):
    rotor = load_rotor(write(tmp_path, f"preset: sanches2013\n{text}\n"))
    assert getattr(rotor, field) == value if isinstance(value, float) else getattr(rotor, field).tolist() == value


@pytest.mark.parametrize("text, hint", [
    ("lag_stiffness: '4e4'", True), ("hinge_offset: 010", True), ("hinge_offset: 1_000", True),
    ("hub_mass: [3000, inf]", True), ("lag_stiffness: 1e", False), ("lag_stiffness: e4", False),
])
def test_rotor_fields_refuse_what_stays_a_string(tmp_path, text, hint):
    with pytest.raises(RotorDescriptionError, match="expected a number") as info:
        load_rotor(write(tmp_path, f"preset: sanches2013\n{text}\n"))
    # a string that reads as a number to some reader says why it is text here
    assert ("YAML 1.2 and ROS 2 read differently, docs/cli.md#numbers" in str(info.value)) == hint


def test_the_presets_docstring_example_loads(tmp_path):
    example = textwrap.dedent(presets.__doc__.split("::\n", 1)[1].split("\n\n", 1)[0])
    rotor = load_rotor(write(tmp_path, example))
    assert rotor.name == "my_rotor" and rotor.lag_stiffness.tolist() == [40700.0, 40700.0, 40700.0, 35000.0]
    assert rotor.damper_law == ("saturated",) * 4


def test_system_file_takes_every_spelling(tmp_path):
    def system(a, period):
        return load_system(write(tmp_path, f"period: {period}\nA: {{const: {a}}}\n", name="s.yaml"))

    written, decimal = system("[[0, 1e0], [-1.2E0, -.1]]", "3.14e0"), system("[[0, 1.0], [-1.2, -0.1]]", "3.14")
    assert written.period == decimal.period == 3.14
    assert (written.state_matrix(0.3) == decimal.state_matrix(0.3)).all()


YAML_CALLS = {"load", "safe_load", "full_load", "unsafe_load", "load_all", "safe_load_all", "full_load_all",
              "dump", "safe_dump", "dump_all", "safe_dump_all"}


def direct_yaml_calls(paths) -> list[str]:
    """``yaml.<load or dump>(...)`` calls in the Python files under ``paths``, except grstab.yaml12's."""
    found = []
    for path in sorted(p for root in paths for p in pathlib.Path(root).rglob("*.py")):
        if path.resolve() == ROOT / "grstab" / "yaml12.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in YAML_CALLS \
                    and isinstance(node.func.value, ast.Name) and node.func.value.id == "yaml":
                found.append(f"{path}:{node.lineno}: yaml.{node.func.attr}")
    return found


def test_the_suite_reads_and_writes_yaml_only_through_yaml12():
    assert direct_yaml_calls([ROOT / d for d in ("grstab", "gr_sim", "gr_monitor", "tools", "bench")]) == []


def test_the_yaml_call_check_can_fail(tmp_path):
    (tmp_path / "reader.py").write_text("import yaml\n\ndata = yaml.safe_load(open('x.yaml'))\n")
    assert direct_yaml_calls([tmp_path]) == [f"{tmp_path / 'reader.py'}:3: yaml.safe_load"]
