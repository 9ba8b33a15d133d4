"""The chord pair viscosity (numerics.pair_viscosity = "chord": momentum.chord_rate_lanes,
rheology.chord_viscosity_lanes; docs/equations.md eqs. PV1-PV3) and the viscous normalisation
(numerics.viscous_normalisation, eq. PV4): the lane functions against their closed forms, and
what they do to a Newtonian channel flow (nothing but the lattice's 1 %) and to momentum."""

import dataclasses
import math

import numpy as np
import pytest
from numba import njit

from mudflow_cli.config.case import load_case, validate_case
from mudflow_cli.engine import Engine
from mudflow_cli.engine.clusters import lane_offsets, reverse_entries
from mudflow_cli.engine.momentum import (SPAN_BALANCE, chord_rate_lanes, moment_factor_lanes,
                                         stress_span_lanes)
from mudflow_cli.engine.rheology import EXP_NEGLIGIBLE, chord_viscosity_lanes, hb_viscosity
from mudflow_cli.engine.simd import LANES, vabs, vload, vsplat, vstore
from mudflow_cli.errors import UserError
from mudflow_cli.geometry import build_particles
from mudflow_cli.numerics_defaults import PAPER_READING
from mudflow_cli.simulation import engine_options
from sph_cases import channel, newtonian_options, poiseuille_series, tiny_flume_toml
from test_engine_conservation import periodic_box

HB = (3.5, 1.0 / 3.0, 19.0, 10.0, 190.0)            # K, n, tau_c, B, cap: the Laigle-Coussot mud


@njit(error_model="numpy")
def _chord_viscosity(c, dlt, K, n, tau_c, B, cap, out):
    for s in range(0, c.size, LANES):
        vstore(out, s, chord_viscosity_lanes(vload(c, s), vload(dlt, s), K, n, tau_c, B, cap))


def chord_viscosity(c, dlt, params=HB):
    c = np.asarray(c, float)
    dlt = np.broadcast_to(np.asarray(dlt, float), c.shape).copy()
    pad = (-c.size) % LANES
    cp, dp = np.concatenate([c, np.ones(pad)]), np.concatenate([dlt, np.zeros(pad)])
    out = np.zeros(cp.size)
    _chord_viscosity(cp, dp, *params, out)
    return out[: c.size]


def test_chord_viscosity_without_variation_is_eq2():
    """dlt = 0: eq. 2 at the chord rate (capped), to round-off, from the plug to the wall's
    shear rates; at c = 0 the cap."""
    c = np.array([0.0, 1e-9, 1e-4, 0.05, 0.3, 1.0, 7.0, 20.0, 300.0])
    want = np.array([hb_viscosity(x, *HB) for x in c])
    assert np.allclose(chord_viscosity(c, 0.0), want, rtol=1e-13, atol=0.0)
    # a Newtonian fluid keeps its viscosity whatever the rate varies by
    newton = (2.5, 1.0, 0.0, 10.0, 1e9)
    assert np.allclose(chord_viscosity(c[1:], 3.0 * c[1:], newton), 2.5, rtol=1e-14, atol=0.0)


def _mean_stress(c, dlt, samples=20001):
    """The mean of eq. 2's stress over a rate varying linearly from c - dlt/2 to c + dlt/2."""
    g = np.linspace(c - 0.5 * dlt, c + 0.5 * dlt, samples)
    tau = np.array([hb_viscosity(x, *HB) * x for x in g])
    return float(np.mean(0.5 * (tau[1:] + tau[:-1])))


@pytest.mark.parametrize("c, rel, removed", [(2.0, 0.3, 0.99), (8.0, 0.8, 0.95),
                                             (15.0, 0.5, 0.98), (0.5, 1.0, 0.75)])
def test_chord_viscosity_is_the_pair_mean_stress_to_second_order(c, rel, removed):
    """eta c = tau(c) + tau''(c) dlt^2 / 24: the mean stress over the pair when its rate varies
    linearly by dlt about c (eq. PV2). Against the mean by quadrature, the second-order formula
    removes most of the error tau(c) makes (tau is concave: tau(c) > the mean): 95-99 % at the
    yielded layer's rates (measured 99.5, 96.3, 98.6 %), 76 % near the yield point (c = 0.5 1/s,
    B c = 5, varying by 100 %; 33 % at the clip dlt = 2c, where the error itself is 10 %)."""
    dlt = rel * c
    mean = _mean_stress(c, dlt)
    plain = hb_viscosity(c, *HB) * c
    pair = chord_viscosity([c], [dlt])[0] * c
    assert plain > mean
    assert abs(pair - mean) < (1.0 - removed) * (plain - mean)


