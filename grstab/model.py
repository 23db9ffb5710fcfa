"""The ground-resonance rotor model: N blades on lead-lag hinges, rotating frame, hub on springs.

This is the one definition of the model (spec 01-rotor-model.md), used by the simulator, the
monitor and every analysis. Coordinates ``q = [x, y, phi_1 .. phi_N]`` (hub displacement in m,
inertial frame; blade lag angles in rad, rotating frame), state ``s = [q, q']`` of length
``2 (N + 2)``. Blade k sits at azimuth ``psi_k = psi + 2 pi (k - 1) / N``.

A varying rotor speed (a governor's hunting, a run-up) adds the ``Omega'`` terms of the rotating
frame (derived in docs/model.md, checked against a computer-algebra Lagrangian in
tests/test_model_speed_change.py): every blade feels the inertial lag moment
``(J_k + a S_k) Omega'`` (its inertia about the hinge *and* the tangential acceleration of the
hinge at offset ``a``), and the hub rows gain ``-Omega' S_k phi_k cos psi_k`` (x) and
``-Omega' S_k phi_k sin psi_k`` (y), the tangential acceleration of the lagged blades' centres of
mass. ``Omega`` itself enters as the speed at the instant: the equations hold at every instant,
not only at a steady speed.

Functions take the blade-1 azimuth ``psi`` (rad), the rotor speed ``omega`` (rad/s) and, where a
speed change matters, its rate ``omega_rate`` (rad/s^2; 0, the default, is a constant speed);
``psi`` may be an array of shape ``(m,)``, in which case matrices come back stacked, shape
``(m, n, n)``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack

DAMPER_LAWS = ("linear", "saturated")


class RotorDescriptionError(ValueError):
    """A rotor description is invalid; the message names the offending field."""


@dataclass(frozen=True)
class Rotor:
    """Physical parameters of the rotor on its landing gear (SI units).

    Per-blade fields are arrays of shape ``(N,)``. ``lag_damping`` is the linear damper
    coefficient ``C_k`` for a ``"linear"`` blade and the zero-rate slope ``C_L`` for a
    ``"saturated"`` one. ``damper_chi_bar`` (N m s^2/rad^2) and ``damper_v_limit`` (rad/s) only
    matter for saturated blades. A removed damper is ``lag_damping = 0`` (and ``chi_bar = 0``).
    """

    name: str
    static_moment: np.ndarray  # S_k, kg m
    inertia: np.ndarray  # J_k about the hinge, kg m^2
    lag_stiffness: np.ndarray  # K_k, N m/rad
    lag_damping: np.ndarray  # C_k or C_L, N m s/rad
    hinge_offset: float  # a, m
    hub_mass: np.ndarray  # [M_x, M_y], kg, blades included
    hub_damping: np.ndarray  # [C_x, C_y], N s/m
    hub_stiffness: np.ndarray  # [K_x, K_y], N/m
    omega_nominal: float  # rad/s
    damper_law: tuple[str, ...] = ()
    damper_chi_bar: np.ndarray = field(default_factory=lambda: np.zeros(0))
    damper_v_limit: float = np.deg2rad(1.0)

    def __post_init__(self):
        # The blade count is the length of the first per-blade field given as a list; scalars
        # apply to every blade.
        sizes = [np.size(getattr(self, f)) for f in ("static_moment", "inertia", "lag_stiffness", "lag_damping")
                 if np.ndim(getattr(self, f)) > 0]
        n = sizes[0] if sizes else 1
        if n < 1:
            raise RotorDescriptionError("static_moment: a rotor needs at least one blade")
        for name in ("static_moment", "inertia", "lag_stiffness", "lag_damping"):
            object.__setattr__(self, name, _per_blade(getattr(self, name), n, name))
        if not self.damper_law:
            object.__setattr__(self, "damper_law", ("linear",) * n)
        object.__setattr__(self, "damper_law", tuple(self.damper_law))
        chi = np.zeros(n) if np.size(self.damper_chi_bar) == 0 else self.damper_chi_bar
        object.__setattr__(self, "damper_chi_bar", _per_blade(chi, n, "damper_chi_bar"))
        for name in ("hub_mass", "hub_damping", "hub_stiffness"):
            object.__setattr__(self, name, _per_blade(getattr(self, name), 2, name))
        validate(self)

    @property
    def n_blades(self) -> int:
        return self.static_moment.shape[0]

    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates, N + 2."""
        return self.n_blades + 2

    @property
    def n_states(self) -> int:
        """State length, 2 (N + 2)."""
        return 2 * self.n_dof

    @property
    def saturated(self) -> np.ndarray:
        """Boolean mask, shape (N,): blades with the saturated hydraulic damper."""
        return np.array([law == "saturated" for law in self.damper_law])

    def replace(self, **changes) -> "Rotor":
        return dataclasses.replace(self, **changes)

    def aged(self, stiffness_deviation=0.0, damping_deviation=0.0) -> "Rotor":
        """The rotor with relative per-blade deviations applied.

        ``K_k -> (1 + dK_k) K_k`` and, for the damper, ``C_k -> (1 + dC_k) C_k``; a saturated
        damper has both ``C_L`` and ``chi_bar`` scaled by ``(1 + dC_k)`` (``dC_k = -1``: damper lost).
        Scalars apply to every blade.
        """
        dk = _per_blade(stiffness_deviation, self.n_blades, "stiffness_deviation")
        dc = _per_blade(damping_deviation, self.n_blades, "damping_deviation")
        if np.any(dk < -1.0) or np.any(dc < -1.0):
            raise RotorDescriptionError("stiffness_deviation/damping_deviation: must be >= -1 (a property cannot go negative)")
        return self.replace(
            lag_stiffness=self.lag_stiffness * (1.0 + dk),
            lag_damping=self.lag_damping * (1.0 + dc),
            damper_chi_bar=self.damper_chi_bar * (1.0 + dc),
        )

    def with_damper(self, law: str, cl_ratio: float | None = None, chi_bar: float = 1.2203e6,
                    v_limit: float = np.deg2rad(1.0)) -> "Rotor":
        """Every blade given the damper ``law``; for ``"saturated"``, ``C_L = cl_ratio * C_d``
        with ``C_d`` the current linear coefficient."""
        if law not in DAMPER_LAWS:
            raise RotorDescriptionError(f"damper_law: {law!r} is not one of {DAMPER_LAWS}")
        if law == "linear":
            return self.replace(damper_law=("linear",) * self.n_blades, damper_chi_bar=np.zeros(self.n_blades))
        if cl_ratio is None or not 0.0 <= cl_ratio <= 1.0:
            raise RotorDescriptionError(f"cl_ratio: must be in [0, 1] for the saturated damper, got {cl_ratio}")
        return self.replace(
            damper_law=("saturated",) * self.n_blades,
            lag_damping=cl_ratio * self.lag_damping,
            damper_chi_bar=np.full(self.n_blades, chi_bar),
            damper_v_limit=v_limit,
        )

    def deviations_from(self, nominal: "Rotor") -> tuple[np.ndarray, np.ndarray]:
        """Relative (dK, dC) of this rotor against ``nominal``, per blade (0 where nominal is 0)."""
        return (_relative(self.lag_stiffness, nominal.lag_stiffness),
                _relative(self.lag_damping, nominal.lag_damping))


