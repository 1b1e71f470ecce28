"""The GK cobra (ocp.cobra with GK states) at reduced size: 12 strips (40 at full size),
h = 10 ms, N = 35 x M = 10, from the quasistatic design.

CI: the delay scale lambda is the NLP parameter of one build, and its kernel is the defect of
an aircraft built with the scaled delays; refresh_separation zeroes the lag rows; a design of
other strips transfers (guess_from_design); the homotopy's halving, checkpoints and resume and
the two-phase solve's option sequence (stub problems); split derivative kernels (kernel_blocks)
give the unsplit derivatives and IPOPT iterations, and compile into one cached library; a
coarse design's multipliers carry over unscaled (duals_from_design).
Slow (``-m slow``; the quasistatic design alone takes about 90 iterations, the GK cobra from it
600 quasi-Newton + about 140 exact-Hessian iterations): the first homotopy steps converge
warm-started from each other; the quasistatic design flown with GK shows the seed's mechanism
(measured signs); the GK cobra (solve_two_phase) converges (tol 1e-6, constr_viol_tol 1e-10),
meets every requirement of the quasistatic one, keeps p in [0, 1], replays in the simulator at
the OCP's step to 1e-8, and flown at 1 ms through ``gkflight simulate`` passes 85 deg and
recovers; the shipped GK design (cases/cobra/gk_solution.npz, 12 strips) through
``run_cobra`` on the default aircraft; the full size cold by the strip continuation
(``run_cobra(fresh=True)``; benchmark: ``benchmarks/bench_cobra.py --aero gk --continuation 4,2,2``).
"""
import json
import math

import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.cobra import CobraSpec, build_cobra, delay_scaled_parameters
from gkflight.ocp.warm_start import guess_from_design, guess_from_quasistatic, refresh_separation
from gkflight.ocp.evaluation import design_metrics, design_schedule, resimulate
from gkflight.ocp.state_reduction import n_carried_rigid
from gkflight.ocp.strategy import solve_homotopy

from tests.helpers.cobra import check_design, check_flown_cobra_recovers, reduced_case_file

from gkflight.dynamics.aircraft import Aircraft

pytestmark = pytest.mark.skipif(not hasattr(Aircraft, "parametric"),
                                reason="the delay homotopy needs the aircraft's parametric step (issue 14 item 1)")

REDUCED = CobraSpec(h=0.01, steps_per_interval=10)
STRIPS = (4, 2, 2)
#: the problem of the shipped GK design (cases/cobra/gk_solution.json: 12 strips, the trimmed finish)
SHIPPED_GK_SPEC = CobraSpec(h=0.01, steps_per_interval=10, terminal="trim", trim_speed_band_m_s=(13.0, 17.0))


@pytest.fixture(scope="module")
def config():
    return load_aircraft(DEFAULT_AIRCRAFT).with_strips(*STRIPS)


@pytest.fixture(scope="module")
def quasistatic_cobra(config):
    problem = build_cobra(build_aircraft(config, aero="quasistatic", h=REDUCED.h), REDUCED)
    solution = problem.solve()
    assert solution.success, solution.nlp.message
    return problem, solution


@pytest.fixture(scope="module")
def gk_problem(config):
    return build_cobra(build_aircraft(config, aero="gk", h=REDUCED.h), REDUCED)


def carried_separation(problem) -> int:
    """How many GK states p the transcription carries (the state's tail; one of each mirror pair)."""
    return problem.transcription.model.n_x - n_carried_rigid(problem.aircraft.state_layout, problem.kept_states)


def perturbed_rollout(problem):
    """Variables off the dynamics: the trim rollout with random state and control offsets."""
    w = problem.initial_guess()
    rng = np.random.default_rng(11)
    return w * (1 + 0.02 * rng.standard_normal(w.size)) + 1e-3 * rng.standard_normal(w.size)


