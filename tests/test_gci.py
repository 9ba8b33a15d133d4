"""The grid-convergence arithmetic (mudflow_cli/convergence/gci.py): Celik et al. (2008)'s worked
example, ladders of known order, the cases that must give no order, and the two-level, round-off
and combination formulas against their closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mudflow_cli.convergence import gci as G


def _h(cells):
    """Celik's eq. 1 in 2D for a fixed domain: h = (1 / N)^(1/2) (the area cancels in r)."""
    return [(1.0 / n) ** 0.5 for n in cells]


def test_celik_table_1_monotone_column():
    """Celik et al. (2008), Table 1, first column: N = 18000, 8000, 4500 cells (2D), phi =
    6.063, 5.972, 5.863 (inputs as transcribed in public GCI scripts). Expected values derived by
    hand from eqs. 1-5, not copied from the table (its printed outputs were not checked here):

    r21 = sqrt(18000/8000) = 1.5, r32 = sqrt(8000/4500) = 4/3;
    e21 = 5.972 - 6.063 = -0.091, e32 = 5.863 - 5.972 = -0.109, s = +1, ln|e32/e21| = 0.18048;
    p solves p ln 1.5 = 0.18048 + ln((1.5^p - 1)/((4/3)^p - 1)): p = 1.53397 (q(p) = 0.44148);
    1.5^p = 1.86150, phi_ext = (1.86150 x 6.063 - 5.972) / 0.86150 = 6.16850;
    e_a = 0.091 / 6.063 = 1.5009 %, e_ext = 0.10550 / 6.16850 = 1.7102 %;
    GCI = 1.25 x 0.015009 / 0.86150 = 2.1750 %."""
    h = _h([18000, 8000, 4500])
    res = G.grid_convergence(h, [6.063, 5.972, 5.863], formal_order=2.0)
    assert res.kind == "monotone" and res.asymptotic
    assert res.observed_order == pytest.approx(1.53397, abs=5e-5)
    assert res.extrapolated == pytest.approx(6.16850, abs=5e-5)
    assert res.approximate_error == pytest.approx(0.015009, abs=5e-7)
    assert res.extrapolated_error == pytest.approx(0.017102, abs=5e-7)
    assert res.safety_factor == 1.25
    assert res.gci == pytest.approx(0.021750, abs=5e-7)


def test_celik_table_1_low_order_column():
    """Second column: N = 18000, 4500, 980, phi = 10.7880, 10.7250, 10.6050. By hand:
    r21 = 2, r32 = sqrt(4500/980) = 2.14286; e21 = -0.063, e32 = -0.120, s = +1;
    p ln 2 = ln(0.120/0.063) + ln((2^p - 1)/(2.14286^p - 1)) = 0.64436 + q: p = 0.75190
    (q = -0.12318); 2^p = 1.68394, phi_ext = 10.88010; e_a = 0.58398 %, e_ext = 0.84654 %;
    p in [0.5, 4]: Fs = 1.25, GCI = 1.25 x 0.0058398 / 0.68394 = 1.0672 %."""
    h = _h([18000, 4500, 980])
    res = G.grid_convergence(h, [10.7880, 10.7250, 10.6050])
    assert res.kind == "monotone" and res.safety_factor == 1.25
    assert res.observed_order == pytest.approx(0.75190, abs=5e-5)
    assert res.extrapolated == pytest.approx(10.88010, abs=5e-5)
    assert res.extrapolated_error == pytest.approx(0.0084654, abs=5e-7)
    assert res.gci == pytest.approx(0.010672, abs=5e-7)


def test_celik_table_1_oscillating_column_has_no_order():
    """Third column: N = 18000, 4500, 980, phi = 6.0042, 5.9624, 6.0909: e21 = -0.0418,
    e32 = +0.1285, s = -1. Celik's eq. 3 with s = -1 still has a root (by hand: p ln 2 =
    ln(0.1285/0.0418) + ln((2^p + 1)/(2.14286^p + 1)) = 1.12301 - 0.07798: p = 1.50769), which
    ``apparent_order`` gives; the procedure reports no order for an oscillating ladder, Fs = 3 and
    the two-level GCI with the formal order: 3 x (0.0418 / 6.0042) / (2^2 - 1) = 0.69618 %."""
    h = _h([18000, 4500, 980])
    phi = [6.0042, 5.9624, 6.0909]
    assert G.apparent_order(phi[1] - phi[0], phi[2] - phi[1], h[1] / h[0],
                            h[2] / h[1]) == pytest.approx(1.50769, abs=5e-5)
    res = G.grid_convergence(h, phi, formal_order=2.0)
    assert res.kind == "oscillating" and "oscillate" in res.reason
    assert math.isnan(res.observed_order) and math.isnan(res.extrapolated)
    assert res.safety_factor == 3.0 and res.gci_order == 2.0
    assert res.gci == pytest.approx(3 * (0.0418 / 6.0042) / 3.0, rel=1e-12)


@pytest.mark.parametrize("p, r21, r32", [(1.7, 1.3, 1.5385), (2.0, 1.5, 1.5), (0.8, 2.0, 1.35),
                                         (3.1, 1.4, 2.2)])
