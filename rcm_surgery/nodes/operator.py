"""operator: the simulated medical operator and experiment sequencer (paper Sec. 3 and 5).

Driven by an experiment file (parameter ``experiment``): hand-guides the tool tip to the
incision in manual mode (a wrench on ``tool_tip``), registers the trocar, switches to
operative, then runs the timeline (task paths, targets, pushes on the elbow, parameter
changes) and ends the run. It publishes /operator/wrench every cycle, stamped with the
state it answers (a lockstep input of the driver), and /experiment/events.

Reproducibility: an action due at cycle k waits until every controller has answered
state k, completes (service responses, mode change seen), and only then is wrench k
published, so the driver cannot step past it; changes thus apply from cycle k + 1.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import numpy as np
import pinocchio as pin
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel import swivel_state
from rcm_surgery.core.task_paths import task_path
from rcm_surgery.nodes.common import (
    BASE_FRAME,
    CYCLE_QOS,
    EVENTS_QOS,
    LATCHED_QOS,
    ParameterSpec,
    ValidatedParameters,
    ns_stamp,
    publish_delivered,
    request_stop,
    spin_nodes,
    stamp_ns,
)
from rcm_surgery.nodes.messages import joint_arrays, path_message
from rcm_surgery.sim.experiment import Action, GuidingHand, load_experiment, push_profile
from rcm_surgery.sim.scene import load_scene

GATED_STREAMS = {
    "/lwr/desired_pose": PoseStamped,
    "/lwr/command/task_torque": JointState,
    "/lwr/command/nullspace_torque": JointState,
}

PARAMETERS = (
    ParameterSpec(
        "experiment", "experiment2_short", "experiment file: config/experiments/<name>.yaml or a path", read_only=True
    ),
    ParameterSpec("service_timeout", 10.0, "wall s to wait for a service before failing the run", low=0.1, high=600.0),
)


class OperatorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("operator", **kwargs)
        self.params = ValidatedParameters(self, PARAMETERS, lambda changed: None)
        self.experiment = load_experiment(self.params["experiment"])
        self.scene = load_scene()
        self.model = RobotModel()
        self.joint_names = list(self.model.joint_names)
        self.exit_code = 0
        self.phase = "waiting"  # waiting, guiding, operative, done
        self.settled_since: float | None = None
        self.operative_start: float | None = None
        self.timeline = deque(self.experiment.actions)
        self.push: tuple[float, Action] | None = None
        self.mode = ""
        self.blocked: dict[str, Any] | None = None
        self.hand: GuidingHand | None = None
        self._last_time: float | None = None
        self.stream_stamps: dict[str, int | None] = dict.fromkeys(GATED_STREAMS)
        self.wrench = WrenchStamped()
        self.pub_wrench = self.create_publisher(WrenchStamped, "/operator/wrench", CYCLE_QOS)
        self.pub_path = self.create_publisher(Path, "/surgical_task/path", LATCHED_QOS)
        self.pub_target = self.create_publisher(PointStamped, "/surgical_task/target", CYCLE_QOS)
        self.pub_events = self.create_publisher(DiagnosticArray, "/experiment/events", EVENTS_QOS)
        self.clients_ = {
            "register": self.create_client(Trigger, "/trajectory_generator/register_trocar"),
            "operative": self.create_client(Trigger, "/lwr/switch_to_operative"),
        }
        # Clients for every node the timeline configures, created now: discovering a service
        # inside a gated action would stall the lockstep driver past lockstep_timeout.
        self.parameter_clients = {
            node: self.create_client(SetParameters, f"/{node}/set_parameters") for node in self._configured_nodes()
        }
        for topic, msg_type in GATED_STREAMS.items():
            self.create_subscription(msg_type, topic, lambda m, t=topic: self._on_output(t, m), CYCLE_QOS)
        self.create_subscription(String, "/lwr/mode", self._on_mode, LATCHED_QOS)
        self.create_subscription(JointState, "/lwr/joint_states", self._on_state, CYCLE_QOS)
        # A service response that never comes must end the run, not hang it (wall clock).
        self.create_timer(1.0, self._check_pending, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"experiment {self.experiment.name}: {self.experiment.description}")

    def _configured_nodes(self) -> list[str]:
        nodes = {a.args["node"] for a in self.experiment.actions if a.kind == "set_parameter"}
        if self.experiment.task_source == "vision" and any(a.kind == "task" for a in self.experiment.actions):
            nodes.add("vision")
        return sorted(nodes)

    # -- bookkeeping ----------------------------------------------------------------------
    def _on_output(self, topic: str, msg) -> None:
        self.stream_stamps[topic] = stamp_ns(msg.header.stamp)
        self._progress()

    def _on_mode(self, msg: String) -> None:
        self.mode = msg.data
        if self.phase == "operative" and msg.data == "hold":
            self._fail("the robot entered hold mode during the experiment")
        self._progress()

    def _event(self, stamp_ns_: int, message: str, **values: Any) -> None:
        array = DiagnosticArray()
        array.header.stamp = ns_stamp(stamp_ns_)
        status = DiagnosticStatus(name="experiment", message=message, hardware_id=self.experiment.name)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array.status.append(status)
        self.pub_events.publish(array)
        self.get_logger().info(f"t = {stamp_ns_ * 1e-9:.3f} s: {message} {values or ''}")

    def _check_pending(self) -> None:
        blocked = self.blocked
        future = blocked.get("future") if blocked is not None else None
        if (
            future is not None
            and not future.done()
            and time.monotonic() - blocked["since"] > self.params["service_timeout"]
        ):
            self._fail(f"no response to '{blocked['what']}' within {self.params['service_timeout']} s")

    def _fail(self, reason: str) -> None:
        if self.phase == "done":
            return
        self.get_logger().error(f"experiment failed: {reason}")
        self.exit_code = 1
        self._finish()

    def _finish(self) -> None:
        self.phase = "done"
        # The events (the last is "end") must reach every subscriber before this process and its
        # shared-memory segments go; a reliable writer with history is acknowledged on its next
        # heartbeat (Fast DDS: every 3 s).
        if not self.pub_events.wait_for_all_acked(Duration(seconds=5.0)):
            self.get_logger().warning("/experiment/events: not acknowledged by every subscriber in 5 s")
        request_stop(self)

    # -- the cycle --------------------------------------------------------------------------
    def _on_state(self, msg: JointState) -> None:
        if self.phase == "done" or self.blocked is not None:
            return
        try:
            q, dq = joint_arrays(msg, self.joint_names)
        except ValueError as exc:
            self.get_logger().error(f"state ignored: {exc}", throttle_duration_sec=1.0)
            return
        stamp = stamp_ns(msg.header.stamp)
        t = stamp * 1e-9
        state = self.model.compute(q, dq, dynamics=False)
        actions: list[tuple[str, Any]] = []
        body, force = "tool_tip", np.zeros(3)
        hand = self.experiment.hand
        period, self._last_time = (t - self._last_time if self._last_time is not None else 0.0), t
        if self.phase == "waiting" and t >= hand.start:
            self.phase = "guiding"
            self.hand = GuidingHand(hand, period or 0.002)
            self._event(stamp, "hand-guiding to the incision")
        if self.phase == "guiding":
            if t > hand.start + hand.timeout:
                self._fail(f"the tool tip did not reach the incision within {hand.timeout} s of hand-guiding")
                return
            tip_velocity = state.tip_twist[:3]
            force = self.hand.force(state.tip_position, tip_velocity, self.scene.incision)
            close = np.linalg.norm(self.scene.incision - state.tip_position) < hand.tolerance
            slow = np.linalg.norm(tip_velocity) < 1e-3
            self.settled_since = (self.settled_since or t) if close and slow else None
            if self.settled_since is not None and t - self.settled_since >= hand.settle_time:
                actions = [("register", None), ("operative", None)]
        elif self.phase == "operative":
            elapsed = t - self.operative_start
            while self.timeline and self.timeline[0].at <= elapsed + 1e-9:
                actions.append(("action", self.timeline.popleft()))
            body, force = self._push_force(state, elapsed)
        rotation = self._frame_rotation(body, q)
        self.wrench.header.stamp, self.wrench.header.frame_id = msg.header.stamp, body
        f = rotation.T @ force
        self.wrench.wrench.force.x, self.wrench.wrench.force.y, self.wrench.wrench.force.z = f.tolist()
        if not actions:
            self.pub_wrench.publish(self.wrench)
            return
        self.blocked = {"stamp": stamp, "actions": deque(actions), "future": None, "await_mode": None}
        self._progress()

    def _frame_rotation(self, body: str, q: np.ndarray) -> np.ndarray:
        frame = self.model.model.getFrameId(body)
        pin.framesForwardKinematics(self.model.model, self.model.data, q)
        return self.model.data.oMf[frame].rotation

    def _push_force(self, state, elapsed: float) -> tuple[str, np.ndarray]:
        if self.push is None:
            return "tool_tip", np.zeros(3)
        started, action = self.push
        a = action.args
        envelope = push_profile(elapsed - started, float(a["duration"]), float(a["ramp"]))
        if elapsed - started > float(a["duration"]):
            self.push = None
            return "tool_tip", np.zeros(3)
        swivel = swivel_state(state.shoulder, state.elbow, state.wrist)
        direction = swivel.tangent * (1.0 if a["direction"] == "+psi" else -1.0)
        elbow_velocity = float(direction @ (state.elbow_jacobian @ state.dq))
        magnitude = max(0.0, envelope * float(a["force"]) - self.experiment.hand_damping * elbow_velocity)
        return a["body"], magnitude * direction

    # -- gated actions ------------------------------------------------------------------------
    def _gate_open(self, stamp: int) -> bool:
        """Every controller that has ever answered has answered cycle ``stamp``."""
        return all(s is None or s >= stamp for s in self.stream_stamps.values())

    def _progress(self) -> None:
        blocked = self.blocked
        if blocked is None or self.phase == "done" or not self._gate_open(blocked["stamp"]):
            return
        while True:
            future = blocked["future"]
            if future is not None:
                if not future.done():
                    return
                blocked["future"] = None
                if not self._check_response(blocked.pop("what"), future.result()):
                    return
            if blocked["await_mode"] is not None:
                if self.mode != blocked["await_mode"]:
                    return
                blocked["await_mode"] = None
            if not blocked["actions"]:
                break
            kind, action = blocked["actions"].popleft()
            self._start(kind, action, blocked)
            if self.phase == "done":
                return
        self.blocked = None
        self.pub_wrench.publish(self.wrench)

    def _call(self, blocked: dict, what: str, client, request) -> None:
        if not client.wait_for_service(timeout_sec=self.params["service_timeout"]):
            self._fail(f"service {client.srv_name} not available")
            return
        future = client.call_async(request)
        blocked["future"], blocked["what"], blocked["since"] = future, what, time.monotonic()
        future.add_done_callback(lambda _: self._progress())  # the response itself moves the gate on

    def _start(self, kind: str, action: Action | None, blocked: dict) -> None:
        stamp = blocked["stamp"]
        t = stamp * 1e-9
        if kind == "register":
            self._call(blocked, "register", self.clients_["register"], Trigger.Request())
        elif kind == "operative":
            self._call(blocked, "operative", self.clients_["operative"], Trigger.Request())
            blocked["await_mode"] = "operative"
            self.phase = "operative"
            self.operative_start = t
            self._event(stamp, "operative")
        elif action.kind == "task":
            self._publish_task(action, blocked)
        elif action.kind == "target":
            msg = PointStamped()
            msg.header.frame_id, msg.header.stamp = BASE_FRAME, ns_stamp(stamp + int(self.experiment.path_delay * 1e9))
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in action.args["position"])
            self.pub_target.publish(msg)
            self._event(stamp, "target", position=list(action.args["position"]))
        elif action.kind == "push":
            self.push = (t - self.operative_start, action)
            self._event(stamp, "push", **{k: action.args[k] for k in ("direction", "force", "duration", "body")})
        elif action.kind == "set_parameter":
            node, name, value = action.args["node"], action.args["name"], action.args["value"]
            self._set_parameters(blocked, node, {name: value})
            self._event(stamp, "set_parameter", node=node, name=name, value=value)
        elif action.kind == "end":
            self._event(stamp, "end")
            self._finish()

    def _check_response(self, what: str, result) -> bool:
        if isinstance(result, SetParameters.Response):
            ok = all(r.successful for r in result.results)
            reason = "; ".join(r.reason for r in result.results if not r.successful)
        else:
            ok, reason = result.success, result.message
        if not ok:
            self._fail(f"{what} refused: {reason}")
            return False
        if what == "register":
            self._event(self.blocked["stamp"], "trocar registered", response=result.message)
        return True

    def _publish_task(self, action: Action, blocked: dict) -> None:
        name, repetitions = action.args["name"], action.args["repetitions"]
        stamp = blocked["stamp"]
        start = stamp + int(self.experiment.path_delay * 1e9)
        self._event(stamp, "task", name=name, start=f"{start * 1e-9:.3f}", source=self.experiment.task_source)
        if self.experiment.task_source == "vision":  # the vision node builds the path from the board it sees
            values = {"task": name, "repetitions": repetitions, "task_start": start * 1e-9}
            self._set_parameters(blocked, "vision", values)
            return
        points = task_path(self.experiment.tasks[name], repetitions, self.scene.board_pose)
        publish_delivered(self, self.pub_path, path_message(points, ns_stamp(start), BASE_FRAME))

    def _set_parameters(self, blocked: dict, node: str, values: dict[str, Any]) -> None:
        """One atomic set-parameters request to ``node``; the run fails if it is refused."""
        client = self.parameter_clients[node]
        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]
        )
        self._call(blocked, f"set {node} {values}", client, request)


def main(args: list[str] | None = None) -> int:
    return spin_nodes([OperatorNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
