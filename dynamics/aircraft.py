"""The aircraft: multibody + strips + propulsion as ONE discrete step casadi.Function.

Layouts (see also docs/aircraft.md)
-----------------------------------
State x_k (``StateLayout``, size 13 + n_p)::

    [ r_k (0:3)  inertial NED position of O
      q_k (3:7)  attitude quaternion, scalar first, body -> inertial
      v   (7:10) inertial velocity of O over [t_{k-1}, t_k]   (v_{k-1/2})
      w  (10:13) body angular velocity over [t_{k-1}, t_k]    (omega_{k-1/2})
      p  (13:13+n_p) Goman-Khrabrov separation state of every strip at t_k ]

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

Aerodynamics of the interval [t_a, t_b] are evaluated at its midpoint: attitude
q_mid = (q_a + q_b)/|q_a + q_b|, joint angles and rates the mean of the node values,
velocities the interval's v, omega.  GK update (exact exponential, frozen inputs)::

    alpha_dot_k = wrap(alpha_{k+1/2} - alpha_{k-1/2}) / h
    p_{k+1} = p0* + (p_k - p0*) exp(-h / tau1),  p0* = p0(alpha_{k+1/2} - tau2 alpha_dot_k)

with tau from U_{k+1/2}; alpha_{k-1/2} is recomputed from x_k.  The loads of the
interval [t_k, t_{k+1}] use p_{k+1} (so the previous interval, seen from x_{k+1},
uses exactly the same p and the discrete forces are consistent between steps).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np

from . import quaternion as quat
from . import variational as vi
from .aerofoil import p_update, wrap_angle
from .airframe import JOINT_NAMES, AircraftConfig, load_aircraft
from .multibody import Multibody, RigidComponent, Wing, joint_angular_velocity, joint_rotation
from .strip import (fuselage_drag, horizontal_tail_strips, quasistatic_separation,
                    section_air_velocity, section_coefficients, section_flow, section_loads,
                    vertical_tail_strips, wing_strips)

AERO_MODES = ("gk", "quasistatic", "none")
WING_SIDES = ("left", "right")
SURFACE_CONTROLS = ("throttle", "elevator", "rudder")
ANGLE_NAMES = tuple(f"{joint}_{side}" for side in WING_SIDES for joint in JOINT_NAMES)
RATE_NAMES = tuple(f"{name}_rate" for name in ANGLE_NAMES)
CONTROL_NAMES = SURFACE_CONTROLS + ANGLE_NAMES + RATE_NAMES
BASE_STATE_NAMES = ("r_north", "r_east", "r_down", "q0", "q1", "q2", "q3",
                    "v_north", "v_east", "v_down", "omega_x", "omega_y", "omega_z")


@dataclass(frozen=True)
class StateLayout:
    """Names and slices of the aircraft state vector (see module docstring)."""

    strip_names: tuple
    aero: str

    r: ClassVar[slice] = slice(0, 3)
    q: ClassVar[slice] = slice(3, 7)
    v: ClassVar[slice] = slice(7, 10)
    omega: ClassVar[slice] = slice(10, 13)
    base: ClassVar[slice] = slice(0, 13)

    @property
    def n_p(self) -> int:
        return len(self.strip_names) if self.aero == "gk" else 0

    @property
    def p(self) -> slice:
        return slice(13, 13 + self.n_p)

    @property
    def size(self) -> int:
        return 13 + self.n_p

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
    """Names and slices of the control vector at one node (see module docstring)."""

    names: ClassVar[tuple] = CONTROL_NAMES
    throttle: ClassVar[int] = 0
    elevator: ClassVar[int] = 1
    rudder: ClassVar[int] = 2
    surfaces: ClassVar[slice] = slice(0, 3)
    angles: ClassVar[slice] = slice(3, 9)
    rates: ClassVar[slice] = slice(9, 15)
    theta: ClassVar[slice] = slice(3, 15)
    size: ClassVar[int] = 15

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"unknown control name {name!r}; known: {', '.join(self.names)}") from None

    def pack(self, throttle=0.0, elevator=0.0, rudder=0.0, angles=(0.0,) * 6, rates=(0.0,) * 6) -> np.ndarray:
        """Control vector from its parts (angles and rates in ANGLE_NAMES order, rad)."""
        out = np.zeros(self.size)
        out[self.throttle], out[self.elevator], out[self.rudder] = throttle, elevator, rudder
        out[self.angles] = np.asarray(angles, float).reshape(6)
        out[self.rates] = np.asarray(rates, float).reshape(6)
        return out

    def symmetric(self, throttle=0.0, elevator=0.0, sweep=0.0, dihedral=0.0, incidence=0.0,
                  sweep_rate=0.0, dihedral_rate=0.0, incidence_rate=0.0, rudder=0.0) -> np.ndarray:
        """Symmetric-wing control vector (both wings at the same angles, rad): longitudinal studies."""
        wing = [sweep, dihedral, incidence]
        wing_rate = [sweep_rate, dihedral_rate, incidence_rate]
        return self.pack(throttle, elevator, rudder, wing + wing, wing_rate + wing_rate)


CONTROLS = ControlLayout()


def build_multibody(config: AircraftConfig, gravity: float | None = None) -> Multibody:
    """Multibody of the airframe: fuselage plus wings (left, right) in that order."""
    fus = config.fuselage.mass
    body = RigidComponent("fuselage", fus.mass_kg, fus.centre_of_mass_m, fus.inertia_tensor())
    wm = config.wing.mass
    right = Wing(RigidComponent("right_wing", wm.mass_kg, wm.centre_of_mass_m, wm.inertia_tensor()),
                 config.wing.hinge_point_m, 1)
    left = right.mirrored("left_wing")
    g = config.environment.gravity_m_s2 if gravity is None else gravity
    return Multibody(body, (left, right), g)


def build_strips(config: AircraftConfig) -> tuple:
    """Strip sets in state order: left wing, right wing, horizontal tail, vertical tail."""
    return (wing_strips(config.wing, -1, "left_wing"), wing_strips(config.wing, 1, "right_wing"),
            horizontal_tail_strips(config.horizontal_tail), vertical_tail_strips(config.vertical_tail))


def _wing_index(component: str) -> int:
    return {"left_wing": 0, "right_wing": 1}[component]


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
    angles = 0.5 * (theta_a[0:6] + theta_b[0:6])
    rates = 0.5 * (theta_a[6:12] + theta_b[6:12])
    out = _IntervalFlow([], [], [], [], [], [], [], [], [], v_body, omega, q_mid)
    for strip_set in strips:
        if strip_set.component == "fuselage":
            rotation, hinge, w_rel = ca.DM.eye(3), ca.DM.zeros(3), ca.DM.zeros(3)
        else:
            i = _wing_index(strip_set.component)
            side = -1 if i == 0 else 1
            s = [angles[3 * i + j] for j in range(3)]
            s_dot = [rates[3 * i + j] for j in range(3)]
            rotation = joint_rotation(side, *s)
            w_rel = joint_angular_velocity(side, *s, *s_dot)
            hinge = ca.DM(strip_set.hinge_m)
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

    ``surfaces`` = [throttle, elevator, rudder] (interval mean); ``p_values`` one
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
            if strip_set.flap == "elevator":
                shift = strip_set.flap_effectiveness * surfaces[1]
            elif strip_set.flap == "rudder":
                shift = strip_set.flap_effectiveness * surfaces[2]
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
    thrust = surfaces[0] * prop.max_thrust_n * (1 - ca.dot(prop_velocity, axis) / prop.zero_thrust_speed_m_s)
    force += thrust * axis
    torque += ca.cross(position, thrust * axis)
    thrust_power = thrust * ca.dot(axis, prop_velocity)
    return force, torque, aero_power, thrust_power


# ----------------------------------------------------------------------------------------
# the aircraft
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Aircraft:
    """An assembled aircraft and its CasADi Functions (see module docstring).

    Functions (all casadi.Function):
      step(x, c_prev, c, c_next) -> (x_next, health)
      rollout_step(x, c_prev, c, c_next) -> (x_next, health, alpha, U, alpha_rate)
          the step plus strip alpha, U over [t_k, t_{k+1}] and alpha_dot_k (for mapaccum)
      interval(x, c_prev, c) -> (alpha, U, force_body, torque_body, aero_power,
          thrust_power, energy) of the interval [t_{k-1}, t_k] described by x_k
          (energy = T + V at the interval midpoint, J)
      kinematics(v_body, omega, theta) -> (alpha, U) of every strip for a body held
          at velocity v_body and rate omega with joint angles/rates theta (12)
      centre_of_mass_body(angles[6]) -> centre of mass (body frame)
    """

    config: AircraftConfig
    aero: str
    h: float
    state_layout: StateLayout
    control_layout: ControlLayout
    strips: tuple
    multibody: Multibody
    discrete_lagrangian: vi.DiscreteLagrangian
    step_residual: vi.StepResidual
    step: ca.Function
    rollout_step: ca.Function
    interval: ca.Function
    kinematics: ca.Function
    centre_of_mass_body: ca.Function
    _extras: dict = field(default_factory=dict, repr=False, compare=False)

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

    @property
    def p0_of_interval(self) -> ca.Function:
        """Function (x, c_prev, c) -> p0(alpha) of every strip over the interval described by x."""
        return self._extras["p0_of_interval"]

    @property
    def defect(self) -> ca.Function:
        """Residual form of the step: SX Function (x, x_next, c_prev, c, c_next) -> defect
        (state_layout.size), zero exactly when x_next = step(x, c_prev, c, c_next)[0]; rows
        [r, q]: kinematics, [v, omega]: the DEL equation (N s), [p]: the GK update (see
        docs/aircraft.md, "Residual form of the step")."""
        return self._extras["defect"]

    @property
    def new_interval(self) -> ca.Function:
        """Function (x_k, x_next[0:13], c_k, c_next, alpha_prev) -> (p_next, alpha, U, alpha_rate):
        the GK update and the strip flow of [t_k, t_{k+1}] (alpha_prev: alpha of [t_{k-1}, t_k])."""
        return self._extras["new_interval"]

    # -- initial state ---------------------------------------------------------------
    def initial_state(self, position=(0.0, 0.0, 0.0), attitude=(1.0, 0.0, 0.0, 0.0),
                      velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0),
                      control_prev=None, control=None, separation=None) -> np.ndarray:
        """x_0 at rest in the given motion: inertial ``velocity`` of O, body ``angular_velocity``.

        Discrete momentum matched to the continuous one at t_0 (variational.initial_state);
        the GK states start at their quasistatic value p0(alpha) of the first interval
        unless ``separation`` (n_strips) is given.
        """
        control = CONTROLS.pack() if control is None else np.asarray(control, float)
        control_prev = control if control_prev is None else np.asarray(control_prev, float)
        base = vi.initial_state(self.discrete_lagrangian, position, attitude, velocity, angular_velocity,
                                control_prev[CONTROLS.theta], control[CONTROLS.theta])
        if self.state_layout.n_p == 0:
            return base
        if separation is None:
            padded = np.concatenate([base, np.zeros(self.state_layout.n_p)])
            separation = np.array(self.p0_of_interval(padded, control_prev, control)).ravel()
        separation = np.asarray(separation, float).reshape(self.state_layout.n_p)
        return np.concatenate([base, separation])

    def level_flight_state(self, speed, pitch=0.0, altitude=100.0, control=None) -> np.ndarray:
        """Wings-level flight along north at ``speed`` (m/s) with pitch attitude ``pitch`` (rad)
        and the velocity along the horizon (so alpha = pitch for a straight wing)."""
        q = quat.from_euler(0.0, pitch, 0.0)
        return self.initial_state(position=(0.0, 0.0, -altitude), attitude=np.asarray(q, float),
                                  velocity=(speed, 0.0, 0.0), control=control)

    # -- output helpers --------------------------------------------------------------
    def energy(self, x, c_prev, c) -> float:
        """Mechanical energy T + V (J) of the interval ending at x (midpoint values)."""
        return float(self.interval(x, c_prev, c)[6])

    def momentum(self, x, c_prev, c):
        """(P inertial, H inertial about the origin) of the unforced discrete momentum at x."""
        n = self.control_layout.theta
        th_a, th_b = np.asarray(c_prev)[n], np.asarray(c)[n]
        xb = np.asarray(x)[:13]
        P, _ = self.step_residual.momentum(xb, th_a, th_b)
        H = self.step_residual.angular_momentum_inertial(xb, th_a, th_b)
        return np.array(P).ravel(), np.array(H).ravel()

    def centre_of_mass(self, x, joint_angles) -> np.ndarray:
        return self.multibody.centre_of_mass_inertial(np.asarray(x)[0:3], np.asarray(x)[3:7], joint_angles)


def strip_semichords(strips) -> np.ndarray:
    """Semichord b = c/2 of every strip of the strip sets ``strips`` (m), in strip order."""
    return np.concatenate([0.5 * s.chord_m for s in strips])


def _defect_function(layout: StateLayout, residual: vi.StepResidual, alpha_prev_fn: ca.Function,
                     new_fn: ca.Function) -> ca.Function:
    """SX Function (x, x_next, c_prev, c, c_next) -> defect (layout.size), zero exactly when
    x_next = step(x, c_prev, c, c_next)[0] (the residual form of the step, rows aligned with
    the state layout):

        defect[r]      = r_{k+1} - (r_k + h v_{k+1/2})                       kinematics
        defect[q]      = q_{k+1} - q_k (x) f(h omega_{k+1/2} / 2)             kinematics
        defect[v, w]   = D2 L_d(g_{k-1}, g_k) + F+_{k-1} + D1 L_d(g_k, g_{k+1}) + F-_k   (DEL)
        defect[p]      = p_{k+1} - p_update(p_k, inputs of [t_k, t_{k+1}])   GK update

    with v_{k+1/2}, omega_{k+1/2} read from x_next.  Units: m, 1, N s (momentum), 1.
    """
    x = ca.SX.sym("x", layout.size)
    x_next = ca.SX.sym("x_next", layout.size)
    c_prev, c_k, c_next = (ca.SX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    alpha_prev = alpha_prev_fn(x, c_prev, c_k)
    thetas = ca.vertcat(c_prev[CONTROLS.theta], c_k[CONTROLS.theta], c_next[CONTROLS.theta])
    parts = [c_prev[CONTROLS.surfaces], c_k[CONTROLS.surfaces], c_next[CONTROLS.surfaces]]
    if layout.n_p:
        parts += [x[layout.p], alpha_prev]
    u = ca.vertcat(*parts)
    base, base_next = x[layout.base], x_next[layout.base]
    half_step_velocities = ca.vertcat(base_next[layout.v], base_next[layout.omega])
    kinematic = base_next - residual.next_state(half_step_velocities, base)
    momentum_balance = residual.constraint(base, base_next, thetas, u, ca.SX.zeros(residual.n_z))
    rows = [kinematic[layout.r], kinematic[layout.q], momentum_balance]
    if layout.n_p:
        rows.append(x_next[layout.p] - new_fn(x, base_next, c_k, c_next, alpha_prev)[0])
    return ca.Function("aircraft_defect", [x, x_next, c_prev, c_k, c_next], [ca.vertcat(*rows)],
                       ["x", "x_next", "c_prev", "c", "c_next"], ["defect"])


def build_aircraft(config: AircraftConfig | str | None = None, aero: str = "gk", h: float = 1e-3,
                   gravity: float | None = None, newton_tol: float = 1e-12, max_iter: int = 25,
                   wind_body=None) -> Aircraft:
    """Assemble the aircraft of ``config`` (AircraftConfig, case-file path or None = default).

    ``aero`` in {"gk", "quasistatic", "none"}; ``h`` the step (s); ``gravity`` overrides
    the case file.  Builds every expression once (SX) and returns an :class:`Aircraft`.
    """
    if aero not in AERO_MODES:
        raise ValueError(f"aero must be one of {AERO_MODES}, got {aero!r}")
    h = float(h)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"step size h must be positive, got {h}")
    if config is None or isinstance(config, (str, bytes)) or hasattr(config, "__fspath__"):
        config = load_aircraft(config)
    if gravity is not None:
        config = config.with_gravity(gravity)
    multibody = build_multibody(config)
    strips = build_strips(config)
    for strip_set in strips:
        if strip_set.component != "fuselage":
            hinge = multibody.wings[_wing_index(strip_set.component)].hinge
            if not np.allclose(hinge, strip_set.hinge_m):
                raise ValueError(f"{strip_set.name}: strip hinge {strip_set.hinge_m} != multibody hinge {hinge}")
    strip_names = tuple(name for s in strips for name in s.strip_names())
    n_strips = len(strip_names)
    state_layout = StateLayout(strip_names, aero)
    n_p = state_layout.n_p
    semichord = strip_semichords(strips)
    params = [s.aerofoil for s in strips for _ in range(s.count)]
    wind = None if wind_body is None else ca.DM(np.asarray(wind_body, float))

    dlag = vi.build_discrete_lagrangian(multibody.lagrangian_function(), h)
    n_surf = 3
    # integrator step input u = [surfaces at k-1, k, k+1 (9), p_k (n_p), alpha_{k-1/2} (n_p)]
    n_u = 3 * n_surf + 2 * n_p

    def alpha_rates(flow, alpha_prev):
        """alpha_dot_k = wrap(alpha_{k+1/2} - alpha_{k-1/2}) / h of every strip in ``alpha_prev``."""
        return [wrap_angle(flow.alpha[i] - alpha_prev[i]) / h for i in range(len(alpha_prev))]

    def p_next_of(flow, p_k, rates):
        """GK update p_k -> p_{k+1} of every strip (exact exponential, inputs of [t_k, t_{k+1}])."""
        return [p_update(p_k[i], flow.alpha[i], rates[i], flow.airspeed[i], float(semichord[i]), h, params[i])
                for i in range(n_p)]

    def force(interval: vi.Interval):
        u = interval.u
        s_prev, s_k, s_next = u[0:3], u[3:6], u[6:9]
        p_k = u[9:9 + n_p]
        alpha_prev = [u[9 + n_p + i] for i in range(n_p)]
        flow = interval_flow(strips, interval.q_a, interval.q_b, interval.v, interval.omega,
                             interval.theta_a, interval.theta_b, wind)
        if interval.current:
            surfaces = 0.5 * (s_k + s_next)
            p_values = p_next_of(flow, p_k, alpha_rates(flow, alpha_prev)) if aero == "gk" else None
        else:
            surfaces = 0.5 * (s_prev + s_k)
            p_values = [p_k[i] for i in range(n_p)] if aero == "gk" else None
        f_body, torque, _, _ = interval_loads(config, strips, flow, surfaces, p_values, aero)
        return quat.rotate(flow.q_mid, f_body), torque

    residual = vi.build_step_residual(dlag, force, n_u=n_u)
    integrator_step = vi.build_step(residual, newton_tol=newton_tol, max_iter=max_iter)

    # ---- interval [t_{k-1}, t_k] described by x_k (SX) ---------------------------------
    x = ca.SX.sym("x", state_layout.size)
    c_prev = ca.SX.sym("c_prev", CONTROLS.size)
    c_k = ca.SX.sym("c", CONTROLS.size)
    r, q, v, w = x[0:3], x[3:7], x[7:10], x[10:13]
    q_prev = quat.multiply(q, quat.conjugate(quat.increment(h * w / 2)))
    r_prev = r - h * v
    th_a, th_b = c_prev[CONTROLS.theta], c_k[CONTROLS.theta]
    flow = interval_flow(strips, q_prev, q, v, w, th_a, th_b, wind)
    surfaces = 0.5 * (c_prev[CONTROLS.surfaces] + c_k[CONTROLS.surfaces])
    p_values = [x[13 + i] for i in range(n_p)] if aero == "gk" else None
    f_body, torque, aero_power, thrust_power = interval_loads(config, strips, flow, surfaces, p_values, aero)
    # mechanical energy at the interval midpoint: T from the gravity-free Lagrangian
    mb_free = dataclasses.replace(multibody, gravity=0.0)
    th_mid = 0.5 * (th_a + th_b)
    r_mid, q_mid = 0.5 * (r + r_prev), flow.q_mid
    kinetic = mb_free.lagrangian_expression(r_mid, q_mid, v, w, th_mid)
    lagrangian = multibody.lagrangian_expression(r_mid, q_mid, v, w, th_mid)
    energy = 2 * kinetic - lagrangian
    alpha_vec = ca.vertcat(*flow.alpha)
    speed_vec = ca.vertcat(*flow.airspeed)
    interval_fn = ca.Function(
        "aircraft_interval", [x, c_prev, c_k],
        [alpha_vec, speed_vec, f_body, torque, aero_power, thrust_power, energy],
        ["x", "c_prev", "c"], ["alpha", "U", "force_body", "torque_body", "aero_power",
                               "thrust_power", "energy"])
    alpha_prev_fn = ca.Function("alpha_prev", [x, c_prev, c_k], [alpha_vec])
    quasistatic_p = ca.vertcat(*[quasistatic_separation(flow.alpha[i], params[i]) for i in range(n_strips)])
    p0_fn = ca.Function("p0_of_interval", [x, c_prev, c_k], [quasistatic_p])

    # ---- the new interval [t_k, t_{k+1}] seen from (x_k, x_{k+1}) ------------------------
    x_next13 = ca.SX.sym("x_next", 13)
    c_next = ca.SX.sym("c_next", CONTROLS.size)
    alpha_prev_sym = ca.SX.sym("alpha_prev", n_strips)
    flow_new = interval_flow(strips, q, x_next13[3:7], x_next13[7:10], x_next13[10:13],
                             th_b, c_next[CONTROLS.theta], wind)
    # the same alpha_dot feeds the GK update and the trajectory output
    rates_new = alpha_rates(flow_new, [alpha_prev_sym[i] for i in range(n_strips)])
    p_new = ca.vertcat(*p_next_of(flow_new, [x[13 + i] for i in range(n_p)], rates_new)) if n_p else ca.SX.zeros(0)
    new_fn = ca.Function("new_interval", [x, x_next13, c_k, c_next, alpha_prev_sym],
                         [p_new, ca.vertcat(*flow_new.alpha), ca.vertcat(*flow_new.airspeed), ca.vertcat(*rates_new)])

    # ---- composed MX step ------------------------------------------------------------
    X = ca.MX.sym("x", state_layout.size)
    Cp, C, Cn = (ca.MX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    alpha_prev = alpha_prev_fn(X, Cp, C)
    thetas = ca.vertcat(Cp[CONTROLS.theta], C[CONTROLS.theta], Cn[CONTROLS.theta])
    parts = [Cp[CONTROLS.surfaces], C[CONTROLS.surfaces], Cn[CONTROLS.surfaces]]
    if n_p:
        parts += [X[13:], alpha_prev]
    u = ca.vertcat(*parts)
    x13_next, _, health = integrator_step.function(X[0:13], thetas, u)
    p_next, alpha_new, speed_new, rate = new_fn(X, x13_next, C, Cn, alpha_prev)
    x_next = ca.vertcat(x13_next, p_next)
    names_in = ["x", "c_prev", "c", "c_next"]
    step_fn = ca.Function("aircraft_step", [X, Cp, C, Cn], [x_next, health], names_in, ["x_next", "health"])
    rollout_fn = ca.Function("aircraft_rollout_step", [X, Cp, C, Cn],
                             [x_next, health, alpha_new, speed_new, rate], names_in,
                             ["x_next", "health", "alpha", "U", "alpha_rate"])

    # ---- residual form of the step: defect(x, x_next, c_prev, c, c_next) ---------------
    defect_fn = _defect_function(state_layout, residual, alpha_prev_fn, new_fn)

    # ---- kinematics of a body held at (v_body, omega) -----------------------------------
    vb, om, th = ca.SX.sym("v_body", 3), ca.SX.sym("omega", 3), ca.SX.sym("theta", 12)
    ident = ca.DM([1, 0, 0, 0])
    kin = interval_flow(strips, ident, ident, vb, om, th, th, wind)
    kin_fn = ca.Function("strip_kinematics", [vb, om, th],
                         [ca.vertcat(*kin.alpha), ca.vertcat(*kin.airspeed)],
                         ["v_body", "omega", "theta"], ["alpha", "U"])

    # ---- centre of mass in the body frame as a function of the joint angles ------------------
    angles_sym = ca.SX.sym("angles", 6)
    parts_cm = multibody.components_body_frame(angles_sym, ca.SX.zeros(6))
    com_expr = sum(m * c for m, c, _, _, _ in parts_cm) / multibody.total_mass
    com_fn = ca.Function("centre_of_mass_body", [angles_sym], [com_expr], ["angles"], ["com"])

    return Aircraft(config=config, aero=aero, h=h, state_layout=state_layout, control_layout=CONTROLS,
                    strips=strips, multibody=multibody, discrete_lagrangian=dlag, step_residual=residual,
                    step=step_fn, rollout_step=rollout_fn, interval=interval_fn, kinematics=kin_fn,
                    centre_of_mass_body=com_fn,
                    _extras={"p0_of_interval": p0_fn, "new_interval": new_fn, "integrator_step": integrator_step,
                             "defect": defect_fn})
