"""``grstab monte-carlo``: probability of instability against rotor speed under random per-blade aging.

Draws ``--samples`` per-blade deviations of ``--uncertain`` (normal, ``--mean``, ``--std``, seeded
by ``--seed``, clipped at -1), and at every speed of ``--omega-range`` computes the largest
multiplier of each drawn rotor (switched Floquet, batched); writes the probability curve as CSV
and PNG. ``--workers``/``--scheduler`` run the speeds on Dask, with results identical to the serial
run (grstab.fleet.sweep).
"""
from __future__ import annotations

import time

import numpy as np

from .. import stability_map
from . import CliError
from .map import output_paths
from .common import (add_blades_argument, add_cluster_arguments, add_json_argument, add_limit_arguments,
                     add_rotor_arguments, check_cluster_arguments, check_cost, emit, load_rotor_arg, parse_blades,
                     parse_float, parse_range_spec, rotor_rate, switched_cost)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "monte-carlo", help="Monte-Carlo margin study: probability of instability vs rotor speed under random aging",
        description="Random per-blade relative deviations of the lag stiffness or damping (normal, clipped at -1), "
                    "the largest characteristic multiplier of every drawn rotor at every speed (switched Floquet, "
                    "batched), and the fraction unstable: CSV + PNG.")
    add_rotor_arguments(parser, omega=False, aging=False)
    parser.add_argument("--omega-range", required=True, help="rotor speeds START:STOP:COUNT in rad/s ('pi' allowed)")
    parser.add_argument("--uncertain", default="stiffness", choices=("stiffness", "damping"),
                        help="the property that ages (default stiffness)")
    add_blades_argument(parser, "blades that age, each its own draw (default: all)")
    parser.add_argument("--mean", default="0", help="mean relative deviation (default 0)")
    parser.add_argument("--std", default="0.05", help="standard deviation of the relative deviation (default 0.05)")
    parser.add_argument("--samples", type=int, default=200, help="draws (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--nh", type=int, default=100, help="switched sub-intervals per period (default 100)")
    parser.add_argument("-o", "--output", required=True, help="PNG file to write")
    parser.add_argument("--csv", help="CSV file to write (default: the PNG path with .csv)")
    add_json_argument(parser)
    add_limit_arguments(parser)
    add_cluster_arguments(parser, "in this process")
    parser.set_defaults(func=run)


def run(args) -> int:
    rotor = load_rotor_arg(args)
    omega_range = parse_range_spec(args.omega_range, "--omega-range")
    if min(omega_range[:2]) <= 0.0:
        raise ValueError(f"--omega-range: rotor speeds must be positive, got {args.omega_range!r}")
    if args.samples < 1 or args.nh < 1:
        raise CliError(f"--samples, --nh: must be positive integers, got {args.samples}, {args.nh}")
    mean, std = parse_float(args.mean, "--mean"), parse_float(args.std, "--std")
    if not std >= 0.0:
        raise CliError(f"--std: must be >= 0, got {std}")
    png, csv = output_paths(args)
    blades = parse_blades(args.blades, rotor.n_blades)
    distributed = check_cluster_arguments(args)
    rotor_rate(rotor, max(omega_range[:2]), "--omega-range")
    check_cost(args, switched_cost(omega_range[2] * args.samples, args.nh, rotor.n_states))
    omegas = np.linspace(*omega_range)
    deviations = stability_map.draw_deviations(args.samples, rotor.n_blades if blades is None else len(blades),
                                               mean, std, args.seed)
    start = time.perf_counter()
    if distributed:
        from ..fleet.cluster import client_for
        from ..fleet.sweep import monte_carlo_on

        with client_for(args.scheduler, args.workers) as client:
            study = monte_carlo_on(client, rotor, omegas, deviations, args.uncertain, blades, args.nh)
    else:
        study = stability_map.monte_carlo(rotor, omegas, deviations, args.uncertain, blades, args.nh)
    seconds = time.perf_counter() - start
    stability_map.write_monte_carlo_csv(study, csv)
    stability_map.plot_monte_carlo(study, png, label=f", mean {mean:+.3g}, std {std:.3g}")
    p = study.probability
    worst = int(np.argmax(p))
    payload = {"rotor": rotor.name, "uncertain": study.uncertain,
               "blades": None if study.blades is None else [k + 1 for k in study.blades], "n_h": study.n_h,
               "samples": args.samples, "seed": args.seed, "mean": mean, "std": std,
               "omega_rad_s": study.omega, "probability_unstable": p, "probability_std": study.probability_std,
               "max_probability": float(p[worst]), "at_omega_rad_s": float(study.omega[worst]),
               "png": str(png), "csv": str(csv), "seconds": seconds}
    text = (f"{args.samples} draws x {omegas.size} speeds in {seconds:.2f} s; largest probability of instability "
            f"{p[worst]:.3f} +- {study.probability_std[worst]:.3f} at Omega = {study.omega[worst]:.6g} rad/s\n"
            f"wrote {png} and {csv}")
    emit(args, payload, text)
    return 0
