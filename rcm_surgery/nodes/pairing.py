"""Lockstep pairing: a cycle runs when every input stamped k has arrived (DESIGN.md section 6)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rcm_surgery.nodes.common import stamp_ns

MAX_PENDING = 64  # cycles kept waiting for a partner message


class StampPairing:
    """Collects messages by header stamp and calls ``on_complete(*messages)`` once per stamp."""

    def __init__(self, slots: Sequence[str], on_complete: Callable[..., None]) -> None:
        self.slots = tuple(slots)
        self.on_complete = on_complete
        self.pending: dict[int, dict[str, object]] = {}
        self.last_done = -1

    def add(self, slot: str, msg) -> None:
        stamp = stamp_ns(msg.header.stamp)
        if stamp < self.last_done:
            return  # an old cycle's straggler
        entry = self.pending.setdefault(stamp, {})
        entry[slot] = msg
        if len(entry) == len(self.slots):
            del self.pending[stamp]
            self.last_done = stamp
            for old in [s for s in self.pending if s < stamp]:
                del self.pending[old]
            self.on_complete(*(entry[s] for s in self.slots))
        elif len(self.pending) > MAX_PENDING:
            del self.pending[min(self.pending)]
