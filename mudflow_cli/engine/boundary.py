"""Solid walls.

Morris wall particles (the paper's Models 1-3): fixed layers of particles behind each wall. Each
wall particle carries its wall line n . r = off (n the unit normal pointing into the fluid).
- Viscous terms see the wall particle with an extrapolated velocity (eq. 10),
  theta = min(theta_max, 1 + d_w / d_f), d_w, d_f the distances of the wall and the fluid particle
  from the wall line:
    "extrapolated" (eq. 10 as printed, the paper's Sim 10):  v_b = -theta v_f;
    "morris1997" (the Morris, Fox & Zhu 1997 rule the paper cites): the *relative* velocity is
      v_f - v_b = theta v_f, i.e. v_b = -(theta - 1) v_f; uncapped, this is the linear continuation
      of the fluid velocity through zero at the wall, so a Couette profile is reproduced exactly;
    "zero" (Sim 9): v_b = 0;
    "adami" (Adami, Hu & Adams 2012): v_b = -sum_f v_f W_bf / sum_f W_bf, the mirror of the
      kernel-averaged fluid velocity around the wall particle (one value per wall particle).
- Pressure: the wall particle's pressure is extrapolated from its fluid neighbours so that a
  hydrostatic column is held without leakage (Adami, Hu & Adams 2012, eq. 27, fixed walls):
      p_w = [ sum_f p_f W_wf + g . sum_f rho_f (r_w - r_f) W_wf ] / sum_f W_wf,  p_w >= 0,
  and its density follows from eq. 7, rho_w = rho0 + p_w / c^2. For a fluid particle whose kernel
  is cut by the free surface (tr(M)/2 < 0.8, rates.SURFACE_SUPPORT) the fluid side of the
  fluid-wall pressure term counts as max(p_f, p_w): a particle of a layer one or two particles
  thick (p_f ~ 0) then gets the support a full column would give it. With the plain symmetric term
  it gets half, and such particles sank through the bed of the Laigle–Coussot flume at dp = 6 mm;
  applied to every particle the floor would disturb a hydrostatic column (residual speeds 1 %
  instead of 0.1 % of sqrt(g H)), applied at the surface only it does not.
  A wall particle with no fluid neighbour keeps p_w = 0 and takes no part.

Monaghan–Kajtar (2009) boundary forces (the paper's Model-0): one line of boundary particles on
the wall line, spacing db = dp / beta; each repels a fluid particle within 2h with
  a_i = (K / beta) r_ik / |r_ik|^2 Phi(|r_ik| / h) 2 m_k / (m_i + m_k),
Phi the dimensionless Wendland C4 shape (Phi(0) = 1), K = k g H (H the initial dam height, k the
case key numerics.monaghan_strength, default 0.5), plus the
fluid's viscous term (eq. 6 form, the boundary particle at rest with the fluid's viscosity), which
gives no-slip friction and damps the spring-like normal motion of the repulsion (without it the
Sim 0 flume leaks or compresses within 0.1 s).
"""

from numba import njit, prange

from mudflow_cli.engine.cells import FLUID, min_image
from mudflow_cli.engine.rheology import hb_viscosity
from mudflow_cli.engine.clusters import lane_offsets
from mudflow_cli.engine.kernel import kernel_shape_lanes, lane_factors
from mudflow_cli.engine.flags import FASTMATH
from mudflow_cli.engine.simd import LANES, vload, vselect, vsplat, vsqrt, vsum

WALL_EXTRAPOLATED = 0
WALL_ZERO = 1
WALL_MORRIS1997 = 2
WALL_ADAMI = 3

WALL_SHEAR_PARTICLES = 0     # the viscous pairs of the wall particles (eq. 10 velocities)
WALL_SHEAR_LINEAR = 1        # wall shear-stress closure, gdot_w = u_t / d_f (eq. WS2a)
WALL_SHEAR_QUADRATIC = 2     # wall shear-stress closure, gdot_w = 2 u_t / d_f - du_t/dn (WS2b)
WALL_SHEAR_LAYER = 3         # wall shear-stress closure of a gravity-driven layer (WS2c)


