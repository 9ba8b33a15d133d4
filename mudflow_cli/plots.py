"""The paper's figures as PNG (Pasculli et al., Figs. 2-6), drawn with matplotlib's Agg backend.

Each function takes an in-memory dataset (architecture.md: run, merged campaign or scored
dataset), saves a PNG at ``path`` and returns the matplotlib Figure (closed from pyplot's
registry, so batch use does not leak figures). A run whose status is not "ok" (unstable, failed)
is never drawn like a result: grey dashed line, hatched bars, a hatched heat-map cell holding its
status, each with a legend entry (docs/scoring.md, "Runs that are not ok").
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402
from mpl_toolkits.axes_grid1 import make_axes_locatable  # noqa: E402

from mudflow_cli import scoring  # noqa: E402
from mudflow_cli.errors import UserError  # noqa: E402
from mudflow_cli.io.atomic import atomic_target  # noqa: E402

PRESSURE_LEVELS = 10
NOT_OK_HATCH = "//"
NOT_OK_COLOR = "0.45"        # grey: lines and hatching of runs that are not ok


def _save(fig, path) -> None:
    """PNG written atomically (io/atomic.py); the output folder must be a folder."""
    path = Path(path)
    if path.parent.exists() and not path.parent.is_dir():
        raise UserError(f"{path.parent}: expected a folder for the figures, got a file")
    with atomic_target(path) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)


def _runs(ds: xr.Dataset) -> list[tuple[str, xr.Dataset]]:
    """(label, one-run view) for every run of a run or campaign dataset."""
    if scoring.is_campaign(ds):
        return [(scoring.run_label(ds, i), ds.isel(run=i)) for i in range(ds.sizes["run"])]
    return [(scoring.run_label(ds, 0), ds)]


def _not_ok_label(label: str, status: str) -> str:
    """A run's label, with its status when it is not ok: ``tau_c=13.3 [unstable]``."""
    return label if status == "ok" else f"{label} [{status}]"


def _not_ok_patch(statuses) -> Patch:
    """Legend entry for the hatching of runs that are not ok, naming their statuses."""
    kinds = ", ".join(dict.fromkeys(s for s in statuses if s != "ok"))
    return Patch(facecolor="white", edgecolor=NOT_OK_COLOR, hatch=NOT_OK_HATCH,
                 label=f"run not ok ({kinds}): not a result")


def _title_suffix(ds: xr.Dataset) -> str:
    return str(ds.attrs.get("campaign_name") or ds.attrs.get("case_name") or "")


def plot_arrival_times(ds: xr.Dataset, obs, path):
    """Front arrival time (s) against gauge position (m) for every run (Figs. 2 and 3).

    ``obs`` is None or has ``arrival_time`` (gauge -> mu_k, s) and ``relative_sigma``; it is
    drawn as black squares with +-sigma_k = s mu_k error bars. One line per run; gauges a run
    never reached are left out of its line. A run that is not ok is a grey dashed line with
    hollow markers, its status in its legend label.
    """
    gx_all = np.asarray(ds["gauge_x"].values, dtype=float)
    gx = np.nanmax(gx_all, axis=0) if gx_all.ndim == 2 else gx_all  # (run, gauge) if they differ
    names = scoring.gauge_names(ds)
    fig, ax = plt.subplots(figsize=(9.5, 4.5))
    for (label, run), status in zip(_runs(ds), scoring.run_statuses(ds)):
        t = np.asarray(run["arrival_time"].values, dtype=float)
        x = np.asarray(run["gauge_x"].values, dtype=float)
        ok = np.isfinite(t) & np.isfinite(x)
        style = {} if status == "ok" else {"color": NOT_OK_COLOR, "linestyle": "--",
                                           "markerfacecolor": "none"}
        ax.plot(x[ok], t[ok], marker="o", label=_not_ok_label(label, status), gid="run", **style)
    if obs is not None:
        mu = scoring.with_arrival_mu(obs.arrival_time, ds)
        s = obs.relative_sigma if getattr(obs, "relative_sigma", None) else scoring.DEFAULT_RELATIVE_SIGMA
        ok = np.isfinite(mu)
        kind = "reference run" if getattr(obs, "kind", "observed") == "reference" else "observed"
        ax.errorbar(gx[ok], mu[ok], yerr=s * mu[ok], fmt="s", color="black", capsize=4,
                    label=f"{kind} mean ± {s:g}·μ", zorder=5, gid="observed")
    for x, name in zip(gx, names):
        ax.axvline(x, color="0.85", lw=0.8, zorder=0)
        ax.annotate(name, (x, 1.0), xycoords=("data", "axes fraction"), ha="center", va="bottom",
                    fontsize=8)
    ax.set_xlabel("gauge position along the bed from the gate [m]")
    ax.set_ylabel("front arrival time [s]")
    ax.set_title(f"Front arrival times {_title_suffix(ds)}".strip(), pad=14)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    _save(fig, path)
    return fig


