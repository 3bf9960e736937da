"""Vision and calibration (paper Sec. 4.2, Fig. 7), ROS-free: rendering, ArUco board detection,
board-to-base calibration by touched points, task paths from the board pose, feedback overlay."""
