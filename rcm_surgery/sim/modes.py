"""The robot controller's modes (paper Sec. 3, Fig. 4) and when it refuses or leaves them, ROS-free.

``manual`` (pre-operative hand-guiding), ``operative`` (Eq. 8) and ``hold`` (the safe state).
Operative is refused until a trocar is registered and both command streams are alive with an
acceptable communication quality, away from the joint limits; the watchdog holds the robot when
a command stream falls silent or a joint nears its limit (docs/architecture.md, "Modes").
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from rcm_surgery.sim.fri import StreamStats

MODES = ("manual", "operative", "hold")
TORQUE_INPUTS = ("task_torque", "nullspace_torque")


class ModeSupervisor:
    """Owns the current mode, why the robot holds and how often the watchdog tripped."""

    def __init__(self) -> None:
        self.mode = "manual"
        self.hold_reason = ""
        self.holds = 0  # entries into hold for a fault (watchdog, invalid command, joint limit)

    def refusal(
        self,
        mode: str,
        trocar_registered: bool,
        streams: Mapping[str, StreamStats],
        watchdog_cycles: int,
        near_limit: Callable[[], str | None],
    ) -> str | None:
        """Why switching to ``mode`` is refused now, or None. ``near_limit`` says which joint is near its limit."""
        if mode not in MODES:
            return f"unknown mode {mode!r}: expected one of {list(MODES)}"
        if mode != "operative":
            return None
        if not trocar_registered:
            return "no trocar registered (call trajectory_generator's register_trocar first)"
        dead = [n for n in TORQUE_INPUTS if not streams[n].alive(watchdog_cycles)]
        if dead:
            return f"command streams not alive: {dead}"
        bad = [n for n in TORQUE_INPUTS if streams[n].answered and streams[n].quality == "UNACCEPTABLE"]
        if bad:
            return f"communication quality UNACCEPTABLE on {bad}"
        near = near_limit()
        return f"joint limit: {near}" if near else None

    def switch(self, mode: str) -> bool:
        """Set ``mode``; True when the hold configuration must be latched (entering hold, or any change)."""
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}: expected one of {MODES}")
        latch = mode == "hold" or mode != self.mode
        self.mode = mode
        return latch

    def fault(self, reason: str) -> bool:
        """A fault in operative or manual mode: True if it newly puts the robot in hold."""
        if self.mode == "hold":
            return False
        self.holds += 1
        self.hold_reason = reason
        return True

    def watchdog(
        self, streams: Mapping[str, StreamStats], watchdog_cycles: int, near_limit: Callable[[], str | None]
    ) -> str | None:
        """In operative mode: why the robot must hold now (a silent command stream, a joint limit), or None."""
        if self.mode != "operative":
            return None
        for name in TORQUE_INPUTS:
            if streams[name].consecutive_missed >= watchdog_cycles:
                return f"{name} silent for {streams[name].consecutive_missed} cycles"
        near = near_limit()
        return f"joint limit protection: {near}" if near else None
