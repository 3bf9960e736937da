"""metadata.yaml of a rosbag2 bag directory, as rosbag2 Jazzy writes it (format version 9).

``ros2 bag`` (yaml-cpp) requires every key of its version: for 9 these are version,
storage_identifier, duration, starting_time, message_count, topics_with_message_count (name,
type, serialization_format, offered_qos_profiles as a list, type_description_hash),
compression_format, compression_mode, relative_file_paths, files, custom_data, ros_distro.
MCAP chunk compression is internal to the storage file, so compression_format/mode stay ""
(rosbag2 does the same; rosbags would otherwise try to decompress whole files).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rcm_surgery.recording.errors import BagError
from rcm_surgery.recording.qos import normalize_qos, parse_qos

METADATA_FILE = "metadata.yaml"
VERSION = 9
STORAGE = "mcap"


@dataclass
class TopicRecord:
    """One recorded topic: what metadata.yaml lists for it."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0


@dataclass(frozen=True)
class FileStats:
    """One storage file: relative path, message count and log-time range (ns)."""

    path: str
    message_count: int
    start_ns: int
    end_ns: int


def ros_distro() -> str:
    return os.environ.get("ROS_DISTRO", "jazzy")


def bag_information(topics: Sequence[TopicRecord], files: Sequence[FileStats]) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (key order as rosbag2 writes it)."""
    counted = [f for f in files if f.message_count]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.end_ns for f in counted), default=0)
    return {
        "version": VERSION,
        "storage_identifier": STORAGE,
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [normalize_qos(p) for p in t.offered_qos_profiles],
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns if f.message_count else 0},
                "duration": {"nanoseconds": f.end_ns - f.start_ns if f.message_count else 0},
                "message_count": f.message_count,
            }
            for f in files
        ],
        "custom_data": None,
        "ros_distro": ros_distro(),
    }


def dump_information(information: dict[str, Any]) -> str:
    """YAML text of the information mapping alone (the MCAP "rosbag2" metadata record holds this)."""
    return yaml.safe_dump(information, sort_keys=False, default_flow_style=False)


def write_metadata(bag_dir: str | os.PathLike, information: dict[str, Any]) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (a reader never sees half a file)."""
    path = Path(bag_dir) / METADATA_FILE
    temporary = path.with_name(f".{METADATA_FILE}.tmp")
    text = yaml.safe_dump({"rosbag2_bagfile_information": information}, sort_keys=False, default_flow_style=False)
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)
    return path


def read_metadata(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """The information mapping of ``bag_dir/metadata.yaml``."""
    path = Path(bag_dir) / METADATA_FILE
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        information = data["rosbag2_bagfile_information"]
    except FileNotFoundError as exc:
        raise BagError(f"{path} does not exist") from exc
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path} is not a rosbag2 metadata file: {exc}") from exc
    if not isinstance(information, dict) or int(information.get("version", 0)) > VERSION:
        raise BagError(f"{path}: unsupported metadata version {information.get('version')!r}")
    return information


def topics_of(information: dict[str, Any]) -> list[TopicRecord]:
    """The TopicRecords listed in an information mapping."""
    records = []
    for entry in information.get("topics_with_message_count", []):
        meta = entry["topic_metadata"]
        records.append(
            TopicRecord(
                name=meta["name"],
                type=meta["type"],
                offered_qos_profiles=parse_qos(meta.get("offered_qos_profiles")),
                type_description_hash=meta.get("type_description_hash", ""),
                serialization_format=meta.get("serialization_format", "cdr"),
                message_count=int(entry.get("message_count", 0)),
            )
        )
    return records
