"""The quantities of a manoeuvre spec as CasADi expressions of a state, and events as smooth rows
(docs/manoeuvres.md, "Quantities" and "How the designer imposes a spec").

A quantity (``gkflight.ocp.manoeuvre.QUANTITIES``) is a function of the aircraft's rigid-body
state x = (r, q, v, omega) (the state layout's names; v and omega are the interval [t_{k-1}, t_k]'s):
pitch, roll, heading (ZYX Euler; pitch of symmetric flight 2 atan2(q2, q0), valid beyond 90 deg),
track atan2(v_east, v_north), flight path atan2(-v_down, |v_horizontal|), alpha atan2(w, u) and
sideslip asin(v / V) of O's velocity in body axes, altitude -r_down, speed |v|, the body rates,
and every state by name.  :func:`quantity_function` evaluates one on numbers too (the 1 ms checks).

Events become rows that are smooth where the quantity is (:func:`event_rows`):

* pitch in symmetric flight, q = (cos(theta/2), 0, sin(theta/2), 0):
  ``q2 cos(c/2) - q0 sin(c/2) = sin((theta - c)/2)``, in [sin(-w/2), sin(w/2)] for the band
  [c - w, c + w], or >= 0 for a lower bound c (the cobra's form, valid beyond 90 deg);
* heading and track with both ends (a target): their direction d = (cos, sin) (unnormalised:
  the nose's or the velocity's horizontal components) against the band's middle c, half-width w:
  ``sin(psi - c) = (d x e_c) / |d|`` in [-sin w, sin w] and ``d . e_c >= 0`` (w < 90 deg), or
  ``d . e_c >= cos(w) |d|`` (w >= 90 deg): no branch cut at +-180 deg, and a 180 deg target is
  the same event as -180 (the turn's direction is left to the optimiser);
* every other quantity (and one-sided heading or track bounds) as its value in its bounds.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.layouts import BASE_STATE_NAMES

from .manoeuvre import QUANTITIES, Event

__all__ = ["ANGLE_QUANTITIES", "BODY_X", "BODY_Y", "BODY_Z", "DIRECTION_QUANTITIES", "event_rows", "quantity_expression", "quantity_function",
           "rigid_parts"]

#: body axes (forward, right, down) of a body-frame vector
BODY_X, BODY_Y, BODY_Z = 0, 1, 2
#: quantities in degrees in the file (radians in the expressions)
ANGLE_QUANTITIES = tuple(name for name, q in QUANTITIES.items() if q.unit == "deg")
#: directions in the horizontal plane: a band of them is imposed on the direction (no branch cut)
DIRECTION_QUANTITIES = ("heading", "track")


def rigid_parts(x):
    """(r, q, v, omega) of a state x whose first entries are the rigid-body state (layout order)."""
    index = {name: i for i, name in enumerate(BASE_STATE_NAMES)}
    part = lambda *names: ca.vertcat(*[x[index[n]] for n in names])   # noqa: E731
    return (part("r_north", "r_east", "r_down"), part("q0", "q1", "q2", "q3"),
            part("v_north", "v_east", "v_down"), part("omega_x", "omega_y", "omega_z"))


def _direction(name: str, x):
    """Unnormalised horizontal direction (north, east) of the nose (heading) or the velocity (track)."""
    _, q, v, _ = rigid_parts(x)
    if name == "track":
        return v[quat.NORTH], v[quat.EAST]
    nose = quat.rotate(q, ca.DM(quat.BODY_X))
    return nose[quat.NORTH], nose[quat.EAST]


def quantity_expression(name: str, x, symmetric: bool = False):
    """The quantity ``name`` (SI: radians, m, m/s, rad/s) of the state x (CasADi);
    ``symmetric``: the pitch of symmetric flight (2 atan2(q2, q0), beyond 90 deg)."""
    if name not in QUANTITIES:
        raise ValueError(f"unknown quantity or state name {name!r}; known: {', '.join(QUANTITIES)}")
    r, q, v, omega = rigid_parts(x)
    if name in BASE_STATE_NAMES:
        return x[BASE_STATE_NAMES.index(name)]
    if name == "pitch" and symmetric:
        return quat.symmetric_pitch(q)
    if name in ("pitch", "roll", "heading"):
        yaw, pitch, roll = quat.to_euler(q)
        return {"pitch": pitch, "roll": roll, "heading": yaw}[name]
    v_body = quat.rotate_inverse(q, v)
    speed = ca.sqrt(ca.sumsqr(v))
    values = {
        "track": lambda: ca.atan2(v[quat.EAST], v[quat.NORTH]),
        "flight_path": lambda: ca.atan2(-v[quat.DOWN], ca.sqrt(v[quat.NORTH] ** 2 + v[quat.EAST] ** 2)),
        "alpha": lambda: ca.atan2(v_body[BODY_Z], v_body[BODY_X]),
        "sideslip": lambda: ca.asin(v_body[BODY_Y] / speed),
        "altitude": lambda: -r[quat.DOWN], "north": lambda: r[quat.NORTH], "east": lambda: r[quat.EAST],
        "speed": lambda: speed, "climb_rate": lambda: -v[quat.DOWN],
        "roll_rate": lambda: omega[BODY_X], "pitch_rate": lambda: omega[BODY_Y], "yaw_rate": lambda: omega[BODY_Z]}
    return values[name]()


def quantity_function(name: str, symmetric: bool = False) -> ca.Function:
    """SX Function (x, the 13 rigid-body states) -> the quantity in the file's unit (degrees for angles)."""
    x = ca.SX.sym("x", len(BASE_STATE_NAMES))
    value = quantity_expression(name, x, symmetric)
    return ca.Function(f"quantity_{name}", [x], [value * (180 / math.pi if name in ANGLE_QUANTITIES else 1.0)])


def event_rows(event: Event, x, symmetric: bool) -> tuple:
    """(rows, lower, upper) imposing ``event`` on the state x (CasADi; module docstring), within
    its design bounds (its band shrunk by its ``margin``)."""
    low, high = event.design_bounds_si()
    _, q, _, _ = rigid_parts(x)
    one_sided = math.isfinite(low) != math.isfinite(high)
    if event.quantity == "pitch" and symmetric and (one_sided or (math.isfinite(low) and high - low < 2 * math.pi)):
        if not math.isfinite(high) or not math.isfinite(low):   # one bound: sin((theta - bound)/2) >= 0
            half = (low if math.isfinite(low) else high) / 2
            row = q[quat.Q2] * math.cos(half) - q[quat.Q0] * math.sin(half)
            return (row if math.isfinite(low) else -row), 0.0, np.inf
        half, width = (low + high) / 4, (high - low) / 4
        return q[quat.Q2] * math.cos(half) - q[quat.Q0] * math.sin(half), -math.sin(width), math.sin(width)
    if event.quantity in DIRECTION_QUANTITIES and math.isfinite(low) and math.isfinite(high):
        north, east = _direction(event.quantity, x)
        centre, width = (low + high) / 2, (high - low) / 2
        along = north * math.cos(centre) + east * math.sin(centre)
        size = ca.sqrt(north ** 2 + east ** 2)
        if width < math.pi / 2:
            across = (east * math.cos(centre) - north * math.sin(centre)) / size
            return ca.vertcat(across, along), [-math.sin(width), 0.0], [math.sin(width), np.inf]
        return along - math.cos(width) * size, 0.0, np.inf
    return quantity_expression(event.quantity, x, symmetric), low, high
