"""LCE cost: against lyapynov on the same problems, the economy-QR cost table, the streaming push.

    python bench/bench_lce.py [--steps 4000] [--repeat 5]

1. Same problem, same accuracy, against ``lyapynov`` 1.0.1 (``LCE``: RK4 trajectory, RK4 tangent
   with the Jacobian held over the step, ``numpy.linalg.qr`` per step):
   - Lorenz-63 at dt = 0.005 on lyapynov's own RK4 trajectory; ours with expm (exact for the held
     Jacobian, so the same discretisation as lyapynov's RK4 tangent to O(h^4)) and Crank-Nicolson;
   - the 12-state hammond1974 rotor (saturated dampers, C_L = 0, on its limit cycle), lyapynov
     with ``f = grstab.model.state_derivative`` and ``jac = grstab.model.jacobian``; ours
     ``grstab.lce.rotor_lce``. The LCE part alone (total minus the trajectory) is timed too.
2. Economy QR on the 12-state rotor: CPU time of trajectory + q exponents relative to the
   trajectory alone (q = 0), the definition of Tamer and Masarati (2016).
3. ``SlidingWindowLCE``: cost per sample of ``push`` / ``push_many`` for the 12-state rotor.

Times are the best of ``--repeat`` blocks (the machine is shared with other jobs).
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: BLAS threads only add overhead

import lyapynov  # noqa: E402
import numpy as np  # noqa: E402

from grstab import lce, model, presets  # noqa: E402
from grstab.simulate import RotorSimulator, SpeedProfile  # noqa: E402
from machine import machine_info  # noqa: E402

PAPER_2016_RELATIVE = {0: 1.0, 2: 1.097, 4: 1.164, 6: 1.218, 8: 1.345, 10: 1.453, 12: 1.588}
SIGMA, RHO, BETA = 10.0, 28.0, 8.0 / 3.0
LORENZ_REFERENCE = np.array([0.906, 0.0, -14.572])


def best_of(repeat, func):
    """(smallest wall time in s, last result) over ``repeat`` calls."""
    best, result = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        result = func()
        best = min(best, time.perf_counter() - start)
    return best, result


def lorenz(x, t=0.0):
    return np.array([SIGMA * (x[1] - x[0]), x[0] * (RHO - x[2]) - x[1], x[0] * x[1] - BETA * x[2]])


def lorenz_jacobian(x, t=0.0):
    x = np.asarray(x, dtype=float)
    j = np.zeros(x.shape[:-1] + (3, 3))
    j[..., 0, 0], j[..., 0, 1] = -SIGMA, SIGMA
    j[..., 1, 0], j[..., 1, 1], j[..., 1, 2] = RHO - x[..., 2], -1.0, -x[..., 0]
    j[..., 2, 0], j[..., 2, 1], j[..., 2, 2] = x[..., 1], x[..., 0], -BETA
    return j


def lorenz_section(steps, repeat):
    dt, x0 = 0.005, np.array([1.0, 1.0, 1.0])
    settle = lyapynov.ContinuousDS(x0, 0.0, lorenz, lorenz_jacobian, dt)
    settle.forward(2000, False)  # onto the attractor
    start_state = settle.x.copy()

    def system():
        return lyapynov.ContinuousDS(start_state.copy(), 0.0, lorenz, lorenz_jacobian, dt)

    t_theirs, theirs = best_of(repeat, lambda: np.sort(lyapynov.LCE(system(), 3, 0, steps, False))[::-1])
    t_traj, states = best_of(repeat, lambda: system().forward(steps, True))
    rows = [("lyapynov.LCE (RK4 tangent)", t_theirs, t_theirs - t_traj, theirs)]
    for method in ("expm", "cn"):
        t_ours, ours = best_of(repeat, lambda: lce.lce_along_trajectory(
            lorenz_jacobian(system().forward(steps, True)[1:]), dt, basis=np.eye(3), method=method).exponents)
        t_part, _ = best_of(repeat, lambda: lce.lce_along_trajectory(lorenz_jacobian(states[1:]), dt,
                                                                    basis=np.eye(3), method=method))
        rows.append((f"grstab.lce, {method}", t_ours, t_part, ours))
    print(f"\n### Lorenz-63, dt = {dt}, {steps} steps from the same point on the attractor\n")
    print("Both on the same RK4 trajectory (lyapynov's integrator); 'LCE part' = total minus the "
          "trajectory alone, for ours the Jacobians + propagators + QR.\n")
    print("| | total (us/step) | LCE part (us/step) | exponents | max diff. to lyapynov | ratio lyapynov/ours (total, LCE part) |")
    print("|---|---|---|---|---|---|")
    for name, total, part, exps in rows:
        ratio = "" if name.startswith("lyapynov") else f"{t_theirs / total:.2f}, {(t_theirs - t_traj) / part:.1f}"
        print(f"| {name} | {1e6 * total / steps:.1f} | {1e6 * part / steps:.1f} | "
              f"{', '.join(f'{e:+.4f}' for e in exps)} | {np.abs(exps - theirs).max():.1e} | {ratio} |")
    print(f"\n(trajectory alone: {1e6 * t_traj / steps:.1f} us/step; reference spectrum "
          f"{', '.join(f'{e:g}' for e in LORENZ_REFERENCE)}: {steps * dt:g} s of a chaotic trajectory scatter "
          "by ~0.01 about it)")


def limit_cycle_start():
    """hammond1974 with saturated dampers (C_L = 0), settled on its limit cycle (30 s)."""
    rotor = presets.hammond1974().with_damper("saturated", 0.0)
    dt = 2.0 * np.pi / rotor.omega_nominal / 128
    state0 = np.zeros(rotor.n_states)
    state0[2] = np.deg2rad(0.01)
    settled = RotorSimulator(rotor, dt, initial_state=state0).step(int(30.0 / dt) + 1).state[-1]
    return rotor, dt, settled


def rotor_section(steps, repeat):
    rotor, dt, state0 = limit_cycle_start()
    omega = rotor.omega_nominal

    def f(x, t):
        return model.state_derivative(rotor, x, omega * t, omega)

    def jac(x, t):
        return model.jacobian(rotor, x, omega * t, omega)

    def system():
        return lyapynov.ContinuousDS(state0.copy(), 0.0, f, jac, dt)

    psi = SpeedProfile(omega).azimuth(dt * np.arange(1, steps + 1))

    states = RotorSimulator(rotor, dt, initial_state=state0).step(steps + 1).state

    def our_part(method):
        # lyapynov holds the Jacobian of the step's start; so do we here (elsewhere: its end)
        return lce.lce_along_trajectory(model.jacobian(rotor, states[:-1], psi - omega * dt, omega), dt,
                                        basis=np.eye(12), method=method).exponents

    t_theirs, theirs = best_of(repeat, lambda: np.sort(lyapynov.LCE(system(), 12, 0, steps, False))[::-1])
    t_their_traj, _ = best_of(repeat, lambda: system().forward(steps, False))
    t_our_traj, _ = best_of(repeat, lambda: RotorSimulator(rotor, dt, initial_state=state0).step(steps + 1))
    print(f"\n### 12-state rotor: hammond1974, saturated dampers C_L = 0, on the limit cycle, dt = T/128, {steps} steps\n")
    print("The same problem for both: the same model and RK4 trajectory (lyapynov through "
          "grstab.model.state_derivative, ours through RotorSimulator's fast path of the same model: equal to "
          "round-off), the identity as start basis, raw SI coordinates, the model Jacobian of the step's start held over the step. "
          "lyapynov's LCE part is its total minus its trajectory; ours is timed on its own and added to our trajectory.\n")
    print("| | total (us/step) | trajectory (us/step) | LCE part (us/step) | largest | max diff. to lyapynov | "
          "ratio lyapynov/ours (total, LCE part) |")
    print("|---|---|---|---|---|---|---|")
    their_part = t_theirs - t_their_traj
    print(f"| lyapynov.LCE | {1e6 * t_theirs / steps:.0f} | {1e6 * t_their_traj / steps:.0f} | "
          f"{1e6 * their_part / steps:.0f} | {theirs[0]:+.4f} | 0 | |")
    for method in lce.METHODS:
        part, exps = best_of(repeat, lambda: our_part(method))  # Jacobians + propagators + QR, timed alone
        t_ours = t_our_traj + part
        print(f"| grstab.lce, {method} | {1e6 * t_ours / steps:.0f} | {1e6 * t_our_traj / steps:.0f} | "
              f"{1e6 * part / steps:.0f} | {exps[0]:+.4f} | {np.abs(exps - theirs).max():.1e} | "
              f"{t_theirs / t_ours:.1f}, {their_part / part:.1f} |")


def economy_section(steps, repeat):
    rotor, dt, state0 = limit_cycle_start()
    omega = rotor.omega_nominal
    psi = SpeedProfile(omega).azimuth(dt * np.arange(1, steps + 1))
    scale = lce.rotor_state_scale(rotor)

    def trajectory():
        return RotorSimulator(rotor, dt, initial_state=state0).step(steps + 1).state

    def with_lce(q):
        states = trajectory()
        if q:
            lce.lce_along_trajectory(model.jacobian(rotor, states[1:], psi, omega), dt, q, state_scale=scale)

    states = trajectory()
    jac = model.jacobian(rotor, states[1:], psi, omega)
    times = {q: np.inf for q in PAPER_2016_RELATIVE}
    parts = dict(times)
    for _ in range(repeat):  # interleaved, so that a change of machine load hits every q alike
        for q in PAPER_2016_RELATIVE:
            times[q] = min(times[q], best_of(1, lambda: with_lce(q))[0])
            if q:
                parts[q] = min(parts[q], best_of(1, lambda: lce.lce_along_trajectory(jac, dt, q, state_scale=scale))[0])
    print(f"\n### Economy QR, 12-state rotor ({steps} steps, dt = T/128)\n")
    print("Relative CPU time = (trajectory + Jacobians + CN propagators + thin QR of q columns) / trajectory "
          "alone. Ours: RK4 through RotorSimulator (Python), the LCE part vectorised except the QR loop.\n")
    print("| q | relative time, ours | relative, Tamer & Masarati 2016 | LCE part (us/step) | LCE part relative to q = 2 |")
    print("|---|---|---|---|---|")
    for q, paper in PAPER_2016_RELATIVE.items():
        part = f"{1e6 * parts[q] / steps:.1f} | {parts[q] / parts[2]:.2f}" if q else f"- (trajectory {1e6 * times[0] / steps:.0f} us/step) | -"
        print(f"| {q} | {times[q] / times[0]:.3f} | {paper:.3f} | {part} |")


def push_section(steps, repeat):
    rotor = presets.sanches2013()
    omega, dt = rotor.omega_nominal, 1e-3  # the monitor's 1 kHz stream
    jac = model.state_matrix(rotor, omega * dt * np.arange(steps), omega)
    scale = lce.rotor_state_scale(rotor)
    print(f"\n### SlidingWindowLCE, 12-state rotor (sanches2013), dt = 1 ms, {steps} samples, window 2000 steps\n")
    print("Cost per sample of the LCE update only (the Jacobian is an input; "
          "model.jacobian costs the figure in the last row).\n")
    print("| call | q | method | us/sample |")
    print("|---|---|---|---|")
    for q in (12, 4):
        for method in lce.METHODS:
            def pushes():
                window = lce.SlidingWindowLCE(12, q, 2000, method=method, state_scale=scale)
                for j in jac:
                    window.push(j, dt)

            def batch():
                lce.SlidingWindowLCE(12, q, 2000, method=method, state_scale=scale).push_many(jac, dt)

            t_push, _ = best_of(repeat, pushes)
            t_many, _ = best_of(repeat, batch)
            print(f"| push | {q} | {method} | {1e6 * t_push / steps:.1f} |")
            print(f"| push_many | {q} | {method} | {1e6 * t_many / steps:.1f} |")
    window = lce.SlidingWindowLCE(12, None, 2000, state_scale=scale)
    window.push_many(jac, dt)
    t_est, _ = best_of(repeat, lambda: [window.estimate() for _ in range(100)])
    states = np.zeros((steps, 12))
    t_jac1, _ = best_of(repeat, lambda: [model.jacobian(rotor, s, 0.1, omega) for s in states[:500]])
    t_jacm, _ = best_of(repeat, lambda: model.jacobian(rotor, states, omega * dt * np.arange(steps), omega))
    print(f"| estimate() | 12 | - | {1e6 * t_est / 100:.1f} per call |")
    print(f"| model.jacobian, one sample / batched | - | - | {1e6 * t_jac1 / 500:.1f} / {1e6 * t_jacm / steps:.1f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=4000, help="steps per timed run (default 4000)")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs, best kept (default 5)")
    args = parser.parse_args()
    print("## LCE benchmarks\n")
    print(f"command: `python bench/bench_lce.py --steps {args.steps} --repeat {args.repeat}`\n")
    print(machine_info() + f"; "
          f"load average at start {os.getloadavg()[0]:.2f}; lyapynov {lyapynov.__version__}")
    lorenz_section(5 * args.steps, args.repeat)
    rotor_section(args.steps // 2, max(1, args.repeat // 2))
    economy_section(args.steps, args.repeat)
    push_section(args.steps, args.repeat)


if __name__ == "__main__":
    main()
