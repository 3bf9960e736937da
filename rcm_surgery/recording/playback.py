"""Replay timing: maps bag time to wall (monotonic) time for a rate factor, with pause and resume."""

from __future__ import annotations


class PlaybackClock:
    """Bag time ``t`` is due at wall time ``anchor_wall + (t - anchor_bag) / rate``.

    Pausing freezes bag time; resuming, or changing the rate, re-anchors at the current
    position so that playback continues from where it was.
    """

    def __init__(self, rate: float, bag_start_ns: int, wall_now: float, paused: bool = False):
        if rate <= 0.0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.rate = rate
        self._anchor_bag = bag_start_ns
        self._anchor_wall = wall_now
        self._paused_at: float | None = wall_now if paused else None

    @property
    def paused(self) -> bool:
        return self._paused_at is not None

    def bag_time(self, wall_now: float) -> int:
        """The bag time (ns) that corresponds to ``wall_now``."""
        wall = self._paused_at if self._paused_at is not None else wall_now
        return self._anchor_bag + round((wall - self._anchor_wall) * self.rate * 1e9)

    def wall_due(self, bag_ns: int) -> float:
        """The wall time at which bag time ``bag_ns`` is due (inf while paused)."""
        if self._paused_at is not None:
            return float("inf")
        return self._anchor_wall + (bag_ns - self._anchor_bag) / (self.rate * 1e9)

    def _reanchor(self, wall_now: float) -> None:
        self._anchor_bag = self.bag_time(wall_now)
        self._anchor_wall = wall_now

    def pause(self, wall_now: float) -> None:
        if self._paused_at is None:
            self._reanchor(wall_now)
            self._paused_at = wall_now

    def resume(self, wall_now: float) -> None:
        if self._paused_at is not None:
            self._anchor_wall = wall_now  # bag time stays where the pause froze it
            self._paused_at = None

    def set_rate(self, rate: float, wall_now: float) -> None:
        if rate <= 0.0:
            raise ValueError(f"rate must be > 0, got {rate}")
        if self._paused_at is None:
            self._reanchor(wall_now)
        self.rate = rate
