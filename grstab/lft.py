"""The uncertain LTP rotor model as a linear fractional transformation (spec 02, section 2.1).

::

    s'(t) = A(t) s + B(t) w,     w = Delta z,   Delta = diag(delta_1 .. delta_p)  (real)
    z(t)  = C    s + D    w,     D = 0
    closed loop: A_p(t, Delta) = A + B Delta C

Each channel ``j`` is one uncertain parameter of one blade ``k``, a deviation of the given
(possibly already aged) rotor in units of that parameter's value on a *reference* rotor (by
default the rotor itself, i.e. relative deviations; the monitor gives the design rotor, so that a
margin is a fraction of the design values whatever the aging so far: ``K_k -> K_k + delta_j K_k^ref``):

- ``"stiffness"``: ``K_k -> (1 + delta_j) K_k`` with ``K_k`` the hinge spring only (the centrifugal
  stiffness ``a S_k Omega^2`` is not uncertain); ``z_j = omega_bk^2 phi_k`` with
  ``omega_bk^2 = K_k^ref / J_k`` (rad/s^2);
- ``"damping"``: ``C_k -> (1 + delta_j) C_k`` (for a saturated damper, its zero-rate slope ``C_L``;
  :meth:`UncertainLTP.perturbed_rotor` also moves ``chi_bar`` alike, which the linearisation at
  rest does not see); ``z_j = r_ck phi_k'`` with ``r_ck = C_k^ref / J_k`` (1/s).

``w_j`` is the resulting angular acceleration of blade k: the moment ``J_k w_j`` enters the blade
row of ``M(t) q'' = ...``, hence ``B(t) = [0; -M(t)^-1 E J]`` with ``E`` the blade-row selector.

A relative deviation of a zero reference value (hammond1974 has no lag spring; a removed damper has
``C_k = 0``) changes nothing, so it cannot describe any uncertainty: building such a channel raises
ValueError. Express the uncertainty on a rotor with a non-zero nominal value instead (e.g. an aged
rotor whose spring is defined), or choose other blades/parameters.

:class:`PeriodicLFT` is the same interface for any other uncertain periodic system (a
:mod:`grstab.systems` description with ``lft_matrices``), with a feedthrough ``D`` allowed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import floquet
from .model import Airframe, Rotor, coupled_ltp_matrices, coupled_state_matrix, first_order

UNCERTAIN_SETS = ("stiffness", "damping", "both")


@dataclass(frozen=True)
class UncertainLTP:
    """The rotor's LTP model at speed ``omega`` (rad/s) with uncertain ``blades`` (0-based tuple,
    ``None``: every blade). ``uncertain="both"`` gives ``2 len(blades)`` channels, the stiffnesses
    first. Channel ``j`` is ``channels[j] = (parameter, blade)``. ``airframe``
    (:class:`grstab.model.Airframe`; None: ``Airframe()``, the rotor alone) puts the rotor on its
    airframe: the state is then ``[q, z, q', z']`` of length ``2 (N + 2 + M)``
    (:func:`grstab.model.coupled_ltp_matrices`), the uncertain parameters still the blades'.
    """

    rotor: Rotor
    omega: float
    uncertain: str = "stiffness"
    blades: tuple[int, ...] | None = None
    reference: Rotor | None = None  # whose values scale the channels; None: ``rotor``'s
    airframe: Airframe | None = None  # what the hub sits on; None: Airframe() (the rotor model alone)

    def __post_init__(self):
        if self.uncertain not in UNCERTAIN_SETS:
            raise ValueError(f"uncertain: {self.uncertain!r} is not one of {UNCERTAIN_SETS}")
        floquet.rotor_period(self.omega)  # validates omega
        object.__setattr__(self, "omega", float(self.omega))
        if self.airframe is not None and not isinstance(self.airframe, Airframe):
            raise ValueError(f"airframe: expected a grstab.model.Airframe or None, got {type(self.airframe).__name__}")
        n = self.rotor.n_blades
        blades = tuple(range(n)) if self.blades is None else tuple(int(b) for b in np.atleast_1d(self.blades))
        if not blades or len(set(blades)) != len(blades) or min(blades) < 0 or max(blades) >= n:
            raise ValueError(f"blades: expected distinct 0-based blade indices in 0..{n - 1}, got {self.blades}")
        object.__setattr__(self, "blades", tuple(sorted(blades)))
        if self.reference is not None and self.reference.n_blades != n:
            raise ValueError(f"reference: expected a rotor of {n} blades, got {self.reference.n_blades}")
        for parameter in self._parameters():
            nominal = self._nominal(parameter)
            zero = [k + 1 for k in self.blades if nominal[k] == 0.0]
            if zero:
                raise ValueError(
                    f"blades: nominal {parameter} of blade(s) {zero} (1-based) of rotor {self.rotor.name!r} is 0; "
                    f"a relative deviation (1 + delta) * 0 is undefined as an uncertainty. "
                    f"Choose other blades or another uncertain parameter")

    def _parameters(self) -> tuple[str, ...]:
        return ("stiffness", "damping") if self.uncertain == "both" else (self.uncertain,)

    def _nominal(self, parameter: str) -> np.ndarray:
        """The values (N,) one unit of ``delta`` of ``parameter`` stands for: the reference's."""
        return self._unit.lag_stiffness if parameter == "stiffness" else self._unit.lag_damping

    @property
    def _unit(self) -> Rotor:
        """The rotor whose values are one unit of ``delta``: the reference, else the rotor itself."""
        return self.rotor if self.reference is None else self.reference

    @property
    def channels(self) -> tuple[tuple[str, int], ...]:
        """``(parameter, 0-based blade)`` of each uncertainty channel, in the order of ``delta``."""
        return tuple((parameter, k) for parameter in self._parameters() for k in self.blades)

    @property
    def _airframe(self) -> Airframe:
        return Airframe() if self.airframe is None else self.airframe

    @property
    def n_coordinates(self) -> int:
        """Generalised coordinates ``N + 2 + M`` (M airframe modes)."""
        return self.rotor.n_dof + self._airframe.n_modes

    @property
    def n(self) -> int:
        """State dimension ``2 (N + 2 + M)`` (``2 (N + 2)`` for the rotor alone)."""
        return 2 * self.n_coordinates

    @property
    def p(self) -> int:
        """Number of uncertain parameters (size of ``Delta``)."""
        return len(self.channels)

    @property
    def period(self) -> float:
        """``T = 2 pi / omega`` (s)."""
        return floquet.rotor_period(self.omega)

    def _output_and_input_selectors(self):
        rotor, n_dof = self.rotor, self.n_coordinates
        c = np.zeros((self.p, self.n))
        moment = np.zeros((n_dof, self.p))  # E J: blade moment per unit w
        for j, (parameter, k) in enumerate(self.channels):
            offset = 0 if parameter == "stiffness" else n_dof  # phi_k or phi_k'
            c[j, offset + 2 + k] = self._nominal(parameter)[k] / rotor.inertia[k]
            moment[2 + k, j] = rotor.inertia[k]
        return c, moment

    def matrices(self, psi):
        """``(A, B, C, D)`` at blade-1 azimuth ``psi`` (rad, shape ``(m,)`` or scalar).

        Shapes ``psi.shape + (n, n)``, ``+ (n, p)``, ``+ (p, n)``, ``+ (p, p)``.
        """
        psi = np.asarray(psi, dtype=float)
        mass, damping, stiffness = coupled_ltp_matrices(self.rotor, self._airframe, psi, self.omega)
        a = first_order(mass, damping, stiffness)
        c, moment = self._output_and_input_selectors()
        n_dof, shape = self.n_coordinates, psi.shape
        b = np.zeros(shape + (self.n, self.p))
        b[..., n_dof:, :] = -np.linalg.solve(mass, np.broadcast_to(moment, shape + moment.shape))
        c = np.broadcast_to(c, shape + c.shape).copy()
        d = np.zeros(shape + (self.p, self.p))
        return a, b, c, d

    def closed_loop(self, psi, delta) -> np.ndarray:
        """``A_p(psi, Delta) = A + B Delta C`` (``D = 0``).

        ``delta``: shape ``(p,)`` or batched ``(..., p)``; returns ``delta.shape[:-1] + psi.shape + (n, n)``.
        """
        delta = self._check_delta(delta)
        a, b, c, _ = self.matrices(psi)
        return _close(a, b, c, delta)

    def perturbed_rotor(self, delta) -> Rotor:
        """The rotor rebuilt with the parameters of ``delta`` (shape ``(p,)``) applied, each moved by
        ``delta`` times its reference value (without a reference: what ``Rotor.aged`` does)."""
        delta = self._check_delta(delta)
        if delta.ndim != 1:
            raise ValueError(f"delta: expected shape ({self.p},), got {delta.shape}")
        values = self._perturbed_values(delta)
        if any(np.any(v < 0.0) for v in values.values()):
            raise ValueError("delta: a property would go negative (use monodromy for such a delta)")
        return self.rotor.replace(**values)

    def _perturbed_values(self, delta) -> dict[str, np.ndarray]:
        """The perturbed rotor's ``lag_stiffness``, ``lag_damping`` and ``damper_chi_bar`` (N,) each."""
        step = {"stiffness": np.zeros(self.rotor.n_blades), "damping": np.zeros(self.rotor.n_blades)}
        for value, (parameter, k) in zip(delta, self.channels):
            step[parameter][k] = value
        rotor, reference = self.rotor, self._unit
        return {"lag_stiffness": rotor.lag_stiffness + step["stiffness"] * reference.lag_stiffness,
                "lag_damping": rotor.lag_damping + step["damping"] * reference.lag_damping,
                "damper_chi_bar": rotor.damper_chi_bar + step["damping"] * reference.damper_chi_bar}

    def rotor_monodromy(self, delta=None, rtol: float = 1e-10) -> np.ndarray:
        """The accurate monodromy (shape ``(n, n)``) of the rotor, perturbed by ``delta`` (p,)
        when given (:meth:`perturbed_rotor`: a physical ``delta``), on its airframe:
        :func:`grstab.floquet.monodromy` for the rotor alone, else the same Magnus integration
        (DOP853 when it does not converge) of the coupled state matrix."""
        rotor = self.rotor if delta is None else self.perturbed_rotor(delta)
        airframe, omega = self._airframe, self.omega
        if airframe.adds_nothing:
            return floquet.monodromy(rotor, omega, rtol)

        def a_of_t(t):  # one time or an array of them
            return coupled_state_matrix(rotor, airframe, omega * np.asarray(t), omega)

        try:
            return floquet.magnus_monodromy(a_of_t, self.period, rtol)
        except RuntimeError:
            return floquet.ltp_monodromy(a_of_t, self.period, self.n, rtol)

    def is_physical(self, delta) -> bool:
        """Whether ``delta`` (p,) leaves every perturbed property >= 0 (:meth:`perturbed_rotor` builds it)."""
        delta = self._check_delta(delta)
        return all(bool(np.all(v >= 0.0)) for v in self._perturbed_values(delta).values())

    def sample_azimuths(self, n_h: int) -> np.ndarray:
        """Blade-1 azimuths ``omega k h`` (rad) at the start of the ``n_h`` sub-intervals, shape ``(n_h,)``."""
        if int(n_h) != n_h or n_h < 1:
            raise ValueError(f"n_h: the number of sub-intervals must be a positive integer, got {n_h}")
        return 2.0 * np.pi * np.arange(int(n_h)) / int(n_h)

    def switched_monodromy(self, delta, n_h: int) -> np.ndarray:
        """Switched monodromy ``R_a(Delta)`` with ``A_p`` held at the start of each of ``n_h``
        sub-intervals; ``delta`` (..., p) -> (..., n, n)."""
        delta = self._check_delta(delta)
        a, b, c, _ = self.matrices(self.sample_azimuths(n_h))
        return _switched_closed_loop(a, b, c, None, delta, self.period / n_h)

    def monodromy(self, delta, rtol: float = 1e-10) -> np.ndarray:
        """Monodromy ``R(Delta)`` by accurate integration of the closed loop (any real ``delta``, also
        below -1 where :meth:`perturbed_rotor` would have a negative property); shape ``(n, n)``."""
        delta = self._check_delta(delta)
        if delta.ndim != 1:
            raise ValueError(f"delta: expected shape ({self.p},), got {delta.shape}")
        return floquet.ltp_monodromy(lambda t: self.closed_loop(self.omega * t, delta), self.period, self.n, rtol)

    def _check_delta(self, delta) -> np.ndarray:
        delta = np.asarray(delta, dtype=float)
        if delta.ndim == 0 or delta.shape[-1] != self.p:
            raise ValueError(f"delta: expected shape (..., {self.p}) (one value per channel {self.channels}), "
                             f"got {delta.shape}")
        if not np.all(np.isfinite(delta)):
            raise ValueError("delta: values must be finite")
        return delta


