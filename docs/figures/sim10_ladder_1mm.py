"""Sim 10's arrival times against dp, 6 mm to 1 mm (docs/laigle-coussot.md, "Resolution
convergence of Sim 10 with 0.4.0": the 0.4.0 ladder and the 1 mm run of 0.5.0), with the
round-off band of the paper's 2.9 mm: the mean of its three Verlet skins +- 2 sd.

    python docs/figures/sim10_ladder_1mm.py      # writes docs/figures/sim10-ladder-1mm.png
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DP_MM = [6.0, 4.0, 2.9, 2.0, 1.5, 1.0]
ARRIVALS = {                     # s, the table of docs/laigle-coussot.md
    "G1": [0.5889, 0.5916, 0.5989, 0.5977, 0.6009, 0.6026],
    "G2": [1.2612, 1.2629, 1.2706, 1.2735, 1.2748, 1.2742],
    "G3": [1.8249, 1.8446, 1.8738, 1.8748, 1.8747, 1.8787],
}
SKINS_29 = {                     # s, 2.9 mm at Verlet skins 0.2, 0.25, 0.3 (the same table)
    "G1": [0.5989, 0.6002, 0.5987],
    "G2": [1.2706, 1.2706, 1.2729],
    "G3": [1.8738, 1.8631, 1.8655],
}

fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), constrained_layout=True)
for ax, (gauge, t) in zip(axes, ARRIVALS.items()):
    skins = np.array(SKINS_29[gauge])
    mean, sd = skins.mean(), skins.std(ddof=1)
    ax.axhspan(1e3 * (mean - 2 * sd), 1e3 * (mean + 2 * sd), color="0.85",
               label="2.9 mm: mean ± 2 sd of 3 skins")
    ax.plot(DP_MM, 1e3 * np.array(t), "o-", color="C0", label="one run per dp")
    ax.plot([2.9] * 3, 1e3 * skins, "x", color="C3", label="2.9 mm, 3 skins")
    ax.invert_xaxis()
    ax.set_xlabel("dp (mm)")
    ax.set_ylabel(f"{gauge} arrival (ms)")
    ax.set_title(gauge)
axes[0].legend(fontsize=7, loc="lower left")
fig.suptitle("Sim 10 (defaults of 0.3.0+, implicit): arrival time against particle spacing",
             fontsize=10)
out = Path(__file__).with_name("sim10-ladder-1mm.png")
fig.savefig(out, dpi=110)
print(out)
