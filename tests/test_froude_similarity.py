"""Froude similarity (mudflow_cli/similarity.py, DESIGN.md §4): the paper's claim that the
laboratory mud stands for a natural one, held to the engine.

A Froude-scaled case must give the laboratory run with every length x lambda and every time
x sqrt(lambda). The run test uses a coarse Laigle & Coussot flume (dp = 8 mm, 0.4 s, gauges
5-20 cm from the gate) and its scaled image at the paper's natural-scale ratios; a whole run is
measured by benchmarks/froude_similarity.py (docs/laigle-coussot.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mudflow_cli import similarity
from mudflow_cli.config.case import load_case
from mudflow_cli.similarity import froude_scale
from mudflow_cli.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
R = 2200.0 / 1410.0                  # density ratio: natural / laboratory mud (the paper)
LAM = (900.0 / 19.0) / R             # length ratio that takes tau_c from 19 to 900 Pa: 30.36
# the two runs differ by round-off (every quantity is scaled in floating point), which the flow
# amplifies: 1e-6 held with the paper's reading; the chord pair viscosity (a default since
# 0.3.0) switches its ratio to 1 where |p|^2 < 0.01 gbar^2 r^2 (eq. PV1), a step that a
# round-off difference can flip. Measured over five Verlet skins (0.1-0.3, i.e. five summation
# orders; /work-style one-off script, benchmarks/README.md "Pair viscosity in lanes"), the
# largest relative depth difference was 3.1e-6 ... 2.7e-5 with 0.4.0 and 9.5e-6 ... 3.0e-5 with
# 0.5.0: the earlier bound 1e-5 sat inside that spread (0.4.0 passed it at the shipped skin 0.2
# and failed it at 0.1 and 0.15). The arrival times agree to 1e-11 in every case. A dimensional
# error would be O(1).
REL = 1e-4
REL_TIME = 1e-6          # sample times (sums of steps) measured within 1e-8, arrivals 1e-11


def coarse_lab_case():
    """Sim 10 at dp = 8 mm on a 0.4 m flume with gauges 5, 10, 20 cm from the gate: 0.4 s."""
    return load_case(ROOT / "configs" / "laigle-coussot.toml", {
        "numerics.dp": 0.008, "geometry.flume_length": 0.4,
        "gauges": [{"name": "G1", "x": 0.05}, {"name": "G2", "x": 0.1}, {"name": "G3", "x": 0.2}],
        "gauge_settings.threshold": 0.005, "gauge_settings.interval": 0.01,
        "run.end_time": 0.4, "run.threads": 1})


def test_the_ratios_are_the_papers():
    assert 19.0 * R * LAM == pytest.approx(900.0, rel=1e-14)
    assert LAM == pytest.approx(30.36, abs=0.005)
    # K follows: 3.5 r lambda^(1 + n/2) = 292.8 Pa s^(1/3), the paper's "290" to 1 %
    assert 3.5 * R * LAM ** (1 + 1 / 6) == pytest.approx(290.0, rel=0.01)


def test_froude_scale_scales_each_dimension():
    lab = load_case(ROOT / "configs" / "laigle-coussot.toml", {
        "material.max_viscosity": 150.0, "geometry.reservoir_length": 0.5,
        "output.snapshot_interval": 0.1,
        "observations": {"source": "test", "arrival_time": {"G1": 1.0, "G3": 2.5}}})
    nat = froude_scale(lab, LAM, R, name="nat")
    m, lm = nat.material, lab.material
    s = math.sqrt(LAM)
    assert nat.case.name == "nat"
    assert m.density == pytest.approx(2200.0, rel=1e-15)
    assert m.yield_stress == pytest.approx(900.0, rel=1e-14)
    assert m.consistency == pytest.approx(3.5 * R * LAM ** (1 + lm.flow_index / 2), rel=1e-14)
    assert m.flow_index == lm.flow_index and m.regularization == pytest.approx(10.0 * s, rel=1e-15)
    assert m.max_viscosity == pytest.approx(150.0 * R * LAM ** 1.5, rel=1e-14)
    g = nat.geometry
    assert (g.slope, g.gravity, g.reservoir, g.end_wall) == (0.21, 9.81, "wedge", False)
    for got, want in [(g.gate_height, 0.14), (g.reservoir_length, 0.5), (g.flume_length, 3.3),
                      (nat.numerics.dp, 0.0029), (nat.gauge_settings.threshold, 0.003),
                      *[(a.x, b.x) for a, b in zip(nat.gauges, lab.gauges)]]:
        assert got == pytest.approx(want * LAM, rel=1e-15)
    for got, want in [(nat.gauge_settings.interval, 0.005), (nat.run.end_time, 8.0),
                      (nat.run.stop_after_last_arrival, 0.5), (nat.output.snapshot_interval, 0.1),
                      (nat.observations.arrival_time["G1"], 1.0),
                      (nat.observations.arrival_time["G3"], 2.5)]:
        assert got == pytest.approx(want * s, rel=1e-15)
    assert nat.numerics.model_dump(exclude={"dp"}) == lab.numerics.model_dump(exclude={"dp"})
    # the default cap B tau_c scales as a viscosity by itself
    auto = froude_scale(load_case(ROOT / "configs" / "laigle-coussot.toml"), LAM, R)
    assert auto.viscosity_cap() == pytest.approx(190.0 * R * LAM ** 1.5, rel=1e-14)


SHIPPED_CASES = sorted(p for p in (ROOT / "configs").glob("**/*.toml") if "observations" not in p.parts)


@pytest.mark.parametrize("path", SHIPPED_CASES, ids=lambda p: str(p.relative_to(ROOT / "configs")))
def test_every_float_key_of_the_shipped_cases_has_a_dimension(path):
    froude_scale(load_case(path), 2.0, 1.5)        # raises ValueError for an unknown dimension


def test_a_float_key_of_unknown_dimension_is_refused(monkeypatch):
    monkeypatch.setattr(similarity, "DIMENSIONLESS", similarity.DIMENSIONLESS - {"numerics.mach"})
    with pytest.raises(ValueError, match="no known dimension for case key numerics.mach"):
        froude_scale(coarse_lab_case(), LAM, R)


def test_the_scaled_run_is_the_laboratory_run_scaled():
    lab = coarse_lab_case()
    nat = froude_scale(lab, LAM, R)
    a = simulate(lab, threads=1)
    b = simulate(nat, threads=1)
    assert a.status == b.status == "ok"
    assert np.all(np.isfinite(a.arrival_time)), "the front must reach every gauge"
    assert (b.fluid_particles, b.wall_particles, b.steps) == (a.fluid_particles, a.wall_particles,
                                                              a.steps)
    s = math.sqrt(LAM)
    assert b.times.shape == a.times.shape and b.depths.shape == a.depths.shape
    np.testing.assert_allclose(b.times, a.times * s, rtol=REL_TIME, atol=0)
    np.testing.assert_allclose(b.depths, a.depths * LAM, rtol=REL, atol=0)
    np.testing.assert_allclose(b.arrival_time, a.arrival_time * s, rtol=REL_TIME, atol=0)
    np.testing.assert_allclose([b.dt_min, b.dt_max], np.array([a.dt_min, a.dt_max]) * s, rtol=REL)
    assert a.depths.max() > 5 * lab.gauge_settings.threshold     # the gauges saw real flow
