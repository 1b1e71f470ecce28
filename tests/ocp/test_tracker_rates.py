"""The tracker's rate saturation of the throttle, elevator and rudder (ocp.tracking_law): on a
reduced quasistatic aircraft (12 strips, h = 10 ms) flying the shipped quasistatic cobra's
controls, with rate limits a quarter above the reference's own peak rates.

Under a saturating disturbance the unlimited tracker moves the elevator and the throttle far
faster than those limits; the limited one keeps every step within them (and every value within
its limit), also where the reference steps to the hold's trim; the compiled closed loop flies the law the reference rollout and the test helper fly;
with no disturbance the limited closed loop is still the open-loop flight.
"""
import dataclasses

import numpy as np
import pytest

from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.ocp import tracking as tk
from tests.helpers.closed_loop import QS_DESIGN, fly_closed_loop, reduced_quasistatic_aircraft

SURFACES = ("throttle", "elevator", "rudder")
MARGIN = 1.25                                  # the limits over the reference's peak rates


@pytest.fixture(scope="module")
def free():
    return reduced_quasistatic_aircraft()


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
    assert peaks["elevator"] > 5.0 and peaks["throttle"] > 5.0 and peaks["rudder"] == 0.0
    return {"throttle": MARGIN * peaks["throttle"], "elevator": MARGIN * peaks["elevator"], "rudder": 1.0}


@pytest.fixture(scope="module")
def limited(free, limits):
    config = free.config
    config = config.replace(
        horizontal_tail=dataclasses.replace(config.horizontal_tail, flap_rate_deg_s=np.degrees(limits["elevator"])),
        vertical_tail=dataclasses.replace(config.vertical_tail, flap_rate_deg_s=np.degrees(limits["rudder"])),
        propeller=dataclasses.replace(config.propeller, throttle_rate_per_s=limits["throttle"]))
    return build_aircraft(config, aero="quasistatic", h=free.h)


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
    # simulate checks the reference's limits but for its surface rates: the throttle steps by 0.43
    # to the hold's trim, which the law spreads over steps within the limit
    flown = sim.simulate(limited, x0, None, n * limited.h, controller=gains.controller(limited), compile=True,
                         warn_alpha_range=False).controls
    assert peak_rates(gains.controller(limited).node_controls(n), free.h)["throttle"] > 4 * limits["throttle"]
    before, after = peak_rates(unlimited, free.h), peak_rates(flown, free.h)
    for name in SURFACES:
        assert before[name] > 1.5 * limits[name], name                 # the limit binds
        assert after[name] <= limits[name] * (1 + 1e-9), name
    lower, upper = tk.control_limits(limited)
    assert np.all(flown >= lower) and np.all(flown <= upper)
    # the rate limit is active on many steps, not just at the start
    elevator = np.abs(np.diff(flown[:, CONTROLS.index("elevator")])) / free.h
    assert np.sum(elevator > limits["elevator"] * (1 - 1e-9)) >= 5


def test_compiled_and_python_closed_loops_fly_the_rate_limited_law(limited, reference, gains, limits):
    """The first second of the saturating start, where the rate clip is active (later the violent
    flight amplifies the rollouts' round-off)."""
    x0, n = disturbed(limited, reference), 100
    controller = gains.controller(limited)
    fast = sim.rollout_aircraft(limited, x0, None, n, compile=True, controller=controller, chunk=61)
    ref = sim.rollout_aircraft(limited, x0, None, n, kernel="reference", controller=controller)
    elevator = np.abs(np.diff(ref.controls[:, CONTROLS.index("elevator")])) / limited.h
    assert np.sum(elevator > limits["elevator"] * (1 - 1e-9)) >= 3               # the rate clip is active
    # the two rollouts differ by their Newton tolerances only (test_closed_loop: 1e-8)
    assert np.abs(fast.states - ref.states).max() <= 1e-8
    assert np.abs(fast.controls - ref.controls).max() <= 1e-6                   # through gains of order 100
    states, controls = fly_closed_loop(limited, gains, x0, n // gains.period_steps)
    # one law, round-off only: 1e-12 on test_closed_loop's mild start; this one spins at up to
    # 14 rad/s with |r| ~ 100 m (measured 7.1e-12 on the states, 3.8e-11 on the controls)
    assert np.abs(ref.states - states).max() <= 2e-11
    assert np.abs(ref.controls - controls[1:n + 2]).max() <= 1e-10


def test_undisturbed_rate_limited_closed_loop_is_the_open_loop_flight(limited, reference, gains):
    closed = sim.rollout_aircraft(limited, reference.states[0], None, reference.steps, compile=True,
                                  controller=gains.controller(limited))
    opened = sim.rollout_aircraft(limited, reference.states[0], reference.controls, reference.steps, compile=True)
    assert np.abs(closed.states - opened.states).max() <= 1e-9
    assert np.abs(closed.controls - opened.controls).max() <= 1e-9
