"""gr_sim_node's sensor presets and live sensor faults over real DDS (domain 31)."""
import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from gr_stability_msgs.msg import RotorState
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ros_helpers import DdsPeer, start_node, stop_node, wait_until

pytestmark = pytest.mark.dds


class Listener(DdsPeer):
    """Keeps the rotor states and the /diagnostics arrays it receives."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "gr_sim_sensors_listener")
        self.states, self.arrays = [], []
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(RotorState, "/gr/rotor_state", self.keeper(self.states), reliable)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.keeper(self.arrays), reliable)
        self.start()

    def latest(self, count=50):
        with self.lock:
            return list(self.states[-count:])

    def input_values(self) -> dict:
        """The key/values and message of the newest monitor input status (empty before one)."""
        with self.lock:
            arrays = list(self.arrays)
        for array in reversed(arrays):
            for status in array.status:
                if status.name.endswith(": input"):
                    return {kv.key: kv.value for kv in status.values} | {"message": status.message}
        return {}


def test_minimal_preset_publishes_absent_channels_and_faults_switch_live(tmp_path):
    listener = Listener(domain_id=31)
    proc = start_node("gr_sim", "gr_sim_node", listener.env, "-p", "sensors:=minimal", log_path=tmp_path / "node.log")
    try:
        assert wait_until(lambda: len(listener.latest()) >= 50, 20.0), "no rotor state received"
        for msg in listener.latest():
            assert len(msg.lag_angle) == 4 and len(msg.lag_rate) == 0 and len(msg.lag_acceleration) == 0
            assert all(math.isnan(v) for v in (*msg.hub_displacement, *msg.hub_velocity))
            assert all(math.isfinite(v) for v in msg.hub_acceleration)
            assert 0.0 <= msg.azimuth < 2 * math.pi
        results = listener.set_parameters("gr_sim", sensors="typical", sensor_dropped=["lag_acceleration"],
                                          sensor_stuck=["lag_angle/3"])
        assert all(r.successful for r in results), [r.reason for r in results]
        time.sleep(0.5)
        recent = listener.latest(100)
        assert all(len(m.lag_rate) == 4 and len(m.lag_acceleration) == 0 for m in recent[-20:])
        assert len({m.lag_angle[2] for m in recent[-50:]}) == 1, "blade 3's lag-angle sensor is stuck"
        (bad,) = listener.set_parameters("gr_sim", sensors="perfect")
        assert not bad.successful and "sensors" in bad.reason
        (bad,) = listener.set_parameters("gr_sim", sensor_bias_drift=["lag_angle:fast"])
        assert not bad.successful and "bias drift" in bad.reason
        assert wait_until(lambda: len(listener.latest(1000)) >= 1000, 10.0)
    finally:
        stop_node(proc)
        listener.close()


def test_monitor_node_on_minimal_sensors_says_what_it_estimates(tmp_path):
    """gr_sim with sensors:=minimal into gr_monitor_node over DDS: empty arrays are accepted (no
    rejections) and the input status names the measured and the estimated channels."""
    listener = Listener(domain_id=32)
    monitor = start_node("gr_monitor", "gr_monitor_node", listener.env, "-p", "use_sim_time:=true",
                         "-p", "margin_period_s:=0.0", log_path=tmp_path / "monitor.log")
    sim = start_node("gr_sim", "gr_sim_node", listener.env, "-p", "sensors:=minimal", "-p", "real_time:=false",
                     "-p", "time_scale:=1.0", "-p", "duration_s:=8.0", "-p", "wait_for_subscribers:=1",
                     log_path=tmp_path / "sim.log")
    try:
        def estimated():
            values = listener.input_values()
            return values.get("identification_input") == "lag angles and hub accelerations, prefiltered"
        assert wait_until(estimated, 60.0), listener.input_values()
        values = listener.input_values()
        assert values["channels_measured"] == "lag_angle, hub_acceleration"
        assert "lag_acceleration" in values["channels_estimated"]
        assert " 0 rejected" in values["message"], values["message"]
    finally:
        stop_node(sim)
        stop_node(monitor)
        listener.close()
