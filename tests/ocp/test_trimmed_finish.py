"""The cobra's trimmed finish (CobraSpec(terminal="trim")): the last node is the step's fixed
point at the last node's controls, held (wing rates 0), level at a speed in the band.

CI size: the reduced quasistatic cobra (12 strips, h = 10 ms, N = 35 x M = 10).  Slow: the
shipped trimmed designs flown at 1 ms with the last controls held for the 3 s hold, open loop
and closed loop with the tracker (docs/tracking.md).
"""

import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.cobra import TRIM_THROTTLE_MARGIN, CobraSpec, build_cobra, longitudinal_model
from gkflight.ocp.evaluation import design_metrics, fixed_point_residual, trim_finish_numbers
from gkflight.ocp.fixed_point import fixed_point_rows
from gkflight.ocp.trim import trim
from tests.helpers.cobra import fly_design_with_hold, reduced_quasistatic_aircraft, replay_and_rest

BAND = (13.0, 17.0)
REDUCED = CobraSpec(h=0.01, steps_per_interval=10, terminal="trim", trim_speed_band_m_s=BAND)
SHIPPED = {"quasistatic": "quasistatic_solution.npz", "gk": "gk_solution.npz", "gk40": "gk_solution_40.npz"}
MODEL = {"quasistatic": "quasistatic", "gk": "gk", "gk40": "gk"}


@pytest.fixture(scope="module")
def reduced_aircraft():
    return reduced_quasistatic_aircraft(REDUCED.h)


@pytest.fixture(scope="module")
def trimmed_cobra(reduced_aircraft):
    problem = build_cobra(reduced_aircraft, REDUCED, compile_kernels=True)
    return problem, problem.solve(max_iter=1000)


def test_passing_finish_is_unchanged_by_the_option():
    """The default spec records no trimmed-finish field (summary.json as before) and builds the
    passing finish's four rows."""
    assert "terminal" not in CobraSpec().as_dict() and "trim_speed_band_m_s" not in CobraSpec().as_dict()
    assert CobraSpec(terminal="trim", trim_speed_band_m_s=BAND).as_dict()["trim_speed_band_m_s"] == BAND
    for bad in (None, (17.0, 13.0), (0.0, 5.0)):
        with pytest.raises(ValueError, match="trim_speed_band_m_s"):
            CobraSpec(terminal="trim", trim_speed_band_m_s=bad)
    with pytest.raises(ValueError, match="terminal"):
        CobraSpec(terminal="trimmed")


def test_fixed_point_rows_vanish_exactly_at_a_trim_and_are_independent(reduced_aircraft):
    """At an ocp.trim operating point (any wing angles) the rows are round-off; a pitch rate or
    a speed change off the trim makes them non-zero; their Jacobian in (x, c) has full row rank
    (no redundant row for IPOPT)."""
    aircraft = reduced_aircraft
    model, kept = longitudinal_model(aircraft)
    rows = fixed_point_rows(aircraft, model, kept)
    fixed = {f"{j}_{s}": a for j, a in (("sweep", 0.2), ("dihedral", -0.05), ("incidence", 0.1)) for s in ("left", "right")}
    op = trim(aircraft, 14.0, fixed=fixed)
    x, c = op.state[list(kept)], op.control
    r = np.concatenate([np.array(v, float).ravel() for v in rows.call([x, c])])
    assert np.abs(r).max() <= 1e-10
    assert fixed_point_residual(aircraft, op.state, c) <= 1e-11
    names = [aircraft.state_layout.names[i] for i in kept]
    for name, delta in (("omega_y", 0.01), ("v_north", 0.1)):
        moved = x.copy()
        moved[names.index(name)] += delta
        off = np.concatenate([np.array(v, float).ravel() for v in rows.call([moved, c])])
        assert np.abs(off).max() > 1e-5, name
    xs, cs = rows.mx_in()
    jac = np.array(ca_jacobian(rows, xs, cs)(x, c), float)
    assert np.linalg.matrix_rank(jac, tol=1e-9 * np.abs(jac).max()) == jac.shape[0]


def ca_jacobian(rows, xs, cs):
    import casadi as ca
    out = ca.vertcat(*rows.call([xs, cs]))
    return ca.Function("rows_jacobian", [xs, cs], [ca.jacobian(out, ca.vertcat(xs, cs))])


