"""The system protocol: what grstab's Floquet, lifting, mu and LCE code needs of a system.

A **system** is any object with

==================  ==========================================================================
``name``            str
``n_states``        int, the state dimension ``n``
``period``          float > 0, the period ``T`` of the coefficients, in the system's time unit
                    (s for the rotor; rad of azimuth for the nondimensional blade examples)
``time_unit``       str, that unit (``"s"``, ``"rad"``); exponents are per this unit
``state_matrix(t)`` ``A(t)``: ``t`` scalar -> ``(n, n)``, ``t`` shape ``(m,)`` -> ``(m, n, n)``;
                    for a nonlinear system, the Jacobian at the equilibrium ``x = 0``
``rhs(t, x)``       ``f(t, x)`` for a scalar ``t`` and ``x`` of shape ``(..., n)``
``jacobian(t, x)``  ``df/dx``: ``t`` shape ``(m,)``, ``x`` shape ``(m, n)`` -> ``(m, n, n)``
``linear``          bool: ``rhs(t, x) == A(t) x`` (then Floquet describes it exactly)
==================  ==========================================================================

and, when it has an **uncertain part** (an LFT, spec 02 section 2.1),

==================  ==========================================================================
``channels``        tuple of str: the names of the ``p`` real scalars ``delta_j``
``lft_matrices(t)`` ``(A, B, C, D)`` at ``t`` of shape ``(m,)``: ``(m, n, n)``, ``(m, n, p)``,
                    ``(m, p, n)``, ``(m, p, p)``; ``x' = A x + B w``, ``z = C x + D w``,
                    ``w = diag(delta) z``, closed loop ``A + B Delta (I - D Delta)^-1 C``
==================  ==========================================================================

Optional: ``state_scale`` (n,) positive, the coordinates in which LCEs are computed
(:func:`grstab.lce.lce_from_propagators`); ``initial_state`` (n,), the default start of an LCE
trajectory; ``lce_settings`` (dict with ``periods``, ``transient_periods``, ``steps_per_period``),
the default LCE run; ``parameters`` (dict), the values the system was built with.

:class:`LinearPeriodicSystem` gives ``rhs``, ``jacobian`` and ``linear`` from ``state_matrix``;
:class:`HarmonicSystem` is a linear system written as harmonic coefficient matrices, the form of a
YAML system file (:func:`load_system`). The rotor is one implementation (:mod:`grstab.systems.rotor`).
"""
from __future__ import annotations

import pathlib
import re

import numpy as np
import yaml

from .. import yaml12
from ..lft import PeriodicLFT


class SystemDescriptionError(ValueError):
    """A system description or parameter is invalid; the message names the field."""


def has_uncertainty(system) -> bool:
    """True if ``system`` has an uncertain part (``channels`` and ``lft_matrices``)."""
    return bool(getattr(system, "channels", ())) and callable(getattr(system, "lft_matrices", None))


def uncertain_ltp(system) -> PeriodicLFT:
    """The uncertain part of ``system`` as the LFT :mod:`grstab.lifting` and :mod:`grstab.margin` take."""
    if not has_uncertainty(system):
        raise SystemDescriptionError(f"system {system.name!r} has no uncertain part (no channels / lft_matrices)")
    return PeriodicLFT(system)


class LinearPeriodicSystem:
    """Base for linear systems ``x' = A(t) x``: subclasses set ``name``, ``n_states``, ``period``,
    ``time_unit`` and define :meth:`state_matrix`; ``rhs`` and ``jacobian`` follow."""

    linear = True
    time_unit = "s"
    channels: tuple[str, ...] = ()

    def state_matrix(self, t) -> np.ndarray:  # pragma: no cover - the protocol
        raise NotImplementedError

    def rhs(self, t, x) -> np.ndarray:
        """``A(t) x`` for a scalar ``t`` and ``x`` (..., n)."""
        return np.einsum("ij,...j->...i", self.state_matrix(float(t)), np.asarray(x, dtype=float))

    def jacobian(self, t, x) -> np.ndarray:
        """``A(t)`` for ``t`` (m,) (``x`` (m, n) is not needed); shape (m, n, n)."""
        return self.state_matrix(np.asarray(t, dtype=float))

    @property
    def initial_state(self) -> np.ndarray:
        x0 = np.zeros(self.n_states)
        x0[0] = 1.0
        return x0


