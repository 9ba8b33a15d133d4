"""Engine throughput on the Laigle–Coussot Sim 10 case (and the other momentum variants).

Reports fluid-particle-steps per second (live fluid particles x steps / wall seconds, compile
time excluded), the time step, the list rebuild rate, neighbours per particle and the split of
time by kernel, on 1 and 2 threads.

    python benchmarks/engine_throughput.py                 # dp = 2.9 mm, t = 0.5-1.0 s, all variants
    python benchmarks/engine_throughput.py --dp 0.004 --momentum morris --scheme explicit

The flow is first advanced to `--start` s (default 0.5: the mud is flowing, the front is past
G1), and that state is copied for every measurement, which then runs to `--end` s: the cost a
run pays in the flowing state, not that of the first steps at rest.
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numba

from mudflow_cli.config.case import load_case
from mudflow_cli.engine import Engine
from mudflow_cli.engine.simd import LANES
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options

ROOT = Path(__file__).resolve().parents[1]


def flowing_state(case, start):
    """The engine advanced to t = start [s]."""
    particles, flume = build_particles(case)
    engine = Engine(particles, engine_options(case, flume))
    while engine.time < start:
        if not engine.step(engine.next_dt().dt):
            raise SystemExit(engine.status_reason)
    return engine, flume


def measure(base, flume, threads, end):
    numba.set_num_threads(threads)
    engine = copy.deepcopy(base)
    for key in engine.timings:
        engine.timings[key] = 0.0
    rebuilds0, steps0, iterations0 = engine.rebuilds, engine.steps, engine.viscous_iterations
    live_steps = 0
    t0 = time.perf_counter()
    while engine.time < end:
        info = engine.next_dt()
        live_steps += engine.n_fluid_targets
        if not engine.step(info.dt):
            raise SystemExit(engine.status_reason)
    wall = time.perf_counter() - t0
    steps = engine.steps - steps0
    fluid_pairs = (engine.ff_cl.size + engine.fw_cl.size) * LANES
    return {"fluid": engine.n_fluid_targets, "walls": flume.n_wall, "wall_s": wall,
            "pps": live_steps / wall, "steps": steps, "dt": (end - base.time) / steps,
            "rebuild_every": steps / max(engine.rebuilds - rebuilds0, 1),
            "neighbours": fluid_pairs / max(engine.n_fluid_targets, 1),
            "iterations": (engine.viscous_iterations - iterations0) / steps,
            "split": {k: v / wall for k, v in engine.timings.items()}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "configs" / "laigle-coussot.toml"))
    ap.add_argument("--dp", type=float, default=0.0029)
    ap.add_argument("--start", type=float, default=0.5, help="s: start of the timed window")
    ap.add_argument("--end", type=float, default=1.0, help="s: end of the timed window")
    ap.add_argument("--scheme", default="implicit", choices=["implicit", "trbdf2", "explicit"])
    ap.add_argument("--momentum", nargs="*", default=["morris", "cleary", "stress"])
    ap.add_argument("--threads", nargs="*", type=int, default=[1, 2])
    ap.add_argument("--repeat", type=int, default=3,
                    help="measurements per setting; the best and the median are reported (this "
                         "VM's speed varies by up to 40 %% from one second to the next)")
    args = ap.parse_args()
    print(f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads available")
    for mom in args.momentum:
        case = load_case(args.case, {"numerics.dp": args.dp, "numerics.momentum": mom,
                                     "numerics.viscous_scheme": args.scheme})
        base, flume = flowing_state(case, args.start)
        best = {}
        runs = {th: [] for th in args.threads}
        for _ in range(args.repeat):                  # interleaved, so drifts hit all settings
            for th in args.threads:
                runs[th].append(measure(base, flume, th, args.end))
        for th in args.threads:
            rs = sorted(runs[th], key=lambda r: r["pps"])
            r = rs[-1]
            best[th] = r["pps"]
            median = rs[len(rs) // 2]["pps"]
            split = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["split"].items())
            print(f"{mom:7s} threads={th} fluid={r['fluid']} walls={r['walls']} "
                  f"dt={r['dt']:.3g} s  best {r['pps'] / 1e6:.3f}, median {median / 1e6:.3f} "
                  f"M fluid-particle-steps/s (best x{r['pps'] / best[args.threads[0]]:.2f})  "
                  f"list rebuilt every {r['rebuild_every']:.1f} steps, "
                  f"{r['neighbours']:.1f} list lanes per fluid particle, "
                  f"{r['iterations']:.2f} viscous iterations per step\n        split: {split}",
                  flush=True)


if __name__ == "__main__":
    main()