def _relative(value, reference):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(reference != 0.0, value / np.where(reference != 0.0, reference, 1.0) - 1.0, 0.0)


def _per_blade(value, n, name) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise RotorDescriptionError(f"{name}: expected {n} values, got shape {arr.shape}")
    return arr.copy()


def validate(rotor: Rotor) -> None:
    """Raise RotorDescriptionError naming the first invalid field of ``rotor``."""
    n = rotor.n_blades
    checks = [
        ("static_moment", rotor.static_moment, "positive", lambda v: v > 0),
        ("inertia", rotor.inertia, "positive", lambda v: v > 0),
        ("lag_stiffness", rotor.lag_stiffness, "non-negative", lambda v: v >= 0),
        ("lag_damping", rotor.lag_damping, "non-negative", lambda v: v >= 0),
        ("damper_chi_bar", rotor.damper_chi_bar, "non-negative", lambda v: v >= 0),
        ("hub_mass", rotor.hub_mass, "positive", lambda v: v > 0),
        ("hub_damping", rotor.hub_damping, "non-negative", lambda v: v >= 0),
        ("hub_stiffness", rotor.hub_stiffness, "non-negative", lambda v: v >= 0),
        ("hinge_offset", np.atleast_1d(rotor.hinge_offset), "non-negative", lambda v: v >= 0),
        ("omega_nominal", np.atleast_1d(rotor.omega_nominal), "non-negative", lambda v: v >= 0),
        ("damper_v_limit", np.atleast_1d(rotor.damper_v_limit), "positive", lambda v: v > 0),
    ]
    for name, values, word, ok in checks:
        if not np.all(np.isfinite(values)) or not np.all(ok(values)):
            raise RotorDescriptionError(f"{name}: must be finite and {word}, got {np.asarray(values).tolist()}")
    if len(rotor.damper_law) != n:
        raise RotorDescriptionError(f"damper_law: expected {n} entries, got {len(rotor.damper_law)}")
    for law in rotor.damper_law:
        if law not in DAMPER_LAWS:
            raise RotorDescriptionError(f"damper_law: {law!r} is not one of {DAMPER_LAWS}")
    # M(t) is positive definite iff its Schur complement on the hub block is: the hub masses
    # must exceed what the blades' static moments take away (J_k M_x > sum S_k^2 sin^2 ...).
    # The worst case over azimuth is checked on the bound sum S_k^2 / J_k.
    blade_share = np.sum(rotor.static_moment**2 / rotor.inertia)
    if np.any(rotor.hub_mass <= blade_share):
        raise RotorDescriptionError(
            f"hub_mass: {rotor.hub_mass.tolist()} kg must exceed sum(S_k^2/J_k) = {blade_share:.6g} kg, "
            "otherwise the mass matrix M(t) is singular")


