"""The Python API: what the `mudsph` commands do, as functions for notebooks and scripts
(docs/api.md). Re-exported at the package top:

    import mudflow_cli as mud
    ds = mud.run("configs/laigle-coussot.toml", set={"numerics.dp": 0.006})
    ds.arrival_time.sel(gauge="G1")

- Bad input raises ``InputError`` (a ``UserError``): ``str(exc)`` is the one-line message (one
  line per problem) that the command line prints before exiting with code 2.
- Nothing prints unless asked (``progress=True``; ``on_event`` receives a campaign's events,
  campaign/events.py).
- The commands (commands/) are a thin layer over these functions: they parse, call, print.
- Heavy modules (Numba, xarray, scikit-learn) are imported inside the functions, so
  ``import mudflow_cli`` stays cheap and configures no thread pool.

``set`` is what ``--set`` is on the command line: a list of ``"dotted.key=value"`` strings, one
such string, or a mapping ``{"dotted.key": value}``.
"""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mudflow_cli.errors import InputError, UserError

if TYPE_CHECKING:                      # for the annotations only: not imported at run time
    import xarray as xr

    from mudflow_cli.config.campaign import CampaignConfig
    from mudflow_cli.config.case import CaseConfig
    from mudflow_cli.config.study import StudyConfig
    from mudflow_cli.study.workflow import StudyResult

PathLike = str | os.PathLike


def _api(func):
    """Raise every UserError of `func` as an InputError with the same lines."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except InputError:
            raise
        except UserError as exc:
            raise InputError(exc.lines) from None
    return wrapper


def _items(set_: Any, what: str = "set") -> list[str]:
    """``set`` as ``--set`` items: a list of "key=value" strings (a mapping's values written as
    TOML literals, which --set reads back as the same values)."""
    from mudflow_cli.config.loading import show_value

    if set_ is None:
        return []
    if isinstance(set_, str):
        return [set_]
    if isinstance(set_, Mapping):
        return [f"{k}={show_value(v, limit=10 ** 9)}" for k, v in set_.items()]
    if isinstance(set_, (list, tuple)) and all(isinstance(item, str) for item in set_):
        return list(set_)
    raise UserError(f"{what}: expected a list of 'dotted.key=value' strings or a mapping "
                    f"{{'dotted.key': value}}, got {set_!r}")


def _path(value: Any, what: str, kind: str) -> Path:
    if isinstance(value, (str, os.PathLike)):
        return Path(value)
    raise UserError(f"{what}: expected a path to a {kind} or a loaded one, got {value!r}")


def _optional_path(value: Any, what: str) -> Path | None:
    if value is None:
        return None
    if isinstance(value, (str, os.PathLike)):
        return Path(value)
    raise UserError(f"{what}: expected a file path, got {value!r}")


def _display(progress: bool, on_event: Callable | None) -> Callable | None:
    """The on_event callback: the caller's, plus the rich display with progress=True."""
    if not progress:
        return on_event
    from mudflow_cli.campaign_display import CampaignDisplay

    display = CampaignDisplay()
    if on_event is None:
        return display

    def both(event):
        display(event)
        on_event(event)
    return both


# --------------------------------------------------------------------------- one case

@_api
def load_case(path: PathLike, set: Any = None) -> CaseConfig:
    """Read and validate a case file (docs/case-file.md), with ``set`` overrides applied."""
    from mudflow_cli.config.case import load_case as load

    return load(_path(path, "case", "case file"), _items(set))


def _case(case: Any, set_: Any) -> CaseConfig:
    """A path (loaded with `set_`) or a CaseConfig (`set_` applied to a copy)."""
    from mudflow_cli.config.case import CaseConfig, editable_raw, validate_case

    if not isinstance(case, CaseConfig):
        return load_case(_path(case, "case", "case file"), set_)
    items = _items(set_)
    if not items:
        return case
    from mudflow_cli.config.loading import apply_overrides

    source = f"case {case.case.name!r}"
    raw = apply_overrides(editable_raw(case), items, source)
    return validate_case(raw, source, [i.partition("=")[0].strip() for i in items])


