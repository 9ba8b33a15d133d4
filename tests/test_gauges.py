"""Gauge depth from particles (mirror-corrected fluid fraction) and the arrival recorder."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mudflow_cli.gauges import GaugeRecorder, gauge_depths

DP = 0.0029


def lattice_layer(nlayers, ncols=80, dp=DP, x0=0.0):
    """Square lattice, columns at x0 + (i + 1/2) dp for i in [-ncols/2, ncols/2), rows at (j + 1/2) dp."""
    xs = x0 + (np.arange(-ncols // 2, ncols // 2) + 0.5) * dp
    ys = (np.arange(nlayers) + 0.5) * dp
    X, Y = np.meshgrid(xs, ys)
    return X.ravel(), Y.ravel()


def depths(X, Y, gauge_x, h_ratio=1.5, active=None, dp=DP):
    n = X.size
    if active is None:
        active = np.ones(n, dtype=bool)
    return gauge_depths(X, Y, np.full(n, dp * dp), active, np.asarray(gauge_x, float), h_ratio * dp, dp)


@pytest.mark.parametrize("h_ratio", [1.3, 1.5, 2.0])
@pytest.mark.parametrize("nlayers", [1, 2, 3, 5, 12, 30])
def test_uniform_layer_depth_equals_thickness(nlayers, h_ratio):
    X, Y = lattice_layer(nlayers)
    d = nlayers * DP
    # gauges on a particle column, between columns, and off-lattice
    g = [0.5 * DP, 0.0, 0.3 * DP, -7.1 * DP]
    got = depths(X, Y, g, h_ratio)
    assert np.all(np.abs(got - d) <= DP / 4), (got - d) / DP
    # the method is in fact much better than the required dp/4 on a lattice
    assert np.all(np.abs(got - d) <= DP / 20), (got - d) / DP


def test_single_layer_needs_the_bed_mirror():
    # without the mirror image, a one-particle film at h = 2 dp never reaches phi = 0.5:
    # check that directly, then that the gauge still reads the film thickness dp.
    X, Y = lattice_layer(1)
    h = 2.0 * DP
    r = np.hypot(X - 0.0, Y - 0.5 * DP)
    q = r / h
    w = np.where(q < 2, 9 / (4 * np.pi * h * h) * (1 - q / 2) ** 6 * (35 * q * q / 12 + 3 * q + 1), 0.0)
    assert (w * DP * DP).sum() < 0.5
    got = depths(X, Y, [0.0], h_ratio=2.0)
    assert got[0] == pytest.approx(DP, abs=DP / 20)


def test_empty_gauge_reads_zero():
    X, Y = lattice_layer(6)  # spans |x| < 40 dp = 0.116 m
    got = depths(X, Y, [0.5, -0.5, 40 * DP + 3.0 * DP + 1e-6])
    np.testing.assert_array_equal(got, 0.0)
    none = gauge_depths(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool), np.array([0.0, 1.0]), 1.5 * DP, DP)
    np.testing.assert_array_equal(none, [0.0, 0.0])
    assert none.shape == (2,)


@pytest.mark.parametrize("h_ratio", [1.3, 1.5, 2.0])
def test_isolated_particle_reads_less_than_one_spacing(h_ratio):
    got = depths(np.array([0.0]), np.array([0.5 * DP]), [0.0], h_ratio)
    if h_ratio >= 1.5:
        assert got[0] == 0.0  # phi peaks at 0.495 (1.5 dp) or 0.31 (2 dp): never 0.5
    else:
        assert 0.0 < got[0] < DP  # phi peaks at 0.61: a thin blip, below a one-dp threshold


@pytest.mark.parametrize("slope", [0.05, 0.1, 0.3, 0.6])
def test_sloping_surface_gives_local_height(slope):
    # surface s(x) = a + slope x; each column's top particle sits dp/2 below s(x_i), the
    # column continues downwards with spacing dp (a sheared lattice of area dp^2 per particle)
    a = 0.03
    xs = (np.arange(-200, 200) + 0.5) * DP
    X, Y = [], []
    for xi in xs:
        yj = a + slope * xi - 0.5 * DP
        while yj > 0.0:
            X.append(xi)
            Y.append(yj)
            yj -= DP
    X, Y = np.array(X), np.array(Y)
    g = np.array([-0.0123, 0.0, 0.0071, 0.03, -1.2])
    expected = np.maximum(a + slope * g, 0.0)
    expected[-1] = 0.0  # beyond the fluid
    got = depths(X, Y, g)
    assert np.all(np.abs(got - expected) <= DP / 20), (got - expected) / DP
    # a different height at each gauge: the reading is local
    assert np.all(np.diff(got[:4]) > 0)


def test_removed_particles_are_ignored():
    X, Y = lattice_layer(8)
    base = depths(X, Y, [0.0, 0.01])
    # a block of 5 extra layers on top, and a removed particle with NaN coordinates
    Xb, Yb = lattice_layer(5)
    X2 = np.concatenate([X, Xb, [np.nan]])
    Y2 = np.concatenate([Y, Yb + 8 * DP, [np.nan]])
    active = np.concatenate([np.ones(X.size, bool), np.zeros(Xb.size + 1, bool)])
    got = depths(X2, Y2, [0.0, 0.01], active=active)
    np.testing.assert_allclose(got, base, rtol=0, atol=1e-15)
    # as uint8 flags too
    got_u8 = depths(X2, Y2, [0.0, 0.01], active=active.astype(np.uint8))
    np.testing.assert_allclose(got_u8, base, rtol=0, atol=1e-15)
    # and the block does count once active
    all_on = depths(X2[:-1], Y2[:-1], [0.0, 0.01])
    assert np.all(np.abs(all_on - 13 * DP) <= DP / 20)


def test_highest_surface_wins_like_an_ultrasonic_echo():
    # a detached slab 4 dp above a 6-layer layer: the gauge reads the top of the slab
    X, Y = lattice_layer(6)
    Xs, Ys = lattice_layer(3)
    X2 = np.concatenate([X, Xs])
    Y2 = np.concatenate([Y, Ys + 10 * DP])
    got = depths(X2, Y2, [0.0])
    assert got[0] == pytest.approx(13 * DP, abs=DP / 20)


def test_volume_weights_the_fraction():
    # doubling every volume doubles phi: a 4-layer layer then reads as a thicker one
    X, Y = lattice_layer(4)
    n = X.size
    h = 1.5 * DP
    one = gauge_depths(X, Y, np.full(n, DP * DP), np.ones(n, bool), np.array([0.0]), h, DP)
    two = gauge_depths(X, Y, np.full(n, 2 * DP * DP), np.ones(n, bool), np.array([0.0]), h, DP)
    assert one[0] == pytest.approx(4 * DP, abs=DP / 20)
    assert two[0] > one[0] + DP / 4


def test_gauge_depths_rejects_mismatched_shapes():
    with pytest.raises(ValueError):
        gauge_depths(np.zeros(3), np.zeros(2), np.zeros(3), np.ones(3, bool), np.array([0.0]), 0.004, DP)
    with pytest.raises(ValueError):
        gauge_depths(np.zeros(3), np.zeros(3), np.zeros(3), np.ones(3, bool), np.array([0.0]), 0.0, DP)


# --------------------------------------------------------------------------- recorder


def test_recorder_sampling_grid_and_arrival():
    rec = GaugeRecorder(["G1", "G2", "G3"], [0.5, 1.0, 2.0], threshold=0.003, interval=0.01)
    assert rec.due(0.0)  # first sample at t = 0
    rec.record(0.0, [0.0, 0.0, 0.0])
    assert not rec.due(0.0099)
    assert rec.due(0.01)
    rec.record(0.0123, [0.0029, 0.0, 0.0])  # a late sample does not shift the grid
    assert rec.next_time == pytest.approx(0.02)
    assert not rec.due(0.0199)
    assert rec.due(0.0200001)
    rec.record(0.0200001, [0.003, 0.001, 0.0])  # exactly the threshold counts
    rec.record(0.03, [0.004, 0.0031, 0.0])
    rec.record(0.04, [0.0, 0.0, 0.0])  # the front leaving does not undo the arrival
    np.testing.assert_array_equal(rec.times, [0.0, 0.0123, 0.0200001, 0.03, 0.04])
    assert rec.depths.shape == (5, 3)
    np.testing.assert_array_equal(rec.depths[:, 1], [0.0, 0.0, 0.001, 0.0031, 0.0])
    arr = rec.arrival_time
    # the crossing interpolated between the samples around it (at the sample when it is exact)
    assert arr[0] == 0.0200001
    assert arr[1] == pytest.approx(0.0200001 + (0.003 - 0.001) / (0.0031 - 0.001) * 0.0099999,
                                   rel=1e-14)
    assert math.isnan(arr[2])
    assert not rec.all_arrived
    assert math.isnan(rec.last_arrival)
    rec.record(0.05, [0.0, 0.0, 0.01])
    assert rec.all_arrived
    assert rec.last_arrival == pytest.approx(0.04 + 0.3 * 0.01, rel=1e-14)
    # properties are copies
    rec.arrival_time[0] = -1.0
    assert rec.arrival_time[0] == 0.0200001


def test_arrival_is_the_crossing_of_a_linear_rise_whatever_the_sampling():
    """A depth rising linearly from t* at rate a crosses the threshold at t* + threshold / a;
    observations between samples (every step) give it to round-off, and they do not enter the
    sampled history."""
    t_star, rate, thr = 0.1234, 0.37, 0.003          # s, m/s, m
    exact = t_star + thr / rate

    def depth(t):
        return max(0.0, rate * (t - t_star)) * np.ones(2)

    steps = np.cumsum(np.full(400, 7.3e-4))          # a step that does not divide the interval
    rec = GaugeRecorder(["a", "b"], [1.0, 2.0], threshold=thr, interval=0.05)
    rec.record(0.0, depth(0.0))
    for t in steps:
        if rec.due(t):
            rec.record(t, depth(t))
        else:
            rec.observe(t, depth(t))
    np.testing.assert_allclose(rec.arrival_time, exact, rtol=1e-13)
    assert rec.times.size == int(steps[-1] / 0.05) + 1                 # samples only
    sampled_only = GaugeRecorder(["a", "b"], [1.0, 2.0], threshold=thr, interval=0.05)
    for t in rec.times:
        sampled_only.record(t, depth(t))
    assert abs(sampled_only.arrival_time[0] - exact) < 0.05 / 2     # samples only: the kink
    # an observation not after the last one changes nothing; wrong sizes are refused
    rec.observe(steps[-1], [1.0, 1.0])
    np.testing.assert_allclose(rec.arrival_time, exact, rtol=1e-13)
    with pytest.raises(ValueError):
        rec.observe(steps[-1] + 1.0, [0.0])


def test_recorder_tolerates_round_off_in_time():
    rec = GaugeRecorder(["A"], [1.0], threshold=0.002, interval=0.01)
    rec.record(0.0, [0.0])
    t = sum([0.0001] * 100)  # 0.009999999999999995: accumulated steps
    assert t < 0.01 and rec.due(t)
    rec.record(t, [0.0])
    assert rec.next_time == pytest.approx(0.02)  # not due again at the next step
    assert not rec.due(0.01 + 1e-7)
    assert rec.due(0.02)


def test_recorder_empty_and_errors():
    rec = GaugeRecorder(["A"], [1.0], threshold=0.002, interval=0.005)
    assert rec.times.shape == (0,)
    assert rec.depths.shape == (0, 1)
    assert math.isnan(rec.arrival_time[0])
    assert not rec.all_arrived
    with pytest.raises(ValueError):
        rec.record(0.0, [0.0, 0.0])
    rec.record(0.0, [0.0])
    with pytest.raises(ValueError):
        rec.record(0.0, [0.0])  # time must increase
    with pytest.raises(ValueError):
        GaugeRecorder(["A", "B"], [1.0], 0.002, 0.005)
    with pytest.raises(ValueError):
        GaugeRecorder(["A", "A"], [1.0, 2.0], 0.002, 0.005)
    with pytest.raises(ValueError):
        GaugeRecorder(["A"], [1.0], 0.002, 0.0)
    with pytest.raises(ValueError):
        GaugeRecorder(["A"], [1.0], 0.0, 0.005)


def test_recorder_state_round_trip_and_front():
    rec = GaugeRecorder(["a", "b"], [0.1, 0.2], threshold=0.01, interval=0.05)
    rec.record(0.0, [0.0, 0.0], front=0.02)
    rec.record(0.05, [0.02, 0.0], front=0.11)
    rec.record(0.1003, [0.03, 0.0])                       # no front given: NaN
    back = GaugeRecorder(["a", "b"], [0.1, 0.2], threshold=0.01, interval=0.05)
    back.restore(rec.state())
    for name in ("times", "depths", "arrival_time", "front_position"):
        np.testing.assert_array_equal(getattr(back, name), getattr(rec, name))
    np.testing.assert_array_equal(rec.front_position[:2], [0.02, 0.11])
    assert np.isnan(rec.front_position[2])
    assert back.next_time == rec.next_time and back.due(0.15) and not back.due(0.14)
    back.record(0.15, [0.03, 0.02], front=0.21)
    rec.record(0.15, [0.03, 0.02], front=0.21)
    assert back.all_arrived and back.last_arrival == pytest.approx(0.1003 + 0.5 * 0.0497)
    np.testing.assert_array_equal(back.arrival_time, rec.arrival_time)
    with pytest.raises(ValueError):
        GaugeRecorder(["a"], [0.1], 0.01, 0.05).restore(rec.state())
