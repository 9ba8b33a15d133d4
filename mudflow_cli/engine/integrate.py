"""Symplectic time integration and time-step control.

Position-Verlet (drift-kick-drift, one force evaluation per step, cf. Kajtar & Monaghan 2008):
    r* = r^n + dt/2 v^n,   rho* = rho^n + dt/2 (drho/dt)^(n-1/2)
    a^(n+1/2), (drho/dt)^(n+1/2) = forces(r*, v^n, rho*)
    v^(n+1) = v^n + dt a^(n+1/2),  rho^(n+1) = rho^n + dt (drho/dt)^(n+1/2),
    r^(n+1) = r* + dt/2 v^(n+1)
The velocity-dependent (viscous) terms see v^n, so that they are a forward-Euler update whose
stability limit is the usual dt <= 0.125 rho h^2 / eta; a half-kicked v* = v^n + dt/2 a^(n-1/2)
would halve that limit (its amplification matrix for a = lambda v is unstable beyond
|lambda dt| = 1), and the viscous limit is what sets the cost of every mud run.

Staggered density update (`numerics.density_update = "staggered"`, eq. L1): the density lives at
the middle of the steps and is advanced by the rate at v^n inside the force evaluation,
    rho^(n+1/2) = rho^(n-1/2) + (dt_(n-1) + dt_n)/2 (drho/dt)(r*, v^n),  a = a(r*, rho^(n+1/2)),
the leapfrog of the (rho, v) acoustic system: neutrally stable up to omega dt = 2. The predictor
update above computes both rates from v^n and predicts rho* with the previous step's rate; for
an undamped acoustic mode its amplification is the largest root of
lambda^3 - 2 lambda^2 + (1 + 3z/2) lambda - z/2 = 0, z = (omega dt)^2, which is > 1 for every
dt: the energy grows at about 0.25 omega dt per radian (1.0106 per step at omega dt = 0.2).
Density diffusion (eq. 9) or viscosity damps that; eq. 3 alone is unstable (docs/equations.md).

Time step: dt = min( C_ac h / (c + |v|max),  C_visc rho0 h^2 / eta_max,  C_f sqrt(h / |a|max) ),
eta_max the current maximum viscosity over live fluid particles. The viscous limit is divided by 3
for eq. 4, whose operator (eta/rho)(lap v + 2 grad div v) has eigenvalues up to 3x the Laplacian's
(a Poiseuille start-up goes unstable at C_visc = 0.125 with eq. 4, not at 0.06).

The kernels here are serial: a few microseconds of work per particle array, less than what a
parallel region costs on two threads once the pool's worker has gone to sleep between two
kernels (10-20 us, benchmarks/README.md "Parallel regions", 0.10.0). Element by element,
they give the same bits either way.
"""

import math

import numpy as np
from numba import njit

from mudflow_cli.engine.flags import FASTMATH

from mudflow_cli.engine.cells import FLUID, REMOVED, min_image

OK = 0
NAN = 1
DENSITY = 2
LEAK = 3


@njit(cache=True, fastmath=FASTMATH)
def predictor(nf, kind, x, y, u, v, rho, ax, ay, drho, dt, xs, ys, us, vs, rhos):
    """Half drift of positions and density; the viscous terms see v^n (us = u)."""
    half = 0.5 * dt
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        xs[i] = x[i] + half * u[i]
        ys[i] = y[i] + half * v[i]
        us[i] = u[i]
        vs[i] = v[i]
        rhos[i] = rho[i] + half * drho[i]


@njit(cache=True, fastmath=FASTMATH)
def corrector(nf, kind, xs, ys, u, v, rho, ax, ay, drho, dt, update_density, x, y):
    """Full kick of velocity and (predictor update) density, second half drift of positions."""
    half = 0.5 * dt
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        u[i] += dt * ax[i]
        v[i] += dt * ay[i]
        if update_density:
            rho[i] += dt * drho[i]
        x[i] = xs[i] + half * u[i]
        y[i] = ys[i] + half * v[i]


