"""Builders of the aircraft's CasADi Functions over one ``aero_model.AeroModel``: the force
callback of the variational step, the interval Functions, the GK update, the step and rollout
step, the residual form (defect), the strip kinematics and the centre of mass; baked (case-file
numbers, still air) or parametric (``ExtraInputs``: parameters and winds as inputs).
Equations: ``gkflight.dynamics.aircraft`` module docstring and docs/aircraft.md.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca

from . import quaternion as quat
from . import variational as vi
from .aero_model import AeroModel
from .airframe import AircraftConfig
from .induced import check_circulation_lag
from .layouts import CONTROLS, StateLayout, StepInputLayout
from .multibody import Multibody
from .parameters import ParameterLayout
from .wind import WIND_SIZE

__all__ = ["ExtraInputs", "ParametricFunctions", "build_functions", "kinematics_function"]


@dataclass(frozen=True)
class ExtraInputs:
    """The parametric Functions' extra inputs: symbols of the parameter vector
    (``ParameterLayout``) and of the inertial winds of [t_{k-1}, t_k] and [t_k, t_{k+1}];
    ``layout`` None for the baked Functions (case-file numbers, still air: no extra inputs)."""

    layout: ParameterLayout | None = None
    parameters: object = None
    wind_prev: object = None
    wind: object = None

    @classmethod
    def symbols(cls, layout: ParameterLayout | None, kind=ca.SX) -> "ExtraInputs":
        if layout is None:
            return cls()
        return cls(layout, kind.sym("parameters", layout.size), kind.sym("wind_prev", WIND_SIZE),
                   kind.sym("wind", WIND_SIZE))

    @property
    def parametric(self) -> bool:
        return self.layout is not None

    def args(self, *names) -> list:
        """The symbols ``names`` (of parameters, wind_prev, wind) as a Function's inputs."""
        return [getattr(self, n) for n in names] if self.parametric else []

    def names(self, *names) -> list:
        return list(names) if self.parametric else []

    def mass(self):
        """The mass block of the parameters (None: the multibody's own numbers)."""
        return self.parameters[self.layout.mass] if self.parametric else None

    def model(self, model: "AeroModel", wind_name: str) -> "AeroModel":
        """``model`` with the sections' layout entries from the parameters and the wind
        ``wind_name`` (wind_prev or wind) of its interval."""
        if not self.parametric:
            return model
        return dataclasses.replace(model, strips=self.layout.aerofoils(model.strips, self.parameters),
                                   wind=getattr(self, wind_name))

    def from_step_input(self, u, inputs: StepInputLayout) -> "ExtraInputs":
        """The same inputs as seen inside the variational step (slices of its u)."""
        if not self.parametric:
            return self
        return ExtraInputs(self.layout, u[inputs.parameters], u[inputs.wind_prev], u[inputs.wind])

    def thetas(self, c_prev, c_k, c_next):
        """thetas of the variational step: per node theta = [joint angles, rates, mass parameters]."""
        parts = [c[CONTROLS.joints] for c in (c_prev, c_k, c_next)]
        if self.parametric:
            parts = [ca.vertcat(p, self.mass()) for p in parts]
        return ca.vertcat(*parts)

    def keywords(self, *names) -> dict:
        """{name: symbol} for calling a parametric Function (the interval's wind as ``wind``)."""
        if not self.parametric:
            return {}
        out = {"parameters": self.parameters}
        for name in names:
            out["wind"] = getattr(self, name)
        return out



# ----------------------------------------------------------------------------------------
# builders of the aircraft's Functions
# ----------------------------------------------------------------------------------------
def _interval_inputs(model: AeroModel, inputs: StepInputLayout, extra: ExtraInputs, interval: vi.Interval):
    """(model seen, flow, surfaces, p_values) of an interval of the variational step; the current
    interval [t_k, t_{k+1}] is loaded with p_{k+1/2} from the GK update at its (unknown) half-step
    velocities, the previous one with the state's p_{k-1/2}."""
    gk = model.aero == "gk"
    u = interval.u
    s_prev, s_k, s_next = u[inputs.surfaces_prev], u[inputs.surfaces], u[inputs.surfaces_next]
    p_prev = ca.vertsplit(u[inputs.p])
    seen = extra.from_step_input(u, inputs).model(model, "wind" if interval.current else "wind_prev")
    flow = seen.flow(interval.q_a, interval.q_b, interval.v, interval.omega, interval.theta_a, interval.theta_b)
    if interval.current:
        surfaces = 0.5 * (s_k + s_next)
        p_values = seen.p_next(flow, p_prev, ca.vertsplit(u[inputs.alpha_prev]),
                               ca.vertsplit(u[inputs.airspeed_prev]), ca.vertsplit(u[inputs.lag])) if gk else None
    else:
        surfaces = 0.5 * (s_prev + s_k)
        p_values = p_prev if gk else None
    return seen, flow, surfaces, p_values


