"""CF-1.8 on disk, natural xarray in memory: the one encoding of every dataset mudsph writes.

`encode(ds)` turns an in-memory mudsph dataset (run, campaign or scored) into what the file holds;
`decode(ds)` is its inverse, applied by `io.netcdf.open_mudsph_dataset`. They differ in one thing:

- in memory, ``gauge`` is a string index coordinate (``ds.sel(gauge="G1")``); CF-1.8 §1.3 wants a
  coordinate variable to be numeric and strictly monotonic, so on disk the names are the
  auxiliary coordinate ``gauge_name(gauge)`` (§6.1 labels, ``cf_role = timeseries_id``) and the
  ``gauge`` dimension has no coordinate variable.

`encode` also writes ``Conventions = CF-1.8``, int64 variables as int32 (CF-1.8 §2.2 has no int64)
and no ``_FillValue`` on coordinates without missing values (§2.5.1). `decode` upgrades files of
earlier mudsph versions: the old ``time`` axis, with units "s" and standard_name "time" (which
CF reserves for "<unit> since <epoch>" calendar times), becomes ``elapsed_time`` (docs/architecture.md,
"CF conventions").
"""

from __future__ import annotations

import numpy as np
import xarray as xr

CONVENTIONS = "CF-1.8"
GAUGE_LABEL = "gauge_name"
ELAPSED = "elapsed_time"
_LEGACY_TIME = "time"
_INT32 = np.iinfo(np.int32)


def encode(ds: xr.Dataset) -> xr.Dataset:
    """The dataset as written to disk (a new Dataset; ``ds`` is not changed)."""
    out = ds.copy()
    if "gauge" in out.indexes and out["gauge"].dtype.kind in "OUS":
        out = out.reset_index("gauge").rename_vars(gauge=GAUGE_LABEL)
    for name in list(out.variables):
        var = out.variables[name]
        var.encoding.pop("coordinates", None)       # xarray recomputes it from the coordinates
        if _fits_int32(var):
            cast = var.astype(np.int32)
            cast.encoding = {k: v for k, v in var.encoding.items() if k != "dtype"}
            out = out.assign_coords({name: cast}) if name in out.coords else out.assign({name: cast})
            var = out.variables[name]
        if name in out.coords and var.dtype.kind in "fiu" and not (
                var.dtype.kind == "f" and np.isnan(var.values).any()):
            var.encoding["_FillValue"] = None
    out.attrs["Conventions"] = CONVENTIONS
    return out


def _fits_int32(var: xr.Variable) -> bool:
    """An int64 variable whose values all fit int32 (every count mudsph writes)."""
    if var.dtype != np.int64:
        return False
    return var.size == 0 or (_INT32.min <= int(var.values.min()) and int(var.values.max()) <= _INT32.max)


def decode(ds: xr.Dataset) -> xr.Dataset:
    """The in-memory dataset of a file `encode` wrote (or an earlier mudsph version wrote)."""
    if GAUGE_LABEL in ds.coords and ds[GAUGE_LABEL].dims == ("gauge",) and "gauge" not in ds.coords:
        ds = ds.swap_dims(gauge=GAUGE_LABEL).rename({GAUGE_LABEL: "gauge"})
    if _LEGACY_TIME in ds.dims and ELAPSED not in ds.dims:
        ds = ds.rename({_LEGACY_TIME: ELAPSED})
    for name in (ELAPSED, "snapshot_time"):
        if name in ds.variables and ds[name].attrs.get("standard_name") == "time":
            ds[name].attrs.pop("standard_name")
    return ds
