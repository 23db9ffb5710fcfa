"""Rotor parameter sets of spec 01 (``sanches2013``, ``hammond1974``) and rotor descriptions in YAML.

A YAML description names a preset to start from (optional) and overrides any field of
:class:`grstab.model.Rotor`; per-blade fields take a scalar (all blades) or a list::

    preset: sanches2013
    name: my_rotor
    lag_stiffness: [4.07e4, 4.07e4, 4.07e4, 3.5e4]
    damper: {law: saturated, cl_ratio: 0.2}
"""
from __future__ import annotations

import dataclasses
import pathlib

import numpy as np
import yaml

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


def rotor_from_dict(description: dict) -> Rotor:
    """Build a rotor from a mapping (the parsed YAML). Unknown keys are an error."""
    if not isinstance(description, dict):
        raise RotorDescriptionError("rotor description: expected a mapping of field names to values")
    desc = dict(description)
    base = preset(desc.pop("preset")) if "preset" in desc else None
    damper = desc.pop("damper", None)
    fields = {f.name for f in dataclasses.fields(Rotor)}
    unknown = sorted(set(desc) - fields)
    if unknown:
        raise RotorDescriptionError(f"{unknown[0]}: unknown field; known: {sorted(fields | {'preset', 'damper'})}")
    try:
        rotor = base.replace(**desc) if base is not None else Rotor(**desc)
    except TypeError as exc:  # a required field is missing when no preset is given
        raise RotorDescriptionError(f"rotor description: {exc}") from None
    if damper is not None:
        if not isinstance(damper, dict) or "law" not in damper:
            raise RotorDescriptionError("damper: expected a mapping with 'law' (and 'cl_ratio' for 'saturated')")
        rotor = rotor.with_damper(damper["law"], damper.get("cl_ratio"))
    return rotor


def load_rotor(source: str | pathlib.Path) -> Rotor:
    """A preset name or the path of a YAML rotor description."""
    if str(source) in PRESETS:
        return preset(str(source))
    path = pathlib.Path(source)
    if not path.is_file():
        raise RotorDescriptionError(f"rotor: {source!r} is neither a preset ({sorted(PRESETS)}) nor a YAML file")
    try:
        description = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RotorDescriptionError(f"rotor: {path} is not valid YAML: {exc}") from None
    description = dict(description or {})
    description.setdefault("name", path.stem)
    return rotor_from_dict(description)
