"""Run a monitoring scenario end to end: sim, monitor and recorder as separate ROS 2 processes.

    python tools/scenario.py stiffness_drift -o out/scenarios/drift       # one scenario, one bag
    python tools/scenario.py --list

The three nodes are started the way ``ros2 run`` finds them (through the ament index), on an own
``ROS_DOMAIN_ID`` with localhost-only discovery, the simulator in sim time (``/clock``) paced at
``time_scale`` x real time, the monitor on ``use_sim_time``. The recorder writes the bag
(rosbag2 layout, MCAP; log times are its wall-clock receive times, as ``ros2 bag record``
without ``--use-sim-time``; the messages' header stamps are sim time); the run ends when the simulator's ``duration_s`` is reached, after which
monitor and recorder are stopped with SIGINT (the recorder finalises the bag). A run that makes no
progress (neither sim time nor the monitor's data stamp advances) for ``STALL_S`` is stopped with an
error; a slow one is not (back-pressure on a loaded machine slows a run without anything being wrong). ``make demo`` and
the sample bags in ``bags/`` are made with this script (``bags/README.md`` has the commands).
"""
from __future__ import annotations

import argparse
import os
import pathlib
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

from ament_index_python.packages import get_package_prefix


@dataclass(frozen=True)
class Scenario:
    """Node parameters of one scenario (``name := value`` pairs per node) and how long it runs."""

    description: str
    duration_s: float
    sim: dict = field(default_factory=dict)
    monitor: dict = field(default_factory=dict)
    time_scale: float = 2.0  # 2 cores: sim, monitor, recorder and the mu worker must all keep up
    params_files: dict = field(default_factory=dict)  # node ("sim"/"monitor") -> installed config file


FOUR = lambda profile: [profile] * 4  # noqa: E731  (one aging profile per blade)

SCENARIOS = {
    "nominal": Scenario(
        "sanches2013 at 10 pi rad/s, no aging: OK, margin ~8.5 %, LCE ~ Floquet (-0.091 1/s)",
        duration_s=25.0, sim={"preset": "sanches2013"}, monitor={"preset": "sanches2013"}),
    "stiffness_drift": Scenario(
        "sanches2013, all four lag stiffnesses drift +0.15 %/s from t = 5 s (true onset near +8.3 %, t ~ 60 s)",
        duration_s=70.0,
        # the demo's installed params files (what `ros2 launch gr_monitor grstab.launch.py` takes too):
        # the drift, and the monitor at its defaults
        params_files={"sim": ("gr_sim", "sim_demo.yaml"), "monitor": ("gr_monitor", "monitor_demo.yaml")}),
    "damping_drift": Scenario(
        "sanches2013, all four lag dampers drift -0.5 %/s from t = 5 s (true onset near -19.8 %, t ~ 44 s)",
        duration_s=50.0,
        sim={"preset": "sanches2013", "damping_aging": FOUR("drift:start=5,rate=-0.005")},
        monitor={"preset": "sanches2013"}),
    "damper_failure": Scenario(
        "sanches2013, blade 3's lag damper fails (dC = -1) at t = 10 s",
        duration_s=35.0,
        sim={"preset": "sanches2013", "damping_aging": ["const:0", "const:0", "step:t=10,value=-1", "const:0"]},
        monitor={"preset": "sanches2013"}),
    "limit_cycle": Scenario(
        "hammond1974, saturated lag dampers, C_L = 0.05 C_d, unforced from a 0.01 deg lag: a limit cycle "
        "(largest LCE ~ 0, WARN)",
        duration_s=40.0,
        sim={"preset": "hammond1974", "damper_law": "saturated", "cl_ratio": 0.05, "force_std_n": 0.0,
             "initial_lag_rad": 1.745e-4},
        monitor={"preset": "hammond1974", "damper_law": "saturated", "cl_ratio": 0.05}),
    "saturated_stable": Scenario(
        "hammond1974, saturated lag dampers, C_L = C_d, unforced from a 0.01 deg lag: stable (OK)",
        duration_s=30.0,
        sim={"preset": "hammond1974", "damper_law": "saturated", "cl_ratio": 1.0, "force_std_n": 0.0,
             "initial_lag_rad": 1.745e-4},
        monitor={"preset": "hammond1974", "damper_law": "saturated", "cl_ratio": 1.0}),
}


