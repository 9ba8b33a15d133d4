"""Particle set-ups for the engine's validation tests (shared by tests and benchmarks)."""

from __future__ import annotations

import math

import numpy as np

from mudflow_cli.engine import EngineOptions, ParticleArrays


def lattice(nx, ny, dp, x0=0.0, y0=0.0):
    """Cell-centred square lattice, nx * ny points, spacing dp, lower-left corner (x0, y0)."""
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return (x0 + (ix.ravel() + 0.5) * dp, y0 + (iy.ravel() + 0.5) * dp)


def channel(n_across, length_cells, dp, layers, rho0):
    """Fluid between plates y = 0 and y = L = n_across dp, periodic in x, Morris wall layers."""
    L = n_across * dp
    xf, yf = lattice(length_cells, n_across, dp)
    xb, yb = lattice(length_cells, layers, dp, 0.0, -layers * dp)
    xt, yt = lattice(length_cells, layers, dp, 0.0, L)
    nf = xf.size
    x = np.concatenate([xf, xb, xt])
    y = np.concatenate([yf, yb, yt])
    n = x.size
    nx = np.zeros(n)
    ny = np.zeros(n)
    off = np.zeros(n)
    ny[nf:nf + xb.size] = 1.0                  # bottom wall line y = 0, normal +y
    ny[nf + xb.size:] = -1.0                   # top wall line y = L, normal -y: -y = -L
    off[nf + xb.size:] = -L
    parts = ParticleArrays(x=x, y=y, u=np.zeros(n), v=np.zeros(n), rho=np.full(n, rho0),
                           mass=np.full(n, rho0 * dp * dp), n_fluid=nf,
                           wall_nx=nx, wall_ny=ny, wall_off=off)
    return parts, L


def poiseuille_series(y, t, L, nu, F, terms=200):
    """Morris et al. (1997) start-up of plane Poiseuille flow, u(y, t) [m/s]."""
    u = F / (2 * nu) * y * (L - y)
    for n in range(terms):
        k = 2 * n + 1
        u -= (4 * F * L * L / (nu * math.pi ** 3 * k ** 3) * np.sin(k * math.pi * y / L)
              * math.exp(-k * k * math.pi ** 2 * nu * t / (L * L)))
    return u


def newtonian_options(dp, h_ratio, rho0, nu, c, gx, gy, **kw):
    mu = nu * rho0
    return EngineOptions(dp=dp, h=h_ratio * dp, rho0=rho0, sound_speed=c, gravity=(gx, gy),
                         consistency=mu, flow_index=1.0, yield_stress=0.0, regularization=10.0,
                         viscosity_cap=mu, **kw)


def tank(width_cells, fluid_height_cells, dp, layers, rho0, c, g, wall_height_cells=None):
    """Fluid column at rest on a bed (y = 0) between side walls x = 0 and x = W (Morris walls),
    with the hydrostatic density of eq. 7. Returns (particles, W, H)."""
    W = width_cells * dp
    H = fluid_height_cells * dp
    top = (wall_height_cells or fluid_height_cells + 2 * layers) * dp
    t = layers * dp
    xf, yf = lattice(width_cells, fluid_height_cells, dp)
    blocks = []
    r2 = 1 / math.sqrt(2)

    def block(nx_, ny_, x0, y0, nx, ny, point):
        xb, yb = lattice(nx_, ny_, dp, x0, y0)
        k = xb.size
        blocks.append((xb, yb, np.full(k, nx), np.full(k, ny), np.full(k, nx * point[0] + ny * point[1])))

    block(width_cells, layers, 0.0, -t, 0.0, 1.0, (0.0, 0.0))
    ncol = int(round(top / dp))
    block(layers, ncol, -t, 0.0, 1.0, 0.0, (0.0, 0.0))
    block(layers, ncol, W, 0.0, -1.0, 0.0, (W, 0.0))
    block(layers, layers, -t, -t, r2, r2, (0.0, 0.0))
    block(layers, layers, W, -t, -r2, r2, (W, 0.0))
    xw, yw, nx, ny, off = [np.concatenate(c) for c in zip(*blocks)]
    nf = xf.size
    rho_f = rho0 + rho0 * g * (H - yf) / c ** 2
    x = np.concatenate([xf, xw])
    y = np.concatenate([yf, yw])
    n = x.size
    rho = np.concatenate([rho_f, np.full(xw.size, rho0)])
    parts = ParticleArrays(x=x, y=y, u=np.zeros(n), v=np.zeros(n), rho=rho, mass=rho * dp * dp,
                           n_fluid=nf, wall_nx=np.concatenate([np.zeros(nf), nx]),
                           wall_ny=np.concatenate([np.zeros(nf), ny]),
                           wall_off=np.concatenate([np.zeros(nf), off]))
    return parts, W, H


