"""Starts of a cobra or spec design from another design (docs/ocp.md, "Warm starts"): the primal
variables of a quasistatic design or a design of other strips or another aerodynamic state, and
the multipliers of a converged coarse design (the strip continuation).

The aerodynamic states of the start (the GK separation p, the unsteady lifting line's
circulations Gamma) follow from its rigid-body trajectory: their values at rest along it
(``aircraft.p0_of_interval``: p0 and the steady circulations, :func:`guess_from_quasistatic`), or
rolled out along it (:func:`refresh_separation`: their rows of the defect are explicit in the
next state's entries, so one mapaccum over the steps makes them exactly zero).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .state_reduction import FIXED_POINT_ROW, n_carried_rigid

__all__ = ["duals_from_design", "guess_from_design", "guess_from_quasistatic", "refresh_separation"]


def guess_from_quasistatic(problem, states, control_coefficients) -> np.ndarray:
    """Variables w of ``problem`` (a CobraProblem) from a quasistatic design: its (longitudinal)
    rigid-body states at every step (the leading columns of ``states``; a design with the unsteady
    lifting line has its circulations after them) with the aerodynamic states of the interval
    [t_{k-1}, t_k] at rest along its trajectory (p_k = p0, Gamma_k the steady circulations; those of
    x_0 the trim's), and its control coefficients (the two problems must share N, M and channels)."""
    aircraft, ms = problem.aircraft, problem.transcription
    layout = aircraft.state_layout
    states = np.asarray(states, float)
    n_rigid = n_carried_rigid(layout, problem.kept_states)
    if states.ndim != 2 or states.shape[0] != ms.K + 1 or states.shape[1] < n_rigid:
        raise ValueError(f"quasistatic states have shape {states.shape}; this cobra needs ({ms.K + 1}, {n_rigid}) "
                         "rigid-body states first")
    full = np.zeros((ms.K + 1, layout.size))
    rigid = [i for i in problem.kept_states if i < layout.p.start]
    full[:, rigid] = states[:, :n_rigid]
    if layout.n_gk:
        C = ms.node_controls(control_coefficients)
        full[:, layout.gk] = np.array(aircraft.p0_of_interval.map(ms.K + 1)(full.T, C[:-2].T, C[1:-1].T)).T
        full[0, layout.gk] = problem.x0[layout.gk]
        full[:, layout.p] = np.clip(full[:, layout.p], 0.0, 1.0)
    return ms.pack(full[:, list(problem.kept_states)], control_coefficients)


def guess_from_design(problem, states, control_coefficients, delay_scale=None) -> np.ndarray:
    """Variables w of ``problem`` from any cobra design of the same N, M and channels, of any strip
    count and aerodynamic state (quasistatic or GK, with or without circulations; e.g. a GK design
    at fewer strips as the start of a full-size solve): its rigid-body (longitudinal) states, the
    leading columns of ``states``, and its control parameters, with this problem's aerodynamic
    states rolled out along that trajectory at ``delay_scale`` (:func:`refresh_separation`)."""
    n_rigid = n_carried_rigid(problem.aircraft.state_layout, problem.kept_states)
    states = np.asarray(states, float)
    if states.ndim != 2 or states.shape[1] < n_rigid:
        raise ValueError(f"design states have shape {states.shape}; need (K + 1, >= {n_rigid}) with the "
                         f"{n_rigid} longitudinal rigid-body states first")
    w = guess_from_quasistatic(problem, states[:, :n_rigid], control_coefficients)
    return refresh_separation(problem, w, delay_scale)


def duals_from_design(problem, guess, source, solution, delay_scale=None) -> tuple:
    """(lam_x, lam_g) of ``problem`` (scaled, as ``solve`` takes them) from the converged
    ``solution`` of the cobra ``source`` of the same N, M and channels and any strip count (e.g.
    the coarse design of the strip continuation, with :func:`guess_from_design`): the multipliers
    of the rigid-body defect rows (the costates), of the pitch target and the final-state and
    control rows, and the bound multipliers of the rigid-body states and the controls carry over
    unscaled (lambda = scaled multiplier x row scale; the variables' nominal scales are the same);
    those of the aerodynamic states are 0 (also the trimmed finish's fixed-point rows of p and
    Gamma, matched by name).  ``problem``'s rows are scaled at ``guess`` first (as its first solve
    would)."""
    ms, src = problem.transcription, source.transcription
    layout, src_layout = problem.aircraft.state_layout, source.aircraft.state_layout
    n_rigid = n_carried_rigid(layout, problem.kept_states)
    if n_rigid != n_carried_rigid(src_layout, source.kept_states) or (ms.N, ms.M, ms.n_coefficients) != (src.N, src.M, src.n_coefficients):
        raise ValueError("duals_from_design needs two cobras of the same N, M, channels and rigid-body states")
    if not ms.constraints_scaled:
        ms.scale_constraints(np.asarray(guess, float) / ms.nominal, problem.model_parameter(delay_scale))
    K, n_x, n_xs = ms.K, ms.model.n_x, src.model.n_x
    # bound multipliers (of the scaled variables y; same nominal scales for the carried entries)
    lam_x = np.zeros(ms.n_w)
    states = lam_x[:(K + 1) * n_x].reshape(K + 1, n_x)
    states[:, :n_rigid] = solution.lam_x[:(K + 1) * n_xs].reshape(K + 1, n_xs)[:, :n_rigid]
    lam_x[(K + 1) * n_x:] = solution.lam_x[(K + 1) * n_xs:]
    # constraint multipliers, unscaled through the source's row scales, rescaled by ours
    src_parts, src_extra = src.multipliers_by_group(solution.lam_g)
    dynamics = np.zeros((K, n_x))
    dynamics[:, :n_rigid] = src_parts[0].reshape(K, n_xs)[:, :n_rigid]
    if list(src.extra_names) != list(ms.extra_names):   # other states: by name, the aerodynamic states' rows 0
        aerodynamic = {f"{FIXED_POINT_ROW}{name}" for name in src_layout.names[src_layout.gk]}
        by_name = {name: lam for name, lam in zip(src.extra_names, src_extra) if name not in aerodynamic}
        src_extra = np.array([by_name.get(name, 0.0) for name in ms.extra_names])
    try:
        lam_g = ms.multipliers_from_groups([dynamics.ravel()] + src_parts[1:], src_extra)
    except ValueError:
        raise ValueError("duals_from_design: the two cobras have different constraint rows") from None
    return lam_x, lam_g


def refresh_separation(problem, w, delay_scale=None) -> np.ndarray:
    """w with the aerodynamic states (GK p, circulations Gamma: the tail of the carried state)
    recomputed along its rigid-body trajectory at ``delay_scale``: their rows of the defect are
    x_{k+1}[tail] - update(x_k, rigid x_{k+1}, c), explicit in x_{k+1}[tail], so one mapaccum over
    the steps makes them exactly zero (a homotopy step then starts with only the momentum rows off,
    by the change of the loads)."""
    ms, K = problem.transcription, problem.transcription.K
    n_x = ms.model.n_x
    first = n_carried_rigid(problem.aircraft.state_layout, problem.kept_states)   # the tail of the kept state
    n_tail = n_x - first
    n_states = (K + 1) * n_x
    w = np.asarray(w, float).copy()
    if n_tail == 0:
        return w
    X = w[:n_states].reshape(K + 1, n_x)
    C = ms.node_controls(w[n_states:])
    residual = ms.model.residual_function()
    scale = problem.model_parameter(delay_scale) or []
    tail, rest = ca.SX.sym("tail", n_tail), ca.SX.sym("rest", first + n_x + 3 * ms.model.n_c + len(scale))
    x_k = ca.vertcat(rest[:first], tail)
    x_next = rest[first:first + n_x]
    cs = ca.vertsplit(rest[first + n_x:first + n_x + 3 * ms.model.n_c], ms.model.n_c)
    tail_next = x_next[first:] - residual(x_k, x_next, *cs, *[rest[-1]] * len(scale))[first:]
    update = ca.Function("aerodynamic_update", [tail, rest], [tail_next]).mapaccum("aerodynamic_rollout", K)
    inputs = np.hstack([X[:-1, :first], X[1:], C[:K], C[1:K + 1], C[2:K + 2],
                        np.tile(scale, (K, 1)) if scale else np.zeros((K, 0))])
    X[1:, first:] = np.array(update(X[0, first:], inputs.T)).T
    w[:n_states] = X.ravel()
    return w
