"""Momentum pair terms: pressure, the three viscous formulations (eqs. 4, 5, 6) and eq. 8.

All return the acceleration of particle i due to j as (ax, ay) [m/s^2]; grad_i W_ij = F r_ij.
eps regularises 1/r^2: 0.01 h^2 in eq. 8, where mu ~ 1/r is singular. In eqs. 4 and 6 the kernel
factor makes the term F r^2/(r^2 + eps), regular at r = 0 without eps, and eps = 0.01 h^2 would
weaken the viscous coupling of nearest neighbours by ~2 % at h/dp = 1.5 (a Poiseuille flow 2.7 %
too fast instead of 1.2 %), so the rates pass only a guard eps = 1e-6 h^2 there.

- pressure:   -m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij
- eq. 5 (stress): +m_j (tau_i/rho_i^2 + tau_j/rho_j^2) . grad_i W_ij, tau = 2 eta D' (deviatoric);
  the pressure part of sigma = -p I + tau is the pressure term above.
- eq. 4 (Cleary/Monaghan): +m_j 16 eta_i eta_j / (rho_i rho_j (eta_i + eta_j))
  (v_ij . r_ij)/(r^2 + eps) grad_i W_ij. For uniform eta this is 8 eta (v.r) grad W/(rho^2 r^2),
  the 2(d+2) = 8 coefficient that makes it (eta/rho)(lap v + 2 grad div v) in 2D.
- eq. 6 (Morris): +m_j 4 eta_i eta_j / (eta_i + eta_j) (r_ij . grad_i W_ij) / (rho_i rho_j (r^2+eps)) v_ij.
  Reading of the printed eq. 6: the stray 1/|r_ij| is dropped (it makes the term dimensionally
  wrong) and the viscosity factor is twice the harmonic mean, so that for uniform eta it is exactly
  Morris, Fox & Zhu (1997): (eta_i + eta_j) / (rho_i rho_j) (r . grad W)/(r^2) v_ij.
- eq. 8 (Monaghan & Gingold): -m_j Pi_ij grad_i W_ij, Pi_ij = (-alpha c mu + beta mu^2)/rho_bar,
  mu = h v_ij.r_ij/(r^2+eps), only for approaching pairs (v_ij . r_ij < 0).
"""

from numba import njit

from mudflow_cli.engine.flags import FASTMATH

STRESS = 0
CLEARY = 1
MORRIS = 2


@njit(cache=True, fastmath=FASTMATH, inline="always")
def harmonic_pair(eta_i, eta_j):
    """eta_i eta_j / (eta_i + eta_j) (0 when both vanish)."""
    s = eta_i + eta_j
    if s <= 0.0:
        return 0.0
    return eta_i * eta_j / s


@njit(cache=True, fastmath=FASTMATH, inline="always")
def pressure_pair(m_j, prho2_i, prho2_j, dx, dy, f):
    """Symmetric pressure gradient term; prho2 = p / rho^2 (precomputed per particle)."""
    s = -m_j * (prho2_i + prho2_j) * f
    return s * dx, s * dy


@njit(cache=True, fastmath=FASTMATH, inline="always")
def stress_pair(m_j, irho_i, txx_i, txy_i, tyy_i, irho_j, txx_j, txy_j, tyy_j, dx, dy, f):
    """eq. 5 deviatoric part; irho = 1 / rho."""
    ai = irho_i * irho_i
    aj = irho_j * irho_j
    sxx = txx_i * ai + txx_j * aj
    sxy = txy_i * ai + txy_j * aj
    syy = tyy_i * ai + tyy_j * aj
    s = m_j * f
    return s * (sxx * dx + sxy * dy), s * (sxy * dx + syy * dy)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def cleary_pair(m_j, eta_i, irho_i, eta_j, irho_j, vxij, vyij, dx, dy, r2, eps, f):
    """eq. 4 viscous term; irho = 1 / rho."""
    s = m_j * 16.0 * harmonic_pair(eta_i, eta_j) * irho_i * irho_j \
        * (vxij * dx + vyij * dy) / (r2 + eps) * f
    return s * dx, s * dy


@njit(cache=True, fastmath=FASTMATH, inline="always")
def morris_pair(m_j, eta_i, irho_i, eta_j, irho_j, vxij, vyij, r2, eps, f):
    """eq. 6 viscous term (Morris et al. 1997 with harmonic-mean viscosity); irho = 1 / rho."""
    s = m_j * 4.0 * harmonic_pair(eta_i, eta_j) * f * irho_i * irho_j * r2 / (r2 + eps)
    return s * vxij, s * vyij


@njit(cache=True, fastmath=FASTMATH, inline="always")
def artificial_viscosity_pair(m_j, irho_i, irho_j, c, h, alpha, beta, vxij, vyij, dx, dy,
                              r2, eps, f):
    """eq. 8, only for approaching pairs; rho_bar = (rho_i + rho_j)/2 from irho = 1/rho."""
    vr = vxij * dx + vyij * dy
    if vr >= 0.0:
        return 0.0, 0.0
    mu = h * vr / (r2 + eps)
    pi_ij = (-alpha * c * mu + beta * mu * mu) * 2.0 * irho_i * irho_j / (irho_i + irho_j)
    s = -m_j * pi_ij * f
    return s * dx, s * dy
