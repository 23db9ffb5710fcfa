"""``grstab lift-check``: the discretisation error table of spec 2.3 (zoh/foh/Tustin x n_h)."""
from __future__ import annotations

import time

import numpy as np

from ..lft import UncertainLTP
from ..floquet import max_multiplier
from ..lifting import METHODS, discretisation_errors
from .common import (Cost, add_blades_argument, add_json_argument, add_limit_arguments, add_rotor_arguments,
                     add_system_arguments, as_count, check_cost, emit, parse_blades, parse_list, parse_range_spec,
                     rotor_from_args, switched_cost, system_from_args, system_payload)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "lift-check", help="discretisation error table (zoh/foh/Tustin x n_h) against the switched monodromy",
        description="For each method and n_h, the largest error of max|mu| of prod_k A_dp(k, Delta) against the "
                    "switched monodromy R_a(Delta) (n_h = --reference-nh) over the deviation sweep, relative to "
                    "the nominal margin 1 - max|mu|, in percent. Spec 2.3 uses --blades 4.")
    add_rotor_arguments(parser)
    add_blades_argument(parser, "uncertain blades, 1-based, deviating together (default: all)")
    parser.add_argument("--uncertain", default="stiffness", help="stiffness (default) or damping")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated subset of zoh,foh,tustin")
    parser.add_argument("--nh", default="10,30,100", help="comma-separated sub-interval counts (default 10,30,100)")
    parser.add_argument("--reference-nh", type=int, default=100, help="n_h of the switched reference (default 100)")
    parser.add_argument("--delta-range", default="-1:1:21", help="deviation sweep START:STOP:COUNT (default -1:1:21)")
    add_json_argument(parser)
    add_limit_arguments(parser)
    add_system_arguments(parser)
    parser.set_defaults(func=run)


def _methods_and_counts(args):
    methods = parse_list(args.methods, str, "--methods", allowed=METHODS)
    n_hs = parse_list(args.nh, int, "--nh")
    if min(n_hs) < 1 or args.reference_nh < 1:
        raise ValueError("--nh/--reference-nh: sub-interval counts must be positive")
    return methods, n_hs


def _check_table_cost(args, sweep_count, methods, n_hs, n) -> None:
    cost = switched_cost(sweep_count, 2 * args.reference_nh + len(methods) * sum(n_hs), n, "deviations")
    table_memory = sweep_count * as_count(max(max(n_hs), args.reference_nh)) * n**2 * 32.0
    check_cost(args, Cost(cost.seconds, max(cost.memory_bytes, table_memory), cost.size))


def _table_lines(table, unit: str) -> list[str]:
    lines = [f"| method ({unit}) | " + " | ".join(f"n_h = {c}" for c in table.n_h) + " |",
             "|---|" + "---|" * len(table.n_h)]
    for method, row in zip(table.methods, table.error_percent):
        lines.append(f"| {method} | " + " | ".join(f"{e:.3g}" for e in row) + " |")
    return lines


def run(args) -> int:
    system = system_from_args(args)
    if system is not None:
        return run_system(args, system)
    rotor, omega = rotor_from_args(args)
    methods, n_hs = _methods_and_counts(args)
    if args.uncertain not in ("stiffness", "damping"):
        raise ValueError(f"--uncertain: expected stiffness or damping, got {args.uncertain!r}")
    sweep_range = parse_range_spec(args.delta_range, "--delta-range", deviation=True)
    blades = parse_blades(args.blades, rotor.n_blades)
    _check_table_cost(args, sweep_range[2], methods, n_hs, rotor.n_states)
    sweep = np.linspace(*sweep_range)
    start = time.perf_counter()
    ltp = UncertainLTP(rotor, omega, args.uncertain, blades)
    table = discretisation_errors(ltp, sweep[:, None] * np.ones(ltp.p), methods, n_hs, args.reference_nh)
    seconds = time.perf_counter() - start
    blades_1 = [k + 1 for k in ltp.blades]
    payload = {
        "rotor": rotor.name, "omega_rad_s": omega, "uncertain": args.uncertain, "blades": blades_1,
        "deltas": sweep, "reference_n_h": table.reference_n_h, "nominal_margin": table.nominal_margin,
        "methods": list(table.methods), "n_h": list(table.n_h),
        "error_percent": {m: dict(zip(map(str, table.n_h), row)) for m, row in zip(table.methods, table.error_percent)},
        "seconds": seconds,
    }
    lines = [f"{rotor.name} at Omega = {omega:.6g} rad/s, {args.uncertain} of blade(s) {blades_1} from "
             f"{sweep[0]:g} to {sweep[-1]:g} ({sweep.size} values); error of max|mu| against R_a (n_h = "
             f"{table.reference_n_h}) relative to the margin {table.nominal_margin:.5f}, percent",
             "| method | " + " | ".join(f"n_h = {c}" for c in table.n_h) + " |",
             "|---|" + "---|" * len(table.n_h)]
    for method, row in zip(table.methods, table.error_percent):
        lines.append(f"| {method} | " + " | ".join(f"{e:.3g}" for e in row) + " |")
    emit(args, payload, "\n".join(lines))
    return 0


def run_system(args, system) -> int:
    """``grstab lift-check --system NAME``: the same table for a system's uncertain part, every
    channel given the swept ``delta`` together; relative to the nominal margin when the nominal is
    stable, else the absolute error of max|mu|."""
    from ..systems import uncertain_ltp

    if args.uncertain != "stiffness":
        raise ValueError("--uncertain: a rotor option; a --system's uncertain part is its channels")
    methods, n_hs = _methods_and_counts(args)
    sweep_range = parse_range_spec(args.delta_range, "--delta-range")
    ltp = uncertain_ltp(system)
    _check_table_cost(args, sweep_range[2], methods, n_hs, ltp.n)
    sweep = np.linspace(*sweep_range)
    start = time.perf_counter()
    deltas = sweep[:, None] * np.ones(ltp.p)
    nominal = float(max_multiplier(ltp.switched_monodromy(np.zeros(ltp.p), args.reference_nh)))
    relative = nominal < 1.0
    table = discretisation_errors(ltp, deltas, methods, n_hs, args.reference_nh, relative=relative)
    payload = {
        **system_payload(system), "channels": [name for name, _ in ltp.channels], "deltas": sweep,
        "reference_n_h": table.reference_n_h, "nominal_max_multiplier": nominal, "nominal_margin": table.nominal_margin,
        "relative": relative, "methods": list(table.methods), "n_h": list(table.n_h),
        "error_percent" if relative else "error_absolute":
            {m: dict(zip(map(str, table.n_h), row)) for m, row in zip(table.methods, table.error_percent)},
        "seconds": time.perf_counter() - start,
    }
    what = (f"relative to the margin {table.nominal_margin:.5f}, percent" if relative else
            f"absolute (the nominal max|mu| = {nominal:.5f} has no stability margin)")
    lines = [f"{system.name}: channels {', '.join(n for n, _ in ltp.channels)} from {sweep[0]:g} to {sweep[-1]:g} "
             f"together ({sweep.size} values); error of max|mu| against R_a (n_h = {table.reference_n_h}), {what}"]
    emit(args, payload, "\n".join(lines + _table_lines(table, "percent" if relative else "absolute")))
    return 0
