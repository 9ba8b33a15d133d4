"""Front tracking: where the flow front is along the bed, and how fast it moves (docs/gauges.md).

The front position at time t is the furthest point x of a fixed grid along the bed (x = 0, 1 mm,
2 mm, ... from the gate, up to the end of the flume) where the gauge depth (gauges.py: the
kernel-interpolated free-surface depth) is >= the gauge threshold. So front(t) = x exactly when
a gauge at x would just have seen the front arrive; the grid does not depend on dp. NaN when no
grid point reads that depth (no fluid deep enough at or beyond the gate).

The front velocity is the centred difference of the front position over the neighbouring
samples, (f[i+1] - f[i-1]) / (t[i+1] - t[i-1]), one-sided at the two ends (over at least half a
sampling interval: the last sample, taken when the run stops, can be a few steps after the one
before it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mudflow_cli.gauges import gauge_depths_kernel

__all__ = ["FRONT_SPACING", "front_position", "front_position_kernel", "front_velocity"]

FRONT_SPACING = 1e-3   # m: spacing of the grid along the bed on which the front is found


@njit(cache=True)
def front_position_kernel(x, y, volume, active, h, dp, threshold, spacing, x_end):
    """Furthest grid point i * spacing in [0, x_end] (m) with gauge depth >= threshold (m);
    NaN if none. Scans the grid downward from the furthest particle + 2h, skipping points with
    no particle within 2h (their depth is 0), so it costs a few gauge readings per call."""
    n = x.shape[0]
    support = 2.0 * h
    xmax = -1.0e300
    for j in range(n):
        if active[j] and x[j] > xmax:
            xmax = x[j]
    top = min(xmax + support, x_end)
    if top < 0.0:
        return math.nan
    npoint = int(math.floor(top / spacing + 1e-9)) + 1      # 1e-9: x_end on the grid counts
    near = np.zeros(npoint, dtype=np.bool_)
    for j in range(n):
        if not active[j]:
            continue
        lo = max(0, int(math.ceil((x[j] - support) / spacing - 1e-9)))
        hi = min(npoint - 1, int(math.floor((x[j] + support) / spacing + 1e-9)))
        for i in range(lo, hi + 1):
            near[i] = True
    probe = np.empty(1)
    for i in range(npoint - 1, -1, -1):
        if not near[i]:
            continue
        probe[0] = i * spacing
        if gauge_depths_kernel(x, y, volume, active, probe, h, dp)[0] >= threshold:
            return i * spacing
    return math.nan


def front_position(x, y, volume, active, h: float, dp: float, threshold: float, x_end: float,
                   spacing: float = FRONT_SPACING) -> float:
    """Front position (m along the bed from the gate) from the FLUID particles; NaN if none.

    x, y (m), volume = m/rho (m^2), active (bool): (N,) arrays in the bed frame; h, dp (m) as
    for gauges.gauge_depths; threshold: depth (m) that counts as arrival; x_end: the last grid
    point (m, the end of the flume); spacing: grid spacing (m).
    """
    if not (spacing > 0.0 and threshold > 0.0):
        raise ValueError(f"front_position: spacing and threshold must be > 0, got {spacing}, {threshold}")
    return float(front_position_kernel(
        np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(y, dtype=np.float64),
        np.ascontiguousarray(volume, dtype=np.float64), np.ascontiguousarray(active, dtype=np.bool_),
        float(h), float(dp), float(threshold), float(spacing), float(x_end)))


def front_velocity(times, positions) -> np.ndarray:
    """Front velocity (m/s) at each sample: centred difference of positions (m) over times (s,
    increasing), one-sided at the ends (to the nearest sample at least half the median interval
    away); NaN where a position used is NaN, and for fewer than 2 samples."""
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    f = np.asarray(positions, dtype=np.float64).reshape(-1)
    if t.shape != f.shape:
        raise ValueError(f"front_velocity: {t.shape[0]} times but {f.shape[0]} positions")
    v = np.full(t.shape, np.nan)
    if t.size < 2:
        return v
    v[1:-1] = (f[2:] - f[:-2]) / (t[2:] - t[:-2])
    # the ends: to the nearest sample at least half a typical interval away (the stop sample
    # may come a few steps after the last grid sample, and a difference over those few steps
    # is noise)
    gap = 0.5 * float(np.median(np.diff(t))) * (1.0 - 1e-9)      # 1e-9: round-off of t
    first = int(np.searchsorted(t, t[0] + gap))
    last = int(np.searchsorted(t, t[-1] - gap, side="right")) - 1
    first, last = min(max(first, 1), t.size - 1), max(min(last, t.size - 2), 0)
    v[0] = (f[first] - f[0]) / (t[first] - t[0])
    v[-1] = (f[-1] - f[last]) / (t[-1] - t[last])
    return v
