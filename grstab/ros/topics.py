"""Publishers and subscriptions by the suite's topic table (:data:`grstab.outputs.TOPICS`), services
by its service table (:data:`grstab.outputs.SERVICES`).

Every node creates its topics here, by the table's key (``outputs.ROTOR_STATE``, ...): the name it
uses (relative, so resolved in the node's namespace and remappable; ``/diagnostics`` and
``/clock`` absolute as ROS defines them), the message type and the QoS come from the one table.
"""
from __future__ import annotations

import importlib

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import outputs
from ..bag.schemas import split_type_name


def rclpy_qos(profile) -> QoSProfile:
    """The rclpy QoSProfile of a :class:`grstab.bag.QosProfile` (history, depth, reliability, durability)."""
    return QoSProfile(history=HistoryPolicy[profile.history.upper()], depth=max(int(profile.depth), 1),
                      reliability=ReliabilityPolicy[profile.reliability.upper()],
                      durability=DurabilityPolicy[profile.durability.upper()])


def message_class(type_name: str):
    """The generated Python class of ``pkg/msg/Type``."""
    package, namespace, name = split_type_name(type_name)
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def publisher(node, key: str, **kwargs):
    """``node.create_publisher`` for the table's topic ``key`` (its name, type and offered QoS)."""
    topic = outputs.TOPICS[key]
    return node.create_publisher(message_class(topic.type_name), topic.name, rclpy_qos(topic.qos), **kwargs)


def subscription(node, key: str, callback, **kwargs):
    """``node.create_subscription`` for the table's topic ``key``, requesting the QoS its publisher offers."""
    topic = outputs.TOPICS[key]
    return node.create_subscription(message_class(topic.type_name), topic.name, callback, rclpy_qos(topic.qos),
                                    **kwargs)


def service(node, key: str, callback, **kwargs):
    """``node.create_service`` for the suite's service ``key`` (:data:`grstab.outputs.SERVICES`: its
    name, ``~/...`` under the node's name, and type)."""
    entry = outputs.SERVICES[key]
    return node.create_service(message_class(entry.type_name), entry.name, callback, **kwargs)
