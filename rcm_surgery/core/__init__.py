"""ROS-free core: robot model, the paper's equations, the feasible swivel range and metrics.

Nothing in this package imports rclpy; it depends on numpy and pinocchio only.
Each equation of the paper lives in exactly one function whose docstring names it
(grep "Eq. 11").
"""
