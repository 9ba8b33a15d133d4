"""Regenerate the example figures of docs/scoring.md from small real runs (under a minute).

    NUMBA_NUM_THREADS=1 .venv/bin/python docs/figures/make_examples.py

A coarse Laigle & Coussot-like run with particle snapshots (tests/sph_cases.py's tiny flume at
dp = 5 mm on a 0.5 m flume) for the front and particle-field figures, and a three-run campaign
over tau_c (dp = 1 cm, a 1 m flume, gauges at 5, 25 and 60 cm) for the depth histories and the
campaign's fronts, drawn against its nominal run. Illustrations
of the figures, not converged results.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

import typer  # noqa: E402

from mudflow_cli import plots, scoring  # noqa: E402
from mudflow_cli.commands.sweep import sweep  # noqa: E402
from mudflow_cli.config.case import load_case  # noqa: E402
from mudflow_cli.io.netcdf import open_mudsph_dataset  # noqa: E402
from mudflow_cli.runner import run_case  # noqa: E402
from sph_cases import tiny_flume_toml  # noqa: E402

RUN = tiny_flume_toml(dp=0.005, end_time=0.6, stop_after=0.1, name="tiny-lc-5mm").replace(
    "flume_length = 0.3", "flume_length = 0.5").replace(
    'name = "G3"\nx = 0.15', 'name = "G3"\nx = 0.3') + "\n[output]\nsnapshot_interval = 0.04\n"

BASE = tiny_flume_toml(end_time=1.2, stop_after=0.1).replace(
    "flume_length = 0.3", "flume_length = 1.0").replace(
    'name = "G2"\nx = 0.1', 'name = "G2"\nx = 0.25').replace('name = "G3"\nx = 0.15', 'name = "G3"\nx = 0.6')

CAMPAIGN = """
[campaign]
name = "tiny-tau-c"
base = "base.toml"
workers = 1
description = "tau_c -30 %, nominal, +30 % on the tiny flume (documentation figures)"

[grid]
"material.yield_stress" = [13.3, 19.0, 24.7]
"""


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "run.toml").write_text(RUN)
        run_case(load_case(tmp / "run.toml"), tmp / "run.nc", threads=1)
        run = open_mudsph_dataset(tmp / "run.nc")
        plots.plot_front(run, HERE / "front-example.png")
        plots.plot_particle_field(run, "velocity", [0.08, 0.2, 0.32], HERE / "velocity-field-example.png")
        plots.animate_particle_field(run, "velocity", HERE / "velocity-field-example.gif", fps=5, dpi=60)

        (tmp / "base.toml").write_text(BASE)
        (tmp / "camp.toml").write_text(CAMPAIGN)
        try:
            sweep(tmp / "camp.toml", output=tmp / "camp.nc", quiet=True, workers=1)
        except typer.Exit:                 # exit 1: some run not ok (drawn as such)
            pass
        camp = open_mudsph_dataset(tmp / "camp.nc")
        reference = scoring.observations_from_reference(camp, "1")     # the nominal tau_c = 19 Pa
        plots.plot_depth_histories(camp, reference, HERE / "depth-histories-example.png")
        plots.plot_front(camp, HERE / "front-campaign-example.png")
    for name in sorted(p.name for p in HERE.iterdir() if p.suffix in (".png", ".gif")):
        print(HERE / name)


if __name__ == "__main__":
    main()
