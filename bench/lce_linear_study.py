"""Linear checks of the LCE method at full resolution (spec 03), with figures for docs/lce.md.

1. Blade flapping over the advance ratio 0 <= mu <= 1.5: the two exponents against the real parts
   of the Floquet exponents, and the advance ratios where the multipliers turn from a complex pair
   (one double exponent) to two real ones (two distinct exponents) and back.
2. The sliding window on sanches2013 at 1 kHz: the error of the leading pair after convergence
   for several window lengths, in raw SI coordinates and in the energy coordinates of
   ``lce.rotor_state_scale``; and the response to the +8.5 % stiffness step.

    . ros2_ws/env.sh && python bench/lce_linear_study.py      # about 2 min on one core
"""
from __future__ import annotations

import os
import pathlib

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from grstab import floquet, lce, model, presets  # noqa: E402

IMG = pathlib.Path(__file__).resolve().parents[1] / "docs" / "img"
LOCK, NU, PERIOD = 12.0, 1.0, 2.0 * np.pi


def flapping_matrix(t, mu):
    t = np.asarray(t, dtype=float)
    a = np.zeros(t.shape + (2, 2))
    a[..., 0, 1] = 1.0
    a[..., 1, 0] = -(NU**2 + LOCK / 8.0 * (4.0 / 3.0 * mu * np.cos(t) + mu**2 * np.sin(2.0 * t)))
    a[..., 1, 1] = -LOCK / 8.0 * (1.0 + 4.0 / 3.0 * mu * np.sin(t))
    return a


def flapping_monodromy(mu):
    return floquet.ltp_monodromy(lambda t: flapping_matrix(t, mu), PERIOD, 2, rtol=1e-12)


def flapping_floquet(mu):
    """Real parts of the two Floquet exponents (descending)."""
    return np.sort(np.log(np.abs(floquet.multipliers(flapping_monodromy(mu)))) / PERIOD)[::-1]


def discriminant(mu):
    """``tr(R)^2 - 4 det(R)``: negative for a complex pair of multipliers, positive for two real ones."""
    r = flapping_monodromy(mu)
    return np.trace(r) ** 2 - 4.0 * np.linalg.det(r)