def hb_regularised_rate(tau, K, n, tau_c, B, eta_cap):
    """Shear rate g [1/s] at which the *implemented* stress min(eta(g), cap) g (eq. 2, capped)
    equals tau [Pa] (monotone in g: bisection to round-off)."""
    from mudflow_cli.engine.rheology import hb_viscosity
    lo, hi = 0.0, 1.0
    while hb_viscosity(hi, K, n, tau_c, B, eta_cap) * hi < tau:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if hb_viscosity(mid, K, n, tau_c, B, eta_cap) * mid < tau:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def hb_regularised_profile(s, H, rho, F, K, n, tau_c, B, eta_cap, samples=4001):
    """Exact steady profile of the *implemented* model (eq. 2, capped) in a channel of half-width
    H: solve min(eta(g), cap) g = rho F (H - s) for the shear rate g at distance s from the wall
    (`hb_regularised_rate`), then integrate du/ds = g from the wall (trapezoids on `samples`
    points)."""
    grid = np.linspace(0.0, H, samples)
    rates = np.array([hb_regularised_rate(rho * F * (H - sk), K, n, tau_c, B, eta_cap)
                      for sk in grid])
    u = np.concatenate([[0.0], np.cumsum(0.5 * (rates[1:] + rates[:-1]) * np.diff(grid))])
    return np.interp(s, grid, u)


def hb_ideal_profile(s, H, rho, F, K, n, tau_c):
    """Herschel–Bulkley (no regularisation) plane Poiseuille, distance s from the wall."""
    y0 = tau_c / (rho * F)
    a = n / (n + 1) * (rho * F / K) ** (1 / n)
    return a * ((H - y0) ** ((n + 1) / n) - np.maximum(H - s - y0, 0.0) ** ((n + 1) / n))


def tiny_flume_toml(*, dp=0.01, end_time=0.3, stop_after=0.05, name="tiny-lc", extra=""):
    """A Laigle–Coussot-like dam break on a 0.3 m flume with gauges at 5, 10 and 15 cm: a few
    seconds per run. Used by the campaign and scoring tests and benchmarks/campaign_throughput.py.
    `extra` is appended verbatim (e.g. an [observations] table)."""
    return f"""
[case]
name = "{name}"
description = "Laigle-Coussot-like dam break, coarse (tests and benchmarks only)"

[material]
density = 1410.0
yield_stress = 19.0
consistency = 3.5
flow_index = 0.3333333333
regularization = 10.0

[geometry]
slope = 0.21
reservoir = "wedge"
gate_height = 0.14
flume_length = 0.3

[[gauges]]
name = "G1"
x = 0.05
[[gauges]]
name = "G2"
x = 0.1
[[gauges]]
name = "G3"
x = 0.15

[gauge_settings]
threshold = 0.005
interval = 0.01

[numerics]
dp = {dp!r}

[run]
end_time = {end_time!r}
stop_after_last_arrival = {stop_after!r}
threads = 1
{extra}"""


def tiny_flume_engine(tmp_path, **toml):
    """An Engine at t = 0 of the tiny flume (tiny_flume_toml(**toml), written into tmp_path)."""
    from mudflow_cli.config.case import load_case
    from mudflow_cli.engine import Engine
    from mudflow_cli.geometry import build_particles
    from mudflow_cli.simulation import engine_options
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(**toml))
    case = load_case(path)
    parts, flume = build_particles(case)
    return Engine(parts, engine_options(case, flume))


# -- viscoplastic arrest (tests/test_viscoplastic_arrest.py, benchmarks/viscoplastic_arrest.py) ---

