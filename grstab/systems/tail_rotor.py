"""A tail-rotor blade in flap and pitch with pitch-flap coupling (delta_3) and a freeplay in the
pitch link: a nonlinear system whose freeplay turns a stable blade into a limit cycle.

**What this is, and what it is not.** Tamer and Masarati (JAHS 2016, eqs. 20-22, Table 3) analyse
a Lynx tail-rotor blade with pitch-flap coupling and control-system freeplay (hyperbolic freeplay
law, ``delta_FP = 0.10 deg``, ``delta_3`` from 0 to 45 deg) and find a zero largest LCE (a limit
cycle) with freeplay and ``delta_3 > 0``, exponential stability without freeplay. Their equations
and their Table 3 were **not available** to this project; the model below is derived here from
standard rigid-blade dynamics, and its parameters are **assumptions** typical of a small
articulated tail rotor, not the Lynx data. What it shares with the paper is the mechanism and the
freeplay size; numbers from it are this model's, not the paper's.

**Model** (derived in docs/systems.md). Rigid blade on a flap hinge at the rotor axis (rotating
flap frequency ``nu_beta``) and a feathering bearing; chordwise centre of gravity ``x_I`` aft of the
feathering axis, which is also the aerodynamic centre (quarter chord); nondimensional time = azimuth
``psi``, inertias divided by the flap inertia ``I_b``, stiffnesses by ``I_b Omega^2``. Coordinates
``q = [beta, theta]`` (flap up, pitch nose up, perturbations from trim, rad), state
``x = [beta, theta, beta', theta']``::

    [ 1    -i_x ] q'' + [ nu_beta^2   -i_x ] q = Q_aero + Q_link + Q_damp
    [-i_x   i_f ]       [ -i_x         i_f ]

- the mass and centrifugal matrices follow from the kinetic energy of the rotating rigid blade
  (``i_f = I_f / I_b`` feathering inertia with its propeller moment, ``i_x = I_x / I_b`` with
  ``I_x = int r x dm``, ``x`` aft);
- ``Q_aero = [gamma M_beta, 0]``: quasi-steady strip theory, uniform inflow, the flap moment of
  the flapping example (Johnson, *Helicopter Theory*, section 5.21) with its pitch term,
  ``M_beta = theta (1/8 + mu/3 sin psi + mu^2/4 sin^2 psi) - beta' (1/8 + mu/6 sin psi)
  - beta (mu/6 cos psi + mu^2/8 sin 2 psi)``; no aerodynamic pitch moment (centre on the axis);
- ``Q_link = -k_theta f(u) [tan delta_3, 1]``: the pitch link, a spring ``k_theta`` acting through
  the freeplay ``f`` on the link coordinate ``u = theta + tan(delta_3) beta`` (flapping up at a
  fixed link lowers the pitch: the delta_3 hinge), the same potential giving the flap and pitch
  moments; ``k_theta = i_f (omega_theta^2 - 1)`` from the engaged pitch frequency ``omega_theta``
  (per rev, at ``delta_3 = 0``);
- ``Q_damp = [0, -c_theta theta']``, ``c_theta = 2 zeta_theta i_f omega_theta`` (control system);
- freeplay law, a hyperbolic regularisation of the dead band ``|u| < delta_FP`` (zero force inside,
  ``u -/+ delta_FP`` outside) with ``eps = epsilon delta_FP``:
  ``f(u) = u + (sqrt((u - delta_FP)^2 + eps^2) - sqrt((u + delta_FP)^2 + eps^2)) / 2``;
  ``delta_FP = 0`` gives ``f(u) = u`` exactly (no freeplay: a linear system).

The freeplay is centred on the trim (an unloaded link). Assumed parameters (defaults): ``gamma = 4``,
``nu_beta = 1``, ``i_f = 0.006``, ``i_x = 0.008`` (centre of gravity about 0.5 % of the radius aft
of the feathering axis), ``omega_theta = 4`` per rev, ``zeta_theta = 0.04``, ``mu = 0`` (hover: an
autonomous system), ``delta_fp_deg = 0.1`` (the paper's value), ``epsilon = 0.1``.

With the link engaged (no freeplay) the blade is stable for every ``delta_3`` in 0-45 deg; for a
partly engaged link (an effective stiffness between about 2 % and 20 % of ``k_theta``) it flutters
once ``delta_3`` exceeds about 10 deg: the freeplay makes the effective stiffness depend on the
amplitude, and the blade settles on the limit cycle where it crosses that band's upper edge.
"""
from __future__ import annotations

import math

import numpy as np

from .base import SystemDescriptionError, scalar_or_stack

