"""Run dataset (build / atomic write / read) and VTU+PVD particle snapshots."""

from __future__ import annotations

import base64
import os
import xml.etree.ElementTree as ET
from datetime import datetime
from types import SimpleNamespace

import netCDF4
import numba
import numpy as np
import pytest
import xarray as xr

import mudflow_cli
from mudflow_cli.errors import UserError
from mudflow_cli.io import atomic, netcdf
from mudflow_cli.io.netcdf import build_run_dataset, open_mudsph_dataset, write_netcdf_atomic
from mudflow_cli.io.snapshots import write_vtu_series
from mudflow_cli.records import RunRecord, Snapshot

CASE_TOML = '[case]\nname = "t"\ndescription = "τc = 19 Pa, \\"quoted\\""\n\n[material]\ndensity = 1410.0\n'
SHA = "0123456789abcdef" * 4


def make_snapshot(t, n, seed, removed=()):
    rng = np.random.default_rng(seed)
    arrays = {k: rng.normal(size=n) for k in ("x", "y", "u", "v", "pressure", "density", "viscosity")}
    for i in removed:
        for k in arrays:
            arrays[k][i] = np.nan
    return Snapshot(time=t, **arrays)


def make_record(snapshots=(), ntime=7):
    times = np.arange(ntime) * 0.005
    depths = np.outer(times, [1.0, 0.5, 0.0]) * 0.1  # G3 never reached
    return RunRecord(
        gauge_names=["G1", "G2", "G3"],
        gauge_x=np.array([0.5, 1.0, 2.0]),
        times=times,
        depths=depths,
        arrival_time=np.array([0.01, 0.025, np.nan]),
        threshold=0.001,
        status="unstable",
        status_reason="t = 0.03 s: velocity > 10 sqrt(g H)",
        fluid_particles=1234,
        wall_particles=567,
        steps=89,
        simulated_time=0.03,
        wall_time=1.5,
        dp=0.0029,
        smoothing_length=0.00435,
        sound_speed=5.86,
        dt_min=1.5e-5,
        dt_max=2.5e-5,
        outflow_particles=3,
        snapshots=list(snapshots),
    )


OBS = {"source": "Laigle & Coussot (1997), digitised", "relative_sigma": 0.076, "arrival_time": {"G1": 1.2, "G3": 2.5}}


def build(record=None, observations=OBS):
    return build_run_dataset(record or make_record(), CASE_TOML, SHA, "t", observations)


def test_dataset_contents_follow_the_contract():
    snaps = [make_snapshot(0.0, 5, 1), make_snapshot(0.1, 3, 2, removed=[1])]
    ds = build(make_record(snaps))
    assert ds.sizes == {"gauge": 3, "elapsed_time": 7, "snapshot": 2, "particle": 5}
    assert list(ds["gauge"].values) == ["G1", "G2", "G3"]
    np.testing.assert_array_equal(ds["elapsed_time"], np.arange(7) * 0.005)
    np.testing.assert_array_equal(ds["gauge_x"], [0.5, 1.0, 2.0])
    assert ds["depth"].dims == ("elapsed_time", "gauge")
    np.testing.assert_array_equal(ds["arrival_time"], [0.01, 0.025, np.nan])
    np.testing.assert_array_equal(ds["observed_arrival_time"], [1.2, np.nan, 2.5])
    np.testing.assert_array_equal(ds["snapshot_time"], [0.0, 0.1])
    # snapshot 1 has 3 particles: padded with NaN to 5; its removed particle stays NaN
    px = ds["particle_x"].values
    np.testing.assert_array_equal(px[0], snaps[0].x)
    np.testing.assert_array_equal(px[1, :3], snaps[1].x)
    assert np.isnan(px[1, 3:]).all() and np.isnan(px[1, 1])
    np.testing.assert_array_equal(ds["particle_viscosity"].values[1, :3], snaps[1].viscosity)
    a = ds.attrs
    assert a["Conventions"] == "CF-1.8"
    assert a["mudsph_kind"] == "run"
    assert a["case_toml"] == CASE_TOML and a["case_sha256"] == SHA and a["case_name"] == "t"
    assert a["mudsph_version"] == mudflow_cli.__version__
    assert a["numba_version"] == numba.__version__
    assert a["status"] == "unstable" and a["status_reason"].startswith("t = 0.03 s")
    assert (a["fluid_particles"], a["wall_particles"], a["outflow_particles"], a["steps"]) == (1234, 567, 3, 89)
    assert a["simulated_time_s"] == 0.03 and a["wall_time_s"] == 1.5
    assert a["dp_m"] == 0.0029 and a["smoothing_length_m"] == 0.00435 and a["sound_speed_m_s"] == 5.86
    assert a["dt_min_s"] == 1.5e-5 and a["dt_max_s"] == 2.5e-5 and a["threshold_m"] == 0.001
    assert a["observations_source"] == OBS["source"] and a["observations_relative_sigma"] == 0.076
    stamp, rest = a["history"].split(" ", 1)
    assert datetime.fromisoformat(stamp).tzinfo is not None
    assert rest.startswith(f"mudsph {mudflow_cli.__version__}")
    for key in ("title", "source"):
        assert isinstance(a[key], str) and a[key]


