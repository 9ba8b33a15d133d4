"""The two fused pair loops of one force evaluation (gather form: each fluid particle sums over
its neighbour list, so threads never write to the same place and 1 or N threads give the same
bits).

Pass 1, `density_strain_pass`: d rho/dt (eq. 3, eq. 9), the velocity gradient, the shear rate and
viscosity (eq. 2) and, for eq. 5, the deviatoric stress; packs the pairs inside the kernel
support with their F_ij (groups.Near), over which every later pair loop of the step runs.
Pass 2, `momentum_pass`: pressure + viscous (eq. 4 | 5 | 6) + artificial viscosity (eq. 8) +
walls (Morris particles or Monaghan–Kajtar forces) + gravity.
"""

import math

from numba import njit, prange

from mudflow_cli.engine.flags import FASTMATH

from mudflow_cli.engine.boundary import (WALL_ADAMI, monaghan_kajtar_pair, wall_theta,
                                         wall_velocity)
from mudflow_cli.engine.cells import WALL, min_image
from mudflow_cli.engine.continuity import continuity_pair, rusanov_pair
from mudflow_cli.engine.implicit_viscosity import implicit_pair
from mudflow_cli.engine.kernel import kernel_f
from mudflow_cli.engine.momentum import (CLEARY, MORRIS, STRESS, artificial_viscosity_pair,
                                         cleary_pair, morris_pair, pressure_pair, stress_pair)
from mudflow_cli.engine.rheology import hb_viscosity, shear_rate