@njit(cache=True, fastmath=FASTMATH)
def advance_density(nf, kind, rho, drho, dt):
    """Staggered update: rho^(n+1/2) = rho^(n-1/2) + dt drho(v^n), in place (eq. L1)."""
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        rho[i] += dt * drho[i]


@njit(cache=True, fastmath=FASTMATH)
def implicit_rhs(nf, kind, u, v, ax, ay, avx, avy, dt, bx, by, gx, gy):
    """Right-hand side b = v^n + dt a_nv of the implicit viscous kick and its starting guess
    b + dt a_visc (a_visc of the previous step), implicit_viscosity.py eq. I1."""
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        bx[i] = u[i] + dt * ax[i]
        by[i] = v[i] + dt * ay[i]
        gx[i] = bx[i] + dt * avx[i]
        gy[i] = by[i] + dt * avy[i]


@njit(cache=True, fastmath=FASTMATH)
def add_viscous(nf, kind, avx, avy, ax, ay):
    """a = a_nv + A(w): the total acceleration of the step."""
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        ax[i] += avx[i]
        ay[i] += avy[i]


@njit(cache=True)
def wrap_periodic(nf, kind, x, y, per_x, per_y, x0, lx, y0, ly):
    """Bring fluid particles back into the periodic box."""
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        if per_x:
            x[i] = x0 + (x[i] - x0) % lx
        if per_y:
            y[i] = y0 + (y[i] - y0) % ly


@njit(cache=True)
def max_displacement2(nf, kind, x, y, xb, yb, per_x, per_y, lx, ly):
    """Largest squared displacement of a live fluid particle since (xb, yb)."""
    m = 0.0
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        dx = x[i] - xb[i]
        dy = y[i] - yb[i]
        dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
        d = dx * dx + dy * dy
        if d > m:
            m = d
    return m


@njit(cache=True)
def time_step(nf, kind, u, v, ax, ay, eta, h, c, rho0, cfl, viscous_cfl, force_cfl,
              viscous_factor):
    """(dt, dt_acoustic, dt_viscous, dt_force, vmax, eta_max) over live fluid particles."""
    v2 = 0.0
    a2 = 0.0
    emax = 0.0
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        s = u[i] * u[i] + v[i] * v[i]
        if s > v2:
            v2 = s
        s = ax[i] * ax[i] + ay[i] * ay[i]
        if s > a2:
            a2 = s
        if eta[i] > emax:
            emax = eta[i]
    vmax = math.sqrt(v2)
    dt_ac = cfl * h / (c + vmax)
    dt_visc = np.inf
    if emax > 0.0:
        dt_visc = viscous_factor * viscous_cfl * rho0 * h * h / emax
    dt_f = np.inf
    if a2 > 0.0:
        dt_f = force_cfl * math.sqrt(h / math.sqrt(a2))
    return min(dt_ac, dt_visc, dt_f), dt_ac, dt_visc, dt_f, vmax, emax


@njit(cache=True)
def outflow_and_check(nf, kind, x, y, u, v, rho, outflow_x, leak_xmin, leak_xmax, leak_ymin,
                      rho0, density_band):
    """Remove fluid beyond the open end; then look for trouble.

    Returns (removed, code, index): code OK, NAN (non-finite state), DENSITY (|rho/rho0 - 1| >
    band) or LEAK (a particle more than half a spacing through a wall), index the first culprit.
    """
    removed = 0
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        if x[i] > outflow_x:
            kind[i] = REMOVED
            removed += 1
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        if not (np.isfinite(x[i]) and np.isfinite(y[i]) and np.isfinite(u[i])
                and np.isfinite(v[i]) and np.isfinite(rho[i])):
            return removed, NAN, i
        if abs(rho[i] / rho0 - 1.0) > density_band:
            return removed, DENSITY, i
        if y[i] < leak_ymin or x[i] < leak_xmin or x[i] > leak_xmax:
            return removed, LEAK, i
    return removed, OK, -1
