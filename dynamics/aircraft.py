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

Parametric Functions (``Aircraft.parametric``; docs/aircraft.md, "Parametric step and wind"): the
same Functions with the dispersed quantities (``parameters.ParameterLayout``) and the inertial
winds of [t_{k-1}, t_k] and [t_k, t_{k+1}] (``wind``) as inputs,
``step(x, c_prev, c, c_next, parameters, wind_prev, wind)``; the Functions above are the baked
ones (the case file's numbers in the graph, still air).  Mass parameters join theta in the
discrete Lagrangian, the others and the winds join the integrator input u.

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
from .parameters import ParameterLayout
from .strip import (fuselage_drag, horizontal_tail_strips, quasistatic_separation,
                    section_air_velocity, section_coefficients, section_flow, section_loads,
                    vertical_tail_strips, wing_strips)
from .wind import WIND_SIZE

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
             U_{k-1/2} (n_p), parameters (n_parameters), wind of [t_{k-1}, t_k] (n_wind),
             wind of [t_k, t_{k+1}] (n_wind)]

    (surfaces = ``c[CONTROLS.surfaces]``; alpha and U of [t_{k-1}, t_k] feed the node inputs of
    the GK update, ``aerofoil.lag_step``; parameters (``ParameterLayout``) and winds (inertial,
    m/s) only in the parametric step).
    """

    n_p: int
    n_parameters: int = 0
    n_wind: int = 0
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
    def parameters(self) -> slice:
        start = self.airspeed_prev.stop
        return slice(start, start + self.n_parameters)

    @property
    def wind_prev(self) -> slice:
        return slice(self.parameters.stop, self.parameters.stop + self.n_wind)

    @property
    def wind(self) -> slice:
        return slice(self.wind_prev.stop, self.wind_prev.stop + self.n_wind)

    @property
    def size(self) -> int:
        return self.wind.stop

    def pack(self, c_prev, c, c_next, p, alpha_prev, airspeed_prev, extra=None):
        """u from the node controls, p_{k-1/2}, alpha_{k-1/2} and U_{k-1/2} (CasADi); ``extra`` the
        parametric step's inputs (``_ExtraInputs``: parameters and the two winds)."""
        parts = [c_prev[CONTROLS.surfaces], c[CONTROLS.surfaces], c_next[CONTROLS.surfaces]]
        if self.n_p:
            parts += [p, alpha_prev, airspeed_prev]
        if extra is not None and extra.parametric:
            parts += [extra.parameters, extra.wind_prev, extra.wind]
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
    wind_body: object  # body-frame wind (3) or None (still air)


def _midpoint_attitude(q_a, q_b):
    s = q_a + q_b
    return s / ca.norm_2(s)


def interval_flow(strips, q_a, q_b, v, omega, theta_a, theta_b, wind=None) -> _IntervalFlow:
    """Strip kinematics over an interval at its midpoint (see module docstring); ``wind``: the
    interval's inertial wind (3, uniform over the aircraft) or None (still air)."""
    q_mid = _midpoint_attitude(q_a, q_b)
    v_body = quat.rotate_inverse(q_mid, v)
    wind_body = None if wind is None else quat.rotate_inverse(q_mid, wind)
    angles = 0.5 * (theta_a[CONTROLS.theta_angles] + theta_b[CONTROLS.theta_angles])
    rates = 0.5 * (theta_a[CONTROLS.theta_rates] + theta_b[CONTROLS.theta_rates])
    out = _IntervalFlow([], [], [], [], [], [], [], [], [], v_body, omega, q_mid, wind_body)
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
        drag = fuselage_drag(section_air_velocity(flow.v_body, flow.omega, drag_point, 0, flow.wind_body), fus, rho)
        force += drag
        torque += ca.cross(drag_point, drag)
        aero_power += ca.dot(drag, drag_velocity)
    prop = config.propeller
    axis = ca.DM(prop.axis)
    position = ca.DM(prop.position_m)
    prop_velocity = flow.v_body + ca.cross(flow.omega, position)
    throttle = surfaces[CONTROLS.surface_index("throttle")]
    inflow = -section_air_velocity(flow.v_body, flow.omega, position, 0, flow.wind_body)  # = prop_velocity in still air
    thrust = throttle * prop.max_thrust_n * (1 - ca.dot(inflow, axis) / prop.zero_thrust_speed_m_s)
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
    wind: object = None  # the interval's inertial wind (3) or None (still air)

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