def incline_layer(n_layers, length_cells, dp, layers, rho0, c, g_normal):
    """Uniform layer of n_layers rows (depth h = n_layers dp) on a bed y = 0, periodic in x over
    length_cells dp, `layers` rows of Morris wall particles below, free surface above. Density
    hydrostatic in the bed-normal gravity g_normal = g cos(theta): rho = rho0 + rho0 g_normal
    (h - y) / c^2, mass rho dp^2 (as `tank`). Returns (particles, h)."""
    h = n_layers * dp
    xf, yf = lattice(length_cells, n_layers, dp)
    xb, yb = lattice(length_cells, layers, dp, 0.0, -layers * dp)
    nf = xf.size
    x = np.concatenate([xf, xb])
    y = np.concatenate([yf, yb])
    n = x.size
    ny = np.zeros(n)
    ny[nf:] = 1.0                                   # bed line y = 0, normal +y
    rho = np.concatenate([rho0 + rho0 * g_normal * (h - yf) / c ** 2, np.full(xb.size, rho0)])
    parts = ParticleArrays(x=x, y=y, u=np.zeros(n), v=np.zeros(n), rho=rho, mass=rho * dp * dp,
                           n_fluid=nf, wall_nx=np.zeros(n), wall_ny=ny, wall_off=np.zeros(n))
    return parts, h


def _on_bed_against_back_wall(xf, yf, top, dp, layers, rho0, c, g_normal, bed_length,
                              wall_height):
    """Fluid particles (xf, yf) with the depth `top` of their column, against a vertical back
    wall x = 0 on a bed y = 0 that runs to x = bed_length (open: no end wall; the bed's wall layers
    extend a kernel support beyond). Morris walls as the flume's (mudflow_cli.geometry.morris_walls:
    bed, back wall, the corner on the bisector); hydrostatic density
    rho0 + rho0 g_normal (top - y) / c^2, mass rho dp^2."""
    from mudflow_cli.geometry import morris_walls
    xw, yw, nx, ny, off = morris_walls(0.0, bed_length, False, wall_height, dp, layers)
    nf = xf.size
    rho_f = rho0 + rho0 * g_normal * (top - yf) / c ** 2
    x = np.concatenate([xf, xw])
    y = np.concatenate([yf, yw])
    n = x.size
    rho = np.concatenate([rho_f, np.full(xw.size, rho0)])
    zeros = np.zeros(nf)
    return ParticleArrays(x=x, y=y, u=np.zeros(n), v=np.zeros(n), rho=rho, mass=rho * dp * dp,
                          n_fluid=nf, wall_nx=np.concatenate([zeros, nx]),
                          wall_ny=np.concatenate([zeros, ny]),
                          wall_off=np.concatenate([zeros, off]))


def box_against_back_wall(width_cells, height_cells, dp, layers, rho0, c, g_normal, bed_length):
    """Box of fluid 0 <= x <= W = width_cells dp, 0 <= y <= H = height_cells dp, at rest against a
    vertical back wall x = 0 on an open bed y = 0 to x = bed_length, the back wall 2 H high
    (`_on_bed_against_back_wall`). In the bed frame (gravity (g sin theta, -g cos theta)) this is
    the flume's "box" reservoir with the gate removed. Returns (particles, W, H)."""
    W, H = width_cells * dp, height_cells * dp
    xf, yf = lattice(width_cells, height_cells, dp)
    parts = _on_bed_against_back_wall(xf, yf, np.full(xf.size, H), dp, layers, rho0, c,
                                      g_normal, bed_length, 2.0 * H)
    return parts, W, H


def heap_against_back_wall(depth, x_end, dp, layers, rho0, c, g_normal, bed_length):
    """A deposit of depth `depth(x)` [m] (a vectorised function, x from the back wall x = 0 to
    the tip x_end) at rest on the bed: the square lattice of spacing dp cut by the profile, each
    column x_j = (j + 1/2) dp holding round(depth(x_j) / dp) particles (its top within dp/2 of
    the profile), hydrostatic in its own column. Returns (particles, column tops [m] at x_j)."""
    xc = (np.arange(int(math.ceil(x_end / dp))) + 0.5) * dp
    xc = xc[xc < x_end]
    counts = np.floor(np.maximum(depth(xc), 0.0) / dp + 0.5).astype(int)
    xf = np.repeat(xc, counts)
    yf = np.concatenate([(np.arange(k) + 0.5) * dp for k in counts])
    top = np.repeat(counts * dp, counts)
    wall_height = float(counts.max()) * dp * 2.0
    parts = _on_bed_against_back_wall(xf, yf, top, dp, layers, rho0, c, g_normal, bed_length,
                                      wall_height)
    return parts, counts * dp


