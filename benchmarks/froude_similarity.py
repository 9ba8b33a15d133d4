"""Froude similarity over a whole run: Sim 10 and its natural-scale image (configs/natural-scale.toml).

Runs the Laigle & Coussot case (configs/laigle-coussot.toml) at a laboratory dp (default 6 mm)
to its stop rule, and the same case Froude-scaled by mudflow_cli/similarity.py to the paper's
natural mud (lambda = (900/19)/(2200/1410) = 30.36, density ratio 2200/1410), and prints how far
the scaled run is from the laboratory run with lengths x lambda and times x sqrt(lambda): the
arrival time at each gauge, the largest relative differences of the sampling instants and of the
time-step range, and how long the depth histories agree (the last laboratory time up to which
every gauge depth agrees to 1e-9, 1e-6, 1e-3 of the gate height) and their largest difference.

``--control`` adds a third run, the laboratory case with every length x (1 + 1e-12) (a
perturbation at round-off level): how far two runs that should be equal drift apart anyway,
which is the yardstick for the natural-scale differences. tests/test_froude_similarity.py
checks the same at 8 mm over 0.4 s; the numbers of a run are in docs/laigle-coussot.md.

    NUMBA_NUM_THREADS=1 python benchmarks/froude_similarity.py             # dp = 6 mm, ~2.5 min
    NUMBA_NUM_THREADS=1 python benchmarks/froude_similarity.py --control   # + control, ~4 min
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from datetime import date
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from mudflow_cli.config.case import load_case  # noqa: E402
from mudflow_cli.similarity import froude_scale  # noqa: E402
from mudflow_cli.simulation import simulate  # noqa: E402

R = 2200.0 / 1410.0              # natural / laboratory density (the paper)
LAM = (900.0 / 19.0) / R         # length ratio: tau_c 19 -> 900 Pa


def _rel(a, b) -> float:
    """max |a - b| / |b| over entries with b != 0; inf when the NaN patterns differ."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
        return math.inf
    ok = ~np.isnan(b) & (b != 0)
    return float(np.max(np.abs(a[ok] - b[ok]) / np.abs(b[ok]), initial=0.0))


def _run(case):
    t0 = time.perf_counter()
    rec = simulate(case, threads=1)
    print(f"{case.case.name}: {rec.status} {rec.status_reason}; {rec.fluid_particles} fluid "
          f"particles, {rec.steps} steps to t = {rec.simulated_time:.6g} s "
          f"({time.perf_counter() - t0:.1f} s wall)", flush=True)
    return rec


def compare(label: str, a, b, lam: float, gate_height: float) -> None:
    """Print how far run ``b`` (scaled by lam) is from run ``a`` (laboratory)."""
    s = math.sqrt(lam)
    print(f"{label}:")
    for name, ta, tb in zip(a.gauge_names, a.arrival_time, b.arrival_time / s):
        print(f"  arrival {name}: laboratory {ta:.6f} s, scaled / sqrt(lambda) {tb:.6f} s, "
              f"relative difference {abs(tb - ta) / ta:.2e}")
    n = min(len(a.times), len(b.times))
    diff = np.max(np.abs(b.depths[:n] / lam - a.depths[:n]), axis=1) / gate_height
    t = a.times[:n]
    for tol in (1e-9, 1e-6, 1e-3):
        bad = np.flatnonzero(diff > tol)
        until = f"t = {t[bad[0] - 1]:.3f} s" if bad.size else f"the end (t = {t[-1]:.3f} s)"
        print(f"  depths agree to {tol:.0e} H until {until}")
    print(f"  largest depth difference {diff.max(initial=0.0):.2e} H; sampling instants "
          f"{_rel(b.times[:n] / s, t):.2e}, dt range "
          f"{_rel(np.array([b.dt_min, b.dt_max]) / s, np.array([a.dt_min, a.dt_max])):.2e} "
          f"(max relative differences); steps {a.steps} / {b.steps}; end "
          f"{a.simulated_time:.4f} s / {b.simulated_time / s:.4f} s ({a.status} / {b.status})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dp", type=float, default=0.006, help="laboratory particle spacing, m")
    ap.add_argument("--case", type=Path, default=REPO / "configs" / "laigle-coussot.toml")
    ap.add_argument("--control", action="store_true",
                    help="also run the laboratory case with lengths x (1 + 1e-12)")
    args = ap.parse_args(argv)

    lab = load_case(args.case, {"numerics.dp": args.dp, "run.threads": 1})
    nat = froude_scale(lab, LAM, R, name=lab.case.name + "-natural")
    print(f"# {date.today()} {platform.node()} python {platform.python_version()}; "
          f"lambda = {LAM:.10g}, sqrt(lambda) = {math.sqrt(LAM):.10g}, density ratio = {R:.10g}")
    print(f"# laboratory dp = {args.dp:g} m, natural dp = {nat.numerics.dp:.6g} m; "
          f"K = {nat.material.consistency:.10g} Pa s^n, B = {nat.material.regularization:.6g} s")
    a = _run(lab)
    H = lab.geometry.gate_height
    compare("natural scale vs laboratory", a, _run(nat), LAM, H)
    if args.control:
        eps = 1.0 + 1e-12
        ctl = froude_scale(lab, eps, 1.0, name=lab.case.name + "-control")
        compare("control (lengths x (1 + 1e-12)) vs laboratory", a, _run(ctl), eps, H)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
