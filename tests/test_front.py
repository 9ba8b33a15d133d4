"""Front tracking (front.py): the furthest grid point along the bed where the gauge depth reaches
the arrival threshold, independent of dp; and its centred-difference velocity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mudflow_cli.front import FRONT_SPACING, front_position, front_velocity
from mudflow_cli.gauges import gauge_depths
from sph_cases import lattice


def layer(length, depth, dp, x0=0.0):
    """A square-lattice layer [x0, x0 + length] x [0, depth] on the bed: x, y, volume, active."""
    x, y = lattice(int(round(length / dp)), int(round(depth / dp)), dp, x0, 0.0)
    return x, y, np.full(x.size, dp * dp), np.ones(x.size, bool)


def test_the_front_is_where_a_gauge_would_see_the_arrival():
    dp, h, threshold = 0.004, 1.5 * 0.004, 0.01
    x, y, vol, live = layer(0.2, 0.02, dp)                     # a 2 cm deep layer up to x = 0.2 m
    front = front_position(x, y, vol, live, h, dp, threshold, x_end=1.0)
    assert front == pytest.approx(round(front / FRONT_SPACING) * FRONT_SPACING, abs=1e-12)
    at = gauge_depths(x, y, vol, live, np.array([front, front + FRONT_SPACING]), h, dp)
    assert at[0] >= threshold > at[1]                           # the definition, on the grid
    assert 0.2 - 2 * h < front < 0.2 + 2 * h


def test_the_front_does_not_depend_on_dp():
    fronts = []
    for dp in (0.002, 0.004, 0.005):
        x, y, vol, live = layer(0.2, 0.02, dp)
        fronts.append(front_position(x, y, vol, live, 1.5 * dp, dp, 0.01, x_end=1.0))
    assert max(fronts) - min(fronts) <= 2 * FRONT_SPACING, fronts


def test_single_particles_ahead_of_the_tongue_do_not_count():
    dp, h = 0.004, 0.006
    x, y, vol, live = layer(0.2, 0.02, dp)
    before = front_position(x, y, vol, live, h, dp, 0.005, x_end=1.0)
    # scattered particles on the bed ahead of the front, and one flying above it
    x2 = np.concatenate([x, [0.25, 0.3, 0.31, 0.5]])
    y2 = np.concatenate([y, [dp / 2, dp / 2, dp / 2, 0.05]])
    vol2 = np.full(x2.size, dp * dp)
    after = front_position(x2, y2, vol2, np.ones(x2.size, bool), h, dp, 0.005, x_end=1.0)
    assert after == before


def test_no_front_removed_particles_and_the_end_of_the_flume():
    dp, h = 0.004, 0.006
    x, y, vol, live = layer(0.2, 0.02, dp)
    assert math.isnan(front_position(x, y, vol, np.zeros(x.size, bool), h, dp, 0.01, 1.0))
    assert math.isnan(front_position(x - 1.0, y, vol, live, h, dp, 0.01, 1.0))   # all upstream
    assert front_position(x, y, vol, live, h, dp, 0.01, x_end=0.1) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        front_position(x, y, vol, live, h, dp, 0.0, 1.0)


def test_front_velocity_is_the_centred_difference():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.35])                   # the last sample off the grid
    f = np.array([0.0, 0.05, 0.12, 0.2, 0.22])
    v = front_velocity(t, f)
    np.testing.assert_allclose(v, [0.5, 0.6, 0.75, (0.22 - 0.12) / 0.15, 0.4], rtol=1e-12)
    f[2] = np.nan
    v = front_velocity(t, f)
    assert np.isnan(v[[1, 3]]).all() and np.isfinite(v[[0, 2, 4]]).all()
    # a stop sample a few steps after the last grid sample: the end difference skips it
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.3001])
    f = np.array([0.0, 0.1, 0.2, 0.3, 0.3 + 1e-3])         # 1 mm in 0.1 ms would read 10 m/s
    v = front_velocity(t, f)
    assert v[-1] == pytest.approx((0.301 - 0.2) / 0.1001) and v[-2] == pytest.approx(0.101 / 0.1001)
    np.testing.assert_allclose(front_velocity([0.0, 0.5], [0.0, 1.0]), [2.0, 2.0])
    assert np.isnan(front_velocity([0.0], [0.1])).all()
    assert front_velocity([], []).shape == (0,)
    with pytest.raises(ValueError):
        front_velocity([0.0, 1.0], [0.0])
