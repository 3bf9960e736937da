"""The simulated operator's hands (paper Sec. 3 and 5), ROS-free.

``GuidingHand`` pulls the tool tip to a goal (the pre-operative hand-guiding to the incision,
the calibration's touches), ``push_force`` is a push on the elbow along the swivel tangent
(the experiments' pushes), ``TouchSequence`` touches board points one by one for the
calibration. The hands know where things are as a human sees them (simulator ground truth);
what the controllers and the calibration use is only what the robot measures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rcm_surgery.core.robot_model import RobotState
from rcm_surgery.core.swivel import swivel_state
from rcm_surgery.core.validation import finite_array
from rcm_surgery.scenario.experiment import HandGuiding


def push_profile(elapsed: float, duration: float, ramp: float) -> float:
    """0..1 force envelope: linear ramps up and down of ``ramp`` s around a plateau."""
    if elapsed < 0.0 or elapsed > duration:
        return 0.0
    if ramp <= 0.0:
        return 1.0
    return min(1.0, elapsed / ramp, (duration - elapsed) / ramp)


class GuidingHand:
    """The operator's hand on the tool tip: PI spring-damper to the goal, saturated at max_force."""

    def __init__(self, hand: HandGuiding, period: float) -> None:
        self.hand = hand
        self.period = period
        self.integral = np.zeros(3)

    def force(self, tip: np.ndarray, tip_velocity: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Force (N, base frame): K e + K_i int(e) - D v, the integral clamped (anti-windup)."""
        hand = self.hand
        error = goal - tip
        self.integral = self.integral + error * (hand.integral * self.period)
        size = float(np.linalg.norm(self.integral))
        if size > hand.max_force:
            self.integral *= hand.max_force / size
        force = hand.stiffness * error + self.integral - hand.damping * tip_velocity
        norm = float(np.linalg.norm(force))
        return force if norm <= hand.max_force else force * (hand.max_force / norm)


def push_force(state: RobotState, direction: str, force: float, envelope: float, hand_damping: float) -> np.ndarray:
    """The pushing hand's force (N, base frame) on the elbow: along the swivel tangent, ``+psi`` or ``-psi``.

    Magnitude ``envelope * force`` less ``hand_damping`` (N s/m) times the elbow's speed along
    the push (a hand resists fast motion; assumption), never pulling.
    """
    swivel = swivel_state(state.shoulder, state.elbow, state.wrist)
    unit = swivel.tangent * (1.0 if direction == "+psi" else -1.0)
    elbow_velocity = float(unit @ (state.elbow_jacobian @ state.dq))
    return max(0.0, envelope * force - hand_damping * elbow_velocity) * unit


@dataclass(frozen=True)
class TouchSettings:
    """How the (simulated) operator touches the points; times in s of sim time."""

    approach_height: float = 0.03  # m above each point: approach from above, then descend
    approach_tolerance: float = 0.002  # m: close enough to the approach point to descend
    tolerance: float = 5e-5  # m: the tip is on the point
    speed_tolerance: float = 2e-4  # m/s: the tip is at rest
    settle_time: float = 0.3  # s on the point and at rest before recording
    record_time: float = 0.1  # s averaged forward kinematics
    point_timeout: float = 20.0  # s to touch one point, else the calibration fails
    orientation_stiffness: float = 10.0  # N m/rad: the hand keeps the tool vertical (within ~17 deg in transit)
    orientation_damping: float = 1.0  # N m s/rad
    max_torque: float = 4.0  # N m
    hand: HandGuiding = field(
        default_factory=lambda: HandGuiding(stiffness=300.0, integral=600.0, damping=30.0, max_force=10.0)
    )


@dataclass
class TouchStep:
    """One cycle's hand wrench (base frame, at the tool tip) and what happened."""

    force: np.ndarray
    torque: np.ndarray
    event: str | None = None


class TouchSequence:
    """The operator's hand touching ``goals`` (base frame, where the operator sees them) one by one.

    Per point: approach ``approach_height`` above it, descend onto it, wait until the tip is
    on it and at rest, record the mean forward-kinematics tip over ``record_time``, lift.
    After the last point the tool is lifted again and ``done`` becomes true.
    """

    def __init__(self, goals: np.ndarray, settings: TouchSettings, period: float) -> None:
        self.goals = finite_array(goals, "goals")
        self.settings = settings
        self.period = period
        self.index = 0
        self.phase = "approach"  # approach, touch, record, lift, done, failed
        self.phase_start: float | None = None
        self.point_start: float | None = None
        self.settled_since: float | None = None
        self.samples: list[np.ndarray] = []
        self.touched: list[np.ndarray] = []
        self.failure = ""
        self.hand = GuidingHand(settings.hand, period)

    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def failed(self) -> bool:
        return self.phase == "failed"

    def _up(self, point: np.ndarray) -> np.ndarray:
        return point + np.array([0.0, 0.0, self.settings.approach_height])

    def _goal(self) -> np.ndarray:
        if self.phase in ("touch", "record"):
            return self.goals[self.index]
        index = min(self.index, len(self.goals) - 1)
        return self._up(self.goals[index])

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self.phase_start, self.settled_since = phase, t, None
        self.hand = GuidingHand(self.settings.hand, self.period)  # a new move: no integral carried over

    def upright_torque(self, tool_axis: np.ndarray, angular_velocity: np.ndarray) -> np.ndarray:
        """Torque (base frame) of the hand keeping the tool shaft vertical (tip down), saturated."""
        s = self.settings
        torque = (
            s.orientation_stiffness * np.cross(tool_axis, [0.0, 0.0, -1.0]) - s.orientation_damping * angular_velocity
        )
        norm = float(np.linalg.norm(torque))
        return torque if norm <= s.max_torque else torque * (s.max_torque / norm)

    def step(
        self, t: float, tip: np.ndarray, tip_velocity: np.ndarray, tool_axis: np.ndarray, angular_velocity: np.ndarray
    ) -> TouchStep:
        """The hand's wrench for this cycle, given the measured tip (FK) and its velocity."""
        s = self.settings
        if self.phase_start is None:
            self.phase_start = self.point_start = t
        if self.phase in ("done", "failed"):
            return TouchStep(np.zeros(3), np.zeros(3))
        event = None
        goal = self._goal()
        distance = float(np.linalg.norm(goal - tip))
        speed = float(np.linalg.norm(tip_velocity))
        if self.phase in ("approach", "touch", "record") and t - self.point_start > s.point_timeout:
            self.phase = "failed"
            self.failure = (
                f"point {self.index} (base {np.round(self.goals[self.index], 4).tolist()}) not touched within "
                f"{s.point_timeout} s: the tip stopped {distance * 1e3:.2f} mm from its goal in phase {self.phase}"
            )
            return TouchStep(np.zeros(3), np.zeros(3), "failed")
        if self.phase == "approach" and distance < s.approach_tolerance:
            self._enter("touch", t)
        elif self.phase == "touch":
            on_point = distance < s.tolerance and speed < s.speed_tolerance
            self.settled_since = (self.settled_since if self.settled_since is not None else t) if on_point else None
            if self.settled_since is not None and t - self.settled_since >= s.settle_time:
                self.phase, self.phase_start, self.samples = "record", t, []  # keep the hand as it is
        if self.phase == "record":
            self.samples.append(np.array(tip, dtype=float))
            if t - self.phase_start >= s.record_time - 1e-9:
                self.touched.append(np.mean(self.samples, axis=0))
                event = f"point {self.index} touched"
                self._enter("lift", t)
        elif self.phase == "lift" and distance < s.approach_tolerance:
            self.index += 1
            self.point_start = t
            if self.index >= len(self.goals):
                self.phase = "done"
                return TouchStep(np.zeros(3), np.zeros(3), "done")
            self._enter("approach", t)
        force = self.hand.force(tip, tip_velocity, self._goal())
        return TouchStep(force, self.upright_torque(tool_axis, angular_velocity), event)
