"""The pair loops of one force evaluation, in vector form (simd.py) on the cluster
layout (clusters.py): each fluid target i sums over its lists of neighbour clusters, LANES
neighbours at a time, one accumulator lane per neighbour of a cluster, and reduces the lanes
once at the end in a fixed order (simd.vsum). Threads never write to the same place and every
sum has one order, so 1 or N threads give the same bits.

Pass 1, `density_strain_pass`: d rho/dt (eq. 3, eq. 9), the velocity gradient, the shear rate and
viscosity (eq. 2) and, for eq. 5, the deviatoric stress; packs the list entries with a lane inside
the kernel support with their F_ij (groups.Near), over which every later pair loop of the step
runs.
Between them, `pair_viscosity_pass`: the chord pair viscosity (eqs. PV1-PV3; with
model.chord_span = SPAN_BALANCE PV2's span is eq. PV5's) of each fluid pair, computed once for
both its particles.
Pass 2, `momentum_pass`: pressure + viscous (eq. 4 | 5 | 6) + artificial viscosity (eq. 8) +
walls (Morris particles or Monaghan–Kajtar forces) + gravity.

The pair terms are those of continuity.py, momentum.py and boundary.py, in their lane forms: a
filler lane or a lane outside the support has F = 0 (kernel.kernel_f_lanes) and zero mass and
volume, and every quantity it multiplies is finite (the divisions that could be 0/0 are
replaced by `vselect`), so it adds exactly zero.
"""

from numba import njit, prange

from mudflow_cli.engine.boundary import (WALL_ADAMI, WALL_SHEAR_LAYER, WALL_SHEAR_PARTICLES,
                                         monaghan_kajtar_lanes, wall_closure_viscosity,
                                         wall_theta_lanes)
from mudflow_cli.engine.clusters import lane_offsets
from mudflow_cli.engine.flags import FASTMATH
from mudflow_cli.engine.kernel import kernel_f_lanes, lane_factors
from mudflow_cli.engine.continuity import continuity_pair, rusanov_pair
from mudflow_cli.engine.momentum import (CLEARY, MORRIS, PAIR_CHORD, SPAN_BALANCE, STRESS,
                                         artificial_lanes,
                                         chord_rate_lanes, coefficient_lanes, moment_factor_lanes,
                                         pressure_lanes, stress_span_lanes, viscous_lanes)
from mudflow_cli.engine.rheology import chord_viscosity_lanes, hb_viscosity, shear_rate
from mudflow_cli.engine.simd import (LANES, vabs, vany, vcat, vhigh, vlane, vload, vlow, vselect,
                                     vsplat, vsqrt, vstore, vsum)

BOUNDARY_MORRIS = 0
BOUNDARY_MONAGHAN = 1
SURFACE_SUPPORT = 0.8      # support = tr(M)/2 below this: the kernel is cut by a free surface
IMPEDANCE_NONE = 0         # wall pressure additions for an approaching particle (boundary.py)
IMPEDANCE_ACOUSTIC = 1     # rho c |v_n|
IMPEDANCE_LIMITED = 2      # rho min(3 |v_n|, c) |v_n|
FAR_WALL = 1e300           # "no wall line in front" in the nearest-wall search of pass 1
MOMENT_FULL = 0.95        # eq. WS5 acts where the support is full, tr(M)/2 >= this
MOMENT_RANGE = 2.0        # and its factor is clipped to [1/2, 2]


