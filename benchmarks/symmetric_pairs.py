"""Would a symmetric pair loop make pass 1 cheaper? A prototype, measured on a frozen flowing state.

    python benchmarks/symmetric_pairs.py            # Sim 10 at dp = 4 mm, t = 0.3 s
    python benchmarks/symmetric_pairs.py 0.0029

Two copies of pass 1's pair arithmetic (rates.density_strain_pass: eq. 3, the Rusanov term of
eq. 9, the velocity gradient L and the correction matrix M; fluid neighbours and walls alike, no
packing), on one thread, called alternately in one process so the VM's drift hits both:
- `gather`: as the engine does it, each target computes r_ij, F_ij, v_ij for every entry;
- `sym_pairs` + `sym_gather`: each fluid pair (i, j) is computed once, by its larger index, into
  one 48-byte record per entry (F, r, dx, dy, du, dv); the smaller index reads it back through a
  reverse-entry map (`build_rev`, once per list rebuild) with the signs flipped. Negation is
  exact, so the sums come out bit for bit the same (checked).
Prints the ms per call of each, their ratio, and the cost of building the map.
"""
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit
from engine_throughput import flowing_state      # benchmarks/ is on sys.path when run as a script
from mudflow_cli.config.case import load_case
from mudflow_cli.engine.kernel import kernel_f
from mudflow_cli.engine.flags import FASTMATH

ROOT = Path(__file__).resolve().parents[1]


@njit(cache=False, fastmath=FASTMATH, inline="always")
def density_terms(mj, vj, rhoi, rhoj, c, f, r, dx, dy, dux, duy):
    """(eq. 3 + 0.1 x eq. 9 pair term [kg/m^3/s], V_j F_ij): the pair's share of d rho_i/dt and
    the weight of its L and M terms."""
    return mj * f * (-dux * dx - duy * dy) + 0.1 * vj * c * (rhoi - rhoj) * f * r, vj * f


@njit(cache=False, inline="always")
def store(out, i, d, lxx, lxy, lyx, lyy, mxx, mxy, myy):
    """One target's sums: d rho/dt (eqs. 3, 9), L, M."""
    out[i, 0] = d
    out[i, 1] = lxx
    out[i, 2] = lxy
    out[i, 3] = lyx
    out[i, 4] = lyy
    out[i, 5] = mxx
    out[i, 6] = mxy
    out[i, 7] = myy


@njit(cache=False, fastmath=FASTMATH)
def gather(nfl, targets, start, nbr, x, y, u, v, rho, mass, vol, h, c, out):
    h2x4 = 4.0 * h * h
    for t in range(nfl):
        i = targets[t]
        xi = x[i]; yi = y[i]; ui = u[i]; vi = v[i]; rhoi = rho[i]
        d = 0.0; lxx = 0.0; lxy = 0.0; lyx = 0.0; lyy = 0.0; mxx = 0.0; mxy = 0.0; myy = 0.0
        for k in range(start[t], start[t + 1]):
            j = nbr[k]
            dx = xi - x[j]; dy = yi - y[j]
            r2 = dx * dx + dy * dy
            if r2 >= h2x4:
                continue
            r = math.sqrt(r2)
            f = kernel_f(r, h)
            dux = u[j] - ui; duy = v[j] - vi
            dd, vf = density_terms(mass[j], vol[j], rhoi, rho[j], c, f, r, dx, dy, dux, duy)
            d += dd
            lxx += vf * dux * dx; lxy += vf * dux * dy; lyx += vf * duy * dx; lyy += vf * duy * dy
            mxx -= vf * dx * dx; mxy -= vf * dx * dy; myy -= vf * dy * dy
        store(out, i, d, lxx, lxy, lyx, lyy, mxx, mxy, myy)


@njit(cache=False)
def build_rev(nfl, targets, start, nbr, pos):
    """rev[k] = the entry of i in j's list, for fluid j with j < i (else -1)."""
    rev = np.full(nbr.size, -1, np.int64)
    for t in range(nfl):
        i = targets[t]
        for k in range(start[t], start[t + 1]):
            j = nbr[k]
            tj = pos[j]
            if tj >= 0 and tj < nfl and j < i:
                for q in range(start[tj], start[tj + 1]):
                    if nbr[q] == i:
                        rev[k] = q
                        break
    return rev


