"""Aerodynamics of one interval [t_a, t_b] of the aircraft: strip flow and loads at its midpoint.

Attitude q_mid = (q_a + q_b)/|q_a + q_b|, joint angles and rates the mean of the node values,
velocities the interval's v, omega (docs/aircraft.md).  ``AeroModel`` bundles the strips,
aerodynamics mode and step the aircraft's Functions share (flow, loads, alpha-dot and the GK
update of an interval, ``aerofoil.lag_step``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from . import quaternion as quat
from .aerofoil import lag_step, node_inputs
from .angle_lag import lag_drive_step, uses_angle_lag
from .airframe import AircraftConfig
from .induced import (added_mass_loads, carry_through_loads, circulation_preconditioner, circulation_residual,
                      effective_flow, influence,
                      lifting_line_count, relaxed_circulation, strip_circulation)
from .layouts import CONTROLS
from .strip import (fuselage_drag, mirror_images, quasistatic_separation, section_air_velocity,
                    section_coefficients, section_flow, section_loads, strip_semichords)

__all__ = ["IntervalFlow", "interval_flow", "interval_loads", "AeroModel"]


@dataclass
class IntervalFlow:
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
    air_velocity: list = field(default_factory=list)  # V of every strip (section_air_velocity)


def _midpoint_attitude(q_a, q_b):
    s = q_a + q_b
    return s / ca.norm_2(s)


def interval_flow(strips, q_a, q_b, v, omega, joints_a, joints_b, wind=None, images=None) -> IntervalFlow:
    """Strip kinematics over an interval at its midpoint (see module docstring); ``wind``: the
    interval's inertial wind (3, uniform over the aircraft) or None (still air); ``joints_a``,
    ``joints_b`` the joint angles and rates (``c[CONTROLS.joints]``) at its two nodes.
    ``images`` ({strip: its mirror image}, :func:`mirror_images`; symmetric flight only): those
    strips' flows are their images' reflected (:func:`_append_image`), not computed."""
    q_mid = _midpoint_attitude(q_a, q_b)
    v_body = quat.rotate_inverse(q_mid, v)
    wind_body = None if wind is None else quat.rotate_inverse(q_mid, wind)
    angles = 0.5 * (joints_a[CONTROLS.joint_angles] + joints_b[CONTROLS.joint_angles])
    rates = 0.5 * (joints_a[CONTROLS.joint_rates] + joints_b[CONTROLS.joint_rates])
    out = IntervalFlow([], [], [], [], [], [], [], [], [], v_body, omega, q_mid, wind_body)
    images = images or {}
    for strip_set in strips:
        rotation, hinge, omega_rel = strip_set.placement(angles, rates)
        for j in range(strip_set.count):
            if len(out.alpha) in images:
                _append_image(out, images[len(out.alpha)])
                continue
            arm = ca.mtimes(rotation, ca.DM(strip_set.quarter_chord_m[j]))
            point = hinge + arm
            point_rate = ca.cross(omega_rel, arm)
            t = ca.mtimes(rotation, ca.DM(strip_set.chord_axis[j]))
            n = ca.mtimes(rotation, ca.DM(strip_set.normal_axis[j]))
            air = section_air_velocity(v_body, omega, point, point_rate, wind_body)
            alpha, airspeed, v_t, v_n = section_flow(air, t, n)
            out.air_velocity.append(air)
            out.alpha.append(alpha)
            out.airspeed.append(airspeed)
            out.v_t.append(v_t)
            out.v_n.append(v_n)
            out.point.append(point)
            out.point_velocity.append(v_body + ca.cross(omega, point) + point_rate)
            out.chord_axis.append(t)
            out.normal_axis.append(n)
            out.rotation_rate.append(omega + omega_rel)
    return out


#: the mirror y -> -y of a body-frame polar vector (a pseudo-vector's is its negative)
_REFLECT = ca.DM([1.0, -1.0, 1.0])


def _append_image(out: IntervalFlow, k: int) -> None:
    """Append to ``out`` the mirror image of its strip ``k``: the same section flow (alpha, U,
    V_t, V_n: the image's expressions, not new ones), polar vectors reflected, the rotation rate
    (a pseudo-vector) reflected and negated.  Exact in symmetric flight (docs/ocp.md, "Symmetric flight")."""
    for name in ("alpha", "airspeed", "v_t", "v_n"):
        getattr(out, name).append(getattr(out, name)[k])
    for name in ("air_velocity", "point", "point_velocity", "chord_axis", "normal_axis"):
        getattr(out, name).append(_REFLECT * getattr(out, name)[k])
    out.rotation_rate.append(-_REFLECT * out.rotation_rate[k])


def interval_loads(config, strips, flow: IntervalFlow, surfaces, p_values, aero: str, effective=None, images=None):
    """(force_body, torque_body about O, aerodynamic power, propulsive power) of an interval.

    ``surfaces`` = ``c[CONTROLS.surfaces]`` (interval mean); ``p_values`` one
    separation state per strip (GK) or None (quasistatic: p = p0(alpha)); ``effective``: the
    lifting line's ``induced.EffectiveFlow`` (the strips load at its flow, p as given, plus the
    carry-through's lift) or None (strip theory); ``images`` (symmetric flight,
    ``strip.mirror_images``): a mirror image's section coefficients are its image's.
    """
    rho = config.environment.air_density_kg_m3
    force = ca.SX.zeros(3)
    torque = ca.SX.zeros(3)
    aero_power = ca.SX(0)
    if aero != "none":
        k, coefficients = 0, {}
        for strip_set in strips:
            params = strip_set.aerofoil
            shift = 0.0
            if strip_set.flap:
                shift = strip_set.flap_effectiveness * surfaces[CONTROLS.surface_index(strip_set.flap)]
            for j in range(strip_set.count):
                seen = flow if effective is None else effective
                if images and k in images:
                    cl, cd, cm = coefficients[images[k]]
                else:
                    alpha = seen.alpha[k]
                    p = quasistatic_separation(alpha, params) if p_values is None else p_values[k]
                    cl, cd, cm = coefficients[k] = section_coefficients(alpha, p, params, shift)
                f, m = section_loads(seen.v_t[k], seen.v_n[k], seen.airspeed[k], flow.chord_axis[k],
                                     flow.normal_axis[k], float(strip_set.chord_m[j]),
                                     float(strip_set.width_m[j]), cl, cd, cm, rho)
                force += f
                torque += ca.cross(flow.point[k], f) + m
                aero_power += ca.dot(f, flow.point_velocity[k]) + ca.dot(m, flow.rotation_rate[k])
                k += 1
        if effective is not None:
            f, m = carry_through_loads(config, effective, rho)
            force += f
            torque += m
            aero_power += ca.dot(f, flow.v_body + ca.cross(flow.omega, effective.carry_point))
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
class AeroModel:
    """Strips, aerodynamics mode and step of an aircraft: the expression builders the
    aircraft's Functions share (flow, loads, alpha-dot and GK update of an interval)."""

    config: AircraftConfig
    strips: tuple
    aero: str
    h: float
    wind: object = None  # the interval's inertial wind (3) or None (still air)
    #: symmetric flight only (mirror-symmetric state and controls, no side wind): the mirror
    #: images' flows are reflected, not computed (:func:`mirror_images`)
    mirrored: bool = False

    @cached_property
    def aerofoils(self) -> tuple:
        return tuple(s.aerofoil for s in self.strips for _ in range(s.count))

    @cached_property
    def semichords(self) -> np.ndarray:
        return strip_semichords(self.strips)

    @property
    def n_strips(self) -> int:
        return len(self.aerofoils)

    def flow(self, q_a, q_b, v, omega, joints_a, joints_b) -> IntervalFlow:
        return interval_flow(self.strips, q_a, q_b, v, omega, joints_a, joints_b, self.wind, self.images)

    def loads(self, flow, surfaces, p_values, effective=None):
        return interval_loads(self.config, self.strips, flow, surfaces, p_values, self.aero, effective, self.images)

    @property
    def lifting_line(self) -> bool:
        """The case file's ``induced = "lifting-line"`` (with aerodynamic loads at all)."""
        return self.aero != "none" and self.config.induced == "lifting-line"

    @property
    def unsteady(self) -> bool:
        """The case file's ``induced = "unsteady-lifting-line"``: the circulations in the state."""
        return self.aero != "none" and self.config.induced == "unsteady-lifting-line"

    @property
    def added_mass(self) -> bool:
        return self.aero != "none" and any(s.added_mass for s in self.strips)

    @property
    def n_circulations(self) -> int:
        """Circulations of one interval's lifting line, steady or unsteady (0 without it)."""
        return lifting_line_count(self.strips) if self.lifting_line or self.unsteady else 0

    @cached_property
    def images(self) -> dict | None:
        """The mirror images not computed (``mirrored``), else None."""
        return mirror_images(self.strips) if self.mirrored else None

    def effective(self, flow, gamma, at=None):
        """The lifting line's ``induced.EffectiveFlow`` of ``flow`` at the circulations ``gamma``,
        with the influence ``at`` (``node_influence``; None: at the interval's own geometry)."""
        return effective_flow(self.config, self.strips, flow, gamma, at, self.images)

    def node_influence(self, joints, every_row: bool = False):
        """The lifting line's ``induced.Influence`` at the strip geometry of the joint angles of
        ``joints`` (``c[CONTROLS.joints]`` of a node); ``mirrored``: without the images' rows,
        unless ``every_row``."""
        identity, zero = ca.DM([1, 0, 0, 0]), ca.DM.zeros(3)
        return influence(self.config, self.strips, self.flow(identity, identity, zero, zero, joints, joints),
                         None if every_row else self.images)

    def strip_circulation(self, flow, surfaces, p_values):
        return strip_circulation(self.config, self.strips, flow, surfaces, p_values, CONTROLS.surface_index,
                                 self.images)

    def circulation_residual(self, effective, surfaces, p_values):
        return circulation_residual(self.config, self.strips, effective, surfaces, p_values, CONTROLS.surface_index,
                                    self.images)

    def relaxed_circulation(self, effective, surfaces, p_values):
        """The unsteady lifting line's Gamma_{k+1/2} from the interval of ``effective`` (``induced``)."""
        return relaxed_circulation(self.config, self.strips, effective, surfaces, p_values, CONTROLS.surface_index,
                                   self.h, self.circulation_preconditioner, self.images)

    @cached_property
    def circulation_preconditioner(self) -> np.ndarray:
        """``induced.circulation_preconditioner`` of the strips at zero joint angles (numeric)."""
        still = ca.DM.zeros(CONTROLS.joints.stop - CONTROLS.joints.start)
        return circulation_preconditioner(self.config, self.strips, self.node_influence(still, every_row=True), self.h)

    def node_loads(self, previous, current):
        """Added-mass (force, torque) in the body frame at the node between two intervals."""
        return added_mass_loads(self.strips, previous, current, self.h, self.config.environment.air_density_kg_m3)

    def alpha_rates(self, flow, alpha_prev) -> list:
        """alpha_dot_k = wrap(alpha_{k+1/2} - alpha_{k-1/2}) / h of every strip in ``alpha_prev``."""
        rates = []
        for before, after in zip(alpha_prev, flow.alpha):
            _, rate, _ = node_inputs(before, after, 0.0, 0.0, self.h)
            rates.append(rate)
        return rates

    @cached_property
    def lagged(self) -> tuple:
        """Indices of the strips whose section has a lagged-angle drive (``angle_lag``); none
        without GK."""
        return tuple(i for i, params in enumerate(self.aerofoils) if uses_angle_lag(params)) if self.aero == "gk" else ()

    def gk_next(self, flow, p_prev, alpha_prev, airspeed_prev, lag_prev=()) -> tuple:
        """(p_{k+1/2} of every strip, x_{k+1/2} of every lagged strip): the GK update with the inputs
        at the node t_k from the intervals [t_{k-1}, t_k] (alpha_prev, airspeed_prev) and
        [t_k, t_{k+1}] (``flow``), the exponential midpoint rule on the dual grid: ``aerofoil.lag_step``
        (Taylor drive) or ``angle_lag.lag_drive_step`` from the lagged angles ``lag_prev`` x_{k-1/2}."""
        lag_of = dict(zip(self.lagged, lag_prev))
        images = self.images or {}
        p_next, lag_next = [], []
        for i in range(len(p_prev)):
            if i in images and i not in lag_of and images[i] not in lag_of:  # symmetric flight: its image's
                p_next.append(p_next[images[i]])
                continue
            args = (alpha_prev[i], flow.alpha[i], airspeed_prev[i], flow.airspeed[i], float(self.semichords[i]), self.h,
                    self.aerofoils[i])
            if i in lag_of:
                p, x = lag_drive_step(p_prev[i], lag_of[i], *args)
                lag_next.append(x)
            else:
                p = lag_step(p_prev[i], *args)
            p_next.append(p)
        return p_next, lag_next

    def p_next(self, flow, p_prev, alpha_prev, airspeed_prev, lag_prev=()) -> list:
        """p_{k+1/2} of every strip (:meth:`gk_next`)."""
        p_next, _ = self.gk_next(flow, p_prev, alpha_prev, airspeed_prev, lag_prev)
        return p_next

    def lag_rest(self, flow) -> list:
        """The lagged angles at rest in the flow of an interval: x = alpha of every lagged strip."""
        return [flow.alpha[i] for i in self.lagged]

    def p0(self, flow) -> list:
        images, out = self.images or {}, []
        for i in range(self.n_strips):
            out.append(out[images[i]] if i in images else quasistatic_separation(flow.alpha[i], self.aerofoils[i]))
        return out
