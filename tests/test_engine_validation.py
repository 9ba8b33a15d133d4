"""The engine against analytic solutions and experiments (shared/reference/VALIDATION.md).

Coarse resolutions keep the suite fast; benchmarks/convergence.py shows the finer ones.
"""

import math

import numpy as np
import pytest

from mudflow_cli.engine import Engine, EngineOptions
from mudflow_cli.numerics_defaults import PAPER_READING
from sph_cases import (channel, hb_ideal_profile, hb_regularised_profile, incline_layer,
                       newtonian_options, poiseuille_series, tank)


def advance_to(engine, t_end):
    while engine.time < t_end - 1e-12:
        dt = min(engine.next_dt().dt, t_end - engine.time)
        assert engine.step(dt), engine.status_reason


def rel_l2(u, exact):
    return float(np.sqrt(np.mean((u - exact) ** 2) / np.mean(exact ** 2)))


# -- Newtonian plane Poiseuille start-up (Morris, Fox & Zhu 1997) ---------------------------------

L_P, NU_P, RHO_P, F_P = 1e-3, 1e-6, 1000.0, 2e-4      # Morris's parameters
U_PEAK = F_P * L_P ** 2 / (8 * NU_P)                  # 2.5e-5 m/s


@pytest.fixture(scope="module", params=["extrapolated", "adami"])
def poiseuille_history(request):
    """Start-up with the paper's eq. 10 walls and with Adami et al.'s wall velocity (the wall
    particles' viscous pairs: the paper's reading of the wall term, PAPER_READING; the default
    wall closure's Poiseuille is tests/test_pair_viscosity.py's)."""
    n = 20
    dp = L_P / n
    parts, L = channel(n, 12, dp, 4, RHO_P)
    opts = newtonian_options(dp, 1.5, RHO_P, NU_P, 40 * U_PEAK, F_P, 0.0, momentum="morris",
                             wall_velocity=request.param, periodic_x=(0.0, 12 * dp),
                             viscous_scheme="explicit",     # implicit: test_implicit_viscosity
                             **PAPER_READING)
    engine = Engine(parts, opts)
    history = {}
    for t in (0.0225, 0.045, 0.1125, 1.0):
        advance_to(engine, t)
        history[t] = (engine.y[:engine.nf].copy(), engine.u[:engine.nf].copy())
    return history


@pytest.mark.parametrize("t, centre", [(0.0225, 0.17862), (0.045, 0.33877), (0.1125, 0.65999),
                                       (1.0, 0.99995)])
def test_poiseuille_startup_matches_morris_series(poiseuille_history, t, centre):
    y, u = poiseuille_history[t]
    exact = poiseuille_series(y, t, L_P, NU_P, F_P)
    assert rel_l2(u, exact) <= 0.03
    # the series itself, at the centre line, against VALIDATION.md's computed values
    assert poiseuille_series(np.array([L_P / 2]), t, L_P, NU_P, F_P)[0] / U_PEAK == \
        pytest.approx(centre, abs=2e-5)


def test_poiseuille_profile_is_symmetric(poiseuille_history):
    y, u = poiseuille_history[1.0]
    # mirror pairs y <-> L - y carry the same velocity to within 1 % of the peak
    order = np.argsort(y)
    ys, us = y[order], u[order]
    mirrored = np.interp(L_P - ys, ys, us)
    assert np.max(np.abs(us - mirrored)) < 0.01 * U_PEAK


def test_morris1997_walls_reproduce_uniform_shear_exactly():
    """Morris's rule v_f - v_b = theta v_f, uncapped, is the linear continuation of the velocity:
    a Couette profile u = G y next to the bed feels no net viscous force, in every layer. (A
    property of the wall particles' viscous pairs: the paper's wall reading, not the default
    wall closure, whose Couette flow is tests/test_wall_shear.py's.)"""
    n, dp, rho0, nu, F = 20, 5e-5, 1000.0, 1e-6, 2e-4
    parts, L = channel(n, 12, dp, 4, rho0)
    nf = parts.n_fluid
    y = parts.y[:nf]
    parts.u[:nf] = 0.1 * np.minimum(y, L - y)          # shear away from each wall
    opts = newtonian_options(dp, 1.5, rho0, nu, 1e-3, F, 0.0, momentum="morris",
                             wall_velocity="morris1997", theta_max=1e9,
                             periodic_x=(0.0, 12 * dp), viscous_scheme="explicit",
                             **PAPER_READING)
    engine = Engine(parts, opts)
    near_wall = np.minimum(y, L - y) < 3 * dp           # three layers next to each wall
    ax = engine.input_order(engine.ax)
    assert np.allclose(ax[near_wall], F, rtol=0, atol=1e-9 * 0.1 * nu / dp)
    # eq. 10 as printed (v_b = -theta v_f) brakes the first layer: not a linear continuation
    printed = Engine(parts, newtonian_options(dp, 1.5, rho0, nu, 1e-3, F, 0.0,
                                              momentum="morris", theta_max=1e9,
                                              periodic_x=(0.0, 12 * dp),
                                              viscous_scheme="explicit", **PAPER_READING))
    first = np.minimum(y, L - y) < dp
    assert np.all(printed.input_order(printed.ax)[first] < F - 0.01 * nu * 0.1 / dp)


