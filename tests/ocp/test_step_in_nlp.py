"""The aircraft's discrete step Function inside an NLP (solved through ``ocp.nlp``): a tiny direct multiple-shooting
problem (elevator only, quasistatic aerodynamics) that IPOPT solves with exact Hessians, and
whose trajectory, re-simulated step by step with ``aircraft.step``, is the same trajectory."""
import math

import casadi as ca
import numpy as np
import pytest

from gkflight.dynamics.aircraft import CONTROLS
from gkflight.ocp.nlp import ipopt_options, solve_nlp
from gkflight.ocp.state_reduction import LATERAL_STATES

H_STEP, N_STEPS, PITCH_TARGET_DEG = 0.02, 20, 10.0


@pytest.fixture(scope="module")
def shooting_solution(level_flight):
    ac, x_start, trim = level_flight("quasistatic", H_STEP)
    layout = ac.state_layout
    nx = layout.size
    X = ca.MX.sym("X", nx, N_STEPS + 1)
    elevator = ca.MX.sym("elevator", 1, N_STEPS + 2)          # nodes -1..N
    e_col = np.zeros((CONTROLS.size, 1)); e_col[CONTROLS.elevator] = 1
    C = ca.repmat(ca.DM(trim - trim[CONTROLS.elevator] * e_col.ravel()), 1, N_STEPS + 2) + ca.mtimes(ca.DM(e_col), elevator)
    X_next, _ = ac.step.map(N_STEPS)(X[:, :N_STEPS], C[:, :N_STEPS], C[:, 1:N_STEPS + 1], C[:, 2:])
    pitch_end = 2 * ca.atan2(X[layout.index("q2"), N_STEPS], X[layout.index("q0"), N_STEPS])  # level wings
    g = ca.vertcat(ca.vec(X[:, 1:] - X_next), pitch_end - math.radians(PITCH_TARGET_DEG))
    f = ca.sumsqr(ca.diff(elevator, 1, 1)) / H_STEP
    w = ca.vertcat(ca.vec(X), ca.vec(elevator))
    lbx = np.full(w.numel(), -np.inf); ubx = np.full(w.numel(), np.inf)
    lbx[:nx] = ubx[:nx] = x_start
    n_el = nx * (N_STEPS + 1)
    lbx[n_el:] = math.radians(-30); ubx[n_el:] = math.radians(30)
    lbx[n_el] = ubx[n_el] = trim[CONTROLS.elevator]          # c_{-1}: the trimmed history
    # initial guess: a rollout with 2 deg more up-elevator
    el_guess = np.full(N_STEPS + 2, trim[CONTROLS.elevator] - math.radians(2)); el_guess[0] = trim[CONTROLS.elevator]
    Cg = np.array(ca.Function("c", [elevator], [C])(el_guess))
    Xg = [x_start]
    for k in range(N_STEPS):
        Xg.append(np.array(ac.step(Xg[-1], Cg[:, k], Cg[:, k + 1], Cg[:, k + 2])[0]).ravel())
    w0 = np.concatenate([np.array(Xg).ravel(), el_guess])
    result = solve_nlp("shooting", {"x": w, "f": f, "g": g}, w0, lbx=lbx, ubx=ubx, lbg=0, ubg=0,
                       options=ipopt_options(max_iter=50, tol=1e-10, hessian_approximation="exact"))
    W = result.x
    return ac, x_start, W[:n_el].reshape((nx, N_STEPS + 1), order="F"), np.array(
        ca.Function("c", [elevator], [C])(W[n_el:])), result


def test_ipopt_converges_and_meets_the_pitch_target(shooting_solution):
    ac, _, X, _, result = shooting_solution
    layout = ac.state_layout
    assert result.success and result.status == "Solve_Succeeded", result.message
    assert result.iterations < 30
    pitch_end = 2 * math.atan2(X[layout.index("q2"), -1], X[layout.index("q0"), -1])
    assert abs(math.degrees(pitch_end) - PITCH_TARGET_DEG) < 1e-8
    lateral = [layout.index(name) for name in LATERAL_STATES]
    assert np.abs(X[lateral]).max() < 1e-12           # symmetric: no lateral motion


def test_resimulated_trajectory_agrees_step_for_step(shooting_solution):
    ac, x_start, X, C, _ = shooting_solution
    x = x_start
    for k in range(N_STEPS):
        x_next, health = ac.step(x, C[:, k], C[:, k + 1], C[:, k + 2])
        x = np.array(x_next).ravel()
        assert np.array(health).ravel()[0] < 1e-8
        np.testing.assert_allclose(x, X[:, k + 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(X[ac.state_layout.q], axis=0), 1.0, atol=1e-12)


def test_step_second_derivatives_are_finite_at_zero_rotation(default_aircraft):
    """Exact-Hessian NLPs need NaN-free second derivatives of every step output at phi = 0
    (a steady state); |phi| in the health output had a NaN Hessian there."""
    ac = default_aircraft("none", H_STEP, gravity=0.0)
    c = CONTROLS.pack()
    x0 = ac.initial_state(position=(0.0, 0.0, -100.0), velocity=(5.0, 0.0, 0.0), control=c)
    X = ca.MX.sym("x", ac.state_layout.size)
    x_next, health = ac.step(X, c, c, c)
    hessian = ca.Function("step_hessian", [X], [ca.hessian(ca.sumsqr(x_next) + ca.sum1(health), X)[0]])
    values = np.array(hessian(x0))
    assert np.all(np.isfinite(values))
    assert np.array(ac.step(x0, c, c, c)[1]).ravel()[1] == 0.0  # really at phi = 0
