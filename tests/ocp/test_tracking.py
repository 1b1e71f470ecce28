"""Time-varying LQR tracking (ocp.tracking, ocp.riccati, ocp.tracking_law) on a reduced
quasistatic aircraft (12 strips, h = 10 ms) flying the shipped quasistatic cobra's controls.

The trim linearisation is ``stability.linearise``'s; the Riccati recursion converges to
``control.dlqr``; the exact period Jacobians give the gains of finite differences; the law is
zero on the reference and keeps every control inside its limits; closed loop, the nominal flight
is the open-loop one and a perturbed start is tracked far better than open loop.
"""
import math

import control
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp import stability as st
from gkflight.ocp import tracking as tk
from gkflight.ocp import tracking_law as tl
from gkflight.ocp.cobra import pitch_of
from gkflight.ocp.riccati import TrackingWeights, check_weights, infinite_horizon, riccati_recursion
from gkflight.ocp.trim import trim
from tests.helpers.closed_loop import QS_DESIGN, fly_closed_loop, reduced_quasistatic_aircraft

COBRA = QS_DESIGN.parent


@pytest.fixture(scope="module")
def aircraft():
    return reduced_quasistatic_aircraft()


@pytest.fixture(scope="module")
def reference(aircraft):
    # the shipped design is for the 40-strip aircraft (the defect check rejects it here); its
    # controls flown on this one are still a manoeuvre to track
    return tk.load_design(aircraft, QS_DESIGN, check=False)


@pytest.fixture(scope="module")
def gains(aircraft, reference):
    return tk.tracking_gains(aircraft, reference)


@pytest.fixture(scope="module", params=[1, 2], ids=["period_h", "period_2h"])
def any_gains(request, aircraft, reference, gains):
    """The gains with the controller at the step (10 ms) and at twice the step (20 ms)."""
    return gains if request.param == 1 else tk.tracking_gains(aircraft, reference, period_s=2 * aircraft.h)


def test_trim_linearisation_is_stability_linearise(aircraft):
    op = trim(aircraft, 15.0)
    A, B = tk.linearise_trim(aircraft, op, 1)
    system = st.linearise(aircraft, op, position=True)
    names = st.state_names(system)
    keep = [i for i, n in enumerate(names) if n not in tk.UNTRACKED]
    assert [names[i] for i in keep] == list(tk.tracked_names(aircraft) + tk.memory_names())
    np.testing.assert_allclose(A, np.asarray(system.A)[np.ix_(keep, keep)], rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, np.asarray(system.B)[keep], rtol=0, atol=1e-12)


def test_riccati_recursion_converges_to_dlqr(aircraft):
    op = trim(aircraft, 15.0)
    for m in (1, 2):
        A, B = tk.linearise_trim(aircraft, op, m)
        Q, R, N = (w[0] for w in tk.weight_matrices(aircraft, TrackingWeights(), m))
        assert np.abs(N).max() > 0                                   # the rate weight's cross term
        K_dlqr, _, _ = control.dlqr(A, B, Q, R, N)
        gains, _ = riccati_recursion(np.repeat(A[None], 3000, 0), np.repeat(B[None], 3000, 0), Q, R, N,
                                     np.zeros_like(A))
        assert np.abs(gains[0] - K_dlqr).max() <= 1e-8
        K_are, _ = infinite_horizon(A, B, Q, R, N)
        assert np.abs(K_are - K_dlqr).max() <= 1e-8


def _finite_difference_jacobians(aircraft, states, controls, m, eps=1e-6):
    f = tk.period_map(aircraft, m)
    J = (states.shape[0] - 1) // m
    n_xi, n_mem, n_in = (f.size1_in(i) for i in range(3))
    index = m * np.arange(J)[:, None] + np.arange(m + 2)[None, :]            # nodes t_j - h .. t_{j+1}
    refs = [states[0:-1:m].T, states[m::m].T, controls[index].reshape(-1, controls.shape[1]).T]
    mapped = f.map(J)
    n = n_xi + n_mem + n_in

    def evaluate(v):
        args = [np.tile(part[:, None], (1, J)) for part in np.split(v, [n_xi, n_xi + n_mem])]
        return np.vstack([np.array(out) for out in mapped(*args, *refs)])     # (n_z, J)
    columns = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        columns.append((evaluate(e) - evaluate(-e)) / (2 * eps))
    jac = np.stack(columns, axis=2).transpose(1, 0, 2)                         # (J, n_z, n)
    return jac[:, :, :n_xi + n_mem], jac[:, :, n_xi + n_mem:]