def scalar_or_stack(t, build):
    """Call ``build(t)`` with ``t`` as a 1-D array and return ``(n, n)`` for a scalar ``t``."""
    t_arr = np.asarray(t, dtype=float)
    out = build(np.atleast_1d(t_arr))
    return out[0] if t_arr.ndim == 0 else out


# --- harmonic coefficient matrices (the YAML form) ---------------------------------------------

_TERM = re.compile(r"^(const|cos(\d+)|sin(\d+))$")


def _harmonic_terms(name: str, spec, shape: tuple[int, int] | None):
    """``{"const": M, "cos1": M, "sin2": M, ...}`` -> list of (kind, k, matrix)."""
    if not isinstance(spec, dict) or not spec:
        raise SystemDescriptionError(f"{name}: expected a mapping of terms (const, cos1, sin1, ...) to matrices")
    terms = []
    for key, value in spec.items():
        match = _TERM.match(str(key).strip())
        if not match:
            raise SystemDescriptionError(f"{name}: unknown term {key!r}; use const, cosK or sinK (K = 1, 2, ...)")
        try:
            matrix = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise SystemDescriptionError(f"{name}.{key}: expected a matrix of numbers") from None
        if matrix.ndim == 1 and shape is not None and shape[0] == 1:
            matrix = matrix[None, :]
        if matrix.ndim != 2 or (shape is not None and matrix.shape != shape) or not np.all(np.isfinite(matrix)):
            raise SystemDescriptionError(f"{name}.{key}: expected a finite {shape or 'square'} matrix, "
                                         f"got shape {matrix.shape}")
        shape = matrix.shape if shape is None else shape
        kind = "const" if match.group(1) == "const" else match.group(1)[:3]
        k = 0 if kind == "const" else int(match.group(2) or match.group(3))
        if kind != "const" and k < 1:
            raise SystemDescriptionError(f"{name}.{key}: the harmonic number must be >= 1")
        terms.append((kind, k, matrix))
    return terms, shape


def _evaluate(terms, shape, omega, t) -> np.ndarray:
    out = np.zeros(t.shape + shape)
    for kind, k, matrix in terms:
        if kind == "const":
            out += matrix
        else:
            wave = np.cos(k * omega * t) if kind == "cos" else np.sin(k * omega * t)
            out += wave[:, None, None] * matrix
    return out


class HarmonicSystem(LinearPeriodicSystem):
    """``x' = A(t) x`` with ``A(t) = A_0 + sum_k (A_ck cos(k w t) + A_sk sin(k w t))``, ``w = 2 pi / T``;
    optionally an uncertain part with ``B(t), C(t), D(t)`` in the same form and named ``channels``.

    ``a``, ``b``, ``c``, ``d``: mappings ``{"const": M, "cos1": M, "sin2": M, ...}`` (``b``, ``c``,
    ``d`` only with ``channels``; a missing ``d`` is zero). ``period`` in ``time_unit``. These
    mappings are exactly what a YAML system file holds (:func:`load_system`).
    """

    def __init__(self, name: str, period: float, a: dict, *, b: dict | None = None, c: dict | None = None,
                 d: dict | None = None, channels=(), time_unit: str = "s", initial_state=None):
        self.name = str(name)
        try:
            self.period = float(period)
        except (TypeError, ValueError):
            raise SystemDescriptionError(f"period: expected a number, got {period!r}") from None
        if not (np.isfinite(self.period) and self.period > 0.0):
            raise SystemDescriptionError(f"period: must be finite and positive, got {period!r}")
        self.time_unit = str(time_unit)
        self._omega = 2.0 * np.pi / self.period
        self._a, shape = _harmonic_terms("A", a, None)
        if shape[0] != shape[1]:
            raise SystemDescriptionError(f"A: must be square, got shape {shape}")
        self.n_states = shape[0]
        self.channels = tuple(str(ch) for ch in (channels or ()))
        p, n = len(self.channels), self.n_states
        if p:
            if b is None or c is None:
                raise SystemDescriptionError("B, C: an uncertain part (channels) needs both B and C")
            self._b, _ = _harmonic_terms("B", b, (n, p))
            self._c, _ = _harmonic_terms("C", c, (p, n))
            self._d = _harmonic_terms("D", d, (p, p))[0] if d is not None else []
        elif b is not None or c is not None or d is not None:
            raise SystemDescriptionError("channels: B, C, D given without channels naming the uncertain parameters")
        if initial_state is not None:
            x0 = np.asarray(initial_state, dtype=float)
            if x0.shape != (n,):
                raise SystemDescriptionError(f"initial_state: expected {n} values, got {x0.shape}")
            self._x0 = x0

    @property
    def initial_state(self) -> np.ndarray:
        return getattr(self, "_x0", LinearPeriodicSystem.initial_state.fget(self))

    def state_matrix(self, t) -> np.ndarray:
        return scalar_or_stack(t, lambda ts: _evaluate(self._a, (self.n_states,) * 2, self._omega, ts))

    def lft_matrices(self, t):
        if not self.channels:
            raise SystemDescriptionError(f"system {self.name!r} has no uncertain part")
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n, p = self.n_states, len(self.channels)
        return (_evaluate(self._a, (n, n), self._omega, t), _evaluate(self._b, (n, p), self._omega, t),
                _evaluate(self._c, (p, n), self._omega, t), _evaluate(self._d, (p, p), self._omega, t))


