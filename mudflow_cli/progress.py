"""Live progress of one simulation on stderr.

The time loop (simulation.py) calls ``progress(t, dt, steps, wall)`` about every 0.2 s of wall
time: simulated time t (s), current time step dt (s), steps so far, wall time so far (s).
On a terminal this drives a rich progress bar; otherwise (logs, CI) it prints one plain line
every ``log_every`` seconds of wall time.
"""

from __future__ import annotations

import math

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn


class RunProgress:
    """Context manager and callable: ``with RunProgress(end_time) as p: simulate(..., progress=p)``.

    Shows t / end_time, dt, steps/s (over the last update) and an ETA that assumes the
    current simulated-time rate and the full end_time (an upper bound: a run may stop earlier,
    ``run.stop_after_last_arrival`` after the last gauge is reached).
    """

    def __init__(self, end_time: float, console: Console | None = None, log_every: float = 10.0):
        self.end_time = float(end_time)
        self.console = console or Console(stderr=True)
        self.log_every = float(log_every)
        self._progress: Progress | None = None
        self._task = None
        self._last: tuple[float, int, float] | None = None  # (t, steps, wall) at the previous call
        self._last_log = -math.inf

    # -- context manager -----------------------------------------------------------------
    def __enter__(self) -> RunProgress:
        if self.console.is_terminal:
            self._progress = Progress(
                TextColumn("[bold]simulating"),
                BarColumn(),
                TextColumn("{task.fields[status]}"),
                console=self.console,
                transient=False,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task("run", total=self.end_time, status="starting")
        return self

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None

    # -- the callback --------------------------------------------------------------------
    def __call__(self, t: float, dt: float, steps: int, wall: float) -> None:
        text = self.status_text(t, dt, steps, wall)
        if self._progress is not None:
            self._progress.update(self._task, completed=min(t, self.end_time), status=text)
        elif wall - self._last_log >= self.log_every:
            self._last_log = wall
            print(f"mudsph: {text}", file=self.console.file, flush=True)

    def status_text(self, t: float, dt: float, steps: int, wall: float) -> str:
        """``t = 1.234 / 8 s  dt = 1.8e-05 s  5210 steps/s  ETA 0:12:01`` (updates the rate state)."""
        if self._last is not None and wall > self._last[2]:
            t0, steps0, wall0 = self._last
        else:
            t0, steps0, wall0 = 0.0, 0, 0.0
        span = wall - wall0
        rate = (steps - steps0) / span if span > 0 else float("nan")
        sim_rate = (t - t0) / span if span > 0 else float("nan")
        self._last = (t, steps, wall)
        remaining = max(self.end_time - t, 0.0)
        eta = remaining / sim_rate if sim_rate > 0 else float("nan")
        return (
            f"t = {t:.3f} / {self.end_time:g} s  dt = {dt:.2e} s  "
            f"{_fmt_rate(rate)} steps/s  ETA {_fmt_duration(eta)}"
        )


def _fmt_rate(rate: float) -> str:
    return "-" if not math.isfinite(rate) else f"{rate:,.0f}"


def _fmt_duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "-:--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


__all__ = ["RunProgress"]
