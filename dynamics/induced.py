"""Induced flow and apparent mass of the aircraft's strips over one interval (docs/aero_extensions.md).

Lifting line (``induced = "lifting-line"``): every strip of the interval, plus one carry-through
strip across the fuselage, carries a horseshoe vortex (:mod:`gkflight.dynamics.lifting_line`,
Weissinger's 3/4-chord control points, trailing legs along the body -x axis).  The strips'
geometry is that of the interval (joint angles move it), so the influence coefficients are
expressions of the controls.  With the circulations Gamma (one per strip) the strip sees

    V_i = V_geo,i + sum_j v_ij Gamma_j + Gamma_i / (pi c_i) n_i       (3/4-chord self-wash)
    alpha_i, U_i, V_t,i, V_n,i from V_i                               (section_flow)
    R_i = Gamma_i - 1/2 U_i c_i c_l,i(alpha_i) = 0                    (the circulation residual)

and its loads are the section loads at (alpha_i, U_i, V_t,i, V_n,i): the lift is normal to the local
flow, which gives the induced drag.  The separation state p stays driven by the geometric angle
(as for the flap); c_l, c_d, c_m are evaluated at the effective angle.

Unsteady lifting line (``induced = "unsteady-lifting-line"``): the circulations are the state's
Gamma_{k-1/2} (``StateLayout.gamma``), relaxed across each step toward 1/2 U c c_l(alpha_eff) with
tau = circulation_lag b / U (``relaxed_circulation``): no circulation unknowns in the step, and the
same fixed point as the residual above.

Carry-through: the wings' quarter-chord line runs through their hinges, so one body-fixed strip
of root chord between the hinges (the wing's section at p0 of its geometric angle, lift only) closes the bound
line across the fuselage at every joint angle; without it the roots shed a strong trailing pair
that costs a fifth of the lift slope and puts the tail in upwash.

Added mass (``added_mass = true`` on a surface): Theodorsen's non-circulatory lift and moment
(:mod:`gkflight.dynamics.added_mass`, pivot at the quarter chord) as a load at the node t_k,
with the accelerations from the velocity differences of the two intervals of the step:

    w = V_n,   w' = (w_{k+1/2} - w_{k-1/2}) / h,   alpha' = (q_{k-1/2} + q_{k+1/2}) / 2,
    alpha'' = (q_{k+1/2} - q_{k-1/2}) / h,   h'' = w' - U alpha'

(q the strip's pitch rate about t x n, U and the lift direction the means of the two intervals).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import lifting_line as ll
from .added_mass import noncirculatory_coefficients
from .strip import StripSet, quasistatic_separation, section_air_velocity, section_coefficients, section_flow

__all__ = ["CONTROL_POINTS", "TRAILING", "WAKE_CORE_FRACTION", "carry_through_strip", "check_lifting_line_layout", "EffectiveFlow",
           "lifting_line_count", "Influence", "influence", "influence_pairs", "effective_flow", "strip_circulation", "circulation_residual",
           "circulation_names", "check_circulation_lag", "CIRCULATION_REFERENCE_SPEED_M_S", "CIRCULATION_REFERENCE_SLOPE",
           "circulation_preconditioner", "relaxed_circulation", "carry_through_loads",
           "added_mass_loads"]

#: control points and trailing legs of the aircraft's lifting line (docs/aero_extensions.md)
CONTROL_POINTS = "three_quarter"
TRAILING = "body"
#: trailing legs' core as a fraction of their strip's chord (lifting_line.horseshoes)
WAKE_CORE_FRACTION = 0.1


def _surface_labels(strips) -> tuple:
    """One label per horseshoe: the wings and the carry-through are one lifting surface, each tail
    surface its own (the wake core acts between surfaces)."""
    labels = [0 if s.is_wing else 1 + i for i, s in enumerate(strips) for _ in range(s.count)]
    return tuple(labels) + (0,)


def carry_through_strip(config) -> StripSet:
    """One body-fixed strip of root chord on the wings' quarter-chord line between the hinges."""
    wing = config.wing
    hinge = np.asarray(wing.hinge_point_m, float)
    return StripSet(name="carry_through", component="fuselage",
                    quarter_chord_m=np.array([[hinge[0] + wing.quarter_chord_x_m, 0.0, hinge[2]]]),
                    chord_axis=np.array([[1.0, 0.0, 0.0]]), normal_axis=np.array([[0.0, 0.0, -1.0]]),
                    span_axis=np.array([[0.0, 1.0, 0.0]]), chord_m=np.array([wing.root_chord_m]),
                    width_m=np.array([2.0 * hinge[1]]), aerofoil=wing.aerofoil)