def flapping_section():
    print("### Blade flapping, g = 12, nu = 1 (nondimensional time = azimuth)\n")
    grid = np.linspace(0.0, 1.5, 301)
    disc = np.array([discriminant(mu) for mu in grid])
    crossings = [brentq(discriminant, grid[i], grid[i + 1], xtol=1e-10)
                 for i in np.flatnonzero(np.sign(disc[:-1]) != np.sign(disc[1:]))]
    unstable = brentq(lambda mu: flapping_floquet(mu)[0], 1.3, 1.5, xtol=1e-10)
    print("multipliers change between a complex pair and two real values at mu = "
          + ", ".join(f"{c:.4f}" for c in crossings) + f"; the largest exponent crosses 0 at mu = {unstable:.4f}\n")
    reference = np.array([flapping_floquet(mu) for mu in grid])
    mus = np.linspace(0.0, 1.5, 31)
    rows = []
    for mu in mus:
        result = lce.lce_linear(lambda t: flapping_matrix(t, mu), 40 * PERIOD, PERIOD / 400, vectorized=True,
                                transient=5 * PERIOD)
        rows.append((mu, result.exponents, result.paired_with, flapping_floquet(mu)))
    print("40 periods averaged after 5, 400 CN steps per period\n")
    print("| mu | LCE 1 | LCE 2 | paired | Floquet Re 1 | Floquet Re 2 | max abs diff. |")
    print("|---|---|---|---|---|---|---|")
    for mu, e, p, f in rows:
        print(f"| {mu:.2f} | {e[0]:+.5f} | {e[1]:+.5f} | {'yes' if p[0] == 1 else 'no'} | {f[0]:+.5f} | {f[1]:+.5f} | "
              f"{np.abs(e - f).max():.1e} |")
    print(f"\nmax abs difference over the {len(rows)} points: {max(np.abs(e - f).max() for _, e, _, f in rows):.1e}")
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(grid, reference[:, 0], "k-", lw=1, label="Floquet, Re of the exponents")
    ax.plot(grid, reference[:, 1], "k-", lw=1)
    paired = np.array([p[0] == 1 for _, _, p, _ in rows])
    exps = np.array([e for _, e, _, _ in rows])
    ax.plot(mus[paired], exps[paired, 0], "o", mfc="none", color="C0", label="LCE, pair-averaged (double)")
    ax.plot(np.r_[mus[~paired], mus[~paired]], np.r_[exps[~paired, 0], exps[~paired, 1]], "x", color="C3",
            label="LCE, two distinct values")
    for c in crossings:
        ax.axvline(c, color="grey", lw=0.6, ls=":")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("advance ratio mu")
    ax.set_ylabel("exponent (per radian of azimuth)")
    ax.set_title("Blade flapping (g = 12, nu = 1): LCE vs Floquet", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(IMG / "lce_flapping.png", dpi=120)
    plt.close(fig)


def window_section():
    print("\n### Sliding window on sanches2013 at 1 kHz\n")
    nominal = presets.sanches2013()
    stiff = nominal.aged(stiffness_deviation=0.085)
    omega, dt = nominal.omega_nominal, 1e-3
    target = {name: np.sort(np.log(np.abs(floquet.multipliers(floquet.monodromy(r, omega))))
                            / floquet.rotor_period(omega))[::-1][0]
              for name, r in (("nominal", nominal), ("stiff", stiff))}
    warmup, after = 30.0, 20.0
    t = dt * np.arange(1, int((warmup + after) / dt) + 1)
    jac = model.state_matrix(nominal, omega * t, omega)
    scale = lce.rotor_state_scale(nominal)
    print(f"Floquet largest exponent: nominal {target['nominal']:+.5f}, +8.5 % stiffness {target['stiff']:+.5f} 1/s. "
          f"Window estimates after {warmup:g} s, then every 0.1 s for {after:g} s more: the error of the "
          "pair-averaged largest exponent (max over the readings), and the spread of the two raw values of "
          "the leading pair.\n")
    print("| window (s) | coordinates | max error, largest (1/s) | max raw spread of the pair (1/s) | paired in every reading |")
    print("|---|---|---|---|---|")
    n_warm = int(warmup / dt)
    for window_s in (0.5, 1.0, 2.0, 5.0):
        for label, state_scale in (("raw SI", None), ("energy (rotor_state_scale)", scale)):
            window = lce.SlidingWindowLCE(12, 2, int(window_s / dt), state_scale=state_scale)
            window.push_many(jac[:n_warm], dt)
            errors, spreads, paired = [], [], []
            for start in range(n_warm, len(t), 100):
                window.push_many(jac[start:start + 100], dt)
                e = window.estimate()
                errors.append(abs(e.exponents[0] - target["nominal"]))
                spreads.append(e.raw_exponents[0] - e.raw_exponents[1])
                paired.append(e.paired_with[0] == 1)
            print(f"| {window_s:g} | {label} | {max(errors):.1e} | {max(spreads):.3f} | {'yes' if all(paired) else 'no'} |")
    # the stiffening step, read by a 2 s window in energy coordinates
    w = 2000
    window = lce.SlidingWindowLCE(12, 2, w, state_scale=scale)
    window.push_many(jac[:n_warm], dt)
    t_step = t[n_warm - 1]
    t2 = t_step + dt * np.arange(1, int(6.0 / dt) + 1)
    jac2 = np.concatenate([jac[n_warm:n_warm + int(2.0 / dt)], model.state_matrix(stiff, omega * t2, omega)])
    readings, times = [], []
    for k in range(0, jac2.shape[0], 20):
        window.push_many(jac2[k:k + 20], dt)
        readings.append(window.estimate().exponents[0])
        times.append(t_step + dt * (k + 20))
    readings, times = np.array(readings), np.array(times) - (t_step + 2.0)
    settled = times[np.argmax(np.abs(readings - target["stiff"]) < 2e-3)]
    print(f"\n2 s window, +8.5 % stiffness from t = 0: the reading is within 2e-3 1/s of the new value "
          f"{settled:.2f} s after the step")
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(times, readings, label="2 s window, largest (pair-averaged)")
    ax.axhline(target["nominal"], color="C1", ls="--", lw=0.8, label="Floquet, nominal")
    ax.axhline(target["stiff"], color="C2", ls="--", lw=0.8, label="Floquet, +8.5 % stiffness")
    ax.axvline(0.0, color="k", lw=0.6)
    ax.axvline(2.0, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("time after the stiffness step (s)")
    ax.set_ylabel("largest exponent (1/s)")
    ax.set_title("sanches2013: sliding-window LCE through a stiffness step", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(IMG / "lce_window_step.png", dpi=120)
    plt.close(fig)


def main():
    print("## LCE linear checks\n")
    print("command: `python bench/lce_linear_study.py`\n")
    flapping_section()
    window_section()


if __name__ == "__main__":
    main()