# --- the equations of motion -------------------------------------------------------------------

def blade_azimuths(rotor: Rotor, psi) -> np.ndarray:
    """Azimuth of every blade, rad, shape ``psi.shape + (N,)``."""
    n = rotor.n_blades
    return np.asarray(psi, dtype=float)[..., None] + 2.0 * np.pi * np.arange(n) / n


def ltp_matrices(rotor: Rotor, psi, omega: float, omega_rate=0.0):
    """Mass, gyroscopic/damping and stiffness matrices ``M(psi), G(psi), K(psi)`` of
    ``M q'' + G q' + K q = F - [0, 0, (J_k + a S_k) omega_rate]`` (linear dampers at their
    zero-rate slope; :func:`speed_change_moment` is the blade rows' forcing).

    ``omega_rate`` (rad/s^2, broadcast like ``omega``) enters the hub rows of ``K``. Returns three
    arrays of shape ``psi.shape + (N+2, N+2)`` in kg, N s/m, N/m (blade rows in the matching
    angular units).
    """
    psi_k = blade_azimuths(rotor, psi)
    shape = psi_k.shape[:-1]
    n = rotor.n_dof
    s_sin = rotor.static_moment * np.sin(psi_k)
    s_cos = rotor.static_moment * np.cos(psi_k)
    blades = np.arange(2, n)

    mass = np.zeros(shape + (n, n))
    mass[..., 0, 0] = rotor.hub_mass[0]
    mass[..., 1, 1] = rotor.hub_mass[1]
    mass[..., blades, blades] = rotor.inertia
    mass[..., 0, 2:] = -s_sin
    mass[..., 1, 2:] = s_cos
    mass[..., 2:, 0] = -s_sin
    mass[..., 2:, 1] = s_cos

    damping = np.zeros(shape + (n, n))
    damping[..., 0, 0] = rotor.hub_damping[0]
    damping[..., 1, 1] = rotor.hub_damping[1]
    damping[..., blades, blades] = rotor.lag_damping
    damping[..., 0, 2:] = -2.0 * omega * s_cos
    damping[..., 1, 2:] = -2.0 * omega * s_sin

    stiffness = np.zeros(shape + (n, n))
    stiffness[..., 0, 0] = rotor.hub_stiffness[0]
    stiffness[..., 1, 1] = rotor.hub_stiffness[1]
    stiffness[..., blades, blades] = rotor.lag_stiffness + rotor.hinge_offset * rotor.static_moment * omega**2
    stiffness[..., 0, 2:] = omega**2 * s_sin - omega_rate * s_cos
    stiffness[..., 1, 2:] = -(omega**2) * s_cos - omega_rate * s_sin
    return mass, damping, stiffness


def speed_change_moment(rotor: Rotor, omega_rate) -> np.ndarray:
    """The inertial lag moment of a speed change, ``(J_k + a S_k) omega_rate`` in N m, shape
    ``omega_rate.shape + (N,)``: it stands on the left of every blade equation (a speed-up,
    ``omega_rate > 0`` in rad/s^2, drives the blades to lag back)."""
    return np.asarray(omega_rate, dtype=float)[..., None] * (rotor.inertia + rotor.hinge_offset * rotor.static_moment)


def first_order(mass, damping, stiffness) -> np.ndarray:
    """``A = [[0, I], [-M^-1 K, -M^-1 G]]`` from stacked second-order matrices."""
    n = mass.shape[-1]
    minv_k = np.linalg.solve(mass, stiffness)
    minv_g = np.linalg.solve(mass, damping)
    a = np.zeros(mass.shape[:-2] + (2 * n, 2 * n))
    a[..., :n, n:] = np.eye(n)
    a[..., n:, :n] = -minv_k
    a[..., n:, n:] = -minv_g
    return a


def state_matrix(rotor: Rotor, psi, omega: float) -> np.ndarray:
    """The LTP state matrix ``A(psi)`` of ``s' = A s`` linearised at rest, shape ``psi.shape + (2n, 2n)``."""
    return first_order(*ltp_matrices(rotor, psi, omega))


def force_input_matrix(rotor: Rotor, psi) -> np.ndarray:
    """``B_F(psi)`` (shape ``psi.shape + (2n, 2)``): how hub forces ``[F_x, F_y]`` (N) enter ``s'``."""
    mass, _, _ = ltp_matrices(rotor, psi, 0.0)
    n = rotor.n_dof
    select = np.zeros((n, 2))
    select[0, 0] = select[1, 1] = 1.0
    b = np.zeros(mass.shape[:-2] + (2 * n, 2))
    b[..., n:, :] = np.linalg.solve(mass, np.broadcast_to(select, mass.shape[:-2] + (n, 2)))
    return b


