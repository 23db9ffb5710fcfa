"""Monitor throughput, CPU share and latency (issue: the monitor node).

    . ros2_ws/env.sh && python bench/bench_monitor.py [--seconds 60] [--online-seconds 20]

1. Offline real-time factor of ingest + identification + sliding-window LCE (no μ checks) on a
   1 kHz sanches2013 stream, one core: the path the node takes (serialized messages, one wake-up
   per ``input_period_s``: ``stage_serialized``, ``process`` when due) and the batch path of
   ``grstab analyze-bag`` (``ingest``), with the share of the identification and the LCE.
2. Online: ``gr_sim_node`` in real time at 1 kHz and ``gr_monitor_node`` over DDS (isolated
   domains 87-90): the monitor's CPU share of one core from /proc (utime + stime over the measured
   interval, after a warm-up), without μ checks and at the default μ period (the μ worker is a
   child process: its share is reported separately), and the latency from a sample's stamp (the
   simulator stamps with the wall clock in real-time mode) to the arrival of the LCE message
   whose window ends with it, in this process.
3. The μ check at defaults (n_h 30, foh, stiffness and damping of all four blades): its duration
   and the period it runs at.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "bench")]

from machine import machine_info  # noqa: E402  (first: one BLAS thread)

import numpy as np  # noqa: E402

from grstab.excitation import ExcitationSettings  # noqa: E402
from grstab.pipeline import MonitorConfig, MonitorPipeline, SampleBatch, SynchronousExecutor, compute_margins, \
    MarginRequest  # noqa: E402
from grstab.bag.rotor_state_cdr import RotorStateArrays, RotorStateLayout  # noqa: E402
from grstab.outputs import FRAME_ID  # noqa: E402
from grstab.presets import sanches2013  # noqa: E402
from grstab.rotor_state_input import stage_serialized  # noqa: E402
from grstab.simulate import RotorSimulator  # noqa: E402
from ros_helpers import isolated_ros_env, start_node, stop_node  # noqa: E402
from gr_monitor.monitor_node import NODE_PARAMETERS  # noqa: E402
from gr_stability_msgs.msg import RotorState  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

RATE_HZ = 1000.0
DEFAULT_INPUT_PERIOD_S = next(spec.default for spec in NODE_PARAMETERS if spec.name == "input_period_s")
TICKS = os.sysconf("SC_CLK_TCK")


def stream(rotor, seconds: float):
    sim = RotorSimulator(rotor, 1.0 / RATE_HZ, excitation=ExcitationSettings(force_std=200.0),
                         noise_std={"lag_angle": 1e-5, "lag_rate": 1e-4, "lag_acceleration": 1e-2}, seed=3)
    return sim.step(int(seconds * RATE_HZ))


def serialized_stream(samples, n_blades: int) -> list[bytes]:
    """The samples as the node receives them: CDR-encoded RotorState messages."""
    m, n = samples.measured, n_blades + 2
    ns = np.round(samples.time * 1e9).astype(np.int64)
    arrays = RotorStateArrays(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000, azimuth=samples.azimuth,
                              omega=samples.omega, lag_angle=m[:, 2:n], lag_rate=m[:, n + 2:2 * n],
                              lag_acceleration=m[:, 2 * n + 2:], hub_displacement=m[:, 0:2],
                              hub_velocity=m[:, n:n + 2], hub_acceleration=m[:, 2 * n:2 * n + 2], frame_id=FRAME_ID)
    return RotorStateLayout(len(FRAME_ID) + 1, n_blades).encode(arrays)


def offline(seconds: float) -> dict:
    rotor = sanches2013()
    samples = stream(rotor, seconds)
    m = samples.measured
    serialized = serialized_stream(samples, rotor.n_blades)
    per_wakeup = round(DEFAULT_INPUT_PERIOD_S * RATE_HZ)
    config = MonitorConfig(margin_period_s=0.0)

    def node_path(cfg) -> float:
        """The node's work per wake-up: decode and stage what is queued, process when due."""
        pipeline = MonitorPipeline(rotor, cfg, margin_executor=SynchronousExecutor())
        start = time.process_time()
        for lo in range(0, len(serialized), per_wakeup):
            if stage_serialized(pipeline, serialized[lo:lo + per_wakeup],
                                lambda data: deserialize_message(data, RotorState)).due:
                pipeline.process()
        pipeline.process()
        return time.process_time() - start

    node_path_s = node_path(config)
    # what the longer rate window (early warning on slow drifts) costs, in the same run
    without_rate_window = node_path(dataclasses.replace(config, id_rate_window_s=0.0))

    pipeline = MonitorPipeline(rotor, config, margin_executor=SynchronousExecutor())
    batch = SampleBatch.from_measured(samples.time, samples.azimuth, samples.omega, m)
    start = time.process_time()
    pipeline.ingest(batch)
    batched = time.process_time() - start

    # the parts, on the same data: identification alone, LCE (Jacobians + QR) alone
    from grstab.identify import SlidingWindowIdentifier
    from grstab.lce import SlidingWindowLCE
    from grstab.model import jacobian

    ident = SlidingWindowIdentifier(rotor, config.id_window_s, config.id_prior_std, config.id_instrument_delay)
    start = time.process_time()
    for lo in range(0, len(batch), 100):
        sl = slice(lo, lo + 100)
        ident.update(batch.stamps[sl], batch.azimuth[sl], batch.omega[sl], batch.q[sl], batch.qd[sl], batch.qdd[sl])
        if lo % 100 == 0:
            ident.estimate()
    identification = time.process_time() - start
    lce = SlidingWindowLCE(rotor.n_states, config.lce_exponents, config.window_steps, method=config.lce_method)
    k = config.lce_decimation
    start = time.process_time()
    for lo in range(0, len(batch), 100):
        sel = np.arange(lo, min(lo + 100, len(batch)), k)
        states = np.concatenate([batch.q[sel], batch.qd[sel]], axis=1)
        lce.push_many(jacobian(rotor, states, batch.azimuth[sel], batch.omega[sel, None]), np.full(sel.size, k / RATE_HZ))
        lce.estimate()
    lce_s = time.process_time() - start
    # the landing gear (grstab.gear_identify): 100-sample updates, an estimate per block, as the pipeline does
    from grstab.gear_identify import GearIdentifier

    gear, block = GearIdentifier(rotor, RATE_HZ, config.gear_window_s), -1
    with_rate = batch.with_speed(omega_rate=np.zeros(len(batch)))
    start = time.process_time()
    for lo in range(0, len(batch), 100):
        gear.update(with_rate.take(slice(lo, lo + 100)))
        if gear.newest_block != block:
            gear.estimate()
            block = gear.newest_block
    gear_s = time.process_time() - start
    return {"seconds": seconds, "node_path": node_path_s, "without_rate_window": without_rate_window,
            "batched": batched, "identification": identification, "lce": lce_s, "gear": gear_s}


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s)."""
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def children(pid: int) -> list[int]:
    try:
        return [int(c) for c in pathlib.Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


# A subscriber that only counts /gr/rotor_state messages, with the monitor's QoS: the cost of rclpy
# itself (executor, take, deserialisation) at 1 kHz, the floor under any Python monitor node.
BARE_SUBSCRIBER = """
import rclpy
from gr_stability_msgs.msg import RotorState
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
rclpy.init()
node = rclpy.create_node("bare_subscriber")
node.create_subscription(RotorState, "/gr/rotor_state", lambda msg: None,
                         QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def online(seconds: float, margin_period_s: float | None, domain_id: int, *monitor_args: str) -> dict:
    """``margin_period_s`` None: the bare subscriber instead of the monitor; ``monitor_args``: more
    ``-p name:=value`` arguments of the monitor."""
    import rclpy
    from gr_stability_msgs.msg import LyapunovSpectrum
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    env = isolated_ros_env(domain_id, OPENBLAS_NUM_THREADS="1")
    # this process's own rclpy context discovers like the nodes (localhost, the loopback profile)
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTRTPS_DEFAULT_PROFILES_FILE",
                                           "FASTDDS_DEFAULT_PROFILES_FILE")})
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    if margin_period_s is None:
        monitor = subprocess.Popen([sys.executable, "-c", BARE_SUBSCRIBER], env=env)
    else:
        monitor = start_node("gr_monitor", "gr_monitor_node", env, "-p", f"margin_period_s:={margin_period_s}",
                             *monitor_args)
    sim = start_node("gr_sim", "gr_sim_node", env, "-p", "real_time:=true", "-p", "wait_for_subscribers:=1")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    latencies = []
    try:
        node = rclpy.create_node("bench_monitor", context=context)

        def on_lce(msg):
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            latencies.append((time.time_ns() - stamp_ns) * 1e-9)

        node.create_subscription(LyapunovSpectrum, "/gr/stability/lce", on_lce,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        warmup = 12.0  # the LCE window (10 s) fills, the first μ check runs
        deadline = time.monotonic() + warmup
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        latencies.clear()
        worker = children(monitor.pid)
        cpu0, wall0 = cpu_seconds(monitor.pid), time.monotonic()
        worker0 = sum(cpu_seconds(p) for p in worker)
        deadline = wall0 + seconds
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        wall = time.monotonic() - wall0
        share = (cpu_seconds(monitor.pid) - cpu0) / wall
        worker_share = (sum(cpu_seconds(p) for p in worker) - worker0) / wall if worker else 0.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        stop_node(sim)
        stop_node(monitor)
    lat = np.array(latencies)
    return {"share": share, "worker_share": worker_share, "latency": lat, "wall": wall}


def margin_duration(repeat: int = 3) -> tuple[float, float]:
    rotor = sanches2013()
    config = MonitorConfig()
    request = MarginRequest(rotor, rotor.omega_nominal, (("stiffness", (0, 1, 2, 3)), ("damping", (0, 1, 2, 3))),
                            config.n_h, config.discretization)
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        compute_margins(request)
        best = min(best, time.perf_counter() - start)
    return best, config.margin_period_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="offline stream length (s of data)")
    parser.add_argument("--online-seconds", type=float, default=20.0, help="online measuring interval (s)")
    args = parser.parse_args()
    print("## Monitor: throughput, CPU share, latency (`bench/bench_monitor.py`)\n")
    print(f"{machine_info()}.\n")
    off = offline(args.seconds)
    print(f"Offline, {off['seconds']:g} s of a 1 kHz sanches2013 stream, no μ checks, CPU time of one core:\n")
    print("| path | CPU s | real-time factor | target |")
    print("|---|---|---|---|")
    for name, key in ((f"node path: serialized messages, {DEFAULT_INPUT_PERIOD_S * 1e3:g} ms per wake-up "
                       "(`stage_serialized` + `process`)", "node_path"),
                      ("  the same without the rate window (`id_rate_window_s: 0`)", "without_rate_window"),
                      ("batch path (`analyze-bag`): `ingest`", "batched"),
                      ("  identification alone (100-sample updates, estimate each)", "identification"),
                      ("  LCE alone (Jacobians + economy QR, every 2nd sample)", "lce"),
                      ("  landing gear alone (100-sample updates, estimate per 0.5 s block)", "gear")):
        target = ">= 50x" if key in ("node_path", "batched") else ""
        print(f"| {name} | {off[key]:.2f} | {off['seconds'] / off[key]:.0f}x | {target} |")
    mu_s, period = margin_duration()
    print(f"\nμ check at defaults (n_h 30, foh, stiffness + damping of 4 blades, Floquet checks): "
          f"{mu_s:.2f} s (best of 3) every {period:g} s of data: {mu_s / period:.1%} of a core on average.\n")
    print(f"Online over DDS, sim in real time at 1 kHz, {args.online_seconds:g} s measured after a 12 s warm-up:\n")
    print("| μ checks | monitor CPU (share of one core) | μ worker process | LCE latency median / p95 / max (ms) | target |")
    print("|---|---|---|---|---|")
    for label, margin_period, domain, extra in (
            ("off (`margin_period_s:=0`)", 0.0, 87, ()),
            (f"every {period:g} s (default)", period, 88, ()),
            ("off, and a take at every arrival (`input_period_s:=0`)", 0.0, 89, ("-p", "input_period_s:=0.0")),
            ("reference: a bare rclpy subscriber (no monitor)", None, 90, ())):
        on = online(args.online_seconds, margin_period, domain, *extra)
        lat = on["latency"] * 1e3
        stats = (f"{np.median(lat):.1f} / {np.percentile(lat, 95):.1f} / {lat.max():.1f} ({lat.size} msgs)"
                 if lat.size else "no LCE messages")
        print(f"| {label} | {on['share']:.1%} | {on['worker_share']:.1%} | {stats} | <= 20 % without μ |")
    print("\nLatency: arrival of a `/gr/stability/lce` message here minus its header stamp, which is the "
          "stamp of the newest sample in its window (the simulator stamps samples with the wall clock "
          "in real-time mode; sim and monitor publish in batches, at most one 10 Hz report period).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
