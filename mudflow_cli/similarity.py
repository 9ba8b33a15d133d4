"""Froude similarity: the same flow at another size (DESIGN.md §4, docs/laigle-coussot.md).

With gravity unchanged, a length ratio lambda and a density ratio r = rho'/rho give a flow whose
Froude number v / sqrt(g L) and dimensionless groups are those of the original when

    length  x lambda            (m: gate height, flume, gauge x, dp, gauge threshold)
    time    x sqrt(lambda)      (s: end time, stop rule, gauge and snapshot intervals, B of eq. 2)
    stress  x r lambda          (Pa: tau_c of eq. 2; pressure, since p ~ rho g L)
    eta     x r lambda^(3/2)    (Pa s: max_viscosity; stress x time)
    K       x r lambda^(1 + n/2)   (Pa s^n: stress x time^n, eq. 2)

and every dimensionless input (slope, n, Mach, CFL numbers, h/dp, ...) kept. The sound speed
c = sqrt(g H)/M (eq. 7) and all three time-step limits then scale as the flow does, so the SPH
run of the scaled case is the original run with every length x lambda and time x sqrt(lambda),
up to round-off (tests/test_froude_similarity.py).
"""

from __future__ import annotations

import math
from typing import Any

from mudflow_cli.config.case import CaseConfig

# float keys by dimension; every other float key of a case must be listed in DIMENSIONLESS
LENGTH = {"geometry.gate_height", "geometry.reservoir_length", "geometry.flume_length",
          "gauges.x", "gauge_settings.threshold", "numerics.dp"}
TIME = {"material.regularization", "gauge_settings.interval", "run.end_time",
        "run.stop_after_last_arrival", "output.snapshot_interval", "observations.arrival_time"}
DENSITY = {"material.density"}
STRESS = {"material.yield_stress"}
VISCOSITY = {"material.max_viscosity"}
CONSISTENCY = {"material.consistency"}
DIMENSIONLESS = {"material.flow_index", "geometry.slope", "geometry.gravity",  # g is kept
                 "observations.relative_sigma", "numerics.smoothing_ratio", "numerics.mach",
                 "numerics.rusanov_coefficient", "numerics.artificial_viscosity.alpha",
                 "numerics.artificial_viscosity.beta", "numerics.theta_max",
                 "numerics.monaghan_strength",                  # in units of g H
                 "numerics.cfl", "numerics.viscous_cfl", "numerics.force_cfl",
                 "numerics.density_band",
                 "numerics.viscous_tolerance",                  # a relative residual
                 "numerics.wall_contact",                       # in units of dp
                 "numerics.neighbour_skin"}                     # in units of 2h
# how a run is executed, not what it computes: kept as is (run.checkpoint_interval is wall-clock
# time, not simulated time)
EXECUTION = {"run.checkpoint_interval"}


def froude_scale(case: CaseConfig, length_ratio: float, density_ratio: float = 1.0,
                 name: str | None = None) -> CaseConfig:
    """``case`` scaled by ``length_ratio`` (lambda) and ``density_ratio`` (rho'/rho).

    Returns a validated case (named ``name`` if given). Raises ValueError for a float key whose
    dimension this module does not know (so a new dimensional key cannot be left unscaled).
    """
    lam, r = float(length_ratio), float(density_ratio)
    if not (lam > 0 and r > 0 and math.isfinite(lam) and math.isfinite(r)):
        raise ValueError(f"froude_scale: expected length and density ratios > 0, got {lam}, {r}")
    n = case.material.flow_index
    factors = {}
    for keys, factor in ((LENGTH, lam), (TIME, math.sqrt(lam)), (DENSITY, r),
                         (STRESS, r * lam), (VISCOSITY, r * lam ** 1.5),
                         (CONSISTENCY, r * lam ** (1.0 + 0.5 * n))):
        factors.update(dict.fromkeys(keys, factor))
    raw = case.model_dump(mode="python", exclude_none=True)
    scaled = {section: _scale(section, value, factors) for section, value in raw.items()}
    if name is not None:
        scaled["case"]["name"] = name
    return CaseConfig.model_validate(scaled)


def _scale(key: str, value: Any, factors: dict[str, float]) -> Any:
    """``value`` at dotted ``key`` (list items keep their list's key) times its factor."""
    if isinstance(value, dict):
        if key == "observations.arrival_time":                 # gauge name -> time, s
            return {k: v * factors[key] for k, v in value.items()}
        return {k: _scale(f"{key}.{k}", v, factors) for k, v in value.items()}
    if isinstance(value, list):
        return [_scale(key, item, factors) for item in value]
    if not isinstance(value, float):                           # str, bool, int: counts, names
        return value
    if key in factors:
        return value * factors[key]
    if key in DIMENSIONLESS or key in EXECUTION:
        return value
    raise ValueError(f"froude_scale: no known dimension for case key {key}; add it to "
                     "mudflow_cli/similarity.py")
