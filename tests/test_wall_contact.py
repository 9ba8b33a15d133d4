"""Wall impermeability (eq. W3, boundary.wall_contact) on real runs.

The mechanism it closes (docs/equations.md, "Wall contact"): the Adami wall pressure holds a
particle of a layer one or two particles thick with a force that hardly depends on its height
(about g with the free-surface guard), so such a particle has no restoring force and drifts into
the wall lattice; in Table 2 Sim 3 at dp = 6 mm one sank to -0.28 dp, and when the flow behind it
pushed it back out its density fell by the wall's kernel sum, 25 % (the run stopped on the
density band). W3 removes the normal velocity into the wall of a particle whose centre is closer
than wall_contact * dp to a wall line; it never acts where the wall pressure holds (the
hydrostatic column, tests/test_engine_validation.py) and the count is in every run file.
"""

import math

import numpy as np
import pytest

from mudflow_cli.config.case import load_case
from mudflow_cli.engine import Engine
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options
from sph_cases import tiny_flume_toml

DP = 0.01


def drained_flume(tmp_path, contact, t_end):
    """The tiny Laigle-Coussot flume (dp = 1 cm) run on after the mud has passed the gauges, as it
    drains into a thin film: the lowest centre height above the bed over the run, in dp."""
    path = tmp_path / f"drain-{contact}.toml"
    path.write_text(tiny_flume_toml(dp=DP, end_time=t_end, stop_after=t_end))
    case = load_case(path, [f"numerics.wall_contact={contact}"])
    parts, flume = build_particles(case)
    engine = Engine(parts, engine_options(case, flume))
    lowest = math.inf
    while engine.time < t_end - 1e-12:
        ok = engine.step(engine.next_dt().dt)
        live = engine.live[:engine.nf]
        x, y = engine.x[:engine.nf][live], engine.y[:engine.nf][live]
        on_bed = x > 0.0                          # downstream of the gate: bed line y = 0
        if on_bed.any():
            lowest = min(lowest, float(y[on_bed].min()) / DP)
        if not ok:
            break
    return engine, lowest, parts.n_fluid


@pytest.fixture(scope="module")
def drained(tmp_path_factory):
    d = tmp_path_factory.mktemp("contact")
    return {c: drained_flume(d, c, 3.0) for c in (0.0, 0.1)}


def test_without_contact_a_draining_film_sinks_into_the_bed(drained):
    """The mechanism, measured: with W3 off the thin film left behind the flow sinks below the
    wall line (measured: -0.20 dp by t = 3 s since 0.8.0, whose wall holds the bed row as the
    fluid holds the rows above (eq. W4); -0.34 dp before, and the same flume run on to 60 s
    stopped at t = 2.2 s with a particle dp/2 below the bed)."""
    engine, lowest, _ = drained[0.0]
    assert lowest < 0.0
    assert engine.status == "unstable" or lowest < -0.15


def test_with_contact_no_particle_crosses_the_contact_line(drained):
    """With W3 (the default 0.1 dp) the same run completes, no centre ever comes closer to the
    bed than the contact distance less one step's drift, the count is recorded and the fluid
    mass is conserved (particles of fixed mass: live + removed at the open end = initial).
    Measured: lowest 0.098 dp, 5700 contacts in 6629 steps of 1 000-odd particles."""
    engine, lowest, n_fluid = drained[0.1]
    assert engine.status == "ok"
    assert lowest >= 0.1 - 0.01
    assert engine.wall_contacts > 0
    assert int(engine.live[:engine.nf].sum()) + engine.removed == n_fluid


def test_contact_removes_only_the_normal_velocity_into_the_wall():
    """Exact property of eq. W3 on one particle over a bed particle: the tangential velocity and
    an outward normal velocity are untouched; an inward one is removed and the last half drift
    redone with the corrected velocity."""
    from mudflow_cli.engine import boundary
    from mudflow_cli.engine.cells import FLUID, WALL
    from mudflow_cli.engine.groups import Lists, Walls, box_of
    from mudflow_cli.engine.simd import LANES
    dp, dt = 0.01, 1e-3
    # fluid particle 0 at height 0.05 dp over the bed particle 1 (bed line y = 0, n = +y)
    kind = np.array([FLUID, WALL], np.int8)
    x = np.array([0.0, 0.0])
    y = np.array([0.05 * dp, -0.5 * dp])
    nx, ny, off = np.array([0.0, 0.0]), np.array([0.0, 1.0]), np.zeros(2)
    targets = np.array([0, 1])
    wsrc = np.array([1] + [-1] * (LANES - 1))        # one wall cluster: particle 1 and fillers
    none = np.zeros(1, np.int64)
    lists = Lists(1, targets, np.array([0] + [-1] * (LANES - 1)), np.array([0, 0]), none, wsrc,
                  np.array([0, 1]), np.array([0]), np.array([0, 0]), none)
    acted = np.zeros(2, np.int8)
    box = box_of(False, False, 1.0, 1.0)
    walls = Walls(kind, nx, ny, off, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    near = np.array([0])
    for v0, expect in ((-0.3, 0.0), (0.2, 0.2)):
        u, v = np.array([0.7, 0.0]), np.array([v0, 0.0])
        xn, yn = x + 0.5 * dt * u, y + 0.5 * dt * v
        boundary.wall_contact(near, lists, box, walls, x, y, u, v, 0.1 * dp, 0.5 * dp, dt, xn, yn,
                              acted)
        assert u[0] == 0.7 and v[0] == expect
        assert acted[0] == (v0 < 0)
        assert yn[0] == pytest.approx(y[0] + 0.5 * dt * expect, abs=1e-15)
    # far from the wall line (0.2 dp > 0.1 dp) nothing happens
    u, v = np.array([0.0, 0.0]), np.array([-0.3, 0.0])
    y_far = np.array([0.2 * dp, -0.5 * dp])
    boundary.wall_contact(near, lists, box, walls, x, y_far, u, v, 0.1 * dp, 0.5 * dp, dt,
                          x.copy(), y_far.copy(), acted)
    assert v[0] == -0.3 and acted[0] == 0