_YAML_KEYS = {"name", "period", "omega", "time_unit", "A", "B", "C", "D", "channels", "initial_state"}


def system_from_dict(description: dict, default_name: str = "system") -> HarmonicSystem:
    """A :class:`HarmonicSystem` from a mapping (the parsed YAML); see :func:`load_system`."""
    if not isinstance(description, dict):
        raise SystemDescriptionError("system description: expected a mapping")
    unknown = sorted(set(description) - _YAML_KEYS)
    if unknown:
        raise SystemDescriptionError(f"{unknown[0]}: unknown field; known: {sorted(_YAML_KEYS)}")
    if ("period" in description) == ("omega" in description):
        raise SystemDescriptionError("period, omega: give exactly one (period T, or omega = 2 pi / T)")
    if "A" not in description:
        raise SystemDescriptionError("A: the state matrix is required")
    if "omega" in description:
        try:
            period = 2.0 * np.pi / float(description["omega"])
        except (TypeError, ValueError, ZeroDivisionError):
            raise SystemDescriptionError(f"omega: expected a positive number, got {description['omega']!r}") from None
    else:
        period = description["period"]
    return HarmonicSystem(description.get("name", default_name), period, description["A"],
                          b=description.get("B"), c=description.get("C"), d=description.get("D"),
                          channels=description.get("channels", ()), time_unit=description.get("time_unit", "s"),
                          initial_state=description.get("initial_state"))


def load_system(path) -> HarmonicSystem:
    """A linear periodic system from a YAML file of harmonic coefficient matrices::

        name: damped_mathieu           # default: the file name
        period: 3.141592653589793      # or omega: 2.0 (= 2 pi / period)
        time_unit: s                   # what the exponents are per (default s)
        A:                             # A(t) = const + sum_k cosK cos(k w t) + sinK sin(k w t)
          const: [[0, 1], [-1.2, -0.1]]
          cos2: [[0, 0], [0.8, 0]]
        channels: [a]                  # optional uncertain part, one name per real scalar
        B: {const: [[0], [-1]]}        # (n, p)
        C: {const: [[1, 0]]}           # (p, n)
        D: {const: [[0]]}              # (p, p), optional (zero)
        initial_state: [1, 0]          # optional start of an LCE trajectory
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise SystemDescriptionError(f"system: {str(path)!r} is not a file")
    try:
        description = yaml12.load(path.read_text())
    except yaml.YAMLError as exc:
        raise SystemDescriptionError(f"system: {path} is not valid YAML: {' '.join(str(exc).split())}") from None
    return system_from_dict(description or {}, default_name=path.stem)
