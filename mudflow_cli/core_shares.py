"""A sweep's idle cores go to its last runs: how many threads each run in flight may use.

A sweep gives each of its ``workers`` processes one core and runs one case per worker, one thread
each. Once fewer runs are left than workers, cores fall idle while the last runs go on (with 9
near-equal runs on 2 workers, one core idles for most of the last run). The engine gives the
same bits on any number of threads (gather loops; fixed-order reductions), so a run can take the
freed cores half-way without changing its result.

Parent side: ``CoreShares`` follows which runs are in flight (dispatch order, minus finished) and
writes each one's share into ``<run dir>/threads.txt`` (atomically) whenever it changes. Worker
side: ``ThreadBudget`` reads that file for the time loop, which polls it about once a second
(simulation.THREAD_POLL_S) and sets Numba's thread count; no file means one thread.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from mudflow_cli.io.atomic import write_text_atomic

THREADS_NAME = "threads.txt"


def shares(in_flight: int, cores: int) -> list[int]:
    """Threads for each of `in_flight` runs (dispatch order) sharing `cores` cores: one each while
    the runs fill the cores, else the cores split as evenly as they go, the later-dispatched runs
    (more work left) taking the remainder. Sum = max(cores, in_flight) when in_flight > 0."""
    if in_flight <= 0:
        return []
    base, extra = divmod(max(cores, in_flight), in_flight)
    return [base + (k >= in_flight - extra) for k in range(in_flight)]


def max_threads(workers: int) -> int:
    """The most threads one run of a sweep with `workers` workers can take: its cores, at most
    the machine's."""
    return max(1, min(int(workers), os.cpu_count() or 1))


class CoreShares:
    """Parent side: the runs of one sweep in dispatch order and their run directories.

    ``update()`` at the start and ``finished(run_id)`` after each outcome rewrite the shares of
    the runs in flight: with batch size 1 and pre-dispatch = workers (campaign.run_many), the
    runs in flight are the first `workers` runs not yet finished.
    """

    def __init__(self, run_ids: Sequence[str], dirs: Sequence[Path], workers: int):
        self.dirs = {rid: Path(d) for rid, d in zip(run_ids, dirs)}
        self.workers = int(workers)
        self.cores = max_threads(workers)
        self.written: dict[str, int] = {}
        self.left = list(run_ids)

    def update(self) -> None:
        flying = self.left[:self.workers]
        for rid, n in zip(flying, shares(len(flying), self.cores)):
            if self.written.get(rid, 1) != n:
                write_text_atomic(self.dirs[rid] / THREADS_NAME, f"{n}\n")
                self.written[rid] = n

    def finished(self, run_id: str) -> None:
        self.left.remove(run_id)
        self.written.pop(run_id, None)
        (self.dirs[run_id] / THREADS_NAME).unlink(missing_ok=True)    # a finished run keeps none
        self.update()


class ThreadBudget:
    """Worker side: ``budget()`` = the share in ``<run dir>/threads.txt``, 1 while there is none
    (or it cannot be read: e.g. being replaced)."""

    def __init__(self, directory: Path):
        self.path = Path(directory) / THREADS_NAME

    def __call__(self) -> int:
        try:
            return max(1, int(self.path.read_text(encoding="utf-8").strip()))
        except (OSError, ValueError):
            return 1
