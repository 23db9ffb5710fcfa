"""Hammond rotor with the saturated lead-lag damper: what the Lyapunov exponents say (spec 03).

1. Isotropic rotor (four saturated dampers): scan C_L/C_d; the largest exponent along the
   simulated motion, the lag amplitude of the motion it settles on, and the largest Floquet
   exponent of the equilibrium's linearisation (the linear rotor with C = C_L). The transition
   is where that linear exponent crosses zero (found by root finding).
2. One damper removed (blade 1): the same scan, then for small C_L/C_d a long run: the
   convergence of the largest exponent, its spread over consecutive blocks, its sensitivity to
   the time step and propagator, a Poincare section once per revolution and the lag spectrum.

Nothing is tuned: every run starts from a 0.01 deg lag of blade 1 at the preset's 20.7 rad/s.
Prints markdown; figures go to docs/img/lce_hammond_*.png.

    . ros2_ws/env.sh && python bench/hammond_lce_study.py            # about 25 min on one core
"""
from __future__ import annotations

import argparse
import os
import pathlib
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # 12x12 work: threads only add overhead

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from grstab import floquet, lce, presets  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
ONE_OUT = np.array([-1.0, 0.0, 0.0, 0.0])  # blade 1's damper removed


def linear_largest(rotor, omega, cl_ratio, damping_deviation=0.0) -> float:
    """Largest Floquet exponent (1/s) of the linear rotor with C = cl_ratio * C_d."""
    aged = rotor.aged(damping_deviation=(1.0 + np.asarray(damping_deviation)) * cl_ratio - 1.0)
    r = floquet.monodromy(aged, omega)
    return float(np.log(np.abs(floquet.multipliers(r)[0])) / floquet.rotor_period(omega))


def simulate(rotor, cl_ratio, removed, transient, duration, steps_per_rev, method="cn", history=False):
    nonlinear = rotor.with_damper("saturated", cl_ratio)
    if removed:
        nonlinear = nonlinear.aged(damping_deviation=ONE_OUT)
    state0 = np.zeros(nonlinear.n_states)
    state0[2] = np.deg2rad(0.01)
    dt = floquet.rotor_period(rotor.omega_nominal) / steps_per_rev
    return lce.rotor_lce(nonlinear, state0, duration, dt, transient=transient, method=method, history=history)


def lag_amplitude_deg(run) -> np.ndarray:
    return np.rad2deg(np.abs(run.states[-run.lce.steps - 1:, 2:6]).max(axis=0))


def scan(rotor, ratios, removed, transient, duration, steps_per_rev):
    omega = rotor.omega_nominal
    rows = []
    for ratio in ratios:
        start = time.perf_counter()
        run = simulate(rotor, ratio, removed, transient, duration, steps_per_rev)
        rows.append(dict(ratio=ratio, lce=run.lce.exponents, raw=run.lce.raw_exponents, paired=run.lce.paired_with,
                         amplitude=lag_amplitude_deg(run),
                         linear=linear_largest(rotor, omega, ratio, ONE_OUT if removed else 0.0),
                         seconds=time.perf_counter() - start))
    return rows


def print_scan(rows, title):
    print(f"\n### {title}\n")
    print("| C_L/C_d | largest LCE (1/s) | 2nd LCE (1/s) | raw 1st, 2nd (1/s) | lag amplitude, max over blades (deg) | "
          "equilibrium: largest linear Floquet exponent (1/s) | run (s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['ratio']:.3f} | {r['lce'][0]:+.4f} | {r['lce'][1]:+.4f} | {r['raw'][0]:+.4f}, {r['raw'][1]:+.4f} | "
              f"{r['amplitude'].max():.5f} | {r['linear']:+.4f} | {r['seconds']:.0f} |")


