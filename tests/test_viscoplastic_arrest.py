"""Viscoplastic arrest against closed forms (shared/reference/VALIDATION.md, "Viscoplastic arrest").

One Bingham mud (Herschel–Bulkley with n = 1) throughout: rho = 1000 kg/m^3, tau_c = 10 Pa,
g = 9.81 m/s^2, so l = tau_c / (rho g) = 1.019 mm; Papanastasiou B = 1000 s unless a test says
otherwise, the viscosity cap at its default B tau_c; eq. 6 momentum, the engine's default walls
(eq. 10, "extrapolated"), implicit viscous step, staggered density, limited wall impedance,
h = 1.5 dp, c = sqrt(g cos(theta) H) / 0.1 (M = 0.1 on the initial depth H).
Density diffusion is OFF (eq. 3 alone): with eq. 9 the bed pumps density into a layer at rest
(`test_default_density_diffusion_holds_a_hydrostatic_layer`, xfail) and a mud at B tau_c =
1e4 Pa s cannot relax it, so the creep of a layer at rest grows by 9 % in 0.3 s.

The closed forms are the long-wave (shallow) statements. Where the profile is a few particles
thick the tolerances are in dp; where 2D plasticity allows a different arrested shape the
tolerance is the plastic bound (`sph_cases.slump_plastic_bound`), derived, not fitted. Finer
resolutions and more parameters: benchmarks/viscoplastic_arrest.py, docs/validation.md.
"""

import math

import numpy as np
import pytest

from mudflow_cli.engine import Engine, EngineOptions
from sph_cases import (box_against_back_wall, coussot_depth, coussot_plastic_bound,
                       coussot_plastic_bound_runout, coussot_runout, deposit_depth,
                       film_regularised_profile, hb_ideal_profile, heap_against_back_wall,
                       incline_layer, papanastasiou_creep_surface_speed, slump_plastic_bound,
                       slump_plastic_bound_runout, slump_profile, slump_runout)
from test_engine_validation import advance_to, rel_l2

RHO, G, TAU = 1000.0, 9.81, 10.0
ELL = TAU / (RHO * G)                          # 1.019 mm
THETA = math.atan(0.21)                        # the Laigle–Coussot flume's slope
S = RHO * G * math.sin(THETA)                  # driving stress gradient along the bed [Pa/m]
H_STOP = TAU / S                               # 4.96 mm
MACH = 0.1


def options(dp, c, theta, K, B, **kw):
    return EngineOptions(dp=dp, h=1.5 * dp, rho0=RHO, sound_speed=c,
                         gravity=(G * math.sin(theta), -G * math.cos(theta)), consistency=K,
                         flow_index=1.0, yield_stress=TAU, regularization=B,
                         viscosity_cap=B * TAU, momentum="morris", wall_velocity="extrapolated",
                         rusanov_coefficient=0.0, **kw)


# -- uniform layer on the incline (periodic in x) ---------------------------------------------

K_FILM = 1.0                                   # Pa s; sets the film's time scale, not its shape


def layer(n_layers, dp, B, t_end, **kw):
    """A layer of n_layers rows released from rest on the 21 % incline, run to t_end."""
    c = math.sqrt(G * math.cos(THETA) * n_layers * dp) / MACH
    parts, h = incline_layer(n_layers, 12, dp, 4, RHO, c, G * math.cos(THETA))
    engine = Engine(parts, options(dp, c, THETA, K_FILM, B, periodic_x=(0.0, 12 * dp), **kw))
    advance_to(engine, t_end)
    y, u = engine.input_order(engine.y), engine.input_order(engine.u)
    exact = film_regularised_profile(y, h, RHO, G * math.sin(THETA), K_FILM, 1.0, TAU, B,
                                     B * TAU)
    top = parts.y[:parts.n_fluid] > h - dp                   # the surface row
    displacement = np.hypot(engine.input_order(engine.x) - parts.x[:parts.n_fluid],
                            y - parts.y[:parts.n_fluid]).max()
    surface = film_regularised_profile(np.array([h]), h, RHO, G * math.sin(THETA), K_FILM, 1.0,
                                       TAU, B, B * TAU)[0]
    return dict(h=h, y=y, u=u, exact=exact, surface=surface, top=top, displacement=displacement,
                engine=engine)


CREEP_B = (10.0, 100.0, 1000.0)


