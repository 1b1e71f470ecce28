"""The tracker's rate saturation of the throttle, elevator and rudder (ocp.tracking_law): on a
reduced quasistatic aircraft (12 strips, h = 10 ms) flying the shipped quasistatic cobra's
controls, with rate limits a quarter above the reference's own peak rates.

A start 5 m/s fast, rolling, pitching at 2 rad/s and yawing makes the tracker without rate limits
move every surface and the throttle many times faster than those limits; the limited one rides
them for most of the flight and keeps every step within them (and every value within its
limit); the compiled closed loop flies the law the reference rollout and the test helper fly;
with no disturbance the limited closed loop is still the open-loop flight; a reference that
itself moves a surface faster than the aircraft allows is refused.
"""
import dataclasses

import numpy as np
import pytest

from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.schedule import check_control_limits
from gkflight.ocp import tracking as tk
from tests.helpers.closed_loop import QS_DESIGN, fly_closed_loop, reduced_quasistatic_aircraft

SURFACES = ("throttle", "elevator", "rudder")
MARGIN = 1.25                                  # the limits over the reference's peak rates


def with_rate_limits(aircraft, rates: dict):
    """``aircraft`` with the throttle, elevator and rudder rate limits ``rates`` (SI: /s, rad/s;
    inf: none)."""
    config = aircraft.config
    config = config.replace(
        horizontal_tail=dataclasses.replace(config.horizontal_tail, flap_rate_deg_s=np.degrees(rates["elevator"])),
        vertical_tail=dataclasses.replace(config.vertical_tail, flap_rate_deg_s=np.degrees(rates["rudder"])),
        propeller=dataclasses.replace(config.propeller, throttle_rate_per_s=rates["throttle"]))
    return build_aircraft(config, aero="quasistatic", h=aircraft.h)


@pytest.fixture(scope="module")
def free():
    """The reduced aircraft without any surface or throttle rate limit."""
    return with_rate_limits(reduced_quasistatic_aircraft(), {name: np.inf for name in SURFACES})


@pytest.fixture(scope="module")
def reference(free):
    return tk.load_design(free, QS_DESIGN, check=False, compile=True)


def peak_rates(controls, h) -> dict:
    """{surface: max |c_{k+1} - c_k| / h} (SI: per s, rad/s)."""
    return {name: float(np.abs(np.diff(controls[:, CONTROLS.index(name)])).max() / h) for name in SURFACES}


@pytest.fixture(scope="module")
def limits(free, reference):
    """Rate limits (SI) MARGIN above the reference's peaks (the rudder, still in the reference, 1 rad/s)."""
    peaks = peak_rates(reference.controls, free.h)
    # the shipped design moves both (its elevator little: 0.16 rad/s at its peak), the rudder not
    assert peaks["elevator"] > 0.1 and peaks["throttle"] > 0.1 and peaks["rudder"] == 0.0
    return {"throttle": MARGIN * peaks["throttle"], "elevator": MARGIN * peaks["elevator"], "rudder": 1.0}


@pytest.fixture(scope="module")
def limited(free, limits):
    return with_rate_limits(free, limits)


@pytest.fixture(scope="module", params=[1, 2], ids=["period_h", "period_2h"])
def gains(request, free, reference):
    return tk.tracking_gains(free, reference, period_s=request.param * free.h)


def disturbed(aircraft, reference):
    x0 = reference.states[0].copy()
    layout = aircraft.state_layout
    x0[layout.v] *= 20.0 / 15.0                                        # +5 m/s
    x0[layout.omega] = (0.5, 2.0, -0.5)                                # rad/s, a rolling and yawing start
    return x0