def film_regularised_profile(s, h, rho, g_along, K, n, tau_c, B, eta_cap, samples=4001,
                             compressibility=0.0):
    """Exact steady film of the implemented (capped, regularised) model on an infinite slope:
    the stress at height s above the bed is the weight along the slope of the fluid above s,
    rho g_along (h - s) -- the channel half of `hb_regularised_profile` with H = h,
    F = g_along -- or, for a layer whose density is hydrostatic,
    rho (1 + compressibility (h - s)) with compressibility = g cos(theta) / c^2 [1/m] (as
    `incline_layer` sets it up: mass rho dp^2 at that density),
    rho g_along ((h - s) + compressibility (h - s)^2 / 2). At M = 0.1 that layer is 0.5 %
    heavier than one at rho, and its plug up to 5 % faster (a thin yielded layer under a plug
    amplifies a stress change about twelvefold)."""
    if compressibility == 0.0:
        return hb_regularised_profile(s, h, rho, g_along, K, n, tau_c, B, eta_cap, samples)
    grid = np.linspace(0.0, h, samples)
    depth = h - grid
    stress = rho * g_along * (depth + 0.5 * compressibility * depth * depth)
    rates = np.array([hb_regularised_rate(t, K, n, tau_c, B, eta_cap) for t in stress])
    u = np.concatenate([[0.0], np.cumsum(0.5 * (rates[1:] + rates[:-1]) * np.diff(grid))])
    return np.interp(s, grid, u)


def papanastasiou_creep_surface_speed(h, h_stop, B):
    """Surface speed of a layer thinner than h_stop in the limit of large B with the power-law
    term dropped: tau_c (1 - exp(-B g)) = tau(s) = tau_c (h - s) / h_stop gives
    g(s) = -ln(1 - (h - s)/h_stop) / B, and u(h) = int_0^h g ds
    = (h_stop / B) [r + (1 - r) ln(1 - r)],  r = h / h_stop < 1.
    For r -> 0 this is rho g sin(theta) h^2 / (2 B tau_c), the Newtonian film of viscosity
    B tau_c."""
    r = h / h_stop
    return h_stop / B * (r + (1.0 - r) * math.log1p(-r))


def slump_profile(d, tau_c, rho, g):
    """Arrested depth on a horizontal bed at distance d behind the front,
    h = sqrt(2 tau_c d / (rho g)) (basal shear stress rho g h |dh/dx| = tau_c, shallow layer)."""
    return np.sqrt(2.0 * tau_c * np.maximum(d, 0.0) / (rho * g))


def slump_runout(area, tau_c, rho, g):
    """Front position of a slump of area `area` (per unit width) arrested against a back wall (or
    one half of a symmetric heap): area = int_0^xf sqrt(2 tau_c d / (rho g)) dd
    = (2/3) sqrt(2 tau_c / (rho g)) xf^(3/2),
    so xf = (3 area / (2 sqrt(2 tau_c / (rho g))))^(2/3)."""
    return (1.5 * area / math.sqrt(2.0 * tau_c / (rho * g))) ** (2.0 / 3.0)


def coussot_depth(d, tau_c, rho, g, theta):
    """Arrested depth (normal to the bed) at distance d behind the tip of a deposit on a slope
    theta (Coussot, Proust & Ancey 1996): D = -H - ln(1 - H), H = rho g h sin(theta) / tau_c,
    D = rho g d sin(theta)^2 / (tau_c cos(theta)); solved for H by bisection (D is monotone in
    H on [0, 1))."""
    sin, cos = math.sin(theta), math.cos(theta)
    D = np.atleast_1d(np.asarray(d, dtype=np.float64)) * rho * g * sin * sin / (tau_c * cos)
    lo, hi = np.zeros_like(D), np.ones_like(D)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        low = -mid - np.log1p(-mid) < D
        lo = np.where(low, mid, lo)
        hi = np.where(low, hi, mid)
    return 0.5 * (lo + hi) * tau_c / (rho * g * sin)


