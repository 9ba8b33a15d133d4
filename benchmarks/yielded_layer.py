"""The yielded layer under a plug: SPH plug speed against the closed form, delta/dp = 1 ... 6.

Issue 21, item 2 (the "before" curve). A uniform Herschel–Bulkley layer on the 21 % incline,
periodic along the bed (free surface on top, Morris wall particles below), of total depth
H = h_stop + delta, h_stop = tau_c / (rho g sin theta). Ideal HB (VALIDATION.md, film on a
slope): the layer below y = delta shears, the rest rides on it as a plug at

    U_p = n/(n+1) (rho g sin theta / K)^(1/n) delta^((n+1)/n).

With the Papanastasiou regularisation (eq. 2) there is no true plug: the exact *regularised*
steady profile solves K g^n + tau_c (1 - e^(-B g)) = tau(y) for g(y) (capped at eta_cap, as the
engine: `sph_cases.hb_regularised_rate`) and integrates du/dy = g from the bed, tau(y) the
weight along the slope of the fluid above y. Since 0.6.0 that weight is the set-up's: its density
is hydrostatic, rho0 (1 + g cos(theta) (H - y) / c^2), mass rho dp^2, so
tau(y) = rho0 g sin(theta) ((H - y) + g cos(theta) (H - y)^2 / (2 c^2)). At M = 0.1 the layer is
0.5 % heavier than at rho0 and its exact plug 4.93 % faster (U_reg = 18.239 mm/s; 17.381 with
rho0): every "plug / U_reg - 1" printed before 0.6.0 is (1 + e) = 1.0493 (1 + e_new)
(benchmarks/README.md, "The yielded layer's reference"). SPH is compared with both U_p
(incompressible, the issue's closed form) and U_reg.

The mud is Laigle & Coussot's (rho = 1410 kg/m3, tau_c = 19 Pa, K = 3.5 Pa s^n, n = 1/3, B = 10 s,
cap B tau_c = 190 Pa s, the auto cap of the case file for this mud), slope 21 %, so
h_stop = 6.68 mm. delta = h_stop / 2 = 3.34 mm (U_p = 16.7 mm/s): H = 3 delta is then a whole
number of rows at every delta/dp of the ladder (dp = delta / k, 3 k rows, no part row at the free
surface), the layer's bed shear rate (rho g sin theta delta / K)^3 = 20 1/s is 200 x 1/B (the
regularised plug speed is within 4 % of the ideal one), and the relaxation time of the plug,
about rho H U_p (n+1) / (n rho g sin theta delta) = 0.1 s, keeps each run short. The yielded layer
of the flume is about twice as thick (6-9 mm under a front moving at 0.5-1 m/s) at
dp = 2-6 mm, i.e. the same delta/dp = 1-4.

Each run starts from the exact regularised profile (so it only relaxes to the SPH steady state),
a strip 12 dp long (4 kernel supports), 4 wall rows, h = 1.5 dp, M = 0.1 on H (`--mach`), the
case file's defaults otherwise: eq. 6 (morris), eq. 10 walls (extrapolated, theta_max 1.5), eq. 9 (Rusanov,
hydrostatic part discounted), staggered density, limited wall impedance, wall contact W3 at 0.1 dp,
and the implicit viscous step (the default) or the explicit one. Engine threads = 1.

The plug speed is the mean u of the top row, sampled every 0.01 s and averaged over the second
half of the run (`--time`, default 6 s); "spread" is the standard deviation of the samples in that
window (the rows slide past each other and the kernel sums pulse with it). The plug keeps slowing
for about 2 s at delta/dp = 4 (1.5 s at 2), so a window that starts earlier reads a transient:
a 1-s run read -1.4 % at delta/dp = 4 where the steady state is -3.8 % (benchmarks/README.md,
"The yielded layer at steady state"). Probably the rows near the yield surface, which slide past
each other by one dp in about 2 s, the kernel sums changing with their offsets (not verified).

The bed-row diagnosis (`--rows`, per delta/dp) gives, for each fluid row of the yielded layer and
the one above it, time-averaged over the same window: the height y/delta, SPH u / exact u, the
shear rate and viscosity the engine uses (engine.eta; the shear rate is eq. 2 inverted, exact
where eta is below the cap), the exact regularised shear rate and viscosity at that height, and
the same two of the engine evaluated on the *exact* profile at the lattice positions (the force
evaluation of Engine.__init__ when the run starts from it): that column separates the error of
the discrete shear-rate estimate (kernel average over 2h = 3 dp, eq. 10 wall velocities) from
the error of the velocity field it produced. "accel" is the net along-bed acceleration of the
explicit operator on the exact profile, in units of g sin theta (0 if the discrete balance held);
the fluid-fluid pair forces cancel in its sum over the layer, so that sum is the error of the
wall's shear stress on the exact profile ("bed stress on exact u / tau_w - 1" in the summary,
tau_w = rho g sin(theta) H the exact bed stress).

    NUMBA_NUM_THREADS=1 python benchmarks/yielded_layer.py                       # both schemes
    python benchmarks/yielded_layer.py --schemes implicit --ratios 2 4 --rows 2 4
    python benchmarks/yielded_layer.py --plot docs/figures/yielded-layer-before.png
    python benchmarks/yielded_layer.py --from-output implicit.txt explicit.txt --plot fig.png
    python benchmarks/yielded_layer.py --on-exact        # wall rules on the exact profile only
    python benchmarks/yielded_layer.py --static --ratios 2 4   # the operator's own steady state

Set-ups and closed forms: tests/sph_cases.py (`yielded_layer`, `film_plug_speed`,
`film_regularised_profile`, `hb_regularised_rate`), shared with tests/test_yielded_layer.py.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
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

from mudflow_cli.engine.rheology import hb_viscosity  # noqa: E402
from sph_cases import (film_plug_speed, film_regularised_profile, hb_regularised_rate,  # noqa: E402
                       yielded_layer)

RHO, TAU, K, N, B = 1410.0, 19.0, 3.5, 1.0 / 3.0, 10.0
CAP = B * TAU                                    # the case file's auto cap for this mud
THETA = math.atan(0.21)
G = 9.81
H_STOP = TAU / (RHO * G * math.sin(THETA))
DELTA = 0.5 * H_STOP
SAMPLE = 0.01                                    # s between plug-speed samples


WALL = {"wall_velocity": "extrapolated"}        # --wall-velocity (the case file's default)
OPTIONS: dict = {}                               # --set KEY=VALUE (EngineOptions fields)


def parse_settings(items) -> dict:
    """--set KEY=VALUE items as EngineOptions keyword arguments (numbers as float, true/false as
    bool, anything else as a string); an unknown key stops with a one-line message."""
    from dataclasses import fields

    from mudflow_cli.engine import EngineOptions
    known = {f.name for f in fields(EngineOptions)}
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in known:
            raise SystemExit(f"--set {item}: expected KEY=VALUE with KEY an EngineOptions field")
        if value.lower() in ("true", "false"):
            out[key] = value.lower() == "true"
        else:
            try:
                out[key] = float(value)
            except ValueError:
                out[key] = value
    return out


MACH = {"mach": 0.1}                             # --mach (on H)


def build(per_delta: int, scheme: str):
    return yielded_layer(per_delta, DELTA, RHO, TAU, K, N, B, CAP, THETA, g=G, mach=MACH["mach"],
                         viscous_scheme=scheme, **{"rusanov_coefficient": 1.0, **WALL, **OPTIONS})


def shear_rate_of(eta: float) -> float:
    """Eq. 2 inverted: the shear rate at which the (capped) viscosity is eta (nan at the cap;
    eta is decreasing in g for n < 1, so bisection on log g)."""
    if eta >= CAP * (1 - 1e-12):
        return math.nan
    lo, hi = 1e-12, 1e12
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if hb_viscosity(mid, K, N, TAU, B, CAP) > eta:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def exact_at(y: np.ndarray, H: float, g_along: float, compressibility: float):
    """Exact regularised u, shear rate and viscosity at heights y (the set-up's hydrostatic
    density: the stress is the weight of the fluid above, `film_regularised_profile`)."""
    u = film_regularised_profile(y, H, RHO, g_along, K, N, TAU, B, CAP,
                                 compressibility=compressibility)
    depth = H - y
    tau = RHO * g_along * (depth + 0.5 * compressibility * depth * depth)
    g = np.array([hb_regularised_rate(t, K, N, TAU, B, CAP) for t in tau])
    eta = np.array([hb_viscosity(gk, K, N, TAU, B, CAP) for gk in g])
    return u, g, eta


def run(per_delta: int, scheme: str, t_end: float, row_count: int):
    """One run; returns the plug speeds and the per-row averages over the second half."""
    t0 = time.perf_counter()
    engine, info = build(per_delta, scheme)
    dp, H = info["dp"], info["H"]
    row = np.floor(info["y0"] / dp).astype(int)
    rows = range(min(row_count, row.max() + 1))
    eta_on_exact = engine.input_order(engine.eta).copy()
    accel_on_exact = None
    if scheme == "explicit":                     # ax holds the viscous term only when explicit
        accel_on_exact = engine.input_order(engine.ax) / info["g_along"]
    else:
        probe, _ = build(per_delta, "explicit")
        accel_on_exact = probe.input_order(probe.ax) / info["g_along"]
    samples, sums = [], {name: np.zeros(len(rows)) for name in ("y", "u", "eta")}
    count = 0
    next_sample = 0.0
    while True:
        if engine.time >= next_sample - 1e-12:
            u = engine.input_order(engine.u)
            samples.append((engine.time, float(u[row == row.max()].mean())))
            if engine.time >= 0.5 * t_end - 1e-12:
                y, eta = engine.input_order(engine.y), engine.input_order(engine.eta)
                for r in rows:
                    sel = row == r
                    sums["y"][r] += y[sel].mean()
                    sums["u"][r] += u[sel].mean()
                    sums["eta"][r] += eta[sel].mean()
                count += 1
            next_sample += SAMPLE
        if engine.time >= t_end - 1e-12:
            break
        dt = min(engine.next_dt().dt, t_end - engine.time)
        if not engine.step(dt):
            raise RuntimeError(engine.status_reason)
    times, speeds = np.array(samples).T
    window = times >= 0.5 * t_end - 1e-12
    mean = {name: value / count for name, value in sums.items()}
    u_ex, g_ex, eta_ex = exact_at(mean["y"], H, info["g_along"], info["compressibility"])
    table = []
    for r in rows:
        sel = row == r
        eta_exact_profile = float(eta_on_exact[sel].mean())
        table.append(dict(
            row=r, y_delta=mean["y"][r] / info["delta"], u_ratio=mean["u"][r] / u_ex[r],
            g_sph=shear_rate_of(mean["eta"][r]), g_exact=g_ex[r],
            g_on_exact=shear_rate_of(eta_exact_profile), eta_sph=mean["eta"][r],
            eta_exact=eta_ex[r], eta_on_exact=eta_exact_profile,
            accel=float(accel_on_exact[sel].mean())))
    ideal = film_plug_speed(info["delta"], RHO, info["g_along"], K, N)
    regularised = float(film_regularised_profile(np.array([H]), H, RHO, info["g_along"], K, N,
                                                 TAU, B, CAP,
                                                 compressibility=info["compressibility"])[0])
    half = window & (times >= 0.75 * t_end - 1e-12)
    return dict(per_delta=per_delta, scheme=scheme, dp=dp, H=H, delta=info["delta"],
                rows=int(row.max() + 1), steps=engine.steps, wall=time.perf_counter() - t0,
                plug=float(speeds[window].mean()), spread=float(speeds[window].std()),
                drift=float(speeds[half].mean() - speeds[window & ~half].mean()),
                ideal=ideal, regularised=regularised, table=table, times=times, speeds=speeds,
                # fluid-fluid pair forces cancel in the sum: what is left of the net force on the
                # exact profile is the wall's, in units of the exact bed stress rho g sin H
                wall_excess=-float(accel_on_exact.mean()),
                iterations=engine.viscous_iterations)


def on_exact_table(ratios) -> None:
    """No runs: the bed stress error of the explicit operator on the exact profile (the sum of
    the net accelerations at t = 0, see the module docstring) and the net acceleration of rows 0
    and 1, for each wall velocity rule and delta/dp."""
    rules = ("extrapolated", "morris1997", "adami", "zero")
    print("| wall velocity | " + " | ".join(f"delta/dp = {k}" for k in ratios) + " |")
    print("|---|" + "---|" * len(ratios))
    for rule in rules:
        WALL["wall_velocity"] = rule
        cells = []
        for k in ratios:
            engine, info = build(k, "explicit")
            a = engine.input_order(engine.ax) / info["g_along"]
            row = np.floor(info["y0"] / info["dp"]).astype(int)
            cells.append(f"{-100 * a.mean():+.0f} % ({a[row == 0].mean():+.2f}, "
                         f"{a[row == 1].mean():+.2f})")
        print(f"| {rule} | " + " | ".join(cells) + " |", flush=True)


def static_steady(per_delta: int) -> dict:
    """The steady state of the engine's force evaluation on the frozen initial lattice (no time
    stepping: rows keep their heights, x-phases and densities): row speeds u_r with zero net
    along-bed acceleration of each row, by Newton's method on the row speeds (finite-difference
    Jacobian), the explicit operator, and the viscous acceleration of the exact steady state
    (-g sin theta along the bed) as the last step's (eq. PV5 reads it). Its plug speed against
    a run's separates the operator's error from what the particles' motion adds."""
    engine, info = build(per_delta, "explicit")
    nf, dp, ga = engine.nf, info["dp"], info["g_along"]
    row = np.floor(info["y0"] / dp).astype(int)[engine.ids[:nf]]      # slot order
    rows = row.max() + 1
    def residual(ur):
        engine.avx[:nf] = -ga               # (the explicit pass 2 overwrites them)
        engine.avy[:nf] = 0.0
        engine.u[:nf] = ur[row]
        engine.v[:nf] = 0.0
        engine._forces(engine.x, engine.y, engine.u, engine.v, engine.rho)
        return np.bincount(row, engine.ax[:nf], rows) / np.bincount(row, None, rows) / ga

    u = np.bincount(row, engine.u[:nf], rows) / np.bincount(row, None, rows)
    r = residual(u)
    on_exact = r.copy()
    for _ in range(40):
        if np.max(np.abs(r)) < 1e-10:
            break
        jac = np.empty((rows, rows))
        for j in range(rows):
            step = 1e-6 * max(abs(u[j]), 1e-4)
            probe = u.copy()
            probe[j] += step
            jac[:, j] = (residual(probe) - r) / step
        du = np.linalg.solve(jac, -r)
        lam = 1.0
        while lam > 1e-4:
            trial = u + lam * du
            rt = residual(trial)
            if np.max(np.abs(rt)) < np.max(np.abs(r)):
                break
            lam *= 0.5
        u, r = trial, rt
    H = info["H"]
    regularised = float(film_regularised_profile(np.array([H]), H, RHO, ga, K, N, TAU, B, CAP,
                                                 compressibility=info["compressibility"])[0])
    return dict(per_delta=per_delta, plug=float(u[-1]), regularised=regularised,
                residual=float(np.max(np.abs(r))), on_exact=on_exact)


