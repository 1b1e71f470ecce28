"""The aircraft: multibody + strips + propulsion as ONE discrete step casadi.Function.

Layouts (see also docs/aircraft.md)
-----------------------------------
State x_k (``StateLayout``, size 13 + n_p)::

    [ r_k (0:3)  inertial NED position of O
      q_k (3:7)  attitude quaternion, scalar first, body -> inertial
      v   (7:10) inertial velocity of O over [t_{k-1}, t_k]   (v_{k-1/2})
      w  (10:13) body angular velocity over [t_{k-1}, t_k]    (omega_{k-1/2})
      p  (13:13+n_p) Goman-Khrabrov separation state of every strip over [t_{k-1}, t_k]
                     (p_{k-1/2}, staggered like v) ]

n_p = number of strips for ``aero="gk"``, 0 for "quasistatic" and "none".  Strip
order: left wing (root -> tip), right wing (root -> tip), horizontal tail (port ->
starboard), vertical tail (root -> tip); ``Aircraft.strip_names``.

Control at a node c_k (``ControlLayout``, size 15)::

    [ throttle (0, in [0, 1]), elevator (1, rad, trailing edge down > 0),
      rudder (2, rad, trailing edge to port > 0),
      sweep_left, dihedral_left, incidence_left, sweep_right, dihedral_right,
      incidence_right (3:9, rad), the six joint rates in the same order (9:15, rad/s) ]

Entries 3:15 are exactly the multibody Lagrangian parameter theta = [s, s_dot].

Step Function ``Aircraft.step``::

    step(x_k, c_prev, c, c_next) -> (x_next, health)

c_prev, c, c_next are the controls at t_{k-1}, t_k, t_{k+1}: the variational step
touches these three nodes (the Lagrangian is evaluated with the joint angles at the
nodes); throttle, elevator and rudder act on an interval as the mean of its end-node
values.  ``health = [max |DEL residual|, |phi|^2]`` (see ``variational.check_health``).
Jacobians come from CasADi AD through the Newton rootfinder (implicit function theorem).
Residual form (for transcriptions): ``Aircraft.defect(x_k, x_next, c_prev, c, c_next)`` is zero
exactly when x_next = step(...)[0] (docs/aircraft.md, "Residual form of the step").

Every index into x, c and the integrator input goes through ``StateLayout``, ``ControlLayout``
and ``StepInputLayout``; ``build_aircraft`` composes small builders (``_force_callback``,
``_interval_functions``, ``_gk_update_function``, ``_step_functions``, ``_defect_function``,
``_kinematics_function``, ``_centre_of_mass_function``) over one ``_AeroModel``.

Aerodynamics of the interval [t_a, t_b] are evaluated at its midpoint: attitude
q_mid = (q_a + q_b)/|q_a + q_b|, joint angles and rates the mean of the node values,
velocities the interval's v, omega.  GK update (``aerofoil.lag_step``: the exponential
midpoint rule on the dual grid, inputs at the node t_k)::

    alpha_k = alpha_{k-1/2} + wrap(alpha_{k+1/2} - alpha_{k-1/2}) / 2
    alpha_dot_k = wrap(alpha_{k+1/2} - alpha_{k-1/2}) / h,   U_k = (U_{k-1/2} + U_{k+1/2}) / 2
    p_{k+1/2} = p0* + (p_{k-1/2} - p0*) exp(-h / tau1),  p0* = p0(alpha_k - tau2 alpha_dot_k)

with tau1, tau2 from U_k; alpha_{k-1/2}, U_{k-1/2} are recomputed from x_k.  The state's p is
p_{k-1/2}, the separation of the interval [t_{k-1}, t_k]; the loads of [t_k, t_{k+1}] use
p_{k+1/2} (so the previous interval, seen from x_{k+1}, uses exactly the same p and the
discrete forces are consistent between steps).  Second order in h (docs/aircraft.md).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import casadi as ca
import numpy as np

from . import quaternion as quat
from . import variational as vi
from .aerofoil import lag_step, node_inputs
from .airframe import JOINT_NAMES, AircraftConfig, load_aircraft
from .multibody import Multibody, RigidComponent, Wing
from .strip import (fuselage_drag, horizontal_tail_strips, quasistatic_separation,
                    section_air_velocity, section_coefficients, section_flow, section_loads,
                    vertical_tail_strips, wing_strips)

AERO_MODES = ("gk", "quasistatic", "none")
WING_SIDES = ("left", "right")
#: The wings in multibody, strip and control order: (name, side), side -1 port, +1 starboard.
WINGS = (("left_wing", -1), ("right_wing", 1))
SURFACE_CONTROLS = ("throttle", "elevator", "rudder")
ANGLE_NAMES = tuple(f"{joint}_{side}" for side in WING_SIDES for joint in JOINT_NAMES)
RATE_NAMES = tuple(f"{name}_rate" for name in ANGLE_NAMES)
CONTROL_NAMES = SURFACE_CONTROLS + ANGLE_NAMES + RATE_NAMES
BASE_STATE_NAMES = ("r_north", "r_east", "r_down", "q0", "q1", "q2", "q3",
                    "v_north", "v_east", "v_down", "omega_x", "omega_y", "omega_z")


@dataclass(frozen=True)
class StateLayout:
    """Names and slices of the aircraft state vector (see module docstring).

    The slices ``r, q, v, omega`` also address the 13 rigid-body entries alone (``base``).
    """

    strip_names: tuple
    aero: str

    r: ClassVar[slice] = vi.R_SLICE
    q: ClassVar[slice] = vi.Q_SLICE
    v: ClassVar[slice] = vi.V_SLICE
    omega: ClassVar[slice] = vi.W_SLICE
    base: ClassVar[slice] = slice(0, vi.STATE_SIZE)

    @property
    def n_p(self) -> int:
        return len(self.strip_names) if self.aero == "gk" else 0

    @property
    def p(self) -> slice:
        return slice(self.base.stop, self.base.stop + self.n_p)

    @property
    def size(self) -> int:
        return self.base.stop + self.n_p

    @property
    def names(self) -> tuple:
        return BASE_STATE_NAMES + tuple(f"p:{name}" for name in self.strip_names[: self.n_p])

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"unknown state name {name!r}") from None


@dataclass(frozen=True)
class ControlLayout:
    """Names and slices of the control vector at one node (see module docstring).

    ``c[theta]`` is the multibody parameter theta; inside theta the joint angles are
    ``theta_angles`` and the rates ``theta_rates`` (each in ANGLE_NAMES order).
    """

    names: ClassVar[tuple] = CONTROL_NAMES
    throttle: ClassVar[int] = 0
    elevator: ClassVar[int] = 1
    rudder: ClassVar[int] = 2
    surfaces: ClassVar[slice] = slice(0, 3)
    angles: ClassVar[slice] = slice(3, 9)
    rates: ClassVar[slice] = slice(9, 15)
    theta: ClassVar[slice] = slice(3, 15)
    theta_angles: ClassVar[slice] = slice(0, 6)
    theta_rates: ClassVar[slice] = slice(6, 12)
    size: ClassVar[int] = 15

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"unknown control name {name!r}; known: {', '.join(self.names)}") from None

    def surface_index(self, name: str) -> int:
        """Index of surface control ``name`` (throttle, elevator, rudder) inside ``c[surfaces]``."""
        if name not in SURFACE_CONTROLS:
            raise ValueError(f"unknown surface control {name!r}; known: {', '.join(SURFACE_CONTROLS)}")
        return self.index(name) - self.surfaces.start

    def pack(self, throttle=0.0, elevator=0.0, rudder=0.0, angles=(0.0,) * 6, rates=(0.0,) * 6) -> np.ndarray:
        """Control vector from its parts (angles and rates in ANGLE_NAMES order, rad)."""
        out = np.zeros(self.size)
        out[self.throttle], out[self.elevator], out[self.rudder] = throttle, elevator, rudder
        out[self.angles] = np.asarray(angles, float).reshape(len(ANGLE_NAMES))
        out[self.rates] = np.asarray(rates, float).reshape(len(RATE_NAMES))
        return out

    def symmetric(self, throttle=0.0, elevator=0.0, sweep=0.0, dihedral=0.0, incidence=0.0,
                  sweep_rate=0.0, dihedral_rate=0.0, incidence_rate=0.0, rudder=0.0) -> np.ndarray:
        """Symmetric-wing control vector (both wings at the same angles, rad): longitudinal studies."""
        wing = [sweep, dihedral, incidence]
        wing_rate = [sweep_rate, dihedral_rate, incidence_rate]
        return self.pack(throttle, elevator, rudder, wing * len(WINGS), wing_rate * len(WINGS))


CONTROLS = ControlLayout()


@dataclass(frozen=True)
class StepInputLayout:
    """The aircraft's input u of the variational step (``variational.build_step``)::

        u = [surfaces at t_{k-1}, t_k, t_{k+1} (3 each), p_{k-1/2} (n_p), alpha_{k-1/2} (n_p),
             U_{k-1/2} (n_p)]

    (surfaces = ``c[CONTROLS.surfaces]``; alpha and U of [t_{k-1}, t_k] feed the node inputs of
    the GK update, ``aerofoil.lag_step``).
    """

    n_p: int
    n_surfaces: ClassVar[int] = CONTROLS.surfaces.stop - CONTROLS.surfaces.start

    @property
    def surfaces_prev(self) -> slice:
        return slice(0, self.n_surfaces)

    @property
    def surfaces(self) -> slice:
        return slice(self.n_surfaces, 2 * self.n_surfaces)

    @property
    def surfaces_next(self) -> slice:
        return slice(2 * self.n_surfaces, 3 * self.n_surfaces)

    @property
    def p(self) -> slice:
        return slice(3 * self.n_surfaces, 3 * self.n_surfaces + self.n_p)

    @property
    def alpha_prev(self) -> slice:
        return slice(self.p.stop, self.p.stop + self.n_p)

    @property
    def airspeed_prev(self) -> slice:
        return slice(self.alpha_prev.stop, self.alpha_prev.stop + self.n_p)

    @property
    def size(self) -> int:
        return self.airspeed_prev.stop

    def pack(self, c_prev, c, c_next, p, alpha_prev, airspeed_prev):
        """u from the node controls, p_{k-1/2}, alpha_{k-1/2} and U_{k-1/2} (CasADi)."""
        parts = [c_prev[CONTROLS.surfaces], c[CONTROLS.surfaces], c_next[CONTROLS.surfaces]]
        if self.n_p:
            parts += [p, alpha_prev, airspeed_prev]
        return ca.vertcat(*parts)


def build_multibody(config: AircraftConfig, gravity: float | None = None) -> Multibody:
    """Multibody of the airframe: fuselage plus the wings in ``WINGS`` order (left, right)."""
    fus = config.fuselage.mass
    body = RigidComponent("fuselage", fus.mass_kg, fus.centre_of_mass_m, fus.inertia_tensor())
    wm = config.wing.mass
    right = Wing(RigidComponent("right_wing", wm.mass_kg, wm.centre_of_mass_m, wm.inertia_tensor()),
                 config.wing.hinge_point_m, 1)
    wings = tuple(right if side == right.side else right.mirrored(name) for name, side in WINGS)
    g = config.environment.gravity_m_s2 if gravity is None else gravity
    return Multibody(body, wings, g)


def build_strips(config: AircraftConfig) -> tuple:
    """Strip sets in state order: the wings (``WINGS`` order), horizontal tail, vertical tail."""
    wings = tuple(wing_strips(config.wing, side, name, wing_index=i) for i, (name, side) in enumerate(WINGS))
    return wings + (horizontal_tail_strips(config.horizontal_tail), vertical_tail_strips(config.vertical_tail))


def _check_strip_placement(strips, multibody: Multibody) -> None:
    """Every wing strip set sits on its multibody wing (same side and hinge)."""
    for strip_set in strips:
        if strip_set.is_wing:
            wing = multibody.wings[strip_set.wing_index]
            if wing.side != strip_set.side or not np.allclose(wing.hinge, strip_set.hinge_m):
                raise ValueError(f"{strip_set.name}: strip side {strip_set.side}, hinge {strip_set.hinge_m} != "
                                 f"multibody wing {strip_set.wing_index} side {wing.side}, hinge {wing.hinge}")


# ----------------------------------------------------------------------------------------
# interval aerodynamics (pure expression builders)
# ----------------------------------------------------------------------------------------
@dataclass
class _IntervalFlow:
    """Per-strip quantities of one interval (lists of SX scalars / 3-vectors, body frame)."""

    alpha: list
    airspeed: list
    v_t: list
    v_n: list
    point: list
    point_velocity: list
    chord_axis: list
    normal_axis: list
    rotation_rate: list
    v_body: object
    omega: object
    q_mid: object


def _midpoint_attitude(q_a, q_b):
    s = q_a + q_b
    return s / ca.norm_2(s)


def interval_flow(strips, q_a, q_b, v, omega, theta_a, theta_b, wind_body=None) -> _IntervalFlow:
    """Strip kinematics over an interval at its midpoint (see module docstring)."""
    q_mid = _midpoint_attitude(q_a, q_b)
    v_body = quat.rotate_inverse(q_mid, v)
    angles = 0.5 * (theta_a[CONTROLS.theta_angles] + theta_b[CONTROLS.theta_angles])
    rates = 0.5 * (theta_a[CONTROLS.theta_rates] + theta_b[CONTROLS.theta_rates])
    out = _IntervalFlow([], [], [], [], [], [], [], [], [], v_body, omega, q_mid)
    for strip_set in strips:
        rotation, hinge, w_rel = strip_set.placement(angles, rates)
        for j in range(strip_set.count):
            arm = ca.mtimes(rotation, ca.DM(strip_set.quarter_chord_m[j]))
            point = hinge + arm
            point_rate = ca.cross(w_rel, arm)
            t = ca.mtimes(rotation, ca.DM(strip_set.chord_axis[j]))
            n = ca.mtimes(rotation, ca.DM(strip_set.normal_axis[j]))
            air = section_air_velocity(v_body, omega, point, point_rate, wind_body)
            alpha, airspeed, v_t, v_n = section_flow(air, t, n)
            out.alpha.append(alpha)
            out.airspeed.append(airspeed)
            out.v_t.append(v_t)
            out.v_n.append(v_n)
            out.point.append(point)
            out.point_velocity.append(v_body + ca.cross(omega, point) + point_rate)
            out.chord_axis.append(t)
            out.normal_axis.append(n)
            out.rotation_rate.append(omega + w_rel)
    return out


def interval_loads(config, strips, flow: _IntervalFlow, surfaces, p_values, aero: str):
    """(force_body, torque_body about O, aerodynamic power, propulsive power) of an interval.

    ``surfaces`` = ``c[CONTROLS.surfaces]`` (interval mean); ``p_values`` one
    separation state per strip (GK) or None (quasistatic: p = p0(alpha)).
    """
    rho = config.environment.air_density_kg_m3
    force = ca.SX.zeros(3)
    torque = ca.SX.zeros(3)
    aero_power = ca.SX(0)
    if aero != "none":
        k = 0
        for strip_set in strips:
            params = strip_set.aerofoil
            shift = 0.0
            if strip_set.flap:
                shift = strip_set.flap_effectiveness * surfaces[CONTROLS.surface_index(strip_set.flap)]
            for j in range(strip_set.count):
                alpha = flow.alpha[k]
                p = quasistatic_separation(alpha, params) if p_values is None else p_values[k]
                cl, cd, cm = section_coefficients(alpha, p, params, shift)
                f, m = section_loads(flow.v_t[k], flow.v_n[k], flow.airspeed[k], flow.chord_axis[k],
                                     flow.normal_axis[k], float(strip_set.chord_m[j]),
                                     float(strip_set.width_m[j]), cl, cd, cm, rho)
                force += f
                torque += ca.cross(flow.point[k], f) + m
                aero_power += ca.dot(f, flow.point_velocity[k]) + ca.dot(m, flow.rotation_rate[k])
                k += 1
        fus = config.fuselage
        drag_point = ca.DM(fus.drag_point_m)
        drag_velocity = flow.v_body + ca.cross(flow.omega, drag_point)
        drag = fuselage_drag(-drag_velocity, fus, rho)
        force += drag
        torque += ca.cross(drag_point, drag)
        aero_power += ca.dot(drag, drag_velocity)
    prop = config.propeller
    axis = ca.DM(prop.axis)
    position = ca.DM(prop.position_m)
    prop_velocity = flow.v_body + ca.cross(flow.omega, position)
    throttle = surfaces[CONTROLS.surface_index("throttle")]
    thrust = throttle * prop.max_thrust_n * (1 - ca.dot(prop_velocity, axis) / prop.zero_thrust_speed_m_s)
    force += thrust * axis
    torque += ca.cross(position, thrust * axis)
    thrust_power = thrust * ca.dot(axis, prop_velocity)
    return force, torque, aero_power, thrust_power


@dataclass(frozen=True)
class _AeroModel:
    """Strips, aerodynamics mode and step of an aircraft: the expression builders the
    aircraft's Functions share (flow, loads, alpha-dot and GK update of an interval)."""

    config: AircraftConfig
    strips: tuple
    aero: str
    h: float
    wind: object  # DM body-frame wind or None

    @cached_property
    def aerofoils(self) -> tuple:
        return tuple(s.aerofoil for s in self.strips for _ in range(s.count))

    @cached_property
    def semichords(self) -> np.ndarray:
        return strip_semichords(self.strips)

    @property
    def n_strips(self) -> int:
        return len(self.aerofoils)

    def flow(self, q_a, q_b, v, omega, theta_a, theta_b) -> _IntervalFlow:
        return interval_flow(self.strips, q_a, q_b, v, omega, theta_a, theta_b, self.wind)

    def loads(self, flow, surfaces, p_values):
        return interval_loads(self.config, self.strips, flow, surfaces, p_values, self.aero)

    def alpha_rates(self, flow, alpha_prev) -> list:
        """alpha_dot_k = wrap(alpha_{k+1/2} - alpha_{k-1/2}) / h of every strip in ``alpha_prev``."""
        rates = []
        for before, after in zip(alpha_prev, flow.alpha):
            _, rate, _ = node_inputs(before, after, 0.0, 0.0, self.h)
            rates.append(rate)
        return rates

    def p_next(self, flow, p_prev, alpha_prev, airspeed_prev) -> list:
        """GK update p_{k-1/2} -> p_{k+1/2} of every strip: ``aerofoil.lag_step`` with the inputs
        at the node t_k from the intervals [t_{k-1}, t_k] (alpha_prev, airspeed_prev) and
        [t_k, t_{k+1}] (``flow``): the exponential midpoint rule on the dual grid."""
        return [lag_step(p_prev[i], alpha_prev[i], flow.alpha[i], airspeed_prev[i], flow.airspeed[i],
                         float(self.semichords[i]), self.h, self.aerofoils[i]) for i in range(len(p_prev))]

    def p0(self, flow) -> list:
        return [quasistatic_separation(flow.alpha[i], self.aerofoils[i]) for i in range(self.n_strips)]


