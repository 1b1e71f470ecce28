"""Airframe loads a manoeuvre spec bounds along the path (docs/manoeuvres.md, "Path constraints"):
the load factor, the strip angles of attack and the force through each wing-root hinge, as SX
Functions of the aircraft's state and node controls (built from the aircraft's own flow and
load expressions, ``dynamics/aero_model.py``, and its multibody).

* Load factor of the interval [t_{k-1}, t_k] described by x_k: n = -F_z / (m g), F the
  non-gravitational force on the aircraft (aerodynamics and thrust, body axes, ``aircraft.interval``),
  m the total mass: the acceleration of the centre of mass that is not gravity's, along body -z,
  in g (cos(pitch) cos(roll) in steady straight flight).
* Hinge force at node k (the force the fuselage exerts on wing j through its root hinge), from
  Newton's law for the wing as a rigid body, discretised like the step (the forces of the two
  intervals meeting at the node averaged):

      m_j (u_{j,k+1/2} - u_{j,k-1/2}) / h = (F_{j,k-1/2} + F_{j,k+1/2}) / 2 + m_j g e_down + H_{j,k}

  with u_{j,k+1/2} = v_{k+1/2} + (R(q_{k+1}) c_j(s_{k+1}) - R(q_k) c_j(s_k)) / h the velocity of
  the wing's centre of mass over an interval (c_j = hinge + R_w(s) com_j, body axes, at the
  node's joint angles s) and F_j the aerodynamic force on the wing's strips (inertial axes, at
  the interval's midpoint attitude, with the interval's p for GK).  |H| is bounded as |H|^2.
  The torque the hinge transmits is not constrained.  The lifting line's induced flow and
  added-mass node loads are left out of F_j (a case file with them is refused).
"""
from __future__ import annotations

import casadi as ca

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aero_model import interval_flow, interval_loads
from gkflight.dynamics.aircraft import CONTROLS, Aircraft

from .design_quantities import BODY_Z

__all__ = ["hinge_force_function", "load_factor_function", "strip_alpha_function", "wing_interval"]


def load_factor_function(aircraft: Aircraft) -> ca.Function:
    """SX Function (x, c_prev, c) -> n of the interval [t_{k-1}, t_k] described by x (module docstring)."""
    layout = aircraft.state_layout
    x, c_prev, c = ca.SX.sym("x", layout.size), ca.SX.sym("c_prev", CONTROLS.size), ca.SX.sym("c", CONTROLS.size)
    force = aircraft.interval(x=x, c_prev=c_prev, c=c)["force_body"]
    weight = aircraft.multibody.total_mass * aircraft.multibody.gravity
    return ca.Function("load_factor", [x, c_prev, c], [-force[BODY_Z] / weight], ["x", "c_prev", "c"], ["n"])


def strip_alpha_function(aircraft: Aircraft) -> ca.Function:
    """SX Function (x, c_prev, c) -> alpha (rad) of every strip over the interval described by x."""
    layout = aircraft.state_layout
    x, c_prev, c = ca.SX.sym("x", layout.size), ca.SX.sym("c_prev", CONTROLS.size), ca.SX.sym("c", CONTROLS.size)
    return ca.Function("strip_alpha", [x, c_prev, c], [aircraft.interval(x=x, c_prev=c_prev, c=c)["alpha"]],
                       ["x", "c_prev", "c"], ["alpha"])


def _wing_centre(aircraft: Aircraft, wing_index: int, c):
    """c_j = hinge + R_w(s) com_j (body axes) of wing ``wing_index`` at the node control c."""
    components = aircraft.multibody.components_body_frame(c[CONTROLS.angles], c[CONTROLS.rates])
    _, centre, *_ = components[wing_index + 1]   # the fuselage first
    return centre


def wing_interval(aircraft: Aircraft, wing_index: int, x, c_a, c_b) -> tuple:
    """(u, F): the inertial velocity of wing ``wing_index``'s centre of mass over the interval
    [t_a, t_b] described by x = x_b, and the aerodynamic force on its strips (inertial)."""
    layout, h = aircraft.state_layout, aircraft.h
    q, v, omega = x[layout.q], x[layout.v], x[layout.omega]
    q_a = quat.multiply(q, quat.conjugate(quat.increment(h * omega / 2)))   # as aircraft.interval
    centre_a, centre_b = (_wing_centre(aircraft, wing_index, c) for c in (c_a, c_b))
    u = v + (quat.rotate(q, centre_b) - quat.rotate(q_a, centre_a)) / h
    strips = tuple(s for s in aircraft.strips if s.is_wing and s.wing_index == wing_index)
    joints_a, joints_b = c_a[CONTROLS.joints], c_b[CONTROLS.joints]
    surfaces = 0.5 * (c_a[CONTROLS.surfaces] + c_b[CONTROLS.surfaces])
    p_values = None
    if layout.n_p:
        first = aircraft.strip_index(next(name for s in strips for name in s.strip_names()))
        p_values = [x[layout.p.start + first + i] for i in range(sum(s.count for s in strips))]
    flow = interval_flow(strips, q_a, q, v, omega, joints_a, joints_b)
    config = aircraft.config
    # the loads of no strip are the fuselage drag and the thrust alone: the difference is the wing's
    wing, *_ = interval_loads(config, strips, flow, surfaces, p_values, aircraft.aero)
    rest, *_ = interval_loads(config, (), interval_flow((), q_a, q, v, omega, joints_a, joints_b), surfaces, None,
                              aircraft.aero)
    return u, quat.rotate(flow.q_mid, wing - rest)


def hinge_force_function(aircraft: Aircraft) -> ca.Function:
    """SX Function (x_k, x_{k+1}, c_{k-1}, c_k, c_{k+1}) -> |H_j|^2 (N^2) of both wings at node k
    (module docstring), in ``Multibody.wings`` order."""
    if aircraft.config.induced != "none" or any(s.added_mass for s in aircraft.strips):
        raise ValueError("the hinge force is built for strip theory without added mass; this case file has "
                         f"induced = {aircraft.config.induced!r} or added-mass strips")
    layout, h = aircraft.state_layout, aircraft.h
    x, x_next = ca.SX.sym("x", layout.size), ca.SX.sym("x_next", layout.size)
    c_prev, c_k, c_next = (ca.SX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    gravity = ca.DM.zeros(3)
    gravity[quat.DOWN] = aircraft.multibody.gravity
    rows = []
    for j, wing in enumerate(aircraft.multibody.wings):
        u_before, f_before = wing_interval(aircraft, j, x, c_prev, c_k)
        u_after, f_after = wing_interval(aircraft, j, x_next, c_k, c_next)
        mass = wing.component.mass
        hinge = mass * (u_after - u_before) / h - 0.5 * (f_before + f_after) - mass * gravity
        rows.append(ca.sumsqr(hinge))
    return ca.Function("hinge_force_squared", [x, x_next, c_prev, c_k, c_next], [ca.vertcat(*rows)],
                       ["x", "x_next", "c_prev", "c", "c_next"], ["hinge_squared"])
