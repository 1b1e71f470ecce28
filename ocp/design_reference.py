"""References to track: a design file's flight, a schedule's flight, the final trim (docs/tracking.md,
"The reference").

A design is tracked along this aircraft's own flight of its controls (the Hermite schedule
through the interval nodes, from the trim at the design's start), after the checks that the file
belongs to the aircraft.  A quasistatic design on a GK aircraft (the seed's comparison, closed
loop) is tracked along its quasistatic flight, each strip's separation at its quasistatic p0.
A design can also be tracked along its own states at this aircraft's step (``kind="design"``,
:func:`resampled_design`), and the hold after it faces its final track (:func:`turned`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import CONTROLS, Aircraft, build_aircraft
from gkflight.dynamics.schedule import ControlSchedule, node_controls
from gkflight.ocp.stability import ANGLE_CHANNELS
from gkflight.ocp.state_reduction import carried_states, embed_states, n_carried_rigid, saved_layout
from gkflight.ocp.trim import OperatingPoint, TrimError, trim

__all__ = ["REFERENCE_KINDS", "TRACK_ROUND_OFF", "DEFECT_TOL", "DesignError", "Reference", "reference_from_schedule", "design_strips",
           "load_design", "design_flight", "resampled_design", "quasistatic_design_reference", "final_trim", "turned", "angles_of"]

#: what a design is tracked along: this aircraft's own flight of its controls, or its own states
REFERENCE_KINDS = ("flight", "design")
TRACK_ROUND_OFF = 1e-12                 # rad: a final track this close to north is north
DEFECT_TOL = 1e-6                       # max |step(x_k) - x_{k+1}| of a design on its own aircraft


class DesignError(ValueError):
    """A design file that does not belong to the aircraft (names the file, the field, the step)."""


@dataclass(frozen=True)
class Reference:
    """A reference flight at the aircraft's step h: states x_0..x_K (K+1, n_x) and node controls
    at t_{-1}..t_{K+1} (K+3, 15); ``design_h`` the step of the design it came from (the default
    controller period), ``source`` where it came from."""

    states: np.ndarray
    controls: np.ndarray
    h: float
    design_h: float | None = None
    source: str = "<reference>"

    @property
    def steps(self) -> int:
        return self.states.shape[0] - 1


def reference_from_schedule(aircraft: Aircraft, x0, schedule: ControlSchedule, duration: float,
                            source: str | None = None, design_h: float | None = None,
                            compile: bool = False) -> Reference:
    """The open-loop flight of ``schedule`` from x0 (limits checked): the reference to track.
    ``compile``: flown by the compiled fast kernel (then a nominal closed-loop flight by that
    kernel is this flight to round-off; the reference rollout differs from it by the Newton
    tolerance, which the feedback would otherwise correct)."""
    trajectory = sim.simulate(aircraft, x0, schedule, duration, warn_alpha_range=False, compile=compile)
    controls = node_controls(schedule, trajectory.steps, aircraft.h)
    return Reference(trajectory.states, controls, aircraft.h, design_h, source or schedule.source)


def design_strips(config) -> tuple:
    return (config.wing.strips, config.horizontal_tail.strips, config.vertical_tail.strips)


def _check_design_defect(aircraft: Aircraft, states, controls, h: float, source: str) -> None:
    """DesignError unless the design's states satisfy the step of ``aircraft`` at the design's h."""
    twin = aircraft if abs(aircraft.h - h) <= 1e-15 else build_aircraft(
        aircraft.config, aero=aircraft.aero, h=h, newton_tol=aircraft.newton_tol, max_iter=aircraft.max_iter)
    K = states.shape[0] - 1
    stepped, _ = twin.step.map(K)(states[:-1].T, controls[:K].T, controls[1:K + 1].T, controls[2:K + 2].T)
    stepped = np.array(stepped).T
    defect = np.abs(stepped - states[1:])
    if not np.all(np.isfinite(defect)) or defect.max() > DEFECT_TOL:
        k, i = np.unravel_index(int(np.nanargmax(np.where(np.isfinite(defect), defect, np.inf))), defect.shape)
        raise DesignError(f"{source}: the design's states do not follow this aircraft's step (defect "
                          f"{defect[k, i]:.3g} in {aircraft.state_layout.names[i]} at step {k}); it was "
                          f"designed for another aircraft (mass, geometry, aerodynamics)")


def load_design(aircraft: Aircraft, path, check: bool = True, compile: bool = False,
                kind: str = "flight") -> Reference:
    """The reference of a design file (``solution.npz``: ``states``, ``controls``, ``h``,
    ``n_intervals``, ``steps_per_interval``, optional ``strips``; ``states`` in any carried layout,
    told by their count: :func:`~gkflight.ocp.state_reduction.saved_layout`): its controls as the Hermite
    schedule through the interval nodes, flown from this aircraft's trim at the design's start
    speed and altitude.  DesignError for a file of another strip count, aerodynamic model or
    aircraft (``check``: its strips must be this aircraft's and its states follow this aircraft's
    step at the design's h; ``check=False`` flies its controls on this aircraft all the same, a
    GK design of another strip count too: the reference is then this aircraft's own flight of
    the design's controls from its trim at the design's start speed and altitude); with ``check``
    a quasistatic design on a GK aircraft: :func:`quasistatic_design_reference`; ``compile`` as
    :func:`reference_from_schedule`.  ``kind`` "design" (REFERENCE_KINDS): the design's own states
    at this aircraft's step instead of its flight (:func:`resampled_design`; needs ``check``)."""
    if kind not in REFERENCE_KINDS:
        raise ValueError(f"reference kind must be one of {', '.join(map(repr, REFERENCE_KINDS))}, got {kind!r}")
    if kind == "design" and not check:
        raise ValueError(f"{path}: a reference of the design's own states needs its checks (check=True)")
    source = str(path)
    with np.load(path) as data:
        missing = [k for k in ("states", "controls", "h", "n_intervals", "steps_per_interval") if k not in data.files]
        if missing:
            raise DesignError(f"{source}: not a design file (missing {', '.join(missing)})")
        states, controls = np.asarray(data["states"], float), np.asarray(data["controls"], float)
        h, N, M = float(data["h"]), int(data["n_intervals"]), int(data["steps_per_interval"])
        strips = tuple(int(v) for v in data["strips"]) if "strips" in data.files else None
        delay_scale = np.asarray(data["model_parameter"], float) if "model_parameter" in data.files else None
    if check and strips is not None and strips != design_strips(aircraft.config):
        raise DesignError(f"{source}: field strips = {strips} (wing per side, horizontal tail, vertical tail); "
                          f"this aircraft has {design_strips(aircraft.config)}")
    layout, K = aircraft.state_layout, N * M
    symmetric = carried_states(layout, lateral=False)
    n_rigid = n_carried_rigid(layout, symmetric)
    if check and aircraft.aero == "gk" and states.shape == (K + 1, n_rigid):
        return quasistatic_design_reference(aircraft, path, check, compile, kind)
    kept = saved_layout(layout, states.shape[1]) if states.ndim == 2 else None   # by its state count
    if not check and strips is not None and states.ndim == 2 and states.shape[0] == K + 1 \
            and states.shape[1] >= n_rigid and aircraft.aero == "gk":
        states = states[:, :n_rigid]         # another strip count: its rigid-body states (speed, altitude)
        kept = symmetric[:n_rigid]
    if kept is None or states.shape[0] != K + 1:
        raise DesignError(f"{source}: field states has shape {states.shape}; aero={aircraft.aero!r} with "
                          f"{layout.n_p} GK states needs ({K + 1}, {len(symmetric)})")
    if controls.shape != (K + 3, CONTROLS.size):
        raise DesignError(f"{source}: field controls has shape {controls.shape}, expected ({K + 3}, {CONTROLS.size})")
    if delay_scale is not None and delay_scale.size and not np.allclose(delay_scale, 1.0):
        raise DesignError(f"{source}: field model_parameter = {delay_scale.tolist()}: designed at a GK delay "
                          f"scale other than 1 (an unfinished homotopy step)")
    full = embed_states(layout, kept, states)
    if check:
        _check_design_defect(aircraft, full, controls, h, source)
    if kind == "design":
        return resampled_design(aircraft, full, controls, h, M, source)
    return design_flight(aircraft, full, controls, h, M, source, compile)


