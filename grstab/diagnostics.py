"""Health levels of the monitor (REP-107 style): pure logic, no ROS.

Levels are the ``diagnostic_msgs/DiagnosticStatus`` bytes: ``OK = 0``, ``WARN = 1``,
``ERROR = 2``, ``STALE = 3``. Three kinds of status come out, each a :class:`Status`:

``gr_monitor: stability`` (the overall stability level)
    STALE  no accepted rotor-state sample for ``stale_timeout_s``, or no estimate yet (warming up);
    ERROR  the converged largest LCE > ``lce_error`` (1/s); or a margin check says the identified
           rotor is already unstable (``floquet_max_multiplier_nominal >= 1``); or the smallest
           margin (the last check's, carried to the rotor identified now to first order, see
           :mod:`grstab.forecast`) < ``margin_error``; or the forecast puts the margin at 0 within
           ``forecast_error_s``; or the trajectory check (accurate Floquet of the identified
           rotor, and of it moved along its rates) is unstable now or within ``forecast_error_s``;
           or the measured motion grows exponentially (diverging), unless a converged LCE reads
           clearly stable (then WARN); or it stopped growing but stays grown (held:
           :mod:`grstab.divergence`) with linear dampers or at the sensors' full scale; the LCE
           and margins count against measured growth only while the identification runs (not on
           the nominal rotor of a paused one);
    WARN   the smallest margin < ``margin_warn``; or the forecast puts it at 0 within
           ``forecast_warn_s``; or the trajectory within ``forecast_warn_s``; or the converged
           largest LCE > ``-lce_warn`` (approaching 0); or the LCE reads a limit cycle; or, with
           saturated dampers, the motion stays grown after a growth, not clipped (a limit
           cycle); or the newest margin is older than ``margin_max_age_s`` of data time (checks
           failing or timing out);
    OK     otherwise.
``gr_monitor: blade N`` (1-based)
    A deviation is *significant* when ``|d| > blade_sigma * std``. ERROR: a significant stiffness
    or damping deviation with ``|d| >= blade_deviation_error``; WARN: one with
    ``|d| >= blade_deviation_warn`` that has held for ``blade_warn_hold_s`` of data time without a
    break (:class:`BladeWarnHold`: in nominal noisy data a 3-sigma excursion of one of a rotor's 8
    estimates comes every few minutes but is short, docs/detection.md lists the longest of each
    nominal run; an aging blade's deviation stays). The default hold is one identification window:
    estimates less than a window apart share most of their data, so a finding that lasts a window
    rests on data no estimate before it saw. OK otherwise; STALE before any identification data.
``gr_monitor: landing gear``
    The identified gear (:mod:`grstab.gear_identify`) along its principal axes (x, y: the axes
    nearer x and y; their angle from x/y with its sigma): WARN for a significant (beyond
    ``gear_sigma`` standard deviations) stiffness or damping deviation of an axis of at least
    ``gear_deviation_warn``, and WARN "hub model does not fit the data: <test>" when the last
    margin check's goodness-of-fit test rejected the hub model (the margins then keep the nominal
    gear); OK otherwise, naming an airframe mode the last check's order test found (its frequency,
    damping ratio, mass and direction: the margins then include it); STALE before any gear data
    (and while the hub rows cannot be formed: a channel absent).
``gr_monitor: input``
    STALE  no message at all for ``stale_timeout_s``;
    ERROR  messages arrive but none was accepted for ``stale_timeout_s``;
    WARN   a sample was rejected or a gap / time reset occurred within the last ``input_hold_s``
           of data time;
    OK     otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping, Sequence

import numpy as np

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
_SEVERITY = {OK: 0, STALE: 1, WARN: 2, ERROR: 3}  # how levels combine: the most severe wins

STABILITY = "gr_monitor: stability"
INPUT = "gr_monitor: input"
GEAR = "gr_monitor: landing gear"


def blade_status_name(blade: int) -> str:
    """Status name of the 0-based ``blade`` ("gr_monitor: blade 1" for blade 0)."""
    return f"gr_monitor: blade {blade + 1}"


@dataclass(frozen=True)
class Thresholds:
    """Level thresholds; margins and deviations are relative (0.05 = 5 %), LCEs in 1/s, times in s."""

    margin_warn: float = 0.05
    margin_error: float = 0.02
    lce_warn: float = 0.05
    lce_error: float = 0.05
    blade_deviation_warn: float = 0.1
    blade_deviation_error: float = 0.5
    blade_sigma: float = 3.0
    blade_warn_hold_s: float = 10.0  # one identification window (id_window_s): shorter findings rest on shared data
    stale_timeout_s: float = 2.0
    input_hold_s: float = 10.0
    forecast_warn_s: float = 30.0
    forecast_error_s: float = 10.0
    margin_max_age_s: float = 30.0
    gear_deviation_warn: float = 0.15  # a tyre's or oleo's change the margin feels (docs/gr_monitor.md#the-landing-gear)
    gear_sigma: float = 4.0  # the gear's windows are long and overlap: 4 sigma keeps noise out for hours

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{f.name}: must be a finite number >= 0, got {value!r}")
        if self.margin_error > self.margin_warn:
            raise ValueError(f"margin_error: must not exceed margin_warn ({self.margin_warn}), got {self.margin_error}")
        if self.blade_deviation_error < self.blade_deviation_warn:
            raise ValueError("blade_deviation_error: must be at least blade_deviation_warn "
                             f"({self.blade_deviation_warn}), got {self.blade_deviation_error}")
        if self.stale_timeout_s <= 0.0:
            raise ValueError(f"stale_timeout_s: must be positive, got {self.stale_timeout_s}")


@dataclass(frozen=True)
class Status:
    """One status: ``name``, ``level`` (OK/WARN/ERROR/STALE), one-line ``message`` and key/values."""

    name: str
    level: int
    message: str
    values: tuple[tuple[str, str], ...] = ()


def combine(levels: Sequence[int]) -> int:
    """The most severe level (ERROR > WARN > STALE > OK); OK for none."""
    return max(levels, key=_SEVERITY.__getitem__, default=OK)


def _for(age_s: float) -> str:
    """``"for 2.5 s"``, or ``"yet"`` when there never was one (``inf``)."""
    return f"for {age_s:.1f} s" if np.isfinite(age_s) else "yet"


def _fmt(value: float, spec: str = ".4g") -> str:
    return "nan" if value is None or np.isnan(value) else format(float(value), spec)  # inf stays "inf"


def stability_status(lce, margins: Mapping[str, object], valid_age_s: float, th: Thresholds,
                     saturated_dampers: bool = False, growth=None, worst_blade: int = 0,
                     trajectory=None, model_identified: bool = True, model_fit: str | None = None) -> Status:
    """The overall stability status.

    ``lce``: the latest window estimate (``exponents``, ``converged``, ``regime``) or None;
    ``margins``: uncertain set name -> latest margin (``margin``: now, to first order;
    ``floquet_max_multiplier_nominal``; ``forecast``: a :class:`grstab.forecast.MarginForecast` or
    None; ``age_s``: data time since the check's data), possibly empty; ``valid_age_s``: seconds
    since the last accepted sample (``inf`` if none yet). ``growth``: the measured growth
    (:class:`grstab.divergence.Growth`) or None; ``worst_blade``: 1-based blade the
    identification points at (0: none), named in a WARN/ERROR message. ``saturated_dampers``: the rotor has nonlinear
    dampers, whose margin is that of the equilibrium's linearisation (``C = C_L``): when that is
    unstable but the converged LCE says the motion is bounded (largest LCE <= ``lce_error``),
    the saturated dampers hold a limit cycle, which is a WARN, not an ERROR. ``trajectory``: the
    latest :class:`grstab.forecast.TrajectoryCheck` (accurate Floquet of the identified rotor and of
    it moved along its rates) or None: ERROR when it is unstable now or within
    ``forecast_error_s``, WARN within ``forecast_warn_s``. ``model_identified``: False while the
    identification is paused (saturated dampers without a measured lag rate, ``minimal``): the LCE
    and the margins then judge the nominal rotor, which is no evidence against measured growth.
    ``model_fit``: the model-adequacy tests' verdict (:attr:`grstab.adequacy.ModelFit.status`,
    None: not tested yet), published as ``model_fit``. While it is ``"misfit: <tests>"`` the
    margins are untrusted: the status is at least WARN "model does not fit the data: <tests>", and
    the findings of the model (LCE, margins, forecasts, trajectory) cannot raise ERROR; only the
    measured growth can (give ``model_identified`` False then, so the model does not contradict it).
    Held growth (:class:`grstab.divergence.Growth` ``held``) at the sensors' full scale
    (``clipped``) is an ERROR: the motion may be much larger. Otherwise it is a WARN with saturated
    dampers (a limit cycle) or where the LCE reads stable, else an ERROR (a linear rotor's motion
    cannot stay grown: something the model lacks holds it).
    """
    values = [("valid_sample_age_s", _fmt(valid_age_s, ".3f"))]
    if valid_age_s > th.stale_timeout_s:
        return Status(STABILITY, STALE, f"no valid rotor state {_for(valid_age_s)}", tuple(values))
    findings: list[tuple[int, str]] = []
    converged = lce is not None and lce.converged
    if lce is not None and lce.sample_count > 0:
        largest = float(lce.exponents[0])
        values += [("largest_lce_1_s", _fmt(largest)), ("lce_regime", lce.regime),
                   ("lce_converged", str(bool(lce.converged))), ("lce_window_s", _fmt(lce.window_s, ".3f"))]
    if converged:
        if largest > th.lce_error:
            findings.append((ERROR, f"largest LCE {largest:+.3g} 1/s > {th.lce_error:g}: unstable"))
        elif lce.regime == "limit_cycle":
            findings.append((WARN, f"limit cycle: largest LCE {largest:+.3g} 1/s is within tolerance of 0"))
        elif largest > -th.lce_warn:
            findings.append((WARN, f"largest LCE {largest:+.3g} 1/s is approaching 0 (> -{th.lce_warn:g})"))
    measured = len(findings)  # findings from here to `model_free_end`: the measured growth's
    if growth is not None:
        values += [("growth_rate_1_s", _fmt(growth.rate)), ("growth_rate_std_1_s", _fmt(growth.rate_std))]
        lce_stable = model_identified and converged and largest < -th.lce_warn
        # a randomly forced stable rotor can grow along a clean exponential for a few seconds now and
        # then (once in 2 h of nominal data): when both model-based checks read the rotor clearly
        # stable, such growth is no finding (its rate stays in the values)
        margins_stable = model_identified and bool(margins) and all(
            m.floquet_max_multiplier_nominal < 1.0 and m.margin >= th.margin_warn and m.age_s <= th.margin_max_age_s
            for m in margins.values())
        if growth.held:
            values.append(("growth_held_ratio", _fmt(growth.held_ratio, ".3g")))
        if (growth.diverging or growth.held) and lce_stable and margins_stable:
            values.append(("growth_contradicted", "True"))
        elif growth.held and growth.clipped:
            findings.append((ERROR, f"the motion grew {growth.held_ratio:.3g} times and stays at its lag-angle "
                                    "sensors' full scale (clipped): it may be much larger"))
        elif growth.held:
            held = (f"the motion grew and stays {growth.held_ratio:.3g} times its level before the growth: "
                    + ("a limit cycle held by the saturated dampers" if saturated_dampers else
                       "held by something the model lacks"))
            findings.append((WARN if saturated_dampers or lce_stable else ERROR, held))
        elif growth.diverging and lce_stable:
            findings.append((WARN, f"the motion grows at {growth.rate:+.3g} 1/s while the LCE reads "
                                   f"{largest:+.3g} 1/s (stable)"))
        elif growth.diverging:
            findings.append((ERROR, f"diverging: the motion grows at {growth.rate:+.3g} 1/s"))
    model_free_end = len(findings)
    if trajectory is not None:
        within = trajectory.unstable_within()
        values += [("trajectory_multiplier", _fmt(trajectory.multiplier_now, ".6f")),
                   ("trajectory_unstable_within_s", _fmt(within, ".1f"))]
        if within == 0.0:
            findings.append((ERROR, f"identified rotor unstable now: |multiplier| {trajectory.multiplier_now:.4f} >= 1 "
                                    "(Floquet between checks)"))
        elif within <= th.forecast_error_s:
            findings.append((ERROR, f"unstable within {within:g} s at the identified rates (Floquet)"))
        elif within <= th.forecast_warn_s:
            findings.append((WARN, f"unstable within {within:g} s at the identified rates (Floquet)"))
    soonest = None
    for name, result in sorted(margins.items()):
        values += [(f"margin_{name}", _fmt(result.margin)),
                   (f"max_multiplier_{name}", _fmt(result.floquet_max_multiplier_nominal, ".6f")),
                   (f"margin_{name}_age_s", _fmt(result.age_s, ".3f"))]
        if result.age_s > th.margin_max_age_s:
            findings.append((WARN, f"margin checks failing: the {name} margin is {result.age_s:.0f} s old "
                                   f"(> {th.margin_max_age_s:g} s)"))
        if result.floquet_max_multiplier_nominal >= 1.0 and saturated_dampers and converged \
                and largest <= th.lce_error:
            findings.append((WARN, f"limit cycle: the equilibrium is unstable (|multiplier| "
                                   f"{result.floquet_max_multiplier_nominal:.4f} >= 1 at C = C_L), the saturated "
                                   f"dampers bound the motion (largest LCE {largest:+.3g} 1/s)"))
            continue
        if result.floquet_max_multiplier_nominal >= 1.0:
            findings.append((ERROR, f"identified rotor unstable at the {name} check: |multiplier| "
                                    f"{result.floquet_max_multiplier_nominal:.4f} >= 1"))
        elif result.margin <= 0.0:
            findings.append((ERROR, f"{name} margin gone ({result.margin:.1%} to first order since the last check)"))
        elif result.margin < th.margin_error:
            findings.append((ERROR, f"{name} margin {result.margin:.1%} < {th.margin_error:.1%}"))
        elif result.margin < th.margin_warn:
            findings.append((WARN, f"{name} margin {result.margin:.1%} < {th.margin_warn:.1%}"))
        forecast = result.forecast
        if forecast is not None and forecast.falling:
            if soonest is None or forecast.time_to_instability_s < soonest.time_to_instability_s:
                soonest = forecast
            t, t_std = forecast.time_to_instability_s, forecast.time_to_instability_std_s
            text = f"{name} margin gone in {t:.1f} ± {t_std:.1f} s at the current trend"
            if 0.0 < result.margin and t < th.forecast_error_s:
                findings.append((ERROR, text))
            elif 0.0 < result.margin and t < th.forecast_warn_s:
                findings.append((WARN, text))
    values += [("time_to_instability_s", _fmt(soonest.time_to_instability_s if soonest else math.inf, ".2f")),
               ("time_to_instability_std_s", _fmt(soonest.time_to_instability_std_s if soonest else math.inf, ".2f")),
               ("time_to_error_s", _fmt(min((m.forecast.time_to_error_s for m in margins.values() if m.forecast),
                                            default=math.inf), ".2f"))]
    if model_fit is not None:
        values.append(("model_fit", model_fit))
    if model_fit is not None and model_fit != "ok":
        findings = [(level if measured <= i < model_free_end else min(level, WARN), text)
                    for i, (level, text) in enumerate(findings)]
        findings.append((WARN, "model does not fit the data: " + model_fit.removeprefix("misfit: ")))
    if not converged and not margins and not findings:
        return Status(STABILITY, STALE, "warming up: no converged LCE and no margin yet", tuple(values))
    level = combine([lvl for lvl, _ in findings])
    if findings:
        message = "; ".join(dict.fromkeys(text for lvl, text in findings if lvl == level))  # each finding once
        if level in (WARN, ERROR) and worst_blade:
            message += f" (worst blade {worst_blade})"
    else:
        parts = []
        if converged:
            parts.append(f"largest LCE {largest:+.3g} 1/s")
        if margins:
            name, smallest = min(margins.items(), key=lambda item: item[1].margin)
            parts.append(f"margin {smallest.margin:.1%} ({name})")
        message = "stable: " + ", ".join(parts)
    if not converged:
        message += " (LCE window not converged)"
    if not margins:
        message += " (no margin yet)"
    return Status(STABILITY, level, message, tuple(values))


def worst_blade(health, th: Thresholds) -> int:
    """1-based index of the blade whose significant deviation is largest relative to its
    uncertainty among those beyond ``blade_deviation_warn``; 0 when none stands out."""
    z, flagged = _significance(health, th)
    if not flagged.any():
        return 0
    return int(np.argmax(np.where(flagged, z, -np.inf))) + 1


def _significance(health, th: Thresholds):
    dev = np.stack([health.stiffness_deviation, health.damping_deviation])  # (2, N)
    std = np.stack([health.stiffness_std, health.damping_std])
    significant = np.abs(dev) > th.blade_sigma * std
    flagged = significant & (np.abs(dev) >= th.blade_deviation_warn)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(std > 0, np.abs(dev) / std, np.where(dev != 0, np.inf, 0.0))
    return np.max(np.where(flagged, z, 0.0), axis=0), flagged.any(axis=0)


class BladeWarnHold:
    """Since when (data time, s) each blade has had a WARN-level finding without a break: the
    blade status reads WARN only once that has lasted ``blade_warn_hold_s``. Fed every
    identification result by the pipeline (10 per second)."""

    def __init__(self, n_blades: int):
        self._since = np.full(n_blades, np.nan)

    def update(self, stamp: float, health, th: Thresholds) -> None:
        """``health`` identified at data time ``stamp`` (s)."""
        _, flagged = _significance(health, th)
        self._since = np.where(flagged, np.fmin(self._since, stamp), np.nan)

    def held_s(self, stamp: float) -> np.ndarray:
        """(N,) s: how long each blade's finding has held at data time ``stamp`` (0: none)."""
        return np.where(np.isnan(self._since), 0.0, np.maximum(stamp - self._since, 0.0))


