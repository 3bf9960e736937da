"""rcm-progress: one status line per interval while an experiment runs (sim time, mode, phase).

Exits 0 when the operator's "end" event arrives, 1 when --timeout wall seconds pass first.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray

from rcm_surgery.ros import interfaces as io
from rcm_surgery.ros.cdr import decode_clock
from rcm_surgery.ros.process import ProcessNode, spin_nodes


class Progress(ProcessNode):
    def __init__(self, period: float, timeout: float, **kwargs: Any) -> None:
        super().__init__("rcm_progress", **kwargs)
        self.sim_time, self.mode, self.phase, self.ended = 0.0, "?", "starting", False
        self.started = time.monotonic()
        self.timeout = timeout
        io.subscription(self, io.CLOCK, self._on_clock, raw=True)  # 500 Hz: no message objects
        io.subscription(self, io.MODE, lambda m: setattr(self, "mode", m.data))
        io.subscription(self, io.EXPERIMENT_EVENTS, self._on_event)
        self.create_timer(period, self._print)

    def _on_clock(self, data: bytes) -> None:
        self.sim_time = decode_clock(data) * 1e-9

    def _on_event(self, msg: DiagnosticArray) -> None:
        status = msg.status[0]
        details = ", ".join(f"{kv.key}={kv.value}" for kv in status.values if kv.key in ("name", "direction", "value"))
        self.phase = status.message + (f" ({details})" if details else "")
        if status.message == "end":
            self.ended = True
            self._print()
            self.request_stop()

    def _print(self) -> None:
        wall = time.monotonic() - self.started
        print(f"[{wall:6.1f} s wall] sim {self.sim_time:7.2f} s | mode {self.mode:9s} | {self.phase}", flush=True)
        if not self.ended and wall > self.timeout:
            print("rcm-progress: timeout", file=sys.stderr)
            self.request_stop(exit_code=1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rcm-progress", description=__doc__.split("\n\n")[0])
    parser.add_argument("--period", type=float, default=2.0, help="wall seconds between lines")
    parser.add_argument("--timeout", type=float, default=3600.0, help="wall seconds before giving up")
    args = parser.parse_args(argv)
    return spin_nodes([lambda: Progress(args.period, args.timeout)], [], executor="single")


if __name__ == "__main__":
    raise SystemExit(main())
