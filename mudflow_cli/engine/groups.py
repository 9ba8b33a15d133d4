"""The argument groups of the pair kernels: namedtuples of scalars and arrays, which Numba
passes as one struct, so a kernel takes a handful of named groups instead of dozens of
positional arguments (where order bugs hide).

- `Lists`: the cluster neighbour lists of one rebuild (clusters.py): targets [0, n_fluid) are
  fluid particles, the rest wall particles; fluid target t's fluid clusters are
  ff_cl[ff_start[t]:ff_start[t + 1]], its wall clusters fw_cl[fw_start[t]:fw_start[t + 1]]; wall
  target t (counted from n_fluid) has the fluid clusters wf_cl[wf_start[t - n_fluid]: ...].
  fsrc / wsrc: the particle behind each padded fluid / wall slot (-1: a filler).
- `Slots`: per padded fluid slot, the fluid's data the pair loops load a cluster at a time (one
  vector load): positions [m], velocities [m/s], density [kg/m^3], mass [kg], volume m/rho [m^2],
  1/rho, p/rho^2, viscosity [Pa s], deviatoric stress (eq. 5) [Pa], the implicit solve's
  iterate w [m/s], and for the chord pair viscosity and the viscous normalisation (eqs. PV1-PV4)
  the renormalised velocity gradient L [1/s], the shear rate [1/s] and tr(M)/2 of pass 1, and
  for eqs. PV5 and PV6 the viscous acceleration of the last step [m/s^2], and for eq. 9's
  gradient reference (eq. R1) the renormalised density gradient of the last force evaluation
  [kg/m^4]. Refreshed from the
  particle arrays by `Engine` before each loop that reads them (fillers: far away, zero mass
  and volume).
- `WallSlots`: the same per padded wall slot: position, mass, wall line (n, off) and the wall
  particle's own distance behind it dw = off - n . r_w [m], and the wall pass's density, volume,
  1/rho, p/rho^2 and mirrored velocity ("adami").
- `Box`: the periodic images of the domain (cells.min_image): periodic in x / y, lengths [m].
- `Walls`: which particle is what (kind, cells.FLUID / WALL / REMOVED), each wall particle's
  wall line n . r = off (n the unit normal into the fluid, zeros for fluid), and what the wall
  pass writes: its pressure [Pa], density [kg/m^3] and the "adami" mirrored velocity [m/s].
- `Model`: the scalars of the equations (SI units): the kernel (h), eq. 7 (c, rho0), gravity,
  eq. 9 (Rusanov coefficient, rho0 g / c^2, the gradient reference switch of eq. R1), eq. 8
  (alpha, beta), eq. 2 (K, n, tau_c, B, the cap), the momentum form (momentum.STRESS |
  CLEARY | MORRIS), the walls (rates.BOUNDARY_*, boundary.WALL_*, theta_max of eq. 10,
  Monaghan–Kajtar K/beta, the wall impedance of eq. W2, the wall shear treatment
  boundary.WALL_SHEAR_* and its distance floor [m], eq. WS1), the renormalised velocity
  gradient switch, the pair viscosity (momentum.PAIR_*, eqs. PV1-PV3), the viscous
  normalisation switch (eq. PV4) and PV2's stress span (momentum.SPAN_*, eqs. PV5, PV6).
  Built once per engine (`model_of`).
- `Near`: the list entries with at least one lane inside the kernel support (r < 2h), packed by
  pass 1 in list order with their F_ij per lane (0 outside the support): target t's are slots
  ff_start[t]:ff_end[t] of ff_cl (and LANES times that of ff_f), likewise for its wall
  clusters; ff_k: the `Lists` entry (index into Lists.ff_cl) of each packed fluid entry. Every
  later pair loop of the force evaluation runs over them.
- `Operator`: the implicit viscous operator of eq. I1 frozen for one step
  (implicit_viscosity.py): per `Near` fluid entry and lane the pair coefficient s_ij (ff_coef;
  0 where the pair adds nothing), per wall entry and lane s_ij for "adami" walls (fw_coef); per
  fluid particle the summed wall part Q (qxx, qxy, qyy: A_i(w) gets Q w_i, the walls' share for
  every other wall rule) and the 2 x 2 diagonal block of -A (pxx, pxy, pyy).
"""

from collections import namedtuple

Lists = namedtuple("Lists", ["n_fluid", "targets", "fsrc", "ff_start", "ff_cl", "wsrc", "fw_start",
                             "fw_cl", "wf_start", "wf_cl"])
Box = namedtuple("Box", ["per_x", "per_y", "lx", "ly"])
Walls = namedtuple("Walls", ["kind", "nx", "ny", "off", "p", "rho", "u", "v"])
Slots = namedtuple("Slots", ["x", "y", "u", "v", "rho", "mass", "vol", "irho", "prho2", "eta", "txx",
                             "txy", "tyy", "wx", "wy", "lxx", "lxy", "lyx", "lyy", "gdot", "supp",
                             "avx", "avy", "grx", "gry"])
WallSlots = namedtuple("WallSlots", ["x", "y", "mass", "nx", "ny", "off", "dw", "rho", "vol", "irho",
                                     "prho2", "u", "v"])
Model = namedtuple("Model", [
    "h", "c", "rho0", "gx", "gy",
    "rusanov", "hydro_x", "hydro_y",
    "alpha", "beta",
    "K", "n_index", "tau_c", "B", "eta_cap",
    "momentum", "correct_gradient",
    "boundary", "wall_mode", "theta_max", "mk_k_over_beta", "impedance",
    "wall_shear", "wall_floor", "pair_viscosity", "normalise", "chord_span", "wall_moment",
    "rusanov_gradient",
])
Near = namedtuple("Near", ["ff_end", "ff_cl", "ff_f", "fw_end", "fw_cl", "fw_f", "ff_k"])
Operator = namedtuple("Operator", ["ff_coef", "fw_coef", "qxx", "qxy", "qyy", "pxx", "pxy", "pyy"])


def model_of(*, h, c, rho0, gx, gy, rusanov, hydro_x, hydro_y, alpha, beta, K, n_index, tau_c,
             B, eta_cap, momentum, correct_gradient, boundary, wall_mode, theta_max,
             mk_k_over_beta, impedance, wall_shear=0, wall_floor=0.0, pair_viscosity=0,
             normalise=False, chord_span=0, wall_moment=False, rusanov_gradient=False) -> Model:
    """A `Model` with fixed Python types (float / int / bool), so every engine compiles to,
    and loads from Numba's cache, the same kernel signature."""
    f = float
    return Model(f(h), f(c), f(rho0), f(gx), f(gy), f(rusanov), f(hydro_x), f(hydro_y),
                 f(alpha), f(beta), f(K), f(n_index), f(tau_c), f(B), f(eta_cap),
                 int(momentum), bool(correct_gradient), int(boundary), int(wall_mode),
                 f(theta_max), f(mk_k_over_beta), int(impedance), int(wall_shear), f(wall_floor),
                 int(pair_viscosity), bool(normalise), int(chord_span), bool(wall_moment),
                 bool(rusanov_gradient))


def box_of(per_x, per_y, lx, ly) -> Box:
    """A `Box` with fixed Python types."""
    return Box(bool(per_x), bool(per_y), float(lx), float(ly))
