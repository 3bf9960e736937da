"""Helpers for tests with real rclpy nodes over real DDS: own domain, localhost only, clean-up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import timeit
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The wall-clock limits of the tests were set on a machine where `python -m timeit "sum(range(1000))"`
# takes 12 us (2026-12-16); a slower machine (up to 5-7x, docs/reference.md section 9) gets them
# scaled by its measured factor, so that a test fails for what it checks, not for the machine's speed.
REFERENCE_LOOP_US = 12.0


def _reference_loop_us() -> float:
    timer = timeit.Timer("sum(range(1000))")
    loops, _ = timer.autorange()
    return min(timer.repeat(5, loops)) / loops * 1e6


SPEED_FACTOR = max(1.0, _reference_loop_us() / REFERENCE_LOOP_US)
_DOMAIN_BASE = 20 + (os.getpid() % 50) * 4  # distinct per pytest process, within 0..232


def ros_env(domain: int, **extra: str) -> dict[str, str]:
    """Environment for a ROS process of the tests: own domain, discovery on localhost only."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", MUJOCO_GL="egl", PYTHONUNBUFFERED="1"
    )
    env.pop("ROS_STATIC_PEERS", None)
    env.update(extra)
    return env


_counter = [0]


def new_domain() -> int:
    """A ROS_DOMAIN_ID not used by another test of this session."""
    _counter[0] += 1
    return _DOMAIN_BASE + (_counter[0] % 4)


def use_domain(domain: int) -> None:
    """Make this (test) process join ``domain`` before rclpy.init."""
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@contextmanager
def processes(commands: list[list[str]], env: dict[str, str], log_dir: Path) -> Iterator[list[subprocess.Popen]]:
    """Start commands (each its own process group), yield them, then end them by PID: SIGINT, then SIGKILL."""
    started: list[subprocess.Popen] = []
    try:
        for index, command in enumerate(commands):
            log = open(log_dir / f"proc{index}_{Path(command[0]).name}.log", "w")  # noqa: SIM115
            started.append(
                subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            )
        yield started
    finally:
        for proc in started:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for proc in started:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)


def node_command(executable: str, *ros_args: str) -> list[str]:
    """The installed console script of a node, with ROS arguments."""
    exe = Path(sys.executable).parent / executable
    return [str(exe), "--ros-args", *ros_args]


def wait_for(
    condition: Callable[[], bool], timeout: float, spin: Callable[[], None] | None = None, what: str = "condition"
) -> None:
    timeout *= SPEED_FACTOR
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if spin is not None:
            spin()
        if condition():
            return
        if spin is None:
            time.sleep(0.01)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Probe:
    """An rclpy node in the test process, on its own context and domain, recording topics."""

    def __init__(self, domain: int, name: str = "test_probe") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages: dict[str, list] = {}

    def record(self, msg_type, topic: str, qos=None, callback=None, keep: bool = True) -> list:
        """Subscribe; messages go to the returned list (if ``keep``) and to ``callback``."""
        from rcm_surgery.ros.interfaces import CYCLE_QOS

        store = self.messages.setdefault(topic, [])

        def on_message(msg):
            if keep:
                store.append(msg)
            if callback is not None:
                callback(msg)

        self.node.create_subscription(msg_type, topic, on_message, qos or CYCLE_QOS)
        return store

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str = "condition") -> None:
        wait_for(condition, timeout, spin=lambda: self.executor.spin_once(timeout_sec=0.01), what=what)

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0, attempts: int = 3):
        """Call a service and return the response. A service can look ready before its reply
        path is matched (the first request is then lost), so the request is repeated."""
        client = self.node.create_client(srv_type, name)
        try:
            self.spin_until(lambda: client.service_is_ready(), timeout, f"service {name}")
            for attempt in range(attempts):
                future = client.call_async(request or srv_type.Request())
                try:
                    self.spin_until(future.done, timeout / attempts, f"response of {name}")
                    return future.result()
                except AssertionError:
                    if attempt == attempts - 1:
                        raise
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
