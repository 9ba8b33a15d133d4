"""The argument groups of the pair kernels: namedtuples of scalars and arrays, which Numba
passes as one struct, so a kernel takes a handful of named groups instead of dozens of
positional arguments (where order bugs hide).

- `Pairs`: the neighbour lists of one rebuild (cells.build_neighbour_lists): targets
  [0, n_fluid) are fluid particles, the rest wall particles; target t = targets[t]'s
  neighbours are nbr[start[t]:start[t + 1]].
- `Box`: the periodic images of the domain (cells.min_image): periodic in x / y, lengths [m].
- `Walls`: which particle is what (kind, cells.FLUID / WALL / REMOVED), each wall particle's
  wall line n . r = off (n the unit normal into the fluid, zeros for fluid), and what the wall
  pass writes: its pressure [Pa], density [kg/m^3] and the "adami" mirrored velocity [m/s].
- `Model`: the scalars of the equations (SI units): the kernel (h), eq. 7 (c, rho0), gravity,
  eq. 9 (Rusanov coefficient, rho0 g / c^2), eq. 8 (alpha, beta), eq. 2 (K, n, tau_c, B, the
  cap), the momentum form (momentum.STRESS | CLEARY | MORRIS), the walls (rates.BOUNDARY_*,
  boundary.WALL_*, theta_max of eq. 10, Monaghan–Kajtar K/beta, the wall impedance of eq. W2)
  and the renormalised velocity gradient switch. Built once per engine (`model_of`).
- `Near`: the list entries inside the kernel support (r < 2h), packed by pass 1 in list order
  with their F_ij: target t's are slots start[t]:end[t] of nbr and f (about 70 % of the list
  in a flowing layer: the rest lie in the Verlet skin). Every later pair loop of the force
  evaluation runs over them: it sums the same terms in the same order as over the whole list,
  so it gives the same bits without the unpredictable branch per entry that skipped the skin.
- `Operator`: the implicit viscous operator of eq. I1 frozen for one step
  (implicit_viscosity.py): per `Near` slot the pair coefficient s_ij (coef; 0 where the pair
  adds nothing) and the wall factor 1 + theta' (wfac); per particle the 2 x 2 diagonal block of
  -A (pxx, pxy, pyy).
"""

from collections import namedtuple

Pairs = namedtuple("Pairs", ["n_fluid", "targets", "start", "nbr"])
Box = namedtuple("Box", ["per_x", "per_y", "lx", "ly"])
Walls = namedtuple("Walls", ["kind", "nx", "ny", "off", "p", "rho", "u", "v"])
Model = namedtuple("Model", [
    "h", "c", "rho0", "gx", "gy",
    "rusanov", "hydro_x", "hydro_y",
    "alpha", "beta",
    "K", "n_index", "tau_c", "B", "eta_cap",
    "momentum", "correct_gradient",
    "boundary", "wall_mode", "theta_max", "mk_k_over_beta", "impedance",
])
Near = namedtuple("Near", ["end", "nbr", "f"])
Operator = namedtuple("Operator", ["coef", "wfac", "pxx", "pxy", "pyy"])


def model_of(*, h, c, rho0, gx, gy, rusanov, hydro_x, hydro_y, alpha, beta, K, n_index, tau_c,
             B, eta_cap, momentum, correct_gradient, boundary, wall_mode, theta_max,
             mk_k_over_beta, impedance) -> Model:
    """A `Model` with fixed Python types (float / int / bool), so every engine compiles to,
    and loads from Numba's cache, the same kernel signature."""
    f = float
    return Model(f(h), f(c), f(rho0), f(gx), f(gy), f(rusanov), f(hydro_x), f(hydro_y),
                 f(alpha), f(beta), f(K), f(n_index), f(tau_c), f(B), f(eta_cap),
                 int(momentum), bool(correct_gradient), int(boundary), int(wall_mode),
                 f(theta_max), f(mk_k_over_beta), int(impedance))


def box_of(per_x, per_y, lx, ly) -> Box:
    """A `Box` with fixed Python types."""
    return Box(bool(per_x), bool(per_y), float(lx), float(ly))