@_api
def run(case: PathLike | CaseConfig, output: PathLike | None = None, *, set: Any = None,
        threads: int = 0, progress: bool = False, resume: bool = False) -> xr.Dataset:
    """Run one case; return its run dataset (docs/architecture.md, "Run dataset"), in memory,
    ``gauge`` indexed by name.

    case: a case file or a loaded case (load_case); output: the netCDF to write (None: nothing
    is kept on disk, not even VTU snapshots); threads: Numba threads, 0 = the case's
    ``run.threads`` (0 there = every core); progress: a progress bar on stderr; resume: continue
    from ``<output>.checkpoint`` if there is one. A run that ends ``unstable`` or ``failed`` is
    returned all the same: read ``ds.attrs["status"]`` and ``["status_reason"]``.
    """
    cfg = _case(case, set)
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise UserError(f"threads: expected an integer >= 0 (0: the case's run.threads), got "
                        f"{threads!r}")
    out = _optional_path(output, "output")
    if out is None:
        with tempfile.TemporaryDirectory(prefix="mudsph-run-") as tmp:
            return _run_case(cfg, Path(tmp) / "run.nc", threads, progress, False)
    from mudflow_cli.config.case import case_sha256
    from mudflow_cli.io.atomic import check_writable
    from mudflow_cli.io.checkpoint import check_checkpoint, checkpoint_path

    check_writable(out)
    if resume and checkpoint_path(out).is_file():
        check_checkpoint(checkpoint_path(out), case_sha256(cfg))     # another case: UserError
    return _run_case(cfg, out, threads, progress, resume)


def _run_case(cfg, out: Path, threads: int, progress: bool, resume: bool):
    from mudflow_cli.runner import run_case      # heavy (Numba): only when a run is asked for

    if not progress:
        return run_case(cfg, out, threads, None, resume=resume)
    from mudflow_cli.progress import RunProgress

    with RunProgress(cfg.run.end_time) as bar:
        return run_case(cfg, out, threads, bar, resume=resume)


# --------------------------------------------------------------------------- campaigns

def _campaign(campaign: Any, set_: Any) -> CampaignConfig:
    from mudflow_cli.config.campaign import CampaignConfig, load_campaign

    if isinstance(campaign, CampaignConfig):
        items = _items(set_)
        return load_campaign(campaign.path, [*campaign.overrides, *items]) if items else campaign
    return load_campaign(_path(campaign, "campaign", "campaign file"), _items(set_))


@_api
def sweep(campaign: PathLike | CampaignConfig, output: PathLike | None = None, *,
          set: Any = None, workers: int | None = None, backend: str | None = "loky",
          scheduler: str | None = None, runs_dir: PathLike | None = None,
          progress: bool = False, on_event: Callable | None = None,
          history: str | None = None) -> xr.Dataset:
    """Run a campaign (docs/campaigns.md) and return the merged dataset, ``gauge`` indexed by
    name; also written to ``output`` if given.

    campaign: a campaign file or a loaded one (config.campaign.load_campaign); workers: worker
    processes (default ``campaign.workers``); backend: "loky" or "dask" (None: dask with a
    ``scheduler`` address, else loky); runs_dir: the per-run directories (default
    ``<output dir>/runs/<name>/`` with an output, else ``<campaign dir>/runs/<name>/``): finished
    runs there are never recomputed, runs another process is computing (a claim,
    docs/campaigns.md "Two sweeps at once") are waited for. progress: the sweep's display on
    stderr; on_event: a callback for each event (campaign/events.py). Ctrl-C raises
    KeyboardInterrupt; calling again resumes.
    """
    from mudflow_cli import campaign as camp
    from mudflow_cli.io.atomic import check_writable
    from mudflow_cli.io.netcdf import history_line, write_netcdf_atomic

    cfg = _campaign(campaign, set)
    out = _optional_path(output, "output")
    rdir = Path(runs_dir) if runs_dir is not None else camp.default_runs_dir(cfg, out)
    if out is not None:
        check_writable(out)           # a bad output is found now, not after every run
    history = history or history_line(f"mudflow_cli.sweep({str(cfg.path)!r})")
    ds = camp.execute(cfg, rdir, workers=workers, backend=backend, scheduler=scheduler,
                      on_event=_display(progress, on_event), history=history)
    if out is not None:
        write_netcdf_atomic(ds, out)
    return ds


# --------------------------------------------------------------------------- datasets

@_api
def open_dataset(path: PathLike) -> xr.Dataset:
    """Read a mudsph file (run, campaign, scored, calibration, sensitivity) into memory, with
    ``gauge`` indexed by name (``ds.sel(gauge="G1")``; on disk the names are the CF auxiliary
    coordinate ``gauge_name``, docs/architecture.md "CF conventions"). The file is closed."""
    from mudflow_cli.io.netcdf import open_mudsph_dataset

    return open_mudsph_dataset(_path(path, "path", "netCDF file"))


