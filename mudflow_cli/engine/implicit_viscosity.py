"""Implicit (backward-Euler) viscous step: the viscous terms of eqs. 4, 5, 6 solved for v^(n+1).

With the viscosity eta (eq. 2, from the velocity gradient of v^n), the densities and the pair
geometry frozen at the predictor state r* of the step (integrate.py), the viscous acceleration
is a linear operator A of the velocity field, and the kick of the step becomes

    w - dt A(w) = b,   b = v^n + dt a_nv,   v^(n+1) = v^n + dt (a_nv + A(w))          (I1)

a_nv the non-viscous acceleration (pressure, eq. 8, gravity, Monaghan–Kajtar repulsion).
Writing the final kick with A(w) (not v^(n+1) = w) keeps total momentum exact to round-off
whatever the solver tolerance: A is a sum of pairwise-antisymmetric terms.

Operators (gather form; F = (1/r) dW/dr < 0; H = eta_i eta_j / (eta_i + eta_j)):
- eq. 6:  A_i(w) = sum_j s_ij (w_i - w_j),              s_ij = 4 m_j H F r^2/(r^2+eps) / (rho_i rho_j)
- eq. 4:  A_i(w) = sum_j s_ij ((w_i - w_j) . r_ij) r_ij, s_ij = 16 m_j H F / ((r^2+eps) rho_i rho_j)
- eq. 5:  A_i(w) = sum_j m_j F (tau_i/rho_i^2 + tau_j/rho_j^2) . r_ij, tau = 2 eta D'(L(w)), L(w)
  the (renormalised) velocity gradient of pass 1 with the correction matrix frozen.
Walls enter as in the explicit pass: a Morris wall particle shows the velocity of eq. 10,
w_b = -theta' w_i (theta' = theta for "extrapolated", theta - 1 for "morris1997", 0 for "zero"),
so its pair adds s (1 + theta') w_i to the diagonal; for "adami" w_b is the mirrored kernel average
of the fluid's w around the wall particle, recomputed at every operator application. A
Monaghan–Kajtar boundary particle is a particle at rest with the fluid's own viscosity (eq. 6 form).

For eqs. 4 and 6, m_i s_ij is symmetric in (i, j), so M (I - dt A) is symmetric positive definite
(M the particle masses) and the system is solved by conjugate gradients in the mass inner
product with a 2 x 2 block-Jacobi preconditioner; eq. 5 is not symmetric (renormalisation,
rho_i^2 vs rho_i rho_j), nor is any form with "adami" walls (the wall velocity is a kernel
average of other particles' w: <q, M A p> and <p, M A q> differed by 15 % in a slump box), and
these use BiCGSTAB with the same kind of preconditioner (the eq. 6 diagonal). Both start from b + dt a_visc of the previous step. The nonlinearity of eta(gdot) is
lagged (Picard, eta from v^n): the same eta the explicit scheme uses for the step.

numerics.viscous_scheme = "trbdf2" replaces the backward-Euler kick (I1) by the two stages of
TR-BDF2 with the same frozen A and a (ViscousSolver.solve_trbdf2, eq. I2): second order in dt
for the linear viscous system and still L-stable, for two solves of I - d dt A (d = 0.293) and
one more application of A per step.
"""

import math

import numpy as np
from numba import njit, prange

from mudflow_cli.engine.boundary import WALL_ADAMI, WALL_SHEAR_PARTICLES, wall_theta_lanes
from mudflow_cli.engine.clusters import gather, lane_offsets
from mudflow_cli.engine.flags import FASTMATH
from mudflow_cli.engine.kernel import kernel_shape_lanes, lane_factors
from mudflow_cli.engine.momentum import CLEARY, STRESS
from mudflow_cli.engine.simd import LANES, aligned, vload, vselect, vsplat, vsqrt, vsum

MORRIS_BOUNDARY = 0          # rates.BOUNDARY_MORRIS (not imported: rates imports nothing here)