@pytest.mark.slow
def test_first_homotopy_steps_converge_warm_started(gk_problem, quasistatic_cobra):
    """lambda = 0.01 (cold, from the quasistatic design) then 0.1 (primal-dual warm start from it)
    through one build: both converge and meet every requirement (the design already moves: its
    pitch history differs from the quasistatic design's by up to 24 deg at lambda = 0.1)."""
    _, qs = quasistatic_cobra
    guess = guess_from_quasistatic(gk_problem, qs.states, qs.control_coefficients)
    solution, steps = solve_homotopy(gk_problem, guess, (0.01, 0.1), step_max_iter=100, max_halvings=0)
    assert [s.status for s in steps] == ["Solve_Succeeded"] * 2, steps
    assert len(gk_problem.transcription.solvers) == 2          # cold and warm option sets, one build
    np.testing.assert_array_equal(solution.model_parameter, [0.1])
    m = check_design(gk_problem, solution, REDUCED)
    assert m["max_pitch_deg"] >= 90.0


@pytest.mark.slow
def test_quasistatic_design_flown_with_gk_shows_the_seeds_mechanism(quasistatic_cobra, tmp_path):
    """The seed's finding, as measured here (docs/ocp.md): the quasistatic design flown with GK
    keeps the wingtip separated (p < 0.5) longer after the pitch peak (delayed reattachment) and
    ends lower than flown quasistatic; it also pitches up less (the lag delays the separation the
    quasistatic design relies on at the top)."""
    from gkflight.cases.studies.cobra import CobraResult, quasistatic_design_flown_with_gk
    problem, solution = quasistatic_cobra
    comparison = quasistatic_design_flown_with_gk(CobraResult({}, {}, problem, solution, None, None), tmp_path)
    flown = comparison["flights"]["quasistatic_design"]
    assert flown["gk"]["failed"] is None and flown["quasistatic"]["failed"] is None
    difference = comparison["quasistatic_design_gk_minus_quasistatic"]
    assert difference["tip_time_p_below_half_after_peak_s"] > 0.0         # GK longer (seed: longer)
    assert difference["final_altitude_difference_m"] < -0.5                # GK lower (seed: lower)
    assert difference["max_pitch_difference_deg"] < -5.0                   # and it pitches up less
    assert (tmp_path / "gk_vs_quasistatic.png").is_file() and (tmp_path / "side_views.png").is_file()


@pytest.fixture(scope="module")
def gk_cobra(gk_problem, quasistatic_cobra):
    """The GK cobra from the quasistatic design at the real delays: quasi-Newton, then the exact
    Hessian (solve_two_phase; measured at 12 strips: 600 + 141 iterations, docs/ocp.md)."""
    from gkflight.ocp.strategy import solve_two_phase
    _, qs = quasistatic_cobra
    guess = guess_from_quasistatic(gk_problem, qs.states, qs.control_coefficients)
    solution, steps = solve_two_phase(gk_problem, guess)
    return solution, steps, guess


def test_delay_scale_is_the_aircraft_with_scaled_delays(gk_problem, config):
    """The homotopy's kernel at lambda = 1 is the aircraft's own (baked) defect, and at lambda =
    0.4 it is the defect of an aircraft built with t1, t2 of every surface times 0.4 (same
    numbers to 1e-12); only the delays change: the kinematic rows do not move."""
    problem = gk_problem
    aircraft, ms = problem.aircraft, problem.transcription
    w = perturbed_rollout(problem)
    n_x = ms.model.n_x
    X = w[:(ms.K + 1) * n_x].reshape(ms.K + 1, n_x)
    C = ms.node_controls(w[(ms.K + 1) * n_x:])
    R = ms.model.residual_function()
    full = problem.full_states(X)
    kept = list(problem.kept_states)
    layout = aircraft.parameter_layout
    slow = build_aircraft(layout.apply_to(config, delay_scaled_parameters(aircraft, 0.4)), aero="gk", h=REDUCED.h)
    for k in (5, 118, 240):
        for scale, baked_aircraft in ((1.0, aircraft), (0.4, slow)):
            baked = np.array(baked_aircraft.defect(full[k], full[k + 1], C[k], C[k + 1], C[k + 2])).ravel()[kept]
            ours = np.array(R(X[k], X[k + 1], C[k], C[k + 1], C[k + 2], scale)).ravel()
            np.testing.assert_allclose(ours, baked, rtol=0, atol=1e-12 * max(1.0, np.abs(baked).max()))
        one = np.array(R(X[k], X[k + 1], C[k], C[k + 1], C[k + 2], 1.0)).ravel()
        np.testing.assert_array_equal(ours[:4], one[:4])          # kinematics (r_north, r_down, q0, q2)
        n_p = carried_separation(problem)
        assert np.abs(ours[-n_p:] - one[-n_p:]).max() > 1e-6
    scaled = delay_scaled_parameters(aircraft, 0.25)
    for surface in ("left_wing", "right_wing", "horizontal_tail", "vertical_tail"):
        for name in ("t1", "t2"):
            i = layout.index(f"{surface}.{name}")
            assert scaled[i] == pytest.approx(0.25 * layout.nominal[i], rel=1e-15)