BOUNDARY_MORRIS = 0
BOUNDARY_MONAGHAN = 1
SURFACE_SUPPORT = 0.8
IMPEDANCE_NONE = 0         # wall pressure additions for an approaching particle (boundary.py)
IMPEDANCE_ACOUSTIC = 1     # rho c |v_n|
IMPEDANCE_LIMITED = 2      # rho min(3 |v_n|, c) |v_n|      # support = tr(M)/2 below this: the kernel is cut by a free surface


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def density_strain_pass(pairs, box, walls, model, x, y, u, v, rho, mass, vol, near_end, near_nbr,
                        near_f, drho, eta, txx, txy, tyy, support):
    """Pass 1 over the fluid targets of `pairs` (groups.py). Writes the fields of groups.Near
    (near_end, near_nbr, near_f: the entries with r < 2h and their F_ij, in list order), drho,
    eta and (eq. 5) tau = (txx, txy, tyy); support = tr(M)/2.

    The Near arrays are separate arguments, not the group: with an array unpacked from a tuple
    argument, Numba 0.68.1 drops the store near_end[t] = m of a value carried through the loop
    body (the caller's array stays zero; test_near_pairs_are_the_list_entries_inside_the_support).

    vol = m / rho per particle (walls: m / rho_wall), see `particle_terms`.
    (model.hydro_x, model.hydro_y) = rho0 g / c^2 (zero for eq. 9 as printed), see continuity.py.
    With model.correct_gradient the velocity gradient is renormalised, L <- L M^-1 with
    M = -sum_j V_j r_ij (x) grad_i W_ij (Bonet & Lok 1999), exact for any linear velocity field
    even where the kernel is truncated (free surface); left uncorrected where det M <= 0.05
    (a particle with almost no neighbours).
    """
    targets, start, nbr = pairs.targets, pairs.start, pairs.nbr
    per_x, per_y, lx, ly = box
    kind, wnx, wny, woff = walls.kind, walls.nx, walls.ny, walls.off
    rho_wall, u_wall, v_wall = walls.rho, walls.u, walls.v
    h = model.h
    c = model.c
    rusanov_coef = model.rusanov
    hydro_x = model.hydro_x
    hydro_y = model.hydro_y
    boundary = model.boundary
    wall_mode = model.wall_mode
    theta_max = model.theta_max
    K = model.K
    n_index = model.n_index
    tau_c = model.tau_c
    B = model.B
    eta_cap = model.eta_cap
    momentum = model.momentum
    correct_gradient = model.correct_gradient
    h2x4 = 4.0 * h * h
    for t in prange(pairs.n_fluid):
        i = targets[t]
        xi = x[i]
        yi = y[i]
        ui = u[i]
        vi = v[i]
        rhoi = rho[i]
        d = 0.0
        lxx = 0.0
        lxy = 0.0
        lyx = 0.0
        lyy = 0.0
        mxx = 0.0
        mxy = 0.0
        myy = 0.0
        m = start[t]                    # next slot of the packed pairs
        for k in range(start[t], start[t + 1]):
            j = nbr[k]
            dx = xi - x[j]
            dy = yi - y[j]
            dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
            r2 = dx * dx + dy * dy
            if r2 >= h2x4:                  # in the Verlet skin, outside the support
                continue
            r = math.sqrt(r2)
            f = kernel_f(r, h)
            near_nbr[m] = j
            near_f[m] = f
            m += 1
            mj = mass[j]
            if kind[j] == WALL:
                if boundary != BOUNDARY_MORRIS:
                    continue
                # continuity sees the wall's own (zero) velocity
                d += continuity_pair(mj, ui, vi, dx, dy, f)
                if wall_mode == WALL_ADAMI:
                    ujv = u_wall[j]
                    vjv = v_wall[j]
                else:
                    ujv, vjv = wall_velocity(wall_mode, theta_max, wnx[j], wny[j], woff[j],
                                             x[j], y[j], xi, yi, ui, vi)
                rhoj = rho_wall[j]
            else:
                rhoj = rho[j]
                ujv = u[j]
                vjv = v[j]
                d += continuity_pair(mj, ui - ujv, vi - vjv, dx, dy, f)
            vj = vol[j]
            if rusanov_coef > 0.0:
                d += rusanov_coef * rusanov_pair(vj, rhoi, rhoj, c, r, f,
                                                 hydro_x * dx + hydro_y * dy)
            vf = vj * f
            dux = ujv - ui
            duy = vjv - vi
            lxx += vf * dux * dx
            lxy += vf * dux * dy
            lyx += vf * duy * dx
            lyy += vf * duy * dy
            mxx -= vf * dx * dx
            mxy -= vf * dx * dy
            myy -= vf * dy * dy
        drho[i] = d
        support[i] = 0.5 * (mxx + myy)
        if correct_gradient:
            det = mxx * myy - mxy * mxy
            if det > 0.05:
                # L <- L M^-1, M = -sum V_j r_ij (x) grad W_ij: exact for linear velocity fields
                ixx = myy / det
                ixy = -mxy / det
                iyy = mxx / det
                lxx, lxy = lxx * ixx + lxy * ixy, lxx * ixy + lxy * iyy
                lyx, lyy = lyx * ixx + lyy * ixy, lyx * ixy + lyy * iyy
        g = shear_rate(lxx, lxy, lyx, lyy)
        e = hb_viscosity(g, K, n_index, tau_c, B, eta_cap)
        eta[i] = e
        if momentum == STRESS:
            txx[i] = e * (lxx - lyy)          # 2 eta D'_xx
            txy[i] = e * (lxy + lyx)          # 2 eta D'_xy
            tyy[i] = -e * (lxx - lyy)
        near_end[t] = m


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def particle_terms(n_fluid, walls, model, rho, mass, vol, irho, prho2):
    """Per-particle factors of the pair terms, so the pair loops never divide by a density:
    vol = m / rho, irho = 1 / rho, prho2 = p / rho^2 (fluid from eq. 7, walls from the wall pass:
    walls.rho, walls.p).
    """
    rho0 = model.rho0
    c2 = model.c * model.c
    rho_wall, p_wall = walls.rho, walls.p
    n = rho.size
    for i in prange(n):
        if i < n_fluid:
            r = rho[i]
            p = c2 * (r - rho0)
        else:
            r = rho_wall[i]
            p = p_wall[i]
        ir = 1.0 / r
        vol[i] = mass[i] * ir
        irho[i] = ir
        prho2[i] = p * ir * ir


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def momentum_pass(pairs, box, walls, model, x, y, u, v, mass, irho, prho2, support, eta, txx, txy,
                  tyy, near, viscous, op, ax, ay):
    """Pass 2 over the pairs of `near` (groups.Near, written by pass 1) of each fluid target of
    `pairs` (groups.py): total acceleration (ax, ay) of each fluid particle. Without `viscous`
    the viscous terms (eqs. 4, 5, 6, and the Monaghan–Kajtar friction) are left out, for the
    implicit viscous step (implicit_viscosity.py), whose frozen operator `op` (groups.Operator:
    pair coefficients s_ij and wall factors 1 + theta' per `near` slot, diagonal blocks of -A)
    is written instead, from the same pair quantities. With
    model.impedance a Morris wall particle adds the acoustic (Riemann) pressure
    rho_i c max(0, -v_i . n) of a fluid particle approaching the wall to its pressure
    (boundary.py, eq. W2)."""
    targets, start = pairs.targets, pairs.start
    near_end, near_nbr, near_f = near
    per_x, per_y, lx, ly = box
    kind, wnx, wny, woff = walls.kind, walls.nx, walls.ny, walls.off
    u_wall, v_wall = walls.u, walls.v
    coef, wfac, pxx, pxy, pyy = op
    h = model.h
    c = model.c
    rho0 = model.rho0
    gx = model.gx
    gy = model.gy
    alpha = model.alpha
    beta = model.beta
    momentum = model.momentum
    boundary = model.boundary
    wall_mode = model.wall_mode
    theta_max = model.theta_max
    mk_k_over_beta = model.mk_k_over_beta
    impedance = model.impedance
    eps = 0.01 * h * h          # eq. 8, where 1/r^2 is singular
    eps_visc = 1e-6 * h * h     # eqs. 4, 6: F r^2 is regular at r = 0 (see momentum.py)
    for t in prange(pairs.n_fluid):
        i = targets[t]
        xi = x[i]
        yi = y[i]
        ui = u[i]
        vi = v[i]
        iri = irho[i]
        pri = prho2[i]
        mi = mass[i]
        etai = eta[i]
        surface = support[i] < SURFACE_SUPPORT
        zi = c / iri                    # acoustic impedance rho_i c of the fluid particle
        axi = gx
        ayi = gy
        dxx = 0.0                       # implicit: diagonal block of -A
        dxy = 0.0
        dyy = 0.0
        for k in range(start[t], near_end[t]):
            f = near_f[k]
            j = near_nbr[k]
            wall = kind[j] == WALL
            if not viscous:         # coef, wfac per `near` slot (0 where a pair adds nothing)
                coef[k] = 0.0
                wfac[k] = 0.0
            if f == 0.0 and not (wall and boundary != BOUNDARY_MORRIS):
                continue            # r within rounding of 2h (the skin is not in `near`)
            dx = xi - x[j]
            dy = yi - y[j]
            dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
            r2 = dx * dx + dy * dy
            mj = mass[j]
            if wall:
                if boundary != BOUNDARY_MORRIS:
                    fx, fy = monaghan_kajtar_pair(mk_k_over_beta, mi, mj, dx, dy, r2, h)
                    axi += fx
                    ayi += fy
                    # the fluid's own viscosity against the boundary particle at rest (no-slip
                    # friction; it also damps the normal oscillation of the repulsion)
                    if viscous and f != 0.0:
                        fx, fy = morris_pair(mj, etai, iri, etai, 1.0 / rho0, ui, vi, r2,
                                             eps_visc, f)
                        axi += fx
                        ayi += fy
                    elif f != 0.0:
                        s, qxx, qxy, qyy = implicit_pair(False, mj, etai, etai, iri, 1.0 / rho0,
                                                         f, dx, dy, r2, eps_visc, 1.0)
                        coef[k] = s
                        wfac[k] = 1.0
                        dxx += qxx
                        dyy += qyy
                    continue
                etaj = etai
                if wall_mode == WALL_ADAMI:
                    uj = u_wall[j]
                    vj = v_wall[j]
                else:
                    uj, vj = wall_velocity(wall_mode, theta_max, wnx[j], wny[j], woff[j],
                                           x[j], y[j], xi, yi, ui, vi)
                txxj = txx[i]
                txyj = txy[i]
                tyyj = tyy[i]
            else:
                etaj = eta[j]
                uj = u[j]
                vj = v[j]
                txxj = txx[j]
                txyj = txy[j]
                tyyj = tyy[j]
            irj = irho[j]
            prj = prho2[j]
            if wall and impedance != IMPEDANCE_NONE:
                vn = ui * wnx[j] + vi * wny[j]          # n into the fluid: approaching if < 0
                if vn < 0.0:
                    if impedance == IMPEDANCE_ACOUSTIC:
                        prj -= zi * vn * irj * irj
                    else:                               # beta = min(3 |v_n|, c)
                        prj += min(-3.0 * vn, c) * zi / c * (-vn) * irj * irj
            if wall and surface:
                # a free-surface particle on a wall (a layer one or two particles thick) counts
                # at least the wall pressure: see boundary.py
                fx, fy = pressure_pair(mj, max(pri, prho2[j]), prj, dx, dy, f)
            else:
                fx, fy = pressure_pair(mj, pri, prj, dx, dy, f)
            axi += fx
            ayi += fy
            vxij = ui - uj
            vyij = vi - vj
            if not viscous:
                fac = 1.0
                if wall and wall_mode != WALL_ADAMI:
                    fac += wall_theta(wall_mode, theta_max, wnx[j], wny[j], woff[j], x[j], y[j],
                                      xi, yi)
                s, qxx, qxy, qyy = implicit_pair(momentum == CLEARY, mj, etai, etaj, iri, irj,
                                                 f, dx, dy, r2, eps_visc, fac)
                wf = fac if wall and wall_mode != WALL_ADAMI else 0.0
                coef[k] = s
                wfac[k] = wf
                dxx += qxx
                dxy += qxy
                dyy += qyy
            elif momentum == MORRIS:
                fx, fy = morris_pair(mj, etai, iri, etaj, irj, vxij, vyij, r2, eps_visc, f)
            elif momentum == CLEARY:
                fx, fy = cleary_pair(mj, etai, iri, etaj, irj, vxij, vyij, dx, dy, r2, eps_visc,
                                     f)
            else:
                fx, fy = stress_pair(mj, iri, txx[i], txy[i], tyy[i], irj, txxj, txyj, tyyj,
                                     dx, dy, f)
            if viscous:
                axi += fx
                ayi += fy
            if alpha > 0.0 or beta > 0.0:
                fx, fy = artificial_viscosity_pair(mj, iri, irj, c, h, alpha, beta, vxij, vyij,
                                                   dx, dy, r2, eps, f)
                axi += fx
                ayi += fy
        ax[i] = axi
        ay[i] = ayi
        if not viscous:
            pxx[i] = dxx
            pxy[i] = dxy
            pyy[i] = dyy
