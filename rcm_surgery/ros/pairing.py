"""Cycle inputs: which messages a controller computes cycle k from (docs/architecture.md, "Timing").

``exact`` (lockstep): cycle k runs when every input stamped k has arrived, so results do not
depend on timing. ``latest`` (realtime, like an FRI client): cycle k runs when the state
stamped k arrives, with the most recent message of every other input.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rcm_surgery.ros.parameters import SYNCHRONIZATION

MAX_PENDING = 64  # cycles kept waiting for a partner message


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
