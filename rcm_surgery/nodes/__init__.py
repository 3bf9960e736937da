"""rclpy nodes: thin shells mapping parameters, topics and services onto the core.

Importing this package defaults ROS_AUTOMATIC_DISCOVERY_RANGE to LOCALHOST (DDS stays on
this host unless the caller set it) before any node initialises rclpy.
"""

import os

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
