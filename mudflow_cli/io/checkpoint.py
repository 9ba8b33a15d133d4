"""Checkpoint files: the whole state of a run in flight, to resume it bit for bit.

One file, ``<output>.checkpoint`` beside the run's netCDF, written atomically (io/atomic.py): an
uncompressed numpy ``.npz`` archive whose arrays are named ``<part>.<name>`` (``engine.x``,
``recorder.depths``, ``loop.next_snap``, ``snapshots.x``, ...; simulation.py composes them) plus
one JSON header ``header`` (a 0-d string): format, mudsph version, case hash and name, simulated
time, steps, wall time. No pickles: ``numpy.load(path, allow_pickle=False)`` reads it.

A checkpoint belongs to one case (its ``case_sha256``) and one mudsph version; any other is
refused with a one-line UserError naming the file (exit 2).
"""

from __future__ import annotations

import json
import zipfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from mudflow_cli import __version__
from mudflow_cli.errors import UserError
from mudflow_cli.io.atomic import atomic_target

FORMAT = "mudsph-checkpoint"
FORMAT_VERSION = 1
SUFFIX = ".checkpoint"

__all__ = ["checkpoint_path", "write_checkpoint", "read_header", "check_checkpoint",
           "read_checkpoint", "remove_checkpoint"]


def checkpoint_path(out_path) -> Path:
    """The checkpoint of the run writing ``out_path``: ``<out_path>.checkpoint``."""
    out_path = Path(out_path)
    return out_path.with_name(out_path.name + SUFFIX)


def write_checkpoint(path, header: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Atomically write ``arrays`` and ``header`` (JSON-able; format, version and time added)."""
    head = {"format": FORMAT, "format_version": FORMAT_VERSION, "mudsph_version": __version__,
            "written": datetime.now(timezone.utc).isoformat(timespec="seconds"), **header}
    if "header" in arrays:
        raise ValueError("write_checkpoint: 'header' is reserved")
    with atomic_target(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, header=np.asarray(json.dumps(head)), **arrays)
    return Path(path)


def read_header(path) -> dict:
    """The JSON header of a checkpoint; UserError if the file is not a mudsph checkpoint."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            head = json.loads(str(z["header"][()]))
    except FileNotFoundError:
        raise UserError(f"{path}: no such checkpoint") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise UserError(f"{path}: not a mudsph checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(head, dict) or head.get("format") != FORMAT:
        raise UserError(f"{path}: not a mudsph checkpoint (no '{FORMAT}' header)")
    return head


def check_checkpoint(path, case_sha256: str) -> dict:
    """The header, if the checkpoint is of this case and this mudsph version; else UserError."""
    head = read_header(path)
    if head.get("format_version") != FORMAT_VERSION or head.get("mudsph_version") != __version__:
        raise UserError(f"{path}: checkpoint written by mudsph {head.get('mudsph_version')} "
                        f"(format {head.get('format_version')}), this is mudsph {__version__} "
                        f"(format {FORMAT_VERSION}): delete it to start again from t = 0")
    theirs = str(head.get("case_sha256", ""))
    if theirs != case_sha256:
        raise UserError(f"{path}: checkpoint of another case (case_sha256 {theirs[:16]}, this "
                        f"case {case_sha256[:16]}): delete it, or resume with the case it was "
                        "written for")
    return head


def read_checkpoint(path, case_sha256: str) -> tuple[dict, dict[str, np.ndarray]]:
    """(header, arrays) of a checkpoint of this case (check_checkpoint), fully loaded."""
    head = check_checkpoint(path, case_sha256)
    try:
        with np.load(Path(path), allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files if name != "header"}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise UserError(f"{path}: not a mudsph checkpoint ({type(exc).__name__}: {exc})") from None
    return head, arrays


def remove_checkpoint(path) -> None:
    """Delete a checkpoint (a finished run has no use for it); absent is fine."""
    Path(path).unlink(missing_ok=True)