def _close(a, b, c, delta) -> np.ndarray:
    """``a + b diag(delta) c`` for stacks ``a`` (S..., n, n), ``b`` (S..., n, p), ``c`` (S..., p, n) and
    ``delta`` (Q..., p); shape ``Q... + S... + (n, n)``."""
    stack_dims = a.ndim - 2
    scale = delta.reshape(delta.shape[:-1] + (1,) * stack_dims + (1, delta.shape[-1]))
    return a + (b * scale) @ c


def _switched_closed_loop(a, b, c, d, delta, h) -> np.ndarray:
    """Switched monodromies of the closed loops of the sampled ``a`` (n_h, n, n), ``b`` (n_h, n, p),
    ``c`` (n_h, p, n), ``d`` (n_h, p, p) or None (zero), for ``delta`` (..., p) -> (..., n, n)."""
    n_h, n, p = a.shape[0], a.shape[-1], b.shape[-1]
    flat = delta.reshape(-1, p)
    out = np.empty((flat.shape[0], n, n))
    # A_p chunk by chunk: the whole (points, n_h, n, n) stack can take gigabytes.
    per_chunk = max(1, floquet.BATCH_CHUNK_MATRICES // int(n_h))
    for start in range(0, flat.shape[0], per_chunk):
        part = slice(start, start + per_chunk)
        closed = _close(a, b, c, flat[part]) if d is None else _close_with_feedthrough(a, b, c, d, flat[part])
        out[part] = floquet.switched_monodromy(closed, h)
    return out.reshape(delta.shape[:-1] + (n, n))


def _close_with_feedthrough(a, b, c, d, delta) -> np.ndarray:
    """``a + b Delta (I - d Delta)^-1 c`` with the shapes of :func:`_close` (``d`` (S..., p, p)).
    Raises ValueError where ``I - d Delta`` is singular (an ill-posed LFT)."""
    stack_dims = a.ndim - 2
    scale = delta.reshape(delta.shape[:-1] + (1,) * stack_dims + (1, delta.shape[-1]))
    try:
        feedback = np.linalg.solve(np.eye(delta.shape[-1]) - d * scale, c)
    except np.linalg.LinAlgError:
        raise ValueError("delta: I - D Delta is singular for some delta (ill-posed LFT)") from None
    return a + (b * scale) @ feedback


class PeriodicLFT:
    """Any uncertain periodic linear system as an LFT, with the interface of :class:`UncertainLTP`
    (what :mod:`grstab.lifting`, :mod:`grstab.margin` and the stability maps use).

    ``system`` implements the uncertain-system protocol of :mod:`grstab.systems`: ``name``,
    ``n_states``, ``period`` (its time unit), ``channels`` (names of the ``p`` real scalars
    ``delta_j``) and ``lft_matrices(t)`` -> ``(A, B, C, D)`` at times ``t`` (shape (m,)), stacked
    ``(m, n, n)``, ``(m, n, p)``, ``(m, p, n)``, ``(m, p, p)``. The closed loop is
    ``A_p(t, Delta) = A + B Delta (I - D Delta)^-1 C``.

    The "azimuth" arguments of :class:`UncertainLTP` become the phase ``2 pi t / T`` (rad), which
    is the rotor's azimuth when ``T = 2 pi / Omega``; ``omega = 2 pi / T``.
    """

    uncertain = "lft"
    blades: tuple[int, ...] = ()

    def __init__(self, system):
        self.system = system
        self.n = int(system.n_states)
        self.period = float(system.period)
        if not (np.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f"period: must be finite and positive, got {system.period}")
        self.omega = 2.0 * np.pi / self.period
        names = tuple(str(name) for name in system.channels)
        if not names:
            raise ValueError(f"system {system.name!r}: no uncertain channels (an LFT needs at least one)")
        self.channels = tuple((name, j) for j, name in enumerate(names))
        self.p = len(names)
        a, b, c, d = self.matrices(np.zeros(1))
        shapes = ((1, self.n, self.n), (1, self.n, self.p), (1, self.p, self.n), (1, self.p, self.p))
        if tuple(x.shape for x in (a, b, c, d)) != shapes:
            raise ValueError(f"system {system.name!r}: lft_matrices gave shapes {[x.shape for x in (a, b, c, d)]}, "
                             f"expected {list(shapes)}")
        self._has_feedthrough = bool(np.any(d))

    def matrices(self, phase):
        """``(A, B, C, D)`` at phase ``2 pi t / T`` (rad, shape (m,) or scalar); shapes as in
        :meth:`UncertainLTP.matrices`."""
        phase = np.asarray(phase, dtype=float)
        t = phase.reshape(-1) * (self.period / (2.0 * np.pi))
        return tuple(np.asarray(x, dtype=float).reshape(phase.shape + np.shape(x)[1:])
                     for x in self.system.lft_matrices(t))

    def sample_azimuths(self, n_h: int) -> np.ndarray:
        """Phases ``2 pi k / n_h`` (rad) at the start of the ``n_h`` sub-intervals, shape ``(n_h,)``."""
        return UncertainLTP.sample_azimuths(self, n_h)

    def closed_loop(self, phase, delta) -> np.ndarray:
        """``A_p = A + B Delta (I - D Delta)^-1 C`` at ``phase``; ``delta`` (p,) or (..., p) ->
        ``delta.shape[:-1] + phase.shape + (n, n)``."""
        delta = self._check_delta(delta)
        a, b, c, d = self.matrices(phase)
        return _close_with_feedthrough(a, b, c, d, delta) if self._has_feedthrough else _close(a, b, c, delta)

    def switched_monodromy(self, delta, n_h: int) -> np.ndarray:
        """Switched monodromy ``R_a(Delta)``, ``A_p`` held at the start of each of ``n_h``
        sub-intervals; ``delta`` (..., p) -> (..., n, n)."""
        delta = self._check_delta(delta)
        a, b, c, d = self.matrices(self.sample_azimuths(n_h))
        return _switched_closed_loop(a, b, c, d if self._has_feedthrough else None, delta, self.period / n_h)

    def monodromy(self, delta, rtol: float = 1e-10) -> np.ndarray:
        """Monodromy ``R(Delta)`` of the closed loop by accurate integration (DOP853); shape ``(n, n)``."""
        delta = self._check_delta(delta)
        if delta.ndim != 1:
            raise ValueError(f"delta: expected shape ({self.p},), got {delta.shape}")
        scale = 2.0 * np.pi / self.period
        return floquet.ltp_monodromy(lambda t: self.closed_loop(scale * t, delta), self.period, self.n, rtol)

    def _check_delta(self, delta) -> np.ndarray:
        return UncertainLTP._check_delta(self, delta)
