"""Forward simulation of the aircraft: the chunked rollout and the flight-trajectory container.

Rollout (:func:`rollout_aircraft`): chunks of steps of the aircraft's ``rollout_step``, by the
compiled fast kernel (dynamics/fast_rollout.py, the default when compiled) or by the reference
``Function.mapaccum`` of the step (its CasADi rootfinder; C-compiled and cached, or the CasADi
VM), with a progress line on stderr; many cases at once: dynamics/batch.py.  A failed Newton solve raises :class:`SimulationError` naming the step; the
trajectory up to that step is attached to the exception (``error.trajectory``).
:func:`simulate` flies a :class:`~gkflight.dynamics.schedule.ControlSchedule` (limits
checked at every node) and warns once per strip (:class:`AlphaRangeWarning`, strip name and
time) when a strip's alpha leaves the valid range of its section
(``AerofoilParameters.valid_alpha_deg``); :func:`alpha_range_excursions` counts them.

Control schedules are in :mod:`gkflight.dynamics.schedule`, trajectory figures in
:mod:`gkflight.cases.studies.flight_plots`.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import quaternion as quat
from . import variational as vi
from .aircraft import CONTROLS, Aircraft
from .cache import aircraft_cache
from .compiled import COMPILE_FLAGS, compile_function
from .schedule import ControlSchedule, check_control_limits, node_controls
from .wind import interval_winds

__all__ = ["SimulationError", "SimulationInterrupted", "AlphaRangeWarning", "FlightTrajectory",
           "EULER_NAMES", "build_flight_trajectory", "StripExcursions", "alpha_range_excursions", "warn_alpha_range_excursions",
           "chunk_function", "KERNELS", "step_inputs", "rollout_aircraft", "failed_step", "simulate"]


class SimulationError(RuntimeError):
    """A failed step; ``trajectory`` holds the states up to (not including) the failed step."""

    def __init__(self, message, trajectory=None, step=None):
        super().__init__(message)
        self.trajectory = trajectory
        self.step = step


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C during a rollout; ``trajectory`` holds the steps finished before it."""

    def __init__(self, trajectory=None, step=None):
        super().__init__("interrupted")
        self.trajectory = trajectory
        self.step = step


class AlphaRangeWarning(UserWarning):
    """A strip's angle of attack left the range its section's parameters were identified on."""


# ----------------------------------------------------------------------------------------
# trajectory container
# ----------------------------------------------------------------------------------------
#: the columns of ``FlightTrajectory.euler_deg`` (ZYX Euler angles, ``quaternion.to_euler``)
EULER_NAMES = ("yaw", "pitch", "roll")


@dataclass(frozen=True)
class FlightTrajectory:
    """Simulated flight of the aircraft.  Node quantities (index k = 0..N, time t):

    r, q, euler_deg (yaw, pitch, roll), com (inertial centre of mass), s, s_dot (joint
    angles/rates, ANGLE_NAMES order, rad), controls (ControlLayout), p (GK state per
    strip; empty for other aero modes), v, omega (mean of the adjacent half-step values).
    Half-step quantities (interval [t_k, t_{k+1}], time t_half): v_half, omega_half,
    alpha, U (per strip), alpha_rate (alpha_dot at t_k, per strip).
    """

    t: np.ndarray
    r: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    euler_deg: np.ndarray
    com: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    controls: np.ndarray
    p: np.ndarray
    t_half: np.ndarray
    v_half: np.ndarray
    omega_half: np.ndarray
    alpha: np.ndarray
    U: np.ndarray
    alpha_rate: np.ndarray
    states: np.ndarray
    strip_names: tuple
    h: float
    aero: str

    @property
    def steps(self) -> int:
        return self.t.size - 1

    @property
    def pitch_deg(self) -> np.ndarray:
        """ZYX Euler pitch at the nodes (deg, clipped to +-90: ``quaternion.to_euler``)."""
        return self.euler_deg[:, EULER_NAMES.index("pitch")]

    def save_npz(self, path) -> Path:
        path = Path(path)
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        data["strip_names"] = np.array(self.strip_names)
        data["h"] = np.array(self.h)
        data["aero"] = np.array(self.aero)
        np.savez_compressed(path, **data)
        return path

    @classmethod
    def load_npz(cls, path) -> "FlightTrajectory":
        with np.load(path) as data:
            values = {f.name: data[f.name] for f in dataclasses.fields(cls)}
        values["strip_names"] = tuple(str(s) for s in values["strip_names"])
        values["h"] = float(values["h"])
        values["aero"] = str(values["aero"])
        return cls(**values)

    def strip(self, name_or_index, quantity="alpha") -> np.ndarray:
        index = name_or_index if isinstance(name_or_index, int) else self.strip_names.index(name_or_index)
        return getattr(self, quantity)[:, index]