@pytest.fixture(scope="module")
def creep():
    """h = h_stop / 2 in 10 rows (dp = 0.248 mm), 0.05 s (~30 acoustic crossings) per B."""
    return {B: layer(10, 0.5 * H_STOP / 10, B, 0.05) for B in CREEP_B}


@pytest.mark.parametrize("B", CREEP_B)
def test_layer_thinner_than_h_stop_creeps_at_the_regularisation_rate(creep, B):
    """h = h_stop / 2: no yield, only the Papanastasiou creep. Exact: the film of the implemented
    model (capped, regularised, K term included), which for large B is
    u_s = (h_stop / B) [r + (1 - r) ln(1 - r)] = 0.153 h_stop / B at r = 1/2 (the Newtonian film
    of viscosity B tau_c, rho g sin h^2 / (2 B tau_c) = 0.125 h_stop / B, is its r -> 0 limit).
    Measured: surface speed +1.9 % of exact at all three B, L2 2.0 % -- the eq. 10 wall offset of
    a Newtonian film (docs/validation.md). Tolerance 5 %: 10 rows, a Newtonian-like profile."""
    run = creep[B]
    u, exact, top = run["u"], run["exact"], run["top"]
    assert run["engine"].status == "ok"
    assert np.mean(u[top]) == pytest.approx(np.mean(exact[top]), rel=0.05)
    assert rel_l2(u, exact) <= 0.05
    # the closed form (B -> infinity, K term dropped) against the exact regularised film: 0.4 %
    asymptote = papanastasiou_creep_surface_speed(run["h"], H_STOP, B)
    assert run["surface"] == pytest.approx(asymptote, rel=0.01 if B > 10 else 0.03)
    # "stays put": over the run the layer moves by a negligible fraction of a particle spacing
    dp = run["h"] / 10
    assert run["displacement"] < (0.05 if B <= 10 else 0.005) * dp


def test_creep_shrinks_as_one_over_b(creep):
    """u_s(B) / u_s(10 B) = 10 within 1 % (SPH and exact alike; the K term K / (B tau_c) = 1e-2
    at B = 10 is the only departure from 1/B)."""
    speed = {B: np.mean(creep[B]["u"][creep[B]["top"]]) for B in CREEP_B}
    exact = {B: np.mean(creep[B]["exact"][creep[B]["top"]]) for B in CREEP_B}
    for lo, hi in ((10.0, 100.0), (100.0, 1000.0)):
        assert speed[lo] / speed[hi] == pytest.approx(exact[lo] / exact[hi], rel=0.01)
        assert speed[lo] / speed[hi] == pytest.approx(hi / lo, rel=0.02)


def test_layer_thicker_than_h_stop_flows_with_the_film_profile():
    """h = 2 h_stop in 20 rows (dp = 0.496 mm), released from rest, B = 1000 s, 0.15 s (the plug
    relaxes in ~0.025 s). Exact: the regularised film (yield surface at h_stop, plug speed
    rho g sin (h - h_stop)^2 / (2 K) = 24.8 mm/s). Tolerance: the exact films whose yield surface
    sits dp/2 above or below h_stop -- the SPH shear rate is a kernel average over 2h = 3 dp and
    cannot place the yield surface closer (computed here: plug speed -10 %/+10 %, L2 ~7 %).
    Measured: plug +3.3 %, L2 2.9 %."""
    n, dp = 20, 2 * H_STOP / 20
    run = layer(n, dp, 1000.0, 0.15)
    u, y, exact, top, h = run["u"], run["y"], run["exact"], run["top"], run["h"]
    assert run["engine"].status == "ok"

    def shifted(delta):
        return film_regularised_profile(y, h, RHO, G * math.sin(THETA), K_FILM, 1.0,
                                        S * (H_STOP + delta), 1000.0, 1000.0 * TAU)
    low, high = shifted(+0.5 * dp), shifted(-0.5 * dp)          # slower / faster plug
    assert np.mean(low[top]) < np.mean(u[top]) < np.mean(high[top])
    assert rel_l2(u, exact) <= max(rel_l2(low, exact), rel_l2(high, exact))
    # the plug (above h_stop + dp) moves as a block
    plug = y > H_STOP + 2 * dp
    assert np.ptp(u[plug]) < 0.01 * np.mean(u[top])


