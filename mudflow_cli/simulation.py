"""The time loop: engine + gauges + snapshots + stop rules -> RunRecord.

Stops at `run.end_time`, or `run.stop_after_last_arrival` after the last gauge saw the front,
or when the engine reports an unstable state (the record then says what and when, and keeps every
sample taken so far). No files, no printing: progress goes to an optional callback.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable

import numba
import numpy as np

from mudflow_cli.threads import configure as threading_layer
from mudflow_cli.engine import Engine, EngineOptions
from mudflow_cli.gauges import GaugeRecorder, gauge_depths
from mudflow_cli.geometry import MK_BETA, build_particles
from mudflow_cli.records import RunRecord, Snapshot

Progress = Callable[[float, float, int, float], None]   # (t, dt, steps, wall seconds)
DT_FLOOR = 1e-12                                         # s: below this the step has collapsed


def engine_options(case, flume) -> EngineOptions:
    """Case + flume -> engine parameters (the only place that reads numerics for the engine)."""
    m, num = case.material, case.numerics
    return EngineOptions(
        dp=num.dp, h=num.smoothing_ratio * num.dp, rho0=m.density, sound_speed=flume.sound_speed,
        gravity=flume.gravity, consistency=m.consistency, flow_index=m.flow_index,
        yield_stress=m.yield_stress, regularization=m.regularization,
        viscosity_cap=m.viscosity_cap(), momentum=num.momentum,
        rusanov_coefficient=num.rusanov_coefficient if num.density_diffusion == "rusanov" else 0.0,
        rusanov_hydrostatic=num.rusanov_hydrostatic, gradient_correction=num.gradient_correction,
        alpha=num.artificial_viscosity.alpha, beta=num.artificial_viscosity.beta,
        boundary=num.boundary, wall_velocity=num.wall_velocity, theta_max=num.theta_max,
        mk_strength=num.monaghan_strength * case.geometry.gravity * flume.dam_height,
        mk_beta=MK_BETA,
        cfl=num.cfl, viscous_cfl=num.viscous_cfl, force_cfl=num.force_cfl,
        outflow_x=flume.outflow_x, leak_box=flume.leak_box, density_band=num.density_band,
        viscous_scheme=num.viscous_scheme, viscous_tolerance=num.viscous_tolerance,
        wall_impedance=num.wall_impedance, density_update=num.density_update)


def _snapshot(engine: Engine) -> Snapshot:
    """Fluid particles in their input order (the engine renumbers them), NaN once removed."""
    removed = ~engine.input_order(engine.live)

    def masked(a):
        out = engine.input_order(np.asarray(a, dtype=np.float64))
        out[removed] = np.nan
        return out
    return Snapshot(time=engine.time, x=masked(engine.x), y=masked(engine.y),
                    u=masked(engine.u), v=masked(engine.v), pressure=masked(engine.pressure()),
                    density=masked(engine.rho), viscosity=masked(engine.eta))


def _depths(engine: Engine, gauge_x: np.ndarray) -> np.ndarray:
    nf = engine.nf
    return gauge_depths(engine.x[:nf], engine.y[:nf], engine.mass[:nf] / engine.rho[:nf],
                        engine.live, gauge_x, engine.o.h, engine.o.dp)


class _StopRequest:
    """Turns Ctrl-C (SIGINT) into a flag the loop checks between steps, so an interrupt never
    lands inside compiled code; the run then ends as "failed: interrupted" with what it has."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.requested = True

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False


def simulate(case, threads: int = 0, progress: Progress | None = None) -> RunRecord:
    """Run one case to its stop rule and return everything it recorded."""
    with _StopRequest() as stop:
        return _simulate(case, threads, progress, stop)


def _simulate(case, threads, progress, stop) -> RunRecord:
    wall0 = time.perf_counter()
    threads = threads or case.run.threads or numba.config.NUMBA_DEFAULT_NUM_THREADS
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    particles, flume = build_particles(case)
    engine = Engine(particles, engine_options(case, flume))
    names = [gauge.name for gauge in case.gauges]
    gauge_x = np.array([gauge.x for gauge in case.gauges], dtype=np.float64)
    recorder = GaugeRecorder(names, gauge_x, case.gauge_settings.threshold,
                             case.gauge_settings.interval)
    snapshots: list[Snapshot] = []
    snap_dt = case.output.snapshot_interval
    next_snap = 0.0
    end_time = case.run.end_time
    dt_min, dt_max = math.inf, 0.0
    status, reason = "ok", ""
    last_report = time.perf_counter()
    try:
        while True:
            t = engine.time
            if recorder.due(t):
                recorder.record(t, _depths(engine, gauge_x))
            if snap_dt > 0.0 and t >= next_snap - 1e-12:
                snapshots.append(_snapshot(engine))
                next_snap += snap_dt
            if t >= end_time - 1e-12:
                break
            if recorder.all_arrived and t >= recorder.last_arrival + case.run.stop_after_last_arrival:
                break
            if not engine.live.any():
                break
            if stop.requested:
                status, reason = "failed", f"interrupted at t = {engine.time:.6g} s"
                break
            info = engine.next_dt()
            dt = min(info.dt, end_time - t)
            if not (info.dt > DT_FLOOR):
                status = "unstable"
                reason = (f"time step collapsed to {info.dt:.3g} s at t = {t:.6g} s "
                          f"(vmax {info.vmax:.3g} m/s, eta_max {info.eta_max:.3g} Pa s)")
                break
            dt_min, dt_max = min(dt_min, info.dt), max(dt_max, info.dt)
            if not engine.step(dt):
                status, reason = engine.status, engine.status_reason
                break
            if progress is not None and time.perf_counter() - last_report > 0.2:
                last_report = time.perf_counter()
                progress(engine.time, dt, engine.steps, last_report - wall0)
    except KeyboardInterrupt:
        status, reason = "failed", f"interrupted at t = {engine.time:.6g} s"
    except (ValueError, FloatingPointError, ZeroDivisionError, MemoryError) as exc:
        status, reason = "failed", f"{type(exc).__name__} at t = {engine.time:.6g} s: {exc}"
    if len(recorder.times) == 0 or recorder.times[-1] < engine.time:
        recorder.record(engine.time, _depths(engine, gauge_x))
    if progress is not None:
        progress(engine.time, dt_max if dt_max > 0 else 0.0, engine.steps,
                 time.perf_counter() - wall0)
    return RunRecord(
        gauge_names=names, gauge_x=gauge_x, times=np.asarray(recorder.times, dtype=np.float64),
        depths=np.asarray(recorder.depths, dtype=np.float64),
        arrival_time=np.asarray(recorder.arrival_time, dtype=np.float64),
        threshold=case.gauge_settings.threshold, status=status, status_reason=reason,
        fluid_particles=flume.n_fluid, wall_particles=flume.n_wall, steps=engine.steps,
        simulated_time=engine.time, wall_time=time.perf_counter() - wall0, dp=case.numerics.dp,
        smoothing_length=engine.o.h, sound_speed=flume.sound_speed,
        dt_min=dt_min if dt_min < math.inf else math.nan,
        dt_max=dt_max if dt_max > 0 else math.nan, outflow_particles=engine.removed,
        viscous_scheme=case.numerics.viscous_scheme,
        viscous_iterations=engine.viscous_iterations,
        viscous_iterations_max=engine.viscous_iterations_max,
        threading_layer=threading_layer(), snapshots=snapshots)