def _executable(package: str, executable: str) -> str:
    return str(pathlib.Path(get_package_prefix(package)) / "lib" / package / executable)


def _ros_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(f"'{v}'" if isinstance(v, str) else _ros_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def params_file(package: str, name: str) -> str:
    """An installed params file, ``share/<package>/config/<name>``."""
    from ament_index_python.packages import get_package_share_directory

    return str(pathlib.Path(get_package_share_directory(package)) / "config" / name)


def _node(package: str, executable: str, params: dict, env: dict, log: pathlib.Path,
          file: tuple | None = None) -> subprocess.Popen:
    cmd = [_executable(package, executable), "--ros-args"]
    if file:
        cmd += ["--params-file", params_file(*file)]  # before the -p values, which then override it
    for name, value in params.items():
        cmd += ["-p", f"{name}:={_ros_value(value)}"]
    return subprocess.Popen(cmd, env=env, stdout=open(log, "wb"), stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen, timeout: float) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


RECORDED_OUTPUTS = ("/gr/stability/lce", "/gr/stability/margin", "/gr/blade_health", "/diagnostics")


# Localhost only, sockets included: the loopback Fast DDS profile (docs/security.md) with the
# SYSTEM_DEFAULT discovery range (with LOCALHOST, rmw_fastrtps_cpp adds an unrestricted UDP transport).
DDS_PROFILE = pathlib.Path(__file__).resolve().parents[1] / "dds" / "fastdds_localhost.xml"
LOOPBACK_DDS = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT", "FASTRTPS_DEFAULT_PROFILES_FILE": str(DDS_PROFILE),
                "FASTDDS_DEFAULT_PROFILES_FILE": str(DDS_PROFILE)}

MAX_DOMAIN_ID = 232
"""The largest ROS_DOMAIN_ID on Linux (DDS derives the ports from it; ROS 2's "Domain ID" concepts page)."""


def domain_id_from_env(default: int) -> tuple[int, str]:
    """ROS_DOMAIN_ID when it is set (not empty), else ``default``; and one line saying which. A value
    that is no domain id is a ValueError (one line), not replaced by the default."""
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return default, f"ROS_DOMAIN_ID={default} (this tool's default; set ROS_DOMAIN_ID to choose another)"
    if not (text.isascii() and text.isdigit()) or int(text) > MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID={text!r} is not a domain id (an integer 0-{MAX_DOMAIN_ID}): fix or unset it")
    return int(text), f"ROS_DOMAIN_ID={int(text)} (from the environment)"


def _graph_node(domain_id: int):
    """An rclpy context and node on ``domain_id`` with the nodes' discovery settings."""
    import rclpy

    os.environ.update(LOOPBACK_DDS)  # as the nodes (read by rclpy.init)
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    return context, rclpy.create_node("scenario_runner", context=context)


def wait_for_subscribers(domain_id: int, topics, timeout_s: float) -> dict:
    """Wait until every topic has a subscriber (the recorder's); topic -> whether it has one."""
    import rclpy

    context, node = _graph_node(domain_id)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            seen = {topic: node.count_subscribers(topic) > 0 for topic in topics}
            if all(seen.values()) or time.monotonic() > deadline:
                return seen
            time.sleep(0.2)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


STALL_S = 60.0
"""Wall seconds without progress (sim time on ``/clock``, the monitor's data stamp) after which a
run is declared hung. Progress, not total wall time, is watched: on a loaded machine back-pressure
slows a run down without anything being wrong with it."""


