"""The threading layer mudsph pins (mudflow_cli/threads.py): TBB, from the `tbb` wheel that
pyproject.toml installs, and Numba really runs on it (the workqueue layer collapses when two
jobs share the cores: benchmarks/threads_under_load.py)."""

import importlib.metadata
import os

import numba
import numpy as np
import pytest

from mudflow_cli import engine, threads  # noqa: F401  (importing the engine pins the layer)


@pytest.mark.skipif(bool(os.environ.get("NUMBA_THREADING_LAYER")),
                    reason="NUMBA_THREADING_LAYER set by the user: respected as it is")
def test_tbb_is_the_layer_the_engine_runs_on():
    importlib.metadata.version("tbb")                 # a declared dependency: installed
    assert threads.configure() == "tbb"

    @numba.njit(parallel=True)
    def touch(a):
        for i in numba.prange(a.size):
            a[i] += 1.0

    touch(np.zeros(64))
    assert numba.threading_layer() == "tbb"