@dataclass(frozen=True)
class _ExtraInputs:
    """The parametric Functions' extra inputs: symbols of the parameter vector
    (``ParameterLayout``) and of the inertial winds of [t_{k-1}, t_k] and [t_k, t_{k+1}];
    ``layout`` None for the baked Functions (case-file numbers, still air: no extra inputs)."""

    layout: ParameterLayout | None = None
    parameters: object = None
    wind_prev: object = None
    wind: object = None

    @classmethod
    def symbols(cls, layout: ParameterLayout | None, kind=ca.SX) -> "_ExtraInputs":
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

    def model(self, model: "_AeroModel", wind_name: str) -> "_AeroModel":
        """``model`` with the sections' layout entries from the parameters and the wind
        ``wind_name`` (wind_prev or wind) of its interval."""
        if not self.parametric:
            return model
        return dataclasses.replace(model, strips=self.layout.aerofoils(model.strips, self.parameters),
                                   wind=getattr(self, wind_name))

    def from_step_input(self, u, inputs: StepInputLayout) -> "_ExtraInputs":
        """The same inputs as seen inside the variational step (slices of its u)."""
        if not self.parametric:
            return self
        return _ExtraInputs(self.layout, u[inputs.parameters], u[inputs.wind_prev], u[inputs.wind])

    def thetas(self, c_prev, c_k, c_next):
        """thetas of the variational step: per node theta = [joint angles, rates, mass parameters]."""
        parts = [c[CONTROLS.theta] for c in (c_prev, c_k, c_next)]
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
def _force_callback(model: _AeroModel, inputs: StepInputLayout, extra: _ExtraInputs):
    """Force callback of the variational step (``variational.ForceCallback``): the loads of an
    interval; the current interval [t_k, t_{k+1}] is loaded with p_{k+1/2} from the GK update at
    its (unknown) half-step velocities, the previous one with the state's p_{k-1/2}."""
    gk = model.aero == "gk"

    def force(interval: vi.Interval):
        u = interval.u
        s_prev, s_k, s_next = u[inputs.surfaces_prev], u[inputs.surfaces], u[inputs.surfaces_next]
        p_prev = ca.vertsplit(u[inputs.p])
        seen = extra.from_step_input(u, inputs).model(model, "wind" if interval.current else "wind_prev")
        flow = seen.flow(interval.q_a, interval.q_b, interval.v, interval.omega,
                         interval.theta_a, interval.theta_b)
        if interval.current:
            surfaces = 0.5 * (s_k + s_next)
            p_values = seen.p_next(flow, p_prev, ca.vertsplit(u[inputs.alpha_prev]),
                                   ca.vertsplit(u[inputs.airspeed_prev])) if gk else None
        else:
            surfaces = 0.5 * (s_prev + s_k)
            p_values = p_prev if gk else None
        f_body, torque, _, _ = seen.loads(flow, surfaces, p_values)
        return quat.rotate(flow.q_mid, f_body), torque

    return force


def _interval_functions(model: _AeroModel, multibody: Multibody, layout: StateLayout, extra: _ExtraInputs):
    """(interval, alpha_prev, p0_of_interval) Functions of (x, c_prev, c[, parameters, wind]): the
    interval [t_{k-1}, t_k] described by x_k (g_{k-1} reconstructed from the state's velocities)."""
    x = ca.SX.sym("x", layout.size)
    c_prev = ca.SX.sym("c_prev", CONTROLS.size)
    c_k = ca.SX.sym("c", CONTROLS.size)
    model = extra.model(model, "wind")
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
    kinetic = mb_free.lagrangian_expression(r_mid, q_mid, v, w, th_mid, extra.mass())
    lagrangian = multibody.lagrangian_expression(r_mid, q_mid, v, w, th_mid, extra.mass())
    energy = 2 * kinetic - lagrangian
    alpha = ca.vertcat(*flow.alpha)
    args = [x, c_prev, c_k] + extra.args("parameters", "wind")
    names_in = ["x", "c_prev", "c"] + extra.names("parameters", "wind")
    interval_fn = ca.Function(
        "aircraft_interval", args,
        [alpha, ca.vertcat(*flow.airspeed), f_body, torque, aero_power, thrust_power, energy], names_in,
        ["alpha", "U", "force_body", "torque_body", "aero_power", "thrust_power", "energy"])
    alpha_prev_fn = ca.Function("alpha_prev", args, [alpha, ca.vertcat(*flow.airspeed)], names_in, ["alpha", "U"])
    p0_fn = ca.Function("p0_of_interval", args, [ca.vertcat(*model.p0(flow))], names_in, ["p0"])
    return interval_fn, alpha_prev_fn, p0_fn


