"""The vector pair loops (rates.py, implicit_viscosity.py) against a scalar emulation of their
lane order, bit for bit: each lane of a cluster is summed on its own over the target's list, in
list order, and the lanes are added once at the end, ((l0 + l1) + l2) + l3. The emulation is
written here with plain scalar arithmetic (no fast-math), independently of the engine's code, on
a real flowing state of the default scheme (Morris eq. 6, Rusanov eq. 9, Morris walls with the
extrapolated velocity of eq. 10, the limited wall impedance, the implicit viscous operator).
A kernel that reordered a sum, dropped a lane, or changed a term's arithmetic fails here."""

import math

import numpy as np
import pytest
from numba import njit

from mudflow_cli.config.case import load_case
from mudflow_cli.numerics_defaults import PAPER_READING
from mudflow_cli.engine import Engine, rates
from mudflow_cli.engine import implicit_viscosity as iv
from mudflow_cli.engine.rheology import hb_viscosity, shear_rate
from mudflow_cli.engine.simd import LANES
from mudflow_cli.geometry import build_particles
from mudflow_cli.simulation import engine_options
from sph_cases import tiny_flume_toml

L = LANES


@njit(error_model="numpy")
def _lane_sum(a):
    s = a[0]
    for k in range(1, L):
        s = s + a[k]
    return s


@njit(error_model="numpy")
def _theta(theta_max, nx, ny, off, dw, xi, yi):
    """eq. 10 extrapolation factor of one wall lane, as boundary.wall_theta_lanes."""
    d_f = nx * xi + ny * yi - off
    if not d_f > 0.0:
        return theta_max
    th = 1.0 + dw / d_f
    return theta_max if th > theta_max else th


@njit(error_model="numpy")
def _kernel_f(r, ih, cf):
    q = r * ih
    t = 1.0 - 0.5 * q
    t = t if t > 0.0 else 0.0
    t2 = t * t
    return cf * (1.0 + 2.5 * q) * (t2 * t2 * t)


@njit(error_model="numpy")
def _harmonic(a, b):
    s = a + b
    return a * b / s if s > 0.0 else 0.0


@njit(error_model="numpy")
def pass1_emulated(n_fluid, targets, ff_start, ff_cl, fw_start, fw_cl, fx, fy, fu, fv, frho, fm,
                   fvol, wx, wy, wm, wnx, wny, woff, wdw, wvol, wrho, x, y, u, v, rho, h, c, rus,
                   hydro_x, hydro_y, theta_max, K, n_index, tau_c, B, cap, drho, eta, support):
    ih = 1.0 / h
    cf = 9.0 / (4.0 * math.pi) / (h * h * h * h) * (-14.0 / 3.0)
    h2x4 = 4.0 * h * h
    acc = np.zeros((8, L))
    for t in range(n_fluid):
        i = targets[t]
        acc[:] = 0.0
        for side in range(2):
            start, cl = (ff_start, ff_cl) if side == 0 else (fw_start, fw_cl)
            px, py = (fx, fy) if side == 0 else (wx, wy)
            for k in range(start[t], start[t + 1]):
                s0 = cl[k] * L
                inside = False
                for ln in range(L):
                    dx = x[i] - px[s0 + ln]
                    dy = y[i] - py[s0 + ln]
                    inside = inside or dx * dx + dy * dy < h2x4
                if not inside:
                    continue
                for ln in range(L):
                    j = s0 + ln
                    dx = x[i] - px[j]
                    dy = y[i] - py[j]
                    r2 = dx * dx + dy * dy
                    r = math.sqrt(r2)
                    f = _kernel_f(r, ih, cf)
                    if side == 0:
                        mj, vj, rhoj = fm[j], fvol[j], frho[j]
                        cont = mj * f * ((u[i] - fu[j]) * dx + (v[i] - fv[j]) * dy)
                        dux = fu[j] - u[i]
                        duy = fv[j] - v[i]
                    else:
                        mj, vj, rhoj = wm[j], wvol[j], wrho[j]
                        cont = mj * f * (u[i] * dx + v[i] * dy)
                        th = _theta(theta_max, wnx[j], wny[j], woff[j], wdw[j], x[i], y[i])
                        dux = -(th * u[i]) - u[i]
                        duy = -(th * v[i]) - v[i]
                    acc[0, ln] = acc[0, ln] + cont
                    acc[0, ln] = acc[0, ln] + rus * (vj * c * (rho[i] - rhoj
                                                               - (hydro_x * dx + hydro_y * dy))
                                                     * f * r)
                    vf = vj * f
                    acc[1, ln] = acc[1, ln] + vf * dux * dx
                    acc[2, ln] = acc[2, ln] + vf * dux * dy
                    acc[3, ln] = acc[3, ln] + vf * duy * dx
                    acc[4, ln] = acc[4, ln] + vf * duy * dy
                    acc[5, ln] = acc[5, ln] - vf * dx * dx
                    acc[6, ln] = acc[6, ln] - vf * dx * dy
                    acc[7, ln] = acc[7, ln] - vf * dy * dy
        drho[i] = _lane_sum(acc[0])
        gxx, gxy, gyx, gyy = (_lane_sum(acc[1]), _lane_sum(acc[2]), _lane_sum(acc[3]),
                              _lane_sum(acc[4]))
        cxx, cxy, cyy = _lane_sum(acc[5]), _lane_sum(acc[6]), _lane_sum(acc[7])
        support[i] = 0.5 * (cxx + cyy)
        det = cxx * cyy - cxy * cxy
        if det > 0.05:
            ixx = cyy / det
            ixy = -cxy / det
            iyy = cxx / det
            gxx, gxy = gxx * ixx + gxy * ixy, gxx * ixy + gxy * iyy
            gyx, gyy = gyx * ixx + gyy * ixy, gyx * ixy + gyy * iyy
        eta[i] = hb_viscosity(shear_rate(gxx, gxy, gyx, gyy), K, n_index, tau_c, B, cap)


