"""Per-interval metrics of a run: Eq. 15-17 (rcm_surgery.core.metrics), swivel overshoot, ranges.

Times are integer ns after the operative switch, so interval membership is exact ([from, to)
half-open, the paper's "time < 105 s" / "time > 105 s"); every sample is used (no
downsampling here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rcm_surgery.analysis.errors import AnalysisError
from rcm_surgery.analysis.load import Recording, Swivel
from rcm_surgery.core.metrics import rcm_error, rcm_rmse, tool_tip_rmse

NS = 1_000_000_000
MM = 1000.0


@dataclass(frozen=True)
class Series:
    """A run's time series on the operative time axis (ns after the operative switch)."""

    operative_ns: int  # absolute stamp of the operative switch
    end_ns: int | None  # the "end" event, relative; None if the run has none
    tip_t: np.ndarray  # (m,) cycles with both an actual and a desired pose
    actual: np.ndarray  # (m, 3) X_P
    desired: np.ndarray  # (m, 3) X_Pd
    tool_t: np.ndarray  # (n,) every actual pose
    tool_positions: np.ndarray  # (n, 3)
    rcm: np.ndarray  # (n,) Eq. 16 E_Pt (m) w.r.t. the registered trocar
    swivel_t: np.ndarray  # (s,)
    psi: np.ndarray  # (s,) rad
    force: np.ndarray  # (s,) F_psi_z, N
    working: np.ndarray  # (s, 2) working limits in force at each swivel sample (NaN: none known)
    feasible: np.ndarray  # (s, k, 2) feasible intervals at each swivel sample (NaN-padded)
    overshoot: np.ndarray  # (s,) rad beyond the working limits, 0 inside, NaN without limits
    swivel_period: float  # s, median sample period of /swivel/state

    @property
    def tip_error(self) -> np.ndarray:
        """X_Pe = X_Pd - X_P (the paper's Fig. 10/13 convention)."""
        return self.desired - self.actual


def first_event(recording: Recording, message: str, after: int | None = None) -> int | None:
    """Stamp of the first event ``message`` (at or after ``after``), None if there is none."""
    return next(
        (e.stamp for e in recording.events if e.message == message and (after is None or e.stamp >= after)), None
    )


def match_stamps(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices (ia, ib) of equal stamps in two sorted unique stamp arrays (same control cycle)."""
    _, ia, ib = np.intersect1d(a, b, assume_unique=True, return_indices=True)
    return ia, ib


def as_of(reference: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Index of the latest ``reference`` stamp <= each ``query`` stamp (-1 before the first)."""
    return np.searchsorted(reference, query, side="right") - 1


def overshoot(psi: np.ndarray, working: np.ndarray) -> np.ndarray:
    """max(psi - psi_max_f, psi_min_f - psi, 0) per sample; NaN where the limits are unknown."""
    return np.maximum(np.maximum(psi - working[:, 1], working[:, 0] - psi), 0.0)


def _aligned_limits(recording: Recording, swivel: Swivel) -> tuple[np.ndarray, np.ndarray]:
    """Working (s, 2) and feasible (s, k, 2) limits in force at each swivel sample, NaN where unknown."""
    count, limits = len(swivel.stamps), recording.limits
    if limits is None:
        return np.full((count, 2), np.nan), np.full((count, 0, 2), np.nan)
    # Limits carry the stamp of their cycle's state; as-of also bridges a lost limits message.
    index = as_of(limits.stamps, swivel.stamps)
    known = index >= 0
    working = np.full((count, 2), np.nan)
    feasible = np.full((count, limits.feasible.shape[1], 2), np.nan)
    working[known] = limits.working[index[known]]
    feasible[known] = limits.feasible[index[known]]
    return working, feasible


def build_series(recording: Recording) -> Series:
    """Pair actual/desired poses by header stamp, Eq. 16 for every pose, limits for every swivel sample."""
    start = first_event(recording, "operative")
    if start is None:
        raise AnalysisError("the recording has no 'operative' event")
    end = first_event(recording, "end", after=start)
    tool, desired = recording.tool, recording.desired
    ia, ib = match_stamps(tool.stamps, desired.stamps)
    swivel = recording.swivel or Swivel(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0))
    working, feasible = _aligned_limits(recording, swivel)
    periods = np.diff(swivel.stamps) / NS
    return Series(
        operative_ns=start,
        end_ns=None if end is None else end - start,
        tip_t=tool.stamps[ia] - start,
        actual=tool.positions[ia],
        desired=desired.positions[ib],
        tool_t=tool.stamps - start,
        tool_positions=tool.positions,
        rcm=rcm_error(recording.trocar, tool.positions, tool.axes),
        swivel_t=swivel.stamps - start,
        psi=swivel.psi,
        force=swivel.force,
        working=working,
        feasible=feasible,
        overshoot=overshoot(swivel.psi, working),
        swivel_period=float(np.median(periods)) if len(periods) else math.nan,
    )


