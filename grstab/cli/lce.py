"""``grstab lce``: Lyapunov exponents along a simulated trajectory of the nonlinear rotor model."""
from __future__ import annotations

import math
import time

import numpy as np

from .. import floquet, lce
from . import CliError
from .common import (add_json_argument, add_limit_arguments, add_rotor_arguments, add_system_arguments, check_cost, emit,
                     integration_cost, parse_float, parse_list, rotor_from_args, rotor_rates, stepping_cost,
                     system_from_args, system_payload, system_rate)

RK4_STABLE = 2.5
"""Largest ``dt x rate`` taken: RK4's stability limit on the imaginary axis is 2.83 (2.79 on the real one)."""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "lce", help="Lyapunov exponents (discrete QR) along a simulated trajectory; Floquet comparison if linear",
        description="Simulates the nonlinear rotor model (RK4) from a small lag perturbation of blade 1, "
                    "computes the Lyapunov spectrum along it with the model Jacobian (discrete QR method, "
                    "pair-averaged), and for an all-linear rotor compares it with log|mu_i|/T of the "
                    "Floquet multipliers. Exponent indices in the output are 0-based (paired_with: -1 = unpaired).")
    add_rotor_arguments(parser)
    parser.add_argument("--damper", choices=("linear", "saturated"),
                        help="give every blade this damper law (default: the rotor's own)")
    parser.add_argument("--cl-ratio", metavar="R",
                        help="saturated damper: zero-rate slope C_L as a fraction of the linear C_d, 0..1 (required)")
    parser.add_argument("--remove-damper", metavar="K", help="remove blade K's damper (1-based)")
    parser.add_argument("--duration", default="30", metavar="S", help="averaging time in s (default 30)")
    parser.add_argument("--transient", default="30", metavar="S",
                        help="time simulated first and not averaged, in s (default 30): the motion settles and "
                             "the basis aligns")
    parser.add_argument("--steps-per-rev", default="128", metavar="N", help="time steps per rotor revolution (default 128)")
    parser.add_argument("--perturbation", default="0.01", metavar="DEG",
                        help="initial lag angle of blade 1 in degrees (default 0.01)")
    parser.add_argument("--exponents", metavar="Q", help="number of leading exponents (economy QR; default all)")
    parser.add_argument("--method", choices=lce.TRAJECTORY_METHODS,
                        help="step propagator (default cn; rk4, the derivative of each RK4 step, and its default: "
                             "a nonlinear --system)")
    parser.add_argument("--pair-tol", default=str(lce.DEFAULT_PAIR_TOL), metavar="1/S",
                        help=f"exponents closer than this are pair-averaged (default {lce.DEFAULT_PAIR_TOL})")
    parser.add_argument("--zero-tol", default="0.01", metavar="1/S",
                        help="|largest exponent| up to this reads as a limit cycle (default 0.01)")
    add_json_argument(parser)
    add_limit_arguments(parser)
    add_system_arguments(parser)
    group = parser._action_groups[-1]  # the --system group: its own time settings
    group.add_argument("--periods", metavar="N", help="--system: periods averaged (default: the system's own)")
    group.add_argument("--transient-periods", metavar="N",
                       help="--system: periods simulated first and not averaged (default: the system's own)")
    group.add_argument("--steps-per-period", metavar="N", help="--system: time steps per period (default: the system's own)")
    group.add_argument("--initial", metavar="X1,X2,..",
                       help="--system: initial state (default: the system's own); --duration, --transient, "
                            "--steps-per-rev and --perturbation are the rotor's")
    parser.set_defaults(func=run)


def _positive(text, option) -> float:
    value = parse_float(text, option)
    if not value > 0.0:
        raise CliError(f"{option}: must be positive, got {value}")
    return value


def _integer(text, option, low, high) -> int:
    try:
        value = int(str(text))
    except ValueError:
        raise CliError(f"{option}: expected an integer, got {text!r}") from None
    if not low <= value <= high:
        raise CliError(f"{option}: must be within {low}..{high}, got {value}")
    return value


