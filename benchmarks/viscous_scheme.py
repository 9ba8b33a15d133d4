"""Whole runs, explicit against implicit viscous step: wall time, steps, arrival times.

    python benchmarks/viscous_scheme.py                                  # Sim 10, dp = 6 mm
    python benchmarks/viscous_scheme.py --case configs/table2/sim05.toml --dp 0.006
    python benchmarks/viscous_scheme.py --dp 0.0029 --threads 2          # the paper's resolution

Each scheme runs the case to its stop rule in its own process (a cold Numba cache is compiled
first by a short warm-up run, so compile time is not counted). Prints one line per scheme and
the relative arrival-time difference at every gauge (numbers in benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
from mudflow_cli.config.case import load_case
from mudflow_cli.simulation import simulate
import mudflow_cli.simulation as sim
holder = {}
class Recording(sim.Engine):
    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        holder["e"] = self
sim.Engine = Recording
case = load_case(sys.argv[1], json.loads(sys.argv[2]))
simulate(load_case(sys.argv[1], json.loads(sys.argv[2]) + ["run.end_time=0.002"]),
         threads=int(sys.argv[3]))                                    # compile / load cache
t0 = time.perf_counter()
rec = simulate(case, threads=int(sys.argv[3]))
wall = time.perf_counter() - t0
e = holder["e"]
print(json.dumps({"status": rec.status, "reason": rec.status_reason, "steps": rec.steps,
                  "t": rec.simulated_time, "wall": wall, "fluid": rec.fluid_particles,
                  "arrival": [float(a) for a in rec.arrival_time], "gauges": rec.gauge_names,
                  "iterations": e.viscous_iterations, "iterations_max": e.viscous_iterations_max,
                  "timings": e.timings}))
"""


def run(case, sets, threads):
    out = subprocess.run([sys.executable, "-c", CHILD, case, json.dumps(sets), str(threads)],
                         capture_output=True, text=True, cwd=ROOT, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="configs/laigle-coussot.toml")
    ap.add_argument("--dp", type=float, default=0.006)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], help="extra case overrides")
    args = ap.parse_args()
    results = {}
    for scheme in ("explicit", "implicit"):
        sets = [f"numerics.dp={args.dp}", f"numerics.viscous_scheme={scheme}", *args.set]
        r = results[scheme] = run(args.case, sets, args.threads)
        rate = r["fluid"] * r["steps"] / r["wall"]
        print(f"{scheme:9s} {r['status']:8s} steps {r['steps']:7d}  t {r['t']:.3f} s  "
              f"wall {r['wall']:7.1f} s  {rate / 1e6:.2f} M fluid-particle-steps/s  "
              f"arrivals {', '.join(f'{a:.3f}' for a in r['arrival'])}  "
              f"iterations/step {r['iterations'] / max(r['steps'], 1):.2f} "
              f"(max {r['iterations_max']})  {r['reason']}")
    e, i = results["explicit"], results["implicit"]
    diffs = [(b - a) / a for a, b in zip(e["arrival"], i["arrival"])]
    print(f"speed-up {e['wall'] / i['wall']:.2f}x in wall time, {e['steps'] / i['steps']:.2f}x "
          f"in steps; arrival difference (implicit - explicit) / explicit: "
          + ", ".join(f"{g} {100 * d:+.2f} %" for g, d in zip(e["gauges"], diffs)))


if __name__ == "__main__":
    main()