PARAMETERS = {
    "delta3_deg": (30.0, "pitch-flap coupling angle delta_3, deg"),
    "delta_fp_deg": (0.1, "freeplay half-width delta_FP of the pitch link, deg (0: none)"),
    "epsilon": (0.1, "freeplay law regularisation eps / delta_FP"),
    "gamma": (4.0, "Lock number (assumed)"),
    "nu_beta": (1.0, "rotating flap frequency, per rev (assumed)"),
    "i_f": (0.006, "feathering inertia / flap inertia (assumed)"),
    "i_x": (0.008, "flap-pitch product of inertia / flap inertia, CG aft > 0 (assumed)"),
    "omega_theta": (4.0, "engaged pitch frequency at delta_3 = 0, per rev (assumed)"),
    "zeta_theta": (0.04, "control-system damping ratio of the pitch mode (assumed)"),
    "mu": (0.0, "advance ratio (0: hover, autonomous)"),
}


def freeplay_force(u, delta: float, eps: float) -> np.ndarray:
    """The hyperbolic freeplay law ``f(u)`` (rad -> rad of effective link deflection)."""
    u = np.asarray(u, dtype=float)
    return u + 0.5 * (np.sqrt((u - delta) ** 2 + eps**2) - np.sqrt((u + delta) ** 2 + eps**2))


def freeplay_slope(u, delta: float, eps: float) -> np.ndarray:
    """``df/du`` of :func:`freeplay_force`."""
    u = np.asarray(u, dtype=float)
    if delta == 0.0 and eps == 0.0:
        return np.ones_like(u)
    return 1.0 + 0.5 * ((u - delta) / np.sqrt((u - delta) ** 2 + eps**2)
                        - (u + delta) / np.sqrt((u + delta) ** 2 + eps**2))