def test_refreshed_separation_zeroes_the_lag_rows(gk_problem):
    """refresh_separation makes the p rows of every step's defect exactly zero (<= 1e-13) at any
    delay scale, leaving the rigid-body states untouched."""
    problem = gk_problem
    ms = problem.transcription
    w = perturbed_rollout(problem)
    n_x, n_p = ms.model.n_x, carried_separation(problem)
    assert n_p == 7                                   # 12 strips: 4 + 1 + 2 carried
    R = ms.model.residual_function().map(ms.K)
    for scale in (0.05, 1.0):
        fresh = refresh_separation(problem, w, scale)
        X = fresh[:(ms.K + 1) * n_x].reshape(ms.K + 1, n_x)
        C = ms.node_controls(fresh[(ms.K + 1) * n_x:])
        rows = np.array(R(X[:-1].T, X[1:].T, C[:ms.K].T, C[1:ms.K + 1].T, C[2:ms.K + 2].T, scale))
        assert np.abs(rows[n_x - n_p:]).max() <= 1e-13
        np.testing.assert_array_equal(X[:, :n_x - n_p], w[:(ms.K + 1) * n_x].reshape(ms.K + 1, n_x)[:, :n_x - n_p])


def test_design_of_other_strips_transfers_with_its_lag_rolled_out(gk_problem, config):
    """guess_from_design: a GK design of another strip count (here 2, 1, 1) becomes a start of
    this problem (4, 2, 2) with the same rigid-body states and controls and this problem's p
    rolled out along them: every step's lag rows exactly 0, p in [0, 1], and its momentum rows
    those of the rigid trajectory (not of the coarse design's p)."""
    coarse = build_cobra(build_aircraft(config.with_strips(2, 1, 1), aero="gk", h=REDUCED.h), REDUCED)
    w_coarse = perturbed_rollout(coarse)
    cms, ms = coarse.transcription, gk_problem.transcription
    n_coarse, n_x, n_p = cms.model.n_x, ms.model.n_x, carried_separation(gk_problem)
    states = w_coarse[:(cms.K + 1) * n_coarse].reshape(cms.K + 1, n_coarse)
    parameters = w_coarse[(cms.K + 1) * n_coarse:]
    w = guess_from_design(gk_problem, states, parameters, 1.0)
    X = w[:(ms.K + 1) * n_x].reshape(ms.K + 1, n_x)
    np.testing.assert_array_equal(X[:, :n_x - n_p], states[:, :n_x - n_p])
    np.testing.assert_array_equal(w[(ms.K + 1) * n_x:], parameters)
    C = ms.node_controls(parameters)
    rows = np.array(ms.model.residual_function().map(ms.K)(X[:-1].T, X[1:].T, C[:ms.K].T, C[1:ms.K + 1].T,
                                                             C[2:ms.K + 2].T, 1.0))
    assert np.abs(rows[n_x - n_p:]).max() <= 1e-13
    assert X[:, n_x - n_p:].min() >= 0.0 and X[:, n_x - n_p:].max() <= 1.0
    np.testing.assert_array_equal(X[0, n_x - n_p:], gk_problem.x0[list(gk_problem.kept_states)][n_x - n_p:])  # trim's p
    with pytest.raises(ValueError, match="longitudinal rigid-body states"):
        guess_from_design(gk_problem, states[:, :3], parameters)


