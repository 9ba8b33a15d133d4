"""`mudsph plot`: write every paper figure (PNG) that applies to a dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mudflow_cli import scoring


def plot(
    results: Annotated[Path, typer.Argument(help="Run, campaign or scored dataset (.nc).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Directory for the PNG files.")],
    time: Annotated[Optional[float], typer.Option(
        "--time", help="Snapshot time for the pressure figure, s (nearest; default the last).")] = None,
    observed: Annotated[Optional[Path], typer.Option(
        "--observed", help="Observation file (TOML) to draw and to score an unscored dataset.")] = None,
) -> None:
    """Arrival times (Figs. 2-3), performance index bars (4-5), grid heat map, pressure (6)."""
    from mudflow_cli import plots
    from mudflow_cli.io.netcdf import open_mudsph_dataset

    ds = open_mudsph_dataset(results)
    ds.load()
    ds.close()
    obs = None
    if observed is not None:
        from mudflow_cli.config.observations import load_observations

        obs = scoring.observations_from_file(load_observations(observed), str(observed))
        scoring.check_gauges(ds, obs, str(observed))
    elif "performance_index" not in ds:
        obs = scoring.observations_from_dataset(ds)
    if obs is not None and ("performance_index" not in ds or observed is not None):
        ds = scoring.score_dataset(ds, obs)  # in memory only; nothing is written but PNGs
    for path in plots.write_all(ds, output, obs=obs, time=time):
        typer.echo(f"wrote {path}")
