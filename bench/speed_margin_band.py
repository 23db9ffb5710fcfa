"""The constant-speed μ margins of the detection benchmark's healthy rotors across a hunting band.

    . ros2_ws/env.sh && python bench/speed_margin_band.py [--offsets -0.01 -0.005 0 0.005 0.01]

A governor's hunting moves the rotor through speeds whose constant-speed margin differs from the
nominal's by several per cent per per cent of speed. A healthy rotor in a benchmark of false
alarms should keep its margin above the monitor's ``margin_warn`` over the band it hunts in; this
prints, per preset and speed offset (fraction of the nominal speed), the stiffness and damping
margins (n_h 30, foh) of the rotor alone and on the benchmark's airframe
(:data:`detection.AIRFRAME_MODE`), or the largest Floquet multiplier where the rotor is unstable.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

from detection import AIRFRAME_MODE, rotor_of  # noqa: E402
from grstab import floquet  # noqa: E402
from grstab.margin import mu_margin  # noqa: E402
from grstab.model import Airframe  # noqa: E402
from grstab.systems.rotor import RotorSystem  # noqa: E402


def margin_text(rotor, omega: float, uncertain: str, airframe: Airframe) -> str:
    if uncertain == "stiffness" and not (rotor.lag_stiffness > 0.0).any():
        return "–"
    multiplier = floquet.max_multiplier(floquet.system_monodromy(RotorSystem(rotor, omega, airframe=airframe)))
    if multiplier >= 1.0:
        return f"unstable ({multiplier:.4f})"
    return f"{mu_margin(rotor, omega, uncertain, n_h=30, airframe=airframe).margin:.1%}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--offsets", nargs="+", type=float, default=[-0.01, -0.0075, -0.005, -0.0025, 0.0, 0.005, 0.01])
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