@pytest.mark.slow
def test_gk_cobra_converges_from_the_quasistatic_design(gk_problem, gk_cobra):
    """tol 1e-6, constr_viol_tol 1e-10, Solve_Succeeded at lambda = 1; every requirement of the
    quasistatic cobra; p in [0, 1]; the wing separates and reattaches."""
    solution, steps, _ = gk_cobra
    assert steps[-1].status == "Solve_Succeeded" and steps[-1].delay_scale == 1.0, steps
    assert solution.success and solution.status == "Solve_Succeeded", solution.nlp.message
    np.testing.assert_array_equal(solution.model_parameter, [1.0])
    m = check_design(gk_problem, solution, REDUCED)
    assert m["max_pitch_deg"] >= 90.0
    assert solution.max_defect < 1e-9
    p = gk_problem.full_states(solution.states)[:, gk_problem.aircraft.state_layout.p]   # every strip's
    assert p.min() >= -1e-8 and p.max() <= 1 + 1e-8                        # bounds [0, 1]
    assert p.min() < 0.2 and p.max() > 0.99                                 # the wing separates and reattaches


@pytest.mark.slow
def test_gk_design_replays_in_the_simulator(gk_problem, gk_cobra):
    """The simulator flying the design's schedule at the OCP's h (GK, baked delays) is the OCP's
    trajectory: one model, one step."""
    solution = gk_cobra[0]
    replay = resimulate(gk_problem.aircraft, gk_problem.x0, design_schedule(gk_problem, solution),
                        REDUCED.horizon_s)
    assert np.abs(replay.states - gk_problem.full_states(solution.states)).max() <= 1e-8


@pytest.fixture(scope="module")
def gk_study(quasistatic_cobra, gk_problem, gk_cobra, tmp_path_factory):
    """gkflight cobra --aero gk on the reduced case, warm-started from the solved fixtures."""
    from gkflight.cases.cli import main
    from gkflight.cases.studies.cobra import save_solution
    tmp_path = tmp_path_factory.mktemp("gk_study")
    qs_problem, qs_solution = quasistatic_cobra
    case = reduced_case_file(tmp_path)
    qs_warm = save_solution(tmp_path / "qs.npz", qs_problem, qs_solution)
    gk_warm = save_solution(tmp_path / "gk.npz", gk_problem, gk_cobra[0])
    out = tmp_path / "cobra_gk"
    assert main(["cobra", "--aero", "gk", "--out", str(out), "--aircraft", str(case), "--warm-start", str(gk_warm),
                 "--quasistatic-warm-start", str(qs_warm), "--quiet"]) == 0
    return case, out, json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_cli_gk_cobra_writes_the_design_and_the_comparison(gk_study):
    """summary.json holds the GK design (converged warm in a few iterations, replaying to 1e-8),
    the comparison numbers of both designs flown with both models, and the spectral fraction;
    the figures and flights are written."""
    _, out, summary = gk_study
    assert summary["converged"] and summary["iterations"] <= 10 and summary["aero"] == "gk"
    assert summary["resimulation_error"]["ocp_h"] <= 1e-8
    flights = summary["comparison"]["flights"]
    for design in ("quasistatic_design", "gk_design"):
        for model in ("gk", "quasistatic"):
            row = flights[design][model]
            assert row["failed"] is None, (design, model, row["failed"])
            for key in ("max_pitch_deg", "altitude_change_m", "final_speed_m_s", "tip_time_p_below_half_s"):
                assert math.isfinite(row[key]), (design, model, key)
    assert 0.0 <= summary["spectrum"]["fraction_above_limit_conservative"] <= 1.0
    for name in ("schedule.csv", "quasistatic_schedule.csv", "gk_vs_quasistatic.png", "wingtip_alpha_spectrum.png",
                 "side_views.png", "flight_quasistatic_design_gk_1ms.npz", "flight_gk_design_quasistatic_1ms.npz",
                 "replay.html", "replay_designs.html"):
        assert (out / name).exists(), name


@pytest.mark.slow
def test_gk_design_flown_with_gk_at_1ms_passes_85_deg_and_recovers(gk_study, tmp_path):
    """gkflight simulate --aero gk flies the GK design's schedule.csv at 1 ms from its own trim:
    it passes 85 deg and recovers (final pitch within 10 deg of trim, flight path above -10 deg);
    it is the flight the study reports."""
    case, out, summary = gk_study
    max_pitch = check_flown_cobra_recovers(case, out / "schedule.csv", "gk", tmp_path / "fly")
    assert summary["comparison"]["flights"]["gk_design"]["gk"]["max_pitch_deg"] == pytest.approx(max_pitch, abs=1e-9)


