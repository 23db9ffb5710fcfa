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
import time

from ament_index_python.packages import get_package_prefix

# Domain ids handed out by area so that concurrently running test files never share one:
# gr_sim 10-29, bags 30-49, gr_monitor 50-79, demo/end-to-end 80-99.


def isolated_ros_env(domain_id: int, **extra: str) -> dict[str, str]:
    """The current environment with an own ROS_DOMAIN_ID and localhost-only discovery."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOCALHOST_ONLY="1",
        PYTHONUNBUFFERED="1",
        RCUTILS_COLORIZED_OUTPUT="0",
    )
    env.pop("ROS_STATIC_PEERS", None)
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
