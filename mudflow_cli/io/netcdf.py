"""The run dataset (docs/architecture.md, "Run dataset"): build it, write it atomically, read it.

One ``mudsph run`` gives one netCDF-4 file with the gauge records (depth history, arrival times),
optional particle snapshots, and the provenance needed to reproduce the run (the resolved case
TOML verbatim, its SHA-256, mudsph and Numba versions). CF-1.8 metadata: every variable carries
``units`` and ``long_name``; the file layout (gauge names as an auxiliary coordinate, times as
``elapsed_time`` in s since the gate opened) is io/cf.py's encoding.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path

import numba
import numpy as np
import xarray as xr

from mudflow_cli import __version__
from mudflow_cli.errors import UserError
from mudflow_cli.io import cf
from mudflow_cli.io.atomic import atomic_target
from mudflow_cli.records import RunRecord, Snapshot

__all__ = ["build_run_dataset", "write_netcdf_atomic", "open_mudsph_dataset", "PARTICLE_FIELDS"]

CONVENTIONS = cf.CONVENTIONS
REFERENCES = (
    "Pasculli, Minatti, Audisio & Sciarra, Insights on the application of some current SPH "
    "approaches for the study of muddy debris flow; Laigle & Coussot (1997)"
)

# snapshot field -> (variable name, units, long_name)
PARTICLE_FIELDS = {
    "x": ("particle_x", "m", "fluid particle position along the bed from the gate"),
    "y": ("particle_y", "m", "fluid particle position normal to the bed"),
    "u": ("particle_u", "m/s", "fluid particle velocity along the bed"),
    "v": ("particle_v", "m/s", "fluid particle velocity normal to the bed"),
    "pressure": ("particle_pressure", "Pa", "fluid particle pressure (eq. 7)"),
    "density": ("particle_density", "kg/m3", "fluid particle density"),
    "viscosity": ("particle_viscosity", "Pa s", "fluid particle effective viscosity (eq. 2, capped)"),
}

# the gauge sampling axis (and the snapshot times): seconds after the gate opened, plain floats
ELAPSED_TIME_ATTRS = {
    "units": "s",
    "long_name": "gauge sampling time since the gate opened",
    "comment": "seconds after the gate opened (t = 0); not a calendar time, hence no "
               "standard_name time and no 'since' units (docs/architecture.md, CF conventions)",
}

_COMPRESSION = {"zlib": True, "complevel": 4, "shuffle": True}
_KEEP_ENCODING = ("dtype", "_FillValue", "scale_factor", "add_offset", "units", "calendar")


def cf_variable(dims, data, units, long_name, **extra) -> xr.Variable:
    """A variable with ``long_name`` and, unless ``units`` is None (strings, flags), ``units``."""
    attrs = {"long_name": long_name, **extra}
    if units is not None:
        attrs["units"] = units
    return xr.Variable(dims, data, attrs)


def string_array(values) -> np.ndarray:
    """Values as a numpy object array of str (netCDF string variables)."""
    return np.array([str(v) for v in values], dtype=object)


def history_line(action: str) -> str:
    """One CF history entry: ISO-8601 UTC time, 'mudsph <version>', what was done."""
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return f"{now} mudsph {__version__}: {action}"


def _observation_fields(observations):
    """(source, relative_sigma, {gauge: s}) from a mapping or an Observations-like object."""
    if isinstance(observations, Mapping):
        return (
            str(observations["source"]),
            float(observations["relative_sigma"]),
            dict(observations["arrival_time"]),
        )
    return (
        str(observations.source),
        float(observations.relative_sigma),
        dict(observations.arrival_time),
    )


def _snapshot_variables(snapshots: list[Snapshot]) -> dict:
    """snapshot_time coordinate and particle_* (snapshot, particle) variables, NaN padded."""
    nsnap = len(snapshots)
    npart = max((np.asarray(s.x).shape[0] for s in snapshots), default=0)
    out = {}
    for field, (name, units, long_name) in PARTICLE_FIELDS.items():
        data = np.full((nsnap, npart), np.nan)
        for i, snap in enumerate(snapshots):
            values = np.asarray(getattr(snap, field), dtype=np.float64).reshape(-1)
            data[i, : values.shape[0]] = values
        var = xr.Variable(("snapshot", "particle"), data, {"units": units, "long_name": long_name})
        var.encoding.update(_COMPRESSION)
        out[name] = var
    return out


def _per_sample(values, times: np.ndarray, name: str) -> np.ndarray:
    """A (ntime,) float array of a record (NaN when the record has none)."""
    if values is None:
        return np.full(times.shape, np.nan)
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if values.shape != times.shape:
        raise ValueError(f"RunRecord: {name} {values.shape}, expected {times.shape}")
    return values


FRONT_ATTRS = {
    "front_position": {
        "units": "m",
        "long_name": "flow front position along the bed from the gate",
        "comment": "furthest point of a fixed grid along the bed where the gauge depth is >= "
                   "the arrival threshold (docs/gauges.md, Front); NaN: no such point",
    },
    "front_velocity": {
        "units": "m/s",
        "long_name": "flow front velocity along the bed",
        "comment": "centred difference of front_position over the neighbouring samples, "
                   "one-sided at the ends (docs/gauges.md, Front)",
    },
}


def front_variables(front, front_v, spacing: float, threshold: float, dims=("elapsed_time",)) -> dict:
    """front_position and front_velocity variables (CF attributes, docs/gauges.md)."""
    out = {}
    for name, data in (("front_position", front), ("front_velocity", front_v)):
        attrs = dict(FRONT_ATTRS[name])
        if np.isfinite(spacing):
            attrs["grid_spacing_m"] = float(spacing)
        if np.isfinite(threshold):
            attrs["threshold_m"] = float(threshold)
        out[name] = xr.Variable(dims, np.asarray(data, dtype=np.float64), attrs)
    return out


def build_run_dataset(
    record: RunRecord,
    case_toml: str,
    case_sha256: str,
    case_name: str,
    observations=None,
) -> xr.Dataset:
    """The run dataset of docs/architecture.md from a RunRecord (SI units throughout).

    observations: None or {"source": str, "relative_sigma": float, "arrival_time": {gauge: s}}
    (an object with those attributes also works). Gauges it does not name get NaN in
    ``observed_arrival_time``; a name that is not a gauge is a UserError.
    """
    names = [str(n) for n in record.gauge_names]
    ngauge = len(names)
    gauge_x = np.asarray(record.gauge_x, dtype=np.float64).reshape(-1)
    times = np.asarray(record.times, dtype=np.float64).reshape(-1)
    depths = np.asarray(record.depths, dtype=np.float64)
    arrival = np.asarray(record.arrival_time, dtype=np.float64).reshape(-1)
    if depths.size == 0:
        depths = depths.reshape(times.shape[0], ngauge)
    if gauge_x.shape != (ngauge,) or arrival.shape != (ngauge,):
        raise ValueError(
            f"RunRecord: {ngauge} gauge names, gauge_x {gauge_x.shape}, arrival_time {arrival.shape}"
        )
    if depths.shape != (times.shape[0], ngauge):
        raise ValueError(f"RunRecord: depths {depths.shape}, expected {(times.shape[0], ngauge)}")
    front = _per_sample(record.front_position, times, "front_position")
    front_v = _per_sample(record.front_velocity, times, "front_velocity")

    coords = {
        "gauge": xr.Variable(
            ("gauge",),
            np.array(names, dtype=object),
            {"long_name": "gauge name", "units": "1", "cf_role": "timeseries_id"},
        ),
        "elapsed_time": xr.Variable(("elapsed_time",), times, dict(ELAPSED_TIME_ATTRS)),
    }
    data_vars = {
        "gauge_x": xr.Variable(
            ("gauge",), gauge_x, {"units": "m", "long_name": "gauge position along the bed from the gate"}
        ),
        "arrival_time": xr.Variable(
            ("gauge",),
            arrival,
            {
                "units": "s",
                "long_name": "front arrival time at the gauge (first depth >= threshold, interpolated between time steps)",
                "comment": "NaN: the front never reached the gauge",
            },
        ),
        "depth": xr.Variable(
            ("elapsed_time", "gauge"),
            depths,
            {"units": "m", "long_name": "free-surface depth normal to the bed at the gauge"},
        ),
    }
    data_vars["depth"].encoding.update(_COMPRESSION)
    data_vars.update(front_variables(front, front_v, record.front_spacing, record.threshold))

    attrs = {
        "Conventions": CONVENTIONS,
        "title": f"mudsph run {case_name}",
        "history": history_line(f"mudsph run {case_name}"),
        "source": f"mudsph {__version__}: weakly compressible SPH, Numba {numba.__version__}",
        "references": REFERENCES,
        "mudsph_kind": "run",
        "case_name": str(case_name),
        "case_toml": str(case_toml),
        "case_sha256": str(case_sha256),
        "mudsph_version": __version__,
        "numba_version": numba.__version__,
        "numba_threading_layer": str(record.threading_layer),
        "max_threads": int(record.max_threads),
        "viscous_scheme": str(record.viscous_scheme),
        "viscous_iterations": int(record.viscous_iterations),
        "viscous_iterations_max": int(record.viscous_iterations_max),
        "wall_contacts": int(record.wall_contacts),
        "status": str(record.status),
        "status_reason": str(record.status_reason),
        "fluid_particles": int(record.fluid_particles),
        "wall_particles": int(record.wall_particles),
        "outflow_particles": int(record.outflow_particles),
        "steps": int(record.steps),
        "simulated_time_s": float(record.simulated_time),
        "wall_time_s": float(record.wall_time),
        "dp_m": float(record.dp),
        "smoothing_length_m": float(record.smoothing_length),
        "sound_speed_m_s": float(record.sound_speed),
        "dt_min_s": float(record.dt_min),
        "dt_max_s": float(record.dt_max),
        "threshold_m": float(record.threshold),
    }

    if observations is not None:
        source, sigma, obs_arrival = _observation_fields(observations)
        unknown = [k for k in obs_arrival if k not in names]
        if unknown:
            raise UserError(
                [
                    f"{case_name}: observations.arrival_time.{k}: expected a gauge name "
                    f"({', '.join(names)}), got {k!r}"
                    for k in unknown
                ]
            )
        observed = np.array([float(obs_arrival.get(n, np.nan)) for n in names], dtype=np.float64)
        data_vars["observed_arrival_time"] = xr.Variable(
            ("gauge",),
            observed,
            {
                "units": "s",
                "long_name": "observed mean front arrival time at the gauge",
                "source": source,
                "comment": "NaN: no observation for this gauge",
            },
        )
        attrs["observations_source"] = source
        attrs["observations_relative_sigma"] = sigma

    snapshots = list(record.snapshots)
    if snapshots:
        coords["snapshot_time"] = xr.Variable(
            ("snapshot",),
            np.array([float(s.time) for s in snapshots], dtype=np.float64),
            {"units": "s", "long_name": "particle snapshot time since the gate opened",
             "comment": ELAPSED_TIME_ATTRS["comment"]},
        )
        data_vars.update(_snapshot_variables(snapshots))

    return xr.Dataset(data_vars=data_vars, coords=coords, attrs=attrs)


def _default_encoding(ds: xr.Dataset) -> dict:
    """zlib compression for large numeric variables that do not already ask for it."""
    encoding = {}
    for name, var in ds.variables.items():
        if var.dtype.kind not in "fiub" or var.size == 0:
            continue
        if var.ndim < 2 and var.size < 4096:
            continue
        if var.encoding.get("zlib") or var.encoding.get("compression"):
            continue
        kept = {k: v for k, v in var.encoding.items() if k in _KEEP_ENCODING}
        encoding[name] = {**kept, **_COMPRESSION}
    return encoding


def _write_file(ds: xr.Dataset, path: Path) -> None:
    """Write ds to path as CF-1.8 netCDF-4 (io/cf.py; the step the atomic writer protects)."""
    ds = cf.encode(ds)
    ds.to_netcdf(path, engine="netcdf4", format="NETCDF4", encoding=_default_encoding(ds))


def write_netcdf_atomic(ds: xr.Dataset, path) -> Path:
    """Write ds to path atomically (io/atomic.py: temp file beside it, fsync, os.replace).

    A reader (or a resuming campaign) sees either the old file or the complete new one, never a
    partial file. Parent directories are created. Returns the final path.
    """
    with atomic_target(path) as tmp:
        _write_file(ds, tmp)
    return Path(path)


def open_mudsph_dataset(path) -> xr.Dataset:
    """Read a mudsph dataset (run, campaign or scored) fully into memory; the file is closed.

    Decoded by io/cf.py: ``gauge`` is the string index coordinate again (``.sel(gauge="G1")``),
    and files of earlier versions get the current names (``time`` -> ``elapsed_time``).

    Raises UserError "PATH: no such file", "PATH: not a netCDF file" or
    "PATH: not a mudsph dataset (no mudsph_kind attribute)".
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such file")
    try:
        ds = xr.load_dataset(path, engine="netcdf4")
    except Exception:
        raise UserError(f"{path}: not a netCDF file") from None
    if "mudsph_kind" not in ds.attrs:
        raise UserError(f"{path}: not a mudsph dataset (no mudsph_kind attribute)")
    return cf.decode(ds)
