"""When the simulated robot steps (docs/architecture.md, "Timing"), ROS-free.

``LockstepSchedule``: state k is out; the robot steps once every required input has answered
k, so a run does not depend on CPU speed. ``RealtimeSchedule``: the robot steps on the wall
clock like FRI, whatever has arrived.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from rcm_surgery.sim.fri import StreamStats

REPUBLISH_S = 0.2  # wall s between repeats of state 0 while the inputs are still joining


class LockstepSchedule:
    """Decides when a lockstep robot steps.

    Before the first step every required input is awaited and state 0 is republished every
    ``REPUBLISH_S`` wall seconds for late joiners (messages sent before discovery are lost).
    After it, a required input that is no longer alive (silent for the watchdog's cycles) is
    not awaited; one that takes longer than ``timeout_s`` wall seconds is counted missed.
    """

    def __init__(self, required: Sequence[str], timeout_s: float) -> None:
        self.required = tuple(required)
        self.timeout_s = float(timeout_s)
        self.started = not self.required

    def ready(self, streams: Mapping[str, StreamStats], stamp: int, watchdog_cycles: int) -> bool:
        """Whether every awaited input has answered the state stamped ``stamp``."""
        for name in self.required:
            stats = streams[name]
            awaited = not self.started or stats.alive(watchdog_cycles)
            if awaited and stats.last_stamp_ns != stamp:
                return False
        return True

    def on_watch(self, waited_s: float) -> str | None:
        """What to do after waiting ``waited_s`` wall s for the current state's inputs:
        "republish" (start-up), "timeout" (step without the missing ones) or None."""
        if not self.started:
            return "republish" if waited_s > REPUBLISH_S else None
        return "timeout" if waited_s > self.timeout_s else None

    def stepped(self) -> None:
        self.started = True
