"""``grstab floquet``: characteristic multipliers and Floquet exponents of the rotor at one speed
(or of another periodic system, ``--system``)."""
from __future__ import annotations

import time

import numpy as np

from .. import floquet
from .common import (add_json_argument, add_limit_arguments, add_rotor_arguments, add_system_arguments, check_cost, emit,
                     integration_cost, parse_float, rotor_from_args, rotor_rates, system_from_args, system_payload,
                     system_rate)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "floquet", help="multipliers, largest modulus and Floquet exponents (accurate integration)",
        description="Monodromy of the rotor's LTP model over one period by adaptive integration (DOP853); "
                    "prints the characteristic multipliers, the largest modulus and the Floquet exponents.")
    add_rotor_arguments(parser)
    parser.add_argument("--rtol", default="1e-10", help="integrator relative tolerance (default 1e-10)")
    add_json_argument(parser)
    add_limit_arguments(parser)
    add_system_arguments(parser)
    parser.set_defaults(func=run)


def _rtol(args) -> float:
    rtol = parse_float(args.rtol, "--rtol")
    if not 0.0 < rtol < 1.0:
        raise ValueError(f"--rtol: must be in (0, 1), got {rtol}")
    return rtol


def _table(mu, exponents, unit: str) -> list[str]:
    lines = [f"{'multiplier':>28}  {'|mu|':>9}  {f'Re(log mu)/T (1/{unit})':>19}  {f'Im(log mu)/T (rad/{unit})':>20}"]
    for m, e in zip(mu, exponents):
        lines.append(f"{m.real:+13.6f} {m.imag:+13.6f}j  {abs(m):9.6f}  {e.real:+19.6f}  {e.imag:+20.6f}")
    return lines


def run(args) -> int:
    system = system_from_args(args)
    if system is not None:
        return run_system(args, system)
    rotor, omega = rotor_from_args(args)
    rtol = _rtol(args)
    fastest, slowest = rotor_rates(rotor, omega)
    check_cost(args, integration_cost(rotor.n_states, fastest, floquet.rotor_period(omega), rtol, slowest))
    start = time.perf_counter()
    period = floquet.rotor_period(omega)
    r = floquet.monodromy(rotor, omega, rtol=rtol)
    mu = floquet.multipliers(r)
    exponents = floquet.floquet_exponents(r, period)
    seconds = time.perf_counter() - start
    largest = float(np.abs(mu[0]))
    payload = {
        "rotor": rotor.name, "omega_rad_s": omega, "period_s": period, "rtol": rtol,
        "max_multiplier": largest, "stable": largest < 1.0,
        "multipliers": mu, "multiplier_moduli": np.abs(mu),
        "floquet_exponents": exponents, "seconds": seconds,
    }
    lines = [f"{rotor.name} at Omega = {omega:.6g} rad/s (T = {period:.6g} s): "
             f"max |mu| = {largest:.6f} ({'stable' if largest < 1.0 else 'UNSTABLE'})"] + _table(mu, exponents, "s")
    emit(args, payload, "\n".join(lines))
    return 0


def run_system(args, system) -> int:
    """``grstab floquet --system NAME --param ...``: the same for any periodic system (for a
    nonlinear one, its linearisation at x = 0); time in the system's unit."""
    rtol = _rtol(args)
    check_cost(args, integration_cost(system.n_states, system_rate(system), system.period, rtol))
    start = time.perf_counter()
    r = floquet.system_monodromy(system, rtol=rtol)
    mu = floquet.multipliers(r)
    exponents = floquet.floquet_exponents(r, system.period)
    largest = float(np.abs(mu[0]))
    payload = {**system_payload(system), "rtol": rtol, "max_multiplier": largest, "stable": largest < 1.0,
               "multipliers": mu, "multiplier_moduli": np.abs(mu), "floquet_exponents": exponents,
               "linearised": not system.linear, "seconds": time.perf_counter() - start}
    note = "" if system.linear else " (linearisation at x = 0)"
    lines = [f"{system.name}{note}: T = {system.period:.6g} {system.time_unit}, "
             f"max |mu| = {largest:.6f} ({'stable' if largest < 1.0 else 'UNSTABLE'})"]
    emit(args, payload, "\n".join(lines + _table(mu, exponents, system.time_unit.split()[0])))
    return 0
