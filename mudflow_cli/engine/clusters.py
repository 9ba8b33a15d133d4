"""Cluster layout and cluster neighbour lists of the vector pair loops (simd.py, pairs.py).

The layout follows the cluster-pair scheme of GROMACS's nbnxm (Páll & Hess, CPC 2013) in 2D, with
one target particle against clusters of LANES neighbours:
- the particles of a set (the fluid, or the walls) are binned into columns of width
  cw = sqrt(LANES) dp along x and ordered by y within a column; every LANES consecutive particles
  of a column form a cluster (about sqrt(LANES) dp square), the last one of a column padded with
  fillers;
- a *padded* array holds one value per cluster slot (cluster c: slots c LANES .. c LANES + LANES - 1,
  one vector load); a filler slot (src = -1) holds a particle far away with zero mass and volume,
  whose every pair term is exactly zero;
- target t's list holds the clusters whose bounding box lay within rc = 2h (1 + skin) of the
  target when the list was built, column by column and, within a column, in cluster order. A
  particle within rc of the target lies in such a box, so the list is valid until some particle
  has moved half the skin (the engine's rebuild rule, solver.py).
The build is deterministic: count, prefix sum, fill, with no dependence on the thread count.
Periodic directions use the minimum image (the columns wrap in x).
"""

import math

import numpy as np
from numba import njit, prange

from mudflow_cli.engine.simd import LANES, vload, vrint

FAR = 1.0e6           # m: where a filler sits (every pair term with it is zero: its F, m, V are 0)
COLUMN_WIDTH = math.sqrt(LANES)      # dp: a cluster is about sqrt(LANES) x sqrt(LANES) spacings