@njit(cache=True, parallel=True, error_model="numpy")
def adami_wall_velocity(lists, box, h, x, y, fs, u_wall, v_wall):
    """w_b = -sum_f w_f W_bf / sum_f W_bf of every wall target (boundary.wall_pressure_pass),
    the fluid's w in the padded slots fs.wx, fs.wy; (x, y) the particle positions."""
    targets, wf_start, wf_cl, n_fluid_targets = lists.targets, lists.wf_start, lists.wf_cl, \
        lists.n_fluid
    ih, _, cw = lane_factors(h)
    for t in prange(n_fluid_targets, targets.size):
        w = targets[t]
        sw = vsplat(0.0)
        su = vsplat(0.0)
        sv = vsplat(0.0)
        q = t - n_fluid_targets
        for k in range(wf_start[q], wf_start[q + 1]):
            s0 = wf_cl[k] * LANES
            dx, dy, r2 = lane_offsets(x[w], y[w], fs.x, fs.y, s0, box)
            wk = vselect(vload(fs.mass, s0) > 0.0, cw * kernel_shape_lanes(vsqrt(r2), ih),
                         vsplat(0.0))
            sw = sw + wk
            su = su + vload(fs.wx, s0) * wk
            sv = sv + vload(fs.wy, s0) * wk
        tw = vsum(sw)
        if tw > 0.0:
            u_wall[w] = -vsum(su) / tw
            v_wall[w] = -vsum(sv) / tw
        else:
            u_wall[w] = 0.0
            v_wall[w] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _operator_at(t, i, lists, box, near, op, fs, ws, x, y, pwx, pwy, wxi, wyi, cleary, adami):
    """A_i(w) of fluid target t (particle i) [m/s^2]: sum over the `near` fluid entries of
    s_ij (w_i - w_j) (eq. 6) or s_ij ((w_i - w_j) . r_ij) r_ij (eq. 4), w_j from the padded
    slots pwx, pwy; for "adami" walls the same against the wall slots' ws.u, ws.v; then the
    walls' part Q w_i. Lanes summed once, in lane order."""
    ax = vsplat(0.0)
    ay = vsplat(0.0)
    xi = x[i]
    yi = y[i]
    ff_start = lists.ff_start
    for k in range(ff_start[t], near.ff_end[t]):
        s0 = near.ff_cl[k] * LANES
        s = vload(op.ff_coef, k * LANES)
        dwx = wxi - vload(pwx, s0)
        dwy = wyi - vload(pwy, s0)
        if cleary:
            dx, dy, _ = lane_offsets(xi, yi, fs.x, fs.y, s0, box)
            q = s * (dwx * dx + dwy * dy)
            ax = ax + q * dx
            ay = ay + q * dy
        else:
            ax = ax + s * dwx
            ay = ay + s * dwy
    if adami:
        fw_start = lists.fw_start
        for k in range(fw_start[t], near.fw_end[t]):
            s0 = near.fw_cl[k] * LANES
            s = vload(op.fw_coef, k * LANES)
            dwx = wxi - vload(ws.u, s0)
            dwy = wyi - vload(ws.v, s0)
            if cleary:
                dx, dy, _ = lane_offsets(xi, yi, ws.x, ws.y, s0, box)
                q = s * (dwx * dx + dwy * dy)
                ax = ax + q * dx
                ay = ay + q * dy
            else:
                ax = ax + s * dwx
                ay = ay + s * dwy
    return (vsum(ax) + (op.qxx[i] * wxi + op.qxy[i] * wyi),
            vsum(ay) + (op.qxy[i] * wxi + op.qyy[i] * wyi))


@njit(cache=True, parallel=True, error_model="numpy")
def apply_pair_operator(lists, box, near, op, fs, ws, x, y, wx, wy, momentum, adami, ox, oy):
    """(ox, oy) = A(w) for eqs. 4 and 6 [m/s^2], `op` the frozen operator (groups.Operator),
    summed over the entries of `near` (groups.Near) in list order (`_operator_at`); w at the
    particles (wx, wy) and, the same values, in the padded slots fs.wx, fs.wy."""
    cleary = momentum == CLEARY
    for t in prange(lists.n_fluid):
        i = lists.targets[t]
        ox[i], oy[i] = _operator_at(t, i, lists, box, near, op, fs, ws, x, y, fs.wx, fs.wy,
                                    wx[i], wy[i], cleary, adami)


@njit(cache=True, parallel=True, error_model="numpy")
def gradient_inverse(lists, box, model, near, fs, ws, x, y, mk, mixx, mixy, miyy):
    """M_i^-1 of the renormalised velocity gradient (rates.density_strain_pass), frozen for
    eq. 5; the identity where the correction is off or det M <= 0.05. Monaghan–Kajtar boundary
    particles (`mk`) take no part, as in pass 1. Over the entries of `near` (groups.Near), the
    volumes in the padded slots fs.vol, ws.vol."""
    correct = model.correct_gradient
    for t in prange(lists.n_fluid):
        i = lists.targets[t]
        mxx = vsplat(0.0)
        mxy = vsplat(0.0)
        myy = vsplat(0.0)
        for k in range(lists.ff_start[t], near.ff_end[t]):
            s0 = near.ff_cl[k] * LANES
            dx, dy, _ = lane_offsets(x[i], y[i], fs.x, fs.y, s0, box)
            vf = vload(fs.vol, s0) * vload(near.ff_f, k * LANES)
            mxx = mxx - vf * dx * dx
            mxy = mxy - vf * dx * dy
            myy = myy - vf * dy * dy
        if not mk:
            for k in range(lists.fw_start[t], near.fw_end[t]):
                s0 = near.fw_cl[k] * LANES
                dx, dy, _ = lane_offsets(x[i], y[i], ws.x, ws.y, s0, box)
                vf = vload(ws.vol, s0) * vload(near.fw_f, k * LANES)
                mxx = mxx - vf * dx * dx
                mxy = mxy - vf * dx * dy
                myy = myy - vf * dy * dy
        cxx = vsum(mxx)
        cxy = vsum(mxy)
        cyy = vsum(myy)
        det = cxx * cyy - cxy * cxy
        if correct and det > 0.05:
            mixx[i] = cyy / det
            mixy[i] = -cxy / det
            miyy[i] = cxx / det
        else:
            mixx[i] = 1.0
            mixy[i] = 0.0
            miyy[i] = 1.0