def coussot_runout(area, tau_c, rho, g, theta):
    """Distance from the back wall to the tip of a deposit of area `area` per unit width whose
    whole length follows Coussot's profile (arrested against the wall): with
    h = H h_stop, d = D d_s (h_stop = tau_c/(rho g sin), d_s = tau_c cos/(rho g sin^2)) and
    dD = H dH / (1 - H), area = h_stop d_s [-H_w^2/2 - H_w - ln(1 - H_w)], H_w the depth at the
    wall; the runout is D_w d_s with D_w = -H_w - ln(1 - H_w)."""
    sin, cos = math.sin(theta), math.cos(theta)
    h_stop, d_s = tau_c / (rho * g * sin), tau_c * cos / (rho * g * sin * sin)
    target = area / (h_stop * d_s)
    lo, hi = 0.0, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if -0.5 * mid * mid - mid - math.log1p(-mid) < target:
            lo = mid
        else:
            hi = mid
    H = 0.5 * (lo + hi)
    return (-H - math.log1p(-H)) * d_s


def deposit_depth(engine, xs, mirror_x=None):
    """Free-surface depth [m] at the bed positions xs, read as a gauge reads it
    (mudflow_cli.gauges.gauge_depths: fluid fraction 0.5, bed mirror). With mirror_x, the fluid is
    also mirrored in the vertical plane x = mirror_x (a back wall that is a symmetry plane), so
    the reading is not cut short by the missing kernel support within 2h of that wall."""
    from mudflow_cli.gauges import gauge_depths
    nf = engine.nf
    live = engine.live
    x, y = engine.x[:nf][live], engine.y[:nf][live]
    vol = engine.mass[:nf][live] / engine.rho[:nf][live]
    if mirror_x is not None:
        x = np.concatenate([x, 2.0 * mirror_x - x])
        y = np.concatenate([y, y])
        vol = np.concatenate([vol, vol])
    return gauge_depths(x, y, vol, np.ones(x.size, bool), xs, engine.o.h, engine.o.dp)


def slump_plastic_bound(d, tau_c, rho, g):
    """Thickest arrested depth at distance d behind the front that plane-strain plasticity allows
    on a horizontal bed: the horizontal force on a section of depth h is at least
    rho g h^2 / 2 - 2 tau_c h (the horizontal normal stress may fall 2 tau_c below the vertical
    one), and the bed can hold at most tau_c d of it, so
    h <= 2 l + sqrt(4 l^2 + 2 l d),  l = tau_c / (rho g).
    At d = 0 this is 4 l, the critical height of a vertical cut; for d >> l it tends to the
    long-wave profile sqrt(2 l d) (`slump_profile`) plus 2 l."""
    ell = tau_c / (rho * g)
    return 2.0 * ell + np.sqrt(4.0 * ell * ell + 2.0 * ell * np.maximum(d, 0.0))


def slump_plastic_bound_runout(area, tau_c, rho, g):
    """Front position of a deposit of area `area` against the back wall whose depth is
    `slump_plastic_bound` (the shortest runout plasticity allows): solves
    area = 2 l x + ((4 l^2 + 2 l x)^(3/2) - 8 l^3) / (3 l) by bisection."""
    ell = tau_c / (rho * g)

    def a(x):
        return 2.0 * ell * x + ((4.0 * ell * ell + 2.0 * ell * x) ** 1.5
                                - 8.0 * ell ** 3) / (3.0 * ell)
    lo, hi = 0.0, slump_runout(area, tau_c, rho, g)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if a(mid) < area else (lo, mid)
    return 0.5 * (lo + hi)


