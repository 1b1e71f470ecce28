"""The manoeuvre designer (ocp.design): a spec's NLP.

* Today's cobra spec (cases/manoeuvres/cobra.toml) gives build_cobra's NLP: the same row names,
  bounds, and bitwise the same objective, constraints, Jacobian and Lagrangian Hessian at a
  point, and from the trim rollout the same solution to 1e-10 (reduced aircraft; the trimmed
  finish and the full-size aircraft slow).
* The quantities and event rows agree with independent formulas (Euler angles of a quaternion
  built from them; a heading band across +-180 deg is smooth and holds exactly there).
* The path loads: at a trim the load factor is cos(pitch), and the two hinge forces balance the
  fuselage's own loads (its weight, the tail, fuselage drag and thrust); mirror-symmetric.
* Specs the designer cannot build are refused naming the key.
"""
import math

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import CASES_DIR
from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aircraft import CONTROLS
from gkflight.dynamics.layouts import BASE_STATE_NAMES
from gkflight.ocp.cobra import CobraSpec, build_cobra
from gkflight.ocp.design import build_design
from gkflight.ocp.state_reduction import state_embedding
from gkflight.ocp.design_loads import hinge_force_function, load_factor_function, wing_interval
from gkflight.ocp.design_quantities import event_rows, quantity_function
from gkflight.ocp.manoeuvre import Event, ManoeuvreSpec, Terminal
from gkflight.ocp.spec_file import SpecError
from gkflight.ocp.trim import level_flight_start
from tests.helpers.cobra import assert_same_nlp, reduced_quasistatic_aircraft

MANOEUVRES = CASES_DIR / "manoeuvres"
COBRA = MANOEUVRES / "cobra.toml"
TRIM_BAND = (13.0, 17.0)


@pytest.fixture(scope="module")
def aircraft():
    return reduced_quasistatic_aircraft()


def _pair(aircraft, trimmed: bool, **build):
    spec = ManoeuvreSpec.load(COBRA)
    if trimmed:
        return (build_cobra(aircraft, CobraSpec(terminal="trim", trim_speed_band_m_s=TRIM_BAND), **build),
                build_design(aircraft, spec.with_terminal(Terminal("trim", speed_m_s=TRIM_BAND)), **build))
    return build_cobra(aircraft, CobraSpec(), **build), build_design(aircraft, spec, **build)


def assert_same_solution(cobra, design):
    solved_a, solved_b = cobra.solve(), design.solve()
    assert solved_a.status == solved_b.status == "Solve_Succeeded"
    assert solved_a.iterations == solved_b.iterations
    np.testing.assert_allclose(solved_b.y, solved_a.y, rtol=0, atol=1e-10)
    assert abs(solved_b.objective - solved_a.objective) <= 1e-10


def test_cobra_spec_gives_the_cobra_nlp_and_its_solution(aircraft):
    cobra, design = _pair(aircraft, False, compile_kernels=True)
    assert_same_nlp(cobra, design)
    assert_same_solution(cobra, design)


def test_cobra_spec_with_the_trimmed_finish_gives_that_nlp(aircraft):
    assert_same_nlp(*_pair(aircraft, True))


@pytest.mark.slow
def test_cobra_spec_with_the_trimmed_finish_gives_its_solution(aircraft):
    assert_same_solution(*_pair(aircraft, True, compile_kernels=True))


@pytest.mark.slow
def test_cobra_spec_gives_the_full_size_cobra_nlp_and_solution():
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.dynamics.aircraft import build_aircraft
    full = build_aircraft(DEFAULT_AIRCRAFT, aero="quasistatic", h=0.01)
    cobra, design = _pair(full, False, compile_kernels=True)
    assert_same_nlp(cobra, design)
    assert_same_solution(cobra, design)


