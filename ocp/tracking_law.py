"""The tracking feedback law as CasADi Functions and its per-period tables (docs/tracking.md).

At controller node t_j (period T = m h) with measured state x:

    z_j      = [E' to_chart(x, x_ref_j), memory - memory_ref_j]       (ocp.tracking coordinates)
    u_{j+1}  = sat(u_ref_{j+1} - K_j z_j)

``memory`` holds the APPLIED channels at t_j, t_{j-1} and the wing angles at t_{j-2}, so the
deviations the gain sees are those of what was flown (anti-windup: a saturated command is
remembered as saturated; LQR has no integrator to wind up).  ``sat``: every channel to its
limit (throttle [0, 1], flap limits, joint angle limits of the case file), then the deviation
step du_{j+1} - du_j of every channel to T x [rate_low, rate_high], the rate-deviation range that
keeps the reference rate plus the deviation inside the rate limits at every node of the period:
the joint rate limits for the wing angles, the optional throttle and flap rate limits
(``AircraftConfig.rate_limit``; infinite when absent: no change) for the others, whose
reference rate on a step is (c_{k+1} - c_k) / h.  The rate clip comes last, so the flown rates
always hold; :func:`node_control` clips the values.
:func:`node_control` gives the control at each step node of the period (first-order hold of
the deviation, clipped again to every limit: inside the limits at every step).

Both are plain Functions of numbers (no Python callback) so they can run inside a compiled
rollout; :func:`law_tables` gives their per-period inputs, the reference then the hold.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from gkflight.dynamics.aircraft import CONTROLS, Aircraft
from gkflight.dynamics.controller import FeedbackController, Sensing
from gkflight.dynamics.schedule import check_surface_rates
from gkflight.ocp.stability import ANGLE_CHANNELS, INPUT_NAMES, to_chart
from gkflight.ocp.stability import channel_maps
from gkflight.ocp.tracking import TrackingGains, chart_selection, control_limits, memory_names

__all__ = ["feedback_law", "node_control", "law_tables", "ROW_FIELDS", "controller_law", "tracking_controller"]

#: the per-period inputs of :func:`feedback_law`, in the order of a controller row
ROW_FIELDS = ("x_ref", "memory_ref", "u_ref_next", "gain", "rate_low", "rate_high")


def feedback_law(aircraft: Aircraft, m: int) -> ca.Function:
    """Function (x, x_ref, memory, memory_ref, u_ref_next, gain, rate_low, rate_high) ->
    (u_next, du_next, du_cur, memory_next): the saturated law above for a period of m steps
    (SX).  ``gain`` (9 x n_z); ``rate_low``/``rate_high`` (9) per input channel;
    ``du_next``/``du_cur`` the deviations at t_{j+1}/t_j that :func:`node_control` interpolates."""
    layout = aircraft.state_layout
    E = ca.DM(chart_selection(aircraft))
    S, _, G = channel_maps()
    lower, upper = (ca.DM(S.T @ v) for v in control_limits(aircraft))
    G = ca.DM(G)
    n_in, n_ang = len(INPUT_NAMES), len(ANGLE_CHANNELS)
    n_z = E.shape[1] + len(memory_names())
    x, x_ref = ca.SX.sym("x", layout.size), ca.SX.sym("x_ref", layout.size)
    memory, memory_ref = ca.SX.sym("memory", 2 * n_in + n_ang), ca.SX.sym("memory_ref", 2 * n_in + n_ang)
    u_ref_next, gain = ca.SX.sym("u_ref_next", n_in), ca.SX.sym("gain", n_in, n_z)
    rate_low, rate_high = ca.SX.sym("rate_low", n_in), ca.SX.sym("rate_high", n_in)
    angles = [INPUT_NAMES.index(name) for name in ANGLE_CHANNELS]
    others = [j for j in range(n_in) if j not in angles]   # throttle, elevator, rudder
    period = m * aircraft.h
    deviation = memory - memory_ref
    z = ca.vertcat(E.T @ to_chart(x, x_ref, layout.n_gk), deviation)
    du_cur = deviation[:n_in]
    total = ca.fmin(ca.fmax(u_ref_next - gain @ z, lower), upper)
    du = total - u_ref_next
    step = ca.fmin(ca.fmax(G @ (du - du_cur) / period, rate_low[angles]), rate_high[angles]) * period
    du = du + G.T @ (G @ du_cur + step - G @ du)
    # indexing, not a selection matrix: 0 x inf of an unlimited channel would be NaN
    F = ca.DM(np.eye(n_in)[others])
    limited = ca.fmin(ca.fmax(du[others], du_cur[others] + period * rate_low[others]),
                      du_cur[others] + period * rate_high[others])
    du = du + F.T @ (limited - du[others])
    u_next = u_ref_next + du
    memory_next = ca.vertcat(u_next, memory[:n_in], G @ memory[n_in:2 * n_in])
    return ca.Function("tracking_law", [x, x_ref, memory, memory_ref, u_ref_next, gain, rate_low, rate_high],
                       [u_next, du, du_cur, memory_next],
                       ["x", "x_ref", "memory", "memory_ref", "u_ref_next", "gain", "rate_low", "rate_high"],
                       ["u_next", "du_next", "du_cur", "memory_next"])


def node_control(aircraft: Aircraft, m: int) -> ca.Function:
    """Function (c_ref, du_next, du_cur, theta) -> c: the control at the step node t_j + theta T
    of period j, c_ref + S ((1 - theta) du_cur + theta du_next) + R (ds_next - ds_cur) / T,
    clipped to every limit (:func:`ocp.tracking.control_limits`)."""
    S, R, G = (ca.DM(a) for a in channel_maps())
    lower, upper = (ca.DM(v) for v in control_limits(aircraft))
    n_in = len(INPUT_NAMES)
    c_ref, theta = ca.SX.sym("c_ref", CONTROLS.size), ca.SX.sym("theta")
    du_next, du_cur = ca.SX.sym("du_next", n_in), ca.SX.sym("du_cur", n_in)
    c = c_ref + S @ ((1 - theta) * du_cur + theta * du_next) + R @ (G @ (du_next - du_cur)) / (m * aircraft.h)
    return ca.Function("tracking_node_control", [c_ref, du_next, du_cur, theta], [ca.fmin(ca.fmax(c, lower), upper)],
                       ["c_ref", "du_next", "du_cur", "theta"], ["c"])


def _channels(controls) -> np.ndarray:
    S, _, _ = channel_maps()
    return np.asarray(controls, float) @ S


def _rate_limits(aircraft: Aircraft) -> np.ndarray:
    """(9,) rate limits of the input channels: the joint rate limits of the wing angles, the
    case file's optional throttle and flap rate limits (inf when absent) of the others."""
    _, upper = control_limits(aircraft)
    return np.array([upper[CONTROLS.index(f"{name}_rate")] if name in ANGLE_CHANNELS
                     else aircraft.config.rate_limit(name) for name in INPUT_NAMES])