def test_chord_viscosity_clips_the_variation_at_twice_the_chord():
    """dlt > 2c (the rate would change sign along the pair) counts as 2c; every lane finite."""
    c = np.array([0.0, 1e-12, 0.1, 3.0])
    got = chord_viscosity(c, 100.0)
    assert np.all(np.isfinite(got)) and np.all(got > 0.0)
    assert np.array_equal(got, chord_viscosity(c, 2.0 * c)) or np.allclose(
        got[1:], chord_viscosity(c[1:], 2.0 * c[1:]), rtol=1e-15)
    assert got[0] == 190.0


@pytest.mark.parametrize("n", [0.2, 1.0 / 3.0, 0.5, 1.5, 2.5])
def test_chord_viscosity_power_law_part_is_within_a_few_ulp(n):
    """c^n is e^(n log c) in doubles: eta = K c^n / c within (4 + 2 |n log c|) ulp of the
    80-bit long-double value, for shear rates 1e-6 ... 1e4 1/s (no yield stress, no cap)."""
    c = np.geomspace(1e-6, 1e4, 4000)
    got = chord_viscosity(c, 0.0, (2.0, n, 0.0, 10.0, math.inf))
    cl = c.astype(np.longdouble)
    want = np.longdouble(2.0) * cl ** np.longdouble(n) / cl
    err = np.abs((got.astype(np.longdouble) - want) / want).astype(float)
    assert np.all(err <= (4.0 + 2.0 * np.abs(n * np.log(c))) * 2.0 ** -53)


def test_chord_viscosity_of_a_pair_does_not_depend_on_its_lane_mates():
    """The lanes are computed independently, also where e^(-B c) is skipped (B c >= 37.5 in
    every lane of a cluster): the same pair gives the same bits in any cluster, as the pair pass
    (each pair once, for both particles) needs."""
    rng = np.random.default_rng(7)
    c = np.concatenate([rng.uniform(3.0, 5.0, 400), rng.uniform(0.0, 8.0, 400)])  # B c ~ 37.5
    dlt = rng.uniform(0.0, 1.0, c.size) * c
    perm = rng.permutation(c.size)
    got = chord_viscosity(c, dlt)
    assert np.array_equal(chord_viscosity(c[perm], dlt[perm]), got[perm])
    # and beyond the threshold e^(-B c) adds nothing a double can hold: 1 - e^(-Bc) == 1.0
    assert 1.0 - math.exp(-EXP_NEGLIGIBLE) == 1.0


@njit(error_model="numpy")
def _chord_rate(gi, gj, li, lj, vij, rij, out):
    """chord_rate_lanes for pairs k (i scalar per pair, j in lane 0 of a cluster)."""
    for k in range(out.size):
        r2 = rij[k, 0] ** 2 + rij[k, 1] ** 2
        g = chord_rate_lanes(gi[k], vsplat(gj[k]), li[k, 0], li[k, 1], li[k, 2], li[k, 3],
                             vsplat(lj[k, 0]), vsplat(lj[k, 1]), vsplat(lj[k, 2]),
                             vsplat(lj[k, 3]), vsplat(vij[k, 0]), vsplat(vij[k, 1]),
                             vsplat(rij[k, 0]), vsplat(rij[k, 1]), vsplat(r2))
        tmp = np.zeros(LANES)
        vstore(tmp, 0, g)
        out[k] = tmp[0]


def _rates(gi, gj, li, lj, vij, rij):
    out = np.zeros(len(gi))
    _chord_rate(np.asarray(gi, float), np.asarray(gj, float), np.asarray(li, float),
                np.asarray(lj, float), np.asarray(vij, float), np.asarray(rij, float), out)
    return out


def _gamma(L):
    dxx, dxy = 0.5 * (L[0] - L[3]), 0.5 * (L[1] + L[2])
    return 2.0 * math.sqrt(dxx * dxx + dxy * dxy)


