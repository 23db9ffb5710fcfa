"""ROS 2 nodes of grstab."""