@njit(cache=True, parallel=True, error_model="numpy")
def density_strain_pass(lists, box, model, fs, ws, x, y, u, v, rho, near_ff_end, near_ff_cl,
                        near_ff_f, near_fw_end, near_fw_cl, near_fw_f, near_ff_k, drho, eta, txx,
                        txy, tyy, support, eta_wall, d_wall, phi_wall, lxx_o, lxy_o, lyx_o, lyy_o,
                        gdot_o, grx, gry):
    """Pass 1 over the fluid targets of `lists` (groups.py), the neighbours read from the padded
    slots `fs` / `ws` (groups.Slots, WallSlots: positions, velocities, densities, masses,
    volumes), the target from (x, y, u, v, rho). Writes the fields of groups.Near (the entries
    with a lane inside r < 2h, in list order, and their F_ij), drho, eta and (eq. 5)
    tau = (txx, txy, tyy); support = tr(M)/2.

    The Near arrays are separate arguments, not a group: with an array unpacked from a tuple
    argument, Numba 0.68.1 dropped the store near_end[t] = m of a value carried through the loop
    body (test_near_pairs_are_the_list_entries_inside_the_support).

    Wall neighbours: continuity sees the wall's own zero velocity, the velocity gradient the
    velocity of eq. 10 (boundary.wall_theta_lanes; "adami": the mirrored average ws.u, ws.v);
    Monaghan–Kajtar boundary particles take no part (packed only, for pass 2).
    (model.hydro_x, model.hydro_y) = rho0 g / c^2 (zero for eq. 9 as printed), see continuity.py.
    With model.rusanov_gradient (eq. R1) eq. 9 discounts instead the pair's mean local density
    gradient, (grad rho_i + grad rho_j)/2 . r_ij (a wall pair keeps rho0 g / c^2 . r_ij, the
    hydrostatic part its extrapolated density is built with), read from the
    slots fs.grx, fs.gry (the last evaluation's) and from (grx[i], gry[i]), which it then
    overwrites with this evaluation's renormalised gradient M^-1 sum_j V_j (rho_j - rho_i) F r_ij
    (fluid and Morris wall neighbours; rho0 g / c^2 where det M <= 0.05 or the kernel is cut by
    a free surface, tr(M)/2 < SURFACE_SUPPORT).
    With model.correct_gradient the velocity gradient is renormalised, L <- L M^-1 with
    M = -sum_j V_j r_ij (x) grad_i W_ij (Bonet & Lok 1999), exact for any linear velocity field
    even where the kernel is truncated (free surface); left uncorrected where det M <= 0.05
    (a particle with almost no neighbours).

    With the wall shear-stress closure (model.wall_shear, boundary.wall_closure_viscosity,
    eqs. WS1-WS4) it also finds each fluid particle's nearest wall line in front of it (the
    smallest d_f = n . r_i - off > 0 of its wall neighbours, lanes reduced in lane order) and
    writes d_wall = max(d_f, model.wall_floor) [m] and the closure viscosity eta_wall [Pa s] from
    the tangential velocity and the renormalised gradient; d_wall = 0 where there is none (and
    everywhere with the wall particles' pairs, the default); with model.wall_moment phi_wall,
    eq. WS5's factor on the closure pairs (1 where it does not act). (lxx_o, lxy_o, lyx_o,
    lyy_o) gets the (renormalised) velocity gradient and gdot_o the shear rate, for the chord
    pair viscosity
    (momentum.chord_rate_lanes).
    """
    ff_start, ff_cl, fw_start, fw_cl = lists.ff_start, lists.ff_cl, lists.fw_start, lists.fw_cl
    h = model.h
    c = model.c
    rusanov_coef = model.rusanov
    hydro_x = model.hydro_x
    hydro_y = model.hydro_y
    morris_walls = model.boundary == BOUNDARY_MORRIS
    wall_mode = model.wall_mode
    theta_max = model.theta_max
    K = model.K
    n_index = model.n_index
    tau_c = model.tau_c
    B = model.B
    eta_cap = model.eta_cap
    momentum = model.momentum
    correct_gradient = model.correct_gradient
    closure = morris_walls and model.wall_shear != WALL_SHEAR_PARTICLES
    wall_shear = model.wall_shear
    wall_floor = model.wall_floor
    moment = closure and model.wall_moment
    local = model.rusanov_gradient          # eq. R1 (only with eq. 9 on: solver.py)
    gx = model.gx
    gy = model.gy
    ih, cf, _ = lane_factors(h)
    h2x4 = 4.0 * h * h
    for t in prange(lists.n_fluid):
        i = lists.targets[t]
        xi = x[i]
        yi = y[i]
        ui = u[i]
        vi = v[i]
        rhoi = rho[i]
        gri_x = hydro_x                     # eq. 9's discounted gradient: rho0 g / c^2 ...
        gri_y = hydro_y
        if local:                           # ... or (eq. R1) the last evaluation's local one
            gri_x = grx[i]
            gri_y = gry[i]
        sgx = vsplat(0.0)                   # eq. R1: sum_j V_j (rho_j - rho_i) F r_ij
        sgy = vsplat(0.0)
        d = vsplat(0.0)
        lxx = vsplat(0.0)
        lxy = vsplat(0.0)
        lyx = vsplat(0.0)
        lyy = vsplat(0.0)
        mxx = vsplat(0.0)
        mxy = vsplat(0.0)
        myy = vsplat(0.0)
        fmx = vsplat(0.0)                   # eq. WS5: sum_f V_f F r_if
        fmy = vsplat(0.0)
        m = ff_start[t]                     # next slot of the packed entries
        for k in range(ff_start[t], ff_start[t + 1]):
            s0 = ff_cl[k] * LANES
            dx, dy, r2 = lane_offsets(xi, yi, fs.x, fs.y, s0, box)
            if not vany(r2 < h2x4):
                continue                    # the whole cluster in the Verlet skin
            r = vsqrt(r2)
            # F = 0 where r^2 >= 4 h^2, the packing's test (kernel_f_lanes alone can leave ~1e-80
            # a few ulps beyond it): a pair is inside the support for both its particles or for
            # neither, as pair_viscosity_pass needs
            f = vselect(r2 < h2x4, kernel_f_lanes(r, ih, cf), vsplat(0.0))
            near_ff_cl[m] = ff_cl[k]
            near_ff_k[m] = k
            vstore(near_ff_f, m * LANES, f)
            m += 1
            mj = vload(fs.mass, s0)
            vj = vload(fs.vol, s0)
            uj = vload(fs.u, s0)
            vvj = vload(fs.v, s0)
            d = d + continuity_pair(mj, ui - uj, vi - vvj, dx, dy, f)      # eq. 3
            vf = vj * f
            if rusanov_coef > 0.0:                                         # eq. 9
                rhoj = vload(fs.rho, s0)
                if local:                                                  # eq. R1
                    hyd = 0.5 * ((gri_x + vload(fs.grx, s0)) * dx
                                 + (gri_y + vload(fs.gry, s0)) * dy)
                    vdr = vf * (rhoj - rhoi)
                    sgx = sgx + vdr * dx
                    sgy = sgy + vdr * dy
                else:
                    hyd = gri_x * dx + gri_y * dy
                d = d + rusanov_coef * rusanov_pair(vj, rhoi, rhoj, c, r, f, hyd)
            dux = uj - ui
            duy = vvj - vi
            lxx = lxx + vf * dux * dx
            lxy = lxy + vf * dux * dy
            lyx = lyx + vf * duy * dx
            lyy = lyy + vf * duy * dy
            mxx = mxx - vf * dx * dx
            mxy = mxy - vf * dx * dy
            myy = myy - vf * dy * dy
            if moment:
                fmx = fmx + vf * dx
                fmy = fmy + vf * dy
        near_ff_end[t] = m
        m = fw_start[t]
        dmin = vsplat(FAR_WALL)             # closure: the nearest wall line in front, per lane
        nxm = vsplat(0.0)
        nym = vsplat(0.0)
        for k in range(fw_start[t], fw_start[t + 1]):
            s0 = fw_cl[k] * LANES
            dx, dy, r2 = lane_offsets(xi, yi, ws.x, ws.y, s0, box)
            if not vany(r2 < h2x4):
                continue
            r = vsqrt(r2)
            f = kernel_f_lanes(r, ih, cf)
            near_fw_cl[m] = fw_cl[k]
            vstore(near_fw_f, m * LANES, f)
            m += 1
            if not morris_walls:
                continue
            mj = vload(ws.mass, s0)
            vj = vload(ws.vol, s0)
            d = d + continuity_pair(mj, ui, vi, dx, dy, f)   # continuity: the wall at rest
            vf = vj * f
            if rusanov_coef > 0.0:
                rhoj = vload(ws.rho, s0)
                # eq. R1 keeps the hydrostatic part on a wall pair: the wall's density is
                # extrapolated with it (boundary.wall_pressure_pass, Adami's g . r term)
                d = d + rusanov_coef * rusanov_pair(vj, rhoi, rhoj, c, r, f,
                                                    hydro_x * dx + hydro_y * dy)
                if local:
                    vdr = vf * (rhoj - rhoi)
                    sgx = sgx + vdr * dx
                    sgy = sgy + vdr * dy
            if wall_mode == WALL_ADAMI:
                dux = vload(ws.u, s0) - ui
                duy = vload(ws.v, s0) - vi
            else:                                        # eq. 10: v_b = -theta' v_i
                th = wall_theta_lanes(wall_mode, theta_max, vload(ws.nx, s0), vload(ws.ny, s0),
                                      vload(ws.off, s0), vload(ws.dw, s0), xi, yi)
                dux = -(th * ui) - ui
                duy = -(th * vi) - vi
            lxx = lxx + vf * dux * dx
            lxy = lxy + vf * dux * dy
            lyx = lyx + vf * duy * dx
            lyy = lyy + vf * duy * dy
            mxx = mxx - vf * dx * dx
            mxy = mxy - vf * dx * dy
            myy = myy - vf * dy * dy
            if closure:
                wnx = vload(ws.nx, s0)
                wny = vload(ws.ny, s0)
                dfv = wnx * xi + wny * yi - vload(ws.off, s0)
                dfv = vselect(dfv > 0.0, dfv, vsplat(FAR_WALL))    # fillers: n = 0, d_f = 0
                closer = dfv < dmin
                dmin = vselect(closer, dfv, dmin)
                nxm = vselect(closer, wnx, nxm)
                nym = vselect(closer, wny, nym)
        near_fw_end[t] = m
        drho[i] = vsum(d)
        gxx = vsum(lxx)
        gxy = vsum(lxy)
        gyx = vsum(lyx)
        gyy = vsum(lyy)
        cxx = vsum(mxx)
        cxy = vsum(mxy)
        cyy = vsum(myy)
        support[i] = 0.5 * (cxx + cyy)
        det = cxx * cyy - cxy * cxy         # det M (eq. R1, the gradient correction)
        if local:                           # eq. R1: this evaluation's gradient, M^-1 s
            if det > 0.05 and support[i] >= SURFACE_SUPPORT:
                sx = vsum(sgx)
                sy = vsum(sgy)
                grx[i] = (cyy * sx - cxy * sy) / det
                gry[i] = (cxx * sy - cxy * sx) / det
            else:
                grx[i] = hydro_x
                gry[i] = hydro_y
        if correct_gradient:
            if det > 0.05:
                # L <- L M^-1, M = -sum V_j r_ij (x) grad W_ij: exact for linear velocity fields
                ixx = cyy / det
                ixy = -cxy / det
                iyy = cxx / det
                gxx, gxy = gxx * ixx + gxy * ixy, gxx * ixy + gxy * iyy
                gyx, gyy = gyx * ixx + gyy * ixy, gyx * ixy + gyy * iyy
        g = shear_rate(gxx, gxy, gyx, gyy)
        e = hb_viscosity(g, K, n_index, tau_c, B, eta_cap)
        eta[i] = e
        lxx_o[i] = gxx
        lxy_o[i] = gxy
        lyx_o[i] = gyx
        lyy_o[i] = gyy
        gdot_o[i] = g
        if closure:
            df = FAR_WALL
            nx = 0.0
            ny = 0.0
            for ln in range(LANES):          # lane order: the first of equal distances wins
                if vlane(dmin, ln) < df:
                    df = vlane(dmin, ln)
                    nx = vlane(nxm, ln)
                    ny = vlane(nym, ln)
            if df < FAR_WALL:
                zi = df                      # the particle's own distance, before the floor
                df = max(df, wall_floor)
                phi = 1.0
                if moment and support[i] >= MOMENT_FULL and zi > 0.0:
                    # eq. WS5: the closure's pairs carry what a linear profile u = G zeta gives
                    # the fluid pairs, sum_f V_f F (zeta_f - zeta_i) = -n . sum_f V_f F r_if
                    f1 = -(nx * vsum(fmx) + ny * vsum(fmy))
                    w1 = vsplat(0.0)
                    for k in range(fw_start[t], near_fw_end[t]):
                        s0 = near_fw_cl[k] * LANES
                        wnx = vload(ws.nx, s0)
                        wny = vload(ws.ny, s0)
                        dfv = wnx * xi + wny * yi - vload(ws.off, s0)
                        dfv = vselect(dfv > df, dfv, vsplat(df))
                        # WS4's weight of the pair times u_i = G zeta_i
                        w1 = w1 + vload(ws.vol, s0) * vload(near_fw_f, k * LANES) * (
                            1.0 + vload(ws.dw, s0) / dfv) * zi
                    w = vsum(w1)
                    if w < 0.0 and f1 < 0.0:
                        phi = min(max(f1 / w, 1.0 / MOMENT_RANGE), MOMENT_RANGE)
                phi_wall[i] = phi
                un = ui * nx + vi * ny
                utx = ui - un * nx
                uty = vi - un * ny
                ut = (utx * utx + uty * uty) ** 0.5
                dudn = 0.0
                if ut > 0.0:                 # t . L n, t = u_t / |u_t|
                    dudn = (utx * (gxx * nx + gxy * ny) + uty * (gyx * nx + gyy * ny)) / ut
                drive = 0.0                  # WS2c: rho g . t, the layer's driving force
                if wall_shear == WALL_SHEAR_LAYER and ut > 0.0:
                    drive = rhoi * (gx * utx + gy * uty) / ut
                eta_wall[i] = wall_closure_viscosity(wall_shear, ut, df, dudn, drive, K,
                                                     n_index, tau_c, B, eta_cap)
                d_wall[i] = df
            else:
                eta_wall[i] = 0.0
                d_wall[i] = 0.0
                phi_wall[i] = 1.0
        if momentum == STRESS:
            txx[i] = e * (gxx - gyy)          # 2 eta D'_xx
            txy[i] = e * (gxy + gyx)          # 2 eta D'_xy
            tyy[i] = -e * (gxx - gyy)


