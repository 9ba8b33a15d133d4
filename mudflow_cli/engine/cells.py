"""Cell list (counting sort) and Verlet neighbour lists with a skin.

Particles are binned into cells of sides >= rc = 2h + skin; each target particle gets the
list of neighbours within rc, stored CSR-style (start[t] .. start[t+1] in `nbr`). The list stays
valid until some particle has moved more than skin/2 since it was built (solver.py checks this),
so it is rebuilt every few tens of steps instead of searching every step. Nothing is O(N^2).

Targets are fluid particles (all neighbours: fluid and wall) and wall particles (fluid neighbours
only: the wall pressure of Adami et al. 2012 needs nothing else). Periodic directions use the
minimum-image convention and wrap the cell index.
"""

import numpy as np
from numba import njit, prange

from mudflow_cli.engine.flags import FASTMATH

FLUID = 0
WALL = 1
REMOVED = 2


@njit(cache=True, fastmath=FASTMATH, inline="always")
def min_image(dx, dy, per_x, per_y, lx, ly):
    """Pair offset (dx, dy) under the minimum-image convention of the periodic directions."""
    if per_x:
        dx -= lx * np.rint(dx / lx)
    if per_y:
        dy -= ly * np.rint(dy / ly)
    return dx, dy


@njit(cache=True)
def bin_particles(x, y, kind, xmin, ymin, cellx, celly, ncx, ncy):
    """Counting sort of live particles into cells. Returns (cell_start[ncx*ncy+1], order)."""
    n = x.size
    ncell = ncx * ncy
    counts = np.zeros(ncell + 1, np.int64)
    cell_of = np.empty(n, np.int64)
    for i in range(n):
        if kind[i] == REMOVED:
            cell_of[i] = -1
            continue
        cx = int((x[i] - xmin) / cellx)
        cy = int((y[i] - ymin) / celly)
        cx = min(max(cx, 0), ncx - 1)
        cy = min(max(cy, 0), ncy - 1)
        c = cy * ncx + cx
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    order = np.empty(counts[ncell], np.int64)
    cursor = counts[:ncell].copy()
    for i in range(n):
        c = cell_of[i]
        if c >= 0:
            order[cursor[c]] = i
            cursor[c] += 1
    return counts, order


@njit(cache=True, fastmath=FASTMATH)
def _scan(i, x, y, kind, cell_start, order, xmin, ymin, cellx, celly, ncx, ncy,
          per_x, per_y, lx, ly, rc2, out, pos):
    """Neighbours of particle i within sqrt(rc2); writes them at out[pos:] if out.size > 0.

    Returns the count. Wall particles only collect fluid neighbours.
    """
    xi = x[i]
    yi = y[i]
    wall_i = kind[i] == WALL
    cx = min(max(int((xi - xmin) / cellx), 0), ncx - 1)
    cy = min(max(int((yi - ymin) / celly), 0), ncy - 1)
    count = 0
    for oy in range(-1, 2):
        ky = cy + oy
        if per_y:
            ky = (ky + ncy) % ncy
        elif ky < 0 or ky >= ncy:
            continue
        for ox in range(-1, 2):
            kx = cx + ox
            if per_x:
                kx = (kx + ncx) % ncx
            elif kx < 0 or kx >= ncx:
                continue
            c = ky * ncx + kx
            for s in range(cell_start[c], cell_start[c + 1]):
                j = order[s]
                if j == i:
                    continue
                if wall_i and kind[j] != FLUID:
                    continue
                dx = xi - x[j]
                dy = yi - y[j]
                dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
                if dx * dx + dy * dy < rc2:
                    if out.size > 0:
                        out[pos + count] = j
                    count += 1
    return count


@njit(cache=True, parallel=True)
def build_neighbour_lists(targets, x, y, kind, xmin, ymin, cellx, celly, ncx, ncy,
                          per_x, per_y, lx, ly, rc):
    """CSR neighbour lists for `targets`: returns (start[ntargets+1], nbr)."""
    cell_start, order = bin_particles(x, y, kind, xmin, ymin, cellx, celly, ncx, ncy)
    nt = targets.size
    rc2 = rc * rc
    start = np.zeros(nt + 1, np.int64)
    empty = np.empty(0, np.int64)
    for t in prange(nt):
        start[t + 1] = _scan(targets[t], x, y, kind, cell_start, order, xmin, ymin, cellx, celly,
                             ncx, ncy, per_x, per_y, lx, ly, rc2, empty, 0)
    for t in range(nt):
        start[t + 1] += start[t]
    nbr = np.empty(start[nt], np.int64)
    for t in prange(nt):
        _scan(targets[t], x, y, kind, cell_start, order, xmin, ymin, cellx, celly,
              ncx, ncy, per_x, per_y, lx, ly, rc2, nbr, start[t])
    return start, nbr