def test_rate_limits_hold_at_every_step_under_a_saturating_disturbance(free, limited, reference, gains, limits):
    x0, n = disturbed(free, reference), reference.steps + 100
    unlimited = sim.rollout_aircraft(free, x0, None, n, compile=True, controller=gains.controller(free)).controls
    flown = sim.simulate(limited, x0, None, n * limited.h, controller=gains.controller(limited), compile=True,
                         warn_alpha_range=False).controls
    # the disturbance saturates: unlimited, the law moves every channel far beyond its limit
    # (measured 16 to 508 times)
    before = peak_rates(unlimited, free.h)
    for name in SURFACES:
        assert before[name] > 10 * limits[name], name
    # every control within every limit at every step: values, wing-joint rates, surface and throttle rates
    after = peak_rates(flown, free.h)
    for name in SURFACES:
        assert after[name] <= limits[name] * (1 + 1e-9), name
    lower, upper = tk.control_limits(limited)
    assert np.all(flown >= lower) and np.all(flown <= upper)
    check_control_limits(limited, flown, free.h * np.arange(n + 1), "the flown controls")
    # and the limits bind for most of the 4.5 s flight (measured 2.2 to 3.9 s per channel), not
    # just at the start
    for name in SURFACES:
        rate = np.abs(np.diff(flown[:, CONTROLS.index(name)])) / free.h
        assert np.sum(rate >= limits[name] * (1 - 1e-9)) >= 150, name        # 1.5 s at the limit


def test_compiled_and_python_closed_loops_fly_the_rate_limited_law(limited, reference, gains, limits):
    """The first 0.8 s of the saturating start, where the rate clip is active on every step.  Later
    (0.85 to 1 s, at a 20 ms controller) the flight spins up to 9 rad/s and amplifies a change of
    one ulp in the start 1e5-fold (to 6e-10 by 1 s), so the comparison would measure the flight's
    conditioning, not the law; over the first 0.8 s that change stays below 7e-12."""
    x0, n = disturbed(limited, reference), 80
    controller = gains.controller(limited)
    fast = sim.rollout_aircraft(limited, x0, None, n, compile=True, controller=controller, chunk=61)
    ref = sim.rollout_aircraft(limited, x0, None, n, kernel="reference", controller=controller)
    elevator = np.abs(np.diff(ref.controls[:, CONTROLS.index("elevator")])) / limited.h
    assert np.sum(elevator > limits["elevator"] * (1 - 1e-9)) >= 40              # the rate clip is active
    # the two rollouts differ by their Newton tolerances only (test_closed_loop: 1e-8)
    assert np.abs(fast.states - ref.states).max() <= 1e-8
    assert np.abs(fast.controls - ref.controls).max() <= 1e-6                   # through gains of order 100
    states, controls = fly_closed_loop(limited, gains, x0, n // gains.period_steps)
    # one law, round-off only: 1e-12 on test_closed_loop's mild start; this one spins at up to
    # 14 rad/s with |r| ~ 100 m (measured 6.1e-13 on the states, 9.4e-13 on the controls)
    assert np.abs(ref.states - states).max() <= 2e-11
    assert np.abs(ref.controls - controls[1:n + 2]).max() <= 1e-10


def test_undisturbed_rate_limited_closed_loop_is_the_open_loop_flight(limited, reference, gains):
    closed = sim.rollout_aircraft(limited, reference.states[0], None, reference.steps, compile=True,
                                  controller=gains.controller(limited))
    opened = sim.rollout_aircraft(limited, reference.states[0], reference.controls, reference.steps, compile=True)
    assert np.abs(closed.states - opened.states).max() <= 1e-9
    assert np.abs(closed.controls - opened.controls).max() <= 1e-9


def test_a_reference_faster_than_the_rate_limits_is_refused(free, reference, gains, limits):
    """The law's rate range would be empty where the reference alone exceeds a limit: the error
    names the control and the step."""
    slow = with_rate_limits(free, {**limits, "elevator": 0.5 * limits["elevator"] / MARGIN})
    with pytest.raises(ValueError, match=r"the tracked reference\): elevator_deg changes at -?[0-9.]+ deg/s from "
                                         r"t = [0-9.]+ s to [0-9.]+ s, exceeding the limit horizontal_tail"):
        gains.controller(slow)
