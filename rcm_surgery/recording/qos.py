"""Offered QoS profiles in rosbag2's metadata format (version 9), and the QoS to record and replay with.

A profile is a dict ``{history, depth, reliability, durability, deadline, lifespan, liveliness,
liveliness_lease_duration, avoid_ros_namespace_conventions}`` with lower-case policy names and
``{sec, nsec}`` durations, exactly as rosbag2 Jazzy writes it into metadata.yaml and, as a YAML
string, into the MCAP channel's ``offered_qos_profiles``. The two copies must be identical:
rosbags matches a metadata.yaml topic to its MCAP channel by them (a mismatch reads 0 messages).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml

# Integer codes of metadata versions <= 8 (rmw enums).
_LEGACY = {
    "history": ["system_default", "keep_last", "keep_all", "unknown"],
    "reliability": ["system_default", "reliable", "best_effort", "unknown", "best_available"],
    "durability": ["system_default", "transient_local", "volatile", "unknown", "best_available"],
    "liveliness": ["system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available"],
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
INFINITE_NS = 9223372036854775807  # RMW_DURATION_INFINITE as rmw reports it for discovered endpoints


def duration_dict(nanoseconds: int) -> dict[str, int]:
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def qos_to_dict(profile: Any) -> dict[str, Any]:
    """rosbag2's record of an offered profile (an rclpy QoSProfile, duck-typed: no ROS import here)."""
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": duration_dict(profile.deadline.nanoseconds),
        "lifespan": duration_dict(profile.lifespan.nanoseconds),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": duration_dict(profile.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def normalize_qos(profile: Mapping[str, Any]) -> dict[str, Any]:
    """A profile with policy names (accepts the integer codes of older bags) and every key present."""
    out: dict[str, Any] = {}
    for key, names in _LEGACY.items():
        value = profile.get(key, "unknown")
        if isinstance(value, int):
            value = names[value] if 0 <= value < len(names) else "unknown"
        out[key] = str(value).lower()
    out["depth"] = int(profile.get("depth", 0))
    for key in _DURATIONS:
        value = profile.get(key) or {"sec": 0, "nsec": 0}
        out[key] = {"sec": int(value.get("sec", 0)), "nsec": int(value.get("nsec", 0))}
    out["avoid_ros_namespace_conventions"] = bool(profile.get("avoid_ros_namespace_conventions", False))
    order = ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness"]
    order += ["liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    return {key: out[key] for key in order}


def dump_qos(profiles: Iterable[Mapping[str, Any]]) -> str:
    """The MCAP channel metadata value: the profiles as a YAML block sequence (like YAML::Dump)."""
    items = [dict(p) for p in profiles]
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False) if items else ""


def parse_qos(text: str | list | None) -> list[dict[str, Any]]:
    """Profiles from a channel's YAML string or a metadata.yaml list."""
    if not text:
        return []
    items = yaml.safe_load(text) if isinstance(text, str) else text
    if not isinstance(items, list):
        return []
    return [normalize_qos(item) for item in items if isinstance(item, Mapping)]


@dataclass(frozen=True)
class QosChoice:
    """The policies that decide compatibility (and, for replay, the history depth)."""

    reliability: str  # "reliable" | "best_effort"
    durability: str  # "transient_local" | "volatile"
    depth: int = 10


def request_for_offers(offers: Iterable[Mapping[str, Any]], depth: int) -> QosChoice:
    """What the recorder requests so that it matches every publisher (rosbag2's adapt_request_to_offers).

    Reliable only if every publisher is reliable; transient local (to receive latched samples)
    only if every publisher is transient local.
    """
    offers = list(offers)
    reliable = bool(offers) and all(o.get("reliability") == "reliable" for o in offers)
    latched = bool(offers) and all(o.get("durability") == "transient_local" for o in offers)
    return QosChoice("reliable" if reliable else "best_effort", "transient_local" if latched else "volatile", depth)


def offer_for_replay(offers: Iterable[Mapping[str, Any]], min_depth: int = 10) -> QosChoice:
    """What replay offers: reliable unless every recorded publisher was best effort; transient local if any was.

    A reliable, transient-local writer matches every reader, so a mix of recorded offers
    degrades to the most compatible one; latched topics keep their semantics for late joiners.
    """
    offers = [normalize_qos(o) for o in offers]
    best_effort = bool(offers) and all(o["reliability"] == "best_effort" for o in offers)
    latched = any(o["durability"] == "transient_local" for o in offers)
    depth = max([min_depth, *(o["depth"] for o in offers)])
    return QosChoice("best_effort" if best_effort else "reliable", "transient_local" if latched else "volatile", depth)
