"""ocp.transcription: known optima in both forms, exact custom derivatives, Hermite controls.

Known answers: the minimum-energy double integrator (closed form u = 6 - 12 t on [0, 1],
J = 12) and a pendulum swing-up against the Pontryagin conditions solved independently by
scipy's solve_bvp.  The discretisation (trapezoid step, control mean over each step) is
second order, so the errors are O(h^2); the tolerances below are about twice the measured
errors at the stated h, and the refinement test checks the order itself.
"""
import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_bvp
from scipy.interpolate import CubicHermiteSpline

from gkflight.ocp.controls import ControlParametrisation
from gkflight.ocp.transcription import ControlChannel, MultipleShooting, NodeConstraint, StepModel
from gkflight.ocp.nlp import ipopt_options

SWING_T = 4.0


def trapezoid_model(h, gravity_term):
    """x = (position, velocity); x'' = u - gravity_term(position), trapezoid / midpoint step,
    u of a step = mean of its node controls."""
    x, xn = ca.SX.sym("x", 2), ca.SX.sym("x_next", 2)
    cp, c, cn = ca.SX.sym("c_prev"), ca.SX.sym("c"), ca.SX.sym("c_next")
    u_mid = 0.5 * (c + cn)
    residual = ca.vertcat(xn[0] - x[0] - h / 2 * (x[1] + xn[1]),
                          xn[1] - x[1] - h * (u_mid - gravity_term(0.5 * (x[0] + xn[0]))))
    return StepModel(2, 1, h, residual=ca.Function("R", [x, xn, cp, c, cn], [residual]),
                     state_names=("position", "velocity"))


def energy_objective(h, K, weight):
    def objective(view):
        C = view.node_controls
        u_mid = 0.5 * (C[0, 1:K + 1] + C[0, 2:K + 2])
        return weight * h * ca.sumsqr(u_mid)
    return objective


def build(problem, N, M, form, kind="hermite", constraints=(), u_bounds=(-np.inf, np.inf)):
    T, gravity_term, target, weight = problem
    h, K = T / (N * M), N * M
    channel = ControlChannel("u", (0,), lower=u_bounds[0], upper=u_bounds[1], nominal=5.0, kind=kind)
    return MultipleShooting(trapezoid_model(h, gravity_term), [channel], [0.0], N, M, form=form,
                            x_initial=[0.0, 0.0], objective=energy_objective(h, K, weight),
                            constraints=constraints,
                            extra_constraints=[("final", lambda v: v.state(K) - ca.DM(target), 0.0, 0.0)])


DOUBLE_INTEGRATOR = (1.0, lambda p: 0.0, [1.0, 0.0], 1.0)
SWING_UP = (SWING_T, ca.sin, [np.pi, 0.0], 0.5)


def solve(ms, u_guess):
    return ms.solve(ms.initial_guess([0.0, 0.0], ms.coefficients_from_channels({"u": u_guess})),
                    options=ipopt_options(tol=1e-10))


@pytest.fixture(scope="module")
def swing_up_reference():
    """Pontryagin: u = -lambda_2, lambda_1' = lambda_2 cos(theta), lambda_2' = -lambda_1."""
    def rhs(t, y):
        th, om, l1, l2 = y
        return np.vstack([om, -l2 - np.sin(th), l2 * np.cos(th), -l1])

    def bc(ya, yb):
        return np.array([ya[0], ya[1], yb[0] - np.pi, yb[1]])
    t = np.linspace(0, SWING_T, 200)
    guess = np.vstack([np.pi * t / SWING_T, np.full_like(t, np.pi / SWING_T), 0 * t, 0 * t])
    solution = solve_bvp(rhs, bc, t, guess, tol=1e-10, max_nodes=100000)
    assert solution.status == 0
    fine = np.linspace(0, SWING_T, 20001)
    cost = 0.5 * np.trapezoid(solution.sol(fine)[3] ** 2, fine)
    return solution, cost


