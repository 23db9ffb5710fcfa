"""``grstab map``: largest multiplier over rotor speed x deviation, CSV + PNG with the |mu| = 1 boundary."""
from __future__ import annotations

import pathlib
import time

import numpy as np

from .. import stability_map
from . import CliError
from .common import (add_blades_argument, add_json_argument, add_limit_arguments, add_rotor_arguments, check_cost,
                     emit, load_rotor_arg, parse_blades, parse_range_spec, rotor_rate, switched_cost)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "map", help="stability map: max |mu| over rotor speed x stiffness/damping deviation (CSV + PNG)",
        description="Largest characteristic multiplier (switched Floquet, batched) on a grid of rotor speed x "
                    "relative deviation applied to the chosen blades together; writes the PNG (-o) and a CSV "
                    "next to it (or --csv).")
    add_rotor_arguments(parser, omega=False)
    parser.add_argument("--omega-range", required=True, help="rotor speeds START:STOP:COUNT in rad/s ('pi' allowed)")
    parser.add_argument("--delta-range", required=True, help="relative deviations START:STOP:COUNT (e.g. -0.2:0.2:41)")
    parser.add_argument("--uncertain", default="stiffness", help="stiffness (default) or damping")
    add_blades_argument(parser, "blades, 1-based, given the deviation together (default: all, symmetric)")
    parser.add_argument("--nh", type=int, default=100, help="switched sub-intervals per period (default 100)")
    parser.add_argument("-o", "--output", required=True, help="PNG file to write")
    parser.add_argument("--csv", help="CSV file to write (default: the PNG path with .csv)")
    add_json_argument(parser)
    add_limit_arguments(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    rotor = load_rotor_arg(args)
    omega_range = parse_range_spec(args.omega_range, "--omega-range")
    if min(omega_range[:2]) <= 0.0:
        raise ValueError(f"--omega-range: rotor speeds must be positive, got {args.omega_range!r}")
    delta_range = parse_range_spec(args.delta_range, "--delta-range", deviation=True)
    if args.uncertain not in ("stiffness", "damping"):
        raise ValueError(f"--uncertain: expected stiffness or damping, got {args.uncertain!r}")
    if args.nh < 1:
        raise ValueError(f"--nh: must be a positive integer, got {args.nh}")
    png = pathlib.Path(args.output)
    csv = pathlib.Path(args.csv) if args.csv else png.with_suffix(".csv")
    for option, path in (("-o", png), ("--csv", csv)):  # before computing, not after
        if not path.parent.is_dir():
            raise CliError(f"{option}: the directory of {path} does not exist")
    blades = parse_blades(args.blades, rotor.n_blades)
    rotor_rate(rotor, max(omega_range[:2]), "--omega-range")  # CliError when the model overflows there
    check_cost(args, switched_cost(omega_range[2] * delta_range[2], args.nh, rotor.n_states))
    omegas, deltas = np.linspace(*omega_range), np.linspace(*delta_range)
    start = time.perf_counter()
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
