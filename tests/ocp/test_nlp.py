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


def _interrupting_problem(after_evaluations: int, n: int = 30):
    """A chained Rosenbrock whose objective sends this process SIGINT at one evaluation
    (the deterministic stand-in for Ctrl-C pressed while IPOPT iterates)."""
    import os
    import signal

    class Objective(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.count = 0
            self.construct("interrupting_objective", {"enable_fd": True})

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1)

        def eval(self, arg):
            self.count += 1
            if self.count == after_evaluations:
                os.kill(os.getpid(), signal.SIGINT)
            z = np.array(arg[0]).ravel()
            return [float(np.sum(100 * (z[1:] - z[:-1] ** 2) ** 2 + (1 - z[:-1]) ** 2))]

    objective = Objective()
    z = ca.MX.sym("z", n)
    return {"x": z, "f": objective(z)}, objective


@pytest.fixture
def ctrl_c_reaches_python():
    """SIGINT with Python's default handler for the test: a suite started in the background by a
    non-interactive shell inherits SIGINT ignored, where Ctrl-C cannot reach the process at all."""
    import signal
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_inside_the_solver_interrupts_the_solve(ctrl_c_reaches_python):
    """SIGINT during IPOPT stops it at the end of the iteration and raises KeyboardInterrupt
    (not a NonIpopt_Exception_Thrown result the caller would go on with)."""
    problem, objective = _interrupting_problem(after_evaluations=40)
    solver = NLPSolver("interrupted", problem, options=ipopt_options(max_iter=500, hessian_approximation="limited-memory"))
    with pytest.raises(KeyboardInterrupt):
        solver.solve(np.full(30, -1.0))
    stopped_at = objective.count
    assert 40 <= stopped_at < 1000   # soon after the signal (a full solve evaluates it over 20000 times)
    # the handler is restored: the next solve of the same solver runs to its end
    objective.count = -10 ** 9
    result = solver.solve(np.full(30, -1.0))
    assert result.success


def test_ctrl_c_inside_a_studys_solve_ends_the_run_interrupted(tmp_path, capsys, monkeypatch, ctrl_c_reaches_python):
    """Through the CLI: exit 130, the partial results kept and marked interrupted."""
    import json
    from pathlib import Path

    from gkflight.cases.cli import main
    from gkflight.cases.studies import loops

    def write_then_solve(result, out_dir):
        (Path(out_dir) / "partial.txt").write_text("x")
        problem, _ = _interrupting_problem(after_evaluations=40)
        solve_nlp("study_solve", problem, np.full(30, -1.0),
                  options=ipopt_options(max_iter=500, hessian_approximation="limited-memory"))
        raise AssertionError("the solve returned although Ctrl-C was pressed")

    monkeypatch.setattr(loops, "write_loops", write_then_solve)
    out = tmp_path / "o"
    assert main(["loops", "--out", str(out), "--quiet", "--k", "0.2", "--cycles", "1", "--steps-per-cycle", "40"]) == 130
    assert f"interrupted (partial results kept in {out}" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and not summary.get("failed")


@pytest.mark.parametrize("verbose", [False, True])
def test_solver_logs_go_to_the_run_folder_unless_verbose(tmp_path, capfd, monkeypatch, verbose):
    from pathlib import Path

    from gkflight.cases.cli import main
    from gkflight.cases.studies.run_folder import SOLVER_LOG
    from gkflight.cases.studies import loops

    def write_then_solve(result, out_dir):
        (Path(out_dir) / "result.txt").write_text("x")
        z = ca.SX.sym("z", 2)
        problem = {"x": z, "f": (1 - z[0]) ** 2 + 100 * (z[1] - z[0] ** 2) ** 2}
        assert solve_nlp("logged", problem, [0.0, 0.0], options=ipopt_options(verbose=True)).success

    monkeypatch.setattr(loops, "write_loops", write_then_solve)
    out = tmp_path / "o"
    argv = ["loops", "--out", str(out), "--k", "0.2", "--cycles", "1", "--steps-per-cycle", "40"]
    assert main(argv + (["--verbose"] if verbose else [])) == 0
    terminal = capfd.readouterr().out
    table = "iter    objective    inf_pr"
    if verbose:
        assert table in terminal and not (out / SOLVER_LOG).exists()
    else:
        assert table not in terminal and "EXIT: Optimal Solution Found" not in terminal
        log = (out / SOLVER_LOG).read_text()
        assert table in log and "EXIT: Optimal Solution Found" in log
        manifest = (out / "manifest.json").read_text()
        assert SOLVER_LOG in manifest


