"""The quasistatic cobra (ocp.cobra) at reduced size: 12 strips (40 at full size), h = 10 ms,
N = 35 x M = 10.

Converges to tol 1e-6 with constr_viol_tol 1e-10; the pitch target, the final-state
tolerances and every bound hold; the OCP's trajectory is the simulator's for the same
controls; an unreachable pitch target ends in a named-constraint report.  The full-size
problem is ``benchmarks/bench_cobra.py`` and the slow test below.
"""
import numpy as np
import pytest

from gkflight.dynamics.schedule import ControlSchedule
from gkflight.ocp.cobra import CobraSpec, build_cobra
from gkflight.ocp.evaluation import design_schedule, resimulate
from tests.helpers.cobra import check_design, check_flown_cobra_recovers, reduced_case_file, reduced_quasistatic_aircraft

REDUCED = CobraSpec(h=0.01, steps_per_interval=10)


@pytest.fixture(scope="module")
def reduced_aircraft():
    return reduced_quasistatic_aircraft(REDUCED.h)


@pytest.fixture(scope="module")
def reduced_cobra(reduced_aircraft):
    # C-compiled derivative kernels (compiled once, cached): several times faster per iteration than in
    # the CasADi VM; tests/ocp/test_transcription.py shows both give the same iterates
    problem = build_cobra(reduced_aircraft, REDUCED, compile_kernels=True)
    return problem, problem.solve()


def test_reduced_cobra_converges_and_meets_every_requirement(reduced_cobra):
    problem, solution = reduced_cobra
    m = check_design(problem, solution, REDUCED)
    assert m["max_pitch_deg"] >= 90.0
    # the target itself, exactly: IPOPT's bound relaxation would leave the active row at -constr_viol_tol
    assert m["pitch_at_target_node_deg"] >= 90.0
    assert solution.max_defect < 1e-9 and solution.max_defect <= 1e-10     # constr_viol_tol, unscaled


def test_designed_schedule_replays_the_ocp_exactly(reduced_cobra, tmp_path):
    """schedule.csv written and read back gives the node controls bitwise; flown by the
    simulator at the OCP's h it is the OCP's trajectory (one model, one step)."""
    problem, solution = reduced_cobra
    schedule = design_schedule(problem, solution)
    loaded = ControlSchedule.load(schedule.save_csv(tmp_path / "schedule.csv"))
    np.testing.assert_array_equal(loaded.table_controls(), schedule.table_controls())
    K, h = problem.transcription.K, problem.spec.h
    np.testing.assert_allclose(loaded.sample(h * np.arange(-1, K + 2)), solution.controls, rtol=0, atol=1e-13)
    replay = resimulate(problem.aircraft, problem.x0, loaded, problem.spec.horizon_s)   # full state
    full = problem.full_states(solution.states)     # lateral states 0: the reduction is exact
    assert np.abs(replay.states - full).max() <= 1e-8


def test_unreachable_pitch_target_is_reported_by_name(reduced_aircraft):
    spec = CobraSpec(h=0.01, steps_per_interval=10, pitch_target_deg=170.0, pitch_time_s=0.4)
    problem = build_cobra(reduced_aircraft, spec, compile_kernels=True)   # the kernels of reduced_cobra
    solution = problem.solve(max_iter=60)
    assert not solution.success
    assert solution.nlp.most_violated is not None
    assert solution.status in solution.nlp.message and solution.nlp.most_violated in solution.nlp.message


