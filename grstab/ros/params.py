"""Node parameters from :class:`grstab.pipeline.ParameterSpec` tables: the descriptors, the
declaration with one-line errors, and the ``--help`` text.

A node's parameters are one table (a tuple of ``ParameterSpec``): the monitor's is
``gr_monitor.monitor_node.PARAMETERS`` (its own and every :data:`grstab.pipeline.PARAMETERS`
entry), the simulator's ``gr_sim.sim_node.PARAMETERS``, and so on. Everything the node declares,
the docs' tables (``tools/param_table.py``), ``--help`` and the launch-file checks read that
table, so they cannot disagree.

Conventions of a spec here: ``default`` gives the type (bool, int, float, str, a list of str; or
a :class:`rclpy.parameter.Parameter.Type` for a parameter declared without a value); ``low`` /
``high`` are the range of a number (enforced by rclpy through the descriptor); ``choices`` the
allowed strings (checked here after the declaration); ``read_only`` parameters are fixed after
start, the others can change at run time (``ros2 param set``).
"""
from __future__ import annotations

import math
import re
from collections.abc import Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.parameter import Parameter


class StartupError(ValueError):
    """A start-up parameter (or what it names) is not valid; the message is one line."""


def parameter_type(spec) -> Parameter.Type:
    """The ROS parameter type of ``spec`` (from its default)."""
    default = spec.default
    if isinstance(default, Parameter.Type):
        return default
    if isinstance(default, bool):
        return Parameter.Type.BOOL
    if isinstance(default, int):
        return Parameter.Type.INTEGER
    if isinstance(default, float):
        return Parameter.Type.DOUBLE
    if isinstance(default, str):
        return Parameter.Type.STRING
    if isinstance(default, (list, tuple)) and all(isinstance(v, str) for v in default):
        return Parameter.Type.STRING_ARRAY
    raise TypeError(f"{spec.name}: unsupported parameter default {default!r}")


TYPE_WORDS = {Parameter.Type.BOOL: "bool", Parameter.Type.INTEGER: "int", Parameter.Type.DOUBLE: "double",
              Parameter.Type.STRING: "string", Parameter.Type.STRING_ARRAY: "string[]"}
"""How the docs, ``--help`` and the errors name each type."""


def _bound(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def valid_values(spec) -> str:
    """The valid values of ``spec`` in words: ``[1, 100000]``, ``one of: cn, expm``, or ''."""
    if spec.choices:
        return "one of: " + ", ".join(c if c else "''" for c in spec.choices)
    if parameter_type(spec) in (Parameter.Type.INTEGER, Parameter.Type.DOUBLE) and spec.low is not None:
        return f"[{_bound(spec.low)}, {_bound(spec.high)}]"
    return ""


def description(spec) -> str:
    """The descriptor's description: the spec's, with the unit in brackets unless dimensionless."""
    unit = "" if spec.unit in ("-", "") else f" [{spec.unit}]"
    return spec.description + unit


def descriptor(spec) -> ParameterDescriptor:
    """The ROS descriptor of ``spec``: type, description, range (int/double) or allowed strings
    (``additional_constraints``), read-only."""
    kind = parameter_type(spec)
    d = ParameterDescriptor(name=spec.name, type=kind.value, description=description(spec),
                            read_only=bool(spec.read_only))
    if spec.choices:
        d.additional_constraints = valid_values(spec)
    elif kind == Parameter.Type.INTEGER and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    elif kind == Parameter.Type.DOUBLE and spec.low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return d


def _expected(spec) -> str:
    kind = parameter_type(spec)
    valid = valid_values(spec)
    unit = "" if spec.unit in ("-", "") or not valid.startswith("[") else f" {spec.unit}"
    words = {Parameter.Type.BOOL: "true or false", Parameter.Type.STRING_ARRAY: "a list of strings, e.g. \"['a','b']\""}
    if kind in words:
        return words[kind]
    article = "an" if TYPE_WORDS[kind][0] in "aeiou" else "a"
    return f"{article} {TYPE_WORDS[kind]}" + (f" in {valid}{unit}" if valid.startswith("[") else f", {valid}" if valid else "")


_GIVEN = (re.compile(r"Trying to set parameter '[^']*' to '(.*)' of type '(\w+)'", re.S),
          re.compile(r"Invalid parameter value \((.*)\) for parameter", re.S))


def _given(exc: Exception) -> str:
    """The rejected value as rclpy's exception message quotes it (its type when it is not the expected one)."""
    text = str(exc)
    match = _GIVEN[0].search(text)
    if match:
        value, kind = match.groups()
        kind_word = {"NOT_SET": "nothing", "STRING": "a string", "INTEGER": "an integer", "DOUBLE": "a double",
                     "BOOL": "a bool", "BYTE_ARRAY": "an empty or byte list"}.get(kind, kind.lower().replace("_", " "))
        return f"{value!r} ({kind_word})"
    match = _GIVEN[1].search(text)
    return match.group(1) if match else "a value rclpy refused"


def declare(node, specs: Iterable) -> dict:
    """Declare every parameter of ``specs`` on ``node`` (overrides from the command line or a
    params file apply); returns name -> value (None for an unset typed-only parameter).

    A value of the wrong type or outside its range, or a string not among the choices, raises
    :class:`StartupError` with one line naming the parameter, what it must be and what it got.
    """
    values = {}
    for spec in specs:
        kind = parameter_type(spec)
        default = kind if isinstance(spec.default, Parameter.Type) else (
            list(spec.default) if isinstance(spec.default, tuple) else spec.default)
        try:
            node.declare_parameter(spec.name, default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got {_given(exc)}") from None
        try:
            value = node.get_parameter(spec.name).value
        except ParameterUninitializedException:  # declared without a value, or -p name:=[] (no type)
            value = None
        if value is None and not isinstance(spec.default, Parameter.Type):
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got an empty value")
        if kind == Parameter.Type.DOUBLE and value is not None and not math.isfinite(value):
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got {value!r}")
        values[spec.name] = value
    return values


def help_text(executable: str, node_name: str, specs: Iterable, summary: str = "") -> str:
    """What ``<executable> --help`` prints: usage and every parameter with type, default, valid
    values, whether it can change at run time, and its description."""
    lines = [f"usage: {executable} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] [-r FROM:=TO ...]]",
             ""]
    if summary:
        lines += [summary, ""]
    lines += [f"Parameters of node {node_name} (set with -p NAME:=VALUE or a params file; 'live' ones also "
              "while it runs, with ros2 param set):"]
    for spec in specs:
        kind = parameter_type(spec)
        default = "unset" if isinstance(spec.default, Parameter.Type) else repr(
            list(spec.default) if isinstance(spec.default, tuple) else spec.default)
        if kind == Parameter.Type.BOOL:
            default = str(spec.default).lower()
        valid = valid_values(spec)
        facts = ", ".join(x for x in (TYPE_WORDS[kind], f"default {default}", valid,
                                      "read-only" if spec.read_only else "live") if x)
        lines.append(f"  {spec.name} ({facts})")
        lines.append(f"      {description(spec)}")
    return "\n".join(lines) + "\n"
