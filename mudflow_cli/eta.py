"""Progress arithmetic (no I/O): how far a run is, and when a campaign will be done.

- ``expected_end_time``: the simulated time (s) a run will stop at, as well as it is known now:
  once every gauge has been reached, the last arrival + ``run.stop_after_last_arrival``; before
  that, the time the front needs to reach the last gauge at its recent speed, + the same margin;
  never later than ``run.end_time`` (and ``run.end_time`` when the front is not moving).
- ``campaign_eta``: wall seconds until a campaign is done, from the *work* done so far. A run's
  work is its weight (``run_weight``: cost ~ particles x steps ~ dp^-3 / M, relative) times the
  fraction done (simulated time / expected end time); the measured cost of a unit of work
  (wall seconds spent / work done, over finished and running runs) prices the work left, shared
  by the workers. Counting finished runs instead would be wrong for campaigns whose runs differ
  in cost (dp, momentum formulation, runs that stop early).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["expected_end_time", "recent_front_speed", "RunWork", "campaign_eta", "run_weight"]

SPEED_WINDOW = 10          # samples over which the recent front speed is taken


def recent_front_speed(times, fronts, window: int = SPEED_WINDOW) -> float:
    """Front speed (m/s) over the last ``window`` sampling intervals (fewer if there are not
    that many finite samples); NaN with fewer than two."""
    t = np.asarray(times, dtype=float)
    f = np.asarray(fronts, dtype=float)
    ok = np.isfinite(t) & np.isfinite(f)
    t, f = t[ok], f[ok]
    if t.size < 2:
        return math.nan
    k = min(window, t.size - 1)
    span = t[-1] - t[-1 - k]
    return float((f[-1] - f[-1 - k]) / span) if span > 0 else math.nan


def expected_end_time(t: float, end_time: float, stop_after: float, last_gauge_x: float,
                      last_arrival: float = math.nan, front: float = math.nan,
                      front_speed: float = math.nan) -> float:
    """Simulated time (s) the run is expected to stop at, in [t, end_time] (module docstring).

    t: simulated time now (s); end_time, stop_after: run.end_time, run.stop_after_last_arrival
    (s); last_gauge_x: furthest gauge (m); last_arrival: the last arrival (s) once every gauge
    was reached, else NaN; front (m), front_speed (m/s): the front now and its recent speed.
    """
    if math.isfinite(last_arrival):
        estimate = last_arrival + stop_after
    elif math.isfinite(front) and math.isfinite(front_speed) and front_speed > 0:
        estimate = t + max(last_gauge_x - front, 0.0) / front_speed + stop_after
    else:
        estimate = end_time
    return float(min(max(estimate, t), end_time))


def run_weight(dp: float, mach: float = 0.2, dp_ref: float = 0.01, mach_ref: float = 0.2) -> float:
    """Relative cost of a run at particle spacing dp (m) and Mach number M (eq. 7): particles
    ~ dp^-2, steps ~ 1/(dp M) (the acoustic step h/c, c = sqrt(g H)/M, sets the step of the
    implicit viscous scheme; the explicit one's viscous limit makes fine runs dearer still)."""
    return (dp_ref / dp) ** 3 * (mach_ref / mach)


@dataclass
class RunWork:
    """One run of a campaign, as far as the ETA is concerned."""

    weight: float          # relative cost (run_weight)
    fraction: float        # 0..1: simulated time / expected end time (1 once finished)
    wall: float            # wall seconds spent on it so far
    measured: bool = True  # False: leave its wall time out of the cost estimate (a crash)


def campaign_eta(runs: list[RunWork], workers: int) -> float:
    """Wall seconds (estimate) until every run is finished; NaN before any work was measured.

    cost = sum(wall) / sum(weight x fraction) over the measured runs that did some work;
    ETA = max(cost x work left / min(workers, runs left), the longest single run's rest).
    """
    done = [r for r in runs if r.measured and r.fraction > 0 and r.wall > 0]
    work_done = sum(r.weight * min(r.fraction, 1.0) for r in done)
    left = [r for r in runs if r.fraction < 1.0]
    if not left:
        return 0.0
    if work_done <= 0:
        return math.nan
    cost = sum(r.wall for r in done) / work_done            # wall s per unit of work
    rests = [cost * r.weight * (1.0 - max(r.fraction, 0.0)) for r in left]
    parallel = max(1, min(int(workers), len(left)))
    return float(max(sum(rests) / parallel, max(rests)))
