"""FRI-like communication bookkeeping (Schreiber et al. 2010; docs/reference.md section 5), ROS-free.

Per command stream: on-time answers, latency (state published -> command received),
consecutive missed cycles for the watchdog, and the quality level over the last 100
cycles. Quality: PERFECT >= 99 % answered on time, OK >= 95 %, BAD >= 80 %, else
UNACCEPTABLE (commanding is refused then, as FRI does).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

WINDOW = 100
HISTOGRAM_BIN_S = 10e-6  # whole-run latency histogram: 10 us bins up to 50 ms
HISTOGRAM_BINS = 5000
QUALITY_LEVELS = ((0.99, "PERFECT"), (0.95, "OK"), (0.80, "BAD"))
# Diagnostic level of each quality (ok / warn / error, as diagnostic_msgs/DiagnosticStatus).
QUALITY_DIAGNOSTIC_LEVEL = {"PERFECT": "ok", "OK": "ok", "BAD": "warn", "UNACCEPTABLE": "error"}


def quality_level(answer_rate: float) -> str:
    for threshold, name in QUALITY_LEVELS:
        if answer_rate >= threshold:
            return name
    return "UNACCEPTABLE"


@dataclass
class StreamStats:
    """Timing of one input stream relative to the published states."""

    name: str
    answered: deque = field(default_factory=lambda: deque(maxlen=WINDOW))
    latencies: deque = field(default_factory=lambda: deque(maxlen=WINDOW))
    consecutive_missed: int = 0
    total_cycles: int = 0
    total_missed: int = 0
    invalid: int = 0
    late: int = 0  # inputs that came after a newer one was applied (ignored)
    last_stamp_ns: int | None = None
    # False once a cycle stepped without this stream's answer, until anything arrives from it again:
    # lockstep stops waiting for a stream that died (one timeout, not one per cycle).
    responsive: bool = True
    histogram: np.ndarray = field(default_factory=lambda: np.zeros(HISTOGRAM_BINS + 1, dtype=np.int64))

    def record_latency(self, latency_s: float) -> None:
        if not 0.0 <= latency_s < float("inf"):  # a clock that went backwards or NaN: not a latency
            return
        self.latencies.append(latency_s)
        self.histogram[min(int(latency_s / HISTOGRAM_BIN_S), HISTOGRAM_BINS)] += 1

    def run_percentile(self, percent: float) -> float:
        """Latency percentile (s) over the whole run, to the histogram's 10 us resolution."""
        total = int(self.histogram.sum())
        if total == 0:
            return float("nan")
        index = int(np.searchsorted(np.cumsum(self.histogram), percent / 100.0 * total))
        return (index + 1) * HISTOGRAM_BIN_S

    def record_cycle(self, on_time: bool) -> None:
        self.total_cycles += 1
        self.answered.append(on_time)
        if on_time:
            self.consecutive_missed = 0
        else:
            self.consecutive_missed += 1
            self.total_missed += 1
            self.responsive = False

    @property
    def answer_rate(self) -> float:
        return float(np.mean(self.answered)) if self.answered else 0.0

    @property
    def quality(self) -> str:
        return quality_level(self.answer_rate)

    def latency_percentiles(self) -> tuple[float, float]:
        """(p50, p99) latency in s over the window, NaN when nothing was answered."""
        if not self.latencies:
            return float("nan"), float("nan")
        values = np.array(self.latencies)
        return float(np.percentile(values, 50)), float(np.percentile(values, 99))

    def alive(self, watchdog_cycles: int) -> bool:
        """Received within the last ``watchdog_cycles`` cycles."""
        return self.last_stamp_ns is not None and self.consecutive_missed < watchdog_cycles

    def heard(self) -> None:
        """Something (valid or not) arrived from this stream."""
        self.responsive = True

    def report(self) -> list[tuple[str, str]]:
        """(key, value) pairs of this stream's statistics for /diagnostics."""
        p50, p99 = self.latency_percentiles()
        return [
            ("answer_rate", f"{self.answer_rate:.4f}"),
            ("latency_p50_us", f"{p50 * 1e6:.1f}"),
            ("latency_p99_us", f"{p99 * 1e6:.1f}"),
            ("run_latency_p50_us", f"{self.run_percentile(50) * 1e6:.0f}"),
            ("run_latency_p99_us", f"{self.run_percentile(99) * 1e6:.0f}"),
            ("missed_cycles", str(self.total_missed)),
            ("consecutive_missed", str(self.consecutive_missed)),
            ("last_stamp", "" if self.last_stamp_ns is None else f"{self.last_stamp_ns * 1e-9:.3f}"),
            ("cycles", str(self.total_cycles)),
            ("invalid_commands", str(self.invalid)),
            ("late_commands", str(self.late)),
            ("quality", self.quality),
        ]
