"""`mudsph run` end to end, in a subprocess, on a tiny real flume."""

import os
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
import xarray as xr

TINY = """
[case]
name = "tiny-flume"
[material]
density = 1410.0
yield_stress = 19.0
consistency = 3.5
flow_index = 0.3333333333
[geometry]
slope = 0.21
reservoir = "wedge"
gate_height = 0.14
flume_length = 0.6
[[gauges]]
name = "near"
x = 0.1
[[gauges]]
name = "mid"
x = 0.2
[[gauges]]
name = "far"
x = 0.3
[gauge_settings]
threshold = 0.01
interval = 0.01
[numerics]
dp = 0.01
[run]
end_time = {end_time}
stop_after_last_arrival = 0.05
"""


def mudsph(*args, **kw):
    return subprocess.run([sys.executable, "-m", "mudflow_cli.cli", *args], capture_output=True,
                          text=True, **kw)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    case = d / "tiny.toml"
    case.write_text(TINY.format(end_time=1.5))
    out = d / "tiny.nc"
    proc = mudsph("run", str(case), "-o", str(out), "--quiet", "--threads", "1")
    return proc, out


def test_run_writes_a_complete_cf_dataset(tiny_run):
    proc, out = tiny_run
    assert proc.returncode == 0, proc.stderr
    ds = xr.open_dataset(out)
    for name in ("gauge_x", "arrival_time", "depth", "elapsed_time", "gauge_name"):
        assert name in ds.variables
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    for attr in ("case_toml", "case_sha256", "mudsph_version", "numba_version", "status",
                 "status_reason", "fluid_particles", "wall_particles", "steps",
                 "simulated_time_s", "wall_time_s", "Conventions", "history"):
        assert attr in ds.attrs, attr
    assert ds.attrs["status"] == "ok" and ds.attrs["status_reason"] == ""
    assert ds.attrs["Conventions"].startswith("CF-")
    # the stored case is the resolved case, and its hash is the hash of that text
    resolved = tomllib.loads(ds.attrs["case_toml"])
    assert resolved["numerics"]["dp"] == 0.01 and resolved["case"]["name"] == "tiny-flume"
    assert ds.attrs["fluid_particles"] == pytest.approx(0.5 * 0.14 ** 2 / 0.21 / 0.01 ** 2, rel=0.05)
    assert len(ds.attrs["case_sha256"]) == 64


def test_arrival_times_and_depth_histories_are_physical(tiny_run):
    proc, out = tiny_run
    ds = xr.open_dataset(out)
    arrival = ds["arrival_time"].values
    assert np.all(np.isfinite(arrival))
    assert np.all(np.diff(arrival) > 0)                   # farther gauges are reached later
    depth = ds["depth"].values
    t = ds["elapsed_time"].values
    assert np.all(depth >= 0)
    threshold = 0.01
    for k in range(arrival.size):
        before = t < arrival[k] - 1e-9
        assert np.all(depth[before, k] < threshold)
        assert depth[np.searchsorted(t, arrival[k]), k] >= threshold
        assert depth[0, k] == 0.0                        # dry bed at t = 0
    # the stop rule: 0.05 s after the last arrival (one sampling interval of slack)
    assert ds.attrs["simulated_time_s"] == pytest.approx(arrival.max() + 0.05, abs=0.011)
    # and the table on stdout shows them
    for name, value in zip(ds["gauge_name"].values, arrival):    # CF labels on disk (io/cf.py)
        assert name in proc.stdout and f"{value:.3f}" in proc.stdout


def test_a_run_killed_half_way_leaves_no_file(tmp_path):
    case = tmp_path / "long.toml"
    case.write_text(TINY.format(end_time=60.0).replace("stop_after_last_arrival = 0.05",
                                                       "stop_after_last_arrival = 60.0"))
    out = tmp_path / "long.nc"
    p = subprocess.Popen([sys.executable, "-m", "mudflow_cli.cli", "run", str(case), "-o",
                          str(out), "--threads", "1"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(6.0)                                      # imported, compiled or cached, running
    assert p.poll() is None, p.communicate()
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    assert not out.exists()
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".nc") or ".tmp" in f]


