"""The delayed-angle drives of the GK model: the separation lag driven by a lagged angle of attack.

Goman and Khrabrov drive the lag of p by the delayed angle alpha(t - tau2), written as its
first-order Taylor expansion alpha - tau2 alpha_dot (``gk_drive = "taylor"``, the seed's).  The
other drives approximate the same delay exp(-s tau2) by a Pade approximant, with one more state x
per strip, a first-order lag of the angle (docs/model.md, "The drive of the lag"):

    "lag"   (0, 1) approximant 1 / (1 + s tau2):                 tau2 x' = alpha - x,      alpha_d = x
    "pade"  (1, 1) approximant (1 - s tau2/2) / (1 + s tau2/2):  (tau2 / 2) x' = alpha - x, alpha_d = 2 x - alpha

and tau1 dp/dt = p0(alpha_d) - p, tau1 = t1 b / U, tau2 = t2 b / U.  All three agree with the delay
to first order in s tau2; the Taylor drive's gain sqrt(1 + (omega tau2)^2) grows without bound
with the frequency, the lag's 1 / |1 + i omega tau2| is at most 1, and the (1, 1) approximant is
an all-pass (gain 1 at every frequency, phase lag 2 atan(omega tau2 / 2) against the delay's omega tau2).  With the lagged
drives p0 reads angles within the range the section's alpha covers at any reduced frequency.

Discretisation over a step h with the inputs of :func:`gkflight.dynamics.aerofoil.node_inputs`
(alpha, alpha_dot at the step's middle, U): alpha is held linear over the step (first-order
hold), for which the lag of the angle is integrated exactly (time constant tau_x = tau2 or tau2 / 2),

    x' = x + (e - alpha_dot h / 2 - alpha_dot tau_x) (1 - exp(-h / tau_x)) + alpha_dot h,
    e = wrap(alpha - x)

(exact for a step or a ramp in alpha; the wrap keeps x continuous through +-180 deg, p0 wraps
alpha_d), and p by the exponential midpoint rule with its target frozen at the step's middle,

    p' = p0* + (p - p0*) exp(-h / tau1),   p0* = p0(alpha_d,mid),
    alpha_d,mid = (x + x') / 2 (lag),  x + x' - alpha (pade),

second order in h.  Everything works on numpy arrays and CasADi expressions.
"""
from __future__ import annotations

import numpy as np

from .aerofoil import AerofoilParameters, node_inputs, p0, time_constants, wrap_angle
from .backend import is_symbolic, ops_for

__all__ = ["ANGLE_LAG_DRIVES", "uses_angle_lag", "angle_lag_time", "lagged_angle_update", "drive_angle",
           "lag_drive_update", "lag_drive_step"]

#: The drives that carry the lagged angle x per strip (``AerofoilParameters.gk_drive``).
ANGLE_LAG_DRIVES = ("lag", "pade")


def uses_angle_lag(params: AerofoilParameters) -> bool:
    """True if the section's lag is driven through the lagged angle (``gk_drive`` "lag" or "pade")."""
    return params.gk_drive in ANGLE_LAG_DRIVES


def _as_input(value):
    return value if is_symbolic(value) else np.asarray(value, dtype=float)


def angle_lag_time(airspeed, semichord, params: AerofoilParameters):
    """tau_x (s), the time constant of the angle's lag: tau2 ("lag") or tau2 / 2 ("pade")."""
    _, tau2 = time_constants(airspeed, semichord, params)
    return 0.5 * tau2 if params.gk_drive == "pade" else tau2


def lagged_angle_update(x, alpha, alpha_rate, airspeed, semichord, step, params: AerofoilParameters):
    """x after ``step`` seconds of tau_x x' = alpha - x, alpha linear over the step through ``alpha``
    (its middle) with slope ``alpha_rate`` (exact for that input)."""
    x, alpha, alpha_rate = _as_input(x), _as_input(alpha), _as_input(alpha_rate)
    tau = angle_lag_time(airspeed, semichord, params)
    op = ops_for(x, alpha, alpha_rate, tau)
    gap = wrap_angle(alpha - x) - 0.5 * step * alpha_rate - tau * alpha_rate  # wrap(alpha at the start - x) - rate tau
    return x + gap * (1.0 - op.exp(-step / tau)) + step * alpha_rate


def drive_angle(x, alpha, params: AerofoilParameters):
    """alpha_d, the angle p0 reads, from the lagged angle x and alpha: x ("lag"), 2 x - alpha ("pade",
    the difference wrapped: alpha + 2 wrap(x - alpha))."""
    x, alpha = _as_input(x), _as_input(alpha)
    return alpha + 2.0 * wrap_angle(x - alpha) if params.gk_drive == "pade" else x


def lag_drive_update(p, x, alpha, alpha_rate, airspeed, semichord, step, params: AerofoilParameters):
    """(p', x') over ``step`` seconds with the step's middle inputs (module docstring)."""
    p, x = _as_input(p), _as_input(x)
    x_next = lagged_angle_update(x, alpha, alpha_rate, airspeed, semichord, step, params)
    tau1, _ = time_constants(airspeed, semichord, params)
    target = p0(drive_angle(0.5 * (x + x_next), alpha, params), params)
    op = ops_for(p, target)
    return target + (p - target) * op.exp(-step / tau1), x_next


def lag_drive_step(p, x, alpha_before, alpha_after, airspeed_before, airspeed_after, semichord, step,
                   params: AerofoilParameters):
    """The drive across one step whose inputs are sampled at its two ends (as
    :func:`gkflight.dynamics.aerofoil.lag_step` for the Taylor drive): (p', x')."""
    alpha, alpha_rate, airspeed = node_inputs(alpha_before, alpha_after, airspeed_before, airspeed_after, step)
    return lag_drive_update(p, x, alpha, alpha_rate, airspeed, semichord, step, params)
