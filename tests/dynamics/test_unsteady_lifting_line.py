"""The unsteady lifting line (``induced = "unsteady-lifting-line"``, docs/aero_extensions.md): the
circulations Gamma_{k-1/2} in the state (``gamma:`` group), relaxed toward their Kutta-Joukowski value
1/2 U c c_l(alpha_eff) with tau = circulation_lag b / U by an explicit exponential step.  Its fixed
point is the steady lifting line's trim; the step converges in h at the order of its discretisation;
symmetric flight stays exactly symmetric; trim and linearisation see the Gamma modes; the 40-strip
pitch-up that the steady lifting line cannot fly past the stall flies to its end; bad input is named."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import CIRCULATION_LAG, load_aircraft
from gkflight.ocp.trim import trim

BASE = load_aircraft(DEFAULT_AIRCRAFT)
UNSTEADY = BASE.replace(induced="unsteady-lifting-line")
SMALL = (6, 4, 2)


@pytest.fixture(scope="module")
def built():
    """(aero) -> (unsteady, steady) aircraft with few strips, built once."""
    cache = {}

    def get(aero):
        if aero not in cache:
            cache[aero] = tuple(build_aircraft(BASE.with_strips(*SMALL).replace(induced=induced), aero=aero)
                                for induced in ("unsteady-lifting-line", "lifting-line"))
        return cache[aero]

    return get


def time_constants(aircraft, airspeed):
    """tau = circulation_lag b / U of every horseshoe at ``airspeed`` (the strips, then the carry-through)."""
    chords = np.concatenate([s.chord_m for s in aircraft.strips] + [[aircraft.config.wing.root_chord_m]])
    return aircraft.config.circulation_lag * 0.5 * chords / airspeed


@pytest.mark.parametrize("aero", ["quasistatic", "gk"])
def test_fixed_point_of_the_step_is_the_steady_lifting_lines_trim(built, aero):
    """Trimmed at 15 m/s: the unsteady aircraft's trim (its p and Gamma at rest: the steady
    circulation solve) equals the steady lifting line's to 1e-9 in every shared entry, and the
    unsteady step leaves it in place (the relaxed Gamma, p and velocities of the next interval)."""
    unsteady, steady = built(aero)
    layout = unsteady.state_layout
    assert layout.n_gamma == unsteady.n_strips + 1 and unsteady.step_residual.n_extra == 0
    assert layout.names[layout.gamma][-1] == "gamma:carry_through[0]"
    op, reference = trim(unsteady, 15.0), trim(steady, 15.0)
    assert op.residual < 1e-12 and reference.residual < 1e-12
    shared = slice(0, steady.state_layout.size)
    np.testing.assert_allclose(op.state[shared], reference.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(op.control, reference.control, rtol=0, atol=1e-9)
    for name in ("pitch", "throttle", "elevator"):
        assert abs(op.values[name] - reference.values[name]) < 1e-9
    x, c = op.state, op.control
    x_next = np.array(unsteady.step(x, c, c, c)[0]).ravel()
    np.testing.assert_allclose(x_next[layout.gk], x[layout.gk], rtol=0, atol=1e-12)
    np.testing.assert_allclose(x_next[layout.v], x[layout.v], rtol=0, atol=1e-10)
    gamma = x[layout.gamma]
    assert np.all(gamma[: 2 * SMALL[0]] > 0.1)  # the wings lift
    # the same loads as the steady lifting line's solved interval
    a, b = unsteady.interval(x, c, c), steady.interval(reference.state, c, c)
    for k in (2, 3):
        np.testing.assert_allclose(np.array(a[k]).ravel(), np.array(b[k]).ravel(), rtol=0, atol=1e-9)
    # the parametric step (nominal parameters, still air) is the baked one, away from rest too
    moved = x.copy()
    moved[layout.gamma] *= 0.9
    calm = np.zeros(3)
    baked = np.array(unsteady.step(moved, c, c, c)[0]).ravel()
    parametric = np.array(unsteady.parametric.step(moved, c, c, c, unsteady.parameters(), calm, calm)[0]).ravel()
    np.testing.assert_allclose(parametric, baked, rtol=0, atol=1e-12)
    assert np.max(np.abs(baked[layout.gamma] - moved[layout.gamma])) > 1e-4


def relaxed_state(aircraft, scale=0.5):
    """Level trim at 15 m/s with every circulation scaled by ``scale`` (the flow relaxes back)."""
    op = trim(aircraft, 15.0)
    x = op.state.copy()
    x[aircraft.state_layout.gamma] *= scale
    return x, op.control


def test_the_relaxation_converges_at_first_order_in_h():
    """Quasistatic, 4/2/2 strips, level trim with the circulations halved: the state at T = 24 ms
    (the circulations relax with tau of a few ms, the body starts to pitch) at h = 1, 1/2, 1/4 ms
    against h = 1/16 ms.  The step is explicit and first order in Gamma (the target at the start of
    the step, the preconditioner I + O(h); the state's Gamma_{k-1/2} is staggered by h/2): the errors
    halve with h (measured: Gamma 1.62e-3, 7.8e-4, 3.4e-4 m^2/s; omega 1.23e-3, 5.9e-4, 2.5e-4 rad/s)."""
    config = BASE.with_strips(4, 2, 2).replace(induced="unsteady-lifting-line")
    duration = 0.024
    finals = {}
    for h in (1e-3, 5e-4, 2.5e-4, 6.25e-5):
        aircraft = build_aircraft(config, aero="quasistatic", h=h)
        x0, c = relaxed_state(aircraft)
        n = int(round(duration / h))
        out = sim.rollout_aircraft(aircraft, x0, np.tile(c, (n + 3, 1)), n, kernel="reference")
        finals[h] = out.states[-1]
    layout = aircraft.state_layout
    fine = finals[6.25e-5]
    errors = [np.max(np.abs(finals[h][layout.gamma] - fine[layout.gamma])) for h in (1e-3, 5e-4, 2.5e-4)]
    rates = [np.max(np.abs(finals[h][layout.omega] - fine[layout.omega])) for h in (1e-3, 5e-4, 2.5e-4)]
    gamma_change = np.max(np.abs(fine[layout.gamma] - x0[layout.gamma]))
    assert errors[0] > 1e-4 * gamma_change  # a real relaxation, resolved
    # first order against a reference of h/16 of the coarsest: e(h) - e(h_ref) ~ h - h_ref, so the
    # ratios of successive errors are 15/7 and 7/3 (a second-order step would give 255/63 and 63/15)
    for values in (errors, rates):
        ratios = [coarse / finer for coarse, finer in zip(values, values[1:])]
        np.testing.assert_allclose(ratios, [15 / 7, 7 / 3], rtol=0.05, err_msg=str(values))


def circulation_block(aircraft, speed):
    """(the step's dGamma_{k+1/2}/dGamma_{k-1/2} at the level trim at ``speed``, its preconditioner P)."""
    from gkflight.dynamics.aero_model import AeroModel

    op = trim(aircraft, speed)
    x, c = op.state, op.control
    xs = ca.MX.sym("x", x.size)
    jacobian = ca.Function("J", [xs], [ca.jacobian(aircraft.step(xs, c, c, c)[0], xs)])(x).full()
    rows = np.arange(x.size)[aircraft.state_layout.gamma]
    model = AeroModel(aircraft.config, aircraft.strips, "quasistatic", aircraft.h)
    return jacobian[np.ix_(rows, rows)], model.circulation_preconditioner


def spectral_radius(matrix) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


@pytest.mark.parametrize("strips", [SMALL, pytest.param(None, marks=pytest.mark.slow)], ids=["6-4-2", "40"])
def test_the_circulation_step_is_stable_at_the_designers_h(strips):
    """Quasistatic, h = 10 ms, level trims at 11, 15 and 22 m/s: the circulations' map across a step
    (their block of the step's Jacobian) has spectral radius < 1 with the preconditioner, and the
    spanwise modes of the induced flow make the unpreconditioned map P = I (its block
    I - P^-1 (I - J)) unstable at 15 and 22 m/s (measured at 6/4/2 strips: 0.74, 0.66, 0.53 against
    0.69, 1.21, 2.03; at 40 strips 0.74, 0.66, 0.53 against 3.22, 4.58, 6.64)."""
    config = UNSTEADY if strips is None else UNSTEADY.with_strips(*strips)
    aircraft = build_aircraft(config, aero="quasistatic", h=0.01)
    for speed in (11.0, 15.0, 22.0):
        block, preconditioner = circulation_block(aircraft, speed)
        assert spectral_radius(block) < 0.8, speed
        explicit = np.eye(len(block)) - np.linalg.solve(preconditioner, np.eye(len(block)) - block)
        if speed > 12.0:
            assert spectral_radius(explicit) > 1.1, speed


def test_symmetric_flight_stays_exactly_symmetric():
    """Default aircraft (40 strips), GK, wings at sweep 20, dihedral 10, incidence 5 deg, pitch 6 deg,
    circulations at rest: the interval has no side force, rolling or yawing moment beyond round-off,
    and 20 steps keep the lateral velocity and rates zero and the circulations mirrored (wings
    equal, the tail reversed, the fin's zero)."""
    aircraft = build_aircraft(UNSTEADY, aero="gk")
    layout = aircraft.state_layout
    c = CONTROLS.symmetric(throttle=0.2, elevator=-0.05, sweep=math.radians(20), dihedral=math.radians(10),
                           incidence=math.radians(5))
    pitch = math.radians(6.0)
    x = aircraft.initial_state(position=(0.0, 0.0, -100.0), velocity=(15.0, 0.0, 0.0), control=c,
                               attitude=(math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0))
    x[layout.gamma] *= 0.8  # away from rest: the circulations relax
    out = aircraft.interval(x, c, c)
    force, torque = np.array(out[2]).ravel(), np.array(out[3]).ravel()
    assert abs(force[2]) > 10.0
    assert abs(force[1]) <= 1e-12 * abs(force[2]) and abs(torque[0]) <= 1e-12 * abs(force[2]), (force, torque)
    assert abs(torque[2]) <= 1e-12 * abs(force[2]), torque
    out = sim.rollout_aircraft(aircraft, x, np.tile(c, (23, 1)), 20, kernel="reference")
    names = layout.names
    wing, tail = aircraft.config.wing.strips, aircraft.config.horizontal_tail.strips

    def entries(prefix):
        return [names.index(f"gamma:{prefix}[{i}]") for i in range(wing if "wing" in prefix else tail)]

    final = out.states[-1]
    assert np.max(np.abs(final[layout.gamma] - x[layout.gamma])) > 1e-2  # they did relax
    assert abs(final[layout.v][1]) <= 1e-12 and np.all(np.abs(final[layout.omega][[0, 2]]) <= 1e-12)
    np.testing.assert_allclose(final[entries("left_wing")], final[entries("right_wing")], rtol=0, atol=1e-12)
    np.testing.assert_allclose(final[entries("horizontal_tail")], final[entries("horizontal_tail")][::-1], rtol=0,
                               atol=1e-12)
    fin = [names.index(n) for n in names if n.startswith("gamma:vertical_tail[")]
    assert np.max(np.abs(final[fin])) <= 1e-12


def test_trim_and_linearisation_see_the_circulation_modes(built):
    """Quasistatic, 6/4/2 strips, level trim at 15 m/s: ``linearise`` takes the gamma: coordinates
    and has finite eigenvalues; the circulations' own block (rigid body frozen) relaxes, every mode
    stable and no slower than 1/tau_max (the induced coupling only speeds the relaxation up), the
    slowest at about 1/tau; the full system has the steady lifting line's unstable modes and n_gamma
    more stable ones; the quasi-steady derivatives are the steady lifting line's (static margin to
    1e-9); the rigid-body roots tend to the steady lifting line's as the lag goes to zero."""
    from gkflight.ocp import stability as st

    unsteady, steady = built("quasistatic")
    op, reference = trim(unsteady, 15.0), trim(steady, 15.0)
    A = np.asarray(st.linearise(unsteady, op, memory=False).A)
    A_steady = np.asarray(st.linearise(steady, reference, memory=False).A)
    names = st.chart_names(unsteady)[st.CHART_POSITION.stop:]
    assert len(names) == A.shape[0] == A_steady.shape[0] + unsteady.state_layout.n_gamma
    eigenvalues, eigenvalues_steady = np.linalg.eigvals(A), np.linalg.eigvals(A_steady)
    assert np.all(np.isfinite(eigenvalues))
    rows = np.array([n.startswith("gamma:") for n in names])
    block = np.linalg.eigvals(A[np.ix_(rows, rows)])
    rates = np.log(block.astype(complex)).real / unsteady.h  # discrete map -> continuous rate
    tau = time_constants(unsteady, 15.0)
    assert np.all(rates < -0.99 / tau.max()), (np.sort(rates), tau)
    assert rates.max() > -3.0 / tau.max()
    unstable = np.sum(np.abs(eigenvalues) > 1 + 1e-9)
    assert unstable == np.sum(np.abs(eigenvalues_steady) > 1 + 1e-9)
    assert np.sum(np.abs(eigenvalues) < 1 - 1e-9) == np.sum(np.abs(eigenvalues_steady) < 1 - 1e-9) + rows.sum()
    margin, margin_steady = st.static_margin(unsteady, op), st.static_margin(steady, reference)
    assert abs(margin.static_margin - margin_steady.static_margin) < 1e-9
    lags = [m for m in st.modes(st.linearise(unsteady, op)) if m.name == "aerodynamic lag"]
    assert lags and all(m.stable for m in lags)
    # the steady lifting line is the limit tau -> 0: with a tenth of the lag the rigid-body roots
    # (the overdamped short-period pair's product and sum, the roll subsidence) move toward its own
    fast = build_aircraft(unsteady.config.replace(circulation_lag=0.1 * CIRCULATION_LAG), aero="quasistatic")
    roots = [_rigid_roots(a, point) for a, point in ((unsteady, op), (fast, trim(fast, 15.0)),
                                                     (steady, reference))]
    for k in range(3):
        assert abs(roots[1][k] - roots[2][k]) < 0.2 * abs(roots[0][k] - roots[2][k]), roots


def _rigid_roots(aircraft, op) -> tuple:
    """(product, sum of the short-period roots, roll subsidence root) of the linearisation at ``op``."""
    from gkflight.ocp import stability as st

    found = st.modes(st.linearise(aircraft, op))
    short = [m.s for m in found if m.name == "short period"]
    roots = short if len(short) == 2 else [short[0], short[0].conjugate()]
    return (roots[0] * roots[1]).real, (roots[0] + roots[1]).real, st.find_mode(found, "roll subsidence").s.real


@pytest.mark.slow
def test_the_40_strip_pitch_up_flies_to_its_end():
    """The default aircraft (40 strips), GK, h = 1 ms, the shipped pitch-up from the 15 m/s trim
    (3 s; the wing strips reach 45 deg, fully separated, where the steady lifting line's circulation
    problem has several roots and its compiled rollout fails at step 857-882): the compiled fast rollout
    flies every step (a DEL residual above 1e-8 would stop it) with finite circulations, the wing's stall
    included, and reproduces the CasADi rootfinder's rollout to 1e-9 through the stall."""
    from gkflight.cases.paths import PITCH_UP_SCHEDULE
    from gkflight.dynamics.schedule import ControlSchedule, node_controls
    from gkflight.ocp.trim import level_flight_start

    aircraft = build_aircraft(UNSTEADY, aero="gk")
    layout = aircraft.state_layout
    x0, _ = level_flight_start(aircraft, 15.0)
    n = 3000
    controls = node_controls(ControlSchedule.load(PITCH_UP_SCHEDULE), n, aircraft.h)
    fast = sim.rollout_aircraft(aircraft, x0, controls, n, compile=True, kernel="fast")
    assert fast.states.shape[0] == n + 1 and np.all(np.isfinite(fast.states))
    assert np.degrees(np.max(fast.alpha[:, : 2 * aircraft.config.wing.strips])) > 40.0  # deep stall
    assert np.min(fast.states[:, layout.p]) < 0.1
    start, steps = 800, 100
    window = sim.rollout_aircraft(aircraft, fast.states[start], controls[start:start + steps + 3], steps,
                                  kernel="reference")
    np.testing.assert_allclose(window.states, fast.states[start:start + steps + 1], rtol=0, atol=1e-9)


def test_the_designers_carry_the_circulations(built):
    """The designers (the cobra's and the spec designer's shooting model) take the circulations: in
    symmetric flight one of each mirror pair (the left wing's, the tail's port half, the
    carry-through's; the fin's are odd, 0), their defect rows beside the rigid-body ones (designs:
    tests/ocp/test_cobra_unsteady.py; the tracker: tests/ocp/test_tracking_unsteady.py)."""
    from gkflight.ocp.cobra import check_designable, shooting_model

    aircraft = built("quasistatic")[0]
    check_designable(aircraft)
    model, kept = shooting_model(aircraft, lateral=False)
    wing, tail, _ = SMALL
    assert [name for name in model.state_names if name.startswith("gamma:")] == (
        [f"gamma:left_wing[{i}]" for i in range(wing)] + [f"gamma:horizontal_tail[{i}]" for i in range(tail // 2)]
        + ["gamma:carry_through[0]"])
    assert model.n_x == 7 + wing + tail // 2 + 1 and model.residual.size1_out(0) == model.n_x


def test_bad_circulation_lag_and_unsupported_drives_raise_clear_errors(tmp_path):
    assert CIRCULATION_LAG == pytest.approx(1 / 0.3)
    text = DEFAULT_AIRCRAFT.read_text().replace('"../aerofoils/', f'"{DEFAULT_AIRCRAFT.parent.parent / "aerofoils"}/')
    path = tmp_path / "lag.toml"
    for value in ("0.0", "-2.0"):
        path.write_text(f'induced = "unsteady-lifting-line"\ncirculation_lag = {value}\n' + text)
        with pytest.raises(ValueError, match=rf"lag.toml: field 'circulation_lag' = {value} is out of range "
                                             r"\(must be > 0"):
            load_aircraft(path)
    for value in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"field 'circulation_lag' = .* must be a finite number > 0"):
            build_aircraft(UNSTEADY.with_strips(4, 2, 2).replace(circulation_lag=value, source="bad.toml"),
                           aero="quasistatic")
    with pytest.raises(ValueError, match=r"is not one of 'none', 'lifting-line', 'unsteady-lifting-line'"):
        path.write_text('induced = "unsteady"\n' + text)
        load_aircraft(path)
    lagged = UNSTEADY.with_strips(4, 2, 2).with_aerofoil(BASE.wing.aerofoil.replace(gk_drive="lag"))
    with pytest.raises(ValueError, match=r"field 'induced' = 'unsteady-lifting-line' does not take lagged-angle "
                                         r"drives \(gk_drive 'lag' or 'pade'\) yet: strips left_wing\[0\]"):
        build_aircraft(lagged, aero="gk")


def test_the_compiled_influence_loop_equals_the_reference_with_joints_moving_and_still():
    """GK, 6/4/2 strips, from level trim: the left wing's incidence ramps over steps 20-60, then
    everything holds, then the right wing's sweep ramps over steps 100-140 (asymmetric joints; the
    node angles move on some steps and are still on others).  The compiled driver computes the
    influence by its loop over the pairs (fk_influence, every non-constant W_t, W_n entry of the
    cached terms) only on steps whose angles move, and flies every state of the CasADi rootfinder's
    rollout to 1e-9, in one chunk and in chunks of 23 steps."""
    from gkflight.dynamics.fast_rollout import fast_kernel
    from gkflight.dynamics.induced import lifting_line_count
    from gkflight.ocp.trim import level_flight_start

    aircraft = build_aircraft(UNSTEADY.with_strips(*SMALL), aero="gk")
    x0, c0 = level_flight_start(aircraft, 15.0)
    n, h = 180, aircraft.h
    controls = np.tile(c0, (n + 3, 1))
    angles, rates = np.arange(CONTROLS.size)[CONTROLS.angles], np.arange(CONTROLS.size)[CONTROLS.rates]
    for joint, (start, stop), amount in ((2, (20, 60), math.radians(4.0)), (3, (100, 140), math.radians(-6.0))):
        ramp = np.clip((np.arange(n + 3) - start) / (stop - start), 0.0, 1.0)
        controls[:, angles[joint]] += amount * ramp
        controls[:, rates[joint]] += np.gradient(amount * ramp, h)
    moving = np.any(np.diff(controls[:, CONTROLS.angles], axis=0) != 0, axis=1)
    assert 0.2 < moving.mean() < 0.8
    kernel = fast_kernel(aircraft)
    assert kernel.kernels.n_pair == lifting_line_count(aircraft.strips)
    # the loop computes the W entries; fk_geom keeps a few terms of the wings' rotations
    assert kernel.kernels.n_g - 2 * kernel.kernels.n_pair ** 2 < 0.1 * 2 * kernel.kernels.n_pair ** 2
    reference = sim.rollout_aircraft(aircraft, x0, controls, n, kernel="reference")
    fast = sim.rollout_aircraft(aircraft, x0, controls, n, compile=True, kernel="fast", chunk=n)
    pieces = sim.rollout_aircraft(aircraft, x0, controls, n, compile=True, kernel="fast", chunk=23)
    assert np.ptp(reference.states[:, aircraft.state_layout.gamma]) > 1e-3
    np.testing.assert_allclose(fast.states, reference.states, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(fast.states, pieces.states)
