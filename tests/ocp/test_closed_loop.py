"""Closed loop inside the rollout (dynamics.controller, the driver's fk_rollout_closed): the
tracker of ocp.tracking flown by the compiled fast kernel and by the reference rollout, on a
reduced quasistatic aircraft (12 strips, h = 10 ms) flying the shipped quasistatic cobra's
controls, and on the shipped 12-strip GK design on its own aircraft.

With no disturbance the closed loop is the open-loop flight; the fast kernel flies the law the
reference rollout flies (and the test helper of test_tracking flies); every control stays inside
its limits under a saturating disturbance; noise is seeded and a delay changes the flight;
bad input is named.
"""
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import batch
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.layouts import CONTROLS
from gkflight.dynamics.schedule import check_control_limits
from gkflight.dynamics.controller import Sensing, sensing_from_spec
from gkflight.ocp import tracking as tk
from tests.helpers.closed_loop import QS_DESIGN, fly_closed_loop, reduced_quasistatic_aircraft

COBRA = QS_DESIGN.parent


@pytest.fixture(scope="module")
def aircraft():
    return reduced_quasistatic_aircraft()


@pytest.fixture(scope="module")
def reference(aircraft):
    # flown by the fast kernel: the open-loop flight the nominal closed loop must reproduce
    return tk.load_design(aircraft, QS_DESIGN, check=False, compile=True)


@pytest.fixture(scope="module", params=[1, 2], ids=["period_h", "period_2h"])
def gains(request, aircraft, reference):
    return tk.tracking_gains(aircraft, reference, period_s=request.param * aircraft.h)


def _perturbed(aircraft, reference, speed=16.0, pitch_rate=None):
    x0 = reference.states[0].copy()
    layout = aircraft.state_layout
    x0[layout.v] *= speed / 15.0
    if pitch_rate is not None:
        x0[layout.omega] = (0.5, pitch_rate, -0.5)
    return x0


def test_nominal_closed_loop_fast_rollout_is_the_open_loop_flight(aircraft, reference, gains):
    controller = gains.controller(aircraft)
    closed = sim.rollout_aircraft(aircraft, reference.states[0], None, reference.steps, compile=True,
                                  controller=controller, chunk=77)           # chunks across periods
    opened = sim.rollout_aircraft(aircraft, reference.states[0], reference.controls, reference.steps, compile=True)
    assert np.abs(closed.states - opened.states).max() <= 1e-9
    assert np.abs(closed.controls - opened.controls).max() <= 1e-9
    # a delayed measurement of a flight on the reference is compared with the reference at its own
    # time, so it is no error either (compared with the reference at t_j, the reference's own motion
    # over the delay was fed back: 65 to 92 deg off in pitch with one period of delay)
    delayed = sim.rollout_aircraft(aircraft, reference.states[0], None, reference.steps, compile=True,
                                   controller=gains.controller(aircraft, Sensing(delay_periods=1)), chunk=77)
    assert np.abs(delayed.states - opened.states).max() <= 1e-9
    # the feedback is live: a perturbed start gets other controls than the reference's
    moved = sim.rollout_aircraft(aircraft, _perturbed(aircraft, reference), None, 50, compile=True,
                                 controller=controller)
    assert np.abs(moved.controls - opened.controls[:51]).max() > 1e-3


def test_nominal_closed_loop_on_the_gk_design():
    """The 12-strip GK design on its own aircraft (h = 10 ms, GK states fed back)."""
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=0.01)
    reference = tk.load_design(aircraft, COBRA / "gk_solution.npz", compile=True)
    gains = tk.tracking_gains(aircraft, reference)
    closed = sim.rollout_aircraft(aircraft, reference.states[0], None, reference.steps, compile=True,
                                  controller=gains.controller(aircraft))
    assert aircraft.state_layout.n_p == 12
    assert np.abs(closed.states - reference.states).max() <= 1e-9


