"""The vector type of the pair loops (engine/simd.py): every operation lane by lane against numpy,
bit for bit, and the one lane reduction in its fixed order."""

import math

import numpy as np
import pytest
from numba import njit

from mudflow_cli.engine.rheology import chord_viscosity_lanes
from mudflow_cli.engine.simd import (LANES, vabs, vany, vcat, vexp, vexp_core, vhigh, vlog,
                                     vlog_core, vload, vlow, vpow, vpow_core, vrint, vselect,
                                     vsplat, vsqrt, vstore, vsum)

RNG = np.random.default_rng(7)
A = RNG.normal(size=4 * LANES) * 10.0 ** RNG.integers(-8, 8, size=4 * LANES)
B = RNG.normal(size=4 * LANES) * 10.0 ** RNG.integers(-8, 8, size=4 * LANES)


@njit(error_model="numpy")
def _arith(a, b, out):
    """out rows: a + b, a - b, a * b, a / b, -a, 2.5 * a - b / 3.0, sqrt|a|, |a|, rint(a),
    max(a, b) (vselect), a where a < b else 0."""
    for s in range(0, a.size, LANES):
        x = vload(a, s)
        y = vload(b, s)
        vstore(out[0], s, x + y)
        vstore(out[1], s, x - y)
        vstore(out[2], s, x * y)
        vstore(out[3], s, x / y)
        vstore(out[4], s, -x)
        vstore(out[5], s, 2.5 * x - y / 3.0)
        vstore(out[6], s, vsqrt(vabs(x)))
        vstore(out[7], s, vabs(x))
        vstore(out[8], s, vrint(x))
        vstore(out[9], s, vselect(y > x, y, x))
        vstore(out[10], s, vselect(x < y, x, vsplat(0.0)))


def test_lane_arithmetic_is_numpy_bit_for_bit():
    out = np.zeros((11, A.size))
    _arith(A, B, out)
    expect = [A + B, A - B, A * B, A / B, -A, 2.5 * A - B / 3.0, np.sqrt(np.abs(A)), np.abs(A),
              np.rint(A), np.where(B > A, B, A), np.where(A < B, A, 0.0)]
    for k, e in enumerate(expect):
        assert np.array_equal(out[k], e), k


@njit(error_model="numpy")
def _elementary(a, b, out):
    """out rows: exp(a), log(a), a ** b, exp_core(a), log_core(a)."""
    for s in range(0, a.size, LANES):
        x = vload(a, s)
        vstore(out[0], s, vexp(x))
        vstore(out[1], s, vlog(x))
        vstore(out[2], s, vpow(x, vload(b, s)))
        vstore(out[3], s, vexp_core(x))
        vstore(out[4], s, vlog_core(x))


def elementary(a, b=None):
    a = np.asarray(a, float)
    b = np.ones_like(a) if b is None else np.broadcast_to(np.asarray(b, float), a.shape)
    pad = (-a.size) % LANES
    ap, bp = np.concatenate([a, np.ones(pad)]), np.concatenate([b, np.ones(pad)])
    out = np.zeros((5, ap.size))
    _elementary(ap, bp, out)
    return out[:, : a.size]


def ulps(got, want):
    """|got - want| in units of the last place of want (the correctly rounded value within
    half an ulp: numpy's exp and log are within 1 ulp of it)."""
    return np.abs(got - want) / np.spacing(np.abs(want))


def test_lane_exp_and_log_are_within_one_ulp_over_their_range():
    """vexp / vlog (fdlibm's reductions and polynomials in lanes) against numpy over the whole
    normal range and near the points where the reductions switch (|r| = ln 2 / 2, m = sqrt 2):
    at most 1 ulp apart, and equal at the exact points."""
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-708.0, 709.0, 200_000), rng.uniform(-1.0, 1.0, 50_000),
                        (np.arange(-40, 41) + 0.5) * math.log(2.0)])
    got = elementary(x)
    assert ulps(got[0], np.exp(x)).max() <= 1.0
    assert np.array_equal(got[3], got[0])              # the core is vexp inside the range
    a = np.concatenate([10.0 ** rng.uniform(-307.0, 308.0, 200_000),
                        rng.uniform(0.5, 2.0, 50_000),
                        math.sqrt(2.0) * (1 + np.arange(-5, 6) * 1e-16)])
    got = elementary(a)
    assert ulps(got[1], np.log(a)).max() <= 1.0
    assert np.array_equal(got[4], got[1])
    exact = elementary([0.0, 1.0, 2.0, 0.5, 1024.0])
    assert exact[0, 0] == 1.0 and exact[1, 1] == 0.0
    assert np.array_equal(exact[1, 2:], np.log([2.0, 0.5, 1024.0]))


