"""Nonlinear lifting line over arbitrary strips (horseshoe vortices, regularised Biot-Savart).

Each strip i carries a horseshoe vortex of circulation Gamma_i: a bound segment A_i -> B_i on
its quarter-chord line, A, B = r -/+ (w/2) s with s = t x n (so Gamma > 0 is lift along +n,
with t, n the strip's chord and normal axes of :mod:`gkflight.dynamics.strip`), and two
semi-infinite trailing legs from A and B along the unit vector u (downstream: the free
stream, or the body's -x axis).  Per unit circulation a vortex segment P1 -> P2 induces at X
(Phillips and Snyder 2000, Eq. 15; r_k = X - P_k, regularised by the core delta)

    v_seg = (r1 x r2) (|r1| + |r2|) / (4 pi [|r1||r2| (|r1||r2| + r1.r2) + delta^2 |P2 - P1|^2]),
    v_leg = (u x r) / (4 pi [|r| (|r| - u.r) + delta^2])                 (P to infinity along u),

with |r| = sqrt(r.r + delta^2) and delta = core_fraction |B_j - A_j| for horseshoe j, so that a
point on a vortex line gives a finite, differentiable velocity (zero on the line itself).

Circulation (the residual, one per strip, posed for an implicit step):

    R_i = Gamma_i - 1/2 U_i c_i c_l(alpha_i) = 0,
    V_i = V_geo,i + sum_j v_ij Gamma_j,  alpha_i = atan2(V_i.n_i, -V_i.t_i),  U_i = |(V_i.t_i, V_i.n_i)|.

Two control-point formulations (``control_points``):

* ``"bound"`` (Phillips-Snyder): control points at the midpoints of the bound segments, the
  strip's own bound segment excluded (it induces nothing on its own line).  For c_l = 2 pi
  alpha this is Prandtl's lifting line, discretised.
* ``"three_quarter"`` (Weissinger's L-method with section data): control points on the
  3/4-chord line straight downstream of r (Weissinger's streamwise rule, so that a rotated,
  swept strip's point stays between its own trailing legs), every segment included, and the
  2-D self-downwash Gamma_i / (pi c_i) of the strip's own bound vortex added back along n_i,
  because the section c_l already contains it (the alpha-coupling of Gallay and Laurendeau
  2015).  For c_l = 2 pi alpha this is Weissinger's flow-tangency condition at 3/4 chord.

The bound formulation reproduces Prandtl's 2 pi AR / (AR + 2); the 3/4-chord one reproduces a
vortex lattice, with sweep (docs/aero_extensions.md).

Geometry is given per strip as 3 x N columns (CasADi SX/MX or numpy), so the influence
coefficients are expressions of the current strip geometry (sweep, dihedral, incidence move
them) with exact derivatives.  Bound lines of neighbouring strips should share edge points;
otherwise a trailing pair is left between them, as the equations above say.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .backend import is_symbolic
from .strip import AIRSPEED_FLOOR

__all__ = ["CONTROL_POINTS", "TRAILING", "CORE_FRACTION", "Horseshoes", "LiftingLineSolution",
           "horseshoes", "strip_set_columns", "trailing_direction", "influence_matrices", "induced_velocity", "projected_influence", "projected_flow", "pair_inputs",
           "effective_flow", "circulation_residual", "solve_circulation", "kutta_joukowski_forces"]

CONTROL_POINTS = ("bound", "three_quarter")
TRAILING = ("freestream", "body")
#: Core radius of the regularised kernel as a fraction of each horseshoe's bound length.
CORE_FRACTION = 1e-2
#: Floor on the chordwise part of the downstream direction (|u.m|, see _three_quarter_offset).
_STREAMWISE_FLOOR = 0.05


# ----------------------------------------------------------------------------------------
# row-wise vector algebra on 3 x N columns (numpy or CasADi)
# ----------------------------------------------------------------------------------------
def _rows(a):
    return [a[k, :] for k in range(3)]


def _stack(rows):
    return ca.vertcat(*rows) if is_symbolic(*rows) else np.vstack(np.broadcast_arrays(*rows))


def _dot(a, b):
    (a0, a1, a2), (b0, b1, b2) = _rows(a), _rows(b)
    return a0 * b0 + a1 * b1 + a2 * b2


def _cross(a, b):
    (a0, a1, a2), (b0, b1, b2) = _rows(a), _rows(b)
    return _stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _sqrt(x):
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def _columns(value, name, count=None):
    """A 3 x N block: CasADi unchanged, numpy as float (3, N); ``name`` for errors."""
    if not is_symbolic(value):
        value = np.asarray(value, dtype=float)
        if value.ndim == 1:
            value = value.reshape(3, 1)
    if value.shape[0] != 3 or (count is not None and value.shape[1] not in (1, count)):
        raise ValueError(f"{name} must be 3 x N columns (N = {count}), got shape {tuple(value.shape)}")
    return value


def _broadcast(value, count):
    """A 3 x 1 or 3 x N block as 3 x N (CasADi does not broadcast non-scalars)."""
    if value.shape[1] == count:
        return value
    return ca.repmat(value, 1, count) if is_symbolic(value) else np.broadcast_to(value, (3, count))


def _row(value, count):
    """Per-strip scalars as a row: CasADi 1 x N, numpy (N,)."""
    if is_symbolic(value):
        return ca.reshape(value, 1, count) if value.numel() == count else value
    return np.broadcast_to(np.asarray(value, dtype=float).ravel(), (count,)) if np.size(value) in (1, count) \
        else np.asarray(value, dtype=float).ravel()


def _column(value, count):
    """Per-strip scalars out: CasADi N x 1, numpy (N,)."""
    return ca.reshape(value, count, 1) if is_symbolic(value) else np.asarray(value, dtype=float).ravel()


# ----------------------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Horseshoes:
    """Horseshoe vortices and control points of N strips (3 x N columns; CasADi or numpy).

    ``bound_start``/``bound_end``: A_i, B_i; ``control``: control points; ``chord_axis``,
    ``normal_axis``: t_i, n_i; ``chord``: c_i (row); ``formulation``: one of CONTROL_POINTS.
    """

    bound_start: object
    bound_end: object
    control: object
    chord_axis: object
    normal_axis: object
    chord: object
    formulation: str = "bound"
    core_fraction: float = CORE_FRACTION
    wake_core_fraction: float = 0.0
    surfaces: tuple | None = None  # surface label of every shoe (the wake core acts across surfaces)

    @property
    def count(self) -> int:
        return int(self.bound_start.shape[1])

    @property
    def bound_vector(self):
        """dl_i = B_i - A_i (3 x N)."""
        return self.bound_end - self.bound_start

    @property
    def bound_midpoint(self):
        return 0.5 * (self.bound_start + self.bound_end)


def _casadi_shoes(shoes: Horseshoes) -> Horseshoes:
    """The same horseshoes with numpy fields as CasADi DM (3 x N blocks, chord 1 x N), for
    expressions that mix numeric geometry with symbolic circulations or velocities."""
    def convert(value, rows):
        return value if is_symbolic(value) else ca.DM(np.asarray(value, dtype=float).reshape(rows, -1))

    return Horseshoes(*(convert(getattr(shoes, name), 3) for name in
                        ("bound_start", "bound_end", "control", "chord_axis", "normal_axis")),
                      convert(shoes.chord, 1), shoes.formulation, shoes.core_fraction, shoes.wake_core_fraction,
                      shoes.surfaces)


def _check_widths(width) -> None:
    """Every strip needs a bound segment of positive length."""
    bad = np.flatnonzero(~(np.asarray(width) > 0))
    if bad.size:
        raise ValueError(f"width: strip {int(bad[0])} has zero or negative length {float(np.asarray(width)[bad[0]])!r} "
                         "(a lifting-line horseshoe needs a bound segment of positive length)")


def _check_control_points(start, end, control) -> None:
    """No two control points coincide (numeric geometry; symbolic geometry: check it at one
    numeric configuration, the strip layout at zero joint angles)."""
    length = np.linalg.norm(end - start, axis=0)
    points = np.asarray(control, dtype=float).T
    distance = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    np.fill_diagonal(distance, np.inf)
    scale = np.minimum(length[:, None], length[None, :])
    i, j = np.unravel_index(np.argmin(distance / scale), distance.shape)
    if distance[i, j] <= 1e-9 * scale[i, j]:
        raise ValueError(f"control points of strips {min(i, j)} and {max(i, j)} coincide "
                         f"(distance {distance[i, j]:.3g} m): give each strip its own place")


def horseshoes(quarter_chord, chord_axis, normal_axis, chord, width, control_points: str = "bound",
               core_fraction: float = CORE_FRACTION, span_axis=None, direction=None,
               wake_core_fraction: float = 0.0, surfaces=None) -> Horseshoes:
    """Horseshoes of N strips: A, B = r -/+ (w/2) s; control points at the bound midpoint r
    (``"bound"``) or at 3/4 chord r - (c/2) t (``"three_quarter"``).

    ``quarter_chord``, ``chord_axis``, ``normal_axis``: 3 x N columns (numpy or CasADi; t and n
    unit and orthogonal, as strip.StripSet stores them); ``chord``, ``width``: N values.  The
    bound direction s is t x n, or the unit ``span_axis`` e (3 x N; a swept strip with a
    streamwise chord) oriented so that e.(t x n) > 0.  The 3/4-chord point lies downstream
    of r along ``direction`` (the trailing legs' u; default body -x), see
    :func:`_three_quarter_offset`.  ``wake_core_fraction`` f_w widens the trailing legs' core to
    sqrt(delta^2 + (f_w c_j)^2) where they act on the control points of another surface
    (``surfaces``: a label per strip; None: every point): a wake of finite thickness, so that a
    tail in the wing's wake plane sees a smooth downwash, not the spikes of discrete legs.
    Numeric geometry is checked for zero-length strips and coincident control points.
    """
    if not (wake_core_fraction >= 0 and math.isfinite(wake_core_fraction)):
        raise ValueError(f"wake_core_fraction must be finite and >= 0, got {wake_core_fraction!r}")
    if control_points not in CONTROL_POINTS:
        raise ValueError(f"control_points must be one of {CONTROL_POINTS}, got {control_points!r}")
    if not (core_fraction > 0 and math.isfinite(core_fraction)):
        raise ValueError(f"core_fraction must be finite and > 0, got {core_fraction!r}")
    r = _columns(quarter_chord, "quarter_chord")
    count = int(r.shape[1])
    t = _broadcast(_columns(chord_axis, "chord_axis", count), count)
    n = _broadcast(_columns(normal_axis, "normal_axis", count), count)
    c, w = _row(chord, count), _row(width, count)
    if not is_symbolic(w) and np.size(w) != count:
        raise ValueError(f"width must hold {count} values, got {np.size(w)}")
    if not is_symbolic(w):  # widths are numbers even for symbolic geometry (joint angles move the strips)
        _check_widths(w)
    if not is_symbolic(c) and np.any(~(np.asarray(c) > 0)):
        raise ValueError(f"chord: every strip needs a chord > 0, got {np.asarray(c)!r}")
    if is_symbolic(r, t, n, c, w, span_axis, direction):  # numeric rows as DM, so shapes match SX rows
        c, w = (v if is_symbolic(v) else ca.DM(np.asarray(v, dtype=float)).T for v in (c, w))
        r, t, n = (v if is_symbolic(v) else ca.DM(v) for v in (r, t, n))
    bound = _cross(t, n)
    if span_axis is not None:
        e = _broadcast(_columns(span_axis, "span_axis", count), count)
        orientation = _dot(e, bound)
        sign = ca.sign(orientation) if is_symbolic(orientation) else np.sign(orientation)
        bound = e * _stack([sign] * 3)
    half_span = bound * _stack([0.5 * w] * 3)
    start, end = r - half_span, r + half_span
    control = r if control_points == "bound" else r + _three_quarter_offset(t, n, bound, direction, c, count)
    if not is_symbolic(start, end, control):
        _check_control_points(start, end, control)
    if surfaces is not None and len(surfaces) != count:
        raise ValueError(f"surfaces must hold {count} labels, got {len(surfaces)}")
    return Horseshoes(start, end, control, t, n, c, control_points, float(core_fraction), float(wake_core_fraction),
                      None if surfaces is None else tuple(surfaces))


def _three_quarter_offset(t, n, bound, direction, chord, count):
    """Control point minus quarter-chord point for Weissinger's 3/4-chord condition.

    lambda u_p with u_p = u - (u.n) n (the downstream direction u in the strip's plane) and
    lambda = (c/2) (t.m) / sqrt((u.m)^2 + f^2), m = (t - (t.s) s) / |t - (t.s) s| the chordwise
    unit normal to the bound line s: the point lies on the 3/4-chord line, straight downstream
    of r (Weissinger's streamwise rule; a rotated strip's own-chord 3/4 point can fall outside
    its horseshoe) and so between its own trailing legs.  The floor f keeps lambda <= c / (2 f)
    when the stream runs along the bound line.
    """
    u = _broadcast(_columns(np.array([[-1.0], [0.0], [0.0]]) if direction is None else direction,
                            "direction", 1), count)
    if is_symbolic(t, n, bound, chord) and not is_symbolic(u):
        u = ca.DM(np.asarray(u, dtype=float))
    in_plane = u - n * _stack([_dot(u, n)] * 3)
    chordwise = t - bound * _stack([_dot(t, bound)] * 3)
    t_m = _sqrt(_dot(chordwise, chordwise))
    u_m = _dot(in_plane, chordwise) / t_m
    scale = 0.5 * chord * t_m / _sqrt(u_m * u_m + _STREAMWISE_FLOOR ** 2)
    return in_plane * _stack([scale] * 3)


def strip_set_columns(strip_set, joint_angles=None):
    """(r, t, n) of a strip.StripSet as 3 x N columns in the body frame at ``joint_angles``
    (all wings' joints, multibody order; zeros if None): r = R r_wing + hinge, t = R t_wing."""
    if joint_angles is None:
        joint_angles = ca.DM.zeros(6)
    rotation, hinge, _ = strip_set.placement(joint_angles, ca.DM.zeros(6))
    points = ca.mtimes(rotation, ca.DM(strip_set.quarter_chord_m.T)) + ca.repmat(hinge, 1, strip_set.count)
    out = (points, ca.mtimes(rotation, ca.DM(strip_set.chord_axis.T)), ca.mtimes(rotation, ca.DM(strip_set.normal_axis.T)))
    if is_symbolic(joint_angles) and not isinstance(joint_angles, ca.DM):
        return out
    return tuple(np.asarray(ca.DM(o), dtype=float) for o in out)


# ----------------------------------------------------------------------------------------
# influence coefficients and induced velocity
# ----------------------------------------------------------------------------------------
def _segment_velocity(r1, r2, length2, core2):
    """Regularised finite segment P1 -> P2 per unit circulation (rows of 3 x M)."""
    n1, n2 = _sqrt(_dot(r1, r1) + core2), _sqrt(_dot(r2, r2) + core2)
    scale = (n1 + n2) / (4.0 * math.pi * (n1 * n2 * (n1 * n2 + _dot(r1, r2)) + core2 * length2))
    return _cross(r1, r2) * _stack([scale] * 3)


def _leg_velocity(r, direction, core2):
    """Regularised semi-infinite line from P along the unit ``direction`` per unit circulation."""
    norm = _sqrt(_dot(r, r) + core2)
    scale = 1.0 / (4.0 * math.pi * (norm * (norm - _dot(direction, r)) + core2))
    return _cross(direction, r) * _stack([scale] * 3)


def trailing_direction(trailing: str, freestream=None):
    """Unit downstream direction u of the trailing legs (3 x 1): along the free stream (the air
    velocity relative to the body) or along the body -x axis."""
    if trailing == "body":
        return np.array([[-1.0], [0.0], [0.0]])
    if trailing != "freestream":
        raise ValueError(f"trailing must be one of {TRAILING}, got {trailing!r}")
    if freestream is None:
        raise ValueError("trailing='freestream' needs the free-stream air velocity (freestream=)")
    v = _columns(freestream, "freestream", 1)
    return v / _sqrt(_dot(v, v) + AIRSPEED_FLOOR ** 2)


def influence_matrices(shoes: Horseshoes, points, direction, exclude_self_bound: bool | None = None,
                       rows=None):
    """(W_x, W_y, W_z), N_p x N each: velocity at ``points`` (3 x N_p) per unit Gamma_j.

    ``direction``: the trailing legs' unit vector u (3 x 1).  ``exclude_self_bound`` drops the
    bound segment j from point j (points on their own bound lines); default: when the
    formulation is ``"bound"`` and ``points`` are the control points.  ``rows``: of the points,
    only these (indices, in order; N_p = len(rows)), each with its own self-exclusion and wake core.
    """
    points = _columns(points, "points")
    count = shoes.count
    if exclude_self_bound is None:
        exclude_self_bound = shoes.formulation == "bound" and points is shoes.control
    u = _columns(direction, "direction", 1)
    symbolic = is_symbolic(points, shoes.bound_start, shoes.bound_end, u)
    if symbolic:
        shoes = _casadi_shoes(shoes)
        points, u = (v if is_symbolic(v) else ca.DM(v) for v in (points, u))
    start, end = shoes.bound_start, shoes.bound_end
    length2 = _dot(end - start, end - start)
    core2 = shoes.core_fraction ** 2 * length2
    wake2 = shoes.wake_core_fraction ** 2 * shoes.chord ** 2
    labels = np.asarray(shoes.surfaces) if shoes.surfaces is not None and points is shoes.control else None
    out = ([], [], [])
    for i in (range(int(points.shape[1])) if rows is None else rows):
        x = _broadcast(points[:, i:i + 1], count)
        ra, rb = x - start, x - end
        bound = _segment_velocity(ra, rb, length2, core2)
        if exclude_self_bound:
            mask = np.ones(count)
            mask[i] = 0.0
            bound = bound * (ca.repmat(ca.DM(mask).T, 3, 1) if symbolic else mask)
        leg_core2 = core2
        if shoes.wake_core_fraction > 0:
            across = np.ones(count) if labels is None else (labels != labels[i]).astype(float)
            leg_core2 = core2 + wake2 * (ca.DM(across).T if symbolic else across)
        velocity = bound + _leg_velocity(rb, u, leg_core2) - _leg_velocity(ra, u, leg_core2)
        for k in range(3):
            out[k].append(velocity[k, :])
    return tuple(ca.vertcat(*row) if symbolic else np.vstack(row) for row in out)


def pair_inputs(shoes: Horseshoes, direction):
    """The per-horseshoe terms of :func:`influence_matrices` at the control points (formulation
    ``"three_quarter"``, a constant ``direction`` u), for a loop over the pairs (i, j) that evaluates
    the same operations in the same order (``fast_influence.c``): one column
    [X (3 N), t (3 N), n (3 N), A (3 N), B (3 N) (3 x N row-major: all x, all y, all z), |B - A|^2 (N), delta^2 (N),
    the legs' core (N x N, row i: at control point i), u (3)]."""
    if shoes.formulation != "three_quarter" or is_symbolic(direction):
        raise ValueError("pair_inputs takes the three_quarter formulation with a constant trailing direction")
    shoes = _casadi_shoes(shoes)
    count = shoes.count
    start, end = shoes.bound_start, shoes.bound_end
    length2 = _dot(end - start, end - start)
    core2 = shoes.core_fraction ** 2 * length2
    wake2 = shoes.wake_core_fraction ** 2 * shoes.chord ** 2
    labels = np.asarray(shoes.surfaces) if shoes.surfaces is not None else None
    legs = []
    for i in range(count):
        leg_core2 = core2
        if shoes.wake_core_fraction > 0:
            across = np.ones(count) if labels is None else (labels != labels[i]).astype(float)
            leg_core2 = core2 + wake2 * ca.DM(across).T
        legs.append(ca.vec(leg_core2))
    columns = [ca.vec(getattr(shoes, name).T) for name in ("control", "chord_axis", "normal_axis", "bound_start",
                                                           "bound_end")]
    return ca.vertcat(*columns, ca.vec(length2), ca.vec(core2), *legs, ca.DM(np.asarray(direction, float).ravel()))


def induced_velocity(matrices, gamma):
    """v = W Gamma at every point (3 x N_p) from (W_x, W_y, W_z) and the circulations."""
    if is_symbolic(gamma, *matrices):
        g = ca.reshape(gamma, -1, 1) if is_symbolic(gamma) else ca.DM(np.ravel(gamma))
        return ca.vertcat(*[ca.mtimes(w, g).T for w in matrices])
    return np.vstack([w @ np.ravel(gamma) for w in matrices])


def projected_influence(matrices, chord_axis, normal_axis):
    """(W_t, W_n), N_p x N: the influence (W_x, W_y, W_z) at N_p control points (all N, or the
    ``rows`` of :func:`influence_matrices`) projected on their chord and normal axes t_i, n_i
    (3 x N_p), W_t[i, j] = t_i . w_ij, so that the induced part of V_t, V_n is one product each
    (:func:`projected_flow`)."""
    w_x, _, _ = matrices
    count, shoes = int(w_x.shape[0]), int(w_x.shape[1])  # rows: the points (all, or some: influence_matrices)
    t, n = _broadcast(_columns(chord_axis, "chord_axis", count), count), \
        _broadcast(_columns(normal_axis, "normal_axis", count), count)
    if is_symbolic(t, n, *matrices):
        def weights(a, k):
            return ca.repmat(ca.reshape(a[k, :], count, 1), 1, shoes)
        return tuple(sum(weights(a, k) * matrices[k] for k in range(3)) for a in (t, n))
    return tuple(sum(np.asarray(a)[k][:, None] * matrices[k] for k in range(3)) for a in (t, n))


def projected_flow(shoes: Horseshoes, v_t, v_n, projected, gamma, rows=None):
    """(alpha, U, V_t, V_n) per strip (rows) from the geometric V_t, V_n (rows) and the
    projected influence (W_t, W_n) of :func:`projected_influence`: V_t + W_t Gamma,
    V_n + W_n Gamma (+ Gamma / (pi c) for ``"three_quarter"``): :func:`effective_flow` with
    the product taken after the projection (equal to round-off at the same axes).  ``rows``: the
    strips of the influence's rows (:func:`influence_matrices`), and of V_t, V_n, and out."""
    count = shoes.count if rows is None else len(rows)
    picked = list(range(shoes.count)) if rows is None else list(rows)
    if is_symbolic(v_t, v_n, gamma, *projected):
        shoes = _casadi_shoes(shoes)
        g = ca.reshape(gamma, -1, 1) if is_symbolic(gamma) else ca.DM(np.ravel(gamma))
        w_t, w_n = (ca.reshape(ca.mtimes(w, g), 1, count) for w in projected)
        own, chord = g[picked], shoes.chord[:, picked]
    else:
        g = np.ravel(gamma)
        w_t, w_n = (w @ g for w in projected)
        own, chord = g[picked], np.ravel(shoes.chord)[picked]
    v_t, v_n = _row(v_t, count) + w_t, _row(v_n, count) + w_n
    if shoes.formulation == "three_quarter":
        v_n = v_n + _row(own, count) / (math.pi * chord)
    speed = _sqrt(v_t * v_t + v_n * v_n + AIRSPEED_FLOOR ** 2)
    atan2 = ca.atan2 if is_symbolic(v_n, v_t) else np.arctan2
    return atan2(v_n, -v_t), speed, v_t, v_n


def effective_flow(shoes: Horseshoes, air_velocity, induced, gamma):
    """(alpha, U, V_t, V_n) per strip (rows) from V = V_geo + v_ind (+ Gamma/(pi c) n for
    ``"three_quarter"``, the 2-D self-downwash the section data already contain)."""
    count = shoes.count
    if is_symbolic(air_velocity, induced, gamma):
        shoes = _casadi_shoes(shoes)
        air_velocity, induced = (v if is_symbolic(v) else ca.DM(np.asarray(v, dtype=float)) for v in (air_velocity, induced))
        gamma = gamma if is_symbolic(gamma) else ca.DM(np.ravel(gamma))
    velocity = _broadcast(_columns(air_velocity, "air_velocity", count), count) + induced
    if shoes.formulation == "three_quarter":
        self_wash = _row(gamma, count) / (math.pi * shoes.chord)
        velocity = velocity + shoes.normal_axis * _stack([self_wash] * 3)
    v_t, v_n = _dot(velocity, shoes.chord_axis), _dot(velocity, shoes.normal_axis)
    speed = _sqrt(v_t * v_t + v_n * v_n + AIRSPEED_FLOOR ** 2)
    atan2 = ca.atan2 if is_symbolic(v_n, v_t) else np.arctan2
    return atan2(v_n, -v_t), speed, v_t, v_n


# ----------------------------------------------------------------------------------------
# circulation: residual for an implicit step, and a standalone solve
# ----------------------------------------------------------------------------------------
def circulation_residual(gamma, shoes: Horseshoes, air_velocity, lift_coefficient, direction, matrices=None):
    """R_i = Gamma_i - 1/2 U_i c_i c_l(alpha_i) at the control points (column / 1-D).

    ``air_velocity``: V_geo at the control points (3 x N, no induced part); ``lift_coefficient``:
    callable alpha (N column or 1-D) -> c_l of the same shape (GK at the strip's p, say);
    ``direction``: trailing-leg unit vector; ``matrices``: influence_matrices at the control
    points, if already built.
    """
    count = shoes.count
    matrices = matrices or influence_matrices(shoes, shoes.control, direction)
    if is_symbolic(gamma, air_velocity, *matrices):
        shoes = _casadi_shoes(shoes)
        gamma = gamma if is_symbolic(gamma) else ca.DM(np.ravel(gamma))
    alpha, speed, _, _ = effective_flow(shoes, air_velocity, induced_velocity(matrices, gamma), gamma)
    cl = _row(lift_coefficient(_column(alpha, count)), count)
    return _column(_row(gamma, count) - 0.5 * speed * shoes.chord * cl, count)


@dataclass(frozen=True)
class LiftingLineSolution:
    """Converged circulations and the effective flow at the control points (numpy)."""

    gamma: np.ndarray
    alpha: np.ndarray
    airspeed: np.ndarray
    induced: np.ndarray          # 3 x N, induced velocity at the control points
    residual_norm: float


def solve_circulation(shoes: Horseshoes, air_velocity, lift_coefficient, direction, gamma_initial=None,
                      tolerance: float = 1e-12, max_iter: int = 50) -> LiftingLineSolution:
    """Solve R(Gamma) = 0 by Newton's method with the exact (AD) Jacobian and a backtracking
    line search on |R| (numeric geometry); stops at max |R| <= tolerance (1 + max |Gamma|).

    Starts from strip theory, Gamma = 1/2 U c c_l(alpha_geo), unless ``gamma_initial`` is given.
    """
    if is_symbolic(shoes.bound_start, shoes.control, air_velocity, direction):
        raise ValueError("solve_circulation needs numeric geometry, air_velocity and direction; "
                         "use circulation_residual inside a symbolic step")
    count = shoes.count
    velocity = np.array(_broadcast(_columns(air_velocity, "air_velocity", count), count))
    matrices = influence_matrices(shoes, shoes.control, direction)
    gamma = ca.SX.sym("gamma", count)
    residual = circulation_residual(gamma, shoes, velocity, lift_coefficient, direction,
                                    tuple(ca.DM(w) for w in matrices))
    newton = ca.Function("lifting_line_newton", [gamma], [residual, ca.jacobian(residual, gamma)])
    if gamma_initial is None:
        alpha, speed, _, _ = effective_flow(shoes, velocity, np.zeros((3, count)), np.zeros(count))
        gamma_initial = 0.5 * speed * np.asarray(shoes.chord) * np.asarray(
            ca.DM(lift_coefficient(ca.DM(alpha)))).ravel()
    x = np.array(gamma_initial, dtype=float).ravel()
    value, jacobian = (np.asarray(v) for v in newton(x))
    value = value.ravel()
    for _ in range(max_iter):
        if np.max(np.abs(value)) <= tolerance * (1.0 + np.max(np.abs(x))):
            break
        step = np.linalg.solve(jacobian, -value)
        for fraction in 0.5 ** np.arange(20):  # backtracking: accept the first decrease of |R|
            trial_value, trial_jacobian = (np.asarray(v) for v in newton(x + fraction * step))
            if np.linalg.norm(trial_value) < np.linalg.norm(value):
                break
        x, value, jacobian = x + fraction * step, trial_value.ravel(), trial_jacobian
    residual_norm = float(np.max(np.abs(value)))
    if not np.isfinite(residual_norm) or residual_norm > tolerance * (1.0 + np.max(np.abs(x))):
        raise RuntimeError(f"lifting line: Newton did not converge (max |residual| {residual_norm:.3g} "
                           f"after {max_iter} iterations)")
    induced = induced_velocity(matrices, x)
    alpha, speed, _, _ = effective_flow(shoes, velocity, induced, x)
    return LiftingLineSolution(x, np.asarray(alpha), np.asarray(speed), induced, residual_norm)


def kutta_joukowski_forces(gamma, shoes: Horseshoes, velocity, density):
    """F_i = rho Gamma_i (V_i x dl_i) (3 x N): the force of each bound segment in the local
    velocity V_i (free stream for the lift, plus the induced velocity at the bound midpoints
    for the induced drag)."""
    count = shoes.count
    v = _broadcast(_columns(velocity, "velocity", count), count)
    return _cross(v, shoes.bound_vector) * _stack([density * _row(gamma, count)] * 3)
