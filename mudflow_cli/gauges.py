"""Free-surface gauges: depth at fixed x from SPH particles, and front arrival (DESIGN.md §3).

An ultrasonic gauge reads the height of the free surface above the bed at a fixed position.
Here the surface at gauge k is found from the kernel-interpolated fluid fraction along the bed
normal through x_k (bed-aligned frame: x along the bed, y normal to it, bed surface at y = 0):

    phi(x_k, y) = sum_j V_j [ W(|r - r_j|) + W(|r - r_j*|) ],   r = (x_k, y),  r_j* = (x_j, -y_j)

with V_j = m_j / rho_j and W the Wendland C4 kernel (support 2h). The second term is the mirror
image of every fluid particle in the bed: the bed truncates the kernel support, so without it
phi would drop to ~0.5 at y = 0 and a thin layer would not be seen. With the mirror a layer lying
on the bed looks like a layer of twice its thickness centred on y = 0, whose surface is at the
layer's own surface. The depth is the highest y where phi >= 0.5, found by scanning y upward in
steps of dp/4 and interpolating the 0.5 crossing linearly. Wall particles are not used.

``gauge_depths_kernel`` is the Numba core (usable from other ``@njit`` code);
``gauge_depths`` is the checked Python entry point. ``GaugeRecorder`` keeps the sampled history,
the arrival times and the front position (front.py) sampled with them; it is plain Python/NumPy
and does no I/O.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mudflow_cli.engine.kernel import kernel_w

__all__ = ["gauge_depths", "gauge_depths_kernel", "GaugeRecorder"]

PHI_SURFACE = 0.5  # fluid fraction that marks the free surface


@njit(cache=True)
def gauge_depths_kernel(x, y, volume, active, gauge_x, h, dp):
    """Free-surface depth (m) at each gauge_x (m); see the module docstring for the method.

    x, y, volume: float64 (N,) fluid particles (m, m, m^2); active: (N,) bool/uint8, False = removed;
    gauge_x: float64 (ngauge,) m; h: smoothing length (m); dp: particle spacing (m), sets the
    scan step dp/4. Returns float64 (ngauge,), 0 where phi never reaches 0.5.
    """
    n = x.shape[0]
    ngauge = gauge_x.shape[0]
    out = np.zeros(ngauge)
    support = 2.0 * h
    dy = 0.25 * dp
    idx = np.empty(n, dtype=np.int64)
    for k in range(ngauge):
        xk = gauge_x[k]
        # particles whose support reaches the gauge line
        m = 0
        ytop = -1.0e300
        for j in range(n):
            if not active[j]:
                continue
            if abs(x[j] - xk) < support:
                idx[m] = j
                m += 1
                if y[j] > ytop:
                    ytop = y[j]
        if m == 0:
            continue
        ymax = ytop + support
        if ymax <= 0.0:
            continue
        nsample = int(math.ceil(ymax / dy)) + 1
        phi_prev = 0.0
        depth = 0.0
        for s in range(nsample + 1):
            ys = s * dy
            phi = 0.0
            for i in range(m):
                j = idx[i]
                ddx = x[j] - xk
                ry = ys - y[j]
                r = math.sqrt(ddx * ddx + ry * ry)
                if r < support:
                    phi += volume[j] * kernel_w(r, h)
                ry = ys + y[j]  # mirror image of particle j in the bed
                r = math.sqrt(ddx * ddx + ry * ry)
                if r < support:
                    phi += volume[j] * kernel_w(r, h)
            if s > 0 and phi_prev >= PHI_SURFACE and phi < PHI_SURFACE:
                # downward crossing between ys - dy and ys: keep the highest one
                depth = ys - dy + (phi_prev - PHI_SURFACE) / (phi_prev - phi) * dy
            phi_prev = phi
        out[k] = depth
    return out


def gauge_depths(x, y, volume, active, gauge_x, h: float, dp: float) -> np.ndarray:
    """Free-surface depth (m) at each gauge position (m) from the FLUID particles.

    x, y (m), volume = m/rho (m^2) and active (bool, False = removed) are (N,) arrays in the
    bed-aligned frame; h is the smoothing length (m), dp the particle spacing (m).
    Returns a float64 array (ngauge,); 0 where there is no fluid.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    volume = np.ascontiguousarray(volume, dtype=np.float64)
    active = np.ascontiguousarray(active, dtype=np.bool_)
    gauge_x = np.ascontiguousarray(np.atleast_1d(gauge_x), dtype=np.float64)
    n = x.shape[0]
    if x.ndim != 1 or y.shape != (n,) or volume.shape != (n,) or active.shape != (n,):
        raise ValueError(
            f"gauge_depths: x, y, volume, active must be 1-D of equal length, got shapes "
            f"{x.shape}, {y.shape}, {volume.shape}, {active.shape}"
        )
    if gauge_x.ndim != 1:
        raise ValueError(f"gauge_depths: gauge_x must be 1-D, got shape {gauge_x.shape}")
    if not (h > 0.0 and dp > 0.0):
        raise ValueError(f"gauge_depths: h and dp must be > 0, got h={h}, dp={dp}")
    return gauge_depths_kernel(x, y, volume, active, gauge_x, float(h), float(dp))