@pytest.mark.parametrize("rows, flows", [(9, False), (14, True)])
def test_arrest_threshold_lies_within_four_particle_spacings_above_h_stop(rows, flows):
    """dp = h_stop / 10, layers released from rest: h = h_stop - dp (9 rows) creeps at the exact
    regularised rate, (h_stop/B) [r + (1 - r) ln(1 - r)] = 0.67 h_stop / B at r = 0.9;
    h = h_stop + 4 dp (14 rows) flows with the film profile.
    The SPH threshold is not at h_stop exactly: a layer whose sheared part is thinner than
    about 2 dp does not flow (h_stop + 1 dp stays at creep level, 4 % of the exact film speed,
    at 10, 20 and 40 rows per depth: docs/validation.md) -- a shear layer thinner than the
    kernel support is not resolved. Tolerances: creep 10 %, flowing film 15 % (sheared part
    4 dp: the yield surface +-dp/2 of the previous test is +-25 % of the plug speed here)."""
    dp = H_STOP / 10
    run = layer(rows, dp, 1000.0, 0.1)
    u, exact, top = run["u"], run["exact"], run["top"]
    assert run["engine"].status == "ok"
    if flows:
        assert np.mean(u[top]) == pytest.approx(np.mean(exact[top]), rel=0.15)
    else:
        assert np.mean(u[top]) == pytest.approx(np.mean(exact[top]), rel=0.10)
        assert run["surface"] * 1000.0 / H_STOP == pytest.approx(0.9 + 0.1 * math.log(0.1),
                                                                 rel=0.02)


# -- deposits against a back wall --------------------------------------------------------------

def arrested(engine, t_end):
    """Run to t_end [s]; max fluid speed at the end [m/s]."""
    advance_to(engine, t_end)
    return float(np.max(np.hypot(engine.u[:engine.nf], engine.v[:engine.nf])))


def surface(engine, x_end, dp):
    """(xs, depth, tip): the free-surface depth every dp/4 from the back wall (mirrored in it,
    a symmetry plane) and the tip, the furthest xs with a non-zero reading."""
    xs = np.arange(0.0, x_end, 0.25 * dp)
    depth = deposit_depth(engine, xs, mirror_x=0.0)
    return xs, depth, float(xs[depth > 0].max())


def heap(depth_of_x, x_tip, dp, theta, K, B=1000.0):
    h_max = float(depth_of_x(np.array([0.0]))[0])
    c = math.sqrt(G * math.cos(theta) * h_max) / MACH
    bed = x_tip + 40 * dp
    parts, tops = heap_against_back_wall(depth_of_x, x_tip, dp, 3, RHO, c,
                                         G * math.cos(theta), bed)
    return Engine(parts, options(dp, c, theta, K, B, leak_box=(-0.5 * dp, bed, -0.5 * dp))), \
        parts, h_max


@pytest.mark.parametrize("steepness, stays", [(1.0, True), (2.0, False)])
def test_square_root_heap_stays_and_a_steeper_one_flows(steepness, stays):
    """Horizontal bed, dp = 2 l: the heap h = sqrt(steepness 2 l d) (d behind the tip, tip 70 l
    from the back wall, 7 dp deep at the wall) placed at rest. steepness = 1, the arrested
    profile (basal stress tau_c): it stays, creeping at the closed-form rate of a layer at its
    yield stress, u_s = int_0^h -ln(s / h) / B ds = h / B (K term dropped): measured max speed
    1.0-1.1 h_w / B, displacement 0.002 dp in 0.3 s. steepness = 2 (basal stress 2 tau_c, beyond
    the plastic bound for d > 17 l): it flows, > 1 dp in 0.3 s (measured 1.6 dp).
    (A heap at 1.3 tau_c stays at dp = 2 l and l alike: within the plastic bound, which allows
    2 l more depth than the long-wave profile -- see `slump_plastic_bound`.)"""
    dp = 2 * ELL
    x_tip = 70 * ELL
    engine, parts, h_w = heap(lambda x: math.sqrt(steepness) * slump_profile(x_tip - x, TAU,
                                                                           RHO, G),
                              x_tip, dp, 0.0, 0.3)
    vmax = arrested(engine, 0.3)
    nf = parts.n_fluid
    moved = np.hypot(engine.input_order(engine.x) - parts.x[:nf],
                     engine.input_order(engine.y) - parts.y[:nf]).max()
    assert engine.status == "ok"
    if stays:
        assert moved < 0.02 * dp
        assert 0.5 * h_w / 1000.0 < vmax < 2.0 * h_w / 1000.0
    else:
        assert moved > 1.0 * dp