def test_chord_rate_is_the_mean_rate_for_a_linear_field_and_zero_for_a_rotation():
    """v_ij = L r_ij: the ratio is 1, the pair rate is the particles' mean; a rigid rotation
    (gdot = 0) gives 0 whatever its angular speed; any pair direction."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        L = rng.normal(size=4)
        r = rng.normal(size=2) * 1e-3
        v = np.array([L[0] * r[0] + L[1] * r[1], L[2] * r[0] + L[3] * r[1]])
        g = _gamma(L)
        assert _rates([g], [g], [L], [L], [v], [r])[0] == pytest.approx(g, rel=1e-12)
    omega = 3.0
    Lrot = [0.0, -omega, omega, 0.0]
    r = np.array([1e-3, 0.4e-3])
    v = np.array([-omega * r[1], omega * r[0]])
    assert _rates([0.0], [0.0], [Lrot], [Lrot], [v], [r])[0] == 0.0


def test_chord_rate_is_the_finite_difference_of_a_shear_layer_in_any_direction():
    """u = U(y), v = 0 with the particles' (smoothed) L = [[0, G], [0, 0]], G any value: the pair
    rate is |U(y_i) - U(y_j)| / |y_i - y_j| whatever the pair's x offset, and symmetric in (i, j)
    to the bit."""
    U = lambda y: 0.02 * (1 - (1 - y / 3e-3) ** 4)               # noqa: E731  (a film profile)
    for xi, yi, xj, yj in ((0, 0.4e-3, 0, 1.2e-3), (0, 0.4e-3, 1.1e-3, 1.2e-3),
                           (0, 2e-3, -2.3e-3, 0.9e-3)):
        chord = abs(U(yi) - U(yj)) / abs(yi - yj)
        for G in (chord, 3.0 * chord, 0.2 * chord):
            L = [0.0, G, 0.0, 0.0]
            vij, rij = [U(yi) - U(yj), 0.0], [xi - xj, yi - yj]
            got = _rates([G], [G], [L], [L], [vij], [rij])[0]
            assert got == pytest.approx(chord, rel=1e-12)
            back = _rates([G], [G], [L], [L], [[-vij[0], 0.0]], [[-rij[0], -rij[1]]])[0]
            assert back == got


def test_moment_factor_divides_by_the_clipped_mean_moment():
    @njit
    def factor(si, sj):
        out = np.zeros(LANES)
        vstore(out, 0, moment_factor_lanes(si, vsplat(sj)))
        return out[0]
    assert factor(0.99, 0.99) == pytest.approx(1 / 0.99, rel=1e-15)
    assert factor(0.98, 1.0) == pytest.approx(2 / 1.98, rel=1e-15)
    assert factor(0.5, 0.6) == pytest.approx(1 / 0.95, rel=1e-15)      # a free surface: 5 % at most
    assert factor(0.97, 0.0) == pytest.approx(2 / (0.97 + 0.95), rel=1e-15)   # a filler lane


def _poiseuille_steady(**kw):
    """Newtonian plane Poiseuille (Morris et al. 1997's case, 20 particles across) after 1 s,
    implicit: rel. L2 error against the series, %."""
    L_P, NU_P, RHO_P, F_P = 1e-3, 1e-6, 1000.0, 2e-4
    n = 20
    dp = L_P / n
    parts, L = channel(n, 12, dp, 4, RHO_P)
    opts = newtonian_options(dp, 1.5, RHO_P, NU_P, 40 * F_P * L_P ** 2 / (8 * NU_P), F_P, 0.0,
                             momentum="morris", periodic_x=(0.0, 12 * dp), **kw)
    e = Engine(parts, opts)
    while e.time < 1.0 - 1e-12:
        assert e.step(min(e.next_dt().dt, 1.0 - e.time)), e.status_reason
    y, u = e.y[: e.nf], e.u[: e.nf]
    exact = poiseuille_series(y, 1.0, L_P, NU_P, F_P)
    return 100 * float(np.sqrt(np.mean((u - exact) ** 2) / np.mean(exact ** 2)))


@pytest.mark.parametrize("momentum, walls, expected", [
    ("morris", "morris", (2, 1, True)), ("cleary", "morris", (2, 1, True)),
    ("stress", "morris", (0, 0, False)), ("morris", "monaghan", (0, 1, True)),
    ("morris", "harmonic pairs", (0, 0, True))])
def test_engine_resolves_auto_as_the_case_file_does(momentum, walls, expected):
    """EngineOptions' "auto" (its default) gives the engine the options numerics_defaults names:
    closure (2) on Morris walls beside chord pairs (1) and PV4 with eqs. 4 and 6; the paper's
    reading (0, 0, false) where the form is absent."""
    parts, _ = channel(6, 4, 1e-3, 4, 1000.0)
    extra = {"pair_viscosity": "harmonic"} if walls == "harmonic pairs" else {}
    opts = newtonian_options(1e-3, 1.5, 1000.0, 1e-6, 1.0, 0.0, 0.0, momentum=momentum,
                             boundary="monaghan" if walls == "monaghan" else "morris", **extra)
    m = Engine(parts, opts).model
    assert (m.wall_shear, m.pair_viscosity, m.normalise) == expected


def test_poiseuille_with_the_levers_is_within_the_lattice_error():
    """Measured (implicit, 1 s, nearly steady): eq. 10's wall pairs 2.6 %; the closure with the
    normalisation (eq. PV4 removes the lattice's 1 % second-moment deficit; the chord rule is
    eq. 6 itself for a Newtonian fluid) 0.5 %, 0.24 % with the linear continuation in pass 1."""
    assert _poiseuille_steady(**PAPER_READING) > 2.0
    levers = dict(wall_shear="closure", pair_viscosity="chord", viscous_normalisation=True)
    assert _poiseuille_steady(**levers) < 1.0
    assert _poiseuille_steady(wall_velocity="morris1997", theta_max=1e9, **levers) < 0.5


@pytest.mark.parametrize("momentum", ["cleary", "morris"])
def test_implicit_step_with_chord_pairs_conserves_momentum_to_round_off(momentum):
    """The pair viscosity is symmetric in (i, j) to the bit, so the implicit step keeps total
    momentum as the harmonic mean does (test_implicit_viscosity)."""
    parts, opts = periodic_box(momentum)
    opts = dataclasses.replace(opts, viscous_scheme="implicit", pair_viscosity="chord",
                               viscous_normalisation=True)
    e = Engine(parts, opts)
    p0 = np.array([np.sum(e.mass * e.u), np.sum(e.mass * e.v)])
    scale = np.sum(e.mass * np.hypot(e.u, e.v))
    for _ in range(100):
        assert e.step(e.next_dt().dt), e.status_reason
    p1 = np.array([np.sum(e.mass * e.u), np.sum(e.mass * e.v)])
    assert np.all(np.abs(p1 - p0) < 1e-12 * scale)
    assert np.max(np.abs(e.input_order(e.u) - parts.u)) > 1e-3


def test_pair_options_in_the_case_file():
    import tomllib
    text = tiny_flume_toml().replace("[numerics]\n", "[numerics]\n" + 'pair_viscosity = "chord"\n'
                                     "viscous_normalisation = true\n")
    case = validate_case(tomllib.loads(text), "case.toml")
    assert case.numerics.pair_viscosity == "chord" and case.numerics.viscous_normalisation
    for line in ('pair_viscosity = "chord"', "viscous_normalisation = true"):
        bad = tiny_flume_toml().replace("[numerics]\n", f'[numerics]\nmomentum = "stress"\n{line}\n')
        with pytest.raises(UserError, match="momentum = 'morris' or 'cleary'"):
            validate_case(tomllib.loads(bad), "case.toml")


@njit(error_model="numpy")
def _own_pair_viscosities(lists, box, fs, x, y, u, v, fslot, ff_end, ff_cl, K, n, tau_c, B, cap,
                          balance, rho0, out):
    """Each target's chord viscosity of each of its `near` entries, computed by the target
    itself (what pass 2 computed before 0.5.1), into out[entry LANES + lane]; with `balance`
    PV2's span is eq. PV5's stress span."""
    for t in range(lists.n_fluid):
        i = lists.targets[t]
        si = fslot[i]
        gi = fs.gdot[si]
        for k in range(lists.ff_start[t], ff_end[t]):
            s0 = ff_cl[k] * LANES
            dx, dy, r2 = lane_offsets(x[i], y[i], fs.x, fs.y, s0, box)
            gj = vload(fs.gdot, s0)
            c = chord_rate_lanes(gi, gj, fs.lxx[si], fs.lxy[si], fs.lyx[si], fs.lyy[si],
                                 vload(fs.lxx, s0), vload(fs.lxy, s0), vload(fs.lyx, s0),
                                 vload(fs.lyy, s0), u[i] - vload(fs.u, s0), v[i] - vload(fs.v, s0),
                                 dx, dy, r2)
            if balance:
                span = stress_span_lanes(gi, gj, fs.lxx[si], fs.lxy[si], fs.lyx[si], fs.lyy[si],
                                         vload(fs.lxx, s0), vload(fs.lxy, s0), vload(fs.lyx, s0),
                                         vload(fs.lyy, s0), fs.avx[si], fs.avy[si],
                                         vload(fs.avx, s0), vload(fs.avy, s0), dx, dy, r2, rho0)
                vstore(out, k * LANES, chord_viscosity_lanes(c, span, K, n, tau_c, B, cap, True))
            else:
                vstore(out, k * LANES, chord_viscosity_lanes(c, vabs(gj - gi), K, n, tau_c, B,
                                                             cap))


@pytest.mark.parametrize("span", ["rates", "balance"])
def test_each_pair_viscosity_computed_once_is_what_both_targets_compute_to_the_bit(tmp_path, span):
    """rates.pair_viscosity_pass computes a fluid pair's chord viscosity once and writes it into
    both particles' entries (clusters.reverse_entries): on a flowing tiny flume (the default
    scheme), every `near` lane inside the support holds, to the bit, what its target computes
    itself, and about half of them were written by the other particle's target."""
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.01, end_time=0.3))
    case = load_case(path, {"numerics.chord_span": span})
    parts, flume = build_particles(case)
    e = Engine(parts, engine_options(case, flume))
    assert e.chord_pairs and (e.model.chord_span == SPAN_BALANCE) == (span == "balance")
    while e.time < 0.1:
        assert e.step(e.next_dt().dt), e.status_reason
    x, y, u, v = e.xs, e.ys, e.us, e.vs                  # the lists hold for this state
    e._forces(x, y, u, v, e.rho)                         # a force evaluation at it
    nr, m, lists = e.near, e.model, e.lists
    own = np.zeros(nr.ff_f.size)
    _own_pair_viscosities(lists, e.box, e.slots, x, y, u, v, e.fslot, nr.ff_end,
                          nr.ff_cl, m.K, m.n_index, m.tau_c, m.B, m.eta_cap,
                          m.chord_span == SPAN_BALANCE, m.rho0, own)
    stored = np.zeros_like(own)
    support = np.zeros(own.size, bool)                   # the near lanes inside r < 2h
    theirs = 0
    for t in range(lists.n_fluid):
        ci = e.fslot[lists.targets[t]] // LANES
        for k in range(lists.ff_start[t], nr.ff_end[t]):
            q, lanes = nr.ff_k[k], slice(k * LANES, (k + 1) * LANES)
            stored[lanes] = e._chord[1][q * LANES:(q + 1) * LANES]
            support[lanes] = nr.ff_f[lanes] != 0.0
            theirs += np.count_nonzero(support[lanes]) if nr.ff_cl[k] < ci else 0
    assert support.sum() > 1000
    assert np.array_equal(stored[support], own[support])
    assert 0.3 < theirs / support.sum() < 0.6
    assert np.ptp(own[support]) > 1.0                    # the pairs' viscosities differ


