"""ROS 2 helpers shared by every node of the suite: the only part of ``grstab`` that imports rclpy.

The core (everything else in ``grstab``) never imports it, and neither does this package's
``__init__``: import the submodule you need.

- :mod:`grstab.ros.params`: ROS parameter descriptors from :class:`grstab.pipeline.ParameterSpec`
  tables, declaring a node's table with one-line errors, the ``--help`` text;
- :mod:`grstab.ros.topics`: publishers and subscriptions by the topic table
  (:data:`grstab.outputs.TOPICS`: name, type and QoS in one place);
- :mod:`grstab.ros.node_main`: the one ``main()`` of every node (``--help``, one-line start-up
  errors, clean SIGINT/SIGTERM).
- :mod:`grstab.ros.waiting`: what a node that waits (for subscribers, a first message, /clock)
  logs, every few seconds.
"""
