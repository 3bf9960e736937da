"""Shared node plumbing: process entry point, QoS, stamps, parameter declaration and validation."""

from __future__ import annotations

import array
import math
import signal
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.duration import Duration
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

# Every cycle's data: reliable so that lockstep never loses a cycle.
CYCLE_QOS = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
# Latched data (/trocar, /surgical_task/path, /lwr/mode): late joiners get the last value.
LATCHED_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# Event streams (/experiment/events): transient local with history, so a late recorder gets them all.
EVENTS_QOS = QoSProfile(
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
BASE_FRAME = "lwr_base_link"


def stamp_ns(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_stamp(ns: int) -> Time:
    """builtin_interfaces/Time of nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# -- parameters -------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParameterSpec:
    """A declared parameter: default, description, optional range and validator.

    ``check`` receives the new value and the node's other current values (name -> value)
    and returns a reason string to reject, or None.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    check: Callable[[Any, dict[str, Any]], str | None] | None = None
    read_only: bool = False
    length: int | None = None  # required number of values of an array parameter


def as_values(value: Any) -> list:
    """A parameter value as a list (rclpy hands arrays over as array.array, lists or tuples)."""
    return list(value) if isinstance(value, (list, tuple, array.array)) else [value]


def validate_value(spec: ParameterSpec, value: Any, current: dict[str, Any]) -> str | None:
    """Why ``value`` is not acceptable for ``spec``, or None."""
    values = as_values(value)
    if not all(not isinstance(v, float) or math.isfinite(v) for v in values):
        return f"{spec.name}: NaN or inf is not allowed"
    if spec.length is not None and len(values) != spec.length:
        return f"{spec.name}: expected {spec.length} values, got {len(values)}"
    for v in values:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if spec.low is not None and v < spec.low:
                return f"{spec.name}: {v} is below the minimum {spec.low}"
            if spec.high is not None and v > spec.high:
                return f"{spec.name}: {v} is above the maximum {spec.high}"
    if spec.check is not None:
        return spec.check(value, current)
    return None


class ValidatedParameters:
    """Declares ``specs`` on ``node`` and validates every later change atomically.

    A rejected set-parameters request returns the reason and changes nothing; accepted
    values are handed to ``on_change`` (applied by the node on its next cycle).
    """

    def __init__(self, node: Node, specs: Sequence[ParameterSpec], on_change: Callable[[dict[str, Any]], None]):
        self.node = node
        self.specs = {spec.name: spec for spec in specs}
        self.on_change = on_change
        for spec in specs:
            descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
            if spec.low is not None and spec.high is not None and isinstance(spec.default, float):
                descriptor.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=spec.high)]
            node.declare_parameter(spec.name, spec.default, descriptor)
        self.values = {name: self._initial_value(name) for name in self.specs}
        for name, value in self.values.items():
            reason = validate_value(self.specs[name], value, self.values)
            if reason is not None:
                raise ValueError(f"invalid parameter {reason}")
        node.add_on_set_parameters_callback(self._on_set)

    def _initial_value(self, name: str) -> Any:
        """The declared value; an empty-list override (``-p x:=[]``), which rclpy leaves unset, is []."""
        try:
            return self.node.get_parameter(name).value
        except ParameterUninitializedException:
            default = self.specs[name].default
            if not isinstance(default, list):
                raise
            kind = {str: Parameter.Type.STRING_ARRAY, int: Parameter.Type.INTEGER_ARRAY}.get(
                type(default[0]) if default else float, Parameter.Type.DOUBLE_ARRAY
            )
            self.node.set_parameters([Parameter(name, kind, [])])
            return []

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        proposed = dict(self.values)
        for parameter in parameters:
            if parameter.name == "use_sim_time" or parameter.name not in self.specs:
                continue
            value = parameter.value
            proposed[parameter.name] = list(value) if isinstance(value, array.array) else value
        for parameter in parameters:
            spec = self.specs.get(parameter.name)
            if spec is None:
                continue
            reason = validate_value(spec, parameter.value, proposed)
            if reason is not None:
                self.node.get_logger().warning(f"rejected parameter change: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        changed = {k: v for k, v in proposed.items() if self.values.get(k) != v}
        self.values = proposed
        if changed:
            self.on_change(changed)
        return SetParametersResult(successful=True)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]


# -- processes --------------------------------------------------------------------------------
def publish_delivered(node: Node, publisher, msg, timeout_s: float = 1.0) -> bool:
    """Publish ``msg`` and block until every matched (reliable) subscriber has acknowledged it.

    A lockstep barrier for asynchronous inputs (mode changes, task paths): once acknowledged,
    the message is queued at each subscriber before the next state is published, so it takes
    effect at the same cycle in every run. False (and a warning) after ``timeout_s`` wall s.
    For history depth 1 (latched topics) only: Fast DDS acknowledges a deeper history on its
    next periodic heartbeat (up to 3 s, measured).
    """
    publisher.publish(msg)
    delivered = publisher.wait_for_all_acked(Duration(nanoseconds=round(timeout_s * 1e9)))
    if not delivered:
        node.get_logger().warning(f"{publisher.topic_name}: not acknowledged by every subscriber in {timeout_s} s")
    return delivered


def request_stop(node: Node) -> None:
    """Ask spin_nodes to end the process (it gives every node a ``stop_event``)."""
    stop = getattr(node, "stop_event", None)
    if stop is not None:
        stop.set()


def make_executor(kind: str = "events") -> rclpy.executors.Executor:
    """EventsExecutor (default: p99 round trip < 1 ms at 1 kHz, REFERENCE.md section 8) or single-threaded."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == "single":
        return rclpy.executors.SingleThreadedExecutor()
    raise ValueError(f"unknown executor {kind!r}: use 'events' or 'single'")


def spin_nodes(
    factories: Sequence[Callable[[], Node]], args: Sequence[str] | None = None, executor: str = "events"
) -> int:
    """Run nodes in this process on one executor until SIGINT/SIGTERM or until a node asks to stop.

    rclpy's own signal handling is replaced: the EventsExecutor does not return on
    shutdown by itself, so the loop spins in slices and checks a stop flag.
    """
    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Node] = []
    status = 0
    try:
        nodes = [factory() for factory in factories]
        spinner = make_executor(executor)
        for node in nodes:
            node.stop_event = stop  # nodes may end the process (e.g. the operator at the end of a run)
            spinner.add_node(node)
        while not stop.is_set():
            spinner.spin_once(timeout_sec=0.1)
        status = max((getattr(node, "exit_code", 0) for node in nodes), default=0)
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if rclpy.ok():
            rclpy.shutdown()
    return status