def _force_callback(model: AeroModel, inputs: StepInputLayout, extra: ExtraInputs):
    """Force callback of the variational step (``variational.ForceCallback``): the loads of an
    interval (strip theory)."""

    def force(interval: vi.Interval):
        seen, flow, surfaces, p_values = _interval_inputs(model, inputs, extra, interval)
        f_body, torque, _, _ = seen.loads(flow, surfaces, p_values)
        return quat.rotate(flow.q_mid, f_body), torque

    return force


@dataclass(frozen=True)
class _InducedCallbacks:
    """Callbacks of a step with the lifting line and/or added mass (``dynamics/induced.py``): the
    Newton unknowns gain the circulations of both intervals as offsets from strip theory's
    (``induced.strip_circulation`` at the state's p: the zero guess is strip theory), z = [v, omega,
    Gamma_{k-1/2} - Gamma_strip, Gamma_{k+1/2} - Gamma_strip], and the node t_k gains the
    added-mass load."""

    force: object
    extra_residual: object
    node_force: object
    n_extra: int


class _IntervalInputs(NamedTuple):
    """The inputs of an interval's loads in a step with the lifting line and/or added mass."""

    seen: AeroModel
    flow: object
    surfaces: object
    p_values: object
    effective: object
    influence: object = None  # the lifting line's influence of the step (at the node t_k)
    gamma_next: object = None  # the unsteady lifting line's Gamma_{k+1/2} (from the previous interval)


def _lifting_line_interval(model: AeroModel, inputs: StepInputLayout, extra: ExtraInputs, interval: vi.Interval,
                           before: _IntervalInputs | None = None) -> _IntervalInputs:
    """The loads' inputs of an interval of a step; ``before``: those of the previous interval, for
    the current one.

    With the lifting line the circulations are strip theory's at the state's p_{k-1/2} plus the
    step's offsets; with the unsteady lifting line the state's Gamma_{k-1/2} (previous interval) and
    its relaxed Gamma_{k+1/2} (current: ``induced.relaxed_circulation``, explicit).  Both intervals
    see the influence of the strip geometry at the node t_k (built once per step, with the previous
    interval); with GK the current interval's p_{k+1/2} is the GK update driven by the
    effective angles and airspeeds of both intervals (docs/aero_extensions.md, "Separation state").
    """
    n = model.n_circulations
    gk = model.aero == "gk"
    seen, flow, surfaces, p_values = _interval_inputs(model, inputs, extra, interval)
    effective = at = gamma_next = None
    if n:
        at = before.influence if before is not None else seen.node_influence(interval.theta_b)
        p_state = ca.vertsplit(interval.u[inputs.p]) if gk else seen.p0(flow)
        if model.unsteady:
            gamma = before.gamma_next if interval.current else interval.u[inputs.gamma]
        else:
            offset = interval.extra[n:] if interval.current else interval.extra[:n]
            gamma = seen.strip_circulation(flow, surfaces, p_state) + offset
        effective = seen.effective(flow, gamma, at)
        p_values = p_state
        if gk and interval.current:
            p_values = seen.p_next(effective, p_state, before.effective.alpha, before.effective.airspeed)
        if model.unsteady and not interval.current:
            gamma_next = seen.relaxed_circulation(effective, surfaces, p_values)
    return _IntervalInputs(seen, flow, surfaces, p_values, effective, at, gamma_next)