def blade_statuses(health, n_blades: int, th: Thresholds, held_s=None) -> list[Status]:
    """One status per blade from the latest identification result (None: no data yet).

    ``held_s`` (N,) s: how long each blade's finding has held (:meth:`BladeWarnHold.held_s`);
    None: as if for ever (a single result judged on its own)."""
    if health is None or health.sample_count == 0:
        return [Status(blade_status_name(k), STALE, "no identification data yet") for k in range(n_blades)]
    held = np.full(n_blades, np.inf) if held_s is None else np.asarray(held_s, dtype=float)
    statuses = []
    worst = worst_blade(health, th)
    for k in range(n_blades):
        findings = []
        for label, dev, std, shown in (
                ("stiffness", health.stiffness_deviation[k], health.stiffness_std[k], health.stiffness_std_calibrated[k]),
                ("damping", health.damping_deviation[k], health.damping_std[k], health.damping_std_calibrated[k])):
            if abs(dev) <= th.blade_sigma * std:  # the rules' noise allowance (white errors: conservative)
                continue
            text = f"{label} {dev:+.1%} (±{shown:.1%})"
            if abs(dev) >= th.blade_deviation_error:
                findings.append((ERROR, text + (": damper lost" if label == "damping" and dev <= -0.9 else "")))
            elif abs(dev) >= th.blade_deviation_warn:
                pending = held[k] < th.blade_warn_hold_s
                findings.append((OK, f"{text} for {held[k]:.1f} s of {th.blade_warn_hold_s:g}") if pending
                                else (WARN, text))
        level = combine([lvl for lvl, _ in findings])
        drifting = [text for lvl, text in findings if lvl != OK]
        pending = [text for lvl, text in findings if lvl == OK]
        message = (f"blade {k + 1} drifting: " + ", ".join(drifting)) if drifting else \
            (f"blade {k + 1} deviating: " + ", ".join(pending)) if pending else \
            f"blade {k + 1} nominal within {th.blade_sigma:g} sigma or {th.blade_deviation_warn:.0%}"
        if worst == k + 1:
            message += " (worst blade)"
        values = (("stiffness_deviation", _fmt(health.stiffness_deviation[k])),
                  ("stiffness_std", _fmt(health.stiffness_std_calibrated[k])),
                  ("stiffness_std_white", _fmt(health.stiffness_std[k])),
                  ("damping_deviation", _fmt(health.damping_deviation[k])),
                  ("damping_std", _fmt(health.damping_std_calibrated[k])),
                  ("damping_std_white", _fmt(health.damping_std[k])),
                  ("window_s", _fmt(health.window_s, ".3f")),
                  ("finding_held_s", _fmt(min(held[k], 1e9), ".1f")),
                  ("sample_count", str(health.sample_count)))
        statuses.append(Status(blade_status_name(k), level, message, values))
    return statuses


