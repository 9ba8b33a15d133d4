"""Where and when the wall contact of eq. W3 acts (issue 21: eq. 4 runs count up to 10x the
contacts of eq. 6 in Table 2). Runs Sim 10 (eq. 6) and the same case with eq. 4 (Sim 5: Table 2
differs from Sim 10 by the momentum form only) at one dp, steps the engine itself and records
every particle-step W3 acted on: time, distance behind the front tip, height above the bed (the
bed is y = 0, geometry.py), kernel support tr(M)/2 (below 0.8: a free-surface particle) and its
speed after the step. Prints, per form, the contacts per 1000 particle-steps and how they split
by place (front zone, thin film, bulk bottom row) and by time.

    python benchmarks/wall_contacts.py --dp 0.006              # about 3 min on one core
"""
import argparse
import time
from pathlib import Path

import numba
import numpy as np

from mudflow_cli.config.case import load_case
from mudflow_cli.engine import Engine
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options

CASE = Path(__file__).resolve().parents[1] / "configs/laigle-coussot.toml"
FRONT_ZONE = 0.05        # m behind the tip: "front"
FILM = 0.8               # support below this: a particle of a layer one or two particles thick


def contacts(momentum: str, dp: float, end: float):
    """Records (t, behind the tip [m], y / dp, support, speed [m/s], particle, x [m]) of every
    contact."""
    case = load_case(CASE, {"numerics.dp": dp, "numerics.momentum": momentum})
    parts, flume = build_particles(case)
    e = Engine(parts, engine_options(case, flume))
    nf = e.nf
    rec = []
    steps = 0
    live_steps = 0
    t0 = time.perf_counter()
    while e.time < end:
        if not e.step(e.next_dt().dt):
            print(f"  {momentum}: {e.status} at t = {e.time:.3f} s ({e.status_reason})")
            break
        steps += 1
        live = e.kind[:nf] == 0
        live_steps += int(live.sum())
        hit = np.flatnonzero(e.contact_acted[:nf] > 0)
        if hit.size:
            tip = e.x[:nf][live].max()
            speed = np.hypot(e.u[hit], e.v[hit])
            for i, d in zip(hit, speed):
                rec.append((e.time, tip - e.x[i], e.y[i] / dp, e.support[i], d, e.ids[i],
                            e.x[i]))
    wall = time.perf_counter() - t0
    return np.array(rec).reshape(-1, 7), steps, live_steps, wall, e.time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dp", type=float, default=0.006)
    ap.add_argument("--end", type=float, default=2.3, help="s of flow (G3 is at about 1.85 s)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    print(f"dp = {1e3 * args.dp:g} mm, 0 - {args.end} s")
    for momentum, label in (("morris", "eq. 6 (Sim 10)"), ("cleary", "eq. 4 (Sim 5)")):
        r, steps, live_steps, wall, t_end = contacts(momentum, args.dp, args.end)
        n = len(r)
        print(f"{label}: {steps} steps to t = {t_end:.3f} s, {wall:.0f} s wall; {n} contacts, "
              f"{1e3 * n / max(live_steps, 1):.2f} per 1000 particle-steps")
        if n == 0:
            continue
        t, behind, yd, supp, speed, pid, x = r.T
        front = behind < FRONT_ZONE
        film = ~front & (supp < FILM)
        bulk = ~front & ~film
        for name, m in (("front zone (< 5 cm behind the tip)", front),
                        ("film (support < 0.8)", film), ("bulk bottom row", bulk)):
            if m.any():
                print(f"  {name:38s} {100 * m.mean():5.1f} %  median y/dp {np.median(yd[m]):.3f}"
                      f"  median speed {np.median(speed[m]):.3g} m/s")
            else:
                print(f"  {name:38s}   0.0 %")
        edges = np.arange(0.0, args.end + 0.25, 0.25)
        hist, _ = np.histogram(t, edges)
        print("  by time (0.25 s bins): " + " ".join(str(k) for k in hist))
        ids, per = np.unique(pid, return_counts=True)
        print(f"  {ids.size} distinct particles, {np.median(per):.0f} contacts each (median; "
              f"max {per.max()}); median support {np.median(supp):.3f}")
        q = np.percentile(x, [10, 50, 90])
        print(f"  x along the bed (gate at 0, reservoir x < 0): 10/50/90 % at "
              f"{q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} m")
        late = t > 1.5
        print(f"  after 1.5 s: {100 * late.mean():.0f} % of the contacts, median speed "
              f"{np.median(speed[late]):.3g} m/s")


if __name__ == "__main__":
    main()
