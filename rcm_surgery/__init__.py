"""rcm_surgery: collaborative RA-MIS control of a 7-DoF arm (Sandoval et al.) in ROS 2 + MuJoCo."""

__version__ = "0.1.0"