def build_flight_trajectory(aircraft: Aircraft, states, controls, alpha, speed, rate, t0=0.0,
                            parameters=None) -> FlightTrajectory:
    """FlightTrajectory from states x_0..x_N (N+1, n_x), node controls (N+1, 15) and
    half-step strip data alpha, U, alpha_rate (N, n_strips); ``parameters`` (None: nominal)
    for the centre of mass."""
    layout = aircraft.state_layout
    states = np.asarray(states, float)
    n = states.shape[0] - 1
    h = aircraft.h
    t = t0 + h * np.arange(n + 1)
    r, q = states[:, layout.r], states[:, layout.q]
    v_state, omega_state = states[:, layout.v], states[:, layout.omega]
    v_nodes, omega_nodes = v_state.copy(), omega_state.copy()
    if n >= 1:
        v_nodes[:-1] = 0.5 * (v_state[:-1] + v_state[1:])
        omega_nodes[:-1] = 0.5 * (omega_state[:-1] + omega_state[1:])
    yaw, pitch, roll = quat.to_euler(q / np.linalg.norm(q, axis=1, keepdims=True))
    euler = np.degrees(np.column_stack([yaw, pitch, roll]))
    s = controls[:, CONTROLS.angles]
    if parameters is None:
        com_body = np.array(aircraft.centre_of_mass_body.map(n + 1)(s.T)).T
    else:
        com_body = np.array(aircraft.parametric.centre_of_mass_body.map(n + 1)(s.T, parameters)).T
    com = r + quat.rotate(q, com_body)
    return FlightTrajectory(t=t, r=r, q=q, v=v_nodes, omega=omega_nodes, euler_deg=euler, com=com, s=s,
                            s_dot=controls[:, CONTROLS.rates], controls=controls,
                            p=states[:, layout.p], t_half=t[:-1] + h / 2,
                            v_half=v_state[1:], omega_half=omega_state[1:],
                            alpha=np.asarray(alpha).reshape(n, -1), U=np.asarray(speed).reshape(n, -1),
                            alpha_rate=np.asarray(rate).reshape(n, -1), states=states,
                            strip_names=aircraft.strip_names, h=h, aero=aircraft.aero)


# ----------------------------------------------------------------------------------------
# validity of the section data along a flight
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StripExcursions:
    """Excursions of one strip's alpha out of its section's ``valid_alpha_deg``: ``count``
    maximal runs of half-steps outside, ``steps_outside`` half-steps in all, the first
    leaving at ``first_time_s`` (half-step time) with alpha ``first_alpha_deg``."""

    strip: str
    section: str
    valid_alpha_deg: tuple
    count: int
    steps_outside: int
    first_time_s: float
    first_alpha_deg: float


def alpha_range_excursions(trajectory: FlightTrajectory, sections) -> tuple:
    """StripExcursions of every strip whose alpha leaves its section's valid range
    (``sections``: AerofoilParameters per strip, e.g. ``aircraft.strip_aerofoils``)."""
    sections = tuple(sections)
    if len(sections) != len(trajectory.strip_names):
        raise ValueError(f"{len(sections)} sections for {len(trajectory.strip_names)} strips")
    found = []
    for i, (name, section) in enumerate(zip(trajectory.strip_names, sections)):
        alpha = trajectory.alpha[:, i]
        outside = ~np.asarray(section.covers(alpha), bool)
        if not outside.any():
            continue
        entries = np.flatnonzero(outside & ~np.concatenate([[False], outside[:-1]]))
        first = int(entries[0])
        found.append(StripExcursions(name, section.name, tuple(section.valid_alpha_deg), int(entries.size),
                                     int(outside.sum()), float(trajectory.t_half[first]),
                                     float(np.degrees(alpha[first]))))
    return tuple(found)


def warn_alpha_range_excursions(excursions) -> None:
    """One AlphaRangeWarning per strip of ``excursions`` (strip, section, time of leaving)."""
    for e in excursions:
        low, high = e.valid_alpha_deg
        warnings.warn(f"strip {e.strip}: alpha = {e.first_alpha_deg:.1f} deg at t = {e.first_time_s:.6g} s "
                      f"leaves the valid range [{low:g}, {high:g}] deg of section '{e.section}' "
                      f"({e.count} excursion(s), {e.steps_outside} step(s) outside)",
                      AlphaRangeWarning, stacklevel=3)


