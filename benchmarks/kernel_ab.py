"""One engine kernel against a variant of it, in one process: the kernel's module is compiled a
second time from another source (another tree's file, or this one edited), and the two are
called alternately (A B, B A, ...) on the same captured arguments, so that the VM's swings of
speed (up to 2x within minutes here) fall on both alike.

    python benchmarks/kernel_ab.py pair_viscosity_pass                       # A/A: about 1.00
    python benchmarks/kernel_ab.py pair_viscosity_pass --source OLD/mudflow_cli/engine/rates.py
    python benchmarks/kernel_ab.py density_strain_pass --module rates --edit edit.py

--edit runs a Python file with `src` (the module's source) in scope, to change it. The variant
imports everything else from this tree's package, so it must fit this tree's other modules.
The arguments are those of the kernel's first call once Sim 10 flows (--start, default 0.5 s;
dp = 2.9 mm): the same data over and over, in cache. `--in-steps N` alternates A and B inside
N real steps instead (each step's own data, as a run sees it; A and B must then give the same
bits). Prints each median [ms] and the median of the per-round ratios B / A with its 10th and
90th percentiles. A/A of density_strain_pass and momentum_pass gave 0.999 and 1.004, of
pair_viscosity_pass 1.011, and 1.010 inside steps (benchmarks/README.md, "Aligned slots and the
chord arithmetic at twice the width").
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import pickle
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from engine_throughput import flowing_state      # benchmarks/ is on sys.path when run as a script
from mudflow_cli.config.case import load_case

ROOT = Path(__file__).resolve().parents[1]


def variant_module(module, source: str):
    """`module` compiled again from `source`, as a module of the same package (its own cache)."""
    name = module.__name__ + "_variant"
    path = Path(tempfile.mkdtemp(prefix="kernel_ab_")) / (name.rsplit(".", 1)[1] + ".py")
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def step_with(engine, module, name: str, stand_in, steps: int):
    """`steps` steps of the engine with module.name replaced by stand_in (restored after)."""
    kernel = getattr(module, name)
    setattr(module, name, stand_in)
    try:
        for _ in range(steps):
            if not engine.step(engine.next_dt().dt):
                raise SystemExit(engine.status_reason)
    finally:
        setattr(module, name, kernel)


def captured_arguments(engine, module, name: str, steps: int = 6):
    """The arguments of the engine's first call of module.name (a deep copy), over a few steps."""
    kernel = getattr(module, name)
    seen = []

    def spy(*args):
        if not seen:
            seen.append(pickle.loads(pickle.dumps(args)))
        return kernel(*args)
    step_with(engine, module, name, spy, steps)
    if not seen:
        raise SystemExit(f"{name} was not called in {steps} steps")
    return seen[0]


def alternate(a, b, args, rounds: int):
    """Median times [ms] of a and b, and the per-round ratios b / a."""
    a(*args)
    b(*args)
    ta, tb = np.empty(rounds), np.empty(rounds)
    for r in range(rounds):
        order = ((a, ta), (b, tb)) if r % 2 == 0 else ((b, tb), (a, ta))
        for fn, out in order:
            t0 = time.perf_counter()
            fn(*args)
            out[r] = time.perf_counter() - t0
    return 1e3 * np.median(ta), 1e3 * np.median(tb), tb / ta


def alternate_in_steps(engine, module, name: str, b, steps: int):
    """The engine's calls of module.name alternate between its own kernel (A) and b from one
    step to the next, each call timed: median times [ms] of A and b, and the ratios of each
    pair of calls. The state runs on as one run: A and b must give the same bits."""
    a = getattr(module, name)
    times = ([], [])

    def both(*args):
        which = (len(times[0]) + len(times[1])) % 2
        t0 = time.perf_counter()
        (a if which == 0 else b)(*args)
        times[which].append(time.perf_counter() - t0)
    step_with(engine, module, name, both, steps)
    ta, tb = np.array(times[0]), np.array(times[1])
    n = min(ta.size, tb.size)
    return 1e3 * np.median(ta), 1e3 * np.median(tb), tb[:n] / ta[:n]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kernel", help="the kernel's name, e.g. pair_viscosity_pass")
    ap.add_argument("--module", default="rates", help="its engine module (default rates)")
    ap.add_argument("--source", help="the variant's source file (default: this tree's)")
    ap.add_argument("--edit", help="a Python file that edits `src`, the variant's source")
    ap.add_argument("--case", default=str(ROOT / "configs" / "laigle-coussot.toml"))
    ap.add_argument("--dp", type=float, default=0.0029)
    ap.add_argument("--start", type=float, default=0.5)
    ap.add_argument("--rounds", type=int, default=400)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--in-steps", type=int, default=0, metavar="N",
                    help="alternate inside N real steps instead (A and B must give the same bits)")
    args = ap.parse_args()
    module = importlib.import_module(f"mudflow_cli.engine.{args.module}")
    src = Path(args.source or module.__file__).read_text()
    if args.edit:
        scope = {"src": src}
        exec(Path(args.edit).read_text(), scope)
        src = scope["src"]
    variant = variant_module(module, src)
    numba.set_num_threads(args.threads)
    engine, _ = flowing_state(load_case(args.case, [f"numerics.dp={args.dp}"]), args.start)
    if args.in_steps:
        ma, mb, ratio = alternate_in_steps(engine, module, args.kernel,
                                           getattr(variant, args.kernel), args.in_steps)
        how = f"alternating inside {args.in_steps} steps"
    else:
        captured = captured_arguments(engine, module, args.kernel)
        ma, mb, ratio = alternate(getattr(module, args.kernel), getattr(variant, args.kernel),
                                  captured, args.rounds)
        how = f"{args.rounds} rounds on captured arguments"
    print(f"{args.kernel}, {args.threads} thread(s), {how}: A {ma:.3f} ms, "
          f"B {mb:.3f} ms; B / A per round: median {np.median(ratio):.3f} "
          f"(10th-90th percentile {np.percentile(ratio, 10):.3f}-{np.percentile(ratio, 90):.3f})")


if __name__ == "__main__":
    main()