def test_gains_from_exact_jacobians_equal_finite_difference_ones(aircraft, reference):
    m, start, steps = 2, 100, 60            # 30 periods of the pull-up, two steps each
    states = reference.states[start:start + steps + 1]
    controls = reference.controls[start:start + steps + 3]
    A, B = tk.linearise_along(aircraft, states, controls, m)
    A_fd, B_fd = _finite_difference_jacobians(aircraft, states, controls, m)
    assert np.abs(A - A_fd).max() <= 1e-5 * np.abs(A).max()
    Q, R, N = tk.weight_matrices(aircraft, TrackingWeights(), m, controls, A.shape[0])
    terminal = Q[-1]
    exact, _ = riccati_recursion(A, B, Q, R, N, terminal)
    fd, _ = riccati_recursion(A_fd, B_fd, Q, R, N, terminal)
    assert np.abs(exact - fd).max() <= 1e-5 * np.abs(exact).max()


def test_law_gives_zero_feedback_on_the_reference(aircraft, gains):
    J = gains.n_periods + 5                                          # into the hold
    tables = tl.law_tables(gains, J, aircraft)
    law = tl.feedback_law(aircraft, gains.period_steps).map(J)
    u_next, du_next, du_cur, _ = law(tables["x_ref"].T, tables["x_ref"].T, tables["memory_ref"].T,
                                     tables["memory_ref"].T, tables["u_ref_next"].T,
                                     np.hstack(list(tables["gain"])), tables["rate_low"].T, tables["rate_high"].T)
    assert np.abs(np.array(gains.gains)).max() > 1.0                 # the gains are not zero
    # round-off only: the chart of x about itself is 0 up to products of the ~1e-19 lateral entries
    assert np.abs(np.array(du_next)).max() <= 1e-15 and np.all(np.array(du_cur) == 0)
    np.testing.assert_allclose(np.array(u_next).T, tables["u_ref_next"], rtol=0, atol=1e-15)
    node = tl.node_control(aircraft, gains.period_steps)
    zeros = np.zeros(len(gains.inputs))
    for row in (1, 120, gains.reference_controls.shape[0] - 2):
        c_ref = gains.reference_controls[row]
        np.testing.assert_array_equal(np.array(node(c_ref, zeros, zeros, 1.0)).ravel(), c_ref)


def test_saturation_keeps_every_control_inside_its_limits(aircraft, reference, gains):
    x0 = reference.states[0].copy()
    layout = aircraft.state_layout
    x0[layout.v] *= 20.0 / 15.0                                       # +5 m/s
    x0[layout.omega] = (0.5, 2.0, -0.5)                               # rad/s
    states, controls = fly_closed_loop(aircraft, gains, x0, 80)
    lower, upper = tk.control_limits(aircraft)
    assert np.all(controls >= lower) and np.all(controls <= upper)
    flown = controls[2:states.shape[0] + 1]
    at_limit = (flown == lower) | (flown == upper)
    ref = gains.reference_controls[2:states.shape[0] + 1]
    assert at_limit.sum() > ((ref == lower) | (ref == upper)).sum() + 20   # the disturbance saturates


def test_nominal_closed_loop_is_the_open_loop_flight(aircraft, reference, any_gains):
    gains = any_gains
    states, controls = fly_closed_loop(aircraft, gains, reference.states[0], gains.n_periods)
    open_loop = sim.rollout_aircraft(aircraft, reference.states[0], reference.controls, reference.steps)
    assert np.abs(states - open_loop.states).max() <= 1e-9
    np.testing.assert_allclose(controls[:reference.steps + 2], reference.controls[:reference.steps + 2],
                               rtol=0, atol=1e-15)


def test_perturbed_start_is_tracked_better_closed_loop(aircraft, reference, any_gains):
    gains = any_gains
    layout = aircraft.state_layout
    x0 = reference.states[0].copy()
    x0[layout.v] *= 16.0 / 15.0                                       # +1 m/s
    K = reference.steps
    closed, _ = fly_closed_loop(aircraft, gains, x0, gains.n_periods + 100 // gains.period_steps)   # 1 s of hold
    opened = sim.rollout_aircraft(aircraft, x0, reference.controls, K).states
    pitch = lambda X: np.degrees(pitch_of(X[:, layout.q]))  # noqa: E731
    speed = lambda X: np.linalg.norm(X[:, layout.v], axis=1)  # noqa: E731
    error_open = np.abs(pitch(opened) - pitch(reference.states)).max()
    error_closed = np.abs(pitch(closed[:K + 1]) - pitch(reference.states)).max()
    assert error_open > 5.0 and error_closed < 0.1 * error_open
    assert abs(speed(closed)[K] - speed(reference.states)[K]) < 0.1 * abs(speed(opened)[K] - speed(reference.states)[K])
    v = closed[-1, layout.v]
    assert abs(pitch(closed)[-1] - pitch(gains.hold_state[None])[0]) < 2.0    # holding the final trim
    assert abs(math.degrees(math.atan2(-v[2], v[0]))) < 2.0


def test_gains_round_trip_and_refuse_another_aircraft(tmp_path, aircraft, gains):
    path = gains.save_npz(tmp_path / "gains.npz")
    loaded = tk.TrackingGains.load_npz(path, aircraft)
    for name in ("gains", "hold_gain", "hold_cost", "hold_state", "reference_states", "reference_controls"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(gains, name))
    assert loaded.coordinates == gains.coordinates and loaded.weights == gains.weights
    other = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(3, 2, 2), aero="quasistatic", h=0.01)
    with pytest.raises(ValueError, match=r"another aircraft: strips \(4, 2, 2\) \(this aircraft: \(3, 2, 2\)\)"):
        tk.TrackingGains.load_npz(path, other)