@njit(cache=True, fastmath=FASTMATH)
def particle_terms(n_fluid, model, rho, mass, fslot, vol, irho, prho2, vol_s, irho_s, prho2_s):
    """Per-fluid-particle factors of the pair terms, so the pair loops never divide by a
    density: vol = m / rho, irho = 1 / rho, prho2 = p / rho^2 (p of eq. 7), at the particles
    and in their padded slots (fslot: the slot of each particle, groups.Slots vol, irho, prho2).
    The walls' are written by the wall pass (boundary.wall_pressure_pass). Serial, as the
    kernels of integrate.py (the work costs less than a parallel region)."""
    rho0 = model.rho0
    c2 = model.c * model.c
    for i in range(n_fluid):
        r = rho[i]
        ir = 1.0 / r
        vol[i] = mass[i] * ir
        irho[i] = ir
        prho2[i] = c2 * (r - rho0) * ir * ir
        s = fslot[i]
        if s >= 0:
            vol_s[s] = vol[i]
            irho_s[s] = ir
            prho2_s[s] = prho2[i]


@njit(cache=True, error_model="numpy", inline="always")
def _put_pair_eta(pair_eta, rev, q, mirror, e):
    """The pair viscosities e of one list entry (LANES values at q) and, with `mirror`, each
    lane's value into the lane particle's entry for the target (rev: clusters.reverse_entries)."""
    vstore(pair_eta, q, e)
    if mirror:
        for ln in range(LANES):
            other = rev[q + ln]
            if other >= 0:
                pair_eta[other] = vlane(e, ln)