def plot_scan(rows_iso, rows_one, critical_iso, critical_one, path):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 7), sharex=True)
    for rows, critical, label, colour in ((rows_iso, critical_iso, "4 dampers", "C0"),
                                          (rows_one, critical_one, "blade 1 damper removed", "C3")):
        ratio = np.array([r["ratio"] for r in rows])
        ax1.plot(ratio, [r["lce"][0] for r in rows], "o-", color=colour, label=f"largest LCE, {label}")
        ax1.plot(ratio, [r["linear"] for r in rows], "--", color=colour, alpha=0.6,
                 label=f"linear Floquet at C = C_L, {label}")
        ax1.axvline(critical, color=colour, lw=0.8, ls=":")
        ax2.plot(ratio, [r["amplitude"].max() for r in rows], "s-", color=colour, label=label)
        ax2.axvline(critical, color=colour, lw=0.8, ls=":")
    ax1.axhline(0.0, color="k", lw=0.6)
    ax1.set_ylabel("exponent (1/s)")
    ax1.set_ylim(-1.2, 0.8)
    ax1.legend(fontsize=7)
    ax1.set_title("hammond1974, saturated dampers, 20.7 rad/s (dotted: linear transition)")
    ax2.axhline(0.015, color="grey", lw=0.8, ls="--")
    ax2.text(0.6, 0.016, "0.015 deg (Tamer & Masarati)", fontsize=7, color="grey")
    ax2.set_ylabel("lag amplitude (deg)")
    ax2.set_xlabel("C_L / C_d")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def block_estimates(result, dt, n_blocks):
    """Largest-exponent estimates over ``n_blocks`` consecutive equal blocks (from the running sums)."""
    sums = result.history * (dt * np.arange(1, result.steps + 1))[:, None]
    per = result.steps // n_blocks
    edges = per * np.arange(1, n_blocks + 1) - 1
    blocks = np.diff(np.vstack([np.zeros(sums.shape[1]), sums[edges]]), axis=0) / (per * dt)
    return np.sort(blocks, axis=1)[:, ::-1][:, 0]


def long_run(rotor, ratio, transient, duration, steps_per_rev, n_blocks):
    start = time.perf_counter()
    run = simulate(rotor, ratio, True, transient, duration, steps_per_rev, history=True)
    dt = floquet.rotor_period(rotor.omega_nominal) / steps_per_rev
    blocks = block_estimates(run.lce, dt, n_blocks)
    return dict(run=run, dt=dt, blocks=blocks, seconds=time.perf_counter() - start)


