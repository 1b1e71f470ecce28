"""``gkflight design --aero gk`` (cases/studies/design.py through ocp.strategy.solve_gk_design)
on the reduced aircraft: the perch spec's quasistatic design first, then the GK design by the
strip continuation (two phases on 2 + 1 + 1 strips, then the exact Hessian on 4 + 2 + 2 from
that design and its multipliers).  The GK design converges, carries the separation of every
strip, meets its events and path constraints on the OCP, replays at its step to round-off and,
flown with GK at 1 ms, still meets every event; its summary records the path taken."""
import json

import numpy as np
import pytest

from gkflight.cases.paths import CASES_DIR
from gkflight.cases.studies.design import run_design
from tests.helpers.cobra import reduced_case_file

PERCH = CASES_DIR / "manoeuvres" / "perch.toml"
COARSE = (2, 1, 1)


@pytest.fixture(scope="module")
def gk_perch(tmp_path_factory):
    folder = tmp_path_factory.mktemp("design_gk")
    case = reduced_case_file(folder)
    result = run_design(PERCH, folder / "perch_gk", case, aero="gk", starts="rollout", continuation_strips=COARSE)
    return result, json.loads((folder / "perch_gk" / "summary.json").read_text())


@pytest.mark.slow
def test_gk_perch_by_the_strip_continuation_converges_and_meets_its_spec(gk_perch):
    result, summary = gk_perch
    assert summary["aero"] == "gk" and summary["converged"] and summary["solver_status"] == "Solve_Succeeded"
    assert summary["design_strips"] == [4, 2, 2]
    # one path: the quasistatic design, two phases on the coarse aircraft, the exact Hessian on the design's
    (optimum,) = summary["optima"]
    assert "strip continuation" in optimum["start"] and str(list(COARSE)) in optimum["start"]
    assert optimum["objective"] == pytest.approx(summary["objective"], rel=1e-12)
    assert len(summary["gk_phases"]) >= 2 and summary["gk_phases"][-1]["status"] == "Solve_Succeeded"
    quasistatic = summary["quasistatic_design"]
    assert quasistatic["solver_status"] == "Solve_Succeeded"
    assert [o["start"] for o in quasistatic["optima"]] == ["trim rollout, exact Hessian"]
    # the GK states: the separation of all 12 strips (7 carried: one of each mirror pair), inside [0, 1]
    problem, solution = result.problem, result.solution
    names = problem.transcription.model.state_names
    assert sum(name.startswith("p:") for name in names) == 7 and problem.aircraft.n_strips == 12
    p = problem.full_states(solution.states)[:, problem.aircraft.state_layout.p]
    assert p.shape[1] == 12 and np.all(p >= -1e-6) and np.all(p <= 1 + 1e-6)
    for event in summary["events"] + summary["events_1ms"]:
        assert event["met"], event
    assert summary["events_met_1ms"]
    assert summary["path"]["load_factor_max"] <= 8.0 + 1e-6
    assert max(summary["path"]["hinge_force_max_n"]) <= 80.0 + 1e-6
    assert summary["resimulation_error"]["ocp_h"] <= 1e-8
