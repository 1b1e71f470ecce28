"""A GK design carried across strip counts with its multipliers (ocp.strip_chain), on the shipped
12-strip GK cobra (4 + 2 + 2 strips, the trimmed finish).

The file as a start of the cobra on 3 + 2 + 2 strips is primal-dual (its own NLP rebuilt, its
multipliers carried by name and by the rigid-body rows), and converges in fewer iterations than
its primal point alone.  The chain 4 + 2 + 2 -> 3 + 2 + 2 -> 4 + 2 + 2 comes back to the shipped
design's optimum.  Each solves the cobra NLP: slow.
"""
import json

import pytest

from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.cases.paths import CASES_DIR, DEFAULT_AIRCRAFT
from gkflight.ocp.cobra import CobraSpec, build_cobra
from gkflight.ocp.strategy import Start, Strategy, solve_from_start, start_from_file
from gkflight.ocp.strip_chain import CarriedDesign, carried_design, problem_on_strips, solve_strip_chain

GK_12 = CASES_DIR / "cobra" / "gk_solution.npz"


@pytest.fixture(scope="module")
def shipped_problem():
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=0.01)
    return build_cobra(aircraft, CobraSpec())


@pytest.mark.slow
def test_a_design_of_other_strips_starts_primal_dual_and_converges_sooner(shipped_problem):
    problem = problem_on_strips(shipped_problem, (3, 2, 2))
    start = start_from_file(GK_12, problem, strict=True)
    assert start.lam_g is not None and start.lam_x is not None
    assert "multipliers carried over" in start.description and "[4, 2, 2]" in start.description
    carried = solve_from_start(problem, start, Strategy())
    primal = solve_from_start(problem, Start(start.w, description="primal"), Strategy(quasi_newton_iter=0))
    assert carried.solution.status == "Solve_Succeeded"
    assert carried.iterations < primal.iterations, (carried.iterations, primal.iterations)


@pytest.mark.slow
def test_the_chain_there_and_back_returns_to_the_shipped_optimum(shipped_problem):
    shipped_objective = json.loads(GK_12.with_suffix(".json").read_text())["best_objective"]
    assert carried_design(GK_12, shipped_problem) is None       # its own strips: nothing to carry
    # a design of other strips: the shipped one solved on 3 + 2 + 2, then carried back
    coarse_problem = problem_on_strips(shipped_problem, (3, 2, 2))
    coarse = solve_from_start(coarse_problem, start_from_file(GK_12, coarse_problem, strict=True), Strategy())
    assert coarse.solution.status == "Solve_Succeeded"
    assert abs(coarse.solution.objective - shipped_objective) > 1e-4 * shipped_objective   # another optimum
    design = CarriedDesign(coarse_problem, coarse.solution.states, coarse.solution.control_coefficients,
                           coarse.solution.lam_x, coarse.solution.lam_g)
    outcome = solve_strip_chain(shipped_problem, design, (), Strategy(), description="3 + 2 + 2 design")
    assert outcome.problem is shipped_problem and outcome.solution.status == "Solve_Succeeded"
    assert outcome.solution.objective == pytest.approx(shipped_objective, rel=1e-6)