@njit(cache=True, parallel=True, error_model="numpy")
def pair_viscosity_pass(lists, box, model, fs, x, y, u, v, fslot, near, rev, pair_eta):
    """The chord pair viscosity (eqs. PV1-PV3: momentum.chord_rate_lanes,
    rheology.chord_viscosity_lanes) of every fluid pair of `near` [Pa s], computed once per pair
    for pass 2 (momentum_pass), between pass 1 (which wrote the slots' L and gdot) and pass 2.
    Fluid target i (cluster ci = fslot[i] // LANES) takes its `near` entries whose cluster is
    ci or comes after it, writes each into pair_eta at its list entry (near.ff_k, LANES values)
    and, for a cluster after ci, each lane's value into the lane particle's entry for i as well
    (rev: clusters.reverse_entries); the entries of clusters before ci are written by their
    lanes' targets. Both entries of a pair hold the same bits, those each target would compute
    itself: chord_rate_lanes is symmetric in (i, j) to the bit. Every element has one writer,
    so any thread count gives the same bits. Lanes outside the support keep an older (finite)
    value; pass 2 multiplies them by F = 0. With model.chord_span = SPAN_BALANCE the span of
    PV2 is the stress span of eq. PV5 (momentum.stress_span_lanes) from the slots' viscous
    acceleration of the last step (fs.avx, fs.avy). The chord arithmetic runs on two entries
    at once (simd.vcat: 2 LANES lanes, twice the work per instruction; the bits of one entry at
    a time, each lane being its own pair)."""
    ff_start = lists.ff_start
    ff_end, ff_cl, ff_k = near.ff_end, near.ff_cl, near.ff_k
    K = model.K
    n_index = model.n_index
    tau_c = model.tau_c
    B = model.B
    eta_cap = model.eta_cap
    balance = model.chord_span == SPAN_BALANCE
    rho0 = model.rho0
    for t in prange(lists.n_fluid):
        i = lists.targets[t]
        xi = x[i]
        yi = y[i]
        ui = u[i]
        vi = v[i]
        si = fslot[i]
        avxi = fs.avx[si]
        avyi = fs.avy[si]
        ci = si // LANES
        gi = fs.gdot[si]
        lxxi = fs.lxx[si]
        lxyi = fs.lxy[si]
        lyxi = fs.lyx[si]
        lyyi = fs.lyy[si]
        held = False                        # an entry whose viscosity waits for the next one
        held_q = 0
        held_mirror = False
        held_c = vsplat(0.0)
        held_span = vsplat(0.0)
        for k in range(ff_start[t], ff_end[t]):
            cj = ff_cl[k]
            if cj < ci:
                continue                    # written by the lanes' own targets
            s0 = cj * LANES
            dx, dy, r2 = lane_offsets(xi, yi, fs.x, fs.y, s0, box)
            vxij = ui - vload(fs.u, s0)
            vyij = vi - vload(fs.v, s0)
            gj = vload(fs.gdot, s0)
            cij = chord_rate_lanes(gi, gj, lxxi, lxyi, lyxi, lyyi, vload(fs.lxx, s0),
                                   vload(fs.lxy, s0), vload(fs.lyx, s0), vload(fs.lyy, s0),
                                   vxij, vyij, dx, dy, r2)
            if balance:                     # eq. PV5: the stress span of the momentum balance
                span = stress_span_lanes(gi, gj, lxxi, lxyi, lyxi, lyyi, vload(fs.lxx, s0),
                                         vload(fs.lxy, s0), vload(fs.lyx, s0),
                                         vload(fs.lyy, s0), avxi, avyi, vload(fs.avx, s0),
                                         vload(fs.avy, s0), dx, dy, r2, rho0)
            else:
                span = vabs(gj - gi)
            q = ff_k[k] * LANES
            if not held:                    # wait for a second entry: both in one call
                held = True
                held_q = q
                held_mirror = cj > ci
                held_c = cij
                held_span = span
                continue
            e = chord_viscosity_lanes(vcat(held_c, cij), vcat(held_span, span), K, n_index,
                                      tau_c, B, eta_cap, balance)
            _put_pair_eta(pair_eta, rev, held_q, held_mirror, vlow(e))
            _put_pair_eta(pair_eta, rev, q, cj > ci, vhigh(e))
            held = False
        if held:                            # an odd entry left: its lanes twice
            e = chord_viscosity_lanes(vcat(held_c, held_c), vcat(held_span, held_span), K,
                                      n_index, tau_c, B, eta_cap, balance)
            _put_pair_eta(pair_eta, rev, held_q, held_mirror, vlow(e))


