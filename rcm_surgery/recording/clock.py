"""Log times of received messages on simulated time (the recorder's clock, ROS-free)."""

from __future__ import annotations

import bisect


class ReceiveClock:
    """Sim time at a DDS receive time: that of the last /clock message received before it.

    This is what a subscriber's ROS clock (``use_sim_time``) reads when the message arrives,
    without a callback per message. Messages received before the oldest known /clock get
    its time; ``keep`` bounds the history (entries, oldest dropped first).
    """

    def __init__(self, keep: int = 4096) -> None:
        self.keep = keep
        self._received: list[int] = []
        self._sim: list[int] = []

    def __bool__(self) -> bool:
        return bool(self._sim)

    def add(self, received_ns: int, sim_ns: int) -> None:
        i = bisect.bisect_right(self._received, received_ns)
        self._received.insert(i, received_ns)
        self._sim.insert(i, sim_ns)
        if len(self._sim) > self.keep:
            del self._received[: -self.keep], self._sim[: -self.keep]

    def at(self, received_ns: int) -> int | None:
        """Sim time (ns) when a message received at ``received_ns`` (wall ns) arrived; None before any /clock."""
        if not self._sim:
            return None
        return self._sim[max(bisect.bisect_right(self._received, received_ns) - 1, 0)]

    @property
    def latest(self) -> int | None:
        return self._sim[-1] if self._sim else None