@njit(cache=False, fastmath=FASTMATH)
def sym_pairs(nfl, targets, start, nbr, rev, x, y, u, v, h, P):
    h2x4 = 4.0 * h * h
    for t in range(nfl):
        i = targets[t]
        xi = x[i]; yi = y[i]; ui = u[i]; vi = v[i]
        for k in range(start[t], start[t + 1]):
            if rev[k] >= 0:
                continue                    # the other side computes this pair
            j = nbr[k]
            dx = xi - x[j]; dy = yi - y[j]
            r2 = dx * dx + dy * dy
            if r2 >= h2x4:
                P[k, 0] = 0.0
                continue
            r = math.sqrt(r2)
            P[k, 0] = kernel_f(r, h); P[k, 1] = r
            P[k, 2] = dx; P[k, 3] = dy; P[k, 4] = u[j] - ui; P[k, 5] = v[j] - vi


@njit(cache=False, fastmath=FASTMATH)
def sym_gather(nfl, targets, start, nbr, rev, rho, mass, vol, c, P, out):
    for t in range(nfl):
        i = targets[t]
        rhoi = rho[i]
        d = 0.0; lxx = 0.0; lxy = 0.0; lyx = 0.0; lyy = 0.0; mxx = 0.0; mxy = 0.0; myy = 0.0
        for k in range(start[t], start[t + 1]):
            q = rev[k]
            if q < 0:
                f = P[k, 0]
                if f == 0.0:
                    continue
                r = P[k, 1]; dx = P[k, 2]; dy = P[k, 3]; dux = P[k, 4]; duy = P[k, 5]
            else:
                f = P[q, 0]
                if f == 0.0:
                    continue
                r = P[q, 1]; dx = -P[q, 2]; dy = -P[q, 3]; dux = -P[q, 4]; duy = -P[q, 5]
            j = nbr[k]
            dd, vf = density_terms(mass[j], vol[j], rhoi, rho[j], c, f, r, dx, dy, dux, duy)
            d += dd
            lxx += vf * dux * dx; lxy += vf * dux * dy; lyx += vf * duy * dx; lyy += vf * duy * dy
            mxx -= vf * dx * dx; mxy -= vf * dx * dy; myy -= vf * dy * dy
        store(out, i, d, lxx, lxy, lyx, lyy, mxx, mxy, myy)


def frozen_state():
    """Sim 10 at dp = argv[1] (default 4 mm) advanced to t = 0.3 s and one step more, so that
    its lists and vol are fresh: the flowing state both prototypes time (lane_pairs.py too)."""
    dp = float(sys.argv[1]) if len(sys.argv) > 1 else 0.004
    case = load_case(ROOT / "configs" / "laigle-coussot.toml", {"numerics.dp": dp})
    e, _ = flowing_state(case, 0.3)
    e.next_dt(); e.step(e.next_dt().dt)
    return e


def main():
    e = frozen_state()
    nfl, targets, start, nbr = e.n_fluid_targets, e.targets, e.start, e.nbr
    pos = np.full(e.n, -1, np.int64); pos[targets] = np.arange(targets.size)
    x, y, u, v, rho, mass, vol = e.x, e.y, e.u, e.v, e.rho, e.mass, e.vol
    h, c = e.o.h, e.c
    build_rev(nfl, targets, start, nbr, pos)                # compiles
    t1 = time.perf_counter()
    rev = build_rev(nfl, targets, start, nbr, pos); t_rev = time.perf_counter() - t1
    n = nbr.size
    P = np.zeros((n, 6))
    a = np.zeros((e.n, 8)); b = np.zeros((e.n, 8))
    gather(nfl, targets, start, nbr, x, y, u, v, rho, mass, vol, h, c, a)
    sym_pairs(nfl, targets, start, nbr, rev, x, y, u, v, h, P)
    sym_gather(nfl, targets, start, nbr, rev, rho, mass, vol, c, P, b)
    print("entries", n, "fluid targets", nfl, "reverse-mapped entries", int((rev >= 0).sum()),
          "max |diff|", np.abs(a - b).max(), "bit-identical", np.array_equal(a, b))
    R = 200
    tg, ts = [], []
    for rep in range(6):
        s = time.perf_counter()
        for _ in range(R):
            gather(nfl, targets, start, nbr, x, y, u, v, rho, mass, vol, h, c, a)
        tg.append((time.perf_counter() - s) / R)
        s = time.perf_counter()
        for _ in range(R):
            sym_pairs(nfl, targets, start, nbr, rev, x, y, u, v, h, P)
            sym_gather(nfl, targets, start, nbr, rev, rho, mass, vol, c, P, b)
        ts.append((time.perf_counter() - s) / R)
    tg, ts = np.array(tg) * 1e3, np.array(ts) * 1e3
    print("gather ms/call", np.round(tg, 3), "sym ms/call", np.round(ts, 3))
    print(f"median ratio sym/gather {np.median(ts / tg):.3f} (pairwise {np.round(ts / tg, 3)}); "
          f"reverse map build {t_rev * 1e3:.2f} ms per list rebuild")


if __name__ == "__main__":
    main()
