"""Argument helpers shared by the ``grstab`` subcommands.

Every analysis subcommand describes the rotor the same way::

    --preset sanches2013 | --rotor my_rotor.yaml     (exactly one; default: --preset sanches2013)
    --omega 31.4                                     (rad/s; default: the rotor's nominal speed)
    --aging dK=0,0,0,0.5,dC=0,0,0,-1                 (relative per-blade deviations, repeatable)
    --blades 1,3-4                                   (1-based on the command line, 0-based in code)
    --json                                           (machine-readable output on stdout)

Typical use in a subcommand module::

    def register(subparsers):
        p = subparsers.add_parser("floquet", help=...)
        add_rotor_arguments(p)
        add_json_argument(p)
        p.set_defaults(func=run)

    def run(args):
        rotor, omega = rotor_from_args(args)
        ...
        emit(args, payload, text)

Parsing errors raise :class:`grstab.cli.CliError` with a message naming the option, which
``grstab.cli.main`` prints as one line.
"""
from __future__ import annotations

import argparse
import json
import math
import re

import numpy as np

from ..model import Rotor
from ..presets import PRESETS, load_rotor, preset
from . import CliError

AGING_KEYS = {"dK": "stiffness_deviation", "dC": "damping_deviation"}


def add_rotor_arguments(parser: argparse.ArgumentParser, omega: bool = True, aging: bool = True) -> None:
    """Add ``--preset``/``--rotor`` (mutually exclusive), and optionally ``--omega`` and ``--aging``."""
    allow_negative_ranges(parser)
    source = parser.add_mutually_exclusive_group()
    # No argparse ``choices``: an unknown preset is reported by load_rotor as one line.
    source.add_argument("--preset", metavar="NAME", help=f"rotor parameter set, one of {', '.join(sorted(PRESETS))} "
                                                        "(default: sanches2013)")
    source.add_argument("--rotor", metavar="YAML", help="rotor description file (see grstab.presets)")
    if omega:
        parser.add_argument("--omega", type=str, metavar="RAD_S",
                            help="rotor speed in rad/s (default: the rotor's nominal speed); 'pi' allowed, e.g. 10pi")
    if aging:
        parser.add_argument("--aging", action="append", default=[], metavar="dK=..,dC=..",
                            help="nominal aged state: relative per-blade deviations, e.g. dK=0,0,0,0.5 or "
                                 "dC=-1 (one value: every blade); repeatable")


def allow_negative_ranges(parser: argparse.ArgumentParser) -> None:
    """Let option values such as ``-0.2:0.2:41`` or ``-pi`` through as values.

    argparse takes any token starting with ``-`` for an option unless it looks like a plain
    negative number; widening the parser's negative-number pattern (a long-standing argparse
    attribute) spares users the ``--delta-range=-0.2:0.2:41`` spelling. None of our options
    starts with a digit, so nothing becomes ambiguous.
    """
    parser._negative_number_matcher = re.compile(r"^-(\d|\.\d|pi)[^=]*$")


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def add_blades_argument(parser: argparse.ArgumentParser, help_text: str = "blades, 1-based (e.g. 1,3-4; default: all)") -> None:
    parser.add_argument("--blades", metavar="LIST", help=help_text)


def load_rotor_arg(args) -> Rotor:
    """The rotor named by ``--preset``/``--rotor`` with ``--aging`` applied (if the parser has it)."""
    path = getattr(args, "rotor", None)
    rotor = load_rotor(path) if path else preset(getattr(args, "preset", None) or "sanches2013")
    aging = getattr(args, "aging", None)
    if aging:
        rotor = rotor.aged(**parse_aging(aging, rotor.n_blades))
    return rotor


def rotor_from_args(args) -> tuple[Rotor, float]:
    """``(rotor, omega)``: the (aged) rotor and the speed in rad/s (``--omega`` or the nominal)."""
    rotor = load_rotor_arg(args)
    text = getattr(args, "omega", None)
    omega = rotor.omega_nominal if text is None else parse_float(text, "--omega")
    if not omega > 0.0:
        raise CliError(f"--omega: the rotor speed must be positive, got {omega}")
    return rotor, omega