def _random_state(seed=1):
    rng = np.random.default_rng(seed)
    yaw, pitch, roll = rng.uniform(-2.5, 2.5), rng.uniform(-1.2, 1.2), rng.uniform(-2.5, 2.5)
    x = np.zeros(len(BASE_STATE_NAMES))
    x[[BASE_STATE_NAMES.index(n) for n in ("q0", "q1", "q2", "q3")]] = quat.from_euler(yaw, pitch, roll)
    x[[BASE_STATE_NAMES.index(n) for n in ("v_north", "v_east", "v_down")]] = rng.normal(0, 8, 3)
    x[[BASE_STATE_NAMES.index(n) for n in ("r_north", "r_east", "r_down")]] = rng.normal(0, 20, 3)
    return x, (yaw, pitch, roll)


def test_quantities_agree_with_independent_formulas():
    x, (yaw, pitch, roll) = _random_state()
    value = lambda name: float(quantity_function(name)(x))   # noqa: E731
    assert value("heading") == pytest.approx(math.degrees(yaw), abs=1e-10)
    assert value("pitch") == pytest.approx(math.degrees(pitch), abs=1e-10)
    assert value("roll") == pytest.approx(math.degrees(roll), abs=1e-10)
    v = x[[BASE_STATE_NAMES.index(n) for n in ("v_north", "v_east", "v_down")]]
    body = np.asarray(quat.rotate_inverse(x[[BASE_STATE_NAMES.index(n) for n in ("q0", "q1", "q2", "q3")]], v))
    assert value("alpha") == pytest.approx(math.degrees(math.atan2(body[2], body[0])), abs=1e-10)
    assert value("sideslip") == pytest.approx(math.degrees(math.asin(body[1] / np.linalg.norm(v))), abs=1e-10)
    assert value("track") == pytest.approx(math.degrees(math.atan2(v[1], v[0])), abs=1e-10)
    assert value("speed") == pytest.approx(np.linalg.norm(v), abs=1e-12)
    assert value("altitude") == -x[BASE_STATE_NAMES.index("r_down")]
    # symmetric pitch beyond 90 deg: 2 atan2(q2, q0)
    q = quat.from_euler(0.0, math.radians(120.0), 0.0)
    x_up = np.zeros(len(BASE_STATE_NAMES))
    x_up[[BASE_STATE_NAMES.index(n) for n in ("q0", "q1", "q2", "q3")]] = q
    assert float(quantity_function("pitch", True)(x_up)) == pytest.approx(120.0, abs=1e-10)


@pytest.mark.parametrize("heading_deg, holds", [(180.0, True), (-177.0, True), (176.0, True), (170.0, False),
                                                (0.0, False)])
def test_heading_band_across_180_deg_is_imposed_on_the_direction(heading_deg, holds):
    event = Event("reversed", "heading", time_s=1.0, target=180.0, tolerance=5.0)
    x = ca.SX.sym("x", len(BASE_STATE_NAMES))
    rows, low, high = event_rows(event, x, symmetric=False)
    value = np.zeros(len(BASE_STATE_NAMES))
    value[[BASE_STATE_NAMES.index(n) for n in ("q0", "q1", "q2", "q3")]] = quat.from_euler(
        math.radians(heading_deg), 0.3, -0.2)
    g = np.array(ca.Function("rows", [x], [rows])(value)).ravel()
    inside = bool(np.all(g >= np.asarray(low) - 1e-12) and np.all(g <= np.asarray(high) + 1e-12))
    assert inside == holds
    jac = np.array(ca.Function("row_jacobian", [x], [ca.jacobian(rows, x)])(value))
    assert np.all(np.isfinite(jac))


