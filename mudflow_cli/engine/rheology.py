"""Herschel–Bulkley rheology with Papanastasiou regularisation (paper eq. 2).

eta(g) = K g^(n-1) + tau_c (1 - exp(-B g)) / g, capped at eta_cap, where
g = sqrt(2 D':D') is the shear rate from the deviatoric (2D) strain-rate tensor
D' = D - tr(D)/2 I, D = (L + L^T)/2, L_ab = d v_a / d x_b.
"""

import math

import numpy as np
from numba import njit

from mudflow_cli.engine.flags import FASTMATH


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