def test_fast_closed_loop_equals_the_reference_closed_loop(aircraft, reference, gains):
    x0 = _perturbed(aircraft, reference)
    n = reference.steps + 40                                                   # into the hold
    # the two rollouts differ by their Newton tolerances (open loop about 2e-9 here); exact sensing
    # damps that, a noisy delayed loop amplifies it (bounds: 1e-8 and 1e-7).  The noisy loop must
    # still track, or it amplifies any difference exponentially: with two periods of delay the
    # hold's closed loop is unstable (spectral radius 1.12 at 10 ms), and at a 10 ms controller
    # the default gains turn noise of 0.05 m/s into elevator commands beyond its 300 deg/s limit
    # (the saturated loop departs by 70 deg).  On such a flight a 1e-12 change of the start grows
    # to 0.05, so no two solvers agree on it (docs/tracking.md).  One period of delay and sensors
    # a fifth as noisy (0.004 rad/s, 0.01 m/s, 0.02 m) track within 0.1 deg, and there a 1e-12
    # change stays 1e-12 (measured: the rollouts differ by 1.7e-10 at 10 ms, 3.7e-11 at 20 ms).
    noisy = sensing_from_spec(aircraft.state_layout, {"omega": 0.004, "v": 0.01, "r_down": 0.02}, delay_periods=1,
                              seed=7)
    flights = []
    for sensing, bound in ((Sensing(), 1e-8), (noisy, 1e-7)):
        controller = gains.controller(aircraft, sensing)
        fast = sim.rollout_aircraft(aircraft, x0, None, n, compile=True, controller=controller, chunk=61)
        ref = sim.rollout_aircraft(aircraft, x0, None, n, kernel="reference", controller=controller)
        assert np.abs(fast.states - ref.states).max() <= bound
        assert np.abs(fast.controls - ref.controls).max() <= 100 * bound      # through gains of order 100
        flights.append(fast.states)
    assert np.abs(flights[0] - flights[1]).max() > 1e-4                      # the noise and the delay act
    # the reference closed loop is the test helper's closed loop of ocp.tracking_law (exact sensing)
    states, controls = fly_closed_loop(aircraft, gains, x0, reference.steps // gains.period_steps)
    ref = sim.rollout_aircraft(aircraft, x0, None, reference.steps, kernel="reference",
                               controller=gains.controller(aircraft))
    assert np.abs(ref.states - states).max() <= 1e-12
    assert np.abs(ref.controls - controls[1:reference.steps + 2]).max() <= 1e-12


def test_every_control_within_its_limits_under_a_saturating_disturbance(aircraft, reference, gains):
    x0 = _perturbed(aircraft, reference, speed=20.0, pitch_rate=2.0)         # +5 m/s, 2 rad/s
    n = reference.steps + 100
    controller = gains.controller(aircraft)
    flown = sim.rollout_aircraft(aircraft, x0, None, n, compile=True, controller=controller).controls
    lower, upper = tk.control_limits(aircraft)
    assert np.all(flown >= lower) and np.all(flown <= upper)
    at_limit = (flown == lower) | (flown == upper)
    ref = controller.node_controls(n)[1:n + 2]
    assert at_limit.sum() > ((ref == lower) | (ref == upper)).sum() + 20       # the disturbance saturates
    # and the case file's surface and throttle rate limits (300 deg/s, 2.5 /s) hold on every step
    check_control_limits(aircraft, flown, aircraft.h * np.arange(n + 1), "the flown controls")
    elevator = np.abs(np.diff(flown[:, CONTROLS.index("elevator")])) / aircraft.h
    assert np.sum(elevator >= aircraft.config.rate_limit("elevator") * (1 - 1e-9)) >= 20   # riding it


def test_batch_closed_loop_is_each_case_alone(aircraft, reference, gains):
    controller = gains.controller(aircraft, Sensing(noise_std=(0.01,) * aircraft.state_layout.size, seed=5))
    x0s = np.stack([_perturbed(aircraft, reference, s) for s in (15.0, 16.0, 14.0)])
    n = 120
    cases = batch.rollout_batch(aircraft, x0s, None, n, controller=controller, chunk=50, processes=2)
    for b, case in enumerate(cases):
        alone = sim.rollout_aircraft(aircraft, x0s[b], None, n, compile=True,
                                     controller=controller.with_sensing(Sensing(controller.sensing.noise_std,
                                                                                seed=(5, b))))
        np.testing.assert_array_equal(case.states, alone.states)
        np.testing.assert_array_equal(case.controls, alone.controls)
    again = batch.rollout_batch(aircraft, x0s, None, n, controller=controller, noise_seeds=[(5, 0), (5, 1), (5, 9)])
    np.testing.assert_array_equal(again[1].states, cases[1].states)
    assert np.abs(again[2].states - cases[2].states).max() > 1e-6            # another seed, another noise


def test_delay_changes_the_flight(aircraft, reference, gains):
    x0 = _perturbed(aircraft, reference)
    flights = [sim.rollout_aircraft(aircraft, x0, None, 100, compile=True,
                                    controller=gains.controller(aircraft, Sensing(delay_periods=d))).states
               for d in (0, 1)]
    assert np.abs(flights[0] - flights[1]).max() > 1e-4


def test_bad_input_is_named(aircraft, reference, gains):
    layout = aircraft.state_layout
    with pytest.raises(ValueError, match=r"noise: unknown state name\(s\) 'pitch'; use a group"):
        sensing_from_spec(layout, {"pitch": 0.1})
    with pytest.raises(ValueError, match=r"noise: 'omega' = -1 must be a standard deviation >= 0"):
        sensing_from_spec(layout, {"omega": -1})
    with pytest.raises(ValueError, match=r"delay_periods must be a whole number of controller periods >= 0"):
        Sensing(delay_periods=-1)
    controller = gains.controller(aircraft)
    other = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="quasistatic", h=0.005)
    with pytest.raises(ValueError, match=r"controller made for another aircraft \(h = 0.01 s"):
        sim.rollout_aircraft(other, reference.states[0], None, 10, controller=controller)
    with pytest.raises(ValueError, match=r"a controller flies its own reference: pass controls=None"):
        sim.rollout_aircraft(aircraft, reference.states[0], reference.controls, reference.steps, controller=controller)
    with pytest.raises(ValueError, match=r"pass one of schedule, controller"):
        sim.simulate(aircraft, reference.states[0], None, 1.0)
    with pytest.raises(ValueError, match=r"noise_seeds: 1 seeds for 2 cases"):
        batch.rollout_batch(aircraft, np.tile(reference.states[0], (2, 1)), None, 10, controller=controller,
                            noise_seeds=[1])
