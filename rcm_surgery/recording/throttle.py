"""Rate throttling of a message stream by its own timeline (the recorder's images)."""

from __future__ import annotations


class RateGate:
    """Lets through at most ``rate_hz`` messages per second of the timeline it is given; 0 = everything.

    The next slot advances by one period from the previous one (not from the accepted arrival),
    so a 30 Hz stream throttled to 10 Hz keeps exactly every third frame on average despite
    jitter. A timeline that jumps backwards (sim time reset) restarts the gate.
    """

    def __init__(self, rate_hz: float = 0.0):
        self.rate_hz = rate_hz
        self._next_ns: int | None = None
        self._last_ns: int | None = None

    @property
    def rate_hz(self) -> float:
        return self._rate_hz

    @rate_hz.setter
    def rate_hz(self, value: float) -> None:
        if value < 0.0:
            raise ValueError(f"rate must be >= 0 Hz, got {value}")
        self._rate_hz = float(value)
        self._period_ns = round(1e9 / value) if value > 0.0 else 0
        self._next_ns = None

    def accept(self, t_ns: int) -> bool:
        if self._period_ns == 0:
            return True
        if self._last_ns is not None and t_ns < self._last_ns:
            self._next_ns = None
        if self._next_ns is not None and t_ns < self._next_ns:
            return False
        late = self._next_ns is None or t_ns - self._next_ns >= self._period_ns
        self._next_ns = t_ns + self._period_ns if late else self._next_ns + self._period_ns
        self._last_ns = t_ns
        return True
