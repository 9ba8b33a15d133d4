"""Grid-convergence arithmetic: observed order, Richardson extrapolation, GCI, round-off, u_num.

Celik et al. (2008, J. Fluids Eng. 130, 078001), steps 2-5, for levels 1 (finest) to 3 with
spacings h1 < h2 < h3 (here the particle spacing dp), r21 = h2/h1, r32 = h3/h2, and
e21 = phi2 - phi1, e32 = phi3 - phi2:

    p = |ln|e32/e21| + q(p)| / ln r21,   q(p) = ln((r21^p - s) / (r32^p - s)),   s = sign(e32/e21)
                                                                   (eq. 3, by fixed point)
    phi_ext = (r21^p phi1 - phi2) / (r21^p - 1)                    (eq. 4)
    e_a = |(phi1 - phi2) / phi1|,  e_ext = |(phi_ext - phi1) / phi_ext|,
    GCI = Fs e_a / (r21^p - 1)                                     (eq. 5, relative, fine level)

What is reported (docs/convergence.md, "The rules"):

- an order only for **monotone convergence** of the three finest levels: e32/e21 > 0 and larger
  than ln r32 / ln r21, which is exactly when phi = phi_0 + C h^p has a root p > 0 (the ratio
  tends to that value as p -> 0); the absolute value in eq. 3 would otherwise turn a diverging
  ladder into a positive "order". Oscillating (e32/e21 < 0), diverging, or a difference the runs
  cannot resolve (|e| <= max(2 sqrt(2) sigma, resolution): the scatter of two runs of sd sigma
  each, or the resolution of the value itself, e.g. a gauge's sampling interval) give no order
  (NaN) and say why;
- Fs = 1.25 when the observed p lies within [0.5, 2 x formal order] and the round-off scatter
  was measured (repeats at the finest level), else Fs = 3 (Roache 1998);
- the p in the GCI: the observed one inside that range; outside it, the smaller of the observed
  and the formal order (a ladder is never credited with more than the formal order); with no
  observed order, the formal order and Fs = 3 (Roache's two-grid GCI from the two finest levels);
- the extrapolated value only with an observed order.

The time step has two levels (``gci_coarse``); the round-off sd is the sample sd of repeats that
differ only in summation order; the combined numerical uncertainty is the quadrature sum of its
parts (``combine``). No I/O, numbers only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FS_ASYMPTOTIC = 1.25          # three levels, observed order in the asymptotic range (Roache 1998)
FS_CONSERVATIVE = 3.0         # otherwise, and for two levels
ORDER_MIN = 0.5               # Fs = 1.25 needs ORDER_MIN <= p <= 2 x formal order (issue 23)
DEFAULT_FORMAL_ORDER = 2.0    # SPH, smooth fields, in dp (docs/convergence.md, "Formal order")
TIME_FORMAL_ORDER = 1.0       # in dt: the viscous update is first order (engine/integrate.py)
NOISE_SIGMAS = 2.0            # a difference <= 2 sqrt(2) sigma is not told apart from scatter


@dataclass(frozen=True)
class GridConvergence:
    """The GCI procedure's outcome for one quantity (levels finest first)."""

    kind: str            # monotone, oscillating, diverging, within-noise, two-level or no-data
    observed_order: float     # p (NaN: none observed)
    extrapolated: float       # phi_ext (NaN without an observed order)
    approximate_error: float  # e_a of the two finest levels, relative
    extrapolated_error: float  # e_ext, relative (NaN without phi_ext)
    safety_factor: float      # Fs
    gci_order: float          # the p the GCI used
    gci: float                # relative, fine level (NaN: fewer than two levels)
    reason: str               # one sentence: what was found and why this Fs / no order

    @property
    def asymptotic(self) -> bool:
        """An observed order with Fs = 1.25: the ladder is in the asymptotic range."""
        return self.kind == "monotone" and self.safety_factor == FS_ASYMPTOTIC


def _log_r_minus_s(p: float, r: float, s: float) -> float:
    """ln(r^p - s) for s = +-1, in logs (no overflow at large p, no cancellation at small p)."""
    x = p * math.log(r)
    return x + (math.log(-math.expm1(-x)) if s > 0 else math.log1p(math.exp(-x)))


