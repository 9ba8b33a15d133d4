"""The momentum balance's stress span (numerics.chord_span = "balance"; momentum.stress_span_lanes,
rheology.chord_viscosity_lanes, rates.momentum_pass; docs/equations.md eqs. PV5, PV6).

In a steady shear layer the stress, not the shear rate, varies linearly across the flow
(d tau / dn = rho a_v . t), so eq. PV2's mean stress over a pair is taken over the stress span
of the momentum balance, and the wall closure's pairs carry the stress at their midpoints. On
the exact regularised film of the yielded-layer benchmark both leave the rows much nearer a
discrete steady state than the particles' shear rates do.
"""

import math

import numpy as np
import pytest
from numba import njit

from mudflow_cli.config.case import validate_case
from mudflow_cli.engine.momentum import stress_span_lanes
from mudflow_cli.engine.rheology import chord_viscosity_lanes
from mudflow_cli.engine.simd import LANES, vload, vsplat, vstore
from mudflow_cli.errors import UserError
from sph_cases import tiny_flume_toml, yielded_layer

RHO, TAU, K, N, B = 1410.0, 19.0, 3.5, 1.0 / 3.0, 10.0
CAP = B * TAU
THETA = math.atan(0.21)
DELTA = 0.5 * TAU / (RHO * 9.81 * math.sin(THETA))


@njit(error_model="numpy")
def _span(li, lj, ai, aj, dx, dy, rho0, out):
    gi = 2.0 * math.sqrt((0.5 * (li[0] - li[3])) ** 2 + (0.5 * (li[1] + li[2])) ** 2)
    gj = 2.0 * math.sqrt((0.5 * (lj[0] - lj[3])) ** 2 + (0.5 * (lj[1] + lj[2])) ** 2)
    for s in range(0, dx.size, LANES):
        ddx, ddy = vload(dx, s), vload(dy, s)
        vstore(out, s, stress_span_lanes(vsplat(gi), vsplat(gj), li[0], li[1], li[2], li[3],
                                         vsplat(lj[0]), vsplat(lj[1]), vsplat(lj[2]),
                                         vsplat(lj[3]), ai[0], ai[1], vsplat(aj[0]),
                                         vsplat(aj[1]), ddx, ddy, ddx * ddx + ddy * ddy, rho0))


def span(li, lj, ai, aj, dx, dy, rho0=RHO):
    dx, dy = np.asarray(dx, float), np.asarray(dy, float)
    out = np.zeros(dx.size)
    _span(np.asarray(li, float), np.asarray(lj, float), np.asarray(ai, float),
          np.asarray(aj, float), dx, dy, rho0, out)
    return out


def test_stress_span_of_a_shear_layer_is_rho_a_t_times_the_pair_height():
    """u = u(y): L = [[0, G], [0, 0]]; the viscous acceleration along the flow a_x gives the
    span rho |a_x| |dy| whatever the pair's direction and whatever the two rates are; a_y
    (across the flow) adds nothing; the same bits with i and j swapped; 0 without shear (a
    rigid rotation) and 0 for a pair along the streamlines."""
    ang = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False) + 0.3
    r = 1.2e-3
    dx, dy = r * np.cos(ang), r * np.sin(ang)
    for gi, gj in ((12.0, 12.0), (12.0, 3.0), (0.5, 9.0)):
        li, lj = (0.0, gi, 0.0, 0.0), (0.0, gj, 0.0, 0.0)
        for ax, ay in ((-2.0, 0.0), (-2.0, 5.0), (0.7, -3.0)):
            got = span(li, lj, (ax, ay), (ax, ay), dx, dy)
            np.testing.assert_allclose(got, RHO * abs(ax) * np.abs(dy), rtol=1e-13, atol=0.0)
            assert np.array_equal(got, span(lj, li, (ax, ay), (ax, ay), -dx, -dy))
    rotation = (0.0, -4.0, 4.0, 0.0)
    assert np.all(span(rotation, rotation, (-2.0, 1.0), (-2.0, 1.0), dx, dy) == 0.0)
    shear = (0.0, 8.0, 0.0, 0.0)
    assert np.all(span(shear, shear, (-2.0, 0.0), (-2.0, 0.0), dx, 0.0 * dy) == 0.0)


