"""gr_foxglove_bridge: serves the monitor's topics over the Foxglove WebSocket protocol.

For the pip-wheel install, where the C++ ``foxglove_bridge`` is not available: a thin rclpy
node around the ``foxglove-sdk`` WebSocket server, so that the Foxglove app (``Open connection``
→ ``Foxglove WebSocket`` → ``ws://127.0.0.1:8765``) shows the live monitor with the layout in
``dashboards/``.

Each served topic is one Foxglove channel named by the topic's fully resolved name (in the
node's namespace, remappings applied), with message encoding ``cdr`` and the ``ros2msg`` schema
rosbag2 and MCAP use (the ``.msg`` text with every dependency appended,
:func:`grstab.bag.message_definition`), so the app decodes the messages itself. Messages are
taken **raw** from DDS (the CDR bytes as published) and forwarded unchanged, stamped with the
node clock's time of receipt (sim time with ``use_sim_time:=true``).

Topics (``topics``): by default the monitor's outputs (:data:`grstab.outputs.MONITOR_OUTPUTS`: the
results, the diagnostics and their latched copy, the monitor's configuration); names are resolved in the node's namespace like any subscription
(``gr/stability/margin`` in ``/rotor1`` is ``/rotor1/gr/stability/margin``). A topic of the
suite's table (:data:`grstab.outputs.TOPICS`) is subscribed at start with the QoS its publisher
offers (latched topics transient_local, so the latest margin and blade health arrive even when
the bridge starts late); any other topic when a publisher of it appears, with its type from the
graph. For latched topics the bridge keeps the latest message and sends it again when a
Foxglove client subscribes, so a dashboard opened late shows them at once.

Rotor state (``rotor_state_decimation``): 0 (the default) leaves the 1 kHz measured motion out;
``k >= 1`` serves it too, every k-th sample (``k = 10``: 100 Hz for the hub/lag plots), through
a reliable keep_last subscription that never holds the simulator back.
"""
from __future__ import annotations

import dataclasses
import functools
import threading

import foxglove
from foxglove.websocket import ServerListener
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from grstab import outputs
from grstab.bag import BagError, message_definition
from grstab.pipeline import ParameterSpec
from grstab.ros import node_main, params
from grstab.ros.topics import message_class, rclpy_qos

DEFAULT_TOPICS = tuple(dict.fromkeys(outputs.TOPICS[key].name for key in outputs.MONITOR_OUTPUTS))
"""The monitor's outputs, named as the nodes use them (relative names resolve in the namespace)."""
ROTOR_STATE_DEPTH = 100
"""keep_last depth of the rotor-state subscription (a reliable keep_last reader never blocks the
keep_all simulator: a full history drops its oldest sample instead)."""

PARAMETERS = (
    ParameterSpec("address", "127.0.0.1", "-", "Address the WebSocket server listens on (0.0.0.0: every "
                  "interface); not empty", read_only=True),
    ParameterSpec("port", 8765, "-", "TCP port of the WebSocket server (0: any free port, logged at start)",
                  low=0, high=65535, read_only=True),
    ParameterSpec("topics", DEFAULT_TOPICS, "-", "Topics to serve, resolved in the node's namespace "
                  "(default: the monitor's outputs); topics not in the suite's table are served once a "
                  "publisher appears", read_only=True),
    ParameterSpec("rotor_state_decimation", 0, "-", "Also serve the rotor state, every k-th sample "
                  "(0: not served, unless topics names it: then every sample)", low=0, high=100000, read_only=True),
    ParameterSpec("discovery_period_s", 1.0, "s", "How often the graph is polled for publishers of topics "
                  "outside the table", low=0.05, high=60.0, read_only=True),
)


def foxglove_schema(type_name: str) -> foxglove.Schema:
    """The ros2msg schema of an installed type, as rosbag2 and MCAP store it."""
    definition = message_definition(type_name)
    return foxglove.Schema(name=definition.type_name, encoding="ros2msg", data=definition.text.encode("utf-8"))


class _Listener(ServerListener):
    """Sends a latched topic's latest message again when a client subscribes to its channel."""

    def __init__(self, bridge: "FoxgloveBridge"):
        self.bridge = bridge

    def on_subscribe(self, client, channel) -> None:
        self.bridge.on_client_subscribed(client.id, channel.id, channel.topic)

    def on_unsubscribe(self, client, channel) -> None:
        self.bridge.get_logger().info(f"Foxglove client {client.id} unsubscribed from {channel.topic}")


