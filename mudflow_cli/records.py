"""Plain records that flow out of a simulation (engine -> records -> dataset).

No pydantic, no files: just numbers and arrays, so the dataset writer (io/netcdf.py)
and the campaign merger never need to know how the engine works.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Snapshot:
    """Fluid particles at one instant (SI units). Removed (outflowed) particles are NaN."""

    time: float                 # s
    x: np.ndarray               # m, along the bed from the gate
    y: np.ndarray               # m, normal to the bed
    u: np.ndarray               # m/s, along the bed
    v: np.ndarray               # m/s, normal to the bed
    pressure: np.ndarray        # Pa, eq. 7
    density: np.ndarray         # kg/m3
    viscosity: np.ndarray       # Pa s, eq. 2 (capped)


@dataclass
class RunRecord:
    """Everything one simulation produced, ready to be written as a dataset."""

    gauge_names: list[str]
    gauge_x: np.ndarray                      # (ngauge,) m
    times: np.ndarray                        # (ntime,) s, gauge sampling instants
    depths: np.ndarray                       # (ntime, ngauge) m, free-surface depth
    arrival_time: np.ndarray                 # (ngauge,) s, NaN if never reached
    threshold: float                         # m, depth that counts as arrival
    status: str                              # "ok" | "unstable" | "failed"
    status_reason: str                       # "" when ok; otherwise what and when
    fluid_particles: int
    wall_particles: int
    steps: int
    simulated_time: float                    # s
    wall_time: float                         # s
    dp: float                                # m
    smoothing_length: float                  # m
    sound_speed: float                       # m/s, eq. 7
    dt_min: float = float("nan")             # s
    dt_max: float = float("nan")             # s
    outflow_particles: int = 0               # fluid particles removed at the open end
    viscous_scheme: str = "explicit"         # numerics.viscous_scheme of the run
    viscous_iterations: int = 0              # implicit: Krylov iterations, all steps
    viscous_iterations_max: int = 0          # implicit: largest in one step
    wall_contacts: int = 0                   # particle-steps the wall contact (eq. W3) acted on
    threading_layer: str = ""                # Numba's (mudflow_cli/threads.py)
    max_threads: int = 1                     # most Numba threads used (a sweep's core share)
    snapshots: list[Snapshot] = field(default_factory=list)
    front_position: np.ndarray | None = None  # (ntime,) m along the bed, NaN: no front (front.py)
    front_velocity: np.ndarray | None = None  # (ntime,) m/s, centred difference of front_position
    front_spacing: float = float("nan")      # m, grid along the bed the front was found on
    interrupted: bool = False                # Ctrl-C: the run can be resumed from its checkpoint
