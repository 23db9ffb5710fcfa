"""``grstab mu``: the mu robustness margin of the rotor at one speed (spec 02, section 2.5).

Lifted model (n_h sub-intervals), frequency-free lower bound with its destabilising
``Delta_worst``, D-G upper bound over the unit circle, Floquet check of ``Delta_worst`` on the
accurate (non-lifted) model; see :func:`grstab.margin.mu_margin`.
"""
from __future__ import annotations

import math

import numpy as np

from ..lifting import METHODS
from ..margin import lft_margin, mu_margin
from . import CliError
from .common import (add_blades_argument, add_json_argument, add_limit_arguments, add_rotor_arguments,
                     add_system_arguments, check_cost, emit, integration_cost, lifted_mu_cost, parse_blades, parse_float,
                     rotor_from_args, rotor_rates, system_from_args, system_payload, system_rate)

UNCERTAIN = ("stiffness", "damping", "both")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "mu", help="mu robustness margin: lifted model, mu lower/upper bounds, worst case checked by Floquet",
        description="Robustness margin of the rotor for independent real relative deviations of the blade "
                    "stiffnesses or dampers around the (possibly --aging aged) nominal rotor: the lifted LTI model "
                    "over one period (n_h sub-intervals), a frequency-free mu lower bound with the destabilising "
                    "worst case, a certified D-G mu upper bound over the unit circle, and the Floquet check of the "
                    "worst case on the accurate (non-lifted) model. The rotor is guaranteed stable for every "
                    "|delta_i| < margin = 1 / mu_upper.")
    add_rotor_arguments(parser)
    parser.add_argument("--uncertain", default="stiffness",
                        help="uncertain parameter: stiffness (default), damping, or both (stiffnesses first)")
    add_blades_argument(parser, "uncertain blades, 1-based, each an independent scalar (e.g. 1,3-4; default: all)")
    parser.add_argument("--nh", default="30", help="sub-intervals of the lifted model per period (default 30)")
    parser.add_argument("--method", default="foh", help=f"discretisation, one of {', '.join(METHODS)} (default foh)")
    parser.add_argument("--grid", default="64", help="angles of the upper-bound grid on [0, pi] (default 64)")
    parser.add_argument("--search-limit", default="2", metavar="DELTA",
                        help="largest max|delta_i| searched for a destabilising perturbation (default 2)")
    add_json_argument(parser)
    add_limit_arguments(parser)
    add_system_arguments(parser)
    parser.set_defaults(func=run)


def _positive_int(text: str, option: str, minimum: int) -> int:
    try:
        value = int(str(text).strip())
    except ValueError:
        raise CliError(f"{option}: expected an integer, got {text!r}") from None
    if value < minimum:
        raise CliError(f"{option}: must be at least {minimum}, got {value}")
    return value


def _positive_float(text: str, option: str) -> float:
    value = parse_float(text, option)
    if not value > 0.0:
        raise CliError(f"{option}: must be positive, got {text!r}")
    return value