def test_lane_exp_and_log_limits():
    """Overflow, underflow to subnormals and to 0, log of 0, of subnormals, of inf and of
    negative numbers, as numpy's."""
    x = np.array([709.78, 709.79, 800.0, -708.5, -740.0, -745.1, -745.2, -1e4, np.inf, -np.inf])
    with np.errstate(over="ignore", under="ignore"):
        want = np.exp(x)
    got = elementary(x)[0]
    assert np.array_equal(got[[1, 2, 8]], want[[1, 2, 8]])             # inf
    assert np.array_equal(got[[6, 7, 9]], [0.0, 0.0, 0.0])
    assert ulps(got[0], want[0]) <= 1.0
    assert np.all(np.abs(got[3:6] - want[3:6]) <= 1.0 * np.spacing(want[3:6]) + 5e-324)
    a = np.array([5e-324, 1e-310, 2.2e-308, 0.0, np.inf, -1.0, np.nan])
    with np.errstate(divide="ignore", invalid="ignore"):
        want = np.log(a)
    got = elementary(a)[1]
    assert np.all(ulps(got[:3], want[:3]) <= 1.0)
    assert got[3] == -np.inf and got[4] == np.inf and np.isnan(got[5]) and np.isnan(got[6])


def test_lane_pow_is_within_one_ulp():
    """vpow (log a in two parts, an exact product b log a, e^(y + dy) = e^y (1 + dy)) against
    numpy over the bases and exponents of eq. 2 (shear rates 1e-300 to 1e6, n from 0.1 to 2) and
    wide ones: at most 1 ulp for |b| <= 2, 2 ulp for |b| <= 40, as a one-double exp(b log a) is
    not (it loses up to 3 |b log a| ulp);
    vpow_core equal to it where the result is normal, clipped at e^-708 below."""
    rng = np.random.default_rng(12)
    a = np.concatenate([10.0 ** rng.uniform(-300.0, 6.0, 200_000),
                        10.0 ** rng.uniform(-300.0, 300.0, 50_000), rng.uniform(0.5, 2.0, 50_000)])
    b = np.concatenate([rng.uniform(0.1, 2.0, 200_000), rng.uniform(-1.0, 1.0, 50_000),
                        rng.uniform(-40.0, 40.0, 50_000)])
    with np.errstate(under="ignore", over="ignore"):
        want = a ** b
    got = elementary(a, b)
    normal = (want > 1e-300) & (want < 1e300)
    err = ulps(got[2], want)
    assert err[normal & (np.abs(b) <= 2.0)].max() <= 1.0
    assert err[normal].max() <= 2.0          # |b| up to 40: the polynomial's own rounding x b
    core = _pow_core(a, b)
    inside = (want > math.exp(-707.0)) & (want < math.exp(708.0))
    assert np.array_equal(core[inside], got[2][inside])
    assert np.all(core[want < math.exp(-708.0)] == pytest.approx(math.exp(-708.0), rel=1e-15))


def test_lane_pow_limits():
    """Subnormal bases and results, overflow, and the special cases as numpy's."""
    a = np.array([0.0, 0.0, 0.0, 1.0, 7.0, np.inf, np.inf, -2.0, np.nan, np.nan, 5e-324, 1e-310,
                  1e-300, 1e300, 2.0])
    b = np.array([0.5, -0.5, 0.0, 0.3, 0.0, 0.5, -0.5, 0.5, 0.5, 0.0, 0.5, 0.25, 1.07, 1.1,
                  -1074.0])
    with np.errstate(all="ignore"):
        want = a ** b
    got = elementary(a, b)[2]
    assert np.array_equal(got[:10], want[:10], equal_nan=True)
    assert np.all(ulps(got[10:12], want[10:12]) <= 1.0)
    assert got[12] == want[12] and want[12] > 0.0 and want[12] < 2.3e-308   # subnormal result
    assert got[13] == np.inf and got[14] == 5e-324


@njit(error_model="numpy")
def _pow_core_lanes(a, b, out):
    for s in range(0, a.size, LANES):
        vstore(out, s, vpow_core(vload(a, s), vload(b, s)))


def _pow_core(a, b):
    pad = (-a.size) % LANES
    ap, bp = np.concatenate([a, np.ones(pad)]), np.concatenate([b, np.ones(pad)])
    out = np.zeros(ap.size)
    _pow_core_lanes(ap, bp, out)
    return out[: a.size]


