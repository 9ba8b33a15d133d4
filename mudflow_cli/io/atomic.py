"""Atomic file writes: nothing is ever seen half-written under its final name.

    with atomic_target(path) as tmp:
        write_something(tmp)

writes to a temporary file beside `path` (same directory, so the rename is atomic), fsyncs it,
renames it into place with os.replace and fsyncs the directory. On any exception (Ctrl-C
included) the temporary file is removed, an existing file at `path` is left untouched, and the
exception goes on. An OSError of the file system (no such directory, not writable, a directory in
the way) becomes a one-line UserError naming the path.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

from mudflow_cli.errors import UserError


def temp_name(path: Path) -> Path:
    """The temporary sibling of `path`: ``.<name>.tmp-<pid>``."""
    return path.parent / f".{path.name}.tmp-{os.getpid()}"


def _fsync(path: Path, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def check_writable(path) -> Path:
    """Fail early (UserError) if `path` cannot be written: a directory, or a parent that cannot
    be created or written. Creates the parent directories."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: expected a file name, got a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        probe = temp_name(path)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"{path}: cannot write here: {exc.strerror or exc}") from None
    return path


@contextmanager
def atomic_target(path):
    """Yield a temporary path to write; rename it to `path` when the block succeeds."""
    path = Path(path)
    tmp = temp_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if tmp.exists():
            tmp.unlink()
        yield tmp
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        if isinstance(exc, OSError) and not isinstance(exc, UserError):
            raise UserError(f"{path}: cannot write: {exc.strerror or exc}") from None
        raise
    try:
        _fsync(path.parent, directory=True)
    except OSError:          # some file systems cannot fsync a directory; the rename is done
        pass


def write_text_atomic(path, text: str, encoding: str = "utf-8") -> Path:
    """Atomically write `text` to `path`."""
    with atomic_target(path) as tmp:
        Path(tmp).write_text(text, encoding=encoding)
    return Path(path)