def _induced_callbacks(model: AeroModel, inputs: StepInputLayout, extra: ExtraInputs) -> _InducedCallbacks:
    n = model.n_circulations if model.lifting_line else 0  # the unsteady lifting line adds no unknowns
    built = {}  # (id(u), current) -> the interval's inputs: each interval's flow is built once
    alive = []  # the intervals seen, kept so that their ids stay unique

    def prepared(interval):
        key = (id(interval.u), interval.current)
        if key not in built:
            before = None
            if interval.current:
                before = built.get((id(interval.u), False))
                if before is None:
                    raise RuntimeError("the step's callbacks saw the current interval before the previous one")
            alive.append(interval)
            built[key] = _lifting_line_interval(model, inputs, extra, interval, before)
        return built[key]

    def force(interval):
        seen, flow, surfaces, p_values, effective, _, _ = prepared(interval)
        f_body, torque, _, _ = seen.loads(flow, surfaces, p_values, effective)
        return quat.rotate(flow.q_mid, f_body), torque

    def extra_residual(previous, current):
        # rows scaled by h (m^2: about the momentum rows' N s per m^2/s of circulation), so that
        # the Newton solve's one tolerance asks the same relative accuracy of both
        rows = []
        for interval in (previous, current):
            seen, _, surfaces, p_values, effective, _, _ = prepared(interval)
            rows.append(interval.h * seen.circulation_residual(effective, surfaces, p_values))
        return ca.vertcat(*rows)

    def node_force(previous, current):
        before = prepared(previous)
        f_body, torque = before.seen.node_loads(before.flow, prepared(current).flow)
        return quat.rotate(current.q_a, f_body), torque

    return _InducedCallbacks(force, extra_residual if n else None, node_force if model.added_mass else None, 2 * n)


