"""Exact properties of the engine: momentum conservation, thread independence."""

import numba
import numpy as np
import pytest

from mudflow_cli.engine import Engine, EngineOptions, ParticleArrays
from sph_cases import lattice


def periodic_box(momentum, seed=1, n=14, dp=0.01):
    rng = np.random.default_rng(seed)
    x, y = lattice(n, n, dp)
    x = x + rng.uniform(-0.2, 0.2, x.size) * dp
    y = y + rng.uniform(-0.2, 0.2, y.size) * dp
    m = x.size
    zeros = np.zeros(m)
    rho0 = 1000.0
    parts = ParticleArrays(x=x, y=y, u=rng.normal(0, 0.05, m), v=rng.normal(0, 0.05, m),
                           rho=rho0 * (1 + rng.uniform(-0.01, 0.01, m)),
                           mass=np.full(m, rho0 * dp * dp), n_fluid=m,
                           wall_nx=zeros, wall_ny=zeros, wall_off=zeros)
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=rho0, sound_speed=2.0, gravity=(0.0, 0.0),
                         consistency=0.5, flow_index=0.5, yield_stress=2.0, regularization=10.0,
                         viscosity_cap=20.0, momentum=momentum, rusanov_coefficient=1.0,
                         alpha=0.1, beta=0.2, periodic_x=(0.0, n * dp),
                         periodic_y=(0.0, n * dp))
    return parts, opts


def advance(engine, steps):
    for _ in range(steps):
        assert engine.step(engine.next_dt().dt), engine.status_reason


@pytest.mark.parametrize("momentum", ["stress", "cleary", "morris"])
def test_total_momentum_conserved_to_round_off(momentum):
    parts, opts = periodic_box(momentum)
    e = Engine(parts, opts)
    p0 = np.array([np.sum(e.mass * e.u), np.sum(e.mass * e.v)])
    scale = np.sum(e.mass * np.hypot(e.u, e.v))
    advance(e, 200)
    p1 = np.array([np.sum(e.mass * e.u), np.sum(e.mass * e.v)])
    assert np.all(np.abs(p1 - p0) < 1e-12 * scale)
    # and the flow really changed (the forces are not all zero)
    assert np.max(np.abs(e.input_order(e.u) - parts.u)) > 1e-3
    # mass is carried by particles: exactly constant
    assert np.sum(e.mass) == np.sum(parts.mass)


def test_one_and_two_threads_give_the_same_bits():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        parts, opts = periodic_box("morris", seed=3)
        e = Engine(parts, opts)
        advance(e, 100)
        results.append((e.x.copy(), e.y.copy(), e.u.copy(), e.rho.copy()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(*results):
        assert np.array_equal(a, b)
