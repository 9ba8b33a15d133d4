"""``mudsph sweep CAMPAIGN.toml``: run a campaign (resumable) and merge it into one netCDF.

Exit codes: 0 all runs ok; 1 some run unstable or failed (the merged file is still written);
2 bad input (UserError); 130 interrupted (rerun the same command to resume).
"""

from __future__ import annotations

import contextlib
import shlex
import signal
import threading
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from mudflow_cli.errors import UserError
from mudflow_cli.eta import run_weight
from mudflow_cli.io.atomic import check_writable
from mudflow_cli.progress import SweepProgress

BACKENDS = ("loky", "dask")


def sweep(
    campaign: Annotated[Path, typer.Argument(help="Campaign file (TOML).")],
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", help="Merged netCDF (default: <campaign name>.nc in the current directory).")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", min=1, help="Worker processes (default: campaign.workers, itself 2 by default).")] = None,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="List every run (hash, variant, parameters, done?) and run nothing.")] = False,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="KEY=VALUE override of the base case (campaign.* keys: of the campaign file).")] = None,
    backend: Annotated[str | None, typer.Option(
        "--backend", help="loky (local processes) or dask (default: loky; dask with --scheduler).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="dask.distributed scheduler address, e.g. tcp://host:8786.")] = None,
    runs_dir: Annotated[Path | None, typer.Option(
        "--runs-dir", help="Per-run directories (default: <output dir>/runs/<name>/ with -o, "
                           "else <campaign dir>/runs/<name>/).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress display.")] = False,
) -> None:
    """Run every case of a campaign (grid x variants), resuming finished runs, and merge them."""
    from mudflow_cli import campaign as camp
    from mudflow_cli.config.campaign import load_campaign

    backend = resolve_backend(backend, scheduler)
    cfg = load_campaign(campaign, set_ or [])
    out = output if output is not None else Path.cwd() / f"{cfg.name}.nc"
    rdir = runs_dir if runs_dir is not None else camp.default_runs_dir(cfg, output)
    err = Console(stderr=True, quiet=quiet, markup=False, highlight=False, soft_wrap=True)
    warn = Console(stderr=True, markup=False, highlight=False, soft_wrap=True)   # even with --quiet
    for line in cfg.warnings:
        warn.print(line, style="yellow")

    if dry_run:
        _print_plan(cfg, rdir)
        return

    check_writable(out)                 # a bad -o is found now, not after every run has finished
    t0 = time.perf_counter()
    execute_campaign(cfg, rdir, workers=workers or cfg.spec.campaign.workers, backend=backend,
                     scheduler=scheduler, err=err)

    from mudflow_cli.io.netcdf import history_line, write_netcdf_atomic

    argv = ["sweep", str(campaign), "-o", str(out), "--runs-dir", str(rdir), "--backend", backend]
    argv += [a for item in (set_ or []) for a in ("--set", item)]
    argv += ["--scheduler", scheduler] if scheduler else []
    history = history_line(shlex.join(argv))
    ds = camp.merge_campaign(cfg, rdir, history=history)
    write_netcdf_atomic(ds, out)
    _print_runs(err, ds)
    counts = camp.summarize(ds)
    bad = len(cfg.runs) - counts.get("ok", 0)
    err.print(f"{cfg.name}: {counts.get('ok', 0)} ok, {bad} not ok, "
              f"{time.perf_counter() - t0:.1f} s -> {out}")
    if bad:                                   # listed even with --quiet: these are problems
        problems = Console(stderr=True, markup=False, highlight=False, soft_wrap=True)
        for rid, status, reason in zip(ds["run_id"].values, ds["status"].values,
                                       ds["status_reason"].values):
            if status != "ok":
                problems.print(f"  {rid} {status}: {reason}")
        raise typer.Exit(1)


def resolve_backend(backend: str | None, scheduler: str | None) -> str:
    """``--backend`` as given, else ``dask`` with a ``--scheduler`` and ``loky`` without;
    UserError for an unknown name or a scheduler without the dask backend."""
    backend = backend or ("dask" if scheduler else "loky")
    if backend not in BACKENDS:
        raise UserError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if scheduler and backend != "dask":
        raise UserError(f"--scheduler: expected --backend dask, got --backend {backend}")
    return backend


def execute_campaign(cfg, rdir: Path, *, workers: int, backend: str = "loky",
                     scheduler: str | None = None, err: Console | None = None) -> None:
    """Run the runs of a loaded campaign that are not done (``campaign.pending_runs``) on a
    backend, with the progress display on ``err``; failed runs are reported there, not raised.

    What ``mudsph sweep`` does between loading and merging, shared with ``mudsph calibrate`` and
    ``mudsph sensitivity`` (their designs are campaigns). Ctrl-C or SIGTERM: prints how many runs
    finished and raises ``typer.Exit(130)``; rerunning resumes.
    """
    from mudflow_cli import campaign as camp

    err = err if err is not None else Console(stderr=True, markup=False, highlight=False,
                                              soft_wrap=True)
    todo = longest_first(camp.pending_runs(cfg, rdir))
    resumed = sum(camp.run_state(rdir, r) == "resume" for r in todo)
    err.print(f"{cfg.name}: {len(cfg.runs)} runs, {len(cfg.runs) - len(todo)} already done, "
              f"{len(todo)} to run ({backend})" + (f", {resumed} from a checkpoint" if resumed else "")
              + f" in {rdir}")
    tracked = [(r.run_id, _weight(r), camp.run_dir(rdir, r) / camp.PROGRESS_NAME)
               for r in todo]
    try:
        with SweepProgress(err, cfg.name, tracked, workers) as progress, _term_as_interrupt():
            for outcome in camp.run_many(todo, rdir, workers=workers,
                                         backend=backend, scheduler=scheduler):
                progress.finished(outcome.run_id, outcome.status == "ok", outcome.wall_time_s)
                if outcome.status != "ok":
                    err.print(f"{outcome.run_id}: {outcome.status}: {outcome.reason}", style="yellow")
    except KeyboardInterrupt:
        done = sum(camp.run_state(rdir, r) == "done" for r in cfg.runs)
        Console(stderr=True, markup=False, soft_wrap=True).print(f"interrupted: {done}/{len(cfg.runs)} runs finished in {rdir}; "
                                   "run the same command again to finish the rest")
        raise typer.Exit(130) from None


def _print_runs(err: Console, ds) -> None:
    """The campaign's runs as a plain aligned table (campaign.run_table) on the progress
    console: never cut to the terminal's width, so a log keeps every column."""
    from mudflow_cli import campaign as camp

    header, rows = camp.run_table(ds)
    widths = [max(len(r[k]) for r in [header] + rows) for k in range(len(header))]
    for r in [header] + rows:
        err.print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip(), crop=False,
                  overflow="ignore")


