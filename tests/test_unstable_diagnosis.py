"""A run that goes unstable keeps what it had and adds a final particle snapshot of the state
that went bad, so its file says enough to diagnose it (docs/equations.md, stop rules)."""

import numpy as np

from mudflow_cli.config.case import load_case
from mudflow_cli.simulation import simulate
from sph_cases import tiny_flume_toml


def test_an_unstable_run_ends_with_a_snapshot_of_the_bad_state(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.01, end_time=0.3))
    # a density band narrower than the hydrostatic compression of the reservoir: unstable at once
    rec = simulate(load_case(path, {"numerics.density_band": 1e-4}), threads=1)
    assert rec.status == "unstable" and "density left the allowed band" in rec.status_reason
    assert len(rec.snapshots) == 1
    snap = rec.snapshots[-1]
    assert snap.time == rec.simulated_time
    # the offending particle is in the snapshot with the density the reason quotes
    quoted = float(rec.status_reason.split("rho = ")[1].split(" ")[0])
    assert np.nanmin(np.abs(snap.density - quoted)) <= 0.05      # quoted to 5 digits
    assert np.nanmax(np.abs(snap.density / 1410.0 - 1)) > 1e-4


def test_a_runaway_density_in_an_undamped_case_says_so(tmp_path):
    """Model-0 as printed (eq. 5, eq. 3 alone, no artificial viscosity) has nothing that damps
    density noise: its unstable reason says so; the same failure with eq. 9 on does not."""
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.01, end_time=0.3))
    undamped = {"numerics.density_band": 1e-4, "numerics.momentum": "stress",
                "numerics.density_diffusion": "none",
                "numerics.artificial_viscosity": {"alpha": 0.0, "beta": 0.0}}
    rec = simulate(load_case(path, undamped), threads=1)
    assert rec.status == "unstable" and rec.status_reason.startswith("density left")
    assert "nothing in this case damps" in rec.status_reason
    damped = dict(undamped, **{"numerics.density_diffusion": "rusanov"})
    rec = simulate(load_case(path, damped), threads=1)
    assert rec.status == "unstable" and "nothing in this case damps" not in rec.status_reason
