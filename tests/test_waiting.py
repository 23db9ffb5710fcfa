"""Waiting is never silent (grstab.ros.waiting), over real DDS: the simulator started with
``wait_for_subscribers:=2`` and one subscriber logs what it waits for and what it has, naming the
subscriber, publishes nothing meanwhile, and starts once a second one subscribes."""
import time

import pytest

from grstab import outputs
from grstab.ros import topics
from grstab.ros.waiting import WaitLog
from ros_helpers import DdsPeer, start_node, stop_node, wait_until

pytestmark = pytest.mark.dds

DOMAIN_ID = 92  # this file's (ros_helpers.py: demo/end-to-end area)
PEER = "waiting_test_subscriber"


def test_the_simulator_says_what_it_waits_for(tmp_path):
    peer = DdsPeer(DOMAIN_ID, PEER)
    states = []
    topics.subscription(peer.node, outputs.ROTOR_STATE, peer.keeper(states))
    peer.start()
    log = tmp_path / "sim.log"
    sim = start_node("gr_sim", "gr_sim_node", peer.env, "-p", "wait_for_subscribers:=2", log_path=log)
    try:
        waiting = (f"waiting for 2 subscribers of /gr/rotor_state, have 1 (/{PEER}); start the missing ones "
                   "or set wait_for_subscribers:=1")
        assert wait_until(lambda: waiting in log.read_text(), 30.0), log.read_text()
        assert peer.snapshot(states) == []  # nothing published while waiting
        topics.subscription(peer.node, outputs.ROTOR_STATE, peer.keeper(states))  # the second subscriber
        assert wait_until(lambda: "2 subscribers of /gr/rotor_state: starting after" in log.read_text(), 20.0), \
            log.read_text()
        assert wait_until(lambda: len(peer.snapshot(states)) > 0, 10.0)
    finally:
        assert stop_node(sim) == 0, log.read_text()
        peer.close()


class Lines:
    def __init__(self):
        self.lines = []

    def info(self, line):
        self.lines.append(line)


def test_wait_log_repeats_on_change_and_period_and_says_when_done():
    logger = Lines()
    wait = WaitLog(logger, grace_s=0.0, period_s=0.2)
    wait.waiting(0, lambda: "have 0")
    wait.waiting(0, lambda: "have 0")      # unchanged, within the period: not repeated
    wait.waiting(1, lambda: "have 1")      # changed: logged at once
    time.sleep(0.25)
    wait.waiting(1, lambda: "have 1")      # the period passed: repeated
    wait.done("starting")
    assert logger.lines[:3] == ["have 0 (0 s so far)", "have 1 (0 s so far)", "have 1 (0 s so far)"]
    assert logger.lines[3].startswith("starting after ") and logger.lines[3].endswith(" s of waiting")
    assert len(logger.lines) == 4


def test_wait_log_is_silent_within_its_grace_and_after_a_wait_that_was_not_logged():
    logger = Lines()
    wait = WaitLog(logger, grace_s=60.0)
    wait.waiting(0, lambda: "have 0")
    wait.done("starting")
    assert logger.lines == []
