"""Would SIMD across targets make pass 1 cheaper? A prototype, measured on a frozen flowing state.

    python benchmarks/lane_pairs.py            # Sim 10 at dp = 4 mm, t = 0.3 s
    python benchmarks/lane_pairs.py 0.0029

The pair sums of pass 1 cannot be vectorised along one target's list without reordering its sum
(and mudsph keeps every sum's order: 1 and N threads, cached and fresh compiles give the same
bits; flags.py). Across targets they can: 8 targets side by side, one SIMD lane each, each lane
summing its own list in list order. This script lays the Verlet lists out that way (groups of
`LANES` consecutive fluid targets; slot s of lane l at lane_nbr[group start + s * LANES + l],
short lists padded with a ghost particle far away, whose terms are multiplied by 0), copies each
slot's neighbour data (x, y, u, v, rho, m, V) into one contiguous array once per call (the
gather that SIMD would otherwise need), and sums pass 1's terms (`symmetric_pairs.density_terms`:
eq. 3, the Rusanov term, L and M) lane by lane. Against `symmetric_pairs.gather` (the engine's
form) it prints: whether the sums are bit-identical, whether Numba's LLVM vectorised the lane
loop (packed square roots, vsqrtpd, in the assembly), the padding, and ms per call of each, on
one thread, called alternately.
"""
import math
import time

import numpy as np
from numba import njit
from symmetric_pairs import density_terms, frozen_state, gather   # benchmarks/ is on sys.path
from mudflow_cli.engine.kernel import kernel_f
from mudflow_cli.engine.flags import FASTMATH

LANES = 8                 # doubles per AVX-512 register
FIELDS = 7                # x, y, u, v, rho, m, V of the neighbour


def lane_lists(nfl, start, nbr, ghost):
    """(group start, slots per group, lane_nbr): the lists of fluid targets [0, nfl) in groups
    of LANES, interleaved slot by slot, each group padded to its longest list with `ghost`."""
    lens = np.diff(start[:nfl + 1])
    ngroups = (nfl + LANES - 1) // LANES
    slots = np.array([lens[g * LANES:(g + 1) * LANES].max() for g in range(ngroups)])
    gstart = np.concatenate([[0], np.cumsum(slots * LANES)])
    lane_nbr = np.full(gstart[-1], ghost, np.int64)
    for t in range(nfl):
        g, lane = divmod(t, LANES)
        lane_nbr[gstart[g] + lane + LANES * np.arange(lens[t])] = nbr[start[t]:start[t + 1]]
    return gstart, slots, lane_nbr


@njit(cache=False)
def copy_slots(lane_nbr, x, y, u, v, rho, mass, vol, lanes, q):
    """q[slot * FIELDS * lanes + field * lanes + lane] = the neighbour's field."""
    for k in range(lane_nbr.size):
        j = lane_nbr[k]
        s = k // lanes
        b = s * FIELDS * lanes + (k - s * lanes)
        q[b] = x[j]; q[b + lanes] = y[j]; q[b + 2 * lanes] = u[j]; q[b + 3 * lanes] = v[j]
        q[b + 4 * lanes] = rho[j]; q[b + 5 * lanes] = mass[j]; q[b + 6 * lanes] = vol[j]


