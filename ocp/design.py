"""The manoeuvre designer: the multiple-shooting NLP of a :class:`~gkflight.ocp.manoeuvre.ManoeuvreSpec`
(docs/manoeuvres.md, "How the designer imposes a spec").

:func:`build_design` assembles, on the cobra's machinery (:mod:`gkflight.ocp.transcription`,
the channels and models of :mod:`gkflight.ocp.cobra`):

* the start: the level trim at the start speed and altitude (``ocp.trim.level_flight_start``),
  fixed as the first node with its controls;
* the model: the step restricted to symmetric flight for a symmetric spec (the longitudinal
  states, one aerodynamic state (p, Gamma) of each mirror pair: ``cobra.shooting_model``), every state for an
  asymmetric one (rudder or per-wing channels), with the GK delay homotopy's scale as the model
  parameter when the aircraft is GK;
* the channels of ``controls.channels`` (:func:`manoeuvre_channels`), within the case file's limits;
* state bounds (``[state_bounds]``, the altitude floor as the bound on r_down);
* events as node constraints at their interval nodes (:func:`~gkflight.ocp.design_quantities.event_rows`);
* path constraints as node constraints at every step (:mod:`gkflight.ocp.design_loads`; the
  wing joints' torque and power ``dynamics.actuator_energy.joint_node_function``);
* the terminal condition (:mod:`gkflight.ocp.design_terminal`) and the objective.

Today's cobra spec (``cases/manoeuvres/cobra.toml``) gives the NLP of ``build_cobra`` row for row.
The horizon is fixed: the step h is a constant of the aircraft's discrete step, so
``time.free_final_time`` is refused (SpecError), as is ``objective.tracking``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from gkflight.dynamics.actuator_energy import joint_node_function
from gkflight.dynamics.aircraft import CONTROLS, WING_SIDES, Aircraft, StateLayout
from gkflight.dynamics.layouts import ANGLE_NAMES, BASE_STATE_NAMES

from .cobra import (CobraProblem, aerodynamic_state_bounds, check_designable, control_effort, has_parametric_step,
                    pitch_of, shooting_model, surface_channel, symmetric_channels)
from .design_loads import hinge_force_function, load_factor_function, strip_alpha_function
from .design_quantities import ANGLE_QUANTITIES, event_rows, quantity_expression, quantity_function
from .design_terminal import terminal_rows
from .kernels import kernel_blocks_for
from .manoeuvre import ManoeuvreSpec
from .spec_file import SpecError
from .state_reduction import state_embedding
from .transcription import MultipleShooting, NodeConstraint
from .trim import level_flight_start

__all__ = ["DesignBuild", "DesignProblem", "build_design", "event_steps", "manoeuvre_channels"]


@dataclass(frozen=True)
class DesignProblem(CobraProblem):
    """A built design: a :class:`~gkflight.ocp.cobra.CobraProblem` (the same solve, guesses and
    strategies) whose ``spec`` is the :class:`ManoeuvreSpec`; ``event_steps`` {event name: steps}."""

    event_steps: dict = field(default_factory=dict)

    def initial_guess(self, delay_scale=None) -> np.ndarray:
        """A rollout of the trim controls from the start, each channel of ``spec.rollout_bias``
        offset by its bias (the trim rollout when there is none)."""
        if not self.spec.rollout_bias:
            return super().initial_guess(delay_scale)
        ms = self.transcription
        bias = {name: value if name == "throttle" else math.radians(value) for name, value in self.spec.rollout_bias}
        values = {ch.name: self.trim_control[target] + bias.get(ch.name, 0.0)
                  for ch in ms.channels for target, *_ in (ch.targets,)}
        return ms.initial_guess(self.x0[list(self.kept_states)], ms.coefficients_from_channels(values),
                                self.model_parameter(delay_scale))


def manoeuvre_channels(aircraft: Aircraft, names) -> list:
    """The channels of ``names`` (``controls.channels``): the cobra's symmetric channels
    (:func:`~gkflight.ocp.cobra.symmetric_channels`), one wing's joint as that channel on its
    wing alone, and the rudder (``surface_channel``: linear, within the fin's flap and rate limits)."""
    symmetric = {channel.name: channel for channel in symmetric_channels(aircraft)}
    out = []
    for name in names:
        if name in symmetric:
            out.append(symmetric[name])
        elif name == "rudder":
            out.append(surface_channel(aircraft, "rudder"))
        else:
            joint, side = name.rsplit("_", 1)
            both, i = symmetric[joint], WING_SIDES.index(side)
            out.append(replace(both, name=name, targets=(both.targets[i],), rate_targets=(both.rate_targets[i],)))
    return out


def event_steps(spec: ManoeuvreSpec, index: int) -> tuple:
    """The steps of event ``index``: the interval node nearest ``time_s``, or every interval node
    in ``window_s`` but the first node (the fixed start); SpecError when none is left."""
    event, timing = spec.events[index], spec.time
    M, interval = timing.steps_per_interval, timing.h_s * timing.steps_per_interval
    if event.time_s is not None:
        steps = (timing.node_step(event.time_s),)
    else:
        t0, t1 = event.window_s
        steps = tuple(i * M for i in range(timing.n_intervals + 1) if t0 - 1e-9 <= i * interval <= t1 + 1e-9)
    steps = tuple(k for k in steps if k > 0)
    if not steps:
        raise SpecError(spec.source, f"events[{index}].{'time_s' if event.time_s is not None else 'window_s'}",
                        "the event holds only at the first node, the fixed start trim")
    return steps


def _check_supported(spec: ManoeuvreSpec) -> None:
    for key, bad, reason in (
            ("time.free_final_time", spec.time.free_final_time,
             "the horizon is N M h with h a constant of the aircraft's discrete step; design a few "
             "horizons instead"),
            ("objective.tracking", spec.objective.tracking is not None, "tracking terms are not built yet"),
            ("start.flight_path_deg", spec.start.flight_path_deg != 0,
             "the designer and its 1 ms evaluation start from level trim")):
        if bad:
            raise SpecError(spec.source, key, f"not supported by the designer: {reason}")


def _state_bounds(spec: ManoeuvreSpec, aircraft: Aircraft, names: list) -> tuple:
    """(lower, upper, nominal) of every transcription state (as the cobra's: the aerodynamic states'
    ``cobra.aerodynamic_state_bounds``; the altitude floor on r_down)."""
    b = spec.state_bounds
    lower, upper, nominal = aerodynamic_state_bounds(aircraft, names, b.velocity_max_m_s)
    for j, name in enumerate(names):
        if name.startswith("q"):
            lower[j], upper[j] = -b.quaternion_max, b.quaternion_max
        elif name.startswith("v_"):
            lower[j], upper[j], nominal[j] = -b.velocity_max_m_s, b.velocity_max_m_s, spec.start.speed_m_s
        elif name.startswith("omega_"):
            lower[j], upper[j] = -b.omega_max_rad_s, b.omega_max_rad_s
        elif name.startswith("r_"):
            nominal[j] = 10.0
    if spec.path.altitude_min_m is not None:
        upper[names.index("r_down")] = -spec.path.altitude_min_m
    return lower, upper, nominal


def _event_constraints(spec: ManoeuvreSpec, n_x: int, embed) -> tuple:
    """(NodeConstraints, {name: steps}) of the events."""
    xs, cs = ca.SX.sym("x", n_x), ca.SX.sym("c", CONTROLS.size)
    constraints, steps = [], {}
    for i, event in enumerate(spec.events):
        rows, low, high = event_rows(event, embed(xs), not spec.asymmetric)
        steps[event.name] = event_steps(spec, i)
        constraints.append(NodeConstraint(event.name, ca.Function(event.name, [xs, cs], [rows]), low, high,
                                          steps=steps[event.name]))
    return constraints, steps


def _path_constraints(spec: ManoeuvreSpec, aircraft: Aircraft, n_x: int, embed, K: int) -> list:
    """NodeConstraints of ``[path]`` at every step 1..K (the hinge force at nodes 0..K-1)."""
    p, out = spec.path, []
    x, x_next = ca.SX.sym("x", n_x), ca.SX.sym("x_next", n_x)
    c_prev, c, c_next = (ca.SX.sym(name, CONTROLS.size) for name in ("c_prev", "c", "c_next"))
    steps = tuple(range(1, K + 1))
    if p.load_factor_min is not None or p.load_factor_max is not None:
        n = load_factor_function(aircraft)(embed(x), c_prev, c)
        out.append(NodeConstraint("load_factor", ca.Function("load_factor", [x, c_prev, c], [n]),
                                  -np.inf if p.load_factor_min is None else p.load_factor_min,
                                  np.inf if p.load_factor_max is None else p.load_factor_max, steps,
                                  control_offsets=(-1, 0)))
    if p.strip_alpha_deg is not None:
        alpha = strip_alpha_function(aircraft)(embed(x), c_prev, c)
        low, high = (math.radians(a) for a in p.strip_alpha_deg)
        out.append(NodeConstraint("strip_alpha", ca.Function("strip_alpha", [x, c_prev, c], [alpha]), low, high,
                                  steps, control_offsets=(-1, 0)))
    for name, band, quantity, scale in (("body_alpha", p.body_alpha_deg, "alpha", math.pi / 180),
                                        ("speed_band", p.speed_m_s, "speed", 1.0)):
        if band is not None:
            value = quantity_expression(quantity, embed(x), not spec.asymmetric)
            low, high = band
            out.append(NodeConstraint(name, ca.Function(name, [x, c], [value]), low * scale, high * scale, steps))
    if p.hinge_force_max_n is not None:
        squared = hinge_force_function(aircraft)(embed(x), embed(x_next), c_prev, c, c_next)
        out.append(NodeConstraint("hinge_force", ca.Function("hinge_force", [x, x_next, c_prev, c, c_next],
                                                             [squared]), -np.inf, p.hinge_force_max_n ** 2,
                                  tuple(range(K)), state_offsets=(0, 1), control_offsets=(-1, 0, 1)))
    return out + _joint_constraints(spec, aircraft, (x, x_next, c_prev, c, c_next), embed, K)


def _joint_constraints(spec: ManoeuvreSpec, aircraft: Aircraft, stencil: tuple, embed, K: int) -> list:
    """NodeConstraints |tau_j| <= limit and |P_j| <= limit of ``path.joint_torque_max_n_m`` and
    ``path.joint_power_max_w`` at nodes 0..K-1 (the hinge force's stencil), on both wings' joints."""
    limited = [(name, key, dict(limits)) for name, key in (("joint_torque", "joint_torque_max_n_m"),
                                                            ("joint_power", "joint_power_max_w"))
               if (limits := getattr(spec.path, key)) is not None]
    if not limited:
        return []
    x, x_next, c_prev, c, c_next = stencil
    try:
        node = joint_node_function(aircraft.config, aircraft.aero, aircraft.h)
    except ValueError as error:
        raise SpecError(spec.source, f"path.{limited[0][1]}", str(error)) from None
    values = dict(zip(("joint_torque", "joint_power"), node(embed(x), embed(x_next), c_prev, c, c_next)))
    out = []
    for name, _, limits in limited:
        rows = [ANGLE_NAMES.index(f"{joint}_{side}") for side in WING_SIDES for joint in limits]
        bound = np.array([limits[joint] for side in WING_SIDES for joint in limits])
        out.append(NodeConstraint(name, ca.Function(name, [x, x_next, c_prev, c, c_next], [values[name][rows]]),
                                  -bound, bound, tuple(range(K)), state_offsets=(0, 1), control_offsets=(-1, 0, 1)))
    return out


def _objective(spec: ManoeuvreSpec, x0_full: np.ndarray, embed, channels, K: int):
    """objective(view) of ``[objective]`` (docs/manoeuvres.md, "Objective"; the cobra's terms first)."""
    x0_rigid = x0_full[StateLayout.base]
    o, M = spec.objective, spec.time.steps_per_interval
    i_down = BASE_STATE_NAMES.index("r_down")
    sink_node = spec.time.node_step(o.sink_after_s)
    symmetric = not spec.asymmetric
    references = {name: (0.0 if spec.terminal.kind == "none" else float(quantity_function(name, symmetric)(x0_rigid)))
                  for name, _ in o.terminal}

    def objective(view):
        T = view.interval_duration
        x_end = embed(view.state(K))
        f = 0
        if o.altitude:
            f = o.altitude * (x_end[i_down] - x0_full[i_down]) ** 2
        if o.sink:
            after = [k for k in view.state_steps if k > sink_node and k % M == 0]
            f += o.sink * T * sum(embed(view.state(k))[BASE_STATE_NAMES.index("v_down")] ** 2 for k in after)
        for name, weight in o.terminal:
            scale = 180 / math.pi if name in ANGLE_QUANTITIES else 1.0
            f += weight * (scale * quantity_expression(name, x_end, symmetric) - references[name]) ** 2
        return f + o.effort * T * control_effort(view, channels, T)
    return objective


def build_design(aircraft: Aircraft, spec: ManoeuvreSpec, form: str = "residual", compile_kernels: bool = False,
                 delay_homotopy: bool | None = None, kernel_blocks=1, compile_flags=None,
                 mirror: bool = True) -> DesignProblem:
    """The NLP of ``spec`` on ``aircraft`` (module docstring); options as ``build_cobra``'s.
    SpecError (naming the key) for what the aircraft or the designer cannot do."""
    check_designable(aircraft)
    spec.check_aircraft(aircraft)
    _check_supported(spec)
    gk = aircraft.state_layout.n_p > 0
    delay_homotopy = (gk and has_parametric_step(aircraft)) if delay_homotopy is None else bool(delay_homotopy)
    if delay_homotopy and not (gk and has_parametric_step(aircraft)):
        raise ValueError("delay_homotopy needs GK aerodynamics and the aircraft's parametric step")
    layout = aircraft.state_layout
    x0, trim = level_flight_start(aircraft, spec.start.speed_m_s, altitude=spec.start.altitude_m)
    N, M = spec.time.n_intervals, spec.time.steps_per_interval
    K = N * M
    model, kept = shooting_model(aircraft, delay_homotopy, lateral=spec.asymmetric, mirror=mirror)
    embed = state_embedding(layout, kept)
    names = [layout.names[i] for i in kept]
    lower, upper, nominal = _state_bounds(spec, aircraft, names)
    channels = manoeuvre_channels(aircraft, spec.controls)
    constraints, steps = _event_constraints(spec, model.n_x, embed)
    constraints += _path_constraints(spec, aircraft, model.n_x, embed, K)
    extra = terminal_rows(spec, aircraft, model, kept, embed, channels, trim, x0, K, delay_homotopy)
    ms = MultipleShooting(model, channels, trim, N, M, form=form, x_initial=x0[list(kept)],
                          objective=_objective(spec, x0, embed, channels, K), constraints=constraints,
                          extra_constraints=extra, state_lower=lower, state_upper=upper, state_nominal=nominal,
                          fix_initial_controls=True, compile_kernels=compile_kernels, kernel_blocks=kernel_blocks,
                          compile_flags=compile_flags, model_parameter=[1.0] if delay_homotopy else None,
                          name=f"{spec.name}_gk" if gk else spec.name)
    pitch_step = next((min(steps[e.name]) for e in spec.events if e.quantity == "pitch"), K)
    trim_pitch = float(pitch_of(x0[layout.q]))
    return DesignProblem(aircraft, spec, ms, x0, trim, pitch_step, trim_pitch, kept, delay_homotopy, steps)


@dataclass(frozen=True)
class DesignBuild:
    """A picklable builder of a design (for the multistart's executors): the aircraft file, its
    strip counts (wing per side, tail, fin; None: the file's), the model and the spec file."""

    aircraft_file: str
    spec_file: str
    strips: tuple | None = None
    aero: str = "quasistatic"
    compile_kernels: bool = False

    def __call__(self) -> DesignProblem:
        from gkflight.dynamics.aircraft import build_aircraft
        from gkflight.dynamics.airframe import load_aircraft
        spec = ManoeuvreSpec.load(self.spec_file)
        config = load_aircraft(self.aircraft_file)
        if self.strips is not None:
            config = config.with_strips(*self.strips)
        return build_design(build_aircraft(config, aero=self.aero, h=spec.time.h_s), spec,
                            compile_kernels=self.compile_kernels,
                            kernel_blocks=kernel_blocks_for(self.aero, self.compile_kernels))
