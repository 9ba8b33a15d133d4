"""Numba's threading layer: TBB, else OpenMP, never the default workqueue when another is there.

Users run campaigns and single runs side by side. With Numba's workqueue layer a 2-thread run
beside another 2-thread job fell from ~880 to ~20 steps/s (its threads spin for work the
other job's threads hold the cores for); TBB's and OpenMP's schedulers yield instead
(benchmarks/threads_under_load.py). The engine's kernels are gather loops that write one slot
per iteration, so the layer changes no result bit.

The `tbb` wheel (a dependency in pyproject.toml) puts libtbb.so.12 in <prefix>/lib, which is not
on the loader's path in a virtual environment: it is loaded here by full path first, so Numba's
TBB pool finds it. NUMBA_THREADING_LAYER, if set, is respected as it is.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys

PREFERENCE = ("tbb", "omp")
_chosen: str | None = None


def _preload_tbb() -> bool:
    """Load the pip tbb wheel's libtbb.so.12 by path (RTLD_GLOBAL); True if found."""
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        for path in sorted(glob.glob(os.path.join(prefix, "lib", "libtbb.so.12*"))):
            try:
                ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
                return True
            except OSError:
                continue
    return False


def _usable(layer: str) -> bool:
    try:
        if layer == "tbb":
            _preload_tbb()
            from numba.np.ufunc import tbbpool  # noqa: F401
        else:
            from numba.np.ufunc import omppool  # noqa: F401
        return True
    except ImportError:
        return False


def configure() -> str:
    """Pin Numba's threading layer before the first parallel kernel runs; returns its name."""
    global _chosen
    if _chosen is not None:
        return _chosen
    import numba
    if os.environ.get("NUMBA_THREADING_LAYER"):
        _chosen = numba.config.THREADING_LAYER
        return _chosen
    for layer in PREFERENCE:
        if _usable(layer):
            numba.config.THREADING_LAYER = layer
            _chosen = layer
            return layer
    _chosen = "default"
    return _chosen
