"""No silent configuration (issue 23, items 1 and 2), on the installed nodes.

- An override (``-p`` or a params file, nested maps flattened to ``a.b``) of a name a node does not
  declare is reported with the closest declared name: the monitor refuses to start (exit 1, one
  line) unless ``strict_parameters:=false``; every other node warns once per name and goes on.
- Each node logs one line of its non-default parameters; the monitor publishes all of its
  parameters latched on ``gr/monitor/config``, again after every accepted change, and what
  ``ros2 param dump`` writes of it starts a fresh monitor on the same parameters.
"""
import importlib.metadata
import json
import subprocess

import pytest
import yaml

from gr_monitor.monitor_node import PARAMETERS as MONITOR_PARAMETERS
from grstab import outputs
from grstab.pipeline import ParameterSpec
from grstab.ros import params
from ros_helpers import DdsPeer, executable_path, isolated_ros_env, start_node, stop_node, wait_until

CONFIG_DOMAIN = 55  # the monitor's configuration topic and the dump round trip
RUNS_DOMAIN = 56  # nodes that start despite an unknown parameter
START_DOMAIN = 57  # nodes that stop at start (they still create a DDS participant)
NAMESPACE = "/rotor5"
PACKAGE = {"gr_sim_node": "gr_sim", "gr_monitor_node": "gr_monitor", "gr_recorder_node": "gr_monitor",
           "gr_player_node": "gr_monitor", "gr_foxglove_bridge": "gr_monitor"}


def run(executable: str, *ros_args: str, domain: int = START_DOMAIN) -> tuple[int, list[str]]:
    """Run a node to its end; its exit code and output lines (a traceback fails the test)."""
    result = subprocess.run([str(executable_path(PACKAGE[executable], executable)), "--ros-args", *ros_args],
                            env=isolated_ros_env(domain), capture_output=True, text=True, timeout=60)
    text = result.stdout + result.stderr
    assert "Traceback" not in text, text
    return result.returncode, text.strip().splitlines()


def test_closest_declared_name_and_non_default_values():
    names = [spec.name for spec in MONITOR_PARAMETERS]
    assert params.did_you_mean("margin_perod_s", names) == " (did you mean margin_period_s?)"
    assert params.did_you_mean("margin.period_s", names) == " (did you mean margin_period_s?)"
    assert params.did_you_mean("rotor_file", names) == ""
    specs = (ParameterSpec("a", 1.0, "-", ""), ParameterSpec("b", ("x",), "-", ""), ParameterSpec("c", "", "-", ""))
    values = {"a": 1.0, "b": ["x", "y"], "c": "", "use_sim_time": True}
    assert params.non_default(specs, values) == ["b", "use_sim_time"]
    assert params.non_default(specs, {**values, "b": ["x"], "use_sim_time": False}) == []


def test_the_monitor_refuses_unknown_names_from_the_command_line_and_a_params_file(tmp_path):
    """Also a nested map (``margin: {period_s: ...}`` is ``margin.period_s``); another node's section
    of the same file is not the monitor's."""
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"rotor_file": "my_rotor.yaml", "margin": {"period_s": 5.0}, "n_h": 20}},
        "gr_sim": {"ros__parameters": {"rate_hz": 500.0}}}))
    code, lines = run("gr_monitor_node", "--params-file", str(path), "-p", "margin_perod_s:=5.0")
    assert code == 1 and len(lines) == 1 and "[ERROR]" in lines[0], lines
    line = lines[0]
    for part in ("unknown parameter margin_perod_s (did you mean margin_period_s?)",
                 "unknown parameter margin.period_s (did you mean margin_period_s?)", "unknown parameter rotor_file",
                 "start anyway with -p strict_parameters:=false"):
        assert part in line, line
    assert "rate_hz" not in line and "n_h" not in line