def test_an_interrupted_run_writes_what_it_has_with_its_reason(tmp_path):
    case = tmp_path / "long.toml"
    case.write_text(TINY.format(end_time=60.0).replace("stop_after_last_arrival = 0.05",
                                                       "stop_after_last_arrival = 60.0"))
    out = tmp_path / "long.nc"
    p = subprocess.Popen([sys.executable, "-m", "mudflow_cli.cli", "run", str(case), "-o",
                          str(out), "--threads", "1"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    # the first progress line (in a log: at the first report, 0.2 s into the time loop) says
    # the run is stepping; a fixed wait fell inside the imports on a loaded machine
    first = p.stderr.readline()
    assert first.startswith("mudsph: t = "), first
    time.sleep(2.0)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    stderr = first + stderr
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr
    ds = xr.open_dataset(out)
    assert ds.attrs["status"] == "failed" and "interrupted" in ds.attrs["status_reason"]
    assert ds.attrs["simulated_time_s"] > 0 and ds.sizes["elapsed_time"] > 1
    # Ctrl-C lands between steps: the state there is checkpointed, for `mudsph run --resume`
    from mudflow_cli.io.checkpoint import checkpoint_path, read_header

    head = read_header(checkpoint_path(out))
    assert head["simulated_time_s"] == ds.attrs["simulated_time_s"]
    assert f"checkpoint: {checkpoint_path(out)}" in stderr


def test_run_writes_front_position_and_velocity(tiny_run):
    proc, out = tiny_run
    ds = xr.open_dataset(out)
    t = ds["elapsed_time"].values
    front = ds["front_position"].values
    velocity = ds["front_velocity"].values
    assert ds["front_position"].dims == ("elapsed_time",) and ds["front_position"].attrs["units"] == "m"
    assert ds["front_velocity"].attrs["units"] == "m/s"
    ok = np.isfinite(front)
    assert ok[-1] and ok.sum() > 0.9 * ok.size
    spacing = ds["front_position"].attrs["grid_spacing_m"]
    np.testing.assert_allclose(front[ok] / spacing, np.round(front[ok] / spacing), atol=1e-6)
    # the front passes each gauge when the gauge sees the arrival (same threshold, same depth)
    for x, arrival in zip(ds["gauge_x"].values, ds["arrival_time"].values):
        k = np.searchsorted(t, arrival)
        assert front[k] >= x - 1e-9 and (k == 0 or not front[k - 1] >= x + spacing)
    interior = np.arange(1, t.size - 1)
    np.testing.assert_allclose(velocity[interior], (front[interior + 1] - front[interior - 1])
                               / (t[interior + 1] - t[interior - 1]))


def test_arrival_times_do_not_depend_on_the_sampling_interval(tmp_path):
    """Arrivals are resolved to the time step (gauges.GaugeRecorder observes every step until
    every gauge is reached), and the sampling does not touch the engine: the depth history's
    interval changes no arrival time bit, and the arrivals are not on its grid."""
    from mudflow_cli.config.case import load_case
    from mudflow_cli.simulation import simulate

    case = tmp_path / "tiny.toml"
    case.write_text(TINY.format(end_time=1.5))
    runs = {iv: simulate(load_case(case, {"gauge_settings.interval": iv}), threads=1)
            for iv in (0.01, 0.0025)}
    coarse, fine = runs[0.01], runs[0.0025]
    assert coarse.status == fine.status == "ok"
    np.testing.assert_array_equal(coarse.arrival_time, fine.arrival_time)
    assert np.all(np.isfinite(coarse.arrival_time))
    assert coarse.times.size < fine.times.size
    on_grid = np.isin(coarse.arrival_time, coarse.times)
    assert not on_grid.any(), (coarse.arrival_time, coarse.times)
    # the interpolated crossing lies within one step (at most dt_max) before the first
    # observation at or above the threshold, hence after the last sample below it
    for k, ta in enumerate(coarse.arrival_time):
        below = coarse.times[coarse.depths[:, k] < 0.01]
        assert ta > below[below < ta].max()