def test_every_variable_has_cf_units_and_long_name(tmp_path):
    ds = build(make_record([make_snapshot(0.0, 4, 3)]))
    expected_units = {
        "elapsed_time": "s", "gauge_x": "m", "arrival_time": "s", "depth": "m", "observed_arrival_time": "s",
        "snapshot_time": "s", "particle_x": "m", "particle_y": "m", "particle_u": "m/s",
        "particle_v": "m/s", "particle_pressure": "Pa", "particle_density": "kg/m3",
        "particle_viscosity": "Pa s", "front_position": "m", "front_velocity": "m/s",
    }
    back = open_mudsph_dataset(write_netcdf_atomic(ds, tmp_path / "run.nc"))
    for d in (ds, back):
        for name, var in d.variables.items():
            assert "units" in var.attrs, name
            assert var.attrs.get("long_name"), name
        for name, units in expected_units.items():
            assert d[name].attrs["units"] == units, name
        for name in ("elapsed_time", "snapshot_time"):   # seconds after the gate opened, not dates
            assert "standard_name" not in d[name].attrs and "since" not in d[name].attrs["units"]
            assert d[name].dtype == np.float64


def test_front_position_and_velocity_variables(tmp_path):
    record = make_record()
    assert build(record)["front_position"].isnull().all()          # a record without a front
    record.front_position = np.array([np.nan, 0.0, 0.01, 0.03, 0.05, 0.06, 0.065])
    record.front_velocity = np.linspace(0.0, 1.0, 7)
    record.front_spacing = 0.001
    ds = build(record)
    for name in ("front_position", "front_velocity"):
        assert ds[name].dims == ("elapsed_time",)
        assert ds[name].attrs["grid_spacing_m"] == 0.001 and ds[name].attrs["threshold_m"] == 0.001
        assert "docs/gauges.md" in ds[name].attrs["comment"]
    back = open_mudsph_dataset(write_netcdf_atomic(ds, tmp_path / "run.nc"))
    np.testing.assert_array_equal(back["front_position"].values, record.front_position)
    np.testing.assert_array_equal(back["front_velocity"].values, record.front_velocity)
    record.front_velocity = np.zeros(3)
    with pytest.raises(ValueError, match="front_velocity"):
        build(record)


def test_round_trip_every_variable_and_attribute(tmp_path):
    snaps = [make_snapshot(0.0, 6, 4), make_snapshot(0.05, 4, 5, removed=[0, 3])]
    ds = build(make_record(snaps))
    path = write_netcdf_atomic(ds, tmp_path / "deep" / "er" / "run.nc")  # parents created
    assert path == tmp_path / "deep" / "er" / "run.nc" and path.is_file()
    back = open_mudsph_dataset(path)
    assert set(back.variables) == set(ds.variables)
    assert back.attrs == ds.attrs
    for name, var in ds.variables.items():
        b = back[name]
        assert b.dims == var.dims, name
        assert b.attrs == var.attrs, name
        if var.dtype.kind == "O":
            assert [str(v) for v in b.values] == [str(v) for v in var.values]
        else:
            np.testing.assert_array_equal(b.values, var.values, err_msg=name)  # NaN == NaN here
    assert np.isnan(back["arrival_time"].sel(gauge="G3"))
    assert back.attrs["case_toml"] == CASE_TOML  # verbatim, unicode and quotes included
    # loaded into memory, not lazily backed by the file
    os.remove(path)
    assert float(back["depth"].sum()) == pytest.approx(float(ds["depth"].sum()))