def configured_rotor(args):
    """The rotor of ``--preset/--rotor/--aging`` with ``--damper/--cl-ratio/--remove-damper``."""
    rotor, omega = rotor_from_args(args)
    if args.damper == "saturated":
        if args.cl_ratio is None:
            raise CliError("--cl-ratio: required with --damper saturated (C_L / C_d, 0..1)")
        ratio = parse_float(args.cl_ratio, "--cl-ratio")
        if not 0.0 <= ratio <= 1.0:
            raise CliError(f"--cl-ratio: must be within 0..1, got {ratio}")
        rotor = rotor.with_damper("saturated", ratio)
    elif args.cl_ratio is not None:
        raise CliError("--cl-ratio: only meaningful with --damper saturated")
    elif args.damper == "linear":
        rotor = rotor.with_damper("linear")
    removed = None
    if args.remove_damper is not None:
        removed = _integer(args.remove_damper, "--remove-damper", 1, rotor.n_blades)
        loss = np.zeros(rotor.n_blades)
        loss[removed - 1] = -1.0
        rotor = rotor.aged(damping_deviation=loss)
    return rotor, omega, removed


def run(args) -> int:
    system = system_from_args(args)
    if system is not None:
        return run_system(args, system)
    rotor, omega, removed = configured_rotor(args)
    duration, transient = _positive(args.duration, "--duration"), parse_float(args.transient, "--transient")
    if transient < 0.0:
        raise CliError(f"--transient: must be >= 0, got {transient}")
    steps = _integer(args.steps_per_rev, "--steps-per-rev", 8, 100000)
    q = None if args.exponents is None else _integer(args.exponents, "--exponents", 1, rotor.n_states)
    pair_tol, zero_tol = parse_float(args.pair_tol, "--pair-tol"), parse_float(args.zero_tol, "--zero-tol")
    if pair_tol < 0.0 or zero_tol < 0.0:
        raise CliError("--pair-tol, --zero-tol: must be >= 0")
    period = 2.0 * np.pi / omega
    dt = period / steps
    if duration < 4 * dt:
        raise CliError(f"--duration: {duration} s is shorter than 4 time steps ({dt:.3g} s each)")
    state0 = np.zeros(rotor.n_states)
    state0[2] = np.deg2rad(parse_float(args.perturbation, "--perturbation"))
    rate, slowest = rotor_rates(rotor, omega)
    if dt * rate > RK4_STABLE:
        raise CliError(f"--steps-per-rev: {steps} steps per revolution (dt = {dt:.3g} s) are too few for the "
                       f"fastest motion ({rate:.3g} 1/s): RK4 diverges; give at least "
                       f"{math.ceil(steps * dt * rate / RK4_STABLE)}")
    cost = stepping_cost((duration + transient) / dt, rotor.n_states)
    if all(law == "linear" for law in rotor.damper_law):  # the Floquet comparison
        cost = cost + integration_cost(rotor.n_states, rate, period, slowest=slowest)
    check_cost(args, cost)

    start = time.perf_counter()
    if args.method == "rk4":
        raise CliError("--method: rk4 is for a nonlinear --system; the rotor uses cn or expm")
    run_ = lce.rotor_lce(rotor, state0, duration, dt, q, omega=omega, transient=transient, method=args.method or "cn",
                         pair_tol=pair_tol, history=True)
    seconds = time.perf_counter() - start
    result = run_.lce
    change = _convergence_change(result, pair_tol)
    averaged_part = run_.states[-result.steps - 1:]
    lag_amplitude_deg = np.rad2deg(np.abs(averaged_part[:, 2:rotor.n_dof]).max(axis=0))
    largest = float(result.exponents[0])
    regime = "unstable" if largest > zero_tol else "stable" if largest < -zero_tol else "limit_cycle"

    payload = {
        "rotor": rotor.name, "omega_rad_s": omega, "period_s": period, "damper_law": list(rotor.damper_law),
        "lag_damping_n_m_s_rad": rotor.lag_damping, "removed_damper_blade": removed,
        "duration_s": result.time, "transient_s": transient, "dt_s": dt, "steps": result.steps,
        "method": result.method, "exponents": result.exponents, "raw_exponents": result.raw_exponents,
        "paired_with": result.paired_with, "pair_tol": pair_tol,
        "largest": largest, "regime": regime, "zero_tol": zero_tol,
        "convergence_change": change, "lag_amplitude_deg": lag_amplitude_deg,
        "floquet": None, "seconds": seconds,
    }
    linear = all(law == "linear" for law in rotor.damper_law)
    if linear:
        reference = np.sort(np.log(np.abs(floquet.multipliers(floquet.monodromy(rotor, omega)))) / period)[::-1]
        reference = reference[:result.exponents.shape[0]]
        payload["floquet"] = {"log_abs_multiplier_over_period": reference,
                              "difference": result.exponents - reference,
                              "max_abs_difference": float(np.abs(result.exponents - reference).max())}

    lines = [f"{rotor.name} at Omega = {omega:.6g} rad/s, dampers {', '.join(rotor.damper_law)}"
             + (f", blade {removed} damper removed" if removed else "")
             + f"; averaged over {result.time:.4g} s after {transient:.4g} s ({result.steps} steps, {result.method})",
             f"largest exponent {largest:+.5f} 1/s -> {regime} (|lambda_1| <= {zero_tol:g} reads as a limit cycle); "
             f"change over the last quarter {change:.2g} 1/s",
             f"lag amplitude over the average (deg): {', '.join(f'{a:.4g}' for a in lag_amplitude_deg)}",
             f"{'#':>3} {'exponent (1/s)':>15} {'raw':>11} {'paired with':>11}"
             + (f" {'log|mu|/T':>11} {'difference':>11}" if linear else "")]
    for i, (e, r, p) in enumerate(zip(result.exponents, result.raw_exponents, result.paired_with)):
        row = f"{i:>3} {e:+15.5f} {r:+11.5f} {('-' if p < 0 else str(p)):>11}"
        if linear:
            ref = payload["floquet"]["log_abs_multiplier_over_period"][i]
            row += f" {ref:+11.5f} {e - ref:+11.2e}"
        lines.append(row)
    if not linear:
        lines.append("(nonlinear dampers: no Floquet comparison; the equilibrium's Floquet exponents are those of "
                     "the linear rotor with C = C_L)")
    emit(args, payload, "\n".join(lines))
    return 0