def test_trimmed_finish_ends_at_the_steps_fixed_point(trimmed_cobra):
    """The design's last node is the fixed point of the simulator's step at the last node's
    controls held (residual <= 1e-9), its wing rates are 0 and its wing angles the start
    trim's, it flies level at a speed in the band with the throttle inside its margin, and the
    pitch target holds."""
    problem, solution = trimmed_cobra
    assert solution.success and solution.status == "Solve_Succeeded", solution.nlp.message
    numbers = trim_finish_numbers(problem, solution)
    assert numbers["fixed_point_residual"] <= 1e-9
    assert numbers["max_abs_final_wing_rate_rad_s"] <= 1e-9
    c_end, c_after = solution.controls[-2], solution.controls[-1]      # nodes K and K + 1 (held)
    np.testing.assert_allclose(c_after, c_end, rtol=0, atol=1e-9)
    assert abs(numbers["flight_path_deg"]) <= 1e-6
    assert BAND[0] - 1e-8 <= numbers["speed_m_s"] <= BAND[1] + 1e-8
    assert TRIM_THROTTLE_MARGIN - 1e-8 <= c_end[CONTROLS.throttle] <= 1 - TRIM_THROTTLE_MARGIN + 1e-8
    np.testing.assert_allclose(c_end[CONTROLS.angles], problem.trim_control[CONTROLS.angles], rtol=0, atol=1e-9)
    metrics = design_metrics(problem, solution)
    assert metrics["pitch_at_target_node_deg"] >= REDUCED.pitch_target_deg - 1e-6
    assert abs(metrics["final_pitch_rate_rad_s"]) <= 1e-9
    assert solution.max_defect <= 1e-8


def _hold_flights(aero: str, closed: bool):
    """The shipped trimmed design ``aero`` (a key of SHIPPED) flown at 1 ms on its own aircraft
    (its strips), open loop and (``closed``) tracked: the hold's numbers."""
    from gkflight.cases.studies.cobra import SHIPPED_SOLUTION
    from gkflight.ocp.strategy import saved_strips
    path = SHIPPED_SOLUTION.with_name(SHIPPED[aero])
    config = load_aircraft(DEFAULT_AIRCRAFT).with_strips(*saved_strips(path))
    return fly_design_with_hold(config, path, MODEL[aero], REDUCED, closed)[1]


@pytest.mark.slow
@pytest.mark.parametrize("aero", sorted(SHIPPED))
def test_shipped_trimmed_design_holds_level_open_loop(aero):
    """Flown nominally at 1 ms with the last controls held for 3 s, pitch and flight path stay
    within 5 deg of the design's level trim."""
    hold = _hold_flights(aero, closed=False)["open"]
    assert hold["max_pitch_deviation_deg"] <= 5.0, hold
    assert hold["max_flight_path_deviation_deg"] <= 5.0, hold


@pytest.mark.slow
@pytest.mark.parametrize("aero", sorted(SHIPPED))
def test_shipped_trimmed_design_holds_level_closed_loop(aero):
    """The same flight with the tracker (time-varying LQR, then the LQR of the final trim):
    within 2 deg of level in pitch and flight path through the hold."""
    hold = _hold_flights(aero, closed=True)["closed"]
    assert hold["max_pitch_deviation_deg"] <= 2.0, hold
    assert hold["max_flight_path_deviation_deg"] <= 2.0, hold


def _finish_rows_along_the_dynamics(problem, w):
    """(names, matrix): the pitch target's and the trimmed finish's active rows as functions of
    the free control coefficients through the dynamics (d rows/du + d rows/dx dx/du, dx/du =
    -D_x^-1 D_u of the defect rows, node 0 fixed), each row normalised."""
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla
    ms = problem.transcription
    y = w / ms.nominal
    ms.scale_constraints(y, problem.model_parameter())
    _, functions, lbg, ubg, names = ms.nlp_problem()
    g, jacobian = functions["jac_g"](y, problem.model_parameter())
    g, jacobian = np.array(g).ravel(), sps.csc_matrix(jacobian.sparse())
    n_x, n_states, n_defect = ms.model.n_x, ms.variables.n_state_values, ms.K * ms.model.n_x
    low, high = ms.lbw / ms.nominal, ms.ubw / ms.nominal
    assert np.all(low[:n_x] == high[:n_x])                                    # node 0 fixed
    free = np.arange(n_states, ms.n_w)
    free = free[(low[free] < high[free]) & (y[free] - low[free] > 1e-7) & (high[free] - y[free] > 1e-7)]
    states = np.arange(n_x, n_states)
    dx_du = -spla.splu(jacobian[:n_defect][:, states].tocsc()).solve(jacobian[:n_defect][:, free].toarray())
    active = (np.abs(g - lbg) < 1e-8) | (np.abs(g - ubg) < 1e-8)
    rows = [i for i, name in enumerate(names) if active[i] and (name.startswith("trim_") or name.startswith("pitch"))]
    matrix = jacobian[rows][:, states] @ dx_du + jacobian[rows][:, free].toarray()
    norms = np.linalg.norm(matrix, axis=1)
    return [names[i] for i in rows], matrix / np.where(norms > 1e-12 * norms.max(), norms, np.inf)[:, None]


