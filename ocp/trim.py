"""Trim: steady straight flight as the fixed point of the DISCRETE step.

An operating point (x*, c*) satisfies, for the aircraft's step with constant controls,

    step(x*, c*, c*, c*) = x* + [h v*, 0, 0, 0, 0]        (docs/stability.md)

i.e. the step maps the state to itself up to the advance of the position by h v*: attitude,
velocity v_{k-1/2} = V (cos gamma, 0, -sin gamma) (NED, gamma the flight-path angle),
angular velocity 0 and the GK states at their fixed point p* = p0(alpha*) are reproduced
exactly.  Unknowns are the ``free`` trim variables -- attitude angles ``pitch``, ``roll``,
``yaw`` (ZYX Euler, rad, relative to the flight direction north) and any control by its
``CONTROLS`` name except the joint rates (zero in steady flight) -- with the control and
joint limits as bounds.  IPOPT (through :mod:`gkflight.ocp.nlp`) minimises the squared
residual (per unit time: accelerations), then Newton's method (least-squares steps, exact AD
Jacobian) polishes it to round-off.  A request without a trim (too slow, a control needed
beyond its limit) raises :class:`TrimError` naming the residual, the controls at a limit and
the solver status.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aircraft import ANGLE_NAMES, CONTROLS, Aircraft, StateLayout
from gkflight.dynamics.cache import per_aircraft
from gkflight.ocp.nlp import NLPSolver, ipopt_options

__all__ = ["ACCEPT_TOL", "ATTITUDE_NAMES", "DEFAULT_FREE", "DEFAULT_GUESS", "RESIDUAL_TOL", "TRIM_CONTROL_NAMES",
           "TRIM_VARIABLES", "OperatingPoint", "TrimError", "level_flight_start", "trim", "variable_bounds"]

ATTITUDE_NAMES = ("yaw", "pitch", "roll")
TRIM_CONTROL_NAMES = CONTROLS.names[CONTROLS.surfaces] + CONTROLS.names[CONTROLS.angles]
TRIM_VARIABLES = ATTITUDE_NAMES + TRIM_CONTROL_NAMES
DEFAULT_FREE = ("pitch", "elevator", "throttle")
DEFAULT_GUESS = {"pitch": 0.05, "elevator": -0.05, "throttle": 0.3}
RESIDUAL_TOL = 1e-13     # target of the Newton polish (max |fixed-point residual|, state units)
ACCEPT_TOL = 1e-11       # a polished residual above this is no trim


class TrimError(ValueError):
    """No operating point: names the cause, the controls at a limit and the solver status."""

    def __init__(self, message, status=None, residual=None, at_limit=()):
        super().__init__(message)
        self.status = status
        self.residual = residual
        self.at_limit = tuple(at_limit)


@dataclass(frozen=True)
class OperatingPoint:
    """A trimmed state and control of ``aircraft`` (the discrete fixed point above).

    ``values``: every trim variable (TRIM_VARIABLES, rad / throttle fraction);
    ``residual``: max |step(x, c, c, c) - x - [h v, 0]| (state units);
    ``step_health``: the step's DEL residual there; ``status``: IPOPT status and polish.
    """

    state: np.ndarray
    control: np.ndarray
    speed: float
    flight_path_deg: float
    free: tuple
    values: dict
    residual: float
    step_health: float
    status: str
    iterations: int
    newton_iterations: int
    state_names: tuple
    control_names: tuple = CONTROLS.names
    h: float = 0.0
    aero: str = ""
    altitude: float = 100.0
    extras: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def body_velocity(self) -> np.ndarray:
        """Velocity of O in body axes over the last half step (m/s)."""
        return np.asarray(quat.rotate_inverse(self.state[StateLayout.q], self.state[StateLayout.v]), float).ravel()

    @property
    def alpha_deg(self) -> float:
        """Angle of attack of O's velocity, atan2(w, u) in body axes (deg)."""
        u, _, w = self.body_velocity
        return math.degrees(math.atan2(w, u))

    @property
    def beta_deg(self) -> float:
        """Sideslip asin(v / V) of O's velocity (deg)."""
        u, v, w = self.body_velocity
        return math.degrees(math.asin(v / np.linalg.norm((u, v, w))))

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.values["pitch"])

    @property
    def throttle(self) -> float:
        return float(self.control[CONTROLS.throttle])

    @property
    def elevator_deg(self) -> float:
        return math.degrees(self.control[CONTROLS.elevator])

    def summary(self) -> dict:
        """JSON-ready numbers (degrees where named so)."""
        out = {"speed_m_s": self.speed, "flight_path_deg": self.flight_path_deg,
               "pitch_deg": self.pitch_deg, "alpha_deg": self.alpha_deg, "beta_deg": self.beta_deg,
               "throttle": self.throttle, "elevator_deg": self.elevator_deg,
               "rudder_deg": math.degrees(self.control[CONTROLS.rudder]),
               "residual": self.residual, "step_health": self.step_health, "status": self.status,
               "free": list(self.free)}
        out.update({f"{name}_deg": math.degrees(self.control[CONTROLS.index(name)]) for name in ANGLE_NAMES})
        return out


