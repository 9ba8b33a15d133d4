"""The bed's support of a column at rest (eq. W4): the net bed-normal acceleration of the bed row
and of the row above it in the flume's reservoir, before anything moves (the force evaluation of
Engine.__init__ on the initial hydrostatic state), at each dp.

    python benchmarks/wall_support.py                          # Sim 10, dp = 6, 2.9, 2 mm
    python benchmarks/wall_support.py --dp 0.004 --case configs/table2/sim05.toml

The rows are the fluid particles with y < dp and dp <= y < 2 dp in --x-range (default the 8 cm
behind the gate, where the reservoir is deepest). A wall that holds the column as the fluid does
gives the bed row the acceleration of the row above (both the lattice's own ~1-4 % of g); before
0.8.0 the bed row lacked a support that grew as M^2 H / dp (docs/equations.md, eq. W4).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from mudflow_cli.config.case import load_case  # noqa: E402
from mudflow_cli.engine import Engine  # noqa: E402
from mudflow_cli.geometry import build_particles  # noqa: E402
from mudflow_cli.simulation import engine_options  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "configs" / "laigle-coussot.toml"))
    ap.add_argument("--dp", type=float, nargs="*", default=[0.006, 0.0029, 0.002])
    ap.add_argument("--x-range", type=float, nargs=2, default=[-0.1, -0.02], metavar=("X0", "X1"))
    args = ap.parse_args()
    x0, x1 = args.x_range
    print(f"# {args.case}, x in [{x0:g}, {x1:g}] m: net bed-normal acceleration / g at t = 0")
    print("| dp (mm) | bed row | row above | bed row - row above | particles |")
    print("|---|---|---|---|---|")
    for dp in args.dp:
        case = load_case(args.case, [f"numerics.dp={dp}"])
        particles, flume = build_particles(case)
        engine = Engine(particles, engine_options(case, flume))
        x, y, ay = (engine.input_order(a) for a in (engine.x, engine.y, engine.ay))
        g = case.geometry.gravity
        inside = (x > x0) & (x < x1)
        bed = inside & (y < dp)
        above = inside & (y >= dp) & (y < 2 * dp)
        a0, a1 = ay[bed].mean() / g, ay[above].mean() / g
        print(f"| {dp * 1e3:g} | {a0:+.3f} | {a1:+.3f} | {a0 - a1:+.3f} | {bed.sum()} |",
              flush=True)


if __name__ == "__main__":
    main()
