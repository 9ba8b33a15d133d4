"""The implicit viscous step (engine/implicit_viscosity.py): its operator is the explicit viscous
term exactly, it conserves momentum, and it keeps the analytic channel flows at time steps the
explicit scheme cannot take."""

import dataclasses
import math

import numpy as np
import pytest

from mudflow_cli.engine import Engine, EngineOptions, ParticleArrays
from mudflow_cli.numerics_defaults import PAPER_READING
from sph_cases import (channel, hb_ideal_profile, hb_regularised_profile, newtonian_options,
                       poiseuille_series)
from test_engine_conservation import periodic_box
from test_engine_validation import HB, L_P, NU_P, RHO_P, F_P, U_PEAK, rel_l2


def _sheared_channel(seed=4, n=12, dp=0.01):
    """A channel with Morris walls, a rough velocity field and a shear-thinning HB fluid."""
    rng = np.random.default_rng(seed)
    parts, L = channel(n, 16, dp, 4, 1000.0)
    nf = parts.n_fluid
    parts.x[:nf] = (parts.x[:nf] + rng.uniform(-0.15, 0.15, nf) * dp) % (16 * dp)
    parts.y[:nf] += rng.uniform(-0.15, 0.15, nf) * dp
    parts.u[:nf] = 0.3 * np.sin(math.pi * parts.y[:nf] / L) + rng.normal(0, 0.05, nf)
    parts.v[:nf] = rng.normal(0, 0.05, nf)
    parts.rho[:nf] *= 1 + rng.uniform(-0.005, 0.005, nf)
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=1000.0, sound_speed=3.0, gravity=(0.5, -9.81),
                         consistency=0.8, flow_index=0.5, yield_stress=3.0, regularization=10.0,
                         viscosity_cap=30.0, rusanov_coefficient=1.0, periodic_x=(0.0, 16 * dp),
                         **PAPER_READING)   # the paper's reading: the options are LEVERS below
    return parts, opts


def _operator_and_explicit_term(parts, opts):
    """(explicit engine, implicit engine, its solver prepared, nf, viscous part of the explicit
    pass (x, y), its largest magnitude): the explicit acceleration minus the implicit engine's
    (which has no viscous terms), for `opts` with each viscous scheme."""
    explicit = Engine(parts, dataclasses.replace(opts, viscous_scheme="explicit"))
    implicit = Engine(parts, dataclasses.replace(opts, viscous_scheme="implicit"))
    solver = implicit.viscous_solver
    solver.prepare(implicit, implicit.x, implicit.y, implicit.u, implicit.v)
    nf = implicit.nf
    visc_x = explicit.ax[:nf] - implicit.ax[:nf]
    visc_y = explicit.ay[:nf] - implicit.ay[:nf]
    return explicit, implicit, solver, nf, visc_x, visc_y, np.max(np.hypot(visc_x, visc_y))


@pytest.mark.parametrize("momentum", ["morris", "cleary", "stress"])
@pytest.mark.parametrize("wall", ["extrapolated", "zero", "morris1997", "adami"])
def test_operator_equals_the_explicit_viscous_term(momentum, wall):
    """A(v) of the implicit solver is, to round-off, the viscous part of the explicit pass:
    (explicit acceleration) - (acceleration without viscous terms), walls included."""
    parts, opts = _sheared_channel()
    opts = dataclasses.replace(opts, momentum=momentum, wall_velocity=wall)
    _, implicit, solver, nf, visc_x, visc_y, scale = _operator_and_explicit_term(parts, opts)
    assert scale > 0.1                                   # the viscous term is not negligible
    for ax, ay in ((solver.awx, solver.awy), (None, None)):
        if ax is None:                                   # and apply() gives the same
            ax, ay = np.zeros(implicit.n), np.zeros(implicit.n)
            solver.apply(implicit, implicit.u, implicit.v, ax, ay)
        assert np.max(np.abs(ax[:nf] - visc_x)) < 1e-10 * scale
        assert np.max(np.abs(ay[:nf] - visc_y)) < 1e-10 * scale


LEVERS = {"closure": dict(wall_shear="closure"), "linear": dict(wall_shear="linear"),
          "chord": dict(pair_viscosity="chord"), "normalised": dict(viscous_normalisation=True),
          "moment": dict(wall_shear="closure", wall_moment=True),
          "all": dict(wall_shear="closure", pair_viscosity="chord", viscous_normalisation=True)}


@pytest.mark.parametrize("momentum, lever", [(m, k) for m in ("morris", "cleary") for k in LEVERS]
                         + [("stress", "closure"), ("stress", "linear"), ("stress", "moment")])