# ----------------------------------------------------------------------------------------
# rollout
# ----------------------------------------------------------------------------------------
def chunk_function(aircraft: Aircraft, chunk: int, compile: bool = False, cache_dir=None, parametric: bool = False):
    """mapaccum of ``aircraft.rollout_step`` (``parametric``: of ``aircraft.parametric.rollout_step``,
    parameters and winds as inputs) over ``chunk`` steps (optionally compiled; built once per
    aircraft object, ``cache.aircraft_cache``)."""
    def build():
        step = aircraft.parametric.rollout_step if parametric else aircraft.rollout_step
        name = f"aircraft_{'parametric_' if parametric else ''}chunk_{int(chunk)}"
        function = step.mapaccum(name, int(chunk))
        if compile:
            function = compile_function(function, cache_dir, COMPILE_FLAGS)  # -O3, as before the fast kernel
        return function
    key = ("chunk_function", int(chunk), bool(compile), str(cache_dir) if compile else None, bool(parametric))
    return aircraft_cache(aircraft, key, build)


KERNELS = ("fast", "reference")


def step_inputs(aircraft: Aircraft, controls, n_steps: int, inputs=None, parametric: bool = False) -> dict:
    """Per-step inputs of ``aircraft.rollout_step`` (``parametric``: ``aircraft.parametric.rollout_step``)
    after x, each (n_steps, n_i): the node controls c_{k-1}, c_k, c_{k+1} (from ``controls``
    (N+3, 15)) and the ``inputs`` given by name, (n_i,) (the same every step) or (n_i, n_steps)."""
    f = aircraft.parametric.rollout_step if parametric else aircraft.rollout_step
    values = {"c_prev": controls[:n_steps], "c": controls[1:n_steps + 1], "c_next": controls[2:n_steps + 2]}
    inputs = dict(inputs or {})
    for i in range(1, f.n_in()):
        name, size = f.name_in(i), f.numel_in(i)
        if name in values:
            continue
        if name not in inputs:
            raise ValueError(f"the step needs input {name!r} ({size} entries): pass inputs={{{name!r}: ...}}")
        value = np.asarray(inputs.pop(name), float)
        if value.shape == (size,):
            value = np.broadcast_to(value, (n_steps, size))
        elif value.shape == (size, n_steps):
            value = value.T
        else:
            raise ValueError(f"input {name!r} must be ({size},) or ({size}, {n_steps}), got {value.shape}")
        values[name] = value
    if inputs:
        raise ValueError(f"unknown step input(s) {', '.join(map(repr, inputs))}; the step takes "
                         f"{', '.join(f.name_in()[1:])}")
    return {f.name_in(i): values[f.name_in(i)] for i in range(1, f.n_in())}


def _reference_chunks(aircraft, chunk, compile, cache_dir, per_step, n_steps, parametric=False):
    """run(x, k0, m) of the mapaccum chunk (padded by repeating the last step)."""
    function = chunk_function(aircraft, chunk, compile, cache_dir, parametric)

    def run(x, k0, m):
        idx = np.minimum(np.arange(k0, k0 + chunk), n_steps - 1)
        out = function(x=x, **{name: value[idx].T for name, value in per_step.items()})
        return {name: np.array(value)[:, :m] for name, value in out.items()}
    return run


def _closed_reference_chunks(aircraft, compile, cache_dir, per_step, parametric, loop):
    """run(x, k0, m) of the reference step one step at a time, the node controls of each step from
    the closed loop (``controller.ClosedLoop.step_controls``) written into ``per_step``."""
    function = chunk_function(aircraft, 1, compile, cache_dir, parametric)

    def run(x, k0, m):
        outputs = []
        for k in range(k0, k0 + m):
            flown = loop.step_controls(0, x)
            for name, value in zip(loop.CONTROL_INPUTS, flown):
                per_step[name][k] = value
            out = function(x=x, **{name: value[k:k + 1].T for name, value in per_step.items()})
            x = np.array(out["x_next"]).ravel()
            outputs.append(out)
        return {name: np.hstack([np.array(o[name]) for o in outputs]) for name in outputs[0]}
    return run