@njit(error_model="numpy")
def pass2_emulated(n_fluid, targets, ff_start, ff_end, ff_cl, ff_f, fw_start, fw_end, fw_cl,
                   fw_f, fx, fy, fu, fv, fm, firho, fprho2, feta, wx, wy, wm, wnx, wny, woff,
                   wdw, wirho, wprho2, wrho, x, y, u, v, irho, prho2, eta, support, h, c, rho0,
                   gx, gy, theta_max, viscous, ax, ay, ff_coef, pxx, pyy, qxx, qyy):
    """Pass 2 of eq. 6 with Morris walls (eq. 10 extrapolated, limited impedance; a wall's
    pressure pair with the mass m_w rho_w / rho0 of eq. W4), explicit (`viscous`) or writing the
    implicit operator."""
    irho0 = 1.0 / rho0
    eps = 1e-6 * h * h
    acc = np.zeros((5, L))
    for t in range(n_fluid):
        i = targets[t]
        acc[:] = 0.0
        surface = support[i] < 0.8
        zi = c / irho[i]
        for k in range(ff_start[t], ff_end[t]):
            for ln in range(L):
                j = ff_cl[k] * L + ln
                f = ff_f[k * L + ln]
                dx = x[i] - fx[j]
                dy = y[i] - fy[j]
                r2 = dx * dx + dy * dy
                s = -(fm[j] * (prho2[i] + fprho2[j]) * f)
                acc[0, ln] = acc[0, ln] + s * dx
                acc[1, ln] = acc[1, ln] + s * dy
                s = fm[j] * 4.0 * _harmonic(eta[i], feta[j]) * f * irho[i] * firho[j] * r2 \
                    / (r2 + eps)
                if viscous:
                    acc[0, ln] = acc[0, ln] + s * (u[i] - fu[j])
                    acc[1, ln] = acc[1, ln] + s * (v[i] - fv[j])
                else:
                    ff_coef[k * L + ln] = s
                    acc[2, ln] = acc[2, ln] - s
        for k in range(fw_start[t], fw_end[t]):
            for ln in range(L):
                j = fw_cl[k] * L + ln
                f = fw_f[k * L + ln]
                dx = x[i] - wx[j]
                dy = y[i] - wy[j]
                r2 = dx * dx + dy * dy
                irj = wirho[j]
                prw = wprho2[j]
                prj = prw
                vn = u[i] * wnx[j] + v[i] * wny[j]
                if vn < 0.0:
                    b3 = -3.0 * vn
                    prj = prj + (c if c < b3 else b3) * zi / c * (-vn) * irj * irj
                pri = prho2[i]
                if surface and prw > pri:
                    pri = prw
                s = -(wm[j] * wrho[j] * irho0 * (pri + prj) * f)
                acc[0, ln] = acc[0, ln] + s * dx
                acc[1, ln] = acc[1, ln] + s * dy
                th = _theta(theta_max, wnx[j], wny[j], woff[j], wdw[j], x[i], y[i])
                s = wm[j] * 4.0 * _harmonic(eta[i], eta[i]) * f * irho[i] * irj * r2 / (r2 + eps)
                if viscous:
                    acc[0, ln] = acc[0, ln] + s * (u[i] - -(th * u[i]))
                    acc[1, ln] = acc[1, ln] + s * (v[i] - -(th * v[i]))
                else:
                    q = (1.0 + th) * s
                    acc[2, ln] = acc[2, ln] - q
                    acc[3, ln] = acc[3, ln] + q
        ax[i] = gx + _lane_sum(acc[0])
        ay[i] = gy + _lane_sum(acc[1])
        if not viscous:
            pxx[i] = _lane_sum(acc[2])
            pyy[i] = pxx[i]
            qxx[i] = _lane_sum(acc[3])
            qyy[i] = qxx[i]


