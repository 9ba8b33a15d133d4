"""Momentum pair terms: pressure, the three viscous formulations (eqs. 4, 5, 6) and eq. 8, in
lane form: the neighbour j is a cluster of simd.LANES particles (simd vectors), the target i a
scalar; every lane computes exactly the scalar formula below (rates.momentum_pass sums them).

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

from mudflow_cli.engine.simd import vabs, vselect, vsplat, vsqrt

STRESS = 0
CLEARY = 1
MORRIS = 2

PAIR_HARMONIC = 0          # eqs. 4, 6 as printed: the harmonic mean of the particles' eta
PAIR_CHORD = 1             # the pair's own viscosity from its chord rate (eqs. PV1-PV3)
SPAN_RATES = 0             # PV2's span: the particles' shear rates |gdot_j - gdot_i|
SPAN_BALANCE = 1           # PV2's span: the stress span of the momentum balance (eq. PV5)
MOMENT_CLIP = 0.05         # eq. PV4: |tr(M)/2 - 1| counted at most this (a full kernel support)


@njit(cache=True, error_model="numpy", inline="always")
def pressure_lanes(m_j, prho2_i, prho2_j, dx, dy, f):
    """Symmetric pressure gradient term; prho2 = p / rho^2 (precomputed per particle)."""
    s = -(m_j * (prho2_i + prho2_j) * f)
    return s * dx, s * dy


@njit(cache=True, error_model="numpy", inline="always")
def harmonic_lanes(eta_i, eta_j):
    """eta_i eta_j / (eta_i + eta_j), 0 where both vanish (the harmonic pair viscosity / 2)."""
    s = eta_i + eta_j
    return vselect(s > 0.0, eta_i * eta_j / vselect(s > 0.0, s, vsplat(1.0)), vsplat(0.0))


@njit(cache=True, error_model="numpy", inline="always")
def viscous_lanes(momentum, mj, eta_i, iri, eta_j, irj, vxij, vyij, dx, dy, r2, eps, f,
                  ai, txx_i, txy_i, tyy_i, txx_j, txy_j, tyy_j, irj2):
    """The viscous acceleration of eq. 6 (MORRIS), eq. 4 (CLEARY) or eq. 5 (STRESS: tau_i, tau_j
    and ai = 1/rho_i^2, irj2 = 1/rho_j^2; the other forms ignore them); irho = 1/rho."""
    if momentum == MORRIS:
        s = mj * 4.0 * harmonic_lanes(eta_i, eta_j) * f * iri * irj * r2 / (r2 + eps)
        return s * vxij, s * vyij
    if momentum == CLEARY:
        s = mj * 16.0 * harmonic_lanes(eta_i, eta_j) * iri * irj * (vxij * dx + vyij * dy) \
            / (r2 + eps) * f
        return s * dx, s * dy
    sxx = txx_i * ai + txx_j * irj2
    sxy = txy_i * ai + txy_j * irj2
    syy = tyy_i * ai + tyy_j * irj2
    s = mj * f
    return s * (sxx * dx + sxy * dy), s * (sxy * dx + syy * dy)


@njit(cache=True, error_model="numpy", inline="always")
def coefficient_lanes(cleary, mj, eta_i, eta_j, iri, irj, f, r2, eps):
    """s_ij of the implicit operator (implicit_viscosity.py): eq. 4 when `cleary`, else eq. 6."""
    if cleary:
        return mj * 16.0 * harmonic_lanes(eta_i, eta_j) * iri * irj * f / (r2 + eps)
    return mj * 4.0 * harmonic_lanes(eta_i, eta_j) * f * iri * irj * r2 / (r2 + eps)


@njit(cache=True, error_model="numpy", inline="always")
def artificial_lanes(mj, iri, irj, c, h, alpha, beta, vxij, vyij, dx, dy, r2, eps, f):
    """eq. 8, only for approaching pairs (zero where v_ij . r_ij >= 0); rho_bar from irho."""
    vr = vxij * dx + vyij * dy
    mu = h * vr / (r2 + eps)
    pi_ij = (-alpha * c * mu + beta * mu * mu) * 2.0 * iri * irj / (iri + irj)
    s = vselect(vr < 0.0, -(mj * pi_ij * f), vsplat(0.0))
    return s * dx, s * dy


@njit(cache=True, error_model="numpy", inline="always")
def chord_rate_lanes(gi, gj, lxxi, lxyi, lyxi, lyyi, lxxj, lxyj, lyxj, lyyj, vxij, vyij, dx, dy,
                     r2):
    """The pair's chord shear rate (eq. PV1) [1/s]: the particles' mean shear rate
    (gi + gj) / 2 (eq. 2's, of pass 1) times the ratio of the pair's relative velocity v_ij to
    the one their mean (renormalised) velocity gradient L predicts, p = (L_i + L_j)/2 r_ij, along
    p: |v_ij . p| / |p|^2. Exact (the mean rate) for any linear velocity field and zero for a
    rigid rotation; in a shear flow u(y) it is the pair's finite difference
    |u_i - u_j| / |y_i - y_j| whatever the pair's direction. Where |p| < 0.1 gbar r (the field
    barely changes along the pair: e.g. a pair across the flow of a shear layer) the ratio
    counts as 1. Symmetric in (i, j) to the bit."""
    gbar = 0.5 * (gi + gj)
    px = 0.5 * ((lxxi + lxxj) * dx + (lxyi + lxyj) * dy)
    py = 0.5 * ((lyxi + lyxj) * dx + (lyyi + lyyj) * dy)
    pp = px * px + py * py
    ok = pp > 0.01 * (gbar * gbar) * r2
    ratio = vselect(ok, vabs(vxij * px + vyij * py) / vselect(ok, pp, vsplat(1.0)), vsplat(1.0))
    return gbar * ratio


@njit(cache=True, error_model="numpy", inline="always")
def stress_span_lanes(gi, gj, lxxi, lxyi, lyxi, lyyi, lxxj, lxyj, lyxj, lyyj, axi, ayi, axj,
                      ayj, dx, dy, r2, rho0):
    """The shear stress's change along the pair (eq. PV5) [Pa]: in a locally simple shear flow
    (velocity along t, varying along n) the momentum balance gives d tau_tn / dn = rho a_v . t,
    a_v the viscous acceleration, so along r_ij the stress changes by rho |a_v . t| |r_ij . n|;
    with p = (L_i + L_j)/2 r_ij = gbar (r_ij . n) t (eq. PV1's) that is
    rho0 |a_bar . p| / gbar, a_bar = (a_v,i + a_v,j)/2 (the last step's), bounded by
    rho0 |a_bar| r (r_ij along n); 0 where gbar = 0. Symmetric in (i, j) to the bit."""
    gbar = 0.5 * (gi + gj)
    px = 0.5 * ((lxxi + lxxj) * dx + (lxyi + lxyj) * dy)
    py = 0.5 * ((lyxi + lyxj) * dx + (lyyi + lyyj) * dy)
    ax = 0.5 * (axi + axj)
    ay = 0.5 * (ayi + ayj)
    along = vabs(ax * px + ay * py)
    bound = vsqrt((ax * ax + ay * ay) * r2) * gbar
    along = vselect(along < bound, along, bound)
    positive = gbar > 0.0
    return vselect(positive, rho0 * along / vselect(positive, gbar, vsplat(1.0)), vsplat(0.0))


@njit(cache=True, error_model="numpy", inline="always")
def moment_factor_lanes(si, sj):
    """eq. PV4: 2 / (S_i + S_j), S = tr(M)/2 of pass 1 clipped to 1 -+ MOMENT_CLIP (so a kernel
    truncated by a free surface, S ~ 0.5-0.9, is not inflated); filler lanes (S = 0) give
    2 / (S_i + 0.95), finite."""
    lo = 1.0 - MOMENT_CLIP
    hi = 1.0 + MOMENT_CLIP
    sj = vselect(sj > lo, sj, vsplat(lo))
    sj = vselect(sj < hi, sj, vsplat(hi))
    si = min(max(si, lo), hi)
    return 2.0 / (si + sj)