def test_the_sweep_and_the_cluster_merge_give_the_same_reverse_map(tmp_path):
    """clusters.reverse_entries has two ways to the map of where each pair sits in the other
    particle's list: the sweep over the clusters (lists in cluster order, the engine's path
    without a periodic wrap) and the per-cluster merge with searches (any order). On a flowing tiny flume
    they give the same map, element for element, and it points each entry to an entry that
    holds the pair seen from the other side."""
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.01, end_time=0.3))
    case = load_case(path)
    parts, flume = build_particles(case)
    e = Engine(parts, engine_options(case, flume))
    while e.time < 0.1:
        assert e.step(e.next_dt().dt), e.status_reason
    args = (e.n_fluid_targets, e.targets, e.fslot, e.fsrc, e.ff_start, e.ff_cl)
    sweep = reverse_entries(*args, True)
    merge = reverse_entries(*args, False)
    assert np.array_equal(sweep, merge)
    target_of = {int(i): t for t, i in enumerate(e.targets[:e.n_fluid_targets])}
    found = np.flatnonzero(sweep >= 0)
    assert found.size > 1000
    for flat in found[::7]:
        k, ln = divmod(int(flat), LANES)
        q, li = divmod(int(sweep[flat]), LANES)
        t = int(np.searchsorted(e.ff_start, k, side="right")) - 1
        i = e.targets[t]
        j = e.fsrc[e.ff_cl[k] * LANES + ln]
        tj = target_of[int(j)]
        assert e.ff_start[tj] <= q < e.ff_start[tj + 1]       # q is in j's list ...
        assert e.fsrc[e.ff_cl[q] * LANES + li] == i            # ... the entry of i's cluster
