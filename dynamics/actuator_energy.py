"""Wing-joint torques, power and energy of a flight (docs/aircraft.md, "Actuator energy").

The joint angles s (sweep, dihedral, incidence of each wing) are prescribed, so the flight
model never needs the torques tau that drive them.  They follow from the Euler-Lagrange
equation of the joint coordinates, with the aircraft's Lagrangian L(r, q, v, omega, s, s_dot)
(``multibody``; v, omega depend on r, q and their rates only, so the partials at fixed v,
omega are those at fixed r_dot, q_dot):

    tau = d/dt (dL/ds_dot) - dL/ds - Q_aero,    Q_aero = dP_aero/ds_dot at fixed strip loads,

Q_aero the generalised aerodynamic force: the strip loads' power through the joint motion,
sum_i f_i . (omega_rel x arm_i) + m_i . omega_rel (gravity is in L; thrust and fuselage drag act
on the fuselage).  Discretely, on the integrator's grid (interval I_k = [t_{k-1}, t_k] described
by the state x_k, midpoint values as in the aerodynamics: joint angles and rates the mean of
the node controls), at the node t_k between I_k and I_{k+1}:

    tau_k = (p(I_{k+1}) - p(I_k)) / h - (G(I_k) + G(I_{k+1})) / 2 - (Q(I_k) + Q(I_{k+1})) / 2

with p = dL/ds_dot, G = dL/ds; the power of joint j is P_j = tau_j s_dot_j at the node
(``joint_node_function``: tau_k and P_k as an SX Function of the node's stencil, the one
definition both the report and the designer's torque and power limits use).  The
actuator energy is the integral of |P_j| (a servo spends energy braking too), summed over the
six joints; ``positive_work_j`` is the integral of max(P_j, 0).  Checked against the energy
balance: with the aerodynamics off the joints' work is the change of T + V, with them on that
less the aerodynamic and propulsive work (tests).  Strip theory only: the lifting line's and
the added-mass loads are not in Q_aero (refused).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .aero_model import AeroModel
from .aircraft import build_multibody, build_strips, state_layout_of
from .airframe import AircraftConfig
from .layouts import ANGLE_NAMES, CONTROLS
from . import quaternion as quat

__all__ = ["ActuatorEnergy", "joint_interval_function", "joint_node_function", "joint_torques",
           "joint_torques_and_power", "actuator_energy", "flight_actuator_energy"]


def joint_interval_function(config: AircraftConfig, aero: str, h: float) -> ca.Function:
    """Function (x, c_prev, c) -> (p, G, Q) (6 each, ANGLE_NAMES order) of the interval
    [t_{k-1}, t_k] described by x = x_k of the aircraft of ``config`` with aerodynamics ``aero``
    at step ``h``: dL/ds_dot, dL/ds and Q_aero (module docstring)."""
    strips = build_strips(config)
    model = AeroModel(config, strips, aero, h)
    if model.lifting_line or model.unsteady or model.added_mass:
        raise ValueError(f"joint torques need strip theory: the case file's induced = {config.induced!r} and "
                         "added_mass loads are not in the joints' generalised aerodynamic force")
    layout = state_layout_of(strips, aero)
    x, c_prev, c_k = ca.SX.sym("x", layout.size), ca.SX.sym("c_prev", CONTROLS.size), ca.SX.sym("c", CONTROLS.size)
    r, q, v, omega = x[layout.r], x[layout.q], x[layout.v], x[layout.omega]
    q_prev = quat.multiply(q, quat.conjugate(quat.increment(h * omega / 2)))
    th_a, th_b = c_prev[CONTROLS.joints], c_k[CONTROLS.joints]
    theta = ca.SX.sym("theta", th_a.numel())           # joint angles and rates at the midpoint
    q_mid = (q_prev + q) / ca.norm_2(q_prev + q)
    lagrangian = build_multibody(config).lagrangian_expression(r - h * v / 2, q_mid, v, omega, theta)
    n = theta.numel() // 2
    grad = ca.gradient(lagrangian, theta)
    mid = 0.5 * (th_a + th_b)
    p, G = (ca.substitute(grad[sl], theta, mid) for sl in (slice(n, 2 * n), slice(0, n)))
    # Q: the loads at the flown joint rates, their power through virtual joint rates
    virtual = ca.SX.sym("s_dot_virtual", n)
    flow = model.flow(q_prev, q, v, omega, th_a, th_b)
    moving = ca.vertcat(mid[:n], virtual)                 # the midpoint angles (their mean is themselves)
    kinematic = model.flow(q_prev, q, v, omega, moving, moving)
    flow.point_velocity, flow.rotation_rate = kinematic.point_velocity, kinematic.rotation_rate
    surfaces = 0.5 * (c_prev[CONTROLS.surfaces] + c_k[CONTROLS.surfaces])
    p_values = ca.vertsplit(x[layout.p]) if layout.n_p else None
    _, _, power, _ = model.loads(flow, surfaces, p_values)
    Q = ca.substitute(ca.gradient(power, virtual), virtual, ca.DM.zeros(n))
    return ca.Function("joint_interval", [x, c_prev, c_k], [p, G, Q], ["x", "c_prev", "c"], ["p", "G", "Q"])


def joint_node_function(config: AircraftConfig, aero: str, h: float) -> ca.Function:
    """SX Function (x_k, x_{k+1}, c_{k-1}, c_k, c_{k+1}) -> (tau, power) (6 each, ANGLE_NAMES
    order; N m, W) at the node t_k between the intervals described by x_k and x_{k+1} (module
    docstring): tau_k = (p_{k+1} - p_k) / h - (G_k + G_{k+1}) / 2 - (Q_k + Q_{k+1}) / 2,
    P_k = tau_k s_dot_k (the node's joint rates)."""
    interval = joint_interval_function(config, aero, h)
    x, x_next = (ca.SX.sym(n, interval.size1_in(0)) for n in ("x", "x_next"))
    c_prev, c_k, c_next = (ca.SX.sym(n, CONTROLS.size) for n in ("c_prev", "c", "c_next"))
    p_a, g_a, q_a = interval(x, c_prev, c_k)
    p_b, g_b, q_b = interval(x_next, c_k, c_next)
    tau = (p_b - p_a) / h - 0.5 * (g_a + g_b) - 0.5 * (q_a + q_b)
    return ca.Function("joint_node", [x, x_next, c_prev, c_k, c_next], [tau, tau * c_k[CONTROLS.rates]],
                       ["x", "x_next", "c_prev", "c", "c_next"], ["tau", "power"])


def joint_torques_and_power(config: AircraftConfig, aero: str, h: float, states, controls) -> tuple:
    """((K, 6) joint torques (N m), (K, 6) powers (W)), ANGLE_NAMES order, at the nodes
    t_0 .. t_{K-1} of a flight of states x_0 .. x_K and node controls c_0 .. c_K (c_{-1} = c_0:
    held before the start) of the aircraft of ``config`` with aerodynamics ``aero`` at step
    ``h`` (:func:`joint_node_function` at every node)."""
    states, controls = np.asarray(states, float), np.asarray(controls, float)
    if states.shape[0] != controls.shape[0] or states.shape[0] < 2:
        raise ValueError(f"states ({states.shape[0]}) and controls ({controls.shape[0]}) must be the same "
                         f"nodes, at least two")
    previous = np.vstack([controls[:1], controls[:-2]])
    fn = joint_node_function(config, aero, h).map(states.shape[0] - 1)
    tau, power = fn(states[:-1].T, states[1:].T, previous.T, controls[:-1].T, controls[1:].T)
    return np.array(tau).T, np.array(power).T


def joint_torques(config: AircraftConfig, aero: str, h: float, states, controls) -> np.ndarray:
    """(K, 6) joint torques (N m, ANGLE_NAMES order) at the nodes t_0 .. t_{K-1}
    (:func:`joint_torques_and_power`)."""
    tau, _ = joint_torques_and_power(config, aero, h, states, controls)
    return tau


@dataclass(frozen=True)
class ActuatorEnergy:
    """Per joint (ANGLE_NAMES order): energy int |P| dt (J), positive work int max(P, 0) dt
    (J), peak |P| (W) and peak |tau| (N m); ``energy_j`` their sum, ``peak_power_w`` the peak of
    the summed |P| of the six joints."""

    joint_names: tuple
    energy_j: tuple
    positive_work_j: tuple
    peak_power_w: tuple
    peak_torque_n_m: tuple
    total_energy_j: float
    total_peak_power_w: float

    def as_dict(self) -> dict:
        """The numbers of a summary: totals, and per joint energy, positive work, peaks."""
        return {"energy_j": self.total_energy_j, "peak_power_w": self.total_peak_power_w,
                "joints": {name: {"energy_j": self.energy_j[i], "positive_work_j": self.positive_work_j[i],
                                  "peak_power_w": self.peak_power_w[i], "peak_torque_n_m": self.peak_torque_n_m[i]}
                           for i, name in enumerate(self.joint_names)}}


def actuator_energy(config: AircraftConfig, aero: str, h: float, states, controls) -> ActuatorEnergy:
    """The joints' torques, power and energy of a flight (as :func:`joint_torques_and_power`):
    P_j = tau_j s_dot_j at t_0 .. t_{K-1}, integrated over steps of h."""
    tau, power = joint_torques_and_power(config, aero, h, states, controls)
    per_joint = np.abs(power).sum(axis=0) * h
    return ActuatorEnergy(joint_names=tuple(ANGLE_NAMES), energy_j=tuple(float(e) for e in per_joint),
                          positive_work_j=tuple(float(w) for w in np.maximum(power, 0.0).sum(axis=0) * h),
                          peak_power_w=tuple(float(p) for p in np.abs(power).max(axis=0)),
                          peak_torque_n_m=tuple(float(t) for t in np.abs(tau).max(axis=0)),
                          total_energy_j=float(per_joint.sum()),
                          total_peak_power_w=float(np.abs(power).sum(axis=1).max()))


def flight_actuator_energy(config: AircraftConfig, trajectory) -> ActuatorEnergy:
    """:func:`actuator_energy` of a ``simulate.FlightTrajectory`` flown by the aircraft of
    ``config`` (its aerodynamics and step are the trajectory's); ValueError if the trajectory's
    strips are not the config's."""
    names = tuple(name for s in build_strips(config) for name in s.strip_names())
    if tuple(trajectory.strip_names) != names:
        raise ValueError(f"the flight has {len(trajectory.strip_names)} strips, the aircraft {len(names)}")
    return actuator_energy(config, trajectory.aero, trajectory.h, trajectory.states, trajectory.controls)
