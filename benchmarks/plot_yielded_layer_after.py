"""Figure docs/figures/yielded-layer-after.png: the yielded layer's plug speed error before and
after the wall shear-stress closure and the pair viscosity (issue 21, item 2), and the after at
steady state. No runs: it plots the numbers in the table below, copied from benchmarks/README.md
("yielded_layer.py" and "The yielded layer at steady state").

Error = plug / U_reg - 1 [%], U_reg the plug speed of the exact regularised film (B = 10 s),
implicit viscous step, 1 thread (run times below):

- before (the defaults: wall particles of eq. 10, harmonic pair viscosity), the 1-s rows of the
  "before" table, from
      NUMBA_NUM_THREADS=1 python benchmarks/yielded_layer.py --schemes implicit
- after (all three options, the defaults since 0.3.0), 1 s (averaged over 0.5-1 s: still a
  transient), from
      NUMBA_NUM_THREADS=1 python benchmarks/yielded_layer.py --schemes implicit --time 1
- after at steady state (6 s, averaged over 3-6 s), from
      NUMBA_NUM_THREADS=1 python benchmarks/yielded_layer.py --schemes implicit --time 6
- tried, not kept: eq. PV2 as the exact mean of the stress over a linear rate (same command,
  6 s, with the change described in benchmarks/README.md)

    python benchmarks/plot_yielded_layer_after.py [--out PATH]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

# delta/dp: (before, after at 1 s, after at steady state, exact-mean PV2 at steady state),
# plug / U_reg - 1 in %
TABLE = {
    1: (-90.8, +31.5, +34.4, +35.6),
    2: (-83.3, -3.6, -4.7, +3.7),
    3: (-62.3, -4.2, -5.9, -0.4),
    4: (-44.8, -1.4, -3.8, -2.0),
    6: (-23.1, +0.4, -2.4, -1.6),
}
TARGETS = {2: 3.0, 4: 1.0}          # issue 21: |error| within 3 % at delta/dp = 2, 1 % at 4


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs/figures/yielded-layer-after.png")
    args = ap.parse_args()
    ratios = sorted(TABLE)
    before = [TABLE[k][0] for k in ratios]
    after = [TABLE[k][1] for k in ratios]
    steady = [TABLE[k][2] for k in ratios]
    exact_mean = [TABLE[k][3] for k in ratios]
    fig, (full, zoom) = plt.subplots(1, 2, figsize=(9.6, 4.0))
    for ax in (full, zoom):
        ax.axhspan(-3, 3, color="tab:green", alpha=0.12, label="target ±3 % (δ/dp = 2)")
        ax.axhspan(-1, 1, color="tab:green", alpha=0.25, label="target ±1 % (δ/dp = 4)")
        for k, tol in TARGETS.items():
            ax.errorbar([k], [0.0], yerr=[tol], color="tab:green", capsize=5, lw=2)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.plot(ratios, steady, "o-", color="tab:blue",
                label="after (the defaults), steady: 3–6 s")
        ax.plot(ratios, after, "o:", color="tab:blue", alpha=0.45, mfc="none",
                label="after, 0.5–1 s (a transient)")
        ax.plot(ratios, exact_mean, "^--", color="tab:orange", alpha=0.8,
                label="tried: PV2 as the exact mean, steady")
        ax.set_xlabel("δ / dp (yielded layer in particle spacings)")
        ax.set_xticks(ratios)
        ax.grid(alpha=0.3)
    full.plot(ratios, before, "s--", color="tab:red",
              label="before: as printed (the paper's reading), 0.5–1 s")
    full.set_ylabel("plug / U_reg − 1  [%]")
    full.set_title("all", fontsize=10)
    full.legend(fontsize=7, loc="lower right")
    zoom.set_ylim(-8, 35)
    zoom.set_title("after, zoomed (before is below −20 %)", fontsize=10)
    for k, e in zip(ratios, steady):
        zoom.annotate(f"{e:+.1f} %", (k, e), textcoords="offset points",
                      xytext=(8, 4 if e > 0 else -12), fontsize=8)
    fig.suptitle("Yielded layer, Laigle–Coussot mud, δ = h_stop/2 = 3.34 mm, implicit",
                 fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, format="png", dpi=110)
    plt.close(fig)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