def _gk_update_function(model: _AeroModel, layout: StateLayout, extra: _ExtraInputs) -> ca.Function:
    """new_interval(x_k, x_next[base], c_k, c_next, alpha_prev, U_prev[, parameters, wind]) -> (p_next,
    alpha, U, alpha_rate): the GK update p_{k-1/2} -> p_{k+1/2} and the strip flow of [t_k, t_{k+1}]
    seen from (x_k, x_{k+1}); alpha_prev, U_prev: the flow of [t_{k-1}, t_k]."""
    x = ca.SX.sym("x", layout.size)
    base_next = ca.SX.sym("x_next", layout.base.stop)
    c_k = ca.SX.sym("c", CONTROLS.size)
    c_next = ca.SX.sym("c_next", CONTROLS.size)
    alpha_prev = ca.SX.sym("alpha_prev", model.n_strips)
    airspeed_prev = ca.SX.sym("U_prev", model.n_strips)
    model = extra.model(model, "wind")
    flow = model.flow(x[layout.q], base_next[layout.q], base_next[layout.v], base_next[layout.omega],
                      c_k[CONTROLS.theta], c_next[CONTROLS.theta])
    # the same alpha_dot feeds the GK update and the trajectory output
    rates = model.alpha_rates(flow, ca.vertsplit(alpha_prev))
    p_next = (ca.vertcat(*model.p_next(flow, ca.vertsplit(x[layout.p]), ca.vertsplit(alpha_prev),
                                       ca.vertsplit(airspeed_prev))) if layout.n_p else ca.SX.zeros(0))
    return ca.Function("new_interval",
                       [x, base_next, c_k, c_next, alpha_prev, airspeed_prev] + extra.args("parameters", "wind"),
                       [p_next, ca.vertcat(*flow.alpha), ca.vertcat(*flow.airspeed), ca.vertcat(*rates)],
                       ["x", "x_next", "c", "c_next", "alpha_prev", "U_prev"] + extra.names("parameters", "wind"),
                       ["p_next", "alpha", "U", "alpha_rate"])


