"""gr_recorder_node: records topics into a rosbag2-layout MCAP bag, like ``ros2 bag record``.

A thin ROS 2 adapter around :class:`grstab.bag.BagWriter` (layout, schemas, QoS metadata, splitting,
flushing and recovery all live in the ``grstab`` core; see docs/bags.md). The bag is
``<output_dir>/<bag_name>`` and is never overwritten: the node refuses to start when it exists.

Topics: every name in ``topics`` is resolved in the node's namespace (the default, the suite's
topics from :data:`grstab.outputs.RECORDED_TOPICS`, are relative: a recorder in ``/rotor1``
records ``/rotor1/gr/rotor_state`` ...; ``/diagnostics`` and any absolute name stay as they are;
remapping applies) and subscribed as soon as a publisher of it shows up in the graph (polled every
``discovery_period_s`` on the steady clock, also with ``use_sim_time``), so topics that appear later
are recorded too; topics still without a publisher are logged after 5 s, and then every 30 s while
any is missing (:mod:`grstab.ros.waiting`). The bag holds the fully qualified names. Messages are
taken **raw** (the CDR bytes as received, exactly what rosbag2 stores) and logged at the node
clock's time of receipt (sim time with ``use_sim_time:=true``); the publisher's source timestamp is
kept as the publish time.

QoS: the subscription is matched to the publishers' offers the way rosbag2 adapts its request:
**reliable** when every publisher offers reliable (else best effort), **transient_local** when every
publisher offers it (so latched messages such as ``/gr/sim/truth`` are recorded even when they were
published before the recorder started; else volatile), keep_all when ``queue_depth`` is 0 (the
default: nothing is dropped; a keep_all publisher such as ``/gr/rotor_state`` is slowed down
rather than losing samples when the recorder falls behind), else keep_last ``queue_depth``. The offered
profiles themselves are stored in the bag.

Crash safety: a chunk is written out once its oldest message is ``flush_interval_s`` old (checked
on every message and every 0.1 s), so a SIGKILL loses at most ``flush_interval_s`` + 0.1 s of
messages; ``python -m grstab.bag recover BAG`` makes the rest readable. SIGINT and SIGTERM first
take every message the subscriptions still hold (a recorder behind a fast stream has seconds of
them queued: :func:`grstab.ros.node_main.spin_until_stopped`; a second signal skips this), then
finalise the bag (summary, metadata.yaml) and exit with code 0. A disk or permission error stops the
recording with the error logged and exit code 1 (everything flushed before it is recoverable).
"""
from __future__ import annotations

import dataclasses
import datetime
import functools
import pathlib

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from grstab import outputs
from grstab.bag import BagError, BagWriter, QosProfile, message_definition
from grstab.bag.writer import COMPRESSION, DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL_S
from grstab.pipeline import ParameterSpec
from grstab.ros import node_main, params
from grstab.ros.topics import message_class
from grstab.ros.waiting import WAIT_LOG_PERIOD_S, WaitLog