def _horseshoe_chords(config, strips) -> np.ndarray:
    """The chord of every horseshoe: the strips, then the carry-through."""
    return np.concatenate([s.chord_m for s in strips] + [carry_through_strip(config).chord_m])


def lifting_line_count(strips) -> int:
    """Horseshoes of the lifting line: every strip plus the carry-through."""
    return sum(s.count for s in strips) + 1


def check_lifting_line_layout(config, strips) -> None:
    """Raise ValueError naming the case file and the strips when the lifting line cannot be
    built on the strip layout at zero joint angles (zero-length strips, coincident control points)."""
    sets = tuple(strips) + (carry_through_strip(config),)
    columns = [ll.strip_set_columns(s, np.zeros(6)) for s in sets]
    points, t, n = (np.hstack([c[k] for c in columns]) for k in range(3))
    names = [name for s in sets for name in s.strip_names()]
    try:
        ll.horseshoes(points, t, n, np.concatenate([s.chord_m for s in sets]),
                      np.concatenate([s.width_m for s in sets]), control_points=CONTROL_POINTS,
                      direction=ll.trailing_direction(TRAILING))
    except ValueError as error:
        message = str(error)
        for index in sorted(range(len(names)), reverse=True):  # strip numbers -> strip names
            message = message.replace(f"strip {index} ", f"strip {names[index]} ").replace(
                f"strips {index} and", f"strips {names[index]} and").replace(f"and {index} ", f"and {names[index]} ")
        raise ValueError(f"{config.source or '<aircraft>'}: field 'induced' = {config.induced!r} cannot be used with "
                         f"this strip layout: {message}") from None


@dataclass(frozen=True)
class EffectiveFlow:
    """Per-strip effective flow of an interval (lists of SX, the carry-through last) and its circulations."""

    alpha: list
    airspeed: list
    v_t: list
    v_n: list
    gamma: object
    carry_point: object
    carry_separation: object  # the carry-through's p0 of its geometric angle


@dataclass(frozen=True)
class Influence:
    """The lifting line at one geometry: its horseshoes (strips then the carry-through) and the
    induced velocity per unit circulation along each control point's chord and normal axes
    (``lifting_line.projected_influence``: W_t, W_n), at every control point or (``images``, in
    symmetric flight) not at the mirror images' (their rows are their images')."""

    shoes: object
    projected: tuple
    images: dict | None = None

    @property
    def rows(self) -> list | None:
        """The horseshoes of the rows of ``projected`` (None: every one)."""
        return _kept_rows(self.shoes.count, self.images)


def _kept_rows(count: int, images: dict | None) -> list | None:
    """The horseshoes that are not mirror images (None without images: every one)."""
    return None if not images else [i for i in range(count) if i not in images]


def influence(config, strips, geometry, images: dict | None = None) -> Influence:
    """The influence of the strips at the points and axes of ``geometry`` (an
    ``aero_model.IntervalFlow``: the geometry of its joint angles), with the carry-through;
    ``images`` (``strip.mirror_images``, symmetric flight only): their rows left out."""
    carry = carry_through_strip(config)
    chord = _horseshoe_chords(config, strips)
    width = np.concatenate([s.width_m for s in strips] + [carry.width_m])
    shoes = ll.horseshoes(ca.horzcat(*geometry.point, ca.DM(carry.quarter_chord_m[0])),
                          ca.horzcat(*geometry.chord_axis, ca.DM(carry.chord_axis[0])),
                          ca.horzcat(*geometry.normal_axis, ca.DM(carry.normal_axis[0])), chord, width,
                          control_points=CONTROL_POINTS, direction=ll.trailing_direction(TRAILING),
                          wake_core_fraction=WAKE_CORE_FRACTION, surfaces=_surface_labels(strips))
    rows = _kept_rows(shoes.count, images)
    matrices = ll.influence_matrices(shoes, shoes.control, ll.trailing_direction(TRAILING), rows=rows)
    axes = (shoes.chord_axis, shoes.normal_axis) if rows is None else (shoes.chord_axis[:, rows],
                                                                        shoes.normal_axis[:, rows])
    return Influence(shoes, ll.projected_influence(matrices, *axes), images or None)


