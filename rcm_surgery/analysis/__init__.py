"""Offline analysis of a recorded run (``rcm-analyze``): from the bag alone, without ROS or rclpy.

- ``load``: bag -> numpy time series (rosbags' AnyReader, only the needed topics)
- ``sources``: the experiment (intervals) and scene (true incision) of the run
- ``metrics``: per-interval Eq. 15-17, swivel overshoot and ranges
- ``paper``: the paper's Tables I-II and maxima
- ``figures``: Fig. 8-15 and the 3-D tool-tip path (PNG); ``report``: report.md, metrics.json
- ``pipeline``: :func:`analyze`; ``cli``: the console script
"""

from rcm_surgery.analysis.errors import AnalysisError
from rcm_surgery.analysis.pipeline import analyze, compute

__all__ = ["AnalysisError", "analyze", "compute"]
