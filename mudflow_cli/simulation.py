"""The time loop: engine + gauges + front + snapshots + stop rules (+ checkpoints) -> RunRecord.

Stops at `run.end_time`, or `run.stop_after_last_arrival` after the last gauge saw the front,
or when the engine reports an unstable state (the record then says what and when, and keeps every
sample taken so far). Every `run.checkpoint_interval` seconds of wall time the whole state of
the loop (engine, gauge and front history, snapshots, counters) goes to a checkpoint file
(io/checkpoint.py); `simulate(..., resume=True)` continues from it, bit for bit as if never
stopped. No other files, no printing: progress goes to an optional callback.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np

from mudflow_cli.threads import configure as threading_layer
from mudflow_cli.engine import Engine, EngineOptions
from mudflow_cli.engine.integrate import DENSITY
from mudflow_cli.engine.solver import STATUS_TEXT
from mudflow_cli.eta import expected_end_time, recent_front_speed
from mudflow_cli.front import FRONT_SPACING, front_position, front_velocity
from mudflow_cli.gauges import GaugeRecorder, gauge_depths
from mudflow_cli.geometry import MK_BETA, build_particles
from mudflow_cli.io import checkpoint as ckpt
from mudflow_cli.records import RunRecord, Snapshot

# progress(t, dt, steps, wall, expected): simulated time (s), time step (s), steps so far, wall
# seconds so far (earlier sessions of a resumed run included), expected end time (s, eta.py)
Progress = Callable[[float, float, int, float, float], None]
# thread_budget(): how many threads the run may use now (a sweep's core share, core_shares.py)
ThreadBudget = Callable[[], int]
THREAD_POLL_S = 1.0                                      # s of wall time between two polls
DT_FLOOR = 1e-12                                         # s: below this the step has collapsed


def engine_options(case, flume) -> EngineOptions:
    """Case + flume -> engine parameters (the only place that reads numerics for the engine)."""
    m, num = case.material, case.numerics
    return EngineOptions(
        dp=num.dp, h=num.smoothing_ratio * num.dp, rho0=m.density, sound_speed=flume.sound_speed,
        gravity=flume.gravity, consistency=m.consistency, flow_index=m.flow_index,
        yield_stress=m.yield_stress, regularization=m.regularization,
        viscosity_cap=case.viscosity_cap(), momentum=num.momentum,
        rusanov_coefficient=num.rusanov_coefficient if num.density_diffusion == "rusanov" else 0.0,
        rusanov_hydrostatic=num.rusanov_hydrostatic, rusanov_gradient=num.rusanov_gradient,
        gradient_correction=num.gradient_correction,
        alpha=num.artificial_viscosity.alpha, beta=num.artificial_viscosity.beta,
        boundary=num.boundary, wall_velocity=num.wall_velocity, theta_max=num.theta_max,
        mk_strength=num.monaghan_strength * case.geometry.gravity * flume.dam_height,
        mk_beta=MK_BETA,
        cfl=num.cfl, viscous_cfl=num.viscous_cfl, force_cfl=num.force_cfl,
        outflow_x=flume.outflow_x, leak_box=flume.leak_box, density_band=num.density_band,
        viscous_scheme=num.viscous_scheme, viscous_tolerance=num.viscous_tolerance,
        wall_impedance=num.wall_impedance, density_update=num.density_update,
        wall_contact=num.wall_contact, skin=num.neighbour_skin,
        density_filter=num.density_filter, density_filter_interval=num.density_filter_interval,
        wall_shear=num.wall_shear, pair_viscosity=num.pair_viscosity, chord_span=num.chord_span,
        wall_moment=num.wall_moment,
        viscous_normalisation=num.viscous_normalisation)


def _undamped_hint(case, engine: Engine) -> str:
    """What to add to an unstable run's reason when its density ran away in a case that has
    nothing to damp particle-scale compression noise: eq. 5 (a deviatoric stress, no bulk term)
    with eq. 3 alone and no artificial viscosity (eq. 8), i.e. Model-0 as printed
    (docs/equations.md, "Monaghan–Kajtar boundary forces"). Empty otherwise."""
    n = case.numerics
    av = n.artificial_viscosity
    if (not engine.status_reason.startswith(STATUS_TEXT[DENSITY]) or n.momentum != "stress"
            or n.density_diffusion != "none" or av.alpha > 0.0 or av.beta > 0.0):
        return ""
    return ("; nothing in this case damps particle-scale density noise (eq. 5 has no bulk term, "
            'density_diffusion = "none", no artificial viscosity): see docs/equations.md, '
            '"Monaghan–Kajtar boundary forces (Model-0)"')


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


def _front(engine: Engine, threshold: float, x_end: float) -> float:
    nf = engine.nf
    return front_position(engine.x[:nf], engine.y[:nf], engine.mass[:nf] / engine.rho[:nf],
                          engine.live, engine.o.h, engine.o.dp, threshold, x_end, FRONT_SPACING)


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


def simulate(case, threads: int = 0, progress: Progress | None = None,
             checkpoint: Path | None = None, resume: bool = False,
             thread_budget: ThreadBudget | None = None) -> RunRecord:
    """Run one case to its stop rule and return everything it recorded.

    checkpoint: file to write the loop's state to every ``case.run.checkpoint_interval`` s of
    wall time (None or an interval of 0: never); resume: continue from that file if it exists
    (io/checkpoint.py refuses one of another case, UserError). Ctrl-C writes a last checkpoint
    and returns the record so far with ``interrupted = True``. thread_budget: polled every
    THREAD_POLL_S of wall time between steps; the thread count follows it (at most Numba's pool),
    which changes no result bit.
    """
    with _StopRequest() as stop:
        return _simulate(case, threads, progress, stop, checkpoint, resume, thread_budget)


def _use_threads(n: int) -> int:
    """Set Numba's thread count to n, within 1..the pool size; returns the count set."""
    n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n


class _Loop:
    """The time loop's own state besides the engine and the recorder (all of it checkpointed)."""

    SNAPSHOT_FIELDS = ("x", "y", "u", "v", "pressure", "density", "viscosity")

    def __init__(self):
        self.snapshots: list[Snapshot] = []
        self.next_snap = 0.0          # s: simulated time of the next snapshot
        self.dt_min = math.inf        # s
        self.dt_max = 0.0             # s
        self.wall_before = 0.0        # s: wall time of the earlier sessions of a resumed run
        self.max_threads = 1          # most threads used so far (all sessions)

    def state(self) -> dict[str, np.ndarray]:
        out = {"loop.next_snap": np.asarray(self.next_snap), "loop.dt_min": np.asarray(self.dt_min),
               "loop.dt_max": np.asarray(self.dt_max),
               "loop.max_threads": np.asarray(self.max_threads)}
        out["snapshots.time"] = np.array([s.time for s in self.snapshots], dtype=np.float64)
        for name in self.SNAPSHOT_FIELDS:
            out[f"snapshots.{name}"] = np.array([getattr(s, name) for s in self.snapshots],
                                                dtype=np.float64)
        return out

    def restore(self, arrays) -> None:
        self.next_snap = float(arrays["loop.next_snap"])
        self.dt_min = float(arrays["loop.dt_min"])
        self.dt_max = float(arrays["loop.dt_max"])
        self.wall_before = float(arrays["loop.wall_time"])
        self.max_threads = int(arrays.get("loop.max_threads", 1))    # older checkpoints: none
        times = arrays["snapshots.time"]
        self.snapshots = [Snapshot(time=float(t), **{name: arrays[f"snapshots.{name}"][k].copy()
                                                     for name in self.SNAPSHOT_FIELDS})
                          for k, t in enumerate(times)]


def _write_checkpoint(path, case, engine, recorder, loop, wall) -> None:
    from mudflow_cli.config.case import case_sha256

    arrays = {f"engine.{k}": v for k, v in engine.state().items()}
    arrays.update({f"recorder.{k}": v for k, v in recorder.state().items()})
    arrays.update(loop.state())
    arrays["loop.wall_time"] = np.asarray(wall)
    ckpt.write_checkpoint(path, {
        "case_sha256": case_sha256(case), "case_name": case.case.name,
        "simulated_time_s": engine.time, "steps": engine.steps, "wall_time_s": wall,
        "fluid_particles": engine.nf}, arrays)


def _restore_checkpoint(path, case, engine, recorder, loop) -> None:
    from mudflow_cli.config.case import case_sha256

    _, arrays = ckpt.read_checkpoint(path, case_sha256(case))

    def part(prefix):
        return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}
    try:
        engine.restore(part("engine."))
        recorder.restore(part("recorder."))
        loop.restore(arrays)
    except (KeyError, ValueError) as exc:
        from mudflow_cli.errors import UserError

        raise UserError(f"{path}: not a checkpoint of this run ({exc})") from None