def influence_pairs(at: Influence) -> tuple:
    """(p, W_t, W_n) of ``at`` as columns: ``lifting_line.pair_inputs`` and the projected influence
    row-major (i N + j), for the fast rollout's loop over the pairs (dynamics/fast_influence.c)."""
    _check_every_row(at, "influence_pairs")
    w_t, w_n = at.projected
    return (ll.pair_inputs(at.shoes, ll.trailing_direction(TRAILING)), ca.vec(ca.SX(w_t).T), ca.vec(ca.SX(w_n).T))


def _check_every_row(at: Influence, user: str) -> None:
    if at.rows is not None:
        raise ValueError(f"{user} needs the influence at every control point (built without mirror images)")


def effective_flow(config, strips, flow, gamma, at: Influence | None = None,
                   images: dict | None = None) -> EffectiveFlow:
    """The strips' flow with the induced velocity of the circulations ``gamma`` (column, strips then
    the carry-through); ``flow``: the interval's ``aero_model.IntervalFlow``; ``at``: the
    influence to use (None: that of the interval's own geometry, without the rows of ``images``).
    An influence without the images' rows gives each image its image's effective flow (exact in
    symmetric flight: the induced flow is mirror-symmetric there)."""
    at = influence(config, strips, flow, images) if at is None else at
    carry = carry_through_strip(config)
    point = ca.DM(carry.quarter_chord_m[0])
    air = section_air_velocity(flow.v_body, flow.omega, point, 0, flow.wind_body)
    carry_alpha, _, carry_t, carry_n = section_flow(air, ca.DM(carry.chord_axis[0]), ca.DM(carry.normal_axis[0]))
    v_t, v_n = list(flow.v_t) + [carry_t], list(flow.v_n) + [carry_n]
    rows = at.rows
    if rows is not None:
        v_t, v_n = [v_t[i] for i in rows], [v_n[i] for i in rows]
    alpha, speed, v_t, v_n = ll.projected_flow(at.shoes, ca.horzcat(*v_t), ca.horzcat(*v_n), at.projected, gamma, rows)
    split = [ca.horzsplit(ca.reshape(row, 1, -1)) for row in (alpha, speed, v_t, v_n)]
    if rows is not None:  # every horseshoe: an image takes its image's row
        slot = {i: j for j, i in enumerate(rows)}
        order = [slot[at.images.get(i, i)] for i in range(at.shoes.count)]
        split = [[values[j] for j in order] for values in split]
    return EffectiveFlow(*split, gamma, point, quasistatic_separation(carry_alpha, carry.aerofoil))


def _lift_coefficients(strips, surfaces, p_values, alpha, surface_index, images=None):
    """c_l of every strip at the effective angles (p: the given values, or p0 of the geometric angle);
    ``images`` (symmetric flight, ``strip.mirror_images``): a mirror image's is its image's."""
    images = images or {}
    out, k = [], 0
    for strip_set in strips:
        shift = 0.0
        if strip_set.flap:
            shift = strip_set.flap_effectiveness * surfaces[surface_index(strip_set.flap)]
        for _ in range(strip_set.count):
            out.append(out[images[k]] if k in images else
                       section_coefficients(alpha[k], p_values[k], strip_set.aerofoil, shift)[0])
            k += 1
    return out


def strip_circulation(config, strips, flow, surfaces, p_values, surface_index, images=None):
    """Strip theory's circulations 1/2 U c c_l(alpha) at the geometric flow (column, the carry-through
    last): the offset of the step's circulation unknowns, so that their zero guess is strip theory."""
    cl = _lift_coefficients(strips, surfaces, p_values, flow.alpha, surface_index, images)
    carry = carry_through_strip(config)
    air = section_air_velocity(flow.v_body, flow.omega, ca.DM(carry.quarter_chord_m[0]), 0, flow.wind_body)
    alpha_c, speed_c, _, _ = section_flow(air, ca.DM(carry.chord_axis[0]), ca.DM(carry.normal_axis[0]))
    cl.append(section_coefficients(alpha_c, quasistatic_separation(alpha_c, carry.aerofoil), carry.aerofoil)[0])
    speed = list(flow.airspeed) + [speed_c]
    chord = _horseshoe_chords(config, strips)
    return ca.vertcat(*[0.5 * speed[i] * float(chord[i]) * cl[i] for i in range(len(cl))])


