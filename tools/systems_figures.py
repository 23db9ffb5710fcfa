"""The figures and tables of docs/systems.md: the Ince-Strutt chart of the Mathieu equation, the
blade-flapping LCEs against the advance ratio, and the tail-rotor LCEs against delta_3 with and
without freeplay.

    python tools/systems_figures.py [--out docs/img] [--only mathieu,flapping,tail_rotor,flutter_band]

Prints the numbers quoted in docs/systems.md (run after `. ros2_ws/env.sh`).
"""
from __future__ import annotations

import argparse
import os
import pathlib

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402
import scipy.special  # noqa: E402

from grstab import floquet, lce  # noqa: E402
from grstab.systems import get_system  # noqa: E402
from grstab.systems.sweep import parameter_map, plot  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def mathieu(out: pathlib.Path) -> None:
    a, q = np.linspace(-2.0, 12.0, 281), np.linspace(0.0, 6.0, 121)
    pmap = parameter_map(lambda **p: get_system("mathieu", **p), "a", a, "q", q, n_h=200)
    qs = np.linspace(0.0, 6.0, 121)
    curves = [(f"a_{m}(q)", scipy.special.mathieu_a(m, qs), qs) for m in range(5)]
    curves += [(f"b_{m}(q)", scipy.special.mathieu_b(m, qs), qs) for m in range(1, 5)]
    plot(pmap, out / "mathieu_ince_strutt.png", curves=curves,
         title="Mathieu x'' + (a - 2q cos 2t) x = 0: unstable (red), switched Floquet n_h = 200;\n"
               "scipy's transition curves a_m(q), b_m(q) dashed")
    print(f"## Mathieu: {pmap.max_multiplier.size} points, {int((~pmap.stable).sum())} unstable "
          f"(a -2..12 by 0.05, q 0..6 by 0.05, n_h = 200)")
    print("| q | stability changes along a (cell midpoints) | scipy a_m, b_m in range |")
    print("|---|---|---|")
    from grstab.systems.sweep import boundaries
    for qv in (1.0, 3.0, 5.0):
        j = int(np.argmin(np.abs(q - qv)))
        found = ", ".join(f"{b:.3f}" for b in boundaries(a, pmap.stable[:, j]))
        ref = sorted([scipy.special.mathieu_a(m, qv) for m in range(5)] + [scipy.special.mathieu_b(m, qv) for m in range(1, 5)])
        print(f"| {qv:g} | {found} | {', '.join(f'{r:.3f}' for r in ref if -2 < r < 12)} |")
    print()


