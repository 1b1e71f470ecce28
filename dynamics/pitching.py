"""A 2-D aerofoil in prescribed pitch: dynamic-stall loops of the GK model.

The lag state is advanced with the exact exponential update for inputs frozen at the step
midpoint (docs/model.md, "Discretisation of the lag"),

    p_{n+1} = p0* + (p_n - p0*) exp(-h / tau1),   p0* = p0(alpha_{n+1/2} - tau2 alpha_dot_{n+1/2}),

which is second-order accurate and stable for any step; with ``gk_drive`` "lag" or "pade" the lagged
angle x rides along (:func:`gkflight.dynamics.angle_lag.lag_drive_update`, the same inputs).
The whole rollout is one CasADi ``mapaccum`` call; Python only builds it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .aerofoil import AerofoilParameters, check_finite_angles, coefficients, p0, p_update, time_constants
from .angle_lag import lag_drive_update, uses_angle_lag

__all__ = ["PitchingMotion", "PitchingHistory", "simulate_lag", "simulate_lag_states", "cycles_to_periodic",
           "simulate_pitching", "simulate_prescribed", "loop_area"]


@dataclass(frozen=True)
class PitchingMotion:
    """alpha(t) = alpha_mean + alpha_amplitude sin(omega t) at reduced frequency k = b omega / U."""

    alpha_mean_deg: float
    alpha_amplitude_deg: float
    reduced_frequency: float
    chord: float = 0.25
    airspeed: float = 15.0

    def __post_init__(self):
        for key in ("alpha_mean_deg", "alpha_amplitude_deg", "reduced_frequency", "chord", "airspeed"):
            value = getattr(self, key)
            if not math.isfinite(value):
                raise ValueError(f"PitchingMotion.{key} must be finite, got {value!r}")
        for key in ("chord", "airspeed", "reduced_frequency"):
            if getattr(self, key) <= 0:
                raise ValueError(f"PitchingMotion.{key} must be > 0, got {getattr(self, key)!r}")

    @property
    def semichord(self) -> float:
        return 0.5 * self.chord

    @property
    def angular_frequency(self) -> float:
        """omega = k U / b (rad/s)."""
        return self.reduced_frequency * self.airspeed / self.semichord

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.angular_frequency

    def alpha(self, time):
        return math.radians(self.alpha_mean_deg) + math.radians(self.alpha_amplitude_deg) * np.sin(
            self.angular_frequency * np.asarray(time, dtype=float))

    def alpha_rate(self, time):
        return math.radians(self.alpha_amplitude_deg) * self.angular_frequency * np.cos(
            self.angular_frequency * np.asarray(time, dtype=float))


@dataclass(frozen=True)
class PitchingHistory:
    """Time histories of a prescribed-motion run (angles in rad)."""

    time: np.ndarray
    alpha: np.ndarray
    alpha_rate: np.ndarray
    p: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray
    periodicity_error: float = float("nan")  # max |p(t + T) - p(t)| over the last cycle

    @property
    def alpha_deg(self) -> np.ndarray:
        return np.degrees(self.alpha)


@lru_cache(maxsize=16)
def _lag_rollout(params: AerofoilParameters, steps: int) -> ca.Function:
    """mapaccum of one exponential-update step: (p0, inputs 4 x N) -> p (1 x N).

    Inputs per step: alpha_mid, alpha_rate_mid, airspeed, semichord*; the step length h
    is a parameter.
    """
    p = ca.SX.sym("p")
    inputs = ca.SX.sym("inputs", 4)
    step = ca.SX.sym("h")
    alpha_mid, alpha_rate_mid, airspeed, semichord = (inputs[i] for i in range(4))
    p_next = p_update(p, alpha_mid, alpha_rate_mid, airspeed, semichord, step, params)
    one_step = ca.Function("gk_lag_step", [p, inputs, step], [p_next])
    return one_step.mapaccum("gk_lag_rollout", steps, [0], [0])


@lru_cache(maxsize=16)
def _drive_rollout(params: AerofoilParameters, steps: int) -> ca.Function:
    """As :func:`_lag_rollout` for the lagged-angle drives: the state (p, x) (2 x N out)."""
    state = ca.SX.sym("state", 2)
    inputs = ca.SX.sym("inputs", 4)
    step = ca.SX.sym("h")
    alpha_mid, alpha_rate_mid, airspeed, semichord = (inputs[i] for i in range(4))
    p_state, x_state = ca.vertsplit(state)
    p_next, x_next = lag_drive_update(p_state, x_state, alpha_mid, alpha_rate_mid, airspeed, semichord, step, params)
    one_step = ca.Function("gk_drive_step", [state, inputs, step], [ca.vertcat(p_next, x_next)])
    return one_step.mapaccum("gk_drive_rollout", steps, [0], [0])


def simulate_lag(params: AerofoilParameters, time, alpha_mid, alpha_rate_mid, airspeed, semichord,
                 p_initial=None) -> np.ndarray:
    """p at the uniform grid ``time`` (N+1) from midpoint inputs (N each); one compiled call."""
    p, _ = simulate_lag_states(params, time, alpha_mid, alpha_rate_mid, airspeed, semichord, p_initial)
    return p


def simulate_lag_states(params: AerofoilParameters, time, alpha_mid, alpha_rate_mid, airspeed, semichord,
                        p_initial=None, lagged_angle_initial=None):
    """(p, x) at the uniform grid ``time`` (N+1 each) from midpoint inputs (N each); x, the lagged angle
    of the "lag" and "pade" drives, is None for the Taylor drive and starts at ``lagged_angle_initial``
    (default: alpha(t_0), the first step's alpha_mid - alpha_rate_mid h / 2)."""
    time = np.asarray(time, dtype=float)
    steps = time.size - 1
    if steps < 1:
        raise ValueError("time must hold at least two samples")
    step = np.diff(time)
    if np.any(step <= 0):
        raise ValueError("time must be strictly increasing")
    if np.ptp(step) > 1e-9 * step.mean():
        raise ValueError("time must be uniformly spaced")
    if np.any(np.asarray(airspeed) <= 0):
        raise ValueError("airspeed must be > 0")
    if semichord <= 0:
        raise ValueError("semichord must be > 0")
    alpha_mid = check_finite_angles(alpha_mid, "alpha")
    alpha_rate_mid = check_finite_angles(alpha_rate_mid, "alpha_rate")
    inputs = np.vstack([alpha_mid, alpha_rate_mid,
                        np.broadcast_to(airspeed, alpha_mid.shape),
                        np.full(alpha_mid.shape, semichord)])
    if p_initial is None:
        p_initial = float(p0(alpha_mid[0], params))
    if not uses_angle_lag(params):
        p_after = np.asarray(_lag_rollout(params, steps)(p_initial, inputs, step[0])).ravel()
        return np.concatenate([[p_initial], p_after]), None
    if lagged_angle_initial is None:
        lagged_angle_initial = float(alpha_mid[0] - 0.5 * step[0] * alpha_rate_mid[0])
    p_after, x_after = np.asarray(_drive_rollout(params, steps)([p_initial, lagged_angle_initial], inputs, step[0]))
    return np.concatenate([[p_initial], p_after]), np.concatenate([[lagged_angle_initial], x_after])


def _history(params, time, alpha, alpha_rate, p, periodicity_error=float("nan")) -> PitchingHistory:
    cl, cd, cm = coefficients(alpha, p, params)
    return PitchingHistory(time, alpha, alpha_rate, p, cl, cd, cm, periodicity_error)


def cycles_to_periodic(params: AerofoilParameters, motion: PitchingMotion, tolerance: float = 1e-9) -> int:
    """Cycles after which the start-up transient of p has decayed below ``tolerance``.

    At constant U the lag is linear in p with a constant tau1 = t1 b / max(U, U_min), so two
    solutions approach each other as exp(-t / tau1); |p| <~ 1.1, so n cycles with
    exp(-(n - 1) T / tau1) <= tolerance leave the last one periodic to ``tolerance``.  The
    lagged-angle drives add x, whose start-up error (at most the amplitude A; twice that in alpha_d
    of "pade") decays at least as fast as exp(-t / tau2) and reaches p through p0's slope (at most
    s (180/pi)^2 max(w) per rad): the slower of the two rates with that bound, and one cycle more
    for the two rates' resonance t exp(-t / tau).
    """
    tau1, tau2 = time_constants(motion.airspeed, motion.semichord, params)
    if not uses_angle_lag(params):
        return 2 + max(0, math.ceil(math.log(1.1 / tolerance) * tau1 / motion.period))
    slope = params.p0_slope * math.degrees(1.0) ** 2 * max(params.w_plus, params.w_minus)
    bound = 1.1 + 2.0 * slope * math.radians(motion.alpha_amplitude_deg)
    return 3 + max(0, math.ceil(math.log(bound / tolerance) * max(tau1, tau2) / motion.period))


def simulate_pitching(params: AerofoilParameters, motion: PitchingMotion, cycles: int = 6,
                      steps_per_cycle: int = 2000) -> PitchingHistory:
    """Run ``cycles`` periods from p = p0(alpha(0)) and return the last one (steps_per_cycle + 1 samples)."""
    if cycles < 1 or steps_per_cycle < 8:
        raise ValueError("cycles must be >= 1 and steps_per_cycle >= 8")
    steps = cycles * steps_per_cycle
    time = np.linspace(0.0, cycles * motion.period, steps + 1)
    midpoints = 0.5 * (time[1:] + time[:-1])
    p = simulate_lag(params, time, motion.alpha(midpoints), motion.alpha_rate(midpoints),
                     motion.airspeed, motion.semichord)
    last = slice(steps - steps_per_cycle, steps + 1)
    periodicity = float(np.max(np.abs(p[last] - p[steps - 2 * steps_per_cycle: steps - steps_per_cycle + 1])))\
        if cycles >= 2 else float("nan")
    time_last = time[last] - time[last][0]
    return _history(params, time_last, motion.alpha(time[last]), motion.alpha_rate(time[last]), p[last],
                    periodicity)


def simulate_prescribed(params: AerofoilParameters, time, alpha, airspeed, chord, steps_per_sample: int = 1,
                        periodic: bool = False, p_initial=None) -> PitchingHistory:
    """Replay any measured alpha(t) (rad): a cubic spline gives alpha and alpha-dot between samples.

    ``periodic`` uses a periodic spline (the samples are one cycle; the first sample is
    repeated at ``time[-1] + dt``).
    """
    from scipy.interpolate import CubicSpline

    time = np.asarray(time, dtype=float)
    alpha = check_finite_angles(alpha, "alpha")
    if time.shape != alpha.shape or time.size < 4:
        raise ValueError("time and alpha must be 1-D arrays of the same length (>= 4)")
    if np.any(np.diff(time) <= 0):
        raise ValueError("time must be strictly increasing")
    if chord <= 0:
        raise ValueError(f"chord must be > 0, got {chord!r}")
    if airspeed <= 0:
        raise ValueError(f"airspeed must be > 0, got {airspeed!r}")
    if periodic:
        dt = np.mean(np.diff(time))
        spline = CubicSpline(np.append(time, time[-1] + dt), np.append(alpha, alpha[0]), bc_type="periodic")
    else:
        spline = CubicSpline(time, alpha)
    fine = np.linspace(time[0], time[-1], (time.size - 1) * steps_per_sample + 1)
    midpoints = 0.5 * (fine[1:] + fine[:-1])
    p = simulate_lag(params, fine, spline(midpoints), spline(midpoints, 1), airspeed, 0.5 * chord, p_initial)
    sample = slice(None, None, steps_per_sample)
    return _history(params, fine[sample], spline(fine[sample]), spline(fine[sample], 1), p[sample])


def loop_area(alpha, coefficient) -> float:
    """Signed area enclosed by a closed (alpha, C) loop (shoelace formula; rad units).

    Positive for a clockwise loop in the (alpha, C) plane, the usual dynamic-stall
    lift hysteresis (more lift on the upstroke than on the downstroke).
    """
    x = np.asarray(alpha, dtype=float)
    y = np.asarray(coefficient, dtype=float)
    return float(-0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
