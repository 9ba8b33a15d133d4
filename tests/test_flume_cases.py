"""Whole flume cases through geometry + engine: the Newtonian dam break against experiment and
every Table 2 variant on the Laigle–Coussot flume."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mudflow_cli.config.case import load_case
from mudflow_cli.engine import Engine
from mudflow_cli.gauges import gauge_depths
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options, simulate

ROOT = Path(__file__).resolve().parents[1]

# Koshizuka & Oka (1996), VALIDATION.md: Z = x_front / L against T = t sqrt(2 g / L)
KO_T = [0.381, 0.769, 1.153, 1.537, 1.935, 2.323, 2.719]
KO_Z = [1.111, 1.252, 1.505, 1.892, 2.241, 2.615, 3.003]


def front_position(engine, flume, dp):
    """Furthest x along the bed where the gauge depth (fluid fraction 0.5 contour) is > 0."""
    nf = engine.nf
    xs = np.arange(flume.back_x, flume.end_x, dp / 4)
    depth = gauge_depths(engine.x[:nf], engine.y[:nf], engine.mass[:nf] / engine.rho[:nf],
                         engine.live, xs, engine.o.h, dp)
    return xs[depth > 0].max()


def test_newtonian_dam_break_front_against_koshizuka_oka():
    case = load_case(ROOT / "configs" / "koshizuka-oka.toml")
    L = case.geometry.reservoir_length
    g = case.geometry.gravity
    particles, flume = build_particles(case)
    engine = Engine(particles, engine_options(case, flume))
    for T, Z in zip(KO_T, KO_Z):
        t = T * math.sqrt(L / (2 * g))
        while engine.time < t:
            assert engine.step(min(engine.next_dt().dt, t - engine.time)), engine.status_reason
        z_sim = (front_position(engine, flume, case.numerics.dp) - flume.back_x) / L
        assert abs(z_sim - Z) / Z <= 0.10, (T, z_sim, Z)
    # and the front is slower than Ritter's ideal dry-bed wave x_f = 2 sqrt(g h0) t
    assert z_sim - 1 < 2 * math.sqrt(g * 2 * L) * engine.time / L
    # mass is conserved in the closed tank: every particle still there
    assert engine.live.all()


def _table2_variants():
    campaign = tomllib.loads((ROOT / "campaigns" / "table2.toml").read_text())
    return [pytest.param({k: v for k, v in var.items() if k != "name"}, id=var["name"])
            for var in campaign["variant"]]


@pytest.mark.parametrize("overrides", _table2_variants())
def test_table2_variant_runs_stably_on_the_flume(overrides):
    overrides = dict(overrides, **{"numerics.dp": 0.006, "run.end_time": 0.3})
    case = load_case(ROOT / "configs" / "laigle-coussot.toml", overrides)
    record = simulate(case, threads=1)
    assert record.status == "ok", record.status_reason
    assert record.simulated_time == pytest.approx(0.3)
    # the mud has left the reservoir: the first samples show a dry bed at G1 and no instant
    # arrival; the deposit is never thinner than nothing and never higher than the dam
    assert np.all(record.depths >= 0.0)
    assert np.all(record.depths <= case.geometry.gate_height / math.cos(math.atan(0.21)) + 0.02)
    assert record.depths[0, 0] == 0.0
