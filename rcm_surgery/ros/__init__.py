"""ROS plumbing shared by the nodes: names and QoS (``interfaces``), parameters, message
converters and the per-cycle CDR codec, the process contract (``process``), cycle pairing.

Importing this package defaults ROS_AUTOMATIC_DISCOVERY_RANGE to LOCALHOST (DDS stays on
this host unless the caller set it) before any node initialises rclpy.
"""

import os

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