def damper_moment(rotor: Rotor, lag_rate) -> np.ndarray:
    """Lag damper moments ``f_k(phi_k')`` in N m, shape like ``lag_rate`` (..., N).

    Linear blades: ``C_k v``. Saturated blades (spec 1): ``chi v|v| + C_L v`` below ``v_L``,
    ``sign(v) chi_bar v_L^2`` above, with ``chi = chi_bar - C_L / v_L``.
    """
    v = np.asarray(lag_rate, dtype=float)
    linear = rotor.lag_damping * v
    if not rotor.saturated.any():
        return linear
    v_l = rotor.damper_v_limit
    chi = rotor.damper_chi_bar - rotor.lag_damping / v_l
    inside = chi * v * np.abs(v) + rotor.lag_damping * v
    saturated = np.where(np.abs(v) < v_l, inside, np.sign(v) * rotor.damper_chi_bar * v_l**2)
    return np.where(rotor.saturated, saturated, linear)


def damper_slope(rotor: Rotor, lag_rate) -> np.ndarray:
    """``d f_k / d phi_k'`` in N m s/rad, shape like ``lag_rate``."""
    v = np.asarray(lag_rate, dtype=float)
    linear = np.broadcast_to(rotor.lag_damping, v.shape)
    if not rotor.saturated.any():
        return linear.copy()
    v_l = rotor.damper_v_limit
    chi = rotor.damper_chi_bar - rotor.lag_damping / v_l
    saturated = np.where(np.abs(v) < v_l, 2.0 * chi * np.abs(v) + rotor.lag_damping, 0.0)
    return np.where(rotor.saturated, saturated, linear)


def _split(rotor: Rotor, state):
    s = np.asarray(state, dtype=float)
    n = rotor.n_dof
    return s[..., :n], s[..., n:]


def accelerations(rotor: Rotor, state, psi: float, omega: float, force=(0.0, 0.0), omega_rate: float = 0.0) -> np.ndarray:
    """``q''`` of the nonlinear model (nonlinear damper law), shape ``(N+2,)``.

    ``state`` has shape (2n,); ``force`` is the hub force ``[F_x, F_y]`` in N; ``omega_rate``
    the speed's rate in rad/s^2.
    """
    q, qd = _split(rotor, state)
    mass, damping, stiffness = ltp_matrices(rotor, psi, omega, omega_rate)
    n = rotor.n_dof
    blades = np.arange(2, n)
    damping = damping.copy()
    damping[blades, blades] = 0.0
    rhs = -stiffness @ q - damping @ qd
    rhs[2:] -= damper_moment(rotor, qd[2:]) + speed_change_moment(rotor, omega_rate)
    rhs[:2] += np.asarray(force, dtype=float)
    return np.linalg.solve(mass, rhs)


def state_derivative(rotor: Rotor, state, psi: float, omega: float, force=(0.0, 0.0), omega_rate: float = 0.0) -> np.ndarray:
    """``s'`` of the nonlinear model, shape (2n,)."""
    _, qd = _split(rotor, state)
    return np.concatenate([qd, accelerations(rotor, state, psi, omega, force, omega_rate)])


def jacobian(rotor: Rotor, state, psi, omega: float, omega_rate=0.0) -> np.ndarray:
    """``d s' / d s`` along a trajectory: the LTP ``A`` with each blade's damper replaced by its
    local slope at the current lag rate. ``state`` (..., 2n), ``psi`` (...), ``omega`` (rad/s)
    and ``omega_rate`` (rad/s^2) broadcast like ``psi[..., None]`` -> (..., 2n, 2n)."""
    _, qd = _split(rotor, state)
    mass, damping, stiffness = ltp_matrices(rotor, psi, omega, omega_rate)
    n = rotor.n_dof
    blades = np.arange(2, n)
    damping[..., blades, blades] = damper_slope(rotor, qd[..., 2:])
    return first_order(mass, damping, stiffness)


def mechanical_energy(rotor: Rotor, state, psi: float, omega: float) -> float:
    """Kinetic plus potential energy in the rotating-frame sense, J: ``q'^T M q' / 2 + q^T K_s q / 2``
    with ``K_s`` the symmetric part of ``K``. Conserved without damping for a non-rotating rotor."""
    q, qd = _split(rotor, state)
    mass, _, stiffness = ltp_matrices(rotor, psi, omega)
    k_sym = 0.5 * (stiffness + stiffness.T)
    return 0.5 * qd @ mass @ qd + 0.5 * q @ k_sym @ q


