"""Checks of a design against its spec (docs/manoeuvres.md, "Designing a spec"): each event's
values on a trajectory (the OCP's, or a flight at another step at the same times) and the path
quantities along the OCP's solution, evaluated with the same expressions the NLP imposes.
"""
from __future__ import annotations

import math

import numpy as np

from gkflight.dynamics.actuator_energy import joint_node_function
from gkflight.dynamics.aircraft import StateLayout
from gkflight.dynamics.layouts import ANGLE_NAMES

from .design_loads import hinge_force_function, load_factor_function
from .design_quantities import quantity_function
from .manoeuvre import QUANTITIES

__all__ = ["event_checks", "path_checks"]


def event_checks(spec, states, h: float, event_steps: dict, step_of_ocp: float, tolerance: float = 1e-6) -> list:
    """Per event: its values at its times on ``states`` ((n, state size) at step ``h``; the OCP's
    node k is at time k ``step_of_ocp``), its admitted [low, high] (file units), the largest
    violation and ``met`` (violation <= ``tolerance``)."""
    out = []
    for event in spec.events:
        quantity = quantity_function(event.quantity, not spec.asymmetric)
        times = [k * step_of_ocp for k in event_steps[event.name]]
        rows = [int(round(t / h)) for t in times]
        values = [float(quantity(states[i][StateLayout.base])) if i < len(states) else math.nan for i in rows]
        low, high = event.bounds()
        if event.quantity in ("heading", "track") and math.isfinite(low) and math.isfinite(high):
            centre = (low + high) / 2   # a direction: the value nearest the band's middle
            values = [centre + (v - centre + 180.0) % 360.0 - 180.0 for v in values]
        violation = max((max(low - v, v - high, 0.0) if math.isfinite(v) else math.inf) for v in values)
        out.append({"name": event.name, "quantity": event.quantity, "unit": QUANTITIES[event.quantity].unit,
                    "times_s": times, "values": values, "low": low, "high": high, "max_violation": violation,
                    "met": violation <= tolerance})
    return out


def path_checks(problem, solution) -> dict:
    """Along the OCP's solution (every step 1..K): the load factor range, the largest hinge force
    of each wing (N), the largest |torque| (N m) and |power| (W) of each wing joint (ANGLE_NAMES;
    at nodes 0..K-1 as the hinge force), the body alpha range (deg), the lowest altitude (m) and
    the speed range."""
    aircraft, ms = problem.aircraft, problem.transcription
    X = problem.full_states(solution.states)
    C = solution.controls                       # nodes -1 .. K+1
    K = ms.K
    n = np.array(load_factor_function(aircraft).map(K)(X[1:].T, C[1:K + 1].T, C[2:K + 2].T)).ravel()
    hinge = np.sqrt(np.array(hinge_force_function(aircraft).map(K)(X[:-1].T, X[1:].T, C[:K].T, C[1:K + 1].T,
                                                                   C[2:K + 2].T)))
    joints = joint_node_function(aircraft.config, aircraft.aero, aircraft.h).map(K)
    tau, power = (np.abs(np.array(v)).max(axis=1) for v in joints(X[:-1].T, X[1:].T, C[:K].T, C[1:K + 1].T,
                                                                   C[2:K + 2].T))
    symmetric = not problem.spec.asymmetric
    base = X[:, StateLayout.base].T
    alpha = np.array(quantity_function("alpha", symmetric).map(K + 1)(base)).ravel()[1:]
    altitude = np.array(quantity_function("altitude").map(K + 1)(base)).ravel()
    speed = np.array(quantity_function("speed").map(K + 1)(base)).ravel()[1:]
    return {"load_factor_min": float(n.min()), "load_factor_max": float(n.max()),
            "hinge_force_max_n": [float(v) for v in hinge.max(axis=1)],
            "joint_torque_max_n_m": dict(zip(ANGLE_NAMES, map(float, tau))),
            "joint_power_max_w": dict(zip(ANGLE_NAMES, map(float, power))),
            "body_alpha_min_deg": float(alpha.min()), "body_alpha_max_deg": float(alpha.max()),
            "altitude_min_m": float(altitude.min()), "speed_min_m_s": float(speed.min()),
            "speed_max_m_s": float(speed.max())}