def test_bad_input_is_named(aircraft, reference):
    with pytest.raises(ValueError, match=r"period_s = 0.015 s is not a whole multiple of the aircraft's step "
                                         r"h = 0.01 s"):
        tk.tracking_gains(aircraft, reference, period_s=0.015)
    with pytest.raises(ValueError, match=r"TrackingWeights.attitude_deg must be a positive tolerance"):
        TrackingWeights(attitude_deg=-1.0)
    with pytest.raises(ValueError, match=r"not positive semidefinite.*negative weight on diagonal entry 1"):
        check_weights(np.diag([1.0, -1.0]), np.eye(1))
    with pytest.raises(tk.DesignError, match=r"quasistatic_solution.npz: field strips = \(15, 6, 4\).*\(4, 2, 2\)"):
        tk.load_design(aircraft, QS_DESIGN)
    with pytest.raises(tk.DesignError, match=r"gk_solution.npz: field states has shape \(351, 19\); "
                                             r"aero='quasistatic'"):
        tk.load_design(aircraft, COBRA / "gk_solution.npz")
    other = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_gravity(9.0), aero="quasistatic", h=0.01)
    with pytest.raises(tk.DesignError, match=r"quasistatic_solution.npz: the design's states do not follow this "
                                             r"aircraft's step .* at step \d+"):
        tk.load_design(other, QS_DESIGN)      # its strips, another aircraft (gravity 9 m/s^2)


def test_gk_design_on_its_own_aircraft_at_a_finer_step():
    """The shipped 12-strip GK design (h = 10 ms) on its aircraft flown at 5 ms: the file passes
    every check (its states follow the 10 ms step), the controller runs at the design's h (two
    steps), and the nominal closed loop is the open-loop flight, GK states included."""
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=0.005)
    reference = tk.load_design(aircraft, COBRA / "gk_solution.npz")
    assert reference.design_h == 0.01 and reference.steps == 700
    gains = tk.tracking_gains(aircraft, reference)
    assert gains.period_steps == 2 and gains.gains.shape == (350, 9, 10 + 12 + 24)
    assert sum(name.startswith("p:") for name in gains.coordinates) == 12 and np.all(np.isfinite(gains.gains))
    states, _ = fly_closed_loop(aircraft, gains, reference.states[0], 100)
    assert np.abs(states - reference.states[:201]).max() <= 1e-9
    with pytest.raises(ValueError, match=r"period_s = 0.0125 s is not a whole multiple of the aircraft's step "
                                         r"h = 0.005 s"):
        tk.tracking_gains(aircraft, reference, period_s=0.0125)


def test_a_design_of_other_strips_is_flown_as_its_controls():
    """check=False: the 12-strip GK design on a GK aircraft of other strips is tracked along that
    aircraft's own flight of the design's controls (its states follow that aircraft's step, from
    the trim at the design's start speed); check=True refuses it, naming the strips."""
    other = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(3, 2, 2), aero="gk", h=0.01)
    with pytest.raises(tk.DesignError, match=r"gk_solution.npz: field strips = \(4, 2, 2\).*\(3, 2, 2\)"):
        tk.load_design(other, COBRA / "gk_solution.npz")
    reference = tk.load_design(other, COBRA / "gk_solution.npz", check=False)
    assert reference.states.shape == (351, other.state_layout.size)
    K = reference.steps
    stepped = np.array(other.step.map(K)(reference.states[:-1].T, reference.controls[:K].T,
                                         reference.controls[1:K + 1].T, reference.controls[2:K + 2].T)[0]).T
    assert np.abs(stepped - reference.states[1:]).max() <= 1e-8
    speed = np.linalg.norm(reference.states[0, other.state_layout.v])
    assert abs(speed - 15.0) <= 1e-9
