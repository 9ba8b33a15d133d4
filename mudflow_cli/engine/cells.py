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
    """Counting sort of live particles into cells, fluid before walls within each cell.

    Returns (cell_start[ncx*ncy+1], fluid_end[ncx*ncy], order): the particles of cell c are
    order[cell_start[c]:cell_start[c+1]], its fluid ones order[cell_start[c]:fluid_end[c]].
    """
    n = x.size
    ncell = ncx * ncy
    counts = np.zeros(ncell + 1, np.int64)
    nfluid = np.zeros(ncell, np.int64)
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
        if kind[i] == FLUID:
            nfluid[c] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    order = np.empty(counts[ncell], np.int64)
    fluid_end = np.empty(ncell, np.int64)
    cursor_f = counts[:ncell].copy()
    cursor_w = counts[:ncell].copy()
    for c in range(ncell):
        fluid_end[c] = counts[c] + nfluid[c]
        cursor_w[c] = fluid_end[c]
    for i in range(n):
        c = cell_of[i]
        if c < 0:
            continue
        if kind[i] == FLUID:
            order[cursor_f[c]] = i
            cursor_f[c] += 1
        else:
            order[cursor_w[c]] = i
            cursor_w[c] += 1
    return counts, fluid_end, order


@njit(cache=True, fastmath=FASTMATH)
def _scan(i, x, y, kind, cell_start, fluid_end, order, xmin, ymin, cellx, celly, ncx, ncy,
          per_x, per_y, lx, ly, rc2, out, pos, cap):
    """Neighbours of particle i within sqrt(rc2), written at out[pos:pos + cap] while they fit.

    Returns the count (which may exceed cap). Wall particles only collect fluid neighbours, and
    only scan the fluid part of each cell.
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
            end = fluid_end[c] if wall_i else cell_start[c + 1]
            for s in range(cell_start[c], end):
                j = order[s]
                if j == i:
                    continue
                dx = xi - x[j]
                dy = yi - y[j]
                dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
                if dx * dx + dy * dy < rc2:
                    if count < cap:
                        out[pos + count] = j
                    count += 1
    return count


SLOTS = 96        # neighbour slots per target in the one-scan build (about 2x a full support)


@njit(cache=True, parallel=True)
def build_neighbour_lists(targets, x, y, kind, xmin, ymin, cellx, celly, ncx, ncy,
                          per_x, per_y, lx, ly, rc):
    """CSR neighbour lists for `targets`: returns (start[ntargets+1], nbr).

    One scan into SLOTS slots per target, then compaction; a target with more neighbours
    (a compressed or piled-up region) is scanned again into its place. The lists (and their
    order) are those of a two-scan count-then-fill build.
    """
    cell_start, fluid_end, order = bin_particles(x, y, kind, xmin, ymin, cellx, celly, ncx, ncy)
    nt = targets.size
    rc2 = rc * rc
    start = np.zeros(nt + 1, np.int64)
    slots = np.empty(nt * SLOTS, np.int64)
    for t in prange(nt):
        start[t + 1] = _scan(targets[t], x, y, kind, cell_start, fluid_end, order, xmin, ymin,
                             cellx, celly, ncx, ncy, per_x, per_y, lx, ly, rc2, slots,
                             t * SLOTS, SLOTS)
    counts = start[1:].copy()
    for t in range(nt):
        start[t + 1] += start[t]
    nbr = np.empty(start[nt], np.int64)
    for t in prange(nt):
        k = counts[t]
        p = start[t]
        if k <= SLOTS:
            q = t * SLOTS
            for m in range(k):
                nbr[p + m] = slots[q + m]
        else:
            _scan(targets[t], x, y, kind, cell_start, fluid_end, order, xmin, ymin, cellx,
                  celly, ncx, ncy, per_x, per_y, lx, ly, rc2, nbr, p, k)
    return start, nbr