def flapping(out: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mus = np.linspace(0.0, 1.8, 37)
    period = 2 * np.pi
    rows = []
    for mu in mus:
        system = get_system("blade_flapping", mu=float(mu))
        reference = np.sort(np.log(np.abs(floquet.multipliers(floquet.system_monodromy(system)))) / period)[::-1]
        result = lce.lce_linear(system.state_matrix, 20 * period, period / 200, vectorized=True, transient=5 * period)
        rows.append((mu, *result.exponents, *reference))
    rows = np.array(rows)
    onset = scipy.optimize.brentq(lambda m: floquet.max_multiplier(floquet.system_monodromy(
        get_system("blade_flapping", mu=m))) - 1.0, 1.3, 1.5, xtol=1e-10)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(rows[:, 0], rows[:, 3], "k-", label="Re Floquet exponents (accurate monodromy)")
    ax.plot(rows[:, 0], rows[:, 4], "k-")
    ax.plot(rows[:, 0], rows[:, 1], "o", mfc="none", label="LCE 1 (discrete QR, 20 revs)")
    ax.plot(rows[:, 0], rows[:, 2], "s", mfc="none", label="LCE 2")
    ax.axhline(0.0, color="grey", linewidth=0.8)
    ax.axvline(onset, color="red", linestyle="--", label=f"instability onset mu = {onset:.4f}")
    ax.set_xlabel("advance ratio mu")
    ax.set_ylabel("exponent (1/rad)")
    ax.set_title("Blade flapping, gamma = 12, nu_beta = 1: LCEs and Floquet exponents", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "flapping_lce_vs_mu.png", dpi=120)
    plt.close(fig)
    print(f"## Blade flapping (gamma = 12, nu_beta = 1): onset mu = {onset:.6f}; "
          f"max |LCE - Re Floquet| over {len(mus)} mu = {np.abs(rows[:, 1:3] - rows[:, 3:5]).max():.2e} 1/rad")
    print("| mu | LCE 1 | LCE 2 | Floquet 1 | Floquet 2 |")
    print("|---|---|---|---|---|")
    for row in rows[::4]:
        print("| " + " | ".join(f"{v:.4f}" if i else f"{v:.2f}" for i, v in enumerate(row)) + " |")
    print()


def tail_rotor(out: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    period = 2 * np.pi
    deltas3 = np.arange(0.0, 46.0, 5.0)
    table = []
    for d3 in deltas3:
        row = [d3]
        for fp in (0.1, 0.0):
            system = get_system("tail_rotor_freeplay", delta3_deg=float(d3), delta_fp_deg=fp)
            run = lce.system_lce(system, system.initial_state, 100 * period, period / 256, transient=150 * period)
            tail = run.states[-run.lce.steps:]
            link = np.rad2deg(np.abs(tail[:, 1] + system.k_p * tail[:, 0]).max())
            row += [run.lce.exponents[0], run.lce.exponents[1], link]
        table.append(row)
    table = np.array(table)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax.plot(table[:, 0], table[:, 1], "o-", label="freeplay 0.1 deg: LCE 1")
    ax.plot(table[:, 0], table[:, 2], "o--", label="freeplay 0.1 deg: LCE 2")
    ax.plot(table[:, 0], table[:, 4], "s-", label="no freeplay: LCE 1")
    ax.axhline(0.0, color="grey", linewidth=0.8)
    ax.set_ylabel("exponent (1/rad)")
    ax.legend(fontsize=8)
    ax.set_title("Tail-rotor blade with delta_3 and pitch-link freeplay (assumed data, docs/systems.md)", fontsize=9)
    ax2.plot(table[:, 0], table[:, 3], "o-", label="pitch-link amplitude, freeplay 0.1 deg")
    ax2.axhline(0.1, color="grey", linestyle=":", label="delta_FP")
    ax2.set_xlabel("delta_3 (deg)")
    ax2.set_ylabel("link amplitude (deg)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "tail_rotor_lce_vs_delta3.png", dpi=120)
    plt.close(fig)
    print("## Tail rotor: from a 1 deg pitch disturbance, 150 revs transient, 100 revs averaged, 256 steps/rev")
    print("| delta_3 (deg) | freeplay: LCE 1 | LCE 2 | link amplitude (deg) | no freeplay: LCE 1 | LCE 2 |")
    print("|---|---|---|---|---|---|")
    for row in table:
        print(f"| {row[0]:g} | {row[1]:+.4f} | {row[2]:+.4f} | {row[3]:.4f} | {row[4]:+.4f} | {row[5]:+.4f} |")
    print()


def flutter_band(out: pathlib.Path) -> None:
    """Where the partly engaged pitch link flutters: the linear blade with the link stiffness scaled
    by a fraction of k_theta (the describing-function view of the freeplay), numpy eigenvalues."""
    fractions = np.linspace(0.0, 1.0, 401)
    print("## Tail rotor, partly engaged link (no freeplay law; stiffness = fraction x k_theta): unstable fractions")
    print("| delta_3 (deg) | largest real part (1/rad) | unstable for fractions |")
    print("|---|---|---|")
    for d3 in np.arange(0.0, 46.0, 5.0):
        system = get_system("tail_rotor_freeplay", delta3_deg=float(d3), delta_fp_deg=0.0)
        growth = np.array([np.linalg.eigvals(system.engaged_matrix(f)).real.max() for f in fractions])
        band = fractions[growth > 0]
        where = f"{band.min():.4f} - {band.max():.4f}" if band.size else "none"
        print(f"| {d3:g} | {growth.max():+.4f} | {where} |")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "img"))
    parser.add_argument("--only", default="mathieu,flapping,tail_rotor,flutter_band")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.only.split(","):
        {"mathieu": mathieu, "flapping": flapping, "tail_rotor": tail_rotor,
         "flutter_band": flutter_band}[name.strip()](out)


if __name__ == "__main__":
    main()