@pytest.mark.parametrize("form", ["residual", "nested"])
@pytest.mark.parametrize("kind", ["linear", "hermite"])
def test_minimum_energy_double_integrator_matches_closed_form(form, kind):
    ms = build(DOUBLE_INTEGRATOR, 20, 5, form, kind)
    sol = solve(ms, 0.0)
    assert sol.success and sol.status == "Solve_Succeeded"
    u = sol.controls[1:-1, 0]                       # nodes 0..K
    assert np.abs(u - (6 - 12 * sol.times)).max() < 1.2e-3      # measured 6.0e-4 at h = 0.01
    assert abs(sol.objective - 12.0) < 2.4e-3                   # measured 1.2e-3
    assert sol.max_defect < 1e-12
    np.testing.assert_allclose(sol.states[-1], [1.0, 0.0], atol=1e-10)


@pytest.mark.parametrize("form", ["residual", "nested"])
def test_pendulum_swing_up_matches_pontryagin_solution(form, swing_up_reference):
    reference, cost = swing_up_reference
    sol = solve(build(SWING_UP, 20, 5, form), 0.5)
    assert sol.success
    exact = reference.sol(sol.times)
    assert np.abs(sol.controls[1:-1, 0] + exact[3]).max() < 6.5e-4    # measured 3.2e-4 at h = 0.04
    assert np.abs(sol.states[:, 0] - exact[0]).max() < 3.5e-4          # measured 1.7e-4
    assert abs(sol.objective - cost) < 7e-4                            # measured 3.3e-4
    assert sol.max_defect < 1e-12


def test_swing_up_error_is_second_order_and_forms_agree(swing_up_reference):
    reference, _ = swing_up_reference
    errors = []
    for N in (20, 40):
        residual = solve(build(SWING_UP, N, 5, "residual"), 0.5)
        nested = solve(build(SWING_UP, N, 5, "nested"), 0.5)
        np.testing.assert_allclose(residual.states, nested.states, atol=1e-8)   # same discrete problem
        np.testing.assert_allclose(residual.controls, nested.controls, atol=1e-7)
        errors.append(np.abs(residual.states[:, 0] - reference.sol(residual.times)[0]).max())
    order = np.log2(errors[0] / errors[1])
    assert 1.8 < order < 2.2, errors


