"""Identification near its statistical limit: the identifier's spread over seeds against the
Cramér–Rao bound (grstab.bound), per sensor preset, and the calibration of its reported sigma.

For each sensor preset (grstab.sensors) and seed: the nominal sanches2013 rotor under the
simulator's default excitation, ``--window-s`` of data after the prefilter has settled; the
monitor's identification input (grstab.estimate: the lag-angle prefilter, ``id_input
lag_angle``; and, where lag rates and accelerations are measured, the measured channels,
``id_input auto``) into the identifier (grstab.identify) with the monitor's defaults; the
estimate at the end of the run. Reported per preset and input, pooled over the four blades:

- ``std``: the spread of the estimates over seeds (the truth is 0), per deviation;
- ``CRB``: the Cramér–Rao standard deviation from the channels (``grstab.bound.model_bound``,
  the RMS over seeds of each seed's bound over the identifier's window), and, for the measured
  input, of its equation-error regression (``equation_error_bound``);
- ``ratio``: std / CRB (target: at most 1.5);
- ``coverage``: how often the true value lies within the reported 1-sigma (target 68 %);
- ``bias``: the mean estimate.

    python bench/identification.py                 # 30 seeds, ideal typical minimal (about 4 min)
    python bench/identification.py --seeds 8 --json out/identification.json
    python bench/identification.py --presets minimal --seeds 8 --zeta-f 0.0425   # the rotor's own damping
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from grstab.bound import equation_error_bound, model_bound
from grstab.estimate import ChannelReconstruction
from grstab.identify import SlidingWindowIdentifier
from grstab.pipeline import MonitorConfig, SampleBatch
from grstab.presets import sanches2013
from grstab.sensors import PRESETS
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, RotorSimulator

DT = 1e-3
CONFIG = MonitorConfig()  # the monitor's identification defaults


def simulate_identifiers(rotor, sensors_name: str, seed: int, window_s: float, inputs: tuple[str, ...],
                         zeta_f: float = 0.2):
    """One run's identifiers and channel reconstructions, per input (fed as the monitor feeds
    them), and its simulator samples."""
    sensors = PRESETS[sensors_name]
    reconstructions = {name: ChannelReconstruction(rotor, 1.0 / DT, zeta_f=zeta_f, prefilter_always=name == "lag_angle",
                                                   sensor_delay_s=sensors.anti_alias_delay_s(DT)) for name in inputs}
    settle = reconstructions[inputs[0]].design.settle_s if "lag_angle" in inputs else 0.0
    duration = math.ceil(settle) + window_s + 0.5
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    sim = RotorSimulator(rotor, DT, excitation=DEFAULT_EXCITATION, sensors=sensors, seed=seed, initial_state=state0)
    identifiers = {name: SlidingWindowIdentifier(rotor, CONFIG.id_window_s, CONFIG.id_prior_std, CONFIG.id_instrument_delay,
                                                 CONFIG.id_model_sigma) for name in inputs}
    truth = []
    for _ in range(int(round(duration / 0.5))):
        out = sim.step(int(round(0.5 / DT)))
        truth.append(out)
        batch = SampleBatch.from_measured(out.time, out.measured_azimuth, out.measured_omega, out.measured)
        for name in inputs:
            used = reconstructions[name].process(batch)
            if used.restart:
                identifiers[name].break_continuity()
            ident = used.identification
            if ident is not None and len(ident):
                identifiers[name].update(ident.stamps, ident.azimuth, ident.omega, ident.q, ident.qd, ident.qdd)
    return identifiers, reconstructions, truth


def run_seed(rotor, sensors_name: str, seed: int, window_s: float, inputs: tuple[str, ...], zeta_f: float = 0.2):
    """One run: per input, (estimates (2, N), reported sigmas (2, N)); the bounds (2, N) per kind."""
    sensors = PRESETS[sensors_name]
    identifiers, reconstructions, truth = simulate_identifiers(rotor, sensors_name, seed, window_s, inputs, zeta_f)
    results = {}
    for name, identifier in identifiers.items():
        est = identifier.estimate().calibrated(reconstructions[name].variance_factor())  # as the monitor publishes it
        results[name] = (np.stack([est.stiffness_deviation, est.damping_deviation]),
                         np.stack([est.stiffness_std_calibrated, est.damping_std_calibrated]))
    window = int(round(window_s / DT))
    time_s = np.concatenate([t.time for t in truth])[-window:]
    psi = np.concatenate([t.azimuth for t in truth])[-window:]
    state = np.concatenate([t.state for t in truth])[-window:]
    acc = np.concatenate([t.acceleration for t in truth])[-window:]
    assert np.all(np.diff(time_s) > 0)
    bounds = {"model": model_bound(rotor, sensors, DT, psi, rotor.omega_nominal, acc[:, :2])}
    if "auto" in inputs:
        bounds["equation_error"] = equation_error_bound(rotor, sensors, state, rotor.omega_nominal)
    return results, {k: np.stack([b.stiffness_std, b.damping_std]) for k, b in bounds.items()}


def summarise(estimates, sigmas, bounds):
    """Pooled statistics per deviation (0: dK, 1: dC); arrays (seeds, 2, N)."""
    estimates, sigmas = np.asarray(estimates), np.asarray(sigmas)
    out = {}
    for p, name in enumerate(("dK", "dC")):
        e, s = estimates[:, p], sigmas[:, p]
        std = float(np.sqrt(np.mean(np.var(e, axis=0, ddof=1))))
        row = {"std": std, "bias": float(np.mean(e)), "coverage": float(np.mean(np.abs(e) <= s)),
               "reported_sigma": float(np.sqrt(np.mean(s**2)))}
        for kind, b in bounds.items():
            crb = float(np.sqrt(np.mean(np.asarray(b)[:, p] ** 2)))
            row[f"crb_{kind}"] = crb
            row[f"ratio_{kind}"] = std / crb
        out[name] = row
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--presets", nargs="+", default=["ideal", "typical", "minimal"], choices=sorted(PRESETS))
    parser.add_argument("--window-s", type=float, default=10.0)
    parser.add_argument("--zeta-f", type=float, default=0.2, help="damping of the prefilter's resonance "
                        "(grstab.estimate; the monitor's is 0.2)")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args(argv)
    rotor = sanches2013()
    started = time.time()
    table = {}
    for preset in args.presets:
        measured_rates = {"lag_rate", "lag_acceleration"} <= set(PRESETS[preset].present)
        inputs = ("lag_angle", "auto") if measured_rates else ("lag_angle",)
        runs = [run_seed(rotor, preset, seed, args.window_s, inputs, args.zeta_f) for seed in range(args.seeds)]
        for name in inputs:
            kinds = ("model", "equation_error") if name == "auto" else ("model",)
            table[f"{preset}/{name}"] = summarise([r[0][name][0] for r in runs], [r[0][name][1] for r in runs],
                                                  {k: [r[1][k] for r in runs] for k in kinds})
        print(f"{preset}: {args.seeds} seeds done ({time.time() - started:.0f} s)", file=sys.stderr)
    print(f"sanches2013, default excitation, {args.window_s:g} s window, {args.seeds} seeds, zeta_f {args.zeta_f:g}; "
          f"std over seeds vs the Cramér–Rao bound (CRB from the channels; eq.-error CRB of the measured-channel regression)")
    print("| sensors | identification input | deviation | std | CRB | std / CRB | eq.-error CRB | std / eq.-error CRB "
          "| reported sigma | coverage of 1 sigma | bias |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for key, rows in table.items():
        preset, name = key.split("/")
        for dev, row in rows.items():
            eq = (f"{row['crb_equation_error']:.2e} | {row['ratio_equation_error']:.2f}"
                  if "crb_equation_error" in row else "– | –")
            print(f"| {preset} | {'lag-angle prefilter' if name == 'lag_angle' else 'measured channels'} | {dev} "
                  f"| {row['std']:.2e} | {row['crb_model']:.2e} | {row['ratio_model']:.2f} | {eq} "
                  f"| {row['reported_sigma']:.2e} | {100 * row['coverage']:.0f} % | {row['bias']:+.1e} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seeds": args.seeds, "window_s": args.window_s, "table": table}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
