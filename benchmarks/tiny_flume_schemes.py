"""Implicit against explicit viscous step on the tiny Laigle–Coussot flume of the tests
(dp = 8 mm, gauges at 5, 10, 15 cm, depth sampled every ms), per momentum form and option:
the relative arrival-time gap at every gauge and the steps of each scheme.

    python benchmarks/tiny_flume_schemes.py            # about 1-2 min on one core

The rows of tests/test_implicit_viscosity.py (eq. 6, eq. 4, eq. 5 with the defaults), eq. 4 at
half the acoustic step, and eq. 4 with each viscous option of issue 21 turned back to the
paper's reading (numbers in benchmarks/README.md, "Arrival times to the step").
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from mudflow_cli.config.case import load_case          # noqa: E402
from mudflow_cli.simulation import simulate             # noqa: E402
from sph_cases import tiny_flume_toml                   # noqa: E402

EQ4 = {"numerics.momentum": "cleary"}
EQ5 = {"numerics.momentum": "stress", "numerics.density_diffusion": "none",
       "numerics.artificial_viscosity": {"alpha": 0.1, "beta": 0.0}}
ROWS = [
    ("eq. 6", {}, {}),
    ("eq. 4", EQ4, {}),
    ("eq. 5", EQ5, {}),
    ("eq. 4, cfl 0.1", EQ4, {"numerics.cfl": 0.1, "numerics.force_cfl": 0.125}),
    ("eq. 4, no PV4", dict(EQ4, **{"numerics.viscous_normalisation": False}), {}),
    ("eq. 4, harmonic pairs", dict(EQ4, **{"numerics.pair_viscosity": "harmonic"}), {}),
]


def main() -> None:
    path = Path(tempfile.mkdtemp()) / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.008, end_time=1.0, stop_after=0.0)
                    .replace("interval = 0.01", "interval = 0.001"))
    print(f"{'variant':24s} {'implicit - explicit (%)':>28s} {'steps expl/impl':>16s}")
    for name, variant, implicit_only in ROWS:
        runs = {}
        for scheme in ("explicit", "implicit"):
            over = dict(variant, **(implicit_only if scheme == "implicit" else {}),
                        **{"numerics.viscous_scheme": scheme})
            runs[scheme] = simulate(load_case(path, over), threads=1)
        e, i = runs["explicit"], runs["implicit"]
        gap = 100.0 * (i.arrival_time / e.arrival_time - 1.0)
        print(f"{name:24s} {np.array2string(gap, precision=3):>28s} "
              f"{e.steps:>7d}/{i.steps:<7d}", flush=True)


if __name__ == "__main__":
    main()