class AgedDynamics:
    """``accelerations(rotor.aged(dK, dC), state, psi, omega, force)`` fast, for one base rotor and
    azimuth, speed, force and aging deviations that change from call to call (the simulator's
    inner loop: no Rotor is rebuilt and no matrix is assembled per call).

    This is not a second model: every coefficient is read off :func:`ltp_matrices` and
    :func:`damper_moment`, using how they depend on their arguments: the matrices are first
    harmonics in ``psi`` (``X0 + Xs sin psi + Xc cos psi``), polynomials of degree 2 in ``omega``,
    linear in ``omega_rate`` and in the lag stiffnesses and linear damper coefficients; :meth:`Rotor.aged` scales
    each saturated damper's moment by ``1 + dC_k``. The constructor checks the result against
    :func:`accelerations` at a test point and raises ``RuntimeError`` if the model no longer has
    that structure.
    """

    _TEST_TOLERANCE = 1e-9  # relative, for the constructor's check

    def __init__(self, rotor: Rotor):
        self.rotor = rotor
        n, nb = rotor.n_dof, rotor.n_blades
        psi3 = np.array([0.0, 0.5 * np.pi, np.pi])
        # Linear dampers stay in G; saturated ones enter through damper_moment.
        self._saturated = rotor.saturated.astype(float)
        nonlinear = 2 + np.flatnonzero(rotor.saturated)

        def harmonics(x):  # x: (3 azimuths psi3, ...) -> (3 [const, sin, cos], ...)
            const = 0.5 * (x[0] + x[2])
            return np.stack([const, x[1] - const, 0.5 * (x[0] - x[2])])

        def coupling(r, psi, omega, omega_rate=0.0):  # [K | G] (n, 2n) without the saturated dampers
            _, damping, stiffness = ltp_matrices(r, psi, omega, omega_rate)
            damping[..., nonlinear, nonlinear] = 0.0
            return np.concatenate([stiffness, damping], axis=-1)

        mass, _, _ = ltp_matrices(rotor, psi3, 0.0)
        self._mass = harmonics(mass).reshape(3, n * n)  # [const, sin, cos] x (n n)
        at0, plus, minus = (harmonics(coupling(rotor, psi3, omega)) for omega in (0.0, 1.0, -1.0))
        per_rate = harmonics(coupling(rotor, psi3, 0.0, 1.0)) - at0
        powers = np.stack([at0, 0.5 * (plus - minus), 0.5 * (plus + minus) - at0, per_rate])  # (1, omega, omega^2, omega')
        self._coupling = powers.reshape(12 * n, 2 * n)
        self._coupling_constant_speed = self._coupling[:9 * n]  # without the omega' rows
        self._speed_change = speed_change_moment(rotor, 1.0)  # per unit omega_rate, N m
        # Aging: -[dK, dC] @ (self._aging @ state), from the change of [K | G] per unit K_k and C_k
        # times the nominal values (zero for saturated dampers, scaled in accelerations()).
        blank = rotor.replace(lag_stiffness=np.zeros(nb), lag_damping=np.zeros(nb))
        base = coupling(blank, 0.0, 0.0)
        unit = np.stack([coupling(blank.replace(lag_stiffness=e), 0.0, 0.0) - base for e in np.eye(nb)]
                        + [coupling(blank.replace(lag_damping=e), 0.0, 0.0) - base for e in np.eye(nb)])
        self._aging = unit * np.concatenate([rotor.lag_stiffness, rotor.lag_damping])[:, None, None]
        self._n = n
        self._check()

    def accelerations(self, state, psi: float, omega: float, force, stiffness_deviation,
                      damping_deviation, omega_rate: float = 0.0) -> np.ndarray:
        """``q''`` (shape ``(N+2,)``) of ``rotor.aged(stiffness_deviation, damping_deviation)``.

        ``state`` (2n,), ``psi`` (rad), ``omega`` (rad/s) and ``omega_rate`` (rad/s^2) scalars,
        ``force`` (2,) in N, the deviations arrays of shape ``(N,)`` (no broadcasting here: this is
        the hot path).
        """
        n = self._n
        s, c = math.sin(psi), math.cos(psi)
        trig = np.array([1.0, s, c])
        aging = np.concatenate([stiffness_deviation, damping_deviation]) @ (self._aging @ state)
        if omega_rate == 0.0:  # a constant speed: the rate's rows and forcing cost nothing
            weights = np.concatenate([trig, omega * trig, omega * omega * trig])
            rhs = -(weights @ (self._coupling_constant_speed @ state).reshape(9, n) + aging)
        else:
            weights = np.concatenate([trig, omega * trig, omega * omega * trig, omega_rate * trig])
            rhs = -(weights @ (self._coupling @ state).reshape(12, n) + aging)
            rhs[2:] -= omega_rate * self._speed_change
        if self._saturated.any():
            rhs[2:] -= self._saturated * (1.0 + damping_deviation) * damper_moment(self.rotor, state[n + 2:])
        rhs[:2] += force
        # M(psi) is symmetric positive definite (validate() guarantees it): Cholesky solve.
        _, q_ddot, info = lapack.dposv((trig @ self._mass).reshape(n, n), rhs)
        if info != 0:
            raise np.linalg.LinAlgError(f"AgedDynamics: mass matrix not positive definite at psi={psi} (info {info})")
        return q_ddot

    def _check(self) -> None:
        rotor, nb = self.rotor, self.rotor.n_blades
        rng = np.random.default_rng(12345)
        state = rng.standard_normal(rotor.n_states) * 1e-2
        # lag rates on both sides of the saturated damper's limit
        state[self._n + 2:] = rotor.damper_v_limit * np.linspace(-2.0, 2.0, nb) * rng.uniform(0.5, 1.0, nb)
        dk, dc = rng.uniform(-0.5, 0.5, nb), rng.uniform(-1.0, 0.5, nb)
        psi, omega, force = 1.234, 1.1 * rotor.omega_nominal + 1.0, np.array([123.0, -45.0])
        omega_rate = 0.05 * omega + 1.0
        fast = self.accelerations(state, psi, omega, force, dk, dc, omega_rate)
        reference = accelerations(rotor.aged(dk, dc), state, psi, omega, force, omega_rate)
        if not np.allclose(fast, reference, rtol=self._TEST_TOLERANCE, atol=self._TEST_TOLERANCE * np.abs(reference).max()):
            raise RuntimeError("AgedDynamics: the model no longer decomposes as assumed; "
                               f"max difference {np.abs(fast - reference).max():.3g}")


