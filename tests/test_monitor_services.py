"""gr_monitor_node's services over real DDS: ~/check_margin (a μ check on request, answered while
the node goes on taking samples) and ~/reset_identification, called with rclpy clients."""
import itertools
import time

import pytest
from gr_stability_msgs.msg import BladeHealth
from gr_stability_msgs.srv import CheckMargin
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from grstab import outputs
from ros_helpers import start_node, stop_node, wait_until
from test_monitor_node import LEVEL, RELIABLE, MonitorHarness, recorded  # noqa: F401 (recorded: a fixture)

pytestmark = pytest.mark.dds

DOMAINS = itertools.count(66)  # gr_monitor tests use 50-79; this file 66-69


def seconds(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def test_check_margin_and_reset_identification(tmp_path, recorded):
    harness = MonitorHarness(domain_id=next(DOMAINS))
    log = tmp_path / "monitor.log"
    # no scheduled checks: every margin here is a requested one
    proc = start_node("gr_monitor", "gr_monitor_node", harness.env, "-p", "window_s:=3.0", "-p", "id_window_s:=3.0",
                      "-p", "margin_period_s:=0.0", "-p", "stale_timeout_s:=2.0", log_path=log)
    s = recorded
    arrivals = []  # (time.monotonic(), BladeHealth): when each report reached this side
    harness.node.create_subscription(BladeHealth, "/gr/blade_health", harness.keeper(arrivals, stamped=True),
                                     QoSProfile(depth=1000, **RELIABLE))
    check = harness.node.create_client(CheckMargin, outputs.SERVICES[outputs.CHECK_MARGIN].key)
    reset = harness.node.create_client(Trigger, outputs.SERVICES[outputs.RESET_IDENTIFICATION].key)

    def publish(lo, hi):
        part = (s.time >= lo) & (s.time < hi)
        harness.publish(s.time[part], s.azimuth[part], s.omega[part], s.measured[part], 4)

    def answered(future, timeout=60.0):
        assert wait_until(future.done, timeout), log.read_text()
        return future.result()

    def stability_value(key):
        status = harness.status("stability")
        return None if status is None else dict((kv.key, kv.value) for kv in status.values).get(key)

    try:
        assert harness.wait_for_monitor(), log.read_text()
        assert check.wait_for_service(timeout_sec=20.0) and reset.wait_for_service(timeout_sec=20.0)
        early = answered(check.call_async(CheckMargin.Request()))
        assert not early.success and "no rotor identified yet" in early.message and not early.margins
        assert early.stability.name == "/gr_monitor: stability" and LEVEL[bytes(early.stability.level)] == "STALE"

        publish(0.0, 3.0)
        processed_when_asked = harness.health_stamp()
        asked = time.monotonic()
        done_at = []
        first, second = check.call_async(CheckMargin.Request()), check.call_async(CheckMargin.Request())
        first.add_done_callback(lambda _: done_at.append(time.monotonic()))
        publish(3.0, 6.0)  # while the check runs (its worker starts with it: seconds)
        response, joined = answered(first), answered(second)
        assert response.success, response.message
        assert [m.uncertain for m in response.margins] == ["stiffness", "damping"]
        checked_at = seconds(response.margins[0].header)
        assert processed_when_asked - 1e-6 <= checked_at < 6.0  # the next report after the call
        for margin in response.margins:
            assert seconds(margin.header) == checked_at and margin.compute_time > 0.0
            assert 0.0 < margin.mu_lower <= margin.mu_upper and margin.margin == pytest.approx(1.0 / margin.mu_upper)
        assert f"on the data at t = {checked_at:.3f} s" in response.message and "margins stiffness" in response.message
        assert response.stability.name == "/gr_monitor: stability" and LEVEL[bytes(response.stability.level)] != "STALE"
        # the second call, made while the first waited, got the same check
        assert [(m.uncertain, m.margin, seconds(m.header)) for m in joined.margins] == \
            [(m.uncertain, m.margin, seconds(m.header)) for m in response.margins]
        # the same check went out on gr/stability/margin, as every check does
        assert wait_until(lambda: len(harness.get("margin")) == 2, 10.0)
        assert [(m.uncertain, m.margin, seconds(m.header)) for m in harness.get("margin")] == \
            [(m.uncertain, m.margin, seconds(m.header)) for m in response.margins]
        # the node went on taking samples while the call waited: reports of later data came meanwhile
        meanwhile = [seconds(msg.header) for t, msg in harness.snapshot(arrivals) if asked < t < done_at[0]]
        assert len([stamp for stamp in meanwhile if stamp > checked_at]) >= 2, (checked_at, meanwhile)

        # the input stops: a call then is answered (no check) once stale_timeout_s has passed, not held
        publish(6.0, 6.5)
        assert wait_until(lambda: harness.health_stamp() >= 6.4 - 1e-6, 10.0)
        stalled = answered(check.call_async(CheckMargin.Request()), timeout=20.0)
        assert not stalled.success and "no valid input for more than stale_timeout_s = 2 s" in stalled.message

        done = answered(reset.call_async(Trigger.Request()))
        assert done.success and "identification reset at t = 6.499 s of data" in done.message
        assert wait_until(lambda: stability_value("identification_resets") == "1", 10.0)
        after = answered(check.call_async(CheckMargin.Request()))
        assert not after.success and "no rotor identified yet" in after.message
        assert proc.poll() is None
    finally:
        code = stop_node(proc)
        harness.close()
    assert code == 0, log.read_text()
    text = log.read_text()
    assert "identification reset at t = 6.499 s (/gr_monitor/reset_identification)" in text
    assert "check_margin: no result: no valid input" in text
