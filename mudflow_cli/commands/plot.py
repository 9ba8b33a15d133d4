"""`mudsph plot`: write every figure (PNG, and the particle animation as GIF) that applies to a
dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mudflow_cli import scoring
from mudflow_cli.errors import UserError

FIELDS = ("velocity", "viscosity", "pressure")


def plot(
    results: Annotated[Path, typer.Argument(help="Run, campaign or scored dataset (.nc).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Directory for the PNG files.")],
    time: Annotated[Optional[float], typer.Option(
        "--time", help="Snapshot time for the pressure figure, s (nearest; default the last).")] = None,
    observed: Annotated[Optional[Path], typer.Option(
        "--observed", help="Observation file (TOML) to draw and to score an unscored dataset.")] = None,
    field: Annotated[str, typer.Option(
        "--field", help="Particle field of the snapshot figure and animation: velocity, viscosity "
        "or pressure.")] = "velocity",
    times: Annotated[Optional[str], typer.Option(
        "--times", help="Snapshot times of the particle-field figure, s, comma-separated (nearest "
        "snapshots; default: 4 spread over the run).")] = None,
    animation: Annotated[bool, typer.Option(
        "--animation/--no-animation", help="Write the particle-field GIF (with snapshots).")] = True,
) -> None:
    """Arrival times (Figs. 2-3), depth histories, front, performance index bars (4-5), grid heat
    map, pressure (6), a particle field at chosen times and its animation (GIF)."""
    from mudflow_cli import plots
    from mudflow_cli.io.netcdf import open_mudsph_dataset

    if field not in FIELDS:
        raise UserError(f"--field: expected one of {', '.join(FIELDS)}, got {field!r}")
    field_times = parse_times(times)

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
    for path in plots.write_all(ds, output, obs=obs, time=time, field=field,
                                field_times=field_times, animation=animation):
        typer.echo(f"wrote {path}")


def parse_times(text: str | None) -> list[float] | None:
    """``"0.1, 0.2"`` -> [0.1, 0.2] (s); None -> None; anything else: UserError (exit 2)."""
    if text is None:
        return None
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        values = []
    if not values or any(not v >= 0 for v in values):
        raise UserError(f"--times: expected comma-separated times >= 0 s, e.g. 0.1,0.2, got {text!r}")
    return values
