"""``grstab map``: largest multiplier over rotor speed x deviation, CSV + PNG with the |mu| = 1 boundary."""
from __future__ import annotations

import pathlib
import time

import numpy as np

from .. import stability_map
from . import CliError
from .common import (add_blades_argument, add_cluster_arguments, add_json_argument, add_limit_arguments,
                     add_rotor_arguments, add_system_arguments, check_cluster_arguments, check_cost, emit, load_rotor_arg, parse_blades, parse_float, parse_range_spec,
                     rotor_rate, switched_cost, system_from_args, system_rate)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "map", help="stability map: max |mu| over rotor speed x stiffness/damping deviation (CSV + PNG)",
        description="Largest characteristic multiplier (switched Floquet, batched) on a grid of rotor speed x "
                    "relative deviation applied to the chosen blades together; writes the PNG (-o) and a CSV "
                    "next to it (or --csv).")
    add_rotor_arguments(parser, omega=False)
    parser.add_argument("--omega-range", help="rotor speeds START:STOP:COUNT in rad/s ('pi' allowed; required for "
                                               "the rotor)")
    parser.add_argument("--delta-range", help="relative deviations START:STOP:COUNT (e.g. -0.2:0.2:41; required for "
                                              "the rotor)")
    parser.add_argument("--uncertain", default="stiffness", help="stiffness (default) or damping")
    add_blades_argument(parser, "blades, 1-based, given the deviation together (default: all, symmetric)")
    parser.add_argument("--nh", type=int, default=100, help="switched sub-intervals per period (default 100)")
    parser.add_argument("-o", "--output", required=True, help="PNG file to write")
    parser.add_argument("--csv", help="CSV file to write (default: the PNG path with .csv)")
    add_json_argument(parser)
    add_limit_arguments(parser)
    add_cluster_arguments(parser, "in this process; --workers/--scheduler: one task per block of speeds, results "
                                  "identical")
    add_system_arguments(parser)
    group = parser._action_groups[-1]  # the --system group: the two swept parameters
    group.add_argument("--x", metavar="NAME:START:STOP:COUNT", help="--system: the parameter on the x axis")
    group.add_argument("--y", metavar="NAME:START:STOP:COUNT", help="--system: the parameter on the y axis")
    group.add_argument("--tol", default="1e-6", help="--system: stable where max|mu| <= 1 + tol (default 1e-6: "
                                                     "conservative systems sit on the unit circle)")
    parser.set_defaults(func=run)


def output_paths(args):
    """(PNG, CSV) of ``-o`` and ``--csv`` (default: the PNG's path with .csv); CliError before any
    computation when a directory does not exist."""
    png = pathlib.Path(args.output)
    csv = pathlib.Path(args.csv) if args.csv else png.with_suffix(".csv")
    for option, path in (("-o", png), ("--csv", csv)):  # before computing, not after
        if not path.parent.is_dir():
            raise CliError(f"{option}: the directory of {path} does not exist")
    return png, csv


def run(args) -> int:
    system = system_from_args(args)
    if system is not None:
        return run_system(args, system)
    missing = [option for option in ("--omega-range", "--delta-range")
               if getattr(args, option[2:].replace("-", "_")) is None]
    if missing:
        raise CliError(f"map: the following arguments are required: {', '.join(missing)}; see grstab map --help")
    rotor = load_rotor_arg(args)
    omega_range = parse_range_spec(args.omega_range, "--omega-range")
    if min(omega_range[:2]) <= 0.0:
        raise ValueError(f"--omega-range: rotor speeds must be positive, got {args.omega_range!r}")
    delta_range = parse_range_spec(args.delta_range, "--delta-range", deviation=True)
    if args.uncertain not in ("stiffness", "damping"):
        raise ValueError(f"--uncertain: expected stiffness or damping, got {args.uncertain!r}")
    if args.nh < 1:
        raise ValueError(f"--nh: must be a positive integer, got {args.nh}")
    png, csv = output_paths(args)
    blades = parse_blades(args.blades, rotor.n_blades)
    rotor_rate(rotor, max(omega_range[:2]), "--omega-range")  # CliError when the model overflows there
    check_cost(args, switched_cost(omega_range[2] * delta_range[2], args.nh, rotor.n_states))
    omegas, deltas = np.linspace(*omega_range), np.linspace(*delta_range)
    start = time.perf_counter()
    if check_cluster_arguments(args):
        from ..fleet.cluster import client_for
        from ..fleet.sweep import stability_map_on

        with client_for(args.scheduler, args.workers) as client:
            smap = stability_map_on(client, rotor, omegas, deltas, args.uncertain, blades, args.nh)
    else:
        smap = stability_map.stability_map(rotor, omegas, deltas, args.uncertain, blades, args.nh)
    seconds = time.perf_counter() - start
    stability_map.write_csv(smap, csv)
    stability_map.plot(smap, png)
    worst = np.unravel_index(np.argmax(smap.max_multiplier), smap.max_multiplier.shape)
    payload = {
        "rotor": rotor.name, "uncertain": smap.uncertain,
        "blades": None if smap.blades is None else [k + 1 for k in smap.blades],
        "n_h": smap.n_h, "points": int(smap.max_multiplier.size), "unstable_points": int((~smap.stable).sum()),
        "max_multiplier": float(smap.max_multiplier[worst]),
        "at_omega_rad_s": float(smap.omega[worst[0]]), "at_delta": float(smap.delta[worst[1]]),
        "png": str(png), "csv": str(csv), "seconds": seconds,
    }
    text = (f"{payload['points']} points ({payload['unstable_points']} unstable) in {seconds:.2f} s; "
            f"largest |mu| = {payload['max_multiplier']:.6f} at Omega = {payload['at_omega_rad_s']:.6g} rad/s, "
            f"delta = {payload['at_delta']:+.4g}\nwrote {png} and {csv}")
    emit(args, payload, text)
    return 0


