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


def hb_regularised_profile(s, H, rho, F, K, n, tau_c, B, eta_cap, samples=4001):
    """Exact steady profile of the *implemented* model (eq. 2, capped) in a channel of half-width
    H: solve min(eta(g), cap) g = rho F (H - s) for the shear rate g at distance s from the wall
    (monotone in g: bisection), then integrate du/ds = g from the wall."""
    from mudflow_cli.engine.rheology import hb_viscosity
    grid = np.linspace(0.0, H, samples)
    rates = np.empty(samples)
    for k, sk in enumerate(grid):
        tau = rho * F * (H - sk)
        lo, hi = 0.0, 1.0
        while hb_viscosity(hi, K, n, tau_c, B, eta_cap) * hi < tau:
            hi *= 2.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if hb_viscosity(mid, K, n, tau_c, B, eta_cap) * mid < tau:
                lo = mid
            else:
                hi = mid
        rates[k] = 0.5 * (lo + hi)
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