def design_flight(aircraft: Aircraft, states, controls, h: float, M: int, source: str = "<design>",
                  compile: bool = False) -> Reference:
    """This aircraft's flight of a design's controls (states x_0..x_K and node controls at step h, M
    steps an interval): the Hermite schedule through the interval nodes, flown from this aircraft's
    trim at the design's start (:func:`reference_from_schedule`, ``compile`` as there)."""
    K = states.shape[0] - 1
    schedule = _node_schedule(controls, h, K // M, M, source)
    start = _start_trim(aircraft, states, controls)
    return reference_from_schedule(aircraft, start.state, schedule, K * h, source, design_h=h, compile=compile)


def _node_schedule(controls, h: float, N: int, M: int, source: str) -> ControlSchedule:
    """The designed controls as the Hermite schedule through the interval nodes (as designed)."""
    nodes = M * np.arange(N + 1)
    return ControlSchedule.from_node_controls(h * nodes, controls[nodes + 1], "hermite", source=source)


def _start_trim(aircraft: Aircraft, states, controls) -> OperatingPoint:
    """This aircraft's trim at the design's start speed, altitude and wing angles."""
    layout = aircraft.state_layout
    return trim(aircraft, float(np.linalg.norm(states[0, layout.v])), fixed=angles_of(controls[1]),
                altitude=-float(states[0, layout.index("r_down")]))


def resampled_design(aircraft: Aircraft, states, controls, h: float, M: int, source: str = "<design>") -> Reference:
    """A design's own states x_0..x_K at step h (every state of this aircraft) as a reference at this
    aircraft's step h' (h / h' whole): r and q linear in time between the design's nodes t_k = k h
    (q normalised), the staggered states (v, omega and the aerodynamic states, over [t_{k-1}, t_k])
    linear between their midpoints t_k - h / 2; the controls the schedule through the interval nodes
    at h'; the first state this aircraft's trim.  Unlike the flight of the controls at h' it does not
    drift from the design where the manoeuvre is unstable: the feedback corrects the step's
    difference instead (docs/tracking.md, "The reference")."""
    layout = aircraft.state_layout
    ratio = h / aircraft.h
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise DesignError(f"{source}: the design's step h = {h:g} s is not a whole multiple of the aircraft's "
                          f"{aircraft.h:g} s")
    K, fine = states.shape[0] - 1, int(round(ratio)) * (states.shape[0] - 1)
    N = K // M
    t, t_design = aircraft.h * np.arange(fine + 1), h * np.arange(K + 1)
    staggered = np.zeros(layout.size, bool)
    staggered[layout.v], staggered[layout.omega], staggered[layout.gk] = True, True, True
    out = np.empty((fine + 1, layout.size))
    for i in range(layout.size):
        half, half_design = (0.5 * aircraft.h, 0.5 * h) if staggered[i] else (0.0, 0.0)
        out[:, i] = np.interp(t - half, t_design - half_design, states[:, i])
    out[:, layout.q] /= np.linalg.norm(out[:, layout.q], axis=1, keepdims=True)
    out[:, layout.p] = np.clip(out[:, layout.p], 0.0, 1.0)
    out[0] = _start_trim(aircraft, states, controls).state
    node = node_controls(_node_schedule(controls, h, N, M, source), fine, aircraft.h)
    return Reference(out, node, aircraft.h, h, f"{source} (its states at {aircraft.h:g} s)")


def final_trim(aircraft: Aircraft, reference: Reference, guess: dict | None = None) -> OperatingPoint:
    """Level trim at the reference's final speed and altitude (pitch, elevator, throttle free),
    turned to the reference's final track: the hold after the manoeuvre.  Wing angles: the
    reference's final ones if a trim exists there, else its initial ones (a design that ends with
    its wings still moving).  ``guess``: ``trim``'s (start values of the free variables, Newton's
    method from them first)."""
    layout = aircraft.state_layout
    x = reference.states[-1]
    speed, altitude = float(np.linalg.norm(x[layout.v])), -float(x[layout.index("r_down")])
    final, start = (reference.controls[row] for row in (-2, 1))     # nodes K and 0
    track = float(np.arctan2(x[layout.index("v_east")], x[layout.index("v_north")]))
    try:
        point = trim(aircraft, speed, fixed=angles_of(final), altitude=altitude, guess=guess)
    except TrimError:
        point = trim(aircraft, speed, fixed=angles_of(start), altitude=altitude, guess=guess)
    return turned(aircraft, point, track)


def turned(aircraft: Aircraft, point: OperatingPoint, yaw: float) -> OperatingPoint:
    """``point`` (straight flight north) turned by ``yaw`` (rad) about the down axis: the same fixed
    point of the step, which does not depend on heading, flying along track ``yaw``.  A hold that
    faces north after a reversal would be a 180 deg attitude error to the tracker.  A yaw within
    TRACK_ROUND_OFF of 0 is north: the round-off track of symmetric flight, whose exact symmetry the
    hold's gains keep (a turn by 1e-18 rad moves a lateral gain of 1e-13 to 2e-8)."""
    if abs(yaw) <= TRACK_ROUND_OFF:
        return point
    layout = aircraft.state_layout
    q_yaw = np.asarray(quat.from_euler(yaw, 0.0, 0.0), float).ravel()
    state = point.state.copy()
    state[layout.q] = np.asarray(quat.multiply(q_yaw, state[layout.q]), float).ravel()
    for part in (layout.r, layout.v):             # inertial vectors; omega and p are body quantities
        state[part] = np.asarray(quat.rotate(q_yaw, state[part]), float).ravel()
    return dataclasses.replace(point, state=state)


def angles_of(control) -> dict:
    return {name: float(control[CONTROLS.index(name)]) for name in ANGLE_CHANNELS}


def quasistatic_design_reference(aircraft: Aircraft, path, check: bool = True, compile: bool = False,
                                 kind: str = "flight") -> Reference:
    """A quasistatic design tracked by a GK ``aircraft``: the design's flight on this aircraft's
    quasistatic twin (same case file, strips and h; ``check``/``compile``/``kind`` as :func:`load_design`)
    with each strip's separation at its quasistatic p0 over each step's interval (p_0 the GK
    trim's, which equals the quasistatic trim's rigid state).  The reference is not a GK flight:
    the feedback has to make the lagging aircraft fly the quasistatic manoeuvre."""
    layout = aircraft.state_layout
    if any(name.startswith("lag:") for name in layout.names):
        raise DesignError(f"{path}: a quasistatic design on an aircraft with a lagged GK drive (gk_drive) "
                          f"is not supported")
    twin = build_aircraft(aircraft.config, aero="quasistatic", h=aircraft.h, newton_tol=aircraft.newton_tol,
                          max_iter=aircraft.max_iter)
    flight = load_design(twin, path, check=check, compile=compile, kind=kind)   # its strips and states checked
    K, C = flight.steps, flight.controls
    full = np.zeros((K + 1, layout.size))
    full[:, [layout.index(name) for name in twin.state_layout.names]] = flight.states
    p = np.array(aircraft.p0_of_interval.map(K + 1)(full.T, C[:-2].T, C[1:-1].T)).T
    start = trim(aircraft, float(np.linalg.norm(full[0, layout.v])), fixed=angles_of(C[1]),
                 altitude=-float(full[0, layout.index("r_down")]))
    full[:, layout.gk] = p            # the aerodynamic states at rest (p0; with the unsteady lifting line, Gamma)
    full[:, layout.p] = np.clip(full[:, layout.p], 0.0, 1.0)
    full[0] = start.state
    return Reference(full, C, aircraft.h, flight.design_h,
                     f"{path} (its quasistatic flight, each strip's separation at p0 along it)")