@njit(cache=True, parallel=True, error_model="numpy")
def wall_pressure_pass(lists, box, model, fs, x, y, mass, wslot, p_wall, rho_wall, u_wall, v_wall,
                       rho_s, vol_s, irho_s, prho2_s, u_s, v_s, which):
    """Adami et al. (2012) pressure (and eq. 7 density) of the wall targets `which` of `lists`
    (groups.py; target indices t >= lists.n_fluid: the engine passes those with fluid in their
    list, and after each rebuild once the others, which get p = 0, rho0 and zero velocity, so
    that two threads share the walls in contact by halves) from its fluid clusters (padded
    slots `fs`: x, y, u, v, rho, mass), into p_wall and rho_wall, and the mirrored
    kernel-averaged fluid velocity (used by wall_velocity = "adami") into u_wall, v_wall (the
    arrays of groups.Walls, passed one by one: a store into an array taken from a tuple
    argument can be lost, see implicit_viscosity.cg_solve); the same,
    with m / rho, 1 / rho and p / rho^2, into the wall's padded slot wslot[w] (groups.WallSlots
    rho, vol, irho, prho2, u, v); (x, y) the particle positions (the wall target's). Filler lanes
    (zero mass) weigh nothing."""
    targets, wf_start, wf_cl = lists.targets, lists.wf_start, lists.wf_cl
    n_fluid_targets = lists.n_fluid
    rho0 = model.rho0
    irho0 = 1.0 / rho0
    c2 = model.c * model.c
    gx = model.gx
    gy = model.gy
    ih, _, cw = lane_factors(model.h)
    for r in prange(which.size):
        t = which[r]
        w = targets[t]
        xw = x[w]
        yw = y[w]
        sw = vsplat(0.0)
        sp = vsplat(0.0)
        sg = vsplat(0.0)
        su = vsplat(0.0)
        sv = vsplat(0.0)
        q = t - n_fluid_targets
        for k in range(wf_start[q], wf_start[q + 1]):
            s0 = wf_cl[k] * LANES
            dx, dy, r2 = lane_offsets(xw, yw, fs.x, fs.y, s0, box)
            wk = vselect(vload(fs.mass, s0) > 0.0, cw * kernel_shape_lanes(vsqrt(r2), ih),
                         vsplat(0.0))
            sw = sw + wk
            sp = sp + c2 * (vload(fs.rho, s0) - rho0) * wk
            sg = sg + (gx * dx + gy * dy) * wk
            su = su + vload(fs.u, s0) * wk
            sv = sv + vload(fs.v, s0) * wk
        tw = vsum(sw)
        if tw > 0.0:
            p = (vsum(sp) + rho0 * vsum(sg)) / tw
            if p < 0.0:
                p = 0.0
            u_wall[w] = -vsum(su) / tw
            v_wall[w] = -vsum(sv) / tw
        else:
            p = 0.0
            u_wall[w] = 0.0
            v_wall[w] = 0.0
        p_wall[w] = p
        rw = rho0 + p / c2
        rho_wall[w] = rw
        s = wslot[w]
        irw = 1.0 / rw
        rho_s[s] = rw
        vol_s[s] = mass[w] * irho0         # its geometric volume: its share of the wall's area
        irho_s[s] = irw
        prho2_s[s] = p * irw * irw
        u_s[s] = u_wall[w]
        v_s[s] = v_wall[w]


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def wall_contact(near, lists, box, walls, xs, ys, u, v, contact, half_width, dt, x, y, acted):
    """Impermeability of the wall line (eq. W3), between the kick and the last half drift of a
    step: a fluid particle whose mid-step centre (xs, ys) is closer than `contact` [m] to the
    wall line of a wall (or boundary) particle it stands over (tangential offset <= half_width
    [m]) and that moves into it (v . n < 0) loses that normal velocity component,
    v <- v - (v . n) n (a perfectly inelastic contact: the wall's reaction), and its drift is
    redone, x = xs + dt/2 v. Mass is untouched; acted[i] = 1 where it acted (left as it was for
    the others). `near`: the fluid targets of `lists` with a wall cluster in their list; the
    wall particles are taken in list order, cluster by cluster."""
    targets, fw_start, fw_cl, wsrc = lists.targets, lists.fw_start, lists.fw_cl, lists.wsrc
    per_x, per_y, lx, ly = box
    kind, wnx, wny, woff = walls.kind, walls.nx, walls.ny, walls.off
    half = 0.5 * dt
    for q in prange(near.size):
        t = near[q]
        i = targets[t]
        acted[i] = 0
        if kind[i] != FLUID:
            continue
        xi = xs[i]
        yi = ys[i]
        for k in range(fw_start[t], fw_start[t + 1]):
            for s in range(fw_cl[k] * LANES, fw_cl[k] * LANES + LANES):
                j = wsrc[s]
                if j < 0:
                    continue                   # a filler slot
                nx = wnx[j]
                ny = wny[j]
                if nx * xi + ny * yi - woff[j] >= contact:
                    continue
                dx, dy = min_image(xi - x[j], yi - y[j], per_x, per_y, lx, ly)
                if abs(ny * dx - nx * dy) > half_width:
                    continue                   # not over this wall particle (e.g. past an open end)
                vn = u[i] * nx + v[i] * ny
                if vn < 0.0:
                    u[i] -= vn * nx
                    v[i] -= vn * ny
                    acted[i] = 1
        if acted[i]:
            x[i] = xi + half * u[i]
            y[i] = yi + half * v[i]