# ----------------------------------------------------------------------------------------
# builders of the aircraft's Functions
# ----------------------------------------------------------------------------------------
def _force_callback(model: _AeroModel, inputs: StepInputLayout):
    """Force callback of the variational step (``variational.ForceCallback``): the loads of an
    interval; the current interval [t_k, t_{k+1}] is loaded with p_{k+1/2} from the GK update at
    its (unknown) half-step velocities, the previous one with the state's p_{k-1/2}."""
    gk = model.aero == "gk"

    def force(interval: vi.Interval):
        u = interval.u
        s_prev, s_k, s_next = u[inputs.surfaces_prev], u[inputs.surfaces], u[inputs.surfaces_next]
        p_prev = ca.vertsplit(u[inputs.p])
        flow = model.flow(interval.q_a, interval.q_b, interval.v, interval.omega,
                          interval.theta_a, interval.theta_b)
        if interval.current:
            surfaces = 0.5 * (s_k + s_next)
            p_values = model.p_next(flow, p_prev, ca.vertsplit(u[inputs.alpha_prev]),
                                    ca.vertsplit(u[inputs.airspeed_prev])) if gk else None
        else:
            surfaces = 0.5 * (s_prev + s_k)
            p_values = p_prev if gk else None
        f_body, torque, _, _ = model.loads(flow, surfaces, p_values)
        return quat.rotate(flow.q_mid, f_body), torque

    return force


