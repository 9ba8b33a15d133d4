"""Where a step's time goes in the flowing state: wall milliseconds per step of every engine
kernel (Sim 10, or any case), with the list rebuild rate, list entries per particle and the
viscous iterations per step.

    python benchmarks/kernel_profile.py                        # dp = 2.9 mm, t = 0.5-0.6 s
    python benchmarks/kernel_profile.py --dp 0.004 --set numerics.momentum=cleary

The flow is advanced to --start first (the mud flowing, the front past G1), then every kernel
the engine calls is timed over --start..--end on one thread (`--threads N`: on N). Each kernel
is wrapped by a Python timer, which adds about a microsecond per call: the shares are right, the
sum is a little above an unwrapped run's (benchmarks/engine_throughput.py gives that).
"""

from __future__ import annotations

import argparse
import collections
import time
from pathlib import Path

import numba

from engine_throughput import flowing_state      # benchmarks/ is on sys.path when run as a script
from mudflow_cli.config.case import load_case
from mudflow_cli.engine import boundary, clusters, integrate, rates
from mudflow_cli.engine import implicit_viscosity as iv
from mudflow_cli.engine.simd import LANES

ROOT = Path(__file__).resolve().parents[1]
KERNELS = {
    rates: ["density_strain_pass", "pair_viscosity_pass", "momentum_pass", "particle_terms"],
    boundary: ["wall_pressure_pass", "wall_contact"],
    integrate: ["predictor", "corrector", "max_displacement2", "outflow_and_check", "time_step",
                "advance_density", "implicit_rhs", "add_viscous"],
    clusters: ["build_cluster_lists", "reverse_entries", "build_layout", "columns_of", "gather"],
    iv: ["apply_pair_operator", "adami_wall_velocity", "stress_of", "stress_divergence",
         "gradient_inverse", "cg_solve", "xpby2", "combine", "mdot", "residual_op", "op_from",
         "precondition", "axpy2"],
}


def instrument(seconds: collections.Counter, calls: collections.Counter) -> None:
    """Replace every kernel of KERNELS by a timed wrapper (module attribute: what the engine calls)."""
    def timed(fn, name):
        def wrapper(*args):
            t0 = time.perf_counter()
            out = fn(*args)
            seconds[name] += time.perf_counter() - t0
            calls[name] += 1
            return out
        return wrapper
    for module, names in KERNELS.items():
        for name in names:
            setattr(module, name, timed(getattr(module, name), name))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "configs" / "laigle-coussot.toml"))
    ap.add_argument("--dp", type=float, default=0.0029)
    ap.add_argument("--start", type=float, default=0.5)
    ap.add_argument("--end", type=float, default=0.6)
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE case override")
    ap.add_argument("--threads", type=int, default=1,
                    help="Numba threads (default 1; 2 shows which kernels do not scale)")
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    case = load_case(args.case, [f"numerics.dp={args.dp}"] + args.set)
    engine, _ = flowing_state(case, args.start)
    seconds, calls = collections.Counter(), collections.Counter()
    instrument(seconds, calls)
    steps0, it0, rb0 = engine.steps, engine.viscous_iterations, engine.rebuilds
    live_steps = 0
    t0 = time.perf_counter()
    while engine.time < args.end:
        live_steps += engine.n_fluid_targets
        if not engine.step(engine.next_dt().dt):
            raise SystemExit(engine.status_reason)
    wall = time.perf_counter() - t0
    steps = engine.steps - steps0
    nft = engine.n_fluid_targets
    walls = engine.targets.size - nft
    print(f"{case.case.name}, dp = {args.dp} m, t = {args.start}-{args.end} s, {args.threads} "
          f"thread(s): {nft} fluid and "
          f"{walls} wall targets, {steps} steps, {1e3 * wall / steps:.2f} ms/step, "
          f"{live_steps / wall / 1e6:.3f} M fluid-particle-steps/s; list rebuilt every "
          f"{steps / max(1, engine.rebuilds - rb0):.1f} steps, "
          f"{engine.ff_cl.size / max(nft, 1):.1f} fluid + {engine.fw_cl.size / max(nft, 1):.1f} "
          f"wall clusters of {LANES} in the list of a fluid target, "
          f"{(engine.near.ff_end - engine.ff_start[:-1]).sum() / max(nft, 1):.1f} + "
          f"{(engine.near.fw_end - engine.fw_start[:-1]).sum() / max(nft, 1):.1f} with a lane "
          f"inside the support, {engine.wf_cl.size / max(walls, 1):.1f} per wall target, "
          f"{(engine.viscous_iterations - it0) / steps:.2f} viscous iterations per step")
    for name, s in seconds.most_common():
        print(f"  {name:26s} {1e3 * s / steps:7.3f} ms/step {100 * s / wall:5.1f} %   "
              f"{calls[name] / steps:.2f} calls/step")
    rest = wall - sum(seconds.values())
    print(f"  {'Python and the rest':26s} {1e3 * rest / steps:7.3f} ms/step {100 * rest / wall:5.1f} %")


if __name__ == "__main__":
    main()