K_DEPOSIT = 0.3      # Pa s: the release arrests within 0.6 s; see the docstrings below


def test_slump_comes_to_rest_with_the_square_root_profile():
    """A 34 l x 28 l box (area A = 952 l^2) released against the back wall on a horizontal bed,
    dp = 2 l, K = 0.3 Pa s, run 0.6 s (at rest from ~0.45 s). Closed form (long-wave):
    h = sqrt(2 l d), runout x_f = (3 A / (2 sqrt(2 l)))^(2/3) = 100.6 l, h = 14.2 l at the wall.
    2D plasticity also admits deposits up to 2 l deeper (`slump_plastic_bound`, runout down to
    86.3 l, -14.3 %): which one a release ends in depends on how it stops, so the test holds the
    deposit to the band [long-wave profile - dp, plastic bound + dp] and the runout to
    [bound runout - dp, x_f + dp] (an inertial overshoot -- K = 0.1 Pa s runs out 9 % too far --
    fails the upper limit). Measured: runout -4.6 % of x_f, profile vs sqrt(2 l d) from the
    simulated tip: max 1.5 dp, rms 0.7 dp (docs/validation.md, finer in the benchmark)."""
    dp = 2 * ELL
    wc, hc = 17, 14
    c = math.sqrt(G * hc * dp) / MACH
    bed = 150 * ELL
    parts, W, H = box_against_back_wall(wc, hc, dp, 3, RHO, c, G, bed)
    engine = Engine(parts, options(dp, c, 0.0, K_DEPOSIT, 1000.0,
                                   leak_box=(-0.5 * dp, bed, -0.5 * dp)))
    vmax = arrested(engine, 0.6)
    assert engine.status == "ok"
    area = W * H
    x_f, x_bound = slump_runout(area, TAU, RHO, G), slump_plastic_bound_runout(area, TAU, RHO, G)
    assert vmax < 1e-3 * math.sqrt(G * H)                     # at rest (creep ~ h / B)
    xs, depth, tip = surface(engine, 1.5 * x_f, dp)
    assert x_bound - dp <= tip <= x_f + dp
    d = tip - xs
    sel = (d >= 2 * dp) & (xs <= tip)
    assert np.all(depth[sel] >= slump_profile(d[sel], TAU, RHO, G) - dp)
    assert np.all(depth[sel] <= slump_plastic_bound(d[sel], TAU, RHO, G) + dp)


def test_coussot_deposit_stays_on_the_slope():
    """21 % slope, dp = l / 2: Coussot's arrested front (D = -H - ln(1 - H)) over 30 l behind the
    tip (H = 0.9 at the wall, 8.5 dp deep) placed at rest. It stays: displacement < 0.02 dp in
    0.15 s, creep of the order of the yield-stress rate h / B (measured 1.0 h / B)."""
    dp = 0.5 * ELL
    x_tip = 30 * ELL
    engine, parts, h_w = heap(lambda x: coussot_depth(np.maximum(x_tip - x, 0.0), TAU, RHO, G,
                                                      THETA),
                              x_tip, dp, THETA, 0.3)
    vmax = arrested(engine, 0.15)
    nf = parts.n_fluid
    moved = np.hypot(engine.input_order(engine.x) - parts.x[:nf],
                     engine.input_order(engine.y) - parts.y[:nf]).max()
    assert engine.status == "ok"
    assert moved < 0.02 * dp
    assert vmax < 2.0 * h_w / 1000.0


