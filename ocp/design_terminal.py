"""The terminal condition of a manoeuvre spec as rows at the last node (docs/manoeuvres.md,
"Terminal condition"): ``passing`` (near the start's trim), ``trim`` (a trim of the step) or
``none``.  Rows are (name, builder(view), lower, upper), the transcription's extra constraints.

The trimmed finish's fixed point (:func:`fixed_point_rows`): the defect R(x, x + [h v, 0], c, c, c)
of the step at the last node and its controls, reduced to independent rows.  The position rows
vanish identically.  The quaternion rows q - q (x) f(h omega / 2) are replaced by the vector part
of conj(q) (x) R[q] = -|q|^2 h omega / 2 (for a unit q: zero iff omega = 0, at any attitude), one
component per rotation the model carries (pitch alone in symmetric flight: q0 R[q2] - q2 R[q0]).
The momentum rows of the carried velocities and rates and the rows of the carried aerodynamic
states follow: the GK p (p = p0(alpha), independent of the delays, so the delay scale is 1) and the
unsteady lifting line's circulations (at rest, Gamma = Gamma*); in symmetric flight one of each
mirror pair is carried, a duplicate's row would repeat its image's.  With the lateral states
carried the vertical tail's p rows are left out (SIDESLIP_SEPARATION: degenerate at a trim).  The fixed point does not depend on heading.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.layouts import BASE_STATE_NAMES

from .cobra import TRIM_THROTTLE_MARGIN, node_row_reader
from .design_quantities import BODY_X, BODY_Y, BODY_Z, quantity_expression, rigid_parts
from .state_reduction import FIXED_POINT_ROW

__all__ = ["SIDESLIP_SEPARATION", "fixed_point_rows", "passing_rows", "terminal_rows", "trim_rows"]

#: p of the strips whose angle of attack is the sideslip's: at a trim (no sideslip) their p0 is
#: stationary (a symmetric section), so the row p = p0(alpha) has no gradient but in p itself,
#: which the step's own row already fixes: with every state carried it is degenerate (IPOPT's
#: multipliers diverge) and is left out; those strips' loads do not depend on their p there but
#: for a small drag term, and p reaches p0 along the step within its own time constant
SIDESLIP_SEPARATION = "p:vertical_tail"

#: the quaternion tangent component of each body rate
TANGENTS = {"omega_x": BODY_X, "omega_y": BODY_Y, "omega_z": BODY_Z}


def fixed_point_rows(aircraft, model, kept: tuple, delay_homotopy: bool = False) -> ca.Function:
    """SX Function (x, c) -> the independent rows of the step's fixed point (module docstring);
    row names ``fixed_point_rows.name_out()``."""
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
    lateral = "omega_x" in names
    kept_rows = ([name for name in names if name.startswith("v_")] + rates
                 + [name for name in names if name.startswith(("p:", "gamma:"))
                    and not (lateral and name.startswith(SIDESLIP_SEPARATION))])
    rows = tangent_rows + [residual[names.index(name)] for name in kept_rows]
    return ca.Function("fixed_point_rows", [x, c], rows, ["x", "c"], tangent_names + kept_rows)


def _start_pitch(x0, symmetric: bool) -> float:
    """The start trim's pitch (rad): 2 atan2(q2, q0) in symmetric flight (as ``pitch_of``), else ZYX Euler."""
    q0, q1, q2, q3 = (float(x0[BASE_STATE_NAMES.index(name)]) for name in ("q0", "q1", "q2", "q3"))
    if symmetric:
        return 2 * math.atan2(q2, q0)
    _, pitch, _ = quat.to_euler(np.array([q0, q1, q2, q3]))
    return float(pitch)


