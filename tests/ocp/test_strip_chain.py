"""A GK design carried across strip counts with its multipliers (ocp.strip_chain), on the shipped
12-strip GK cobra (4 + 2 + 2 strips, the trimmed finish).

The file as a start of the cobra on 3 + 2 + 2 strips is primal-dual (its own NLP rebuilt, its
multipliers carried by name and by the rigid-body rows), and converges in fewer iterations than
its primal point alone.  The chain 4 + 2 + 2 -> 3 + 2 + 2 -> 4 + 2 + 2 ends at an optimum of the
12-strip cobra.  Each solves the cobra NLP: slow.
"""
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
    return build_cobra(aircraft, CobraSpec(terminal="trim", trim_speed_band_m_s=(13.0, 17.0)))   # the shipped design's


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
def test_the_chain_there_and_back_ends_at_a_kkt_point_of_the_design_aircraft(shipped_problem):
    """4 + 2 + 2 -> 3 + 2 + 2 -> 4 + 2 + 2: the carried-back design is an optimum of the 12-strip
    cobra (its own warm start re-converges at once, the objective unmoved).  Measured: another
    optimum than the shipped one (0.0648 against 0.0702; docs/ocp.md)."""
    assert carried_design(GK_12, shipped_problem) is None       # its own strips: nothing to carry
    coarse_problem = problem_on_strips(shipped_problem, (3, 2, 2))
    coarse = solve_from_start(coarse_problem, start_from_file(GK_12, coarse_problem, strict=True), Strategy())
    assert coarse.solution.status == "Solve_Succeeded"
    design = CarriedDesign(coarse_problem, coarse.solution.states, coarse.solution.control_coefficients,
                           coarse.solution.lam_x, coarse.solution.lam_g)
    outcome = solve_strip_chain(shipped_problem, design, (), Strategy(), description="3 + 2 + 2 design")
    assert outcome.problem is shipped_problem and outcome.solution.status == "Solve_Succeeded"
    assert "3 + 2 + 2 design, its multipliers carried over" == outcome.start
    again = shipped_problem.solve(outcome.solution, warm_start=True)
    assert again.status == "Solve_Succeeded" and again.iterations <= 3
    assert again.objective == pytest.approx(outcome.solution.objective, rel=1e-8)
