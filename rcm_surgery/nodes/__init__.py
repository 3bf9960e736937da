"""rclpy nodes: one module per executable, thin adapters of the core, sim and vision layers.

A node module imports no other node module; what nodes share lives in ``rcm_surgery.ros``
(whose import defaults ROS_AUTOMATIC_DISCOVERY_RANGE to LOCALHOST).
"""

import rcm_surgery.ros  # noqa: F401  (DDS discovery on this host unless the caller chose otherwise)
