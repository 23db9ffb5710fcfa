"""Simulator throughput: the core (RotorSimulator) and gr_sim_node end to end over DDS.

    . ros2_ws/env.sh && python bench/sim_speed.py [--node-seconds 30]

Prints wall time per sample of RotorSimulator.step for the two presets (best of 3 runs of 5 s of
sim time at 1 kHz), and the wall time gr_sim_node takes for --node-seconds of sim time with
real_time:=false and one reliable Python subscriber (isolated DDS domain 29), and how many
samples that subscriber got (unpaced, a subscriber that falls a second behind loses samples).
"""
from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "bench")]

from machine import machine_info  # noqa: E402
from ros_helpers import isolated_ros_env, start_node, wait_until  # noqa: E402

from grstab.excitation import ExcitationSettings  # noqa: E402
from grstab.presets import hammond1974, sanches2013  # noqa: E402
from grstab.simulate import RotorSimulator  # noqa: E402

RATE_HZ = 1000.0


def core_us_per_sample(rotor, sim_seconds=5.0, repeats=3) -> float:
    best = np.inf
    for _ in range(repeats):
        state0 = np.zeros(rotor.n_states)
        state0[2] = 0.01
        sim = RotorSimulator(rotor, 1.0 / RATE_HZ, excitation=ExcitationSettings(force_std=200.0),
                             noise_std={"lag_angle": 1e-5}, initial_state=state0)
        start = time.perf_counter()
        for _ in range(int(sim_seconds * 20)):
            sim.step(int(RATE_HZ / 20))
        best = min(best, (time.perf_counter() - start) / (sim_seconds * RATE_HZ))
    return best * 1e6


def node_wall_seconds(sim_seconds: float) -> tuple[float, int]:
    import rclpy
    from gr_stability_msgs.msg import RotorState
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    env = isolated_ros_env(29)
    os.environ.update(env)  # this process joins the same isolated domain
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=29)
    node = rclpy.create_node("sim_speed_listener", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received = []
    node.create_subscription(RotorState, "/gr/rotor_state", lambda m: received.append(1),
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    proc = start_node("gr_sim", "gr_sim_node", env, "-p", "real_time:=false", "-p", f"duration_s:={sim_seconds}",
                      "-p", "wait_for_subscribers:=1")
    expected = int(round(sim_seconds * RATE_HZ))
    try:
        while len(received) == 0:
            executor.spin_once(timeout_sec=0.1)
        start = time.perf_counter()
        wall = None  # from the first sample until the node exits (it has then published everything)
        deadline = None  # after that, 5 s for the last samples in flight
        while len(received) < expected and (deadline is None or time.perf_counter() < deadline):
            executor.spin_once(timeout_sec=0.01)
            if wall is None and proc.poll() is not None:
                wall = time.perf_counter() - start
                deadline = time.perf_counter() + 5.0
        wait_until(lambda: proc.poll() is not None, 10.0)
        wall = time.perf_counter() - start if wall is None else wall
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.wait()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    return wall, len(received)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--node-seconds", type=float, default=30.0, help="sim seconds for the node run")
    args = parser.parse_args()
    print(machine_info())
    for name, rotor in [("sanches2013 (linear)", sanches2013()),
                        ("hammond1974 (saturated, C_L = 0.2 C_d)", hammond1974().with_damper("saturated", 0.2))]:
        print(f"RotorSimulator {name}: {core_us_per_sample(rotor):.1f} us per 1 kHz sample (RK4, substeps 1)")
    wall, count = node_wall_seconds(args.node_seconds)
    print(f"gr_sim_node sanches2013, real_time:=false: {args.node_seconds:g} s of sim time in {wall:.1f} s wall "
          f"= {args.node_seconds / wall:.1f} x real time; this script's Python subscriber (keep_last 1000) "
          f"received {count} of {int(round(args.node_seconds * RATE_HZ))} samples")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