class GaugeRecorder:
    """Depth history at the gauges and front arrival times (DESIGN.md §3).

    names: gauge names; gauge_x: positions (m); threshold: depth (m) that counts as arrival;
    interval: sampling interval (s) of the depth history. Samples are due on the grid t = 0,
    interval, 2 interval, ... (the first at t = 0); a sample taken late (at the first step past a
    grid time) does not shift the grid.

    The arrival time of a gauge is the first time its depth reaches the threshold, resolved to
    the observations: every sample (`record`) and every observation between samples (`observe`,
    which the simulation makes at every time step until all gauges are reached) counts, and
    the crossing is interpolated linearly between the last observation below the threshold and
    the first at or above it, t_a = t0 + (threshold - d0) / (d1 - d0) (t1 - t0). Observations
    between samples are not kept in the history.
    """

    def __init__(self, names, gauge_x, threshold: float, interval: float):
        self.names = [str(n) for n in names]
        self.gauge_x = np.asarray(gauge_x, dtype=np.float64).reshape(-1)
        if len(self.names) != self.gauge_x.shape[0]:
            raise ValueError(
                f"GaugeRecorder: {len(self.names)} names but {self.gauge_x.shape[0]} positions"
            )
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"GaugeRecorder: gauge names must be unique, got {self.names}")
        if not (threshold > 0.0):
            raise ValueError(f"GaugeRecorder: threshold must be > 0 m, got {threshold}")
        if not (interval > 0.0):
            raise ValueError(f"GaugeRecorder: interval must be > 0 s, got {interval}")
        self.threshold = float(threshold)
        self.interval = float(interval)
        self._times: list[float] = []
        self._depths: list[np.ndarray] = []
        self._fronts: list[float] = []
        self._arrival = np.full(len(self.names), np.nan)
        self._next = 0.0
        self._tol = 1e-6 * self.interval  # s, round-off allowance on the sampling grid
        self._seen_t = -math.inf          # s: the last observation (sample or step) ...
        self._seen_d = np.zeros(len(self.names))   # ... and its depths (m)

    @property
    def ngauge(self) -> int:
        return len(self.names)

    @property
    def next_time(self) -> float:
        """Time (s) at which the next sample is due."""
        return self._next

    def due(self, t: float) -> bool:
        """True when simulated time t (s) has reached the next sampling instant."""
        return t >= self._next - self._tol

    def record(self, t: float, depths, front: float = math.nan) -> None:
        """Store the depths (m, (ngauge,)) and the front position (m, front.py; NaN if not
        tracked) sampled at time t (s), and update the arrivals."""
        d = np.array(depths, dtype=np.float64).reshape(-1)
        if d.shape[0] != self.ngauge:
            raise ValueError(f"GaugeRecorder.record: expected {self.ngauge} depths, got {d.shape[0]}")
        t = float(t)
        if self._times and t <= self._times[-1]:
            raise ValueError(f"GaugeRecorder.record: time {t} s is not after {self._times[-1]} s")
        self._times.append(t)
        self._depths.append(d)
        self._fronts.append(float(front))
        self._arrive(t, d)
        # next grid instant after t (a sample up to _tol early stands for its grid instant)
        k = math.floor((t + 2.0 * self._tol) / self.interval) + 1
        self._next = k * self.interval

    def observe(self, t: float, depths) -> None:
        """An observation between samples at time t (s): the depths (m, (ngauge,); NaN for a
        gauge not read, e.g. one already reached) count for the arrivals only. An observation
        not after the last one is ignored (a resumed run observes its first state again)."""
        d = np.array(depths, dtype=np.float64).reshape(-1)
        if d.shape[0] != self.ngauge:
            raise ValueError(f"GaugeRecorder.observe: expected {self.ngauge} depths, got {d.shape[0]}")
        self._arrive(float(t), d)

    def _arrive(self, t: float, d: np.ndarray) -> None:
        """Arrivals from the observation (t, d) and the one before it (see the class doc)."""
        if not t > self._seen_t:
            return
        new = np.isnan(self._arrival) & (d >= self.threshold)
        if new.any():
            d0 = self._seen_d
            t0 = self._seen_t
            crossed = new & (d0 < self.threshold) if math.isfinite(t0) else np.zeros_like(new)
            frac = np.ones(self.ngauge)
            frac[crossed] = (self.threshold - d0[crossed]) / (d[crossed] - d0[crossed])
            self._arrival[crossed] = t0 + frac[crossed] * (t - t0)
            self._arrival[new & ~crossed] = t
        self._seen_t = t
        self._seen_d = d.copy()

    @property
    def times(self) -> np.ndarray:
        """Sampling instants (s), (ntime,)."""
        return np.array(self._times, dtype=np.float64)

    @property
    def depths(self) -> np.ndarray:
        """Depth history (m), (ntime, ngauge)."""
        if not self._depths:
            return np.zeros((0, self.ngauge))
        return np.vstack(self._depths)

    @property
    def front_position(self) -> np.ndarray:
        """Front position (m along the bed from the gate) at each sampling instant, (ntime,)."""
        return np.array(self._fronts, dtype=np.float64)

    def state(self) -> dict[str, np.ndarray]:
        """The sampled history as arrays (a checkpoint; restore() puts it back)."""
        return {"times": self.times, "depths": self.depths, "fronts": self.front_position,
                "arrival": self._arrival.copy(), "next": np.asarray(self._next),
                "seen_t": np.asarray(self._seen_t), "seen_d": self._seen_d.copy()}

    def restore(self, state) -> None:
        """Put back a state() of a recorder with the same gauges, threshold and interval."""
        depths = np.asarray(state["depths"], dtype=np.float64)
        if depths.ndim != 2 or depths.shape[1] != self.ngauge:
            raise ValueError(f"GaugeRecorder.restore: depths of shape {depths.shape}, "
                             f"expected (ntime, {self.ngauge})")
        self._times = [float(t) for t in np.asarray(state["times"], dtype=np.float64)]
        self._depths = [row.copy() for row in depths]
        self._fronts = [float(f) for f in np.asarray(state["fronts"], dtype=np.float64)]
        self._arrival = np.asarray(state["arrival"], dtype=np.float64).copy()
        self._next = float(np.asarray(state["next"]))
        if "seen_t" in state:
            self._seen_t = float(np.asarray(state["seen_t"]))
            self._seen_d = np.asarray(state["seen_d"], dtype=np.float64).reshape(-1).copy()
        elif self._times:                 # a state of 0.3.0 or older: its last sample
            self._seen_t, self._seen_d = self._times[-1], self._depths[-1].copy()

    @property
    def arrival_time(self) -> np.ndarray:
        """First time (s) the depth reached the threshold, per gauge (interpolated between
        observations, see the class doc); NaN if never."""
        return self._arrival.copy()

    @property
    def unreached(self) -> np.ndarray:
        """(ngauge,) bool: the gauges without an arrival time yet."""
        return np.isnan(self._arrival)

    @property
    def all_arrived(self) -> bool:
        """True when every gauge (at least one) has been reached."""
        return self.ngauge > 0 and bool(np.all(~np.isnan(self._arrival)))

    @property
    def last_arrival(self) -> float:
        """Latest arrival time (s) once every gauge has been reached; NaN before that."""
        if not self.all_arrived:
            return float("nan")
        return float(np.max(self._arrival))