def apparent_order(e21: float, e32: float, r21: float, r32: float, tol: float = 1e-14,
                   max_iter: int = 5000) -> float:
    """Celik's eq. 3 (with s = sign(e32/e21)) solved by fixed-point iteration from q = 0; if the
    iteration does not settle (it need not contract when r32 >> r21), the first sign change of
    p - g(p) on (0, 64] is bisected. NaN when it has no root p > 0 or e21 or e32 is zero. This is
    the formula only: ``grid_convergence`` decides whether the ladder has an order at all."""
    if e21 == 0 or e32 == 0 or not (r21 > 1 and r32 > 1):
        return math.nan
    s = math.copysign(1.0, e32 / e21)
    ln_ratio = math.log(abs(e32 / e21))
    ln21 = math.log(r21)

    def g(p):
        if p <= 0:
            return math.nan
        return abs(ln_ratio + _log_r_minus_s(p, r21, s) - _log_r_minus_s(p, r32, s)) / ln21

    p = abs(ln_ratio) / ln21
    for _ in range(max_iter):
        nxt = g(p)
        if not math.isfinite(nxt) or nxt > 1e3:
            break
        if abs(nxt - p) <= tol * max(1.0, p):
            return nxt
        p = nxt
    grid = np.linspace(1e-6, 64.0, 6401)
    f = np.array([x - g(x) for x in grid])
    change = np.flatnonzero(np.isfinite(f[:-1]) & np.isfinite(f[1:]) & (f[:-1] * f[1:] <= 0))
    if change.size == 0:
        return math.nan
    lo, hi = grid[change[0]], grid[change[0] + 1]
    flo = lo - g(lo)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        fm = mid - g(mid)
        if (fm < 0) == (flo < 0):
            lo, flo = mid, fm
        else:
            hi = mid
    return 0.5 * (lo + hi)


def richardson(phi1: float, phi2: float, r21: float, p: float) -> float:
    """Eq. 4: phi_ext = (r21^p phi1 - phi2) / (r21^p - 1)."""
    rp = r21 ** p
    return (rp * phi1 - phi2) / (rp - 1.0)


def safety_factor(p: float, formal_order: float = DEFAULT_FORMAL_ORDER) -> float:
    """Fs = 1.25 when ORDER_MIN <= p <= 2 x formal order, else 3 (also for p = NaN)."""
    return FS_ASYMPTOTIC if ORDER_MIN <= p <= 2.0 * formal_order else FS_CONSERVATIVE


def gci_fine(phi1: float, phi2: float, r21: float, p: float, fs: float) -> float:
    """Eq. 5: GCI = Fs |(phi1 - phi2) / phi1| / (r21^p - 1), relative to the fine level."""
    return fs * abs((phi1 - phi2) / phi1) / (r21 ** p - 1.0)


def noise_threshold(noise_sd: float, resolution: float = 0.0) -> float:
    """The largest difference of two runs that is not taken as resolved: the scatter of two runs
    of sd ``noise_sd`` at about 95 % (NOISE_SIGMAS sqrt(2) sd), and at least ``resolution`` (a
    value known only to a step, like an arrival time to the gauge's sampling interval: a
    difference of one step arises from a true one anywhere in (0, 2 steps))."""
    sd = float(noise_sd) if math.isfinite(noise_sd) else 0.0
    return max(NOISE_SIGMAS * math.sqrt(2.0) * max(sd, 0.0), float(resolution))