@njit(cache=False, fastmath=FASTMATH)
def lane_sums(nfl, gstart, slots, targets, x, y, u, v, rho, q, h, c, lanes, out):
    """Pass 1's sums, `lanes` targets at a time; the lane count is an argument, so that LLVM's
    loop vectoriser (not the fully unrolled, SLP path) sees the lane loop."""
    h2x4 = 4.0 * h * h
    ti = np.empty(5 * lanes)
    acc = np.empty(8 * lanes)
    for g in range(slots.size):
        for lane in range(lanes):
            i = targets[min(g * lanes + lane, nfl - 1)]
            ti[lane] = x[i]; ti[lanes + lane] = y[i]; ti[2 * lanes + lane] = u[i]
            ti[3 * lanes + lane] = v[i]; ti[4 * lanes + lane] = rho[i]
        acc[:] = 0.0
        s0 = gstart[g] // lanes
        for s in range(s0, s0 + slots[g]):
            b = s * FIELDS * lanes
            for lane in range(lanes):
                dx = ti[lane] - q[b + lane]
                dy = ti[lanes + lane] - q[b + lanes + lane]
                r2 = dx * dx + dy * dy
                inside = 1.0 if r2 < h2x4 else 0.0
                r = math.sqrt(r2)
                f = kernel_f(r, h)
                dux = q[b + 2 * lanes + lane] - ti[2 * lanes + lane]
                duy = q[b + 3 * lanes + lane] - ti[3 * lanes + lane]
                dd, vf = density_terms(q[b + 5 * lanes + lane], q[b + 6 * lanes + lane],
                                       ti[4 * lanes + lane], q[b + 4 * lanes + lane], c, f, r,
                                       dx, dy, dux, duy)
                dd *= inside
                vf *= inside
                acc[lane] += dd
                acc[lanes + lane] += vf * dux * dx
                acc[2 * lanes + lane] += vf * dux * dy
                acc[3 * lanes + lane] += vf * duy * dx
                acc[4 * lanes + lane] += vf * duy * dy
                acc[5 * lanes + lane] -= vf * dx * dx
                acc[6 * lanes + lane] -= vf * dx * dy
                acc[7 * lanes + lane] -= vf * dy * dy
        for lane in range(lanes):
            t = g * lanes + lane
            if t < nfl:
                for m in range(8):
                    out[targets[t], m] = acc[m * lanes + lane]


def main():
    e = frozen_state()
    nfl, targets, start, nbr = e.n_fluid_targets, e.targets, e.start, e.nbr
    ghost = e.n                                  # one more particle, far from everything
    x, y = np.append(e.x, 1e9), np.append(e.y, 1e9)
    u, v, rho = np.append(e.u, 0.0), np.append(e.v, 0.0), np.append(e.rho, 1.0)
    mass, vol = np.append(e.mass, 0.0), np.append(e.vol, 0.0)
    h, c = e.o.h, e.c
    gstart, slots, lane_nbr = lane_lists(nfl, start, nbr, ghost)
    q = np.empty(lane_nbr.size * FIELDS)
    a = np.zeros((e.n + 1, 8)); b = np.zeros((e.n + 1, 8))

    def engine_form():
        gather(nfl, targets, start, nbr, x, y, u, v, rho, mass, vol, h, c, a)

    def lane_form():
        copy_slots(lane_nbr, x, y, u, v, rho, mass, vol, LANES, q)
        lane_sums(nfl, gstart, slots, targets, x, y, u, v, rho, q, h, c, LANES, b)

    engine_form(); lane_form()
    asm = next(iter(lane_sums.inspect_asm().values()))
    entries = start[nfl] - start[0]
    print(f"entries {entries}, lane slots {lane_nbr.size} (padding {lane_nbr.size / entries - 1:.1%}),"
          f" bit-identical {np.array_equal(a, b)}, vectorised: {asm.count('vsqrtpd')} vsqrtpd,"
          f" {asm.count('sqrtsd')} scalar sqrtsd in lane_sums")
    R = 200
    te, tl = [], []
    for _ in range(5):
        s = time.perf_counter()
        for _ in range(R):
            engine_form()
        te.append((time.perf_counter() - s) / R)
        s = time.perf_counter()
        for _ in range(R):
            lane_form()
        tl.append((time.perf_counter() - s) / R)
    te, tl = np.array(te) * 1e3, np.array(tl) * 1e3
    print("gather ms/call", np.round(te, 3), "lanes (copy + sums) ms/call", np.round(tl, 3))
    print(f"median ratio lanes/gather {np.median(tl / te):.3f}")


if __name__ == "__main__":
    main()