class ProgressWatch:
    """Follows a run from outside: the simulator's ``/clock`` and the monitor's latched
    ``/gr/monitor/diagnostics`` (``data_stamp_s``, ``margin_busy``), on a graph node of its own.
    :meth:`spin` processes what arrived; :meth:`stalled_s` is the wall time since either advanced."""

    def __init__(self, domain_id: int):
        import rclpy.executors
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from grstab import outputs
        from grstab.ros import topics

        self.context, self.node = _graph_node(domain_id)
        self.sim_time_s = -1.0
        self.monitor = {"data_stamp_s": "-", "margin_busy": "-"}
        self._progress = (self.sim_time_s, "-")
        self._progress_at = time.monotonic()
        topics.subscription(self.node, outputs.CLOCK, self._on_clock)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(DiagnosticArray, "/gr/monitor/diagnostics", self._on_diagnostics, latched)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_clock(self, msg):
        self.sim_time_s = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name.endswith("gr_monitor: stability"):  # "/gr_monitor: stability"
                self.monitor.update({kv.key: kv.value for kv in status.values if kv.key in self.monitor})

    def spin(self, timeout_s: float = 0.2):
        self.executor.spin_once(timeout_sec=timeout_s)
        progress = (self.sim_time_s, self.monitor["data_stamp_s"])
        if progress != self._progress:
            self._progress, self._progress_at = progress, time.monotonic()

    def stalled_s(self) -> float:
        return time.monotonic() - self._progress_at

    def monitor_done(self, duration_s: float) -> bool:
        """Whether the monitor has processed the data up to ``duration_s`` and no μ check is running."""
        stamp = self.monitor["data_stamp_s"]
        stamp = float(stamp) if stamp not in ("-", "nan") else -1.0
        return stamp >= duration_s - 0.01 and self.monitor["margin_busy"] == "False"

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def sensor_parameters(sensors: str | None) -> tuple[dict, dict]:
    """Simulator and monitor parameters for a sensor preset (docs/sensors.md): the simulator's
    ``sensors``; the monitor identifies from the lag angles (``id_input``) with the anti-alias
    delay compensated (``sensor_delay_s``). None or ``ideal``: nothing (the defaults)."""
    if sensors in (None, "ideal"):
        return {}, {}
    from grstab.sensors import monitor_settings

    return {"sensors": sensors}, monitor_settings(sensors)