def coussot_plastic_bound(d, tau_c, rho, g, theta, steps=20000):
    """The plastic bound of `slump_plastic_bound` on a slope theta: along-bed force balance of
    the deposit between the tip and a section at d, with the along-bed normal stress up to
    2 tau_c below the bed-normal one,
    rho g cos(theta) h^2 / 2 - 2 tau_c h + rho g sin(theta) int_0^d h = tau_c d,
    i.e. dh/dd = (1 - h sin / l) / (h cos / l - 2) from h(0) = 4 l / cos(theta) (l = tau_c/(rho g));
    h rises to h_stop = l / sin(theta). Integrated with RK4 on `steps` intervals up to max(d)."""
    ell = tau_c / (rho * g)
    sin, cos = math.sin(theta), math.cos(theta)
    d = np.atleast_1d(np.asarray(d, dtype=np.float64))
    dmax = float(max(d.max(), 0.0))

    def f(h):
        return (1.0 - h * sin / ell) / (h * cos / ell - 2.0)
    grid = np.linspace(0.0, dmax, steps + 1)
    hs = np.empty(steps + 1)
    hs[0] = h = 4.0 * ell / cos
    step = dmax / steps
    for k in range(steps):
        k1 = f(h)
        k2 = f(h + 0.5 * step * k1)
        k3 = f(h + 0.5 * step * k2)
        k4 = f(h + step * k3)
        h += step * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        hs[k + 1] = h
    return np.interp(np.maximum(d, 0.0), grid, hs)


def coussot_plastic_bound_runout(area, tau_c, rho, g, theta):
    """Distance from the back wall to the tip of a deposit of area `area` whose depth is
    `coussot_plastic_bound` (the shortest runout plasticity allows on the slope)."""
    ell = tau_c / (rho * g)
    d = np.linspace(0.0, 2.0 * area / ell, 20001)
    h = coussot_plastic_bound(d, tau_c, rho, g, theta)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * np.diff(d))])
    return float(np.interp(area, cum, d))


# -- yielded layer under a plug (tests/test_yielded_layer.py, benchmarks/yielded_layer.py) -------

def film_plug_speed(delta, rho, g_along, K, n):
    """Plug speed of a uniform Herschel–Bulkley film whose yielded layer is delta thick (m/s):
    U_p = n/(n+1) (rho g sin(theta) / K)^(1/n) delta^((n+1)/n) (VALIDATION.md, film on a slope;
    `hb_ideal_profile` at the free surface)."""
    return n / (n + 1.0) * (rho * g_along / K) ** (1.0 / n) * delta ** ((n + 1.0) / n)


def yielded_layer(per_delta, delta, rho, tau_c, K, n, B, eta_cap, theta, g=9.81, cols=12,
                  layers=4, mach=0.1, start_exact=True, **options):
    """A Herschel–Bulkley layer on the incline theta whose yielded layer is `delta` thick:
    dp = delta / per_delta, total depth H = h_stop + delta rounded to whole rows
    (h_stop = tau_c / (rho g sin theta)), periodic along the bed over `cols` dp, `layers` rows of
    Morris wall particles below (`incline_layer`), c = sqrt(g cos(theta) H) / mach. With
    `start_exact` the fluid starts at the exact regularised steady profile
    (`film_regularised_profile`), so the run only relaxes to the SPH steady state.
    `options` go to EngineOptions (the engine's defaults otherwise: eq. 6, eq. 10 walls with
    the wall shear-stress closure, chord pairs and eq. PV4 since 0.3.0, implicit viscous step).
    Returns (engine, info): info has dp, H, delta (of the rounded H), h_stop, g_along,
    compressibility (g cos(theta) / c^2 of the hydrostatic density: the exact film of this
    set-up is `film_regularised_profile` with it), y0 (initial heights, input order)."""
    from mudflow_cli.engine import Engine, EngineOptions
    sin, cos = math.sin(theta), math.cos(theta)
    h_stop = tau_c / (rho * g * sin)
    dp = delta / per_delta
    rows = int(round((h_stop + delta) / dp))
    c = math.sqrt(g * cos * rows * dp) / mach
    parts, H = incline_layer(rows, cols, dp, layers, rho, c, g * cos)
    nf = parts.n_fluid
    compressibility = g * cos / c ** 2           # incline_layer's hydrostatic density
    if start_exact:
        parts.u[:nf] = film_regularised_profile(parts.y[:nf], H, rho, g * sin, K, n, tau_c, B,
                                                eta_cap, compressibility=compressibility)
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=rho, sound_speed=c, gravity=(g * sin, -g * cos),
                         consistency=K, flow_index=n, yield_stress=tau_c, regularization=B,
                         viscosity_cap=eta_cap, periodic_x=(0.0, cols * dp), **options)
    info = dict(dp=dp, H=H, delta=H - h_stop, h_stop=h_stop, g_along=g * sin,
                compressibility=compressibility, y0=parts.y[:nf].copy())
    return Engine(parts, opts), info