# -- hydrostatic column --------------------------------------------------------------------------

@pytest.mark.parametrize("diffusion", ["rusanov", "rusanov-gradient", "none"])
def test_hydrostatic_column_holds(diffusion):
    rho0, g, dp, M = 1000.0, 9.81, 0.005, 0.1
    nw, nh = 20, 20
    H = nh * dp
    c = math.sqrt(g * H) / M
    parts, W, H = tank(nw, nh, dp, 3, rho0, c, g)
    nu = 1e-2 if diffusion == "none" else 1e-3           # eq. 3 alone needs some viscosity
    opts = newtonian_options(dp, 1.5, rho0, nu, c, 0.0, -g, momentum="morris",
                             rusanov_coefficient=0.0 if diffusion == "none" else 1.0,
                             rusanov_gradient=diffusion == "rusanov-gradient",
                             leak_box=(-0.5 * dp, W + 0.5 * dp, -0.5 * dp))
    engine = Engine(parts, opts)
    advance_to(engine, 1.0)                               # ~ 30 acoustic crossings
    nf = engine.nf
    y = engine.y[:nf]
    p = engine.pressure()
    err = np.abs(p - rho0 * g * (H - y)) / (rho0 * g * H)
    if diffusion != "none":
        assert err.max() <= 0.03
    else:
        assert np.sqrt(np.mean(err ** 2)) <= 0.03 and err.max() <= 0.05
    speed = np.hypot(engine.u[:nf], engine.v[:nf])
    assert speed.max() < 0.01 * math.sqrt(g * H)
    assert abs(y.max() + 0.5 * dp - H) < 0.5 * dp          # free surface stays put
    assert y.min() > 0.0 and engine.x[:nf].min() > 0.0 and engine.x[:nf].max() < W
    assert engine.status == "ok"
    assert engine.wall_contacts == 0          # eq. W3 never acts where the wall pressure holds


def test_the_gradient_reference_leaves_any_linear_density_field_undiffused():
    """Eq. R1. A patch of 16 x 12 particles jittered off the lattice by up to 0.15 dp, free on
    every side, at rest, with a linear density field whose gradient is not gravity's. After one
    force evaluation (which computes the renormalised gradient M^-1 sum_j V_j (rho_j - rho_i) F
    r_ij, exact for a linear field on any particle set) every particle with a full kernel
    (tr(M)/2 >= 0.8) holds the field's gradient to round-off, the others the hydrostatic one;
    and eq. 9 with the gradient reference then leaves the density of every particle whose
    neighbours all hold it unchanged to round-off: each pair's flux is zero. With the
    hydrostatic reference (rho0 g / c^2) the same particles' densities change: off the lattice
    the pairs' fluxes no longer cancel."""
    from mudflow_cli.engine import ParticleArrays
    from sph_cases import lattice
    rho0, g, dp, c, cols, rows = 1000.0, 9.81, 0.01, 10.0, 16, 12
    x, y = lattice(cols, rows, dp)
    rng = np.random.default_rng(7)
    x = x + rng.uniform(-0.15, 0.15, x.size) * dp
    y = y + rng.uniform(-0.15, 0.15, y.size) * dp
    n = x.size
    grad = np.array([0.02, -0.05]) * rho0 / dp          # 2 % and 5 % of rho0 per spacing
    rho = rho0 + grad[0] * (x - x.mean()) + grad[1] * (y - y.mean())
    zeros = np.zeros(n)
    drho = {}
    for local in (True, False):
        parts = ParticleArrays(x=x, y=y, u=zeros.copy(), v=zeros.copy(), rho=rho.copy(),
                               mass=rho * dp * dp, n_fluid=n, wall_nx=zeros.copy(),
                               wall_ny=zeros.copy(), wall_off=zeros.copy())
        e = Engine(parts, newtonian_options(dp, 1.5, rho0, 1e-3, c, 0.0, -g,
                                            rusanov_coefficient=1.0, rusanov_gradient=local))
        e._forces(e.x, e.y, e.u, e.v, e.rho)
        drho[local] = e.input_order(e.drho)
        full = e.input_order(e.support) >= 0.8
        if local:
            gx, gy = e.input_order(e.grad_rho_x), e.input_order(e.grad_rho_y)
            assert np.allclose(gx[full], grad[0], rtol=1e-11, atol=0)
            assert np.allclose(gy[full], grad[1], rtol=1e-11, atol=0)
            assert np.all(gx[~full] == e.hydro_x) and np.all(gy[~full] == e.hydro_y)
    r = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
    inner = np.array([full[r[i] < 3.0 * dp].all() for i in range(n)])   # 2h = 3 dp
    assert inner.sum() >= 20
    scale = rho0 * c / dp                                  # the flux of a unit density jump
    assert np.abs(drho[True][inner]).max() < 1e-11 * scale
    assert np.abs(drho[False][inner]).max() > 1e-4 * scale