def variable_bounds(aircraft: Aircraft, name: str) -> tuple:
    """(low, high) of a trim variable: control/joint limits from the case file (rad)."""
    config = aircraft.config
    if name == "pitch":
        return (-0.5 * math.pi + 1e-3, 0.5 * math.pi - 1e-3)
    if name in ("roll", "yaw"):
        return (-math.pi, math.pi)
    if name == "throttle":
        return (0.0, 1.0)
    if name == "elevator":
        limit = math.radians(config.horizontal_tail.flap_limit_deg)
        return (-limit, limit)
    if name == "rudder":
        limit = math.radians(config.vertical_tail.flap_limit_deg)
        return (-limit, limit)
    if name in ANGLE_NAMES:
        low, high = config.wing.limits.angle_limits_deg(name.rsplit("_", 1)[0])
        return (math.radians(low), math.radians(high))
    raise ValueError(f"unknown trim variable {name!r}; known: {', '.join(TRIM_VARIABLES)}")


# ----------------------------------------------------------------------------------------
# symbolic residual (built once per aircraft and free set, cached)
# ----------------------------------------------------------------------------------------
@per_aircraft
def _build(aircraft: Aircraft, free: tuple):
    z = ca.MX.sym("z", len(free))
    base = ca.MX.sym("base", len(TRIM_VARIABLES))   # values of every trim variable
    cond = ca.MX.sym("condition", 3)                 # speed, flight-path angle (rad), altitude
    values = [z[free.index(n)] if n in free else base[i] for i, n in enumerate(TRIM_VARIABLES)]
    yaw, pitch, roll = (values[TRIM_VARIABLES.index(name)] for name in ("yaw", "pitch", "roll"))
    c = ca.vertcat(*values[len(ATTITUDE_NAMES):], ca.MX.zeros(CONTROLS.size - len(TRIM_CONTROL_NAMES)))
    speed, gamma, altitude = cond[0], cond[1], cond[2]
    q = quat.from_euler(yaw, pitch, roll)
    v = speed * ca.vertcat(ca.cos(gamma), 0, -ca.sin(gamma))
    x13 = ca.vertcat(0, 0, -altitude, q, v, ca.MX.zeros(3))
    layout = aircraft.state_layout
    if layout.n_gk:  # the GK states at rest: p0 (and the lagged angles of a lagged-angle drive)
        p_star = aircraft.p0_of_interval(ca.vertcat(x13, ca.MX.zeros(layout.n_gk)), c, c)
        x = ca.vertcat(x13, p_star)
    else:
        x = x13
    x_next, health = aircraft.step(x, c, c, c)
    shift = ca.vertcat(aircraft.h * v, ca.MX.zeros(layout.size - 3))
    residual = x_next - x - shift
    scaled = residual / aircraft.h
    objective = 0.5 * ca.sumsqr(scaled)
    problem = {"x": z, "p": ca.vertcat(base, cond), "f": objective}
    options = ipopt_options(tol=1e-14, acceptable_tol=1e-10, max_iter=60,
                            hessian_approximation="limited-memory")
    solver = NLPSolver("trim_" + "_".join(free), problem, options=options)
    newton = ca.Function("trim_newton", [z, base, cond], [scaled, ca.jacobian(scaled, z)])
    point = ca.Function("trim_point", [z, base, cond], [x, c, residual, health[0]])
    return solver, newton, point


