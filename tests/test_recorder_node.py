"""gr_recorder_node over real DDS: a publisher process -> recorder -> bag, read back by rosbags and the
TypeScript stack; SIGINT/SIGTERM finalise; SIGKILL then recover loses at most the documented amount;
an existing bag is never overwritten."""
import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from bag_samples import rosbags_read, ts_verify
from gr_monitor.recorder_node import FLUSH_CHECK_PERIOD_S
from grstab.bag import BagReader, recover
from grstab.bag.writer import DEFAULT_FLUSH_INTERVAL_S
from ros_helpers import isolated_ros_env, start_node, stop_node, wait_until

pytestmark = pytest.mark.dds

DOCUMENTED_LOSS_S = DEFAULT_FLUSH_INTERVAL_S + FLUSH_CHECK_PERIOD_S  # docs/bags.md: worst case at defaults
SCHEDULING_ALLOWANCE_S = 0.25  # executor and DDS latency on a loaded 2-core machine, not part of the bound

PUBLISHER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from gr_stability_msgs.msg import LyapunovSpectrum, RotorState, SimTruth

    status_path, n_states, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    forever = mode == "forever"
    def status(**kw):
        with open(status_path + ".tmp", "w") as f:
            json.dump(kw, f)
        import os; os.replace(status_path + ".tmp", status_path)

    rclpy.init()
    node = rclpy.create_node("bag_test_publisher")
    truth = node.create_publisher(SimTruth, "/gr/sim/truth",
                                  QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    truth.publish(SimTruth(preset="latched before the recorder started"))
    # keep_all, as gr_sim_node's /gr/rotor_state: a slow subscriber slows the publisher, nothing is overwritten
    lossless = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1)
    def publish(pub, msg):  # a full keep_all reader makes the write time out: retry, as gr_sim_node does
        while True:
            try:
                return pub.publish(msg)
            except RuntimeError:  # rclpy's RCLError
                time.sleep(0.001)
    states = node.create_publisher(RotorState, "/gr/rotor_state", lossless)
    diags = node.create_publisher(DiagnosticArray, "/diagnostics", lossless)
    status(phase="waiting")
    deadline = time.monotonic() + 30
    while (states.get_subscription_count() < 1 or diags.get_subscription_count() < 1) and time.monotonic() < deadline:
        time.sleep(0.02)
    status(phase="subscribed")
    counts = {"/gr/sim/truth": 1, "/gr/rotor_state": 0, "/diagnostics": 0, "/gr/stability/lce": 0}
    i = 0
    while forever or i < n_states:
        msg = RotorState()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.lag_angle = [float(i), 0.5, -0.5, 1.0]
        msg.omega = 30.0
        publish(states, msg)
        counts["/gr/rotor_state"] += 1
        if i % 10 == 0:
            publish(diags, DiagnosticArray(status=[DiagnosticStatus(name="test", message=str(i), level=b"\\x01")]))
            counts["/diagnostics"] += 1
        i += 1
        if forever and i % 50 == 0:
            status(phase="publishing", counts=counts)
        if mode != "burst":  # a burst outruns the recorder: it has a backlog when it is stopped
            time.sleep(0.01)
    lce = node.create_publisher(LyapunovSpectrum, "/gr/stability/lce", QoSProfile(depth=100))  # appears late
    deadline = time.monotonic() + 30
    while lce.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    for k in range(20):
        lce.publish(LyapunovSpectrum(exponents=[-0.1 * k, -1.0], regime="stable", sample_count=k))
        counts["/gr/stability/lce"] += 1
        time.sleep(0.01)
    deadline = time.monotonic() + 120  # every message acknowledged: in the recorder's hands or its DDS queue
    for pub in (truth, states, diags, lce):
        while not pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1)) and time.monotonic() < deadline:
            pass
    status(phase="done", counts=counts)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown()