def _reference_rates(table, first_nodes, m: int, h: float) -> np.ndarray:
    """(J, m, 9) reference rates of the input channels on the m steps of each period from node
    ``first_nodes`` (row node + 1 of ``table``): the wing angles' rate entries at the nodes
    jm+1..jm+m, the throttle's and flaps' (c_{k+1} - c_k) / h on the steps jm+o-1 -> jm+o."""
    first = np.asarray(first_nodes)[:, None]
    value_rows, rate_rows = first + np.arange(1, m + 2)[None, :], first + np.arange(2, m + 2)[None, :]
    rates = np.empty((first.shape[0], m, len(INPUT_NAMES)))
    for j, name in enumerate(INPUT_NAMES):
        if name in ANGLE_CHANNELS:
            rates[:, :, j] = table[rate_rows, CONTROLS.index(f"{name}_rate")]                # nodes jm+1..jm+m
        else:
            rates[:, :, j] = np.diff(table[value_rows, CONTROLS.index(name)], axis=1) / h   # nodes jm..jm+m
    return rates


def law_tables(gains: TrackingGains, n_periods: int, aircraft: Aircraft) -> dict:
    """Per-period inputs of :func:`feedback_law` for ``n_periods`` periods (the reference's, then
    the hold at the final trim): ``gain`` (J, 9, n_z), ``x_ref`` (J, n_x), ``memory_ref`` (J, 24),
    ``u_ref_next`` (J, 9), ``rate_low``/``rate_high`` (J, 9), and the reference node controls
    ``node_controls`` (J m + 3, 15) at t_{-1}..t_{J m + 1} (the hold's trim controls after the
    reference) for :func:`node_control`."""
    gains.check_aircraft(aircraft)
    m, J, N = gains.period_steps, int(n_periods), gains.n_periods
    K = N * m
    _, _, G = channel_maps()
    hold = np.arange(J) >= N
    rows = max(J * m + 3, K + 3)
    table = np.vstack([gains.reference_controls[:K + 2], np.tile(gains.hold_control, (rows - K - 2, 1))])
    j = np.minimum(np.arange(J), N - 1)

    def channels_at(node):                       # reference channels at node (>= -1), rows of table
        return _channels(table[np.maximum(node, -1) + 1])
    hold_channels = _channels(gains.hold_control)
    memory_ref = np.hstack([channels_at(j * m), channels_at(j * m - m), channels_at(j * m - 2 * m) @ G.T])
    memory_ref[hold] = np.concatenate([hold_channels, hold_channels, G @ hold_channels])
    u_ref_next = channels_at((j + 1) * m)
    u_ref_next[hold] = hold_channels
    rmax = _rate_limits(aircraft)
    period_rates = _reference_rates(table, j * m, m, gains.h)
    rate_low, rate_high = (-rmax - period_rates).max(axis=1), (rmax - period_rates).min(axis=1)
    rate_low[hold], rate_high[hold] = -rmax, rmax
    x_ref = gains.reference_states[j * m].copy()
    x_ref[hold] = gains.hold_state
    gain = gains.gains[j].copy()
    gain[hold] = gains.hold_gain
    return {"gain": gain, "x_ref": x_ref, "memory_ref": memory_ref, "u_ref_next": u_ref_next,
            "rate_low": rate_low, "rate_high": rate_high, "node_controls": table[:J * m + 3]}