def _check_names(free, fixed):
    for name in list(free) + list(fixed):
        if name not in TRIM_VARIABLES:
            if name in CONTROLS.names:
                raise ValueError(f"trim: {name!r} cannot be trimmed (joint rates are 0 in steady flight)")
            raise ValueError(f"trim: unknown variable {name!r}; known: {', '.join(TRIM_VARIABLES)}")
    if len(set(free)) != len(free):
        raise ValueError(f"trim: repeated name in free={tuple(free)}")
    both = sorted(set(free) & set(fixed))
    if both:
        raise ValueError(f"trim: {', '.join(both)} both free and fixed")


def trim(aircraft: Aircraft, speed: float, flight_path_deg: float = 0.0, free=DEFAULT_FREE,
         fixed: dict | None = None, altitude: float = 100.0, guess: dict | None = None) -> OperatingPoint:
    """Steady straight flight at ``speed`` (m/s) along north, climbing at ``flight_path_deg``.

    ``free``: names of the trim variables solved for (TRIM_VARIABLES); ``fixed``: values
    (rad, throttle fraction) of others; every variable neither free nor fixed is 0.
    ``guess``: start values of free variables; with a guess, Newton's method from it is tried
    first (sweeps: the previous point) and IPOPT runs only if that does not converge to
    round-off strictly inside the bounds.  Raises TrimError when no trim exists.
    """
    free = tuple(free)
    fixed = dict(fixed or {})
    _check_names(free, fixed)
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"trim: speed must be a positive number of m/s, got {speed}")
    if not (math.isfinite(flight_path_deg) and abs(flight_path_deg) < 90):
        raise ValueError(f"trim: flight_path_deg must be in (-90, 90), got {flight_path_deg}")
    bounds = np.array([variable_bounds(aircraft, n) for n in free]).reshape(-1, 2)
    base = np.zeros(len(TRIM_VARIABLES))
    for name, value in fixed.items():
        low, high = variable_bounds(aircraft, name)
        value = float(value)
        if not (low - 1e-12 <= value <= high + 1e-12):
            raise ValueError(f"trim: fixed {name} = {value:.6g} is outside its limits [{low:.6g}, {high:.6g}]")
        base[TRIM_VARIABLES.index(name)] = value
    start = dict(DEFAULT_GUESS)
    start.update(guess or {})
    z0 = np.array([start.get(n, 0.0) for n in free], float)
    z0 = np.clip(z0, bounds[:, 0], bounds[:, 1])
    cond = np.array([speed, math.radians(flight_path_deg), altitude])
    solver, newton, point = _build(aircraft, free)
    if guess is not None:
        # warm start (sweeps): Newton from the guess; IPOPT only if that does not reach round-off
        z, newton_iterations = _polish(newton, z0, base, cond, bounds, aircraft.h, max_iter=8)
        x, c, residual, health = (np.array(v, float).ravel() for v in point(z, base, cond))
        inside = np.all((z > bounds[:, 0]) & (z < bounds[:, 1]))
        if inside and np.abs(residual).max() <= RESIDUAL_TOL:
            return _operating_point(aircraft, speed, flight_path_deg, free, base, z, x, c, residual, health,
                                    "Newton from the given guess (IPOPT not needed)", 0, newton_iterations, altitude)
    result = solver.solve(z0, lbx=bounds[:, 0], ubx=bounds[:, 1], p=np.concatenate([base, cond]))
    z = np.clip(result.x, bounds[:, 0], bounds[:, 1])
    z, newton_iterations = _polish(newton, z, base, cond, bounds, aircraft.h)
    x, c, residual, health = (np.array(v, float).ravel() for v in point(z, base, cond))
    worst = float(np.abs(residual).max())
    if not (worst <= ACCEPT_TOL):
        at_limit = [f"{n} = {z[i]:.6g} ({'lower' if z[i] - bounds[i, 0] < bounds[i, 1] - z[i] else 'upper'} limit)"
                    for i, n in enumerate(free)
                    if min(z[i] - bounds[i, 0], bounds[i, 1] - z[i]) <= 1e-6 * max(1.0, abs(z[i]))]
        row = int(np.nanargmax(np.abs(residual))) if np.all(np.isfinite(residual)) else 0
        cause = (f"controls at their limits: {', '.join(at_limit)}" if at_limit
                 else "no control at a limit (no equilibrium with these free variables)")
        raise TrimError(f"no trim at {speed:g} m/s, flight path {flight_path_deg:g} deg, free "
                        f"{', '.join(free)}: fixed-point residual {worst:.3g} "
                        f"(worst {aircraft.state_layout.names[row]}); {cause}; {result.message}",
                        result.status, worst, at_limit)
    return _operating_point(aircraft, speed, flight_path_deg, free, base, z, x, c, residual, health,
                            f"{result.status}; Newton polish {newton_iterations} iterations",
                            result.iterations, newton_iterations, altitude)


