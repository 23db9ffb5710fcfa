"""gr_sim_node over real DDS: the node runs in its own process (found the way ``ros2 run`` finds
it), the test subscribes and calls its parameter service from an rclpy node in this process."""
import math
import os
import time

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from gr_stability_msgs.msg import RotorState, SimTruth
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ros_helpers import DdsPeer, executable_path, start_node, stop_node, wait_until

pytestmark = pytest.mark.dds

STATE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TRUTH_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class Listener(DdsPeer):
    """Subscribes what the simulator publishes and calls its parameter service."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "gr_sim_test_listener")
        self.states, self.truths, self.clocks = [], [], []
        self.node.create_subscription(RotorState, "/gr/rotor_state", self.keeper(self.states), STATE_QOS)
        self.node.create_subscription(SimTruth, "/gr/sim/truth", self.keeper(self.truths), TRUTH_QOS)
        self.node.create_subscription(Clock, "/clock", self.keeper(self.clocks), CLOCK_QOS)
        self.start()

    def count(self, store) -> int:
        with self.lock:
            return len(store)

    def set_parameters(self, **values):
        return super().set_parameters("gr_sim", **values)


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def realtime_node(tmp_path_factory):
    """The node in real time, starting at rest without excitation (motion only once it is turned on)."""
    listener = Listener(domain_id=10)
    log = tmp_path_factory.mktemp("gr_sim") / "node.log"
    proc = start_node("gr_sim", "gr_sim_node", listener.env, "-p", "force_std_n:=0.0", "-p", "initial_lag_rad:=0.0",
                      "-p", "noise_lag_angle_rad:=0.0", "-p", "noise_hub_displacement_m:=0.0", log_path=log)
    try:
        assert wait_until(lambda: listener.count(listener.states) > 500, 20.0), "no rotor state received"
        yield listener, proc, log
    finally:
        stop_node(proc)
        listener.close()


def test_executable_is_found_like_ros2_run():
    path = executable_path("gr_sim", "gr_sim_node")
    assert path.is_file() and os.access(path, os.X_OK)
    assert str(path).startswith(get_package_prefix("gr_sim"))
    assert path.parts[-3:] == ("lib", "gr_sim", "gr_sim_node")


def test_rate_and_contents(realtime_node):
    listener, proc, _ = realtime_node
    before = listener.count(listener.states)
    wall0 = listener.node.get_clock().now().nanoseconds
    time.sleep(3.0)
    rate = (listener.count(listener.states) - before) / ((listener.node.get_clock().now().nanoseconds - wall0) * 1e-9)
    # Real time at 1 kHz, published in batches per timer tick: over 3 s the count is within a
    # batch or two of 3000 (wide bounds: the 2 cores are shared with the rest of the suite).
    assert 800.0 < rate < 1200.0, f"{rate:.0f} samples per wall second in real time at rate_hz 1000"
    states = listener.snapshot(listener.states)
    stamps = np.array([stamp_ns(m) for m in states])
    assert np.all(np.abs(np.diff(stamps) - 1_000_000) <= 1), "samples 1 ms apart, none lost (reliable)"
    for msg in states[-200:]:
        assert len(msg.lag_angle) == len(msg.lag_rate) == len(msg.lag_acceleration) == 4
        assert msg.header.frame_id == "rotor_hub"
        assert 0.0 <= msg.azimuth < 2 * math.pi and msg.omega == pytest.approx(10 * math.pi)
        values = np.concatenate([msg.lag_angle, msg.lag_rate, msg.lag_acceleration, msg.hub_displacement,
                                 msg.hub_velocity, msg.hub_acceleration])
        assert np.all(np.isfinite(values))
        assert np.all(np.abs(msg.lag_angle) == 0.0) and np.all(np.abs(msg.hub_displacement) == 0.0)  # at rest
        assert 0.0 < np.abs(msg.lag_rate).max() < 1e-2  # noise on lag rate only (default 1e-4 rad/s)
    # azimuth advances by Omega dt per sample
    azimuth = np.unwrap([m.azimuth for m in states[-100:]])
    assert np.allclose(np.diff(azimuth), 10 * math.pi * 1e-3, atol=1e-9)
    truth = listener.snapshot(listener.truths)
    assert truth, "sim truth (transient local) received"
    assert truth[-1].preset == "sanches2013" and list(truth[-1].damper_law) == ["linear"] * 4
    assert np.allclose(truth[-1].stiffness_deviation, 0.0) and np.allclose(truth[-1].damper_slope, 432.0)
    assert proc.poll() is None


def test_live_changes_take_effect(realtime_node):
    listener, _, _ = realtime_node
    results = listener.set_parameters(force_std_n=2000.0, stiffness_aging=["0", "0", "0", "step:t=0,value=0.1"])
    assert all(r.successful for r in results), [r.reason for r in results]
    n = listener.count(listener.states)
    assert wait_until(lambda: listener.count(listener.states) > n + 500, 10.0)
    recent = listener.snapshot(listener.states)[-300:]
    hub = np.array([m.hub_displacement for m in recent])
    assert np.abs(hub).max() > 1e-5, "the random hub force moves the hub"
    assert np.abs(np.array([m.lag_angle for m in recent])).max() > 0.0
    assert wait_until(lambda: np.allclose(listener.snapshot(listener.truths)[-1].stiffness_deviation,
                                          [0, 0, 0, 0.1]), 5.0)


def test_live_speed_hunting_varies_the_published_speed_continuously(realtime_node):
    """A governor's hunting switched on live: the published speed swings by the asked fraction at
    the asked frequency, the azimuth advances by the published speed (no jump at the change)."""
    listener, _, _ = realtime_node
    n = listener.count(listener.states)
    # frequency first: each change restarts the variation at zero, so the speed never jumps
    for change in (dict(speed_hunting_hz=2.0), dict(speed_hunting_fraction=0.02)):
        (result,) = listener.set_parameters(**change)
        assert result.successful, result.reason
    assert wait_until(lambda: listener.count(listener.states) > n + 2500, 10.0)
    states = listener.snapshot(listener.states)[n:]
    omega = np.array([m.omega for m in states])
    swing = omega[-1000:] / (10 * math.pi) - 1.0  # the last second: two periods at 2 Hz
    assert 0.018 < swing.max() < 0.0201 and -0.0201 < swing.min() < -0.018
    azimuth = np.unwrap([m.azimuth for m in states])
    np.testing.assert_allclose(np.diff(azimuth), 0.5 * (omega[1:] + omega[:-1]) * 1e-3, atol=1e-5)
    (result,) = listener.set_parameters(speed_hunting_fraction=0.0)
    assert result.successful, result.reason


@pytest.mark.parametrize("values, reason", [
    (dict(stiffness_aging=["bogus:1"]), "unknown kind 'bogus'"),
    (dict(speed_random_low_hz=5.0), "speed_random_low_hz: must be below speed_random_high_hz"),
    (dict(damping_aging=["0", "0"]), "expected 1 or 4 profiles"),
    (dict(force_cutoff_hz=600.0), "cutoff_hz"),
    (dict(noise_lag_rate_rad_s=-1.0), "noise_lag_rate_rad_s"),
    (dict(rate_hz=50.0), "read-only"),
])
def test_invalid_parameter_rejected_node_keeps_publishing(realtime_node, values, reason):
    listener, proc, _ = realtime_node
    (result,) = listener.set_parameters(**values)
    assert not result.successful and reason in result.reason, result.reason
    n = listener.count(listener.states)
    assert wait_until(lambda: listener.count(listener.states) > n + 100, 5.0)
    assert proc.poll() is None


def test_sigint_shuts_down_cleanly(realtime_node):
    _, proc, log = realtime_node
    assert stop_node(proc) == 0
    text = log.read_text()
    assert "Traceback" not in text and "rejected parameter change" in text


def test_as_fast_as_possible_with_duration_publishes_clock_and_exits(tmp_path):
    listener = Listener(domain_id=11)
    try:
        proc = start_node("gr_sim", "gr_sim_node", listener.env, "-p", "real_time:=false", "-p", "duration_s:=3.0",
                          "-p", "preset:=hammond1974", "-p", "damper_law:=saturated", "-p", "cl_ratio:=0.2",
                          "-p", "time_scale:=2.0", "-p", "wait_for_subscribers:=1", log_path=tmp_path / "node.log")
        proc.wait(30.0)
        assert proc.returncode == 0, (tmp_path / "node.log").read_text()
        assert wait_until(lambda: listener.count(listener.states) >= 3000, 5.0)
        states = listener.snapshot(listener.states)
        stamps = np.array([stamp_ns(m) for m in states])
        assert len(states) == 3000 and np.array_equal(stamps, np.arange(3000) * 1_000_000)
        assert all(m.omega == pytest.approx(20.7) for m in states[::100])
        clocks = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in listener.snapshot(listener.clocks)]
        assert clocks and max(clocks) == stamps[-1] and np.all(np.diff(clocks) > 0)
        truth = listener.snapshot(listener.truths)[-1]
        assert list(truth.damper_law) == ["saturated"] * 4 and np.allclose(truth.damper_slope, 0.2 * 4067.5)
        assert "Traceback" not in (tmp_path / "node.log").read_text()
    finally:
        listener.close()