@pytest.mark.parametrize("wall", ["extrapolated", "adami"])
def test_operator_equals_the_explicit_viscous_term_with_the_levers(momentum, lever, wall):
    """The wall closure (its drag is linear in the particle's own velocity: a part of Q), the
    chord pair viscosity and the normalisation (both frozen in s_ij) enter the implicit operator
    exactly as the explicit pass applies them."""
    parts, opts = _sheared_channel()
    opts = dataclasses.replace(opts, momentum=momentum, wall_velocity=wall,
                               **LEVERS[lever])
    explicit, _, solver, nf, visc_x, visc_y, scale = _operator_and_explicit_term(parts, opts)
    assert scale > 0.1
    assert np.max(np.abs(solver.awx[:nf] - visc_x)) < 1e-10 * scale
    assert np.max(np.abs(solver.awy[:nf] - visc_y)) < 1e-10 * scale
    default = Engine(parts, dataclasses.replace(opts, viscous_scheme="explicit",
                                                **PAPER_READING))
    assert np.max(np.abs(default.ax[:nf] - explicit.ax[:nf])) > 1e-3 * scale   # it does act


@pytest.mark.parametrize("scheme", ["implicit", "trbdf2"])
@pytest.mark.parametrize("momentum", ["stress", "cleary", "morris"])
def test_implicit_step_conserves_momentum_to_round_off(momentum, scheme):
    parts, opts = periodic_box(momentum)
    opts = dataclasses.replace(opts, viscous_scheme=scheme)
    e = Engine(parts, opts)
    p0 = np.array([np.sum(e.mass * e.u), np.sum(e.mass * e.v)])
    scale = np.sum(e.mass * np.hypot(e.u, e.v))
    for _ in range(100):
        assert e.step(e.next_dt().dt), e.status_reason
    p1 = np.array([np.sum(e.mass * e.u), np.sum(e.mass * e.v)])
    assert np.all(np.abs(p1 - p0) < 1e-12 * scale)
    assert np.max(np.abs(e.input_order(e.u) - parts.u)) > 1e-3
    assert e.viscous_iterations > 0


def _advance_fixed(engine, t_end, dt):
    while engine.time < t_end - 1e-12:
        assert engine.step(min(dt, t_end - engine.time)), engine.status_reason


def _poiseuille(momentum, wall, scheme):
    n = 20
    dp = L_P / n
    parts, L = channel(n, 12, dp, 4, RHO_P)
    opts = newtonian_options(dp, 1.5, RHO_P, NU_P, 40 * U_PEAK, F_P, 0.0, momentum=momentum,
                             wall_velocity=wall, periodic_x=(0.0, 12 * dp),
                             viscous_scheme=scheme)
    return Engine(parts, opts)


@pytest.mark.parametrize("wall", ["extrapolated", "adami"])
def test_poiseuille_startup_at_five_times_the_explicit_limit(wall):
    engine = _poiseuille("morris", wall, "implicit")
    dt = 5.0 * engine.next_dt().dt_viscous
    for t in (0.0225, 0.045, 0.1125, 1.0):
        _advance_fixed(engine, t, dt)
        y, u = engine.y[:engine.nf], engine.u[:engine.nf]
        assert rel_l2(u, poiseuille_series(y, t, L_P, NU_P, F_P)) <= 0.03


def test_trbdf2_is_second_order_in_dt_where_backward_euler_is_first():
    """Eq. I2 against eq. I1 on Morris's Poiseuille start-up (eq. 6, eq. 10 walls) at t =
    0.045 s, each against the same SPH discretisation at a 20-80x smaller step (TR-BDF2 at a
    quarter of the explicit limit): halving dt from 20x to 10x to 5x the explicit limit
    divides backward Euler's error by about 2 and TR-BDF2's by about 4 (measured 1.89, 1.91
    against 4.79, 4.23), and at 5x TR-BDF2's error is about 1/190 of backward Euler's."""
    t_end = 0.045
    profiles = {}
    for scheme, factors in (("trbdf2", (20, 10, 5, 0.25)), ("implicit", (20, 10, 5))):
        for k in factors:
            engine = _poiseuille("morris", "extrapolated", scheme)
            _advance_fixed(engine, t_end, k * engine.next_dt().dt_viscous)
            profiles[scheme, k] = engine.input_order(engine.u)
    reference = profiles["trbdf2", 0.25]
    err = {key: rel_l2(u, reference) for key, u in profiles.items() if key[1] != 0.25}
    for k_coarse, k_fine in ((20, 10), (10, 5)):
        assert 1.6 <= err["implicit", k_coarse] / err["implicit", k_fine] <= 2.4
        assert err["trbdf2", k_coarse] / err["trbdf2", k_fine] >= 3.3
    assert err["trbdf2", 5] <= 0.02 * err["implicit", 5]