def _bound_circulations(config, strips, effective: EffectiveFlow, surfaces, p_values, surface_index,
                        images=None) -> list:
    """1/2 U c c_l(alpha) of every horseshoe at its effective flow (Kutta-Joukowski: the circulation
    of the section's lift): the strips at their p and flap, the carry-through with the wing's
    quasistatic section."""
    count = len(effective.alpha) - 1
    cl = _lift_coefficients(strips, surfaces, p_values, effective.alpha, surface_index, images)
    carry = carry_through_strip(config)
    cl.append(section_coefficients(effective.alpha[count], effective.carry_separation, carry.aerofoil)[0])
    chord = _horseshoe_chords(config, strips)
    return [0.5 * effective.airspeed[i] * float(chord[i]) * cl[i] for i in range(count + 1)]


def circulation_residual(config, strips, effective: EffectiveFlow, surfaces, p_values, surface_index, images=None):
    """R = Gamma - 1/2 U c c_l(alpha) of every horseshoe (column): the strips at their p and flap,
    the carry-through with the wing's quasistatic section."""
    gamma = ca.vertsplit(effective.gamma)
    bound = _bound_circulations(config, strips, effective, surfaces, p_values, surface_index, images)
    return ca.vertcat(*[gamma[i] - bound[i] for i in range(len(bound))])


def circulation_names(strips) -> tuple:
    """The horseshoes of the lifting line by name (the state's ``gamma:`` entries): the strips, then
    the carry-through."""
    return tuple(name for s in strips for name in s.strip_names()) + ("carry_through[0]",)


def check_circulation_lag(config) -> float:
    """The unsteady lifting line's ``circulation_lag`` (semichords) as a float, or a ValueError naming
    the case file and the field when it is not a finite number > 0."""
    lag = config.circulation_lag
    if isinstance(lag, bool) or not isinstance(lag, (int, float)) or not (math.isfinite(lag) and lag > 0):
        raise ValueError(f"{config.source or '<aircraft>'}: field 'circulation_lag' = {lag!r} must be a finite "
                         "number > 0 (the circulations' time constant tau = circulation_lag b / U, in semichords)")
    return float(lag)


#: speed at which the circulation step's preconditioner is the exact linearly implicit step of the
#: attached lifting line (``circulation_preconditioner``); faster flight makes the step stiffer
CIRCULATION_REFERENCE_SPEED_M_S = 25.0
#: the lift slope of the preconditioner (thin aerofoil, /rad)
CIRCULATION_REFERENCE_SLOPE = 2.0 * math.pi


def circulation_preconditioner(config, strips, at: Influence, h) -> np.ndarray:
    """P = (I + A K0)^-1 of the unsteady lifting line's step: K0 = -dGamma*/dGamma of the influence
    ``at`` (numeric; the strips at zero joint angles) with the lift slope 2 pi,

        K0 = 1/2 diag(c) a0 (-W_n - diag(1 / (pi c))),   A = diag(1 - exp(-h U_ref / tau(U_ref))),

    U_ref = ``CIRCULATION_REFERENCE_SPEED_M_S``: the linearly implicit Euler matrix of the
    attached lifting line at U_ref, frozen.  Any P keeps the fixed point; P -> I as h -> 0."""
    _check_every_row(at, "circulation_preconditioner")
    lag = check_circulation_lag(config)
    chord = _horseshoe_chords(config, strips)
    _, w_n = at.projected
    w_n = np.array(ca.DM(w_n))
    stiffness = -0.5 * CIRCULATION_REFERENCE_SLOPE * chord[:, None] * (w_n + np.diag(1.0 / (math.pi * chord)))
    relax = 1.0 - np.exp(-float(h) * CIRCULATION_REFERENCE_SPEED_M_S / (lag * 0.5 * chord))
    return np.linalg.inv(np.eye(chord.size) + relax[:, None] * stiffness)


