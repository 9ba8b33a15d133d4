"""One case, end to end: simulate, build the run dataset, write it atomically.

`run_case` is what `mudsph run` and every campaign worker call. The result file appears under its
final name only once it is complete (io.netcdf.write_netcdf_atomic); a run that went unstable or
failed is still written, with its status and reason, so nothing that was computed is lost.
While it runs, the state is checkpointed to ``<out_path>.checkpoint`` every
``run.checkpoint_interval`` s of wall time (io/checkpoint.py); ``resume=True`` continues from that
file. The checkpoint is deleted once the result is written, except after Ctrl-C (then it is what
``mudsph run --resume`` or the next sweep continues from).
"""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from mudflow_cli.config.case import case_sha256, case_to_toml
from mudflow_cli.io.checkpoint import checkpoint_path, remove_checkpoint
from mudflow_cli.io.netcdf import build_run_dataset, write_netcdf_atomic
from mudflow_cli.io.snapshots import write_vtu_series
from mudflow_cli.simulation import Progress, ThreadBudget, simulate


def run_case(case, out_path: Path, threads: int = 0, progress: Progress | None = None,
             resume: bool = False, thread_budget: ThreadBudget | None = None) -> xr.Dataset:
    """Run `case` and write its netCDF to `out_path` (and VTU/PVD beside it if asked);
    resume: continue from ``<out_path>.checkpoint`` if there is one (else start at t = 0);
    thread_budget: polled for the thread count during the run (a sweep's core share)."""
    out_path = Path(out_path)
    checkpoint = checkpoint_path(out_path)
    record = simulate(case, threads=threads, progress=progress, checkpoint=checkpoint,
                      resume=resume, thread_budget=thread_budget)
    ds = build_run_dataset(record, case_to_toml(case), case_sha256(case), case.case.name,
                           case.observations)
    if case.output.vtu and record.snapshots:
        write_vtu_series(record.snapshots, out_path.parent / f"{out_path.stem}_vtu", out_path.stem)
    write_netcdf_atomic(ds, out_path)
    if not record.interrupted:
        remove_checkpoint(checkpoint)
    return ds
