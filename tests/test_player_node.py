"""gr_player_node over real DDS: a bag written by BagWriter is played to a listener in this process
with its original timing (rate factor), /clock, topic selection, looping, and clean exits."""
import signal

import pytest
from gr_stability_msgs.msg import LyapunovSpectrum, RotorState, SimTruth
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from bag_samples import LATCHED_QOS, LCE, ROTOR_STATE, SIM_TRUTH, START_NS, encoder, lce, rotor_state, sim_truth
from grstab.bag import BagWriter, QosProfile
from ros_helpers import DdsPeer, isolated_ros_env, start_node, stop_node, wait_until

pytestmark = pytest.mark.dds

N_STATES = 100
PERIOD_NS = 10_000_000  # the bag spans 0.99 s of log time


class Listener(DdsPeer):
    """Raw subscriptions to what the player publishes, with their arrival times."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "gr_player_test_listener")
        self.received = {"/gr/rotor_state": [], "/gr/sim/truth": [], "/gr/stability/lce": [], "/clock": []}
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, cls, qos in (("/gr/rotor_state", RotorState, reliable), ("/gr/stability/lce", LyapunovSpectrum, reliable),
                                ("/gr/sim/truth", SimTruth, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)),
                                ("/clock", Clock, QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))):
            self.node.create_subscription(cls, topic, self.keeper(self.received[topic], stamped=True), qos, raw=True)
        self.start()

    def get(self, topic):
        return self.snapshot(self.received[topic])


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("player") / "play"
    reliable = (QosProfile(history="unknown", depth=0),)
    with BagWriter(path) as writer:
        writer.add_topic("/gr/rotor_state", ROTOR_STATE, offered_qos_profiles=reliable)
        writer.add_topic("/gr/sim/truth", SIM_TRUTH, offered_qos_profiles=(LATCHED_QOS,))
        writer.add_topic("/gr/stability/lce", LCE, offered_qos_profiles=reliable)
        writer.write("/gr/sim/truth", encoder(SIM_TRUTH)(sim_truth(0)), START_NS)
        for i in range(N_STATES):
            writer.write("/gr/rotor_state", encoder(ROTOR_STATE)(rotor_state(i)), START_NS + i * PERIOD_NS)
            if i % 10 == 0:
                writer.write("/gr/stability/lce", encoder(LCE)(lce(i)), START_NS + i * PERIOD_NS)
    return path


def player(listener, tmp_path, bag, *params):
    args = ["-p", f"bag:={bag}"]
    for p in params:
        args += ["-p", p]
    log = tmp_path / "player.log"
    return start_node("gr_monitor", "gr_player_node", listener.env, *args, log_path=log), log


def test_plays_selected_topics_with_timing_and_clock(bag, tmp_path):
    listener = Listener(40)
    try:
        proc, log = player(listener, tmp_path, bag, "topics:=[/gr/rotor_state,/gr/sim/truth]", "rate:=2.0",
                           "publish_clock:=true", "wait_for_subscribers:=1")
        assert proc.wait(60) == 0, log.read_text()
        assert wait_until(lambda: len(listener.get("/gr/rotor_state")) == N_STATES, 10.0)
        states, truths = listener.get("/gr/rotor_state"), listener.get("/gr/sim/truth")
        clocks = listener.get("/clock")
        assert listener.get("/gr/stability/lce") == []  # not selected
    finally:
        stop_node(proc)
        listener.close()
    encode = encoder(ROTOR_STATE)
    assert [data for _, data in states] == [encode(rotor_state(i)) for i in range(N_STATES)]  # the recorded bytes
    assert [data for _, data in truths] == [encoder(SIM_TRUTH)(sim_truth(0))]
    # playback cannot run ahead of the recorded timing / rate (a lower bound: slowness never fails it)
    span_s = (N_STATES - 1) * PERIOD_NS / 1e9 / 2.0
    assert states[-1][0] - states[0][0] >= 0.8 * span_s
    clock_ns = [_clock_ns(data) for _, data in clocks]
    log_times = {START_NS + i * PERIOD_NS for i in range(N_STATES)}
    assert clock_ns and set(clock_ns) <= log_times and clock_ns == sorted(clock_ns)
    assert "Traceback" not in log.read_text()


def _clock_ns(data: bytes) -> int:
    clock = deserialize_message(data, Clock).clock
    return clock.sec * 1_000_000_000 + clock.nanosec


@pytest.mark.parametrize("sig, domain", [(signal.SIGINT, 41), (signal.SIGTERM, 42)])
def test_loops_until_stopped(bag, tmp_path, sig, domain):
    listener = Listener(domain)
    try:
        proc, log = player(listener, tmp_path, bag, "topics:=[/gr/stability/lce]", "rate:=10.0", "loop:=true",
                           "wait_for_subscribers:=1")
        assert wait_until(lambda: len(listener.get("/gr/stability/lce")) >= 25, 30.0), log.read_text()
        proc.send_signal(sig)
        assert proc.wait(20) == 0
    finally:
        stop_node(proc)
        listener.close()
    assert "Traceback" not in log.read_text()


def test_unreadable_bag_is_one_error_line(tmp_path):
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 50)
    env = isolated_ros_env(43)
    log = tmp_path / "player.log"
    proc = start_node("gr_monitor", "gr_player_node", env, "-p", f"bag:={tmp_path / 'junk.mcap'}", log_path=log)
    assert proc.wait(30) == 1
    text = log.read_text()
    assert "Traceback" not in text and text.count("[ERROR]") == 1 and "not a complete MCAP file" in text
