"""`mudsph score`: rate runs with the performance index of eq. (11) and write a scored dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mudflow_cli import scoring
from mudflow_cli.errors import UserError


def default_output(results: Path) -> Path:
    """``<input stem>.scored.nc`` next to the input."""
    return results.with_name(f"{results.stem}.scored.nc")


def base_case_values(ds) -> dict[str, object] | None:
    """Swept coordinate -> the base case's value of its key (``mudsph_key`` attribute), read from
    the campaign's ``base_case`` file; None when that file or a key cannot be read."""
    path = ds.attrs.get("base_case")
    names = scoring.swept_coords(ds)
    if not path or not names or not Path(path).is_file():
        return None
    try:
        from mudflow_cli.config.case import load_case

        case = load_case(path)
    except (UserError, ImportError, OSError):
        return None
    values = {}
    for name in names:
        key = ds[name].attrs.get("mudsph_key")
        if not key:
            return None
        obj = case
        for part in str(key).split("."):
            obj = getattr(obj, part, None)
        if obj is None or not isinstance(obj, (int, float, str)):
            return None
        values[name] = obj
    return values


def resolve_observations(ds, observed: Path | None, reference: str | None) -> scoring.ScoreObservations:
    """--observed file > --reference run > the dataset's own observations; UserError if none.

    An explicit --reference wins over observations stored in the dataset; --observed together
    with --reference is an error.
    """
    if observed is not None and reference is not None:
        raise UserError("--observed/--reference: expected one source of observations, got both")
    if observed is not None:
        from mudflow_cli.config.observations import load_observations

        obs = scoring.observations_from_file(load_observations(observed), str(observed))
        scoring.check_gauges(ds, obs, str(observed))
        return obs
    if reference is not None:
        base = base_case_values(ds) if reference.strip() == "nominal" else None
        return scoring.observations_from_reference(ds, reference, base)
    obs = scoring.observations_from_dataset(ds)
    if obs is None:
        raise UserError([
            "observations: expected mean arrival times to score against, got none. Either",
            "  --observed OBS.toml   an observation file (source, relative_sigma, [arrival_time]),",
            "  an [observations] section in the case/campaign (stored in the dataset), or",
            "  --reference RUN|nominal   a run of this dataset (run_id, unique prefix, index) as reference",
        ])
    return obs


def score(
    results: Annotated[Path, typer.Argument(help="Run or campaign dataset (.nc) to score.")],
    observed: Annotated[Optional[Path], typer.Option(
        "--observed", help="Observation file (TOML): source, relative_sigma and an arrival_time table.")] = None,
    reference: Annotated[Optional[str], typer.Option(
        "--reference", help="Score against a run of the dataset: run_id, unique prefix, index, "
        "or 'nominal' (middle of every grid axis).")] = None,
    sigma: Annotated[Optional[float], typer.Option(
        "--sigma", help="Relative dispersion s of eq. (11) (default: the observations' or 0.076).")] = None,
    output: Annotated[Optional[Path], typer.Option(
        "-o", "--output", help="Scored dataset to write (default <input stem>.scored.nc).")] = None,
    in_place: Annotated[bool, typer.Option(
        "--in-place", help="Add the scores to RESULTS itself (atomic rewrite).")] = False,
    plot: Annotated[Optional[Path], typer.Option(
        "--plot", help="Also write the figures (PNG) into this directory.")] = None,
) -> None:
    """Score every run against observed arrival times with eq. (11): I = exp(-(X-mu)^2/(2 (s mu)^2))."""
    from mudflow_cli.io.netcdf import history_line, open_mudsph_dataset, write_netcdf_atomic

    if in_place and output is not None:
        raise UserError("-o/--in-place: expected at most one of them, got both")
    ds = open_mudsph_dataset(results)
    ds.load()
    ds.close()
    obs = resolve_observations(ds, observed, reference)
    scored = scoring.score_dataset(ds, obs, sigma)
    s = float(scored.attrs["score_relative_sigma"])
    target = Path(results) if in_place else (output or default_output(Path(results)))
    history = scored.attrs.get("history", "")
    scored.attrs["history"] = (history + "\n" if history else "") + history_line(f"score {results}")
    write_netcdf_atomic(scored, target)

    typer.echo(scoring.describe_observations(obs, s))
    typer.echo("")
    typer.echo(scoring.format_table(scoring.score_table(scored)))
    typer.echo(scoring.status_summary(scored))
    typer.echo("")
    typer.echo(f"wrote {target}")
    if plot is not None:
        from mudflow_cli import plots

        for path in plots.write_all(scored, plot, obs=obs):
            typer.echo(f"wrote {path}")