# --- the airframe: what the hub sits on beyond the two linear gear springs ---------------------

@dataclass(frozen=True)
class AirframeMode:
    """An airframe mode coupled to the hub (a fuselage roll or pitch mode seen at the hub): a modal
    mass on a spring and damper attached to the hub along a horizontal direction.

    With ``k = mass (2 pi frequency_hz)^2`` (N/m), ``c = 2 damping_ratio mass (2 pi frequency_hz)``
    (N s/m) and ``d = (cos direction, sin direction)``, the force between hub and mode is
    ``k (d . r - z) + c (d . r' - z')`` (N, ``r`` the hub displacement, ``z`` the mode's
    displacement along ``d``, m); the hub feels ``-d`` times it, the mode ``+`` it.
    """

    frequency_hz: float  # natural frequency with the hub held fixed, Hz (> 0)
    damping_ratio: float  # dimensionless (>= 0)
    mass: float  # modal mass, kg (> 0)
    direction: float = 0.0  # rad, the hub direction it couples to, from x towards y

    def __post_init__(self):
        for name, ok, word in (("frequency_hz", lambda v: v > 0.0, "positive"),
                               ("damping_ratio", lambda v: v >= 0.0, "non-negative"),
                               ("mass", lambda v: v > 0.0, "positive"),
                               ("direction", lambda v: True, "a number")):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and ok(value)):
                raise RotorDescriptionError(f"airframe mode {name}: must be finite and {word}, got {value!r}")
            object.__setattr__(self, name, float(value))

    @property
    def stiffness(self) -> float:
        """``k = m (2 pi f)^2``, N/m."""
        return self.mass * (2.0 * math.pi * self.frequency_hz) ** 2

    @property
    def damping(self) -> float:
        """``c = 2 zeta m (2 pi f)``, N s/m."""
        return 2.0 * self.damping_ratio * self.mass * 2.0 * math.pi * self.frequency_hz

    @property
    def unit_direction(self) -> np.ndarray:
        """``d = (cos a, sin a)``, shape (2,)."""
        return np.array([math.cos(self.direction), math.sin(self.direction)])


@dataclass(frozen=True)
class Airframe:
    """What the hub sits on beyond the rotor model's two orthogonal linear gear springs.

    - ``gear_axis_angle`` (rad): the gear's principal axes, from x towards y; ``Rotor.hub_stiffness[i]``
      and ``Rotor.hub_damping[i]`` act along axis ``i``, so the hub's gear matrices are
      ``R diag(K) R^T`` and ``R diag(C) R^T`` (``R`` the rotation by the angle);
    - ``gear_hardening`` (1/m^2, shape (2,)): per principal axis ``i``, the gear force is
      ``K_i (r_i + h_i r_i^3)`` with ``r_i`` the hub displacement along that axis (a tyre or oleo
      that stiffens with deflection; the damping stays linear). It vanishes in the linearisation
      at rest, so only the nonlinear simulation feels it;
    - ``modes``: :class:`AirframeMode` s, each one more coordinate ``z_j`` (m) after the rotor's.

    ``Airframe()`` is exactly the rotor model (no change at all).
    """

    gear_axis_angle: float = 0.0
    gear_hardening: np.ndarray = field(default_factory=lambda: np.zeros(2))
    modes: tuple[AirframeMode, ...] = ()

    def __post_init__(self):
        if not (isinstance(self.gear_axis_angle, (int, float, np.floating, np.integer))
                and math.isfinite(self.gear_axis_angle)):
            raise RotorDescriptionError(f"gear_axis_angle: must be a finite number (rad), got {self.gear_axis_angle!r}")
        object.__setattr__(self, "gear_axis_angle", float(self.gear_axis_angle))
        hardening = _per_blade(self.gear_hardening, 2, "gear_hardening")  # one per principal axis
        if not np.all(np.isfinite(hardening)) or np.any(hardening < 0.0):
            raise RotorDescriptionError(f"gear_hardening: must be finite and non-negative (1/m^2), got {hardening.tolist()}")
        object.__setattr__(self, "gear_hardening", hardening)
        modes = tuple(self.modes)
        if not all(isinstance(mode, AirframeMode) for mode in modes):
            raise RotorDescriptionError(f"modes: expected AirframeMode entries, got {[type(m).__name__ for m in modes]}")
        object.__setattr__(self, "modes", modes)

    @property
    def n_modes(self) -> int:
        """Number of airframe modes M (extra coordinates)."""
        return len(self.modes)

    @property
    def adds_nothing(self) -> bool:
        """True when this airframe changes nothing: gear axes along x/y, no hardening, no mode."""
        return self.gear_axis_angle == 0.0 and not self.gear_hardening.any() and not self.modes

    def replace(self, **changes) -> "Airframe":
        return dataclasses.replace(self, **changes)

    def gear_rotation(self) -> np.ndarray:
        """``R`` (2, 2): columns are the gear's principal axes in the x/y frame."""
        c, s = math.cos(self.gear_axis_angle), math.sin(self.gear_axis_angle)
        return np.array([[c, -s], [s, c]])