def test_trimmed_finish_rows_are_independent_along_the_dynamics():
    """LICQ of the trimmed finish: at the shipped 12-strip GK design (cases/cobra/gk_solution.npz),
    the pitch target's and the finish's active rows, as functions of the free control
    coefficients through the dynamics, have full rank (smallest singular value of the normalised
    rows above 1e-6).  Without it IPOPT's KKT matrix is singular and its multipliers for those
    rows undetermined.  The fin's p rows are left out (SIDESLIP_SEPARATION: in symmetric flight
    its p keeps the start trim's value along every trajectory, so as functions of the controls
    they vanish); the mirror duplicates' repeated rows are gone with their states."""
    from gkflight.cases.studies.cobra import SHIPPED_GK_SOLUTION
    from gkflight.ocp.fixed_point import SIDESLIP_SEPARATION
    from gkflight.ocp.state_reduction import separation_mirrors
    from gkflight.ocp.strategy import load_warm_start
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=REDUCED.h)
    problem = build_cobra(aircraft, REDUCED)
    w, _, _ = load_warm_start(SHIPPED_GK_SOLUTION, problem)      # saved with every p: mapped onto the carried ones
    names, matrix = _finish_rows_along_the_dynamics(problem, w)
    carried = aircraft.n_strips - len(separation_mirrors(aircraft.state_layout))
    fin = sum(name.startswith(SIDESLIP_SEPARATION) for name in aircraft.state_layout.names)
    assert carried == 7 and fin == 2
    assert sum(name.startswith("trim_fixed_point.p:") for name in names) == carried - fin
    singular = np.linalg.svd(matrix, compute_uv=False)
    assert singular.min() > 1e-6, f"{np.sum(singular < 1e-12)} of {len(names)} rows dependent"


def test_aerodynamic_rows_are_spread_over_each_surface_side():
    """aerodynamic_row_states: a side keeps at most P_ROWS_PER_SIDE p and GAMMA_ROWS_PER_SIDE Gamma
    rows, at both ends and evenly between; the same strips on the left and right wings; a surface
    that is its own mirror, carried whole, keeps the mirror images of the strips chosen on one
    side; never the fin's p; the carry-through's one circulation."""
    from gkflight.cases.paths import LIFTING_LINE_AIRCRAFT
    from gkflight.ocp.fixed_point import (GAMMA_ROWS_PER_SIDE, P_ROWS_PER_SIDE, SIDESLIP_SEPARATION,
                                          aerodynamic_row_states)
    aircraft = build_aircraft(load_aircraft(LIFTING_LINE_AIRCRAFT).with_strips(15, 14, 4), aero="gk", h=0.01)
    layout = aircraft.state_layout
    _, kept = longitudinal_model(aircraft)

    def strips(rows, group):
        return [int(name[name.index("[") + 1:-1]) for name in rows if name.startswith(f"{group}[")]
    symmetric = aerodynamic_row_states(layout, [layout.names[i] for i in kept])
    whole = aerodynamic_row_states(layout, list(layout.names))
    for kind, per_side in (("p", P_ROWS_PER_SIDE), ("gamma", GAMMA_ROWS_PER_SIDE)):
        wing = strips(symmetric, f"{kind}:left_wing")
        assert len(wing) == per_side and wing[0] == 0 and wing[-1] == 14
        assert max(np.diff(wing)) - min(np.diff(wing)) <= 1                  # evenly spaced
        assert len(strips(symmetric, f"{kind}:horizontal_tail")) == per_side
        assert not strips(symmetric, f"{kind}:right_wing")
        assert strips(whole, f"{kind}:right_wing") == strips(whole, f"{kind}:left_wing") == wing
        tail = strips(whole, f"{kind}:horizontal_tail")                    # 14 strips, 7 a side
        assert len(tail) == 2 * per_side and sorted(13 - j for j in tail) == tail
    assert strips(symmetric, "gamma:carry_through") == [0]
    assert not any(name.startswith(SIDESLIP_SEPARATION) for name in symmetric + whole)
    small = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=0.01).state_layout
    assert len(aerodynamic_row_states(small, list(small.names))) == 2 * 4 + 2          # all but the fin's