@pytest.mark.slow
def test_full_size_gk_cobra_meets_the_acceptance(tmp_path):
    """Issue 11 at full size (40 strips, h = 10 ms, N = 35 x M = 10), cold: the strip continuation
    from the quasistatic design (itself from the shipped solution): solve_two_phase at 12 strips,
    then the exact Hessian at 40 from that design and its multipliers, compiled split kernels
    (about 15 min with an empty kernel cache, docs/ocp.md)."""
    from gkflight.cases.studies.cobra import run_cobra
    summary = run_cobra(tmp_path, aero="gk", fresh=True).summary
    assert summary["converged"] and summary["solver_status"] == "Solve_Succeeded"
    assert "strip continuation" in summary["start"] and summary["design_strips"] == [15, 6, 4]
    assert summary["kernels_compiled"] and summary["max_defect"] < 1e-9
    assert summary["pitch_at_target_node_deg"] >= 90.0 - 1e-6
    assert summary["resimulation_error"]["ocp_h"] <= 1e-8
    flown = summary["resimulation_1ms"]
    assert flown["max_pitch_deg"] >= 85.0
    assert abs(flown["final_pitch_minus_trim_deg"]) <= 10.0 and flown["final_flight_path_deg"] > -10.0


def test_split_kernels_give_the_same_derivatives_and_iterations(gk_problem):
    """kernel_blocks: the dynamics' Jacobian in row blocks and the Hessian in column blocks of its
    upper triangle (forward over reverse), each its own SX Function: the scattered jac_g and
    hess_lag of the 12-strip GK cobra equal the unsplit kernels' to round-off at a point off the
    dynamics with random multipliers, on the same sparsity; re-converged primal-dual from the
    shipped GK design on its own problem (the trimmed finish), both take the same IPOPT iterations
    to the same solution (1e-10)."""
    from gkflight.cases.studies.cobra import SHIPPED_GK_SOLUTION, load_warm_start
    whole = build_cobra(gk_problem.aircraft, SHIPPED_GK_SPEC)   # own builds: the row scaling is set here
    split = build_cobra(gk_problem.aircraft, SHIPPED_GK_SPEC, kernel_blocks=4)
    group = split.transcription.groups[0]
    assert len(group.jacobian_pieces) >= 3 and len(group.hessian_pieces) >= 3
    assert all(piece.mirror for piece in group.hessian_pieces)
    assert max(group.kernel_sizes["hessian_blocks"]) < 0.5 * group.kernel_sizes["hessian"]
    w = perturbed_rollout(gk_problem)
    values = []
    for problem in (whole, split):
        ms = problem.transcription
        y = w / ms.nominal
        ms.scale_constraints(y, [1.0])
        _, functions, _, _, _ = ms.nlp_problem()
        lam = np.random.default_rng(5).standard_normal(functions["jac_g"].size1_out(0))
        values.append((functions["jac_g"](y, [0.7])[1], functions["hess_lag"](y, [0.7], 0.3, lam)))
    for a, b in zip(*values):
        assert a.sparsity() == b.sparsity()
        a, b = np.array(a.nonzeros()), np.array(b.nonzeros())
        assert np.abs(a).max() > 0
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-13 * np.abs(a).max())
    runs = []
    for problem in (whole, split):
        problem.transcription.reset_constraint_scaling()     # rows scaled at the shipped design, as a fresh build
        guess, lam_x, lam_g = load_warm_start(SHIPPED_GK_SOLUTION, problem)
        assert lam_g is not None                              # primal-dual: the design's own rows
        runs.append(problem.solve(guess, lam_x=lam_x, lam_g=lam_g, warm_start=True))
    assert runs[0].success and runs[1].success and runs[0].iterations == runs[1].iterations >= 2
    scale = np.abs(runs[0].y).max()
    np.testing.assert_allclose(runs[1].y, runs[0].y, rtol=0, atol=1e-10 * scale)


