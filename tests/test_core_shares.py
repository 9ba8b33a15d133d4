"""A sweep's idle cores go to its last runs (mudflow_cli/core_shares.py): the shares add up to
the cores, follow the runs in flight, and a run whose thread count changes half-way gives the
same bits as one that never changes."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from mudflow_cli import core_shares, simulation
from mudflow_cli.config.case import load_case
from mudflow_cli.core_shares import THREADS_NAME, CoreShares, ThreadBudget, shares
from sph_cases import tiny_flume_toml


@pytest.mark.parametrize("cores", [1, 2, 3, 4, 8])
def test_shares_hand_out_every_core_and_at_least_one_thread_each(cores):
    assert shares(0, cores) == []
    for in_flight in range(1, 11):
        s = shares(in_flight, cores)
        assert len(s) == in_flight and min(s) >= 1
        assert sum(s) == max(cores, in_flight)          # no core idle, none given twice
        assert max(s) - min(s) <= 1                      # as even as whole threads go
        assert s == sorted(s)                            # the remainder to the latest runs


def test_core_shares_follow_the_runs_in_flight(tmp_path, monkeypatch):
    monkeypatch.setattr(core_shares.os, "cpu_count", lambda: 4)
    ids = ["a", "b", "c", "d"]
    dirs = [tmp_path / rid for rid in ids]
    for d in dirs:
        d.mkdir()
    budget = {rid: ThreadBudget(d) for rid, d in zip(ids, dirs)}
    live = CoreShares(ids, dirs, workers=2)

    live.update()                         # a, b in flight on 2 workers: one thread each
    assert [budget[r]() for r in ids] == [1, 1, 1, 1]
    live.finished("a")                    # c starts: still one each
    assert [budget[r]() for r in "bcd"] == [1, 1, 1]
    live.finished("c")                    # b and d in flight, nothing queued: one each
    assert [budget[r]() for r in "bd"] == [1, 1]
    live.finished("b")                    # d alone: both cores
    assert budget["d"]() == 2
    assert not any((tmp_path / r / THREADS_NAME).exists() for r in "abc")
    live.finished("d")
    assert not (tmp_path / "d" / THREADS_NAME).exists()


def test_a_sweep_with_fewer_runs_than_workers_shares_from_the_start(tmp_path, monkeypatch):
    monkeypatch.setattr(core_shares.os, "cpu_count", lambda: 8)
    dirs = [tmp_path / r for r in "xy"]
    for d in dirs:
        d.mkdir()
    CoreShares(["x", "y"], dirs, workers=5).update()
    assert [ThreadBudget(d)() for d in dirs] == [2, 3]
    monkeypatch.setattr(core_shares.os, "cpu_count", lambda: 2)     # never more than the machine
    solo = tmp_path / "solo"
    solo.mkdir()
    CoreShares(["s"], [solo], workers=5).update()
    assert ThreadBudget(solo)() == 2


def test_a_run_whose_threads_change_half_way_gives_the_same_bits(tmp_path, monkeypatch):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    path = tmp_path / "case.toml"
    path.write_text(tiny_flume_toml(dp=0.01, end_time=0.25))
    case = load_case(path)
    reference = simulation.simulate(case, threads=1)

    monkeypatch.setattr(simulation, "THREAD_POLL_S", 0.0)           # poll before every step
    seen = []

    def flip():                                                     # 2, 1, 2, ... threads
        seen.append(numba.get_num_threads())
        return 2 if len(seen) % 2 else 1

    shared = simulation.simulate(case, threads=1, thread_budget=flip)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert {1, 2} <= set(seen) and len(seen) >= shared.steps       # it really ran on both
    assert shared.status == reference.status == "ok"
    assert shared.steps == reference.steps > 100
    assert (shared.max_threads, reference.max_threads) == (2, 1)    # what the run file records
    for name in ("times", "depths", "arrival_time", "front_position"):
        np.testing.assert_array_equal(getattr(shared, name), getattr(reference, name))
    assert np.isfinite(reference.arrival_time).any()