DEFAULT_TOPICS = tuple(outputs.TOPICS[key].name for key in outputs.RECORDED_TOPICS)
FLUSH_CHECK_PERIOD_S = 0.1
"""How often the open chunk's age is checked when no message arrives (adds to the crash loss bound)."""

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("output_dir", ".", "-", "Directory in which the bag directory is created.", read_only=True),
    ParameterSpec("bag_name", "", "-", "Name of the bag directory (and prefix of its .mcap files); empty = "
                  "grstab_<date>-<time>. An existing bag is never overwritten.", read_only=True),
    ParameterSpec("topics", DEFAULT_TOPICS, "-", "Topics to record, resolved in the node's namespace (relative "
                  "names follow it, absolute ones do not); each is subscribed when a publisher of it appears.",
                  read_only=True),
    ParameterSpec("compression", "zstd", "-", "Chunk compression.", choices=tuple(COMPRESSION), read_only=True),
    ParameterSpec("chunk_size_bytes", DEFAULT_CHUNK_SIZE, "-", "Uncompressed bytes per MCAP chunk.", 1024, 2**30,
                  read_only=True),
    ParameterSpec("flush_interval_s", DEFAULT_FLUSH_INTERVAL_S, "-", "A chunk is written out once its oldest "
                  f"message is this old (s): the data lost to a SIGKILL is at most this + {FLUSH_CHECK_PERIOD_S:g} s.",
                  0.01, 3600.0),
    ParameterSpec("max_file_size_bytes", 0, "-", "Start a new .mcap file when the current one reaches this size in "
                  "bytes (0 = never).", 0, 2**62, read_only=True),
    ParameterSpec("max_file_duration_s", 0.0, "-", "Start a new .mcap file when the current one spans this much "
                  "log time in s (0 = never).", 0.0, 1e7, read_only=True),
    ParameterSpec("queue_depth", 0, "-", "keep_last depth of the recording subscriptions (messages); 0 = keep_all "
                  "(lossless).", 0, 100000, read_only=True),
    ParameterSpec("discovery_period_s", 0.5, "-", "How often the graph is polled for publishers of topics not yet "
                  "recorded (s).", 0.01, 60.0, read_only=True),
)
"""Every parameter of the node (its descriptors, the docs' table, --help and the launch checks)."""