def _convergence_change(result, pair_tol: float) -> float:
    """The change of the largest exponent over the last quarter of the average (as in the monitor)."""
    quarter = result.history[(3 * result.steps) // 4 - 1]
    early, _, _ = lce.pair_average(quarter, pair_tol)
    return float(abs(result.exponents[0] - early[0]))


def run_system(args, system) -> int:
    """``grstab lce --system NAME --param ...``: the exponents of any system (``--periods``,
    ``--transient-periods``, ``--steps-per-period``, ``--initial``); a linear one by
    :func:`grstab.lce.lce_linear` with its Floquet comparison, a nonlinear one along a simulated
    trajectory (:func:`grstab.lce.system_lce`). Exponents per the system's time unit."""
    for option in ("damper", "cl_ratio", "remove_damper"):
        if getattr(args, option, None) is not None:
            raise CliError(f"--{option.replace('_', '-')}: a rotor option; not meaningful with --system")
    settings = {"periods": 100, "transient_periods": 10, "steps_per_period": 128,
                **getattr(system, "lce_settings", {})}
    periods = _positive(args.periods or settings["periods"], "--periods")
    transient_periods = parse_float(args.transient_periods or settings["transient_periods"], "--transient-periods")
    if transient_periods < 0.0:
        raise CliError(f"--transient-periods: must be >= 0, got {transient_periods}")
    steps = _integer(args.steps_per_period or settings["steps_per_period"], "--steps-per-period", 8, 100000)
    q = None if args.exponents is None else _integer(args.exponents, "--exponents", 1, system.n_states)
    pair_tol, zero_tol = parse_float(args.pair_tol, "--pair-tol"), parse_float(args.zero_tol, "--zero-tol")
    if pair_tol < 0.0 or zero_tol < 0.0:
        raise CliError("--pair-tol, --zero-tol: must be >= 0")
    state0 = np.asarray(system.initial_state, dtype=float)
    if args.initial is not None:
        state0 = np.array(parse_list(args.initial, float, "--initial"))
        if state0.shape != (system.n_states,):
            raise CliError(f"--initial: expected {system.n_states} values, got {state0.size}")
    period = system.period
    dt, duration, transient = period / steps, periods * period, transient_periods * period
    if duration < 4 * dt:
        raise CliError(f"--periods: {periods} periods are shorter than 4 time steps")
    rate = system_rate(system)
    if not system.linear and dt * rate > RK4_STABLE:
        raise CliError(f"--steps-per-period: {steps} steps per period are too few for the fastest motion "
                       f"({rate:.3g} per {system.time_unit}): RK4 diverges; give at least "
                       f"{math.ceil(steps * dt * rate / RK4_STABLE)}")
    cost = stepping_cost((duration + transient) / dt, system.n_states)
    if system.linear:
        cost = cost + integration_cost(system.n_states, rate, period)
    check_cost(args, cost)

    start = time.perf_counter()
    amplitude = None
    if system.linear:
        if args.method == "rk4":
            raise CliError("--method: rk4 is for a nonlinear system; a linear one uses cn or expm")
        result = lce.lce_linear(system.state_matrix, duration, dt, q, transient=transient, method=args.method or "cn",
                                vectorized=True, pair_tol=pair_tol, history=True,
                                state_scale=getattr(system, "state_scale", None))
    else:
        run_ = lce.system_lce(system, state0, duration, dt, q, transient=transient, method=args.method or "rk4",
                              pair_tol=pair_tol, history=True)
        result = run_.lce
        amplitude = np.abs(run_.states[-result.steps - 1:]).max(axis=0)
    seconds = time.perf_counter() - start
    change = _convergence_change(result, pair_tol)
    largest = float(result.exponents[0])
    regime = "unstable" if largest > zero_tol else "stable" if largest < -zero_tol else "limit_cycle"
    payload = {
        **system_payload(system), "linear": bool(system.linear), "duration": result.time, "transient": transient,
        "dt": dt, "steps": result.steps, "method": result.method, "initial_state": None if system.linear else state0,
        "exponents": result.exponents, "raw_exponents": result.raw_exponents, "paired_with": result.paired_with,
        "pair_tol": pair_tol, "largest": largest, "regime": regime, "zero_tol": zero_tol,
        "convergence_change": change, "state_amplitude": amplitude, "floquet": None, "seconds": seconds,
    }
    if system.linear:
        reference = np.sort(np.log(np.abs(floquet.multipliers(floquet.system_monodromy(system)))) / period)[::-1]
        reference = reference[:result.exponents.shape[0]]
        payload["floquet"] = {"log_abs_multiplier_over_period": reference,
                              "difference": result.exponents - reference,
                              "max_abs_difference": float(np.abs(result.exponents - reference).max())}
    unit = system.time_unit.split()[0]
    lines = [f"{system.name}: averaged over {periods:g} periods after {transient_periods:g} ({result.steps} steps, "
             f"{result.method}), exponents per {system.time_unit}",
             f"largest exponent {largest:+.5f} 1/{unit} -> {regime} (|lambda_1| <= {zero_tol:g} reads as a limit "
             f"cycle); change over the last quarter {change:.2g}"]
    if amplitude is not None:
        lines.append(f"state amplitude over the average: {', '.join(f'{a:.4g}' for a in amplitude)}")
    lines.append(f"{'#':>3} {'exponent':>15} {'raw':>11} {'paired with':>11}"
                 + (f" {'log|mu|/T':>11} {'difference':>11}" if system.linear else ""))
    for i, (e, r, p) in enumerate(zip(result.exponents, result.raw_exponents, result.paired_with)):
        row = f"{i:>3} {e:+15.5f} {r:+11.5f} {('-' if p < 0 else str(p)):>11}"
        if system.linear:
            ref = payload["floquet"]["log_abs_multiplier_over_period"][i]
            row += f" {ref:+11.5f} {e - ref:+11.2e}"
        lines.append(row)
    if not system.linear:
        lines.append("(nonlinear system: no Floquet comparison; grstab floquet --system gives its linearisation at x = 0)")
    emit(args, payload, "\n".join(lines))
    return 0
