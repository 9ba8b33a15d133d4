"""Eq. (11) performance index, scored datasets, reference runs and `mudsph score`.

The datasets here are built by hand following docs/architecture.md ("Run dataset", "Merged
campaign dataset"): their arrival times are arbitrary inputs, the tests check the formula.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from mudflow_cli import scoring
from mudflow_cli.errors import UserError
from sph_cases import tiny_flume_toml

REPO = Path(__file__).resolve().parents[1]
S = 0.076


def eq11(x, mu, s=S):
    """Independent scalar transcription of eq. (11)."""
    if x is None or math.isnan(x):
        return 0.0
    return math.exp(-((x - mu) ** 2) / (2.0 * (s * mu) ** 2))


# --------------------------------------------------------------------------- builders

GAUGES = ["G1", "G2", "G3"]
GAUGE_X = [1.0, 2.0, 3.0]
TAU = [13.3, 19.0, 24.7]
K = [2.45, 3.5, 4.55]


def make_campaign(arrival=None, observed=None, variants=None):
    """A 3 x 3 (yield_stress x consistency) merged campaign dataset per architecture.md."""
    runs = [(t, k) for t in TAU for k in K]
    n = len(runs)
    if arrival is None:
        rng = np.random.default_rng(7)
        arrival = np.array([[1.0, 2.1, 3.3]] * n) * rng.uniform(0.85, 1.15, size=(n, 3))
    arrival = np.asarray(arrival, dtype=float)
    time = np.linspace(0.0, 4.0, 9)
    ids = [f"{i:x}{'ab' * 3}{i:02d}cafe{i * 7919:08x}" for i in range(n)]
    ds = xr.Dataset(
        {
            "arrival_time": (("run", "gauge"), arrival, {"units": "s", "long_name": "front arrival time"}),
            "depth": (("run", "elapsed_time", "gauge"), np.zeros((n, len(time), 3)), {"units": "m", "long_name": "depth"}),
            "status": (("run",), np.array(["ok"] * n)),
            "status_reason": (("run",), np.array([""] * n)),
            "steps": (("run",), np.full(n, 100)),
            "wall_time_s": (("run",), np.ones(n), {"units": "s"}),
            "simulated_time_s": (("run",), np.full(n, 4.0), {"units": "s"}),
            "case_toml": (("run",), np.array(["[case]\nname = 'x'\n"] * n)),
            "gauge_x": (("gauge",), np.array(GAUGE_X), {"units": "m", "long_name": "gauge position"}),
        },
        coords={
            "run_id": (("run",), np.array(ids)),
            "variant": (("run",), np.array(variants if variants is not None else [""] * n)),
            "yield_stress": (("run",), np.array([r[0] for r in runs]), {"units": "Pa", "long_name": "yield stress"}),
            "consistency": (("run",), np.array([r[1] for r in runs]), {"units": "Pa s^n", "long_name": "consistency"}),
            "gauge": (("gauge",), np.array(GAUGES)),
            "elapsed_time": (("elapsed_time",), time, {"units": "s"}),
        },
        attrs={"Conventions": "CF-1.8", "mudsph_kind": "campaign", "campaign_name": "hb-grid",
               "campaign_toml": "[campaign]\nname = 'hb-grid'\n", "history": "made by a test"},
    )
    if observed is not None:
        ds["observed_arrival_time"] = (("gauge",), np.asarray(observed, dtype=float), {"units": "s"})
        ds.attrs["observations_source"] = "synthetic test values"
        ds.attrs["observations_relative_sigma"] = 0.1
    return ds


def make_run(arrival=(1.0, 2.0, float("nan")), observed=None, snapshots=False):
    """A single-run dataset per architecture.md (optionally with particle snapshots)."""
    time = np.linspace(0.0, 3.0, 7)
    ds = xr.Dataset(
        {
            "arrival_time": (("gauge",), np.asarray(arrival, dtype=float), {"units": "s", "long_name": "arrival"}),
            "depth": (("elapsed_time", "gauge"), np.zeros((len(time), 3)), {"units": "m", "long_name": "depth"}),
            "gauge_x": (("gauge",), np.array(GAUGE_X), {"units": "m", "long_name": "gauge position"}),
        },
        coords={"gauge": (("gauge",), np.array(GAUGES)), "elapsed_time": (("elapsed_time",), time, {"units": "s"})},
        attrs={"Conventions": "CF-1.8", "mudsph_kind": "run", "case_name": "synthetic",
               "case_sha256": "0123456789abcdef" * 4, "status": "ok", "dp_m": 0.01},
    )
    if observed is not None:
        ds["observed_arrival_time"] = (("gauge",), np.asarray(observed, dtype=float), {"units": "s"})
        ds.attrs["observations_source"] = "synthetic test values"
        ds.attrs["observations_relative_sigma"] = 0.076
    if snapshots:
        nx, ny = 20, 6
        gx, gy = np.meshgrid(np.arange(nx) * 0.01, np.arange(ny) * 0.01)
        x, y = gx.ravel(), gy.ravel()
        st = np.array([0.1, 0.2, 0.3])
        px = np.stack([x + 0.1 * t for t in st])
        py = np.stack([y for _ in st])
        pp = np.stack([1410 * 9.81 * (0.05 - y) * (1 + t) for t in st])
        px[2, :5] = np.nan  # removed particles
        py[2, :5] = np.nan
        pp[2, :5] = np.nan
        for name, arr, units in [("particle_x", px, "m"), ("particle_y", py, "m"), ("particle_pressure", pp, "Pa"),
                                 ("particle_u", np.zeros_like(px), "m/s"), ("particle_v", np.zeros_like(px), "m/s"),
                                 ("particle_density", np.full_like(px, 1410.0), "kg/m3"),
                                 ("particle_viscosity", np.ones_like(px), "Pa s")]:
            ds[name] = (("snapshot", "particle"), arr, {"units": units, "long_name": name})
        ds = ds.assign_coords(snapshot_time=(("snapshot",), st, {"units": "s"}))
    return ds


def obs(arrival, sigma=None, kind="observed"):
    return scoring.ScoreObservations(kind=kind, source="synthetic test values",
                                     arrival_time=dict(arrival), relative_sigma=sigma)


# --------------------------------------------------------------------------- eq. 11

def test_eq11_hand_computed_values():
    assert scoring.performance_index(1.1, 1.0, 0.076) == pytest.approx(math.exp(-0.01 / (2 * 0.076 ** 2)), rel=1e-12)
    # X = 2.5, mu = 2, s = 0.1: (0.5)^2 / (2 * 0.2^2) = 3.125
    assert scoring.performance_index(2.5, 2.0, 0.1) == pytest.approx(math.exp(-3.125), rel=1e-12)
    assert scoring.performance_index(1.1, 1.0) == pytest.approx(0.4207, abs=1e-4)  # default s = 0.076


def test_eq11_properties():
    mu = np.array([0.7, 1.3, 2.9])
    assert np.array_equal(scoring.performance_index(mu, mu, S), np.ones(3))
    for d in (0.01, 0.05, 0.3):
        hi = scoring.performance_index(mu + d, mu, S)
        lo = scoring.performance_index(mu - d, mu, S)
        np.testing.assert_allclose(hi, lo, rtol=1e-12)
        assert np.all(hi < 1)
    np.testing.assert_allclose(scoring.performance_index(mu * (1 + S), mu, S), np.exp(-0.5), rtol=1e-12)
    np.testing.assert_allclose(scoring.performance_index(mu * (1 - 2 * S), mu, S), np.exp(-2.0), rtol=1e-12)
    # monotone decreasing away from the mean
    x = mu[1] * (1 + np.linspace(0, 0.5, 20))
    assert np.all(np.diff(scoring.performance_index(x, mu[1], S)) < 0)
    assert scoring.performance_index(float("nan"), 1.0, S) == 0.0
    assert math.isnan(scoring.performance_index(1.0, float("nan"), S))
    with pytest.raises(ValueError):
        scoring.performance_index(1.0, 1.0, 0.0)


# --------------------------------------------------------------------------- datasets

def test_score_campaign_matches_formula_and_contract():
    arrival = np.array([[1.0, 2.1, 3.3]] * 9) * np.linspace(0.8, 1.2, 9)[:, None]
    arrival[4, 2] = np.nan  # never reached G3
    ds = make_campaign(arrival=arrival)
    mu = {"G1": 1.05, "G3": 3.1}  # G2 not observed
    scored = scoring.score_dataset(ds, obs(mu, sigma=0.09))
    pi = scored["performance_index"]
    assert pi.dims == ("run", "gauge")
    for i in range(9):
        expect = [eq11(arrival[i, 0], 1.05, 0.09), eq11(arrival[i, 2], 3.1, 0.09)]
        assert pi.values[i, 0] == pytest.approx(expect[0], rel=1e-12)
        assert math.isnan(pi.values[i, 1])
        assert pi.values[i, 2] == pytest.approx(expect[1], rel=1e-12, abs=1e-300)
        assert scored["performance_index_mean"].values[i] == pytest.approx(sum(expect) / 2, rel=1e-12)
        assert scored["performance_index_min"].values[i] == pytest.approx(min(expect), rel=1e-12)
    assert pi.values[4, 2] == 0.0
    assert scored["reached"].dtype == bool
    assert scored["reached"].values.sum() == 26 and not scored["reached"].values[4, 2]
    assert scored.attrs["score_observations_kind"] == "observed"
    assert scored.attrs["score_observations_source"] == "synthetic test values"
    assert scored.attrs["score_relative_sigma"] == 0.09
    assert "score_reference_run" not in scored.attrs
    for name in ("performance_index", "performance_index_mean", "performance_index_min"):
        assert scored[name].attrs["units"] == "1" and scored[name].attrs["long_name"]
    # the input is untouched
    assert "performance_index" not in ds and "score_relative_sigma" not in ds.attrs
    np.testing.assert_array_equal(scored["arrival_time"].values, ds["arrival_time"].values)


def test_score_single_run():
    ds = make_run(arrival=(1.1, 2.0, float("nan")))
    scored = scoring.score_dataset(ds, obs({"G1": 1.0, "G2": 2.0, "G3": 3.0}))
    assert scored["performance_index"].dims == ("gauge",)
    np.testing.assert_allclose(scored["performance_index"].values,
                               [math.exp(-0.01 / (2 * S ** 2)), 1.0, 0.0], rtol=1e-12)
    assert float(scored["performance_index_mean"]) == pytest.approx((math.exp(-0.01 / (2 * S ** 2)) + 1) / 3)
    assert float(scored["performance_index_min"]) == 0.0
    assert scored["reached"].values.tolist() == [True, True, False]
    table = scoring.score_table(scored)
    assert len(table) == 1 and table.loc[0, "G3"] == scoring.NOT_REACHED


def test_sigma_precedence():
    ds = make_run(arrival=(1.1, 2.0, 3.0))
    o = {"G1": 1.0}
    assert scoring.score_dataset(ds, obs(o)).attrs["score_relative_sigma"] == S
    s2 = scoring.score_dataset(ds, obs(o, sigma=0.2))
    assert s2.attrs["score_relative_sigma"] == 0.2
    assert float(s2["performance_index"].sel(gauge="G1")) == pytest.approx(eq11(1.1, 1.0, 0.2))
    s3 = scoring.score_dataset(ds, obs(o, sigma=0.2), sigma=0.05)
    assert float(s3["performance_index"].sel(gauge="G1")) == pytest.approx(eq11(1.1, 1.0, 0.05))
    with pytest.raises(UserError):
        scoring.score_dataset(ds, obs(o), sigma=-1.0)


def test_observations_from_dataset():
    ds = make_campaign(observed=[1.0, float("nan"), 3.2])
    o = scoring.observations_from_dataset(ds)
    assert o.arrival_time == {"G1": 1.0, "G3": 3.2}
    assert o.relative_sigma == 0.1 and "synthetic test values" in o.source
    assert scoring.observations_from_dataset(make_campaign()) is None


def test_unknown_gauge_and_bad_mean_rejected():
    ds = make_run()
    with pytest.raises(UserError) as err:
        scoring.score_dataset(ds, obs({"G1": 1.0, "G9": 2.0, "G2": -1.0}))
    lines = err.value.lines
    assert len(lines) == 2
    assert any("arrival_time.G9" in line and "G1, G2, G3" in line for line in lines)
    assert any("arrival_time.G2" in line and "positive" in line for line in lines)


def test_table_sorted_by_mean_descending():
    ds = make_campaign()
    scored = scoring.score_dataset(ds, obs({"G1": 1.0, "G2": 2.1, "G3": 3.3}))
    table = scoring.score_table(scored)
    assert list(table.columns) == ["run_id", "yield_stress", "consistency", "G1", "G2", "G3", "mean", "min"]
    assert len(table) == 9
    assert list(table["mean"]) == sorted(table["mean"], reverse=True)
    best = int(np.argmax(scored["performance_index_mean"].values))
    assert table.loc[0, "run_id"] == str(ds["run_id"].values[best])[: scoring.SHORT_ID]
    assert table.loc[0, "yield_stress"] == ds["yield_stress"].values[best]
    text = scoring.format_table(table)
    assert text.splitlines()[0].split()[:3] == ["run_id", "yield_stress", "consistency"]


def test_table_shows_failed_runs():
    arrival = np.array([[1.0, 2.1, 3.3]] * 9)
    arrival[6] = np.nan
    ds = make_campaign(arrival=arrival)
    ds["status"] = ("run", np.array(["ok"] * 6 + ["failed"] + ["ok"] * 2))
    table = scoring.score_table(scoring.score_dataset(ds, obs({"G1": 1.0, "G2": 2.1, "G3": 3.3})))
    assert list(table.columns)[-1] == "status"
    last = table.iloc[-1]
    assert last["status"] == "failed" and last["mean"] == 0.0
    assert [last[g] for g in GAUGES] == [scoring.NOT_REACHED] * 3
    assert (table["status"].iloc[:-1] == "ok").all()
    assert "not reached" in scoring.format_table(table)


def test_table_puts_runs_that_are_not_ok_after_the_ok_ones():
    ds = make_campaign()
    ds["status"] = ("run", np.array(["ok"] * 4 + ["unstable"] + ["ok"] * 4))
    scored = scoring.score_dataset(ds, scoring.observations_from_reference(ds, "4"))
    table = scoring.score_table(scored)                # run 4 scores 1 against itself, yet
    assert table["status"].tolist() == ["ok"] * 8 + ["unstable"]       # it is not a result
    assert table["run_id"].iloc[-1] == str(ds["run_id"].values[4])[: scoring.SHORT_ID]
    assert list(table["mean"].iloc[:-1]) == sorted(table["mean"].iloc[:-1], reverse=True)


def test_status_summary_counts_runs_that_are_not_ok_apart():
    ds = make_campaign()
    ids = [str(r)[: scoring.SHORT_ID] for r in ds["run_id"].values]
    assert scoring.status_summary(ds) == "9 runs: 9 ok"
    ds["status"] = ("run", np.array(["ok", "unstable", "ok", "failed", "ok", "ok", "unstable", "ok", "ok"]))
    assert scoring.run_statuses(ds)[1] == "unstable"
    assert scoring.status_summary(ds) == (
        f"9 runs: 6 ok, 3 not ok (unstable: {ids[1]}, {ids[6]}; failed: {ids[3]}); their indices "
        "are not results (status column, hatched or dashed in the figures)")
    scored = scoring.score_dataset(ds, scoring.observations_from_reference(ds, "1"))
    first, warning = scoring.status_summary(scored).splitlines()
    assert first.startswith("9 runs: 6 ok, 3 not ok")
    assert warning == (f"warning: the reference run {ids[1]} is unstable: its arrival times (mu_k) "
                       "are not a physical result")
    run = make_run()
    assert scoring.status_summary(run) == "1 run: 1 ok"
    run.attrs["status"] = "failed"
    assert scoring.status_summary(run).startswith("1 run: 0 ok, 1 not ok (failed: 01234567)")


def test_score_command_prints_the_status_summary(tmp_path, io_modules, capsys):
    from mudflow_cli.commands.score import score

    src = tmp_path / "hb.nc"
    ds = make_campaign()
    ds["status"] = ("run", np.array(["ok"] * 4 + ["unstable"] + ["ok"] * 4))
    ds.to_netcdf(src)
    score(src, reference="nominal")                 # the nominal run (4) is the unstable one
    out = capsys.readouterr().out
    rid = str(ds["run_id"].values[4])[: scoring.SHORT_ID]
    assert f"9 runs: 8 ok, 1 not ok (unstable: {rid})" in out
    assert f"warning: the reference run {rid} is unstable" in out
    rows = [line.split() for line in out.splitlines() if line[:8] in {str(r)[:8] for r in ds["run_id"].values}]
    assert rows[-1][0] == rid and rows[-1][-1] == "unstable"


def test_reference_run_scores_one_against_itself():
    ds = make_campaign()
    for ref in ("5", str(ds["run_id"].values[5]), str(ds["run_id"].values[5])[:6]):
        o = scoring.observations_from_reference(ds, ref)
        scored = scoring.score_dataset(ds, o)
        np.testing.assert_array_equal(scored["performance_index"].values[5], [1.0, 1.0, 1.0])
        assert scored["performance_index_mean"].values[5] == 1.0
        assert np.all(np.delete(scored["performance_index_mean"].values, 5) < 1)
        assert scored.attrs["score_observations_kind"] == "reference"
        assert scored.attrs["score_reference_run"] == str(ds["run_id"].values[5])
        assert str(ds["run_id"].values[5]) in scored.attrs["score_observations_source"]
        assert scoring.score_table(scored).loc[0, "run_id"] == str(ds["run_id"].values[5])[:8]


def test_nominal_is_the_middle_of_the_grid():
    ds = make_campaign()
    i = scoring.find_run(ds, "nominal")
    assert (ds["yield_stress"].values[i], ds["consistency"].values[i]) == (19.0, 3.5)
    with pytest.raises(UserError, match="variant"):
        scoring.find_run(make_campaign(variants=["a", "b"] * 4 + ["a"]), "nominal")
    two = make_campaign().isel(run=[0, 1, 3, 4])  # 2 x 2 grid: no middle value
    with pytest.raises(UserError, match="odd number"):
        scoring.find_run(two, "nominal")


def test_nominal_prefers_the_base_case_values():
    ds = make_campaign()
    i = scoring.find_run(ds, "nominal", base_values={"yield_stress": 13.3, "consistency": 3.5})
    assert (ds["yield_stress"].values[i], ds["consistency"].values[i]) == (13.3, 3.5)
    o = scoring.observations_from_reference(ds, "nominal", {"yield_stress": 13.3, "consistency": 3.5})
    assert o.reference_run == str(ds["run_id"].values[i]) and "base case" in o.source
    # base values outside the grid: the middle of every axis
    o = scoring.observations_from_reference(ds, "nominal", {"yield_stress": 50.0, "consistency": 3.5})
    assert o.reference_run == str(ds["run_id"].values[4]) and "middle" in o.source


def test_score_command_nominal_reads_base_case(tmp_path, io_modules, monkeypatch, capsys):
    from mudflow_cli.commands import score as score_cmd

    base = tmp_path / "base.toml"
    base.write_text("# read through load_case (stubbed below)\n")
    ds = make_campaign()
    ds.attrs["base_case"] = str(base)
    ds["yield_stress"].attrs["mudsph_key"] = "material.yield_stress"
    ds["consistency"].attrs["mudsph_key"] = "material.consistency"
    ds.to_netcdf(tmp_path / "hb.nc")
    case = types.SimpleNamespace(material=types.SimpleNamespace(yield_stress=24.7, consistency=2.45))
    import mudflow_cli.config.case as case_mod
    monkeypatch.setattr(case_mod, "load_case", lambda path, overrides=(): case)
    score_cmd.score(tmp_path / "hb.nc", reference="nominal")
    with xr.open_dataset(tmp_path / "hb.scored.nc") as scored:
        i = int(np.flatnonzero((ds["yield_stress"].values == 24.7) & (ds["consistency"].values == 2.45))[0])
        assert scored.attrs["score_reference_run"] == str(ds["run_id"].values[i])
        assert scored["performance_index_mean"].values[i] == 1.0
    assert "base case" in capsys.readouterr().out


def test_scored_dataset_keeps_the_mu_it_used():
    # stored observations say one thing, an --observed file another: the figures must draw the
    # means the index was computed with
    ds = make_campaign(observed=[1.0, 2.0, 3.0])
    used = {"G1": 1.1, "G2": 2.2, "G3": 3.3}
    scored = scoring.score_dataset(ds, obs(used))
    assert scored["score_mu"].values.tolist() == [1.1, 2.2, 3.3]
    assert scoring.scored_mu(scored) == used
    expected = scoring.performance_index(ds["arrival_time"].values,
                                         np.array([1.1, 2.2, 3.3]), 0.076)
    np.testing.assert_allclose(scored["performance_index"].values, expected, rtol=1e-15)


def test_reference_by_variant_name():
    names = [f"sim{i:02d}" for i in range(9)]
    ds = make_campaign(variants=names)
    assert scoring.find_run(ds, "sim04") == 4
    scored = scoring.score_dataset(ds, scoring.observations_from_reference(ds, "sim04"))
    assert scored["performance_index_mean"].values[4] == 1.0
    # a variant name shared by several runs (a grid x variants campaign) is not a reference
    with pytest.raises(UserError, match="no such run"):
        scoring.find_run(make_campaign(variants=["a", "b"] * 4 + ["c"]), "a")


def test_find_run_errors():
    ds = make_campaign()
    ids = [str(v) for v in ds["run_id"].values]
    assert ids[1].startswith("1") and ids[0].startswith("0")
    with pytest.raises(UserError, match="no such run"):
        scoring.find_run(ds, "zzzz")
    with pytest.raises(UserError, match="no such run"):
        scoring.find_run(ds, "99")
    # every id contains "ababab" after its first digit: "" would be ambiguous, and so is a
    # prefix shared by two runs
    ds2 = ds.assign_coords(run_id=("run", ["dead" + r for r in ids]))
    with pytest.raises(UserError, match="matches 9 runs"):
        scoring.find_run(ds2, "dead")
    with pytest.raises(UserError, match="single-run"):
        scoring.find_run(make_run(), "0")


def test_reference_that_reached_nothing():
    arrival = np.ones((9, 3))
    arrival[2] = np.nan
    with pytest.raises(UserError, match="reached none"):
        scoring.observations_from_reference(make_campaign(arrival=arrival), "2")


# --------------------------------------------------------------------------- the command

def _module_exists(name):
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


@pytest.fixture
def io_modules(monkeypatch):
    """The real io.netcdf / config.observations when they exist, otherwise minimal stand-ins
    following architecture.md (so the command can be tested before they land)."""
    if not _module_exists("mudflow_cli.io.netcdf"):
        mod = types.ModuleType("mudflow_cli.io.netcdf")

        def open_mudsph_dataset(path):
            ds = xr.open_dataset(path)
            if ds.attrs.get("mudsph_kind") not in ("run", "campaign"):
                raise UserError(f"{path}: mudsph_kind: expected 'run' or 'campaign', got none")
            return ds

        def write_netcdf_atomic(ds, path):
            tmp = Path(str(path) + ".tmp")
            ds.to_netcdf(tmp)
            tmp.replace(path)

        mod.open_mudsph_dataset = open_mudsph_dataset
        mod.write_netcdf_atomic = write_netcdf_atomic
        monkeypatch.setitem(sys.modules, "mudflow_cli.io.netcdf", mod)
    if not _module_exists("mudflow_cli.config.observations"):
        import tomllib

        mod = types.ModuleType("mudflow_cli.config.observations")

        def load_observations(path):
            raw = tomllib.loads(Path(path).read_text())
            return types.SimpleNamespace(source=raw["source"], relative_sigma=raw.get("relative_sigma", 0.076),
                                         arrival_time=raw["arrival_time"])

        mod.load_observations = load_observations
        monkeypatch.setitem(sys.modules, "mudflow_cli.config.observations", mod)


def write_obs(path, arrival, sigma=0.076, source="synthetic test values"):
    body = "\n".join(f"{k} = {v}" for k, v in arrival.items())
    path.write_text(f'source = "{source}"\nrelative_sigma = {sigma}\n[arrival_time]\n{body}\n')
    return path


def test_score_command_writes_scored_copy(tmp_path, io_modules, capsys):
    from mudflow_cli.commands.score import score

    src = tmp_path / "hb.nc"
    ds = make_campaign()
    ds.to_netcdf(src)
    before = src.read_bytes()
    o = write_obs(tmp_path / "obs.toml", {"G1": 1.0, "G2": 2.1, "G3": 3.3}, sigma=0.1)
    score(src, observed=o, plot=tmp_path / "fig")
    out = capsys.readouterr().out
    assert src.read_bytes() == before
    target = tmp_path / "hb.scored.nc"
    with xr.open_dataset(target) as scored:
        expect = [[eq11(x, mu, 0.1) for x, mu in zip(row, [1.0, 2.1, 3.3])] for row in ds["arrival_time"].values]
        np.testing.assert_allclose(scored["performance_index"].values, expect, rtol=1e-12)
        assert scored.attrs["score_observations_kind"] == "observed"
        assert "synthetic test values" in scored.attrs["score_observations_source"]
        assert str(o) in scored.attrs["score_observations_source"]
        assert scored.attrs["score_relative_sigma"] == 0.1
    assert "synthetic test values" in out and "s = 0.1" in out
    rows = [line for line in out.splitlines() if line[:8] in {str(r)[:8] for r in ds["run_id"].values}]
    assert len(rows) == 9
    means = [float(r.split()[-2]) for r in rows]
    assert means == sorted(means, reverse=True)
    assert {p.name for p in (tmp_path / "fig").iterdir()} == {
        "arrival_times.png", "depth_histories.png", "performance_index.png",
        "performance_heatmap.png"}


def test_score_command_in_place_and_reference(tmp_path, io_modules, capsys):
    from mudflow_cli.commands.score import score

    src = tmp_path / "hb.nc"
    make_campaign(observed=[1.0, 2.0, 3.0]).to_netcdf(src)
    score(src, reference="nominal", in_place=True)
    out = capsys.readouterr().out
    assert not (tmp_path / "hb.scored.nc").exists()
    with xr.open_dataset(src) as scored:
        i = int(np.argmax((scored["yield_stress"].values == 19.0) & (scored["consistency"].values == 3.5)))
        assert scored.attrs["score_reference_run"] == str(scored["run_id"].values[i])
        np.testing.assert_array_equal(scored["performance_index"].values[i], 1.0)
    assert "reference run" in out and "nominal" in out


def test_score_command_needs_observations(tmp_path, io_modules):
    from mudflow_cli.commands.score import score

    src = tmp_path / "hb.nc"
    make_campaign().to_netcdf(src)
    with pytest.raises(UserError) as err:
        score(src)
    text = "\n".join(err.value.lines)
    assert "--observed" in text and "[observations]" in text and "--reference" in text
    with pytest.raises(UserError, match="got both"):
        score(src, observed=tmp_path / "x.toml", reference="0")
    with pytest.raises(UserError, match="got both"):
        score(src, reference="0", in_place=True, output=tmp_path / "y.nc")


CLI = REPO / "mudflow_cli" / "cli.py"


@pytest.mark.skipif(not CLI.exists(), reason="mudflow_cli/cli.py does not exist yet")
def test_cli_bad_inputs_exit_2(tmp_path):
    src = tmp_path / "hb.nc"
    make_campaign().to_netcdf(src)
    notmud = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(notmud)
    bad_obs = write_obs(tmp_path / "bad.toml", {"G1": 1.0, "G7": 2.0})
    ids = [str(v) for v in make_campaign()["run_id"].values]
    ambiguous = tmp_path / "amb.nc"
    make_campaign().assign_coords(run_id=("run", ["dead" + r for r in ids])).to_netcdf(ambiguous)
    cases = [
        ([str(notmud), "--reference", "0"], None),
        ([str(src), "--observed", str(bad_obs)], "G7"),
        ([str(src), "--reference", "zzzz"], "zzzz"),
        ([str(ambiguous), "--reference", "dead"], "dead"),
        ([str(src)], "--observed"),
    ]
    for args, needle in cases:
        proc = subprocess.run([sys.executable, "-m", "mudflow_cli.cli", "score", *args],
                              capture_output=True, text=True, cwd=REPO, timeout=120)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr
        if needle:
            assert needle in proc.stdout + proc.stderr
    assert not (tmp_path / "hb.scored.nc").exists()
    for args in ([str(notmud), "-o", str(tmp_path / "f")], [str(src), "--observed", str(bad_obs), "-o", str(tmp_path / "f")]):
        proc = subprocess.run([sys.executable, "-m", "mudflow_cli.cli", "plot", *args],
                              capture_output=True, text=True, cwd=REPO, timeout=120)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, (args, proc.stderr)
    assert not (tmp_path / "f").exists()


_REAL_MODULES = ("mudflow_cli.campaign", "mudflow_cli.runner", "mudflow_cli.simulation",
                 "mudflow_cli.geometry", "mudflow_cli.io.netcdf", "mudflow_cli.config.campaign")
_REAL_MISSING = [m for m in _REAL_MODULES if not _module_exists(m)] + (
    [] if CLI.exists() else ["mudflow_cli/cli.py"])

TINY_CASE = tiny_flume_toml(end_time=0.2, extra="""
[observations]
source = "synthetic values for a software test, not measurements"
relative_sigma = 0.2
arrival_time = { G1 = 0.07, G3 = 0.2 }
""")

TINY_CAMPAIGN = """
[campaign]
name = "tiny"
base = "base.toml"
workers = 1

