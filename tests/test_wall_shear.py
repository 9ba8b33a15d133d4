"""The wall shear-stress closure (numerics.wall_shear, boundary.wall_closure_viscosity, rates.py;
docs/equations.md eqs. WS1-WS4): the wall's viscous force on the fluid is the fluid's own
stress eta(gdot_w) gdot_w at the wall shear rate, through the pair weights of the linear
extrapolation; tangential only; exact for Couette flow."""

import dataclasses
import math

import numpy as np
import pytest

from mudflow_cli.config.case import validate_case
from mudflow_cli.engine import Engine
from mudflow_cli.engine.boundary import (WALL_SHEAR_LAYER, WALL_SHEAR_LINEAR,
                                         WALL_SHEAR_QUADRATIC, layer_wall_stress,
                                         wall_closure_viscosity)
from mudflow_cli.engine.rheology import hb_viscosity
from mudflow_cli.errors import UserError
from sph_cases import channel, incline_layer, newtonian_options, tiny_flume_toml

HB = dict(K=3.5, n_index=1.0 / 3.0, tau_c=19.0, B=10.0, eta_cap=190.0)


def test_closure_viscosity_is_eq2_at_the_estimated_wall_shear_rate():
    """eta_w = r eta(r u/d), r = 1 (linear) or 2 - dudn d / u clipped to [0, 2] (quadratic):
    the stress eta_w u/d it gives the pairs is tau(gdot_w) of eq. 2."""
    u, d = 0.012, 4e-4                                   # u/d = 30 1/s
    args = tuple(HB.values())
    lin = wall_closure_viscosity(WALL_SHEAR_LINEAR, u, d, 123.0, 0.0, *args)
    assert lin == hb_viscosity(30.0, *args)
    for dudn, r in ((30.0, 1.0), (10.0, 5.0 / 3.0), (0.0, 2.0), (-50.0, 2.0), (70.0, 0.0)):
        quad = wall_closure_viscosity(WALL_SHEAR_QUADRATIC, u, d, dudn, 0.0, *args)
        assert quad * u / d == pytest.approx(r * 30.0 * hb_viscosity(r * 30.0, *args),
                                              rel=1e-14, abs=0.0)
    # a particle at rest over the wall: eta(0), the cap for n < 1
    assert wall_closure_viscosity(WALL_SHEAR_QUADRATIC, 0.0, d, 5.0, 0.0, *args) == 190.0


@pytest.mark.parametrize("n", [1.0 / 3.0, 0.5, 1.0, 1.6])
def test_layer_closure_is_exact_for_a_uniform_herschel_bulkley_layer(n):
    """WS2c: from the speed at d of a uniform layer on an incline, yielded over delta,
    u(z) = n/(n+1) (G/K)^(1/n) (delta^((n+1)/n) - (delta - z)^((n+1)/n)) (the issue's U_p at
    z = delta), it returns the layer's wall stress tau_c + G delta, whether d lies inside the
    yielded layer or in the plug above it."""
    K, tau_c, G = 3.5, 19.0, 1410.0 * 9.81 * 0.206
    e = (n + 1.0) / n
    for delta in (0.8e-3, 2e-3, 6e-3):
        for d in (0.2e-3, 0.5e-3, 1.4e-3, 3e-3):
            u = n / (n + 1.0) * (G / K) ** (1.0 / n) * (delta ** e - max(delta - d, 0.0) ** e)
            assert layer_wall_stress(u, d, G, K, n, tau_c) == pytest.approx(
                tau_c + G * delta, rel=1e-12, abs=0.0)


def test_layer_closure_is_poiseuille_for_a_newtonian_fluid_and_linear_without_drive():
    """n = 1, tau_c = 0: tau_w = K u/d + G d/2, the parabola's wall stress (WS2b's); G = 0 (a
    level bed): the linear closure's tau_c + K (u/d)^n; with the cap: eta_w u/d = tau_w, and a
    layer at rest gets the cap."""
    assert layer_wall_stress(0.01, 1e-3, 5000.0, 2.0, 1.0, 0.0) == pytest.approx(22.5, rel=1e-13)
    assert layer_wall_stress(0.01, 1e-3, -5000.0, 2.0, 1.0, 0.0) == pytest.approx(17.5, rel=1e-13)
    assert layer_wall_stress(0.012, 4e-4, 0.0, 3.5, 1.0 / 3.0, 19.0) == pytest.approx(
        19.0 + 3.5 * 30.0 ** (1.0 / 3.0), rel=1e-14)
    args = tuple(HB.values())
    G = 1410.0 * 9.81 * 0.206
    eta = wall_closure_viscosity(WALL_SHEAR_LAYER, 0.012, 4e-4, 0.0, G, *args)
    assert eta * 30.0 == pytest.approx(layer_wall_stress(0.012, 4e-4, G, 3.5, 1.0 / 3.0, 19.0),
                                       rel=1e-14)
    assert wall_closure_viscosity(WALL_SHEAR_LAYER, 1e-7, 4e-4, 0.0, G, *args) == 190.0
    assert wall_closure_viscosity(WALL_SHEAR_LAYER, 0.0, 4e-4, 0.0, G, *args) == 190.0