def _simulate(case, threads, progress, stop, checkpoint, resume, thread_budget) -> RunRecord:
    wall0 = time.perf_counter()
    threads = _use_threads(threads or case.run.threads or numba.config.NUMBA_DEFAULT_NUM_THREADS)
    particles, flume = build_particles(case)
    engine = Engine(particles, engine_options(case, flume))
    names = [gauge.name for gauge in case.gauges]
    gauge_x = np.array([gauge.x for gauge in case.gauges], dtype=np.float64)
    threshold = case.gauge_settings.threshold
    recorder = GaugeRecorder(names, gauge_x, threshold, case.gauge_settings.interval)
    loop = _Loop()
    if resume and checkpoint is not None and Path(checkpoint).is_file():
        _restore_checkpoint(checkpoint, case, engine, recorder, loop)
    loop.max_threads = max(loop.max_threads, threads)
    x_end = case.geometry.flume_length
    last_gauge_x = float(gauge_x.max())
    snap_dt = case.output.snapshot_interval
    end_time = case.run.end_time
    every = case.run.checkpoint_interval if checkpoint is not None else 0.0
    status, reason, interrupted = "ok", "", False

    def wall() -> float:
        return loop.wall_before + time.perf_counter() - wall0

    def expected() -> float:
        fronts = recorder.front_position
        return expected_end_time(
            engine.time, end_time, case.run.stop_after_last_arrival, last_gauge_x,
            recorder.last_arrival, fronts[-1] if fronts.size else math.nan,
            recent_front_speed(recorder.times, fronts))

    last_report = last_checkpoint = last_poll = time.perf_counter()
    try:
        while True:
            if thread_budget is not None and time.perf_counter() - last_poll >= THREAD_POLL_S:
                last_poll = time.perf_counter()
                wanted = thread_budget()
                if wanted != threads:
                    threads = _use_threads(wanted)
                    loop.max_threads = max(loop.max_threads, threads)
            if every > 0.0 and time.perf_counter() - last_checkpoint >= every:
                _write_checkpoint(checkpoint, case, engine, recorder, loop, wall())
                last_checkpoint = time.perf_counter()
            t = engine.time
            if recorder.due(t):
                recorder.record(t, _depths(engine, gauge_x), _front(engine, threshold, x_end))
            elif not recorder.all_arrived:      # arrivals to the step (gauges.GaugeRecorder)
                unreached = recorder.unreached
                depths = np.full(gauge_x.size, np.nan)
                depths[unreached] = _depths(engine, gauge_x[unreached])
                recorder.observe(t, depths)
            if snap_dt > 0.0 and t >= loop.next_snap - 1e-12:
                loop.snapshots.append(_snapshot(engine))
                loop.next_snap += snap_dt
            if t >= end_time - 1e-12:
                break
            if recorder.all_arrived and t >= recorder.last_arrival + case.run.stop_after_last_arrival:
                break
            if not engine.live.any():
                break
            if stop.requested:
                status, reason = "failed", f"interrupted at t = {engine.time:.6g} s"
                interrupted = True
                if every > 0.0:       # between steps: this state resumes exactly
                    _write_checkpoint(checkpoint, case, engine, recorder, loop, wall())
                break
            info = engine.next_dt()
            dt = min(info.dt, end_time - t)
            if not (info.dt > DT_FLOOR):
                status = "unstable"
                reason = (f"time step collapsed to {info.dt:.3g} s at t = {t:.6g} s "
                          f"(vmax {info.vmax:.3g} m/s, eta_max {info.eta_max:.3g} Pa s)")
                break
            loop.dt_min, loop.dt_max = min(loop.dt_min, info.dt), max(loop.dt_max, info.dt)
            if not engine.step(dt):
                status, reason = engine.status, engine.status_reason + _undamped_hint(case,
                                                                                     engine)
                break
            if progress is not None and time.perf_counter() - last_report > 0.2:
                last_report = time.perf_counter()
                progress(engine.time, dt, engine.steps, wall(), expected())
    except KeyboardInterrupt:         # inside a step: the last periodic checkpoint stays
        status, reason = "failed", f"interrupted at t = {engine.time:.6g} s"
        interrupted = True
    except (ValueError, FloatingPointError, ZeroDivisionError, MemoryError) as exc:
        status, reason = "failed", f"{type(exc).__name__} at t = {engine.time:.6g} s: {exc}"
    if len(recorder.times) == 0 or recorder.times[-1] < engine.time:
        recorder.record(engine.time, _depths(engine, gauge_x), _front(engine, threshold, x_end))
    if status == "unstable" and (not loop.snapshots or loop.snapshots[-1].time < engine.time):
        loop.snapshots.append(_snapshot(engine))     # the state that went bad, for diagnosis
    dt_min, dt_max = loop.dt_min, loop.dt_max
    if progress is not None:
        progress(engine.time, dt_max if dt_max > 0 else 0.0, engine.steps, wall(),
                 engine.time if not interrupted else expected())
    times = recorder.times
    fronts = recorder.front_position
    return RunRecord(
        gauge_names=names, gauge_x=gauge_x, times=times,
        depths=np.asarray(recorder.depths, dtype=np.float64),
        arrival_time=np.asarray(recorder.arrival_time, dtype=np.float64),
        threshold=threshold, status=status, status_reason=reason,
        fluid_particles=flume.n_fluid, wall_particles=flume.n_wall, steps=engine.steps,
        simulated_time=engine.time, wall_time=wall(), dp=case.numerics.dp,
        smoothing_length=engine.o.h, sound_speed=flume.sound_speed,
        dt_min=dt_min if dt_min < math.inf else math.nan,
        dt_max=dt_max if dt_max > 0 else math.nan, outflow_particles=engine.removed,
        viscous_scheme=case.numerics.viscous_scheme,
        viscous_iterations=engine.viscous_iterations,
        viscous_iterations_max=engine.viscous_iterations_max,
        wall_contacts=engine.wall_contacts,
        threading_layer=threading_layer(), max_threads=loop.max_threads,
        snapshots=loop.snapshots,
        front_position=fronts, front_velocity=front_velocity(times, fronts),
        front_spacing=FRONT_SPACING, interrupted=interrupted)
