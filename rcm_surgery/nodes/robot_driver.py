"""robot_driver: the simulated LWR 4+ behind an FRI-like interface (paper Fig. 6, "LWR4+ FRI Server").

Publishes /clock, /lwr/joint_states (position, velocity, measured torque), /lwr/external_torque
(tau_ext_hat in Eq. 7's convention, as JointState effort), /lwr/tool_pose, /lwr/mode (latched)
and FRI-style statistics on /diagnostics. Accepts /lwr/command/task_torque and
/lwr/command/nullspace_torque (JointState effort, stamped with the state they answer) and
/operator/wrench (WrenchStamped: force/torque in frame_id's frame at its origin). Adds
C_hat q_dot + g_hat and tau_ext_hat (Eq. 8), saturates, steps MuJoCo.

Synchronisation (DESIGN.md section 6): ``lockstep`` waits, after publishing state k, for every
required input stamped k, then steps; ``realtime`` steps on the wall clock with the latest
commands and counts late ones. Modes manual / operative / hold via std_srvs/Trigger on
/lwr/switch_to_manual, /lwr/switch_to_operative, /lwr/switch_to_hold.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pinocchio as pin
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel_ik import ArmConfiguration, UnreachableError, inverse_kinematics
from rcm_surgery.nodes.common import (
    BASE_FRAME,
    CYCLE_QOS,
    LATCHED_QOS,
    ParameterSpec,
    ValidatedParameters,
    ns_stamp,
    publish_delivered,
    request_stop,
    spin_nodes,
    stamp_ns,
)
from rcm_surgery.sim.fri import StreamStats
from rcm_surgery.sim.lwr import MODES, AppliedWrench, DriverSettings, SimulatedLWR
from rcm_surgery.sim.world import build_world

INPUTS = ("task_torque", "nullspace_torque", "operator_wrench")
TORQUE_INPUTS = ("task_torque", "nullspace_torque")


def _subset_of_inputs(value: list[str], _: dict) -> str | None:
    unknown = [v for v in value if v not in INPUTS]
    return f"lockstep_inputs: unknown {unknown}, expected a subset of {list(INPUTS)}" if unknown else None


def _rate_divides_physics(value: float, _: dict) -> str | None:
    cycles = 1000.0 / value
    return None if abs(cycles - round(cycles)) < 1e-9 else "control_rate must divide the 1 kHz physics rate"


def _one_of(options: tuple[str, ...]):
    def check(value: str, _: dict) -> str | None:
        return None if value in options else f"expected one of {list(options)}, got {value!r}"

    return check


PARAMETERS = (
    ParameterSpec("profile", "ideal", "realism profile (config/profiles/<name>.yaml or a path)", read_only=True),
    ParameterSpec(
        "synchronization", "lockstep", "lockstep | realtime", check=_one_of(("lockstep", "realtime")), read_only=True
    ),
    ParameterSpec(
        "control_rate",
        500.0,
        "control cycles per second (Hz): 500 as in the paper, 1000 = FRI max",
        low=10.0,
        high=1000.0,
        check=_rate_divides_physics,
        read_only=True,
    ),
    ParameterSpec(
        "lockstep_inputs",
        list(INPUTS),
        "inputs lockstep waits for each cycle (subset of task_torque, nullspace_torque, operator_wrench)",
        check=_subset_of_inputs,
        read_only=True,
    ),
    ParameterSpec(
        "lockstep_timeout",
        2.0,
        "wall seconds lockstep waits for an input before counting it missed",
        low=0.001,
        high=60.0,
    ),
    ParameterSpec(
        "watchdog_cycles", 10, "missed cycles of a command stream that put operative mode in hold", low=1, high=10000
    ),
    ParameterSpec("compensate_external_torque", True, "add tau_ext_hat in Eq. 8 (paper: true)"),
    ParameterSpec(
        "joint_limit_margin", 0.035, "rad before a position limit where operative mode holds", low=0.0, high=0.5
    ),
    ParameterSpec(
        "manual_damping",
        [2.0, 2.0, 1.0, 1.0, 0.5, 0.2, 0.2],
        "joint damping in manual mode (N m s/rad)",
        low=0.0,
        high=100.0,
        length=7,
    ),
    ParameterSpec(
        "hold_stiffness",
        [600.0, 600.0, 300.0, 300.0, 150.0, 60.0, 60.0],
        "joint stiffness of the hold mode (N m/rad)",
        low=0.0,
        high=5000.0,
        length=7,
    ),
    ParameterSpec(
        "hold_damping",
        [40.0, 40.0, 20.0, 20.0, 8.0, 3.0, 3.0],
        "joint damping of the hold mode (N m s/rad)",
        low=0.0,
        high=500.0,
        length=7,
    ),
    ParameterSpec(
        "initial_joint_positions", [0.0], "initial joints (rad, 7 values); [0.0] = use the tool pose", read_only=True
    ),
    ParameterSpec(
        "initial_tool_position",
        [-0.46, 0.38, 0.21],
        "initial tool-tip position (m, base frame)",
        read_only=True,
        length=3,
    ),
    ParameterSpec(
        "initial_tool_rpy",
        [3.0529, -0.1727, 2.5618],
        "initial tool-tip roll, pitch, yaw (rad)",
        read_only=True,
        length=3,
    ),
    ParameterSpec(
        "initial_swivel", 0.0, "initial swivel angle (rad, Eq. 12)", low=-math.pi, high=math.pi, read_only=True
    ),
    ParameterSpec(
        "initial_arm_configuration", [1, -1, 1], "GC2 GC4 GC6 signs of the initial arm", read_only=True, length=3
    ),
    ParameterSpec("diagnostics_period", 0.1, "sim seconds between /diagnostics messages", low=0.002, high=60.0),
    ParameterSpec("max_sim_time", 0.0, "stop the process at this sim time (s); 0 = never", low=0.0, high=1e7),
)


class RobotDriver(Node):
    """The simulated robot, its FRI-like controller box, modes and watchdog."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("robot_driver", **kwargs)
        self.params = ValidatedParameters(self, PARAMETERS, self._on_parameters)
        p = self.params
        self.model = RobotModel()
        settings = DriverSettings(
            compensate_external_torque=p["compensate_external_torque"],
            manual_damping=np.array(p["manual_damping"], dtype=float),
            hold_stiffness=np.array(p["hold_stiffness"], dtype=float),
            hold_damping=np.array(p["hold_damping"], dtype=float),
            limit_margin=p["joint_limit_margin"],
        )
        self.robot = SimulatedLWR(build_world(p["profile"]), self.model, settings)
        self.robot.reset(self._initial_configuration())
        self.joint_names = list(self.model.joint_names)
        self.period_ns = round(1e9 / p["control_rate"])
        self.lockstep = p["synchronization"] == "lockstep"
        self.required = tuple(p["lockstep_inputs"]) if self.lockstep else ()

        self.cycle = 0
        self._measured_cycle = -1  # the cycle the state messages hold
        self.stats = {name: StreamStats(name) for name in INPUTS}
        self.commands = {name: np.zeros(7) for name in TORQUE_INPUTS}
        self.wrench: AppliedWrench | None = None
        self.trocar_registered = False
        self.watchdog_trips = 0
        self.saturated_cycles = 0
        self.hold_reason = ""
        self._published_wall = 0.0
        self._started = not self.required
        self._last_diagnostics_ns = -1
        self.external_estimate = self.robot.external_torque_estimate()
        self.exit_code = 0

        self._msg_joints = JointState(name=self.joint_names)
        self._msg_external = JointState(name=self.joint_names)
        self._msg_pose = PoseStamped()
        self._msg_pose.header.frame_id = BASE_FRAME
        self._msg_clock = ClockMsg()
        self.pub_clock = self.create_publisher(ClockMsg, "/clock", CYCLE_QOS)
        self.pub_joints = self.create_publisher(JointState, "/lwr/joint_states", CYCLE_QOS)
        self.pub_external = self.create_publisher(JointState, "/lwr/external_torque", CYCLE_QOS)
        self.pub_pose = self.create_publisher(PoseStamped, "/lwr/tool_pose", CYCLE_QOS)
        self.pub_mode = self.create_publisher(String, "/lwr/mode", LATCHED_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", CYCLE_QOS)
        self.create_subscription(
            JointState, "/lwr/command/task_torque", lambda m: self._on_torque("task_torque", m), CYCLE_QOS
        )
        self.create_subscription(
            JointState, "/lwr/command/nullspace_torque", lambda m: self._on_torque("nullspace_torque", m), CYCLE_QOS
        )
        self.create_subscription(WrenchStamped, "/operator/wrench", self._on_wrench, CYCLE_QOS)
        self.create_subscription(PointStamped, "/trocar", self._on_trocar, LATCHED_QOS)
        for mode in MODES:
            self.create_service(Trigger, f"/lwr/switch_to_{mode}", lambda req, res, m=mode: self._on_switch(m, res))

        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._stopping = False
        if self.lockstep:
            self.create_timer(0.002, self._lockstep_watch, clock=wall)
        else:
            self.create_timer(self.period_ns * 1e-9, self._realtime_tick, clock=wall)
        self._publish_mode()
        self._publish_state()
        self.get_logger().info(
            f"{p['synchronization']} at {p['control_rate']:.0f} Hz, profile {p['profile']}, mode {self.robot.mode}, "
            f"waiting for {list(self.required) or 'nothing'}"
        )

    # -- set-up ---------------------------------------------------------------------------
    def _initial_configuration(self) -> np.ndarray:
        p = self.params
        joints = list(p["initial_joint_positions"])
        if len(joints) == 7:
            return np.array(joints, dtype=float)
        if joints != [0.0]:
            raise ValueError(f"initial_joint_positions must have 7 values (or [0.0]), got {joints}")
        gc = [int(v) for v in p["initial_arm_configuration"]]
        if len(gc) != 3 or any(v not in (-1, 1) for v in gc):
            raise ValueError(f"initial_arm_configuration must be three signs (+-1), got {gc}")
        rotation = pin.rpy.rpyToMatrix(*[float(v) for v in p["initial_tool_rpy"]])
        try:
            return inverse_kinematics(
                self.model,
                np.array(p["initial_tool_position"], dtype=float),
                rotation,
                p["initial_swivel"],
                ArmConfiguration(*gc),
            )
        except UnreachableError as exc:
            raise ValueError(f"initial tool pose unreachable: {exc}") from exc

    def _on_parameters(self, changed: dict[str, Any]) -> None:
        s = self.robot.settings
        for name in ("manual_damping", "hold_stiffness", "hold_damping"):
            if name in changed:
                setattr(s, name, np.array(changed[name], dtype=float))
        if "compensate_external_torque" in changed:
            s.compensate_external_torque = changed["compensate_external_torque"]
        if "joint_limit_margin" in changed:
            s.limit_margin = changed["joint_limit_margin"]

    # -- inputs ---------------------------------------------------------------------------
    def _on_torque(self, name: str, msg: JointState) -> None:
        reason = None
        if list(msg.name) != self.joint_names:
            reason = f"joint names {list(msg.name)} != {self.joint_names}"
        elif len(msg.effort) != 7:
            reason = f"{len(msg.effort)} efforts, expected 7"
        elif not all(math.isfinite(v) for v in msg.effort):
            reason = "NaN or inf effort"
        if reason is not None:
            self._reject(name, reason)
            return
        self.commands[name] = np.array(msg.effort, dtype=float)
        self._received(name, stamp_ns(msg.header.stamp))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        values = [
            msg.wrench.force.x,
            msg.wrench.force.y,
            msg.wrench.force.z,
            msg.wrench.torque.x,
            msg.wrench.torque.y,
            msg.wrench.torque.z,
        ]
        body = msg.header.frame_id
        if not all(math.isfinite(v) for v in values):
            self._reject("operator_wrench", "NaN or inf wrench")
            return
        try:
            self.robot.world.body_id(body)
        except ValueError:
            self._reject("operator_wrench", f"unknown body {body!r}")
            return
        self.wrench = AppliedWrench(body, np.array(values[:3]), np.array(values[3:]))
        self._received("operator_wrench", stamp_ns(msg.header.stamp))

    def _reject(self, name: str, reason: str) -> None:
        self.stats[name].invalid += 1
        self.get_logger().error(f"invalid {name} command rejected: {reason}")
        if name in TORQUE_INPUTS:
            self.commands[name] = np.zeros(7)
            if self.robot.mode == "operative":
                self._enter_hold(f"invalid {name} command: {reason}")

    def _received(self, name: str, stamp: int) -> None:
        stats = self.stats[name]
        if stamp == self._current_stamp and stats.last_stamp_ns != stamp:
            stats.record_latency(time.perf_counter() - self._published_wall)
        stats.last_stamp_ns = stamp
        if self.lockstep and self._inputs_complete():
            self._advance()

    def _on_trocar(self, msg: PointStamped) -> None:
        self.trocar_registered = all(math.isfinite(v) for v in (msg.point.x, msg.point.y, msg.point.z))

    # -- modes ----------------------------------------------------------------------------
    def _on_switch(self, mode: str, response: Trigger.Response) -> Trigger.Response:
        reason = self._refusal(mode)
        if reason is not None:
            response.success, response.message = False, reason
            self.get_logger().warning(f"switch to {mode} refused: {reason}")
            return response
        self._set_mode(mode, "requested")
        response.success, response.message = True, f"mode {mode}"
        return response

    def _refusal(self, mode: str) -> str | None:
        if mode != "operative":
            return None
        if not self.trocar_registered:
            return "no trocar registered (call trajectory_generator's register_trocar first)"
        watchdog = self.params["watchdog_cycles"]
        dead = [n for n in TORQUE_INPUTS if not self.stats[n].alive(watchdog)]
        if dead:
            return f"command streams not alive: {dead}"
        bad = [n for n in TORQUE_INPUTS if self.stats[n].answered and self.stats[n].quality == "UNACCEPTABLE"]
        if bad:
            return f"communication quality UNACCEPTABLE on {bad}"
        near = self.robot.near_joint_limit()
        return f"joint limit: {near}" if near else None

    def _set_mode(self, mode: str, why: str) -> None:
        self.robot.set_mode(mode)
        self.get_logger().info(f"mode {mode} ({why})")
        self._publish_mode()

    def _enter_hold(self, reason: str) -> None:
        if self.robot.mode != "hold":
            self.watchdog_trips += 1
            self.hold_reason = reason
            self.get_logger().error(f"entering hold: {reason}")
            self._set_mode("hold", reason)

    def _publish_mode(self) -> None:
        msg = String(data=self.robot.mode)
        if self.lockstep:  # the next state goes out only once every subscriber holds the new mode
            publish_delivered(self, self.pub_mode, msg, self.params["lockstep_timeout"])
        else:  # the realtime loop never blocks
            self.pub_mode.publish(msg)

    # -- cycles ---------------------------------------------------------------------------
    @property
    def _current_stamp(self) -> int:
        return self.cycle * self.period_ns

    def _inputs_complete(self) -> bool:
        watchdog = self.params["watchdog_cycles"]
        for name in self.required:
            stats = self.stats[name]
            awaited = not self._started or stats.alive(watchdog)
            if awaited and stats.last_stamp_ns != self._current_stamp:
                return False
        return True

    def _lockstep_watch(self) -> None:
        """Wall-clock timer: start-up republishing, free running without inputs, the lockstep timeout."""
        waited = time.perf_counter() - self._published_wall
        if not self._started:
            if waited > 0.2:  # late joiners: repeat state 0 until every required input answered it
                self._publish_state()
            return
        if waited > self.params["lockstep_timeout"]:
            self._advance()
        # Nothing to wait for (no inputs required or alive): run cycles in slices of ~5 ms wall
        # so that services and parameters are still served in between.
        deadline = time.perf_counter() + 0.005
        while self._inputs_complete() and time.perf_counter() < deadline and not self._stopping:
            self._advance()

    def _realtime_tick(self) -> None:
        self._advance()

    def _advance(self) -> None:
        """Account for the inputs of cycle k, apply Eq. 8 (or the mode's law), step, publish k+1."""
        self._started = True
        stamp = self._current_stamp
        for name in INPUTS:
            stats = self.stats[name]
            if stats.last_stamp_ns is None and name not in self.required:
                continue  # never connected and not required: not a stream of this run
            stats.record_cycle(stats.last_stamp_ns == stamp)
        self._watchdog()
        tau, saturated = self.robot.control(
            self.commands["task_torque"], self.commands["nullspace_torque"], self.external_estimate
        )
        self.saturated_cycles += saturated
        wrenches = [self.wrench] if self.wrench is not None else []
        self.robot.step(tau, wrenches, self.period_ns * 1e-9)
        self.external_estimate = self.robot.external_torque_estimate()
        self.cycle += 1
        self._publish_state()
        max_time = self.params["max_sim_time"]
        if max_time > 0.0 and self._current_stamp >= max_time * 1e9:
            self.get_logger().info(f"max_sim_time {max_time} s reached")
            self._stopping = True
            request_stop(self)

    def _watchdog(self) -> None:
        if self.robot.mode != "operative":
            return
        limit = self.params["watchdog_cycles"]
        for name in TORQUE_INPUTS:
            if self.stats[name].consecutive_missed >= limit:
                self._enter_hold(f"{name} silent for {self.stats[name].consecutive_missed} cycles")
                return
        near = self.robot.near_joint_limit()
        if near:
            self._enter_hold(f"joint limit protection: {near}")

    def _publish_state(self) -> None:
        """Publish state k. Messages are reused (building rclpy messages costs ~15 us each);
        joint states and the external torque go first: they start the controllers' cycle.
        Republishing state k (start-up) sends the same messages: measuring again would draw
        sensor noise a timing-dependent number of times and break lockstep reproducibility."""
        if self._measured_cycle != self.cycle:
            self._fill_state_messages()
            self._measured_cycle = self.cycle
        self._published_wall = time.perf_counter()
        self.pub_joints.publish(self._msg_joints)
        self.pub_external.publish(self._msg_external)
        self.pub_pose.publish(self._msg_pose)
        self.pub_clock.publish(self._msg_clock)
        ns = self._current_stamp
        if self._last_diagnostics_ns < 0 or ns - self._last_diagnostics_ns >= self.params["diagnostics_period"] * 1e9:
            self._last_diagnostics_ns = ns
            self._publish_diagnostics(ns_stamp(ns))

    def _fill_state_messages(self) -> None:
        ns = self._current_stamp
        sec, nanosec = divmod(ns, 1_000_000_000)
        m = self.robot.measure(self.external_estimate)
        joints, external, pose, clock = self._msg_joints, self._msg_external, self._msg_pose, self._msg_clock
        for header in (joints.header, external.header, pose.header):
            header.stamp.sec, header.stamp.nanosec = sec, nanosec
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        joints.position, joints.velocity, joints.effort = m.q.tolist(), m.dq.tolist(), m.measured_torque.tolist()
        external.effort = m.external_torque.tolist()
        position, orientation = pose.pose.position, pose.pose.orientation
        position.x, position.y, position.z = m.tip_position.tolist()
        orientation.x, orientation.y, orientation.z, orientation.w = pin.Quaternion(m.tip_rotation).coeffs().tolist()

    def _publish_diagnostics(self, stamp) -> None:
        array = DiagnosticArray()
        array.header.stamp = stamp
        levels = {
            "PERFECT": DiagnosticStatus.OK,
            "OK": DiagnosticStatus.OK,
            "BAD": DiagnosticStatus.WARN,
            "UNACCEPTABLE": DiagnosticStatus.ERROR,
        }
        for name, stats in self.stats.items():
            if stats.total_cycles == 0:
                continue
            p50, p99 = stats.latency_percentiles()
            status = DiagnosticStatus(
                name=f"robot_driver: {name}",
                hardware_id="lwr4plus_sim",
                level=levels[stats.quality],
                message=stats.quality,
            )
            status.values = [
                KeyValue(key=k, value=v)
                for k, v in (
                    ("answer_rate", f"{stats.answer_rate:.4f}"),
                    ("latency_p50_us", f"{p50 * 1e6:.1f}"),
                    ("latency_p99_us", f"{p99 * 1e6:.1f}"),
                    ("run_latency_p50_us", f"{stats.run_percentile(50) * 1e6:.0f}"),
                    ("run_latency_p99_us", f"{stats.run_percentile(99) * 1e6:.0f}"),
                    ("missed_cycles", str(stats.total_missed)),
                    ("consecutive_missed", str(stats.consecutive_missed)),
                    ("cycles", str(stats.total_cycles)),
                    ("invalid_commands", str(stats.invalid)),
                    ("quality", stats.quality),
                )
            ]
            array.status.append(status)
        robot = DiagnosticStatus(
            name="robot_driver: robot",
            hardware_id="lwr4plus_sim",
            level=DiagnosticStatus.WARN if self.robot.mode == "hold" else DiagnosticStatus.OK,
            message=self.robot.mode,
        )
        robot.values = [
            KeyValue(key=k, value=v)
            for k, v in (
                ("mode", self.robot.mode),
                ("cycle", str(self.cycle)),
                ("sim_time", f"{self._current_stamp * 1e-9:.3f}"),
                ("synchronization", self.params["synchronization"]),
                ("watchdog_trips", str(self.watchdog_trips)),
                ("hold_reason", self.hold_reason),
                ("saturated_cycles", str(self.saturated_cycles)),
            )
        ]
        array.status.append(robot)
        self.pub_diagnostics.publish(array)


def main(args: list[str] | None = None) -> int:
    return spin_nodes([RobotDriver], args)


if __name__ == "__main__":
    raise SystemExit(main())