@_api
def score(results: PathLike | xr.Dataset, observed: PathLike | None = None,
          reference: str | None = None, *, sigma: float | None = None,
          output: PathLike | None = None, history: str | None = None) -> xr.Dataset:
    """Score a run or campaign dataset with the performance index of eq. (11) (docs/scoring.md)
    and return the scored dataset; also written to ``output`` if given.

    results: a dataset (open_dataset, run, sweep) or a file; observed: an observation file;
    reference: a run of the dataset (run_id, unique prefix, index, or "nominal") to score
    against instead; neither: the observations stored in the dataset. sigma: s of eq. (11)
    (default: the observations', else 0.076). What was used is in the ``score_*`` attributes.
    """
    from mudflow_cli import scoring
    from mudflow_cli.io.netcdf import history_line, write_netcdf_atomic
    from mudflow_cli.score_sources import resolve_observations

    ds = results if not isinstance(results, (str, os.PathLike)) else open_dataset(results)
    if not hasattr(ds, "data_vars") or "arrival_time" not in ds:
        raise UserError(f"results: expected a mudsph run or campaign dataset (with arrival_time) "
                        f"or its file, got {type(results).__name__}")
    obs = resolve_observations(ds, _optional_path(observed, "observed"), reference)
    scored = scoring.score_dataset(ds, obs, sigma)
    old = scored.attrs.get("history", "")
    what = repr(str(results)) if isinstance(results, (str, os.PathLike)) else "a dataset"
    line = history or history_line(f"mudflow_cli.score({what})")
    scored.attrs["history"] = (old + "\n" if old else "") + line
    out = _optional_path(output, "output")
    if out is not None:
        write_netcdf_atomic(scored, out)
    return scored


# --------------------------------------------------------------------------- studies

def _study(study: Any, set_: Any) -> StudyConfig:
    from mudflow_cli.config.study import StudyConfig, load_study

    if isinstance(study, StudyConfig):
        items = _items(set_)
        return load_study(study.path, [*study.overrides, *items]) if items else study
    return load_study(_path(study, "study", "study file"), _items(set_))


def _executor(cfg, output, runs_dir, workers, backend, scheduler, progress, on_event, dry_run,
              command, kind):
    from mudflow_cli.io.atomic import check_writable
    from mudflow_cli.study import workflow

    out = _optional_path(output, "output") or Path.cwd() / f"{cfg.name}.{kind}.nc"
    if not dry_run:
        check_writable(out)
    rdir = _optional_path(runs_dir, "runs_dir")
    ex = workflow.make_executor(cfg, out, rdir, workers, backend, scheduler,
                                _display(progress, on_event), dry_run, command)
    return out, ex


@_api
def calibrate(study: PathLike | StudyConfig, output: PathLike | None = None, *,
              set: Any = None, figures: PathLike | None = None, runs_dir: PathLike | None = None,
              workers: int | None = None, backend: str | None = None,
              scheduler: str | None = None, dry_run: bool = False, progress: bool = False,
              on_event: Callable | None = None, history: str | None = None) -> StudyResult:
    """Calibrate a study's parameters against measured arrival times (docs/study.md): the
    posterior of eq. (11) on a surrogate of the design runs, and one real check run at its
    maximum. Returns a ``StudyResult``: ``.dataset`` (the calibration dataset, also written to
    ``output``, default ``./<study name>.calibration.nc``; the stage campaigns go next to it),
    ``.report`` (the summary lines `mudsph calibrate` prints), ``.trusted`` (False: a gauge's
    surrogate is not accurate enough, or the check run is not ok), ``.figures``.
    """
    from mudflow_cli.io.netcdf import history_line
    from mudflow_cli.study.calibration import run_calibration

    cfg = _study(study, set)
    out, ex = _executor(cfg, output, runs_dir, workers, backend, scheduler, progress, on_event,
                        dry_run, "calibrate", "calibration")
    history = history or history_line(f"mudflow_cli.calibrate({str(cfg.path)!r})")
    return run_calibration(cfg, ex, out, _optional_path(figures, "figures"), history)


@_api
def sensitivity(study: PathLike | StudyConfig, output: PathLike | None = None, *,
                set: Any = None, direct: bool = False, figures: PathLike | None = None,
                runs_dir: PathLike | None = None, workers: int | None = None,
                backend: str | None = None, scheduler: str | None = None,
                dry_run: bool = False, progress: bool = False,
                on_event: Callable | None = None, history: str | None = None) -> StudyResult:
    """Sobol' indices and forward uncertainty of each gauge's arrival time under the study's
    prior (docs/study.md), on the surrogate of the design runs or, ``direct=True``, on Saltelli
    samples run as real cases. Returns a ``StudyResult`` as calibrate does (``output`` default
    ``./<study name>.sensitivity.nc``; ``.trusted`` False: a surrogate not accurate enough, or a
    direct run not ok).
    """
    from mudflow_cli.io.netcdf import history_line
    from mudflow_cli.study.sensitivity_analysis import run_sensitivity

    cfg = _study(study, set)
    out, ex = _executor(cfg, output, runs_dir, workers, backend, scheduler, progress, on_event,
                        dry_run, "sensitivity", "sensitivity")
    history = history or history_line(f"mudflow_cli.sensitivity({str(cfg.path)!r})")
    return run_sensitivity(cfg, ex, out, _optional_path(figures, "figures"), history,
                           direct=direct)


__all__ = ["InputError", "load_case", "run", "sweep", "score", "calibrate", "sensitivity",
           "open_dataset"]