[grid]
"material.yield_stress" = [13.3, 19.0, 24.7]
"""


def _mudsph(*args, cwd):
    env = {**__import__("os").environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "mudflow_cli.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.skipif(bool(_REAL_MISSING), reason="needs the real engine and sweep: missing "
                    + ", ".join(_REAL_MISSING))
def test_score_real_small_campaign(tmp_path):
    (tmp_path / "base.toml").write_text(TINY_CASE)
    (tmp_path / "tiny.toml").write_text(TINY_CAMPAIGN)
    proc = _mudsph("sweep", "tiny.toml", "-o", "tiny.nc", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    raw = xr.load_dataset(tmp_path / "tiny.nc")
    assert np.isfinite(raw["arrival_time"].values).any()

    # 1. the observations stored from the base case's [observations]
    proc = _mudsph("score", "tiny.nc", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "synthetic values for a software test" in proc.stdout
    scored = xr.load_dataset(tmp_path / "tiny.scored.nc")
    arrival = scored["arrival_time"].values
    np.testing.assert_array_equal(arrival, raw["arrival_time"].values)
    mu = {"G1": 0.07, "G3": 0.2}
    for i in range(3):
        for j, g in enumerate(GAUGES):
            got = scored["performance_index"].values[i, j]
            if g in mu:
                assert got == pytest.approx(eq11(arrival[i, j], mu[g], 0.2), rel=1e-12, abs=1e-300)
            else:
                assert math.isnan(got)
        scored_values = [eq11(arrival[i, 0], 0.07, 0.2), eq11(arrival[i, 2], 0.2, 0.2)]
        assert scored["performance_index_mean"].values[i] == pytest.approx(np.mean(scored_values))
        assert scored["performance_index_min"].values[i] == pytest.approx(min(scored_values))
    np.testing.assert_array_equal(scored["reached"].values, np.isfinite(arrival))
    assert scored.attrs["score_observations_kind"] == "observed"
    assert scored.attrs["score_relative_sigma"] == 0.2

    # 2. the nominal run (tau_c = 19 Pa, the base case's value) as reference, with figures
    proc = _mudsph("score", "tiny.nc", "--reference", "nominal", "-o", "ref.nc", "--plot", "figs",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ref = xr.load_dataset(tmp_path / "ref.nc")
    i = int(np.flatnonzero(ref["yield_stress"].values == 19.0)[0])
    assert ref.attrs["score_reference_run"] == str(ref["run_id"].values[i])
    reached = np.isfinite(arrival[i])
    np.testing.assert_array_equal(ref["performance_index"].values[i][reached], 1.0)
    for k in range(3):
        for j in np.flatnonzero(reached):
            assert ref["performance_index"].values[k, j] == pytest.approx(
                eq11(arrival[k, j], arrival[i, j], S), rel=1e-12, abs=1e-300)
    assert {"arrival_times.png", "performance_index.png"} <= {p.name for p in (tmp_path / "figs").iterdir()}
