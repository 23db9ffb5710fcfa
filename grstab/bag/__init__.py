"""rosbag2-layout MCAP bags: writing (:class:`BagWriter`), reading (:class:`BagReader`), recovery.

Pure Python (mcap, mcap-ros2-support, PyYAML); rclpy is not needed. See docs/bags.md.
"""
from .errors import BagError
from .metadata import TopicInfo
from .qos import QosProfile
from .reader import BagMessage, BagReader
from .recover import recover
from .schemas import MessageDefinition, message_definition
from .writer import BagWriter

__all__ = ["BagError", "BagMessage", "BagReader", "BagWriter", "MessageDefinition", "QosProfile", "TopicInfo",
           "message_definition", "recover"]
