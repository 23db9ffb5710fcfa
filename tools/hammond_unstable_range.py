"""Unstable rotor-speed ranges of the hammond1974 preset by switched Floquet analysis.

Four damping configurations: nominal; one lag damper out (blade 4); all lag dampers out (landing
gear dampers kept); no damping at all (lag and landing-gear dampers out). Prints the unstable
intervals and writes docs/img/hammond_unstable_range.png (largest multiplier modulus and the
largest Floquet exponent real part, log(max|mu|)/T, against the rotor speed).

    python tools/hammond_unstable_range.py [--nh 200] [--step 0.05] [--min-omega 1] [--max-omega 60] [-o PNG]
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np

from grstab.floquet import floquet_exponents, max_multiplier
from grstab.lft import UncertainLTP
from grstab.presets import hammond1974
from grstab.stability_map import stability_map, unstable_intervals

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Conservative (undamped) rotors have their stable multipliers on the unit circle, where round-off
# leaves max|mu| - 1 at about 1e-13: count a speed as unstable above this.
TOLERANCE = 1e-9
CHECK_SPEEDS = (0.1, 1.0, 2.0, 5.0, 10.0, 40.0, 60.0)  # those inside the scanned range


def cases():
    rotor = hammond1974()
    no_gear_damping = rotor.replace(hub_damping=np.zeros(2))
    # (label, rotor, blades whose lag damper deviates, deviation)
    return [
        ("nominal (all dampers)", rotor, None, 0.0),
        ("one lag damper out (blade 4)", rotor, (3,), -1.0),
        ("all lag dampers out, gear dampers kept", rotor, None, -1.0),
        ("no damping at all (lag and gear)", no_gear_damping, None, -1.0),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nh", type=int, default=200, help="switched sub-intervals per period")
    parser.add_argument("--step", type=float, default=0.05, help="rotor-speed grid step, rad/s")
    # Below about 1 rad/s the period exceeds 6 s and the blades without spring or damper are
    # nearly free (a double multiplier at 1): the switched scan's error there exceeds the margins.
    parser.add_argument("--min-omega", type=float, default=1.0, help="smallest rotor speed, rad/s")
    parser.add_argument("--max-omega", type=float, default=60.0, help="largest rotor speed, rad/s")
    parser.add_argument("-o", "--output", default=str(ROOT / "docs/img/hammond_unstable_range.png"))
    args = parser.parse_args()
    omegas = np.arange(args.min_omega, args.max_omega + 0.5 * args.step, args.step)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rotor = hammond1974()
    nu = np.sqrt(rotor.hinge_offset * rotor.static_moment[0] / rotor.inertia[0])
    hub = np.sqrt(rotor.hub_stiffness / rotor.hub_mass)
    print(f"lag frequency nu = sqrt(a S / J) = {nu:.4f} per rev; hub modes sqrt(K/M) = {hub[0]:.2f}, {hub[1]:.2f} "
          f"rad/s; regressing lag (1 - nu) Omega meets them at Omega = {hub[0] / (1 - nu):.2f}, {hub[1] / (1 - nu):.2f} rad/s")
    fig, (ax_mu, ax_rate) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    print(f"hammond1974, switched Floquet n_h = {args.nh}, Omega = {omegas[0]:g}..{omegas[-1]:g} rad/s "
          f"step {args.step:g}, unstable where max|mu| > 1 + {TOLERANCE:g}")
    for label, rotor, blades, deviation in cases():
        smap = stability_map(rotor, omegas, [deviation], "damping", blades, args.nh)
        largest = smap.max_multiplier[:, 0]
        growth = np.log(largest) * omegas / (2 * np.pi)  # 1/s
        intervals = unstable_intervals(omegas, largest, TOLERANCE)
        text = ", ".join(f"{a:.2f}-{b:.2f}" for a, b in intervals) or "none"
        print(f"- {label}: unstable for Omega in {text} rad/s; largest growth rate {growth.max():+.4f} 1/s "
              f"at {omegas[np.argmax(growth)]:.2f} rad/s")
        checks = []
        for omega in (w for w in CHECK_SPEEDS if omegas[0] <= w <= omegas[-1]):
            # accurate integration, independent of n_h; the leading exponent's imaginary part is the
            # growing mode's frequency in the rotating frame (modulo Omega)
            ltp = UncertainLTP(rotor, omega, "damping", blades)
            r = ltp.monodromy(np.full(ltp.p, deviation))
            leading = floquet_exponents(r, ltp.period)[0]
            checks.append(f"{omega:g}: {max_multiplier(r):.9f} ({abs(leading.imag):.3f} rad/s)")
        print(f"  accurate max|mu| (|Im| of the leading exponent) at Omega = {'; '.join(checks)}")
        ax_mu.plot(omegas, largest, label=label)
        ax_rate.plot(omegas, growth, label=label)
    for ax in (ax_mu, ax_rate):
        ax.grid(True, alpha=0.3)
    ax_mu.axhline(1.0, color="black", linestyle="--", linewidth=1)
    ax_rate.axhline(0.0, color="black", linestyle="--", linewidth=1)
    ax_mu.set_ylabel("max |mu|")
    ax_rate.set_ylabel("max Re(Floquet exponent) (1/s)")
    ax_rate.set_xlabel("rotor speed Omega (rad/s)")
    ax_mu.legend(fontsize=8)
    ax_mu.set_title(f"hammond1974: largest characteristic multiplier (switched Floquet, n_h = {args.nh})", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
