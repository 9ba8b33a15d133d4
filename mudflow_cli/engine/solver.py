"""`Engine`: particle state + options, advanced one symplectic step at a time.

Plain Python around the Numba kernels: it holds arrays and numbers, never reads files, never
prints. Fluid particles occupy indices [0, n_fluid), wall particles [n_fluid, n).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from mudflow_cli import numerics_defaults
from mudflow_cli.engine import (boundary, cells, clusters, continuity, integrate, momentum, rates,
                                simd)
from mudflow_cli.engine.groups import (Lists, Near, Operator, Slots, WallSlots, Walls, box_of,
                                       model_of)
from mudflow_cli.engine.implicit_viscosity import ViscousSolver

MOMENTUM = {"stress": momentum.STRESS, "cleary": momentum.CLEARY, "morris": momentum.MORRIS}
BOUNDARY = {"morris": rates.BOUNDARY_MORRIS, "monaghan": rates.BOUNDARY_MONAGHAN}
WALL_VELOCITY = {"extrapolated": boundary.WALL_EXTRAPOLATED, "zero": boundary.WALL_ZERO,
                 "morris1997": boundary.WALL_MORRIS1997, "adami": boundary.WALL_ADAMI}
STATUS_TEXT = {integrate.NAN: "non-finite position, velocity or density",
               integrate.DENSITY: "density left the allowed band",
               integrate.LEAK: "a fluid particle went through a wall"}
VISCOUS_SCHEMES = ("explicit", "implicit", "trbdf2")
WALL_IMPEDANCE = {"none": rates.IMPEDANCE_NONE, "acoustic": rates.IMPEDANCE_ACOUSTIC,
                  "limited": rates.IMPEDANCE_LIMITED}
WALL_SHEAR = {"particles": boundary.WALL_SHEAR_PARTICLES, "linear": boundary.WALL_SHEAR_LINEAR,
              "closure": boundary.WALL_SHEAR_QUADRATIC, "layer": boundary.WALL_SHEAR_LAYER}
WALL_SHEAR_FLOOR = 0.25                     # closure: d_f counted as at least this many dp (WS1)
PAIR_VISCOSITY = {"harmonic": momentum.PAIR_HARMONIC, "chord": momentum.PAIR_CHORD}
CHORD_SPAN = {"rates": momentum.SPAN_RATES, "balance": momentum.SPAN_BALANCE}


@dataclass
class ParticleArrays:
    """Initial particles (SI). Walls carry their wall line n . r = off (n into the fluid)."""

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    mass: np.ndarray
    n_fluid: int
    wall_nx: np.ndarray          # (n,) zeros for fluid
    wall_ny: np.ndarray
    wall_off: np.ndarray


@dataclass
class EngineOptions:
    """Numerical and physical parameters (SI units; names follow the case file)."""

    dp: float
    h: float
    rho0: float
    sound_speed: float                      # c of eq. 7
    gravity: tuple[float, float]            # (gx, gy) in the bed frame
    consistency: float                      # K
    flow_index: float                       # n
    yield_stress: float                     # tau_c
    regularization: float                   # B
    viscosity_cap: float                    # eta_max
    momentum: str = "morris"
    rusanov_coefficient: float = 0.0        # 0 = eq. 3 only
    rusanov_hydrostatic: bool = True        # discount the hydrostatic density difference
    rusanov_gradient: bool | str = numerics_defaults.AUTO   # eq. R1 in the fluid pairs; "auto"
    gradient_correction: bool = True        # renormalised velocity gradient (shear rate)
    alpha: float = 0.0
    beta: float = 0.0
    boundary: str = "morris"
    wall_velocity: str = "extrapolated"
    theta_max: float = 1.5
    mk_strength: float = 0.0                # K of Monaghan–Kajtar [m^2/s^2]
    mk_beta: float = 2.0                    # fluid / boundary particle spacing
    cfl: float = 0.2
    viscous_cfl: float = 0.125
    force_cfl: float = 0.25
    skin: float = 0.2                       # Verlet skin as a fraction of 2h
    periodic_x: tuple[float, float] | None = None   # (x0, length)
    periodic_y: tuple[float, float] | None = None
    outflow_x: float = math.inf             # fluid beyond this is removed
    leak_box: tuple[float, float, float] = (-math.inf, math.inf, -math.inf)  # xmin, xmax, ymin
    density_band: float = 0.25
    viscous_scheme: str = "implicit"        # "explicit" | "implicit" | "trbdf2" (implicit_viscosity)
    viscous_tolerance: float = 1e-6         # relative residual of the implicit solve
    viscous_max_iterations: int = 1000
    wall_impedance: str = "limited"         # "none" | "acoustic" | "limited" (boundary.py)
    density_update: str = "staggered"       # "staggered" | "predictor" (integrate.py)
    wall_contact: float = 0.1               # eq. W3 contact distance / dp (boundary.py); 0 = off
    density_filter: str = "none"            # "none" | "shepard" (continuity.shepard_filter)
    density_filter_interval: int = 30       # steps between two filter passes
    wall_shear: str = numerics_defaults.AUTO   # particles | linear | closure | layer (WS) | auto
    pair_viscosity: str = numerics_defaults.AUTO   # "harmonic" | "chord" (PV1-PV3) | "auto"
    chord_span: str = "rates"      # PV2's stress span: "rates" | "balance" (eqs. PV5, PV6)
    viscous_normalisation: bool | str = numerics_defaults.AUTO   # eq. PV4; "auto"
    wall_moment: bool = False      # eq. WS5: the closure's pairs scaled to the fluid's moment


@dataclass
class StepInfo:
    dt: float
    dt_acoustic: float
    dt_viscous: float
    dt_force: float
    vmax: float
    eta_max: float


class Engine:
    """Weakly-compressible SPH for a Herschel–Bulkley fluid (see docs/equations.md)."""

    def __init__(self, particles: ParticleArrays, options: EngineOptions):
        o = options
        self.o = o
        p = particles
        self.n = p.x.size
        self.nf = int(p.n_fluid)
        self.x = p.x.astype(np.float64).copy()
        self.y = p.y.astype(np.float64).copy()
        self.u = p.u.astype(np.float64).copy()
        self.v = p.v.astype(np.float64).copy()
        self.rho = p.rho.astype(np.float64).copy()
        self.mass = p.mass.astype(np.float64).copy()
        self.kind = np.full(self.n, cells.WALL, np.int8)
        self.kind[: self.nf] = cells.FLUID
        self.wnx = p.wall_nx.astype(np.float64).copy()
        self.wny = p.wall_ny.astype(np.float64).copy()
        self.woff = p.wall_off.astype(np.float64).copy()
        self.momentum = MOMENTUM[o.momentum]
        self.boundary = BOUNDARY[o.boundary]
        self.wall_mode = WALL_VELOCITY[o.wall_velocity]
        self.c = float(o.sound_speed)
        self.gx, self.gy = (float(o.gravity[0]), float(o.gravity[1]))
        self.per_x = o.periodic_x is not None
        self.per_y = o.periodic_y is not None
        self.x0, self.lx = o.periodic_x if self.per_x else (0.0, 1.0)
        self.y0, self.ly = o.periodic_y if self.per_y else (0.0, 1.0)
        self.rc = 2.0 * o.h * (1.0 + o.skin)
        hydro = o.rho0 / self.c ** 2 if o.rusanov_hydrostatic else 0.0
        self.hydro_x, self.hydro_y = hydro * self.gx, hydro * self.gy
        n = self.n
        # eq. R1: the density gradient of the last force evaluation (the hydrostatic one of the
        # initial state before the first)
        self.grad_rho_x = np.full(n, self.hydro_x)
        self.grad_rho_y = np.full(n, self.hydro_y)
        self.ax = np.zeros(n)
        self.ay = np.zeros(n)
        self.drho = np.zeros(n)
        self.eta = np.zeros(n)
        self.txx = np.zeros(n)
        self.txy = np.zeros(n)
        self.tyy = np.zeros(n)
        self.p_wall = np.zeros(n)
        self.rho_wall = np.full(n, o.rho0)
        self.u_wall = np.zeros(n)
        self.v_wall = np.zeros(n)
        self.vol = np.zeros(n)
        self.irho = np.zeros(n)
        self.prho2 = np.zeros(n)
        self.support = np.ones(n)
        self.avx = np.zeros(n)                       # viscous acceleration: A(w) (implicit; PV5)
        self.avy = np.zeros(n)
        self.pxx = np.zeros(n)                       # implicit: diagonal blocks of -A
        self.pxy = np.zeros(n)
        self.pyy = np.zeros(n)
        self.qxx = np.zeros(n)                       # implicit: the walls' part of A
        self.qxy = np.zeros(n)
        self.qyy = np.zeros(n)
        if o.viscous_scheme not in VISCOUS_SCHEMES:
            raise ValueError(f"viscous_scheme must be one of {VISCOUS_SCHEMES}")
        self.implicit = o.viscous_scheme in ("implicit", "trbdf2")
        self.trbdf2 = o.viscous_scheme == "trbdf2"
        if o.density_update not in ("predictor", "staggered"):
            raise ValueError("density_update must be 'predictor' or 'staggered'")
        self.staggered = o.density_update == "staggered"
        if o.density_filter not in ("none", "shepard"):
            raise ValueError("density_filter must be 'none' or 'shepard'")
        if o.density_filter != "none" and not self.staggered:
            raise ValueError("density_filter needs the staggered density update")
        wall_shear, pair_viscosity, normalise = numerics_defaults.resolved_options(
            o.wall_shear, o.pair_viscosity, o.viscous_normalisation, o.momentum, o.boundary)
        chord_span = o.chord_span
        if chord_span not in CHORD_SPAN:
            raise ValueError(f"chord_span must be one of {tuple(CHORD_SPAN)}")
        if pair_viscosity not in PAIR_VISCOSITY:
            raise ValueError(f"pair_viscosity must be one of {tuple(PAIR_VISCOSITY)} or 'auto'")
        if wall_shear not in WALL_SHEAR:
            raise ValueError(f"wall_shear must be one of {tuple(WALL_SHEAR)} or 'auto'")
        self.wall_shear = WALL_SHEAR[wall_shear]
        self.chord_pairs = (PAIR_VISCOSITY[pair_viscosity] == momentum.PAIR_CHORD
                            and self.momentum != momentum.STRESS)
        if chord_span == "balance" and not self.chord_pairs:
            raise ValueError("chord_span = 'balance' needs the chord pair viscosity")
        self.dt_prev = 0.0                           # staggered: the previous step [s]
        self.viscous_solver = (ViscousSolver(n, o.viscous_tolerance, o.viscous_max_iterations)
                               if self.implicit else None)
        self.viscous_iterations = 0                  # implicit: total and largest per step
        self.viscous_iterations_max = 0
        self.wall_contacts = 0                       # eq. W3: particle-steps it acted on
        self.contact_acted = np.zeros(n, np.int8)
        self.bx = np.zeros(n)
        self.by = np.zeros(n)
        self.gxs = np.zeros(n)
        self.gys = np.zeros(n)
        self.ids = np.arange(self.nf)                # input index of the particle in each slot
        self.xs = self.x.copy()
        self.ys = self.y.copy()
        self.us = self.u.copy()
        self.vs = self.v.copy()
        self.rhos = self.rho.copy()
        self.xb = self.x.copy()
        self.yb = self.y.copy()
        self.time = 0.0
        self.steps = 0
        self.rebuilds = 0
        self.removed = 0
        self.status = "ok"
        self.status_reason = ""
        self._lists_valid = False
        self.box = box_of(self.per_x, self.per_y, self.lx, self.ly)
        # eq. R1 ("auto" resolved as for the case file) only where eq. 9 is on with its
        # hydrostatic discount
        local_gradient = bool(o.rusanov_coefficient > 0.0 and o.rusanov_hydrostatic
                              and numerics_defaults.resolved_rusanov_gradient(
                                  o.rusanov_gradient, "rusanov", o.rusanov_hydrostatic))
        self.model = model_of(
            h=o.h, c=self.c, rho0=o.rho0, gx=self.gx, gy=self.gy,
            rusanov=o.rusanov_coefficient, hydro_x=self.hydro_x, hydro_y=self.hydro_y,
            alpha=o.alpha, beta=o.beta, K=o.consistency, n_index=o.flow_index,
            tau_c=o.yield_stress, B=o.regularization, eta_cap=o.viscosity_cap,
            momentum=self.momentum, correct_gradient=o.gradient_correction,
            boundary=self.boundary, wall_mode=self.wall_mode, theta_max=o.theta_max,
            mk_k_over_beta=o.mk_strength / o.mk_beta, impedance=WALL_IMPEDANCE[o.wall_impedance],
            wall_shear=self.wall_shear, wall_floor=WALL_SHEAR_FLOOR * o.dp,
            pair_viscosity=PAIR_VISCOSITY[pair_viscosity],
            normalise=normalise, chord_span=CHORD_SPAN[chord_span], wall_moment=o.wall_moment,
            rusanov_gradient=local_gradient)
        self.timings = {"neighbours": 0.0, "walls": 0.0, "density_strain": 0.0, "momentum": 0.0,
                        "viscous": 0.0, "integrate": 0.0}           # wall seconds per phase (benchmarks)
        self._buffers = {}                           # work buffers (`_buffer`), not state
        self._build_wall_layout()
        self._build_lists(self.x, self.y)
        self._forces(self.x, self.y, self.u, self.v, self.rho)

    # -- cluster layout and neighbour lists (clusters.py) ------------------------------------
    def _columns(self, x, index):
        """(x0, cw, ncol) of the columns over the particles x[index] (the periodic length when
        x is periodic)."""
        if index.size == 0:
            return 0.0, 1.0, 1
        xs = x[index]
        return clusters.column_grid(float(xs.min()), float(xs.max()), self.o.dp, self.per_x,
                                    self.x0, self.lx)

    def _layout(self, x, y, order, grid):
        """Cluster layout of the particles `order` (in column, then y order) on column `grid`."""
        col = clusters.columns_of(x, order, *grid, self.per_x)
        return clusters.build_layout(order, col, grid[2], self.n, x, y)

    def _build_wall_layout(self):
        """The walls never move: their clusters, and the padded slots of what is fixed about
        them (position, mass, wall line), are built once."""
        walls = np.arange(self.nf, self.n)
        grid = self._columns(self.x, walls)
        col = clusters.columns_of(self.x, walls, *grid, self.per_x)
        order = walls[np.lexsort((self.y[walls], col))]
        (self.wsrc, self.wslot, self.w_col_start, self.w_bx0, self.w_bx1, self.w_by0,
         self.w_by1) = self._layout(self.x, self.y, order, grid)
        self.w_grid = np.array(grid[:2] + (float(grid[2]),))
        dw = self.woff - (self.wnx * self.x + self.wny * self.y)
        g = self._gathered
        src = self.wsrc
        self._wall_fixed = dict(x=g(src, self.x, clusters.FAR), y=g(src, self.y, clusters.FAR),
                                mass=g(src, self.mass, 0.0), nx=g(src, self.wnx, 0.0),
                                ny=g(src, self.wny, 0.0), off=g(src, self.woff, 0.0),
                                dw=g(src, dw, 0.0))

    @staticmethod
    def _gathered(src, a, fill):
        out = simd.aligned(src.size)
        clusters.gather(src, a, out, fill)
        return out

    _FLUID_ARRAYS = ("x", "y", "u", "v", "rho", "mass", "kind", "ax", "ay", "drho", "eta", "txx",
                     "txy", "tyy", "xs", "ys", "us", "vs", "rhos", "support", "ids", "avx", "avy",
                     "grad_rho_x", "grad_rho_y")

    def _sort_fluid(self, x, y, grid):
        """Renumber the fluid particles in cluster order (by column of `grid`, then by y; the
        removed ones last): a cluster is then LANES consecutive particles, and neighbours sit
        close in memory (a shuffled order costs a third of the throughput). `ids` keeps each
        slot's input index."""
        nf = self.nf
        col = clusters.columns_of(x, np.arange(nf), *grid, self.per_x)
        col[self.kind[:nf] != cells.FLUID] = grid[2]
        perm, ok = clusters.cluster_order(col, y[:nf], 16 * nf)    # from the last order
        if not ok:                                  # the first build (input order), a NaN
            perm = np.lexsort((y[:nf], col))
        if np.array_equal(perm, np.arange(nf)):
            return
        for name in self._FLUID_ARRAYS:
            clusters.permute(getattr(self, name), perm)

    def input_order(self, a: np.ndarray) -> np.ndarray:
        """A per-fluid-particle array (slot order) back in the order the particles were given."""
        out = np.empty_like(a[: self.nf])
        out[self.ids] = a[: self.nf]
        return out

    def _build_lists(self, x, y):
        t0 = time.perf_counter()
        nf = self.nf
        grid = self._columns(x, np.flatnonzero(self.kind[:nf] == cells.FLUID))
        self._sort_fluid(x, y, grid)
        fluid = np.flatnonzero(self.kind[:nf] == cells.FLUID)
        walls = (np.arange(nf, self.n) if self.boundary == rates.BOUNDARY_MORRIS
                 else np.empty(0, np.int64))
        self.n_fluid_targets = fluid.size
        self.targets = np.concatenate([fluid, walls]).astype(np.int64)
        (self.fsrc, self.fslot, self.f_col_start, bx0, bx1, by0,
         by1) = self._layout(x, y, fluid, grid)
        args = (self.per_x, self.per_y, self.lx, self.ly)
        wg = self.w_grid
        self.ff_start, self.ff_cl = clusters.build_cluster_lists(
            x[fluid], y[fluid], self.rc, self.f_col_start, bx0, bx1, by0, by1, *grid, *args)
        self.fw_start, self.fw_cl = clusters.build_cluster_lists(
            x[fluid], y[fluid], self.rc, self.w_col_start, self.w_bx0, self.w_bx1, self.w_by0,
            self.w_by1, wg[0], wg[1], int(wg[2]), *args)
        self.wf_start, self.wf_cl = clusters.build_cluster_lists(
            x[walls], y[walls], self.rc, self.f_col_start, bx0, bx1, by0, by1, *grid, *args)
        self.near_wall = np.flatnonzero(np.diff(self.fw_start) > 0).astype(np.int64)  # eq. W3
        # the wall pass's targets: those with fluid in their list; the others once (p = 0)
        in_contact = np.diff(self.wf_start) > 0
        self.walls_in_contact = (fluid.size + np.flatnonzero(in_contact)).astype(np.int64)
        self.walls_at_rest = (fluid.size + np.flatnonzero(~in_contact)).astype(np.int64)
        self._allocate_packed_pairs()
        self.xb[:] = x
        self.yb[:] = y
        self.rebuilds += 1
        self._lists_valid = True
        self.timings["neighbours"] += time.perf_counter() - t0

    def _allocate_packed_pairs(self) -> None:
        """Room for what each force evaluation writes, sized by the lists: the padded slots of
        the fluid and the walls (groups.Slots, WallSlots), the entries with a lane inside the
        kernel support (groups.Near, pass 1), with the chord pair viscosity the pair viscosity
        per list entry and lane and where each pair sits in the other particle's list
        (self._chord: rates.pair_viscosity_pass, clusters.reverse_entries) and, implicit, the
        operator's pair coefficients per `near` entry and lane (groups.Operator, pass 2). All
        are rewritten by every force evaluation (the map by every rebuild) before use, so they
        are not part of state(). They are views of buffers kept from one rebuild to the next
        (`_buffer`), which grow but are not allocated again; the map is a new array."""
        lanes = clusters.LANES
        nff, nfw, nft = self.ff_cl.size, self.fw_cl.size, self.n_fluid_targets
        self._walls_at_rest_pending = True  # their wall slots: p = 0 (boundary.wall_pressure_pass)
        buf = self._buffer
        self._near = (buf("ff_end", nft, np.int64), buf("ff_cl", nff, np.int64),
                      buf("ff_f", nff * lanes), buf("fw_end", nft, np.int64),
                      buf("fw_cl", nfw, np.int64), buf("fw_f", nfw * lanes),
                      buf("ff_k", nff, np.int64))
        if self.chord_pairs:
            self._chord = (clusters.reverse_entries(nft, self.targets, self.fslot, self.fsrc,
                                                    self.ff_start, self.ff_cl),
                           buf("pair_eta", nff * lanes))
        else:
            self._chord = (np.zeros(0, np.int64), np.zeros(0))
        implicit = self.implicit
        adami = implicit and self.wall_mode == boundary.WALL_ADAMI
        self._pair_op = (buf("ff_coef", nff * lanes if implicit else 0),
                         buf("fw_coef", nfw * lanes if adami else 0))
        npad = self.fsrc.size
        self.slots = Slots(*(buf("slot_" + name, npad) for name in Slots._fields))
        fillers = self.fsrc < 0             # far away, zero mass and volume (clusters.py)
        for name, a in zip(Slots._fields, self.slots):
            a[fillers] = {"rho": self.o.rho0, "irho": 1.0 / self.o.rho0}.get(
                name, self._SLOT_FILL.get(name, 0.0))
        clusters.gather(self.fsrc, self.mass, self.slots.mass, 0.0)
        if not hasattr(self, "wall_slots"):
            fixed, nwpad = self._wall_fixed, self.wsrc.size
            fill = {"rho": self.o.rho0, "irho": 1.0 / self.o.rho0}
            self.wall_slots = WallSlots(**{k: fixed[k] if k in fixed else
                                           simd.aligned(nwpad, fill.get(k, 0.0))
                                           for k in WallSlots._fields})

    def _buffer(self, name, size, dtype=np.float64):
        """A view of `size` elements of the engine's work buffer `name`, grown by a quarter when
        too small (the list sizes change a little at every rebuild), its data on a cache line
        (simd.aligned: the pair loops load its vectors)."""
        pool = self._buffers.get(name)
        if pool is None or pool.size < size or not simd.is_aligned(pool):   # a copy: realign
            pool = simd.aligned(size + size // 4 + 16, 0.0, dtype)
            self._buffers[name] = pool
        return pool[:size]

    _SLOT_FILL = {"x": clusters.FAR, "y": clusters.FAR}    # and rho0, 1/rho0 for rho, irho

    def _to_slots(self, **fields):
        """Copy particle arrays into the padded fluid slots: field=array (groups.Slots names);
        the fillers keep what `_allocate_packed_pairs` gave them."""
        fill = {"x": clusters.FAR, "y": clusters.FAR, "rho": self.o.rho0}
        for name, a in fields.items():
            clusters.gather(self.fsrc, a, getattr(self.slots, name), fill.get(name, 0.0))

    # -- kernel argument groups (groups.py): views of the engine's arrays, built per call
    @property
    def lists(self) -> Lists:
        """The cluster neighbour lists of the last rebuild."""
        return Lists(self.n_fluid_targets, self.targets, self.fsrc, self.ff_start, self.ff_cl,
                     self.wsrc, self.fw_start, self.fw_cl, self.wf_start, self.wf_cl)

    @property
    def walls(self) -> Walls:
        """Kinds, wall lines and the wall pass's output (pressure, density, mirrored velocity)."""
        return Walls(self.kind, self.wnx, self.wny, self.woff, self.p_wall, self.rho_wall,
                     self.u_wall, self.v_wall)

    @property
    def near(self) -> Near:
        """The list entries with a lane inside the kernel support, packed by the last pass 1."""
        return Near(*self._near)

    @property
    def operator(self) -> Operator:
        """The implicit viscous operator frozen by the last momentum pass (eq. I1)."""
        return Operator(*self._pair_op, self.qxx, self.qxy, self.qyy, self.pxx, self.pxy,
                        self.pyy)

    # -- one force evaluation ---------------------------------------------------------------
    def _wall_and_particle_terms(self, x, y, u, v, rho):
        """The wall pass (Morris walls: pressure, density, mirrored velocity of each wall
        particle from the fluid in the slots) and the fluid's per-particle factors, at the
        particles and in the slots pass 1 and pass 2 read."""
        fs, ws = self.slots, self.wall_slots
        if self.boundary == rates.BOUNDARY_MORRIS:
            lists = self.lists
            which = [self.walls_in_contact]
            if self._walls_at_rest_pending:         # first pass after a rebuild or a restore
                which.append(self.walls_at_rest)
                self._walls_at_rest_pending = False
            for targets in which:
                boundary.wall_pressure_pass(lists, self.box, self.model, fs, x, y, self.mass,
                                            self.wslot, self.p_wall, self.rho_wall, self.u_wall,
                                            self.v_wall, ws.rho, ws.vol, ws.irho, ws.prho2, ws.u,
                                            ws.v, targets)
        rates.particle_terms(self.nf, self.model, rho, self.mass, self.fslot, self.vol,
                             self.irho, self.prho2, fs.vol, fs.irho, fs.prho2)

    def _forces(self, x, y, u, v, rho, dt_density=0.0):
        """One force evaluation at (x, y, u, v, rho). Staggered density update: after pass 1,
        rho <- rho + dt_density drho (the fluid density advanced to the middle of the step,
        integrate.py), every density_filter_interval-th step filtered (Shepard, continuity.py),
        and the pressure terms are recomputed from it before pass 2."""
        t0 = time.perf_counter()
        self._to_slots(x=x, y=y, u=u, v=v, rho=rho)
        self._wall_and_particle_terms(x, y, u, v, rho)
        t1 = time.perf_counter()
        lists, near = self.lists, self._near
        eta_wall, d_wall = self._buffer("eta_wall", self.n), self._buffer("d_wall", self.n)
        phi_wall = self._buffer("phi_wall", self.n)
        grad = [self._buffer(name, self.n) for name in ("lxx", "lxy", "lyx", "lyy", "gdot")]
        if self.model.rusanov_gradient:     # eq. R1 reads the neighbours' last density gradient
            self._to_slots(grx=self.grad_rho_x, gry=self.grad_rho_y)
        rates.density_strain_pass(lists, self.box, self.model, self.slots, self.wall_slots, x, y,
                                  u, v, rho, *near, self.drho, self.eta, self.txx, self.txy,
                                  self.tyy, self.support, eta_wall, d_wall, phi_wall, *grad,
                                  self.grad_rho_x, self.grad_rho_y)
        if self.chord_pairs:                # eqs. PV1-PV3 read the neighbours' L and gdot
            self._to_slots(**dict(zip(("lxx", "lxy", "lyx", "lyy", "gdot"), grad)))
            if self.model.chord_span == momentum.SPAN_BALANCE:   # eq. PV5: last step's A(w)
                self._to_slots(avx=self.avx, avy=self.avy)
        if self.chord_pairs or self.model.normalise:
            self._to_slots(supp=self.support)   # (and the target's own, at its slot)
        if self.staggered and dt_density > 0.0:
            integrate.advance_density(self.nf, self.kind, rho, self.drho, dt_density)
            self._to_slots(rho=rho)
            if (self.o.density_filter == "shepard"
                    and (self.steps + 1) % self.o.density_filter_interval == 0):
                continuity.shepard_filter(self.lists, self.box, self.near, self.o.h,
                                          self.hydro_x, self.hydro_y, self.slots, x, y, rho,
                                          self.mass, self._buffer("filtered", self.n))
                live = self.targets[: self.n_fluid_targets]
                rho[live] = self._buffers["filtered"][live]
                self._to_slots(rho=rho)
            self._wall_and_particle_terms(x, y, u, v, rho)
        self._to_slots(eta=self.eta)
        if self.momentum == momentum.STRESS:
            self._to_slots(txx=self.txx, txy=self.txy, tyy=self.tyy)
        t2 = time.perf_counter()
        rev, pair_eta = self._chord
        if self.chord_pairs:                # timed with pass 2 ("momentum"): its viscosities
            rates.pair_viscosity_pass(lists, self.box, self.model, self.slots, x, y, u, v,
                                      self.fslot, self.near, rev, pair_eta)
        rates.momentum_pass(lists, self.box, self.model, self.slots, self.wall_slots, x, y, u, v,
                            self.mass, self.irho, self.prho2, self.support, self.eta, self.txx,
                            self.txy, self.tyy, eta_wall, d_wall, phi_wall, self.fslot, self.near,
                            pair_eta, not self.implicit, *self._pair_op,
                            self.qxx, self.qxy, self.qyy, self.pxx, self.pxy, self.pyy, self.ax,
                            self.ay, self.avx, self.avy)
        t3 = time.perf_counter()
        tm = self.timings
        tm["walls"] += t1 - t0
        tm["density_strain"] += t2 - t1
        tm["momentum"] += t3 - t2

    # -- time stepping ------------------------------------------------------------------------
    def next_dt(self) -> StepInfo:
        o = self.o
        r = integrate.time_step(self.nf, self.kind, self.u, self.v, self.ax, self.ay, self.eta,
                                o.h, self.c, o.rho0, o.cfl, o.viscous_cfl, o.force_cfl,
                                1.0 / 3.0 if self.momentum == momentum.CLEARY else 1.0)
        info = StepInfo(*r)
        if self.implicit:               # the viscous limit does not apply (implicit_viscosity.py)
            info.dt = min(info.dt_acoustic, info.dt_force)
        return info

    def step(self, dt: float) -> bool:
        """Advance by dt [s]. Returns False (and sets status) if the state went bad."""
        o = self.o
        nf = self.nf
        t_start = time.perf_counter()
        before = sum(self.timings.values())
        integrate.predictor(nf, self.kind, self.x, self.y, self.u, self.v, self.rho, self.ax,
                            self.ay, self.drho, dt, self.xs, self.ys, self.us, self.vs, self.rhos)
        self._wrap(self.xs, self.ys)
        half_skin = 0.5 * (self.rc - 2.0 * o.h)
        if not self._lists_valid or integrate.max_displacement2(
                nf, self.kind, self.xs, self.ys, self.xb, self.yb, self.per_x, self.per_y,
                self.lx, self.ly) > half_skin * half_skin:
            self._build_lists(self.xs, self.ys)
        if self.staggered:
            # rho holds the density of the middle of the previous step: advance it across
            # (dt_prev + dt) / 2 with the rate at v^n (integrate.py, staggered update)
            rho_now = self.rho
            dt_density = 0.5 * (self.dt_prev + dt)
        else:
            rho_now = self.rhos
            dt_density = 0.0
        self._forces(self.xs, self.ys, self.us, self.vs, rho_now, dt_density)
        if self.implicit and not self._implicit_kick(dt):
            return False
        integrate.corrector(nf, self.kind, self.xs, self.ys, self.u, self.v, self.rho, self.ax,
                            self.ay, self.drho, dt, not self.staggered, self.x, self.y)
        if o.wall_contact > 0.0:
            self.contact_acted[:] = 0
            boundary.wall_contact(self.near_wall, self.lists, self.box, self.walls, self.xs,
                                  self.ys, self.u, self.v, o.wall_contact * o.dp, 0.5 * o.dp,
                                  dt, self.x, self.y, self.contact_acted)
            self.wall_contacts += int(self.contact_acted[:nf].sum())
        self.dt_prev = dt
        self._wrap(self.x, self.y)
        self.time += dt
        self.steps += 1
        xmin, xmax, ymin = o.leak_box
        removed, code, idx = integrate.outflow_and_check(
            nf, self.kind, self.x, self.y, self.u, self.v, self.rho, o.outflow_x, xmin, xmax,
            ymin, o.rho0, o.density_band)
        if removed:
            self.removed += removed
            self._lists_valid = False
        self.timings["integrate"] += (time.perf_counter() - t_start) - (sum(self.timings.values())
                                                                      - before)
        if code != integrate.OK:
            self.status = "unstable"
            self.status_reason = (
                f"{STATUS_TEXT[code]}: fluid particle {self.ids[idx]} at x = {self.x[idx]:.4g} m, "
                f"y = {self.y[idx]:.4g} m, rho = {self.rho[idx]:.5g} kg/m3, "
                f"t = {self.time:.6g} s, step {self.steps}")
            return False
        return True

    def _implicit_kick(self, dt: float) -> bool:
        """Solve eq. I1 of implicit_viscosity.py (eq. I2 with "trbdf2"); a = a_nv + a_visc in
        (ax, ay), a_visc = A(w) (I1) or the stages' combination (I2)."""
        t0 = time.perf_counter()
        solver = self.viscous_solver
        if self.trbdf2:
            ok, iterations, residual = solver.solve_trbdf2(self, dt, self.xs, self.ys, self.u,
                                                           self.v, self.ax, self.ay)
        else:
            integrate.implicit_rhs(self.nf, self.kind, self.u, self.v, self.ax, self.ay,
                                   self.avx, self.avy, dt, self.bx, self.by, self.gxs, self.gys)
            ok, iterations, residual = solver.solve(self, dt, self.xs, self.ys, self.bx, self.by,
                                                    self.gxs, self.gys)
        self.viscous_iterations += iterations
        self.viscous_iterations_max = max(self.viscous_iterations_max, iterations)
        integrate.add_viscous(self.nf, self.kind, self.avx, self.avy, self.ax, self.ay)
        self.timings["viscous"] += time.perf_counter() - t0
        if not ok:
            self.status = "unstable"
            self.status_reason = (
                f"the implicit viscous solve did not converge: relative residual {residual:.3g} "
                f"after {iterations} iterations (tolerance {self.o.viscous_tolerance:g}), "
                f"t = {self.time:.6g} s, step {self.steps + 1}")
            return False
        return True

    def _wrap(self, x, y):
        if self.per_x or self.per_y:
            integrate.wrap_periodic(self.nf, self.kind, x, y, self.per_x, self.per_y,
                                    self.x0, self.lx, self.y0, self.ly)

    # -- checkpoints --------------------------------------------------------------------------
    _STATE_SCALARS = ("time", "steps", "rebuilds", "removed", "dt_prev", "viscous_iterations",
                      "viscous_iterations_max", "wall_contacts", "_lists_valid", "status",
                      "status_reason", "n_fluid_targets")

    def state(self) -> dict[str, np.ndarray]:
        """Everything the next steps depend on, as {name: array} (copies; scalars 0-d): every
        ndarray attribute (particles, rates, neighbour lists, implicit warm start) and the
        counters. Engine(particles, options).restore(e.state()) continues bit for bit."""
        out = {name: value.copy() for name, value in vars(self).items()
               if isinstance(value, np.ndarray)}
        for name in self._STATE_SCALARS:
            out[name] = np.asarray(getattr(self, name))
        return out

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Put back a state() of an engine built from the same particles and options."""
        missing = [name for name in self._STATE_SCALARS if name not in state]
        arrays = {name for name, value in vars(self).items() if isinstance(value, np.ndarray)}
        missing += sorted(arrays - set(state))
        if missing:
            raise ValueError(f"engine state: missing {', '.join(missing)}")
        for name in ("x", "kind", "mass"):
            if state[name].shape != getattr(self, name).shape:
                raise ValueError(f"engine state: {name} has shape {state[name].shape}, "
                                 f"expected {getattr(self, name).shape}")
        for name in arrays:
            current, saved = getattr(self, name), np.asarray(state[name])
            if saved.shape == current.shape and saved.dtype == current.dtype:
                current[...] = saved                       # keeps every alias of the array
            else:                                          # neighbour lists: sizes vary
                setattr(self, name, np.ascontiguousarray(saved).copy())
        for name in self._STATE_SCALARS:
            setattr(self, name, np.asarray(state[name]).item())
        self._allocate_packed_pairs()                      # sized by the restored lists

    # -- read-outs ----------------------------------------------------------------------------
    @property
    def live(self) -> np.ndarray:
        """Boolean mask of live fluid particles, shape (n_fluid,), slot order (as x, y, ...)."""
        return self.kind[: self.nf] == cells.FLUID

    def pressure(self) -> np.ndarray:
        """Fluid pressure, eq. 7 [Pa], shape (n_fluid,)."""
        return self.c ** 2 * (self.rho[: self.nf] - self.o.rho0)