@pytest.mark.parametrize("rows", [6, 24])
def test_the_wall_holds_the_bed_row_as_the_fluid_holds_the_rows_above(rows):
    """Eq. W4. A hydrostatic layer at rest on Morris walls (periodic along the bed, masses
    rho dp^2, M = 0.1), before it moves: the bed row's net vertical acceleration is the row
    above's to 0.005 g, at 6 rows and at 24. The wall particle's pressure pair counts its mass at
    its extrapolated density, m_w rho_w / rho0; with m_w = rho0 dp^2 (before 0.8.0) its m / rho^2
    fell short of the fluid's by p_w / (rho0 c^2), a pressure-sized term against a
    gravity-sized one, and the bed row lacked 0.057 g at 6 rows and 0.20 g at 24: M^2 H / dp,
    an error that grows as dp shrinks."""
    rho0, g, dp, M, cols = 1410.0, 9.81, 0.002, 0.1, 12
    c = math.sqrt(g * rows * dp) / M
    parts, H = incline_layer(rows, cols, dp, 4, rho0, c, g)
    engine = Engine(parts, newtonian_options(dp, 1.5, rho0, 1e-3, c, 0.0, -g,
                                             momentum="morris", rusanov_coefficient=1.0,
                                             periodic_x=(0.0, cols * dp)))
    nf = engine.nf
    row = np.floor(engine.input_order(engine.y)[:nf] / dp).astype(int)
    ay = np.bincount(row, engine.input_order(engine.ay)[:nf]) / np.bincount(row) / g
    assert abs(ay[0] - ay[1]) < 0.005
    assert abs(ay[1]) < 0.05                  # the interior: the lattice's own ~1-2 % of g


# -- Herschel–Bulkley plane Poiseuille with a plug -------------------------------------------------

HB = dict(H=0.01, rho=1000.0, F=0.2, K=1.0, n=0.8, tau_c=1.0)      # plug half-width y0 = H / 2


def test_regularised_profile_tends_to_the_ideal_one_as_b_grows():
    s = np.linspace(0, HB["H"], 200)
    ideal = hb_ideal_profile(s, **HB)
    errors = [rel_l2(hb_regularised_profile(s, **HB, B=B, eta_cap=1e12), ideal)
              for B in (5.0, 20.0, 1000.0)]
    assert errors[0] > errors[1] > errors[2] and errors[2] < 0.01


def test_herschel_bulkley_poiseuille_with_plug():
    n_across = 30
    H, rho = HB["H"], HB["rho"]
    dp = 2 * H / n_across
    B, cap = 20.0, 20.0
    parts, L = channel(n_across, 12, dp, 4, rho)
    nf = parts.n_fluid
    y = parts.y[:nf]
    s = np.minimum(y, L - y)                             # distance from the nearer wall
    parts.u[:nf] = hb_ideal_profile(s, **HB)             # start near (not at) the answer
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=rho, sound_speed=0.05, gravity=(HB["F"], 0.0),
                         consistency=HB["K"], flow_index=HB["n"], yield_stress=HB["tau_c"],
                         regularization=B, viscosity_cap=cap, momentum="morris",
                         wall_velocity="adami", periodic_x=(0.0, 12 * dp),
                         viscous_scheme="explicit")     # implicit: test_implicit_viscosity
    engine = Engine(parts, opts)
    advance_to(engine, 0.12)                             # ~ 15 viscous relaxation times
    u = engine.input_order(engine.u)
    eta = engine.input_order(engine.eta)
    exact = hb_regularised_profile(s, **HB, B=B, eta_cap=cap)
    assert rel_l2(u, exact) <= 0.03
    # plug: the centre moves as a block at the plug speed, with the viscosity at its cap
    y0 = HB["tau_c"] / (rho * HB["F"])
    core = np.abs(y - H) < y0 / 4
    assert np.all(eta[core] == cap)
    assert np.ptp(u[core]) < 0.01 * exact.max()
    assert np.mean(u[core]) == pytest.approx(exact.max(), rel=0.03)
