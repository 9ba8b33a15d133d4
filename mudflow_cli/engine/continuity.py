"""Density rate: continuity eq. 3 and the Rusanov (Ferrari et al. 2009) flux of eq. 9.

Pair contribution to d rho_i / dt, with grad_i W_ij = F r_ij (kernel.kernel_f):
  eq. 3:  m_j v_ij . grad_i W_ij
  eq. 9:  + (m_j / rho_j) c (rho_i - rho_j) (grad_i W_ij . r_ij) / |r_ij|
          = + (m_j / rho_j) c (rho_i - rho_j) F |r_ij|        (F < 0: diffusive)
The Rusanov term is multiplied by a user coefficient (1 = eq. 9 as printed). With the hydrostatic
correction (default) the flux acts on the non-hydrostatic part of the density only,
    (rho_i - rho_j)  ->  (rho_i - rho_j) - rho0 (g . r_ij) / c^2,
the difference of the hydrostatic densities of eq. 7 (Antuono et al. 2012, Fourtakas et al. 2019):
as printed, eq. 9 diffuses the hydrostatic density gradient itself wherever the kernel is truncated
(free surface, walls), and a column at rest swells by about a particle spacing per second.
"""

from numba import njit

from mudflow_cli.engine.flags import FASTMATH


@njit(cache=True, fastmath=FASTMATH, inline="always")
def continuity_pair(m_j, vxij, vyij, dx, dy, f):
    """eq. 3 pair term [kg/m^3/s]."""
    return m_j * f * (vxij * dx + vyij * dy)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def rusanov_pair(vol_j, rho_i, rho_j, c, r, f, hydro):
    """eq. 9 pair term (without the user coefficient) [kg/m^3/s], vol_j = m_j / rho_j; `hydro`
    is the hydrostatic density difference rho0 (g . r_ij) / c^2 to discount (0 as printed)."""
    return vol_j * c * (rho_i - rho_j - hydro) * f * r