def _fast_chunks(aircraft, cache_dir, per_step, parametric=False, loop=None):
    """run(x, k0, m) of the fast kernel, its Jacobian memory (and the closed ``loop``'s) carried
    from chunk to chunk."""
    from .fast_rollout import fast_kernel
    kernel = fast_kernel(aircraft, cache_dir, parametric)
    memory = kernel.new_memory(1)
    names = kernel.kernels.output_names

    def run(x, k0, m):
        outputs = kernel.rollout(np.asarray(x, float).reshape(1, -1),
                                 [value[None, k0:k0 + m] for value in per_step.values()], m, memory, loop=loop)
        return {name: out[0].T for name, out in zip(names, outputs)}
    return run


def rollout_aircraft(aircraft: Aircraft, x0, controls, n_steps: int, chunk: int = 1000, compile: bool = False,
                     cache_dir=None, progress: bool = False, health_tol: float = 1e-8,
                     t0: float = 0.0, kernel: str | None = None, inputs=None, parameters=None,
                     wind=None, controller=None) -> FlightTrajectory:
    """Simulate ``n_steps`` steps from x0 with node controls (N+3, 15) (see
    ``schedule.node_controls``).

    ``controller``: a ``controller.FeedbackController`` flown closed loop (its law inside the fast
    kernel's driver, or once per period in the reference loop) about its own reference
    (``controls`` must be None); the trajectory's controls are the flown ones.

    ``kernel``: "fast" (the default when ``compile``: the compiled chord-Newton driver of
    dynamics/fast_rollout.py) or "reference" (``mapaccum`` of the step, its CasADi rootfinder;
    compiled or not).  ``parameters`` (vector in ``aircraft.parameter_layout``, or a dict of
    overrides of the nominal one) and ``wind`` (the (N+1, 3) interval winds of
    ``wind.interval_winds``, or anything it takes) fly the parametric step
    (``aircraft.parametric``); None for both flies the baked step.  ``inputs``: further inputs of
    the step by name (``step_inputs``).
    Raises SimulationError at the first failed step with the trajectory up to it, and
    SimulationInterrupted (a KeyboardInterrupt) on Ctrl-C with the chunks finished before it.
    """
    x0 = np.asarray(x0, float).ravel()
    if x0.size != aircraft.state_layout.size:
        raise ValueError(f"x0 has {x0.size} entries, the state has {aircraft.state_layout.size}")
    loop = None
    if controller is not None:
        controller.check_aircraft(aircraft)
        if controls is not None:
            raise ValueError("a controller flies its own reference: pass controls=None")
        controls = controller.node_controls(n_steps)       # a copy: the flown controls are written into it
        loop = controller.start(x0, n_steps, cache_dir=cache_dir)
    controls = np.asarray(controls, float)
    if controls.shape != (n_steps + 3, CONTROLS.size):
        raise ValueError(f"controls must be ({n_steps + 3}, {CONTROLS.size}), got {controls.shape}")
    kernel = ("fast" if compile else "reference") if kernel is None else kernel
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    chunk = int(max(1, min(chunk, n_steps)))
    parametric = parameters is not None or wind is not None
    inputs = dict(inputs or {})
    if parametric:
        parameters = aircraft.parameters(parameters)
        winds = interval_winds(wind, n_steps, aircraft.h, t0)  # row j: wind of [t_{j-1}, t_j]
        inputs.update(parameters=parameters, wind_prev=winds[:n_steps].T, wind=winds[1:n_steps + 1].T)
    per_step = step_inputs(aircraft, controls, n_steps, inputs, parametric)
    run = None
    if kernel == "fast":
        try:
            run = _fast_chunks(aircraft, cache_dir, per_step, parametric, loop)
        except RuntimeError as error:  # no C compiler, or it failed
            warnings.warn(f"fast rollout unavailable ({error}); using the reference rollout", stacklevel=2)
    if run is None and loop is not None:
        run = _closed_reference_chunks(aircraft, compile, cache_dir, per_step, parametric, loop)
    elif run is None:
        run = _reference_chunks(aircraft, chunk, compile, cache_dir, per_step, n_steps, parametric)
    n_strips = aircraft.n_strips
    states = np.zeros((n_steps + 1, x0.size))
    alpha = np.zeros((n_steps, n_strips))
    speed = np.zeros((n_steps, n_strips))
    rate = np.zeros((n_steps, n_strips))
    states[0] = x0
    start = time.perf_counter()
    terminal = progress and sys.stderr.isatty()
    k0 = 0
    x = x0
    while k0 < n_steps:
        m = min(chunk, n_steps - k0)
        try:
            out = run(x, k0, m)
        except KeyboardInterrupt:
            if progress:
                print(file=sys.stderr)
            raise SimulationInterrupted(build_flight_trajectory(
                aircraft, states[:k0 + 1], controls[1:k0 + 2], alpha[:k0], speed[:k0], rate[:k0], t0,
                parameters), k0) from None
        X, H = out["x_next"], out["health"]
        states[k0 + 1:k0 + 1 + m] = X.T
        alpha[k0:k0 + m] = out["alpha"].T
        speed[k0:k0 + m] = out["U"].T
        rate[k0:k0 + m] = out["alpha_rate"].T
        try:
            vi.check_health(H, tol=health_tol, first_step=k0)
            if not np.all(np.isfinite(X)):
                bad = int(np.flatnonzero(~np.all(np.isfinite(X), axis=0))[0])
                raise RuntimeError(f"variational step {k0 + bad}: non-finite state")
        except RuntimeError as error:
            step = failed_step(H, X, health_tol, k0)
            traj = build_flight_trajectory(aircraft, states[:step + 1], controls[1:step + 2], alpha[:step],
                                           speed[:step], rate[:step], t0, parameters)
            raise SimulationError(f"simulation failed at step {step} (t = {t0 + step * aircraft.h:.6g} s): "
                                  f"{error}; the trajectory up to that step is kept", traj, step) from None
        x = X[:, -1]
        k0 += m
        if progress:
            _report_progress(k0, m, n_steps, time.perf_counter() - start, terminal)
    if progress and terminal:
        print(file=sys.stderr)
    return build_flight_trajectory(aircraft, states, controls[1:n_steps + 2], alpha, speed, rate, t0, parameters)


