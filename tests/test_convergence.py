"""`mudsph convergence`: the ladder as a campaign, the convergence file read back by an independent
reader (p, the extrapolation and the GCI recomputed from arrival_time(dp, gauge)), resume,
failures, bad input; on a stand-in runner whose arrival times are closed forms of dp, skin and
cfl, and once on real runs of the tiny flume (killed and resumed)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import brentq

from mudflow_cli.config.case import case_sha256, case_to_toml
from sph_cases import tiny_flume_toml

REPO = Path(__file__).resolve().parents[1]
DPS = (0.01, 0.015, 0.0225)
G2_WIGGLE = {0.01: 0.010, 0.015: -0.010, 0.0225: 0.020}   # G2 oscillates in dp


def closed_form(case) -> np.ndarray:
    """G1 = 1 + 40 dp^1.5 (order 1.5), 4 ms earlier with the time step halved; G2 oscillates;
    G3 = 3 s at every dp but for 2 ms per 0.05 of Verlet skin above 0.2 (a round-off stand-in)."""
    n = case.numerics
    halved = n.cfl < 0.2 - 1e-12
    g1 = 1.0 + 40.0 * n.dp ** 1.5 - (0.004 if halved else 0.0)
    g2 = 2.0 + G2_WIGGLE[round(n.dp, 6)]
    g3 = 3.0 + 0.002 * (n.neighbour_skin - 0.2) / 0.05
    return np.array([g1, g2, g3])


class ClosedFormRunner:
    """A stand-in for the engine: writes a real run dataset with ``closed_form`` arrivals."""

    def __init__(self, fail_dp=None):
        self.calls: list[str] = []
        self.fail_dp = fail_dp

    def __call__(self, case, out_path, threads, progress=None, resume=False):
        from mudflow_cli.io.netcdf import build_run_dataset, write_netcdf_atomic
        from mudflow_cli.records import RunRecord

        sha = case_sha256(case)
        self.calls.append(sha[:16])
        if self.fail_dp is not None and abs(case.numerics.dp - self.fail_dp) < 1e-12:
            raise FloatingPointError("NaN in density at step 3")
        arrival = closed_form(case)
        times = np.arange(0.0, 3.5, 0.01)
        depths = np.clip(times[:, None] - arrival[None, :], 0.0, None)
        record = RunRecord(
            gauge_names=[g.name for g in case.gauges], gauge_x=np.array([g.x for g in case.gauges]),
            times=times, depths=depths, arrival_time=arrival, threshold=0.005, status="ok",
            status_reason="", fluid_particles=10, wall_particles=5, steps=len(times),
            simulated_time=3.5, wall_time=0.01, dp=case.numerics.dp,
            smoothing_length=1.5 * case.numerics.dp, sound_speed=5.0)
        ds = build_run_dataset(record, case_to_toml(case), sha, case.case.name, case.observations)
        write_netcdf_atomic(ds, out_path)
        return ds


@pytest.fixture
def closed(monkeypatch):
    import mudflow_cli.runner as runner_module

    def install(**kw):
        runner = ClosedFormRunner(**kw)
        monkeypatch.setattr(runner_module, "run_case", runner)
        return runner
    return install


def call_main(*args) -> int:
    from mudflow_cli.cli import main

    with pytest.raises(SystemExit) as info:
        main([str(a) for a in args])
    return info.value.code or 0


def case_file(tmp_path: Path, interval: float = 0.0001) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml().replace("interval = 0.01", f"interval = {interval!r}"))
    return path


# --------------------------------------------------------------------------- the reader

def recompute(path: Path, formal_order: float = 2.0) -> dict:
    """An independent reader of a convergence file (plain xarray, not mudsph's code): from
    arrival_time(dp, gauge) alone, Celik et al.'s p (root of the power law through the three
    finest levels), phi_ext (eq. 4), Fs (issue 23's rule) and the GCI (eq. 5); NaN where the file
    says there is no order (then the two-level GCI with the formal order and Fs = 3)."""
    ds = xr.open_dataset(path).set_xindex("gauge_name")
    h = ds["dp"].values
    out = {"p": [], "ext": [], "gci": [], "fs": []}
    for k in range(ds.sizes["gauge"]):
        phi = ds["arrival_time"].values[:, k]
        r21, r32 = h[1] / h[0], h[2] / h[1]
        e21, e32 = phi[1] - phi[0], phi[2] - phi[1]
        e_a = abs(e21 / phi[0])
        if str(ds["convergence"].values[k]) == "monotone":
            p = brentq(lambda q: r21 ** q * (r32 ** q - 1) / (r21 ** q - 1) - e32 / e21, 1e-9, 50)
            fs = 1.25 if 0.5 <= p <= 2 * formal_order else 3.0
            pg = p if fs == 1.25 else min(p, formal_order)
            out["p"].append(p)
            out["ext"].append((r21 ** p * phi[0] - phi[1]) / (r21 ** p - 1))
            out["gci"].append(fs * e_a / (r21 ** pg - 1))
            out["fs"].append(fs)
        else:
            out["p"].append(math.nan)
            out["ext"].append(math.nan)
            out["gci"].append(3.0 * e_a / (r21 ** formal_order - 1))
            out["fs"].append(3.0)
    ds.close()
    return {k: np.array(v) for k, v in out.items()}


def assert_file_agrees_with_reader(path: Path) -> xr.Dataset:
    ds = xr.load_dataset(path).set_xindex("gauge_name")
    ref = recompute(path, float(ds.attrs["formal_order"]))
    np.testing.assert_allclose(ds["observed_order"].values, ref["p"], rtol=1e-9)
    np.testing.assert_allclose(ds["extrapolated_arrival_time"].values, ref["ext"], rtol=1e-9)
    np.testing.assert_allclose(ds["gci"].values, ref["gci"], rtol=1e-9)
    np.testing.assert_array_equal(ds["safety_factor"].values, ref["fs"])
    # u_num is the quadrature sum of the parts the file gives
    parts = np.stack([ds["gci"].values * np.abs(ds["arrival_time"].values[0]),
                      ds["roundoff_sd"].values, ds["time_step_uncertainty"].values])
    np.testing.assert_allclose(ds["numerical_uncertainty"].values,
                               np.sqrt(np.nansum(parts ** 2, axis=0)), rtol=1e-12)
    return ds


# --------------------------------------------------------------------------- stand-in runs

def test_the_ladder_gives_the_closed_forms_order_limit_and_parts(tmp_path, closed, capsys):
    runner = closed()
    path = case_file(tmp_path)
    out = tmp_path / "out" / "tiny.convergence.nc"
    assert call_main("convergence", path, "-o", out, "--workers", 1, "--dt-ratio", 2, "-q") == 0
    assert len(runner.calls) == 3 + 2 + 1                  # 3 levels, 2 more skins, 1 dt run
    ds = assert_file_agrees_with_reader(out)
    assert ds.attrs["mudsph_kind"] == "convergence" and ds.attrs["finest_dp_m"] == 0.01
    np.testing.assert_allclose(ds["dp"].values, DPS)
    g1, g2, g3 = (ds.sel(gauge_name=g) for g in ("G1", "G2", "G3"))
    # G1: order 1.5 and the limit 1.0 of phi = 1 + 40 dp^1.5
    assert str(g1["convergence"].values) == "monotone"
    assert float(g1["observed_order"]) == pytest.approx(1.5, abs=1e-9)
    assert float(g1["extrapolated_arrival_time"]) == pytest.approx(1.0, abs=1e-9)
    phi1 = 1.0 + 40.0 * 0.01 ** 1.5
    assert float(g1["gci"]) == pytest.approx(1.25 * 40 * 0.01 ** 1.5 / phi1, rel=1e-8)
    # time step: 4 ms earlier at dt / 2, first order, coarse-level GCI with Fs 3: 3 x 4 x 2 ms
    assert float(g1["time_step_uncertainty"]) == pytest.approx(0.024, rel=1e-9)
    assert float(g1["roundoff_sd"]) == 0.0
    assert float(g1["numerical_uncertainty"]) == pytest.approx(
        math.hypot(float(g1["gci"]) * phi1, 0.024), rel=1e-12)
    # G2 oscillates: no order, Fs 3; G3 is flat in dp: within its 2 ms round-off scatter
    assert str(g2["convergence"].values) == "oscillating" and np.isnan(float(g2["observed_order"]))
    assert float(g2["safety_factor"]) == 3.0
    assert str(g3["convergence"].values) == "within-noise"
    np.testing.assert_allclose(g3["roundoff_arrival_time"].values, [3.0, 3.002, 3.004])
    assert float(g3["roundoff_sd"]) == pytest.approx(0.002, rel=1e-9)
    assert float(g3["numerical_uncertainty"]) == pytest.approx(0.002, rel=1e-9)  # GCI 0, dt 0
    np.testing.assert_allclose(ds["neighbour_skin"].values, [0.2, 0.25, 0.3])
    text = capsys.readouterr().out
    assert "G1:" in text and "p = 1.5" in text and "u_num" in text
    assert "NOT in the asymptotic range" in text and "oscillation" in text
    assert (out.parent / "tiny.convergence.png").stat().st_size > 5000
    # rerun: every run is found done, nothing is recomputed, the same file comes out
    first = xr.load_dataset(out)
    again = closed()
    assert call_main("convergence", path, "-o", out, "--workers", 1, "--dt-ratio", 2, "-q") == 0
    assert again.calls == []
    second = xr.load_dataset(out)
    for d in (first, second):
        d.attrs.pop("history")
    xr.testing.assert_identical(second, first)
    # the finest level is the case itself: same run id as `mudsph run` of the file would have
    from mudflow_cli.config.case import load_case
    assert ds.attrs["finest_run_id"] == case_sha256(load_case(path))[:16]


def test_a_failed_level_is_left_out_and_the_exit_code_is_1(tmp_path, closed, capsys):
    closed(fail_dp=0.015)
    out = tmp_path / "tiny.convergence.nc"
    assert call_main("convergence", case_file(tmp_path), "-o", out, "--workers", 1,
                     "--skins", 1, "-q") == 1
    ds = xr.load_dataset(out)
    assert list(ds["status"].values) == ["ok", "failed", "ok"]
    assert np.isnan(ds["arrival_time"].values[1]).all()
    # the two levels left make a two-level GCI (r = 2.25), no order
    assert set(ds["convergence"].values.astype(str)) == {"two-level"}
    phi = ds["arrival_time"].values
    np.testing.assert_allclose(ds["gci"].values,
                               3 * np.abs((phi[0] - phi[2]) / phi[0]) / (2.25 ** 2 - 1), rtol=1e-12)
    assert np.isnan(ds["roundoff_sd"].values).all()          # --skins 1: no repeats
    text = capsys.readouterr()
    assert "failed" in text.out and "FloatingPointError" in text.err


def test_no_arrival_at_the_finest_level_gives_no_gci(tmp_path, closed):
    closed(fail_dp=0.01)
    out = tmp_path / "tiny.convergence.nc"
    assert call_main("convergence", case_file(tmp_path), "-o", out, "--workers", 1,
                     "--skins", 1, "-q") == 1
    ds = xr.load_dataset(out)
    assert set(ds["convergence"].values.astype(str)) == {"no-data"}
    assert np.isnan(ds["gci"].values).all() and np.isnan(ds["numerical_uncertainty"].values).all()
    assert "finest dp" in str(ds["convergence_reason"].values[0])


def test_the_ladder_options_and_dry_run(tmp_path, closed, capsys):
    runner = closed()
    path = case_file(tmp_path)
    assert call_main("convergence", path, "--dp", "0.02,0.01,0.03", "--skins", 4, "--dry-run",
                     "--runs-dir", tmp_path / "r") == 0
    text = capsys.readouterr().out
    for name in ("dp-0.01", "dp-0.02", "dp-0.03", "skin-0.25", "skin-0.3", "skin-0.35"):
        assert name in text
    assert runner.calls == [] and not (tmp_path / "r").exists()
    assert call_main("convergence", path, "--ratio", 1.8, "--dry-run", "--runs-dir",
                     tmp_path / "r") == 0
    text = capsys.readouterr().out
    assert "dp-0.018 " in text and "dp-0.0324" in text
    # every time-step coefficient is divided by the ratio
    from mudflow_cli.config.case import load_case
    from mudflow_cli.convergence.ladder import ladder_campaign, plan_ladder
    plan, _ = plan_ladder(load_case(path), dt_ratio=2.0)
    cfg = ladder_campaign(path, [], plan)
    dt = [r for r in cfg.runs if r.variant == "dt-2"][0].case.numerics
    assert (dt.cfl, dt.force_cfl, dt.viscous_cfl, dt.dp) == (0.1, 0.125, 0.0625, 0.01)


@pytest.mark.parametrize("args, message", [
    (["--dp", "0.01,abc"], "--dp: expected a comma-separated list of spacings in m"),
    (["--dp", "0.01"], "--dp: expected at least two spacings"),
    (["--dp", "0.01,0.01,0.02"], "--dp: expected distinct spacings"),
    (["--dp", "0.01,-0.02"], "--dp: expected spacings > 0 m, got -0.02"),
    (["--ratio", "1.2"], "--ratio: expected a refinement ratio >= 1.3, got 1.2"),
    (["--dt-ratio", "1"], "--dt-ratio: expected a ratio >= 1.3 (2 halves the time step), got 1"),
    (["--skins", "0"], "--skins: expected a number of runs >= 1 at the finest dp, got 0"),
    (["--dp", "0.01,0.02", "--ratio", "2"], "--ratio: expected either --dp or --ratio"),
    (["--set", "numerics.dp=-1"], "numerics.dp"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, closed, capsys, args, message):
    runner = closed()
    assert call_main("convergence", case_file(tmp_path), *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert runner.calls == []


def test_close_levels_warn(tmp_path, closed, capsys):
    closed()
    assert call_main("convergence", case_file(tmp_path), "--dp", "0.01,0.012,0.02",
                     "--dry-run") == 0
    assert "0.012 / 0.01 = 1.2 < 1.3" in capsys.readouterr().err


# --------------------------------------------------------------------------- real runs

def _cli(*args, **kw):
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-m", "mudflow_cli.cli", "convergence",
                             *map(str, args)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, **kw)


def test_a_real_ladder_killed_and_resumed(tmp_path):
    """The tiny flume (dp 10 / 15 / 22.5 mm, gauges sampled every 1 ms), 2 skins and dt / 2: five
    real runs. Killed (SIGKILL, command and workers at once) once a run has finished, then rerun:
    finished runs are kept (same inode and mtime), the file is written, read back by the
    independent reader and CF-clean."""
    from test_cf_compliance import cf_findings

    path = case_file(tmp_path, interval=0.001)
    out = tmp_path / "tiny.convergence.nc"
    runs_dir = tmp_path / "runs" / "tiny-lc-convergence"
    args = (path, "-o", out, "--skins", 2, "--dt-ratio", 2, "--workers", 2, "--quiet")
    p = _cli(*args, start_new_session=True)
    deadline = time.time() + 240
    while not list(runs_dir.glob("*/result.nc")):
        assert p.poll() is None, p.stderr.read().decode()
        assert time.time() < deadline, "no result.nc appeared"
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    before = {q.parent.name: (q.stat().st_ino, q.stat().st_mtime_ns)
              for q in runs_dir.glob("*/result.nc")}
    assert 1 <= len(before) < 5 and not out.exists()
    p = _cli(*args)
    stdout, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()
    after = {q.parent.name: (q.stat().st_ino, q.stat().st_mtime_ns)
             for q in runs_dir.glob("*/result.nc")}
    assert len(after) == 5 and {k: after[k] for k in before} == before
    ds = assert_file_agrees_with_reader(out)
    assert list(ds["status"].values) == ["ok"] * 3
    assert list(ds["repeat_status"].values) == ["ok"] * 2
    assert np.isfinite(ds["arrival_time"].values).all()
    assert np.isfinite(ds["time_step_arrival_time"].values).all()
    assert np.isfinite(ds["numerical_uncertainty"].values).all()
    # the levels are the runs: each level's arrival is that run's own result
    for i, rid in enumerate(ds["run_id"].values):
        with xr.open_dataset(runs_dir / str(rid) / "result.nc") as run:
            np.testing.assert_array_equal(run["arrival_time"].values, ds["arrival_time"].values[i])
            assert float(run.attrs["dp_m"]) == ds["dp"].values[i]
    assert "u_num" in stdout.decode()
    pytest.importorskip("compliance_checker")
    found = cf_findings(out)
    assert found["errors"] == [] and found["warnings"] == [] and found["exceptions"] == [], found


def test_the_arrival_resolution_is_the_step_since_0_4_and_the_interval_before():
    """A difference between levels counts only above the step an arrival is known to: the
    runs' largest mean time step when every run resolved its arrivals to the step (0.4.0 and
    later), the gauge interval when any run is older (its arrival was a sample)."""
    from mudflow_cli.convergence.analysis import arrival_resolution

    def merged(versions):
        return xr.Dataset({"mudsph_version": ("run", np.array(versions, dtype=object)),
                           "steps": ("run", np.array([1000, 4000, 500])),
                           "simulated_time_s": ("run", np.array([2.0, 2.0, 2.1]))},
                          coords={"variant": ("run", np.array(["a", "b", "c"], dtype=object))})
    new = merged(["0.4.0", "0.4.0", "0.10.1"])
    assert arrival_resolution(new, ["a", "b"], 0.005) == 2.0 / 1000
    assert arrival_resolution(new, ["a", "b", "c"], 0.005) == 2.1 / 500
    assert arrival_resolution(merged(["0.4.0", "0.3.0", "0.4.0"]), ["a", "b"], 0.005) == 0.005
    assert arrival_resolution(merged(["0.4.0", "", "0.4.0"]), ["a", "b"], 0.005) == 0.005
