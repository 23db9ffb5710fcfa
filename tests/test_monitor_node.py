"""gr_monitor_node over real DDS, fed by a publisher in this test process: start-up, parameters,
input faults, clean shutdown. The monitor runs in its own process (found like ``ros2 run``)."""
import array
import itertools
import math
import os
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from gr_stability_msgs.msg import BladeHealth, LyapunovSpectrum, RotorState, StabilityMargin
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from grstab.excitation import ExcitationSettings
from grstab.presets import sanches2013
from grstab.simulate import RotorSimulator
from ros_helpers import DdsPeer, isolated_ros_env, start_node, stop_node, wait_until

pytestmark = pytest.mark.dds

RELIABLE = dict(reliability=ReliabilityPolicy.RELIABLE)
LATCHED = dict(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
LEVEL = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR", b"\x03": "STALE"}


class MonitorHarness(DdsPeer):
    """An rclpy node in this process (own context and DDS domain, spun in a thread) that can feed
    /gr/rotor_state and records what the monitor publishes."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "gr_monitor_test_harness")
        self.received = {"lce": [], "margin": [], "health": [], "diagnostics": [], "latched": []}
        for key, msg_type, topic, qos in (
                ("lce", LyapunovSpectrum, "/gr/stability/lce", QoSProfile(depth=100, **RELIABLE)),
                ("margin", StabilityMargin, "/gr/stability/margin", QoSProfile(depth=10, **LATCHED)),
                ("health", BladeHealth, "/gr/blade_health", QoSProfile(depth=100, **LATCHED)),
                ("diagnostics", DiagnosticArray, "/diagnostics", QoSProfile(depth=100, **RELIABLE)),
                ("latched", DiagnosticArray, "/gr/monitor/diagnostics", QoSProfile(depth=1, **LATCHED))):
            self.node.create_subscription(msg_type, topic, self.keeper(self.received[key]), qos)
        self.state_pub = self.node.create_publisher(
            RotorState, "/gr/rotor_state", QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, **RELIABLE))
        self.start()

    def get(self, key) -> list:
        with self.lock:
            return list(self.received[key])

    def clear(self, key) -> None:
        with self.lock:
            self.received[key].clear()

    def status(self, name_part: str, key: str = "diagnostics"):
        """The newest status whose name contains ``name_part`` (None if none yet)."""
        for array_msg in reversed(self.get(key)):
            for status in array_msg.status:
                if name_part in status.name:
                    return status
        return None

    def level(self, name_part: str, key: str = "diagnostics"):
        status = self.status(name_part, key)
        return None if status is None else LEVEL[bytes(status.level)]

    def levels(self, name_part: str) -> list:
        """The level of the status named like ``name_part`` in every diagnostics array so far."""
        return [LEVEL[bytes(st.level)] for msg in self.get("diagnostics") for st in msg.status if name_part in st.name]

    def set_parameters(self, **values):
        return super().set_parameters("gr_monitor", **values)

    def wait_for_monitor(self, timeout: float = 30.0) -> bool:
        return wait_until(lambda: self.state_pub.get_subscription_count() > 0, timeout)

    def health_stamp(self) -> float:
        health = self.get("health")
        return -math.inf if not health else health[-1].header.stamp.sec + 1e-9 * health[-1].header.stamp.nanosec

    def publish(self, stamps, azimuth, omega, measured, n_blades: int, lag_length=None, chunk=250) -> None:
        """Publish samples (rows of ``[q, q', q'']``); ``lag_length`` (i -> length) truncates the
        lag arrays of some samples. Flow control: after each ``chunk`` samples, wait until the
        monitor has reported (blade health, every 0.1 s of data) up to the previous chunk."""
        n = n_blades + 2
        for i, t in enumerate(stamps):
            row = measured[i]
            msg = RotorState()
            ns = round(t * 1e9)
            msg.header.stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            msg.header.frame_id = "rotor_hub"
            msg.azimuth, msg.omega = float(azimuth[i]), float(omega[i])
            k = n if lag_length is None or i not in lag_length else 2 + lag_length[i]
            msg.hub_displacement, msg.hub_velocity, msg.hub_acceleration = row[0:2], row[n:n + 2], row[2 * n:2 * n + 2]
            msg.lag_angle = array.array("d", row[2:k].tobytes())
            msg.lag_rate = array.array("d", row[n + 2:n + k].tobytes())
            msg.lag_acceleration = array.array("d", row[2 * n + 2:2 * n + k].tobytes())
            self.state_pub.publish(msg)
            if (i + 1) % chunk == 0 and i + 1 > chunk:
                behind = max(stamps[: i + 1 - chunk])
                wait_until(lambda: self.health_stamp() >= behind - 0.11, 10.0, interval=0.01)


# serialized bytes that rclpy cannot deserialise as a RotorState: a truncated message, a string
# length far past the end, three bytes (the monitor subscribes raw, so it sees and counts them)
UNDECODABLE = (serialize_message(RotorState(lag_angle=[0.0] * 4, lag_rate=[0.0] * 4, lag_acceleration=[0.0] * 4))[:100],
               b"\x00\x01\x00\x00" + b"\xff" * 40, b"abc")


@pytest.fixture(scope="module")
def recorded():
    """14 s of the nominal sanches2013 rotor as the sensors would see it (excited, noisy)."""
    sim = RotorSimulator(sanches2013(), 1e-3, excitation=ExcitationSettings(force_std=2000.0),
                         noise_std={"lag_acceleration": 1e-2, "lag_rate": 1e-4, "lag_angle": 1e-5}, seed=5)
    return sim.step(14000)


DOMAINS = itertools.count(50)  # gr_monitor tests use 50-79; this file 50-59


@pytest.fixture
def monitor(tmp_path):
    """A monitor on its own domain with small windows, no margin checks."""
    harness = MonitorHarness(domain_id=next(DOMAINS))
    log = tmp_path / "monitor.log"
    args = ["-p", "window_s:=3.0", "-p", "id_window_s:=3.0", "-p", "margin_period_s:=0.0", "-p",
            "lce_convergence_tol:=0.03", "-p", "input_hold_s:=2.0", "-p", "stale_timeout_s:=1.5"]
    proc = start_node("gr_monitor", "gr_monitor_node", harness.env, *args, log_path=log)
    try:
        assert harness.wait_for_monitor(), f"monitor did not subscribe: {log.read_text()}"
        yield harness, proc, log
    finally:
        code = stop_node(proc)
        harness.close()
        assert code == 0, f"exit code {code} on SIGINT: {log.read_text()}"


def test_stale_before_input_and_parameters_validated(monitor):
    harness, proc, log = monitor
    assert wait_until(lambda: harness.level("stability") is not None, 10.0), log.read_text()
    assert harness.level("stability") == "STALE" and "no valid rotor state yet" in harness.status("stability").message
    assert harness.level("input") == "STALE"
    blade_names = sorted(s.name for s in harness.get("diagnostics")[-1].status if "blade" in s.name)
    assert blade_names == [f"/gr_monitor: blade {k}" for k in range(1, 5)]  # "<fully qualified node name>: <task>"
    assert {s.hardware_id for s in harness.get("diagnostics")[-1].status} == {"sanches2013"}
    # run-time changes: validated by the core, rejected with the reason
    ok, = harness.set_parameters(margin_warn=0.07)
    assert ok.successful
    bad, = harness.set_parameters(margin_error=0.08)
    assert not bad.successful and "margin_error: must not exceed margin_warn" in bad.reason
    out_of_range, = harness.set_parameters(n_h=2)
    assert not out_of_range.successful
    read_only, = harness.set_parameters(window_s=5.0)
    assert not read_only.successful and "read-only" in read_only.reason
    too_slow, = harness.set_parameters(input_period_s=1.0)  # outside the descriptor's range
    assert not too_slow.successful
    longer, = harness.set_parameters(input_period_s=0.25)  # at most half of this fixture's stale_timeout_s (1.5 s)
    assert longer.successful
    too_short, = harness.set_parameters(stale_timeout_s=0.4)
    assert not too_short.successful and "input_period_s: must be at most half of stale_timeout_s" in too_short.reason
    assert proc.poll() is None


def test_input_faults_counted_and_recovered(monitor, recorded):
    """NaNs, wrong array lengths, bytes that are not a RotorState, a 2 s gap, a stamp jumping
    backwards, Omega = 0: the right counters and levels, no crash, recovery when good data returns."""
    harness, proc, log = monitor
    s = recorded
    t, azimuth, omega, measured = s.time.copy(), s.azimuth.copy(), s.omega.copy(), s.measured.copy()
    measured[1000:1010, 3] = np.nan  # 10 NaN lag angles
    omega[1500:1505] = 0.0  # 5 samples with the rotor "stopped"
    t[2000] = 1.0  # one stamp jumping backwards
    keep = (s.time < 5.0) | (s.time >= 7.0)  # a 2 s gap
    lengths = {i: 3 for i in range(2500, 2507)}  # 7 samples with 3 instead of 4 blades
    index = np.flatnonzero(keep)
    start = time.monotonic()
    # the faults and the gap first; the input status must read WARN before the good data goes on
    # (the monitor is fast enough to get through the hold time between two 1 Hz statuses)
    for part in (index[s.time[index] < 8.0], index[s.time[index] >= 8.0]):
        harness.publish(t[part], azimuth[part], omega[part], measured[part], 4,
                        lag_length={j: 3 for j, i in enumerate(part) if i in lengths})
        if part[0] == index[0]:
            for data in UNDECODABLE:
                harness.state_pub.publish(data)
            assert wait_until(lambda: harness.level("input") == "WARN", 10.0), harness.level("input")
    print(f"published {index.size} samples in {time.monotonic() - start:.1f} s")

    def counts():
        status = harness.status("input")
        return {} if status is None else {kv.key: kv.value for kv in status.values}

    expected = {"accepted": str(int(keep.sum()) - 23), "rejected_not_finite": "10", "rejected_omega_out_of_range": "5", "rejected_stamp_not_increasing": "1",
                "rejected_wrong_length": "7", "rejected_undecodable": str(len(UNDECODABLE)), "gaps": "1"}
    assert wait_until(lambda: all(counts().get(k) == v for k, v in expected.items()), 10.0), counts()
    assert float(counts()["last_gap_s"]) == pytest.approx(2.001, abs=1e-6)
    lce = harness.get("lce")
    assert lce and lce[-1].header.stamp.sec == 13 and lce[-1].window_s == pytest.approx(3.0) and lce[-1].converged
    # WARN after the faults; good data after the gap lasted well beyond input_hold_s: OK again;
    # then the input stops: STALE
    assert wait_until(lambda: harness.level("input") == "STALE" and harness.level("stability") == "STALE", 5.0)
    levels = [lvl for lvl, _ in itertools.groupby(harness.levels("input"))]
    assert levels[-3:] == ["WARN", "OK", "STALE"], levels
    assert proc.poll() is None
    text = log.read_text()
    assert "input gap at t = 7.000 s" in text and "rejected" in text
    assert "the last undecodable message: RMWError" in text


@pytest.mark.parametrize("args, reason", [
    (["-p", "window_s:=0.1"], "window_s"),
    (["-p", "preset:=no_such_rotor"], "preset: rotor: 'no_such_rotor' is neither a preset"),
    (["-p", "omega_min_fraction:=3.0"], "omega_min_fraction: must be below omega_max_fraction"),
    (["-p", "stale_timeout_s:=0.15"], "input_period_s: must be at most half of stale_timeout_s (0.15 s), got 0.1"),
])
def test_invalid_start_parameters_exit_with_the_reason(tmp_path, args, reason):
    log = tmp_path / "monitor.log"
    proc = start_node("gr_monitor", "gr_monitor_node", isolated_ros_env(next(DOMAINS)), *args, log_path=log)
    try:
        assert proc.wait(30.0) == 1
    finally:
        stop_node(proc)
    assert reason in log.read_text()


def _margin_worker_pid(monitor_pid: int) -> int | None:
    """The μ worker: the monitor's child process running multiprocessing's spawn_main (not its
    resource tracker)."""
    import pathlib

    try:
        children = pathlib.Path(f"/proc/{monitor_pid}/task/{monitor_pid}/children").read_text().split()
    except OSError:
        return None
    for pid in map(int, children):
        cmdline = pathlib.Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
        if b"spawn_main" in cmdline and b"resource_tracker" not in cmdline:
            return pid
    return None


def test_killed_margin_worker_is_replaced_and_checks_go_on(tmp_path, recorded):
    """SIGKILL to the μ worker process in the middle of a check: that check counts as failed, the
    node keeps running, a new worker takes the next checks (n_h 60: a check takes seconds)."""
    import signal

    harness = MonitorHarness(domain_id=next(DOMAINS))
    log = tmp_path / "monitor.log"
    proc = start_node("gr_monitor", "gr_monitor_node", harness.env, "-p", "window_s:=3.0", "-p", "id_window_s:=3.0",
                      "-p", "margin_period_s:=2.0", "-p", "n_h:=60", log_path=log)
    s = recorded

    def publish(lo, hi):
        part = (s.time >= lo) & (s.time < hi)
        harness.publish(s.time[part], s.azimuth[part], s.omega[part], s.measured[part], 4)

    def stamps():
        return [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in harness.get("margin")]

    try:
        assert harness.wait_for_monitor(), log.read_text()
        publish(0.0, 6.0)

        def stability(key):
            status = harness.status("stability")
            return None if status is None else {kv.key: kv.value for kv in status.values}.get(key)
        assert wait_until(lambda: stability("margin_busy") == "True", 60.0), log.read_text()
        worker = _margin_worker_pid(proc.pid)
        assert worker is not None, "no μ worker process found"
        os.kill(worker, signal.SIGKILL)
        # the data go on faster than real time: a check due while the new worker starts is skipped
        # (never two at once), so feed the rest in two parts, each after a check came through
        publish(6.0, 10.0)
        assert wait_until(lambda: max(stamps(), default=-1.0) >= 6.0, 60.0), (stamps(), log.read_text())
        publish(10.0, 14.0)
        assert wait_until(lambda: max(stamps(), default=-1.0) >= 10.0, 60.0), (stamps(), log.read_text())
        assert proc.poll() is None
        assert int(stability("margin_failures")) >= 1 and "BrokenProcessPool" in stability("last_margin_error")
        replaced = _margin_worker_pid(proc.pid)
        assert replaced is not None and replaced != worker
        margins = [m for m in harness.get("margin") if m.header.stamp.sec >= 10]
        assert margins and all(m.floquet_confirmed and 0.07 < m.margin < 0.25 for m in margins)
    finally:
        code = stop_node(proc)
        harness.close()
    assert code == 0, log.read_text()


def test_hung_margin_check_is_abandoned_after_the_timeout(tmp_path, recorded):
    """A check that takes longer than margin_timeout_s (here n_h = 400, minutes per check, and a
    2 s timeout) is abandoned: its worker is stopped, the failure is reported, the node goes on."""
    harness = MonitorHarness(domain_id=next(DOMAINS))
    log = tmp_path / "monitor.log"
    proc = start_node("gr_monitor", "gr_monitor_node", harness.env, "-p", "window_s:=3.0", "-p", "id_window_s:=3.0",
                      "-p", "margin_period_s:=2.0", "-p", "n_h:=400", "-p", "margin_timeout_s:=2.0", log_path=log)
    s = recorded
    part = s.time < 4.0
    try:
        assert harness.wait_for_monitor(), log.read_text()
        harness.publish(s.time[part], s.azimuth[part], s.omega[part], s.measured[part], 4)

        def stability(key):
            status = harness.status("stability")
            return None if status is None else {kv.key: kv.value for kv in status.values}.get(key)
        assert wait_until(lambda: stability("margin_failures") not in (None, "0"), 30.0), log.read_text()
        assert "BrokenProcessPool" in stability("last_margin_error")
        assert "ran longer than margin_timeout_s = 2 s" in log.read_text()
        assert proc.poll() is None and not harness.get("margin")
    finally:
        code = stop_node(proc)
        harness.close()
    assert code == 0, log.read_text()