def grid_convergence(h, phi, formal_order: float = DEFAULT_FORMAL_ORDER,
                     noise_sd: float = 0.0, resolution: float = 0.0) -> GridConvergence:
    """The procedure above on levels ``h`` (spacings, any order) with values ``phi``; levels with
    a non-finite value are left out (the caller says which). ``noise_sd``: sd of a single run's
    value (round-off; NaN: not measured), ``resolution``: the step to which a value is known
    (both 0: every difference at face value). Without a measured round-off a monotone ladder
    still gets its observed order, but never Fs = 1.25: a step that no repeat has compared with
    the scatter is not known to be resolved (the differences are then tested against
    ``resolution`` only)."""
    h = np.asarray(h, float)
    phi = np.asarray(phi, float)
    keep = np.isfinite(h) & np.isfinite(phi)
    order = np.argsort(h[keep])
    h, phi = h[keep][order], phi[keep][order]
    nan = math.nan
    if h.size < 2:
        return GridConvergence("no-data", nan, nan, nan, nan, nan, nan, nan,
                               f"{h.size} level(s) with a value: a GCI needs at least two")
    if np.any(np.diff(h) <= 0):
        raise ValueError(f"expected distinct spacings, got {h.tolist()}")
    phi1, phi2 = float(phi[0]), float(phi[1])
    r21 = float(h[1] / h[0])
    e_a = abs((phi1 - phi2) / phi1) if phi1 != 0 else nan
    threshold = noise_threshold(noise_sd, resolution)

    def without_order(kind: str, reason: str) -> GridConvergence:
        gci = gci_fine(phi1, phi2, r21, formal_order, FS_CONSERVATIVE)
        return GridConvergence(kind, nan, nan, e_a, nan, FS_CONSERVATIVE, float(formal_order),
                               gci, reason + f"; GCI from the two finest levels with the formal "
                               f"order {formal_order:g} and Fs = 3")

    e21 = phi2 - phi1
    if h.size == 2:
        return without_order("two-level", "two levels: no order can be observed")
    phi3 = float(phi[2])
    r32 = float(h[2] / h[1])
    e32 = phi3 - phi2
    small = [(name, e) for name, e in (("e21", e21), ("e32", e32))
             if abs(e) <= threshold * (1 + 1e-9)]           # one step exactly: not resolved
    if small:
        what = ", ".join(f"{name} = {e:+.4g}" for name, e in small)
        return without_order("within-noise", f"{what} not resolved (within the runs' scatter or "
                                             f"resolution, {threshold:.3g}): no order")
    ratio = e32 / e21
    if ratio < 0:
        return without_order("oscillating", f"the three finest levels oscillate (e21 = "
                                            f"{e21:+.4g}, e32 = {e32:+.4g}): no order")
    if ratio <= math.log(r32) / math.log(r21):
        return without_order("diverging", f"the differences do not shrink under refinement "
                                          f"(e21 = {e21:+.4g}, e32 = {e32:+.4g}): no order")
    p = apparent_order(e21, e32, r21, r32)
    if not (math.isfinite(p) and abs(_model_residual(p, ratio, r21, r32)) < 1e-9):
        p = _monotone_root(ratio, r21, r32)        # a spurious root of eq. 3's |.|: bisect
    fs = safety_factor(p, formal_order)
    unmeasured = not math.isfinite(noise_sd)
    if unmeasured:                  # one run per level: its steps may be scatter
        fs = FS_CONSERVATIVE
    p_gci = p if fs == FS_ASYMPTOTIC else min(p, float(formal_order))
    ext = richardson(phi1, phi2, r21, p)
    e_ext = abs((ext - phi1) / ext) if ext != 0 else nan
    if fs == FS_ASYMPTOTIC:
        why = f"monotone, p = {p:.3g} within [{ORDER_MIN:g}, {2 * formal_order:g}]: Fs = 1.25"
    elif unmeasured:
        why = (f"monotone, p = {p:.3g}, but the round-off scatter is not measured (one run at "
               f"the finest level): the steps may be scatter, so not taken as the asymptotic "
               f"range, Fs = 3 with p = {p_gci:.3g} in the GCI")
    else:
        why = (f"monotone, but p = {p:.3g} outside [{ORDER_MIN:g}, {2 * formal_order:g}]: not "
               f"in the asymptotic range, Fs = 3 with p = {p_gci:.3g} in the GCI")
    return GridConvergence("monotone", p, ext, e_a, e_ext, fs, p_gci,
                           gci_fine(phi1, phi2, r21, p_gci, fs), why)


def _model_residual(p: float, ratio: float, r21: float, r32: float) -> float:
    """ln(e32/e21) - ln(r21^p (r32^p - 1) / (r21^p - 1)): zero where phi_0 + C h^p fits."""
    a, b = p * math.log(r21), p * math.log(r32)       # in logs: no overflow at large p
    return math.log(ratio) - (b + math.log(-math.expm1(-b)) - math.log(-math.expm1(-a)))


def _monotone_root(ratio: float, r21: float, r32: float) -> float:
    """The root p > 0 of ``_model_residual`` (decreasing in p; exists for ratio > ln r32/ln r21)
    by bisection."""
    lo, hi = 1e-12, 1.0
    while _model_residual(hi, ratio, r21, r32) > 0 and hi < 1e6:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _model_residual(mid, ratio, r21, r32) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def gci_coarse(phi_fine: float, phi_coarse: float, ratio: float,
               order: float = TIME_FORMAL_ORDER, fs: float = FS_CONSERVATIVE) -> float:
    """Roache's coarse-level GCI of two levels, relative to the coarse value:
    Fs |(phi_f - phi_c) / phi_c| r^p / (r^p - 1) (the Richardson error estimate of the coarse
    level, |phi_c - phi_ext|, times Fs). For the time step: the case's own dt is the coarse level,
    dt / ratio the fine one; Fs = 3 and the formal order, as no order is observed."""
    rp = ratio ** order
    return fs * abs((phi_fine - phi_coarse) / phi_coarse) * rp / (rp - 1.0)


def sample_sd(values) -> float:
    """Sample standard deviation (ddof = 1) of the finite values; NaN for fewer than two."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(np.std(v, ddof=1)) if v.size >= 2 else math.nan


def combine(*parts) -> float:
    """sqrt(sum of squares) of the finite parts; NaN when none is finite."""
    v = np.asarray(parts, float)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.sum(v ** 2))) if v.size else math.nan
