"""Engine throughput on the Laigle–Coussot Sim 10 case (and the other momentum variants).

Reports fluid-particle-steps per second (fluid particles x steps / wall seconds, compile time
excluded), the time step and the split of time by kernel, on 1 and 2 threads.

    python benchmarks/engine_throughput.py                 # dp = 2.9 mm, 300 steps, all variants
    python benchmarks/engine_throughput.py --dp 0.004 --steps 200 --momentum morris

The flow is first advanced `--warmup` steps (so the front has started moving and the viscosity
field is realistic), then timed.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba

from mudflow_cli.config.case import load_case
from mudflow_cli.engine import Engine
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options

ROOT = Path(__file__).resolve().parents[1]


def measure(case, threads, steps, warmup):
    numba.set_num_threads(threads)
    particles, flume = build_particles(case)
    engine = Engine(particles, engine_options(case, flume))
    for _ in range(warmup):
        engine.step(engine.next_dt().dt)
    for key in engine.timings:
        engine.timings[key] = 0.0
    rebuilds0 = engine.rebuilds
    dts = []
    t0 = time.perf_counter()
    for _ in range(steps):
        info = engine.next_dt()
        dts.append(info.dt)
        if not engine.step(info.dt):
            raise SystemExit(engine.status_reason)
    wall = time.perf_counter() - t0
    live = int(engine.live.sum())
    return {"fluid": live, "walls": flume.n_wall, "wall_s": wall, "pps": live * steps / wall,
            "dt": sum(dts) / len(dts), "rebuild_every": steps / max(engine.rebuilds - rebuilds0, 1),
            "split": {k: v / wall for k, v in engine.timings.items()}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "configs" / "laigle-coussot.toml"))
    ap.add_argument("--dp", type=float, default=0.0029)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--momentum", nargs="*", default=["morris", "cleary", "stress"])
    ap.add_argument("--threads", nargs="*", type=int, default=[1, 2])
    ap.add_argument("--repeat", type=int, default=3,
                    help="measurements per setting; the best and the median are reported (this "
                         "VM's speed varies by up to 40 %% from one second to the next)")
    args = ap.parse_args()
    print(f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads available")
    for mom in args.momentum:
        case = load_case(args.case, {"numerics.dp": args.dp, "numerics.momentum": mom})
        best = {}
        runs = {th: [] for th in args.threads}
        for _ in range(args.repeat):                  # interleaved, so drifts hit all settings
            for th in args.threads:
                runs[th].append(measure(case, th, args.steps, args.warmup))
        for th in args.threads:
            rs = sorted(runs[th], key=lambda r: r["pps"])
            r = rs[-1]
            best[th] = r["pps"]
            median = rs[len(rs) // 2]["pps"]
            split = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["split"].items())
            print(f"{mom:7s} threads={th} fluid={r['fluid']} walls={r['walls']} "
                  f"dt={r['dt']:.3g} s  best {r['pps'] / 1e6:.3f}, median {median / 1e6:.3f} "
                  f"M fluid-particle-steps/s (best x{r['pps'] / best[args.threads[0]]:.2f})  "
                  f"list rebuilt every {r['rebuild_every']:.0f} steps\n        split: {split}",
                  flush=True)


if __name__ == "__main__":
    main()