def test_the_monitor_refuses_overrides_it_cannot_check():
    """An empty list has no type, so rclpy cannot list the overrides: not checked is not passed."""
    code, lines = run("gr_monitor_node", "-p", "blade_list:=[]")
    assert code == 1 and len(lines) == 1 and "an override is an empty list ([])" in lines[0], lines


@pytest.mark.parametrize("executable, args, unknown, error", [
    ("gr_sim_node", ["-p", "rotor_file:=my_rotor.yaml", "-p", "rate_hx:=100.0", "-p", "truth_rate_hz:=2000.0"],
     ["unknown parameter rotor_file: ignored", "unknown parameter rate_hx (did you mean rate_hz?): ignored"],
     "truth_rate_hz: must not exceed rate_hz"),
    ("gr_recorder_node", ["-p", "output_dirr:=/tmp", "-p", "bag_name:=a/b"],
     ["unknown parameter output_dirr (did you mean output_dir?): ignored"], "bag_name: must be a plain directory"),
    ("gr_player_node", ["-p", "bagg:=run.mcap"], ["unknown parameter bagg (did you mean bag?): ignored"],
     "bag: the path of the bag to play is required"),
    ("gr_foxglove_bridge", ["-p", "prot:=9000", "-p", "address:=''"],
     ["unknown parameter prot (did you mean port?): ignored"], "address: must not be empty"),
])
def test_the_other_nodes_warn_once_per_unknown_name(executable, args, unknown, error):
    """They warn and go on: here to a start-up error of their own, which then is the last line."""
    code, lines = run(executable, *args)
    assert code == 1 and len(lines) == len(unknown) + 1, lines
    for line, expected in zip(lines, unknown):
        assert "[WARN]" in line and expected in line, lines
    assert "[ERROR]" in lines[-1] and error in lines[-1], lines


def test_nodes_started_with_unknown_names_run_and_log_their_effective_parameters(tmp_path):
    env = isolated_ros_env(RUNS_DOMAIN)
    code, lines = run("gr_sim_node", "-p", "rotor_file:=my_rotor.yaml", "-p", "real_time:=false",
                      "-p", "duration_s:=0.05", "-p", "qos_overrides./gr/rotor_state.publisher.depth:=5",
                      domain=RUNS_DOMAIN)
    assert code == 0, lines
    assert [line for line in lines if "[WARN]" in line and "unknown parameter" in line] == [lines[0]], lines
    assert "rotor_file" in lines[0] and "qos_overrides" not in "\n".join(lines)
    assert any("parameters not at their defaults: duration_s=0.05, real_time=false" in line for line in lines), lines

    log = tmp_path / "monitor.log"
    proc = start_node("gr_monitor", "gr_monitor_node", env, "-p", "strict_parameters:=false",
                      "-p", "margin_perod_s:=5.0", log_path=log)
    try:
        assert wait_until(lambda: "parameters not at their defaults" in log.read_text() or proc.poll() is not None,
                          30.0), log.read_text()
    finally:
        assert stop_node(proc) == 0, log.read_text()
    text = log.read_text()
    assert "unknown parameter margin_perod_s (did you mean margin_period_s?): ignored" in text, text
    assert "parameters not at their defaults: strict_parameters=false" in text, text


