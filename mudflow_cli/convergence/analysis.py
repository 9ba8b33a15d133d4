"""The merged ladder campaign -> the convergence dataset ``<case>.convergence.nc`` and its summary
(docs/convergence.md, "The file"; names of the contract: ``arrival_time(dp, gauge)``,
``observed_order``, ``extrapolated_arrival_time``, ``gci``, ``roundoff_sd``,
``numerical_uncertainty``, each per gauge).

Per gauge k, with phi_i the arrival time at dp_i (runs that are not ok count as missing):

- the GCI procedure of gci.py on the dp levels; a difference between levels counts only above
  ``noise_threshold`` = max(2 sqrt(2) roundoff_sd_k, resolution): the scatter of two runs, and
  the step to which an arrival time is known (``arrival_resolution``): the runs' largest mean
  time step since 0.4.0, whose arrivals are interpolated between steps (gauges.GaugeRecorder);
  ``gauge_settings.interval`` for a run of an older version, whose arrival was the first sample
  at or past the threshold depth (a one-sample difference arises from a true one anywhere in
  (0, 2 intervals));
- ``discretisation_uncertainty`` = gci |phi_1| (s);
- ``time_step_uncertainty`` = gci_coarse(phi at dt / R, phi_1, R, time order 1, Fs 3) |phi_1|;
- ``numerical_uncertainty`` u_num = sqrt(discretisation^2 + roundoff_sd^2 + time_step^2) over
  the parts that exist (a missing part is said in ``numerical_uncertainty_parts``).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from mudflow_cli import __version__
from mudflow_cli.convergence import gci as G
from mudflow_cli.convergence.ladder import Ladder, variant_dp, variant_dt, variant_skin
from mudflow_cli.io.netcdf import CONVENTIONS
from mudflow_cli.io.netcdf import cf_variable as _var
from mudflow_cli.io.netcdf import string_array as _str

KIND = "convergence"
REFERENCES = ("Celik, Ghia, Roache, Freitas, Coleman & Raad (2008), Procedure for estimation and "
              "reporting of uncertainty due to discretization in CFD applications, J. Fluids "
              "Eng. 130, 078001; Roache (1998), Verification and Validation in Computational "
              "Science and Engineering, Hermosa; ASME V&V 20-2009")
RULES = ("observed order only for monotone convergence of the three finest levels with both "
         "differences above noise_threshold; Fs = 1.25 when it lies in [0.5, 2 x formal "
         "order], else 3 (p in the GCI: the smaller of the observed and formal order); no "
         "order: Fs = 3 with the formal order on the two finest levels")
COMBINATION = ("u_num = sqrt((gci |phi_1|)^2 + roundoff_sd^2 + time_step_uncertainty^2), the "
               "GCI half-width taken as is (not divided by a coverage factor)")




STEP_RESOLVED_SINCE = (0, 4, 0)      # mudsph version whose arrivals are resolved to the step


def _version(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(part) for part in str(text).split(".")[:3])
    except ValueError:
        return ()


def arrival_resolution(merged: xr.Dataset, names: list[str], interval: float) -> float:
    """s: the step to which the arrival times of the runs ``names`` (variants) are known: the
    largest mean time step (simulated time / steps) of those runs when every one of them was
    computed by a version that resolves arrivals to the step, else the gauge interval."""
    index = {str(v): i for i, v in enumerate(merged["variant"].values)}
    rows = [index[n] for n in names if n in index]
    versions = (merged["mudsph_version"].values if "mudsph_version" in merged
                else np.full(len(merged["variant"]), ""))
    if not rows or any(_version(versions[i]) < STEP_RESOLVED_SINCE for i in rows):
        return float(interval)
    steps = merged["steps"].values[rows].astype(float)
    sim = merged["simulated_time_s"].values[rows].astype(float)
    ok = (steps > 0) & np.isfinite(sim)
    return float(np.max(sim[ok] / steps[ok])) if ok.any() else float(interval)


def _rows(merged: xr.Dataset, names: list[str], gauges: list[str]):
    """(arrival (len(names), g) with NaN for runs not ok, status, reason, run_id) by variant."""
    index = {str(v): i for i, v in enumerate(merged["variant"].values)}
    arrival = merged["arrival_time"].sel(gauge=gauges).values.astype(float)
    rows = [index[n] for n in names]
    status = [str(merged["status"].values[i]) for i in rows]
    out = arrival[rows]
    out[np.array([s != "ok" for s in status], bool)] = np.nan
    return (out, status, [str(merged["status_reason"].values[i]) for i in rows],
            [str(merged["run_id"].values[i]) for i in rows])


def convergence_dataset(merged: xr.Dataset, ladder: Ladder, case, history: str,
                        formal_order: float = G.DEFAULT_FORMAL_ORDER) -> xr.Dataset:
    """The convergence dataset of a merged ladder campaign (``case``: the base case as run)."""
    gauges = [g.name for g in case.gauges]
    ng = len(gauges)
    interval = float(case.gauge_settings.interval)
    names = ([variant_dp(d) for d in ladder.dps] + [variant_skin(s) for s in ladder.skins]
             + ([variant_dt(ladder.dt_ratio)] if ladder.dt_ratio is not None else []))
    resolution = arrival_resolution(merged, names, interval)
    phi, status, reason, run_ids = _rows(merged, [variant_dp(d) for d in ladder.dps], gauges)
    rep, rep_status, _, rep_ids = _rows(
        merged, [variant_dp(ladder.finest)] + [variant_skin(s) for s in ladder.skins], gauges)
    if ladder.dt_ratio is not None:
        dt_phi, dt_status, dt_reason, dt_id = _rows(merged, [variant_dt(ladder.dt_ratio)], gauges)
        dt_phi, dt_status, dt_reason, dt_id = dt_phi[0], dt_status[0], dt_reason[0], dt_id[0]
        dt_ratio = float(ladder.dt_ratio)
    else:
        dt_phi, dt_status, dt_reason, dt_id = np.full(ng, np.nan), "", "", ""
        dt_ratio = math.nan

    results = []
    roundoff = np.full(ng, np.nan)
    threshold = np.full(ng, np.nan)
    t_gci = np.full(ng, np.nan)
    for k in range(ng):
        roundoff[k] = G.sample_sd(rep[:, k])
        threshold[k] = G.noise_threshold(roundoff[k], resolution)
        if np.isfinite(phi[0, k]):
            results.append(G.grid_convergence(ladder.dps, phi[:, k], formal_order, roundoff[k],
                                              resolution))
        else:                       # the GCI is of the finest level: without it, nothing
            results.append(G.GridConvergence("no-data", *[math.nan] * 7,
                                             "no arrival at the finest dp (not reached, or the "
                                             "run is not ok)"))
        if np.isfinite(dt_phi[k]) and np.isfinite(phi[0, k]):
            t_gci[k] = G.gci_coarse(dt_phi[k], phi[0, k], dt_ratio)
    phi1 = phi[0]
    gci_rel = np.array([r.gci for r in results])
    disc = gci_rel * np.abs(phi1)
    t_unc = t_gci * np.abs(phi1)
    u_num = np.array([G.combine(disc[k], roundoff[k], t_unc[k]) for k in range(ng)])
    u_num[~np.isfinite(phi1)] = np.nan
    parts = []
    for k in range(ng):
        have = [name for name, v in (("discretisation", disc[k]), ("round-off", roundoff[k]),
                                     ("time step", t_unc[k])) if np.isfinite(v)]
        parts.append(" + ".join(have) if have else "none")

    G_ = ("gauge",)
    data = {
        "gauge_x": _var(G_, np.array([g.x for g in case.gauges], float), "m",
                        "gauge position along the bed"),
        "arrival_time": _var(("dp", "gauge"), phi, "s",
                             "front arrival time at each particle spacing (NaN: not reached, or "
                             "the run is not ok)"),
        "run_id": _var(("dp",), _str(run_ids), None, "run id of each level (case sha256[:16])"),
        "status": _var(("dp",), _str(status), None, "run status of each level: ok, unstable, "
                                                    "failed"),
        "status_reason": _var(("dp",), _str(reason), None, "why a level's run is not ok"),
        "observed_order": _var(G_, np.array([r.observed_order for r in results]), "1",
                               "observed order p of the three finest levels (Celik et al. eq. 3; "
                               "NaN: none, see convergence_reason)"),
        "extrapolated_arrival_time": _var(G_, np.array([r.extrapolated for r in results]), "s",
                                          "Richardson-extrapolated arrival time (eq. 4; NaN "
                                          "without an observed order)"),
        "gci": _var(G_, gci_rel, "1", "grid convergence index of the finest level, relative "
                                      "(eq. 5: Fs e_a / (r21^p - 1))"),
        "safety_factor": _var(G_, np.array([r.safety_factor for r in results]), "1",
                              "Fs of the GCI: 1.25 in the asymptotic range, else 3"),
        "gci_order": _var(G_, np.array([r.gci_order for r in results]), "1",
                          "order p used in the GCI"),
        "approximate_relative_error": _var(G_, np.array([r.approximate_error for r in results]),
                                           "1", "e_a = |(phi1 - phi2) / phi1| of the two finest "
                                                "levels"),
        "convergence": _var(G_, _str(r.kind for r in results), None,
                            "monotone, oscillating, diverging, within-noise, two-level or "
                            "no-data"),
        "convergence_reason": _var(G_, _str(r.reason for r in results), None,
                                   "what the ladder shows and why this Fs (or no order)"),
        "discretisation_uncertainty": _var(G_, disc, "s", "gci x |arrival time at the finest "
                                                          "dp|"),
        "roundoff_arrival_time": _var(("repeat", "gauge"), rep, "s",
                                      "arrival time at the finest dp for each Verlet skin "
                                      "(repeat 0 is the finest level itself)"),
        "repeat_run_id": _var(("repeat",), _str(rep_ids), None, "run id of each repeat"),
        "repeat_status": _var(("repeat",), _str(rep_status), None, "run status of each repeat"),
        "roundoff_sd": _var(G_, roundoff, "s", "sample sd of the repeats' arrival times "
                                               "(round-off; NaN with fewer than two)"),
        "noise_threshold": _var(G_, threshold, "s", "differences between levels up to this are "
                                                    "not resolved: max(2 sqrt(2) roundoff_sd, "
                                                    "arrival resolution)"),
        "time_step_arrival_time": _var(G_, dt_phi, "s", "arrival time at the finest dp with "
                                                        "the time step divided by dt_ratio"),
        "time_step_gci": _var(G_, t_gci, "1", "two-level GCI of the time step, relative to the "
                                              "finest level (Fs 3, first order, coarse level)"),
        "time_step_uncertainty": _var(G_, t_unc, "s", "time_step_gci x |arrival time at the "
                                                      "finest dp|"),
        "numerical_uncertainty": _var(G_, u_num, "s", "combined numerical uncertainty u_num of "
                                                      "the arrival time at the finest dp"),
        "numerical_uncertainty_parts": _var(G_, _str(parts), None, "the parts u_num combines"),
    }
    coords = {
        "dp": ("dp", np.asarray(ladder.dps, float), {"units": "m",
                                                     "long_name": "initial particle spacing"}),
        "gauge": ("gauge", _str(gauges), {"long_name": "gauge name", "units": "1",
                                          "cf_role": "timeseries_id"}),
        "neighbour_skin": ("repeat", np.asarray(ladder.skin_values, float),
                           {"units": "1", "long_name": "Verlet skin of the repeat, a fraction "
                                                       "of the support 2h"}),
    }
    attrs = {
        "Conventions": CONVENTIONS,
        "title": f"mudsph convergence of {case.case.name}",
        "source": f"mudsph {__version__} (SPH, Pasculli et al.)",
        "history": history,
        "references": REFERENCES,
        "mudsph_kind": KIND,
        "mudsph_version": __version__,
        "case_name": case.case.name,
        "case_toml": str(merged["case_toml"].values[list(merged["variant"].values).index(
            variant_dp(ladder.finest))]),
        "finest_run_id": run_ids[0],
        "finest_dp_m": float(ladder.finest),
        "base_case": str(merged.attrs.get("base_case", "")),
        "campaign_toml": str(merged.attrs.get("campaign_toml", "")),
        "formal_order": float(formal_order),
        "time_formal_order": G.TIME_FORMAL_ORDER,
        "dt_ratio": 0.0 if math.isnan(dt_ratio) else dt_ratio,
        "time_step_run_id": dt_id,
        "time_step_status": dt_status,
        "time_step_status_reason": dt_reason,
        "repeats": len(ladder.skin_values),
        "gauge_interval_s": interval,
        "arrival_resolution_s": resolution,
        "gci_rules": RULES,
        "numerical_uncertainty_combination": COMBINATION,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _ms(x: float) -> str:
    if not np.isfinite(x):
        return "-"
    return f"{1e3 * x:.3g} ms" if abs(x) >= 1e-6 else "< 0.001 ms"


def advice(ds: xr.Dataset, k: int) -> str:
    """What would bring gauge k into the asymptotic range (empty when it is there)."""
    kind = str(ds["convergence"].values[k])
    dps = ds["dp"].values
    finer = float(f"{dps[0] / (dps[1] / dps[0]):.3g}") if dps.size > 1 else math.nan
    fs = float(ds["safety_factor"].values[k])
    if kind == "monotone" and fs == G.FS_ASYMPTOTIC:
        return ""
    if kind == "monotone" and not np.isfinite(float(ds["roundoff_sd"].values[k])):
        return ("repeats at the finest level (--skins 3) would tell whether these steps are "
                "larger than the round-off scatter")
    resolution = float(ds.attrs.get("arrival_resolution_s", ds.attrs["gauge_interval_s"]))
    by_step = resolution < float(ds.attrs["gauge_interval_s"])
    if kind == "monotone":
        return (f"a finer level (dp = {finer:g} m) would show whether p settles in the range")
    if kind == "oscillating":
        return (f"a finer level (dp = {finer:g} m) would show whether the oscillation dies out")
    if kind == "diverging":
        return (f"the coarse levels are outside the asymptotic range: drop the coarsest and add "
                f"a finer level (dp = {finer:g} m)")
    if kind == "within-noise":
        return ("a step between levels is not larger than the runs' scatter or the gauge "
                "sampling: a larger ratio (coarser levels) makes the discretisation error "
                "visible, more --skins pin the scatter down"
                + ("" if by_step else ", a finer gauge_settings.interval (now "
                   f"{resolution:g} s) resolves smaller steps") + "; where only the finest step is "
                "small, the finest level is converged to within that")
    if kind == "two-level":
        return f"a third level (e.g. dp = {finer:g} m) would give an observed order"
    return "the ladder has fewer than two levels with an arrival here"


def summary_lines(ds: xr.Dataset) -> list[str]:
    """The per-gauge report ``mudsph convergence`` prints."""
    dps = ds["dp"].values
    lines = [f"{ds.attrs['case_name']}: dp {', '.join(f'{1e3 * d:g}' for d in dps)} mm, "
             f"{ds.attrs['repeats']} run(s) at the finest dp"
             + (f", dt / {ds.attrs['dt_ratio']:g} there" if ds.attrs["dt_ratio"] else "")
             + f", formal order {ds.attrs['formal_order']:g}"]
    for i, s in enumerate(ds["status"].values):
        if s != "ok":
            lines.append(f"  dp {dps[i]:g} m: {s} ({ds['status_reason'].values[i]}): left out")
    outside = []
    for k, g in enumerate(ds["gauge"].values):
        t = ds["arrival_time"].values[:, k]
        times = " / ".join("-" if not np.isfinite(x) else f"{x:.4g}" for x in t)
        p = float(ds["observed_order"].values[k])
        lines.append(f"{g}: {times} s")
        ext = float(ds["extrapolated_arrival_time"].values[k])
        gci = float(ds["gci"].values[k])
        lines.append(f"  {ds['convergence_reason'].values[k]}")
        lines.append(
            f"  p = {p:.3g}" if np.isfinite(p) else "  p: none")
        lines[-1] += (f", extrapolated {ext:.4g} s" if np.isfinite(ext) else "")
        lines[-1] += (f", GCI {100 * gci:.3g} % (Fs {ds['safety_factor'].values[k]:g}) = "
                      f"{_ms(ds['discretisation_uncertainty'].values[k])}" if np.isfinite(gci)
                      else ", GCI: none")
        tdt = float(ds["time_step_arrival_time"].values[k])
        unresolved = (np.isfinite(tdt) and np.isfinite(t[0])
                      and abs(tdt - t[0]) <= float(ds["noise_threshold"].values[k]))
        lines.append(f"  round-off sd {_ms(ds['roundoff_sd'].values[k])}"
                     + (f", time step (dt / {ds.attrs['dt_ratio']:g}: {tdt:.4g} s"
                        + (", a change within the scatter or sampling" if unresolved else "")
                        + f") {_ms(ds['time_step_uncertainty'].values[k])}"
                        if ds.attrs["dt_ratio"] else ", time step: not run (--dt-ratio 2)")
                     + f"; u_num {_ms(ds['numerical_uncertainty'].values[k])}"
                     + (f" ({100 * ds['numerical_uncertainty'].values[k] / t[0]:.2g} %)"
                        if np.isfinite(t[0]) and np.isfinite(ds['numerical_uncertainty'].values[k])
                        else ""))
        need = advice(ds, k)
        if need:
            outside.append(str(g))
            lines.append(f"  NOT in the asymptotic range: {need}")
    if outside:
        lines.append(f"not in the asymptotic range at {', '.join(outside)}: their GCI is a "
                     "two-level or Fs = 3 estimate, no converged value is claimed there")
    else:
        lines.append("every gauge is in the asymptotic range (monotone, Fs = 1.25)")
    return lines