def run(name: str, bag_dir: pathlib.Path, domain_id: int = 87, time_scale: float | None = None,
        seed: int = 1, quiet: bool = False, sensors: str | None = None) -> pathlib.Path:
    """Run scenario ``name``; the bag is written to ``bag_dir`` (which must not exist). Node logs go
    next to it (``<bag_dir>.logs/``). ``sensors``: a sensor preset (default: the simulator's).
    Returns the bag directory."""
    scenario = SCENARIOS[name]
    sim_sensors, monitor_sensors = sensor_parameters(sensors)
    bag_dir = pathlib.Path(bag_dir).resolve()
    if bag_dir.exists():
        raise FileExistsError(f"{bag_dir} exists; refusing to overwrite a bag")
    logs = bag_dir.parent / f"{bag_dir.name}.logs"
    logs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), **LOOPBACK_DDS,
               PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0")
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)
    scale = scenario.time_scale if time_scale is None else time_scale

    def say(text):
        if not quiet:
            print(f"[scenario {name}] {text}", flush=True)

    # every process started is stopped, whatever fails (SIGINT: the recorder finalises the bag)
    procs, watch = {}, None
    try:
        procs["recorder"] = _node("gr_monitor", "gr_recorder_node",
                                  {"output_dir": str(bag_dir.parent), "bag_name": bag_dir.name},
                                  env, logs / "recorder.log")
        procs["monitor"] = _node("gr_monitor", "gr_monitor_node",
                                 {"use_sim_time": True, **scenario.monitor, **monitor_sensors}, env,
                                 logs / "monitor.log", scenario.params_files.get("monitor"))
        # the recorder subscribes to a topic when it sees its publisher: wait until it has every
        # monitor output (volatile topics lose what is published before), then start the simulator
        seen = wait_for_subscribers(domain_id, RECORDED_OUTPUTS, timeout_s=STALL_S)
        if not all(seen.values()):
            raise RuntimeError(f"the recorder did not subscribe to {[t for t, ok in seen.items() if not ok]} "
                               f"(see {logs / 'recorder.log'})")
        sim_params = {"real_time": False, "time_scale": scale, "duration_s": scenario.duration_s, "seed": seed,
                      "wait_for_subscribers": 2, **scenario.sim, **sim_sensors}
        say(f"{scenario.description}; {scenario.duration_s:g} s of sim time at {scale:g} x real time")
        watch = ProgressWatch(domain_id)
        sim = procs["sim"] = _node("gr_sim", "gr_sim_node", sim_params, env, logs / "sim.log",
                                   scenario.params_files.get("sim"))
        started = time.monotonic()
        while sim.poll() is None:
            watch.spin()
            if watch.stalled_s() > STALL_S:
                raise TimeoutError(f"the simulator made no progress for {STALL_S:.0f} s (sim time "
                                   f"{watch.sim_time_s:.2f} s; see {logs / 'sim.log'})")
            for what in ("monitor", "recorder"):
                if procs[what].poll() is not None:
                    raise RuntimeError(f"the {what} exited early with code {procs[what].returncode} "
                                       f"(see {logs / (what + '.log')})")
        if sim.returncode != 0:
            raise RuntimeError(f"the simulator exited with code {sim.returncode} (see {logs / 'sim.log'})")
        say(f"simulation done in {time.monotonic() - started:.1f} s wall time")
        # stopping the monitor before it has processed everything would lose results: wait while it
        # makes progress (a slow μ check on a loaded machine is no failure)
        while not watch.monitor_done(scenario.duration_s) and watch.stalled_s() < STALL_S:
            watch.spin()
        say(f"monitor caught up: data up to {watch.monitor['data_stamp_s']} s, "
            f"margin busy: {watch.monitor['margin_busy']}")
        time.sleep(1.0)  # the last reports reach the recorder
    finally:
        if watch is not None:
            watch.close()
        timeouts = {"sim": 10, "monitor": 20, "recorder": 20}  # stopped in this order
        codes = {what: _stop(procs[what], timeouts[what]) for what in timeouts if what in procs}
    bad = {k: v for k, v in codes.items() if v not in (0, None)}
    if bad:
        raise RuntimeError(f"nodes exited with {bad} (logs in {logs})")
    say(f"bag: {bag_dir}")
    return bag_dir


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", choices=sorted(SCENARIOS))
    parser.add_argument("-o", "--output", type=pathlib.Path, help="bag directory to create")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="DDS domain of the run (default: ROS_DOMAIN_ID when set, else 87)")
    parser.add_argument("--time-scale", type=float, default=None, help="sim time per wall second")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sensors", choices=("ideal", "typical", "minimal"), default=None,
                        help="sensor preset of the simulator (docs/sensors.md); the monitor then identifies from lag angles")
    parser.add_argument("--list", action="store_true", help="list the scenarios")
    args = parser.parse_args(argv)
    if args.list or args.scenario is None:
        for name, sc in SCENARIOS.items():
            print(f"{name:16s} {sc.duration_s:5.0f} s  {sc.description}")
        return 0
    output = args.output or pathlib.Path("out/scenarios") / args.scenario
    try:
        domain_id, which = (args.domain_id, f"--domain-id {args.domain_id}") if args.domain_id is not None \
            else domain_id_from_env(87)
        print(f"scenario: {which}", flush=True)
        run(args.scenario, output, domain_id, args.time_scale, args.seed, sensors=args.sensors)
    except (OSError, RuntimeError, TimeoutError, ValueError) as exc:
        print(f"scenario: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