def _report_progress(k0: int, m: int, n_steps: int, elapsed: float, terminal: bool) -> None:
    """Progress on stderr after a chunk of ``m`` steps ending at ``k0``: on a terminal one line
    rewritten in place; in a log a line per tenth of the flight (no carriage returns)."""
    line = f"simulate: {100 * k0 / n_steps:5.1f}% ({k0}/{n_steps} steps, {k0 / max(elapsed, 1e-9):,.0f} steps/s)"
    if terminal:
        print("\r" + line, end="", file=sys.stderr, flush=True)
    elif k0 >= n_steps or (10 * k0) // n_steps > (10 * (k0 - m)) // n_steps:
        print(line, file=sys.stderr, flush=True)


def failed_step(H, X, tol, k0=0) -> int:
    """The first step (from k0) of a chunk whose health H (2, m) or states X (n_x, m) fail: the
    Newton residual above ``tol``, |phi| >= 1 or a non-finite state."""
    res, phi = H
    bad = ~(res <= tol) | ~(phi < 1.0) | ~np.all(np.isfinite(X), axis=0)
    return k0 + int(np.argmax(bad))


def simulate(aircraft: Aircraft, x0, schedule: ControlSchedule | None, duration: float, check_limits: bool = True,
             warn_alpha_range: bool = True, controller=None, **rollout_options) -> FlightTrajectory:
    """Roll out ``duration`` seconds under ``schedule`` (limits checked at every node); an
    AlphaRangeWarning per strip whose alpha leaves its section's valid range (also for the
    trajectory kept by a SimulationError).  ``controller`` (``controller.FeedbackController``):
    closed loop about ``schedule``, or about the controller's own reference when it is None
    (``rollout_aircraft``)."""
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration}")
    n_steps = int(round(duration / aircraft.h))
    if n_steps < 1:
        raise ValueError(f"duration {duration} s is shorter than one step h = {aircraft.h} s")
    if (schedule is None) == (controller is None):
        raise ValueError("simulate flies a schedule open loop or a controller (its own reference) closed "
                         "loop: pass one of schedule, controller (the other None)")
    controls = controller.node_controls(n_steps) if schedule is None else node_controls(schedule, n_steps, aircraft.h)
    if check_limits:   # a controller's reference may step (to its hold): its law limits the flown rates
        source = controller.source if schedule is None else schedule.source
        check_control_limits(aircraft, controls, aircraft.h * (np.arange(n_steps + 3) - 1), source,
                             surface_rates=schedule is not None)
    if controller is not None:
        rollout_options["controller"] = controller
        controls = None
    try:
        trajectory = rollout_aircraft(aircraft, x0, controls, n_steps, **rollout_options)
    except SimulationError as error:
        if warn_alpha_range and error.trajectory is not None:
            warn_alpha_range_excursions(alpha_range_excursions(error.trajectory, aircraft.strip_aerofoils))
        raise
    if warn_alpha_range:
        warn_alpha_range_excursions(alpha_range_excursions(trajectory, aircraft.strip_aerofoils))
    return trajectory