@njit(cache=True, parallel=True, error_model="numpy")
def stress_of(lists, box, model, near, fs, ws, x, y, wx, wy, adami, mk, eta, mixx, mixy, miyy,
              txx, txy, tyy):
    """tau = 2 eta D'(L(w)) with L(w) the gradient of pass 1 (Morris walls at w_b = -theta' w_i
    of eq. 10, or "adami" ws.u, ws.v; Monaghan–Kajtar boundary particles, `mk`, take no part in
    L, as in pass 1), M^-1 frozen. Over the entries of `near` (groups.Near); w at the particles
    (wx, wy) and in the padded slots fs.wx, fs.wy."""
    for t in prange(lists.n_fluid):
        i = lists.targets[t]
        xi = x[i]
        yi = y[i]
        wxi = wx[i]
        wyi = wy[i]
        lxx = vsplat(0.0)
        lxy = vsplat(0.0)
        lyx = vsplat(0.0)
        lyy = vsplat(0.0)
        for k in range(lists.ff_start[t], near.ff_end[t]):
            s0 = near.ff_cl[k] * LANES
            dx, dy, _ = lane_offsets(xi, yi, fs.x, fs.y, s0, box)
            vf = vload(fs.vol, s0) * vload(near.ff_f, k * LANES)
            dux = vload(fs.wx, s0) - wxi
            duy = vload(fs.wy, s0) - wyi
            lxx = lxx + vf * dux * dx
            lxy = lxy + vf * dux * dy
            lyx = lyx + vf * duy * dx
            lyy = lyy + vf * duy * dy
        if not mk:
            for k in range(lists.fw_start[t], near.fw_end[t]):
                s0 = near.fw_cl[k] * LANES
                dx, dy, _ = lane_offsets(xi, yi, ws.x, ws.y, s0, box)
                vf = vload(ws.vol, s0) * vload(near.fw_f, k * LANES)
                if adami:
                    dux = vload(ws.u, s0) - wxi
                    duy = vload(ws.v, s0) - wyi
                else:                       # w_b - w_i = -(1 + theta') w_i
                    th = wall_theta_lanes(model.wall_mode, model.theta_max, vload(ws.nx, s0),
                                          vload(ws.ny, s0), vload(ws.off, s0),
                                          vload(ws.dw, s0), xi, yi)
                    dux = -((1.0 + th) * wxi)
                    duy = -((1.0 + th) * wyi)
                lxx = lxx + vf * dux * dx
                lxy = lxy + vf * dux * dy
                lyx = lyx + vf * duy * dx
                lyy = lyy + vf * duy * dy
        gxx = vsum(lxx)
        gxy = vsum(lxy)
        gyx = vsum(lyx)
        gyy = vsum(lyy)
        ixx = mixx[i]
        ixy = mixy[i]
        iyy = miyy[i]
        gxx, gxy = gxx * ixx + gxy * ixy, gxx * ixy + gxy * iyy
        gyx, gyy = gyx * ixx + gyy * ixy, gyx * ixy + gyy * iyy
        e = eta[i]
        txx[i] = e * (gxx - gyy)
        txy[i] = e * (gxy + gyx)
        tyy[i] = -e * (gxx - gyy)


@njit(cache=True, parallel=True, error_model="numpy")
def stress_divergence(lists, box, near, op, fs, ws, x, y, irho, txx, txy, tyy, mk, wx, wy, ox,
                      oy, closure=False):
    """eq. 5 deviatoric term, a_i = sum_j m_j F (tau_i/rho_i^2 + tau_j/rho_j^2) . r_ij, tau_j
    from the padded slots fs.txx, fs.txy, fs.tyy; a Morris wall particle shows the fluid
    particle's stress, Monaghan–Kajtar ones (`mk`) add their eq. 6 friction Q w_i instead (as in
    rates.momentum_pass), and so does the wall shear-stress closure (`closure`, eq. WS4: its
    pairs are in Q). Over the entries of `near` (groups.Near)."""
    for t in prange(lists.n_fluid):
        i = lists.targets[t]
        xi = x[i]
        yi = y[i]
        ai = irho[i] * irho[i]
        txi = txx[i]
        tyi = txy[i]
        tzi = tyy[i]
        axi = vsplat(0.0)
        ayi = vsplat(0.0)
        for k in range(lists.ff_start[t], near.ff_end[t]):
            s0 = near.ff_cl[k] * LANES
            dx, dy, _ = lane_offsets(xi, yi, fs.x, fs.y, s0, box)
            irj = vload(fs.irho, s0)
            aj = irj * irj
            sxx = txi * ai + vload(fs.txx, s0) * aj
            sxy = tyi * ai + vload(fs.txy, s0) * aj
            syy = tzi * ai + vload(fs.tyy, s0) * aj
            s = vload(fs.mass, s0) * vload(near.ff_f, k * LANES)
            axi = axi + s * (sxx * dx + sxy * dy)
            ayi = ayi + s * (sxy * dx + syy * dy)
        if not mk and not closure:
            for k in range(lists.fw_start[t], near.fw_end[t]):
                s0 = near.fw_cl[k] * LANES
                dx, dy, _ = lane_offsets(xi, yi, ws.x, ws.y, s0, box)
                irj = vload(ws.irho, s0)
                aj = ai + irj * irj
                s = vload(ws.mass, s0) * vload(near.fw_f, k * LANES)
                axi = axi + s * ((txi * aj) * dx + (tyi * aj) * dy)
                ayi = ayi + s * ((tyi * aj) * dx + (tzi * aj) * dy)
        ox[i] = vsum(axi) + (op.qxx[i] * wx[i] + op.qxy[i] * wy[i])
        oy[i] = vsum(ayi) + (op.qxy[i] * wx[i] + op.qyy[i] * wy[i])


