"""Convergence of the engine's validation cases at finer resolution (shared VALIDATION.md).

The CI tests (tests/test_engine_validation.py, tests/test_flume_cases.py) run these cases at a
coarse resolution; this script reruns them finer and prints one table row per measured error:

1. Newtonian plane Poiseuille start-up (Morris, Fox & Zhu 1997 parameters: L = 1 mm,
   nu = 1e-6 m^2/s, rho = 1000 kg/m^3, F = 2e-4 m/s^2, c = 40 u_peak, h = 1.5 dp, 12 dp periodic
   in x, 4 wall layers), 20 / 30 / 40 particles across, wall_velocity "extrapolated" (eq. 10 as
   printed) and "adami": relative L2 of u against the series at t = 0.0225, 0.045, 0.1125, 1 s.
2. Herschel-Bulkley plane Poiseuille with a plug (H = 0.01 m, rho = 1000, F = 0.2 m/s^2, K = 1,
   n = 0.8, tau_c = 1 Pa, B = 20 s, cap 20 Pa s, c = 0.05 m/s), started from the ideal profile,
   30 / 40 across, to t = 0.16 s: relative L2 against the exact regularised (capped) profile, and
   the signed relative error of the plug speed (mean u where |y - H| < y0 / 4; + = too fast).
3. Koshizuka & Oka (1996) dam break (configs/koshizuka-oka.toml) at dp = L/20 and L/40 with
   artificial viscosity alpha = 0.02 and 0.1 (eq. 8): max |Z_sim - Z| / Z over the measured
   points with T <= 3, the front being the furthest x where the gauge depth is > 0 (the row
   names the worst point).

    NUMBA_NUM_THREADS=1 python benchmarks/convergence.py            # full set (~1.5 min, 1 core)
    NUMBA_NUM_THREADS=1 python benchmarks/convergence.py --quick    # 20/30 across, L/20 only
    python benchmarks/convergence.py --cases poiseuille hb          # a subset

The particle set-ups and analytic solutions are imported from tests/sph_cases.py: the script puts
the repository's tests/ directory on sys.path (as tests/conftest.py does for pytest), so the
benchmark and the tests always build the same cases. Wall seconds are per run (set-up + time
loop), after a warm-up that loads Numba's compiled cache.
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
sys.path.insert(0, str(REPO / "tests"))          # for sph_cases (shared with the tests)

import numba  # noqa: E402
import numpy as np  # noqa: E402

from mudflow_cli.config.case import load_case  # noqa: E402
from mudflow_cli.engine import Engine, EngineOptions  # noqa: E402
from mudflow_cli.gauges import gauge_depths  # noqa: E402
from mudflow_cli.geometry import build_particles  # noqa: E402
from mudflow_cli.simulation import engine_options  # noqa: E402
from sph_cases import (channel, hb_ideal_profile, hb_regularised_profile,  # noqa: E402
                       newtonian_options, poiseuille_series)

# Morris et al. (1997) Poiseuille parameters (SI)
L_P, NU_P, RHO_P, F_P = 1e-3, 1e-6, 1000.0, 2e-4
U_PEAK = F_P * L_P ** 2 / (8 * NU_P)                     # 2.5e-5 m/s
P_TIMES = (0.0225, 0.045, 0.1125, 1.0)                    # s

# Herschel-Bulkley Poiseuille (as test_herschel_bulkley_poiseuille_with_plug)
HB = dict(H=0.01, rho=1000.0, F=0.2, K=1.0, n=0.8, tau_c=1.0)
HB_B, HB_CAP, HB_C, HB_END = 20.0, 20.0, 0.05, 0.16

# Koshizuka & Oka (1996), VALIDATION.md: Z = x_front / L against T = t sqrt(2 g / L), T <= 3
KO_T = (0.381, 0.769, 1.153, 1.537, 1.935, 2.323, 2.719)
KO_Z = (1.111, 1.252, 1.505, 1.892, 2.241, 2.615, 3.003)

WALLS = ("extrapolated", "adami")


def advance_to(engine: Engine, t_end: float) -> None:
    """Step the engine to exactly t_end [s] with its own time-step control."""
    while engine.time < t_end - 1e-12:
        dt = min(engine.next_dt().dt, t_end - engine.time)
        if not engine.step(dt):
            raise RuntimeError(engine.status_reason)


def rel_l2(u: np.ndarray, exact: np.ndarray) -> float:
    """sqrt(mean (u - exact)^2 / mean exact^2)."""
    return float(np.sqrt(np.mean((u - exact) ** 2) / np.mean(exact ** 2)))


def front_position(engine: Engine, flume, dp: float) -> float:
    """Furthest x [m] along the bed where the gauge depth (fluid fraction 0.5 contour) is > 0,
    scanned every dp/4 (the rule of tests/test_flume_cases.py)."""
    nf = engine.nf
    xs = np.arange(flume.back_x, flume.end_x, dp / 4)
    depth = gauge_depths(engine.x[:nf], engine.y[:nf], engine.mass[:nf] / engine.rho[:nf],
                         engine.live, xs, engine.o.h, dp)
    return float(xs[depth > 0].max())


# -- the three cases: each yields rows (case, resolution, wall rule, measure, error, seconds) ----

def poiseuille(n_across: int, wall: str):
    dp = L_P / n_across
    t0 = time.perf_counter()
    parts, L = channel(n_across, 12, dp, 4, RHO_P)
    opts = newtonian_options(dp, 1.5, RHO_P, NU_P, 40 * U_PEAK, F_P, 0.0, momentum="morris",
                             wall_velocity=wall, periodic_x=(0.0, 12 * dp))
    engine = Engine(parts, opts)
    for t in P_TIMES:
        advance_to(engine, t)
        y, u = engine.y[:engine.nf], engine.u[:engine.nf]
        err = rel_l2(u, poiseuille_series(y, t, L, NU_P, F_P))
        yield ("Poiseuille start-up", f"{n_across} across", wall, f"L2 u, t = {t:g} s", err,
               time.perf_counter() - t0)


def herschel_bulkley(n_across: int, wall: str):
    H, rho = HB["H"], HB["rho"]
    dp = 2 * H / n_across
    t0 = time.perf_counter()
    parts, L = channel(n_across, 12, dp, 4, rho)
    nf = parts.n_fluid
    y = parts.y[:nf]
    s = np.minimum(y, L - y)                               # distance from the nearer wall
    parts.u[:nf] = hb_ideal_profile(s, **HB)
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=rho, sound_speed=HB_C, gravity=(HB["F"], 0.0),
                         consistency=HB["K"], flow_index=HB["n"], yield_stress=HB["tau_c"],
                         regularization=HB_B, viscosity_cap=HB_CAP, momentum="morris",
                         wall_velocity=wall, periodic_x=(0.0, 12 * dp))
    engine = Engine(parts, opts)
    advance_to(engine, HB_END)
    seconds = time.perf_counter() - t0
    # the plug core |y - H| < y0 / 4 is chosen on the initial lattice: at 40 across a layer sits
    # exactly on its edge, and round-off drift in y must not move it in or out
    core = np.abs(y - H) < HB["tau_c"] / (rho * HB["F"]) / 4
    y = engine.y[:nf]                                      # (particles stay in their layer)
    s = np.minimum(y, L - y)
    u = engine.u[:nf]
    exact = hb_regularised_profile(s, **HB, B=HB_B, eta_cap=HB_CAP)
    plug = float(np.mean(u[core])) / float(exact.max()) - 1.0      # signed: + = too fast
    name = "HB Poiseuille (plug)"
    yield (name, f"{n_across} across", wall, f"L2 u, t = {HB_END:g} s", rel_l2(u, exact), seconds)
    yield (name, f"{n_across} across", wall, "plug speed (signed)", plug, seconds)


def dam_break(divisions: int, alpha: float):
    base = load_case(REPO / "configs" / "koshizuka-oka.toml")
    L = base.geometry.reservoir_length
    dp = {20: 0.0073, 40: 0.00365}.get(divisions, L / divisions)
    case = load_case(REPO / "configs" / "koshizuka-oka.toml",
                     {"numerics.dp": dp, "numerics.artificial_viscosity.alpha": alpha})
    g = case.geometry.gravity
    t0 = time.perf_counter()
    particles, flume = build_particles(case)
    engine = Engine(particles, engine_options(case, flume))
    worst, where = 0.0, ""
    for T, Z in zip(KO_T, KO_Z):
        advance_to(engine, T * math.sqrt(L / (2 * g)))
        z_sim = (front_position(engine, flume, dp) - flume.back_x) / L
        err = abs(z_sim - Z) / Z
        if err >= worst:
            worst, where = err, f"T = {T:g}: Z_sim = {z_sim:.3f} vs {Z:.3f}"
    measure = f"max rel. front error, T <= 3 (worst {where})"
    yield (f"KO dam break, alpha = {alpha:g}", f"dp = L/{divisions}",
           case.numerics.wall_velocity, measure, worst, time.perf_counter() - t0)


def plan(quick: bool, cases: list[str], poiseuille_across: list[int] | None = None):
    """(label, generator factory) for every run of the selected set."""
    runs = []
    if "poiseuille" in cases:
        across = poiseuille_across or ((20, 30) if quick else (20, 30, 40))
        runs += [(f"Poiseuille {n} across {w}", lambda n=n, w=w: poiseuille(n, w))
                 for n in across for w in WALLS]
    if "hb" in cases:
        runs += [(f"HB {n} across {w}", lambda n=n, w=w: herschel_bulkley(n, w))
                 for n in ((30,) if quick else (30, 40)) for w in ("adami", "extrapolated")]
    if "dambreak" in cases:
        runs += [(f"dam break L/{d} alpha {a:g}", lambda d=d, a=a: dam_break(d, a))
                 for d in ((20,) if quick else (20, 40)) for a in (0.02, 0.1)]
    return runs


def warm_up() -> None:
    """Load the compiled Numba kernels once, so the first row's seconds are not inflated."""
    for _ in poiseuille(20, "adami"):
        break