class TailRotorFreeplay:
    """The tail-rotor blade of the module docstring; ``x = [beta, theta, beta', theta']`` (rad,
    rad per rad of azimuth), period ``2 pi`` (one revolution), exponents per radian of azimuth."""

    n_states = 4
    period = 2.0 * np.pi
    time_unit = "rad (azimuth)"
    channels: tuple[str, ...] = ()

    def __init__(self, **parameters):
        unknown = sorted(set(parameters) - set(PARAMETERS))
        if unknown:
            raise SystemDescriptionError(f"{unknown[0]}: unknown parameter; known: {', '.join(PARAMETERS)}")
        values = {key: float(parameters.get(key, default)) for key, (default, _) in PARAMETERS.items()}
        for key, value in values.items():
            if not np.isfinite(value):
                raise SystemDescriptionError(f"{key}: must be finite, got {value}")
        if not 0.0 <= values["delta3_deg"] < 90.0:
            raise SystemDescriptionError(f"delta3_deg: must be in [0, 90), got {values['delta3_deg']}")
        for key in ("delta_fp_deg", "epsilon", "mu", "zeta_theta"):
            if values[key] < 0.0:
                raise SystemDescriptionError(f"{key}: must be >= 0, got {values[key]}")
        for key in ("gamma", "nu_beta", "i_f"):
            if values[key] <= 0.0:
                raise SystemDescriptionError(f"{key}: must be positive, got {values[key]}")
        if values["omega_theta"] <= 1.0:
            raise SystemDescriptionError(f"omega_theta: must exceed 1 per rev (the propeller moment alone), "
                                         f"got {values['omega_theta']}")
        if values["i_x"] ** 2 >= values["i_f"]:
            raise SystemDescriptionError("i_x, i_f: the mass matrix needs i_x^2 < i_f")
        if values["delta_fp_deg"] > 0.0 and values["epsilon"] == 0.0:
            raise SystemDescriptionError("epsilon: must be positive with freeplay (the law is smooth only for eps > 0)")
        self.parameters = values
        self.name = ("tail_rotor_freeplay(delta3_deg={delta3_deg:g}, delta_fp_deg={delta_fp_deg:g}, "
                     "epsilon={epsilon:g})").format(**values)
        self.k_p = float(np.tan(np.deg2rad(values["delta3_deg"])))
        self.delta = float(np.deg2rad(values["delta_fp_deg"]))
        self.eps = values["epsilon"] * self.delta
        i_f, i_x = values["i_f"], values["i_x"]
        self.k_theta = i_f * (values["omega_theta"] ** 2 - 1.0)
        self.c_theta = 2.0 * values["zeta_theta"] * i_f * values["omega_theta"]
        mass = np.array([[1.0, -i_x], [-i_x, i_f]])
        self._mass_inv = np.linalg.inv(mass)
        self._stiffness = np.array([[values["nu_beta"] ** 2, -i_x], [-i_x, i_f]])
        self._link = np.array([self.k_p, 1.0])
        self._stiffness_rows, self._mass_inv_rows = self._stiffness.tolist(), self._mass_inv.tolist()
        self._gamma, self._mu = values["gamma"], values["mu"]
        self.linear = self.delta == 0.0
        # a pitch disturbance of 1 deg: the freeplay is crossed (a flap-only start at small delta_3
        # can decay into the dead band, where the blade is stable: see docs/systems.md)
        self.initial_state = np.array([0.0, np.deg2rad(1.0), 0.0, 0.0])
        self.lce_settings = {"periods": 150, "transient_periods": 150, "steps_per_period": 256}
        # LCEs in coordinates of comparable size: beta and theta, their rates per rev of the modes
        self.state_scale = np.array([1.0, 1.0, 1.0, 1.0 / values["omega_theta"]])

    def _aero(self, psi):
        """Flap aerodynamic coefficients at azimuth ``psi``: (theta, beta', beta) factors of gamma M_beta."""
        g, mu = self.parameters["gamma"], self.parameters["mu"]
        s, c = np.sin(psi), np.cos(psi)
        return (g * (1.0 / 8.0 + mu / 3.0 * s + mu**2 / 4.0 * s**2), g * (1.0 / 8.0 + mu / 6.0 * s),
                g * (mu / 6.0 * c + mu**2 / 8.0 * np.sin(2.0 * psi)))

    def rhs(self, t, x) -> np.ndarray:
        """``x'`` for a scalar azimuth ``t`` and ``x`` (..., 4)."""
        x = np.asarray(x, dtype=float)
        if x.shape == (4,):
            return np.array(self._rhs_one(float(t), *x.tolist()))
        q, qd = x[..., :2], x[..., 2:]
        a_theta, a_rate, a_beta = self._aero(float(t))
        u = q[..., 1] + self.k_p * q[..., 0]
        link = self.k_theta * freeplay_force(u, self.delta, self.eps)
        forces = -q @ self._stiffness.T
        forces[..., 0] += a_theta * q[..., 1] - a_rate * qd[..., 0] - a_beta * q[..., 0]
        forces[..., 1] -= self.c_theta * qd[..., 1]
        forces -= link[..., None] * self._link
        return np.concatenate([qd, forces @ self._mass_inv.T], axis=-1)

    def _rhs_one(self, t, beta, theta, beta_d, theta_d):
        """:meth:`rhs` for one state in plain floats (the RK4 loop calls it four times a step)."""
        g, mu = self._gamma, self._mu
        s = math.sin(t)
        a_theta = g * (0.125 + mu / 3.0 * s + 0.25 * mu * mu * s * s)
        a_rate = g * (0.125 + mu / 6.0 * s)
        a_beta = g * (mu / 6.0 * math.cos(t) + 0.125 * mu * mu * math.sin(2.0 * t)) if mu else 0.0
        u = theta + self.k_p * beta
        d, e = self.delta, self.eps
        link = self.k_theta * (u + 0.5 * (math.sqrt((u - d) ** 2 + e * e) - math.sqrt((u + d) ** 2 + e * e)))
        (k11, k12), (k21, k22) = self._stiffness_rows
        f_beta = -k11 * beta - k12 * theta + a_theta * theta - a_rate * beta_d - a_beta * beta - self.k_p * link
        f_theta = -k21 * beta - k22 * theta - self.c_theta * theta_d - link
        (m11, m12), (m21, m22) = self._mass_inv_rows
        return beta_d, theta_d, m11 * f_beta + m12 * f_theta, m21 * f_beta + m22 * f_theta

    def jacobian(self, t, x) -> np.ndarray:
        """``df/dx`` at azimuths ``t`` (m,) and states ``x`` (m, 4); shape (m, 4, 4)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = np.asarray(x, dtype=float).reshape(t.shape + (4,))
        slope = freeplay_slope(x[:, 1] + self.k_p * x[:, 0], self.delta, self.eps)
        return self._linear_part(t, slope)

    def _linear_part(self, t, slope) -> np.ndarray:
        a_theta, a_rate, a_beta = self._aero(t)
        stiffness = np.broadcast_to(self._stiffness, t.shape + (2, 2)).copy()
        stiffness += (self.k_theta * slope)[:, None, None] * np.outer(self._link, self._link)
        stiffness[:, 0, 0] += a_beta
        stiffness[:, 0, 1] -= a_theta
        damping = np.zeros(t.shape + (2, 2))
        damping[:, 0, 0] = a_rate
        damping[:, 1, 1] = self.c_theta
        out = np.zeros(t.shape + (4, 4))
        out[:, 0, 2] = out[:, 1, 3] = 1.0
        out[:, 2:, :2] = -self._mass_inv @ stiffness
        out[:, 2:, 2:] = -self._mass_inv @ damping
        return out

    def state_matrix(self, t) -> np.ndarray:
        """The linearisation at the equilibrium ``x = 0`` (link slope ``f'(0)``)."""
        def build(ts):
            return self._linear_part(ts, np.full(ts.shape, float(freeplay_slope(0.0, self.delta, self.eps))))
        return scalar_or_stack(t, build)

    def engaged_matrix(self, stiffness_fraction: float, t=0.0) -> np.ndarray:
        """``A`` with the link stiffness scaled by ``stiffness_fraction`` (the describing-function
        view of the freeplay: an effective stiffness between 0 and ``k_theta``); (4, 4)."""
        return self._linear_part(np.atleast_1d(float(t)), np.array([float(stiffness_fraction)]))[0]


def make(**parameters) -> TailRotorFreeplay:
    return TailRotorFreeplay(**parameters)