def _axis(text, option: str):
    """``NAME:START:STOP:COUNT`` -> (name, values)."""
    if text is None or ":" not in str(text):
        raise CliError(f"{option}: expected NAME:START:STOP:COUNT (e.g. a:-1:10:111), got {text!r}")
    name, spec = str(text).split(":", 1)
    return name.strip(), np.linspace(*parse_range_spec(spec, option))


def run_system(args, system) -> int:
    """``grstab map --system NAME --x a:.. --y q:..``: the stability chart of a built-in system over
    two of its parameters (``--param`` fixes the others), CSV + PNG."""
    from ..systems import get_system
    from ..systems.sweep import parameter_map, plot, write_csv
    from .common import parse_params

    if args.uncertain != "stiffness":
        raise CliError("--uncertain: a rotor option; not meaningful with --system")
    if check_cluster_arguments(args):
        raise CliError("--workers/--scheduler: not yet with --system (rotor maps only)")
    if args.nh < 1:
        raise ValueError(f"--nh: must be a positive integer, got {args.nh}")
    (x_name, xs), (y_name, ys) = _axis(args.x, "--x"), _axis(args.y, "--y")
    fixed = parse_params(args.param)
    tol = parse_float(args.tol, "--tol")
    if not tol >= 0.0:
        raise CliError(f"--tol: must be >= 0, got {tol}")
    name = args.system

    def factory(**values):
        return get_system(name, **values)

    for corner in ((xs[0], ys[0]), (xs[-1], ys[-1])):  # the parameters are valid, the model finite there
        system_rate(factory(**{**fixed, x_name: corner[0], y_name: corner[1]}), f"--x/--y")
    png, csv = output_paths(args)
    check_cost(args, switched_cost(xs.size * ys.size, args.nh, system.n_states))
    start = time.perf_counter()
    pmap = parameter_map(factory, x_name, xs, y_name, ys, fixed=fixed, n_h=args.nh, tol=tol)
    seconds = time.perf_counter() - start
    write_csv(pmap, csv)
    plot(pmap, png)
    worst = np.unravel_index(np.argmax(pmap.max_multiplier), pmap.max_multiplier.shape)
    payload = {
        "system": pmap.system, "parameters": fixed, "x": x_name, "y": y_name, "n_h": pmap.n_h, "tol": tol,
        "points": int(pmap.max_multiplier.size), "unstable_points": int((~pmap.stable).sum()),
        "max_multiplier": float(pmap.max_multiplier[worst]),
        f"at_{x_name}": float(pmap.x[worst[0]]), f"at_{y_name}": float(pmap.y[worst[1]]),
        "png": str(png), "csv": str(csv), "seconds": seconds,
    }
    text = (f"{payload['points']} points ({payload['unstable_points']} unstable) in {seconds:.2f} s; "
            f"largest |mu| = {payload['max_multiplier']:.6f} at {x_name} = {pmap.x[worst[0]]:.6g}, "
            f"{y_name} = {pmap.y[worst[1]]:.6g}\nwrote {png} and {csv}")
    emit(args, payload, text)
    return 0