def passing_rows(spec, x0, embed, K: int) -> list:
    """The passing finish at step K: pitch, pitch rate, flight path and speed within the
    terminal's tolerances of the start trim's (in symmetric flight the cobra's very rows)."""
    t, symmetric = spec.terminal, not spec.asymmetric
    start_pitch = _start_pitch(x0, symmetric)
    start_path = math.radians(spec.start.flight_path_deg)

    def final(view):
        return rigid_parts(embed(view.state(K)))

    def final_path(view):
        _, _, v, _ = final(view)
        if symmetric:
            return ca.atan2(-v[quat.DOWN], v[quat.NORTH]) - start_path
        return quantity_expression("flight_path", embed(view.state(K))) - start_path

    def final_speed(view):
        _, _, v, _ = final(view)
        if symmetric:
            return ca.sqrt(v[quat.NORTH] ** 2 + v[quat.DOWN] ** 2) - spec.start.speed_m_s
        return ca.norm_2(v) - spec.start.speed_m_s

    pitch_tol, path_tol = math.radians(t.pitch_tol_deg), math.radians(t.flight_path_tol_deg)
    return [("final_pitch", lambda v: quantity_expression("pitch", embed(v.state(K)), symmetric) - start_pitch,
             -pitch_tol, pitch_tol),
            ("final_pitch_rate", lambda v: quantity_expression("omega_y", embed(v.state(K))),
             -t.pitch_rate_tol_rad_s, t.pitch_rate_tol_rad_s),
            ("final_flight_path", final_path, -path_tol, path_tol),
            ("final_speed", final_speed, -t.speed_tol_m_s, t.speed_tol_m_s)]


def trim_rows(spec, rows: ca.Function, embed, channels, trim_control, K: int) -> list:
    """The trimmed finish at step K: the fixed point at the last node's controls, the wing angles
    at the start trim's (``controls_at_trim``) and their rates 0 (``wing_rates_zero``), the
    flight path, the speed in the band, the throttle (a channel) inside its limits by
    ``TRIM_THROTTLE_MARGIN`` (as the cobra's trimmed finish)."""
    t, symmetric = spec.terminal, not spec.asymmetric
    gamma = math.radians(t.flight_path_deg)
    low, high = t.speed_m_s
    row = node_row_reader(rows, K)

    def velocity(view):
        _, _, v, _ = rigid_parts(embed(view.state(K)))
        return v
    out = [(f"{FIXED_POINT_ROW}{name}", lambda v, name=name: row(v, name), 0, 0) for name in rows.name_out()]
    for ch in channels:
        if ch.hermite:
            target, *_ = ch.targets
            angle = float(trim_control[target])
            if t.controls_at_trim:
                out.append((f"trim_final_angle.{ch.name}", lambda v, ch=ch: v.channel_values[ch.name][v.n_intervals],
                            angle, angle))
            if t.wing_rates_zero:
                out.append((f"trim_final_rate.{ch.name}", lambda v, ch=ch: v.channel_rates[ch.name][v.n_intervals],
                            0, 0))

    def path(view):
        v = velocity(view)
        horizontal = v[quat.NORTH] if symmetric else ca.sqrt(v[quat.NORTH] ** 2 + v[quat.EAST] ** 2)
        return horizontal * math.sin(gamma) + v[quat.DOWN] * math.cos(gamma)

    def speed(view):
        v = velocity(view)
        if symmetric:
            return ca.sqrt(v[quat.NORTH] ** 2 + v[quat.DOWN] ** 2)
        return ca.norm_2(v)
    out += [("trim_flight_path", path, 0, 0), ("trim_speed", speed, low, high)]
    if any(ch.name == "throttle" for ch in channels):
        out.append(("trim_throttle", lambda v: v.channel_values["throttle"][v.n_intervals], TRIM_THROTTLE_MARGIN,
                    1.0 - TRIM_THROTTLE_MARGIN))
    return out


def terminal_rows(spec, aircraft, model, kept, embed, channels, trim_control, x0, K: int,
                  delay_homotopy: bool) -> list:
    """The extra rows of ``spec.terminal`` (none for ``kind = "none"``)."""
    if spec.terminal.kind == "passing":
        return passing_rows(spec, x0, embed, K)
    if spec.terminal.kind == "trim":
        rows = fixed_point_rows(aircraft, model, kept, delay_homotopy)
        return trim_rows(spec, rows, embed, channels, trim_control, K)
    return []
