"""Particle snapshots for ParaView: one VTU file per snapshot plus a PVD time collection.

Each VTU is a VTK XML UnstructuredGrid (format version 0.1, little-endian) with one VTK_VERTEX
cell per live fluid particle, points (x, y, 0) in the bed-aligned frame (m), and point data
``velocity`` (u, v, 0) m/s, ``pressure`` Pa, ``density`` kg/m3, ``viscosity`` Pa s. Arrays are
inline base64 binary (a UInt32 byte count followed by the raw little-endian values, encoded as one
base64 stream), exact to the bit and about half the size of ASCII. Removed particles (NaN
position) are skipped. Every file is written to a temporary name and renamed into place.
"""

from __future__ import annotations

import base64
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from mudflow_cli.io.atomic import write_text_atomic
from mudflow_cli.records import Snapshot

__all__ = ["write_vtu_series", "vtu_text", "pvd_text", "VTK_VERTEX"]

VTK_VERTEX = 1
_VTK_TYPES = {np.dtype("<f8"): "Float64", np.dtype("<i8"): "Int64", np.dtype("u1"): "UInt8"}


def _data_array(values: np.ndarray, name: str, ncomp: int = 1, tuples: bool = False) -> str:
    """Inline base64 DataArray; tuples=True adds NumberOfTuples (required in FieldData)."""
    values = np.ascontiguousarray(values)
    values = values.astype(values.dtype.newbyteorder("<"), copy=False)
    raw = values.tobytes()
    payload = base64.b64encode(np.uint32(len(raw)).astype("<u4").tobytes() + raw).decode("ascii")
    ntuples = f' NumberOfTuples="{values.size // ncomp}"' if tuples else ""
    return (
        f'<DataArray type="{_VTK_TYPES[values.dtype]}" Name={quoteattr(name)} '
        f'NumberOfComponents="{ncomp}"{ntuples} format="binary">{payload}</DataArray>'
    )


def vtu_text(snap: Snapshot) -> str:
    """VTU document (str) for one snapshot; particles with a NaN position are left out."""
    x = np.asarray(snap.x, dtype=np.float64)
    y = np.asarray(snap.y, dtype=np.float64)
    live = np.isfinite(x) & np.isfinite(y)
    n = int(live.sum())
    zeros = np.zeros(n)
    points = np.column_stack([x[live], y[live], zeros])
    velocity = np.column_stack(
        [np.asarray(snap.u, dtype=np.float64)[live], np.asarray(snap.v, dtype=np.float64)[live], zeros]
    )
    scalars = {
        "pressure": np.asarray(snap.pressure, dtype=np.float64)[live],
        "density": np.asarray(snap.density, dtype=np.float64)[live],
        "viscosity": np.asarray(snap.viscosity, dtype=np.float64)[live],
    }
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">',
        "<UnstructuredGrid>",
        "<FieldData>",
        _data_array(np.array([float(snap.time)]), "TimeValue", tuples=True),
        "</FieldData>",
        f'<Piece NumberOfPoints="{n}" NumberOfCells="{n}">',
        "<Points>",
        _data_array(points, "Points", 3),
        "</Points>",
        "<Cells>",
        _data_array(np.arange(n, dtype="<i8"), "connectivity"),
        _data_array(np.arange(1, n + 1, dtype="<i8"), "offsets"),
        _data_array(np.full(n, VTK_VERTEX, dtype=np.uint8), "types"),
        "</Cells>",
        '<PointData Vectors="velocity" Scalars="pressure">',
        _data_array(velocity, "velocity", 3),
        *(_data_array(v, k) for k, v in scalars.items()),
        "</PointData>",
        "</Piece>",
        "</UnstructuredGrid>",
        "</VTKFile>",
    ]
    return "\n".join(lines) + "\n"


def pvd_text(entries: list[tuple[float, str]]) -> str:
    """PVD collection (str) from (time s, file name relative to the .pvd) pairs."""
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "<Collection>",
        *(
            f'<DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(name)}/>'
            for t, name in entries
        ),
        "</Collection>",
        "</VTKFile>",
    ]
    return "\n".join(lines) + "\n"


def write_vtu_series(snapshots: list[Snapshot], directory, stem: str) -> Path:
    """Write ``<stem>_NNNNN.vtu`` per snapshot and ``<stem>.pvd`` into directory; return the .pvd path.

    The PVD is written last, so it only ever lists complete VTU files.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    entries = []
    for i, snap in enumerate(snapshots):
        name = f"{stem}_{i:05d}.vtu"
        write_text_atomic(directory / name, vtu_text(snap), encoding="ascii")
        entries.append((float(snap.time), name))
    pvd = directory / f"{stem}.pvd"
    write_text_atomic(pvd, pvd_text(entries), encoding="ascii")
    # files of an earlier, longer series would otherwise linger beside the new index
    listed = {name for _, name in entries}
    for old in directory.glob(f"{stem}_[0-9][0-9][0-9][0-9][0-9].vtu"):
        if old.name not in listed:
            old.unlink()
    return pvd
