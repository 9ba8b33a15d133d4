"""Dataset and particle-snapshot files: netcdf.py (run dataset, atomic write, reading),
snapshots.py (VTU/PVD for ParaView)."""
