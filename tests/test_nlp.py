"""The one NLP solve path (ocp.nlp): known optima, failures reported, warm starts."""
import casadi as ca
import numpy as np
import pytest

from gkflight.ocp.nlp import NLPSolver, ipopt_options, solve_nlp


def test_constrained_rosenbrock_known_optimum():
    # min (1-x)^2 + 100 (y-x^2)^2  s.t. x^2 + y^2 <= 1: optimum (0.7864, 0.6177) (HS-type classic)
    z = ca.SX.sym("z", 2)
    problem = {"x": z, "f": (1 - z[0]) ** 2 + 100 * (z[1] - z[0] ** 2) ** 2, "g": ca.sumsqr(z)}
    result = solve_nlp("rosenbrock", problem, [0.0, 0.0], lbg=-np.inf, ubg=1.0)
    assert result.success and result.status == "Solve_Succeeded"
    assert np.allclose(result.x, [0.78641515, 0.61769831], atol=1e-6)
    assert abs(result.g[0] - 1.0) < 1e-8 and result.lam_g[0] > 0   # active, positive multiplier
    assert result.iterations > 0 and result.time_s >= 0.0 and result.max_violation < 1e-8


def test_infeasible_problem_names_the_constraint_and_raises():
    z = ca.SX.sym("z", 2)
    problem = {"x": z, "f": ca.sumsqr(z), "g": ca.vertcat(z[0] - z[1], z[0] + z[1])}
    solver = NLPSolver("infeasible", problem, constraint_names=["difference", "sum"],
                       options=ipopt_options(max_iter=200))
    # z in [0, 1]^2 cannot reach z0 + z1 = 3: the sum row (not the first) is the most violated
    result = solver.solve([0.0, 0.0], lbx=[0, 0], ubx=[1, 1], lbg=[-0.1, 3.0], ubg=[0.1, 3.0])
    assert not result.success
    assert result.status in ("Infeasible_Problem_Detected", "Maximum_Iterations_Exceeded",
                             "Restoration_Failed")
    assert result.most_violated == "sum" and "sum" in result.message and result.status in result.message
    with pytest.raises(RuntimeError, match="infeasible: ipopt returned"):
        result.raise_if_failed()


def test_parameters_and_warm_start():
    z, a = ca.SX.sym("z"), ca.SX.sym("a")
    solver = NLPSolver("shifted", {"x": z, "p": a, "f": (z - a) ** 2 + z ** 4})
    cold = solver.solve(0.0, p=2.0)
    assert cold.success and abs(2 * (cold.x[0] - 2.0) + 4 * cold.x[0] ** 3) < 1e-8
    warm = solver.solve(cold.x, p=2.0, lam_x0=cold.lam_x)
    assert warm.success and warm.iterations <= 1
    with pytest.raises(ValueError, match="parameter vector p"):
        solver.solve(0.0)