# -- pair terms on a cluster of LANES wall particles (simd vectors; the pair loops) ------------

@njit(cache=True, error_model="numpy", inline="always")
def wall_theta_lanes(mode, theta_max, nx, ny, off, dw, xf, yf):
    """theta' of the wall velocity w_b = -theta' v_f of eq. 10 and its variants (not "adami")
    for a cluster of wall particles (wall line nx, ny, off and their own distance
    dw = off - n . r_w behind it, simd vectors) seen from fluid particle (xf, yf): theta =
    min(theta_max, 1 + d_w / d_f), d_f = n . r_f - off, theta_max where the fluid particle is not
    in front of a wall line (and in filler lanes); theta - 1 for "morris1997", 0 for "zero"."""
    if mode == WALL_ZERO:
        return vsplat(0.0)
    d_f = nx * xf + ny * yf - off
    theta = 1.0 + dw / d_f
    theta = vselect(theta > theta_max, vsplat(theta_max), theta)
    theta = vselect(d_f > 0.0, theta, vsplat(theta_max))
    if mode == WALL_MORRIS1997:
        theta = theta - 1.0
    return theta


@njit(cache=True, error_model="numpy", inline="always")
def monaghan_kajtar_lanes(k_over_beta, m_i, m_k, dx, dy, r2, ih):
    """Monaghan–Kajtar repulsion on fluid i from a cluster of boundary particles k [m/s^2]
    (simd vectors; ih = 1/h); zero at r = 0."""
    s = k_over_beta * kernel_shape_lanes(vsqrt(r2), ih) / r2 * (2.0 * m_k / (m_i + m_k))
    s = vselect(r2 > 0.0, s, vsplat(0.0))
    return s * dx, s * dy


# -- wall shear-stress closure (numerics.wall_shear; docs/equations.md, eqs. WS1-WS4) -----------

@njit(cache=True, fastmath=False)
def _hb_rate(tau, K, n_index, tau_c):
    """The ideal Herschel–Bulkley shear rate [1/s] under stress tau [Pa] (odd in tau, 0 where
    |tau| <= tau_c): ((|tau| - tau_c) / K)^(1/n)."""
    a = abs(tau) - tau_c
    if a <= 0.0:
        return 0.0
    g = (a / K) ** (1.0 / n_index)
    return g if tau > 0.0 else -g


@njit(cache=True, fastmath=False)
def _hb_rate_integral(tau, K, n_index, tau_c):
    """Phi(tau) = int_0^tau of _hb_rate [Pa/s]: K n / (n + 1) ((|tau| - tau_c) / K)^((n+1)/n),
    odd in tau."""
    a = abs(tau) - tau_c
    if a <= 0.0:
        return 0.0
    f = K * n_index / (n_index + 1.0) * (a / K) ** ((n_index + 1.0) / n_index)
    return f if tau > 0.0 else -f