# -- vector kernels of the Krylov solvers (over the live fluid slots `idx`) --------------------

@njit(cache=True, fastmath=FASTMATH)
def mdot(idx, m, ax, ay, bx, by):
    """sum_i m_i a_i . b_i, serial (a fixed summation order: the same bits on any thread count)."""
    s = 0.0
    for t in range(idx.size):
        i = idx[t]
        s += m[i] * (ax[i] * bx[i] + ay[i] * by[i])
    return s


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def residual_op(idx, dt, wx, wy, awx, awy, bx, by, rx, ry):
    """r = b - (w - dt A w)."""
    for t in prange(idx.size):
        i = idx[t]
        rx[i] = bx[i] - (wx[i] - dt * awx[i])
        ry[i] = by[i] - (wy[i] - dt * awy[i])


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def op_from(idx, dt, px, py, apx, apy, qx, qy):
    """q = p - dt A p."""
    for t in prange(idx.size):
        i = idx[t]
        qx[i] = px[i] - dt * apx[i]
        qy[i] = py[i] - dt * apy[i]


@njit(cache=True, fastmath=FASTMATH, inline="always")
def block_solve(dt, pxx, pxy, pyy, rx, ry):
    """(zx, zy) = P_i^-1 (rx, ry), P_i = I + dt (pxx, pxy; pxy, pyy) the 2 x 2 diagonal block of
    I - dt A (the block-Jacobi preconditioner)."""
    a = 1.0 + dt * pxx
    b = dt * pxy
    d = 1.0 + dt * pyy
    det = a * d - b * b
    return (d * rx - b * ry) / det, (a * ry - b * rx) / det


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def precondition(idx, dt, pxx, pxy, pyy, rx, ry, zx, zy):
    """z = P^-1 r, P_i = I + dt (pxx, pxy; pxy, pyy) the 2 x 2 diagonal block of I - dt A."""
    for t in prange(idx.size):
        i = idx[t]
        zx[i], zy[i] = block_solve(dt, pxx[i], pxy[i], pyy[i], rx[i], ry[i])


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def axpy2(idx, alpha, px, py, yx, yy):
    """y += alpha p."""
    for t in prange(idx.size):
        i = idx[t]
        yx[i] += alpha * px[i]
        yy[i] += alpha * py[i]


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def xpby2(idx, beta, zx, zy, px, py):
    """p = z + beta p."""
    for t in prange(idx.size):
        i = idx[t]
        px[i] = zx[i] + beta * px[i]
        py[i] = zy[i] + beta * py[i]


@njit(cache=True, fastmath=FASTMATH)
def combine(idx, a, ax, ay, b, bx, by, ox, oy):
    """o = a * x_a + b * x_b (serial: less work than a parallel region, integrate.py)."""
    for t in range(idx.size):
        i = idx[t]
        ox[i] = a * ax[i] + b * bx[i]
        oy[i] = a * ay[i] + b * by[i]


TRBDF2_D = 1.0 - math.sqrt(0.5)      # eq. I2: the diagonal of TR-BDF2 (gamma = 2 d = 2 - sqrt 2)

CHUNK = 128          # particles per partial sum of the fused CG kernels (fixed: same bits
                     # on any thread count; small enough that two threads get an even share
                     # of the operator's chunks: 44 of them at Sim 10's 5 549 particles)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _chunks(n):
    return (n + CHUNK - 1) // CHUNK


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _cg_start_chunk(c, idx, m, dt, wx, wy, awx, awy, bx, by, pxx, pxy, pyy, rx, ry, zx, zy, px,
                    py):
    """r = b - (w - dt A w), z = P^-1 r, p = z over chunk c; its (r.r, r.z) (mass product)."""
    srr = 0.0
    srz = 0.0
    for t in range(c * CHUNK, min((c + 1) * CHUNK, idx.size)):
        i = idx[t]
        rxi = bx[i] - (wx[i] - dt * awx[i])
        ryi = by[i] - (wy[i] - dt * awy[i])
        zxi, zyi = block_solve(dt, pxx[i], pxy[i], pyy[i], rxi, ryi)
        rx[i] = rxi
        ry[i] = ryi
        zx[i] = zxi
        zy[i] = zyi
        px[i] = zxi
        py[i] = zyi
        srr += m[i] * (rxi * rxi + ryi * ryi)
        srz += m[i] * (rxi * zxi + ryi * zyi)
    return srr, srz