def test_round_trip_without_observations_or_samples(tmp_path):
    rec = make_record(ntime=0)
    rec.status, rec.status_reason = "failed", ""
    ds = build(rec, observations=None)
    assert "observed_arrival_time" not in ds and "observations_source" not in ds.attrs
    assert "snapshot_time" not in ds and "particle_x" not in ds
    back = open_mudsph_dataset(write_netcdf_atomic(ds, tmp_path / "f.nc"))
    assert back.sizes["elapsed_time"] == 0 and back["depth"].shape == (0, 3)
    assert back.attrs["status_reason"] == "" and back.attrs["status"] == "failed"


def test_observations_object_and_unknown_gauge():
    obj = SimpleNamespace(source="s", relative_sigma=0.1, arrival_time={"G2": 3.0})
    ds = build(observations=obj)
    np.testing.assert_array_equal(ds["observed_arrival_time"], [np.nan, 3.0, np.nan])
    assert ds.attrs["observations_relative_sigma"] == 0.1
    with pytest.raises(UserError) as exc:
        build(observations={"source": "s", "relative_sigma": 0.1, "arrival_time": {"G9": 1.0, "G1": 1.0}})
    assert len(exc.value.lines) == 1
    assert "observations.arrival_time.G9" in exc.value.lines[0] and "'G9'" in exc.value.lines[0]


def test_large_variables_are_zlib_compressed(tmp_path):
    ds = build(make_record([make_snapshot(0.0, 50, 6)]))
    path = write_netcdf_atomic(ds, tmp_path / "c.nc")
    with netCDF4.Dataset(path) as nc:
        for name in ("depth", "particle_x", "particle_pressure"):
            assert nc[name].filters()["zlib"], name


def test_temp_file_name_and_location(tmp_path, monkeypatch):
    seen = []
    real = netcdf._write_file

    def spy(ds, path):
        seen.append(path)
        real(ds, path)
        assert path.is_file() and not (tmp_path / "run.nc").exists()

    monkeypatch.setattr(netcdf, "_write_file", spy)
    write_netcdf_atomic(build(), tmp_path / "run.nc")
    assert seen == [tmp_path / f".run.nc.tmp-{os.getpid()}"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]


def _half_writer(ds, path):
    """Write a real file, truncate it to half, then fail like a full disk."""
    ds.to_netcdf(path, engine="netcdf4")
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(size // 2)
    raise OSError(28, "No space left on device")


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(netcdf, "_write_file", _half_writer)
    with pytest.raises(UserError) as info:          # one line naming the file, no traceback
        write_netcdf_atomic(build(), tmp_path / "run.nc")
    assert info.value.lines == [f"{tmp_path / 'run.nc'}: cannot write: No space left on device"]
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_existing_file(tmp_path, monkeypatch):
    path = tmp_path / "run.nc"
    old = build()
    write_netcdf_atomic(old, path)
    before = path.read_bytes()
    rec = make_record()
    rec.status = "ok"
    for failure in (_half_writer, None):
        if failure is None:  # the write completes but fsync fails: still not renamed into place
            monkeypatch.undo()

            def failure_fsync(p, directory=False):
                raise OSError(5, "Input/output error")

            monkeypatch.setattr(atomic, "_fsync", failure_fsync)
        else:
            monkeypatch.setattr(netcdf, "_write_file", failure)
        with pytest.raises(UserError):
            write_netcdf_atomic(build(rec), path)
        assert path.read_bytes() == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]
    monkeypatch.undo()
    assert open_mudsph_dataset(path).attrs["status"] == "unstable"