@njit(error_model="numpy")
def _sums(a):
    out = np.empty(a.size // LANES)
    for c in range(out.size):
        out[c] = vsum(vload(a, c * LANES))
    return out


def test_lane_sum_is_in_lane_order():
    """((l0 + l1) + l2) + l3: values chosen so that any other order gives other bits."""
    a = np.array([1.0, 1e-16, 1e-16, -1.0] * 4 + list(A), dtype=np.float64)[: 8 * LANES]
    got = _sums(a)
    for c in range(got.size):
        s = a[c * LANES]
        for k in range(1, LANES):
            s = s + a[c * LANES + k]
        assert got[c] == s


@njit
def _any_below(a, limit):
    return vany(vload(a, 0) < limit)


@pytest.mark.parametrize("lane", range(LANES))
def test_any_sees_every_lane(lane):
    a = np.full(LANES, 5.0)
    assert not _any_below(a, 1.0)
    a[lane] = 0.5
    assert _any_below(a, 1.0)


def test_nan_lanes_are_not_selected_by_ordered_comparisons():
    """A NaN lane compares false, so `vselect(x > 0, ...)` discards it (the pair loops rely on
    it where a division could be 0/0 in a filler lane)."""
    a = np.resize(np.array([math.nan, 1.0, -1.0, 0.0]), LANES)
    out = np.zeros((11, LANES))
    _arith(a, np.ones(LANES), out)
    assert np.array_equal(out[10], np.where(a < 1.0, a, 0.0))       # NaN < 1 is False
    assert not np.isnan(out[10]).any()


@njit(error_model="numpy")
def _wide_and_narrow(a, b, wide, narrow):
    """Every operation of the module on two clusters at once (vcat, 2 LANES lanes) and on each
    cluster alone: rows of `wide` and `narrow` as _arith's and _elementary's, then the chord
    viscosity of rheology.py, then max / min with a scalar."""
    for s in range(0, a.size, 2 * LANES):
        xs = (vload(a, s), vload(a, s + LANES))
        ys = (vload(b, s), vload(b, s + LANES))
        x = vcat(xs[0], xs[1])
        y = vcat(ys[0], ys[1])
        rows = (x + y, x - y, x * y, x / y, -x, 2.5 * x - y / 3.0, vsqrt(vabs(x)), vrint(x),
                vselect(y > x, y, x), vselect(x < y, x, 0.0), vexp(x), vlog(x), vexp_core(x),
                vlog_core(vabs(x)), vpow(vabs(x), y),
                chord_viscosity_lanes(vabs(x), vabs(y), 3.5, 0.4, 19.0, 200.0, 1e3),
                chord_viscosity_lanes(vabs(x), vabs(y), 3.5, 0.4, 19.0, 200.0, 1e3, True),
                max(x, 0.5), min(0.5, y))
        for r in range(len(rows)):
            vstore(wide[r], s, vlow(rows[r]))
            vstore(wide[r], s + LANES, vhigh(rows[r]))
        for h in range(2):
            x = xs[h]
            y = ys[h]
            rows = (x + y, x - y, x * y, x / y, -x, 2.5 * x - y / 3.0, vsqrt(vabs(x)), vrint(x),
                    vselect(y > x, y, x), vselect(x < y, x, vsplat(0.0)), vexp(x), vlog(x),
                    vexp_core(x), vlog_core(vabs(x)), vpow(vabs(x), y),
                    chord_viscosity_lanes(vabs(x), vabs(y), 3.5, 0.4, 19.0, 200.0, 1e3),
                    chord_viscosity_lanes(vabs(x), vabs(y), 3.5, 0.4, 19.0, 200.0, 1e3, True),
                    max(x, 0.5), min(0.5, y))
            for r in range(len(rows)):
                vstore(narrow[r], s + h * LANES, rows[r])


def test_two_clusters_at_once_give_the_bits_of_each_alone():
    """vcat / vlow / vhigh and every operation at 2 LANES lanes (the width the pair viscosity
    pass runs its chord arithmetic at): each lane is the lane of the LANES-wide call, bit for
    bit, NaN and infinities included, and the halves come back in order."""
    rng = np.random.default_rng(5)
    n = 64 * LANES
    a = rng.normal(size=n) * 10.0 ** rng.integers(-3, 3, size=n)
    b = rng.normal(size=n) * 10.0 ** rng.integers(-3, 3, size=n)
    a[:6] = [0.0, -0.0, np.inf, -np.inf, np.nan, 1e-310]
    wide, narrow = np.zeros((19, n)), np.zeros((19, n))
    _wide_and_narrow(a, b, wide, narrow)
    for r in range(19):
        assert np.array_equal(wide[r], narrow[r], equal_nan=True), r
    assert np.array_equal(wide[0], a + b, equal_nan=True) and np.isfinite(wide[15][6:]).all()


@njit
def _halves(a, out):
    v = vcat(vload(a, 0), vload(a, LANES))
    vstore(out, 0, vhigh(v))                # swapped back: the halves come out as they went in
    vstore(out, LANES, vlow(v))
    return vsum(v), vany(v > 2.0 * LANES - 1.5), vany(v > 2.0 * LANES)


def test_cat_and_halves_keep_the_lanes_in_order():
    a = np.arange(2.0 * LANES)
    out = np.zeros(2 * LANES)
    total, last_seen, beyond = _halves(a, out)
    assert np.array_equal(out, np.concatenate([a[LANES:], a[:LANES]]))
    s = a[0]
    for k in range(1, 2 * LANES):           # vsum over 2 LANES lanes, in lane order
        s = s + a[k]
    assert total == s and last_seen and not beyond
