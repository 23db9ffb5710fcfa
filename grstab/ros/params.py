"""Node parameters from :class:`grstab.pipeline.ParameterSpec` tables: the descriptors, the
declaration with one-line errors, and the ``--help`` text.

A node's parameters are one table (a tuple of ``ParameterSpec``): the monitor's is
``gr_monitor.monitor_node.PARAMETERS`` (its own and every :data:`grstab.pipeline.PARAMETERS`
entry), the simulator's ``gr_sim.sim_node.PARAMETERS``, and so on. Everything the node declares,
the docs' tables (``tools/param_table.py``), ``--help`` and the launch-file checks read that
table, so they cannot disagree.

Conventions of a spec here: ``default`` gives the type (bool, int, float, str, a list of str; or
a list of floats; or a :class:`rclpy.parameter.Parameter.Type` for a parameter declared without a value); ``low`` /
``high`` are the range of a number (enforced by rclpy through the descriptor); ``choices`` the
allowed strings (checked here after the declaration); ``read_only`` parameters are fixed after
start, the others can change at run time (``ros2 param set``).

Overrides (``-p`` or a params file) of a name the node does not declare are never passed over in
silence: :func:`declare` warns about each (with the closest declared name), or refuses to start
when the node's table has :data:`STRICT_PARAMETERS` and it is true (the monitor). What a node runs
on is visible: :func:`effective_line` (logged at start by :mod:`grstab.ros.node_main`) and
:func:`configuration` (what the monitor publishes on ``gr/monitor/config``).
"""
from __future__ import annotations

import difflib
import importlib.metadata
import json
import math
import re
from collections.abc import Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.node import Node
from rclpy.parameter import Parameter

STRICT_PARAMETERS = "strict_parameters"
"""A node whose table has this bool parameter refuses to start on an unknown override while it is
true (the monitor: a misspelt name would run a safety function on the default); the others warn."""
ROS_PARAMETER_PREFIXES = ("qos_overrides.",)
"""Overrides of names ROS reserves (``qos_overrides.<topic>.<publisher|subscription>.<policy>``:
what rclpy reads for entities created with QoS overriding options), not checked as unknown. The
names rclpy declares on every node (``use_sim_time``, ``start_type_description_service``) are
declared, so known."""
ROS_DEFAULTS = {"use_sim_time": False}
"""The parameter of rclpy's own that is part of a node's effective configuration, with its default."""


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
    if isinstance(default, (list, tuple)) and all(isinstance(v, float) for v in default):
        return Parameter.Type.DOUBLE_ARRAY
    raise TypeError(f"{spec.name}: unsupported parameter default {default!r}")


TYPE_WORDS = {Parameter.Type.BOOL: "bool", Parameter.Type.INTEGER: "int", Parameter.Type.DOUBLE: "double",
              Parameter.Type.STRING: "string", Parameter.Type.STRING_ARRAY: "string[]",
              Parameter.Type.DOUBLE_ARRAY: "double[]"}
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
    words = {Parameter.Type.BOOL: "true or false", Parameter.Type.STRING_ARRAY: "a list of strings, e.g. \"['a','b']\"",
             Parameter.Type.DOUBLE_ARRAY: "a list of doubles, e.g. \"[1.0, 2.5]\""}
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


def _default(spec):
    """The default value of ``spec`` as rclpy holds it (a list for a tuple; None: declared without one)."""
    if isinstance(spec.default, Parameter.Type):
        return None
    return list(spec.default) if isinstance(spec.default, tuple) else spec.default


def _value(node, name: str):
    """The value of the declared parameter ``name`` (None when declared without one, or given ``[]``)."""
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None