def _effective_separation_function(model: AeroModel, layout: StateLayout, inputs: StepInputLayout,
                                   extra: ExtraInputs) -> ca.Function:
    """p_next(x, x_next[base], c_prev, c, c_next, circulations[, parameters, wind_prev, wind]): the
    lifting line step's p_{k+1/2}, the GK update at the effective angles (``_lifting_line_interval``),
    from the step's solved circulation offsets (its output ``z``); with the unsteady lifting line
    (no offsets) the state's tail after ``base``: p_{k+1/2} (GK) and the relaxed Gamma_{k+1/2}."""
    x = ca.SX.sym("x", layout.size)
    base_next = ca.SX.sym("x_next", layout.base.stop)
    c_prev, c_k, c_next = (ca.SX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    offsets = ca.SX.sym("circulations", 2 * model.n_circulations if model.lifting_line else 0)
    h = model.h
    r, q, v, omega = x[layout.r], x[layout.q], x[layout.v], x[layout.omega]
    q_prev = quat.multiply(q, quat.conjugate(quat.increment(h * omega / 2)))
    zeros = ca.SX.zeros(inputs.n_p)  # the GK node inputs of u are not used by the effective update
    u = inputs.pack(c_prev, c_k, c_next, x[layout.p], zeros, zeros, extra, x[layout.lag], x[layout.gamma])
    theta = extra.thetas(c_prev, c_k, c_next)
    size = theta.numel() // 3
    theta_prev, theta_k, theta_next = ca.vertsplit(theta, [0, size, 2 * size, 3 * size])
    previous = vi.Interval(r - h * v, q_prev, r, q, v, omega, theta_prev, theta_k, u, offsets, h, False)
    current = vi.Interval(r, q, base_next[layout.r], base_next[layout.q], base_next[layout.v],
                          base_next[layout.omega], theta_k, theta_next, u, offsets, h, True)
    before = _lifting_line_interval(model, inputs, extra, previous)
    p_next = _lifting_line_interval(model, inputs, extra, current, before).p_values if layout.n_p else []
    tail = ca.vertcat(*p_next, before.gamma_next) if model.unsteady else ca.vertcat(*p_next)
    names = ["x", "x_next", "c_prev", "c", "c_next", "circulations"] + extra.names("parameters", "wind_prev", "wind")
    return ca.Function("effective_separation", [x, base_next, c_prev, c_k, c_next, offsets]
                       + extra.args("parameters", "wind_prev", "wind"), [tail], names,
                       ["gk_next" if model.unsteady else "p_next"])


def _interval_functions(model: AeroModel, multibody: Multibody, layout: StateLayout, extra: ExtraInputs):
    """(interval, alpha_prev, p0_of_interval) Functions of (x, c_prev, c[, parameters, wind]): the
    interval [t_{k-1}, t_k] described by x_k (g_{k-1} reconstructed from the state's velocities);
    p0_of_interval gives the GK states at rest in that flow (``layout.gk``: p0, then x = alpha of
    the lagged strips)."""
    x = ca.SX.sym("x", layout.size)
    c_prev = ca.SX.sym("c_prev", CONTROLS.size)
    c_k = ca.SX.sym("c", CONTROLS.size)
    model = extra.model(model, "wind")
    r, q, v, omega = x[layout.r], x[layout.q], x[layout.v], x[layout.omega]
    q_prev = quat.multiply(q, quat.conjugate(quat.increment(model.h * omega / 2)))
    r_prev = r - model.h * v
    th_a, th_b = c_prev[CONTROLS.joints], c_k[CONTROLS.joints]
    flow = model.flow(q_prev, q, v, omega, th_a, th_b)
    surfaces = 0.5 * (c_prev[CONTROLS.surfaces] + c_k[CONTROLS.surfaces])
    p_values = ca.vertsplit(x[layout.p]) if layout.n_p else None
    effective = gamma = None
    if model.n_circulations:
        at = model.node_influence(th_b)  # as the step's previous interval: the geometry at t_k
        gamma = x[layout.gamma] if model.unsteady else ca.SX.sym("gamma", model.n_circulations)
        p_values = model.p0(flow) if p_values is None else p_values
        effective = model.effective(flow, gamma, at)
    f_body, torque, aero_power, thrust_power = model.loads(flow, surfaces, p_values, effective)
    # mechanical energy at the interval midpoint: T from the gravity-free Lagrangian
    mb_free = dataclasses.replace(multibody, gravity=0.0)
    th_mid = 0.5 * (th_a + th_b)
    r_mid, q_mid = 0.5 * (r + r_prev), flow.q_mid
    kinetic = mb_free.lagrangian_expression(r_mid, q_mid, v, omega, th_mid, extra.mass())
    lagrangian = multibody.lagrangian_expression(r_mid, q_mid, v, omega, th_mid, extra.mass())
    energy = 2 * kinetic - lagrangian
    alpha = ca.vertcat(*flow.alpha)
    args = [x, c_prev, c_k] + extra.args("parameters", "wind")
    names_in = ["x", "c_prev", "c"] + extra.names("parameters", "wind")
    outputs = [alpha, ca.vertcat(*flow.airspeed), f_body, torque, aero_power, thrust_power, energy]
    names_out = ["alpha", "U", "force_body", "torque_body", "aero_power", "thrust_power", "energy"]
    if gamma is None or model.unsteady:  # the unsteady lifting line: the state's circulations
        interval_fn = ca.Function("aircraft_interval", args, outputs, names_in, names_out)
    else:
        residual = model.circulation_residual(effective, surfaces, p_values)
        interval_fn = _solved_interval_function(args, names_in, gamma, residual, outputs, names_out)
    alpha_prev_fn = ca.Function("alpha_prev", args, [alpha, ca.vertcat(*flow.airspeed)], names_in, ["alpha", "U"])
    if (model.lifting_line and layout.n_p and not layout.n_lag) or model.unsteady:
        # steady GK flight: p = p0 of the effective angle, with the circulations solved at that p
        # (quasistatic: p0 of the geometric angle); the unsteady lifting line's state adds them
        gamma = ca.SX.sym("gamma", model.n_circulations)
        effective = model.effective(flow, gamma, at)
        separation = model.p0(effective) if layout.n_p else model.p0(flow)
        residual = model.circulation_residual(effective, surfaces, separation)
        rest = ca.vertcat(*separation) if layout.n_p else ca.SX(0, 1)
        p0_fn = _solved_interval_function(args, names_in, gamma, residual,
                                          [ca.vertcat(rest, gamma) if model.unsteady else rest], ["p0"],
                                          "p0_of_interval")
    else:
        rest = model.p0(flow) + (model.lag_rest(flow) if layout.n_lag else [])  # the GK states at rest
        p0_fn = ca.Function("p0_of_interval", args, [ca.vertcat(*rest)], names_in, ["p0"])
    return interval_fn, alpha_prev_fn, p0_fn


def _solved_interval_function(args, names_in, gamma, residual, outputs, names_out,
                              name: str = "aircraft_interval") -> ca.Function:
    """An interval Function with the lifting line (aircraft_interval, p0_of_interval): the
    circulations of the interval from a Newton rootfinder on their residual (exact derivatives by
    the implicit-function theorem), started from strip theory (Gamma = 1/2 U c c_l at the geometric
    angle: minus the residual at Gamma = 0)."""
    zero = ca.substitute(residual, gamma, ca.SX.zeros(gamma.numel()))
    guess = ca.Function("circulation_guess", args, [-zero])
    equations = ca.Function("circulation_residual", [gamma, ca.vertcat(*[ca.vec(a) for a in args])],
                            [residual])
    solver = ca.rootfinder("interval_circulation", "newton", equations, {"abstol": 1e-13, "max_iter": 50,
                                                                         "error_on_fail": False})
    values = ca.Function("interval_at_circulation", [gamma] + args, outputs)
    mx = [ca.MX.sym(name, a.sparsity()) for name, a in zip(names_in, args)]
    solved = solver(guess(*mx), ca.vertcat(*[ca.vec(a) for a in mx]))
    return ca.Function(name, mx, values.call([solved] + mx), names_in, names_out)


def _gk_update_function(model: AeroModel, layout: StateLayout, extra: ExtraInputs) -> ca.Function:
    """new_interval(x_k, x_next[base], c_k, c_next, alpha_prev, U_prev[, parameters, wind]) -> (p_next,
    alpha, U, alpha_rate, gk_next): the GK update p_{k-1/2} -> p_{k+1/2} and the strip flow of
    [t_k, t_{k+1}] seen from (x_k, x_{k+1}); alpha_prev, U_prev: the flow of [t_{k-1}, t_k]; gk_next
    the state's GK entries (``layout.gk``: p_next, then the lagged angles)."""
    x = ca.SX.sym("x", layout.size)
    base_next = ca.SX.sym("x_next", layout.base.stop)
    c_k = ca.SX.sym("c", CONTROLS.size)
    c_next = ca.SX.sym("c_next", CONTROLS.size)
    alpha_prev = ca.SX.sym("alpha_prev", model.n_strips)
    airspeed_prev = ca.SX.sym("U_prev", model.n_strips)
    model = extra.model(model, "wind")
    flow = model.flow(x[layout.q], base_next[layout.q], base_next[layout.v], base_next[layout.omega],
                      c_k[CONTROLS.joints], c_next[CONTROLS.joints])
    # the same alpha_dot feeds the GK update and the trajectory output
    rates = model.alpha_rates(flow, ca.vertsplit(alpha_prev))
    p_list, lag_list = (model.gk_next(flow, ca.vertsplit(x[layout.p]), ca.vertsplit(alpha_prev),
                                      ca.vertsplit(airspeed_prev), ca.vertsplit(x[layout.lag]))
                        if layout.n_p else ([], []))
    p_next = ca.vertcat(*p_list) if layout.n_p else ca.SX.zeros(0)
    gk_next = ca.vertcat(p_next, *lag_list)
    return ca.Function("new_interval",
                       [x, base_next, c_k, c_next, alpha_prev, airspeed_prev] + extra.args("parameters", "wind"),
                       [p_next, ca.vertcat(*flow.alpha), ca.vertcat(*flow.airspeed), ca.vertcat(*rates), gk_next],
                       ["x", "x_next", "c", "c_next", "alpha_prev", "U_prev"] + extra.names("parameters", "wind"),
                       ["p_next", "alpha", "U", "alpha_rate", "gk_next"])


def _step_functions(layout: StateLayout, inputs: StepInputLayout, integrator_step: vi.Step,
                    alpha_prev_fn: ca.Function, new_fn: ca.Function, parameter_layout: ParameterLayout | None,
                    separation_fn: ca.Function | None = None):
    """(step, rollout_step) MX Functions: the variational step of the 13 rigid-body entries
    composed with the GK update of p (see the module docstring); ``separation_fn``: the lifting
    line's GK update at the effective angles (``_effective_separation_function``), instead of
    ``new_fn``'s p_next."""
    x = ca.MX.sym("x", layout.size)
    c_prev, c_k, c_next = (ca.MX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    extra = ExtraInputs.symbols(parameter_layout, ca.MX)
    previous = alpha_prev_fn(x=x, c_prev=c_prev, c=c_k, **extra.keywords("wind_prev"))
    alpha_prev, airspeed_prev = previous["alpha"], previous["U"]
    u = inputs.pack(c_prev, c_k, c_next, x[layout.p], alpha_prev, airspeed_prev, extra, x[layout.lag],
                    x[layout.gamma])
    rigid = integrator_step.function(x=x[layout.base], thetas=extra.thetas(c_prev, c_k, c_next), u=u)
    new = new_fn(x=x, x_next=rigid["x_next"], c=c_k, c_next=c_next, alpha_prev=alpha_prev, U_prev=airspeed_prev,
                 **extra.keywords("wind"))
    p_next = new["gk_next"] if layout.n_lag else new["p_next"]
    if separation_fn is not None:
        p_next = separation_fn(x, rigid["x_next"], c_prev, c_k, c_next, rigid["z"],
                               *extra.args("parameters", "wind_prev", "wind"))
    x_next = ca.vertcat(rigid["x_next"], p_next)
    args = [x, c_prev, c_k, c_next] + extra.args("parameters", "wind_prev", "wind")
    names_in = ["x", "c_prev", "c", "c_next"] + extra.names("parameters", "wind_prev", "wind")
    step_fn = ca.Function("aircraft_step", args, [x_next, rigid["health"]], names_in, ["x_next", "health"])
    rollout_fn = ca.Function("aircraft_rollout_step", args,
                             [x_next, rigid["health"], new["alpha"], new["U"], new["alpha_rate"]], names_in,
                             ["x_next", "health", "alpha", "U", "alpha_rate"])
    return step_fn, rollout_fn


def _defect_function(layout: StateLayout, inputs: StepInputLayout, residual: vi.StepResidual,
                     alpha_prev_fn: ca.Function, new_fn: ca.Function,
                     parameter_layout: ParameterLayout | None, tail_fn: ca.Function | None = None) -> ca.Function:
    """SX Function (x, x_next, c_prev, c, c_next[, parameters, wind_prev, wind]) -> defect
    (layout.size), zero exactly when x_next = step(x, c_prev, c, c_next)[0] (the residual form
    of the step, rows aligned with the state layout):

        defect[r]      = r_{k+1} - (r_k + h v_{k+1/2})                       kinematics
        defect[q]      = q_{k+1} - q_k (x) f(h omega_{k+1/2} / 2)             kinematics
        defect[v, omega] = D2 L_d(g_{k-1}, g_k) + F+_{k-1} + D1 L_d(g_k, g_{k+1}) + F-_k   (DEL)
        defect[p]      = p_{k+1/2} - lag_step(p_{k-1/2}, inputs at t_k)       GK update
        defect[lag]    = x_{k+1/2} - lag_drive_step(...)[1]                   lagged angles (rad)
        defect[gamma]  = Gamma_{k+1/2} - relaxed_circulation(...)             unsteady lifting line (m^2/s)

    with v_{k+1/2}, omega_{k+1/2} read from x_next.  Units: m, 1, N s (momentum), 1.  ``tail_fn``: the
    unsteady lifting line's update of the tail (``_effective_separation_function``: p at the effective
    angles, the relaxed circulations), explicit, so the defect stays an SX residual.
    """
    x = ca.SX.sym("x", layout.size)
    x_next = ca.SX.sym("x_next", layout.size)
    c_prev, c_k, c_next = (ca.SX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    extra = ExtraInputs.symbols(parameter_layout, ca.SX)
    previous = alpha_prev_fn(x=x, c_prev=c_prev, c=c_k, **extra.keywords("wind_prev"))
    alpha_prev, airspeed_prev = previous["alpha"], previous["U"]
    u = inputs.pack(c_prev, c_k, c_next, x[layout.p], alpha_prev, airspeed_prev, extra, x[layout.lag],
                    x[layout.gamma])
    base, base_next = x[layout.base], x_next[layout.base]
    half_step_velocities = ca.vertcat(base_next[layout.v], base_next[layout.omega])
    kinematic = base_next - residual.next_state(half_step_velocities, base)
    momentum_balance = residual.constraint(x=base, x_next=base_next, thetas=extra.thetas(c_prev, c_k, c_next), u=u,
                                           z=ca.SX.zeros(residual.n_extra))["res"]
    rows = [kinematic[layout.r], kinematic[layout.q], momentum_balance]
    if tail_fn is not None:
        rows.append(x_next[layout.gk] - tail_fn(x, base_next, c_prev, c_k, c_next, ca.SX(0, 1),
                                                *extra.args("parameters", "wind_prev", "wind")))
    elif layout.n_p:
        gk = new_fn(x=x, x_next=base_next, c=c_k, c_next=c_next, alpha_prev=alpha_prev, U_prev=airspeed_prev,
                    **extra.keywords("wind"))
        rows.append(x_next[layout.gk] - gk["gk_next"] if layout.n_lag else x_next[layout.p] - gk["p_next"])
    return ca.Function("aircraft_defect", [x, x_next, c_prev, c_k, c_next] + extra.args("parameters", "wind_prev", "wind"),
                       [ca.vertcat(*rows)],
                       ["x", "x_next", "c_prev", "c", "c_next"] + extra.names("parameters", "wind_prev", "wind"),
                       ["defect"])


def _solved_defect_function(step_fn: ca.Function, layout: StateLayout) -> ca.Function:
    """aircraft_defect with the lifting line: x_next - step(x, ...)[x_next] (MX, the step's Newton
    solve inside; the circulations are not decision variables), zero exactly on the step."""
    args = [ca.MX.sym(step_fn.name_in(i), step_fn.sparsity_in(i)) for i in range(step_fn.n_in())]
    x_next = ca.MX.sym("x_next", layout.size)
    names = step_fn.name_in()
    return ca.Function("aircraft_defect", args[:1] + [x_next] + args[1:], [x_next - step_fn(**dict(zip(names, args)))["x_next"]],
                       names[:1] + ["x_next"] + names[1:], ["defect"])


def kinematics_function(model: AeroModel) -> ca.Function:
    """strip_kinematics(v_body, omega, joints) -> (alpha, U): a body held at a given motion (joints: the
    joint angles and rates, ``c[CONTROLS.joints]``)."""
    v_body, omega = ca.SX.sym("v_body", 3), ca.SX.sym("omega", 3)
    joints = ca.SX.sym("joints", CONTROLS.joints.stop - CONTROLS.joints.start)
    identity = ca.DM([1, 0, 0, 0])
    flow = model.flow(identity, identity, v_body, omega, joints, joints)
    return ca.Function("strip_kinematics", [v_body, omega, joints],
                       [ca.vertcat(*flow.alpha), ca.vertcat(*flow.airspeed)],
                       ["v_body", "omega", "joints"], ["alpha", "U"])


def _centre_of_mass_function(multibody: Multibody, extra: ExtraInputs) -> ca.Function:
    """centre_of_mass_body(angles[, parameters]) -> com: system centre of mass in the body frame."""
    angles = ca.SX.sym("angles", multibody.n_joints)
    parts = multibody.components_body_frame(angles, ca.SX.zeros(multibody.n_joints), extra.mass())
    com = sum(m * c for m, c, _, _, _ in parts) / sum(m for m, _, _, _, _ in parts)
    return ca.Function("centre_of_mass_body", [angles] + extra.args("parameters"), [com],
                       ["angles"] + extra.names("parameters"), ["com"])

@dataclass(frozen=True)
class ParametricFunctions:
    """The aircraft's Functions with the parameters (``Aircraft.parameter_layout``) and the
    inertial winds (m/s, ``wind.WIND_SIZE``) as inputs (docs/aircraft.md, "Parametric step and wind"):

      step(x, c_prev, c, c_next, parameters, wind_prev, wind) -> (x_next, health)
      rollout_step(x, c_prev, c, c_next, parameters, wind_prev, wind)
          -> (x_next, health, alpha, U, alpha_rate)
      defect(x, x_next, c_prev, c, c_next, parameters, wind_prev, wind) -> defect
      interval(x, c_prev, c, parameters, wind) -> as ``Aircraft.interval``
      p0_of_interval(x, c_prev, c, parameters, wind) -> p0
      new_interval(x, x_next[base], c, c_next, alpha_prev, U_prev, parameters, wind) -> as ``Aircraft.new_interval``
      centre_of_mass_body(angles, parameters) -> com

    wind_prev is the wind of [t_{k-1}, t_k] (the interval x_k describes), wind that of
    [t_k, t_{k+1}]; the one-interval Functions take the wind of their interval as ``wind``.
    """

    layout: ParameterLayout
    discrete_lagrangian: vi.DiscreteLagrangian
    step: ca.Function
    rollout_step: ca.Function
    defect: ca.Function
    interval: ca.Function
    p0_of_interval: ca.Function
    new_interval: ca.Function
    centre_of_mass_body: ca.Function
    integrator_step: vi.Step  # the variational step rollout_step calls (for dynamics/fast_rollout.py)


def _check_unsteady(config: AircraftConfig, model: AeroModel, layout: StateLayout) -> None:
    """The unsteady lifting line's state carries every horseshoe's circulation; its time constant is
    positive; it does not take lagged-angle drives yet."""
    check_circulation_lag(config)
    if layout.n_gamma != model.n_circulations:
        raise ValueError(f"the state layout carries {layout.n_gamma} circulations, the unsteady lifting line has "
                         f"{model.n_circulations} horseshoes")
    if layout.n_lag:
        raise ValueError(f"{config.source or '<aircraft>'}: field 'induced' = 'unsteady-lifting-line' does not take "
                         f"lagged-angle drives (gk_drive 'lag' or 'pade') yet: strips {layout.lagged[0]}.. carry "
                         "lagged angles")


def build_functions(config: AircraftConfig, multibody: Multibody, strips: tuple, layout: StateLayout,
                    aero: str, h: float, newton_tol: float, max_iter: int,
                    parameter_layout: ParameterLayout | None, mirrored: bool = False) -> dict:
    """Every Function of the aircraft: baked (``parameter_layout`` None: the case file's numbers,
    still air) or parametric (parameters and winds as inputs, ``ParametricFunctions``);
    ``mirrored``: for symmetric flight only (``AeroModel.mirrored``)."""
    model = AeroModel(config, strips, aero, h, mirrored=mirrored)
    extra = ExtraInputs.symbols(parameter_layout, ca.SX)
    if tuple(layout.strip_names[i] for i in model.lagged) != layout.lagged[: layout.n_lag]:
        raise ValueError(f"the state layout's lagged strips {layout.lagged} are not the strips with a lagged-angle "
                         f"drive of the sections")
    if model.unsteady:
        _check_unsteady(config, model, layout)
    inputs = StepInputLayout(layout.n_p, parameter_layout.size if extra.parametric else 0,
                             WIND_SIZE if extra.parametric else 0, layout.n_lag, layout.n_gamma)
    dlag = vi.build_discrete_lagrangian(multibody.lagrangian_function(parametric=extra.parametric), h)
    if model.lifting_line or model.unsteady or model.added_mass:
        callbacks = _induced_callbacks(model, inputs, extra)
        residual = vi.build_step_residual(dlag, callbacks.force, n_u=inputs.size, n_extra=callbacks.n_extra,
                                          extra_residual=callbacks.extra_residual, node_force=callbacks.node_force)
    else:
        residual = vi.build_step_residual(dlag, _force_callback(model, inputs, extra), n_u=inputs.size)
    integrator_step = vi.build_step(residual, newton_tol=newton_tol, max_iter=max_iter)
    interval_fn, alpha_prev_fn, p0_fn = _interval_functions(model, multibody, layout, extra)
    new_fn = _gk_update_function(model, layout, extra)
    separation_fn = (_effective_separation_function(model, layout, inputs, extra)
                     if (model.lifting_line and layout.n_p and not layout.n_lag) or model.unsteady else None)
    step_fn, rollout_fn = _step_functions(layout, inputs, integrator_step, alpha_prev_fn, new_fn, parameter_layout,
                                          separation_fn)
    if model.lifting_line:
        defect = _solved_defect_function(step_fn, layout)
    else:
        defect = _defect_function(layout, inputs, residual, alpha_prev_fn, new_fn, parameter_layout,
                                  separation_fn if model.unsteady else None)
    return dict(step_input_layout=inputs, discrete_lagrangian=dlag, step_residual=residual,
                integrator_step=integrator_step, step=step_fn, rollout_step=rollout_fn,
                defect=defect,
                interval=interval_fn, p0_of_interval=p0_fn, new_interval=new_fn,
                centre_of_mass_body=_centre_of_mass_function(multibody, extra))
