"""Apparent-mass (non-circulatory) loads of a thin aerofoil: Theodorsen's non-circulatory terms.

A flat plate of semichord b in a stream U plunges by h (positive DOWN, along -n of the strip,
Theodorsen's convention) and pitches by alpha (nose up) about a pivot at x = a b, measured
from mid-chord in semichords, positive aft (a = -1/2: the quarter chord, the strip's reference
point and the pitch axis of the shipped CFD).  Per unit span (Theodorsen 1935, NACA Report 496,
its non-circulatory terms; Leishman, Principles of Helicopter Aerodynamics, unsteady thin-aerofoil
theory), h being the plunge of the pivot:

    L_nc     = pi rho b^2 (h_ddot + U alpha_dot - b a alpha_ddot)                  (up, +n)
    M_nc,a   = -pi rho b^2 (-a b h_ddot + U b (1/2 - a) alpha_dot + b^2 (1/8 + a^2) alpha_ddot)
    M_nc,c/4 = M_nc,a - b (a + 1/2) L_nc
             = -pi rho b^3 (h_ddot / 2 + U alpha_dot + b (1/8 - a/2) alpha_ddot)   (nose up)

and in coefficients (q = rho U^2 / 2, chord c = 2 b; c_m about the quarter chord, as the
section models give it):

    c_l,nc = pi b / U^2 (h_ddot + U alpha_dot - b a alpha_ddot)
    c_m,nc = -pi b / (2 U^2) (h_ddot / 2 + U alpha_dot + b (1/8 - a/2) alpha_ddot)

These are added to the circulatory (GK) coefficients of the strip.  Pure plunge h = h0 sin(w t)
gives c_l,nc = -pi b w^2 h0 sin(w t) / U^2.  Everything works on numpy arrays and CasADi
expressions.

A section pitching in a steady stream (the pitching studies, the transient identification) takes
its plunge as the aircraft's step does (dynamics/induced.py): h_ddot = w_dot - U alpha_dot with
w = U sin(alpha) the stream's normal velocity at the pivot, so h_ddot = U (cos(alpha) - 1) alpha_dot
(zero to first order; it makes U alpha_dot + h_ddot the rate of change of w at any angle).
"""
from __future__ import annotations

import math

import numpy as np

from .backend import is_symbolic, ops_for

__all__ = ["QUARTER_CHORD_PIVOT", "noncirculatory_lift", "noncirculatory_moment", "noncirculatory_coefficients",
           "apparent_mass_per_span", "pitching_plunge_acceleration", "pitching_coefficients"]

#: Pivot position a (semichords aft of mid-chord) of the quarter chord.
QUARTER_CHORD_PIVOT = -0.5


def _check(airspeed, semichord, pivot) -> None:
    """Numeric inputs: U > 0, b > 0, finite pivot (CasADi expressions pass unchecked)."""
    if not is_symbolic(airspeed) and not np.all(np.asarray(airspeed, dtype=float) > 0):
        raise ValueError(f"airspeed must be > 0, got {airspeed!r}")
    if not is_symbolic(semichord) and not np.all(np.asarray(semichord, dtype=float) > 0):
        raise ValueError(f"semichord must be > 0, got {semichord!r}")
    if not is_symbolic(pivot) and not np.all(np.isfinite(np.asarray(pivot, dtype=float))):
        raise ValueError(f"pivot must be finite, got {pivot!r}")


def _inputs(values):
    return [v if is_symbolic(v) else np.asarray(v, dtype=float) for v in values]


def noncirculatory_lift(plunge_acceleration, pitch_rate, pitch_acceleration, airspeed, semichord,
                        pivot=QUARTER_CHORD_PIVOT):
    """c_l,nc = pi b / U^2 (h_ddot + U alpha_dot - b a alpha_ddot); h down, pivot a (semichords)."""
    _check(airspeed, semichord, pivot)
    h_ddot, alpha_dot, alpha_ddot, speed, b, a = _inputs(
        (plunge_acceleration, pitch_rate, pitch_acceleration, airspeed, semichord, pivot))
    return math.pi * b / speed ** 2 * (h_ddot + speed * alpha_dot - b * a * alpha_ddot)


def noncirculatory_moment(plunge_acceleration, pitch_rate, pitch_acceleration, airspeed, semichord,
                          pivot=QUARTER_CHORD_PIVOT):
    """c_m,nc about the quarter chord, nose up:
    -pi b / (2 U^2) (h_ddot / 2 + U alpha_dot + b (1/8 - a/2) alpha_ddot)."""
    _check(airspeed, semichord, pivot)
    h_ddot, alpha_dot, alpha_ddot, speed, b, a = _inputs(
        (plunge_acceleration, pitch_rate, pitch_acceleration, airspeed, semichord, pivot))
    return -math.pi * b / (2.0 * speed ** 2) * (0.5 * h_ddot + speed * alpha_dot
                                                 + b * (0.125 - 0.5 * a) * alpha_ddot)


def noncirculatory_coefficients(plunge_acceleration, pitch_rate, pitch_acceleration, airspeed, semichord,
                                pivot=QUARTER_CHORD_PIVOT):
    """(c_l,nc, c_m,nc about c/4): both apparent-mass coefficients of one motion."""
    args = (plunge_acceleration, pitch_rate, pitch_acceleration, airspeed, semichord, pivot)
    return noncirculatory_lift(*args), noncirculatory_moment(*args)


def apparent_mass_per_span(density, semichord):
    """m_a = pi rho b^2 (kg/m): the mass of the circumscribed air cylinder, L_nc = m_a h_ddot in plunge."""
    return math.pi * density * semichord ** 2


def pitching_plunge_acceleration(alpha, alpha_rate, airspeed):
    """h_ddot = U (cos(alpha) - 1) alpha_dot of a section pitching in a steady stream of speed U
    (w_dot - U alpha_dot with w = U sin(alpha), as the aircraft's step takes it)."""
    alpha, alpha_rate, speed = _inputs((alpha, alpha_rate, airspeed))
    return speed * (ops_for(alpha, alpha_rate, speed).cos(alpha) - 1.0) * alpha_rate


def pitching_coefficients(alpha, alpha_rate, alpha_acceleration, airspeed, semichord, pivot=QUARTER_CHORD_PIVOT):
    """(c_l,nc, c_m,nc about c/4) of a section pitching about ``pivot`` in a steady stream
    (:func:`pitching_plunge_acceleration` as its plunge), added to its GK c_l and c_m."""
    return noncirculatory_coefficients(pitching_plunge_acceleration(alpha, alpha_rate, airspeed), alpha_rate,
                                       alpha_acceleration, airspeed, semichord, pivot)