def controller_law(aircraft: Aircraft, m: int, n_z: int) -> ca.Function:
    """Function (y, row, c_ref (15 x m), memory) -> (c (15 x m), memory_next): :func:`feedback_law`
    at t_j with its inputs from one row (``ROW_FIELDS``, the gain column-major), then
    :func:`node_control` at the m step nodes t_j + h .. t_j + m h: the law of a
    ``dynamics.controller.FeedbackController``."""
    law, node = feedback_law(aircraft, m), node_control(aircraft, m)
    n_x, n_in = aircraft.state_layout.size, len(INPUT_NAMES)
    sizes = [law.numel_in(name) for name in ROW_FIELDS]
    y, row = ca.SX.sym("y", n_x), ca.SX.sym("row", sum(sizes))
    c_ref, memory = ca.SX.sym("c_ref", CONTROLS.size, m), ca.SX.sym("memory", law.numel_in("memory"))
    parts = dict(zip(ROW_FIELDS, ca.vertsplit(row, np.cumsum([0] + sizes).tolist())))
    parts["gain"] = ca.reshape(parts["gain"], n_in, n_z)
    out = law(x=y, memory=memory, **parts)
    c = ca.horzcat(*[node(c_ref[:, o - 1], out["du_next"], out["du_cur"], o / m) for o in range(1, m + 1)])
    return ca.Function("tracking_controller", [y, row, c_ref, memory], [c, out["memory_next"]],
                       ["y", "row", "c_ref", "memory"], ["c", "memory_next"])


def tracking_controller(gains: TrackingGains, aircraft: Aircraft, sensing: Sensing | None = None) -> FeedbackController:
    """The tracker of ``gains`` as a FeedbackController: one row per period of the reference, then
    the hold row (held for every later period), the reference node controls then the hold's
    trim controls; ``sensing`` what it measures (default: the exact state).  ValueError naming the
    control and the step when the reference itself moves a surface or the throttle faster than
    the aircraft's rate limit (the law's rate range would be empty there); the step from the
    reference's last node to the hold's trim is the law's to spread, not checked."""
    K = gains.n_periods * gains.period_steps
    check_surface_rates(aircraft, gains.reference_controls[:K + 2], gains.h * (np.arange(K + 2) - 1),
                        f"{gains.source} (the tracked reference)")
    tables = law_tables(gains, gains.n_periods + 1, aircraft)
    rows = np.hstack([tables[name].reshape(tables[name].shape[0], -1, order="C") if name != "gain"
                      else tables[name].transpose(0, 2, 1).reshape(tables[name].shape[0], -1)
                      for name in ROW_FIELDS])
    n_z = gains.gains.shape[2]
    return FeedbackController(law=controller_law(aircraft, gains.period_steps, n_z), rows=rows,
                              reference=tables["node_controls"], memory=tables["memory_ref"][0].copy(),
                              period_steps=gains.period_steps, h=gains.h, state_names=tuple(gains.state_names),
                              limits=tuple(control_limits(aircraft)), sensing=sensing or Sensing(),
                              source=gains.source, measured=aircraft.state_layout.size)