def offered_profile(qos: QoSProfile) -> QosProfile:
    """An rclpy QoS profile (as the graph reports a publisher's offer) in the bag's representation."""
    return QosProfile(history=qos.history.name.lower(), depth=qos.depth, reliability=qos.reliability.name.lower(),
                      durability=qos.durability.name.lower(), deadline_ns=qos.deadline.nanoseconds,
                      lifespan_ns=qos.lifespan.nanoseconds, liveliness=qos.liveliness.name.lower(),
                      liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
                      avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def request_profile(offered: list[QosProfile], depth: int) -> QoSProfile:
    """The subscription QoS that connects to every offer (rosbag2's adapt_request_to_offers)."""
    reliable = all(p.reliability == "reliable" for p in offered)
    latched = all(p.durability == "transient_local" for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_ALL if depth == 0 else HistoryPolicy.KEEP_LAST, depth=max(depth, 1),
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class RecorderNode(Node):
    """Records the configured topics into one bag (see the module docstring)."""

    NODE_NAME = "gr_recorder"
    EXECUTABLE = "gr_recorder_node"
    PARAMETERS = PARAMETERS
    SUMMARY = "Records topics into an MCAP bag (rosbag2 layout), like ros2 bag record."
    DRAIN_ON_STOP = True  # what was delivered before the stop is recorded (node_main.spin_until_stopped)

    def __init__(self):
        super().__init__(self.NODE_NAME)
        params.declare(self, self.PARAMETERS)
        p = self._value
        name = p("bag_name") or datetime.datetime.now().strftime("grstab_%Y_%m_%d-%H_%M_%S")
        if pathlib.PurePath(name).name != name:
            raise ValueError(f"bag_name: must be a plain directory name, got {name!r}")
        if not p("topics"):
            raise ValueError("topics: must name at least one topic")
        # fully qualified, as the graph reports them (namespace and remapping applied)
        self.wanted = list(dict.fromkeys(self.resolve_topic_name(t) for t in p("topics")))
        self.writer = BagWriter(pathlib.Path(p("output_dir")) / name, compression=p("compression"),
                                chunk_size=p("chunk_size_bytes"), flush_interval_s=p("flush_interval_s"),
                                max_file_size=p("max_file_size_bytes"), max_file_duration_s=p("max_file_duration_s"))
        self._queue_depth = p("queue_depth")
        self.messages_received = 0
        self._recording: dict[str, object] = {}
        self._skipped: set[str] = set()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # discovery on the steady clock: with use_sim_time a ROS-time timer would not fire before
        # /clock, which a simulator waiting for this recorder's subscription never publishes
        self._publisher_wait = WaitLog(self.get_logger(), grace_s=WAIT_LOG_PERIOD_S, period_s=6 * WAIT_LOG_PERIOD_S)
        self.create_timer(p("discovery_period_s"), self._discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(FLUSH_CHECK_PERIOD_S, self._flush_if_due)
        self.get_logger().info(f"recording {', '.join(self.wanted)} into {self.writer.path}")
        self._discover()

    # --- parameters -------------------------------------------------------------------------

    def _value(self, name):
        return self.get_parameter(name).value

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Only flush_interval_s may change while recording (its range is checked by the descriptor)."""
        for param in params:
            if param.name == "flush_interval_s":
                self.writer.flush_interval_ns = int(param.value * 1e9)
        return SetParametersResult(successful=True)

    # --- recording --------------------------------------------------------------------------

    def _discover(self):
        """Subscribe to every wanted topic that has publishers now."""
        types = dict(self.get_topic_names_and_types())
        for topic in self.wanted:
            if topic in self._recording or topic in self._skipped or topic not in types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: their QoS says nothing about what will be offered
            if len(types[topic]) != 1:
                self._skip(topic, f"it has more than one type ({', '.join(types[topic])})")
                continue
            self._subscribe(topic, types[topic][0], publishers)
        missing = tuple(t for t in self.wanted if t not in self._recording and t not in self._skipped)
        if missing:
            self._publisher_wait.waiting(missing, lambda: f"no publisher yet of {', '.join(missing)} (recording "
                                                          f"{len(self._recording)} of {len(self.wanted)} topics)")
        else:
            self._publisher_wait.done(f"recording every topic ({len(self._recording)})")

    def _subscribe(self, topic, type_name, publishers):
        try:
            cls = message_class(type_name)
            definition = message_definition(type_name)
        except (BagError, ImportError, AttributeError) as exc:
            self._skip(topic, f"its type {type_name} is not available ({exc})")
            return
        offered_hash = str(publishers[0].topic_type_hash)
        if offered_hash.startswith("RIHS01_") and offered_hash != definition.type_hash:
            self.get_logger().warning(f"{topic}: the publisher's type hash {offered_hash} differs from the installed "
                                      f"{type_name} ({definition.type_hash}); recording the publisher's")
            definition = dataclasses.replace(definition, type_hash=offered_hash)
        offered = [offered_profile(info.qos_profile) for info in publishers]
        self.writer.add_topic(topic, type_name, offered_qos_profiles=offered, definition=definition)
        qos = request_profile(offered, self._queue_depth)
        self._recording[topic] = self.create_subscription(
            cls, topic, functools.partial(self._on_message, topic), qos, raw=True)
        self.get_logger().info(f"recording {topic} ({type_name}, {qos.reliability.name.lower()}, "
                               f"{qos.durability.name.lower()})")

    def _skip(self, topic, reason):
        self._skipped.add(topic)
        self.get_logger().error(f"not recording {topic}: {reason}")

    def _on_message(self, topic, data, info):
        self.messages_received += 1
        self.writer.write(topic, data, self.get_clock().now().nanoseconds, info.get("source_timestamp"))

    def _flush_if_due(self):
        self.writer.flush_if_due(self.get_clock().now().nanoseconds)

    def finish(self) -> str:
        """Finalise the bag; returns what it holds, to be logged."""
        self.writer.close()
        counts = ", ".join(f"{t.name} {t.message_count}" for t in self.writer.topics.values()) or "no topics"
        return f"bag {self.writer.path} finished: {counts}"

    def close(self, code: int) -> int:
        """Finalise the bag and log what it holds (not with the node's logger: after SIGINT/SIGTERM
        the context is shut down and rosout is gone); a failure to finalise makes the exit code 1."""
        logger = rclpy.logging.get_logger(self.NODE_NAME)
        try:
            summary = self.finish()
        except (ValueError, OSError) as exc:
            summary, code = str(exc), 1
        (logger.info if code == 0 else logger.error)(summary)
        return code


def main(args=None):
    return node_main.run(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