@njit(error_model="numpy")
def operator_emulated(n_fluid, targets, ff_start, ff_end, ff_cl, ff_coef, fsrc, wx, wy, qxx, qxy,
                      qyy, ox, oy):
    acc = np.zeros((2, L))
    for t in range(n_fluid):
        i = targets[t]
        acc[:] = 0.0
        for k in range(ff_start[t], ff_end[t]):
            for ln in range(L):
                j = fsrc[ff_cl[k] * L + ln]
                wjx = wx[j] if j >= 0 else 0.0
                wjy = wy[j] if j >= 0 else 0.0
                s = ff_coef[k * L + ln]
                acc[0, ln] = acc[0, ln] + s * (wx[i] - wjx)
                acc[1, ln] = acc[1, ln] + s * (wy[i] - wjy)
        ox[i] = _lane_sum(acc[0]) + (qxx[i] * wx[i] + qxy[i] * wy[i])
        oy[i] = _lane_sum(acc[1]) + (qxy[i] * wx[i] + qyy[i] * wy[i])


@pytest.fixture(scope="module", params=["explicit", "implicit"])
def flowing(request, tmp_path_factory):
    """A tiny Laigle–Coussot flume (the default scheme but for `viscous_scheme`, and the paper's
    reading of the wall shear, pair viscosity and normalisation, which the emulations below
    implement; the options' lane code is held to closed forms in tests/test_wall_shear.py and
    tests/test_pair_viscosity.py) 0.1 s after the gate opened, with its last force evaluation's
    slots and lists."""
    path = tmp_path_factory.mktemp("lanes") / "tiny.toml"
    path.write_text(tiny_flume_toml(dp=0.01, end_time=0.3))
    case = load_case(path, {"numerics.viscous_scheme": request.param,
                            **{f"numerics.{k}": v for k, v in PAPER_READING.items()}})
    parts, flume = build_particles(case)
    e = Engine(parts, engine_options(case, flume))
    while e.time < 0.1:
        assert e.step(e.next_dt().dt)
    assert e.o.wall_velocity == "extrapolated" and e.o.wall_impedance == "limited"
    assert e.o.momentum == "morris" and e.o.rusanov_coefficient > 0.0
    return e


def test_pass1_is_its_lane_order_emulation_bit_for_bit(flowing):
    e = flowing
    x, y, u, v, rho = e.xs, e.ys, e.us, e.vs, e.rho          # the last force evaluation's state
    e._to_slots(x=x, y=y, u=u, v=v, rho=rho)
    e._wall_and_particle_terms(x, y, u, v, rho)
    n = e.n
    # drho eta txx txy tyy support, and eta_wall d_wall phi_wall lxx lxy lyx lyy gdot grx gry
    # (not the default's)
    got = [np.zeros(n) for _ in range(16)]
    near = [np.zeros_like(a) for a in e.near]
    rates.density_strain_pass(e.lists, e.box, e.model, e.slots, e.wall_slots, x, y, u, v, rho,
                              *near, *got)
    for end, cl, f, start, (end0, cl0, f0) in ((near[0], near[1], near[2], e.ff_start,
                                                 e.near[:3]),
                                                (near[3], near[4], near[5], e.fw_start,
                                                 e.near[3:6])):
        assert np.array_equal(end, end0)                     # the step's packing, again
        for t in range(e.n_fluid_targets):
            k0, k1 = start[t], end[t]
            assert np.array_equal(cl[k0:k1], cl0[k0:k1])
            assert np.array_equal(f[k0 * L:k1 * L], f0[k0 * L:k1 * L])
    want = [np.zeros(n) for _ in range(3)]
    fs, ws, m = e.slots, e.wall_slots, e.model
    pass1_emulated(e.n_fluid_targets, e.targets, e.ff_start, e.ff_cl, e.fw_start, e.fw_cl, fs.x,
                   fs.y, fs.u, fs.v, fs.rho, fs.mass, fs.vol, ws.x, ws.y, ws.mass, ws.nx, ws.ny,
                   ws.off, ws.dw, ws.vol, ws.rho, x, y, u, v, rho, m.h, m.c, m.rusanov,
                   m.hydro_x, m.hydro_y, m.theta_max, m.K, m.n_index, m.tau_c, m.B, m.eta_cap,
                   *want)
    live = e.targets[: e.n_fluid_targets]
    assert np.array_equal(got[0][live], want[0][live])               # d rho / dt
    assert np.array_equal(got[1][live], want[1][live])               # eta
    assert np.array_equal(got[5][live], want[2][live])               # tr(M)/2
    assert np.ptp(want[1][live]) > 0.0 and np.abs(want[0][live]).max() > 0.0