class FoxgloveBridge(Node):
    """The node (see the module docstring)."""

    NODE_NAME = "gr_foxglove_bridge"
    EXECUTABLE = "gr_foxglove_bridge"
    PARAMETERS = PARAMETERS
    SUMMARY = ("Serves the monitor's topics (and, decimated, the rotor state) to the Foxglove app over the "
               "Foxglove WebSocket protocol.")

    def __init__(self):
        super().__init__(self.NODE_NAME)
        p = params.declare(self, self.PARAMETERS)
        if not p["address"]:
            raise params.StartupError("address: must not be empty")
        self.server = None
        self._decimation = p["rotor_state_decimation"]
        wanted = list(dict.fromkeys(p["topics"]))
        rotor_state_name = self.resolve_topic_name(outputs.TOPICS[outputs.ROTOR_STATE].name)
        if self._decimation > 0:
            wanted.append(rotor_state_name)
        if not wanted:
            raise ValueError("topics: nothing to serve (give topics or rotor_state_decimation >= 1)")
        self._lock = threading.Lock()
        self._channels: dict[str, foxglove.Channel] = {}  # resolved topic -> channel
        self._by_channel_id: dict[int, str] = {}
        self._latest: dict[str, bytes] = {}  # latched topics: resolved topic -> latest message
        self._count: dict[str, int] = {}
        self._topic_subscriptions = []
        self._pending: dict[str, str] = {}  # resolved topic outside the table -> the name as given
        self._foxglove_context = foxglove.Context()
        table = {self.resolve_topic_name(topic.name): topic for topic in outputs.TOPICS.values()}
        for name in wanted:
            resolved = self.resolve_topic_name(name)
            if resolved in self._channels or resolved in self._pending:
                continue
            topic = table.get(resolved)
            if topic is None:
                self._pending[resolved] = name
                continue
            rotor_state = resolved == rotor_state_name
            offered = dataclasses.replace(topic.qos, history="keep_last", depth=ROTOR_STATE_DEPTH) \
                if rotor_state else topic.qos
            qos = rclpy_qos(offered)
            self._serve(resolved, topic.type_name, qos, latched=topic.qos.durability == "transient_local",
                        decimation=max(self._decimation, 1) if rotor_state else 1)
        try:
            self.server = foxglove.start_server(name=self.get_fully_qualified_name(), host=p["address"],
                                                port=p["port"], context=self._foxglove_context,
                                                server_listener=_Listener(self))
        except RuntimeError as exc:  # the SDK's error for an address it cannot listen on
            raise OSError(f"cannot serve on {p['address']}:{p['port']}: {exc}") from None
        self.get_logger().info(f"serving {', '.join(sorted(self._channels)) or 'nothing yet'} on "
                               f"ws://{p['address']}:{self.server.port}")
        if self._pending:
            self.get_logger().info(f"waiting for publishers of {', '.join(sorted(self._pending))}")
            self.create_timer(p["discovery_period_s"], self._discover)

    # --- topics -----------------------------------------------------------------------------

    def _serve(self, resolved: str, type_name: str, qos: QoSProfile, *, latched: bool, decimation: int = 1):
        """Advertise the channel of ``resolved`` and subscribe to the topic, raw."""
        cls = message_class(type_name)
        channel = foxglove.Channel(resolved, schema=foxglove_schema(type_name), message_encoding="cdr",
                                   context=self._foxglove_context)
        with self._lock:
            self._by_channel_id[channel.id()] = resolved
        self._channels[resolved] = channel
        self._count[resolved] = 0
        self._topic_subscriptions.append(self.create_subscription(
            cls, resolved, functools.partial(self._on_message, resolved, latched, decimation), qos, raw=True))

    def _discover(self):
        """Serve every pending topic (outside the table) that has a publisher now."""
        if not self._pending:
            return
        types = dict(self.get_topic_names_and_types())
        for resolved in list(self._pending):
            publishers = self.get_publishers_info_by_topic(resolved) if resolved in types else []
            if not publishers:
                continue
            if len(types[resolved]) != 1:
                self.get_logger().error(f"not serving {resolved}: it has more than one type "
                                        f"({', '.join(types[resolved])})")
                del self._pending[resolved]
                continue
            type_name = types[resolved][0]
            reliable = all(info.qos_profile.reliability == ReliabilityPolicy.RELIABLE for info in publishers)
            latched = all(info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for info in publishers)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            del self._pending[resolved]
            try:
                self._serve(resolved, type_name, qos, latched=latched)
            except (BagError, ImportError, AttributeError) as exc:
                self.get_logger().error(f"not serving {resolved}: its type {type_name} is not available ({exc})")
                continue
            self.get_logger().info(f"serving {resolved} ({type_name})")

    def _on_message(self, resolved: str, latched: bool, decimation: int, data: bytes):
        count = self._count[resolved]
        self._count[resolved] = count + 1
        if count % decimation:
            return
        channel = self._channels[resolved]
        if not latched:
            channel.log(data, log_time=self.get_clock().now().nanoseconds)
            return
        with self._lock:  # so that a resend to a new subscriber cannot overtake a newer message
            self._latest[resolved] = data
            channel.log(data, log_time=self.get_clock().now().nanoseconds)

    def on_client_subscribed(self, client_id: int, channel_id: int, topic: str):
        """A Foxglove client subscribed: log it, and resend a latched topic's latest message."""
        self.get_logger().info(f"Foxglove client {client_id} subscribed to {topic}")
        with self._lock:
            resolved = self._by_channel_id.get(channel_id)
            latest = self._latest.get(resolved) if resolved else None
            if latest is not None:
                self._channels[resolved].log(latest, log_time=self.get_clock().now().nanoseconds)

    def close(self, code: int) -> int:
        if self.server is not None:
            self.server.stop()
        return code


def main(args=None):
    return node_main.run(FoxgloveBridge, args)


if __name__ == "__main__":
    raise SystemExit(main())
