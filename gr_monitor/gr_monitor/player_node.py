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
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import NameValidationException, ParameterException, ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from grstab.bag import BagReader, QosProfile
from grstab.bag.errors import BagError

from .recorder_node import message_class

TICK_S = 0.001
ACK_TIMEOUT_S = 5.0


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

    def __init__(self):
        super().__init__("gr_player")
        self._declare_parameters()
        p = self._value
        if not p("bag"):
            raise ValueError("bag: the path of the bag to play is required (-p bag:=PATH)")
        self.reader = BagReader(p("bag"))
        self.rate = p("rate")
        self.loop = p("loop")
        try:
            selected = p("topics") or list(self.reader.topics)
        except ParameterUninitializedException:
            selected = list(self.reader.topics)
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
        self.clock_pub = self.create_publisher(
            Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)) if p("publish_clock") else None
        self._wait_for_subscribers = p("wait_for_subscribers")
        self.finished = Future()
        self.published = 0
        self._start_playback()
        self.create_timer(TICK_S, self._tick)
        self.get_logger().info(f"playing {', '.join(self.topics)} from {self.reader.path} at {self.rate:g} x"
                               + (" with /clock" if self.clock_pub else "") + (", looping" if self.loop else ""))

    def _declare_parameters(self):
        def declare(name, default, description, *, low=None, high=None):
            """``default`` may be a Parameter.Type: declared with that type and no value."""
            descriptor = ParameterDescriptor(description=description + " Read-only (set at start).", read_only=True)
            if isinstance(default, int) and not isinstance(default, bool):
                descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
            elif isinstance(default, float):
                descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
            self.declare_parameter(name, default, descriptor)

        declare("bag", "", "Path of the bag to play: a bag directory or one .mcap file.")
        declare("rate", 1.0, "Playback speed as a multiple of the recorded timing (dimensionless).", low=0.01,
                high=1000.0)
        declare("topics", Parameter.Type.STRING_ARRAY, "Topics to play; unset = every topic of the bag.")
        declare("publish_clock", False, "Publish /clock with each message's log time before the message.")
        declare("loop", False, "Start over at the end instead of exiting.")
        declare("queue_depth", 1000, "keep_last depth of the playback publishers (messages).", low=1, high=100000)
        declare("wait_for_subscribers", 0, "Publish nothing until every played topic has this many subscribers.",
                low=0, high=1000)

    def _value(self, name):
        return self.get_parameter(name).value

    def _start_playback(self):
        self._messages = self.reader.messages(self.topics, decode=False)
        self._next = next(self._messages, None)
        self._bag_start_ns = self._next.log_time_ns if self._next else 0
        self._wall_start = time.monotonic()

    def _ready(self) -> bool:
        if self._wait_for_subscribers and any(pub.get_subscription_count() < self._wait_for_subscribers
                                              for pub in self.publishers_by_topic.values()):
            return False
        if self._wait_for_subscribers:
            self._wait_for_subscribers = 0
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


def main(args=None):
    rclpy.init(args=args)
    logger = rclpy.logging.get_logger("gr_player")
    node = None
    code = 0
    try:
        node = PlayerNode()
        rclpy.spin_until_future_complete(node, node.finished)
        if node.finished.done():
            node.wait_for_acks()
            logger.info(f"played {node.published} messages")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError, ParameterException, NameValidationException) as exc:
        # bad parameters, a bag that cannot be read (BagError), a topic name ROS does not accept
        logger.error(str(exc))
        code = 1
    finally:
        if node is not None:
            node.reader.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    raise SystemExit(main())
