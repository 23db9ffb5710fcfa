"""Rotor parameter sets of spec 01 (``sanches2013``, ``hammond1974``) and rotor descriptions in YAML.

A YAML description names a preset to start from (optional) and overrides any field of
:class:`grstab.model.Rotor`; per-blade fields take a scalar (all blades) or a list::

    preset: sanches2013
    name: my_rotor
    lag_stiffness: [4.07e4, 4.07e4, 4.07e4, 3.5e4]
    damper: {law: saturated, cl_ratio: 0.2}

Numbers are YAML 1.2 numbers as ROS 2 params files write them (``4.07e4``, ``4e4``, ``.5``,
``-1e-3``; :mod:`grstab.yaml12`), not booleans or strings; ``hinge_offset``, ``omega_nominal`` and
``damper_v_limit`` take one number, the hub fields one or two, ``damper_law`` one law or one per
blade. ``name`` defaults to the file's stem. A file has at most :data:`MAX_DESCRIPTION_BYTES`;
:func:`load_rotor` reports every problem as one line naming the file and the field.
"""
from __future__ import annotations

import dataclasses
import numbers
import pathlib

import numpy as np
import yaml

from . import yaml12
from .model import Rotor, RotorDescriptionError


def sanches2013() -> Rotor:
    """Four-blade helicopter of Sanches et al. (2013), linear hinge springs and dampers, 5 Hz rotor."""
    fuselage_mass, blade_mass = 2902.9, 31.9
    hub_mass = fuselage_mass + 4 * blade_mass  # 3030.5 kg
    cg_from_hinge, inertia_about_cg = 2.5, 259.0
    inertia = inertia_about_cg + blade_mass * cg_from_hinge**2  # 458.375 kg m^2
    omega_x, omega_y, omega_b = 6.0 * np.pi, 8.0 * np.pi, 3.0 * np.pi
    return Rotor(
        name="sanches2013",
        static_moment=np.full(4, blade_mass * cg_from_hinge),
        inertia=np.full(4, inertia),
        lag_stiffness=np.full(4, omega_b**2 * inertia),
        lag_damping=np.full(4, 432.0),
        hinge_offset=0.2,
        hub_mass=np.array([hub_mass, hub_mass]),
        hub_damping=np.array([5.71e3, 7.62e3]),
        hub_stiffness=np.array([omega_x**2 * hub_mass, omega_y**2 * hub_mass]),
        omega_nominal=10.0 * np.pi,
    )


def hammond1974() -> Rotor:
    """Hammond's four-blade model with an anisotropic hub (as used by Tamer and Masarati 2016).

    ``S = 289.1 kg m``: Tamer and Masarati print 189.1, but only 289.1 converts to Hammond's
    65 slug ft and is what every public implementation uses. Linear lag dampers ``C_d``; use
    :meth:`Rotor.with_damper` for the saturated hydraulic damper.
    """
    blade_mass = 94.9
    return Rotor(
        name="hammond1974",
        static_moment=np.full(4, 289.1),
        inertia=np.full(4, 1084.7),
        lag_stiffness=np.zeros(4),
        lag_damping=np.full(4, 4067.5),
        hinge_offset=0.3048,
        hub_mass=np.array([8026.6, 3283.6]) + 4 * blade_mass,
        hub_damping=np.array([51078.7, 25539.3]),
        hub_stiffness=np.array([1240481.8, 1240481.8]),
        omega_nominal=20.7,
    )


PRESETS = {"sanches2013": sanches2013, "hammond1974": hammond1974}


def preset(name: str) -> Rotor:
    """The preset rotor called ``name``."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise RotorDescriptionError(f"preset: unknown preset {name!r}; known: {sorted(PRESETS)}") from None


MAX_DESCRIPTION_BYTES = 64 * 1024
"""Largest rotor description file :func:`load_rotor` reads (bytes). A description is a short
mapping (a few hundred bytes for four blades); the bound is checked before the file is read, so a
huge or endless file is refused at once instead of after minutes of parsing."""

# Field kinds of a description (the Rotor fields, plus ``preset`` and ``damper``).
_PER_BLADE = ("static_moment", "inertia", "lag_stiffness", "lag_damping", "damper_chi_bar")
_HUB = ("hub_mass", "hub_damping", "hub_stiffness")
_SCALAR = ("hinge_offset", "omega_nominal", "damper_v_limit")
_DAMPER_KEYS = ("law", "cl_ratio")


def _describe(value) -> str:
    """A short, one-line rendering of a YAML value for an error message."""
    text = repr(value).replace("\n", " ")
    return text if len(text) <= 60 else text[:57] + "..."


def _key(key) -> str:
    """A field name as it can be printed on one line."""
    text = str(key)
    return text if text.isidentifier() else _describe(key)


def _got(value) -> str:
    """``got <value>``, with a hint for a string that reads as a number elsewhere (``'4e4'``, ``010``)."""
    hint = " (text here: quoted, or a spelling YAML 1.2 and ROS 2 read differently, docs/cli.md#numbers)" \
        if isinstance(value, str) and yaml12.number_elsewhere(value) else ""
    return f"got {_describe(value)}{hint}"


def _number(value, field: str) -> float:
    """A real number of the description (not a boolean, a string or a date); NaN/inf are left to
    :func:`grstab.model.validate`, which names the field too."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise RotorDescriptionError(f"{field}: expected a number, {_got(value)}")
    try:
        return float(value)
    except OverflowError:
        raise RotorDescriptionError(f"{field}: {_describe(value)} is too large for a number") from None