def plot_performance_bars(scored: xr.Dataset, path):
    """Grouped bars of I_N,k (eq. 11): one group per run, one bar per scored gauge (Figs. 4, 5).

    Runs are in the dataset's order; a gauge never reached has a zero bar marked "n.r.". The
    bars of a run that is not ok are hatched and faded, its tick label carries its status.
    """
    if "performance_index" not in scored:
        raise UserError("dataset: performance_index: expected a scored dataset, got none (run `mudsph score`)")
    index = scored["performance_index"]
    reached = scored["reached"]
    if not scoring.is_campaign(scored):
        index, reached = index.expand_dims(run=1), reached.expand_dims(run=1)
    values = np.asarray(index.transpose("run", "gauge").values, dtype=float)
    hit = np.asarray(reached.transpose("run", "gauge").values, dtype=bool)
    names = scoring.gauge_names(scored)
    cols = [j for j in range(len(names)) if np.isfinite(values[:, j]).any()]
    statuses = scoring.run_statuses(scored)
    labels = [_not_ok_label(label, st) for (label, _), st in zip(_runs(scored), statuses)]
    nrun, ng = len(labels), len(cols)
    width = 0.8 / max(ng, 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * nrun + 2), 4.5))
    x = np.arange(nrun)
    for k, j in enumerate(cols):
        pos = x - 0.4 + width * (k + 0.5)
        bars = ax.bar(pos, values[:, j], width, label=names[j], gid=f"bars-{names[j]}")
        for bar, status in zip(bars.patches, statuses):
            if status != "ok":
                bar.set(hatch=NOT_OK_HATCH, alpha=0.45, edgecolor=NOT_OK_COLOR)
        for p, ok in zip(pos, hit[:, j]):
            if not ok:
                ax.text(p, 0.02, "n.r.", ha="center", va="bottom", fontsize=7, rotation=90)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("performance index $I_{N,k}$ [-]")
    s = scored.attrs.get("score_relative_sigma", scoring.DEFAULT_RELATIVE_SIGMA)
    ax.set_title(f"Performance index, eq. (11), s = {float(s):g} ({scored.attrs.get('score_observations_kind', '')})")
    handles, names_shown = ax.get_legend_handles_labels()
    if any(st != "ok" for st in statuses):
        handles.append(_not_ok_patch(statuses))
        names_shown.append(handles[-1].get_label())
    ax.legend(handles, names_shown, title="gauge", fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    return fig


def heatmap_axes(scored: xr.Dataset) -> tuple[str, str] | None:
    """The two swept coordinates of a 2-parameter grid, or None if the dataset is not one."""
    names = [n for n in scoring.swept_coords(scored)
             if np.issubdtype(scored[n].values.dtype, np.number)]
    return (names[0], names[1]) if len(names) == 2 and len(scoring.swept_coords(scored)) == 2 else None


def plot_index_heatmap(scored: xr.Dataset, path):
    """Heat map of the mean performance index over a 2-parameter grid, values in the cells.

    One panel per variant. Grid points without a run are left blank; a run that is not ok has no
    colour but a hatched cell with its status written in it, and a legend entry.
    """
    axes_names = heatmap_axes(scored)
    if axes_names is None or "performance_index_mean" not in scored:
        raise UserError("dataset: expected a scored campaign with exactly two numeric swept "
                        f"coordinates, got {scoring.swept_coords(scored) or 'none'}")
    a, b = axes_names
    va, vb = np.unique(scored[a].values), np.unique(scored[b].values)
    variants = ([str(v) for v in dict.fromkeys(scored["variant"].values)]
                if "variant" in scored.coords else [""])
    fig, axs = plt.subplots(1, len(variants), figsize=(5.2 * len(variants), 4.4), squeeze=False)
    mean = scored["performance_index_mean"].values
    statuses = scoring.run_statuses(scored)
    image = None
    for ax, variant in zip(axs[0], variants):
        grid = np.full((len(vb), len(va)), np.nan)
        not_ok = {}
        for i in range(scored.sizes["run"]):
            if "variant" in scored.coords and str(scored["variant"].values[i]) != variant:
                continue
            ia = int(np.searchsorted(va, scored[a].values[i]))
            ib = int(np.searchsorted(vb, scored[b].values[i]))
            if statuses[i] == "ok":
                grid[ib, ia] = mean[i]
            else:
                not_ok[(ib, ia)] = statuses[i]
        image = ax.imshow(grid, origin="lower", cmap="viridis", vmin=0, vmax=1, aspect="auto")
        for (ib, ia), status in not_ok.items():
            ax.add_patch(Rectangle((ia - 0.5, ib - 0.5), 1, 1, fill=False, hatch=NOT_OK_HATCH,
                                   edgecolor=NOT_OK_COLOR, linewidth=0, gid="not-ok"))
            ax.text(ia, ib, status, ha="center", va="center", color="black", fontsize=9,
                    bbox={"facecolor": "white", "edgecolor": "none", "pad": 1.5}, gid="status")
        if not_ok:
            ax.legend(handles=[_not_ok_patch(not_ok.values())], fontsize=7, loc="upper center",
                      bbox_to_anchor=(0.5, -0.14), frameon=False)
        for ib in range(len(vb)):
            for ia in range(len(va)):
                if np.isfinite(grid[ib, ia]):
                    color = "black" if grid[ib, ia] > 0.6 else "white"
                    ax.text(ia, ib, f"{grid[ib, ia]:.2f}", ha="center", va="center", color=color,
                            gid="cell")
        ax.set_xticks(range(len(va)), [f"{v:g}" for v in va])
        ax.set_yticks(range(len(vb)), [f"{v:g}" for v in vb])
        ax.set_xlabel(_axis_label(scored, a))
        ax.set_ylabel(_axis_label(scored, b))
        ax.set_title(f"mean $I_{{N,k}}${' - ' + variant if variant else ''}")
    fig.colorbar(image, ax=list(axs[0]), label="mean performance index [-]")
    fig.suptitle(f"Mean performance index over the grid {_title_suffix(scored)}".strip())
    _save(fig, path)
    return fig


def _axis_label(ds: xr.Dataset, name: str) -> str:
    units = ds[name].attrs.get("units") or ds[name].attrs.get("mudsph_units")  # K: Pa s^n
    long = ds[name].attrs.get("mudsph_key") or ds[name].attrs.get("long_name", name)
    return f"{long} [{units}]" if units else str(long)


def has_snapshots(ds: xr.Dataset) -> bool:
    return all(n in ds for n in ("particle_x", "particle_y", "particle_pressure"))


def plot_pressure_snapshot(ds: xr.Dataset, time: float | None, path, levels: int = PRESSURE_LEVELS):
    """Fluid particles coloured by pressure (Pa) with ``levels`` iso-pressure lines (Fig. 6),
    at the snapshot nearest ``time`` (s; None = the last one). Bed-aligned frame."""
    if not has_snapshots(ds):
        raise UserError("dataset: particle_pressure: expected particle snapshots (set "
                        "output.snapshot_interval > 0 in the case), got none")
    times = np.asarray(ds["snapshot_time"].values, dtype=float)
    k = len(times) - 1 if time is None else int(np.nanargmin(np.abs(times - time)))
    x = np.asarray(ds["particle_x"].isel(snapshot=k).values, dtype=float)
    y = np.asarray(ds["particle_y"].isel(snapshot=k).values, dtype=float)
    p = np.asarray(ds["particle_pressure"].isel(snapshot=k).values, dtype=float)
    live = np.isfinite(x) & np.isfinite(y) & np.isfinite(p)
    x, y, p = x[live], y[live], p[live]
    if len(x) < 3:
        raise UserError(f"dataset: particle_pressure: expected at least 3 fluid particles at "
                        f"t = {times[k]:g} s, got {len(x)}")
    aspect = (np.ptp(y) + 1e-9) / (np.ptp(x) + 1e-9)
    fig, ax = plt.subplots(figsize=(9.0, float(np.clip(8.0 * aspect + 1.4, 2.6, 7.0))))
    sc = ax.scatter(x, y, c=p, s=4, cmap="jet", linewidths=0, gid="particles")
    tri = Triangulation(x, y)
    # mask triangles that span gaps (free surface concavities, separated blobs)
    ex, ey = x[tri.triangles], y[tri.triangles]
    edge = np.max(np.hypot(ex - np.roll(ex, 1, axis=1), ey - np.roll(ey, 1, axis=1)), axis=1)
    dp = float(ds.attrs.get("dp_m", np.median(edge)))
    mask = edge > 2.5 * dp
    if not mask.all():
        tri.set_mask(mask)
    lo, hi = float(np.min(p)), float(np.max(p))
    cs = None
    if hi > lo:
        cs = ax.tricontour(tri, p, levels=np.linspace(lo, hi, levels + 2)[1:-1], colors="k",
                           linewidths=0.6)
        ax.clabel(cs, fontsize=6, fmt="%.0f")
    ax.set_aspect("equal")
    cax = make_axes_locatable(ax).append_axes("right", size="2.5%", pad=0.1)
    fig.colorbar(sc, cax=cax, label="pressure [Pa]")
    ax.set_xlabel("x along the bed from the gate [m]")
    ax.set_ylabel("y normal to the bed [m]")
    ax.set_title(f"Pressure at t = {times[k]:.3f} s {_title_suffix(ds)}".strip())
    fig.tight_layout()
    _save(fig, path)
    fig.mudsph_contours = cs  # for tests and callers: the iso-pressure ContourSet (or None)
    return fig


def write_all(ds: xr.Dataset, out_dir, obs=None, time: float | None = None) -> list[Path]:
    """Write every figure that applies to ``ds`` into ``out_dir``; return the paths.

    Arrival times always; performance bars if the dataset is scored; the heat map if it is a
    scored 2-parameter grid; the pressure snapshot if it has particle snapshots.
    """
    out = Path(out_dir)
    written = []
    if obs is None:
        mu = scoring.scored_mu(ds)
        if mu:
            sigma = ds.attrs.get("score_relative_sigma", ds.attrs.get("observations_relative_sigma"))
            obs = scoring.ScoreObservations(
                kind=ds.attrs.get("score_observations_kind", "observed"),
                source=ds.attrs.get("score_observations_source", ""), arrival_time=mu,
                relative_sigma=None if sigma is None else float(sigma))
    if obs is not None and "score_relative_sigma" in ds.attrs:  # draw the sigma that was scored
        obs = scoring.ScoreObservations(
            kind=getattr(obs, "kind", "observed"), source=str(obs.source),
            arrival_time=dict(obs.arrival_time), relative_sigma=float(ds.attrs["score_relative_sigma"]))
    plot_arrival_times(ds, obs, out / "arrival_times.png")
    written.append(out / "arrival_times.png")
    if "performance_index" in ds:
        plot_performance_bars(ds, out / "performance_index.png")
        written.append(out / "performance_index.png")
        if heatmap_axes(ds) is not None:
            plot_index_heatmap(ds, out / "performance_heatmap.png")
            written.append(out / "performance_heatmap.png")
    if has_snapshots(ds):
        plot_pressure_snapshot(ds, time, out / "pressure_snapshot.png")
        written.append(out / "pressure_snapshot.png")
    return written