def test_split_kernels_compile_into_one_library(tmp_path, monkeypatch):
    """compile_kernels with kernel_blocks: every block its own C unit (gcc -O0 by default), at most
    $GKFLIGHT_COMPILE_JOBS at a time, linked into one cached library whose externals give the SX
    blocks' numbers; a second build loads it from the cache."""
    import casadi as ca
    from gkflight.ocp.transcription import ControlChannel, MultipleShooting, StepModel
    monkeypatch.setenv("GKFLIGHT_CACHE", str(tmp_path))
    monkeypatch.setenv("GKFLIGHT_COMPILE_JOBS", "1")
    h = 0.05
    x, xn = ca.SX.sym("x", 3), ca.SX.sym("x_next", 3)
    cs = [ca.SX.sym(n, 1) for n in ("cp", "c", "cn")]
    res = ca.vertcat(xn[0] - x[0] - h * xn[1], xn[1] - x[1] - h * (ca.sin(xn[0]) * xn[2] + cs[1][0] ** 2),
                     xn[2] - x[2] - h * ca.cos(x[1] * xn[2]) * cs[2][0])
    model = StepModel(3, 1, h, residual=ca.Function("R", [x, xn, *cs], [res]))

    def build(compiled):
        return MultipleShooting(model, [ControlChannel("u", (0,))], [0.0], 4, 3, x_initial=[0.1, 0.2, 0.3],
                                objective=lambda v: ca.sumsqr(v.state(12)), kernel_blocks=3,
                                compile_kernels=compiled)
    plain, compiled = build(False), build(True)
    assert compiled.compile_time_s > 0 and len(list(tmp_path.glob("dynamics_kernels_*.so"))) == 1
    pieces = compiled.groups[0].jacobian_pieces + compiled.groups[0].hessian_pieces
    assert len(pieces) >= 4 and all(p.stage.class_name() == "External" for p in pieces)
    y = np.random.default_rng(2).normal(size=plain.n_w)
    out = []
    for ms in (plain, compiled):
        ms.scale_constraints(y)
        _, functions, _, _, _ = ms.nlp_problem()
        lam = np.linspace(-1, 1, functions["jac_g"].size1_out(0))
        out.append([np.array(functions["jac_g"](y, [])[1].nonzeros()),
                    np.array(functions["hess_lag"](y, [], 0.5, lam).nonzeros())])
    for a, b in zip(*out):
        assert np.abs(a).max() > 0
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-14 * np.abs(a).max())
    import json
    record = json.loads(next(tmp_path.glob("dynamics_kernels_*.so.sha256")).read_text())
    assert record["flags"] == [["-O0"]] * len(pieces)
    again = build(True)
    assert len(list(tmp_path.glob("dynamics_kernels_*.so"))) == 1 and again.compile_time_s < 10


