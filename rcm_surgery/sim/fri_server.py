"""The simulated robot's controller box under FRI (the paper's "LWR4+ FRI Server", Fig. 6), ROS-free.

It owns the plant, the mode supervisor and the command streams: it takes the controllers'
torque commands and the operator's wrench (checked, counted per stream as FRI does), applies
Eq. 8 or the mode's law, steps the physics one control period and reports the measurement and
its statistics. When it steps is the scheduler's business (``sim.scheduling``); the
robot_driver node maps it onto topics, services and parameters (docs/architecture.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rcm_surgery.sim.fri import QUALITY_DIAGNOSTIC_LEVEL, StreamStats
from rcm_surgery.sim.lwr import AppliedWrench, Measurement, SimulatedLWR
from rcm_surgery.sim.modes import TORQUE_INPUTS, ModeSupervisor

INPUTS = ("task_torque", "nullspace_torque", "operator_wrench")
# Beyond these an operator wrench is refused: far above a hand's (~100 N) and enough to throw the
# simulated arm past its joint limits or make MuJoCo reset its state.
MAX_WRENCH_FORCE = 1000.0  # N
MAX_WRENCH_TORQUE = 200.0  # N m
INBOX_SIZE = 8  # inputs kept per stream for cycles not stepped yet (the operator's wrench comes a cycle ahead)


@dataclass(frozen=True)
class StatusReport:
    """One /diagnostics entry, ROS-free: ``level`` is "ok", "warn" or "error"."""

    name: str
    level: str
    message: str
    values: list[tuple[str, str]]


def _ignore(*_: object) -> None:
    return None


class FriServer:
    """Commands in, Eq. 8 (or the mode's law) applied, physics stepped, state out; one control cycle at a time.

    ``on_mode(mode, why)`` is called after every mode change; ``log(level, text)`` with
    "info", "warning" or "error" for what an operator should see.
    """

    def __init__(
        self,
        robot: SimulatedLWR,
        period_ns: int,
        watchdog_cycles: int = 10,
        on_mode: Callable[[str, str], None] = _ignore,
        log: Callable[[str, str], None] = _ignore,
    ) -> None:
        self.robot = robot
        self.period_ns = int(period_ns)
        self.watchdog_cycles = int(watchdog_cycles)
        self.on_mode = on_mode
        self.log = log
        self.supervisor = ModeSupervisor()
        self.joint_names = tuple(robot.model.joint_names)
        self.streams = {name: StreamStats(name) for name in INPUTS}
        self.commands = {name: np.zeros(7) for name in TORQUE_INPUTS}
        self.wrench: AppliedWrench | None = None
        # Inputs by the stamp of the cycle they answer, until that cycle is stepped; and the stamp of
        # the input each stream applies now (FRI: the last one received, however late).
        self._inbox: dict[str, dict[int, object]] = {name: {} for name in INPUTS}
        self._applied: dict[str, int] = dict.fromkeys(INPUTS, -1)
        self.trocar_registered = False
        self.hold_since_ns: int | None = None  # sim time of the state at which the last hold began
        self.saturated_cycles = 0
        self.cycle = 0
        self.external_estimate = robot.external_torque_estimate()
        self._measurement: Measurement | None = None
        self._measured_cycle = -1

    @property
    def stamp_ns(self) -> int:
        """Sim time (ns) of the current cycle's state."""
        return self.cycle * self.period_ns

    @property
    def mode(self) -> str:
        return self.supervisor.mode

    # -- modes ------------------------------------------------------------------------------
    def request_mode(self, mode: str) -> str | None:
        """Switch to ``mode`` on request; the reason if refused (nothing changes then)."""
        reason = self.supervisor.refusal(
            mode, self.trocar_registered, self.streams, self.watchdog_cycles, self.robot.near_joint_limit
        )
        if reason is not None:
            self.log("warning", f"switch to {mode} refused: {reason}")
            return reason
        self._set_mode(mode, "requested")
        return None

    def hold(self, reason: str) -> None:
        """A fault: hold the robot where it is (no-op if it already holds)."""
        if self.supervisor.fault(reason):
            self.log("error", f"entering hold: {reason}")
            self._set_mode("hold", reason)

    def _set_mode(self, mode: str, why: str) -> None:
        if self.supervisor.switch(mode):
            self.robot.latch_hold_configuration()
        if mode == "hold":
            self.hold_since_ns = self.stamp_ns
        self.log("info", f"mode {mode} ({why})")
        self.on_mode(mode, why)

    # -- inputs -----------------------------------------------------------------------------
    def command(
        self, name: str, stamp: int, names: Sequence[str], effort: Sequence[float], latency_s: float = 0.0
    ) -> str | None:
        """A torque command (``task_torque`` or ``nullspace_torque``) answering the state stamped ``stamp``.

        ``latency_s``: wall time since that state was published. Returns the reason when the
        command is rejected: then the stream's last command is zeroed and an operative robot holds.
        """
        reason = None
        if tuple(names) != self.joint_names:
            reason = f"joint names {list(names)} != {list(self.joint_names)}"
        elif len(effort) != 7:
            reason = f"{len(effort)} efforts, expected 7"
        elif not all(math.isfinite(v) for v in effort):
            reason = "NaN or inf effort"
        if reason is not None:
            self.reject(name, reason)
            return reason
        self._received(name, stamp, np.array(effort, dtype=float), latency_s)
        return None

    def apply_wrench(
        self, stamp: int, body: str, force: Sequence[float], torque: Sequence[float], latency_s: float = 0.0
    ) -> str | None:
        """The operator's wrench (N, N m in ``body``'s frame at its origin) for the state stamped ``stamp``."""
        values = [*force, *torque]
        if len(force) != 3 or len(torque) != 3:
            reason = f"{len(force)} force and {len(torque)} torque values, expected 3 and 3"
        elif not all(math.isfinite(v) for v in values):
            reason = "NaN or inf wrench"
        elif math.hypot(*force) > MAX_WRENCH_FORCE or math.hypot(*torque) > MAX_WRENCH_TORQUE:
            reason = f"wrench beyond {MAX_WRENCH_FORCE:.0f} N / {MAX_WRENCH_TORQUE:.0f} N m"
        else:
            try:
                self.robot.world.body_id(body)
                reason = None
            except ValueError:
                reason = f"unknown body {body!r}"
        if reason is not None:
            self.reject("operator_wrench", reason)
            return reason
        self._received(
            "operator_wrench", stamp, AppliedWrench(body, np.array(values[:3]), np.array(values[3:])), latency_s
        )
        return None

    def reject(self, name: str, reason: str) -> None:
        """Count and log an invalid input; an invalid torque command zeroes that stream and holds."""
        self.streams[name].invalid += 1
        self.streams[name].heard()
        self.log("error", f"invalid {name} command rejected: {reason}")
        if name in TORQUE_INPUTS:
            self.commands[name] = np.zeros(7)
            if self.mode == "operative":
                self.hold(f"invalid {name} command: {reason}")

    def _received(self, name: str, stamp: int, value: object, latency_s: float) -> None:
        """Keep an input for the cycle it answers; one for a cycle already stepped applies at once if newer."""
        stats, inbox = self.streams[name], self._inbox[name]
        stats.heard()
        if stamp == self.stamp_ns and stamp not in inbox:  # the first answer to the current state
            stats.record_latency(latency_s)
        stats.last_stamp_ns = stamp if stats.last_stamp_ns is None else max(stats.last_stamp_ns, stamp)
        if stamp >= self.stamp_ns:
            inbox[stamp] = value
            if len(inbox) > INBOX_SIZE:
                del inbox[max(inbox)]  # a flood of future stamps keeps the nearest cycles
        elif stamp > self._applied[name]:  # late, but the newest there is (FRI re-uses the last command)
            self._apply(name, stamp, value)
        else:
            stats.late += 1

    def _apply(self, name: str, stamp: int, value: object) -> None:
        self._applied[name] = stamp
        if name == "operator_wrench":
            self.wrench = value
        else:
            self.commands[name] = value

    def set_trocar(self, point: Sequence[float]) -> None:
        self.trocar_registered = len(point) == 3 and all(math.isfinite(v) for v in point)

    def answered(self, name: str) -> bool:
        """Whether ``name`` has answered the current state."""
        return self.stamp_ns in self._inbox[name]

    def alive(self, name: str) -> bool:
        """Whether ``name`` answered within the last ``watchdog_cycles`` cycles."""
        return self.streams[name].alive(self.watchdog_cycles)

    def awaited(self, name: str) -> bool:
        """Whether lockstep waits for ``name``: alive, and heard from since the last cycle it missed
        (a stream that died costs one lockstep timeout, then the watchdog's cycles run at once)."""
        stats = self.streams[name]
        return stats.responsive and stats.alive(self.watchdog_cycles)

    # -- the cycle --------------------------------------------------------------------------
    def advance(self, required: Sequence[str]) -> None:
        """Account for the inputs of cycle k, apply Eq. 8 (or the mode's law), step one period: state k+1.

        An input that never answered and is not ``required`` is not a stream of this run and
        is not counted.
        """
        stamp = self.stamp_ns
        for name in INPUTS:
            stats, inbox = self.streams[name], self._inbox[name]
            on_time = stamp in inbox
            if on_time:
                self._apply(name, stamp, inbox.pop(stamp))
            for old in [s for s in inbox if s < stamp]:
                del inbox[old]
            if stats.last_stamp_ns is None and name not in required:
                continue
            if not on_time and stats.responsive and name in required:
                self.log(
                    "warning",
                    f"{name} did not answer the state at {stamp * 1e-9:.3f} s in time: "
                    "not awaited until it sends again",
                )
            stats.record_cycle(on_time)
            if name == "operator_wrench" and stats.consecutive_missed >= self.watchdog_cycles:
                self.wrench = None  # the hand that sent it is gone: no push stays on forever
        reason = self.supervisor.watchdog(self.streams, self.watchdog_cycles, self.robot.near_joint_limit)
        if reason is not None:
            self.hold(reason)
        tau, saturated = self.robot.control(
            self.mode, self.commands["task_torque"], self.commands["nullspace_torque"], self.external_estimate
        )
        self.saturated_cycles += saturated
        braked = self.mode == "hold" and self.robot.settings.hold_brakes
        self.robot.step(tau, [self.wrench] if self.wrench is not None else [], self.period_ns * 1e-9, braked)
        self.external_estimate = self.robot.external_torque_estimate()
        self.cycle += 1

    def measurement(self) -> Measurement:
        """The measurement of the current state, taken once per cycle: a republished state is the same
        message (drawing the sensor noise again would make lockstep runs depend on timing)."""
        if self._measured_cycle != self.cycle:
            self._measurement = self.robot.measure(self.external_estimate)
            self._measured_cycle = self.cycle
        return self._measurement

    def reports(self, synchronization: str) -> list[StatusReport]:
        """FRI-style statistics of every stream that ran, then the robot's own status."""
        reports = [
            StatusReport(name, QUALITY_DIAGNOSTIC_LEVEL[stats.quality], stats.quality, stats.report())
            for name, stats in self.streams.items()
            if stats.total_cycles > 0 or stats.invalid > 0
        ]
        s = self.supervisor
        robot = [
            ("mode", s.mode),
            ("cycle", str(self.cycle)),
            ("sim_time", f"{self.stamp_ns * 1e-9:.3f}"),
            ("synchronization", synchronization),
            ("watchdog_trips", str(s.holds)),
            ("hold_reason", s.hold_reason),
            (
                "hold_since",
                "" if s.mode != "hold" or self.hold_since_ns is None else f"{self.hold_since_ns * 1e-9:.3f}",
            ),
            ("saturated_cycles", str(self.saturated_cycles)),
        ]
        reports.append(StatusReport("robot", "warn" if s.mode == "hold" else "ok", s.mode, robot))
        return reports