@njit(cache=True, error_model="numpy", inline="always")
def _cg_op_dot_chunk(c, idx, lists, box, near, op, fs, ws, x, y, pwx, pwy, cleary, m, dt, px,
                     py, apx, apy, qx, qy):
    """A p (`_operator_at`, p in the padded slots pwx, pwy) and q = p - dt A p over chunk c;
    its p.q (mass product). Targets t of the chunk are idx[t] = lists.targets[t]."""
    s = 0.0
    for t in range(c * CHUNK, min((c + 1) * CHUNK, idx.size)):
        i = idx[t]
        apxi, apyi = _operator_at(t, i, lists, box, near, op, fs, ws, x, y, pwx, pwy, px[i],
                                  py[i], cleary, False)
        apx[i] = apxi
        apy[i] = apyi
        qxi = px[i] - dt * apxi
        qyi = py[i] - dt * apyi
        qx[i] = qxi
        qy[i] = qyi
        s += m[i] * (px[i] * qxi + py[i] * qyi)
    return s


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _cg_update_chunk(c, idx, m, dt, alpha, px, py, apx, apy, qx, qy, wx, wy, awx, awy, rx, ry,
                     pxx, pxy, pyy, zx, zy):
    """w += alpha p, A w += alpha A p, r -= alpha q, z = P^-1 r over chunk c; its (r.r, r.z)."""
    srr = 0.0
    srz = 0.0
    for t in range(c * CHUNK, min((c + 1) * CHUNK, idx.size)):
        i = idx[t]
        wx[i] += alpha * px[i]
        wy[i] += alpha * py[i]
        awx[i] += alpha * apx[i]
        awy[i] += alpha * apy[i]
        rxi = rx[i] - alpha * qx[i]
        ryi = ry[i] - alpha * qy[i]
        rx[i] = rxi
        ry[i] = ryi
        zxi, zyi = block_solve(dt, pxx[i], pxy[i], pyy[i], rxi, ryi)
        zx[i] = zxi
        zy[i] = zyi
        srr += m[i] * (rxi * rxi + ryi * ryi)
        srz += m[i] * (rxi * zxi + ryi * zyi)
    return srr, srz


@njit(cache=True, parallel=True, error_model="numpy")
def cg_solve(lists, box, near, op, fs, ws, x, y, momentum, m, dt, bx, by, wx, wy, awx, awy, rx,
             ry, zx, zy, px, py, apx, apy, qx, qy, pwx, pwy, fslot, tol, max_it, bnorm):
    """Preconditioned conjugate gradients for w - dt A w = b (eqs. 4 and 6, I1) in the mass
    inner product, all in one compiled function: w and A w (awx, awy) hold the starting guess and
    its A(w) on entry, the solution and its A(w) on return. A is `_operator_at` (the iterate p
    in the padded slots pwx, pwy too: copied once, then written at fslot[i] by each update of
    p, so an iteration opens three parallel regions (A p with its dot product, the update with
    its dot products, p): separate arguments, as the
    Near arrays of rates.density_strain_pass, since a store into an array taken from a tuple
    argument was lost inside this loop), P the 2 x 2
    block-Jacobi preconditioner (op.pxx, op.pxy, op.pyy). Every dot product is summed over fixed
    chunks of CHUNK particles in a fixed order: the same bits on any thread count. Stops when
    |r| <= tol |b| (mass norm; bnorm = |b|). Returns (converged, iterations, relative
    residual)."""
    idx = lists.targets[:lists.n_fluid]
    pxx, pxy, pyy = op.pxx, op.pxy, op.pyy
    cleary = momentum == CLEARY
    fsrc = lists.fsrc
    nc = _chunks(idx.size)
    part_a = np.zeros(nc)
    part_b = np.zeros(nc)
    for c in prange(nc):
        part_a[c], part_b[c] = _cg_start_chunk(c, idx, m, dt, wx, wy, awx, awy, bx, by, pxx, pxy,
                                               pyy, rx, ry, zx, zy, px, py)
    rr = 0.0
    rz = 0.0
    for c in range(nc):
        rr += part_a[c]
        rz += part_b[c]
    res = math.sqrt(max(rr, 0.0)) / bnorm
    if res <= tol:
        return True, 0, res
    for s in prange(fsrc.size):
        j = fsrc[s]
        pwx[s] = px[j] if j >= 0 else 0.0
        pwy[s] = py[j] if j >= 0 else 0.0
    for it in range(1, max_it + 1):
        for c in prange(nc):
            part_a[c] = _cg_op_dot_chunk(c, idx, lists, box, near, op, fs, ws, x, y, pwx, pwy,
                                         cleary, m, dt, px, py, apx, apy, qx, qy)
        pq = 0.0
        for c in range(nc):
            pq += part_a[c]
        if not pq > 0.0:
            return False, it, res
        alpha = rz / pq
        for c in prange(nc):
            part_a[c], part_b[c] = _cg_update_chunk(c, idx, m, dt, alpha, px, py, apx, apy, qx,
                                                    qy, wx, wy, awx, awy, rx, ry, pxx, pxy, pyy,
                                                    zx, zy)
        rr = 0.0
        rz_new = 0.0
        for c in range(nc):
            rr += part_a[c]
            rz_new += part_b[c]
        res = math.sqrt(max(rr, 0.0)) / bnorm
        if res <= tol:
            return True, it, res
        beta = rz_new / rz
        for t in prange(idx.size):
            i = idx[t]
            pxi = zx[i] + beta * px[i]
            pyi = zy[i] + beta * py[i]
            px[i] = pxi
            py[i] = pyi
            pwx[fslot[i]] = pxi
            pwy[fslot[i]] = pyi
        rz = rz_new
    return False, max_it, res