def plot_long_run(rotor, lr, ratio, steps_per_rev, path):
    run, dt = lr["run"], lr["dt"]
    history = np.sort(run.lce.history, axis=1)[:, ::-1]
    t_avg = dt * np.arange(1, run.lce.steps + 1)
    after = run.states[-run.lce.steps - 1:]
    section = after[::steps_per_rev]  # once per revolution, at blade-1 azimuth 0
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    ax = axes[0, 0]
    ax.plot(t_avg, history[:, 0], label="largest")
    ax.plot(t_avg, history[:, 1], label="2nd")
    ax.axhspan(-0.002, 0.002, color="grey", alpha=0.3, label="0 +- 0.002 1/s")
    ax.set_ylim(-0.3, 0.1)
    ax.set_xscale("log")
    ax.set_xlabel("averaging time (s)")
    ax.set_ylabel("running estimate (1/s)")
    ax.set_title(f"LCE convergence, C_L/C_d = {ratio:g}, blade 1 damper removed", fontsize=9)
    ax.legend(fontsize=7)
    ax = axes[0, 1]
    ax.plot(np.arange(1, lr["blocks"].size + 1), lr["blocks"], "o")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("block")
    ax.set_ylabel("largest exponent over the block (1/s)")
    ax.set_title(f"{len(lr['blocks'])} consecutive blocks", fontsize=9)
    ax = axes[1, 0]
    ax.plot(np.rad2deg(section[:, 2]), np.rad2deg(section[:, 2 + rotor.n_dof]), ".", ms=2)
    ax.set_xlabel("blade 1 lag (deg)")
    ax.set_ylabel("blade 1 lag rate (deg/s)")
    ax.set_title(f"Poincare section once per revolution ({section.shape[0]} points)", fontsize=9)
    ax = axes[1, 1]
    lag = after[:, 2] - after[:, 2].mean()
    spectrum = np.abs(np.fft.rfft(lag * np.hanning(lag.size)))
    freq = np.fft.rfftfreq(lag.size, dt)
    ax.semilogy(freq, spectrum / spectrum.max())
    ax.set_xlim(0, 4 * rotor.omega_nominal / (2 * np.pi))
    ax.set_ylim(1e-9, 2)
    ax.set_xlabel("frequency (Hz); rotor 3.29 Hz")
    ax.set_ylabel("blade 1 lag spectrum (normalised)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--transient", type=float, default=60.0, help="s simulated before averaging (default 60)")
    parser.add_argument("--duration", type=float, default=120.0, help="averaging time per scan point, s (default 120)")
    parser.add_argument("--long", type=float, default=1200.0, help="averaging time of the long runs, s (default 1200)")
    parser.add_argument("--steps-per-rev", type=int, default=128)
    args = parser.parse_args()
    rotor = presets.hammond1974()
    omega = rotor.omega_nominal
    print(f"# hammond1974 + saturated dampers at {omega} rad/s: LCE study\n")
    print(f"command: `python bench/hammond_lce_study.py --transient {args.transient:g} --duration {args.duration:g} "
          f"--long {args.long:g} --steps-per-rev {args.steps_per_rev}`; RK4 + Crank-Nicolson, "
          f"dt = T/{args.steps_per_rev}, start 0.01 deg lag on blade 1")

    critical_iso = brentq(lambda c: linear_largest(rotor, omega, c), 0.0, 1.0, xtol=1e-6)
    critical_one = brentq(lambda c: linear_largest(rotor, omega, c, ONE_OUT), 0.0, 1.0, xtol=1e-6)
    print(f"\nlinear transition (largest Floquet exponent of the rotor with C = C_L crosses 0): "
          f"C_L/C_d = {critical_iso:.4f} (4 dampers), {critical_one:.4f} (blade 1 damper removed)")

    ratios_iso = [0.0, 0.1, 0.2, 0.3, 0.33, 0.35, 0.37, 0.4, 0.5, 0.75, 1.0]
    rows_iso = scan(rotor, ratios_iso, False, args.transient, args.duration, args.steps_per_rev)
    print_scan(rows_iso, "Isotropic rotor (4 saturated dampers)")
    ratios_one = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.73, 0.76, 0.8, 0.9, 1.0]
    rows_one = scan(rotor, ratios_one, True, args.transient, args.duration, args.steps_per_rev)
    print_scan(rows_one, "Blade 1 damper removed (3 saturated dampers)")
    # amplitude ~ linear in (C* - C_L) near the transition: extrapolate the last two scan points
    # below it whose equilibrium grows at >= 0.03 1/s (closer, the motion has not settled in the
    # transient: the approach to the cycle slows down like the growth rate)
    for rows, critical, label in ((rows_iso, critical_iso, "4 dampers"), (rows_one, critical_one, "one removed")):
        below = [r for r in rows if r["linear"] >= 0.03][-2:]
        (x0, a0), (x1, a1) = [(r["ratio"], r["amplitude"].max()) for r in below]
        print(f"\n{label}: amplitude extrapolated to zero at C_L/C_d = {x1 - a1 * (x1 - x0) / (a1 - a0):.4f} "
              f"(from {x0:g}, {x1:g}); linear transition {critical:.4f}")
    plot_scan(rows_iso, rows_one, critical_iso, critical_one, IMG / "lce_hammond_scan.png")

    print("\n### One damper removed, long runs\n")
    n_blocks = 12
    print(f"averaging {args.long:g} s after {args.transient:g} s; {n_blocks} consecutive blocks of "
          f"{args.long / n_blocks:g} s\n")
    print("| C_L/C_d | largest LCE (1/s) | block mean +- std (1/s) | block min .. max | 2nd LCE | lag amplitude (deg) | run (s) |")
    print("|---|---|---|---|---|---|---|")
    for ratio in (0.0, 0.4):
        lr = long_run(rotor, ratio, args.transient, args.long, args.steps_per_rev, n_blocks)
        b, e = lr["blocks"], lr["run"].lce.exponents
        print(f"| {ratio:g} | {e[0]:+.5f} | {b.mean():+.5f} +- {b.std(ddof=1):.5f} | {b.min():+.5f} .. {b.max():+.5f} | "
              f"{e[1]:+.4f} | {lag_amplitude_deg(lr['run']).max():.5f} | {lr['seconds']:.0f} |")
        plot_long_run(rotor, lr, ratio, args.steps_per_rev, IMG / f"lce_hammond_oneout_cl{ratio:g}.png")

    print("\n### Sensitivity of the C_L = 0, one-removed estimate to the discretisation\n")
    print(f"averaging {args.duration:g} s after {args.transient:g} s\n")
    print("| steps per rev | method | largest LCE (1/s) | 2nd LCE (1/s) |")
    print("|---|---|---|---|")
    for steps, method in ((64, "cn"), (128, "cn"), (256, "cn"), (128, "expm")):
        run = simulate(rotor, 0.0, True, args.transient, args.duration, steps, method)
        print(f"| {steps} | {method} | {run.lce.exponents[0]:+.5f} | {run.lce.exponents[1]:+.4f} |")


if __name__ == "__main__":
    main()