def gear_status(gear, mode_fit, paused: str, th: Thresholds) -> Status:
    """The landing-gear status from the latest :class:`grstab.gear_identify.GearResult` ``gear``,
    the latest order test ``mode_fit`` (:class:`grstab.gear_identify.ModeFit`; None: none yet) and
    why the gear identification is paused (``paused``; empty: it runs)."""
    values = []
    for label, deviation, std in (("dK", gear.stiffness_deviation, gear.stiffness_std),
                                  ("dC", gear.damping_deviation, gear.damping_std)):
        for axis, name in enumerate("xy"):
            values += [(f"{label}_{name}", _fmt(deviation[axis])), (f"{label}_{name}_std", _fmt(std[axis]))]
    values += [("axis_angle_deg", _fmt(math.degrees(gear.axis_angle))),
               ("axis_angle_std_deg", _fmt(math.degrees(gear.axis_angle_std))),
               ("window_s", _fmt(gear.window_s, ".3f")), ("sample_count", str(gear.sample_count))]
    if mode_fit is not None:
        values += [("mode_found", str(mode_fit.found)), ("mode_confirmed", str(mode_fit.confirmed)),
                   ("mode_statistic", _fmt(mode_fit.statistic, ".4g")),
                   ("mode_threshold", _fmt(mode_fit.threshold, ".4g")), ("hub_model_fits", str(mode_fit.fits)),
                   ("hub_fit_statistic", _fmt(mode_fit.fit_statistic, ".4g")),
                   ("hub_fit_threshold", _fmt(mode_fit.fit_threshold, ".4g"))]
        if mode_fit.found:
            values += [("mode_frequency_hz", _fmt(mode_fit.frequency_hz)), ("mode_frequency_std_hz", _fmt(mode_fit.frequency_std)),
                       ("mode_damping_ratio", _fmt(mode_fit.damping_ratio)),
                       ("mode_damping_ratio_std", _fmt(mode_fit.damping_ratio_std)),
                       ("mode_mass_kg", _fmt(mode_fit.mass)), ("mode_mass_std_kg", _fmt(mode_fit.mass_std)),
                       ("mode_direction_deg", _fmt(math.degrees(mode_fit.direction))),
                       ("mode_direction_std_deg", _fmt(math.degrees(mode_fit.direction_std)))]
        elif mode_fit.reason:
            values.append(("mode_not_found", mode_fit.reason))
    if gear.sample_count == 0:
        why = f" ({paused})" if paused else ""
        return Status(GEAR, STALE, f"no landing-gear identification data yet{why}", tuple(values))
    findings = []
    for label, deviation, std in (("stiffness", gear.stiffness_deviation, gear.stiffness_std),
                                  ("damping", gear.damping_deviation, gear.damping_std)):
        for axis, name in enumerate("xy"):
            if abs(deviation[axis]) > th.gear_sigma * std[axis] and abs(deviation[axis]) >= th.gear_deviation_warn:
                findings.append(f"{label} {name} {deviation[axis]:+.1%} (±{std[axis]:.1%})")
    misfit = mode_fit.misfit if mode_fit is not None else ""
    level = WARN if findings or misfit else OK
    message = ("landing gear changed: " + ", ".join(findings)) if findings else \
        f"landing gear nominal within {th.gear_sigma:g} sigma or {th.gear_deviation_warn:.0%}"
    if abs(gear.axis_angle) > th.gear_sigma * gear.axis_angle_std:
        message += f"; principal axes {math.degrees(gear.axis_angle):+.1f} deg (±{math.degrees(gear.axis_angle_std):.1f}) from x/y"
    if misfit:
        message = f"hub model does not fit the data: {misfit} (the margins keep the nominal gear); {message}"
    if mode_fit is not None and mode_fit.found:
        message += (f"; airframe mode found: {mode_fit.frequency_hz:.3g} Hz, damping ratio {mode_fit.damping_ratio:.2g}, "
                    f"{mode_fit.mass:.3g} kg along {math.degrees(mode_fit.direction):.0f} deg (in the margins)")
    if paused:
        message += f" (paused: {paused})"
    return Status(GEAR, level, message, tuple(values))


