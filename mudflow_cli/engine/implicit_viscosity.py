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
"""

import math

import numpy as np
from numba import njit, prange

from mudflow_cli.engine.boundary import WALL_ADAMI
from mudflow_cli.engine.cells import WALL, min_image
from mudflow_cli.engine.flags import FASTMATH
from mudflow_cli.engine.kernel import kernel_w
from mudflow_cli.engine.momentum import CLEARY, MORRIS, STRESS, harmonic_pair

MORRIS_BOUNDARY = 0          # rates.BOUNDARY_MORRIS (not imported: rates imports nothing here)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def implicit_pair(cleary, m_j, eta_i, eta_j, irho_i, irho_j, f, dx, dy, r2, eps, fac):
    """(s_ij, and fac times the pair's contribution to the diagonal block of -A: xx, xy, yy).
    fac = 1 + theta' for a wall pair (w_b = -theta' w_i), 1 otherwise. Eq. 6 form unless
    `cleary` (eq. 4); eq. 5 uses the eq. 6 form for its preconditioner only."""
    if cleary:
        s = m_j * 16.0 * harmonic_pair(eta_i, eta_j) * irho_i * irho_j * f / (r2 + eps)
        q = fac * s
        return s, -q * dx * dx, -q * dx * dy, -q * dy * dy
    s = m_j * 4.0 * harmonic_pair(eta_i, eta_j) * f * irho_i * irho_j * r2 / (r2 + eps)
    return s, -fac * s, 0.0, -fac * s


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def adami_wall_velocity(pairs, box, h, x, y, wx, wy, u_wall, v_wall):
    """w_b = -sum_f w_f W_bf / sum_f W_bf of every wall target (boundary.wall_pressure_pass)."""
    targets, start, nbr, n_fluid_targets = pairs.targets, pairs.start, pairs.nbr, pairs.n_fluid
    per_x, per_y, lx, ly = box
    nt = targets.size
    for t in prange(n_fluid_targets, nt):
        w = targets[t]
        sw = 0.0
        su = 0.0
        sv = 0.0
        for k in range(start[t], start[t + 1]):
            j = nbr[k]
            dx = x[w] - x[j]
            dy = y[w] - y[j]
            dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
            wk = kernel_w(math.sqrt(dx * dx + dy * dy), h)
            sw += wk
            su += wx[j] * wk
            sv += wy[j] * wk
        if sw > 0.0:
            u_wall[w] = -su / sw
            v_wall[w] = -sv / sw
        else:
            u_wall[w] = 0.0
            v_wall[w] = 0.0


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def apply_pair_operator(pairs, box, near, op, kind, x, y, wx, wy, u_wall, v_wall, momentum, adami,
                        mk, ox, oy):
    """(ox, oy) = A(w) for eqs. 4 and 6 [m/s^2], `op` the frozen operator (groups.Operator),
    summed over the pairs of `near` (groups.Near) with s_ij != 0, in list order; with `mk` the
    wall pairs are Monaghan–Kajtar boundary particles at rest, in the eq. 6 form whatever the
    momentum form (as rates.py)."""
    targets, start, n_fluid_targets = pairs.targets, pairs.start, pairs.n_fluid
    per_x, per_y, lx, ly = box
    near_end, nbr = near.end, near.nbr
    coef, wfac = op.coef, op.wfac
    for t in prange(n_fluid_targets):
        i = targets[t]
        wxi = wx[i]
        wyi = wy[i]
        axi = 0.0
        ayi = 0.0
        for k in range(start[t], near_end[t]):
            s = coef[k]
            if s == 0.0:
                continue        # no viscous coupling (eta = 0, or r within rounding of 2h)
            j = nbr[k]
            if kind[j] == WALL:
                if mk:
                    axi += s * wxi
                    ayi += s * wyi
                    continue
                fac = wfac[k]
                if fac != 0.0:
                    dwx = fac * wxi
                    dwy = fac * wyi
                elif adami:
                    dwx = wxi - u_wall[j]
                    dwy = wyi - v_wall[j]
                else:
                    dwx = wxi
                    dwy = wyi
            else:
                dwx = wxi - wx[j]
                dwy = wyi - wy[j]
            if momentum == CLEARY:
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
                q = s * (dwx * dx + dwy * dy)
                axi += q * dx
                ayi += q * dy
            else:
                axi += s * dwx
                ayi += s * dwy
        ox[i] = axi
        oy[i] = ayi


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def gradient_inverse(pairs, box, kind, near, x, y, vol, mk, correct, mixx, mixy, miyy):
    """M_i^-1 of the renormalised velocity gradient (rates.density_strain_pass), frozen for
    eq. 5; the identity where the correction is off or det M <= 0.05. Monaghan–Kajtar boundary
    particles (`mk`) take no part, as in pass 1. Over the pairs of `near` (groups.Near)."""
    targets, start, n_fluid_targets = pairs.targets, pairs.start, pairs.n_fluid
    near_end, nbr, fk = near
    per_x, per_y, lx, ly = box
    for t in prange(n_fluid_targets):
        i = targets[t]
        mxx = 0.0
        mxy = 0.0
        myy = 0.0
        for k in range(start[t], near_end[t]):
            f = fk[k]
            if f == 0.0:
                continue
            j = nbr[k]
            if mk and kind[j] == WALL:
                continue
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
            vf = vol[j] * f
            mxx -= vf * dx * dx
            mxy -= vf * dx * dy
            myy -= vf * dy * dy
        det = mxx * myy - mxy * mxy
        if correct and det > 0.05:
            mixx[i] = myy / det
            mixy[i] = -mxy / det
            miyy[i] = mxx / det
        else:
            mixx[i] = 1.0
            mixy[i] = 0.0
            miyy[i] = 1.0


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def stress_of(pairs, box, kind, near, wfac, x, y, vol, wx, wy, u_wall, v_wall, adami, mk, eta,
              mixx, mixy, miyy, txx, txy, tyy):
    """tau = 2 eta D'(L(w)) with L(w) the gradient of pass 1 (Morris walls at w_b; Monaghan–Kajtar
    boundary particles, `mk`, take no part in L, as in pass 1), M^-1 frozen. Over the pairs of
    `near` (groups.Near); wfac per `near` slot."""
    targets, start, n_fluid_targets = pairs.targets, pairs.start, pairs.n_fluid
    near_end, nbr, fk = near
    per_x, per_y, lx, ly = box
    for t in prange(n_fluid_targets):
        i = targets[t]
        wxi = wx[i]
        wyi = wy[i]
        lxx = 0.0
        lxy = 0.0
        lyx = 0.0
        lyy = 0.0
        for k in range(start[t], near_end[t]):
            f = fk[k]
            if f == 0.0:
                continue
            j = nbr[k]
            if kind[j] == WALL:
                if mk:
                    continue
                if adami:
                    dux = u_wall[j] - wxi
                    duy = v_wall[j] - wyi
                else:
                    fac = wfac[k]               # w_b - w_i = -(1 + theta') w_i
                    dux = -fac * wxi
                    duy = -fac * wyi
            else:
                dux = wx[j] - wxi
                duy = wy[j] - wyi
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
            vf = vol[j] * f
            lxx += vf * dux * dx
            lxy += vf * dux * dy
            lyx += vf * duy * dx
            lyy += vf * duy * dy
        ixx = mixx[i]
        ixy = mixy[i]
        iyy = miyy[i]
        lxx, lxy = lxx * ixx + lxy * ixy, lxx * ixy + lxy * iyy
        lyx, lyy = lyx * ixx + lyy * ixy, lyx * ixy + lyy * iyy
        e = eta[i]
        txx[i] = e * (lxx - lyy)
        txy[i] = e * (lxy + lyx)
        tyy[i] = -e * (lxx - lyy)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def stress_divergence(pairs, box, kind, near, x, y, mass, irho, txx, txy, tyy, mk, coef, wx, wy,
                      ox, oy):
    """eq. 5 deviatoric term, a_i = sum_j m_j F (tau_i/rho_i^2 + tau_j/rho_j^2) . r_ij; a Morris
    wall particle shows the fluid particle's stress, a Monaghan–Kajtar one (`mk`) adds the
    eq. 6 friction coef w_i instead (as in rates.momentum_pass). Over the pairs of `near`
    (groups.Near); coef per `near` slot."""
    targets, start, n_fluid_targets = pairs.targets, pairs.start, pairs.n_fluid
    near_end, nbr, fk = near
    per_x, per_y, lx, ly = box
    for t in prange(n_fluid_targets):
        i = targets[t]
        ai = irho[i] * irho[i]
        axi = 0.0
        ayi = 0.0
        for k in range(start[t], near_end[t]):
            f = fk[k]
            if f == 0.0:
                continue
            j = nbr[k]
            aj = irho[j] * irho[j]
            if kind[j] == WALL and mk:
                axi += coef[k] * wx[i]
                ayi += coef[k] * wy[i]
                continue
            if kind[j] == WALL:
                sxx = txx[i] * (ai + aj)
                sxy = txy[i] * (ai + aj)
                syy = tyy[i] * (ai + aj)
            else:
                sxx = txx[i] * ai + txx[j] * aj
                sxy = txy[i] * ai + txy[j] * aj
                syy = tyy[i] * ai + tyy[j] * aj
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            dx, dy = min_image(dx, dy, per_x, per_y, lx, ly)
            s = mass[j] * f
            axi += s * (sxx * dx + sxy * dy)
            ayi += s * (sxy * dx + syy * dy)
        ox[i] = axi
        oy[i] = ayi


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


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def combine(idx, a, ax, ay, b, bx, by, ox, oy):
    """o = a * x_a + b * x_b."""
    for t in prange(idx.size):
        i = idx[t]
        ox[i] = a * ax[i] + b * bx[i]
        oy[i] = a * ay[i] + b * by[i]


CHUNK = 512          # particles per partial sum of the fused CG kernels (fixed: same bits
                     # on any thread count)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _chunks(n):
    return (n + CHUNK - 1) // CHUNK


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def cg_start(idx, m, dt, wx, wy, awx, awy, bx, by, pxx, pxy, pyy, rx, ry, zx, zy, px, py):
    """r = b - (w - dt A w), z = P^-1 r, p = z; returns (r.r, r.z) in the mass inner product,
    summed over fixed chunks in a fixed order."""
    nc = _chunks(idx.size)
    prr = np.zeros(nc)
    prz = np.zeros(nc)
    for c in prange(nc):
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
        prr[c] = srr
        prz[c] = srz
    rr = 0.0
    rz = 0.0
    for c in range(nc):
        rr += prr[c]
        rz += prz[c]
    return rr, rz


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def cg_op_dot(idx, m, dt, px, py, apx, apy, qx, qy):
    """q = p - dt A p; returns p.q (mass inner product, fixed chunks)."""
    nc = _chunks(idx.size)
    part = np.zeros(nc)
    for c in prange(nc):
        s = 0.0
        for t in range(c * CHUNK, min((c + 1) * CHUNK, idx.size)):
            i = idx[t]
            qxi = px[i] - dt * apx[i]
            qyi = py[i] - dt * apy[i]
            qx[i] = qxi
            qy[i] = qyi
            s += m[i] * (px[i] * qxi + py[i] * qyi)
        part[c] = s
    tot = 0.0
    for c in range(nc):
        tot += part[c]
    return tot


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def cg_update(idx, m, dt, alpha, px, py, apx, apy, qx, qy, wx, wy, awx, awy, rx, ry,
              pxx, pxy, pyy, zx, zy):
    """w += alpha p, A w += alpha A p, r -= alpha q, z = P^-1 r; returns (r.r, r.z)."""
    nc = _chunks(idx.size)
    prr = np.zeros(nc)
    prz = np.zeros(nc)
    for c in prange(nc):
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
        prr[c] = srr
        prz[c] = srz
    rr = 0.0
    rz = 0.0
    for c in range(nc):
        rr += prr[c]
        rz += prz[c]
    return rr, rz


class ViscousSolver:
    """Solves (I1) for one step: `solve(engine, dt, bx, by)` -> (converged, iterations, residual),
    leaving A(w) in engine.avx, engine.avy. Holds work arrays only; all state is the engine's."""

    def __init__(self, n, tolerance=1e-6, max_iterations=200):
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
        self.mixx, self.mixy, self.miyy = z(n), z(n), z(n)
        self.txx, self.txy, self.tyy = z(n), z(n), z(n)
        self.uw, self.vw = z(n), z(n)

    # -- the operator A ------------------------------------------------------------------------
    def prepare(self, e, x, y, wx, wy):
        """Freeze A at the predictor state (x, y) of engine e: its pair coefficients, wall
        factors and diagonal blocks (e.operator) were filled by the momentum pass of the step
        (rates.momentum_pass without viscous terms); for eq. 5 the inverse correction
        matrices are frozen here. Puts A(w) of the starting guess w in (self.awx, self.awy)."""
        o = e.o
        self._x, self._y = x, y
        self._adami = e.boundary == MORRIS_BOUNDARY and e.wall_mode == WALL_ADAMI
        self._mk = e.boundary != MORRIS_BOUNDARY
        self.pxx, self.pxy, self.pyy = e.pxx, e.pxy, e.pyy
        if e.momentum == STRESS:
            gradient_inverse(e.pairs, e.box, e.kind, e.near, x, y, e.vol, self._mk,
                             o.gradient_correction, self.mixx, self.mixy, self.miyy)
        self.apply(e, wx, wy, self.awx, self.awy)

    def apply(self, e, wx, wy, ox, oy):
        """(ox, oy) = A(w) [m/s^2]."""
        x, y = self._x, self._y
        if self._adami:
            adami_wall_velocity(e.pairs, e.box, e.o.h, x, y, wx, wy, self.uw, self.vw)
        if e.momentum == STRESS:
            op = e.operator
            stress_of(e.pairs, e.box, e.kind, e.near, op.wfac, x, y, e.vol, wx, wy, self.uw,
                      self.vw, self._adami, self._mk, e.eta, self.mixx, self.mixy, self.miyy,
                      self.txx, self.txy, self.tyy)
            stress_divergence(e.pairs, e.box, e.kind, e.near, x, y, e.mass, e.irho, self.txx,
                              self.txy, self.tyy, self._mk, op.coef, wx, wy, ox, oy)
        else:
            apply_pair_operator(e.pairs, e.box, e.near, e.operator, e.kind, x, y, wx, wy,
                                self.uw, self.vw, e.momentum, self._adami, self._mk, ox, oy)

    # -- the solve -----------------------------------------------------------------------------
    def solve(self, e, dt, x, y, bx, by, guess_x, guess_y):
        """w - dt A w = b from the guess, A frozen at (x, y); returns (converged, iterations,
        relative residual) and leaves A(w) in (e.avx, e.avy). A(w) is carried along the
        iterations (A w_k+1 = A w_k + alpha A p_k), so it costs no extra operator application;
        every A p is a sum of antisymmetric pair terms, so A(w) conserves momentum to round-off."""
        idx = e.targets[: e.n_fluid_targets]
        m = e.mass
        wx, wy = self.wx, self.wy
        combine(idx, 1.0, guess_x, guess_y, 0.0, guess_x, guess_y, wx, wy)
        self.prepare(e, x, y, wx, wy)
        bnorm = math.sqrt(mdot(idx, m, bx, by, bx, by))      # serial: once per step
        if bnorm == 0.0:
            ok, it, res = True, 0, 0.0
            combine(idx, 0.0, bx, by, 0.0, bx, by, self.awx, self.awy)
        elif e.momentum == STRESS or self._adami:
            # eq. 5, and "adami" walls (w_b a kernel average of other particles' w): A is not
            # symmetric in the mass inner product, conjugate gradients would stagnate
            ok, it, res = self._bicgstab(e, idx, m, dt, bx, by, bnorm)
        else:
            ok, it, res = self._cg(e, idx, m, dt, bx, by, bnorm)
        combine(idx, 1.0, self.awx, self.awy, 0.0, self.awx, self.awy, e.avx, e.avy)
        return ok, it, res

    def _cg(self, e, idx, m, dt, bx, by, bnorm):
        """Preconditioned conjugate gradients, mass inner product (three fused vector kernels
        and one operator application per iteration)."""
        wx, wy, rx, ry, zx, zy = self.wx, self.wy, self.rx, self.ry, self.zx, self.zy
        px, py, qx, qy, apx, apy = self.px, self.py, self.qx, self.qy, self.apx, self.apy
        awx, awy = self.awx, self.awy
        rr, rz = cg_start(idx, m, dt, wx, wy, awx, awy, bx, by, self.pxx, self.pxy, self.pyy,
                          rx, ry, zx, zy, px, py)
        res = math.sqrt(max(rr, 0.0)) / bnorm
        if res <= self.tol:
            return True, 0, res
        for it in range(1, self.max_it + 1):
            self.apply(e, px, py, apx, apy)
            pq = cg_op_dot(idx, m, dt, px, py, apx, apy, qx, qy)
            if not pq > 0.0:
                return False, it, res
            alpha = rz / pq
            rr, rz_new = cg_update(idx, m, dt, alpha, px, py, apx, apy, qx, qy, wx, wy, awx,
                                   awy, rx, ry, self.pxx, self.pxy, self.pyy, zx, zy)
            res = math.sqrt(max(rr, 0.0)) / bnorm
            if res <= self.tol:
                return True, it, res
            xpby2(idx, rz_new / rz, zx, zy, px, py)
            rz = rz_new
        return False, self.max_it, res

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
            precondition(idx, dt, self.pxx, self.pxy, self.pyy, px, py, zx, zy)   # y = K^-1 p
            self.apply(e, zx, zy, apx, apy)
            op_from(idx, dt, zx, zy, apx, apy, vx, vy)                          # v = A y
            alpha = rho_new / mdot(idx, m, r0x, r0y, vx, vy)
            combine(idx, 1.0, rx, ry, -alpha, vx, vy, sx, sy)                   # s = r - a v
            axpy2(idx, alpha, zx, zy, wx, wy)
            axpy2(idx, alpha, apx, apy, awx, awy)
            res = math.sqrt(mdot(idx, m, sx, sy, sx, sy)) / bnorm
            if res <= self.tol:
                return True, it, res
            precondition(idx, dt, self.pxx, self.pxy, self.pyy, sx, sy, zx, zy)   # z = K^-1 s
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