def test_load_factor_and_hinge_forces_at_a_trim(aircraft):
    x0, c = level_flight_start(aircraft, 15.0)
    layout, multibody = aircraft.state_layout, aircraft.multibody
    pitch = float(quat.symmetric_pitch(x0[layout.q]))
    assert float(load_factor_function(aircraft)(x0, c, c)) == pytest.approx(math.cos(pitch), abs=1e-9)
    x1 = x0.copy()                     # the trim's next state: the position advanced by h v
    x1[layout.r] += aircraft.h * x0[layout.v]
    squared = np.array(hinge_force_function(aircraft)(x0, x1, c, c, c)).ravel()
    assert squared[0] == pytest.approx(squared[1], rel=1e-12)       # mirror symmetry
    down = np.eye(3)[quat.DOWN] * multibody.gravity
    hinges, wing_forces = [], []
    for j, wing in enumerate(multibody.wings):
        u, force = (np.array(ca.evalf(value)).ravel() for value in wing_interval(aircraft, j, ca.DM(x0), ca.DM(c), ca.DM(c)))
        np.testing.assert_allclose(u, x0[layout.v], rtol=0, atol=1e-12)   # the wing moves with O
        hinges.append(-force - wing.component.mass * down)                # Newton's law, no acceleration
        wing_forces.append(force)
        assert np.linalg.norm(hinges[-1]) ** 2 == pytest.approx(squared[j], rel=1e-10)
    np.testing.assert_allclose(hinges[0] * [1, -1, 1], hinges[1], rtol=0, atol=1e-12)
    # the fuselage's Newton law: the hinges carry it, sum H = F_rest + m_f g (F_rest: the aircraft's
    # non-gravitational force, aircraft.interval, less the wings')
    total = np.asarray(quat.rotate(x0[layout.q], np.array(aircraft.interval(x=x0, c_prev=c, c=c)["force_body"])
                                   .ravel()))
    rest = total - sum(wing_forces)
    np.testing.assert_allclose(sum(hinges), rest + multibody.body.mass * down, rtol=0, atol=1e-8)
    assert 0 < squared[0] < (multibody.total_mass * multibody.gravity) ** 2


def test_embedding_of_the_symmetric_state_puts_zeros_in_the_lateral_entries(aircraft):
    layout = aircraft.state_layout
    kept = tuple(i for i in range(layout.size) if layout.names[i] not in ("r_east", "q1", "q3", "v_east",
                                                                          "omega_x", "omega_z"))
    x = np.arange(1.0, len(kept) + 1)
    full = np.array(ca.evalf(state_embedding(layout, kept)(ca.DM(x)))).ravel()
    assert np.all(full[[layout.index(n) for n in ("r_east", "q1", "q3")]] == 0)
    np.testing.assert_array_equal(full[list(kept)], x)


@pytest.mark.parametrize("edit, key", [
    (lambda t: t["time"].update(free_final_time=True, horizon_min_s=3.0, horizon_max_s=4.0), "time.free_final_time"),
    (lambda t: t["events"][0].update(time_s=0.0), "events[0].time_s"),
    (lambda t: t["start"].update(flight_path_deg=5.0), "start.flight_path_deg"),
])
def test_specs_the_designer_cannot_build_are_refused_by_key(aircraft, edit, key):
    table = ManoeuvreSpec.load(COBRA).as_table()
    edit(table)
    with pytest.raises(SpecError) as error:
        build_design(aircraft, ManoeuvreSpec.from_table(table, "edited.toml"))
    assert error.value.key == key and "edited.toml" in str(error.value)


def test_asymmetric_spec_carries_every_state_and_its_rudder(aircraft):
    spec = ManoeuvreSpec.load(MANOEUVRES / "heading_reversal.toml")
    problem = build_design(aircraft, spec)
    ms = problem.transcription
    assert ms.model.n_x == aircraft.state_layout.size
    assert [ch.name for ch in ms.channels] == list(spec.controls)
    rudder = next(ch for ch in ms.channels if ch.name == "rudder")
    assert rudder.targets == (CONTROLS.rudder,)
    left = next(ch for ch in ms.channels if ch.name == "sweep_left")
    assert left.targets == (CONTROLS.index("sweep_left"),) and left.rate_targets == (CONTROLS.index("sweep_left_rate"),)
    _, _, _, _, names = ms.nlp_problem()
    assert any(n.startswith("hinge_force[step") for n in names)
    assert any(n.startswith("trim_fixed_point.q_tangent_z") for n in names)
    assert problem.event_steps["high_alpha"] == (80, 90, 100, 110, 120, 130, 140, 150, 160)