def input_status(stats, message_age_s: float, valid_age_s: float, th: Thresholds) -> Status:
    """The input status from the ingest counters ``stats`` (``accepted``, ``rejected`` mapping
    reason -> count, ``gaps``, ``last_gap_s``, ``time_resets``, ``rate_hz``,
    ``fault_age_s``: data time since the last rejection/gap/reset, ``last_fault``)."""
    values = [("accepted", str(stats.accepted)),
              ("rate_hz", _fmt(stats.rate_hz, ".1f")),
              ("gaps", str(stats.gaps)),
              ("last_gap_s", _fmt(stats.last_gap_s, ".3f")),
              ("time_resets", str(stats.time_resets))]
    values += [(f"rejected_{reason}", str(count)) for reason, count in sorted(stats.rejected.items())]
    values.append(("message_age_s", _fmt(message_age_s, ".3f")))
    total_rejected = sum(stats.rejected.values())
    if message_age_s > th.stale_timeout_s:
        level, message = STALE, f"no rotor-state message {_for(message_age_s)}"
    elif valid_age_s > th.stale_timeout_s:
        level, message = ERROR, (f"messages arrive but none accepted {_for(valid_age_s)} "
                                 f"(last fault: {stats.last_fault})")
    elif stats.fault_age_s <= th.input_hold_s:
        level, message = WARN, (f"{stats.last_fault} {_fmt(stats.fault_age_s, '.1f')} s ago; "
                                f"{total_rejected} rejected, {stats.gaps} gaps in total")
    else:
        level, message = OK, f"{_fmt(stats.rate_hz, '.0f')} Hz, {total_rejected} rejected, {stats.gaps} gaps in total"
    return Status(INPUT, level, message, tuple(values))