def coupled_ltp_matrices(rotor: Rotor, airframe: Airframe, psi, omega: float, omega_rate=0.0):
    """Mass, damping and stiffness matrices of the rotor on ``airframe``, linearised at rest
    (the gear hardening drops out), for coordinates ``[x, y, phi_1 .. phi_N, z_1 .. z_M]``
    (hub m, lag rad, mode displacements m): :func:`ltp_matrices` with the hub's gear block
    replaced by ``R diag(K) R^T`` / ``R diag(C) R^T`` and each mode's spring and damper between
    the hub (along ``d_j``) and its mass ``m_j``. The blade rows' forcing is
    :func:`speed_change_moment` as for the rotor alone.

    Shapes ``psi.shape + (N+2+M, N+2+M)``; ``Airframe()`` returns :func:`ltp_matrices` itself.
    """
    matrices = ltp_matrices(rotor, psi, omega, omega_rate)
    if airframe.adds_nothing:
        return matrices
    n, n_modes = rotor.n_dof, airframe.n_modes
    rotation = airframe.gear_rotation()
    mass, damping, stiffness = (np.zeros(m.shape[:-2] + (n + n_modes, n + n_modes)) for m in matrices)
    for big, small, gear in ((mass, matrices[0], None), (damping, matrices[1], rotor.hub_damping),
                             (stiffness, matrices[2], rotor.hub_stiffness)):
        big[..., :n, :n] = small
        if gear is not None:
            big[..., :2, :2] = rotation @ np.diag(gear) @ rotation.T
    for j, mode in enumerate(airframe.modes):
        z, d = n + j, mode.unit_direction
        mass[..., z, z] = mode.mass
        for big, coefficient in ((damping, mode.damping), (stiffness, mode.stiffness)):
            big[..., :2, :2] += coefficient * np.outer(d, d)
            big[..., :2, z] = big[..., z, :2] = -coefficient * d
            big[..., z, z] = coefficient
    return mass, damping, stiffness


def coupled_state_matrix(rotor: Rotor, airframe: Airframe, psi, omega: float) -> np.ndarray:
    """The LTP state matrix of the rotor on ``airframe`` linearised at rest, state
    ``[q, z, q', z']``, shape ``psi.shape + (2(N+2+M), 2(N+2+M))``."""
    return first_order(*coupled_ltp_matrices(rotor, airframe, psi, omega))


