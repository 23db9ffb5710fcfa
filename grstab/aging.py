"""Per-blade aging profiles: relative deviations ``dK_k(t)``, ``dC_k(t)`` of the lag hinge properties.

Spec 01 ("Parameter aging"): ``K_k = (1 + dK_k(t)) K_k_nominal`` and ``C_k = (1 + dC_k(t)) C_k_nominal``
(applied with :meth:`grstab.model.Rotor.aged`). A profile is a small frozen dataclass whose
``value(t)`` takes a time in s (scalar or array, any shape) and returns the deviation
(dimensionless) with the same shape. Deviations never go below -1 (a property cannot become
negative; -1 is "lost", e.g. a failed damper).

Profiles are written compactly, for ROS parameters and the command line (:func:`parse_profile`)::

    profile := number                        same as const:<number>
             | "const:" number               constant deviation            e.g. const:0.05
             | "drift:" kv ("," kv)*         keys start (s, default 0), rate (1/s, required),
                                             from (deviation before start, default 0)
                                                                           e.g. drift:start=10,rate=0.001
             | "step:" kv ("," kv)*          keys t (s, required), value (required),
                                             from (deviation before t, default 0)
                                                                           e.g. step:t=30,value=-1
    kv      := key "=" number

Spaces around tokens are ignored; keys may come in any order, each at most once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class AgingProfileError(ValueError):
    """An aging profile string or value is invalid; the message names the offending part."""


def check_deviation(name: str, value: float) -> float:
    """``value`` as a float if it is a valid relative deviation (finite, ``>= -1``: a property
    cannot go negative); AgingProfileError naming ``name`` otherwise. The one rule for every
    deviation given by a user: aging profiles, ``--aging``, deviation ranges."""
    if not np.isfinite(value) or value < -1.0:
        raise AgingProfileError(f"{name}: a relative deviation must be finite and >= -1 (a property cannot go "
                                f"negative), got {value}")
    return float(value)


@dataclass(frozen=True)
class Constant:
    """``d(t) = deviation`` for all t."""

    deviation: float = 0.0

    def __post_init__(self):
        check_deviation("const", self.deviation)

    def value(self, t):
        return np.full(np.shape(t), self.deviation)


@dataclass(frozen=True)
class Drift:
    """``d(t) = initial`` before ``start`` (s), then ``initial + rate (t - start)`` (rate in 1/s),
    held at -1 once it gets there (a negative drift ends with the property lost)."""

    rate: float
    start: float = 0.0
    initial: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.rate) and np.isfinite(self.start)):
            raise AgingProfileError(f"drift: rate and start must be finite, got rate={self.rate}, start={self.start}")
        check_deviation("drift from", self.initial)

    def value(self, t):
        elapsed = np.maximum(np.asarray(t, dtype=float) - self.start, 0.0)
        return np.maximum(self.initial + self.rate * elapsed, -1.0)


@dataclass(frozen=True)
class Step:
    """``d(t) = initial`` before ``time`` (s) and ``deviation`` from ``time`` on (a sudden failure:
    ``deviation = -1`` for a lost damper)."""

    time: float
    deviation: float
    initial: float = 0.0

    def __post_init__(self):
        if not np.isfinite(self.time):
            raise AgingProfileError(f"step: t must be finite, got {self.time}")
        check_deviation("step value", self.deviation)
        check_deviation("step from", self.initial)

    def value(self, t):
        return np.where(np.asarray(t, dtype=float) >= self.time, self.deviation, self.initial)


AgingProfile = Constant | Drift | Step

# For each keyed kind: the dataclass, {string key: field name}, and the required keys.
_KEYED = {
    "drift": (Drift, {"rate": "rate", "start": "start", "from": "initial"}, ("rate",)),
    "step": (Step, {"t": "time", "value": "deviation", "from": "initial"}, ("t", "value")),
}


def _number(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise AgingProfileError(f"{where}: {text.strip()!r} is not a number") from None


def parse_profile(text: str) -> AgingProfile:
    """The profile written as ``text`` (grammar in the module docstring)."""
    if not isinstance(text, str):
        raise AgingProfileError(f"aging profile: expected a string, got {type(text).__name__}")
    kind, sep, body = text.strip().partition(":")
    kind = kind.strip().lower()
    if not sep:
        return Constant(_number(kind, f"aging profile {text!r}"))
    if kind == "const":
        return Constant(_number(body, f"aging profile {text!r}"))
    if kind not in _KEYED:
        raise AgingProfileError(f"aging profile {text!r}: unknown kind {kind!r}; known: const, drift, step")
    cls, keys, required = _KEYED[kind]
    fields: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in body.split(","))):
        key, eq, number = (s.strip() for s in item.partition("="))
        if not eq or key not in keys:
            raise AgingProfileError(f"aging profile {text!r}: {item!r} is not key=number with key in {sorted(keys)}")
        if keys[key] in fields:
            raise AgingProfileError(f"aging profile {text!r}: key {key!r} given twice")
        fields[keys[key]] = _number(number, f"aging profile {text!r}, key {key!r}")
    missing = [k for k in required if keys[k] not in fields]
    if missing:
        raise AgingProfileError(f"aging profile {text!r}: missing {', '.join(missing)}")
    return cls(**fields)


def parse_blade_profiles(texts, n_blades: int, name: str = "aging") -> tuple[AgingProfile, ...]:
    """One profile per blade from a sequence of strings: either one string (applies to every
    blade) or exactly ``n_blades``. ``name`` (e.g. the ROS parameter) prefixes error messages."""
    texts = list(texts)
    if len(texts) not in (1, n_blades):
        raise AgingProfileError(f"{name}: expected 1 or {n_blades} profiles (one per blade), got {len(texts)}")
    try:
        profiles = tuple(parse_profile(t) for t in texts)
    except AgingProfileError as exc:
        raise AgingProfileError(f"{name}: {exc}") from None
    return profiles * n_blades if len(profiles) == 1 else profiles


def blade_deviations(profiles, t) -> np.ndarray:
    """Deviations of every blade at times ``t`` (s, shape ``(m,)`` or scalar): shape ``t.shape + (N,)``."""
    return np.stack([p.value(t) for p in profiles], axis=-1)