def test_a_synthetic_ladder_gives_back_its_order_and_limit(p, r21, r32):
    """phi = 2 + 0.05 (h / h1)^p on unequal ratios: p and phi_0 = 2 come back to 1e-9 (eq. 3 is
    exact for a pure power law); Fs = 1.25 inside [0.5, 4] and the GCI is eq. 5's closed form."""
    h1 = 0.004
    h = np.array([h1, h1 * r21, h1 * r21 * r32])
    phi = 2.0 + 0.05 * (h / h1) ** p
    res = G.grid_convergence(h[::-1], phi[::-1])          # any order in, finest first inside
    assert res.kind == "monotone"
    assert res.observed_order == pytest.approx(p, abs=1e-9)
    assert res.extrapolated == pytest.approx(2.0, abs=1e-11)
    e_a = abs((phi[0] - phi[1]) / phi[0])
    assert res.gci == pytest.approx(1.25 * e_a / (r21 ** p - 1), rel=1e-9)
    # the error the GCI bounds: |phi_1 - phi_0| / phi_1 = e_a / (r^p - 1), 1.25 x below the GCI
    assert res.gci == pytest.approx(1.25 * abs(phi[0] - 2.0) / phi[0], rel=1e-8)


def test_an_oscillating_ladder_gives_no_order_and_fs_3():
    h = np.array([0.002, 0.003, 0.0045])
    phi = 1.9 + 4.0 * h ** 2 * np.array([1.0, -1.0, 1.0])
    res = G.grid_convergence(h, phi)
    assert res.kind == "oscillating"
    assert math.isnan(res.observed_order) and math.isnan(res.extrapolated)
    assert res.safety_factor == G.FS_CONSERVATIVE == 3.0
    e_a = abs((phi[0] - phi[1]) / phi[0])
    assert res.gci == pytest.approx(3.0 * e_a / (1.5 ** 2 - 1), rel=1e-12)


def test_a_diverging_ladder_gives_no_order_although_eq_3_has_a_root():
    """Differences that grow under refinement: Celik's |.| in eq. 3 would still return a positive
    number (equal ratios: p = |ln(0.1 / 0.2)| / ln 2 = 1), which is not an order of convergence."""
    h = np.array([0.01, 0.02, 0.04])
    phi = np.array([1.0, 1.2, 1.3])                 # e21 = 0.2, e32 = 0.1: growing as h -> 0
    assert G.apparent_order(0.2, 0.1, 2.0, 2.0) == pytest.approx(1.0)
    res = G.grid_convergence(h, phi)
    assert res.kind == "diverging" and math.isnan(res.observed_order)
    assert res.safety_factor == 3.0


def test_the_root_exists_exactly_above_ln_r32_over_ln_r21():
    """For unequal ratios the condition for a root p > 0 is e32/e21 > ln r32 / ln r21 (the
    ratio's limit as p -> 0), not e32/e21 > 1: r21 = 2, r32 = 1.3 has a root for a ratio of 0.5."""
    r21, r32 = 2.0, 1.3
    limit = math.log(r32) / math.log(r21)                 # 0.3785
    h = np.array([1.0, r21, r21 * r32])
    below = G.grid_convergence(h, [5.0, 6.0, 6.0 + 0.99 * limit])
    above = G.grid_convergence(h, [5.0, 6.0, 6.0 + 0.5])   # ratio 0.5 < 1
    assert below.kind == "diverging"
    assert above.kind == "monotone" and 0 < above.observed_order < 1
    # and it is the p of phi = C h^p through the three points: r21^p (r32^p - 1)/(r21^p - 1) = 0.5
    p = above.observed_order
    assert r21 ** p * (r32 ** p - 1) / (r21 ** p - 1) == pytest.approx(0.5, rel=1e-10)


def test_an_order_outside_the_range_gets_fs_3_and_never_more_than_the_formal_order():
    h = np.array([0.01, 0.015, 0.0225])
    low = G.grid_convergence(h, 2 + h ** 0.3)
    high = G.grid_convergence(h, 2 + 1e6 * h ** 5)
    assert low.safety_factor == high.safety_factor == 3.0
    assert low.observed_order == pytest.approx(0.3, abs=1e-9)
    assert low.gci_order == low.observed_order
    assert high.observed_order == pytest.approx(5.0, abs=1e-6) and high.gci_order == 2.0
    phi = 2 + 1e6 * h ** 5
    e_a = abs((phi[0] - phi[1]) / phi[0])
    assert high.gci == pytest.approx(3 * e_a / (1.5 ** 2 - 1), rel=1e-9)
    # the range ends are inclusive: p = 0.5 and p = 4 get Fs = 1.25
    assert G.safety_factor(0.5, 2.0) == G.safety_factor(4.0, 2.0) == 1.25
    assert G.safety_factor(0.4999, 2.0) == G.safety_factor(4.0001, 2.0) == 3.0
    assert G.safety_factor(5.9, 3.0) == 1.25 and G.safety_factor(math.nan) == 3.0


