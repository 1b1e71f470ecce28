"""The terminal condition of a manoeuvre spec as rows at the last node (docs/manoeuvres.md,
"Terminal condition"): ``passing`` (near the start's trim), ``trim`` (a trim of the step) or
``none``.  Rows are (name, builder(view), lower, upper), the transcription's extra constraints.

The trimmed finish's fixed point: :func:`gkflight.ocp.fixed_point.fixed_point_rows`.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.layouts import BASE_STATE_NAMES

from .cobra import TRIM_THROTTLE_MARGIN, node_row_reader
from .design_quantities import quantity_expression, rigid_parts
from .fixed_point import fixed_point_rows
from .state_reduction import FIXED_POINT_ROW

__all__ = ["passing_rows", "terminal_rows", "trim_rows"]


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