def _numbers(value, field: str):
    """A number (every blade or both hub axes) or a flat list of numbers."""
    if isinstance(value, (list, tuple)):
        return [_number(v, f"{field}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise RotorDescriptionError(f"{field}: expected a number or a list of numbers, {_got(value)}")
    return _number(value, field)


def _string(value, field: str) -> str:
    if not isinstance(value, str):
        raise RotorDescriptionError(f"{field}: expected a string, got {_describe(value)}")
    return value


def _checked_fields(desc: dict) -> dict:
    """The Rotor keyword arguments of ``desc`` (without preset/damper), each of the right kind."""
    out = {}
    for key, value in desc.items():
        if key in _PER_BLADE or key in _HUB:
            out[key] = _numbers(value, key)
        elif key in _SCALAR:
            out[key] = _number(value, key)
        elif key == "name":
            out[key] = _string(value, key)
        elif key == "damper_law":
            out[key] = _string(value, key) if not isinstance(value, (list, tuple)) else \
                tuple(_string(v, f"{key}[{i}]") for i, v in enumerate(value))
        else:  # a Rotor field the description format does not know yet
            raise RotorDescriptionError(f"{key}: not settable in a rotor description")
    return out


def rotor_from_dict(description: dict) -> Rotor:
    """Build a rotor from a mapping (the parsed YAML). Unknown keys and values of the wrong kind
    (a string, a boolean, a nested list where a number is expected) raise
    :class:`~grstab.model.RotorDescriptionError` naming the field."""
    if not isinstance(description, dict):
        raise RotorDescriptionError(f"expected a mapping of field names to values, got {_describe(description)}")
    desc = dict(description)
    fields = {f.name for f in dataclasses.fields(Rotor)}
    known = sorted(fields | {"preset", "damper"})
    unknown = sorted(_key(key) for key in desc if key not in known)
    if unknown:
        raise RotorDescriptionError(f"{unknown[0]}: unknown field; known: {known}")
    base = preset(_string(desc.pop("preset"), "preset")) if "preset" in desc else None
    damper = desc.pop("damper", None)
    kwargs = _checked_fields(desc)
    one_law = kwargs.pop("damper_law") if isinstance(kwargs.get("damper_law"), str) else None
    try:
        rotor = base.replace(**kwargs) if base is not None else Rotor(**kwargs)
    except TypeError:  # a required field is missing when no preset is given
        missing = [f.name for f in dataclasses.fields(Rotor) if f.name not in kwargs
                   and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        raise RotorDescriptionError(f"{', '.join(missing)}: missing (give them, or start from a preset with "
                                    "'preset: NAME')") from None
    if one_law is not None:  # one law for every blade
        rotor = rotor.replace(damper_law=(one_law,) * rotor.n_blades)
    if damper is not None:
        if not isinstance(damper, dict) or "law" not in damper:
            raise RotorDescriptionError("damper: expected a mapping with 'law' (and 'cl_ratio' for 'saturated'), "
                                        f"got {_describe(damper)}")
        extra = sorted(_key(key) for key in damper if key not in _DAMPER_KEYS)
        if extra:
            raise RotorDescriptionError(f"damper.{extra[0]}: unknown key; known: {list(_DAMPER_KEYS)}")
        cl_ratio = damper.get("cl_ratio")
        rotor = rotor.with_damper(_string(damper["law"], "damper.law"),
                                  None if cl_ratio is None else _number(cl_ratio, "damper.cl_ratio"))
    return rotor


def _read_description(path: pathlib.Path):
    """The parsed YAML of ``path``, size-bounded; RotorDescriptionError (one line) otherwise."""
    try:
        size = path.stat().st_size
        if size > MAX_DESCRIPTION_BYTES:
            raise RotorDescriptionError(f"the file has {size} bytes, more than a rotor description may have "
                                        f"({MAX_DESCRIPTION_BYTES // 1024} KiB): is it the right file?")
        with path.open("rb") as stream:
            data = stream.read(MAX_DESCRIPTION_BYTES + 1)  # it may have grown since the stat
    except OSError as exc:
        raise RotorDescriptionError(f"cannot read it: {exc.strerror or exc}") from None
    if len(data) > MAX_DESCRIPTION_BYTES:
        raise RotorDescriptionError(f"more than a rotor description may have ({MAX_DESCRIPTION_BYTES // 1024} KiB)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RotorDescriptionError(f"not UTF-8 text (byte {exc.start})") from None
    try:
        return yaml12.load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise RotorDescriptionError(f"not valid YAML: {exc.problem or exc.context}{where}") from None
    except (yaml.YAMLError, ValueError, RecursionError) as exc:  # e.g. an integer of 5000 digits
        raise RotorDescriptionError(f"not valid YAML: {' '.join(str(exc).split())[:200]}") from None


def load_rotor(source: str | pathlib.Path) -> Rotor:
    """A preset name or the path of a YAML rotor description (at most :data:`MAX_DESCRIPTION_BYTES`).

    Every problem is one :class:`~grstab.model.RotorDescriptionError` line naming the file and,
    where there is one, the field: ``rotor file r.yaml: hub_mass: expected a number ..., got 'abc'``.
    """
    if str(source) in PRESETS:
        return preset(str(source))
    path = pathlib.Path(source)
    if not path.is_file():
        raise RotorDescriptionError(f"rotor: {str(source)!r} is neither a preset ({', '.join(sorted(PRESETS))}) "
                                    "nor a YAML file")
    try:
        description = _read_description(path)
        if description is None:
            description = {}
        if isinstance(description, dict):
            description = {"name": path.stem, **description}
        return rotor_from_dict(description)
    except RotorDescriptionError as exc:
        raise RotorDescriptionError(f"rotor file {path}: {exc}") from None
