"""Trim (gkflight.ocp.trim): the discrete fixed point, its physics and its failures."""
import math

import numpy as np
import pytest

from gkflight.dynamics import simulate as sim
from gkflight.dynamics.schedule import ControlSchedule
from gkflight.dynamics.aircraft import CONTROLS
from gkflight.ocp.trim import TrimError, level_flight_start, trim


@pytest.fixture(scope="module")
def gk(default_aircraft):
    return default_aircraft("gk", 1e-3)


@pytest.fixture(scope="module")
def gk_coarse(default_aircraft):
    """h = 10 ms: the 20 s flights below cost 2,000 steps instead of 20,000."""
    return default_aircraft("gk", 1e-2)


def fixed_point_residual(aircraft, op):
    x_next = np.array(aircraft.step(op.state, op.control, op.control, op.control)[0]).ravel()
    advanced = op.state.copy()
    advanced[aircraft.state_layout.r] += aircraft.h * op.state[aircraft.state_layout.v]
    return x_next - advanced


def test_trim_is_the_discrete_fixed_point_to_round_off(gk):
    op = trim(gk, 15.0)
    assert op.residual <= 1e-13
    assert np.abs(fixed_point_residual(gk, op)).max() <= 1e-13  # recomputed independently
    assert op.step_health <= 1e-12                                 # DEL residual at the trim
    # the GK states sit at p0(alpha) and the wings are level and symmetric
    p = op.state[gk.state_layout.p]
    np.testing.assert_array_equal(p, np.array(gk.p0_of_interval(op.state, op.control, op.control)).ravel())
    assert op.values["roll"] == 0 and op.values["yaw"] == 0 and op.beta_deg == 0
    # docs/aircraft.md quotes: pitch 3.47 deg, elevator -4.25 deg, throttle 0.110 (the profile-drag
    # section with the CFD delays, measured 3.4654 deg, -4.2543 deg, 0.1105; the seed-form section
    # flew 3.60 deg, -4.5 deg, 0.064: the profile drag floor nearly doubles the throttle)
    assert op.pitch_deg == pytest.approx(3.47, abs=0.01)
    assert op.elevator_deg == pytest.approx(-4.25, abs=0.05)
    assert op.throttle == pytest.approx(0.110, abs=1e-3)
    assert op.alpha_deg == pytest.approx(op.pitch_deg, abs=1e-12)  # level flight: alpha = pitch


def test_level_flight_start_is_the_trim(gk):
    op = trim(gk, 15.0, fixed={"sweep_left": 0.1, "sweep_right": 0.1})
    x0, control = level_flight_start(gk, 15.0, sweep=0.1)
    np.testing.assert_allclose(x0, op.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(control, op.control, rtol=0, atol=1e-10)
    assert control[CONTROLS.index("sweep_left")] == control[CONTROLS.index("sweep_right")] == 0.1


@pytest.mark.parametrize("gamma_deg", [0.0, 6.0, -2.0])
def test_steady_climb_power_balance(gk, gamma_deg):
    """Steady flight: thrust power + aerodynamic power = m g V sin(gamma) (kinetic energy
    constant, potential energy rising at m g V sin gamma)."""
    op = trim(gk, 15.0, flight_path_deg=gamma_deg)
    assert op.residual <= 1e-13
    out = gk.interval(op.state, op.control, op.control)
    thrust_power, aero_power = float(out[5]), float(out[4])
    climb_power = gk.multibody.total_mass * gk.config.environment.gravity_m_s2 * 15.0 * math.sin(math.radians(gamma_deg))
    # the step resolves the momentum balance to its Newton tolerance (DEL residual <= 1e-12 per
    # step, ~1e-9 N of force), so the power balance holds to ~1e-8 W of the ~10 W terms
    assert thrust_power + aero_power == pytest.approx(climb_power, abs=1e-8 * abs(aero_power))
    v = op.state[gk.state_layout.v]
    assert math.degrees(math.atan2(-v[2], v[0])) == pytest.approx(gamma_deg, abs=1e-12)


def test_trim_flown_20_s_stays_at_the_trim(gk_coarse):
    """Flown 20 s (2,000 steps of 10 ms) with constant controls, every state stays at the trim
    to 1e-8 (position relative to the advancing trim position)."""
    ac = gk_coarse
    op = trim(ac, 15.0)
    tr = sim.simulate(ac, op.state, ControlSchedule.constant(op.control), 20.0)
    expected = np.tile(op.state, (tr.steps + 1, 1))
    expected[:, ac.state_layout.r] += tr.t[:, None] * op.state[ac.state_layout.v]
    assert np.abs(tr.states - expected).max() < 1e-8


def test_lateral_trim_variables_come_out_symmetric(gk):
    """Rudder and roll free on the symmetric aircraft: the trim puts them at zero."""
    op = trim(gk, 15.0, free=("pitch", "elevator", "throttle", "rudder", "roll"),
              guess={"rudder": 0.02, "roll": 0.01})
    assert op.residual <= 1e-13
    assert abs(op.values["rudder"]) < 1e-9 and abs(op.values["roll"]) < 1e-9
    assert op.pitch_deg == pytest.approx(trim(gk, 15.0).pitch_deg, abs=1e-7)


def test_infeasible_trims_name_the_cause_and_solver_status(gk):
    with pytest.raises(TrimError) as slow:
        trim(gk, 3.0)
    assert "no trim at 3 m/s" in str(slow.value) and "ipopt" in str(slow.value)
    assert slow.value.status in str(slow.value) and slow.value.residual > 1e-6
    # at 40 m/s the aircraft would need negative thrust: the error names the throttle limit
    with pytest.raises(TrimError) as fast:
        trim(gk, 40.0)
    assert "throttle = 0 (lower limit)" in str(fast.value) and fast.value.status in str(fast.value)
    with pytest.raises(ValueError, match="speed must be a positive"):
        trim(gk, -15.0)
    with pytest.raises(ValueError, match="unknown variable 'pitchh'"):
        trim(gk, 15.0, free=("pitchh",))
    with pytest.raises(ValueError, match="joint rates"):
        trim(gk, 15.0, free=("pitch", "sweep_left_rate"))
    with pytest.raises(ValueError, match="outside its limits"):
        trim(gk, 15.0, fixed={"sweep_left": math.radians(80)})