def _step_functions(layout: StateLayout, inputs: StepInputLayout, integrator_step: vi.Step,
                    alpha_prev_fn: ca.Function, new_fn: ca.Function, parameter_layout: ParameterLayout | None):
    """(step, rollout_step) MX Functions: the variational step of the 13 rigid-body entries
    composed with the GK update of p (see the module docstring)."""
    x = ca.MX.sym("x", layout.size)
    c_prev, c_k, c_next = (ca.MX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    extra = _ExtraInputs.symbols(parameter_layout, ca.MX)
    previous = alpha_prev_fn(x=x, c_prev=c_prev, c=c_k, **extra.keywords("wind_prev"))
    alpha_prev, airspeed_prev = previous["alpha"], previous["U"]
    u = inputs.pack(c_prev, c_k, c_next, x[layout.p], alpha_prev, airspeed_prev, extra)
    rigid = integrator_step.function(x=x[layout.base], thetas=extra.thetas(c_prev, c_k, c_next), u=u)
    new = new_fn(x=x, x_next=rigid["x_next"], c=c_k, c_next=c_next, alpha_prev=alpha_prev, U_prev=airspeed_prev,
                 **extra.keywords("wind"))
    x_next = ca.vertcat(rigid["x_next"], new["p_next"])
    args = [x, c_prev, c_k, c_next] + extra.args("parameters", "wind_prev", "wind")
    names_in = ["x", "c_prev", "c", "c_next"] + extra.names("parameters", "wind_prev", "wind")
    step_fn = ca.Function("aircraft_step", args, [x_next, rigid["health"]], names_in, ["x_next", "health"])
    rollout_fn = ca.Function("aircraft_rollout_step", args,
                             [x_next, rigid["health"], new["alpha"], new["U"], new["alpha_rate"]], names_in,
                             ["x_next", "health", "alpha", "U", "alpha_rate"])
    return step_fn, rollout_fn


def _defect_function(layout: StateLayout, inputs: StepInputLayout, residual: vi.StepResidual,
                     alpha_prev_fn: ca.Function, new_fn: ca.Function,
                     parameter_layout: ParameterLayout | None) -> ca.Function:
    """SX Function (x, x_next, c_prev, c, c_next[, parameters, wind_prev, wind]) -> defect
    (layout.size), zero exactly when x_next = step(x, c_prev, c, c_next)[0] (the residual form
    of the step, rows aligned with the state layout):

        defect[r]      = r_{k+1} - (r_k + h v_{k+1/2})                       kinematics
        defect[q]      = q_{k+1} - q_k (x) f(h omega_{k+1/2} / 2)             kinematics
        defect[v, w]   = D2 L_d(g_{k-1}, g_k) + F+_{k-1} + D1 L_d(g_k, g_{k+1}) + F-_k   (DEL)
        defect[p]      = p_{k+1/2} - lag_step(p_{k-1/2}, inputs at t_k)       GK update

    with v_{k+1/2}, omega_{k+1/2} read from x_next.  Units: m, 1, N s (momentum), 1.
    """
    x = ca.SX.sym("x", layout.size)
    x_next = ca.SX.sym("x_next", layout.size)
    c_prev, c_k, c_next = (ca.SX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    extra = _ExtraInputs.symbols(parameter_layout, ca.SX)
    previous = alpha_prev_fn(x=x, c_prev=c_prev, c=c_k, **extra.keywords("wind_prev"))
    alpha_prev, airspeed_prev = previous["alpha"], previous["U"]
    u = inputs.pack(c_prev, c_k, c_next, x[layout.p], alpha_prev, airspeed_prev, extra)
    base, base_next = x[layout.base], x_next[layout.base]
    half_step_velocities = ca.vertcat(base_next[layout.v], base_next[layout.omega])
    kinematic = base_next - residual.next_state(w=half_step_velocities, x=base)["x_next"]
    momentum_balance = residual.constraint(x=base, x_next=base_next, thetas=extra.thetas(c_prev, c_k, c_next), u=u,
                                           z=ca.SX.zeros(residual.n_z))["res"]
    rows = [kinematic[layout.r], kinematic[layout.q], momentum_balance]
    if layout.n_p:
        gk = new_fn(x=x, x_next=base_next, c=c_k, c_next=c_next, alpha_prev=alpha_prev, U_prev=airspeed_prev,
                    **extra.keywords("wind"))
        rows.append(x_next[layout.p] - gk["p_next"])
    return ca.Function("aircraft_defect", [x, x_next, c_prev, c_k, c_next] + extra.args("parameters", "wind_prev", "wind"),
                       [ca.vertcat(*rows)],
                       ["x", "x_next", "c_prev", "c", "c_next"] + extra.names("parameters", "wind_prev", "wind"),
                       ["defect"])


def _kinematics_function(model: _AeroModel) -> ca.Function:
    """strip_kinematics(v_body, omega, theta) -> (alpha, U): a body held at a given motion."""
    v_body, omega = ca.SX.sym("v_body", 3), ca.SX.sym("omega", 3)
    theta = ca.SX.sym("theta", CONTROLS.theta.stop - CONTROLS.theta.start)
    identity = ca.DM([1, 0, 0, 0])
    flow = model.flow(identity, identity, v_body, omega, theta, theta)
    return ca.Function("strip_kinematics", [v_body, omega, theta],
                       [ca.vertcat(*flow.alpha), ca.vertcat(*flow.airspeed)],
                       ["v_body", "omega", "theta"], ["alpha", "U"])


def _centre_of_mass_function(multibody: Multibody, extra: _ExtraInputs) -> ca.Function:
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


def _build_functions(config: AircraftConfig, multibody: Multibody, strips: tuple, layout: StateLayout,
                     aero: str, h: float, newton_tol: float, max_iter: int,
                     parameter_layout: ParameterLayout | None) -> dict:
    """Every Function of the aircraft: baked (``parameter_layout`` None: the case file's numbers,
    still air) or parametric (parameters and winds as inputs, ``ParametricFunctions``)."""
    model = _AeroModel(config, strips, aero, h)
    extra = _ExtraInputs.symbols(parameter_layout, ca.SX)
    inputs = StepInputLayout(layout.n_p, parameter_layout.size if extra.parametric else 0,
                             WIND_SIZE if extra.parametric else 0)
    dlag = vi.build_discrete_lagrangian(multibody.lagrangian_function(parametric=extra.parametric), h)
    residual = vi.build_step_residual(dlag, _force_callback(model, inputs, extra), n_u=inputs.size)
    integrator_step = vi.build_step(residual, newton_tol=newton_tol, max_iter=max_iter)
    interval_fn, alpha_prev_fn, p0_fn = _interval_functions(model, multibody, layout, extra)
    new_fn = _gk_update_function(model, layout, extra)
    step_fn, rollout_fn = _step_functions(layout, inputs, integrator_step, alpha_prev_fn, new_fn, parameter_layout)
    return dict(step_input_layout=inputs, discrete_lagrangian=dlag, step_residual=residual,
                integrator_step=integrator_step, step=step_fn, rollout_step=rollout_fn,
                defect=_defect_function(layout, inputs, residual, alpha_prev_fn, new_fn, parameter_layout),
                interval=interval_fn, p0_of_interval=p0_fn, new_interval=new_fn,
                centre_of_mass_body=_centre_of_mass_function(multibody, extra))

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
    ``step_input_layout``).  These are built with the case file's numbers in the expression
    graph and still air; ``parametric`` (built on first use) has the same Functions with the
    parameters (``parameter_layout``) and the interval winds as inputs.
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
    parameter_layout: ParameterLayout
    newton_tol: float
    max_iter: int

    @cached_property
    def parametric(self) -> ParametricFunctions:
        """The Functions with the parameters and the interval winds as inputs (built once, on
        first use; docs/aircraft.md, "Parametric step and wind")."""
        functions = _build_functions(self.config, self.multibody, self.strips, self.state_layout, self.aero,
                                     self.h, self.newton_tol, self.max_iter, self.parameter_layout)
        names = [f.name for f in dataclasses.fields(ParametricFunctions) if f.name != "layout"]
        return ParametricFunctions(layout=self.parameter_layout, **{n: functions[n] for n in names})

    def parameters(self, parameters=None) -> np.ndarray:
        """The parameter vector: nominal for None, a dict of overrides of it, or a vector (checked)."""
        if parameters is None:
            return self.parameter_layout.nominal
        if isinstance(parameters, dict):
            return self.parameter_layout.pack(parameters)
        return self.parameter_layout.check(parameters)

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
                      control_prev=None, control=None, separation=None, parameters=None,
                      wind=None) -> np.ndarray:
        """x_0 at rest in the given motion: inertial ``velocity`` of O, body ``angular_velocity``.

        Discrete momentum matched to the continuous one at t_0 (variational.initial_state);
        the GK states start at their quasistatic value p0(alpha) of the first interval
        unless ``separation`` (n_strips) is given.  ``parameters`` (see ``parameters()``) and
        ``wind`` (inertial, 3, of the first interval) use the parametric Functions.
        """
        layout = self.state_layout
        control = CONTROLS.pack() if control is None else np.asarray(control, float)
        control_prev = control if control_prev is None else np.asarray(control_prev, float)
        parametric = parameters is not None or wind is not None
        theta_prev, theta = control_prev[CONTROLS.theta], control[CONTROLS.theta]
        dlag = self.discrete_lagrangian
        if parametric:
            values = self.parameters(parameters)
            wind = np.zeros(WIND_SIZE) if wind is None else np.asarray(wind, float).reshape(WIND_SIZE)
            mass = values[self.parameter_layout.mass]
            theta_prev, theta = np.concatenate([theta_prev, mass]), np.concatenate([theta, mass])
            dlag = self.parametric.discrete_lagrangian
        x = np.zeros(layout.size)
        x[layout.base] = vi.initial_state(dlag, position, attitude, velocity, angular_velocity, theta_prev, theta)
        if layout.n_p == 0:
            return x
        if separation is None and parametric:
            separation = np.array(self.parametric.p0_of_interval(x, control_prev, control, values, wind)).ravel()
        elif separation is None:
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
                   gravity: float | None = None, newton_tol: float = 1e-12, max_iter: int = 25) -> Aircraft:
    """Assemble the aircraft of ``config`` (AircraftConfig or case-file path; required).

    ``aero`` in {"gk", "quasistatic", "none"}; ``h`` the step (s); ``gravity`` overrides
    the case file.  Builds every expression once (SX, the case file's numbers baked in, still
    air) and returns an :class:`Aircraft`; its ``parametric`` Functions take the parameters and
    the wind as inputs.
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
    layout = StateLayout(tuple(name for s in strips for name in s.strip_names()), aero)
    functions = _build_functions(config, multibody, strips, layout, aero, h, newton_tol, max_iter, None)
    return Aircraft(config=config, aero=aero, h=h, state_layout=layout, control_layout=CONTROLS, strips=strips,
                    multibody=multibody, kinematics=_kinematics_function(_AeroModel(config, strips, aero, h)),
                    parameter_layout=ParameterLayout.build(multibody, strips), newton_tol=float(newton_tol),
                    max_iter=int(max_iter), **functions)


def aircraft_parameter_layout(config: AircraftConfig | str) -> ParameterLayout:
    """The parameter layout of the aircraft of ``config`` without building its Functions."""
    config = _resolve_config(config, None)
    return ParameterLayout.build(build_multibody(config), build_strips(config))