@pytest.mark.slow
def test_forty_strip_finish_rows_are_independent_along_the_dynamics(monkeypatch):
    """The LICQ of the 40-strip trimmed GK cobra, at the shipped design: with every wing strip's
    p row the normalised rows are dependent to round-off (the reason for P_ROWS_PER_SIDE), with
    the rows of aerodynamic_row_states they are independent (smallest singular value above 1e-7)."""
    import gkflight.ocp.fixed_point as fixed_point
    from gkflight.cases.studies.cobra import SHIPPED_SOLUTION
    from gkflight.ocp.strategy import load_warm_start
    path = SHIPPED_SOLUTION.with_name(SHIPPED["gk40"])
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(15, 6, 4), aero="gk", h=REDUCED.h)
    smallest, rule = {}, fixed_point.P_ROWS_PER_SIDE
    for per_side in (rule, 15):
        monkeypatch.setattr(fixed_point, "P_ROWS_PER_SIDE", per_side)
        problem = build_cobra(aircraft, REDUCED)
        w, _, _ = load_warm_start(path, problem)
        names, matrix = _finish_rows_along_the_dynamics(problem, w)
        assert sum(".p:left_wing" in name for name in names) == min(per_side, 15)
        smallest[per_side] = np.linalg.svd(matrix, compute_uv=False).min()
    assert smallest[15] < 1e-8 < 1e-7 < smallest[rule], smallest


@pytest.mark.slow
def test_shipped_forty_strip_gk_design_converged_and_finishes_at_rest():
    """cases/cobra/gk_solution_40.npz: Solve_Succeeded; the simulator replays it at h to 1e-8;
    its last node is the step's fixed point over every state (the p of the strips without rows
    too) within the spec's tolerance."""
    from gkflight.cases.studies.cobra import SHIPPED_SOLUTION
    path = SHIPPED_SOLUTION.with_name(SHIPPED["gk40"])
    with np.load(path) as data:
        assert str(data["status"]) == "Solve_Succeeded"
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(15, 6, 4), aero="gk", h=REDUCED.h)
    _, replay, rest = replay_and_rest(aircraft, path)
    assert replay <= 1e-8
    assert rest <= REDUCED.trim_fixed_point_tol

def test_multipliers_of_rows_a_problem_leaves_out_are_dropped_by_name(monkeypatch, tmp_path):
    """A design saved with more p rows than the problem's (P_ROWS_PER_SIDE) warm-starts it: each
    row the problem keeps gets its saved multiplier (the file names its rows), the others' are
    dropped; the states' bounds' multipliers as saved."""
    from types import SimpleNamespace
    import gkflight.ocp.fixed_point as fixed_point
    from gkflight.ocp.strategy import load_warm_start, save_solution
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=REDUCED.h)
    problems = {}
    for per_side in (4, 2):
        monkeypatch.setattr(fixed_point, "P_ROWS_PER_SIDE", per_side)
        problems[per_side] = build_cobra(aircraft, REDUCED)
    rich, lean = problems[4].transcription, problems[2].transcription
    w = problems[4].initial_guess()
    for ms in (rich, lean):
        ms.scale_constraints(w / ms.nominal, problems[4].model_parameter())
    rng = np.random.default_rng(0)
    n_g = rich.solver().n_g
    saved = SimpleNamespace(y=w / rich.nominal, lam_x=rng.normal(size=rich.n_w), lam_g=rng.normal(size=n_g),
                            states=np.zeros((2, 2)), controls=np.zeros((2, 2)), status="test", model_parameter=[1.0])
    path = save_solution(tmp_path / "rich.npz", problems[4], saved)
    _, lam_x, lam_g = load_warm_start(path, problems[2])
    assert lam_g is not None and lam_g.size == lean.solver().n_g == n_g - 2
    np.testing.assert_array_equal(lam_x, saved.lam_x)
    rows = {name: saved.lam_g[n_g - len(rich.extra_names) + j] for j, name in enumerate(rich.extra_names)}
    extra = lam_g[lam_g.size - len(lean.extra_names):]
    np.testing.assert_allclose(extra, [rows[name] for name in lean.extra_names], rtol=1e-12, atol=0)
    n_dynamics = n_g - len(rich.extra_names)
    np.testing.assert_allclose(lam_g[:n_dynamics] * lean.row_scale()[:n_dynamics],
                               saved.lam_g[:n_dynamics] * rich.row_scale()[:n_dynamics], rtol=1e-12, atol=0)