def relaxed_circulation(config, strips, effective: EffectiveFlow, surfaces, p_values, surface_index, h,
                        preconditioner, images=None):
    """Gamma_{k+1/2} of every horseshoe (column) from the interval [t_{k-1}, t_k] (``effective``: its
    flow at the state's Gamma_{k-1/2}, p_values its p) by a preconditioned exponential Euler step of

        tau dGamma/dt = Gamma* - Gamma,   Gamma* = 1/2 U c c_l(alpha_eff),   tau = circulation_lag b / U,

    Gamma_{k+1/2} = Gamma_{k-1/2} + P [(1 - exp(-h / tau)) (Gamma* - Gamma_{k-1/2})], with Gamma*, U
    and the induced flow at the interval's Gamma_{k-1/2} (no circulation unknown in the step) and
    P = ``circulation_preconditioner``: without it (P = I) the spanwise modes of the induced flow,
    relaxing at (1 + k_j) / tau, make the step unstable once (1 - e)(1 + k_max) > 2.  The fixed point
    Gamma = Gamma* is the steady lifting line's R = 0.  A first-order lag of the bound circulation
    toward its Kutta-Joukowski value, with the time constant of the circulatory lift's build-up
    behind a step change of the angle (Wagner; ``airframe.CIRCULATION_LAG``)."""
    lag = check_circulation_lag(config)
    bound = _bound_circulations(config, strips, effective, surfaces, p_values, surface_index, images)
    chord = _horseshoe_chords(config, strips)
    gamma = ca.vertsplit(effective.gamma)
    change = [(target - gamma[i]) * (1.0 - ca.exp(-h * effective.airspeed[i] / (lag * 0.5 * float(chord[i]))))
              for i, target in enumerate(bound)]
    return effective.gamma + ca.mtimes(ca.DM(preconditioner), ca.vertcat(*change))


def carry_through_loads(config, effective: EffectiveFlow, density):
    """(force, torque about O) of the carry-through strip, body frame: its section lift only."""
    carry = carry_through_strip(config)
    count = len(effective.alpha) - 1
    alpha, speed = effective.alpha[count], effective.airspeed[count]
    cl = section_coefficients(alpha, effective.carry_separation, carry.aerofoil)[0]
    t, n = ca.DM(carry.chord_axis[0]), ca.DM(carry.normal_axis[0])
    scale = 0.5 * density * float(carry.chord_m[0]) * float(carry.width_m[0])
    lift = scale * cl * speed * (effective.v_n[count] * t - effective.v_t[count] * n)
    return lift, ca.cross(effective.carry_point, lift)


def added_mass_loads(strips, previous, current, h, density):
    """(force, torque about O) at the node between the intervals ``previous`` and ``current``
    (``aero_model.IntervalFlow``, body frame) of the strips of sets with ``added_mass``."""
    force, torque = ca.SX.zeros(3), ca.SX.zeros(3)
    k = 0
    for strip_set in strips:
        for j in range(strip_set.count):
            if strip_set.added_mass:
                f, m = _strip_added_mass(previous, current, k, float(strip_set.chord_m[j]),
                                         float(strip_set.width_m[j]), h, density)
                force += f
                torque += ca.cross(0.5 * (previous.point[k] + current.point[k]), f) + m
            k += 1
    return force, torque


def _strip_added_mass(previous, current, k, chord, width, h, density):
    """Theodorsen's non-circulatory force and moment of strip k at the node (module docstring)."""
    t = 0.5 * (previous.chord_axis[k] + current.chord_axis[k])
    n = 0.5 * (previous.normal_axis[k] + current.normal_axis[k])
    pitch_rates = [ca.dot(f.rotation_rate[k], ca.cross(f.chord_axis[k], f.normal_axis[k])) for f in (previous, current)]
    speed = 0.5 * (previous.airspeed[k] + current.airspeed[k])
    v_t, v_n = 0.5 * (previous.v_t[k] + current.v_t[k]), 0.5 * (previous.v_n[k] + current.v_n[k])
    w_rate = (current.v_n[k] - previous.v_n[k]) / h
    alpha_rate = 0.5 * (pitch_rates[0] + pitch_rates[1])
    alpha_acceleration = (pitch_rates[1] - pitch_rates[0]) / h
    cl, cm = noncirculatory_coefficients(w_rate - speed * alpha_rate, alpha_rate, alpha_acceleration, speed,
                                         0.5 * chord)
    scale = 0.5 * density * chord * width
    lift = scale * cl * speed * (v_n * t - v_t * n)
    moment = scale * chord * cm * speed * speed * ca.cross(t, n)
    return lift, moment
