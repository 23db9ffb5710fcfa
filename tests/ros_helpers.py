"""Helpers for the tests that run nodes over real DDS.

Every DDS test gets its own ROS_DOMAIN_ID (so parallel runs and other sessions on the machine
cannot cross-talk) and localhost-only discovery. Nodes are started the way ``ros2 run`` finds
them: through the ament index (``<prefix>/lib/<package>/<executable>``).
"""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import threading
import time

from ament_index_python.packages import get_package_prefix

# Domain ids handed out by area so that concurrently running test files never share one:
# gr_sim 10-29, bags 30-49, gr_monitor 50-79, demo/end-to-end 80-99.


# The loopback Fast DDS profile (docs/security.md): SHM + UDPv4 on 127.0.0.1 only, unicast discovery
# on 127.0.0.1. rmw_fastrtps_cpp adds an unrestricted UDPv4 transport of its own with the LOCALHOST
# discovery range (and ROS_LOCALHOST_ONLY forces that range), so the profile goes with SYSTEM_DEFAULT.
DDS_PROFILE = pathlib.Path(__file__).resolve().parents[1] / "dds" / "fastdds_localhost.xml"


def isolated_ros_env(domain_id: int, **extra: str) -> dict[str, str]:
    """The current environment with an own ROS_DOMAIN_ID and localhost-only discovery and sockets
    (the loopback Fast DDS profile, :data:`DDS_PROFILE`)."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT",
        FASTRTPS_DEFAULT_PROFILES_FILE=str(DDS_PROFILE),
        FASTDDS_DEFAULT_PROFILES_FILE=str(DDS_PROFILE),
        PYTHONUNBUFFERED="1",
        RCUTILS_COLORIZED_OUTPUT="0",
    )
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.update(extra)
    return env


def executable_path(package: str, executable: str) -> pathlib.Path:
    """Where ``ros2 run <package> <executable>`` would find the executable."""
    path = pathlib.Path(get_package_prefix(package)) / "lib" / package / executable
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{path} is not an executable (is the workspace built?)")
    return path


def start_node(package: str, executable: str, env: dict[str, str], *ros_args: str,
               log_path: pathlib.Path | None = None) -> subprocess.Popen:
    """Start a node in its own process; ``ros_args`` go after ``--ros-args`` (e.g. ``-p``, ``name:=value``)."""
    cmd = [str(executable_path(package, executable))]
    if ros_args:
        cmd += ["--ros-args", *ros_args]
    out = open(log_path, "wb") if log_path else subprocess.DEVNULL
    return subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)


def stop_node(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT, as Ctrl-C would; returns the exit code (kills it if it does not exit in time)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def wait_until(predicate, timeout: float, interval: float = 0.05) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds have passed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


class DdsPeer:
    """An rclpy node in this process, on its own context and DDS domain, spun in a thread: the
    test side of a DDS test. Subclasses add their subscriptions and publishers to ``self.node``
    (storing messages with :meth:`keeper`), then call :meth:`start`; :meth:`close` restores the
    environment."""

    def __init__(self, domain_id: int, name: str):
        import rclpy

        self.env = isolated_ros_env(domain_id)
        self._saved = dict(os.environ)
        os.environ.update(self.env)  # discovery settings are read from the environment at init
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.lock = threading.Lock()
        self._clients = {}

    def start(self) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def keeper(self, store: list, stamped: bool = False):
        """A subscription callback appending each message to ``store`` (with ``stamped``:
        ``(time.monotonic(), message)``), under the lock."""
        def callback(msg):
            with self.lock:
                store.append((time.monotonic(), msg) if stamped else msg)
        return callback

    def snapshot(self, store: list) -> list:
        with self.lock:
            return list(store)

    def set_parameters(self, node_name: str, timeout: float = 20.0, **values):
        """Call ``/<node_name>/set_parameters``; returns the SetParametersResult of each parameter."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        if node_name not in self._clients:
            self._clients[node_name] = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        client = self._clients[node_name]
        assert client.wait_for_service(timeout_sec=timeout), f"/{node_name}/set_parameters not available"
        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        future = client.call_async(request)
        assert wait_until(future.done, 10.0)
        return future.result().results

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.thread.join(5.0)
        os.environ.clear()
        os.environ.update(self._saved)