@pytest.mark.parametrize("chosen", [None, "terminal"])
def test_a_study_run_from_python_logs_its_solver_into_its_run_folder(tmp_path, capfd, chosen):
    """folder_solver_log (run_cobra's and run_design's): from Python, without the CLI, the solver
    log goes to the run folder's solver.log, not the terminal; a caller's choice (the CLI's
    --verbose: solver_log(None), the terminal) wins."""
    from contextlib import nullcontext

    from gkflight.cases.studies.run_folder import SOLVER_LOG, folder_solver_log, output_folder
    from gkflight.ocp.nlp import solver_log
    z = ca.SX.sym("z", 2)
    problem = {"x": z, "f": (1 - z[0]) ** 2 + 100 * (z[1] - z[0] ** 2) ** 2}
    out_dir = tmp_path / "run"
    with solver_log(None) if chosen else nullcontext():
        with output_folder(out_dir, "test") as out, folder_solver_log(out):
            (out / "result.txt").write_text("x")
            assert solve_nlp("logged", problem, [0.0, 0.0], options=ipopt_options(verbose=True)).success
    terminal, table = capfd.readouterr().out, "iter    objective    inf_pr"
    if chosen:
        assert table in terminal and not (out_dir / SOLVER_LOG).exists()
    else:
        assert table not in terminal and table in (out_dir / SOLVER_LOG).read_text()
        assert SOLVER_LOG in (out_dir / "manifest.json").read_text()


def test_constraint_tolerance_stops_at_the_rows_round_off_level():
    """scaled_constraint_tolerance: constr_viol_tol x min(1, min row scale) holds every row
    unscaled, but a row in large units (scale 1e-6, as a hinge force in N) sinks it below what
    the scaled rows can reach.  A chain x_{k+1} = x_k + h (u_k + sin x_k) of magnitude 1e3 (its
    rows of unit Jacobian norm, round-off about 1e-13): with the strict tolerance IPOPT does not
    report Solve_Succeeded; with the rule's (the round-off floor) it does, and every row holds
    max(constr_viol_tol, round-off / s) unscaled."""
    from gkflight.ocp.nlp import ROUND_OFF_FACTOR, scaled_constraint_tolerance
    n, h, tol = 40, 0.01, 1e-10
    x, u = ca.SX.sym("x", n + 1), ca.SX.sym("u", n)
    rows = [x[0] - 1000.0] + [x[k + 1] - x[k] - h * (u[k] + ca.sin(x[k])) for k in range(n)]
    rows.append(1e6 * (x[n] - x[n - 1]))                                      # a row in large units
    g = ca.vertcat(*rows)
    z = ca.vertcat(x, u)
    norms = np.linalg.norm(np.array(ca.Function("j", [z], [ca.jacobian(g, z)])(np.full(2 * n + 1, 1000.0))), axis=1)
    scale = 1.0 / norms
    problem = {"x": z, "f": ca.sumsqr(u) + (x[n] - 1001.0) ** 2, "g": g * ca.DM(scale)}
    lbg = np.zeros(n + 2)
    lbg[-1] = -np.inf
    ubg = np.zeros(n + 2)
    ubg[-1] = 1e6 * scale[-1]                                                 # inactive: x_n - x_{n-1} <= 1
    x0 = np.concatenate([np.full(n + 1, 1000.0), np.zeros(n)])
    assert scale.min() < 1e-6 and scale[:-1].min() > 0.5
    strict = tol * min(1.0, scale.min())
    rule = scaled_constraint_tolerance(tol, scale, x0)
    assert strict < 1e-16 and rule == pytest.approx(ROUND_OFF_FACTOR * np.finfo(float).eps * 1000.0)
    assert scaled_constraint_tolerance(tol, scale[:-1], np.ones(3)) == tol * scale[:-1].min()   # no floor needed
    results = {}
    for name, value in (("strict", strict), ("rule", rule)):
        results[name] = solve_nlp("chain", problem, x0, lbg=lbg, ubg=ubg,
                                  options=ipopt_options(max_iter=100, tol=1e-8, constr_viol_tol=value,
                                                        bound_relax_factor=0.0))
    assert results["strict"].status != "Solve_Succeeded"
    result = results["rule"]
    assert result.status == "Solve_Succeeded"
    unscaled = np.abs(np.array(ca.Function("g", [z], [g])(result.x)).ravel()[:-1])
    assert unscaled.max() <= max(tol, rule / scale[:-1].min())