def _window(t: np.ndarray, start_ns: int, stop_ns: int | None) -> np.ndarray:
    return (t >= start_ns) & (t < stop_ns) if stop_ns is not None else t >= start_ns


def _range(values: np.ndarray) -> list[float] | None:
    finite = values[np.isfinite(values)]
    return [float(finite.min()), float(finite.max())] if len(finite) else None


def _swivel_metrics(series: Series, mask: np.ndarray) -> dict[str, Any]:
    beyond = series.overshoot[mask]
    beyond = beyond[np.isfinite(beyond)]
    worst = float(beyond.max()) if len(beyond) else None
    return {
        "swivel_overshoot_rad": worst,
        "swivel_overshoot_deg": None if worst is None else math.degrees(worst),
        # Samples beyond x the sample period: a gap in the recording is not counted as time beyond.
        "time_beyond_limits_s": float(np.count_nonzero(beyond > 0.0) * series.swivel_period) if len(beyond) else None,
        "psi_range_rad": _range(series.psi[mask]),
        "f_psi_z_range_n": _range(series.force[mask]),
    }


def interval_metrics(series: Series, label: str, start_s: float, stop_s: float | None) -> dict[str, Any]:
    """Eq. 15/17 RMSE, maxima and swivel figures of [start_s, stop_s) s after the operative switch.

    ``stop_s`` None: to the end of the recording. An interval without samples gets None values
    and ``missing`` True.
    """
    start_ns = round(start_s * NS)
    stop_ns = None if stop_s is None else round(stop_s * NS)
    tips = _window(series.tip_t, start_ns, stop_ns)
    poses = _window(series.tool_t, start_ns, stop_ns)
    swivel = _window(series.swivel_t, start_ns, stop_ns)
    actual, desired, rcm = series.actual[tips], series.desired[tips], series.rcm[poses]
    has_tips, has_rcm = bool(len(actual)), bool(len(rcm))
    return {
        "label": label,
        "from_s": start_s,
        "to_s": stop_s,
        "missing": not (has_tips or has_rcm or swivel.any()),
        "recorded_s": _range(series.tool_t[poses] / NS),  # first and last pose: shows a partly recorded interval
        "samples": {
            "tool_tip": len(actual),
            "rcm": len(rcm),
            "swivel": int(np.count_nonzero(swivel)),
        },
        "tool_tip_rmse_mm": tool_tip_rmse(actual, desired) * MM if has_tips else None,
        "tool_tip_max_mm": float(np.linalg.norm(actual - desired, axis=1).max()) * MM if has_tips else None,
        "rcm_rmse_mm": rcm_rmse(rcm) * MM if has_rcm else None,
        "rcm_max_mm": float(rcm.max()) * MM if has_rcm else None,
        **_swivel_metrics(series, swivel),
    }


def operative_metrics(series: Series) -> dict[str, Any]:
    """The whole operative phase: from the switch to the "end" event (or the end of the recording)."""
    stop = None if series.end_ns is None else series.end_ns / NS
    return interval_metrics(series, "operative phase", 0.0, stop)