@pytest.mark.parametrize("form", ["residual", "nested"])
def test_custom_derivatives_equal_casadi_ad(form):
    """The scattered kernel Jacobian and Hessian against CasADi's AD of the same scaled NLP,
    with a path constraint group, Hermite rates written into the control and scaled rows."""
    h = 0.1
    x, xn = ca.SX.sym("x", 2), ca.SX.sym("x_next", 2)
    cs = [ca.SX.sym(n, 3) for n in ("cp", "c", "cn")]    # control: (u, u_rate, fixed 0.7)
    res = ca.vertcat(xn[0] - x[0] - h / 2 * (x[1] + xn[1]) - 0.01 * cs[0][1] * cs[2][2],
                     xn[1] - x[1] - h * (0.5 * (cs[1][0] + cs[2][0]) * xn[0] - ca.sin(x[0] * xn[1]))
                     + h * cs[0][0] ** 2 * cs[2][1])
    model = StepModel(2, 3, h, residual=ca.Function("R", [x, xn, *cs], [res]))
    channel = ControlChannel("u", (0,), kind="hermite", rate_targets=(1,), nominal=2.0, rate_nominal=3.0)
    xs, cc = ca.SX.sym("x", 2), ca.SX.sym("c", 3)
    path = NodeConstraint("path", ca.Function("p", [xs, cc], [ca.vertcat(xs[0] * cc[0], ca.cos(xs[1]) + cc[1])]),
                          -5.0, 5.0, steps=[0, 3, 6] if form == "nested" else None)
    ms = MultipleShooting(model, [channel], [0.0, 0.0, 0.7], 4, 3, form=form, x_initial=[0.1, 0.2],
                          objective=lambda v: ca.sumsqr(v.state(12)) * v.channel_values["u"][1] ** 2,
                          constraints=[path],
                          extra_constraints=[("end", lambda v: v.state(12)[0] * v.channel_rates["u"][4], 0, 0)],
                          state_nominal=[0.5, 2.0])
    rng = np.random.default_rng(3)
    y0 = rng.normal(size=ms.n_w)
    ms.scale_constraints(y0)
    problem, functions, _, _, names = ms.nlp_problem()
    y, p = problem["x"], ca.MX.sym("p", 0)
    lam_f, lam_g = ca.MX.sym("lf"), ca.MX.sym("lg", problem["g"].shape[0])
    reference_jac = ca.Function("J", [y], [ca.jacobian(problem["g"], y)])
    reference_hess = ca.Function("H", [y, lam_f, lam_g], [ca.triu(ca.hessian(
        lam_f * problem["f"] + ca.dot(lam_g, problem["g"]), y)[0])])
    lam = rng.normal(size=problem["g"].shape[0])
    jac = np.array(functions["jac_g"](y0, [])[1])
    hess = np.array(functions["hess_lag"](y0, [], 0.7, lam))
    np.testing.assert_allclose(jac, np.array(reference_jac(y0)), rtol=0, atol=1e-12 * np.abs(jac).max())
    np.testing.assert_allclose(hess, np.array(reference_hess(y0, 0.7, lam)), rtol=0,
                               atol=1e-12 * np.abs(hess).max())
    # multipliers by constraint group: unscaled = scaled x row scale, and back; the row scale is
    # the one the NLP's rows carry (g_scaled = scale g, the bounds scaled alike)
    scale = ms.row_scale()
    parts, extra = ms.multipliers_by_group(lam)
    assert [part.size for part in parts] == [g.n_s * g.n_r for g in ms.groups] and extra.size == len(ms.extra_names)
    np.testing.assert_allclose(np.concatenate(parts + [extra]), lam * scale, rtol=1e-15, atol=0)
    np.testing.assert_allclose(ms.multipliers_from_groups(parts, extra), lam, rtol=1e-14, atol=0)
    with pytest.raises(ValueError, match="other constraint rows"):
        ms.multipliers_from_groups(parts[:1], extra)
    lbg, ubg = ms.scaled_constraint_bounds()
    assert lbg.size == ubg.size == lam.size and not np.all(scale == 1.0)
    assert np.abs(hess).max() > 0 and len(names) == problem["g"].shape[0]
    assert not np.allclose(ms.groups[0].row_scale, 1.0)      # rows really scaled


