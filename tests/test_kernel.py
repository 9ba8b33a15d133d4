"""Wendland C4 kernel (VALIDATION.md, 'Kernel')."""

import math

import pytest
from scipy.integrate import quad

from mudflow_cli.engine.kernel import kernel_dwdr, kernel_f, kernel_shape, kernel_w


def test_normalisation_by_quadrature():
    h = 0.37
    total, _ = quad(lambda r: 2 * math.pi * r * kernel_w(r, h), 0.0, 2 * h, limit=200, epsabs=1e-13,
                    epsrel=1e-13)
    assert total == pytest.approx(1.0, abs=1e-12)


def test_value_and_slope_at_origin_and_support():
    h = 0.01
    assert kernel_w(0.0, h) == pytest.approx(9 / (4 * math.pi * h * h), rel=1e-14)
    assert kernel_dwdr(0.0, h) == 0.0
    assert kernel_w(2 * h, h) == 0.0 and kernel_dwdr(2 * h, h) == 0.0
    assert kernel_w(2.5 * h, h) == 0.0
    assert kernel_shape(0.0) == 1.0


@pytest.mark.parametrize("q", [0.1, 0.5, 1.0, 1.5, 1.9])
def test_derivative_matches_finite_difference(q):
    h = 0.02
    r = q * h
    step = 1e-7 * h
    fd = (kernel_w(r + step, h) - kernel_w(r - step, h)) / (2 * step)
    assert kernel_dwdr(r, h) == pytest.approx(fd, rel=1e-6)
    assert kernel_f(r, h) == pytest.approx(kernel_dwdr(r, h) / r, rel=1e-12)


def _lattice_sums(h_over_dx):
    dx = 1.0
    h = h_over_dx * dx
    sw = 0.0
    gx = gy = 0.0
    for i in range(-6, 7):
        for j in range(-6, 7):
            r = math.hypot(i, j)
            sw += kernel_w(r, h) * dx * dx
            f = kernel_f(r, h) if r > 0 else 0.0
            gx += f * (-i) * dx * dx
            gy += f * (-j) * dx * dx
    return sw, gx, gy


@pytest.mark.parametrize("ratio, expected", [(1.3, 1.0085), (1.5, 1.0030), (2.0, 1.0004)])
def test_lattice_sums(ratio, expected):
    sw, gx, gy = _lattice_sums(ratio)
    assert sw == pytest.approx(expected, abs=5e-5)
    assert abs(gx) < 1e-13 and abs(gy) < 1e-13