def parse_float(text: str, option: str) -> float:
    """A finite float; ``pi`` and a ``pi`` suffix are accepted (``10pi``, ``2.5*pi``)."""
    raw = str(text).strip()
    try:
        if raw.lower().endswith("pi"):
            factor = raw[:-2].rstrip("*").strip()
            value = float(factor + "1" if factor in ("", "+", "-") else factor) * math.pi
        else:
            value = float(raw)
    except ValueError:
        raise CliError(f"{option}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise CliError(f"{option}: expected a finite number, got {text!r}")
    return value


def parse_aging(values, n_blades: int) -> dict[str, np.ndarray]:
    """Parse ``--aging`` strings into ``Rotor.aged`` keyword arguments.

    Each string is a comma-separated list where a token ``KEY=v`` starts a new key and bare
    tokens continue it: ``dK=0,0,0,0.5,dC=0,0,0,-1``. Keys are ``dK`` (stiffness) and ``dC``
    (damping); one value applies to every blade, otherwise exactly ``n_blades`` values.
    """
    if isinstance(values, str):
        values = [values]
    collected: dict[str, list[float]] = {}
    for text in values:
        key = None
        for token in str(text).replace(";", ",").split(","):
            token = token.strip()
            if not token:
                continue
            if "=" in token:
                key, token = (part.strip() for part in token.split("=", 1))
                if key not in AGING_KEYS:
                    raise CliError(f"--aging: unknown key {key!r}; known: {', '.join(AGING_KEYS)}")
                if key in collected:
                    raise CliError(f"--aging: {key} given twice")
                collected[key] = []
            elif key is None:
                raise CliError(f"--aging: expected KEY=values (dK=... or dC=...), got {text!r}")
            collected[key].append(parse_float(token, f"--aging {key}"))
    result = {}
    for key, numbers in collected.items():
        if len(numbers) not in (1, n_blades):
            raise CliError(f"--aging: {key} needs 1 or {n_blades} values (one per blade), got {len(numbers)}")
        if min(numbers) < -1.0:
            raise CliError(f"--aging: {key} deviations must be >= -1 (a property cannot go negative), got {min(numbers)}")
        result[AGING_KEYS[key]] = np.broadcast_to(np.array(numbers), (n_blades,)).copy()
    return result


def parse_blades(text: str | None, n_blades: int) -> tuple[int, ...] | None:
    """``--blades`` (1-based, ``1,3-4`` or ``all``) -> sorted 0-based tuple; ``None`` for all blades."""
    if text is None or str(text).strip().lower() == "all":
        return None
    chosen: set[int] = set()
    for token in str(text).split(","):
        token = token.strip()
        try:
            if "-" in token:
                first, last = (int(part) for part in token.split("-", 1))
            else:
                first = last = int(token)
        except ValueError:
            raise CliError(f"--blades: expected 1-based blade numbers like 1,3-4, got {text!r}") from None
        if first > last or first < 1 or last > n_blades:
            raise CliError(f"--blades: blade numbers must be within 1..{n_blades}, got {token!r}")
        chosen.update(range(first - 1, last))
    return tuple(sorted(chosen))


def parse_list(text: str, convert, option: str, allowed=None) -> list:
    """A comma-separated list converted element by element (``int``, ``str``, ...)."""
    items = [item.strip() for item in str(text).split(",") if item.strip()]
    if not items:
        raise CliError(f"{option}: expected a comma-separated list, got {text!r}")
    try:
        values = [convert(item) for item in items]
    except ValueError:
        raise CliError(f"{option}: cannot read {text!r} as a list of {getattr(convert, '__name__', 'values')}") from None
    if allowed is not None:
        bad = [v for v in values if v not in allowed]
        if bad:
            raise CliError(f"{option}: {bad[0]!r} is not one of {', '.join(map(str, allowed))}")
    return values


def parse_range(text: str, option: str) -> np.ndarray:
    """``A:B:N`` -> ``np.linspace(A, B, N)`` (``N >= 1``; ``pi`` allowed in A and B)."""
    parts = str(text).split(":")
    if len(parts) != 3:
        raise CliError(f"{option}: expected START:STOP:COUNT, got {text!r}")
    start, stop = parse_float(parts[0], option), parse_float(parts[1], option)
    try:
        count = int(parts[2])
    except ValueError:
        raise CliError(f"{option}: COUNT must be an integer, got {parts[2]!r}") from None
    if count < 1:
        raise CliError(f"{option}: COUNT must be at least 1, got {count}")
    return np.linspace(start, stop, count)


def to_jsonable(value):
    """Convert numpy scalars/arrays and complex numbers (``{"re": .., "im": ..}``) for ``json``."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (complex, np.complexfloating)):
        return {"re": float(value.real), "im": float(value.imag)}
    if isinstance(value, np.generic):
        return value.item()
    return value


def emit(args, payload: dict, text: str) -> None:
    """Print ``payload`` as JSON if ``--json`` was given, else the human-readable ``text``."""
    if getattr(args, "json", False):
        print(json.dumps(to_jsonable(payload), indent=2))
    else:
        print(text)
