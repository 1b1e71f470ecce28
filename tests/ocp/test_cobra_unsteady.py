"""Designing with the unsteady lifting line (``induced = "unsteady-lifting-line"``: the circulations
Gamma in the state, docs/ocp.md "The unsteady lifting line"): the reduced quasistatic aircraft
(4 + 4 wing, 2 tail, 2 fin strips), h = 10 ms, a short cobra (40 deg at 0.8 s, 1.5 s) with the
trimmed finish.

The design converges, carries one circulation of each mirror pair, replays in the simulator at its
h to 1e-8, ends at the step's fixed point with its circulations at rest (the steady lifting line's,
solved independently); a design file without circulations starts the problem with them rolled out
along its flight (here: the design's own, recovered to 1e-8), and the design's own file warm-starts
it at its KKT point and flies as a design; the spec designer builds the cobra's NLP, circulations
included.
"""
import numpy as np
import pytest

from gkflight.cases.paths import CASES_DIR, DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.cobra import CobraSpec, build_cobra
from gkflight.ocp.design import build_design
from gkflight.ocp.evaluation import design_metrics, design_schedule, resimulate, trim_finish_numbers
from gkflight.ocp.manoeuvre import ManoeuvreSpec, Terminal
from gkflight.ocp.design_reference import load_design
from gkflight.ocp.state_reduction import n_carried_rigid
from gkflight.ocp.strategy import load_warm_start, save_solution
from tests.helpers.cobra import assert_same_nlp

BAND = (13.0, 17.0)
SHORT = CobraSpec(h=0.01, steps_per_interval=10, horizon_s=1.5, pitch_time_s=0.8, pitch_target_deg=40.0,
                  terminal="trim", trim_speed_band_m_s=BAND)
CARRIED_CIRCULATIONS = [f"gamma:left_wing[{i}]" for i in range(4)] + ["gamma:horizontal_tail[0]",
                                                                      "gamma:carry_through[0]"]


@pytest.fixture(scope="module")
def aircraft():
    config = load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2).replace(induced="unsteady-lifting-line")
    return build_aircraft(config, aero="quasistatic", h=SHORT.h)


@pytest.fixture(scope="module")
def designed(aircraft):
    problem = build_cobra(aircraft, SHORT)
    return problem, problem.solve(max_iter=500)


@pytest.mark.slow
def test_reduced_design_converges_replays_and_finishes_with_its_circulations_at_rest(designed):
    problem, solution = designed
    assert solution.status == "Solve_Succeeded", solution.nlp.message
    names = problem.transcription.model.state_names
    assert [name for name in names if name.startswith("gamma:")] == CARRIED_CIRCULATIONS
    metrics = design_metrics(problem, solution)
    assert metrics["pitch_at_target_node_deg"] >= SHORT.pitch_target_deg - 1e-6
    ms = problem.transcription
    w = solution.y * ms.nominal
    assert np.all(w >= ms.lbw - 1e-8) and np.all(w <= ms.ubw + 1e-8)
    # the flight: the simulator's step at h from the start, circulations and all
    full = problem.full_states(solution.states)
    replay = resimulate(problem.aircraft, problem.x0, design_schedule(problem, solution), SHORT.horizon_s)
    assert np.abs(replay.states - full).max() <= 1e-8
    layout = problem.aircraft.state_layout
    gamma = full[:, layout.gamma]
    assert np.abs(gamma - gamma[0]).max() > 0.1                       # the circulations move
    # the finish: the step's fixed point, its circulations the steady lifting line's there
    finish = trim_finish_numbers(problem, solution)
    assert finish["fixed_point_residual"] <= 1e-9 and finish["max_abs_final_wing_rate_rad_s"] <= 1e-9
    assert BAND[0] - 1e-8 <= finish["speed_m_s"] <= BAND[1] + 1e-8
    c_end = solution.controls[-2]
    at_rest = np.array(problem.aircraft.p0_of_interval(full[-1], c_end, c_end)).ravel()
    np.testing.assert_allclose(gamma[-1], at_rest, rtol=0, atol=1e-8)
    assert np.abs(gamma[-1] - gamma[0]).max() > 1e-3                  # another trim than the start's


@pytest.mark.slow
def test_the_design_file_with_circulations_warm_starts_and_flies(designed, tmp_path):
    """solution.npz of the design (its carried circulations beside the rigid-body states) is the
    same KKT point for a fresh solve (converged in at most 2 iterations, the objective to 1e-8), and
    as a design file its states follow the aircraft's step with the duplicates rebuilt and its
    flight is its states (1e-8)."""
    problem, solution = designed
    path = save_solution(tmp_path / "solution.npz", problem, solution)
    with np.load(path) as data:
        assert data["states"].shape == (problem.transcription.K + 1, 7 + len(CARRIED_CIRCULATIONS))
    w, lam_x, lam_g = load_warm_start(path, problem)
    again = problem.solve(w, lam_x=lam_x, lam_g=lam_g, warm_start=True)
    assert again.status == "Solve_Succeeded" and again.iterations <= 2, again.iterations
    assert again.objective == pytest.approx(solution.objective, rel=1e-8)
    reference = load_design(problem.aircraft, path)
    assert np.abs(reference.states - problem.full_states(solution.states)).max() <= 1e-8