def test_stress_span_is_bounded_by_rho_a_r():
    """A pair whose gradient is mostly rotation (|L| >> gdot) would read a span beyond
    rho |a| r from rho |a . p| / gbar: the bound holds it there."""
    li = lj = (0.0, 10.0, -9.0, 0.0)                 # shear 1/s on rotation 9.5 1/s
    a = (-2.0, 1.5)
    dx, dy = np.array([3e-4, -1e-3, 8e-4, 1.1e-3]), np.array([1e-3, 4e-4, -9e-4, 0.0])
    got = span(li, lj, a, a, dx, dy)
    bound = RHO * math.hypot(*a) * np.hypot(dx, dy)
    gbar = 1.0                                       # 2 |D'_xy| = |10 - 9|
    unbounded = RHO * np.abs(a[0] * (10.0 * dy) + a[1] * (-9.0 * dx)) / gbar
    assert np.all(unbounded > bound)
    np.testing.assert_allclose(got, bound, rtol=1e-14, atol=0.0)


@njit(error_model="numpy")
def _chord(c, dlt, stress, out):
    for s in range(0, c.size, LANES):
        vstore(out, s, chord_viscosity_lanes(vload(c, s), vload(dlt, s), K, N, TAU, B, CAP,
                                             stress))


def chord(c, dlt, stress):
    out = np.zeros(c.size)
    _chord(np.asarray(c, float), np.asarray(dlt, float), stress, out)
    return out


def test_a_stress_span_is_the_rate_span_over_the_flow_curves_slope():
    """eq. PV5 in PV2: a stress span dtau is the rate span dtau / tau'(c),
    tau'(c) = n K c^(n-1) + tau_c B e^(-B c) (eq. 2's slope), clipped at 2 c as PV2's is; the
    capped pairs (the plug) keep the cap."""
    c = np.array([0.02, 0.3, 1.0, 2.5, 7.0, 20.0, 55.0, 140.0])
    slope = N * K * c ** (N - 1.0) + TAU * B * np.exp(-B * c)
    for dtau in (0.0, 0.4, 2.0, 6.0):
        got = chord(c, np.full(c.size, dtau), True)
        want = chord(c, dtau / slope, False)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0.0)
    assert chord(np.array([0.0, 0.0, 0.0, 0.0]), np.full(4, 3.0), True)[0] == CAP


def along_bed_rows(per_delta, **options):
    """Net along-bed acceleration (units of g sin theta) of the rows of the yielded-layer set-up
    on its exact regularised profile, explicit operator, with the viscous acceleration of the
    exact steady state, -g sin theta along the bed, as the last step's."""
    engine, info = yielded_layer(per_delta, DELTA, RHO, TAU, K, N, B, CAP, THETA,
                                 rusanov_coefficient=1.0, viscous_scheme="explicit", **options)
    nf = engine.nf
    engine.avx[:nf] = -info["g_along"]
    engine.avy[:nf] = 0.0
    engine._forces(engine.x, engine.y, engine.u, engine.v, engine.rho)
    row = np.floor(info["y0"] / info["dp"]).astype(int)
    ax = engine.input_order(engine.ax) / info["g_along"]
    return np.array([ax[row == k].mean() for k in range(per_delta + 2)])


def test_balance_span_makes_the_exact_film_nearer_a_discrete_steady_state():
    """delta/dp = 4: the rows off the wall (2-5: they have no wall pairs) are left with net
    accelerations of 0.04 g sin theta at most with the balance span (measured -0.038, +0.016,
    +0.006, -0.000), against up to 0.17 with the rates span (-0.085, -0.139, +0.175, +0.042);
    with the exact-wall closure (wall_shear = "layer") the two bed rows, whose closure pairs
    now carry the stress at their midpoints (eq. PV6), get 0.003 and 0.011 in size against
    +0.046 and -0.047 (with the wall particles' volume m/rho_w of 0.6.0: -0.018 and -0.007
    against +0.026 and -0.064)."""
    rates = along_bed_rows(4)
    balance = along_bed_rows(4, chord_span="balance")
    assert np.max(np.abs(balance[2:])) < 0.045 and np.max(np.abs(rates[2:])) > 0.1
    layer_rates = along_bed_rows(4, wall_shear="layer")
    layer_balance = along_bed_rows(4, wall_shear="layer", chord_span="balance")
    assert np.max(np.abs(layer_balance[:2])) < 0.025 and np.max(np.abs(layer_rates[:2])) > 0.04


def test_balance_needs_the_chord_pair_viscosity_in_the_case_file():
    import tomllib
    text = tiny_flume_toml().replace("[numerics]\n", '[numerics]\nchord_span = "balance"\n')
    assert validate_case(tomllib.loads(text), "case.toml").numerics.chord_span == "balance"
    bad = text.replace("[numerics]\n", '[numerics]\npair_viscosity = "harmonic"\n')
    with pytest.raises(UserError, match="chord_span"):
        validate_case(tomllib.loads(bad), "case.toml")