def _operating_point(aircraft, speed, flight_path_deg, free, base, z, x, c, residual, health, status,
                     iterations, newton_iterations, altitude) -> OperatingPoint:
    values = dict(zip(TRIM_VARIABLES, base))
    values.update(zip(free, z))
    return OperatingPoint(state=x, control=c, speed=float(speed), flight_path_deg=float(flight_path_deg),
                          free=free, values={k: float(v) for k, v in values.items()},
                          residual=float(np.abs(residual).max()), step_health=float(health[0]), status=status,
                          iterations=iterations, newton_iterations=newton_iterations,
                          state_names=aircraft.state_layout.names, h=aircraft.h, aero=aircraft.aero,
                          altitude=float(altitude))


def _polish(newton, z, base, cond, bounds, h, max_iter: int = 20):
    """Least-squares Newton steps z <- z - J^+ r on the scaled residual until round-off."""
    iterations = 0
    for iterations in range(1, max_iter + 1):
        r, jac = (np.array(v, float) for v in newton(z, base, cond))
        r = r.ravel()
        if not np.all(np.isfinite(r)) or np.abs(r).max() * h <= 0.1 * RESIDUAL_TOL:
            return z, iterations - 1
        dz = np.linalg.lstsq(jac, -r, rcond=None)[0]
        trial = np.clip(z + dz, bounds[:, 0], bounds[:, 1])
        r_trial, _ = newton(trial, base, cond)
        r_trial = np.array(r_trial, float).ravel()
        if not np.abs(r_trial).max() < np.abs(r).max():
            return z, iterations - 1
        z = trial
    return z, iterations


def level_flight_start(aircraft: Aircraft, speed: float, altitude: float = 100.0, sweep: float = 0.0,
                       dihedral: float = 0.0, incidence: float = 0.0, guess=(0.05, -0.05, 0.3)):
    """Steady wings-level flight along north at ``speed``: the trim with (pitch, elevator,
    throttle) free and both wings at (sweep, dihedral, incidence) (rad).  Returns (x0, control);
    x0 is a fixed point of the discrete step.  TrimError (a ValueError) if there is none.
    """
    fixed = {}
    for side in ("left", "right"):
        fixed.update({f"sweep_{side}": sweep, f"dihedral_{side}": dihedral, f"incidence_{side}": incidence})
    op = trim(aircraft, speed, free=DEFAULT_FREE, fixed=fixed, altitude=altitude,
              guess=None if tuple(guess) == (0.05, -0.05, 0.3) else dict(zip(("pitch", "elevator", "throttle"), guess)))
    return op.state, op.control