class ConfigWatcher(DdsPeer):
    """Keeps every message of the monitor's gr/monitor/config, with the QoS the monitor offers."""

    def __init__(self):
        super().__init__(CONFIG_DOMAIN, "gr_config_watcher")
        from std_msgs.msg import String

        from grstab.ros.topics import rclpy_qos

        self.configs: list = []
        topic = outputs.TOPICS[outputs.MONITOR_CONFIG]
        self.node.create_subscription(String, topic.resolved(NAMESPACE), self.keeper(self.configs),
                                      rclpy_qos(topic.qos))
        self.start()

    def config(self, index: int, proc, log) -> dict:
        """The ``index``-th configuration received (waits for it; fails if the monitor exits)."""
        assert wait_until(lambda: len(self.snapshot(self.configs)) > index or proc.poll() is not None, 30.0), \
            log.read_text()
        assert proc.poll() is None, log.read_text()
        return json.loads(self.snapshot(self.configs)[index].data)

    def dump(self, node_name: str) -> dict:
        """What ``ros2 param dump NODE`` writes (ros2param.verb.dump, Jazzy): the node's
        list_parameters and get_parameters services, names sorted, nested at '.', under the
        node's full name and ros__parameters."""
        from rclpy.parameter import PARAMETER_SEPARATOR_STRING, parameter_value_to_python
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, node_name)
        assert client.wait_for_services(timeout_sec=20.0)
        listed = client.list_parameters()
        assert wait_until(listed.done, 10.0)
        names = sorted(listed.result().result.names)
        got = client.get_parameters(names)
        assert wait_until(got.done, 10.0)
        tree: dict = {}
        for name, value in zip(names, got.result().values):
            *groups, leaf = name.split(PARAMETER_SEPARATOR_STRING)
            where = tree
            for group in groups:
                where = where.setdefault(group, {})
            where[leaf] = parameter_value_to_python(value)
        return {node_name: {"ros__parameters": tree}}


def test_the_monitor_publishes_its_configuration_and_a_param_dump_starts_the_same_monitor(tmp_path):
    watcher = ConfigWatcher()
    fqn = f"{NAMESPACE}/gr_monitor"
    logs = [tmp_path / "first.log", tmp_path / "second.log"]
    proc = start_node("gr_monitor", "gr_monitor_node", watcher.env, "-r", f"__ns:={NAMESPACE}",
                      "-p", "preset:=hammond1974", "-p", "margin_period_s:=4.0", "-p", "hardware_id:=rig5",
                      log_path=logs[0])
    try:
        first = watcher.config(0, proc, logs[0])
        assert first["suite_version"] == importlib.metadata.version("grstab")
        assert first["node"] == fqn and first["namespace"] == NAMESPACE
        assert list(first["parameters"]) == [spec.name for spec in MONITOR_PARAMETERS] + ["use_sim_time"]
        assert first["parameters"]["preset"] == "hammond1974" and first["parameters"]["margin_period_s"] == 4.0
        assert first["non_default"] == ["preset", "hardware_id", "margin_period_s"]
        # the line is logged once the node runs, which can come after the latched topic reached us
        line = 'parameters not at their defaults: preset="hammond1974", hardware_id="rig5", margin_period_s=4.0'
        assert wait_until(lambda: line in logs[0].read_text(), 20.0), logs[0].read_text()

        # republished after each accepted change, not after a rejected one
        name = fqn.lstrip("/")
        assert all(r.successful for r in watcher.set_parameters(name, margin_period_s=6.0))
        assert not any(r.successful for r in watcher.set_parameters(name, omega_min_fraction=3.0))
        assert all(r.successful for r in watcher.set_parameters(name, margin_timeout_s=30.0))
        second, third = watcher.config(1, proc, logs[0]), watcher.config(2, proc, logs[0])
        assert second["parameters"]["margin_period_s"] == 6.0 and second["parameters"]["margin_timeout_s"] == 120.0
        assert third["parameters"]["margin_timeout_s"] == 30.0
        assert third["non_default"] == ["preset", "hardware_id", "margin_timeout_s", "margin_period_s"]

        dump = tmp_path / "dump.yaml"
        dump.write_text(yaml.dump(watcher.dump(fqn), default_flow_style=False))
    finally:
        assert stop_node(proc) == 0, logs[0].read_text()

    proc = start_node("gr_monitor", "gr_monitor_node", watcher.env, "-r", f"__ns:={NAMESPACE}",
                      "--params-file", str(dump), log_path=logs[1])
    try:
        again = watcher.config(3, proc, logs[1])
    finally:
        code = stop_node(proc)
        watcher.close()
    assert code == 0, logs[1].read_text()
    assert again == third
    assert "unknown parameter" not in logs[1].read_text()