def test_pass2_and_operator_are_their_lane_order_emulation_bit_for_bit(flowing):
    e = flowing
    x, y = e.xs, e.ys
    viscous = not e.implicit
    n = e.n
    ax, ay = np.zeros(n), np.zeros(n)
    op = [np.zeros_like(a) for a in e._pair_op]
    blocks = [np.zeros(n) for _ in range(6)]                          # qxx qxy qyy pxx pxy pyy
    rates.momentum_pass(e.lists, e.box, e.model, e.slots, e.wall_slots, x, y, e.us, e.vs,
                        e.mass, e.irho, e.prho2, e.support, e.eta, e.txx, e.txy, e.tyy,
                        np.zeros(n), np.zeros(n), np.ones(n), e.fslot, e.near, e._chord[1],
                        viscous, *op,
                        *blocks, ax, ay, np.zeros(n), np.zeros(n))
    fs, ws, nr, m = e.slots, e.wall_slots, e.near, e.model
    want_ax, want_ay, coef = np.zeros(n), np.zeros(n), np.zeros_like(op[0])
    pxx, pyy, qxx, qyy = (np.zeros(n) for _ in range(4))
    pass2_emulated(e.n_fluid_targets, e.targets, e.ff_start, nr.ff_end, nr.ff_cl, nr.ff_f,
                   e.fw_start, nr.fw_end, nr.fw_cl, nr.fw_f, fs.x, fs.y, fs.u, fs.v, fs.mass,
                   fs.irho, fs.prho2, fs.eta, ws.x, ws.y, ws.mass, ws.nx, ws.ny, ws.off, ws.dw,
                   ws.irho, ws.prho2, ws.rho, x, y, e.us, e.vs, e.irho, e.prho2, e.eta,
                   e.support, m.h, m.c, m.rho0, m.gx, m.gy, m.theta_max, viscous, want_ax,
                   want_ay, coef, pxx, pyy, qxx, qyy)
    live = e.targets[: e.n_fluid_targets]
    assert np.array_equal(ax[live], want_ax[live]) and np.array_equal(ay[live], want_ay[live])
    if viscous:
        return
    assert np.array_equal(op[0], coef)
    assert np.array_equal(blocks[3][live], pxx[live]) and np.array_equal(blocks[0][live], qxx[live])
    assert np.array_equal(blocks[1][live], 0.0 * qxx[live])          # eq. 6: Q and P are c I
    # the operator applied to a field w: the engine kernel and the emulation
    rng = np.random.default_rng(3)
    wx, wy = rng.normal(size=n), rng.normal(size=n)
    e._to_slots(wx=wx, wy=wy)
    ox, oy, ex, ey = (np.zeros(n) for _ in range(4))
    operator = e.operator._replace(ff_coef=op[0], qxx=blocks[0], qxy=blocks[1], qyy=blocks[2])
    iv.apply_pair_operator(e.lists, e.box, e.near, operator, e.slots, e.wall_slots, x, y, wx, wy,
                           e.momentum, False, ox, oy)
    operator_emulated(e.n_fluid_targets, e.targets, e.ff_start, nr.ff_end, nr.ff_cl, op[0],
                      e.fsrc, wx, wy, blocks[0], blocks[1], blocks[2], ex, ey)
    assert np.array_equal(ox[live], ex[live]) and np.array_equal(oy[live], ey[live])
