"""Cycle inputs: which messages a controller computes cycle k from (docs/architecture.md, "Timing").

``exact`` (lockstep): cycle k runs when every input stamped k has arrived, so results do not
depend on timing. ``latest`` (realtime, like an FRI client): cycle k runs when the state
stamped k arrives, with the most recent message of every other input.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rcm_surgery.ros.parameters import SYNCHRONIZATION

MAX_PENDING = 64  # cycles kept waiting for a partner message


class CyclesAhead:
    """The cycles a time-driven output computes when state k arrives (docs/architecture.md, "Timing").

    Cycle k + 1, ahead, so that it is already there when state k + 1 goes out: the desired pose
    and the operator's wrench leave the critical path, which keeps only the torque controllers.
    And cycle k itself when it has not been computed yet (the first state, or a state the
    realtime driver skipped). The control period is the smallest step seen between states;
    a stamp going back (a new run) starts over. A state received again (the lockstep driver
    repeats state 0 until every input has joined) sets ``repeated``: the node then sends its
    outputs for it again, unchanged, since the first ones may have gone out before discovery.
    """

    def __init__(self) -> None:
        self.period: int | None = None
        self.last_state: int | None = None
        self.computed = -1  # the last cycle stamp handed out
        self.repeated = False

    def due(self, stamp: int) -> list[int]:
        """Cycle stamps to compute now, in order, for the state stamped ``stamp`` (ns)."""
        self.repeated = stamp == self.last_state
        if self.last_state is not None and stamp < self.last_state:
            self.period, self.computed = None, -1
        elif self.last_state is not None and stamp > self.last_state:
            step = stamp - self.last_state
            self.period = step if self.period is None else min(self.period, step)
        self.last_state = stamp
        cycles = [stamp] if stamp > self.computed else []
        if self.period is not None and stamp + self.period > self.computed:
            cycles.append(stamp + self.period)
        if cycles:
            self.computed = cycles[-1]
        return cycles


class StampPairing:
    """Calls ``on_complete(*items)`` once per state stamp; ``slots[0]`` is the state."""

    def __init__(self, slots: Sequence[str], on_complete: Callable[..., None], mode: str = "exact") -> None:
        if mode not in SYNCHRONIZATION:
            raise ValueError(f"unknown input synchronization {mode!r}")
        self.slots = tuple(slots)
        self.on_complete = on_complete
        self.mode = mode
        self.pending: dict[int, dict[str, object]] = {}
        self.latest: dict[str, object] = {}
        self.last_done = -1

    def add(self, slot: str, stamp: int, item: object) -> None:
        """An input ``item`` stamped ``stamp`` (ns) arrived in ``slot``."""
        if self.mode == "latest":
            self.latest[slot] = item
            if slot == self.slots[0] and len(self.latest) == len(self.slots):
                self.on_complete(*(self.latest[s] for s in self.slots))
            return
        if stamp < self.last_done:
            return  # an old cycle's straggler
        entry = self.pending.setdefault(stamp, {})
        entry[slot] = item
        if len(entry) == len(self.slots):
            del self.pending[stamp]
            self.last_done = stamp
            for old in [s for s in self.pending if s < stamp]:
                del self.pending[old]
            self.on_complete(*(entry[s] for s in self.slots))
        elif len(self.pending) > MAX_PENDING:
            del self.pending[min(self.pending)]