def _finite_or_none(value):
    """JSON has no NaN/inf: a missing worst case (NaN) or an infinite margin become null."""
    if isinstance(value, np.ndarray):
        return [_finite_or_none(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _aging_summary(args) -> str | None:
    return "; ".join(args.aging) if getattr(args, "aging", None) else None


def _settings(args) -> tuple[int, int, float]:
    if args.method not in METHODS:
        raise CliError(f"--method: expected one of {', '.join(METHODS)}, got {args.method!r}")
    return (_positive_int(args.nh, "--nh", 1), _positive_int(args.grid, "--grid", 3),
            _positive_float(args.search_limit, "--search-limit"))


def _result_payload(result, search_limit: float, grid: int) -> dict:
    """The keys of the margin itself, shared by the rotor and --system outputs."""
    timings = result.timings
    return {
        "n_h": result.n_h, "method": result.method, "search_limit": search_limit, "grid_points": grid,
        "mu_upper": result.mu_upper, "mu_lower": result.mu_lower, "margin": result.margin,
        "bound_gap": result.bound_gap, "worst_delta": result.worst_delta,
        "critical_frequency_rad_s": result.critical_frequency_rad_s, "critical_angle_rad": result.critical_angle_rad,
        "peak_angle_rad": result.peak_angle_rad,
        "floquet_max_multiplier_nominal": result.floquet_max_multiplier_nominal,
        "floquet_max_multiplier_at_worst": result.floquet_max_multiplier_at_worst,
        "floquet_confirmed": result.floquet_confirmed, "floquet_tolerance": result.floquet_tolerance,
        "angles_evaluated": int(result.angles_rad.size),
        "seconds": result.seconds,
        "timings_s": {"lifting": timings.lifting, "lower_bound": timings.lower_bound,
                      "upper_bound": timings.upper_bound, "floquet": timings.floquet},
    }


def run(args) -> int:
    system = system_from_args(args)
    if system is not None:
        return run_system(args, system)
    rotor, omega = rotor_from_args(args)
    if args.uncertain not in UNCERTAIN:
        raise CliError(f"--uncertain: expected stiffness, damping or both, got {args.uncertain!r}")
    n_h, grid, search_limit = _settings(args)
    blades = parse_blades(args.blades, rotor.n_blades)
    p = (rotor.n_blades if blades is None else len(blades)) * (2 if args.uncertain == "both" else 1)
    fastest, slowest = rotor_rates(rotor, omega)
    floquet_check = integration_cost(rotor.n_states, fastest, 2.0 * math.pi / omega, slowest=slowest)
    check_cost(args, lifted_mu_cost(p, n_h, grid, rotor.n_states) + floquet_check + floquet_check)
    try:
        result = mu_margin(rotor, omega, args.uncertain, blades, n_h=n_h, method=args.method,
                           grid_points=grid, search_limit=search_limit)
    except RuntimeError as exc:  # an internal consistency check of the bounds failed: say so, in one line
        raise CliError(f"mu: {exc}") from None
    channels = [{"parameter": parameter, "blade": k + 1} for parameter, k in result.channels]
    found = bool(np.all(np.isfinite(result.worst_delta)))
    payload = {
        "rotor": rotor.name, "omega_rad_s": omega, "period_s": 2.0 * math.pi / omega, "aging": _aging_summary(args),
        "uncertain": result.uncertain, "blades": [k + 1 for k in result.blades], "channels": channels,
        **_result_payload(result, search_limit, grid),
    }
    payload = {key: _finite_or_none(value) for key, value in payload.items()}
    emit(args, payload, _text(rotor.name, omega, args, result, found, search_limit))
    return 0


def run_system(args, system) -> int:
    """``grstab mu --system NAME --param ...``: the margin of a system's uncertain part (its
    channels, each an independent real scalar in the system's own units)."""
    from ..systems import uncertain_ltp

    if args.uncertain != "stiffness":
        raise CliError("--uncertain: a rotor option; a --system's uncertain part is its channels")
    n_h, grid, search_limit = _settings(args)
    ltp = uncertain_ltp(system)
    floquet_check = integration_cost(ltp.n + 2 * ltp.p, system_rate(system), system.period)
    check_cost(args, lifted_mu_cost(ltp.p, n_h, grid, ltp.n) + floquet_check + floquet_check)
    try:
        result = lft_margin(ltp, n_h=n_h, method=args.method, grid_points=grid, search_limit=search_limit)
    except RuntimeError as exc:
        raise CliError(f"mu: {exc}") from None
    payload = {**system_payload(system), "channels": [name for name, _ in result.channels],
               **_result_payload(result, search_limit, grid)}
    payload = {key: _finite_or_none(value) for key, value in payload.items()}
    found = bool(np.all(np.isfinite(result.worst_delta)))
    lines = [f"{system.name}: mu margin for {', '.join(payload['channels'])} ({ltp.p} independent real scalars), "
             f"lifted model {result.method}, n_h = {result.n_h}",
             f"  mu upper bound   {result.mu_upper:.6g}   ({result.angles_rad.size} angles evaluated)",
             f"  mu lower bound   {result.mu_lower:.6g}   (gap {100.0 * result.bound_gap:.2g} %)",
             f"  margin           stable for every |delta_j| < {result.margin:.6g}"]
    if found:
        lines.append("  worst case       " + ", ".join(f"{name} {value:+.6f}" for name, value
                                                      in zip(payload["channels"], result.worst_delta)))
        lines.append(f"  Floquet check    max|mu| nominal {result.floquet_max_multiplier_nominal:.6f}, at the worst case "
                     f"{result.floquet_max_multiplier_at_worst:.6f}: "
                     f"{'confirmed' if result.floquet_confirmed else 'NOT confirmed'}")
    lines.append(f"  time             {result.seconds:.3f} s")
    emit(args, payload, "\n".join(lines))
    return 0


def _channel_name(parameter: str, blade0: int) -> str:
    return f"{'K' if parameter == 'stiffness' else 'C'}{blade0 + 1}"


def _text(name: str, omega: float, args, result, found: bool, search_limit: float) -> str:
    period = 2.0 * math.pi / omega
    blades_1 = ", ".join(str(k + 1) for k in result.blades)
    p = len(result.channels)
    what = "stiffness and damping" if result.uncertain == "both" else result.uncertain
    lines = [f"{name} at Omega = {omega:.6g} rad/s (T = {period:.6g} s): mu margin for {what} of "
             f"blade(s) {blades_1} ({p} independent real scalar{'s' if p > 1 else ''})"]
    if _aging_summary(args):
        lines.append(f"  nominal: aged by {_aging_summary(args)}")
    lines.append(f"  lifted model: {result.method}, n_h = {result.n_h} (Delta = {p} scalar{'s' if p > 1 else ''} x {result.n_h} "
                 f"repeats, {p * result.n_h} x {p * result.n_h})")
    lines.append(f"  mu upper bound   {result.mu_upper:.6g}   (certified D-G bound, peak at theta = "
                 f"{result.peak_angle_rad:.4f} rad, {result.angles_rad.size} angles evaluated)")
    if found:
        lines.append(f"  mu lower bound   {result.mu_lower:.6g}   (gap {100.0 * result.bound_gap:.2g} % of the upper bound)")
    else:
        lines.append(f"  mu lower bound   0   (no destabilising perturbation with max|delta| <= "
                     f"{search_limit:g} found; gap 100 %)")
    lines.append(f"  margin           {100.0 * result.margin:.4g} %: stable for every |delta_i| < {result.margin:.6g}"
                 + ("" if found else f" (the upper bound is only optimised down to 1 / {search_limit:g})"))
    if found:
        worst = ", ".join(f"{_channel_name(parameter, k)} {value:+.6f}"
                          for (parameter, k), value in zip(result.channels, result.worst_delta))
        lines.append(f"  worst case       {worst}   (max|delta| = {np.abs(result.worst_delta).max():.6g})")
        angle = result.critical_angle_rad
        lines.append(f"  critical         multiplier exp(+-j {angle:.4f}) on the unit circle: omega_c = "
                     f"{result.critical_frequency_rad_s:.5g} rad/s (inverse Tustin), Floquet frequency "
                     f"theta/T = {angle / period:.5g} rad/s (mod {omega:.5g})")
        verdict = "confirmed" if result.floquet_confirmed else "NOT confirmed"
        lines.append(f"  Floquet check    max|mu| nominal {result.floquet_max_multiplier_nominal:.6f}, at the worst case "
                     f"{result.floquet_max_multiplier_at_worst:.6f} (|. - 1| <= {result.floquet_tolerance:.2g}): {verdict}")
    else:
        lines.append(f"  Floquet check    max|mu| nominal {result.floquet_max_multiplier_nominal:.6f}; no worst case to check")
    t = result.timings
    lines.append(f"  time             {result.seconds:.3f} s (lifting {t.lifting:.3f}, lower bound {t.lower_bound:.3f}, "
                 f"upper bound {t.upper_bound:.3f}, Floquet {t.floquet:.3f})")
    return "\n".join(lines)
