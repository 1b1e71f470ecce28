"""The trimmed finish's fixed point as independent rows (docs/ocp.md, "The trimmed finish").

The defect R(x, x + [h v, 0], c, c, c) of the step at the last node and its controls: the step
maps x to itself but for the advance h v of the position (the trim of ``ocp.trim``).  The
position rows vanish identically and are left out.  The quaternion rows q - q (x) f(h omega / 2)
are replaced by the vector part of conj(q) (x) R[q] = -|q|^2 h omega / 2 (for a unit q: zero iff
omega = 0, at any attitude), one component per rotation the model carries (pitch alone in
symmetric flight: q0 R[q2] - q2 R[q0]).  The momentum rows of the carried velocities and rates
and the rows of the carried aerodynamic states follow: the GK p (p = p0(alpha), independent of
the delays, so the delay scale is 1) and the unsteady lifting line's circulations (at rest,
Gamma = Gamma*).  In symmetric flight one of each mirror pair is carried (a duplicate's row would
repeat its image's).  The vertical tail's p rows are left out (SIDESLIP_SEPARATION), and a
surface side carries the rows of at most P_ROWS_PER_SIDE p and GAMMA_ROWS_PER_SIDE Gamma, at
evenly spaced strips (``aerodynamic_row_states``).  The fixed point does not depend on heading.
"""
from __future__ import annotations

import re

import casadi as ca
import numpy as np

from gkflight.dynamics import quaternion as quat

from .design_quantities import BODY_X, BODY_Y, BODY_Z
from .state_reduction import separation_mirrors

__all__ = ["GAMMA_ROWS_PER_SIDE", "P_ROWS_PER_SIDE", "SIDESLIP_SEPARATION", "aerodynamic_row_states",
           "fixed_point_rows"]

#: p of the strips whose angle of attack is the sideslip's.  At a trim (no sideslip) their p0 is
#: stationary (a symmetric section), so the row p = p0(alpha) has no gradient but in p itself,
#: which the step's own row already fixes; in symmetric flight p stays at the start trim's along
#: every trajectory and the row does not depend on the controls at all.  Either way the row is
#: dependent on the others (IPOPT's multipliers for it are undetermined and diverge) and is left
#: out: those strips' loads do not depend on their p there but for a small drag term, and p reaches
#: p0 along the step within its own time constant
SIDESLIP_SEPARATION = "p:vertical_tail"

#: p rows a side of a lifting surface keeps, at evenly spaced strips from root to tip.  Along the
#: dynamics the rows of one side are nearly dependent: its strips end at the same alpha and p0,
#: and their p differ only by their lags (chords), so the controls set few independent
#: combinations of them, and with every strip's row IPOPT's line search stalls (40 strips).  The
#: other strips' p relax with the same history, to rest within the design's fixed-point
#: tolerance (docs/ocp.md, "The trimmed finish at 40 strips")
P_ROWS_PER_SIDE = 6
#: the same for the unsteady lifting line's circulations Gamma (at rest, Gamma = Gamma*), whose
#: rows of one side are nearly dependent in the same way; with fewer the strips without rows stay
#: off rest beyond the fixed-point tolerance, the induced flow coupling them (docs/ocp.md)
GAMMA_ROWS_PER_SIDE = 6

#: the quaternion tangent component of each body rate
TANGENTS = {"omega_x": BODY_X, "omega_y": BODY_Y, "omega_z": BODY_Z}


def fixed_point_rows(aircraft, model, kept: tuple, delay_homotopy: bool = False) -> ca.Function:
    """SX Function (x, c) -> the independent rows of the step's fixed point (module docstring)
    over the carried states ``kept`` of ``aircraft.state_layout``; row names
    ``fixed_point_rows.name_out()``: ``q_tangent`` (symmetric) or ``q_tangent_x/y/z``, then the
    carried velocities, rates, p and circulations by state name."""
    layout, n = aircraft.state_layout, model.n_x
    names = [layout.names[i] for i in kept]
    x, c = ca.SX.sym("x", n), ca.SX.sym("c", model.n_c)
    shift = ca.SX.zeros(n)
    for r, v in (("r_north", "v_north"), ("r_east", "v_east"), ("r_down", "v_down")):
        if r in names:
            shift[names.index(r)] = aircraft.h * x[names.index(v)]
    residual = model.residual(x, x + shift, c, c, c, *([1.0] if delay_homotopy else []))
    full = lambda v: ca.vertcat(*[v[names.index(q)] if q in names else 0 for q in ("q0", "q1", "q2", "q3")])  # noqa: E731
    tangent = quat.multiply(quat.conjugate(full(x)), full(residual))[quat.Q_VECTOR]
    rates = [name for name in ("omega_x", "omega_y", "omega_z") if name in names]
    tangent_rows = [tangent[TANGENTS[name]] for name in rates]
    tangent_names = ["q_tangent"] if rates == ["omega_y"] else [f"q_tangent_{name[-1]}" for name in rates]
    aerodynamic = set(aerodynamic_row_states(layout, names))
    kept_rows = [name for name in names if name.startswith("v_")] + rates + [name for name in names if name in aerodynamic]
    rows = tangent_rows + [residual[names.index(name)] for name in kept_rows]
    return ca.Function("fixed_point_rows", [x, c], rows, ["x", "c"], tangent_names + kept_rows)


def aerodynamic_row_states(layout, names) -> tuple:
    """The carried p and Gamma states ``names`` whose fixed-point rows enter: the fin's p left out;
    of each surface side at most P_ROWS_PER_SIDE p and GAMMA_ROWS_PER_SIDE Gamma, at evenly spaced
    strips (both ends).  A surface that is its own mirror (the horizontal tail) carried whole has
    two sides: the strips of one are chosen and their mirror images with them."""
    mirrors = separation_mirrors(layout)
    groups = {}
    for name in names:
        match = re.match(r"(p|gamma):(\w+)\[", name)
        if match and not name.startswith(SIDESLIP_SEPARATION):
            groups.setdefault(match.groups(), []).append(name)
    chosen = set()
    for (kind, _), members in groups.items():
        image_of = {m: layout.names[mirrors[layout.index(m)]] for m in members if layout.index(m) in mirrors}
        duplicate_of = {image: m for m, image in image_of.items() if image in members}   # both carried
        side = [m for m in members if m not in duplicate_of.values()]
        per_side = P_ROWS_PER_SIDE if kind == "p" else GAMMA_ROWS_PER_SIDE
        picks = [side[i] for i in np.unique(np.round(np.linspace(0, len(side) - 1, min(len(side), per_side))).astype(int))]
        chosen.update(picks + [duplicate_of[m] for m in picks if m in duplicate_of])
    return tuple(name for name in names if name in chosen)
