"""Between full μ checks: the margin to first order, and the time until it is gone.

A full check (:func:`grstab.margin.mu_margin`) around the rotor identified at its time gives the
margin ``m`` (the smallest ``||delta||_inf`` that destabilises it, deviations of one uncertain set
in fractions of the design values: ``reference`` = the preset nominal) and the destabilising
``delta*``. The stability boundary near ``delta*`` is, to first order, the hyperplane
``g . (delta - delta*) = 0`` with ``g`` the gradient of the lifted closed loop's spectral radius at
``delta*`` (:func:`grstab.margin.spectral_radius_gradient`; ``g`` points towards instability).
A rotor identified later sits at ``delta_now = d - d_check`` in the check's coordinates (``d``:
the deviations against the preset nominal, the same units), and its inf-norm distance to that
hyperplane is (``delta*`` at the vertex ``m sign(g)``, where the worst case of these problems is)::

    margin_now = m - g . delta_now / ||g||_1

(negative past the boundary). With the identified rates ``d'``
(:class:`grstab.identify.IdentificationResult`, only the significant ones are nonzero),
``margin_now`` changes at ``margin_rate = -g . d' / ||g||_1`` per s, and the forecast is
``time_to_instability = margin_now / -margin_rate`` when the margin falls significantly
(``-margin_rate > rate_sigma * std``), else ``inf``; its standard deviation is the delta-method
``sqrt((s_m / r)^2 + (m s_r / r^2)^2)`` from the deviations' and rates' standard deviations
(blades independent). ``time_to_error`` is the same down to the ERROR threshold.
The first-order margin is only as good as the hyperplane: the monitor runs a new full check when
the identified rotor has moved (:mod:`grstab.scheduling`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BoundaryPlane:
    """The linearised stability boundary of one full check (picklable, made in the μ worker).

    ``uncertain``: ``"stiffness"`` or ``"damping"``; ``blades`` (p,) 0-based; ``margin``: the
    check's margin ``m``; ``normal`` (p,): ``g``, the spectral radius's gradient in ``delta`` at
    ``delta*``; ``deviation`` (N,): the identified deviations of that set the check was made
    around (relative to the preset nominal).
    """

    uncertain: str
    blades: tuple[int, ...]
    margin: float
    normal: np.ndarray
    deviation: np.ndarray


@dataclass(frozen=True)
class MarginForecast:
    """The margin of one uncertain set now, and when it will be gone.

    ``margin``: first-order margin now (relative; < 0: past the boundary); ``margin_std``: its
    1-sigma uncertainty; ``margin_rate`` (1/s) and ``margin_rate_std``; ``time_to_instability_s``
    and ``time_to_instability_std_s`` (s; both ``inf`` when the margin is not falling
    significantly); ``time_to_error_s``: until the margin is below ``margin_error`` (0 when it is
    already; ``inf`` when not falling); ``driving_blade``: 1-based blade whose deviation since the
    check takes the most margin (``g_k delta_now,k``; 0: none takes any).
    """

    uncertain: str
    margin: float
    margin_std: float
    margin_rate: float
    margin_rate_std: float
    time_to_instability_s: float
    time_to_instability_std_s: float
    time_to_error_s: float
    driving_blade: int = 0

    @property
    def falling(self) -> bool:
        return math.isfinite(self.time_to_instability_s)


def _set_values(identified, uncertain: str):
    if uncertain == "stiffness":
        return (identified.stiffness_deviation, identified.stiffness_std, identified.stiffness_rate,
                identified.stiffness_rate_std)
    return (identified.damping_deviation, identified.damping_std, identified.damping_rate,
            identified.damping_rate_std)


def forecast(plane: BoundaryPlane, identified, margin_error: float, rate_sigma: float = 3.0) -> MarginForecast:
    """The first-order margin of ``plane``'s set for the rotor ``identified`` now
    (:class:`grstab.identify.IdentificationResult`), and its forecast (see the module docstring)."""
    dev, dev_std, rate, rate_std = (np.asarray(a, dtype=float)[list(plane.blades)]
                                    for a in _set_values(identified, plane.uncertain))
    g = plane.normal
    delta_now = dev - plane.deviation[list(plane.blades)]
    scale = float(np.sum(np.abs(g)))
    if not math.isfinite(plane.margin):
        return MarginForecast(plane.uncertain, plane.margin, math.nan, 0.0, math.nan, math.inf, math.inf, math.inf)
    weight = g / scale  # - d margin / d d_k
    margin = plane.margin - float(weight @ delta_now)
    loss = g * delta_now  # the margin each blade's change since the check takes
    driving = int(plane.blades[int(np.argmax(loss))]) + 1 if np.max(loss) > 0.0 else 0
    margin_std = float(np.sqrt(np.sum((weight * dev_std) ** 2)))
    finite_rate_std = np.where(np.isfinite(rate_std), rate_std, 0.0)
    margin_rate = -float(weight @ rate)
    margin_rate_std = float(np.sqrt(np.sum((weight * finite_rate_std) ** 2)))
    falling = margin_rate < 0.0 and -margin_rate > rate_sigma * margin_rate_std
    if not falling:
        return MarginForecast(plane.uncertain, margin, margin_std, margin_rate, margin_rate_std, math.inf, math.inf,
                              0.0 if margin < margin_error else math.inf, driving)
    speed = -margin_rate
    remaining = max(margin, 0.0)
    t_inst = remaining / speed
    t_std = math.hypot(margin_std / speed, remaining * margin_rate_std / speed**2)
    t_err = max(margin - margin_error, 0.0) / speed
    return MarginForecast(plane.uncertain, margin, margin_std, margin_rate, margin_rate_std, t_inst, t_std, t_err,
                          driving)


def boundary_plane(rotor, omega: float, uncertain: str, blades, n_h: int, method: str, result,
                   deviation, reference=None, airframe=None) -> BoundaryPlane | None:
    """The :class:`BoundaryPlane` of a finished :func:`grstab.margin.mu_margin` ``result`` for
    ``rotor`` (the identified rotor it was made around; ``deviation`` (N,) its identified
    deviations of ``uncertain``; ``reference``: the rotor the check's deviations are fractions
    of, and ``airframe`` the airframe it sits on, as given to ``mu_margin``), or None when the
    check found no destabilising deviation."""
    from .lft import UncertainLTP  # heavy; in the worker
    from .lifting import discretize_ltp
    from .margin import spectral_radius_gradient

    worst = np.asarray(result.worst_delta, dtype=float)
    if worst.size == 0 or not np.all(np.isfinite(worst)):
        return None
    disc = discretize_ltp(UncertainLTP(rotor, omega, uncertain, list(blades), reference, airframe), n_h, method)
    _, gradient = spectral_radius_gradient(disc, worst)
    if not np.all(np.isfinite(gradient)) or not np.any(gradient != 0.0):
        return None
    return BoundaryPlane(uncertain, tuple(int(b) for b in blades), float(result.margin), gradient,
                         np.asarray(deviation, dtype=float).copy())


@dataclass(frozen=True)
class TrajectoryCheck:
    """Between full checks: the identified rotor, and where its significant rates take it, by
    accurate Floquet (:func:`trajectory_check`). ``multiplier_now``: largest multiplier modulus of
    the identified rotor; ``multiplier_at`` ((horizon s, modulus), ...) of the rotor moved along its
    rates by each horizon (empty: no significant rate)."""

    multiplier_now: float
    multiplier_at: tuple[tuple[float, float], ...] = ()

    def unstable_within(self) -> float:
        """The shortest horizon (s) at which the moved rotor is unstable: 0 when the identified rotor
        already is, ``inf`` when none is."""
        if self.multiplier_now >= 1.0:
            return 0.0
        return min((h for h, m in self.multiplier_at if m >= 1.0), default=math.inf)


def moved_rotor(nominal, identified, tau_s: float, rate_sigma: float = 3.0):
    """``identified.rotor`` moved by ``tau_s`` s along the significant identified rates
    (``|rate| > rate_sigma * rate_std``), each in fractions of the ``nominal`` values per s
    (a property is kept >= 0)."""
    rotor = identified.rotor

    def significant(rate, rate_std):
        return np.where(_significant(rate, rate_std, rate_sigma), rate, 0.0)

    stiffness = significant(identified.stiffness_rate, identified.stiffness_rate_std) * tau_s
    damping = significant(identified.damping_rate, identified.damping_rate_std) * tau_s
    return rotor.replace(lag_stiffness=np.maximum(rotor.lag_stiffness + stiffness * nominal.lag_stiffness, 0.0),
                         lag_damping=np.maximum(rotor.lag_damping + damping * nominal.lag_damping, 0.0),
                         damper_chi_bar=np.maximum(rotor.damper_chi_bar + damping * nominal.damper_chi_bar, 0.0))


def _significant(value, std, sigma: float) -> np.ndarray:
    """Mask: ``|value| > sigma * std`` where ``std`` is finite."""
    value, std = np.asarray(value, dtype=float), np.asarray(std, dtype=float)
    return np.isfinite(std) & (np.abs(value) > sigma * std)


def _any_significant(pairs, sigma: float) -> bool:
    return any(bool(np.any(_significant(v, s, sigma))) for v, s in pairs)


def has_significant_rate(identified, rate_sigma: float = 3.0) -> bool:
    """Whether any identified stiffness or damping rate is beyond ``rate_sigma`` of its std."""
    return _any_significant(((identified.stiffness_rate, identified.stiffness_rate_std),
                             (identified.damping_rate, identified.damping_rate_std)), rate_sigma)


def has_significant_change(identified, sigma: float = 3.0) -> bool:
    """Whether any identified deviation from the design values, or any rate, is beyond ``sigma`` of
    its std: otherwise the identified rotor is the design one within its noise, whose stability
    the full checks already bound, and a trajectory check would add nothing."""
    return has_significant_rate(identified, sigma) or _any_significant(
        ((identified.stiffness_deviation, identified.stiffness_std),
         (identified.damping_deviation, identified.damping_std)), sigma)


def trajectory_check(nominal, identified, omega: float, horizons_s, rate_sigma: float = 3.0) -> TrajectoryCheck:
    """The :class:`TrajectoryCheck` of ``identified`` (an :class:`grstab.identify.IdentificationResult`)
    at speed ``omega`` (rad/s): accurate Floquet of its rotor, and, when a rate is significant, of
    that rotor moved by each of ``horizons_s`` (s). About 30 ms per rotor (12 states): cheap enough
    to run at every rate update, so the level does not wait for a full check, and independent of
    the last check's linearised boundary (which a drift can leave behind: the worst case of an
    inf-norm margin can switch to another vertex)."""
    from . import floquet

    def largest(rotor) -> float:
        return float(floquet.max_multiplier(floquet.monodromy(rotor, omega)))

    now = largest(identified.rotor)
    if now >= 1.0 or not has_significant_rate(identified, rate_sigma):
        return TrajectoryCheck(now)
    at = []
    for horizon in sorted(horizons_s):
        modulus = largest(moved_rotor(nominal, identified, horizon, rate_sigma))
        at.append((float(horizon), modulus))
        if modulus >= 1.0:
            break  # the longer horizons are no less unstable along a monotone drift
    return TrajectoryCheck(now, tuple(at))