def longest_first(runs: list) -> list:
    """The runs dearest first (LPT order, eta.run_weight; file order among equals): the long
    runs start at once, so no worker is left with one at the end. The order changes no result
    (each run is independent, merged in campaign order)."""
    return sorted(runs, key=lambda r: -_weight(r))


def _weight(run) -> float:
    """A run's relative cost (eta.run_weight) from its case's dp and Mach number."""
    return run_weight(run.case.numerics.dp, run.case.numerics.mach)


@contextlib.contextmanager
def _term_as_interrupt():
    """SIGTERM (kill, a batch system's time limit) stops the sweep like Ctrl-C: joblib then
    shuts the workers down instead of leaving them orphaned."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _print_plan(cfg, rdir: Path) -> None:
    """--dry-run: one row per run, on stdout."""
    from mudflow_cli import campaign as camp

    from mudflow_cli.config.loading import show_value

    overrides = {v.name: ", ".join(f"{k} = {show_value(x)}" for k, x in v.overrides.items())
                 for v in cfg.spec.variant}
    table = Table(title=f"{cfg.name}: {len(cfg.runs)} runs in {rdir}", box=None)
    columns = ["run_id", "state", "variant", *cfg.coordinate_names.values()]
    for col in columns + (["variant overrides"] if overrides else []):
        table.add_column(col)
    for run in cfg.runs:
        cells = [run.run_id, camp.run_state(rdir, run), run.variant,
                 *(show_value(run.params[k]) for k in cfg.coordinate_names)]
        table.add_row(*cells, *([overrides[run.variant]] if overrides else []))
    Console(width=200, markup=False, highlight=False).print(table)