def print_static(ratios) -> None:
    print("| delta/dp | static plug / U_reg - 1 | final residual / (g sin) | net accel. of rows "
          "0-5 on the exact profile / (g sin) |")
    print("|---|---|---|---|")
    for k in ratios:
        st = static_steady(k)
        rows = ", ".join(f"{a:+.3f}" for a in st["on_exact"][:6])
        print(f"| {k} | {100 * (st['plug'] / st['regularised'] - 1):+.2f} % | "
              f"{st['residual']:.0e} | {rows} |", flush=True)


def print_summary(results, header: bool = True) -> None:
    if header:
        print("| scheme | delta/dp | dp (mm) | rows | steps | plug / U_p - 1 | plug / U_reg - 1 | "
              "spread / U_p | drift / U_p | bed stress on exact u / tau_w - 1 | wall s |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        up = r["ideal"]
        print(f"| {r['scheme']} | {r['per_delta']} | {r['dp'] * 1e3:.3f} | {r['rows']} | "
              f"{r['steps']} | {100 * (r['plug'] / up - 1):+.1f} % | "
              f"{100 * (r['plug'] / r['regularised'] - 1):+.1f} % | "
              f"{100 * r['spread'] / up:.1f} % | "
              f"{100 * r['drift'] / up:+.1f} % | {100 * r['wall_excess']:+.1f} % | "
              f"{r['wall']:.0f} |", flush=True)


def print_rows(r) -> None:
    print(f"\nBed rows, {r['scheme']}, delta/dp = {r['per_delta']} (dp = {r['dp'] * 1e3:.3f} mm; "
          f"g in 1/s, eta in Pa s; '-' = at the cap {CAP:g} Pa s)\n")
    print("| row | y/delta | u / u_exact | g SPH | g exact | g of SPH on exact u | eta SPH | "
          "eta exact | eta of SPH on exact u | accel on exact u / (g sin) |")
    print("|---|---|---|---|---|---|---|---|---|---|")

    def g(x):
        return "-" if math.isnan(x) else f"{x:.3g}"
    for t in r["table"]:
        print(f"| {t['row']} | {t['y_delta']:.3f} | {t['u_ratio']:.3f} | {g(t['g_sph'])} | "
              f"{t['g_exact']:.3g} | {g(t['g_on_exact'])} | {t['eta_sph']:.3g} | "
              f"{t['eta_exact']:.3g} | {t['eta_on_exact']:.3g} | {t['accel']:+.3f} |",
              flush=True)


def print_series(r, width: float) -> None:
    """The plug speed / U_reg - 1 averaged over each `width` s of the run (how long the plug takes
    to reach its steady speed)."""
    times, speeds = r["times"], r["speeds"]
    cells = []
    for start in np.arange(0.0, times[-1] - 1e-9, width):
        sel = (times > start + 1e-12) & (times <= start + width + 1e-12)
        if sel.any():
            error = 100 * (speeds[sel].mean() / r["regularised"] - 1)
            cells.append(f"{start + width:g} s: {error:+.1f} %")
    print(f"series, {r['scheme']}, delta/dp = {r['per_delta']}, plug / U_reg - 1 per {width:g} s: "
          + ", ".join(cells) + "\n")


def summary_points(results, t_end: float):
    """(scheme, run time s, delta/dp, plug / U_p - 1 in %, spread in % of U_p) per run."""
    return [(r["scheme"], t_end, r["per_delta"], 100 * (r["plug"] / r["ideal"] - 1),
             100 * r["spread"] / r["ideal"]) for r in results]


def read_points(path: Path):
    """The summary rows of a saved output of this script (so runs made separately, e.g. the
    long explicit ones, go into one figure without being rerun)."""
    t_end = float(re.search(r", ([0-9.]+) s per run", path.read_text()).group(1))
    points = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 9 and cells[0] in ("implicit", "explicit"):
            points[(cells[0], int(cells[1]))] = (cells[0], t_end, int(cells[1]),
                                                 float(cells[5].split()[0]),
                                                 float(cells[7].split()[0]))
    return list(points.values())


def plot(points, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mudflow_cli.io.atomic import atomic_target

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    series = sorted({(p[0], p[1]) for p in points})
    for (scheme, t_end), marker in zip(series, "osd^v"):
        rs = sorted(p for p in points if (p[0], p[1]) == (scheme, t_end))
        hollow = dict(mfc="none", ms=11, ls=":") if scheme == "explicit" else {}
        ax.errorbar([p[2] for p in rs], [p[3] for p in rs], yerr=[p[4] for p in rs],
                    marker=marker, capsize=3, label=f"SPH, {scheme} viscous step, {t_end:g} s",
                    **hollow)
    g_along = G * math.sin(THETA)
    H = H_STOP + DELTA
    reg = film_regularised_profile(np.array([H]), H, RHO, g_along, K, N, TAU, B, CAP)[0]
    ax.axhline(100 * (reg / film_plug_speed(DELTA, RHO, g_along, K, N) - 1), color="k", ls="--",
               lw=1, label="exact regularised film (B = 10 s)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.axhspan(-3, 3, color="tab:green", alpha=0.1, label="issue 21 target (3 %; 1 % at 4)")
    ax.set_xlabel("delta / dp (yielded layer in particle spacings)")
    ax.set_ylabel("plug speed / closed form - 1  [%]")
    ax.set_title("Yielded layer, Laigle-Coussot mud, delta = h_stop / 2 = 3.34 mm", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_target(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ratios", type=int, nargs="*", default=[1, 2, 3, 4, 6],
                    help="delta/dp values")
    ap.add_argument("--schemes", nargs="*", default=["implicit", "explicit"],
                    choices=["implicit", "explicit"])
    ap.add_argument("--time", type=float, default=6.0,
                    help="simulated s per run (averaged over its second half)")
    ap.add_argument("--rows", type=int, nargs="*", default=[2, 4],
                    help="delta/dp values whose bed rows are printed")
    ap.add_argument("--row-count", type=int, default=0,
                    help="rows to print (default: the yielded layer and one more)")
    ap.add_argument("--series", type=float, default=0.0, metavar="DT",
                    help="also print the plug speed error averaged over each DT s of each run")
    ap.add_argument("--plot", type=Path, default=None, help="write the error curve as PNG")
    ap.add_argument("--on-exact", action="store_true",
                    help="no runs: each wall rule's bed stress error on the exact profile")
    ap.add_argument("--static", action="store_true",
                    help="no runs: the steady state of the force evaluation on the frozen "
                    "initial lattice (Newton on the row speeds)")
    ap.add_argument("--from-output", type=Path, nargs="*", default=None,
                    help="no runs: plot the summary rows of saved outputs of this script")
    ap.add_argument("--wall-velocity", default="extrapolated",
                    choices=["extrapolated", "morris1997", "adami", "zero"],
                    help="numerics.wall_velocity (default: the case file's, eq. 10 as printed)")
    ap.add_argument("--mach", type=float, default=0.1,
                    help="M on the layer's depth H, c = sqrt(g cos H) / M (default 0.1)")
    ap.add_argument("--threads", type=int, default=1, help="Numba threads (default 1)")
    ap.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                    help="an engine option (EngineOptions field, e.g. wall_shear=closure, "
                    "theta_max=4); repeatable")
    args = ap.parse_args()
    WALL["wall_velocity"] = args.wall_velocity
    MACH["mach"] = args.mach
    OPTIONS.update(parse_settings(args.settings))
    if args.on_exact:
        on_exact_table(args.ratios)
        return
    if args.static:
        print(f"# static steady state, M = {args.mach:g}"
              + "".join(f", {k} = {v}" for k, v in OPTIONS.items()))
        print_static(args.ratios)
        return
    if args.from_output:
        points = [p for path in args.from_output for p in read_points(path)]
        plot(points, args.plot or Path("yielded-layer.png"))
        print(f"wrote {args.plot or 'yielded-layer.png'} ({len(points)} runs)")
        return
    numba.set_num_threads(args.threads)
    print(f"# yielded_layer.py, {date.today()}, {platform.python_version()}, numba "
          f"{numba.__version__}, {args.threads} thread(s); delta = {DELTA * 1e3:.3f} mm, "
          f"h_stop = {H_STOP * 1e3:.3f} mm, {args.time:g} s per run, wall velocity "
          f"{args.wall_velocity}, M = {args.mach:g}"
          + "".join(f", {k} = {v}" for k, v in OPTIONS.items()) + "\n")
    results = []
    for scheme in args.schemes:
        for k in args.ratios:
            rows = args.row_count or k + 1
            try:
                results.append(run(k, scheme, args.time, rows))
            except RuntimeError as exc:
                print(f"| {scheme} | {k} | stopped: {exc} |", flush=True)
                continue
            print_summary(results[-1:], header=len(results) == 1)
            if k in args.rows:
                print_rows(results[-1])
                print()
            if args.series:
                print_series(results[-1], args.series)
    r0 = results[0]
    print(f"\nclosed form U_p = {r0['ideal'] * 1e3:.4f} mm/s, exact regularised "
          f"{r0['regularised'] * 1e3:.4f} mm/s ({100 * (r0['regularised'] / r0['ideal'] - 1):+.2f} "
          "%)\n")
    print_summary(results)
    if args.plot is not None:
        plot(summary_points(results, args.time), args.plot)
        print(f"\nwrote {args.plot}")


if __name__ == "__main__":
    main()
