"""gr_player_node: publishes a bag's topics with their original timing, like ``ros2 bag play``.

A thin ROS 2 adapter around :class:`grstab.bag.BagReader`: the recorded CDR bytes are published as
they are (no decoding), so the live monitor can run on recorded data. Timing: message ``k`` goes out
``(t_k - t_0) / rate`` seconds of wall time after the first (``t``: log time in the bag), checked by
a 1 ms timer; with ``publish_clock`` each message is preceded by a ``/clock`` message carrying its
log time (run the consumers with ``use_sim_time:=true``). ``topics`` selects what is played (empty:
everything). At the end the node waits (up to 5 s) until reliable subscribers have acknowledged
everything and exits with code 0, or starts over with ``loop``. SIGINT/SIGTERM exit with code 0.

QoS: each topic is offered the way rosbag2 plays it back: with the reliability and durability the
original publishers offered when they all offered the same (else reliable, volatile), keep_last
``queue_depth``. ``/clock`` is best effort, keep_last 1 (what ROS time sources subscribe with).

``wait_for_subscribers``: publish nothing until every played topic has that many subscribers
(so a monitor or test started alongside gets the first message).
"""
from __future__ import annotations

import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from grstab import outputs
from grstab.bag import BagReader, QosProfile
from grstab.bag.errors import BagError
from grstab.pipeline import ParameterSpec
from grstab.ros import node_main, params, topics
from grstab.ros.topics import message_class
from grstab.ros.waiting import SubscriberWait

TICK_S = 0.001
ACK_TIMEOUT_S = 5.0

PARAMETERS: tuple[ParameterSpec, ...] = tuple(ParameterSpec(name, default, "-", text, low, high, read_only=True)
                                              for name, default, text, low, high in (
    ("bag", "", "Path of the bag to play: a bag directory or one .mcap file.", None, None),
    ("rate", 1.0, "Playback speed as a multiple of the recorded timing (dimensionless).", 0.01, 1000.0),
    ("topics", Parameter.Type.STRING_ARRAY, "Topics to play, as recorded (fully qualified); unset = every topic "
     "of the bag. They are published under the recorded names, like ros2 bag play (remap to move one: "
     "-r /gr/rotor_state:=/rotor1/gr/rotor_state).", None, None),
    ("publish_clock", False, "Publish /clock with each message's log time before the message.", None, None),
    ("loop", False, "Start over at the end instead of exiting.", None, None),
    ("queue_depth", 1000, "keep_last depth of the playback publishers (messages).", 1, 100000),
    ("wait_for_subscribers", 0, "Publish nothing until every played topic has this many subscribers.", 0, 1000),
))
"""Every parameter of the node (its descriptors, the docs' table, --help and the launch checks)."""


def playback_profile(offered: tuple[QosProfile, ...], depth: int) -> QoSProfile:
    """The offered reliability and durability when all recorded offers agree (rosbag2's
    adapt_offer_to_recorded_offers), else reliable and volatile; keep_last ``depth``."""
    policies = {(p.reliability, p.durability) for p in offered}
    reliability, durability = policies.pop() if len(policies) == 1 else ("reliable", "volatile")
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT if reliability == "best_effort"
                      else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durability == "transient_local"
                      else DurabilityPolicy.VOLATILE)


class PlayerNode(Node):
    """Plays one bag (see the module docstring)."""

    NODE_NAME = "gr_player"
    EXECUTABLE = "gr_player_node"
    PARAMETERS = PARAMETERS
    SUMMARY = "Plays a bag's topics with their recorded timing, like ros2 bag play."

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self.reader = None
        declared = params.declare(self, self.PARAMETERS)
        p = self._value
        if not p("bag"):
            raise ValueError("bag: the path of the bag to play is required (-p bag:=PATH)")
        try:
            self.reader = BagReader(p("bag"))
        except BagError as exc:  # one line naming the parameter; the reader's message says what the path is
            raise BagError(f"bag: {exc}") from None
        self.rate = p("rate")
        self.loop = p("loop")
        selected = declared["topics"] or list(self.reader.topics)  # None: unset
        self.topics = list(dict.fromkeys(selected))
        missing = [t for t in self.topics if t not in self.reader.topics]
        if missing:
            raise BagError(f"topics: {', '.join(missing)} not in {self.reader.path} "
                           f"(it has {', '.join(self.reader.topics)})")
        self.publishers_by_topic = {}
        for name in self.topics:
            info = self.reader.topics[name]
            try:
                cls = message_class(info.type)
            except (ImportError, AttributeError) as exc:
                raise BagError(f"cannot play {name}: its type {info.type} is not installed ({exc})") from None
            self.publishers_by_topic[name] = self.create_publisher(
                cls, name, playback_profile(info.offered_qos_profiles, p("queue_depth")))
        self.clock_pub = topics.publisher(self, outputs.CLOCK) if p("publish_clock") else None
        want = p("wait_for_subscribers")
        self._subscriber_wait = SubscriberWait(self, self.publishers_by_topic.values(), want) if want else None
        self.finished = Future()
        self.published = 0
        self._start_playback()
        self.create_timer(TICK_S, self._tick)
        self.get_logger().info(f"playing {', '.join(self.topics)} from {self.reader.path} at {self.rate:g} x"
                               + (" with /clock" if self.clock_pub else "") + (", looping" if self.loop else ""))

    def _value(self, name):
        return self.get_parameter(name).value

    def _start_playback(self):
        self._messages = self.reader.messages(self.topics, decode=False)
        self._next = next(self._messages, None)
        self._bag_start_ns = self._next.log_time_ns if self._next else 0
        self._wall_start = time.monotonic()

    def _ready(self) -> bool:
        if self._subscriber_wait is not None:
            if not self._subscriber_wait.ready():  # logs what it waits for, every few seconds
                return False
            self._subscriber_wait = None
            self._wall_start = time.monotonic()
        return True

    def _tick(self):
        if self.finished.done() or not self._ready():
            return
        elapsed_ns = (time.monotonic() - self._wall_start) * 1e9 * self.rate
        while self._next is not None and self._next.log_time_ns - self._bag_start_ns <= elapsed_ns:
            message = self._next
            if self.clock_pub is not None:
                self.clock_pub.publish(Clock(clock=Time(sec=message.log_time_ns // 1_000_000_000,
                                                        nanosec=message.log_time_ns % 1_000_000_000)))
            self.publishers_by_topic[message.topic].publish(message.data)
            self.published += 1
            self._next = next(self._messages, None)
        if self._next is None:
            if self.loop:
                self._start_playback()
            else:
                self.finished.set_result(True)

    def wait_for_acks(self):
        for pub in self.publishers_by_topic.values():
            pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))

    def on_finished(self):
        self.wait_for_acks()
        rclpy.logging.get_logger(self.NODE_NAME).info(f"played {self.published} messages")

    def close(self, code: int) -> int:
        if self.reader is not None:
            self.reader.close()
        return code


def main(args=None):
    return node_main.run(PlayerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
