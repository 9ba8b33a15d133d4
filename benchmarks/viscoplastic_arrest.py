"""Viscoplastic arrest against closed forms, finer than tests/test_viscoplastic_arrest.py.

The cases of the test module (shared/reference/VALIDATION.md, "Viscoplastic arrest"), with the
same Bingham mud (rho = 1000 kg/m^3, tau_c = 10 Pa, n = 1, l = tau_c / (rho g) = 1.019 mm), eq. 6,
the default eq. 10 walls, eq. 3 without density diffusion (see the test module), h = 1.5 dp,
M = 0.1 on the initial depth, B = 1000 s unless stated. One Markdown table row per measure:

1. creep   -- a layer h = h_stop / 2 on the 21 % incline (periodic), B = 10, 100, 1000 s:
              surface speed against the exact regularised film, L2, and B u_s / h_stop against
              the closed form r + (1 - r) ln(1 - r) = 0.153. "rusanov": the same layer with eq. 9
              on (the engine's default) at B = 1000 s: creep and bed pressure drift.
2. film    -- h = 2 h_stop (K = 1 Pa s), released from rest, 0.15 s: L2 and plug speed (signed)
              against the exact regularised film.
3. threshold -- layers h_stop + k dp (k = 1 ... 4), from rest: surface speed / exact.
4. heap    -- the arrested profile h = sqrt(s 2 l d) placed at rest on a horizontal bed, s = 1,
              1.3, 1.6, 2: largest displacement in 0.3 s and max speed / (h_w / B).
5. slump   -- a 34 l x 28 l box released against the back wall on a horizontal bed (K = 0.1,
              0.3, 1 Pa s): runout against the long-wave x_f and the plastic-bound runout, the
              profile against sqrt(2 l d) (d from the simulated tip; over x >= 2h from the wall,
              d >= 2 dp) as max and rms in dp and in l, and the excess over the plastic bound.
6. coussot -- Coussot's front placed at rest on the slope: displacement, speed / (h / B).
7. tongue  -- a 12 l x 15 l box released on the 21 % slope (K = 0.3 Pa s): runout against
              Coussot's and the bound's, the profile near the tip (d <= d_s) against Coussot.

    NUMBA_NUM_THREADS=1 python benchmarks/viscoplastic_arrest.py            # full set
    NUMBA_NUM_THREADS=1 python benchmarks/viscoplastic_arrest.py --quick    # the CI resolutions
    python benchmarks/viscoplastic_arrest.py --cases slump tongue

Set-ups, closed forms and bounds come from tests/sph_cases.py (the script puts tests/ on
sys.path, as tests/conftest.py does for pytest), so tests and benchmark build the same cases.
"wall s" is the wall-clock time of the run that produced the row (set-up and time loop).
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

from mudflow_cli.engine import Engine, EngineOptions  # noqa: E402
from sph_cases import (box_against_back_wall, coussot_depth, coussot_plastic_bound,  # noqa: E402
                       coussot_plastic_bound_runout, coussot_runout, deposit_depth,
                       film_regularised_profile, heap_against_back_wall, incline_layer,
                       papanastasiou_creep_surface_speed, slump_plastic_bound,
                       slump_plastic_bound_runout, slump_profile, slump_runout)

RHO, G, TAU = 1000.0, 9.81, 10.0
ELL = TAU / (RHO * G)
THETA = math.atan(0.21)
S = RHO * G * math.sin(THETA)
H_STOP = TAU / S
D_S = TAU * math.cos(THETA) / (RHO * G * math.sin(THETA) ** 2)
MACH = 0.1
K_FILM = 1.0


def options(dp, c, theta, K, B, **kw):
    return EngineOptions(dp=dp, h=1.5 * dp, rho0=RHO, sound_speed=c,
                         gravity=(G * math.sin(theta), -G * math.cos(theta)), consistency=K,
                         flow_index=1.0, yield_stress=TAU, regularization=B,
                         viscosity_cap=B * TAU, momentum="morris",
                         **{"wall_velocity": "extrapolated", "rusanov_coefficient": 0.0, **kw})


def advance_to(engine: Engine, t_end: float) -> None:
    while engine.time < t_end - 1e-12:
        dt = min(engine.next_dt().dt, t_end - engine.time)
        if not engine.step(dt):
            raise RuntimeError(engine.status_reason)


def rel_l2(u, exact) -> float:
    return float(np.sqrt(np.mean((u - exact) ** 2) / np.mean(exact ** 2)))


def pct(x: float, signed: bool = True) -> str:
    return f"{100 * x:+.2f} %" if signed else f"{100 * x:.2f} %"


# -- incline ------------------------------------------------------------------------------------

def layer(n_layers, dp, B, t_end, wall="extrapolated", rusanov=0.0, engine_out=None):
    c = math.sqrt(G * math.cos(THETA) * n_layers * dp) / MACH
    parts, h = incline_layer(n_layers, 12, dp, 4, RHO, c, G * math.cos(THETA))
    engine = Engine(parts, options(dp, c, THETA, K_FILM, B, periodic_x=(0.0, 12 * dp),
                                   wall_velocity=wall, rusanov_coefficient=rusanov))
    advance_to(engine, t_end)
    if engine_out is not None:
        engine_out.append(engine)
    y, u = engine.input_order(engine.y), engine.input_order(engine.u)
    exact = film_regularised_profile(y, h, RHO, G * math.sin(THETA), K_FILM, 1.0, TAU, B, B * TAU)
    top = parts.y[:parts.n_fluid] > h - dp
    return h, y, u, exact, top


def creep(rows: int):
    dp = 0.5 * H_STOP / rows
    for B in (10.0, 100.0, 1000.0):
        t0 = time.perf_counter()
        h, y, u, exact, top = layer(rows, dp, B, 0.05)
        secs = time.perf_counter() - t0
        us, ue = float(np.mean(u[top])), float(np.mean(exact[top]))
        res = f"{rows} rows"
        yield ("creep h = h_stop/2", res, f"B = {B:g} s", "surface speed vs exact",
               pct(us / ue - 1), secs)
        yield ("creep h = h_stop/2", res, f"B = {B:g} s", "L2 u vs exact",
               pct(rel_l2(u, exact), False), secs)
        closed = papanastasiou_creep_surface_speed(h, H_STOP, B) * B / H_STOP
        yield ("creep h = h_stop/2", res, f"B = {B:g} s",
               f"B u_s / h_stop (closed form {closed:.4f})", f"{us * B / H_STOP:.4f}", secs)


def rusanov(rows: int):
    """The creep layer with eq. 9 on (the engine's default): the bed is a density source."""
    dp = 0.5 * H_STOP / rows
    for t_end in (0.1, 0.3, 0.6):
        t0 = time.perf_counter()
        out = []
        h, y, u, exact, top = layer(rows, dp, 1000.0, t_end, rusanov=1.0, engine_out=out)
        secs = time.perf_counter() - t0
        e = out[0]
        p = e.input_order(e.pressure())
        bottom = y < dp
        hydro = RHO * G * math.cos(THETA) * (h - y)
        res, par = f"{rows} rows", f"B = 1000 s, eq. 9 on, t = {t_end:g} s"
        yield ("creep h = h_stop/2", res, par, "surface speed vs exact",
               pct(float(np.mean(u[top])) / float(np.mean(exact[top])) - 1), secs)
        yield ("creep h = h_stop/2", res, par, "bottom-row pressure vs hydrostatic",
               pct(float(np.mean(p[bottom])) / float(np.mean(hydro[bottom])) - 1), secs)


def film(rows: int, wall: str):
    dp = 2 * H_STOP / rows
    t0 = time.perf_counter()
    h, y, u, exact, top = layer(rows, dp, 1000.0, 0.15, wall)
    secs = time.perf_counter() - t0
    res = f"{rows} rows"
    yield ("film h = 2 h_stop", res, f"walls {wall}", "L2 u vs exact", pct(rel_l2(u, exact), False),
           secs)
    yield ("film h = 2 h_stop", res, f"walls {wall}", "plug speed (signed)",
           pct(float(np.mean(u[top])) / float(np.mean(exact[top])) - 1), secs)


def threshold(per_h_stop: int):
    dp = H_STOP / per_h_stop
    for k in (1, 2, 3, 4):
        t0 = time.perf_counter()
        h, y, u, exact, top = layer(per_h_stop + k, dp, 1000.0, 0.1)
        secs = time.perf_counter() - t0
        ratio = float(np.mean(u[top])) / float(np.mean(exact[top]))
        yield ("threshold h = h_stop + k dp", f"dp = h_stop/{per_h_stop}", f"k = {k}",
               "surface speed / exact film", f"{ratio:.3f}", secs)


# -- deposits ----------------------------------------------------------------------------------

def heap_at_rest(depth_of_x, x_tip, dp, theta, t_end=0.3, K=0.3, B=1000.0):
    h_w = float(depth_of_x(np.array([0.0]))[0])
    c = math.sqrt(G * math.cos(theta) * h_w) / MACH
    bed = x_tip + 40 * dp
    parts, _ = heap_against_back_wall(depth_of_x, x_tip, dp, 3, RHO, c, G * math.cos(theta), bed)
    engine = Engine(parts, options(dp, c, theta, K, B, leak_box=(-0.5 * dp, bed, -0.5 * dp)))
    advance_to(engine, t_end)
    nf = parts.n_fluid
    moved = np.hypot(engine.input_order(engine.x) - parts.x[:nf],
                     engine.input_order(engine.y) - parts.y[:nf]).max() / dp
    vmax = float(np.max(np.hypot(engine.u[:nf], engine.v[:nf])))
    return moved, vmax / (h_w / B), nf


def heap(dp_ell: float):
    dp = dp_ell * ELL
    x_tip = 70 * ELL
    for s in (1.0, 1.3, 1.6, 2.0):
        t0 = time.perf_counter()
        moved, creep_ratio, nf = heap_at_rest(
            lambda x, s=s: math.sqrt(s) * slump_profile(x_tip - x, TAU, RHO, G), x_tip, dp, 0.0)
        secs = time.perf_counter() - t0
        res = f"dp = {dp_ell:g} l"
        yield ("heap sqrt(s 2 l d) at rest", res, f"s = {s:g}", "max displacement in 0.3 s",
               f"{moved:.3f} dp", secs)
        yield ("heap sqrt(s 2 l d) at rest", res, f"s = {s:g}", "max speed / (h_w / B)",
               f"{creep_ratio:.2f}", secs)


def coussot_heap(dp_ell: float):
    dp = dp_ell * ELL
    x_tip = 30 * ELL
    t0 = time.perf_counter()
    moved, creep_ratio, nf = heap_at_rest(
        lambda x: coussot_depth(np.maximum(x_tip - x, 0.0), TAU, RHO, G, THETA), x_tip, dp, THETA,
        t_end=0.15)
    secs = time.perf_counter() - t0
    res = f"dp = {dp_ell:g} l"
    yield ("Coussot front at rest", res, "30 l, H_w = 0.9", "max displacement in 0.15 s",
           f"{moved:.3f} dp", secs)
    yield ("Coussot front at rest", res, "30 l, H_w = 0.9", "max speed / (h_w / B)",
           f"{creep_ratio:.2f}", secs)


def release(dp, width, height, theta, K, t_end, wall):
    """Box release against the back wall; returns (engine, area, seconds)."""
    wc, hc = int(round(width / dp)), int(round(height / dp))
    c = math.sqrt(G * math.cos(theta) * hc * dp) / MACH
    bed = 150 * ELL
    parts, W, H = box_against_back_wall(wc, hc, dp, 3, RHO, c, G * math.cos(theta), bed)
    engine = Engine(parts, options(dp, c, theta, K, 1000.0, leak_box=(-0.5 * dp, bed, -0.5 * dp),
                                   wall_velocity=wall))
    t0 = time.perf_counter()
    advance_to(engine, t_end)
    return engine, W * H, time.perf_counter() - t0


def surface(engine, x_end, dp):
    xs = np.arange(0.0, x_end, 0.25 * dp)
    depth = deposit_depth(engine, xs, mirror_x=0.0)
    return xs, depth, float(xs[depth > 0].max())


def slump(dp_ell: float, K: float, t_end: float, wall: str = "extrapolated"):
    dp = dp_ell * ELL
    engine, area, secs = release(dp, 34 * ELL, 28 * ELL, 0.0, K, t_end, wall)
    x_f, x_b = slump_runout(area, TAU, RHO, G), slump_plastic_bound_runout(area, TAU, RHO, G)
    xs, depth, tip = surface(engine, 1.5 * x_f, dp)
    d = tip - xs
    sel = (d >= 2 * dp) & (xs >= 3 * dp)
    err = depth[sel] - slump_profile(d[sel], TAU, RHO, G)
    over = depth[sel] - slump_plastic_bound(d[sel], TAU, RHO, G)
    vmax = float(np.max(np.hypot(engine.u[:engine.nf], engine.v[:engine.nf])))
    name = f"slump, K = {K:g} Pa s"
    res = f"dp = {dp_ell:g} l"
    par = f"t = {t_end:g} s, {wall}"
    bound = f"bound {100 * (x_b / x_f - 1):+.1f} %"
    yield (name, res, par, f"runout vs x_f = {x_f / ELL:.1f} l ({bound})", pct(tip / x_f - 1),
           secs)
    yield (name, res, par, "profile - sqrt(2 l d): max, rms",
           f"{np.max(np.abs(err)) / dp:.2f} dp, {np.sqrt(np.mean(err ** 2)) / dp:.2f} dp "
           f"({np.max(np.abs(err)) / ELL:.2f} l, {np.sqrt(np.mean(err ** 2)) / ELL:.2f} l)", secs)
    yield (name, res, par, "profile - plastic bound: max", f"{np.max(over) / dp:+.2f} dp", secs)
    yield (name, res, par, "max speed at the end", f"{vmax:.2g} m/s", secs)


def tongue(dp_ell: float, K: float, t_end: float):
    dp = dp_ell * ELL
    engine, area, secs = release(dp, 12 * ELL, 15 * ELL, THETA, K, t_end, "extrapolated")
    x_f = coussot_runout(area, TAU, RHO, G, THETA)
    x_b = coussot_plastic_bound_runout(area, TAU, RHO, G, THETA)
    xs, depth, tip = surface(engine, 2.0 * x_f, dp)
    d = tip - xs
    sel = (d >= 2 * dp) & (d <= D_S) & (xs >= 3 * dp)
    err = depth[sel] - coussot_depth(d[sel], TAU, RHO, G, THETA)
    over = depth[sel] - coussot_plastic_bound(d[sel], TAU, RHO, G, THETA)
    vmax = float(np.max(np.hypot(engine.u[:engine.nf], engine.v[:engine.nf])))
    name = f"tongue on 21 %, K = {K:g} Pa s"
    res = f"dp = {dp_ell:g} l (h_stop = {H_STOP / dp:.1f} dp)"
    par = f"t = {t_end:g} s"
    bound = f"bound {100 * (x_b / x_f - 1):+.1f} %"
    yield (name, res, par, f"runout vs Coussot's {x_f / ELL:.1f} l ({bound})",
           pct(tip / x_f - 1), secs)
    yield (name, res, par, "tip profile (D <= 1) - Coussot: mean, max, rms",
           f"{np.mean(err) / dp:+.2f} dp, {np.max(np.abs(err)) / dp:.2f} dp, "
           f"{np.sqrt(np.mean(err ** 2)) / dp:.2f} dp ({np.sqrt(np.mean(err ** 2)) / ELL:.2f} l)",
           secs)
    yield (name, res, par, "tip profile - plastic bound: max", f"{np.max(over) / dp:+.2f} dp", secs)
    yield (name, res, par, "max speed at the end", f"{vmax:.2g} m/s", secs)


def plan(quick: bool, cases):
    runs = []
    if "creep" in cases:
        runs += [(f"creep {n}", lambda n=n: creep(n)) for n in ((10,) if quick else (10, 20))]
    if "rusanov" in cases:
        runs += [("rusanov 10", lambda: rusanov(10))]
    if "film" in cases:
        runs += [(f"film {n} {w}", lambda n=n, w=w: film(n, w))
                 for n in ((20,) if quick else (20, 40, 80)) for w in ("extrapolated", "adami")]
    if "threshold" in cases:
        runs += [(f"threshold {n}", lambda n=n: threshold(n))
                 for n in ((10,) if quick else (10, 20, 40))]
    if "heap" in cases:
        runs += [(f"heap {r}", lambda r=r: heap(r)) for r in ((2.0,) if quick else (2.0, 1.0))]
    if "coussot" in cases:
        runs += [(f"coussot {r}", lambda r=r: coussot_heap(r))
                 for r in ((0.5,) if quick else (0.5, 0.25))]
    if "slump" in cases:
        sets = [(2.0, 0.3, 0.6)] if quick else [(2.0, 0.1, 0.6), (2.0, 0.3, 0.6), (2.0, 1.0, 3.0),
                                                 (1.0, 0.3, 0.8), (1.0, 1.0, 3.0), (0.5, 0.3, 0.8)]
        runs += [(f"slump {r} {K}", lambda r=r, K=K, t=t: slump(r, K, t)) for r, K, t in sets]
    if "tongue" in cases:
        sets = [(1.0, 0.3, 1.5)] if quick else [(1.0, 0.3, 1.5), (0.5, 0.3, 1.5)]
        runs += [(f"tongue {r} {K}", lambda r=r, K=K, t=t: tongue(r, K, t)) for r, K, t in sets]
    return runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the CI resolutions only")
    all_cases = ["creep", "rusanov", "film", "threshold", "heap", "coussot", "slump", "tongue"]
    ap.add_argument("--cases", nargs="*", default=all_cases, choices=all_cases)
    ap.add_argument("--threads", type=int, default=1, help="Numba threads (default 1)")
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    print(f"# viscoplastic_arrest.py, {date.today()}, {platform.python_version()}, numba "
          f"{numba.__version__}, {args.threads} thread(s)\n")
    print("| case | resolution | parameters | measure | value | wall s |")
    print("|---|---|---|---|---|---|")
    t_all = time.perf_counter()
    for label, factory in plan(args.quick, args.cases):
        try:
            for case, res, par, measure, value, secs in factory():
                print(f"| {case} | {res} | {par} | {measure} | {value} | {secs:.1f} |", flush=True)
        except RuntimeError as exc:
            print(f"| {label} | | | stopped: {exc} | | |", flush=True)
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
