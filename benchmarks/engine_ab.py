"""Engine speed of two code versions in one process, their step blocks alternating.

    python benchmarks/engine_ab.py 7ad849b                 # that commit against the working tree
    python benchmarks/engine_ab.py 7ad849b --threads 2 --blocks 40 --steps 25

This VM's speed moves by up to +-25 % within minutes (benchmarks/README.md), so two runs made
one after the other compare the VM as much as the code. Here the other version is exported
with `git archive` into a temporary directory and imported as the package `mudflow_cli_ab`
(every `mudflow_cli` name in it rewritten), so both engines live in one process with their own
kernels (and their own keyed Numba cache). Each is advanced from rest to --start on its own
(their states then differ by round-off only, which the chaotic flow amplifies, not the work);
then blocks of --steps steps alternate, A B B A A B ..., so a drift of the VM hits both alike.
Reported: each version's fluid-particle-steps per second (median over its blocks), the ratio
of the paired blocks (median) and a bootstrap 90 % interval of it.
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OTHER = "mudflow_cli_ab"


def export(revision: str, into: Path) -> None:
    """`git archive` of mudflow_cli/ at `revision` into `into`/mudflow_cli_ab, renamed inside."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "mudflow_cli"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    package = into / OTHER
    (into / "mudflow_cli").rename(package)
    for path in package.rglob("*.py"):
        text = path.read_text()
        path.write_text(re.sub(r"\bmudflow_cli\b", OTHER, text))


def engine_of(package: str, case_path: str, overrides: dict, start: float):
    """An engine of `package` (mudflow_cli or the exported one) advanced from rest to `start`."""
    case_mod = importlib.import_module(f"{package}.config.case")
    geometry = importlib.import_module(f"{package}.geometry")
    simulation = importlib.import_module(f"{package}.simulation")
    engine_mod = importlib.import_module(f"{package}.engine")
    case = case_mod.load_case(case_path, overrides)
    particles, flume = geometry.build_particles(case)
    engine = engine_mod.Engine(particles, simulation.engine_options(case, flume))
    while engine.time < start:
        if not engine.step(engine.next_dt().dt):
            raise SystemExit(f"{package}: {engine.status_reason}")
    return engine


def block(engine, steps: int) -> tuple[float, int]:
    """(wall seconds, fluid-particle-steps) of `steps` steps."""
    live = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        live += engine.n_fluid_targets
        if not engine.step(engine.next_dt().dt):
            raise SystemExit(engine.status_reason)
    return time.perf_counter() - t0, live


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("revision", help="the other version: a commit, tag or branch of this repo")
    ap.add_argument("--case", default=str(ROOT / "configs" / "laigle-coussot.toml"))
    ap.add_argument("--dp", type=float, default=0.0029)
    ap.add_argument("--momentum", default="morris")
    ap.add_argument("--start", type=float, default=0.5, help="s: where the timing starts")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--blocks", type=int, default=30, help="blocks per version")
    ap.add_argument("--steps", type=int, default=25, help="steps per block")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        export(args.revision, Path(tmp))
        sys.path.insert(0, tmp)
        sys.path.insert(0, str(ROOT))
        import numba
        overrides = {"numerics.dp": args.dp, "numerics.momentum": args.momentum}
        numba.set_num_threads(args.threads)
        engines = {"tree": engine_of("mudflow_cli", args.case, overrides, args.start),
                   args.revision: engine_of(OTHER, args.case, overrides, args.start)}
        names = list(engines)
        for name in names:                             # compile and warm up
            block(engines[name], 5)
        times = {name: [] for name in names}
        rates = {name: [] for name in names}
        for b in range(args.blocks):                   # A B, B A, A B, ...
            for name in (names if b % 2 == 0 else names[::-1]):
                seconds, live = block(engines[name], args.steps)
                times[name].append(seconds)
                rates[name].append(live / seconds)
        t_tree, t_other = (np.array(times[n]) for n in names)
        ratio = t_other / t_tree                       # > 1: the tree is faster
        rng = np.random.default_rng(0)
        boot = np.median(rng.choice(ratio, (2000, ratio.size)), axis=1)
        lo, hi = np.percentile(boot, [5, 95])
        print(f"Sim case {Path(args.case).name}, dp = {args.dp} m, {args.momentum}, "
              f"{args.threads} thread(s), from t = {args.start} s: {len(t_tree)} blocks of "
              f"{args.steps} steps each")
        for name in names:
            e = engines[name]
            print(f"  {name:12s} {np.median(rates[name]) / 1e6:.3f} M fluid-particle-steps/s "
                  f"(median block; {e.n_fluid_targets} fluid, t = {e.time:.3f} s at the end)")
        print(f"  time({args.revision}) / time(tree): median {np.median(ratio):.3f}, "
              f"90 % interval {lo:.3f} - {hi:.3f}")


if __name__ == "__main__":
    main()
