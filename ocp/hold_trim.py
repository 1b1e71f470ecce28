"""The tracker's hold trim from a warm start (docs/tracking.md, "Performance").

The hold is the level trim at the reference's final speed and altitude
(``design_reference.final_trim``): the discrete step's fixed point.  ``trim`` finds it by IPOPT from
a fixed guess, each iteration differentiating the step's rootfinder, which is costly with many
aerodynamic states (the unsteady lifting line's circulations).  The same fixed point solves the
step's residual form at rest,

    R(y) = defect(x(y), x(y) + [h v, 0], c(y), c(y), c(y)) = 0,
    y = (pitch, elevator, throttle, aerodynamic states),  x(y) = (0, 0, -altitude, q(pitch), v, 0, .),

whose exact Jacobian dR/dy = (D_x + D_next) dx/dy + (D_prev + D_c + D_cnext) dc/dy comes from the
tracker's ``step_jacobians`` (SX, cheap to evaluate).  Gauss-Newton on it from the reference's final
pitch and controls (inside their bounds; the aerodynamic states at rest, then by Newton's steps)
gives ``trim`` a guess: ``trim`` then checks it by Newton's method on the step itself (IPOPT only if that
does not reach round-off), so the trim is the one ``trim`` accepts either way.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aircraft import CONTROLS, Aircraft
from gkflight.dynamics.cache import per_aircraft
from gkflight.ocp.design_reference import Reference, angles_of, final_trim
from gkflight.ocp.trim import DEFAULT_FREE, RESIDUAL_TOL, OperatingPoint, variable_bounds

__all__ = ["GUESS_TOL", "hold_guess", "hold_trim"]

GUESS_TOL = 1e-10        # max |R| (state units) of a residual-form solve handed to trim as its guess
MAX_ITERATIONS = 30
FREE_CONTROLS = tuple(name for name in DEFAULT_FREE if name in CONTROLS.names)    # elevator, throttle
N_FREE = len(DEFAULT_FREE)


@per_aircraft
def _rest_state(aircraft: Aircraft) -> ca.Function:
    """(y, speed, altitude) -> (x, dx_dy): the level state of y = (DEFAULT_FREE, aerodynamic states),
    as ``trim`` builds it (wings level, heading north, no rates)."""
    layout = aircraft.state_layout
    y = ca.SX.sym("y", N_FREE + layout.n_gk)
    speed, altitude = ca.SX.sym("speed"), ca.SX.sym("altitude")
    x = ca.SX.zeros(layout.size)
    x[layout.index("r_down")] = -altitude
    x[layout.q] = quat.from_euler(0, y[DEFAULT_FREE.index("pitch")], 0)
    x[layout.index("v_north")] = speed
    x[layout.gk] = y[N_FREE:]
    return ca.Function("hold_rest_state", [y, speed, altitude], [x, ca.jacobian(x, y)], ["y", "speed", "altitude"],
                       ["x", "dx_dy"])


def hold_guess(aircraft: Aircraft, reference: Reference, step_jacobians: ca.Function) -> dict | None:
    """Start values of ``final_trim``'s free variables f (DEFAULT_FREE) from Gauss-Newton on the
    residual form R = 0 (module docstring), from the reference's final pitch and controls with the
    aerodynamic states g at rest (``aircraft.p0_of_interval``, as ``trim`` puts them): g's own rows
    eliminated, R_g dg = -(R_f df + R), and each trial's g that Newton step, or at rest again when
    the step does not reduce max |R| (far from the root).  None when it does not reach GUESS_TOL
    (``trim`` then starts from its own guess)."""
    layout = aircraft.state_layout
    x_end, final = reference.states[-1], reference.controls[-2]          # node K
    speed, altitude = float(np.linalg.norm(x_end[layout.v])), -float(x_end[layout.index("r_down")])
    free_y = [DEFAULT_FREE.index(name) for name in FREE_CONTROLS]
    free_c = [CONTROLS.index(name) for name in FREE_CONTROLS]
    base = np.zeros(CONTROLS.size)
    for name, value in angles_of(final).items():
        base[CONTROLS.index(name)] = value
    _, pitch, _ = quat.to_euler(x_end[layout.q])
    free = np.zeros(N_FREE)
    free[DEFAULT_FREE.index("pitch")], free[free_y] = float(pitch), final[free_c]
    dc = np.zeros((CONTROLS.size, N_FREE + layout.n_gk))
    dc[free_c, free_y] = 1.0
    state, gk, rigid = _rest_state(aircraft), np.arange(layout.size)[layout.gk], np.arange(layout.size)[layout.base]
    low, high = np.array([variable_bounds(aircraft, name) for name in DEFAULT_FREE]).T

    def evaluate(free, g=None):
        """(R, point) at f = ``free`` and g (None: at rest)."""
        c = base.copy()
        c[free_c] = free[free_y]
        y = np.concatenate([free, np.zeros(layout.n_gk)])
        x = np.array(state(y=y, speed=speed, altitude=altitude)["x"]).ravel()
        if layout.n_gk:        # (a quasistatic aircraft's p0 is no state)
            x[layout.gk] = np.array(aircraft.p0_of_interval(x, c, c)).ravel() if g is None else g
        x_next = x.copy()
        x_next[layout.r] += aircraft.h * x[layout.v]
        return np.array(aircraft.defect(x, x_next, c, c, c)).ravel(), (x, x_next, c)

    r, point = evaluate(free)
    for _ in range(MAX_ITERATIONS):       # to round-off: trim's check then takes no Newton step
        if not np.all(np.isfinite(r)) or np.abs(r).max() <= 0.1 * RESIDUAL_TOL:
            break
        x, x_next, c = point
        dx = np.array(state(y=np.concatenate([free, x[layout.gk]]), speed=speed, altitude=altitude)["dx_dy"])
        D_x, D_next, D_prev, D_c, D_cnext = (np.array(v) for v in step_jacobians(x, x_next, c, c, c))
        jac = (D_x + D_next) @ dx + (D_prev + D_c + D_cnext) @ dc
        J_f, J_g = jac[:, :N_FREE], jac[:, N_FREE:]
        rest = np.linalg.solve(J_g[gk], np.column_stack([J_f[gk], r[gk]]))   # g's rows eliminated
        reduced, offset = J_f - J_g @ rest[:, :N_FREE], r - J_g @ rest[:, N_FREE]
        step = np.linalg.lstsq(reduced[rigid], -offset[rigid], rcond=None)[0]
        newton_g = x[layout.gk] - rest[:, :N_FREE] @ step - rest[:, N_FREE]
        for scale in 0.5 ** np.arange(8):            # backtracking inside the bounds: max |R| must fall
            trial_free = np.clip(free + scale * step, low, high)
            # g by Newton's step (cheap, quadratic near the root), else at rest (the rest solve: robust)
            for g in (x[layout.gk] + scale * (newton_g - x[layout.gk]), None):
                trial, trial_point = evaluate(trial_free, g)
                if np.abs(trial).max() < np.abs(r).max():
                    break
            else:
                continue
            break
        else:
            break
        free, r, point = trial_free, trial, trial_point
    if not np.abs(r).max() <= GUESS_TOL:
        return None
    return {name: float(free[i]) for i, name in enumerate(DEFAULT_FREE)}


def hold_trim(aircraft: Aircraft, reference: Reference, step_jacobians: ca.Function) -> OperatingPoint:
    """``final_trim`` started from :func:`hold_guess`: the same trim, fewer costly iterations."""
    return final_trim(aircraft, reference, guess=hold_guess(aircraft, reference, step_jacobians))