def test_deposit_front_on_a_slope_follows_coussot():
    """A 12 l x 15 l box (A = 180 l^2) released against the back wall on the 21 % slope, dp = l
    (h_stop = 4.9 dp), K = 0.3 Pa s, B = 1000 s, run to rest. Coussot, Proust & Ancey (1996):
    D = -H - ln(1 - H), H = rho g h sin / tau_c, D = rho g d sin^2 / (tau_c cos); for a deposit
    that follows it back to the wall the volume puts the tip 48 l from the wall
    (`coussot_runout`). Compared near the tip (d <= tau_c cos / (rho g sin^2) = 23.6 l, D <= 1)
    against the band [Coussot - dp, plastic bound + dp] (`coussot_plastic_bound`: along-bed
    normal stress 2 tau_c below the bed-normal one; 4 l / cos deep at the tip itself).
    Measured: see docs/validation.md."""
    dp = ELL
    wc, hc = 12, 15
    c = math.sqrt(G * math.cos(THETA) * hc * dp) / MACH
    bed = 150 * ELL
    parts, W, H = box_against_back_wall(wc, hc, dp, 3, RHO, c, G * math.cos(THETA), bed)
    engine = Engine(parts, options(dp, c, THETA, K_DEPOSIT, 1000.0,
                                   leak_box=(-0.5 * dp, bed, -0.5 * dp)))
    vmax = arrested(engine, 1.5)
    assert engine.status == "ok"
    area = W * H
    x_f = coussot_runout(area, TAU, RHO, G, THETA)
    x_bound = coussot_plastic_bound_runout(area, TAU, RHO, G, THETA)
    assert vmax < 1e-3 * math.sqrt(G * H)
    xs, depth, tip = surface(engine, 2.0 * x_f, dp)
    assert x_bound - dp <= tip <= x_f + dp
    d = tip - xs
    d_s = TAU * math.cos(THETA) / (RHO * G * math.sin(THETA) ** 2)
    sel = (d >= 2 * dp) & (d <= d_s)
    assert np.all(depth[sel] >= coussot_depth(d[sel], TAU, RHO, G, THETA) - dp)
    assert np.all(depth[sel] <= coussot_plastic_bound(d[sel], TAU, RHO, G, THETA) + 2 * dp)


# -- engine defects found by these cases (xfail until fixed; strict: a fix makes them fail) ------

@pytest.mark.xfail(strict=True, reason="engine: the Adami wall density (rho_f-weighted "
                   "hydrostatic term, boundary.py) differs from the rho0 g . r / c^2 that eq. 9's "
                   "hydrostatic correction discounts (rates.py, fluid-wall pairs): the bed is a "
                   "density source; see docs/validation.md")
def test_default_density_diffusion_holds_a_hydrostatic_layer():
    """A layer exactly hydrostatic (rho = rho0 + rho0 g cos (h - y) / c^2) on the bed, with eq. 9
    and its hydrostatic correction (the defaults): the density rate should vanish to round-off,
    as it does inside the layer and at its free surface. Measured: +3.5e-2 rho0 per second in
    the bottom row (+2.3e-3 in the next), 1e-15 elsewhere; over 0.3 s the layer's pressure rises
    13 % (bed) to 230 % (surface row) above hydrostatic and at B = 1000 s its creep is 9 % fast
    and growing (x1.34 at 0.6 s)."""
    dp = 0.5 * H_STOP / 10
    c = math.sqrt(G * math.cos(THETA) * 10 * dp) / MACH
    parts, h = incline_layer(10, 12, dp, 4, RHO, c, G * math.cos(THETA))
    engine = Engine(parts, dataclass_replace(options(dp, c, THETA, K_FILM, 1000.0,
                                                     periodic_x=(0.0, 12 * dp)),
                                             rusanov_coefficient=1.0))
    scale = RHO * c / (1.5 * dp)                    # rho0 c / h, the flux scale of eq. 9
    assert np.max(np.abs(engine.drho[:engine.nf])) < 1e-10 * scale


@pytest.mark.xfail(strict=True, reason="engine: with wall_velocity = 'adami' the implicit viscous "
                   "operator is not symmetric in the mass inner product (the wall velocity is a "
                   "kernel average of other fluid particles), but eq. 6 is solved by conjugate "
                   "gradients (implicit_viscosity.py): the solve stagnates")
def test_adami_walls_implicit_solve_converges_in_a_slump():
    """The slump box above with K = 0.1 Pa s and Adami walls: at t = 0.308 s (step 2815) the
    solve stops at a relative residual 1.2e-6 after 200 iterations (5.7e-6 after 2000) against
    the tolerance 1e-6. <q, M A p> and <p, M A q> differ by 15 % for random p, q in this box
    (0 for the other wall rules). With the default walls the same run completes."""
    dp = 2 * ELL
    c = math.sqrt(G * 14 * dp) / MACH
    bed = 150 * ELL
    parts, W, H = box_against_back_wall(17, 14, dp, 3, RHO, c, G, bed)
    engine = Engine(parts, dataclass_replace(options(dp, c, 0.0, 0.1, 1000.0,
                                                     leak_box=(-0.5 * dp, bed, -0.5 * dp)),
                                             wall_velocity="adami"))
    advance_to(engine, 0.35)


def dataclass_replace(obj, **kw):
    import dataclasses
    return dataclasses.replace(obj, **kw)