def declare(node, specs: Iterable) -> dict:
    """Declare every parameter of ``specs`` on ``node`` (overrides from the command line or a
    params file apply), then check the overrides for names it does not declare
    (:func:`check_overrides`); returns name -> value (None for an unset typed-only parameter).

    A value of the wrong type or outside its range, or a string not among the choices, raises
    :class:`StartupError` with one line naming the parameter, what it must be and what it got.
    """
    values = {}
    for spec in specs:
        kind = parameter_type(spec)
        default = kind if isinstance(spec.default, Parameter.Type) else _default(spec)
        try:
            node.declare_parameter(spec.name, default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got {_given(exc)}") from None
        value = _value(node, spec.name)
        if value is None and not isinstance(spec.default, Parameter.Type):
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got an empty value")
        if kind == Parameter.Type.DOUBLE and value is not None and not math.isfinite(value) or (
                kind == Parameter.Type.DOUBLE_ARRAY and value is not None and not all(map(math.isfinite, value))):
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise StartupError(f"{spec.name}: must be {_expected(spec)}, got {value!r}")
        values[spec.name] = value
    check_overrides(node, bool(values.get(STRICT_PARAMETERS, False)))
    return values


def override_names(node) -> list[str] | None:
    """The names of the parameter overrides ``node`` was given (``-p``, ``--params-file``: the
    entries rcl matches to its name and namespace, wildcards included, nested maps flattened to
    ``a.b``), or None when they cannot be listed (an override is an empty list ``[]``: no type).

    rclpy (Jazzy) has no public getter of a node's overrides, so a second node of the same name
    and namespace declares every one of them (``automatically_declare_parameters_from_overrides``),
    lists them and is destroyed at once; it has no rosout and no parameter services (its
    declarations go out on ``/parameter_events`` as any node's do)."""
    try:
        probe = Node(node.get_name(), namespace=node.get_namespace(), context=node.context,
                     start_parameter_services=False, enable_rosout=False,
                     automatically_declare_parameters_from_overrides=True)
    except ValueError:  # rclpy: "Cannot declare a statically typed parameter ... of type PARAMETER_NOT_SET"
        return None
    try:
        return list(probe.list_parameters([], 0).names)
    finally:
        probe.destroy_node()


def did_you_mean(name: str, names: Iterable[str]) -> str:
    """`` (did you mean NAME?)`` with the closest of ``names`` (difflib), or '' when none is close."""
    match = difflib.get_close_matches(name, list(names), n=1)
    return f" (did you mean {match[0]}?)" if match else ""


def check_overrides(node, strict: bool) -> None:
    """Report every override of a name ``node`` does not declare (:func:`override_names`; names
    under :data:`ROS_PARAMETER_PREFIXES` excepted): with ``strict`` a :class:`StartupError` (one
    line, every such name with the closest declared one), else one warning per name."""
    declared = list(node.list_parameters([], 0).names)
    overrides = override_names(node)
    if overrides is None:
        problems = [("an override is an empty list ([]), which rclpy cannot list untyped",
                     "the overrides are not checked for unknown names")]
    else:
        problems = [(f"unknown parameter {name}{did_you_mean(name, declared)}", "ignored") for name in overrides
                    if name not in declared and not name.startswith(ROS_PARAMETER_PREFIXES)]
    fqn = node.get_fully_qualified_name()
    if problems and strict:
        raise StartupError(f"{'; '.join(problem for problem, _ in problems)}: {fqn} does not start on an override "
                           f"it cannot match to its parameters (see --help); fix it, or start anyway with "
                           f"-p {STRICT_PARAMETERS}:=false")
    for problem, outcome in problems:
        node.get_logger().warning(f"{problem}: {outcome} (the parameters of {fqn}: --help)")


def effective_parameters(node, specs: Iterable) -> dict:
    """name -> value of every parameter of ``specs`` (in order; None: unset), then :data:`ROS_DEFAULTS`' names."""
    return {name: _value(node, name) for name in [spec.name for spec in specs] + list(ROS_DEFAULTS)}


def non_default(specs: Iterable, values: dict) -> list[str]:
    """The names in ``values`` (:func:`effective_parameters`) whose value is not the default."""
    defaults = {**{spec.name: _default(spec) for spec in specs}, **ROS_DEFAULTS}
    return [name for name, value in values.items() if value != defaults[name]]


def effective_line(node, specs: Iterable) -> str:
    """One log line of the parameters ``node`` runs on that are not at their defaults (JSON values)."""
    specs = list(specs)
    values = effective_parameters(node, specs)
    changed = non_default(specs, values)
    if not changed:
        return "parameters: all at their defaults"
    return "parameters not at their defaults: " + ", ".join(f"{name}={json.dumps(values[name])}" for name in changed)


def configuration(node, specs: Iterable) -> dict:
    """What the node runs on, for ``gr/monitor/config`` (JSON): the suite's version, the node's
    fully qualified name and namespace, every parameter (:func:`effective_parameters`) and the
    names of those not at their defaults."""
    specs = list(specs)
    values = effective_parameters(node, specs)
    return {"suite_version": importlib.metadata.version("grstab"), "node": node.get_fully_qualified_name(),
            "namespace": node.get_namespace(), "parameters": values, "non_default": non_default(specs, values)}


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
        default = "unset" if isinstance(spec.default, Parameter.Type) else repr(_default(spec))
        if kind == Parameter.Type.BOOL:
            default = str(spec.default).lower()
        valid = valid_values(spec)
        facts = ", ".join(x for x in (TYPE_WORDS[kind], f"default {default}", valid,
                                      "read-only" if spec.read_only else "live") if x)
        lines.append(f"  {spec.name} ({facts})")
        lines.append(f"      {description(spec)}")
    return "\n".join(lines) + "\n"