def _interval_functions(model: _AeroModel, multibody: Multibody, layout: StateLayout):
    """(interval, alpha_prev, p0_of_interval) Functions of (x, c_prev, c): the interval [t_{k-1}, t_k]
    described by x_k (g_{k-1} reconstructed from the state's velocities)."""
    x = ca.SX.sym("x", layout.size)
    c_prev = ca.SX.sym("c_prev", CONTROLS.size)
    c_k = ca.SX.sym("c", CONTROLS.size)
    r, q, v, w = x[layout.r], x[layout.q], x[layout.v], x[layout.omega]
    q_prev = quat.multiply(q, quat.conjugate(quat.increment(model.h * w / 2)))
    r_prev = r - model.h * v
    th_a, th_b = c_prev[CONTROLS.theta], c_k[CONTROLS.theta]
    flow = model.flow(q_prev, q, v, w, th_a, th_b)
    surfaces = 0.5 * (c_prev[CONTROLS.surfaces] + c_k[CONTROLS.surfaces])
    p_values = ca.vertsplit(x[layout.p]) if layout.n_p else None
    f_body, torque, aero_power, thrust_power = model.loads(flow, surfaces, p_values)
    # mechanical energy at the interval midpoint: T from the gravity-free Lagrangian
    mb_free = dataclasses.replace(multibody, gravity=0.0)
    th_mid = 0.5 * (th_a + th_b)
    r_mid, q_mid = 0.5 * (r + r_prev), flow.q_mid
    kinetic = mb_free.lagrangian_expression(r_mid, q_mid, v, w, th_mid)
    lagrangian = multibody.lagrangian_expression(r_mid, q_mid, v, w, th_mid)
    energy = 2 * kinetic - lagrangian
    alpha = ca.vertcat(*flow.alpha)
    names_in = ["x", "c_prev", "c"]
    interval_fn = ca.Function(
        "aircraft_interval", [x, c_prev, c_k],
        [alpha, ca.vertcat(*flow.airspeed), f_body, torque, aero_power, thrust_power, energy], names_in,
        ["alpha", "U", "force_body", "torque_body", "aero_power", "thrust_power", "energy"])
    alpha_prev_fn = ca.Function("alpha_prev", [x, c_prev, c_k], [alpha, ca.vertcat(*flow.airspeed)], names_in,
                                ["alpha", "U"])
    p0_fn = ca.Function("p0_of_interval", [x, c_prev, c_k], [ca.vertcat(*model.p0(flow))], names_in, ["p0"])
    return interval_fn, alpha_prev_fn, p0_fn


