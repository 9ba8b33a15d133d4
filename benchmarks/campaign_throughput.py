"""Campaign throughput: the same small grid with 1 and 2 loky workers.

Prints runs/s for each, the speed-up, and the per-worker start-up cost (importing mudsph and
loading Numba's compiled cache in a fresh process), measured separately in a subprocess.

    NUMBA_NUM_THREADS=1 python benchmarks/campaign_throughput.py            # 4 tiny runs
    python benchmarks/campaign_throughput.py --runs 8 --dp 0.008 --end-time 0.5

Each run is a coarse Laigle–Coussot-like dam break (default dp = 0.01 m, 0.3 s simulated);
results go to a temporary directory that is removed afterwards.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

sys.path.insert(0, str(REPO / "tests"))         # the shared tiny case (tests/sph_cases.py)
from sph_cases import tiny_flume_toml  # noqa: E402


STARTUP = """
import json, time, sys
t0 = time.perf_counter()
import mudflow_cli.runner as runner
from mudflow_cli.config.case import load_case
t1 = time.perf_counter()
case = load_case(sys.argv[1])
runner.run_case(case, __import__("pathlib").Path(sys.argv[2]) / "a.nc", threads=1)
t2 = time.perf_counter()
runner.run_case(case, __import__("pathlib").Path(sys.argv[2]) / "b.nc", threads=1)
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_run_s": t2 - t1, "second_run_s": t3 - t2}))
"""


def write_campaign(root: Path, runs: int, dp: float, end_time: float) -> Path:
    (root / "base.toml").write_text(tiny_flume_toml(dp=dp, end_time=end_time, stop_after=end_time,
                                                     name="bench-lc"))
    # runs of equal cost (the gauge threshold does not change the flow), so that the speed-up
    # measures the parallel efficiency and not the load balance of unequal runs
    values = [round(0.004 + 0.0005 * i, 6) for i in range(runs)]
    (root / "bench.toml").write_text(
        '[campaign]\nname = "bench"\nbase = "base.toml"\n'
        f'[grid]\n"gauge_settings.threshold" = {values!r}\n')
    return root / "bench.toml"


def startup_cost(root: Path) -> dict:
    """Fresh interpreter: import time, first run (cache load + run), second run (run only)."""
    out = subprocess.run([sys.executable, "-c", STARTUP, str(root / "base.toml"), str(root)],
                         capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    return json.loads(out.stdout.strip().splitlines()[-1])


def sweep_time(campaign_path: Path, runs_dir: Path, workers: int) -> tuple[float, list[str]]:
    from mudflow_cli.campaign import pending_runs, run_many
    from mudflow_cli.config.campaign import load_campaign

    cfg = load_campaign(campaign_path)
    t0 = time.perf_counter()
    todo = pending_runs(cfg, runs_dir)
    statuses = [o.status for o in run_many(todo, runs_dir, workers=workers, backend="loky")]
    return time.perf_counter() - t0, statuses


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4, help="grid points (runs per sweep)")
    ap.add_argument("--dp", type=float, default=0.01, help="particle spacing, m")
    ap.add_argument("--end-time", type=float, default=0.3,
                    help="simulated time per run, s (runs go on that long after the last arrival)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mudsph-bench-") as tmp:
        root = Path(tmp)
        path = write_campaign(root, args.runs, args.dp, args.end_time)
        s = startup_cost(root)
        print(f"per-worker start-up: import {s['import_s']:.2f} s, first run {s['first_run_s']:.2f} s, "
              f"second run {s['second_run_s']:.2f} s -> compiled-cache load + first-call cost "
              f"~ {s['first_run_s'] - s['second_run_s']:.2f} s")
        rates = {}
        for workers in (1, 2):
            wall, statuses = sweep_time(path, root / f"runs-{workers}", workers)
            rates[workers] = len(statuses) / wall
            bad = sum(st != "ok" for st in statuses)
            print(f"workers={workers}: {len(statuses)} runs in {wall:.2f} s = {rates[workers]:.3f} runs/s"
                  + (f" ({bad} not ok)" if bad else ""))
        print(f"speed-up 2 vs 1 workers: {rates[2] / rates[1]:.2f}x "
              f"(cores: {os.cpu_count()}, start-up paid once per worker per sweep)")


if __name__ == "__main__":
    main()