@pytest.mark.slow
def test_a_design_file_without_circulations_starts_with_them_rolled_out(designed, tmp_path):
    """The design saved without its circulations (its rigid-body states and controls alone, as a
    design of strip theory is) loads as a primal start whose circulations are rolled out along its
    flight: the design's own to 1e-8, with no multipliers (they are another model's)."""
    problem, solution = designed
    ms, layout = problem.transcription, problem.aircraft.state_layout
    names = ms.model.state_names
    rigid = [j for j, name in enumerate(names) if not name.startswith("gamma:")]
    assert len(rigid) == 7
    w = solution.y * ms.nominal
    states = solution.states[:, rigid]
    without = np.concatenate([states.ravel(), w[(ms.K + 1) * ms.model.n_x:]])
    path = tmp_path / "without.npz"
    np.savez_compressed(path, n_w=without.size, w=without, lam_x=np.zeros(without.size), lam_g=np.zeros(3),
                        states=states)
    loaded, lam_x, lam_g = load_warm_start(path, problem)
    assert lam_x is None and lam_g is None and layout.n_gamma == 13
    np.testing.assert_allclose(loaded, w, rtol=0, atol=1e-8)
    gamma = [j for j, name in enumerate(names) if name.startswith("gamma:")]
    flight = solution.states[:, gamma]
    assert np.abs(flight - flight[0]).max() > 0.1       # not at rest along the flight: a real roll-out


@pytest.mark.slow
def test_the_spec_designer_builds_the_cobras_nlp_with_circulations(aircraft):
    """The cobra spec with the trimmed finish on the aircraft with circulations: build_design gives
    build_cobra's NLP (rows, bounds and scales of the circulations, derivatives bitwise)."""
    spec = ManoeuvreSpec.load(CASES_DIR / "manoeuvres" / "cobra.toml").with_terminal(Terminal("trim", speed_m_s=BAND))
    cobra = build_cobra(aircraft, CobraSpec(terminal="trim", trim_speed_band_m_s=BAND))
    design = build_design(aircraft, spec)
    assert [n for n in design.transcription.model.state_names if n.startswith("gamma:")] == CARRIED_CIRCULATIONS
    assert_same_nlp(cobra, design)


def test_lifting_line_runs_start_from_the_lifting_line_designs_without_strip_continuation():
    """With the circulations in the state a design does not move across strip counts, so the GK
    design from the quasistatic one skips the strip continuation on any strip count (strip
    theory on the same 16 strips takes it), and a run's default warm start is the shipped
    lifting-line design of its model (cases/cobra/lifting_line_18/), not strip theory's."""
    from types import SimpleNamespace

    from gkflight.cases.paths import LIFTING_LINE_AIRCRAFT
    from gkflight.cases.studies.cobra import SHIPPED_GK_SOLUTION, SHIPPED_LIFTING_LINE_DIR, SHIPPED_SOLUTION, shipped_design
    from gkflight.ocp.strategy import gk_start_description
    config = load_aircraft(DEFAULT_AIRCRAFT).with_strips(6, 2, 2)
    descriptions = {induced: gk_start_description(SimpleNamespace(aircraft=build_aircraft(
        config.replace(induced=induced), aero="gk", h=0.01))) for induced in ("none", "unsteady-lifting-line")}
    assert "strip continuation" in descriptions["none"]
    assert "strip continuation" not in descriptions["unsteady-lifting-line"]
    lifting_line = load_aircraft(LIFTING_LINE_AIRCRAFT)
    assert shipped_design("quasistatic", lifting_line) == SHIPPED_LIFTING_LINE_DIR / "quasistatic_solution.npz"
    assert shipped_design("quasistatic", lifting_line).exists()
    assert shipped_design("gk", lifting_line).parent == SHIPPED_LIFTING_LINE_DIR
    default = load_aircraft(DEFAULT_AIRCRAFT)
    assert (shipped_design("quasistatic", default), shipped_design("gk", default)) == (SHIPPED_SOLUTION,
                                                                                       SHIPPED_GK_SOLUTION)


@pytest.mark.slow
def test_a_lifting_line_design_of_other_strips_starts_a_problem_with_its_flight(designed, tmp_path):
    """start_from_other_design (through load_warm_start): the reduced lifting-line design (4 + 4 /
    2 / 2 strips) starts the same cobra on 3 + 3 / 2 / 2 strips as a primal start with the design's
    rigid-body states and controls exactly, its circulations rolled out along them (their defect
    rows 0), without multipliers."""
    problem, solution = designed
    path = save_solution(tmp_path / "design.npz", problem, solution)
    config = problem.aircraft.config.with_strips(3, 2, 2)
    other = build_cobra(build_aircraft(config, aero="quasistatic", h=SHORT.h), SHORT)
    loaded = load_warm_start(path, other)
    assert loaded is not None and loaded[1] is None and loaded[2] is None
    w = loaded[0]
    ms, source = other.transcription, problem.transcription
    n_rigid = n_carried_rigid(other.aircraft.state_layout, other.kept_states)
    states = w[:ms.variables.n_state_values].reshape(-1, ms.model.n_x)
    np.testing.assert_array_equal(states[:, :n_rigid], solution.states[:, :n_rigid])
    controls = slice(source.variables.n_state_values, None)
    np.testing.assert_array_equal(w[states.size:], solution.y[controls] * source.nominal[controls])
    layout = other.aircraft.state_layout
    assert layout.n_gamma > 0
    parameter = other.model_parameter() or []      # quasistatic: no homotopy parameter
    ms.scale_constraints(w / ms.nominal, other.model_parameter())
    _, functions, _, _, names = ms.nlp_problem()
    g = np.array(functions["jac_g"](w / ms.nominal, parameter)[0]).ravel()
    gamma_rows = [i for i, name in enumerate(names) if name.startswith("dynamics") and ".gamma:" in name]
    assert gamma_rows and np.abs(g[gamma_rows]).max() <= 1e-9
