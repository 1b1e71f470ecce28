"""The figure of a designed manoeuvre (``gkflight design``'s ``design.png``): the OCP's trajectory
and its 1 ms flight (and, for a spec with a tracker, its 1 ms closed-loop flight), with the spec's
events at their times.

Panels: the ground track (north, east; equal scales) with the aircraft's outline at a few
instants; altitude; heading and track (unwrapped from the start's 0); body alpha, pitch and
roll; each wing's joint angles (left solid, right dashed: an asymmetric design moves them
apart); elevator, rudder and throttle.
"""
from __future__ import annotations

import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aircraft import CONTROLS
from gkflight.dynamics.layouts import ANGLE_NAMES
from gkflight.ocp.design_quantities import BODY_X, BODY_Z

from .flight_plots import outline_body

__all__ = ["flight_angles_deg", "plot_design"]

#: event quantities drawn on the angle panels, by panel
_PANELS = {"heading": 2, "track": 2, "alpha": 3, "pitch": 3, "roll": 3, "altitude": 1}


def flight_angles_deg(trajectory) -> dict:
    """Node series (degrees; heading and track unwrapped): heading, pitch, roll (ZYX Euler),
    track atan2(v_east, v_north), body alpha atan2(w, u) of O's velocity."""
    tr = trajectory
    yaw, pitch, roll = (tr.euler_deg[:, i] for i in range(3))
    track = np.degrees(np.unwrap(np.arctan2(tr.v[:, quat.EAST], tr.v[:, quat.NORTH])))
    body = np.array([quat.rotate_inverse(q, v) for q, v in zip(tr.q, tr.v)], float).reshape(-1, 3)
    alpha = np.degrees(np.arctan2(body[:, BODY_Z], body[:, BODY_X]))
    return {"heading": np.degrees(np.unwrap(np.radians(yaw))), "track": track, "pitch": pitch, "roll": roll,
            "alpha": alpha}


def _events(axes, spec) -> None:
    """Each event's admitted band at its time (a bar) or over its window (a shaded band)."""
    for e in spec.events:
        panel = _PANELS.get(e.quantity)
        if panel is None:
            continue
        low, high = e.bounds()
        ax = axes[panel]
        bottom, top = ax.get_ylim()
        low, high = max(low, bottom), min(high, top)
        if e.window_s is not None:
            ax.fill_between(e.window_s, [low] * 2, [high] * 2, color="C3", alpha=0.15, lw=0)
        else:
            ax.plot([e.time_s] * 2, [low, high], color="C3", lw=4, alpha=0.5, solid_capstyle="butt")


def plot_design(trajectory, trajectory_1ms, aircraft, spec, count: int = 8, tracked=None):
    """The design figure (module docstring); ``trajectory_1ms`` may be None; ``tracked``: the 1 ms
    closed-loop flight of the spec's tracker, drawn beside them."""
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, 3, figsize=(15, 8))
    axes = grid.ravel()
    flights = [("OCP", trajectory, "-")] + ([("1 ms", trajectory_1ms, ":")] if trajectory_1ms is not None else [])
    flights += [("1 ms closed loop", tracked, "--")] if tracked is not None else []
    top = axes[0]
    for k in np.linspace(0, trajectory.steps, max(count, 2)).astype(int):
        for line in outline_body(aircraft, trajectory.s[k]):
            pts = trajectory.r[k] + quat.rotate(trajectory.q[k], line)
            top.plot(pts[:, quat.EAST], pts[:, quat.NORTH], "k-", lw=0.8)
        top.annotate(f"{trajectory.t[k]:.1f} s", (trajectory.r[k, quat.EAST], trajectory.r[k, quat.NORTH]),
                     fontsize=7, xytext=(4, 4), textcoords="offset points")
    for label, tr, style in flights:
        angles = flight_angles_deg(tr)
        top.plot(tr.r[:, quat.EAST], tr.r[:, quat.NORTH], style, color="0.5", label=label)
        axes[1].plot(tr.t, -tr.r[:, quat.DOWN], style, color="C0", label=label)
        for name, colour in (("heading", "C0"), ("track", "C1")):
            axes[2].plot(tr.t, angles[name], style, color=colour, label=f"{name} ({label})")
        for name, colour in (("alpha", "C0"), ("pitch", "C1"), ("roll", "C2")):
            axes[3].plot(tr.t, angles[name], style, color=colour, label=f"{name} ({label})")
    for i, name in enumerate(ANGLE_NAMES):
        joint, side = name.rsplit("_", 1)
        axes[4].plot(trajectory.t, np.degrees(trajectory.s[:, i]), "-" if side == "left" else "--",
                     color=f"C{('sweep', 'dihedral', 'incidence').index(joint)}", label=name)
    for name, colour in (("elevator", "C0"), ("rudder", "C1")):
        axes[5].plot(trajectory.t, np.degrees(trajectory.controls[:, CONTROLS.index(name)]), color=colour,
                     label=f"{name} (deg)")
    axes[5].plot(trajectory.t, 100 * trajectory.controls[:, CONTROLS.throttle], color="C2",
                 label="throttle (%)")
    top.set_aspect("equal", adjustable="datalim")
    for ax, (x, y) in zip(axes, [("east (m)", "north (m)"), ("t (s)", "altitude (m)"), ("t (s)", "deg"),
                                  ("t (s)", "deg"), ("t (s)", "joint angle (deg)"), ("t (s)", "")]):
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.grid(True)
        ax.legend(fontsize=7)
    if spec.path.altitude_min_m is not None:
        axes[1].axhline(spec.path.altitude_min_m, color="C3", lw=1)
    _events(axes, spec)
    fig.suptitle(f"{spec.name}: {spec.description}", fontsize=10)
    fig.tight_layout()
    return fig
