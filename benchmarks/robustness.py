"""Robustness campaign: a space-filling design over the mud and the flume, every Table 2
momentum / wall / density-diffusion combination, each run checked for the properties a run
must have (issue: every run of the paper's campaigns completes).

    python benchmarks/robustness.py                     # 40 cases at dp = 6 mm, 2 workers
    python benchmarks/robustness.py --dp 0.004 --cases 40
    python benchmarks/robustness.py --cases 8 --end-time 0.6 --dp 0.008   # a quick look

Design (scipy.stats.qmc Sobol', scrambled, seed 7): tau_c in [5, 40] Pa, K in [1, 8] Pa s^n,
n in [0.25, 1], slope in [0.05, 0.4], gate height in [0.06, 0.2] m; case i takes the Table 2
variant i mod 12 (its momentum, walls, diffusion, Mach, artificial viscosity, viscous scheme;
not its dp). Checked on every run: status ok, which means no live particle more than dp/2 below
the bed or behind a wall and no density outside the band at any step (the engine stops a run as
unstable otherwise), no blow-up and no failed viscous solve. Fluid mass is carried by
particles of fixed mass, so it is conserved exactly; the only sink, removal at the open end, is
counted (removed). Runs the dearest cases first (by Mach number, as `mudsph sweep` does) and
prints one line per case as it finishes, then a summary.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RANGES = {"material.yield_stress": (5.0, 40.0), "material.consistency": (1.0, 8.0),
          "material.flow_index": (0.25, 1.0), "geometry.slope": (0.05, 0.4),
          "geometry.gate_height": (0.06, 0.2)}


def design(cases: int, seed: int = 7) -> list[dict]:
    """Sobol' points over RANGES, each with the overrides of Table 2 variant i mod 12."""
    from scipy.stats import qmc
    sampler = qmc.Sobol(d=len(RANGES), scramble=True, seed=seed)
    unit = sampler.random_base2(max(int(np.ceil(np.log2(cases))), 0))[:cases]   # balanced 2^m
    lo = np.array([r[0] for r in RANGES.values()])
    hi = np.array([r[1] for r in RANGES.values()])
    points = qmc.scale(unit, lo, hi)
    variants = tomllib.loads((ROOT / "campaigns" / "table2.toml").read_text())["variant"]
    out = []
    for i, p in enumerate(points):
        var = variants[i % len(variants)]
        over = {k: v for k, v in var.items() if k not in ("name", "numerics.dp")}
        over.update({k: float(v) for k, v in zip(RANGES, p)})
        over["case.name"] = f"robust-{i:02d}-{var['name']}"
        out.append(over)
    return out


def run_case(base: Path, overrides: dict, dp: float, end_time: float) -> dict:
    """One case through simulate(); returns its status and the checked properties."""
    sys.path.insert(0, str(ROOT))
    from mudflow_cli.config.case import load_case
    from mudflow_cli.simulation import simulate
    over = dict(overrides, **{"numerics.dp": dp, "run.end_time": end_time, "run.threads": 1,
                              "run.stop_after_last_arrival": 0.2})
    case = load_case(base, over)
    t0 = time.perf_counter()
    rec = simulate(case, threads=1)
    return {"overrides": overrides, "name": case.case.name, "status": rec.status,
            "reason": rec.status_reason,
            "steps": rec.steps, "t": rec.simulated_time, "wall": time.perf_counter() - t0,
            "fluid": rec.fluid_particles, "removed": rec.outflow_particles,
            "scheme": case.numerics.viscous_scheme, "contacts": rec.wall_contacts,
            "arrived": int(np.isfinite(rec.arrival_time).sum())}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--dp", type=float, default=0.006)
    ap.add_argument("--end-time", type=float, default=3.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--first", type=int, default=0, help="skip the design's cases before this one")
    args = ap.parse_args()
    from joblib import Parallel, delayed
    sys.path.insert(0, str(ROOT))
    from mudflow_cli.eta import run_weight
    base = ROOT / "configs" / "laigle-coussot.toml"
    cases = design(args.cases)[args.first:]
    t0 = time.perf_counter()
    # dearest first (the variant's Mach number; as `mudsph sweep` orders a campaign), printed as
    # each finishes
    order = sorted(cases, key=lambda c: -run_weight(args.dp, c.get("numerics.mach", 0.2)))
    results = Parallel(n_jobs=args.workers, return_as="generator_unordered")(
        delayed(run_case)(base, c, args.dp, args.end_time) for c in order)
    bad = 0
    for r in results:
        c = r["overrides"]
        ok = r["status"] == "ok"
        bad += not ok
        print(f"{r['name']:22s} {r['status']:8s} tau_c {c['material.yield_stress']:5.1f} "
              f"K {c['material.consistency']:4.2f} n {c['material.flow_index']:4.2f} "
              f"slope {c['geometry.slope']:4.2f} H {c['geometry.gate_height']:5.3f}  "
              f"{r['scheme']:8s} steps {r['steps']:6d} t {r['t']:5.2f} s wall {r['wall']:5.0f} s "
              f"gauges reached {r['arrived']} contacts {r['contacts']}  {r['reason']}", flush=True)
    print(f"{len(cases) - bad} of {len(cases)} ok (cases {args.first}-{args.first + len(cases) - 1}) at dp = {args.dp:g} m, "
          f"{time.perf_counter() - t0:.0f} s on {args.workers} workers")


if __name__ == "__main__":
    main()