""")


def start_publisher(env, tmp_path, n_states, mode="once"):
    """The publisher process: ``n_states`` RotorState messages 10 ms apart ("once"), as fast as it can
    ("burst"), or until killed ("forever")."""
    status = tmp_path / "publisher.json"
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(status), str(n_states), mode],
                            env=env, stdout=subprocess.DEVNULL,
                            stderr=open(tmp_path / "publisher.log", "wb"))
    return proc, status


def read_status(path):
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, ValueError):
        return {}


def start_recorder(env, tmp_path, *params):
    log = tmp_path / "recorder.log"
    args = ["-p", f"output_dir:={tmp_path}", "-p", "bag_name:=rec"]
    for p in params:
        args += ["-p", p]
    return start_node("gr_monitor", "gr_recorder_node", env, *args, log_path=log), log


@pytest.mark.parametrize("sig, domain", [(signal.SIGINT, 30), (signal.SIGTERM, 31)])
def test_records_every_message_and_finalises_on_signal(tmp_path, sig, domain):
    env = isolated_ros_env(domain)
    publisher, status = start_publisher(env, tmp_path, n_states=200)
    recorder, log = start_recorder(env, tmp_path, "discovery_period_s:=0.2", "max_file_duration_s:=1.0")
    try:
        assert wait_until(lambda: read_status(status).get("phase") == "done", 60.0), log.read_text()
        published = read_status(status)["counts"]
        recorder.send_signal(sig)
        assert recorder.wait(30) == 0
    finally:
        stop_node(recorder)
        stop_node(publisher)
    text = log.read_text()
    assert "Traceback" not in text and "finished" in text, text
    bag = tmp_path / "rec"
    seen = rosbags_read(bag)
    assert {t: v["count"] for t, v in seen.items()} == published
    assert [m.lag_angle[0] for m in seen["/gr/rotor_state"]["messages"]] == list(range(published["/gr/rotor_state"]))
    assert seen["/gr/sim/truth"]["messages"][0].preset == "latched before the recorder started"
    assert [q.durability.name for q in seen["/gr/sim/truth"]["qos"]] == ["TRANSIENT_LOCAL"]
    assert [q.reliability.name for q in seen["/gr/rotor_state"]["qos"]] == ["RELIABLE"]
    assert [m.sample_count for m in seen["/gr/stability/lce"]["messages"]] == list(range(20))
    assert len(list(bag.glob("rec_*.mcap"))) >= 2  # split by duration
    report = ts_verify(bag)
    assert {t: v["count"] for t, v in report["topics"].items()} == published


def test_a_stop_while_behind_records_everything_already_delivered(tmp_path):
    """SIGINT right after a burst that every subscription has acknowledged (the messages are in the
    recorder's DDS queues, not yet taken): the recorder takes them all before it finalises."""
    env = isolated_ros_env(35)
    publisher, status = start_publisher(env, tmp_path, n_states=20000, mode="burst")
    recorder, log = start_recorder(env, tmp_path, "discovery_period_s:=0.2")
    try:
        assert wait_until(lambda: read_status(status).get("phase") == "done", 120.0), log.read_text()
        published = read_status(status)["counts"]
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(60) == 0
    finally:
        stop_node(recorder)
        stop_node(publisher)
    assert "Traceback" not in log.read_text(), log.read_text()
    seen = rosbags_read(tmp_path / "rec")
    assert {t: v["count"] for t, v in seen.items()} == published
    assert [m.lag_angle[0] for m in seen["/gr/rotor_state"]["messages"]] == list(range(published["/gr/rotor_state"]))


@pytest.mark.parametrize("phase, domain", [(0.0, 32), (0.65, 34)])
def test_sigkill_then_recover_loses_at_most_the_documented_time(tmp_path, phase, domain):
    """Killed at two phases of the flush cycle, three cycles in (the second just before a flush is
    due: the worst case); ``phase`` is the fraction of DEFAULT_FLUSH_INTERVAL_S waited after that."""
    env = isolated_ros_env(domain)
    publisher, status = start_publisher(env, tmp_path, n_states=0, mode="forever")
    recorder, log = start_recorder(env, tmp_path, "discovery_period_s:=0.2")  # flushing at its defaults
    three_cycles = round(3 * DEFAULT_FLUSH_INTERVAL_S / 0.01)  # messages, 10 ms apart
    try:
        assert wait_until(lambda: read_status(status).get("counts", {}).get("/gr/rotor_state", 0) >= three_cycles,
                          60.0), log.read_text()
        time.sleep(phase * DEFAULT_FLUSH_INTERVAL_S)
        recorder.send_signal(signal.SIGKILL)
        killed_ns = time.time_ns()
        assert recorder.wait(10) == -signal.SIGKILL
    finally:
        stop_node(recorder)
        stop_node(publisher)
    bag = tmp_path / "rec"
    assert not (bag / "metadata.yaml").exists()
    recover(bag)
    with BagReader(bag) as reader:
        states = list(reader.messages("/gr/rotor_state"))
    assert [m.message.lag_angle[0] for m in states] == list(range(len(states)))  # a gap-free prefix
    loss_s = (killed_ns - states[-1].log_time_ns) / 1e9
    print(f"SIGKILL at defaults lost the last {loss_s:.3f} s (documented worst case {DOCUMENTED_LOSS_S:.2f} s)")
    assert 0 < loss_s <= DOCUMENTED_LOSS_S + SCHEDULING_ALLOWANCE_S
    assert rosbags_read(bag)["/gr/rotor_state"]["count"] == len(states)


def test_refuses_to_overwrite_an_existing_bag(tmp_path):
    env = isolated_ros_env(33)
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "rec_0.mcap").write_bytes(b"earlier recording")
    recorder, log = start_recorder(env, tmp_path)
    assert recorder.wait(30) == 1
    assert "refusing to overwrite" in log.read_text() and "Traceback" not in log.read_text()
    assert [p.name for p in (tmp_path / "rec").iterdir()] == ["rec_0.mcap"]
    assert (tmp_path / "rec" / "rec_0.mcap").read_bytes() == b"earlier recording"