def test_gk_spec_carries_the_separation_and_the_delay_scale():
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.airframe import load_aircraft
    from gkflight.ocp.cobra import SEPARATION_BOUND_MARGIN
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(2, 1, 1), aero="gk", h=0.01)
    problem = build_design(aircraft, ManoeuvreSpec.load(MANOEUVRES / "perch.toml"))
    ms = problem.transcription
    assert problem.delay_homotopy and ms.n_model_parameters == 1
    p = [j for j, name in enumerate(ms.model.state_names) if name.startswith("p:")]
    assert len(p) == aircraft.n_strips - 2 == 4     # symmetric: the right wing's 2 are the left wing's
    second = [ms.model.n_x + j for j in p]          # the first state is the fixed start
    assert np.all(ms.lbw[second] == -SEPARATION_BOUND_MARGIN) and np.all(ms.ubw[second] == 1 + SEPARATION_BOUND_MARGIN)
    w = problem.initial_guess()
    assert np.all(np.isfinite(w))


def test_asymmetric_gk_trim_leaves_out_the_degenerate_fin_separation_rows():
    """With every state carried, the fixed point's row p = p0(alpha) of a vertical-tail strip has,
    at a level trim (no sideslip), a gradient in that p alone (p0 stationary at the fin's
    alpha = 0), so with the step's own row of that p it is degenerate: it is left out, and the
    rows kept vanish at the trim and have full row rank in (x, c)."""
    import casadi as ca
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.airframe import load_aircraft
    from gkflight.ocp.cobra import shooting_model
    from gkflight.ocp.fixed_point import SIDESLIP_SEPARATION, fixed_point_rows
    from gkflight.ocp.trim import level_flight_start
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(2, 1, 1), aero="gk", h=0.01)
    model, kept = shooting_model(aircraft, True, lateral=True)
    names = [aircraft.state_layout.names[i] for i in kept]
    x0, trim = level_flight_start(aircraft, 13.0, altitude=100.0)
    x, c = x0[list(kept)], np.asarray(trim, float)
    rows = fixed_point_rows(aircraft, model, kept, True)
    fin = [name for name in names if name.startswith(SIDESLIP_SEPARATION)]
    assert fin and not any(name in rows.name_out() for name in fin)
    assert sum(name.startswith("p:") for name in rows.name_out()) == aircraft.n_strips - len(fin)
    xs, cs = ca.SX.sym("x", model.n_x), ca.SX.sym("c", model.n_c)
    kept_rows = ca.vertcat(*rows.call([xs, cs]))
    r = np.concatenate([np.array(v, float).ravel() for v in rows.call([x, c])])
    assert np.abs(r).max() <= 1e-10
    jac = np.array(ca.Function("j", [xs, cs], [ca.jacobian(kept_rows, ca.vertcat(xs, cs))])(x, c), float)
    assert np.linalg.matrix_rank(jac, tol=1e-9 * np.abs(jac).max()) == jac.shape[0]
    # the left-out row: the step's residual of the fin's p at the fixed point, a gradient in its p alone
    shift = ca.SX.zeros(model.n_x)
    for r_name, v_name in (("r_north", "v_north"), ("r_east", "v_east"), ("r_down", "v_down")):
        shift[names.index(r_name)] = aircraft.h * xs[names.index(v_name)]
    residual = model.residual(xs, xs + shift, cs, cs, cs, 1.0)
    for name in fin:
        j = names.index(name)
        gradient = np.array(ca.Function("g", [xs, cs], [ca.jacobian(residual[j], xs)])(x, c), float).ravel()
        assert abs(gradient[j]) > 0.1 and np.abs(np.delete(gradient, j)).max() <= 1e-12 * abs(gradient[j]), name