class ViscousSolver:
    """Solves (I1) for one step: `solve(engine, dt, bx, by)` -> (converged, iterations, residual),
    leaving A(w) in engine.avx, engine.avy. Holds work arrays only; all state is the engine's."""

    def __init__(self, n, tolerance=1e-6, max_iterations=1000):
        self.tol = float(tolerance)
        self.max_it = int(max_iterations)
        z = np.zeros
        self.wx, self.wy = z(n), z(n)
        self.rx, self.ry = z(n), z(n)
        self.zx, self.zy = z(n), z(n)
        self.px, self.py = z(n), z(n)
        self.qx, self.qy = z(n), z(n)
        self.sx, self.sy = z(n), z(n)       # BiCGSTAB
        self.tx, self.ty = z(n), z(n)
        self.r0x, self.r0y = z(n), z(n)
        self.apx, self.apy = z(n), z(n)
        self.awx, self.awy = z(n), z(n)     # A(w) of the current iterate
        self.a0x, self.a0y = z(n), z(n)     # TR-BDF2: A v^n; A v^n + A w1; a stage's b
        self.sumx, self.sumy = z(n), z(n)
        self.bx, self.by = z(n), z(n)
        self.mixx, self.mixy, self.miyy = z(n), z(n), z(n)
        self.txx, self.txy, self.tyy = z(n), z(n), z(n)
        self.uw, self.vw = z(n), z(n)
        self._stress_slots = (z(0), z(0), z(0))     # padded slots the solve writes (per rebuild)
        self._wall_velocity_slots = (z(0), z(0))

    # -- the operator A ------------------------------------------------------------------------
    def prepare(self, e, x, y, wx, wy):
        """Freeze A at the predictor state (x, y) of engine e: its pair coefficients, wall part
        and diagonal blocks (e.operator) were filled by the momentum pass of the step
        (rates.momentum_pass without viscous terms); for eq. 5 the inverse correction
        matrices are frozen here. Puts A(w) of the starting guess w in (self.awx, self.awy)."""
        self._x, self._y = x, y
        self._mk = e.boundary != MORRIS_BOUNDARY
        # the wall closure (eq. WS4) replaces the walls' viscous pairs by its part of Q
        self._closure = not self._mk and e.wall_shear != WALL_SHEAR_PARTICLES
        # "adami" walls: their velocity enters L(w) of eq. 5 always, their pairs (fw_coef) the
        # operator unless the closure replaced them
        self._adami_velocity = e.boundary == MORRIS_BOUNDARY and e.wall_mode == WALL_ADAMI
        self._adami = self._adami_velocity and not self._closure
        z = aligned                                      # vectors are loaded from them
        npad, nwpad = e.slots.x.size, e.wall_slots.x.size
        if self._stress_slots[0].size != npad:           # sized by the lists of a rebuild
            self._stress_slots = (z(npad), z(npad), z(npad))
        if self._wall_velocity_slots[0].size != nwpad:
            self._wall_velocity_slots = (z(nwpad), z(nwpad))
        # the engine's slots, but for what the solve itself writes: the stress of the iterate
        # (eq. 5) and the "adami" wall velocity of the iterate
        txx, txy, tyy = self._stress_slots
        self._fs = e.slots._replace(txx=txx, txy=txy, tyy=tyy)
        uw, vw = self._wall_velocity_slots
        self._ws = e.wall_slots._replace(u=uw, v=vw)
        if e.momentum == STRESS:
            gradient_inverse(e.lists, e.box, e.model, e.near, self._fs, self._ws, x, y, self._mk,
                             self.mixx, self.mixy, self.miyy)
        self.apply(e, wx, wy, self.awx, self.awy)

    def apply(self, e, wx, wy, ox, oy):
        """(ox, oy) = A(w) [m/s^2]."""
        x, y, fs, ws, lists = self._x, self._y, self._fs, self._ws, e.lists
        gather(lists.fsrc, wx, fs.wx, 0.0)
        gather(lists.fsrc, wy, fs.wy, 0.0)
        if self._adami or (self._adami_velocity and e.momentum == STRESS):
            adami_wall_velocity(lists, e.box, e.o.h, x, y, fs, self.uw, self.vw)
            gather(lists.wsrc, self.uw, ws.u, 0.0)
            gather(lists.wsrc, self.vw, ws.v, 0.0)
        if e.momentum == STRESS:
            stress_of(lists, e.box, e.model, e.near, fs, ws, x, y, wx, wy, self._adami_velocity,
                      self._mk, e.eta, self.mixx, self.mixy, self.miyy, self.txx, self.txy,
                      self.tyy)
            gather(lists.fsrc, self.txx, fs.txx, 0.0)
            gather(lists.fsrc, self.txy, fs.txy, 0.0)
            gather(lists.fsrc, self.tyy, fs.tyy, 0.0)
            stress_divergence(lists, e.box, e.near, e.operator, fs, ws, x, y, e.irho, self.txx,
                              self.txy, self.tyy, self._mk, wx, wy, ox, oy, self._closure)
        else:
            apply_pair_operator(lists, e.box, e.near, e.operator, fs, ws, x, y, wx, wy,
                                e.momentum, self._adami, ox, oy)

    # -- the solve -----------------------------------------------------------------------------
    def solve(self, e, dt, x, y, bx, by, guess_x, guess_y):
        """w - dt A w = b from the guess, A frozen at (x, y); returns (converged, iterations,
        relative residual) and leaves A(w) in (e.avx, e.avy). A(w) is carried along the
        iterations (A w_k+1 = A w_k + alpha A p_k), so it costs no extra operator application;
        every A p is a sum of antisymmetric pair terms, so A(w) conserves momentum to round-off."""
        idx = e.targets[: e.n_fluid_targets]
        combine(idx, 1.0, guess_x, guess_y, 0.0, guess_x, guess_y, self.wx, self.wy)
        self.prepare(e, x, y, self.wx, self.wy)
        ok, it, res = self._solve_prepared(e, idx, dt, x, y, bx, by)
        combine(idx, 1.0, self.awx, self.awy, 0.0, self.awx, self.awy, e.avx, e.avy)
        return ok, it, res

    def solve_trbdf2(self, e, dt, x, y, u, v, ax, ay):
        """The step's viscous kick by TR-BDF2 (eq. I2): the ESDIRK form of Bank et al. (1985),
        L-stable and second order, with A frozen at (x, y) and the non-viscous acceleration
        a = (ax, ay) held over the step, d = 1 - 1/sqrt(2), b = (1 - d)/2:

            w1 - d dt A w1 = v + 2d dt a + d dt A v                 (trapezoid to 2d dt)
            w2 - d dt A w2 = v + dt a + b dt (A v + A w1)           (BDF2 to dt)
            a_visc = b (A v + A w1) + d A w2                        (v^(n+1) = v + dt (a + a_visc))

        Leaves a_visc in (e.avx, e.avy); returns (converged, iterations of both solves, the
        larger relative residual). a_visc is a sum of A's, so it conserves momentum."""
        d = TRBDF2_D
        b = 0.5 * (1.0 - d)
        idx = e.targets[: e.n_fluid_targets]
        wx, wy, awx, awy = self.wx, self.wy, self.awx, self.awy
        self.prepare(e, x, y, u, v)                            # awx = A v^n
        a0x, a0y, sx, sy, bx, by = self.a0x, self.a0y, self.sumx, self.sumy, self.bx, self.by
        combine(idx, 1.0, awx, awy, 0.0, awx, awy, a0x, a0y)
        combine(idx, 1.0, u, v, 2.0 * d * dt, ax, ay, bx, by)  # b1 = v + 2d dt a + d dt A v^n
        axpy2(idx, d * dt, a0x, a0y, bx, by)
        combine(idx, 1.0, bx, by, d * dt, a0x, a0y, wx, wy)   # guess: w1 ~ b1 + d dt A v^n
        self.apply(e, wx, wy, awx, awy)
        ok1, it1, res1 = self._solve_prepared(e, idx, d * dt, x, y, bx, by)
        combine(idx, 1.0, a0x, a0y, 1.0, awx, awy, sx, sy)     # A v^n + A w1
        combine(idx, 1.0, u, v, dt, ax, ay, bx, by)            # b2 = v + dt a + b dt (A v^n + A w1)
        axpy2(idx, b * dt, sx, sy, bx, by)
        combine(idx, 1.0, bx, by, d * dt, awx, awy, wx, wy)   # guess: w2 ~ b2 + d dt A w1
        self.apply(e, wx, wy, awx, awy)
        ok2, it2, res2 = self._solve_prepared(e, idx, d * dt, x, y, bx, by)
        combine(idx, b, sx, sy, d, awx, awy, e.avx, e.avy)
        return ok1 and ok2, it1 + it2, max(res1, res2)

    def _solve_prepared(self, e, idx, dt, x, y, bx, by):
        """w - dt A w = b by CG (BiCGSTAB for eq. 5 and "adami" walls) from the guess in
        (self.wx, self.wy), its A(w) in (self.awx, self.awy), A prepared; both hold the solution
        and its A(w) on return."""
        m = e.mass
        wx, wy = self.wx, self.wy
        bnorm = math.sqrt(mdot(idx, m, bx, by, bx, by))      # serial: once per solve
        if bnorm == 0.0:
            ok, it, res = True, 0, 0.0
            combine(idx, 0.0, bx, by, 0.0, bx, by, self.awx, self.awy)
        elif e.momentum == STRESS or self._adami:
            # eq. 5, and "adami" walls (w_b a kernel average of other particles' w): A is not
            # symmetric in the mass inner product, conjugate gradients would stagnate
            ok, it, res = self._bicgstab(e, idx, m, dt, bx, by, bnorm)
        else:
            ok, it, res = cg_solve(e.lists, e.box, e.near, e.operator, self._fs, self._ws, x, y,
                                   e.momentum, m, dt, bx, by, wx, wy, self.awx, self.awy,
                                   self.rx, self.ry, self.zx, self.zy, self.px, self.py,
                                   self.apx, self.apy, self.qx, self.qy, self._fs.wx,
                                   self._fs.wy, e.fslot, self.tol, self.max_it, bnorm)
        return ok, it, res

    def _bicgstab(self, e, idx, m, dt, bx, by, bnorm):
        """Right-preconditioned BiCGSTAB (van der Vorst 1992) for the non-symmetric eq. 5."""
        wx, wy, rx, ry = self.wx, self.wy, self.rx, self.ry
        px, py, zx, zy = self.px, self.py, self.zx, self.zy
        vx, vy, sx, sy, tx, ty = self.qx, self.qy, self.sx, self.sy, self.tx, self.ty
        r0x, r0y, apx, apy = self.r0x, self.r0y, self.apx, self.apy
        awx, awy = self.awx, self.awy
        residual_op(idx, dt, wx, wy, awx, awy, bx, by, rx, ry)
        res = math.sqrt(mdot(idx, m, rx, ry, rx, ry)) / bnorm
        if res <= self.tol:
            return True, 0, res
        combine(idx, 1.0, rx, ry, 0.0, rx, ry, r0x, r0y)
        combine(idx, 0.0, rx, ry, 0.0, rx, ry, px, py)
        combine(idx, 0.0, rx, ry, 0.0, rx, ry, vx, vy)
        rho_old = alpha = omega = 1.0
        for it in range(1, self.max_it + 1):
            rho_new = mdot(idx, m, r0x, r0y, rx, ry)
            if rho_new == 0.0 or omega == 0.0:
                return False, it, res
            beta = (rho_new / rho_old) * (alpha / omega)
            # p = r + beta (p - omega v)
            axpy2(idx, -omega, vx, vy, px, py)
            xpby2(idx, beta, rx, ry, px, py)
            precondition(idx, dt, e.pxx, e.pxy, e.pyy, px, py, zx, zy)   # y = K^-1 p
            self.apply(e, zx, zy, apx, apy)
            op_from(idx, dt, zx, zy, apx, apy, vx, vy)                          # v = A y
            alpha = rho_new / mdot(idx, m, r0x, r0y, vx, vy)
            combine(idx, 1.0, rx, ry, -alpha, vx, vy, sx, sy)                   # s = r - a v
            axpy2(idx, alpha, zx, zy, wx, wy)
            axpy2(idx, alpha, apx, apy, awx, awy)
            res = math.sqrt(mdot(idx, m, sx, sy, sx, sy)) / bnorm
            if res <= self.tol:
                return True, it, res
            precondition(idx, dt, e.pxx, e.pxy, e.pyy, sx, sy, zx, zy)   # z = K^-1 s
            self.apply(e, zx, zy, apx, apy)
            op_from(idx, dt, zx, zy, apx, apy, tx, ty)                          # t = A z
            tt = mdot(idx, m, tx, ty, tx, ty)
            if tt == 0.0:
                return False, it, res
            omega = mdot(idx, m, tx, ty, sx, sy) / tt
            axpy2(idx, omega, zx, zy, wx, wy)
            axpy2(idx, omega, apx, apy, awx, awy)
            combine(idx, 1.0, sx, sy, -omega, tx, ty, rx, ry)                   # r = s - w t
            res = math.sqrt(mdot(idx, m, rx, ry, rx, ry)) / bnorm
            if res <= self.tol:
                return True, it, res
            rho_old = rho_new
        return False, self.max_it, res
