"""The wall pass (boundary.wall_pressure_pass) runs over the walls with fluid in their list, and
over the others once after each rebuild (solver.Engine._wall_and_particle_terms). The result must
be that of a pass over every wall target: on a draining tiny flume, where walls behind the flow
lose their fluid, every wall's pressure, density, mirrored velocity and padded slots equal, to
the bit, what one pass over all wall targets writes."""

import numpy as np

from mudflow_cli.engine import boundary
from sph_cases import tiny_flume_engine


def test_the_walls_in_contact_and_at_rest_give_a_pass_over_every_wall(tmp_path):
    e = tiny_flume_engine(tmp_path, dp=0.01, end_time=0.3)
    contact0 = set(e.walls_in_contact.tolist())
    while e.time < 0.25:
        assert e.step(e.next_dt().dt), e.status_reason
    e._build_lists(e.x, e.y)
    e._forces(e.x, e.y, e.u, e.v, e.rho)
    left = contact0 - set(e.walls_in_contact.tolist())
    assert left                             # walls that had fluid at the start and lost it
    ws = e.wall_slots
    got = [a.copy() for a in (e.p_wall, e.rho_wall, e.u_wall, e.v_wall, ws.rho, ws.vol, ws.irho,
                              ws.prho2, ws.u, ws.v)]
    every = np.arange(e.n_fluid_targets, e.targets.size)
    want = [np.full_like(a, np.nan) for a in got]
    boundary.wall_pressure_pass(e.lists, e.box, e.model, e.slots, e.x, e.y, e.mass, e.wslot,
                                *want, every)
    walls = e.targets[every]
    slots = e.wslot[walls]
    for k, (g, w) in enumerate(zip(got, want)):
        where = walls if k < 4 else slots
        assert np.array_equal(g[where], w[where]), k
    assert np.count_nonzero(want[0][walls] > 0.0) > 10     # some walls carry a pressure
