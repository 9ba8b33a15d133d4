"""Herschel–Bulkley rheology with Papanastasiou regularisation (paper eq. 2).

eta(g) = K g^(n-1) + tau_c (1 - exp(-B g)) / g, capped at eta_cap, where
g = sqrt(2 D':D') is the shear rate from the deviatoric (2D) strain-rate tensor
D' = D - tr(D)/2 I, D = (L + L^T)/2, L_ab = d v_a / d x_b.
"""

import math

import numpy as np
from numba import njit

from mudflow_cli.engine.flags import FASTMATH
from mudflow_cli.engine.simd import vany, vexp_core, vlog_core, vselect

EXP_NEGLIGIBLE = 37.5      # e^-x < 2^-54 beyond: 1 - e^-x is 1 to the bit


@njit(cache=True, fastmath=False, inline="always")
def hb_viscosity(gdot, K, n, tau_c, B, eta_cap):
    """Effective viscosity [Pa s] at shear rate gdot [1/s], eq. 2, capped at eta_cap.

    Safe at gdot -> 0: (1 - e^(-x))/x is evaluated with expm1 (series below 1e-8), the power-law
    term of n < 1 is taken as +inf (so the cap applies), n == 1 gives K exactly.
    """
    if n == 1.0:
        power = K
    elif gdot > 0.0:
        power = K * gdot ** (n - 1.0)
    elif n > 1.0:
        power = 0.0
    else:
        power = np.inf
    x = B * gdot
    if x > 1e-8:
        plastic = tau_c * (-math.expm1(-x)) / gdot
    else:
        plastic = tau_c * B * (1.0 - 0.5 * x)
    eta = power + plastic
    if eta > eta_cap:
        eta = eta_cap
    return eta


@njit(cache=True, fastmath=FASTMATH, inline="always")
def shear_rate(lxx, lxy, lyx, lyy):
    """g = sqrt(2 D':D') [1/s] from the velocity gradient L (2D deviatoric D')."""
    dxx = 0.5 * (lxx - lyy)       # D'_xx = -D'_yy
    dxy = 0.5 * (lxy + lyx)
    return 2.0 * math.sqrt(dxx * dxx + dxy * dxy)


@njit(cache=True, error_model="numpy", inline="always")
def chord_viscosity_lanes(c, dlt, K, n_index, tau_c, B, eta_cap, stress_span=False):
    """Pair viscosity of the chord rule (numerics.pair_viscosity = "chord", docs/equations.md
    eqs. PV1-PV3) for a cluster of pairs (simd vectors): the pair's mean stress over its span,
    with the shear rate varying linearly along it about the pair's chord rate c [1/s] by
    dlt = |gdot_j - gdot_i| [1/s] (clipped to 2 c: the rate keeps its sign along the pair),
    to second order: tau_bar = tau(c) + tau''(c) dlt^2 / 24, tau(g) = K g^n + tau_c (1 - e^(-B g))
    (eq. 2); eta = tau_bar / c, capped at eta_cap (where eta(c) itself is at the cap, tau is
    linear in g and the cap is the pair's viscosity). tau'' c^2 = n (n - 1) K c^n - tau_c (B c)^2
    e^(-B c), so with rel = dlt / c <= 2 every lane is finite for any c >= 0 (c = 0 counts as
    1e-300: eta(0), the cap for n < 1).

    e^(-B c) is simd.vexp_core (1 ulp), taken only when a lane has B c < EXP_NEGLIGIBLE: beyond,
    1 - e^(-B c) is 1 to the bit and e^(-B c) counts as 0 (the curvature's tau_c (B c)^2 e^(-B c)
    is then below 8e-14 tau_c), lane by lane, so a pair's value never depends on its lane-mates.
    c^n is e^(n log c) in plain doubles (simd.vlog_core, vexp_core): within (1 + 1.5 |n log c|)
    ulp, a few ulp at the rates of a flow (the two-part simd.vpow_core, 1 ulp, cost 1.8x as much
    and this pass 10 %: benchmarks/README.md, "Cheaper chord arithmetic")."""
    cp = vselect(c > 1e-300, c, 1e-300)
    icp = 1.0 / cp
    x = B * cp
    small = x < EXP_NEGLIGIBLE
    if vany(small):
        ex = vselect(small, vexp_core(-vselect(small, x, 0.0)), 0.0)
    else:
        ex = 0.0 * cp                # +0 in every lane, cp's width
    plastic = tau_c * vselect(x < 1e-5, x * (1.0 - 0.5 * x), 1.0 - ex)
    if n_index == 1.0:
        power = K * cp
    else:
        # c^n = e^(n log c), the exponent clipped to [-708, 709] (n > 1 as c -> 0: ~3e-308)
        y = n_index * vlog_core(cp)
        y = vselect(y > -708.0, y, -708.0)
        power = K * vexp_core(vselect(y < 709.0, y, 709.0))
    tau = power + plastic
    if stress_span:                 # eq. PV5: dlt is the stress span [Pa]; rate span dlt / tau'
        slope = n_index * power * icp + (tau_c * B) * ex
        slope = vselect(slope > 1e-300, slope, 1e-300)
        rel = dlt * icp / slope
    else:
        rel = dlt * icp
    rel = vselect(rel < 2.0, rel, 2.0)
    curv = n_index * (n_index - 1.0) * power - tau_c * (x * x) * ex       # tau''(c) c^2
    eta = (tau + curv * (rel * rel) * (1.0 / 24.0)) * icp
    eta = vselect(tau < eta_cap * cp, eta, eta_cap)
    return vselect(eta < eta_cap, eta, eta_cap)