def test_a_difference_within_the_scatter_gives_no_order():
    """noise_sd = 5 ms: differences up to 2 sqrt(2) x 5 = 14.1 ms are scatter, not resolution; a
    resolution (a gauge's sampling interval) is a floor of the same test."""
    h = np.array([0.0029, 0.00435, 0.006525])
    phi = np.array([1.963, 1.975, 2.06])                  # e21 = 12 ms (noise), e32 = 85 ms
    res = G.grid_convergence(h, phi, noise_sd=0.005)
    assert res.kind == "within-noise" and "e21" in res.reason and "e32" not in res.reason
    assert math.isnan(res.observed_order) and res.safety_factor == 3.0
    assert G.noise_threshold(0.005) == pytest.approx(2 * math.sqrt(2) * 0.005)
    clean = G.grid_convergence(h, phi, noise_sd=0.004)    # 11.3 ms < 12 ms: now an order
    assert clean.kind == "monotone"
    # a value known to a 12 ms step: a 12 ms difference is not resolved, 12.1 ms is
    assert G.grid_convergence(h, phi, resolution=0.012).kind == "within-noise"
    assert G.grid_convergence(h, phi, resolution=0.0119).kind == "monotone"
    assert G.noise_threshold(0.001, 0.005) == 0.005 and G.noise_threshold(math.nan) == 0.0


def test_without_a_measured_round_off_an_order_is_never_asymptotic():
    """noise_sd = NaN (one run at the finest level: `mudsph convergence --skins 1`): a pure power
    law of order 2 keeps its observed order and extrapolation, but gets Fs = 3 with the order
    capped at the formal one, as a ladder outside the range does; with the scatter measured
    (noise_sd = 0, or small against the steps) the same ladder gets Fs = 1.25."""
    h = np.array([0.0015, 0.002, 0.0029])
    phi = 1.87 + 40.0 * h ** 2                            # steps 70 us and 176 us
    known = G.grid_convergence(h, phi, noise_sd=1e-6)
    unknown = G.grid_convergence(h, phi, noise_sd=math.nan)
    assert known.safety_factor == 1.25 and unknown.safety_factor == 3.0
    assert unknown.kind == "monotone" and "not measured" in unknown.reason
    assert unknown.observed_order == pytest.approx(2.0, abs=1e-9)
    assert unknown.extrapolated == pytest.approx(1.87, abs=1e-12)
    r21 = 0.002 / 0.0015
    e_a = abs((phi[0] - phi[1]) / phi[0])
    assert unknown.gci == pytest.approx(3.0 * e_a / (r21 ** 2 - 1), rel=1e-9)
    assert unknown.gci == pytest.approx(known.gci * 3.0 / 1.25, rel=1e-9)


def test_two_levels_and_too_few():
    two = G.grid_convergence([0.01, 0.02], [1.0, 1.1])
    assert two.kind == "two-level" and two.safety_factor == 3.0
    assert two.gci == pytest.approx(3 * 0.1 / (2 ** 2 - 1))
    one = G.grid_convergence([0.01, 0.02, 0.04], [1.0, math.nan, math.nan])
    assert one.kind == "no-data" and math.isnan(one.gci)
    # a missing middle level leaves the other two as a two-level pair (r = 4)
    gap = G.grid_convergence([0.01, 0.02, 0.04], [1.0, math.nan, 1.3])
    assert gap.kind == "two-level" and gap.gci == pytest.approx(3 * 0.3 / (4 ** 2 - 1))


def test_the_time_step_gci_is_roaches_coarse_level_formula():
    """Case dt (coarse) 2.05 s, dt/2 (fine) 2.00 s, first order: the Richardson error of the coarse
    level is |2.00 - 2.05| x 2 / (2 - 1) = 0.1 s; x Fs 3 = 0.3 s, relative to 2.05."""
    assert G.gci_coarse(2.00, 2.05, 2.0) == pytest.approx(0.3 / 2.05, rel=1e-12)
    assert G.gci_coarse(2.00, 2.05, 2.0, order=2.0, fs=1.0) == pytest.approx(
        0.05 * 4 / 3 / 2.05, rel=1e-12)


def test_round_off_sd_and_the_quadrature_sum():
    assert G.sample_sd([1.96, 1.97, 1.95]) == pytest.approx(0.01, rel=1e-12)
    assert math.isnan(G.sample_sd([1.96])) and math.isnan(G.sample_sd([1.96, math.nan]))
    assert G.combine(0.03, 0.04, math.nan) == pytest.approx(0.05)
    assert math.isnan(G.combine(math.nan, math.nan))


@pytest.mark.parametrize("seed", range(5))
def test_the_fixed_point_matches_the_power_law_on_random_ladders(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        p = rng.uniform(0.3, 5.0)
        r21, r32 = rng.uniform(1.3, 2.5, size=2)
        e21 = r21 ** p - 1                                 # C h1^p = 1
        e32 = r21 ** p * (r32 ** p - 1)
        assert G.apparent_order(e21, e32, r21, r32) == pytest.approx(p, rel=1e-8)