def _gk_update_function(model: _AeroModel, layout: StateLayout) -> ca.Function:
    """new_interval(x_k, x_next[base], c_k, c_next, alpha_prev, U_prev) -> (p_next, alpha, U, alpha_rate):
    the GK update p_{k-1/2} -> p_{k+1/2} and the strip flow of [t_k, t_{k+1}] seen from (x_k, x_{k+1});
    alpha_prev, U_prev: the flow of [t_{k-1}, t_k]."""
    x = ca.SX.sym("x", layout.size)
    base_next = ca.SX.sym("x_next", layout.base.stop)
    c_k = ca.SX.sym("c", CONTROLS.size)
    c_next = ca.SX.sym("c_next", CONTROLS.size)
    alpha_prev = ca.SX.sym("alpha_prev", model.n_strips)
    airspeed_prev = ca.SX.sym("U_prev", model.n_strips)
    flow = model.flow(x[layout.q], base_next[layout.q], base_next[layout.v], base_next[layout.omega],
                      c_k[CONTROLS.theta], c_next[CONTROLS.theta])
    # the same alpha_dot feeds the GK update and the trajectory output
    rates = model.alpha_rates(flow, ca.vertsplit(alpha_prev))
    p_next = (ca.vertcat(*model.p_next(flow, ca.vertsplit(x[layout.p]), ca.vertsplit(alpha_prev),
                                       ca.vertsplit(airspeed_prev))) if layout.n_p else ca.SX.zeros(0))
    return ca.Function("new_interval", [x, base_next, c_k, c_next, alpha_prev, airspeed_prev],
                       [p_next, ca.vertcat(*flow.alpha), ca.vertcat(*flow.airspeed), ca.vertcat(*rates)],
                       ["x", "x_next", "c", "c_next", "alpha_prev", "U_prev"], ["p_next", "alpha", "U", "alpha_rate"])