def test_control_channels_match_independent_interpolants():
    """Hermite values and rate entries equal scipy's CubicHermiteSpline and its derivative at
    every step node (so node rates are the angle's exact derivative); linear equals np.interp;
    the end nodes -1 and K+1 hold the values at 0 and K with rate 0 (as the simulator's
    schedules); a channel drives all its targets."""
    x, xn = ca.SX.sym("x"), ca.SX.sym("x_next")
    cs = [ca.SX.sym(n, 4) for n in ("cp", "c", "cn")]
    model = StepModel(1, 4, 0.01, residual=ca.Function("R", [x, xn, *cs], [xn - x]))
    channels = [ControlChannel("a", (0, 2), kind="hermite", rate_targets=(1,)), ControlChannel("b", (3,))]
    ms = MultipleShooting(model, channels, [0.0, 0.0, 0.0, 0.0], 3, 40)
    rng = np.random.default_rng(1)
    a, a_rate, b = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
    C = ms.node_controls(ms.coefficients_from_channels({"a": a, "b": b}, {"a": a_rate}))
    t_nodes, t = 0.4 * np.arange(4), 0.01 * np.arange(121)
    spline = CubicHermiteSpline(t_nodes, a, a_rate)
    np.testing.assert_allclose(C[1:-1, 0], spline(t), rtol=0, atol=1e-13)
    np.testing.assert_allclose(C[1:-1, 1], spline.derivative()(t), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(C[:, 2], C[:, 0])
    np.testing.assert_allclose(C[1:-1, 3], np.interp(t, t_nodes, b), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(C[[0, -1]][:, [0, 2, 3]], C[[1, -2]][:, [0, 2, 3]])   # values held,
    np.testing.assert_array_equal(C[[0, -1], 1], 0.0)                                   # rate 0 outside
    values, rates = ms.channels_of(ms.coefficients_from_channels({"a": a, "b": b}, {"a": a_rate}))
    np.testing.assert_array_equal(values["a"], a) ; np.testing.assert_array_equal(rates["a"], a_rate)


def test_compiled_kernels_solve_the_same_problem():
    """compile_kernels=True (C-compiled Jacobian and Hessian kernels; the residual stays a
    CasADi Function, which IPOPT's set-up differentiates): the pendulum swing-up with a node
    constraint solves in the same iterations to the same solution as the uncompiled kernels
    (before: IPOPT's set-up failed, "Derivatives cannot be calculated for pitch_target_r_map")."""
    T, gravity_term, target, weight = SWING_UP
    N, M = 10, 4
    h, K = T / (N * M), N * M
    x, c = ca.SX.sym("x", 2), ca.SX.sym("c")
    near_top = NodeConstraint("swing", ca.Function("f", [x, c], [x[0] - 0.1 * x[1] ** 2]), 1.0, np.inf, steps=[K - 4])

    def problem(compiled):
        channel = ControlChannel("u", (0,), nominal=5.0, kind="hermite")
        return MultipleShooting(trapezoid_model(h, gravity_term), [channel], [0.0], N, M, x_initial=[0.0, 0.0],
                                objective=energy_objective(h, K, weight), constraints=[near_top],
                                extra_constraints=[("final", lambda v: v.state(K) - ca.DM(target), 0.0, 0.0)],
                                compile_kernels=compiled)
    plain, compiled = problem(False), problem(True)
    assert compiled.compile_time_s > 0 and plain.compile_time_s == 0
    a, b = solve(plain, 0.5), solve(compiled, 0.5)
    assert a.success and b.success and a.iterations == b.iterations
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.control_coefficients, a.control_coefficients, rtol=0, atol=1e-9)


def test_warm_start_from_a_solution_takes_few_iterations():
    ms = build(SWING_UP, 20, 5, "residual")
    cold = solve(ms, 0.5)
    warm = ms.solve(cold, options=ipopt_options(tol=1e-10, warm_start_init_point="yes", mu_init=1e-9,
                                                warm_start_bound_push=1e-9, warm_start_mult_bound_push=1e-9))
    assert cold.iterations >= 4 and warm.success and warm.iterations <= 2
    np.testing.assert_allclose(warm.states, cold.states, atol=1e-9)


def test_infeasible_request_names_the_most_violated_constraint():
    """|u| <= 0.05 cannot swing the pendulum up in 4 s: failure, status, a named constraint."""
    ms = build(SWING_UP, 10, 4, "residual", u_bounds=(-0.05, 0.05))
    sol = ms.solve(ms.initial_guess([0, 0], ms.coefficients_from_channels({"u": 0.05})),
                   options=ipopt_options(max_iter=300))
    assert not sol.success
    assert sol.nlp.most_violated is not None and sol.nlp.most_violated in sol.nlp.message
    assert sol.nlp.most_violated.startswith(("final", "dynamics[step"))


def test_controls_at_arbitrary_times_reproduce_the_node_controls():
    """The designed interpolants sampled at the steps equal the node controls; at a finer step
    they agree with the spline (the schedule for a finer re-simulation)."""
    x, xn = ca.SX.sym("x"), ca.SX.sym("x_next")
    cs = [ca.SX.sym(n, 3) for n in ("cp", "c", "cn")]
    model = StepModel(1, 3, 0.02, residual=ca.Function("R", [x, xn, *cs], [xn - x]))
    channels = [ControlChannel("a", (0,), kind="hermite", rate_targets=(1,)), ControlChannel("b", (2,))]
    ms = MultipleShooting(model, channels, [0.0, 0.0, 0.0], 4, 5)
    rng = np.random.default_rng(2)
    u = ms.coefficients_from_channels({"a": rng.normal(size=5), "b": rng.normal(size=5)}, {"a": rng.normal(size=5)})
    steps = 0.02 * np.arange(-1, 22)
    np.testing.assert_allclose(ms.controls_at(u, steps), ms.node_controls(u), rtol=0, atol=1e-13)
    values, rates = ms.channels_of(u)
    fine = np.linspace(0, 0.4, 401)
    spline = CubicHermiteSpline(0.1 * np.arange(5), values["a"], rates["a"])
    np.testing.assert_allclose(ms.controls_at(u, fine)[:, 0], spline(fine), rtol=0, atol=1e-13)
    np.testing.assert_allclose(ms.controls_at(u, fine)[:, 1], spline.derivative()(fine), rtol=0, atol=1e-12)


def test_hermite_bounds_hold_at_every_time_not_only_at_the_steps():
    """Bounds on a Hermite channel constrain its Bezier control points, so the cubic stays
    inside them between the steps too (a finer re-simulation checks every 1 ms)."""
    ms = build(SWING_UP, 10, 4, "residual", u_bounds=(-1.2, 1.2))
    sol = solve(ms, 0.3)
    assert sol.success
    fine = ms.controls_at(sol.control_coefficients, np.linspace(0, SWING_T, 4001))[:, 0]
    assert np.abs(sol.controls[:, 0]).max() > 1.19                 # the bound is active (1.35 free)
    assert np.all(np.abs(fine) <= 1.2 + 1e-6)                     # IPOPT relaxes bounds by ~1e-8


def gain_model(h, gain=None):
    """The double integrator x'' = g u with the gain g a model parameter (gain None) or baked in."""
    x, xn = ca.SX.sym("x", 2), ca.SX.sym("x_next", 2)
    cs = [ca.SX.sym(n) for n in ("c_prev", "c", "c_next")]
    theta = ca.SX.sym("theta")
    g = theta if gain is None else gain
    residual = ca.vertcat(xn[0] - x[0] - h / 2 * (x[1] + xn[1]), xn[1] - x[1] - h * g * 0.5 * (cs[1] + cs[2]))
    inputs = [x, xn, *cs] + ([theta] if gain is None else [])
    return StepModel(2, 1, h, residual=ca.Function("R", inputs, [residual]), n_params=int(gain is None))


@pytest.mark.parametrize("form", ["residual", "nested"])
def test_model_parameter_is_an_nlp_parameter_of_one_build(form):
    """A model parameter (here a control gain g) enters every per-step kernel as the NLP
    parameter: one build solved at g = 1 and then at g = 2 (from the first solution, the same
    IPOPT instance) gives the separately built problems with g baked in, and the analytic
    optimum u = (6 - 12 t) / g, J = 12 / g^2."""
    N, M, h = 5, 4, 1.0 / 20
    K = N * M

    def problem(model, **kw):
        channel = ControlChannel("u", (0,), nominal=5.0, kind="hermite")
        return MultipleShooting(model, [channel], [0.0], N, M, form=form, x_initial=[0.0, 0.0],
                                objective=energy_objective(h, K, 1.0),
                                extra_constraints=[("final", lambda v: v.state(K) - ca.DM([1.0, 0.0]), 0.0, 0.0)], **kw)
    shared = problem(gain_model(h), model_parameter=[1.0])
    guess = shared.initial_guess([0.0, 0.0], shared.coefficients_from_channels({"u": 1.0}))
    first = shared.solve(guess, options=ipopt_options(tol=1e-10))
    second = shared.solve(first, model_parameter=[2.0], options=ipopt_options(tol=1e-10))
    assert first.success and second.success and len(shared.solvers) == 1     # one IPOPT instance
    np.testing.assert_array_equal(second.model_parameter, [2.0])
    for gain, solved in ((1.0, first), (2.0, second)):
        baked = problem(gain_model(h, gain))
        reference = baked.solve(guess, options=ipopt_options(tol=1e-10))
        np.testing.assert_allclose(solved.states, reference.states, rtol=0, atol=1e-8)
        np.testing.assert_allclose(solved.controls, reference.controls, rtol=0, atol=1e-7)
        assert abs(solved.objective - 12 / gain ** 2) < 0.06 / gain ** 2     # O(h^2): 0.030 at h = 0.05
    # the rollout takes the parameter too: at g = 2 the same controls reach twice as far
    roll1 = shared.rollout([0.0, 0.0], first.control_coefficients, [1.0])
    roll2 = shared.rollout([0.0, 0.0], first.control_coefficients, [2.0])
    np.testing.assert_allclose(roll2, 2 * roll1, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="model parameter"):
        shared.solve(guess, model_parameter=[1.0, 2.0])


def rate_limited_double_integrator(rate_limit, N=20, M=5):
    T, gravity_term, _, weight = DOUBLE_INTEGRATOR
    h, K = T / (N * M), N * M
    channel = ControlChannel("u", (0,), nominal=5.0, rate_lower=-rate_limit, rate_upper=rate_limit,
                             rate_nominal=3.0)
    ms = MultipleShooting(trapezoid_model(h, gravity_term), [channel], [0.0], N, M, x_initial=[0.0, 0.0],
                          objective=energy_objective(h, K, weight),
                          extra_constraints=[("final_position", lambda v: v.state(K)[0] - 1.0, 0.0, 0.0)])
    sol = ms.solve(ms.initial_guess([0.0, 0.0], ms.coefficients_from_channels({"u": 0.0})),
                   options=ipopt_options(tol=1e-10))
    return ms, sol


def test_linear_rate_rows_are_one_per_interval_and_absent_when_unlimited():
    params = ControlParametrisation([ControlChannel("u", (0,)), ControlChannel("v", (1,), rate_upper=2.0)],
                                    [0.0, 0.0], 4, 3, 0.1)
    assert params.bound_rows(params.channels[0]) == []
    rows = params.bound_rows(params.channels[1])
    start = params.slices["v"].start
    assert len(rows) == 4
    for i, (_, weights, low, high, nominal) in enumerate(rows):
        assert sorted(weights) == [start + i, start + i + 1]
        assert weights[start + i + 1] == -weights[start + i] == pytest.approx(1 / 0.3, rel=1e-15)
        assert low == -np.inf and high == 2.0 and nominal == 1.0


def test_rate_bound_holds_on_every_interval_of_the_double_integrator():
    """Minimum energy to position 1 at t = 1 (velocity free): u = 3 (1 - t), rate -3; bounded
    to 2 the linear channel's rate rows are active and hold on every interval."""
    free_ms, free = rate_limited_double_integrator(np.inf)
    limited_ms, limited = rate_limited_double_integrator(2.0)
    assert free.success and limited.success
    assert limited_ms.extra_g.shape[0] == free_ms.extra_g.shape[0] + 20     # one row per interval
    h = 1.0 / 100
    np.testing.assert_allclose(np.diff(free.controls[1:-1:5, 0]) / (5 * h), -3.0, atol=2e-3)   # the closed form's rate
    rates = np.diff(limited.controls[1:-1:5, 0]) / (5 * h)
    # IPOPT relaxes bounds by 1e-8 relative (its bound_relax_factor; measured 1.5e-8 here): the
    # reason the designer's channels stay LIMIT_MARGIN inside the case file's limits
    assert np.abs(rates).max() <= 2.0 + 1e-7
    assert np.sum(np.abs(rates) > 2.0 - 1e-6) >= 4                          # active rows
    assert abs(limited.states[-1][0] - 1.0) < 1e-10
    assert limited.objective > free.objective * (1 + 1e-3)
