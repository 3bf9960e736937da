"""When the simulated robot steps (docs/architecture.md, "Timing"), ROS-free.

``LockstepSchedule``: state k is out; the robot steps once every required input has answered
k, so a run does not depend on CPU speed. ``RealtimeSchedule``: the robot steps on the wall
clock like FRI, whatever has arrived.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

REPUBLISH_S = 0.2  # wall s between repeats of state 0 while the inputs are still joining


class LockstepSchedule:
    """Decides when a lockstep robot steps.

    Before the first step every required input is awaited and state 0 is republished every
    ``REPUBLISH_S`` wall seconds for late joiners (messages sent before discovery are lost).
    After it, a required input that took longer than ``timeout_s`` wall seconds is counted missed
    and not awaited until it sends again (a dead one costs one timeout, not one per cycle), nor
    while it is no longer alive (silent for the watchdog's cycles).
    """

    def __init__(self, required: Sequence[str], timeout_s: float) -> None:
        self.required = tuple(required)
        self.timeout_s = float(timeout_s)
        self.started = not self.required

    def ready(self, answered: Callable[[str], bool], awaited: Callable[[str], bool]) -> bool:
        """Whether every required input has ``answered`` the current state, or (after the start) is not ``awaited``."""
        return all(answered(name) or (self.started and not awaited(name)) for name in self.required)

    def on_watch(self, waited_s: float) -> str | None:
        """What to do after waiting ``waited_s`` wall s for the current state's inputs:
        "republish" (start-up), "timeout" (step without the missing ones) or None."""
        if not self.started:
            return "republish" if waited_s > REPUBLISH_S else None
        return "timeout" if waited_s > self.timeout_s else None

    def stepped(self) -> None:
        self.started = True


class RealtimeSchedule:
    """Steps due on a monotonic wall clock (times in s): the simulated robot never slows down, like a real arm.

    ``due(now)`` is the number of control periods that have elapsed since the last step: 1 on
    time; more when the stepping itself was late, and then the physics catches up (sim time keeps
    the wall clock) while the extra periods are counted as ``overruns``. Nothing is stretched:
    after ``start``, cycle k steps at ``origin + (k + 1) period``, never later than the wall allows.
    """

    def __init__(self, period_s: float) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period must be positive, got {period_s}")
        self.period_s = float(period_s)
        self.origin: float | None = None
        self.steps = 0
        self.overruns = 0

    def start(self, now: float) -> None:
        self.origin, self.steps, self.overruns = now, 0, 0

    def next_deadline(self) -> float:
        """Wall time (s) at which the next cycle is due."""
        return self.origin + (self.steps + 1) * self.period_s

    def due(self, now: float) -> int:
        """Cycles to step now (0 before the next deadline)."""
        return max(0, int((now - self.origin) / self.period_s) - self.steps)

    def stepped(self, cycles: int) -> None:
        self.steps += cycles
        self.overruns += max(0, cycles - 1)

    def sim_lag(self, now: float) -> float:
        """Wall time (s) by which the stepped sim time lags the wall clock (< one period when on time)."""
        return (now - self.origin) - self.steps * self.period_s