def _step_functions(layout: StateLayout, inputs: StepInputLayout, integrator_step: vi.Step,
                    alpha_prev_fn: ca.Function, new_fn: ca.Function):
    """(step, rollout_step) MX Functions: the variational step of the 13 rigid-body entries
    composed with the GK update of p (see the module docstring)."""
    x = ca.MX.sym("x", layout.size)
    c_prev, c_k, c_next = (ca.MX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    previous = alpha_prev_fn(x=x, c_prev=c_prev, c=c_k)
    alpha_prev, airspeed_prev = previous["alpha"], previous["U"]
    thetas = ca.vertcat(c_prev[CONTROLS.theta], c_k[CONTROLS.theta], c_next[CONTROLS.theta])
    u = inputs.pack(c_prev, c_k, c_next, x[layout.p], alpha_prev, airspeed_prev)
    rigid = integrator_step.function(x=x[layout.base], thetas=thetas, u=u)
    new = new_fn(x=x, x_next=rigid["x_next"], c=c_k, c_next=c_next, alpha_prev=alpha_prev, U_prev=airspeed_prev)
    x_next = ca.vertcat(rigid["x_next"], new["p_next"])
    names_in = ["x", "c_prev", "c", "c_next"]
    step_fn = ca.Function("aircraft_step", [x, c_prev, c_k, c_next], [x_next, rigid["health"]],
                          names_in, ["x_next", "health"])
    rollout_fn = ca.Function("aircraft_rollout_step", [x, c_prev, c_k, c_next],
                             [x_next, rigid["health"], new["alpha"], new["U"], new["alpha_rate"]], names_in,
                             ["x_next", "health", "alpha", "U", "alpha_rate"])
    return step_fn, rollout_fn


def _defect_function(layout: StateLayout, inputs: StepInputLayout, residual: vi.StepResidual,
                     alpha_prev_fn: ca.Function, new_fn: ca.Function) -> ca.Function:
    """SX Function (x, x_next, c_prev, c, c_next) -> defect (layout.size), zero exactly when
    x_next = step(x, c_prev, c, c_next)[0] (the residual form of the step, rows aligned with
    the state layout):

        defect[r]      = r_{k+1} - (r_k + h v_{k+1/2})                       kinematics
        defect[q]      = q_{k+1} - q_k (x) f(h omega_{k+1/2} / 2)             kinematics
        defect[v, w]   = D2 L_d(g_{k-1}, g_k) + F+_{k-1} + D1 L_d(g_k, g_{k+1}) + F-_k   (DEL)
        defect[p]      = p_{k+1/2} - lag_step(p_{k-1/2}, inputs at t_k)       GK update

    with v_{k+1/2}, omega_{k+1/2} read from x_next.  Units: m, 1, N s (momentum), 1.
    """
    x = ca.SX.sym("x", layout.size)
    x_next = ca.SX.sym("x_next", layout.size)
    c_prev, c_k, c_next = (ca.SX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    previous = alpha_prev_fn(x=x, c_prev=c_prev, c=c_k)
    alpha_prev, airspeed_prev = previous["alpha"], previous["U"]
    thetas = ca.vertcat(c_prev[CONTROLS.theta], c_k[CONTROLS.theta], c_next[CONTROLS.theta])
    u = inputs.pack(c_prev, c_k, c_next, x[layout.p], alpha_prev, airspeed_prev)
    base, base_next = x[layout.base], x_next[layout.base]
    half_step_velocities = ca.vertcat(base_next[layout.v], base_next[layout.omega])
    kinematic = base_next - residual.next_state(w=half_step_velocities, x=base)["x_next"]
    momentum_balance = residual.constraint(x=base, x_next=base_next, thetas=thetas, u=u,
                                           z=ca.SX.zeros(residual.n_z))["res"]
    rows = [kinematic[layout.r], kinematic[layout.q], momentum_balance]
    if layout.n_p:
        gk = new_fn(x=x, x_next=base_next, c=c_k, c_next=c_next, alpha_prev=alpha_prev, U_prev=airspeed_prev)
        rows.append(x_next[layout.p] - gk["p_next"])
    return ca.Function("aircraft_defect", [x, x_next, c_prev, c_k, c_next], [ca.vertcat(*rows)],
                       ["x", "x_next", "c_prev", "c", "c_next"], ["defect"])


def _kinematics_function(model: _AeroModel) -> ca.Function:
    """strip_kinematics(v_body, omega, theta) -> (alpha, U): a body held at a given motion."""
    v_body, omega = ca.SX.sym("v_body", 3), ca.SX.sym("omega", 3)
    theta = ca.SX.sym("theta", CONTROLS.theta.stop - CONTROLS.theta.start)
    identity = ca.DM([1, 0, 0, 0])
    flow = model.flow(identity, identity, v_body, omega, theta, theta)
    return ca.Function("strip_kinematics", [v_body, omega, theta],
                       [ca.vertcat(*flow.alpha), ca.vertcat(*flow.airspeed)],
                       ["v_body", "omega", "theta"], ["alpha", "U"])


def _centre_of_mass_function(multibody: Multibody) -> ca.Function:
    """centre_of_mass_body(angles) -> com: system centre of mass in the body frame."""
    angles = ca.SX.sym("angles", multibody.n_joints)
    parts = multibody.components_body_frame(angles, ca.SX.zeros(multibody.n_joints))
    com = sum(m * c for m, c, _, _, _ in parts) / multibody.total_mass
    return ca.Function("centre_of_mass_body", [angles], [com], ["angles"], ["com"])


# ----------------------------------------------------------------------------------------
# the aircraft
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Aircraft:
    """An assembled aircraft and its CasADi Functions (see module docstring).

    Functions (all casadi.Function, named inputs and outputs):
      step(x, c_prev, c, c_next) -> (x_next, health)
      rollout_step(x, c_prev, c, c_next) -> (x_next, health, alpha, U, alpha_rate)
          the step plus strip alpha, U over [t_k, t_{k+1}] and alpha_dot_k (for mapaccum)
      defect(x, x_next, c_prev, c, c_next) -> defect: residual form of the step (SX), zero
          exactly when x_next = step(...)[0]; rows [r, q] kinematics, [v, omega] the DEL
          equation (N s), [p] the GK update (docs/aircraft.md, "Residual form of the step")
      interval(x, c_prev, c) -> (alpha, U, force_body, torque_body, aero_power,
          thrust_power, energy) of the interval [t_{k-1}, t_k] described by x_k
          (energy = T + V at the interval midpoint, J)
      p0_of_interval(x, c_prev, c) -> p0: quasistatic p0(alpha) of every strip over that interval
      new_interval(x, x_next[base], c, c_next, alpha_prev, U_prev) -> (p_next, alpha, U, alpha_rate):
          the GK update p_{k-1/2} -> p_{k+1/2} and the strip flow of [t_k, t_{k+1}] (alpha_prev,
          U_prev: alpha and U of [t_{k-1}, t_k])
      kinematics(v_body, omega, theta) -> (alpha, U) of every strip for a body held
          at velocity v_body and rate omega with joint angles/rates theta (12)
      centre_of_mass_body(angles[6]) -> com: centre of mass (body frame)
    ``integrator_step`` is the variational step of the 13 rigid-body entries (u in
    ``step_input_layout``).
    """

    config: AircraftConfig
    aero: str
    h: float
    state_layout: StateLayout
    control_layout: ControlLayout
    step_input_layout: StepInputLayout
    strips: tuple
    multibody: Multibody
    discrete_lagrangian: vi.DiscreteLagrangian
    step_residual: vi.StepResidual
    integrator_step: vi.Step
    step: ca.Function
    rollout_step: ca.Function
    defect: ca.Function
    interval: ca.Function
    p0_of_interval: ca.Function
    new_interval: ca.Function
    kinematics: ca.Function
    centre_of_mass_body: ca.Function

    @property
    def strip_names(self) -> tuple:
        return self.state_layout.strip_names

    @property
    def n_strips(self) -> int:
        return len(self.state_layout.strip_names)

    def strip_index(self, name: str) -> int:
        try:
            return self.strip_names.index(name)
        except ValueError:
            raise ValueError(f"unknown strip {name!r}; strips are e.g. {self.strip_names[0]}") from None

    def semichords(self) -> np.ndarray:
        """Semichord b = c/2 of every strip (m), in strip order."""
        return strip_semichords(self.strips)

    @cached_property
    def strip_aerofoils(self) -> tuple:
        """AerofoilParameters of every strip, in strip order."""
        return tuple(s.aerofoil for s in self.strips for _ in range(s.count))

    @cached_property
    def valid_alpha_bounds(self) -> tuple:
        """(low, high): arrays (n_strips) of the angle range (rad) each strip's section was
        identified on (``AerofoilParameters.valid_alpha_deg``); outside it the model extrapolates."""
        bounds = np.radians([params.valid_alpha_deg for params in self.strip_aerofoils]).reshape(-1, 2)
        return bounds[:, 0].copy(), bounds[:, 1].copy()

    def outside_valid_alpha(self, alpha) -> np.ndarray:
        """Boolean array like ``alpha`` (..., n_strips, rad): True where a strip's alpha leaves
        its section's valid range (``AerofoilParameters.covers``)."""
        alpha = np.asarray(alpha, float)
        if alpha.shape[-1:] != (self.n_strips,):
            raise ValueError(f"alpha must have {self.n_strips} strips in its last axis, got shape {alpha.shape}")
        outside = np.zeros(alpha.shape, bool)
        start = 0
        for strip_set in self.strips:
            columns = slice(start, start + strip_set.count)
            outside[..., columns] = ~strip_set.aerofoil.covers(alpha[..., columns])
            start = columns.stop
        return outside

    # -- initial state ---------------------------------------------------------------
    def initial_state(self, position=(0.0, 0.0, 0.0), attitude=(1.0, 0.0, 0.0, 0.0),
                      velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0),
                      control_prev=None, control=None, separation=None) -> np.ndarray:
        """x_0 at rest in the given motion: inertial ``velocity`` of O, body ``angular_velocity``.

        Discrete momentum matched to the continuous one at t_0 (variational.initial_state);
        the GK states start at their quasistatic value p0(alpha) of the first interval
        unless ``separation`` (n_strips) is given.
        """
        layout = self.state_layout
        control = CONTROLS.pack() if control is None else np.asarray(control, float)
        control_prev = control if control_prev is None else np.asarray(control_prev, float)
        x = np.zeros(layout.size)
        x[layout.base] = vi.initial_state(self.discrete_lagrangian, position, attitude, velocity, angular_velocity,
                                          control_prev[CONTROLS.theta], control[CONTROLS.theta])
        if layout.n_p == 0:
            return x
        if separation is None:
            separation = np.array(self.p0_of_interval(x, control_prev, control)).ravel()
        x[layout.p] = np.asarray(separation, float).reshape(layout.n_p)
        return x

    def level_flight_state(self, speed, pitch=0.0, altitude=100.0, control=None) -> np.ndarray:
        """Wings-level flight along north at ``speed`` (m/s) with pitch attitude ``pitch`` (rad)
        and the velocity along the horizon (so alpha = pitch for a straight wing)."""
        q = quat.from_euler(0.0, pitch, 0.0)
        return self.initial_state(position=(0.0, 0.0, -altitude), attitude=np.asarray(q, float),
                                  velocity=(speed, 0.0, 0.0), control=control)

    # -- output helpers --------------------------------------------------------------
    def energy(self, x, c_prev, c) -> float:
        """Mechanical energy T + V (J) of the interval ending at x (midpoint values)."""
        return float(self.interval(x=x, c_prev=c_prev, c=c)["energy"])

    def momentum(self, x, c_prev, c):
        """(P inertial, H inertial about the origin) of the unforced discrete momentum at x."""
        theta = self.control_layout.theta
        th_a, th_b = np.asarray(c_prev)[theta], np.asarray(c)[theta]
        base = np.asarray(x)[self.state_layout.base]
        P = self.step_residual.momentum(x=base, theta_prev=th_a, theta_k=th_b)["P"]
        H = self.step_residual.angular_momentum_inertial(x=base, theta_prev=th_a, theta_k=th_b)["H"]
        return np.array(P).ravel(), np.array(H).ravel()

    def centre_of_mass(self, x, joint_angles) -> np.ndarray:
        x = np.asarray(x)
        return self.multibody.centre_of_mass_inertial(x[self.state_layout.r], x[self.state_layout.q], joint_angles)


def strip_semichords(strips) -> np.ndarray:
    """Semichord b = c/2 of every strip of the strip sets ``strips`` (m), in strip order."""
    return np.concatenate([0.5 * s.chord_m for s in strips])


def _resolve_config(config, gravity) -> AircraftConfig:
    if config is None:
        raise TypeError("build_aircraft needs an AircraftConfig or an aircraft case-file path "
                        "(the shipped one: gkflight.cases.paths.DEFAULT_AIRCRAFT)")
    if isinstance(config, (str, bytes)) or hasattr(config, "__fspath__"):
        config = load_aircraft(config)
    return config if gravity is None else config.with_gravity(gravity)


def build_aircraft(config: AircraftConfig | str | None = None, aero: str = "gk", h: float = 1e-3,
                   gravity: float | None = None, newton_tol: float = 1e-12, max_iter: int = 25,
                   wind_body=None) -> Aircraft:
    """Assemble the aircraft of ``config`` (AircraftConfig or case-file path; required).

    ``aero`` in {"gk", "quasistatic", "none"}; ``h`` the step (s); ``gravity`` overrides
    the case file.  Builds every expression once (SX) and returns an :class:`Aircraft`.
    """
    if aero not in AERO_MODES:
        raise ValueError(f"aero must be one of {AERO_MODES}, got {aero!r}")
    h = float(h)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"step size h must be positive, got {h}")
    config = _resolve_config(config, gravity)
    multibody = build_multibody(config)
    strips = build_strips(config)
    _check_strip_placement(strips, multibody)
    wind = None if wind_body is None else ca.DM(np.asarray(wind_body, float))
    model = _AeroModel(config, strips, aero, h, wind)
    layout = StateLayout(tuple(name for s in strips for name in s.strip_names()), aero)
    inputs = StepInputLayout(layout.n_p)

    dlag = vi.build_discrete_lagrangian(multibody.lagrangian_function(), h)
    residual = vi.build_step_residual(dlag, _force_callback(model, inputs), n_u=inputs.size)
    integrator_step = vi.build_step(residual, newton_tol=newton_tol, max_iter=max_iter)
    interval_fn, alpha_prev_fn, p0_fn = _interval_functions(model, multibody, layout)
    new_fn = _gk_update_function(model, layout)
    step_fn, rollout_fn = _step_functions(layout, inputs, integrator_step, alpha_prev_fn, new_fn)
    return Aircraft(
        config=config, aero=aero, h=h, state_layout=layout, control_layout=CONTROLS, step_input_layout=inputs,
        strips=strips, multibody=multibody, discrete_lagrangian=dlag, step_residual=residual,
        integrator_step=integrator_step, step=step_fn, rollout_step=rollout_fn,
        defect=_defect_function(layout, inputs, residual, alpha_prev_fn, new_fn),
        interval=interval_fn, p0_of_interval=p0_fn, new_interval=new_fn,
        kinematics=_kinematics_function(model), centre_of_mass_body=_centre_of_mass_function(multibody))