def column_grid(lo, hi, dp, periodic, origin, length):
    """(x0, cw, ncol) of the columns covering [lo, hi] (non-periodic) or the periodic length."""
    cw = COLUMN_WIDTH * dp
    if periodic:
        ncol = max(1, int(length // cw))
        return float(origin), length / ncol, ncol
    x0 = lo - 1e-9
    return x0, cw, int((hi - x0) // cw) + 1


@njit(cache=True)
def column_of(x, x0, cw, ncol, periodic):
    """Column index of x (wrapped when periodic, clipped otherwise)."""
    c = int(math.floor((x - x0) / cw))
    if periodic:
        c %= ncol
    elif c < 0:
        c = 0
    elif c >= ncol:
        c = ncol - 1
    return c


@njit(cache=True)
def columns_of(x, index, x0, cw, ncol, periodic):
    """Column index of every particle x[index[k]]."""
    out = np.empty(index.size, np.int64)
    for k in range(index.size):
        out[k] = column_of(x[index[k]], x0, cw, ncol, periodic)
    return out


@njit(cache=True)
def build_layout(order, col, ncol, n_particles, x, y):
    """Clusters of the particles `order` (sorted by column, then y: the clusters of a column
    are then in y order, each box's top at or below the next box's bottom), col[k] the column of
    order[k]. Returns (src[slots]: particle of each slot or -1, slot[n_particles]: slot of each
    particle or -1, col_start[ncol + 1]: the clusters of each column, bounding boxes bx0, bx1,
    by0, by1 [m] per cluster)."""
    counts = np.zeros(ncol, np.int64)
    for k in range(order.size):
        counts[col[k]] += 1
    col_start = np.zeros(ncol + 1, np.int64)
    for c in range(ncol):
        col_start[c + 1] = col_start[c] + (counts[c] + LANES - 1) // LANES
    ncl = col_start[ncol]
    src = np.full(ncl * LANES, -1, np.int64)
    slot = np.full(n_particles, -1, np.int64)
    cursor = col_start[:ncol] * LANES
    for k in range(order.size):
        c = col[k]
        s = cursor[c]
        src[s] = order[k]
        slot[order[k]] = s
        cursor[c] = s + 1
    bx0 = np.empty(ncl)
    bx1 = np.empty(ncl)
    by0 = np.empty(ncl)
    by1 = np.empty(ncl)
    for cl in range(ncl):
        i = src[cl * LANES]                 # the first slot of a cluster is never a filler
        xa = x[i]
        xb = x[i]
        ya = y[i]
        yb = y[i]
        for s in range(cl * LANES + 1, (cl + 1) * LANES):
            j = src[s]
            if j < 0:
                break
            xa = min(xa, x[j])
            xb = max(xb, x[j])
            ya = min(ya, y[j])
            yb = max(yb, y[j])
        bx0[cl] = xa
        bx1[cl] = xb
        by0[cl] = ya
        by1[cl] = yb
    return src, slot, col_start, bx0, bx1, by0, by1


@njit(cache=True, inline="always")
def _first_at_least(a, lo, hi, value):
    """The first k in [lo, hi) with a[k] >= value (hi if none), a[lo:hi] nondecreasing: a binary
    search (the box tops by1 of a column's clusters, in y order; a list's clusters, in cluster
    order)."""
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < value:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _scan(xi, yi, rc, col_start, bx0, bx1, by0, by1, x0, cw, ncol, per_x, per_y, lx, ly,
          out, pos, cap):
    """Clusters within rc of (xi, yi): counted, and written at out[pos:pos + cap] while they
    fit. Within a
    column the clusters are in y order, so (unless y is periodic) only those from the first
    whose box reaches yi - rc up to the last that starts below yi + rc are tested."""
    lo = int(math.floor((xi - rc - x0) / cw))
    hi = int(math.floor((xi + rc - x0) / cw))
    if per_x:
        if hi - lo + 1 >= ncol:
            lo = 0
            hi = ncol - 1
    else:
        lo = max(lo, 0)
        hi = min(hi, ncol - 1)
    rc2 = rc * rc
    n = 0
    for cc in range(lo, hi + 1):
        c = cc % ncol if per_x else cc
        first = col_start[c]
        if not per_y:
            first = _first_at_least(by1, first, col_start[c + 1], yi - rc)
        for cl in range(first, col_start[c + 1]):
            if not per_y and by0[cl] > yi + rc:
                break
            dx = xi - 0.5 * (bx0[cl] + bx1[cl])
            dy = yi - 0.5 * (by0[cl] + by1[cl])
            if per_x:
                dx -= lx * np.rint(dx / lx)
            if per_y:
                dy -= ly * np.rint(dy / ly)
            ex = max(abs(dx) - 0.5 * (bx1[cl] - bx0[cl]), 0.0)
            ey = max(abs(dy) - 0.5 * (by1[cl] - by0[cl]), 0.0)
            if ex * ex + ey * ey < rc2:
                if n < cap:
                    out[pos + n] = cl
                n += 1
    return n


SLOTS = 48            # list slots per target in the one-scan build (about 3x a flowing layer's)


@njit(cache=True, parallel=True)
def build_cluster_lists(tx, ty, rc, col_start, bx0, bx1, by0, by1, x0, cw, ncol, per_x, per_y,
                        lx, ly):
    """CSR lists (start[targets + 1], clusters) of the clusters within rc of each target
    position (tx[t], ty[t]). One scan into SLOTS slots per target, prefix sum, compaction; a
    target with more clusters (a compressed or piled-up region) is scanned again into its place.
    The lists are those of a count-then-fill build."""
    nt = tx.size
    start = np.zeros(nt + 1, np.int64)
    slots = np.empty(nt * SLOTS, np.int64)
    for t in prange(nt):
        start[t + 1] = _scan(tx[t], ty[t], rc, col_start, bx0, bx1, by0, by1, x0, cw, ncol,
                             per_x, per_y, lx, ly, slots, t * SLOTS, SLOTS)
    counts = start[1:].copy()
    for t in range(nt):
        start[t + 1] += start[t]
    out = np.empty(start[nt], np.int64)
    for t in prange(nt):
        k = counts[t]
        p = start[t]
        if k <= SLOTS:
            q = t * SLOTS
            for m in range(k):
                out[p + m] = slots[q + m]
        else:
            _scan(tx[t], ty[t], rc, col_start, bx0, bx1, by0, by1, x0, cw, ncol, per_x, per_y,
                  lx, ly, out, p, k)
    return start, out


@njit(cache=True, inline="always")
def _entry_of(ff_cl, lo, hi, sorted_list, cl):
    """The entry of cluster cl in the list ff_cl[lo:hi] (-1 if absent): a binary search where
    the list is in cluster order (every list but those that wrap around a periodic x), a scan
    otherwise."""
    if sorted_list:
        q = _first_at_least(ff_cl, lo, hi, cl)
        return q if q < hi and ff_cl[q] == cl else -1
    for q in range(lo, hi):
        if ff_cl[q] == cl:
            return q
    return -1


SWEEP_PARTS = 8       # reverse_entries' sweep: ranges of clusters swept in parallel (fixed)


@njit(cache=True, parallel=True)
def _reverse_by_sweep(target_of, fsrc, ff_start, ff_cl, rev):
    """reverse_entries where every list is in cluster order (no periodic wrap): a sweep over the
    clusters cj in order, in SWEEP_PARTS ranges of clusters side by side. For each particle j of
    cj and each entry q of its list whose cluster ci comes before cj, the entry of cj in the list
    of each particle i of ci is found by a pointer per target that only moves forward (cj
    grows; set by one binary search where a range first meets the target): no search per pair.
    Each element of rev belongs to one cj, so to one range: one writer."""
    ncl = fsrc.size // LANES
    nt = ff_start.size - 1
    for part in prange(SWEEP_PARTS):
        first = part * ncl // SWEEP_PARTS
        ptr = np.full(nt, -1, np.int64)         # each target: its first entry not before cj
        for cj in range(first, (part + 1) * ncl // SWEEP_PARTS):
            for ln in range(LANES):
                j = fsrc[cj * LANES + ln]
                if j < 0 or target_of[j] < 0:
                    continue
                tj = target_of[j]
                for q in range(ff_start[tj], ff_start[tj + 1]):
                    ci = ff_cl[q]
                    if ci >= cj:
                        break                   # in cluster order: the rest come after
                    for li in range(LANES):
                        i = fsrc[ci * LANES + li]
                        if i < 0 or target_of[i] < 0:
                            continue
                        ti = target_of[i]
                        end = ff_start[ti + 1]
                        p = ptr[ti]
                        if p < 0:
                            p = _first_at_least(ff_cl, ff_start[ti], end, first)
                        while p < end and ff_cl[p] < cj:
                            p += 1
                        ptr[ti] = p
                        if p < end and ff_cl[p] == cj:
                            rev[p * LANES + ln] = q * LANES + li


@njit(cache=True, parallel=True)
def reverse_entries(n_fluid, targets, fslot, fsrc, ff_start, ff_cl, sweep=True):
    """Where each fluid pair sits in the other particle's list, for the pairs computed once
    (rates.pair_viscosity_pass): for fluid target t (particle i, cluster ci = fslot[i] // LANES)
    and each entry k whose cluster cj comes after ci, rev[k LANES + l] is the flat index
    q LANES + (fslot[i] mod LANES) of i in the entry q of ci in the list of the particle at
    lane l of cj; -1 for a filler, for every other entry, and where that list lacks ci (then the
    pair lies beyond the support: a particle within 2h of a target is in its list, see the
    module's docstring). Built per cluster ci: its targets' lists are walked together in cluster
    order, so the LANES entries of ci in the lists of cj's particles are looked up once per
    cluster pair, not once per target. Deterministic: each t's entries are written by its
    cluster only. Where every list is in cluster order (sweep=True, no periodic wrap) the same
    map comes from `_reverse_by_sweep`, without the searches (Sim 10 at 2.9 mm: 1.00 against
    1.55 ms on one thread, 0.71 against 0.96 ms on two)."""
    target_of = np.full(fslot.size, -1, np.int64)
    for t in range(n_fluid):
        target_of[targets[t]] = t
    ordered = np.ones(n_fluid, np.bool_)        # lists in cluster order (binary search)
    for t in prange(n_fluid):
        for k in range(ff_start[t] + 1, ff_start[t + 1]):
            if ff_cl[k] <= ff_cl[k - 1]:
                ordered[t] = False
                break
    rev = np.full(ff_cl.size * LANES, -1, np.int64)
    if sweep and ordered.all():
        _reverse_by_sweep(target_of, fsrc, ff_start[:n_fluid + 1], ff_cl, rev)
        return rev
    ncl = fsrc.size // LANES
    ptrs = np.zeros((ncl, LANES), np.int64)     # per cluster ci, each lane's target: next entry,
    ends = np.zeros((ncl, LANES), np.int64)     # end, and ci's entry in cj's lists (rows of one
    qs = np.empty((ncl, LANES), np.int64)       # allocation: none inside the parallel loop)
    for ci in prange(ncl):
        ptr = ptrs[ci]
        end = ends[ci]
        q = qs[ci]
        for li in range(LANES):
            i = fsrc[ci * LANES + li]
            if i >= 0 and target_of[i] >= 0:
                ptr[li] = ff_start[target_of[i]]
                end[li] = ff_start[target_of[i] + 1]
        while True:
            cj = -1                             # the smallest cluster at the lists' heads
            for li in range(LANES):
                if ptr[li] < end[li] and (cj < 0 or ff_cl[ptr[li]] < cj):
                    cj = ff_cl[ptr[li]]
            if cj < 0:
                break
            if cj > ci:
                for ln in range(LANES):
                    j = fsrc[cj * LANES + ln]
                    q[ln] = -1
                    if j >= 0:
                        tj = target_of[j]
                        q[ln] = _entry_of(ff_cl, ff_start[tj], ff_start[tj + 1], ordered[tj],
                                          ci)
            for li in range(LANES):
                if ptr[li] < end[li] and ff_cl[ptr[li]] == cj:
                    if cj > ci:
                        k = ptr[li]
                        for ln in range(LANES):
                            if q[ln] >= 0:
                                rev[k * LANES + ln] = q[ln] * LANES + li
                    ptr[li] += 1
    return rev


@njit(cache=True)
def cluster_order(col, y, max_moves):
    """The permutation np.lexsort((y, col)) gives (by column, then by y; stable), by insertion
    sort from the current order: O(n + moves), since the particles were in that order at the
    last rebuild and have moved little. Returns (perm, ok); not ok (perm unusable) past
    max_moves moves or with a non-finite y, where the caller sorts."""
    n = col.size
    perm = np.arange(n)
    for k in range(n):
        if not math.isfinite(y[k]):
            return perm, False
    moves = 0
    for k in range(1, n):
        p = perm[k]
        c = col[p]
        yp = y[p]
        m = k - 1
        while m >= 0 and (col[perm[m]] > c or (col[perm[m]] == c and y[perm[m]] > yp)):
            perm[m + 1] = perm[m]
            m -= 1
            moves += 1
        if moves > max_moves:
            return perm, False
        perm[m + 1] = p
    return perm, True


@njit(cache=True)
def permute(a, perm):
    """a[:n] = a[:n][perm], n = perm.size, in place."""
    tmp = a[:perm.size].copy()
    for k in range(perm.size):
        a[k] = tmp[perm[k]]


@njit(cache=True)
def gather(src, a, out, fill):
    """out[s] = a[src[s]] for every slot, `fill` for the fillers. Serial: a few thousand copies
    cost less than starting the threads."""
    for s in range(src.size):
        j = src[s]
        out[s] = a[j] if j >= 0 else fill


@njit(cache=True, error_model="numpy", inline="always")
def lane_offsets(xi, yi, px, py, s0, box):
    """(dx, dy, r^2) from the cluster at padded slot s0 (positions px, py) to (xi, yi), as simd
    vectors, under the minimum image of the periodic directions (cells.min_image, lane by lane)."""
    dx = xi - vload(px, s0)
    dy = yi - vload(py, s0)
    if box.per_x:
        dx = dx - box.lx * vrint(dx / box.lx)
    if box.per_y:
        dy = dy - box.ly * vrint(dy / box.ly)
    return dx, dy, dx * dx + dy * dy
