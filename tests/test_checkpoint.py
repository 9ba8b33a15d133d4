"""Checkpoints (io/checkpoint.py, simulation.py): a run killed with SIGKILL after a checkpoint and
resumed with --resume gives exactly the uninterrupted run's file; a checkpoint of another case,
of another version or that is not a checkpoint at all is refused (exit 2, one line naming it)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from mudflow_cli.config.case import case_sha256, load_case
from mudflow_cli.io import checkpoint as ckpt
from sph_cases import tiny_flume_toml

REPO = Path(__file__).resolve().parents[1]

# long enough (several seconds of wall time) for a kill after the first checkpoint at 0.5 s
LONG = tiny_flume_toml(end_time=3.0, stop_after=5.0, name="ckpt") + "checkpoint_interval = 0.5\n"


def _env():
    return {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}


def mudsph(*args, **kw):
    return subprocess.run([sys.executable, "-m", "mudflow_cli.cli", *map(str, args)],
                          capture_output=True, text=True, env=_env(), **kw)


def call_main(*args) -> int:
    from mudflow_cli.cli import main

    with pytest.raises(SystemExit) as info:
        main([str(a) for a in args])
    return info.value.code or 0


def test_killed_and_resumed_equals_uninterrupted_bit_for_bit(tmp_path):
    from mudflow_cli.runner import run_case

    case_file = tmp_path / "long.toml"
    case_file.write_text(LONG)
    case = load_case(case_file)
    assert case.run.checkpoint_interval == 0.5
    reference = run_case(case, tmp_path / "reference.nc", threads=1)
    assert not ckpt.checkpoint_path(tmp_path / "reference.nc").exists()   # finished: removed
    assert reference.attrs["status"] == "ok"

    out = tmp_path / "killed.nc"
    checkpoint = ckpt.checkpoint_path(out)
    p = subprocess.Popen([sys.executable, "-m", "mudflow_cli.cli", "run", str(case_file), "-o",
                          str(out), "--threads", "1", "--quiet"], env=_env(),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.time() + 120
    while not checkpoint.exists():
        assert p.poll() is None, f"the run ended before its first checkpoint: {p.communicate()}"
        assert time.time() < deadline, "no checkpoint appeared"
        time.sleep(0.02)
    assert p.poll() is None, "the run finished already: make LONG longer"
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    assert not out.exists()
    head = ckpt.read_header(checkpoint)
    assert head["case_sha256"] == case_sha256(case)
    assert 0 < head["simulated_time_s"] < reference.attrs["simulated_time_s"]

    proc = mudsph("run", case_file, "-o", out, "--threads", "1", "--quiet", "--resume")
    assert proc.returncode == 0, proc.stderr
    assert f"resuming from {checkpoint}" in proc.stderr
    assert not checkpoint.exists()                                       # finished: removed
    resumed = xr.load_dataset(out)
    ref = xr.load_dataset(tmp_path / "reference.nc")
    assert set(resumed.variables) == set(ref.variables)
    for name in ref.variables:                     # arrival_time, depth, front_*, coordinates
        a, b = ref[name].values, resumed[name].values
        nan_ok = a.dtype.kind == "f"
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=nan_ok), name
    for name in ("steps", "simulated_time_s", "dt_min_s", "dt_max_s", "outflow_particles",
                 "viscous_iterations", "viscous_iterations_max", "status", "case_sha256"):
        assert resumed.attrs[name] == ref.attrs[name], name
    assert resumed.attrs["wall_time_s"] >= head["wall_time_s"]


def _fake_checkpoint(path: Path, **header):
    ckpt.write_checkpoint(path, {"case_sha256": "0" * 64, "simulated_time_s": 0.1, "steps": 10,
                                 "wall_time_s": 1.0, **header}, {"engine.x": np.zeros(3)})


def test_a_checkpoint_of_another_case_is_refused(tmp_path, capsys):
    (tmp_path / "a.toml").write_text(tiny_flume_toml(name="a"))
    (tmp_path / "b.toml").write_text(tiny_flume_toml(name="b", end_time=0.4))
    out = tmp_path / "a.nc"
    other = case_sha256(load_case(tmp_path / "b.toml"))
    _fake_checkpoint(ckpt.checkpoint_path(out), case_sha256=other)
    assert call_main("run", tmp_path / "a.toml", "-o", out, "--resume", "-q") == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"{ckpt.checkpoint_path(out)}: checkpoint of another case")
    assert other[:16] in line and case_sha256(load_case(tmp_path / "a.toml"))[:16] in line
    assert not out.exists()


def test_a_checkpoint_of_another_version_or_not_a_checkpoint_is_refused(tmp_path, capsys):
    (tmp_path / "a.toml").write_text(tiny_flume_toml(name="a"))
    out = tmp_path / "a.nc"
    path = ckpt.checkpoint_path(out)
    sha = case_sha256(load_case(tmp_path / "a.toml"))
    _fake_checkpoint(path, case_sha256=sha)
    with np.load(path) as z:                     # rewrite the header with another version
        arrays = {k: z[k] for k in z.files}
    head = json.loads(str(arrays.pop("header")[()]))
    with open(path, "wb") as f:
        np.savez(f, header=np.asarray(json.dumps({**head, "mudsph_version": "0.0.1"})), **arrays)
    assert call_main("run", tmp_path / "a.toml", "-o", out, "--resume", "-q") == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"{path}: checkpoint written by mudsph 0.0.1")
    path.write_bytes(b"not a zip file")
    assert call_main("run", tmp_path / "a.toml", "-o", out, "--resume", "-q") == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"{path}: not a mudsph checkpoint")


def test_checkpoint_round_trip_and_header(tmp_path):
    path = tmp_path / "r.nc.checkpoint"
    arrays = {"engine.x": np.arange(5.0), "engine.kind": np.array([0, 1], np.int8),
              "engine.status": np.asarray("ok"), "loop.dt_min": np.asarray(np.inf)}
    ckpt.write_checkpoint(path, {"case_sha256": "ab" * 32, "steps": 3}, arrays)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]        # no temporary left
    head, back = ckpt.read_checkpoint(path, "ab" * 32)
    assert head["format"] == ckpt.FORMAT and head["steps"] == 3
    assert set(back) == set(arrays)
    for k, v in arrays.items():
        assert back[k].dtype == v.dtype and np.array_equal(back[k], v)
    ckpt.remove_checkpoint(path)
    ckpt.remove_checkpoint(path)                                         # absent is fine
    assert not path.exists()
