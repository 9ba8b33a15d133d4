"""Case -> initial particles for the flume (plain arrays; the engine never sees the case).

Frame: x along the bed (downstream positive, gate at x = 0, reservoir at x < 0), y normal to the
bed (bed surface y = 0). Global elevation of a point: z = -x sin(theta) + y cos(theta).

- "wedge" reservoir: fluid on the bed (y >= 0) behind a vertical gate through the bed point x = 0
  (global X = x cos(theta) + y sin(theta) <= 0), under the horizontal free surface z = gate_height
  (the vertical material height at the gate), back to where that surface meets the bed,
  x = -gate_height / sin(theta), or to x = -reservoir_length if that is shorter. On the 21 % slope
  this is DESIGN.md's wedge: 0.667 m long horizontally, 0.0467 m^2 per metre of width.
- "box" reservoir: -reservoir_length <= x <= 0, 0 <= y <= gate_height (normal to the bed).
- Fluid on a cell-centred square lattice of spacing dp; density from the hydrostatic pressure and
  eq. 7, rho = rho0 + p / c^2, so the column starts at rest; mass = rho dp^2.
- c = sqrt(g H) / M (eq. 7) with H = gate_height.
- Morris walls: `layers` rows of wall particles (enough to fill the 2h support) under the bed from
  the back wall to the end of the flume (and `layers` spacings past an open end, where fluid is
  removed), behind the back wall at x = -L_r and, with end_wall, beyond x = flume_length. Each wall particle stores its wall line n . r = off (n into the fluid); the
  corner blocks use the bisector through the corner.
- Monaghan–Kajtar: one line of boundary particles on each wall line at spacing dp / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mudflow_cli.engine import ParticleArrays

MK_BETA = 2.0          # fluid spacing / Monaghan–Kajtar boundary spacing


@dataclass
class Flume:
    """What the time loop needs to know about the geometry (SI)."""

    theta: float                     # bed angle [rad]
    gravity: tuple[float, float]     # (g sin theta, -g cos theta) [m/s^2]
    dam_height: float                # H of eq. 7 [m]
    sound_speed: float               # c of eq. 7 [m/s]
    back_x: float                    # x of the back wall [m]
    end_x: float                     # x of the end of the bed [m]
    outflow_x: float                 # fluid beyond is removed (inf with an end wall)
    leak_box: tuple[float, float, float]
    n_fluid: int
    n_wall: int


def _lattice(x0, x1, y0, y1, dp):
    """Cell-centred lattice filling [x0, x1] x [y0, y1] (rounded to whole cells)."""
    nx = max(int(round((x1 - x0) / dp)), 0)
    ny = max(int(round((y1 - y0) / dp)), 0)
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return x0 + (ix.ravel() + 0.5) * dp, y0 + (iy.ravel() + 0.5) * dp


def fluid_particles(case, dp):
    """(x, y, pressure) of the initial fluid lattice and the back-wall position."""
    g = case.geometry
    theta = math.atan(g.slope)
    H = g.gate_height
    if g.reservoir == "wedge":
        length = g.reservoir_length_along_bed()
        top = H / math.cos(theta)                 # depth normal to the bed at the gate
        x, y = _lattice(-length, 0.0, 0.0, top, dp)
        z = -x * math.sin(theta) + y * math.cos(theta)
        horizontal = x * math.cos(theta) + y * math.sin(theta)      # global X, gate at X = 0
        keep = (z <= H) & (horizontal <= 0.0)
        x, y, z = x[keep], y[keep], z[keep]
        p = case.material.density * g.gravity * (H - z)
    else:
        length = g.reservoir_length
        x, y = _lattice(-length, 0.0, 0.0, H, dp)
        p = case.material.density * g.gravity * math.cos(theta) * (H - y)
    return x, y, p, -length


def _wall_block(x0, x1, y0, y1, dp, nx, ny, point):
    xw, yw = _lattice(x0, x1, y0, y1, dp)
    n = xw.size
    off = nx * point[0] + ny * point[1]
    return xw, yw, np.full(n, nx), np.full(n, ny), np.full(n, off)


def morris_walls(back_x, end_x, end_wall, wall_top, dp, layers):
    """Wall particle blocks: bed, back wall, corners and (optionally) the end wall."""
    t = layers * dp
    r2 = 1.0 / math.sqrt(2.0)
    # an open end keeps the bed a kernel support past the outflow line, so a particle about to
    # leave is still fully supported (it is removed at x > end_x)
    bed_end = end_x if end_wall else end_x + t
    blocks = [
        _wall_block(back_x, bed_end, -t, 0.0, dp, 0.0, 1.0, (0.0, 0.0)),              # bed
        _wall_block(back_x - t, back_x, 0.0, wall_top, dp, 1.0, 0.0, (back_x, 0.0)),  # back
        _wall_block(back_x - t, back_x, -t, 0.0, dp, r2, r2, (back_x, 0.0)),          # corner
    ]
    if end_wall:
        blocks += [
            _wall_block(end_x, end_x + t, 0.0, wall_top, dp, -1.0, 0.0, (end_x, 0.0)),
            _wall_block(end_x, end_x + t, -t, 0.0, dp, -r2, r2, (end_x, 0.0)),
        ]
    return [np.concatenate(c) for c in zip(*blocks)]


def monaghan_walls(back_x, end_x, end_wall, wall_top, dp):
    """Boundary particles on the wall lines at spacing dp / MK_BETA."""
    db = dp / MK_BETA
    xs = [np.arange(back_x, end_x + 0.5 * db, db)]
    ys = [np.zeros(xs[0].size)]
    yb = np.arange(db, wall_top + 0.5 * db, db)
    xs.append(np.full(yb.size, back_x))
    ys.append(yb)
    if end_wall:
        xs.append(np.full(yb.size, end_x))
        ys.append(yb)
    x = np.concatenate(xs)
    zeros = np.zeros(x.size)
    return x, np.concatenate(ys), zeros, zeros, zeros


def build_particles(case) -> tuple[ParticleArrays, Flume]:
    """Initial fluid and wall particles of a flume case."""
    g = case.geometry
    num = case.numerics
    dp = num.dp
    h = num.smoothing_ratio * dp
    theta = math.atan(g.slope)
    c = math.sqrt(g.gravity * g.gate_height) / num.mach
    rho0 = case.material.density
    xf, yf, pf, back_x = fluid_particles(case, dp)
    end_x = g.flume_length
    wall_top = max(2.0 * float(yf.max()), float(yf.max()) + 4.0 * h) if g.end_wall \
        else float(yf.max()) + 4.0 * h
    if num.boundary == "morris":
        layers = num.wall_layers or int(math.ceil(2.0 * h / dp))
        xw, yw, nx, ny, off = morris_walls(back_x, end_x, g.end_wall, wall_top, dp, layers)
    else:
        xw, yw, nx, ny, off = monaghan_walls(back_x, end_x, g.end_wall, wall_top, dp)
    rho_f = rho0 + pf / c ** 2
    nf = xf.size
    n = nf + xw.size
    zeros = np.zeros(n)
    parts = ParticleArrays(
        x=np.concatenate([xf, xw]), y=np.concatenate([yf, yw]), u=zeros.copy(), v=zeros.copy(),
        rho=np.concatenate([rho_f, np.full(xw.size, rho0)]),
        mass=np.concatenate([rho_f * dp * dp, np.full(xw.size, rho0 * dp * dp)]),
        n_fluid=nf, wall_nx=np.concatenate([np.zeros(nf), nx]),
        wall_ny=np.concatenate([np.zeros(nf), ny]), wall_off=np.concatenate([np.zeros(nf), off]))
    flume = Flume(
        theta=theta, gravity=(g.gravity * math.sin(theta), -g.gravity * math.cos(theta)),
        dam_height=g.gate_height, sound_speed=c, back_x=back_x, end_x=end_x,
        outflow_x=math.inf if g.end_wall else end_x,
        leak_box=(back_x - 0.5 * dp, end_x + 0.5 * dp if g.end_wall else math.inf, -0.5 * dp),
        n_fluid=nf, n_wall=int(xw.size))
    return parts, flume
