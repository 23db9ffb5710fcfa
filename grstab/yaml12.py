"""YAML as the suite reads and writes it: numbers as YAML 1.2 and ROS 2 params files spell them.

PyYAML implements YAML 1.1, where ``4.0e4``, ``4e4`` and ``1e-3`` are strings (its floats need a
dot and a signed exponent) and ``1_000``, ``1:30`` and ``010`` are the integers 1000, 90 and 8.
Engineers and ROS 2 params files write numbers the YAML 1.2 way, and rcl_yaml_param_parser (which
reads every ``--params-file``) takes a plain scalar as a double when C's ``strtod`` consumes all of
it. :func:`load` reads every YAML file of the suite (rotor descriptions, harmonic systems, bag
metadata, QoS profiles) with the YAML 1.2 core schema's numbers instead of YAML 1.1's:

- float: ``[-+]?(.D+ | D+.D* | D+)`` with an optional exponent ``[eE][-+]?D+``, written with a dot
  or an exponent (``4.0e4``, ``4e4``, ``1.07e6``, ``.5``, ``1.``, ``-1e-3``, ``+1.5``); ``.inf``,
  ``+.inf``, ``-.inf``, ``.nan`` (the three capitalisations of each);
- int: ``[-+]?(0 | [1-9]D*)`` and ``0x`` hexadecimal.

Every one of these means the same number to rcl_yaml_param_parser. Where YAML 1.2 and rcl disagree
the scalar stays a string, so a field that wants a number names it instead of guessing: a decimal
integer with a leading zero (``010``: 10 in YAML 1.2, octal 8 in rcl, which parses integers with
``strtoll(..., 0)``) and ``0o17`` (YAML 1.2 octal; a string to rcl). Strings also stay: quoted
scalars (``'4e4'``), ``1e``, ``e4``, ``1_000``, ``1:30``, ``1.2.3``, and ``inf``/``nan`` without
the dot (strtod reads those; YAML 1.2 does not). Beyond the normal doubles (``1e400``, ``5e-324``)
strtod reports a range error and rcl keeps the text; here they are inf and the subnormal (a rotor
refuses inf). Booleans, null and the rest are PyYAML's safe schema as before (rcl also reads ``y``
and ``n`` as booleans). libyaml parses when the PyYAML wheel has it (the same documents, ~10x faster).

:func:`dump` writes with PyYAML's safe representer; a string that YAML 1.1, YAML 1.2 or rcl would
read as something else is quoted, so what the suite writes (bag metadata, the installed params
files) reads back the same here, in PyYAML and in ROS 2 (a float is written as Python's shortest
round-trip ``repr``, which all of them read as the same float).
"""
from __future__ import annotations

import io
import re

import yaml

INT_TAG = "tag:yaml.org,2002:int"
FLOAT_TAG = "tag:yaml.org,2002:float"

INT = re.compile(r"^(?:[-+]?(?:0|[1-9][0-9]*)|0x[0-9a-fA-F]+)$")
"""YAML 1.2 core-schema integers without a leading zero (``010`` and ``0o17`` stay strings)."""

FLOAT = re.compile(r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+\.[0-9]*)(?:[eE][-+]?[0-9]+)?
                          |[-+]?[0-9]+[eE][-+]?[0-9]+
                          |[-+]?\.(?:inf|Inf|INF)
                          |\.(?:nan|NaN|NAN))$""", re.X)
"""YAML 1.2 core-schema floats (those without a dot or exponent are :data:`INT`)."""

ROS_NUMBER = re.compile(r"""^(?:[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?
                               |[-+]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][-+]?[0-9]+)?
                               |[-+]?(?i:inf|infinity|nan))$""", re.X)
"""What rcl_yaml_param_parser also reads as a number (``strtoll``/``strtod`` consume all of it:
``010``, ``09``, ``inf``, ``0x1p3``); it reads ``y`` and ``n`` as booleans too. :class:`Dumper`
quotes such strings."""
ROS_BOOL = re.compile(r"^[yYnN]$")

_NUMBER_START = list("-+.0123456789")


def _without_numbers(resolvers: dict) -> dict:
    """A copy of PyYAML's implicit-resolver table without its (YAML 1.1) int and float entries."""
    return {first: [(tag, regexp) for tag, regexp in entries if tag not in (INT_TAG, FLOAT_TAG)]
            for first, entries in resolvers.items()}


def _add_numbers(cls) -> None:
    cls.add_implicit_resolver(INT_TAG, INT, _NUMBER_START)
    cls.add_implicit_resolver(FLOAT_TAG, FLOAT, _NUMBER_START)


class Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """PyYAML's safe loader (libyaml's parser where available) with the YAML 1.2 numbers above."""

    yaml_implicit_resolvers = _without_numbers(yaml.SafeLoader.yaml_implicit_resolvers)


_add_numbers(Loader)


class Dumper(yaml.SafeDumper):
    """PyYAML's safe dumper quoting every string that YAML 1.1, the 1.2 numbers above or rcl read as
    another type (``'4e4'``, ``'010'``, ``'1_000'``, ``'inf'``, ``'y'``)."""

    yaml_implicit_resolvers = {first: list(entries) for first, entries in yaml.SafeDumper.yaml_implicit_resolvers.items()}


_add_numbers(Dumper)
Dumper.add_implicit_resolver(FLOAT_TAG, ROS_NUMBER, _NUMBER_START + list("iInN"))
Dumper.add_implicit_resolver("tag:yaml.org,2002:bool", ROS_BOOL, list("yYnN"))


def number_elsewhere(text: str) -> bool:
    """Whether YAML 1.1, the YAML 1.2 numbers or rcl read the plain scalar ``text`` as a number (what
    :class:`Dumper` quotes): for a hint when a field that wants a number gets such a string."""
    return Dumper(io.StringIO()).resolve(yaml.ScalarNode, text, (True, False)) in (INT_TAG, FLOAT_TAG)


def load(text: str | bytes):
    """The one document of ``text`` (``yaml.YAMLError`` when it is not valid YAML)."""
    return yaml.load(text, Loader=Loader)  # noqa: S506 - a safe loader


def dump(data, **options) -> str:
    """``data`` as YAML text (``options``: those of ``yaml.dump``, e.g. ``sort_keys=False``)."""
    return yaml.dump(data, Dumper=Dumper, **options)