class AirframeCoupling:
    """What ``airframe`` adds to the rotor model's equations, as a force on the hub and the
    modes' accelerations: the coupled equations are the rotor's (:func:`accelerations`) with the
    hub force ``F + hub_force`` and ``z'' = mode_acceleration``.

    The linear part is read off :func:`coupled_ltp_matrices` (its difference from
    :func:`ltp_matrices`, which does not depend on azimuth or speed); the gear hardening adds
    ``-R (K_i h_i r_i^3)_i`` with ``r_i = (R^T r)_i``. Fast (the simulator's inner loop): the
    input is the sub-vector ``[r, z, r', z']`` of shape ``(2 (2 + M),)``.
    """

    def __init__(self, rotor: Rotor, airframe: Airframe):
        self.rotor, self.airframe = rotor, airframe
        n, n_modes = rotor.n_dof, airframe.n_modes
        rows = np.concatenate([[0, 1], n + np.arange(n_modes)]).astype(int)
        coupled = coupled_ltp_matrices(rotor, airframe, 0.0, 0.0)
        alone = [np.zeros_like(coupled[0]) for _ in range(3)]
        for big, small in zip(alone, ltp_matrices(rotor, 0.0, 0.0)):
            big[:n, :n] = small
        # generalised force on [r, z] per unit [r, z, r', z'] (N/m, N s/m)
        self._linear = -np.concatenate([(coupled[2] - alone[2])[np.ix_(rows, rows)],
                                        (coupled[1] - alone[1])[np.ix_(rows, rows)]], axis=1)
        self._inverse_mass = 1.0 / np.array([mode.mass for mode in airframe.modes])
        self._rotation = airframe.gear_rotation()
        self._hardening = rotor.hub_stiffness * airframe.gear_hardening  # K_i h_i, N/m^3
        self._hardened = bool(self._hardening.any())
        self.n_modes = n_modes

    def forces(self, hub_and_modes) -> tuple[np.ndarray, np.ndarray]:
        """``(hub_force (2,) in N, mode_acceleration (M,) in m/s^2)`` at ``[r, z, r', z']``."""
        generalised = self._linear @ hub_and_modes
        hub_force = generalised[:2]
        if self._hardened:
            along = self._rotation.T @ hub_and_modes[:2]
            hub_force = hub_force - self._rotation @ (self._hardening * along**3)
        return hub_force, generalised[2:] * self._inverse_mass

    def hardening_stiffness(self, hub) -> np.ndarray:
        """The gear hardening's tangent stiffness at hub displacement ``hub`` (..., 2): shape
        (..., 2, 2), N/m, ``R diag(3 K_i h_i r_i^2) R^T``."""
        along = np.asarray(hub, dtype=float) @ self._rotation  # (R^T r)_i
        tangent = 3.0 * self._hardening * along**2
        return np.einsum("ij,...j,kj->...ik", self._rotation, tangent, self._rotation)


def _split_coupled(rotor: Rotor, airframe: Airframe, state):
    """``[q, z, q', z']`` -> rotor state ``[q, q']`` and ``[r, z, r', z']``."""
    s = np.asarray(state, dtype=float)
    n, m = rotor.n_dof, airframe.n_modes
    rotor_state = np.concatenate([s[..., :n], s[..., n + m:2 * n + m]], axis=-1)
    hub_and_modes = np.concatenate([s[..., :2], s[..., n:n + m], s[..., n + m:n + m + 2], s[..., 2 * n + m:]], axis=-1)
    return rotor_state, hub_and_modes


def coupled_accelerations(rotor: Rotor, airframe: Airframe, state, psi: float, omega: float, force=(0.0, 0.0),
                          omega_rate: float = 0.0) -> np.ndarray:
    """``[q'', z'']`` (shape ``(N+2+M,)``) of the nonlinear rotor (nonlinear damper law) on
    ``airframe`` (gear hardening included); ``state`` is ``[q, z, q', z']`` (2(N+2+M),), ``force``
    the hub excitation ``[F_x, F_y]`` in N, ``omega_rate`` rad/s^2."""
    rotor_state, hub_and_modes = _split_coupled(rotor, airframe, state)
    hub_force, mode_acceleration = AirframeCoupling(rotor, airframe).forces(hub_and_modes)
    q_ddot = accelerations(rotor, rotor_state, psi, omega, np.asarray(force, dtype=float) + hub_force, omega_rate)
    return np.concatenate([q_ddot, mode_acceleration])


def coupled_state_derivative(rotor: Rotor, airframe: Airframe, state, psi: float, omega: float,
                             force=(0.0, 0.0), omega_rate: float = 0.0) -> np.ndarray:
    """``s'`` of the nonlinear coupled model, state ``[q, z, q', z']``, shape (2(N+2+M),)."""
    n_coordinates = rotor.n_dof + airframe.n_modes
    rates = np.asarray(state, dtype=float)[n_coordinates:]
    return np.concatenate([rates, coupled_accelerations(rotor, airframe, state, psi, omega, force, omega_rate)])


def coupled_jacobian(rotor: Rotor, airframe: Airframe, state, psi, omega: float, omega_rate=0.0) -> np.ndarray:
    """``d s' / d s`` of the coupled model along a trajectory (state ``[q, z, q', z']``, shape
    (..., 2(N+2+M))): :func:`coupled_state_matrix` with each blade's damper at its local slope
    and the gear hardening's tangent stiffness; ``psi`` (...) -> (..., 2(N+2+M), 2(N+2+M))."""
    s = np.asarray(state, dtype=float)
    n, m = rotor.n_dof, airframe.n_modes
    mass, damping, stiffness = coupled_ltp_matrices(rotor, airframe, psi, omega, omega_rate)
    shape = np.broadcast_shapes(np.shape(psi), s.shape[:-1])
    mass, damping, stiffness = (np.broadcast_to(x, shape + x.shape[-2:]).copy() for x in (mass, damping, stiffness))
    blades = np.arange(2, n)
    damping[..., blades, blades] = damper_slope(rotor, s[..., n + m + 2:2 * n + m])
    stiffness[..., :2, :2] += AirframeCoupling(rotor, airframe).hardening_stiffness(s[..., :2])
    return first_order(mass, damping, stiffness)
