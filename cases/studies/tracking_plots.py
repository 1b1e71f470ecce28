"""Closed-loop flights: tracking metrics and figures (``gkflight simulate --track``,
``gkflight montecarlo --closed-loop``; docs/tracking.md).

The reference of a ``dynamics.controller.FeedbackController`` made by the tracker is the state
at each controller node t_j = j T (the first field of each table row, ``tracking_law.ROW_FIELDS``),
the hold's trim state after the manoeuvre.  Pitch is the vertical-plane pitch of the campaigns
(``campaigns.flight.PITCH_DEFINITION``), the flight path atan2(-v_down, horizontal speed).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["reference_nodes", "flight_path_deg", "pitch_deg", "wrapped_deg", "tracking_metrics",
           "plot_tracking_error", "plot_control_usage", "plot_open_closed_fans"]


def pitch_deg(q, track_rad: float = 0.0) -> np.ndarray:
    """Vertical-plane pitch (deg) in the plane of the horizontal direction ``track_rad`` (0: north,
    the campaigns' definition): the attitude turned by -track about the down axis first."""
    from gkflight.dynamics import quaternion as quat

    q = np.atleast_2d(q)
    if track_rad:
        q = np.asarray(quat.multiply(np.asarray(quat.from_euler(-track_rad, 0.0, 0.0), float).ravel(), q), float)
    return np.degrees(quat.vertical_plane_pitch(q))


def wrapped_deg(angle) -> np.ndarray:
    """An angle difference (deg) in [-180, 180)."""
    return (np.asarray(angle, float) + 180.0) % 360.0 - 180.0


def flight_path_deg(v) -> np.ndarray:
    from gkflight.dynamics import quaternion as quat

    v = np.atleast_2d(v)
    return np.degrees(np.arctan2(-v[:, quat.DOWN], np.hypot(v[:, quat.NORTH], v[:, quat.EAST])))


def reference_nodes(controller, n_steps: int) -> tuple:
    """(steps k_j, reference states (J, n_x)) at the controller nodes t_j <= n_steps h."""
    m, n_x = controller.period_steps, len(controller.state_names)
    j = np.arange(n_steps // m + 1)
    rows = controller.rows[np.minimum(j, controller.rows.shape[0] - 1), :n_x]
    return j * m, rows


def tracking_metrics(trajectory, controller, hold_start_s: float, wind=None) -> dict:
    """Pitch error to the reference at the controller nodes of the manoeuvre, the hold (from
    ``hold_start_s``: pitch to the hold trim's; flight path; and the attitude to the air, pitch
    minus the air-relative flight path, to the trim's: in a vertical gust w level flight needs a
    pitch change of about w / V, which the attitude to the air does not count) and the time each
    control spends at a limit (``controller.limits``).  ``wind``: (n_steps + 1, 3) NED wind at
    the nodes (None: still air)."""
    from gkflight.dynamics.layouts import StateLayout
    from gkflight.dynamics.quaternion import EAST, NORTH

    q, v = StateLayout.q, StateLayout.v
    steps, refs = reference_nodes(controller, trajectory.steps)
    error = wrapped_deg(pitch_deg(trajectory.states[steps][:, q]) - pitch_deg(refs[:, q]))
    manoeuvre = steps * controller.h < hold_start_s - 1e-12
    hold_v = controller.rows[-1, v]
    track = float(np.arctan2(hold_v[EAST], hold_v[NORTH]))     # the hold's pitch in its own vertical plane
    hold_pitch = float(pitch_deg(controller.rows[-1, q], track)[0])
    held = trajectory.t >= hold_start_s - 1e-12
    pitch = hold_pitch + wrapped_deg(pitch_deg(trajectory.q, track) - hold_pitch)
    path = flight_path_deg(trajectory.states[:, v])
    air = trajectory.states[:, v] - (0.0 if wind is None else np.asarray(wind, float)[:trajectory.t.size])
    attitude_to_air = pitch - flight_path_deg(air)
    lower, upper = (np.asarray(a) for a in controller.limits)
    flown = trajectory.controls[1:]                     # the nodes each step ends at
    at_limit = (flown <= lower) | (flown >= upper)
    return {
        "max_pitch_error_deg": float(np.abs(error[manoeuvre]).max()) if manoeuvre.any() else 0.0,
        "hold_pitch_deg": hold_pitch,
        "hold_max_pitch_deviation_deg": float(np.abs(pitch[held] - hold_pitch).max()) if held.any() else math.nan,
        "hold_max_abs_flight_path_deg": float(np.abs(path[held]).max()) if held.any() else math.nan,
        "hold_max_air_attitude_deviation_deg": (float(np.abs(attitude_to_air[held] - hold_pitch).max())
                                                if held.any() else math.nan),
        "saturated_s": (at_limit.sum(axis=0) * trajectory.h).tolist(),
        "error_steps": steps, "pitch_error_deg": error,
    }


def plot_tracking_error(series, hold_start_s: float, title: str = "tracking error"):
    """Pitch error to the reference against time; ``series`` {label: (t, error_deg)} or a list of
    (t, error_deg) for a fan."""
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(8, 4))
    items = series.items() if isinstance(series, dict) else ((None, s) for s in series)
    for label, (t, error) in items:
        ax.plot(t, error, lw=1.0 if label else 0.5, alpha=1.0 if label else 0.4, label=label,
                color=None if label else "tab:blue")
    ax.axvline(hold_start_s, color="k", ls="--", lw=1, label="hold")
    ax.set(xlabel="t (s)", ylabel="pitch - reference pitch (deg)", title=title)
    ax.legend(fontsize=8)
    figure.tight_layout()
    return figure


def plot_control_usage(t, controls, limits, saturated_s=None, title: str = "control usage"):
    """Each input channel (throttle, elevator, rudder, wing angles, wing rates) against its limits;
    ``controls`` (n, 15) or a list of them (a fan); ``saturated_s`` time at a limit per control."""
    import matplotlib.pyplot as plt

    from gkflight.dynamics.layouts import CONTROL_NAMES

    lower, upper = (np.asarray(a) for a in limits)
    fans = controls if isinstance(controls, list) else [controls]
    times = t if isinstance(t, list) else [t] * len(fans)
    figure, axes = plt.subplots(3, 5, figsize=(16, 8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes.ravel(), CONTROL_NAMES)):
        scale = 1.0 if name == "throttle" else 180 / math.pi
        for tt, c in zip(times, fans):
            ax.plot(tt, c[:, i] * scale, color="tab:blue", lw=0.6 if len(fans) > 1 else 1.0,
                    alpha=0.4 if len(fans) > 1 else 1.0)
        for bound in (lower[i], upper[i]):
            ax.axhline(bound * scale, color="tab:red", lw=1, ls="--")
        label = name if saturated_s is None else f"{name} (at limit {saturated_s[i]:.2f} s)"
        ax.set_title(label, fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    figure.suptitle(f"{title} (deg, deg/s; throttle 0..1; red: limits)")
    figure.tight_layout()
    return figure


def plot_open_closed_fans(open_results, closed_results, hold_start_s: float):
    """Trajectory fans of the same cases flown open and closed loop: altitude against north,
    pitch and speed against time (blue success, red failure)."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(2, 3, figsize=(15, 8), sharex="col", sharey="col")
    for row, (label, results) in enumerate((("open loop", open_results), ("closed loop", closed_results))):
        for r in results:
            colour = "tab:blue" if r["success"] else "tab:red"
            axes[row, 0].plot(r["north_m"], r["altitude_m"] - r["altitude_m"][0], color=colour, lw=0.5, alpha=0.4)
            axes[row, 1].plot(r["t"], r["pitch_deg"], color=colour, lw=0.5, alpha=0.4)
            axes[row, 2].plot(r["t"], r["speed_m_s"], color=colour, lw=0.5, alpha=0.4)
        ok = sum(bool(r["success"]) for r in results)
        axes[row, 0].set(ylabel="altitude change (m)", title=f"{label}: {ok}/{len(results)} succeed")
        axes[row, 1].set(ylabel="pitch (deg)")
        axes[row, 2].set(ylabel="speed (m/s)")
        for ax in axes[row, 1:]:
            ax.axvline(hold_start_s, color="k", ls="--", lw=1)
    axes[1, 0].set_xlabel("north (m)")
    axes[1, 1].set_xlabel("t (s)")
    axes[1, 2].set_xlabel("t (s)")
    figure.tight_layout()
    return figure
