"""Periodic systems other than the rotor, through the same Floquet, lifting, mu and LCE code.

The protocol a system implements is in :mod:`grstab.systems.base`; the built-in examples:

========================  =============================================  ===========================
name                      parameters (defaults)                          module
========================  =============================================  ===========================
``mathieu``               a=1.2, q=0.4, c=0                              :mod:`.mathieu`
``blade_flapping``        gamma=12, nu_beta=1, mu=0.3                    :mod:`.flapping`
``tail_rotor_freeplay``   delta3_deg=30, delta_fp_deg=0.1, epsilon=0.1,  :mod:`.tail_rotor`
                          and the assumed blade data
========================  =============================================  ===========================

:func:`get_system` builds one by name (or loads a YAML file of harmonic coefficient matrices,
:func:`grstab.systems.base.load_system`); :class:`grstab.systems.rotor.RotorSystem` is the rotor
as one more implementation. Docs: docs/systems.md.
"""
from __future__ import annotations

import pathlib

from . import flapping, mathieu, tail_rotor
from .base import (HarmonicSystem, LinearPeriodicSystem, SystemDescriptionError, has_uncertainty, load_system,
                   system_from_dict, uncertain_ltp)

SYSTEMS = {"mathieu": mathieu, "blade_flapping": flapping, "tail_rotor_freeplay": tail_rotor}

__all__ = ["SYSTEMS", "HarmonicSystem", "LinearPeriodicSystem", "SystemDescriptionError", "get_system",
           "has_uncertainty", "load_system", "parameter_table", "system_from_dict", "uncertain_ltp"]


def parameter_table(name: str) -> dict[str, tuple[float, str]]:
    """``{parameter: (default, description)}`` of the built-in system ``name``."""
    return dict(_module(name).PARAMETERS)


def _module(name: str):
    try:
        return SYSTEMS[name]
    except KeyError:
        raise SystemDescriptionError(f"system: unknown system {name!r}; built-in: {', '.join(SYSTEMS)}, "
                                     f"or a YAML file") from None


def get_system(name_or_path, **parameters):
    """The built-in system ``name_or_path`` with ``parameters`` (floats; unknown names are an
    error), or the system of a YAML file (no parameters)."""
    text = str(name_or_path)
    if text not in SYSTEMS and (text.endswith((".yaml", ".yml")) or pathlib.Path(text).is_file()):
        if parameters:
            raise SystemDescriptionError(f"--param: a YAML system ({text}) takes no parameters; edit the file")
        return load_system(text)
    module = _module(text)
    unknown = sorted(set(parameters) - set(module.PARAMETERS))
    if unknown:
        raise SystemDescriptionError(f"{unknown[0]}: unknown parameter of {text}; known: "
                                     f"{', '.join(module.PARAMETERS)}")
    return module.make(**{key: float(value) for key, value in parameters.items()})
