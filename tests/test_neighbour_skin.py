"""The Verlet skin (numerics.neighbour_skin) changes how the pairs are found, not the physics:
two skins give the same run to round-off, and the key stays out of the run id at its default
(runs finished before the key existed keep their ids)."""

import numpy as np

from mudflow_cli.config.case import case_sha256, load_case
from mudflow_cli.engine import Engine
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options
from sph_cases import tiny_flume_toml

DP = 0.01


def run_to(path, skin, t_end):
    case = load_case(path, [f"numerics.neighbour_skin={skin}"])
    parts, flume = build_particles(case)
    engine = Engine(parts, engine_options(case, flume))
    while engine.time < t_end:
        assert engine.step(engine.next_dt().dt)
    return engine


def test_two_skins_give_the_same_flow_to_round_off(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=DP, end_time=0.3))
    thin, thick = run_to(path, 0.2, 0.25), run_to(path, 0.35, 0.25)
    assert thin.steps == thick.steps and thin.time == thick.time
    assert thick.rebuilds < thin.rebuilds            # the skin reached the engine: fewer rebuilds
    assert thick.nbr.size > thin.nbr.size            # ... of longer lists
    for name in ("x", "y", "u", "v"):
        a, b = thin.input_order(getattr(thin, name)), thick.input_order(getattr(thick, name))
        scale = DP if name in ("x", "y") else 1.0    # m, m/s
        assert np.max(np.abs(a - b)) < 1e-9 * scale  # measured 3e-13 dp after 602 steps


def test_skin_is_in_the_run_id_only_when_set(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=DP))
    absent = case_sha256(load_case(path))
    assert case_sha256(load_case(path, ["numerics.neighbour_skin=0.2"])) == absent
    assert case_sha256(load_case(path, ["numerics.neighbour_skin=0.3"])) != absent