def fmt_row(row) -> str:
    case, res, wall, measure, err, secs = row
    sign = "+" if "signed" in measure else ""
    return f"| {case} | {res} | {wall} | {measure} | {100 * err:{sign}.2f} % | {secs:.1f} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="smaller set: Poiseuille 20/30 across, HB 30 across, dam break L/20")
    ap.add_argument("--cases", nargs="*", default=["poiseuille", "hb", "dambreak"],
                    choices=["poiseuille", "hb", "dambreak"])
    ap.add_argument("--poiseuille-across", nargs="*", type=int, metavar="N",
                    help="particles across the Newtonian channel (default 20 30 40)")
    ap.add_argument("--threads", type=int, default=1, help="Numba threads (default 1)")
    args = ap.parse_args()
    numba.set_num_threads(max(1, min(args.threads, numba.config.NUMBA_NUM_THREADS)))
    print(f"# mudsph convergence, {date.today().isoformat()}, {platform.node()}, "
          f"{os.cpu_count()} cores, {numba.get_num_threads()} Numba thread(s), "
          f"numba {numba.__version__}, python {platform.python_version()}", flush=True)
    warm_up()
    header = ("| case | resolution | wall rule | measure | error | wall s |\n"
              "|---|---|---|---|---|---|")
    print(header, flush=True)
    t_all = time.perf_counter()
    for label, run in plan(args.quick, args.cases, args.poiseuille_across):
        try:
            for row in run():
                print(fmt_row(row), flush=True)
        except RuntimeError as exc:                    # an unstable run is a result too
            print(f"| {label}: unstable | | | {exc} | | |", flush=True)
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s", flush=True)


if __name__ == "__main__":
    main()
