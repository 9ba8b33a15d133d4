"""Herschel–Bulkley–Papanastasiou viscosity, eq. 2."""

import math

import numpy as np
import pytest

from mudflow_cli.engine.rheology import hb_viscosity, shear_rate


def test_newtonian_limit_is_exact():
    for g in [0.0, 1e-12, 1e-3, 1.0, 1e4]:
        assert hb_viscosity(g, 0.0123, 1.0, 0.0, 10.0, 1e9) == 0.0123


def test_matches_formula_away_from_zero():
    K, n, tau, B = 3.5, 1 / 3, 19.0, 10.0
    for g in [0.05, 0.7, 3.0, 40.0]:
        expected = K * g ** (n - 1) + tau * (1 - math.exp(-B * g)) / g
        assert hb_viscosity(g, K, n, tau, B, 1e9) == pytest.approx(expected, rel=1e-13)


def test_no_cancellation_near_zero_shear_rate():
    # pure Papanastasiou (n = 1, K = 0): eta -> B tau_c smoothly, (1 - e^-x)/x without cancellation
    tau, B = 19.0, 10.0
    for g in [1e-6, 1e-9, 1e-12, 1e-15, 0.0]:
        x = B * g
        exact = tau * B * (1 - x / 2 + x * x / 6)
        assert hb_viscosity(g, 0.0, 1.0, tau, B, 1e9) == pytest.approx(exact, rel=1e-12)


def test_cap_applies_when_power_law_diverges():
    # n < 1: K g^(n-1) -> inf at g -> 0; the cap B tau_c holds, finite, no NaN
    assert hb_viscosity(0.0, 3.5, 1 / 3, 19.0, 10.0, 190.0) == 190.0
    assert hb_viscosity(1e-300, 3.5, 1 / 3, 19.0, 10.0, 190.0) == 190.0
    eta = np.array([hb_viscosity(g, 3.5, 1 / 3, 19.0, 10.0, 190.0)
                    for g in np.logspace(-8, 3, 200)])
    assert np.all(np.isfinite(eta)) and np.all(eta <= 190.0)
    assert np.all(np.diff(eta) <= 0.0)          # shear thinning: monotone decreasing


def test_shear_stress_is_monotone_in_shear_rate():
    g = np.logspace(-6, 3, 400)
    tau = np.array([hb_viscosity(x, 3.5, 1 / 3, 19.0, 10.0, 190.0) * x for x in g])
    assert np.all(np.diff(tau) > 0.0)


def test_shear_rate_of_simple_shear_and_rotation():
    assert shear_rate(0.0, 2.5, 0.0, 0.0) == pytest.approx(2.5)       # u = 2.5 y
    assert shear_rate(0.0, 1.0, -1.0, 0.0) == 0.0                     # rigid rotation
    assert shear_rate(0.7, 0.0, 0.0, 0.7) == 0.0                      # isotropic expansion
    assert shear_rate(1.0, 0.0, 0.0, -1.0) == pytest.approx(2.0)      # pure strain, sqrt(2 D:D)
