"""The paper's figures: each writes a PNG and draws exactly the expected artists."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.image import AxesImage

from mudflow_cli import plots, scoring
from mudflow_cli.errors import UserError

_spec = importlib.util.spec_from_file_location("_scoring_builders", Path(__file__).with_name("test_scoring.py"))
builders = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("_scoring_builders", builders)
_spec.loader.exec_module(builders)

PNG = b"\x89PNG\r\n\x1a\n"


def is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG


def scored_campaign(drop=None):
    arrival = np.array([[1.0, 2.1, 3.3]] * 9) * np.linspace(0.8, 1.2, 9)[:, None]
    arrival[4, 2] = np.nan
    arrival[7, 1] = np.nan
    ds = builders.make_campaign(arrival=arrival)
    if drop is not None:
        ds = ds.isel(run=[i for i in range(9) if i != drop])
    return scoring.score_dataset(ds, builders.obs({"G1": 1.0, "G2": 2.1, "G3": 3.3}))


def test_arrival_times(tmp_path):
    ds = scored_campaign()
    o = builders.obs({"G1": 1.0, "G3": 3.3}, sigma=0.1)
    fig = plots.plot_arrival_times(ds, o, tmp_path / "a.png")
    assert is_png(tmp_path / "a.png")
    ax = fig.axes[0]
    runs = [line for line in ax.get_lines() if line.get_gid() == "run"]
    assert len(runs) == 9
    arrival = ds["arrival_time"].values
    for i, line in enumerate(runs):
        ok = np.isfinite(arrival[i])
        np.testing.assert_array_equal(line.get_xdata(), np.array(builders.GAUGE_X)[ok])
        np.testing.assert_array_equal(line.get_ydata(), arrival[i][ok])
    assert sum(len(line.get_xdata()) for line in runs) == 27 - 2
    # observed means with +-sigma bars at the two observed gauges
    obs_line = [c for c in ax.containers if c.get_label().startswith("observed")][0]
    mean_line, caps, bars = obs_line.lines
    np.testing.assert_array_equal(mean_line.get_ydata(), [1.0, 3.3])
    segs = bars[0].get_segments()
    np.testing.assert_allclose([s[:, 1] for s in segs], [[0.9, 1.1], [3.3 * 0.9, 3.3 * 1.1]], rtol=1e-12)
    assert ax.get_xlabel().endswith("[m]") and ax.get_ylabel().endswith("[s]") and ax.get_title()
    assert ax.get_legend() is not None


def test_arrival_times_without_observations(tmp_path):
    fig = plots.plot_arrival_times(builders.make_run(), None, tmp_path / "a.png")
    assert is_png(tmp_path / "a.png")
    assert len(fig.axes[0].containers) == 0
    assert len([line for line in fig.axes[0].get_lines() if line.get_gid() == "run"]) == 1


def test_performance_bars(tmp_path):
    scored = scored_campaign()
    fig = plots.plot_performance_bars(scored, tmp_path / "b.png")
    assert is_png(tmp_path / "b.png")
    ax = fig.axes[0]
    containers = ax.containers
    assert [c.get_label() for c in containers] == ["G1", "G2", "G3"]
    assert sum(len(c.patches) for c in containers) == 9 * 3
    for j, c in enumerate(containers):
        heights = [p.get_height() for p in c.patches]
        np.testing.assert_allclose(heights, scored["performance_index"].values[:, j], rtol=1e-12)
    assert sum(t.get_text() == "n.r." for t in ax.texts) == 2
    assert [t.get_text() for t in ax.get_xticklabels()] == [scoring.run_label(scored, i) for i in range(9)]
    assert "I_{N,k}" in ax.get_ylabel() and ax.get_legend() is not None


def test_performance_bars_skip_unobserved_gauges(tmp_path):
    ds = builders.make_run(arrival=(1.0, 2.0, 3.0))
    scored = scoring.score_dataset(ds, builders.obs({"G2": 2.2}))
    fig = plots.plot_performance_bars(scored, tmp_path / "b.png")
    (c,) = fig.axes[0].containers
    assert c.get_label() == "G2" and len(c.patches) == 1
    assert c.patches[0].get_height() == pytest.approx(builders.eq11(2.0, 2.2))
    with pytest.raises(UserError):
        plots.plot_performance_bars(ds, tmp_path / "c.png")


def test_index_heatmap(tmp_path):
    scored = scored_campaign(drop=2)  # one grid point without a run: a blank cell
    fig = plots.plot_index_heatmap(scored, tmp_path / "c.png")
    assert is_png(tmp_path / "c.png")
    ax = fig.axes[0]
    (image,) = [a for a in ax.get_children() if isinstance(a, AxesImage)]
    grid = image.get_array()
    assert grid.shape == (3, 3)  # consistency (rows) x yield_stress (columns)
    cells = [t for t in ax.texts if t.get_gid() == "cell"]
    assert len(cells) == 8
    assert math.isnan(float(np.ma.filled(grid, np.nan)[2, 0]))  # run 2: tau_c = 13.3, K = 4.55
    for i in range(scored.sizes["run"]):
        ia = builders.TAU.index(float(scored["yield_stress"].values[i]))
        ib = builders.K.index(float(scored["consistency"].values[i]))
        mean = float(scored["performance_index_mean"].values[i])
        assert float(grid[ib, ia]) == pytest.approx(mean, rel=1e-12)
        (text,) = [t for t in cells if t.get_position() == (ia, ib)]
        assert text.get_text() == f"{mean:.2f}"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["13.3", "19", "24.7"]
    assert ax.get_xlabel() == "yield stress [Pa]" and ax.get_ylabel() == "consistency [Pa s^n]"
    assert any(a.get_label() == "<colorbar>" for a in fig.axes)


def test_index_heatmap_per_variant(tmp_path):
    ds = builders.make_campaign(variants=["a"] * 9).isel(run=slice(0, 4))
    ds = ds.assign_coords(variant=("run", ["a", "a", "b", "b"]))
    scored = scoring.score_dataset(ds, builders.obs({"G1": 1.0}))
    fig = plots.plot_index_heatmap(scored, tmp_path / "v.png")
    panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    assert len(panels) == 2
    assert sum(t.get_gid() == "cell" for a in panels for t in a.texts) == 4


def test_heatmap_needs_two_swept_coordinates(tmp_path):
    scored = scored_campaign().drop_vars("consistency")
    assert plots.heatmap_axes(scored) is None
    with pytest.raises(UserError):
        plots.plot_index_heatmap(scored, tmp_path / "x.png")


def test_pressure_snapshot(tmp_path):
    ds = builders.make_run(snapshots=True)
    fig = plots.plot_pressure_snapshot(ds, 0.29, tmp_path / "p.png", levels=7)
    assert is_png(tmp_path / "p.png")
    ax = fig.axes[0]
    (points,) = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert points.get_offsets().shape == (120 - 5, 2)  # nearest snapshot t = 0.3 s, 5 removed
    np.testing.assert_allclose(points.get_array(), ds["particle_pressure"].values[2, 5:], rtol=1e-12)
    assert "0.300" in ax.get_title()
    cs = fig.mudsph_contours
    assert len(cs.levels) == 7
    p = ds["particle_pressure"].values[2, 5:]
    assert cs.levels.min() > p.min() and cs.levels.max() < p.max()
    assert any("pressure [Pa]" == a.get_ylabel() for a in fig.axes)
    # nearest to 0.12 s is the first snapshot, with all 120 particles
    fig = plots.plot_pressure_snapshot(ds, 0.12, tmp_path / "q.png")
    (points,) = [c for c in fig.axes[0].collections if isinstance(c, PathCollection)]
    assert points.get_offsets().shape == (120, 2) and "0.100" in fig.axes[0].get_title()
    assert len(fig.mudsph_contours.levels) == plots.PRESSURE_LEVELS


def test_pressure_snapshot_needs_particles(tmp_path):
    with pytest.raises(UserError, match="snapshot"):
        plots.plot_pressure_snapshot(builders.make_run(), None, tmp_path / "p.png")
    assert not (tmp_path / "p.png").exists()


def test_write_all(tmp_path):
    files = plots.write_all(scored_campaign(), tmp_path / "camp")
    assert [f.name for f in files] == ["arrival_times.png", "depth_histories.png",
                                       "performance_index.png", "performance_heatmap.png"]
    assert all(is_png(f) for f in files)
    run = builders.make_run(snapshots=True)
    files = plots.write_all(run, tmp_path / "run")
    assert [f.name for f in files] == ["arrival_times.png", "depth_histories.png",
                                       "pressure_snapshot.png", "velocity_field.png",
                                       "velocity_field.gif"]
    files = plots.write_all(with_histories(run), tmp_path / "run2", field="viscosity",
                            animation=False)
    assert [f.name for f in files] == ["arrival_times.png", "depth_histories.png", "front.png",
                                       "pressure_snapshot.png", "viscosity_field.png"]
    with pytest.raises(UserError, match="--field"):
        plots.write_all(run, tmp_path / "run3", field="vorticity")
    # a reference-scored dataset recovers mu_k from its reference run for Fig. 2
    ds = builders.make_campaign()
    scored = scoring.score_dataset(ds, scoring.observations_from_reference(ds, "3"))
    assert scoring.scored_mu(scored) == {g: float(v) for g, v in zip(builders.GAUGES, ds["arrival_time"].values[3])}


def test_plot_command(tmp_path, capsys):
    pytest.importorskip("mudflow_cli.io.netcdf")
    from mudflow_cli.commands.plot import plot

    src = tmp_path / "run.nc"
    builders.make_run(snapshots=True, observed=[1.0, 2.0, 3.0]).to_netcdf(src)
    plot(src, output=tmp_path / "figs", time=0.2)
    out = capsys.readouterr().out
    names = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert names == ["arrival_times.png", "depth_histories.png", "performance_index.png",
                     "pressure_snapshot.png", "velocity_field.gif", "velocity_field.png"]
    assert out.count("wrote ") == 6
    plot(src, output=tmp_path / "f2", field="pressure", times="0.1,0.3", animation=False)
    assert not (tmp_path / "f2" / "pressure_field.gif").exists()
    assert (tmp_path / "f2" / "pressure_field.png").is_file()
    with pytest.raises(UserError, match="--times"):
        plot(src, output=tmp_path / "f3", times="0.1,abc")
    with pytest.raises(UserError, match="--field"):
        plot(src, output=tmp_path / "f3", field="vorticity")


# --------------------------------------------------------------------------- runs that are not ok

NOT_OK = {4: "unstable", 7: "failed"}       # run 4: tau_c = 19, K = 3.5 (the nominal point)


def not_ok_campaign():
    """`scored_campaign` with run 4 unstable and run 7 failed (status from the merged dataset)."""
    scored = scored_campaign()
    status = ["ok"] * 9
    for i, s in NOT_OK.items():
        status[i] = s
    scored["status"] = ("run", np.array(status))
    return scored


def test_arrival_times_draw_runs_that_are_not_ok_grey_and_dashed(tmp_path):
    from matplotlib.colors import to_rgba

    ds = not_ok_campaign()
    fig = plots.plot_arrival_times(ds, None, tmp_path / "a.png")
    ax = fig.axes[0]
    runs = [line for line in ax.get_lines() if line.get_gid() == "run"]
    assert len(runs) == 9
    for i, line in enumerate(runs):
        label = scoring.run_label(ds, i)
        if i in NOT_OK:
            assert line.get_linestyle() == "--" and line.get_markerfacecolor() == "none"
            assert to_rgba(line.get_color()) == to_rgba(plots.NOT_OK_COLOR)
            assert line.get_label() == f"{label} [{NOT_OK[i]}]"
        else:
            assert line.get_linestyle() == "-" and line.get_label() == label
            assert to_rgba(line.get_color()) != to_rgba(plots.NOT_OK_COLOR)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"{scoring.run_label(ds, 4)} [unstable]" in legend
    assert f"{scoring.run_label(ds, 7)} [failed]" in legend


def test_an_unstable_single_run_is_dashed(tmp_path):
    run = builders.make_run()
    run.attrs["status"] = "unstable"
    fig = plots.plot_arrival_times(run, None, tmp_path / "a.png")
    (line,) = [line for line in fig.axes[0].get_lines() if line.get_gid() == "run"]
    assert line.get_linestyle() == "--" and line.get_label() == "synthetic [unstable]"


def test_performance_bars_hatch_runs_that_are_not_ok(tmp_path):
    ds = not_ok_campaign()
    fig = plots.plot_performance_bars(ds, tmp_path / "b.png")
    ax = fig.axes[0]
    for c in ax.containers:
        assert [p.get_hatch() for p in c.patches] == [
            plots.NOT_OK_HATCH if i in NOT_OK else None for i in range(9)]
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks[4] == f"{scoring.run_label(ds, 4)} [unstable]"
    assert ticks[7] == f"{scoring.run_label(ds, 7)} [failed]"
    assert ticks[0] == scoring.run_label(ds, 0)
    legend = ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == [
        "G1", "G2", "G3", "run not ok (unstable, failed): not a result"]
    assert legend.legend_handles[-1].get_hatch() == plots.NOT_OK_HATCH


def test_heatmap_cells_of_runs_that_are_not_ok_are_hatched_with_their_status(tmp_path):
    ds = not_ok_campaign()
    fig = plots.plot_index_heatmap(ds, tmp_path / "c.png")
    assert is_png(tmp_path / "c.png")
    ax = fig.axes[0]
    (image,) = [a for a in ax.get_children() if isinstance(a, AxesImage)]
    grid = np.ma.filled(image.get_array(), np.nan)
    cells = {t.get_position(): t.get_text() for t in ax.texts if t.get_gid() == "cell"}
    status = {t.get_position(): t.get_text() for t in ax.texts if t.get_gid() == "status"}
    hatched = {(p.get_x() + 0.5, p.get_y() + 0.5): p.get_hatch()
               for p in ax.patches if p.get_gid() == "not-ok"}
    assert len(cells) == 7 and len(status) == 2 and len(hatched) == 2
    for i in range(9):
        ia = builders.TAU.index(float(ds["yield_stress"].values[i]))
        ib = builders.K.index(float(ds["consistency"].values[i]))
        if i in NOT_OK:                           # no colour, no value: hatching and the status
            assert math.isnan(grid[ib, ia]) and (ia, ib) not in cells
            assert status[(ia, ib)] == NOT_OK[i] and hatched[(ia, ib)] == plots.NOT_OK_HATCH
        else:
            assert grid[ib, ia] == pytest.approx(float(ds["performance_index_mean"].values[i]))
    (text,) = ax.get_legend().get_texts()
    assert text.get_text() == "run not ok (unstable, failed): not a result"


def test_all_ok_figures_have_no_not_ok_marks(tmp_path):
    ds = scored_campaign()
    bars = plots.plot_performance_bars(ds, tmp_path / "b.png").axes[0]
    assert all(p.get_hatch() is None for c in bars.containers for p in c.patches)
    assert "not ok" not in " ".join(t.get_text() for t in bars.get_legend().get_texts())
    heat = plots.plot_index_heatmap(ds, tmp_path / "c.png").axes[0]
    assert heat.get_legend() is None and not [p for p in heat.patches if p.get_gid() == "not-ok"]


# --------------------------------------------------------------------------- histories, fields

def with_histories(ds, seed=3):
    """ds with distinctive depth, front_position and front_velocity (NaN here and there)."""
    rng = np.random.default_rng(seed)
    ds = ds.copy()
    depth = rng.uniform(0.0, 0.02, ds["depth"].shape)
    depth.reshape(-1)[::7] = np.nan
    ds["depth"] = (ds["depth"].dims, depth, ds["depth"].attrs)
    dims = ("run", "elapsed_time") if "run" in ds.dims else ("elapsed_time",)
    shape = tuple(ds.sizes[d] for d in dims)
    front = np.cumsum(rng.uniform(0.0, 0.5, shape), axis=-1)
    front[..., 0] = np.nan
    ds["front_position"] = (dims, front, {"units": "m"})
    ds["front_velocity"] = (dims, rng.uniform(0.0, 1.0, shape), {"units": "m/s"})
    return ds


def run_lines(ax):
    return [line for line in ax.get_lines() if line.get_gid() == "run"]


def test_depth_histories_one_panel_per_gauge_runs_coloured_by_the_parameter(tmp_path):
    from matplotlib.colors import to_rgba

    ds = with_histories(not_ok_campaign())
    o = builders.obs({"G1": 1.0, "G3": 3.3}, sigma=0.1)
    fig = plots.plot_depth_histories(ds, o, tmp_path / "d.png")
    assert is_png(tmp_path / "d.png")
    panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    assert len(panels) == 3
    t = ds["elapsed_time"].values
    for k, ax in enumerate(panels):
        lines = run_lines(ax)
        assert len(lines) == 9
        for i, line in enumerate(lines):
            depth = ds["depth"].values[i, :, k]
            ok = np.isfinite(depth)
            np.testing.assert_array_equal(line.get_xdata(), t[ok])
            np.testing.assert_array_equal(line.get_ydata(), depth[ok])
            if i in NOT_OK:
                assert line.get_linestyle() == "--"
                assert to_rgba(line.get_color()) == to_rgba(plots.NOT_OK_COLOR)
        assert "[m]" in ax.get_ylabel() and builders.GAUGES[k] in ax.get_ylabel()
        observed = [line for line in ax.get_lines() if line.get_gid() == "observed"]
        if builders.GAUGES[k] in ("G1", "G3"):
            (mark,) = observed
            assert list(mark.get_xdata()) == [{"G1": 1.0, "G3": 3.3}[builders.GAUGES[k]]] * 2
        else:
            assert observed == []
    assert panels[-1].get_xlabel().endswith("[s]")
    # coloured by the first swept parameter (yield_stress): equal tau_c, equal colour
    colours = [to_rgba(line.get_color()) for line in run_lines(panels[0])]
    tau = ds["yield_stress"].values
    assert colours[0] == colours[1] and colours[0] != colours[3] and tau[0] == tau[1] != tau[3]
    (bar,) = [a for a in fig.axes if a.get_label() == "<colorbar>"]
    assert "yield stress [Pa]" in bar.get_xlabel()
    legend = [text.get_text() for text in panels[0].get_legend().get_texts()]
    assert f"{scoring.run_label(ds, 4)} [unstable]" in legend
    assert "observed mean arrival" in legend
    assert "run not ok (unstable, failed): not a result" in legend
    assert "hb-grid" in fig.get_suptitle()


def test_depth_histories_of_a_run_show_the_threshold(tmp_path):
    run = with_histories(builders.make_run())
    run.attrs["threshold_m"] = 0.005
    fig = plots.plot_depth_histories(run, None, tmp_path / "d.png")
    for k, ax in enumerate(fig.axes):
        (line,) = run_lines(ax)
        ok = np.isfinite(run["depth"].values[:, k])
        np.testing.assert_array_equal(line.get_ydata(), run["depth"].values[ok, k])
        (threshold,) = [line for line in ax.get_lines() if line.get_gid() == "threshold"]
        assert list(threshold.get_ydata()) == [0.005, 0.005]
    assert "synthetic" in fig.get_suptitle()
    assert fig.axes[0].get_legend() is not None


def test_front_position_and_velocity(tmp_path):
    ds = with_histories(not_ok_campaign())
    fig = plots.plot_front(ds, tmp_path / "f.png")
    assert is_png(tmp_path / "f.png")
    ax_x, ax_v = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    t = ds["elapsed_time"].values
    for ax, name in ((ax_x, "front_position"), (ax_v, "front_velocity")):
        lines = run_lines(ax)
        assert len(lines) == 9
        for i, line in enumerate(lines):
            values = ds[name].values[i]
            ok = np.isfinite(values)
            np.testing.assert_array_equal(line.get_xdata(), t[ok])
            np.testing.assert_array_equal(line.get_ydata(), values[ok])
            assert (line.get_linestyle() == "--") == (i in NOT_OK)
    assert ax_x.get_ylabel().endswith("[m]") and ax_v.get_ylabel().endswith("[m/s]")
    assert ax_v.get_xlabel().endswith("[s]")
    gauges = [line for line in ax_x.get_lines() if line.get_gid() == "gauge"]
    assert [line.get_ydata()[0] for line in gauges] == builders.GAUGE_X
    legend = [text.get_text() for text in ax_x.get_legend().get_texts()]
    assert "gauge positions" in legend and f"{scoring.run_label(ds, 7)} [failed]" in legend
    assert "hb-grid" in fig.get_suptitle()
    with pytest.raises(UserError, match="front_position"):
        plots.plot_front(builders.make_run(), tmp_path / "g.png")


@pytest.mark.parametrize("field", ["velocity", "viscosity", "pressure"])
def test_particle_field_at_chosen_times(tmp_path, field):
    ds = builders.make_run(snapshots=True)
    ds["particle_u"] = ds["particle_x"] * 2.0
    ds["particle_v"] = ds["particle_y"] * -1.0
    ds["particle_viscosity"] = ds["particle_x"] * 10.0 + 1.0
    fig = plots.plot_particle_field(ds, field, [0.11, 0.29, 0.31], tmp_path / "p.png")
    assert is_png(tmp_path / "p.png")
    panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    assert len(panels) == 2                                 # 0.29 and 0.31: the same snapshot
    for ax, k in zip(panels, (0, 2)):
        snap = ds.isel(snapshot=k)
        x, y = snap["particle_x"].values, snap["particle_y"].values
        expected = {"velocity": np.hypot(snap["particle_u"].values, snap["particle_v"].values),
                    "viscosity": snap["particle_viscosity"].values,
                    "pressure": snap["particle_pressure"].values}[field]
        live = np.isfinite(x) & np.isfinite(expected)
        (points,) = [c for c in ax.collections if c.get_gid() == "particles"]
        np.testing.assert_array_equal(points.get_offsets(), np.column_stack([x[live], y[live]]))
        np.testing.assert_array_equal(points.get_array(), expected[live])
        assert f"{ds['snapshot_time'].values[k]:.3f}" in ax.get_title()
        assert ax.get_xlabel() in ("", "x along the bed from the gate [m]")
        assert ax.get_ylabel().endswith("[m]") and ax.get_legend() is not None
    (bar,) = [a for a in fig.axes if a.get_label() == "<colorbar>"]
    assert bar.get_ylabel() == plots.PARTICLE_FIELDS[field][0]
    assert "synthetic" in fig.get_suptitle()


def test_particle_field_animation_is_a_gif_with_one_frame_per_snapshot(tmp_path):
    from PIL import Image

    ds = builders.make_run(snapshots=True)
    fig = plots.animate_particle_field(ds, "pressure", tmp_path / "a.gif", fps=5)
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames == 3
    assert fig.mudsph_frames == list(ds["snapshot_time"].values)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif"]        # nothing else left
    with pytest.raises(UserError, match="snapshot"):
        plots.animate_particle_field(builders.make_run(), "pressure", tmp_path / "b.gif")
