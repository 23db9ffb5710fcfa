"""Whether the detection benchmark's healthy rotors are healthy under the physics of ``--mismatch``.

    . ros2_ws/env.sh && python bench/healthy_rotor.py [--offsets ...] [--hardening 2e3 5e3 --seconds 300 --seed 2]

1. A governor's hunting moves the rotor through speeds whose constant-speed margin differs from
   the nominal's by several per cent per per cent of speed: per preset and speed offset (fraction
   of the nominal speed), the stiffness and damping margins (n_h 30, foh) of the rotor alone and on
   the benchmark's airframe (:data:`detection.AIRFRAME_MODE`), or the largest Floquet multiplier
   where the rotor is unstable. A healthy rotor in a benchmark of false alarms keeps its margin
   above the monitor's ``margin_warn`` over the band it hunts in.
2. A hardening gear stiffens as the hub moves: per gear hardening (1/m^2), the true hub
   displacement's largest per 10 s (mm) of sanches2013 on the airframe mode with the benchmark's
   excitation and coloured sensors at a constant speed. A jump to a limit cycle there is a
   triggered (nonlinear) ground resonance: the rotor is not healthy, whatever the linear margin.
3. How far a weak rotor's margin moves with what the monitor identifies besides the blades
   (``--gear-offsets``, ``--mode-damping-ratios``): sanches2013's margins on the airframe at the
   nominal speed with the gear stiffer along x or y by each fraction, and with the mode's damping
   ratio at each value. The monitor's margin is only as good as these estimates.
"""
from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from detection import AIRFRAME_MODE, rotor_of  # noqa: E402
from grstab import floquet  # noqa: E402
from grstab.margin import mu_margin  # noqa: E402
from grstab.model import Airframe  # noqa: E402
from grstab.sensors import coloured_sensors  # noqa: E402
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, RotorSimulator  # noqa: E402
from grstab.systems.rotor import RotorSystem  # noqa: E402


def margin_text(rotor, omega: float, uncertain: str, airframe: Airframe) -> str:
    if uncertain == "stiffness" and not (rotor.lag_stiffness > 0.0).any():
        return "–"
    multiplier = floquet.max_multiplier(floquet.system_monodromy(RotorSystem(rotor, omega, airframe=airframe)))
    if multiplier >= 1.0:
        return f"unstable ({multiplier:.4f})"
    return f"{mu_margin(rotor, omega, uncertain, n_h=30, airframe=airframe).margin:.1%}"


def hub_maxima_mm(hardening_per_m2: float, seconds: float, seed: int) -> list[float]:
    """The true hub displacement's largest per 10 s (mm), sanches2013 on the airframe mode."""
    rotor = rotor_of("sanches2013")
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    airframe = Airframe(modes=(AIRFRAME_MODE,), gear_hardening=np.full(2, hardening_per_m2))
    sim = RotorSimulator(rotor, 1e-3, excitation=DEFAULT_EXCITATION, seed=seed, initial_state=state0,
                         airframe=airframe, sensors=coloured_sensors())
    return [1e3 * float(np.abs(sim.step(10000).state[:, :2]).max()) for _ in range(int(seconds // 10))]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--offsets", nargs="+", type=float, default=[-0.01, -0.0075, -0.005, -0.0025, 0.0, 0.005, 0.01])
    parser.add_argument("--hardening", nargs="*", type=float, default=[], help="gear hardenings (1/m^2) for part 2")
    parser.add_argument("--seconds", type=float, default=300.0)
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--gear-offsets", nargs="*", type=float, default=[], help="gear stiffness fractions for part 3")
    parser.add_argument("--mode-damping-ratios", nargs="*", type=float, default=[], help="mode damping ratios for part 3")
    args = parser.parse_args(argv)
    print(f"machine: {machine_info()}")
    print("| preset | speed offset | stiffness alone | damping alone | stiffness on the airframe | damping on the airframe |")
    print("|---|---|---|---|---|---|")
    for name in ("sanches2013", "hammond1974"):
        rotor = rotor_of(name)
        for offset in args.offsets:
            omega = rotor.omega_nominal * (1.0 + offset)
            cells = [margin_text(rotor, omega, uncertain, airframe)
                     for airframe in (Airframe(), Airframe(modes=(AIRFRAME_MODE,))) for uncertain in ("stiffness", "damping")]
            print(f"| {name} | {offset:+.2%} | " + " | ".join(cells) + " |", flush=True)
    rotor = rotor_of("sanches2013")
    variants = [(f"gear stiffness {offset:+.1%} along {axis}",
                 rotor.replace(hub_stiffness=rotor.hub_stiffness * (1.0 + offset * np.eye(2)[k])), AIRFRAME_MODE)
                for offset in args.gear_offsets for k, axis in enumerate("xy")]
    variants += [(f"mode damping ratio {zeta:g}", rotor, dataclasses.replace(AIRFRAME_MODE, damping_ratio=zeta))
                 for zeta in args.mode_damping_ratios]
    for label, changed, mode in variants:
        cells = [margin_text(changed, rotor.omega_nominal, uncertain, Airframe(modes=(mode,))) for uncertain in ("stiffness", "damping")]
        print(f"sanches2013 on the airframe, {label}: stiffness {cells[0]}, damping {cells[1]}", flush=True)
    for hardening in args.hardening:
        maxima = hub_maxima_mm(hardening, args.seconds, args.seed)
        print(f"hardening {hardening:g} 1/m^2, seed {args.seed}, hub max per 10 s (mm): "
              + " ".join(f"{x:.1f}" for x in maxima), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
