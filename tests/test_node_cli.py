"""Every node's command line (grstab.ros.node_main): ``--help`` prints the parameters from the
node's table and starts nothing; bad start-up values end in one error line and exit code 1, never
an rclpy traceback (issue 10: gr_sim_node printed 21 lines for each of these)."""
import subprocess

import pytest

from gr_monitor import monitor_node, player_node, recorder_node
from gr_sim import sim_node
from ros_helpers import executable_path, isolated_ros_env

NODES = {"gr_sim_node": ("gr_sim", sim_node.SimNode), "gr_monitor_node": ("gr_monitor", monitor_node.MonitorNode),
         "gr_recorder_node": ("gr_monitor", recorder_node.RecorderNode),
         "gr_player_node": ("gr_monitor", player_node.PlayerNode)}
DOMAIN = 21  # no node here gets far enough to publish, but keep to this area's domains


def run(executable: str, *args: str, cwd=None, timeout: float = 60.0) -> subprocess.CompletedProcess:
    package, _ = NODES[executable]
    env = isolated_ros_env(DOMAIN)
    env.pop("ROS_LOCALHOST_ONLY", None)  # rcl warns (two lines) that it is deprecated: not the node's output
    return subprocess.run([str(executable_path(package, executable)), *args], env=env,
                          capture_output=True, text=True, timeout=timeout, cwd=cwd)


@pytest.mark.parametrize("executable", sorted(NODES))
def test_help_lists_every_parameter_and_starts_nothing(executable, tmp_path):
    _, node_class = NODES[executable]
    result = run(executable, "--help", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"usage: {executable} ")
    listed = [line.split()[0] for line in result.stdout.splitlines() if line.startswith("  ") and
              not line.startswith("      ")]
    assert listed == [spec.name for spec in node_class.PARAMETERS]
    assert "read-only" in result.stdout and "default" in result.stdout
    assert list(tmp_path.iterdir()) == [], "--help wrote something (the recorder used to start a bag)"
    assert "Traceback" not in result.stderr and "[INFO]" not in result.stdout + result.stderr


def test_help_after_ros_args_options_too(tmp_path):
    result = run("gr_recorder_node", "-h", "--ros-args", "-p", "bag_name:=x", cwd=tmp_path)
    assert result.returncode == 0 and "bag_name (string" in result.stdout
    assert list(tmp_path.iterdir()) == []


def test_unknown_argument_is_one_line(tmp_path):
    result = run("gr_sim_node", "--bogus", cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "--bogus" in result.stderr


def _one_error_line(result) -> str:
    text = (result.stdout + result.stderr).strip()
    assert "Traceback" not in text, text
    lines = text.splitlines()
    assert len(lines) == 1 and "[ERROR]" in lines[0], text
    return lines[0]


@pytest.mark.parametrize("value, reason", [
    ("rate_hz:=0.0", "rate_hz: must be a double in [1, 100000], got 0.0"),
    ("rate_hz:=abc", "rate_hz: must be a double in [1, 100000], got 'abc' (a string)"),
    ("stiffness_aging:=[]", "stiffness_aging: must be a list of strings"),
    ("seed:=-1", "seed: must be an int in [0, 2147483647], got -1"),
    ("omega_rad_s:=-5.0", "omega_rad_s: must be a double in [0, 1000], got -5.0"),
    ("substeps:=0", "substeps: must be an int in [1, 100], got 0"),
    ("real_time:=maybe", "real_time: must be true or false, got 'maybe'"),
    ("time_scale:=-1.0", "time_scale: must be a double in [0, 10000], got -1.0"),
    ("damper_law:=viscous", "damper_law: must be a string, one of: '', linear, saturated, got 'viscous'"),
    ("stiffness_aging:=['drift:rate=x']", "stiffness_aging: aging profile"),
    ("preset:=no_such_rotor", "'no_such_rotor' is neither a preset"),
])
def test_sim_bad_start_values_are_one_line(value, reason, tmp_path):
    result = run("gr_sim_node", "--ros-args", "-p", value, cwd=tmp_path)
    assert result.returncode == 1
    assert reason in _one_error_line(result)


@pytest.mark.parametrize("executable, value, reason", [
    ("gr_monitor_node", "n_h:=2", "n_h: must be an int in [4, 400], got 2"),
    ("gr_monitor_node", "discretization:=euler", "discretization: must be a string, one of: foh, zoh, tustin"),
    ("gr_monitor_node", "window_s:=long", "window_s: must be a double in [0.5, 600] s, got 'long' (a string)"),
    ("gr_recorder_node", "compression:=gzip", "compression: must be a string, one of: zstd, lz4, none"),
    ("gr_recorder_node", "queue_depth:=-3", "queue_depth: must be an int in [0, 100000], got -3"),
    ("gr_player_node", "rate:=0.0", "rate: must be a double in [0.01, 1000], got 0.0"),
    ("gr_player_node", "bag:=no/such/bag", "no/such/bag"),
])
def test_other_nodes_bad_start_values_are_one_line(executable, value, reason, tmp_path):
    result = run(executable, "--ros-args", "-p", value, "-p", "bag_name:=b" if "recorder" in executable else
                 "use_sim_time:=false", cwd=tmp_path)
    assert result.returncode == 1
    assert reason in _one_error_line(result)
    assert not (tmp_path / "b").exists()  # the recorder refused before creating its bag


def test_grstab_version_is_the_package_version():
    import pathlib
    import shutil
    import tomllib

    pyproject = tomllib.loads((pathlib.Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    result = subprocess.run([shutil.which("grstab"), "--version"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"grstab {pyproject['project']['version']}"
