"""rcm-swivel-range: the swivel angle and feasible swivel range of a joint configuration.

    rcm-swivel-range Q1 Q2 Q3 Q4 Q5 Q6 Q7 [--limits-deg L1 ... L7 | LO1 HI1 ... LO7 HI7]

Prints one JSON object {"psi": <rad>, "feasible": [[lo, hi], ...]} (paper's psi
convention, Eq. 12; sorted intervals in [-pi, pi]). Errors: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from rcm_surgery.core.feasible_swivel import SwivelLimits, feasible_swivel_intervals
from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel import swivel_angle, swivel_singular
from rcm_surgery.core.swivel_ik import UnreachableError, state_parameterization


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own error prints the usage too
        raise ValueError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="rcm-swivel-range", description=__doc__.split("\n\n")[0])
    parser.add_argument("q", nargs="*", type=float, metavar="Q", help="7 joint angles A1 A2 E1 A3 A4 A5 A6 (rad)")
    parser.add_argument(
        "--limits-deg",
        nargs="+",
        type=float,
        metavar="L",
        help="7 symmetric limits (+-L) or 7 pairs LO HI, in degrees (default: the robot description's)",
    )
    return parser


def _limits(values: list[float] | None, model: RobotModel) -> SwivelLimits:
    if values is None:
        return SwivelLimits(model.limits.lower, model.limits.upper)
    if len(values) == 7:
        limits = np.radians(values)
        if np.any(limits <= 0.0):
            raise ValueError("symmetric --limits-deg must be positive")
        return SwivelLimits(-limits, limits)
    if len(values) == 14:
        pairs = np.radians(values).reshape(7, 2)
        return SwivelLimits(pairs[:, 0], pairs[:, 1])
    raise ValueError(f"--limits-deg takes 7 or 14 values, got {len(values)}")


def swivel_range(q: list[float], limits_deg: list[float] | None = None) -> dict:
    """The JSON-ready result for joint angles ``q`` (rad)."""
    model = RobotModel()
    q_arr = np.asarray(q, dtype=float)
    if q_arr.shape != (7,):
        raise ValueError(f"need 7 joint angles (rad), got {len(q)}")
    if not np.all(np.isfinite(q_arr)):
        raise ValueError(f"joint angles must be finite, got {q}")
    limits = _limits(limits_deg, model)
    state = model.compute(q_arr, dynamics=False)
    if swivel_singular(state.shoulder, state.elbow, state.wrist):
        raise ValueError("swivel angle undefined: wrist on the base axis or elbow stretched (q4 ~ 0)")
    psi = swivel_angle(state.shoulder, state.elbow, state.wrist)
    intervals = feasible_swivel_intervals(state_parameterization(model, state), limits)
    if not intervals:
        raise UnreachableError("pose unreachable within the joint limits: no feasible swivel angle")
    return {"psi": psi, "feasible": [[lo, hi] for lo, hi in intervals]}


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        result = swivel_range(args.q, args.limits_deg)
    except ValueError as exc:
        print(f"rcm-swivel-range: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
