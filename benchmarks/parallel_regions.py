"""What one parallel region costs: a prange axpy over Sim 10's 5 549 fluid particles at 2.9 mm,
called after a gap of Python-side work (as the engine calls its kernels), on 1 and 2 threads,
against the same loop compiled serial.

    python benchmarks/parallel_regions.py                 # the engine's layer (mudflow_cli.threads)
    NUMBA_THREADING_LAYER=omp python benchmarks/parallel_regions.py

On two threads a region is cheap while the pool's worker is still spinning from the last one
and costs a wake-up once it has gone to sleep: the reason integrate.py's elementwise kernels
are serial (benchmarks/README.md, "Parallel regions", 0.10.0).
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from numba import njit, prange

from mudflow_cli import threads


@njit(parallel=True)
def axpy_parallel(a, x, y):
    for i in prange(x.size):
        y[i] += a * x[i]


@njit
def axpy_serial(a, x, y):
    for i in range(x.size):
        y[i] += a * x[i]


def busy(seconds):
    """Python-side work of the given length (what the engine does between two kernels)."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        pass


def median_call(fn, x, y, gap, repeat):
    """Median wall time [s] of fn(1, x, y), each call after `gap` seconds of busy Python."""
    times = []
    for _ in range(repeat):
        busy(gap)
        t0 = time.perf_counter()
        fn(1.0, x, y)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5549, help="particles (Sim 10 at 2.9 mm: 5 549)")
    ap.add_argument("--gaps", type=float, nargs="*", default=[0.0, 20.0, 100.0, 1000.0],
                    help="us of Python work before each call")
    ap.add_argument("--repeat", type=int, default=400)
    args = ap.parse_args()
    layer = threads.configure()
    x, y = np.ones(args.n), np.zeros(args.n)
    axpy_parallel(1.0, x, y)
    axpy_serial(1.0, x, y)
    print(f"layer {layer}, n = {args.n}, median of {args.repeat} calls")
    for nthreads in (1, 2):
        numba.set_num_threads(nthreads)
        for gap in args.gaps:
            t = median_call(axpy_parallel, x, y, gap * 1e-6, args.repeat)
            print(f"  parallel, {nthreads} thread(s), after {gap:6.0f} us: {t * 1e6:6.1f} us")
    t = median_call(axpy_serial, x, y, 20e-6, args.repeat)
    print(f"  serial: {t * 1e6:6.1f} us")


if __name__ == "__main__":
    main()