@njit(cache=True, parallel=True, error_model="numpy")
def momentum_pass(lists, box, model, fs, ws, x, y, u, v, mass, irho, prho2, support, eta, txx,
                  txy, tyy, eta_wall, d_wall, phi_wall, fslot, near, pair_eta, viscous, ff_coef,
                  fw_coef, qxx, qxy, qyy, pxx, pxy, pyy, ax, ay, avx, avy):
    """Pass 2 over the entries of `near` (groups.Near, written by pass 1) of each fluid target of
    `lists`: total acceleration (ax, ay) of each fluid particle, the neighbours read from the
    padded slots `fs` (x, y, u, v, mass, irho, prho2, eta, tau) and `ws` (x, y, mass, wall lines,
    irho, prho2, u, v). Without `viscous` the viscous terms (eqs. 4, 5, 6, and the
    Monaghan–Kajtar friction) are left out, for the implicit viscous step (implicit_viscosity.py),
    whose frozen operator (groups.Operator: ff_coef, fw_coef per `near` entry and lane, the
    walls' part Q = (qxx, qxy, qyy) and the diagonal blocks of -A, pxx, pxy, pyy) is written
    instead, from the same pair quantities. With model.impedance a Morris wall particle adds the
    acoustic (Riemann) pressure rho_i c max(0, -v_i . n) of a fluid particle approaching the wall
    to its pressure (boundary.py, eq. W2); a wall particle's pressure pair counts its mass at
    its extrapolated density, m_w rho_w / rho0 (eq. W4). With the wall shear-stress closure
    (model.wall_shear)
    the viscous pairs of a fluid particle with its wall particles are replaced by the closure
    pairs of eq. WS4 (viscosity eta_wall, distance d_wall of pass 1; tangential velocity only;
    with model.wall_moment each scaled by pass 1's phi_wall, eq. WS5), for every momentum
    form; pressure, eq. 8 and the impedance stay as they are. With
    model.pair_viscosity = PAIR_CHORD (eqs. 4, 6) a fluid pair's viscosity is its own (eqs.
    PV1-PV3), read from pair_eta at the entry's list entry near.ff_k (pair_viscosity_pass), and
    with model.normalise every viscous pair term is divided by the mean kernel moment of its two
    particles (eq. PV4, the slots' supp; a wall pair by the fluid particle's own). With
    model.chord_span = SPAN_BALANCE a closure pair carries the stress at its midpoint (eq. PV6,
    from the slots' viscous acceleration of the last step) and, with `viscous`, the viscous part
    of the acceleration is written to (avx, avy) for the next step's eqs. PV5 and PV6."""
    ff_start, fw_start = lists.ff_start, lists.fw_start
    ff_end, ff_cl, ff_f, fw_end, fw_cl, fw_f, ff_k = near
    h = model.h
    c = model.c
    rho0 = model.rho0
    alpha = model.alpha
    beta = model.beta
    momentum = model.momentum
    cleary = momentum == CLEARY
    morris_walls = model.boundary == BOUNDARY_MORRIS
    wall_mode = model.wall_mode
    adami = wall_mode == WALL_ADAMI
    theta_max = model.theta_max
    mk_k_over_beta = model.mk_k_over_beta
    impedance = model.impedance
    closure = morris_walls and model.wall_shear != WALL_SHEAR_PARTICLES
    chord = model.pair_viscosity == PAIR_CHORD and momentum != STRESS
    normalise = model.normalise
    balance = model.chord_span == SPAN_BALANCE
    moment = closure and model.wall_moment
    artificial = alpha > 0.0 or beta > 0.0
    ih = 1.0 / h
    eps = 0.01 * h * h          # eq. 8, where 1/r^2 is singular
    eps_visc = 1e-6 * h * h     # eqs. 4, 6: F r^2 is regular at r = 0 (see momentum.py)
    irho0 = 1.0 / rho0
    for t in prange(lists.n_fluid):
        i = lists.targets[t]
        xi = x[i]
        yi = y[i]
        ui = u[i]
        vi = v[i]
        iri = irho[i]
        pri = prho2[i]
        mi = mass[i]
        etai = eta[i]
        txi = txx[i]
        tyi = txy[i]
        tzi = tyy[i]
        ai = iri * iri
        surface = support[i] < SURFACE_SUPPORT
        zi = c / iri                    # acoustic impedance rho_i c of the fluid particle
        supi = fs.supp[fslot[i]]        # the normalisation (eq. PV4): i's own
        avxi = fs.avx[fslot[i]]         # eq. PV6: the last step's viscous acceleration
        avyi = fs.avy[fslot[i]]
        accx = vsplat(0.0)
        accy = vsplat(0.0)
        visx = vsplat(0.0)              # explicit: the viscous part of (accx, accy)
        visy = vsplat(0.0)
        dxx = vsplat(0.0)               # implicit: diagonal block of -A
        dxy = vsplat(0.0)
        dyy = vsplat(0.0)
        for k in range(ff_start[t], ff_end[t]):
            s0 = ff_cl[k] * LANES
            f = vload(ff_f, k * LANES)
            dx, dy, r2 = lane_offsets(xi, yi, fs.x, fs.y, s0, box)
            mj = vload(fs.mass, s0)
            irj = vload(fs.irho, s0)
            fx, fy = pressure_lanes(mj, pri, vload(fs.prho2, s0), dx, dy, f)
            accx = accx + fx
            accy = accy + fy
            vxij = ui - vload(fs.u, s0)
            vyij = vi - vload(fs.v, s0)
            etaj = vload(fs.eta, s0)
            mv = mj                         # the mass the viscous term sees
            if normalise:                   # eq. PV4
                mv = mj * moment_factor_lanes(supi, vload(fs.supp, s0))
            if chord:                       # eqs. PV1-PV3: the pair's own viscosity
                eta_a = vload(pair_eta, ff_k[k] * LANES)
                eta_b = eta_a
            else:                           # as printed: the harmonic mean of eta_i, eta_j
                eta_a = vsplat(etai)
                eta_b = etaj
            if viscous:
                if momentum == STRESS:
                    fx, fy = viscous_lanes(momentum, mv, eta_a, iri, eta_b, irj, vxij, vyij, dx,
                                           dy, r2, eps_visc, f, ai, txi, tyi, tzi,
                                           vload(fs.txx, s0), vload(fs.txy, s0),
                                           vload(fs.tyy, s0), irj * irj)
                else:
                    fx, fy = viscous_lanes(momentum, mv, eta_a, iri, eta_b, irj, vxij, vyij, dx,
                                           dy, r2, eps_visc, f, ai, txi, tyi, tzi, f, f, f, f)
                accx = accx + fx
                accy = accy + fy
                visx = visx + fx
                visy = visy + fy
            else:
                s = coefficient_lanes(cleary, mv, eta_a, eta_b, iri, irj, f, r2, eps_visc)
                vstore(ff_coef, k * LANES, s)
                if cleary:
                    dxx = dxx - s * dx * dx
                    dxy = dxy - s * dx * dy
                    dyy = dyy - s * dy * dy
                else:
                    dxx = dxx - s
                    dyy = dyy - s
            if artificial:
                fx, fy = artificial_lanes(mj, iri, irj, c, h, alpha, beta, vxij, vyij, dx, dy,
                                           r2, eps, f)
                accx = accx + fx
                accy = accy + fy
        wxx = vsplat(0.0)               # implicit: the walls' part Q of A (A_i(w) += Q w_i)
        wxy = vsplat(0.0)
        wyy = vsplat(0.0)
        for k in range(fw_start[t], fw_end[t]):
            s0 = fw_cl[k] * LANES
            f = vload(fw_f, k * LANES)
            dx, dy, r2 = lane_offsets(xi, yi, ws.x, ws.y, s0, box)
            mj = vload(ws.mass, s0)
            if not morris_walls:
                fx, fy = monaghan_kajtar_lanes(mk_k_over_beta, mi, mj, dx, dy, r2, ih)
                accx = accx + fx
                accy = accy + fy
                # the fluid's own viscosity against the boundary particle at rest (no-slip
                # friction; it also damps the normal oscillation of the repulsion)
                s = coefficient_lanes(False, mj, etai, vsplat(etai), iri, vsplat(irho0), f, r2,
                                       eps_visc)
                if viscous:
                    accx = accx + s * ui
                    accy = accy + s * vi
                    visx = visx + s * ui
                    visy = visy + s * vi
                else:
                    wxx = wxx + s
                    wyy = wyy + s
                    dxx = dxx - s
                    dyy = dyy - s
                continue
            irj = vload(ws.irho, s0)
            prw = vload(ws.prho2, s0)
            prj = prw
            if impedance != IMPEDANCE_NONE:
                vn = ui * vload(ws.nx, s0) + vi * vload(ws.ny, s0)   # approaching if < 0
                if impedance == IMPEDANCE_ACOUSTIC:
                    add = -(zi * vn * irj * irj)
                else:                                                 # beta = min(3 |v_n|, c)
                    b3 = -3.0 * vn
                    add = vselect(c < b3, vsplat(c), b3) * zi / c * (-vn) * irj * irj
                prj = vselect(vn < 0.0, prj + add, prj)
            # eq. W4: the pressure pair sees the wall particle's mass at its density,
            # m_w rho_w / rho0, so that its m / rho is its geometric volume, as a fluid
            # particle's is (masses rho dp^2); with m_w the bed row lacks a support that grows as
            # M^2 H / dp (docs/equations.md, "Walls", eq. W4)
            mp = mj * vload(ws.rho, s0) * irho0
            if surface:
                # a free-surface particle on a wall (a layer one or two particles thick) counts
                # at least the wall pressure: see boundary.py
                fx, fy = pressure_lanes(mp, vselect(prw > pri, prw, vsplat(pri)), prj, dx, dy, f)
            else:
                fx, fy = pressure_lanes(mp, pri, prj, dx, dy, f)
            accx = accx + fx
            accy = accy + fy
            if adami:
                uj = vload(ws.u, s0)
                vj = vload(ws.v, s0)
                th = vsplat(0.0)
            else:
                th = wall_theta_lanes(wall_mode, theta_max, vload(ws.nx, s0), vload(ws.ny, s0),
                                      vload(ws.off, s0), vload(ws.dw, s0), xi, yi)
                uj = -(th * ui)
                vj = -(th * vi)
            vxij = ui - uj
            vyij = vi - vj
            etaj = vsplat(etai)
            mv = mj                         # the mass the viscous term sees
            if normalise:                   # eq. PV4: the wall counts the fluid particle's S
                mv = mj * moment_factor_lanes(supi, vsplat(supi))
            if closure:
                # eq. WS4: the wall's shear stress tau_w (eq. WS3) through the pair weights of
                # the linear extrapolation (1 + d_w / d_f), on the tangential velocity only
                dwi = d_wall[i]
                if dwi > 0.0:
                    ewi = eta_wall[i]
                    wnx = vload(ws.nx, s0)
                    wny = vload(ws.ny, s0)
                    dfv = wnx * xi + wny * yi - vload(ws.off, s0)
                    dfv = vselect(dfv > dwi, dfv, vsplat(dwi))
                    # the wall particle's volume m_j / rho0: its share of the wall's area (its
                    # pressure-extrapolated density would shrink it by p_w / (rho0 c^2) ~ M^2)
                    dwv = vload(ws.dw, s0)
                    s = coefficient_lanes(False, mv, ewi, vsplat(ewi), iri, vsplat(irho0), f,
                                          r2, eps_visc) * (1.0 + dwv / dfv)
                    if moment:              # eq. WS5
                        s = s * phi_wall[i]
                    if balance and ewi > 0.0:
                        # eq. PV6: the pair carries the stress at its midpoint, (d_f - d_w)/2
                        # from the wall line, tau_w + rho (a_visc . t) (d_f - d_w)/2
                        un = ui * wnx + vi * wny
                        utx = ui - un * wnx
                        uty = vi - un * wny
                        ut2 = utx * utx + uty * uty
                        at = avxi * utx + avyi * uty
                        fac = 1.0 + (0.5 * dwi / (ewi * iri)) * at * (dfv - dwv) / vselect(
                            ut2 > 0.0, ut2, vsplat(1.0))
                        fac = vselect(ut2 > 0.0, fac, vsplat(1.0))
                        fac = vselect(fac > 0.5, fac, vsplat(0.5))
                        fac = vselect(fac < 1.5, fac, vsplat(1.5))
                        s = s * fac
                    if viscous:
                        un = ui * wnx + vi * wny
                        accx = accx + s * (ui - un * wnx)
                        accy = accy + s * (vi - un * wny)
                        visx = visx + s * (ui - un * wnx)
                        visy = visy + s * (vi - un * wny)
                    else:
                        if adami:
                            vstore(fw_coef, k * LANES, vsplat(0.0))
                        pnxx = 1.0 - wnx * wnx
                        pnxy = -(wnx * wny)
                        pnyy = 1.0 - wny * wny
                        wxx = wxx + s * pnxx
                        wxy = wxy + s * pnxy
                        wyy = wyy + s * pnyy
                        dxx = dxx - s * pnxx
                        dxy = dxy - s * pnxy
                        dyy = dyy - s * pnyy
                elif adami and not viscous:
                    vstore(fw_coef, k * LANES, vsplat(0.0))
            elif viscous:
                fx, fy = viscous_lanes(momentum, mv, etai, iri, etaj, irj, vxij, vyij, dx, dy,
                                        r2, eps_visc, f, ai, txi, tyi, tzi, vsplat(txi),
                                        vsplat(tyi), vsplat(tzi), irj * irj)
                accx = accx + fx
                accy = accy + fy
                visx = visx + fx
                visy = visy + fy
            else:
                s = coefficient_lanes(cleary, mv, etai, etaj, iri, irj, f, r2, eps_visc)
                if adami:
                    vstore(fw_coef, k * LANES, s)
                    fac = vsplat(1.0)
                else:
                    fac = 1.0 + th                      # w_b = -theta' w_i: s (1 + theta') w_i
                q = fac * s
                if cleary:
                    dxx = dxx - q * dx * dx
                    dxy = dxy - q * dx * dy
                    dyy = dyy - q * dy * dy
                    if not adami:
                        wxx = wxx + q * dx * dx
                        wxy = wxy + q * dx * dy
                        wyy = wyy + q * dy * dy
                else:
                    dxx = dxx - q
                    dyy = dyy - q
                    if not adami and momentum == MORRIS:    # eq. 5: the walls act via tau
                        wxx = wxx + q
                        wyy = wyy + q
            if artificial:
                fx, fy = artificial_lanes(mj, iri, irj, c, h, alpha, beta, vxij, vyij, dx, dy,
                                           r2, eps, f)
                accx = accx + fx
                accy = accy + fy
        ax[i] = model.gx + vsum(accx)
        ay[i] = model.gy + vsum(accy)
        if viscous and balance:         # eq. PV5 of the next step reads it
            avx[i] = vsum(visx)
            avy[i] = vsum(visy)
        if not viscous:
            pxx[i] = vsum(dxx)
            pxy[i] = vsum(dxy)
            pyy[i] = vsum(dyy)
            qxx[i] = vsum(wxx)
            qxy[i] = vsum(wxy)
            qyy[i] = vsum(wyy)