def _couette(wall_shear, shift=0.0, **kw):
    """A Newtonian channel whose near-wall layers shear uniformly, u = G min(y, L - y); the
    fluid lattice moved by `shift` dp towards the top wall (the walls stay)."""
    n, dp, rho0, nu, F = 20, 5e-5, 1000.0, 1e-6, 2e-4
    parts, L = channel(n, 12, dp, 4, rho0)
    nf = parts.n_fluid
    parts.y[:nf] += shift * dp
    y = parts.y[:nf].copy()
    parts.u[:nf] = 0.1 * np.minimum(y, L - y)
    opts = newtonian_options(dp, 1.5, rho0, nu, 1e-3, F, 0.0, momentum="morris",
                             periodic_x=(0.0, 12 * dp), viscous_scheme="explicit",
                             wall_shear=wall_shear, **kw)
    e = Engine(parts, opts)
    near_wall = np.minimum(y, L - y) < 3 * dp
    return e.input_order(e.ax)[near_wall], F, nu * 0.1 / dp


@pytest.mark.parametrize("wall_velocity", ["extrapolated", "zero", "adami"])
def test_linear_closure_keeps_couette_flow_exact_whatever_the_wall_velocity(wall_velocity):
    """Couette flow u = G y next to the bed feels no net viscous force in any layer with the
    closure: its stress eta G goes through the pair weights of the linear extrapolation, which
    are exactly the fluid pairs' missing half. The wall velocity rule of eq. 10 (here: pass 1's
    shear rate only) does not enter the linear closure. With the wall particles' own pairs the
    printed rule brakes the first layer (test_engine_validation)."""
    ax, F, scale = _couette("linear", wall_velocity=wall_velocity)
    assert np.allclose(ax, F, rtol=0, atol=1e-9 * scale)


def test_wall_moment_keeps_couette_flow_exact_at_any_distance_from_the_wall():
    """Eq. WS5: with the bed row off its lattice place (the fluid lattice moved by 3 % of dp, so
    nearer one wall and farther from the other) WS4's pairs no longer mirror the fluid pairs
    and Couette flow feels a net force in the layers next to the walls; scaled by
    phi_i = sum_f V F (zeta_f - zeta_i) / sum_j V F (1 + d_w/d_f) zeta_i, the layers are
    force-free again (measured 7e-8 of the stress scale, the guard eps of r^2 / (r^2 + eps),
    against 0.033), as on the lattice, where phi_i = 1 and WS5 changes nothing. Without eq. PV4,
    whose factor 2 / (S_i + S_j) varies across the moved rows and WS5 does not count (with it:
    0.0048 against 0.030)."""
    plain = dict(wall_shear="linear", viscous_normalisation=False)
    for shift in (0.03, -0.03):
        ax, F, scale = _couette(shift=shift, wall_moment=True, **plain)
        assert np.allclose(ax, F, rtol=0, atol=1e-6 * scale)
        ax0, _, _ = _couette(shift=shift, **plain)
        assert np.max(np.abs(ax0 - F)) > 0.02 * scale
    on_lattice, _, scale = _couette(wall_moment=True, **plain)
    assert np.allclose(on_lattice, _couette(**plain)[0], rtol=0, atol=1e-12 * scale)


def test_quadratic_closure_is_exact_for_couette_with_the_linear_continuation():
    """The default closure uses the particle's own SPH du_t/dn (eq. WS2b): exact when pass 1's
    gradient is, i.e. with the linear continuation of the velocity through the wall (Morris et
    al. 1997, uncapped). With eq. 10's capped velocities the bed row's gradient is biased and
    the closure follows it (measured: 7 % of the layer's stress scale, rows 0-2)."""
    ax, F, scale = _couette("closure", wall_velocity="morris1997", theta_max=1e9)
    assert np.allclose(ax, F, rtol=0, atol=1e-9 * scale)
    ax, F, scale = _couette("closure")
    assert 0.01 * scale < np.max(np.abs(ax - F)) < 0.2 * scale