def test_cli_cobra_writes_a_design_that_gkflight_simulate_flies(reduced_cobra, tmp_path):
    """gkflight cobra --finish passing (the fixture's problem; the CLI's default finish is the
    trim), warm-started from the solved fixture, writes summary.json with the issue's keys and
    schedule.csv; gkflight simulate flies it at 1 ms from its own trim: it passes 85 deg and
    recovers (final pitch within 10 deg of trim, flight path above -10 deg)."""
    import json
    from gkflight.cases.cli import main
    from gkflight.cases.studies.cobra import save_solution
    problem, solution = reduced_cobra
    case = reduced_case_file(tmp_path)
    warm = save_solution(tmp_path / "solution.npz", problem, solution)
    out = tmp_path / "cobra"
    assert main(["cobra", "--out", str(out), "--aircraft", str(case), "--step-ms", "10", "--steps-per-interval", "10",
                 "--warm-start", str(warm), "--finish", "passing", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("converged", "solver_status", "iterations", "solve_time_s", "compile_time_s", "max_pitch_deg",
                "final_altitude_change_m", "final_speed_m_s", "max_defect", "resimulation_error", "spectrum"):
        assert key in summary, key
    assert summary["converged"] and summary["iterations"] <= 10
    assert summary["resimulation_error"]["ocp_h"] <= 1e-8
    for name in ("schedule.csv", "trajectory.npz", "solution.npz", "cobra.png", "side_view.png", "wingtip_spectrum.png",
                 "replay.html"):
        assert (out / name).exists(), name
    check_flown_cobra_recovers(case, out / "schedule.csv", "quasistatic", tmp_path / "fly")


@pytest.mark.slow
def test_full_size_cobra_from_scratch_meets_the_acceptance(tmp_path):
    """Issue 10 at full size (40 strips, h = 10 ms, N = 35 x M = 10), from the trim rollout."""
    from gkflight.cases.studies.cobra import run_cobra
    summary = run_cobra(tmp_path, fresh=True).summary
    assert summary["converged"] and summary["solver_status"] == "Solve_Succeeded"
    assert summary["pitch_at_target_node_deg"] >= 90.0 - 1e-6
    assert summary["resimulation_error"]["ocp_h"] <= 1e-8
    flown = summary["resimulation_1ms"]
    assert flown["max_pitch_deg"] >= 85.0
    assert abs(flown["final_pitch_minus_trim_deg"]) <= 10.0 and flown["final_flight_path_deg"] > -10.0


def test_a_saved_design_warm_starts_a_fresh_problem_at_its_kkt_point(reduced_cobra, reduced_aircraft, tmp_path):
    """save_solution / load_warm_start: the fixture's rows were scaled at the trim rollout, a
    fresh build's at the loaded design; the multipliers, unscaled by the saved row scales and
    scaled by the fresh ones, make the loaded point the same KKT point (dual infeasibility
    grad f + J^T lam_g + lam_x as the converged solve's, below tol 1e-6; the saved scaled lam_g
    as is would not be), and the warm re-solve converges in a few iterations."""
    from gkflight.ocp.strategy import load_warm_start, save_solution
    problem, solution = reduced_cobra
    path = save_solution(tmp_path / "solution.npz", problem, solution)
    fresh = build_cobra(reduced_aircraft, REDUCED, compile_kernels=True)
    w, lam_x, lam_g = load_warm_start(path, fresh)
    ms = fresh.transcription
    assert ms.constraints_scaled and np.abs(ms.row_scale() / problem.transcription.row_scale() - 1).max() > 1e-3
    np.testing.assert_allclose(lam_g * ms.row_scale(), solution.lam_g * problem.transcription.row_scale(), rtol=1e-12)
    _, functions, _, _, _ = ms.nlp_problem()
    y = w / ms.nominal

    def dual_infeasibility(multipliers):
        jacobian = functions["jac_g"](y, [])[1]
        return float(np.abs(np.array(functions["grad_f"](y, [])[1]).ravel() + np.array(jacobian.T @ multipliers).ravel()
                            + lam_x).max())
    assert dual_infeasibility(lam_g) <= 1e-6 < dual_infeasibility(solution.lam_g)
    again = fresh.solve(w, lam_x=lam_x, lam_g=lam_g, warm_start=True)
    assert again.status == "Solve_Succeeded" and again.iterations <= 5