def test_interrupt_removes_temp_file(tmp_path, monkeypatch):
    def interrupted(ds, path):
        path.write_bytes(b"CDF\x01partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(netcdf, "_write_file", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_netcdf_atomic(build(), tmp_path / "run.nc")
    assert list(tmp_path.iterdir()) == []


def test_open_rejects_non_mudsph_files(tmp_path):
    text = tmp_path / "notes.nc"
    text.write_text("hello\n")
    with pytest.raises(UserError) as exc:
        open_mudsph_dataset(text)
    assert exc.value.lines == [f"{text}: not a netCDF file"]

    plain = tmp_path / "plain.nc"
    xr.Dataset({"a": ("x", np.arange(3.0))}).to_netcdf(plain, engine="netcdf4")
    with pytest.raises(UserError) as exc:
        open_mudsph_dataset(plain)
    assert exc.value.lines == [f"{plain}: not a mudsph dataset (no mudsph_kind attribute)"]

    missing = tmp_path / "missing.nc"
    with pytest.raises(UserError) as exc:
        open_mudsph_dataset(missing)
    assert exc.value.lines == [f"{missing}: no such file"]


def test_rewrite_over_an_opened_dataset(tmp_path):
    path = tmp_path / "run.nc"
    write_netcdf_atomic(build(), path)
    ds = open_mudsph_dataset(path)
    ds.attrs["note"] = "scored"
    write_netcdf_atomic(ds, path)  # the file must not be held open by the reader
    assert open_mudsph_dataset(path).attrs["note"] == "scored"


# --------------------------------------------------------------------------- VTU / PVD


def _decode(da):
    dtype = {"Float64": "<f8", "Int64": "<i8", "UInt8": "u1"}[da.get("type")]
    assert da.get("format") == "binary"
    raw = base64.b64decode(da.text.strip())
    nbytes = int(np.frombuffer(raw[:4], "<u4")[0])
    assert nbytes == len(raw) - 4
    values = np.frombuffer(raw[4:], dtype)
    ncomp = int(da.get("NumberOfComponents", "1"))
    return values.reshape(-1, ncomp) if ncomp > 1 else values


def test_vtu_series_round_trip(tmp_path):
    snaps = [make_snapshot(0.0, 6, 7), make_snapshot(0.125, 6, 8, removed=[2, 5]), make_snapshot(0.25, 0, 9)]
    pvd = write_vtu_series(snaps, tmp_path / "vtk", "run")
    assert pvd == tmp_path / "vtk" / "run.pvd"
    names = sorted(p.name for p in (tmp_path / "vtk").iterdir())
    assert names == ["run.pvd", "run_00000.vtu", "run_00001.vtu", "run_00002.vtu"]  # no temp files

    root = ET.parse(pvd).getroot()
    assert root.get("type") == "Collection"
    sets = root.find("Collection").findall("DataSet")
    assert [float(s.get("timestep")) for s in sets] == [0.0, 0.125, 0.25]
    assert [s.get("file") for s in sets] == ["run_00000.vtu", "run_00001.vtu", "run_00002.vtu"]

    for snap, entry in zip(snaps, sets):
        vtu = ET.parse(pvd.parent / entry.get("file")).getroot()
        assert vtu.get("type") == "UnstructuredGrid"
        live = np.isfinite(snap.x)
        n = int(live.sum())
        piece = vtu.find("UnstructuredGrid/Piece")
        assert int(piece.get("NumberOfPoints")) == n and int(piece.get("NumberOfCells")) == n
        tv = vtu.find("UnstructuredGrid/FieldData/DataArray")
        assert tv.get("Name") == "TimeValue" and _decode(tv)[0] == snap.time
        pts = _decode(piece.find("Points/DataArray")).reshape(n, 3)
        np.testing.assert_array_equal(pts[:, 0], snap.x[live])
        np.testing.assert_array_equal(pts[:, 1], snap.y[live])
        np.testing.assert_array_equal(pts[:, 2], 0.0)
        cells = {d.get("Name"): _decode(d) for d in piece.find("Cells")}
        np.testing.assert_array_equal(cells["connectivity"], np.arange(n))
        np.testing.assert_array_equal(cells["offsets"], np.arange(1, n + 1))
        np.testing.assert_array_equal(cells["types"], np.ones(n))  # VTK_VERTEX
        pdata = {d.get("Name"): _decode(d) for d in piece.find("PointData")}
        assert set(pdata) == {"velocity", "pressure", "density", "viscosity"}
        vel = pdata["velocity"].reshape(n, 3)
        np.testing.assert_array_equal(vel[:, 0], snap.u[live])
        np.testing.assert_array_equal(vel[:, 1], snap.v[live])
        np.testing.assert_array_equal(vel[:, 2], 0.0)
        for key in ("pressure", "density", "viscosity"):
            np.testing.assert_array_equal(pdata[key], getattr(snap, key)[live])