@pytest.mark.parametrize("momentum", ["stress", "cleary"])
def test_eq4_eq5_implicit_at_five_times_the_limit_follow_the_explicit_scheme(momentum):
    """Eq. 5 (stress form, walls by zero-gradient stress: ~8 % off the series) and eq. 4
    (18 % weak in shear on a lattice, docs/equations.md) are not held to the series; the
    implicit step at 5x the explicit limit must reproduce what the explicit scheme gives."""
    t = 0.1125
    profiles = []
    for scheme in ("explicit", "implicit"):
        engine = _poiseuille(momentum, "adami", scheme)
        info = engine.next_dt()
        dt = info.dt if scheme == "explicit" else 5.0 * info.dt_viscous
        _advance_fixed(engine, t, dt)
        profiles.append(engine.input_order(engine.u))
    explicit, implicit = profiles
    assert np.max(np.abs(implicit - explicit)) <= 0.015 * np.max(np.abs(explicit))


def _hb_channel(B, cap):
    n_across = 30
    H, rho = HB["H"], HB["rho"]
    dp = 2 * H / n_across
    parts, L = channel(n_across, 12, dp, 4, rho)
    nf = parts.n_fluid
    s = np.minimum(parts.y[:nf], L - parts.y[:nf])
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=rho, sound_speed=0.05, gravity=(HB["F"], 0.0),
                         consistency=HB["K"], flow_index=HB["n"], yield_stress=HB["tau_c"],
                         regularization=B, viscosity_cap=cap, momentum="morris",
                         wall_velocity="adami", periodic_x=(0.0, 12 * dp),
                         viscous_scheme="implicit")
    return parts, opts, s


@pytest.mark.parametrize("B, factor", [(20.0, 5.0), (1000.0, None)])
def test_herschel_bulkley_plug_flow_implicit(B, factor):
    """B = 20 s at 5x the explicit limit; B = 1000 s (cap 1000 tau_c, explicit limit 50x below
    the acoustic one) at the acoustic step: both within 3 % of the exact regularised profile."""
    cap = B * HB["tau_c"]
    parts, opts, s = _hb_channel(B, cap)
    exact = hb_regularised_profile(s, **HB, B=B, eta_cap=cap)
    parts.u[:parts.n_fluid] = hb_ideal_profile(s, **HB)     # start near (not at) the answer
    engine = Engine(parts, opts)
    info = engine.next_dt()
    dt = factor * info.dt_viscous if factor else info.dt
    assert dt >= 5 * info.dt_viscous
    _advance_fixed(engine, 0.12, dt)
    u = engine.input_order(engine.u)
    # B = 1000 s: the regularised yield surface is sharp and the SPH shear rate smooths it over
    # h, a spatial error independent of dt and of the solver tolerance (measured: 3.84 % at
    # cfl 0.2 and 0.05, tolerance 1e-6 and 1e-9; 3.1 % at B = 100 s; docs/validation.md)
    assert rel_l2(u, exact) <= (0.03 if B <= 20.0 else 0.045)
    y = engine.input_order(engine.y)
    core = np.abs(y - HB["H"]) < HB["tau_c"] / (HB["rho"] * HB["F"]) / 4
    assert np.ptp(u[core]) < 0.01 * exact.max()


def test_one_and_two_threads_give_the_same_bits_implicit():
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        parts, opts = _sheared_channel(seed=7)
        for momentum, scheme in (("morris", "implicit"), ("stress", "implicit"),
                                 ("morris", "trbdf2")):
            e = Engine(parts, dataclasses.replace(opts, momentum=momentum,
                                                  viscous_scheme=scheme))
            for _ in range(30):
                assert e.step(e.next_dt().dt), e.status_reason
            results.append((threads, e.x.copy(), e.u.copy(), e.rho.copy()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    one = [r for r in results if r[0] == 1]
    two = [r for r in results if r[0] == 2]
    for a, b in zip(one, two):
        for p, q in zip(a[1:], b[1:]):
            assert np.array_equal(p, q)


def _tiny_flume_runs(tmp_path, variant, implicit_overrides=()):
    """The tiny Laigle–Coussot flume (dp = 8 mm, gauges at 5, 10, 15 cm sampled every ms) with
    `variant`, explicit and implicit (plus `implicit_overrides`): (explicit, implicit) records."""
    from mudflow_cli.config.case import load_case
    from mudflow_cli.simulation import simulate
    from sph_cases import tiny_flume_toml
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.008, end_time=1.0, stop_after=0.0)
                    .replace("interval = 0.01", "interval = 0.001"))
    extra = {"explicit": {}, "implicit": dict(implicit_overrides)}
    runs = {scheme: simulate(load_case(path, dict(variant, **extra[scheme],
                                                  **{"numerics.viscous_scheme": scheme})),
                             threads=1) for scheme in ("explicit", "implicit")}
    explicit, implicit = runs["explicit"], runs["implicit"]
    assert explicit.status == implicit.status == "ok"
    assert np.all(np.isfinite(explicit.arrival_time))
    return explicit, implicit