def _sheared_bed(wall_shear, G=30.0, **kw):
    """A Herschel-Bulkley layer (the Laigle-Coussot mud) on a bed, sheared uniformly
    u = G y, periodic, no gravity along the bed: (engine, particles, dp)."""
    dp, rho, rows = 1e-3, 1410.0, 8
    c = 10.0
    parts, H = incline_layer(rows, 12, dp, 4, rho, c, 9.81)
    nf = parts.n_fluid
    parts.u[:nf] = G * parts.y[:nf]
    from mudflow_cli.engine import EngineOptions
    opts = EngineOptions(dp=dp, h=1.5 * dp, rho0=rho, sound_speed=c, gravity=(0.0, -9.81),
                         consistency=HB["K"], flow_index=HB["n_index"], yield_stress=HB["tau_c"],
                         regularization=HB["B"], viscosity_cap=HB["eta_cap"],
                         periodic_x=(0.0, 12 * dp), viscous_scheme="explicit",
                         wall_shear=wall_shear, **kw)
    return Engine(parts, opts), parts, dp


@pytest.mark.parametrize("wall_shear", ["linear", "closure"])
def test_closure_bed_stress_is_the_rheology_at_the_wall_shear_rate(wall_shear):
    """The net along-bed force of a uniformly sheared HB layer is the wall's alone (the fluid
    pairs cancel, the top is free): per unit bed length it is -tau(G) = -(K G^n + tau_c (1 -
    e^(-B G))) times the lattice sum of the pair weights, 2 sum V |F| (d_f + d_w) = 0.9906 at
    h/dp = 1.5 (the same discrete second moment as the fluid's own pairs; eq. PV4 divides it
    out: 1 to 0.1 %). Every layer but the two touching the wall is force-free."""
    G = 30.0
    for normalise, weight, tol in ((False, 0.9906, 2e-3), (True, 1.0, 1e-3)):
        kw = dict(viscous_normalisation=normalise, wall_velocity="morris1997", theta_max=1e9)
        e, parts, dp = _sheared_bed(wall_shear, G, **kw)
        nf = parts.n_fluid
        tau = hb_viscosity(G, *HB.values()) * G
        force = np.sum(e.mass[:nf] * e.ax[:nf]) / (12 * dp)        # N per m of bed
        assert force == pytest.approx(-weight * tau, rel=tol)
        assert abs(np.sum(e.mass[:nf] * e.ay[:nf] - e.mass[:nf] * -9.81)) < 1e3 * abs(force)
        y = e.input_order(e.y)
        upper = (y > 2.0 * dp) & (y < 6.0 * dp)                     # away from wall and surface
        scale = tau / (1410.0 * dp)
        assert np.max(np.abs(e.input_order(e.ax)[upper])) < 2e-2 * scale


def test_closure_drags_the_tangential_velocity_only():
    """A layer moving straight into the bed at a uniform speed has no shear: the closure adds no
    viscous force (only pressure acts); the wall particles' pairs of eq. 10 brake the normal
    motion as well. (The wall impedance of eq. W2, a pressure on approaching particles, is off.)"""
    def viscous_y(wall_shear):
        e, parts, dp = _sheared_bed(wall_shear, G=0.0, wall_impedance="none")   # (eq. W2)
        nf = parts.n_fluid
        e.v[:nf] = -1e-3
        e._forces(e.x, e.y, e.u, e.v, e.rho)
        ay = e.ay[:nf].copy()
        e.v[:nf] = 0.0
        e._forces(e.x, e.y, e.u, e.v, e.rho)
        return ay - e.ay[:nf]                   # what the normal motion changed
    closure, particles = viscous_y("closure"), viscous_y("particles")
    assert np.max(np.abs(particles)) > 1.0      # eq. 10 walls: a normal drag of m/s^2
    assert np.max(np.abs(closure)) < 1e-6 * np.max(np.abs(particles))


def test_closure_in_the_case_file(tmp_path):
    """numerics.wall_shear is a case key; it needs Morris walls."""
    good = validate_case(_case(tmp_path, 'wall_shear = "closure"'), "case.toml")
    assert good.numerics.wall_shear == "closure"
    with pytest.raises(UserError, match="boundary = 'morris'"):
        validate_case(_case(tmp_path, 'wall_shear = "linear"\nboundary = "monaghan"'),
                      "case.toml")
    with pytest.raises(UserError, match="wall_shear"):
        validate_case(_case(tmp_path, 'wall_shear = "smooth"'), "case.toml")


def _case(tmp_path, numerics_lines):
    import tomllib
    text = tiny_flume_toml()
    text = text.replace("[numerics]\n", "[numerics]\n" + numerics_lines + "\n")
    return tomllib.loads(text)
