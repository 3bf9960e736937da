"""Recording and replay core, ROS-free: rosbag2 bag directories (metadata.yaml + one MCAP file).

- ``msgdefs``: message definitions (``ros2msg`` with dependencies, as rosbag2 stores them)
- ``qos``: offered QoS profiles in rosbag2's metadata format, and the QoS to request/offer
- ``metadata``: metadata.yaml (rosbag2 version 9)
- ``writer``: :class:`BagWriter`, the chunked MCAP writer behind the recorder node
- ``reader``: :class:`BagReader` (replay, analysis) and :func:`scan_mcap` (robust, for truncated files)
- ``repair``: ``rcm-bag-repair``: finish a killed recording and rebuild its metadata.yaml
- ``topics``, ``throttle``, ``playback``: topic selection, rate throttling, replay timing
"""

from rcm_surgery.recording.errors import BagError
from rcm_surgery.recording.metadata import TopicRecord, read_metadata, write_metadata
from rcm_surgery.recording.reader import BagMessage, BagReader, ScanResult, scan_mcap
from rcm_surgery.recording.repair import RepairReport, repair_bag
from rcm_surgery.recording.writer import BagWriter

__all__ = [
    "BagError",
    "BagMessage",
    "BagReader",
    "BagWriter",
    "RepairReport",
    "ScanResult",
    "TopicRecord",
    "read_metadata",
    "repair_bag",
    "scan_mcap",
    "write_metadata",
]