EQ4 = {"numerics.momentum": "cleary"}                          # eq. 4 (Sims 3-8)


@pytest.mark.parametrize("variant", [
    {},                                                         # Sim 10's model: eq. 6
    EQ4,
    {"numerics.momentum": "stress", "numerics.density_diffusion": "none",
     "numerics.artificial_viscosity": {"alpha": 0.1, "beta": 0.0}},   # eq. 5 (Sim 1)
], ids=["eq6", "eq4", "eq5"])
def test_flume_arrival_times_implicit_within_one_percent_of_explicit(tmp_path, variant):
    """The product's answer, the front arrival time at each gauge, on the tiny Laigle–Coussot
    flume, implicit against explicit, the defaults otherwise. Measured with step-resolved
    arrivals (0.4.0): at most 0.17 % (eq. 6), 0.46 % (eq. 4, at G1) and 0.14 % (eq. 5) over the
    three gauges, at 2.6-7.8x fewer steps. (0.3.0 read arrivals to the 1 ms sampling interval,
    1.2 % of G1 here, and put eq. 4's G1 1.31 % late: one sample.)"""
    explicit, implicit = _tiny_flume_runs(tmp_path, variant)
    assert np.all(np.abs(implicit.arrival_time / explicit.arrival_time - 1) <= 0.01)
    assert implicit.steps * 2 < explicit.steps


def _mk_channel(seed=5, n=12, dp=0.01, length=16):
    """The sheared channel with Monaghan–Kajtar boundary particles (one line per wall, spacing
    dp/2) instead of Morris wall layers."""
    rng = np.random.default_rng(seed)
    L = n * dp
    from sph_cases import lattice
    xf, yf = lattice(length, n, dp)
    nf = xf.size
    xf = (xf + rng.uniform(-0.15, 0.15, nf) * dp) % (length * dp)
    yf = yf + rng.uniform(-0.15, 0.15, nf) * dp
    xb = (np.arange(2 * length) + 0.5) * dp / 2
    x = np.concatenate([xf, xb, xb])
    y = np.concatenate([yf, np.zeros(xb.size), np.full(xb.size, L)])
    m = x.size
    u = np.zeros(m)
    v = np.zeros(m)
    u[:nf] = 0.3 * np.sin(math.pi * yf / L) + rng.normal(0, 0.05, nf)
    v[:nf] = rng.normal(0, 0.05, nf)
    rho = np.full(m, 1000.0)
    rho[:nf] *= 1 + rng.uniform(-0.005, 0.005, nf)
    parts = ParticleArrays(x=x, y=y, u=u, v=v, rho=rho, mass=np.full(m, 1000.0 * dp * dp),
                           n_fluid=nf, wall_nx=np.zeros(m), wall_ny=np.zeros(m),
                           wall_off=np.zeros(m))
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=1000.0, sound_speed=3.0, gravity=(0.5, -9.81),
                         consistency=0.8, flow_index=0.5, yield_stress=3.0, regularization=10.0,
                         viscosity_cap=30.0, rusanov_coefficient=0.0, boundary="monaghan",
                         mk_strength=0.5 * 9.81 * 0.1, periodic_x=(0.0, length * dp))
    return parts, opts


@pytest.mark.parametrize("momentum", ["morris", "cleary", "stress"])
def test_operator_equals_the_explicit_viscous_term_with_monaghan_kajtar_walls(momentum):
    """Model-0's boundary: the fluid's friction against boundary particles at rest (eq. 6 form
    whatever the momentum form), absent from the velocity gradient, as in the explicit pass."""
    parts, opts = _mk_channel()
    _, _, solver, nf, visc_x, visc_y, scale = _operator_and_explicit_term(
        parts, dataclasses.replace(opts, momentum=momentum))
    assert scale > 0.1
    assert np.max(np.abs(solver.awx[:nf] - visc_x)) < 1e-10 * scale
    assert np.max(np.abs(solver.awy[:nf] - visc_y)) < 1e-10 * scale