def test_multipliers_of_a_design_of_other_strips_carry_over_unscaled(gk_problem, config):
    """duals_from_design (the strip continuation's warm start): from the shipped 12-strip GK
    design's multipliers (its trimmed finish) onto a 4-strip cobra of that finish: every carried
    row's unscaled multiplier (scaled multiplier x row scale) equals the source's (rigid-body
    defect rows of every step, pitch target, the trimmed finish's rigid-body and control rows,
    by name), the separation rows get 0 (the defect's and the fixed point's, also where a strip
    name, such as left_wing[0], is in both); the bound multipliers of the rigid-body states and
    of the controls are the source's, those of p 0."""
    from types import SimpleNamespace
    from gkflight.cases.studies.cobra import SHIPPED_GK_SOLUTION, load_warm_start
    from gkflight.ocp.warm_start import duals_from_design
    source = build_cobra(gk_problem.aircraft, SHIPPED_GK_SPEC)   # the shipped design's problem
    w, lam_x, lam_g = load_warm_start(SHIPPED_GK_SOLUTION, source)
    assert lam_g is not None and np.abs(lam_g).max() > 0
    source.transcription.scale_constraints(w / source.transcription.nominal, [1.0])
    n_x = source.transcription.model.n_x
    design = SimpleNamespace(lam_x=lam_x, lam_g=lam_g, states=w[:(source.transcription.K + 1) * n_x].reshape(-1, n_x),
                             control_coefficients=w[(source.transcription.K + 1) * n_x:])
    target = build_cobra(build_aircraft(config.with_strips(1, 1, 1), aero="gk", h=REDUCED.h), SHIPPED_GK_SPEC)
    guess = guess_from_design(target, design.states, design.control_coefficients)
    tx, tg = duals_from_design(target, guess, source, design)
    ms, K = target.transcription, target.transcription.K
    m = ms.model.n_x
    n_rigid = n_carried_rigid(target.aircraft.state_layout, target.kept_states)
    assert n_rigid == n_carried_rigid(gk_problem.aircraft.state_layout, gk_problem.kept_states) == 7 and m < n_x
    def unscaled(t, lam):
        scale = np.concatenate([g.row_scale for g in t.groups] + [np.ones(len(t.extra_names))])
        return lam * scale
    src, ours = unscaled(source.transcription, lam_g), unscaled(ms, tg)
    rows_src, rows_ours = src[:K * n_x].reshape(K, n_x), ours[:K * m].reshape(K, m)
    assert np.abs(rows_src[:, :n_rigid]).max() > 0
    np.testing.assert_allclose(rows_ours[:, :n_rigid], rows_src[:, :n_rigid], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(rows_ours[:, n_rigid:], 0.0)
    n_node = sum(g.n_s * g.n_r for g in ms.groups[1:])             # the pitch target
    assert n_node == sum(g.n_s * g.n_r for g in source.transcription.groups[1:]) > 0
    np.testing.assert_allclose(ours[K * m:K * m + n_node], src[K * n_x:K * n_x + n_node], rtol=1e-12, atol=0)
    by_name = dict(zip(source.transcription.extra_names, src[K * n_x + n_node:]))
    separation = [name for name in ms.extra_names if ".p:" in name]
    shared = [name for name in separation if name in by_name]
    assert len(separation) == 2 and shared      # 1 + 1 wing strips (one carried), 1 tail; the fin's is left out
    for name, value in zip(ms.extra_names, ours[K * m + n_node:]):
        assert value == 0.0 if name in separation else abs(value - by_name[name]) <= 1e-12 * abs(by_name[name]), name
    assert np.abs([by_name[name] for name in ms.extra_names if name not in separation]).max() > 0
    assert not np.allclose(ms.groups[0].row_scale[:n_rigid], source.transcription.groups[0].row_scale[:n_rigid])
    bounds_src, bounds_ours = lam_x[:(K + 1) * n_x].reshape(K + 1, n_x), tx[:(K + 1) * m].reshape(K + 1, m)
    np.testing.assert_array_equal(bounds_ours[:, :n_rigid], bounds_src[:, :n_rigid])
    np.testing.assert_array_equal(bounds_ours[:, n_rigid:], 0.0)
    np.testing.assert_array_equal(tx[(K + 1) * m:], lam_x[(K + 1) * n_x:])


class _FakeSolution:
    def __init__(self, scale, success):
        self.success, self.status = success, "Solve_Succeeded" if success else "Maximum_Iterations_Exceeded"
        self.iterations, self.solve_time_s, self.max_defect = 3, 0.1, 0.0
        self.y, self.lam_x, self.lam_g, self.scale = np.full(2, scale), None, None, scale


class _FakeProblem:
    """solve_homotopy's view of a problem: solves converge only for steps of lambda <= 0.25."""
    delay_homotopy = True
    spec = CobraSpec(homotopy_scales=(0.1, 0.6, 1.0))

    class transcription:
        nominal = np.ones(2)

    def __init__(self):
        self.calls = []

    def solve(self, start, lam_x=None, lam_g=None, warm_start=False, delay_scale=None, **options):
        previous = float(start[0]) if warm_start else 0.0
        self.calls.append((delay_scale, warm_start))
        return _FakeSolution(delay_scale, delay_scale - previous <= 0.25 + 1e-12)


def test_homotopy_halves_failed_steps_checkpoints_and_resumes():
    """Step halving between the last converged scale and its target, a checkpoint after every
    solve (failed tries too), and a resumed run starting warm after the converged scale."""
    problem, saved = _FakeProblem(), []
    solution, steps = solve_homotopy(problem, np.zeros(2), checkpoint=lambda step, sol: saved.append(step.delay_scale))
    assert solution.success and solution.scale == 1.0
    assert [s.delay_scale for s in steps] == [0.1, 0.6, 0.35, 0.6, 1.0, 0.8, 1.0]
    assert saved == [s.delay_scale for s in steps]
    resumed = _FakeProblem()
    solution, steps = solve_homotopy(resumed, None, (0.6, 0.85, 1.0), resume=_FakeSolution(0.6, True))
    assert solution.success and [s.delay_scale for s in steps] == [0.85, 1.0]
    assert resumed.calls == [(0.85, True), (1.0, True)]
    with pytest.raises(ValueError, match="converged"):
        solve_homotopy(_FakeProblem(), None, (0.6, 1.0), resume=_FakeSolution(0.6, False))
    solution, steps = solve_homotopy(_FakeProblem(), np.zeros(2), (0.1, 1.0), max_halvings=1)
    assert not solution.success and [s.delay_scale for s in steps] == [0.1, 1.0, 0.55]


def test_two_phase_solve_is_quasi_newton_then_exact_hessian_warm_started():
    """solve_two_phase: the first IPOPT run with the limited-memory Hessian from the guess, the
    second with the exact Hessian (no hessian_approximation), warm-started primal-dual from the
    first's solution at its last barrier parameter; both recorded and checkpointed."""
    from types import SimpleNamespace
    from gkflight.ocp.strategy import solve_two_phase
    calls, saved = [], []

    class Problem:
        delay_homotopy = True

        def solve(self, start, **options):
            calls.append((start, options))
            solution = _FakeSolution(options["delay_scale"], len(calls) == 2)
            solution.nlp = SimpleNamespace(stats={"iterations": {"mu": [1e-2, 3e-5]}})
            return solution
    solution, steps = solve_two_phase(Problem(), "guess", quasi_newton_iter=7, max_iter=9,
                                      checkpoint=lambda step, sol: saved.append(sol))
    assert solution.success and [s.status for s in steps] == ["Maximum_Iterations_Exceeded", "Solve_Succeeded"]
    (start1, first), (start2, second) = calls
    assert start1 == "guess" and first["hessian_approximation"] == "limited-memory" and first["max_iter"] == 7
    assert start2 is saved[0] and second["warm_start"] and "hessian_approximation" not in second
    assert second["mu_init"] == 3e-5 and second["max_iter"] == 9 and second["delay_scale"] == 1.0


def check_design_run(result) -> None:
    """A run_cobra result meets the issue's acceptance: the design's requirements (check_design),
    pitch 90 deg at the target node, defects below 1e-9, replayed at the OCP's h to 1e-8, and
    flown at 1 ms with GK it passes 85 deg and recovers (final pitch within 10 deg of trim,
    flight path above -10 deg)."""
    summary = result.summary
    m = check_design(result.problem, result.solution, result.problem.spec)
    assert m["pitch_at_target_node_deg"] >= 90.0 - 1e-6 and summary["max_defect"] < 1e-9
    assert summary["resimulation_error"]["ocp_h"] <= 1e-8
    flown = summary["resimulation_1ms"]
    assert flown["failed"] is None and flown["max_pitch_deg"] >= 85.0
    assert abs(flown["final_pitch_minus_trim_deg"]) <= 10.0 and flown["final_flight_path_deg"] > -10.0


@pytest.mark.slow
def test_shipped_gk_design_meets_the_acceptance_flown_on_the_full_aircraft(tmp_path):
    """cases/cobra/gk_solution.npz (designed at 12 strips, docs/ocp.md) through run_cobra on the
    default aircraft: re-converged warm (Solve_Succeeded, tol 1e-6, constr_viol_tol 1e-10) at its
    own strips; pitch target, final state and bounds; replayed at the OCP's h to 1e-8; flown at
    1 ms on the 40-strip aircraft with GK: passes 85 deg and recovers; both designs flown with
    both models, every comparison number finite."""
    from gkflight.cases.studies.cobra import SHIPPED_GK_SOLUTION, run_cobra, saved_strips
    assert saved_strips(SHIPPED_GK_SOLUTION) == STRIPS
    result = run_cobra(tmp_path / "gk", aero="gk")
    summary = result.summary
    assert summary["converged"] and summary["solver_status"] == "Solve_Succeeded" and summary["iterations"] <= 20
    assert summary["design_strips"] == list(STRIPS) and summary["flown_strips"] == [15, 6, 4]
    check_design_run(result)
    for design in ("quasistatic_design", "gk_design"):
        for model in ("gk", "quasistatic"):
            row = summary["comparison"]["flights"][design][model]
            assert row["failed"] is None and math.isfinite(row["tip_time_p_below_half_s"]), (design, model)
    assert 0.0 <= summary["spectrum"]["fraction_above_limit_conservative"] <= 1.0
