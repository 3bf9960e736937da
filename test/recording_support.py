"""Shared pieces of the recording/replay tests: an rclpy context of the test's own, exact CDR bytes, bag reading."""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from ros_helpers import new_domain, use_domain

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@contextmanager
def ros_context() -> Iterator[tuple[Context, int]]:
    """An initialised rclpy context on a fresh domain (localhost discovery), shut down afterwards."""
    domain = new_domain()
    use_domain(domain)
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context, domain
    finally:
        rclpy.shutdown(context=context)


class Spinner:
    """An EventsExecutor on one test node, spun in slices by the test thread."""

    def __init__(self, node: Node, context: Context):
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(node)

    def spin(self, seconds: float = 0.05) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(0.001, end - time.monotonic()))


def cdr(msg: object, type_name: str) -> bytes:
    """Exact CDR bytes (rclpy's serialize_message may add padding that rosbags rejects, docs/reference.md section 8)."""
    return bytes(TYPESTORE.serialize_cdr(msg, type_name))


def read_bag(path: Path) -> tuple[dict[str, int], dict[str, str], dict[str, list[tuple[int, object, bytes]]]]:
    """With rosbags: per-topic counts and types, and every message (log time, decoded, raw bytes) per topic."""
    messages: dict[str, list[tuple[int, object, bytes]]] = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            decoded = reader.deserialize(raw, connection.msgtype)
            assert type(decoded).__name__.endswith(connection.msgtype.rsplit("/", 1)[-1])
            messages.setdefault(connection.topic, []).append((timestamp, decoded, bytes(raw)))
    return counts, types, messages


SHM = Path("/dev/shm")


def shm_segments() -> set[str]:
    """Names of Fast DDS participant segments in /dev/shm (port segments are shared and reused: not listed)."""
    if not SHM.is_dir():
        return set()
    return {p.name for p in SHM.glob("fastrtps_*") if not p.name.endswith("_el") and "port" not in p.name}


def remove_stale_segments(created_since: set[str]) -> list[str]:
    """Delete the participant segments created after ``created_since`` that no live process holds.

    A SIGKILLed participant cannot remove its segment; Fast DDS holds an flock on the
    segment's ``_el`` file while the participant lives, so a free lock means a dead owner.
    """
    removed = []
    for name in sorted(shm_segments() - created_since):
        lock = SHM / f"{name}_el"
        try:
            fd = os.open(lock, os.O_RDWR)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            continue  # alive
        finally:
            os.close(fd)
        for path in (SHM / name, lock):
            path.unlink(missing_ok=True)
        removed.append(name)
    return removed