@njit(cache=True, fastmath=False)
def layer_wall_stress(ut, d_f, G, K, n_index, tau_c):
    """tau_w [Pa] of eq. WS2c: the wall shear stress of a steady layer whose shear stress falls
    linearly away from the wall, tau(z) = tau_w - G z (G [Pa/m] the driving force per volume
    along the flow: rho g . t for a layer driven by gravity), with the fluid's ideal
    Herschel–Bulkley rate, so that the speed at the particle's distance d_f is its own ut:

        ut = int_0^d_f gdot(tau_w - G z) dz = (Phi(tau_w) - Phi(tau_w - G d_f)) / G.

    The mean rate ut / d_f is gdot at some stress of [tau_w - G d_f, tau_w], so tau_w lies within
    |G| d_f of tau_l = tau_c + K (ut / d_f)^n (the linear closure's stress, G = 0); Newton's
    method kept inside that bracket (bisection where a step leaves it). Exact for a uniform
    Herschel–Bulkley layer on an incline and for Newtonian Poiseuille flow (tau_w = K ut / d_f
    + G d_f / 2, WS2b's parabola)."""
    rate = ut / d_f
    tau_l = tau_c + K * rate ** n_index
    span = G * d_f
    if not abs(span) > 1e-12 * tau_l:
        return tau_l
    lo = min(tau_l, tau_l + span)
    hi = max(tau_l, tau_l + span)
    t = 0.5 * (lo + hi)
    for _ in range(100):
        f = (_hb_rate_integral(t, K, n_index, tau_c)
             - _hb_rate_integral(t - span, K, n_index, tau_c)) / span - rate
        if f == 0.0:
            return t
        if f > 0.0:
            hi = t
        else:
            lo = t
        if hi - lo <= 1e-14 * abs(t):
            return t
        df = (_hb_rate(t, K, n_index, tau_c) - _hb_rate(t - span, K, n_index, tau_c)) / span
        nt = t - f / df if df > 0.0 else 0.5 * (lo + hi)     # bisection where Newton cannot
        if not (lo < nt < hi):
            nt = 0.5 * (lo + hi)
        if abs(nt - t) <= 1e-14 * abs(t):
            return nt
        t = nt
    return t


@njit(cache=True, fastmath=False, inline="always")
def wall_closure_viscosity(mode, ut, d_f, dudn, G, K, n_index, tau_c, B, eta_cap):
    """eta_w [Pa s] of the wall closure (eq. WS3): the wall shear stress is
    tau_w = eta(gdot_w) gdot_w (eq. 2, capped) at the wall shear rate gdot_w estimated from the
    fluid particle's tangential speed ut >= 0 [m/s] at distance d_f > 0 [m] from the wall line
    and, for WALL_SHEAR_QUADRATIC, its own SPH derivative dudn = t . L n [1/s] of the tangential
    velocity along the wall normal:
        linear (WS2a):    gdot_w = ut / d_f                    (exact for Couette flow);
        quadratic (WS2b): gdot_w = r ut / d_f, r = 2 - dudn d_f / ut clipped to [0, 2]
                          (the parabola through u(0) = 0 with u(d_f) = ut, u'(d_f) = dudn:
                          exact for Couette and Newtonian Poiseuille flow);
        layer (WS2c):     tau_w = layer_wall_stress(ut, d_f, G), G = rho g . t [Pa/m], and
                          eta_w = tau_w d_f / ut capped at eta_cap (a plug sliding slower than
                          d_f / B creeps as the regularised law does).
    The closure pairs drag with the linear extrapolation ut / d_f of eq. 10 (morris1997,
    uncapped), so they carry tau_w when their viscosity is eta_w = tau_w d_f / ut
    = r eta(r ut / d_f); at ut = 0, eta(0) (the cap for n < 1)."""
    if ut > 0.0:
        rate = ut / d_f
        if mode == WALL_SHEAR_LAYER:
            tau_w = layer_wall_stress(ut, d_f, G, K, n_index, tau_c)
            return min(max(tau_w, 0.0) / rate, eta_cap)
        r = 1.0
        if mode == WALL_SHEAR_QUADRATIC:
            r = 2.0 - dudn / rate
            if r < 0.0:
                r = 0.0
            elif r > 2.0:
                r = 2.0
        return r * hb_viscosity(r * rate, K, n_index, tau_c, B, eta_cap)
    return hb_viscosity(0.0, K, n_index, tau_c, B, eta_cap)
