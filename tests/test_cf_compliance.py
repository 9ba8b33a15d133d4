"""CF-1.8 files (io/cf.py): the IOOS compliance checker finds nothing wrong in a real run file, a
merged campaign file (with a failed run) and their scored files; plain xarray opens them without
decoding times; mudsph's reader gives back the `gauge` index, also for files of earlier versions.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import typer
import xarray as xr

from sph_cases import tiny_flume_toml

OBSERVATIONS = """
[observations]
source = "synthetic values for a software test, not measurements"
relative_sigma = 0.2
arrival_time = { G1 = 0.07, G3 = 0.2 }

[output]
snapshot_interval = 0.1
"""

CAMPAIGN = """
[campaign]
name = "cf"
base = "base.toml"
workers = 1

[grid]
"material.yield_stress" = [13.3, 19.0, 24.7]
"material.consistency" = [3.5]
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Real files: one run (with particle snapshots), a 3-run campaign whose first run failed,
    and both scored (stored observations). {name: path}, plus the campaign config and runs dir."""
    import mudflow_cli.runner as runner_module
    from mudflow_cli.commands.score import score
    from mudflow_cli.commands.sweep import sweep
    from mudflow_cli.config.campaign import load_campaign
    from mudflow_cli.config.case import case_sha256, load_case

    d = tmp_path_factory.mktemp("cf")
    (d / "base.toml").write_text(tiny_flume_toml(end_time=0.2, extra=OBSERVATIONS))
    (d / "cf.toml").write_text(CAMPAIGN)
    runner_module.run_case(load_case(d / "base.toml"), d / "run.nc", threads=1)
    cfg = load_campaign(d / "cf.toml")
    doomed = cfg.runs[0].run_id
    real_run_case = runner_module.run_case

    def flaky(case, out_path, threads, progress=None, resume=False):
        if case_sha256(case).startswith(doomed):
            raise FloatingPointError("NaN in density at step 12")
        return real_run_case(case, out_path, threads, progress, resume=resume)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner_module, "run_case", flaky)
        with pytest.raises(typer.Exit):                      # exit 1: one run is not ok
            sweep(d / "cf.toml", output=d / "camp.nc", quiet=True, workers=1)
    for name in ("run", "camp"):
        score(d / f"{name}.nc")
    return {"run": d / "run.nc", "camp": d / "camp.nc", "run_scored": d / "run.scored.nc",
            "camp_scored": d / "camp.scored.nc", "cfg": cfg, "runs_dir": d / "runs" / "cf"}


def cf_findings(path: Path) -> dict[str, list[str]]:
    """The checker's cf:1.8 verdict: failed checks by priority (high = the CLI's "Errors",
    medium = "Warnings", low = info) and the checks that raised instead of running."""
    from compliance_checker.runner import CheckSuite

    def messages(result):
        out = [f"{result.name}: {m}" for m in result.msgs]
        for child in result.children:
            out += messages(child)
        return out

    suite = CheckSuite()
    with warnings.catch_warnings():                  # "the ioos_sos checker is deprecated"
        warnings.simplefilter("ignore", DeprecationWarning)
        suite.load_all_available_checkers()
    nc = suite.load_dataset(str(path))
    try:
        groups, raised = suite.run_all(nc, ["cf:1.8"])["cf:1.8"]
    finally:
        nc.close()
    found = {"errors": [], "warnings": [], "info": []}
    for r in groups:
        if r.value[1] and r.value[0] < r.value[1]:
            found[{3: "errors", 2: "warnings"}.get(r.weight, "info")] += messages(r)
    found["exceptions"] = [f"{name}: {exc}" for name, (exc, _tb) in raised.items()]
    return found


@pytest.mark.parametrize("name", ["run", "camp", "run_scored", "camp_scored"])
def test_the_checker_finds_no_error(files, name):
    pytest.importorskip("compliance_checker")
    found = cf_findings(files[name])
    assert found["errors"] == [] and found["exceptions"] == [], found
    # none remains to explain in docs/architecture.md ("CF conventions"); a new one must be
    assert found["warnings"] == [], found


def test_the_checker_sees_the_old_layout_errors(tmp_path, files):
    """The test can fail: the layout of mudsph <= 0.1 (time in "s" with standard_name time, a
    string coordinate variable) is reported."""
    pytest.importorskip("compliance_checker")
    legacy = tmp_path / "legacy.nc"
    _legacy_layout(xr.load_dataset(files["run"])).to_netcdf(legacy)
    found = cf_findings(legacy)
    assert any("time must be in a valid units format" in m for m in found["errors"]), found
    assert any("strict_monotonicity" in m for m in found["exceptions"]), found


def _legacy_layout(ds: xr.Dataset) -> xr.Dataset:
    """A file as mudsph wrote it before the CF-1.8 encoding: `time` axis, string `gauge`."""
    ds = ds.swap_dims(gauge="gauge_name").rename(gauge_name="gauge", elapsed_time="time")
    ds["time"].attrs["standard_name"] = "time"
    ds.attrs["Conventions"] = "CF-1.10"
    return ds


def test_on_disk_layout(files):
    with netCDF4.Dataset(files["run"]) as nc:
        assert nc.Conventions == "CF-1.8"
        assert "gauge" not in nc.variables and nc["gauge_name"].cf_role == "timeseries_id"
        assert nc["depth"].dimensions == ("elapsed_time", "gauge")
        assert "gauge_name" in nc["depth"].coordinates.split()
        t = nc["elapsed_time"]
        assert t.units == "s" and "_FillValue" not in t.ncattrs() and "standard_name" not in t.ncattrs()
    with netCDF4.Dataset(files["camp_scored"]) as nc:
        assert nc["steps"].dtype == np.int32                          # CF-1.8 has no int64
        k = nc["consistency"]
        assert "units" not in k.ncattrs() and k.mudsph_units == "Pa s^n"  # not a UDUNITS unit
        assert nc["yield_stress"].units == "Pa"


def test_plain_xarray_gets_float_seconds(files):
    for name in ("run", "camp", "camp_scored"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")                    # no decoding warning either
            ds = xr.load_dataset(files[name])
        assert ds["elapsed_time"].dtype == np.float64 and ds["elapsed_time"].values[0] == 0.0
        assert ds["arrival_time"].dtype == np.float64
        assert [str(g) for g in ds["gauge_name"].values] == ["G1", "G2", "G3"]
        assert ds.set_xindex("gauge_name")["arrival_time"].sel(gauge_name="G2").size >= 1


def test_mudsph_reader_restores_the_gauge_index(files):
    from mudflow_cli.io.netcdf import open_mudsph_dataset

    ds = open_mudsph_dataset(files["camp_scored"])
    assert list(ds.indexes["gauge"]) == ["G1", "G2", "G3"] and "gauge_name" not in ds.variables
    assert ds["depth"].dims == ("run", "elapsed_time", "gauge")
    assert list(ds["status"].values) == ["failed", "ok", "ok"]
    assert np.isnan(ds["arrival_time"].sel(gauge="G1").values[0])


def test_an_old_run_file_is_upgraded_on_read_and_merged(tmp_path, files):
    """Campaign resume across the upgrade: result.nc files written in the old layout are read
    (elapsed_time, gauge index) and merge to the same dataset."""
    from mudflow_cli.campaign import merge_campaign
    from mudflow_cli.io.netcdf import open_mudsph_dataset

    runs = tmp_path / "runs"
    shutil.copytree(files["runs_dir"], runs)
    for result in runs.glob("*/result.nc"):
        legacy = _legacy_layout(xr.load_dataset(result))
        legacy.to_netcdf(result)
        back = open_mudsph_dataset(result)
        assert "time" not in back.variables and "standard_name" not in back["elapsed_time"].attrs
        assert back["gauge"].dims == ("gauge",) and back.sizes["elapsed_time"] > 1
    merged = merge_campaign(files["cfg"], runs)
    fresh = merge_campaign(files["cfg"], files["runs_dir"])
    for name in ("arrival_time", "depth", "status", "elapsed_time", "gauge", "steps"):
        xr.testing.assert_identical(merged[name], fresh[name])
