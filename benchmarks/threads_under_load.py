"""Two 2-thread runs side by side against one alone: steps per second of each, per Numba
threading layer (mudflow_cli/threads.py picks TBB, else OpenMP).

    python benchmarks/threads_under_load.py                       # tbb, omp, workqueue
    python benchmarks/threads_under_load.py --layers tbb --seconds 30

Each measurement runs Sim 10 at dp = 4 mm (2 threads) for `--seconds` of wall time after the
kernels are loaded, in a fresh process with NUMBA_THREADING_LAYER set, and reports steps/s. The
issue's criterion: side by side, each run keeps at least 40 % of a solo run's steps/s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
from mudflow_cli import threads
from mudflow_cli.config.case import load_case
from mudflow_cli.engine import Engine
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options
import numba
numba.set_num_threads(2)
case = load_case(sys.argv[1], ["numerics.dp=0.004"])
p, f = build_particles(case)
e = Engine(p, engine_options(case, f))
for _ in range(20):
    e.step(e.next_dt().dt)
t0 = time.perf_counter(); n = 0
while time.perf_counter() - t0 < float(sys.argv[2]):
    e.step(e.next_dt().dt); n += 1
print(json.dumps({"layer": numba.threading_layer(), "steps_per_s": n / (time.perf_counter() - t0)}))
"""


def start(layer, seconds):
    env = dict(os.environ, NUMBA_THREADING_LAYER=layer)
    if layer == "tbb":
        env.pop("NUMBA_THREADING_LAYER")           # let mudflow_cli/threads.py load the wheel's TBB
    return subprocess.Popen([sys.executable, "-c", CHILD,
                             str(ROOT / "configs" / "laigle-coussot.toml"), str(seconds)],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT, env=env)


def result(proc):
    out, _ = proc.communicate()
    return json.loads(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", nargs="*", default=["tbb", "omp", "workqueue"])
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    for layer in args.layers:
        solo = result(start(layer, args.seconds))
        a, b = start(layer, args.seconds), start(layer, args.seconds)
        ra, rb = result(a), result(b)
        worst = min(ra["steps_per_s"], rb["steps_per_s"]) / solo["steps_per_s"]
        print(f"{layer:9s} (ran as {solo['layer']}): solo {solo['steps_per_s']:.0f} steps/s; side by "
              f"side {ra['steps_per_s']:.0f} and {rb['steps_per_s']:.0f} steps/s: the slower keeps "
              f"{100 * worst:.0f} % of solo", flush=True)


if __name__ == "__main__":
    main()
