"""The lagged-angle drives of the GK lag (dynamics/angle_lag.py): ``gk_drive`` "lag" and "pade".

* A step in alpha: the lagged angle is the analytic response, alpha_d = alpha (1 - exp(-t / tau2))
  ("lag") and alpha (1 - 2 exp(-2 t / tau2)) ("pade"), to round-off at any step (the first-order
  hold is exact for piecewise-linear alpha).
* A smooth input: the lagged angle and p converge at second order in h to the analytic response
  (and to a fine-step reference), error below 1e-8 at the finest step.
* The drive stays bounded where the Taylor drive does not: at k = 1.40 alpha_d stays within the
  motion's range while alpha - tau2 alpha_dot leaves it by sqrt(1 + (k t2)^2).
* The wrap: a lagged angle across +-180 deg follows the short way round.
* Aerofoil files carry ``gk_drive`` only when it is not "taylor"; bad values are named.
"""
import math

import casadi as ca
import numpy as np
import pytest

from gkflight.dynamics.aerofoil import AerofoilParameters, p0, thin_symmetric_section, time_constants
from gkflight.dynamics.angle_lag import (ANGLE_LAG_DRIVES, drive_angle, lag_drive_step, lag_drive_update,
                                         lagged_angle_update, uses_angle_lag)
from gkflight.dynamics.pitching import PitchingMotion, cycles_to_periodic, simulate_lag_states, simulate_pitching

SPEED, SEMICHORD = 15.0, 0.125
SECTION = thin_symmetric_section().replace(t1=4.0, t2=5.0, clip_p0=True)


def _section(drive):
    return SECTION.replace(gk_drive=drive)


@pytest.mark.parametrize("drive", ANGLE_LAG_DRIVES)
@pytest.mark.parametrize("steps", [7, 40, 400])
def test_a_step_in_alpha_gives_the_analytic_lagged_angle(drive, steps):
    params = _section(drive)
    _, tau2 = time_constants(SPEED, SEMICHORD, params)
    alpha1 = math.radians(12.0)
    time = np.linspace(0.0, 4 * tau2, steps + 1)
    _, x = simulate_lag_states(params, time, np.full(steps, alpha1), np.zeros(steps), SPEED, SEMICHORD,
                               lagged_angle_initial=0.0)
    alpha_d = np.asarray(drive_angle(x, alpha1, params))
    expected = (alpha1 * (1 - np.exp(-time / tau2)) if drive == "lag"
                else alpha1 * (1 - 2 * np.exp(-2 * time / tau2)))
    np.testing.assert_allclose(alpha_d, expected, rtol=0, atol=1e-14)


def _ramp_response(time, tau, tau_r, alpha1):
    """tau x' = alpha - x, x(0) = 0, for alpha = alpha1 (1 - exp(-t / tau_r))."""
    return alpha1 * (1 - (tau * np.exp(-time / tau) - tau_r * np.exp(-time / tau_r)) / (tau - tau_r))


@pytest.mark.parametrize("drive", ANGLE_LAG_DRIVES)
def test_a_smooth_input_converges_at_second_order(drive):
    params = _section(drive)
    _, tau2 = time_constants(SPEED, SEMICHORD, params)
    tau = tau2 if drive == "lag" else tau2 / 2
    tau_r, alpha1, end = 0.3 * tau2, math.radians(25.0), 3 * tau2

    def run(steps):
        time = np.linspace(0.0, end, steps + 1)
        mid = 0.5 * (time[1:] + time[:-1])
        alpha = alpha1 * (1 - np.exp(-mid / tau_r))
        rate = alpha1 / tau_r * np.exp(-mid / tau_r)
        p, x = simulate_lag_states(params, time, alpha, rate, SPEED, SEMICHORD, p_initial=1.0,
                                   lagged_angle_initial=0.0)
        return time, p, x

    x_errors, p_values = [], []
    for steps in (1600, 3200, 6400, 12800):
        time, p, x = run(steps)
        x_errors.append(np.max(np.abs(x - _ramp_response(time, tau, tau_r, alpha1))))
        p_values.append(p[-1])
    _, p_fine, _ = run(204800)
    p_errors = np.abs(np.array(p_values) - p_fine[-1])
    for errors in (x_errors, p_errors):
        orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        np.testing.assert_allclose(orders, 2.0, atol=0.1)
    assert x_errors[-1] < 1e-8 and p_errors[-1] < 1e-8, (x_errors, p_errors)


def test_the_lagged_drives_stay_in_the_motions_range_at_high_k():
    """At k = 1.40, 15 +- 10 deg, t2 = 5: alpha - tau2 alpha_dot reaches 15 -+ 10 sqrt(1 + 49) deg
    (about -56 deg), while the lagged angles stay within 5..25 deg."""
    motion = PitchingMotion(15.0, 10.0, 1.4, chord=2 * SEMICHORD, airspeed=SPEED)
    t = np.linspace(0.0, motion.period, 257)
    _, tau2 = time_constants(SPEED, SEMICHORD, SECTION)
    taylor = np.degrees(motion.alpha(t) - tau2 * motion.alpha_rate(t))
    assert taylor.min() == pytest.approx(15.0 - 10.0 * math.hypot(1.0, 1.4 * 5.0), abs=0.05)
    for drive in ANGLE_LAG_DRIVES:
        params = _section(drive)
        cycles = cycles_to_periodic(params, motion)
        steps = 512
        time = np.linspace(0.0, cycles * motion.period, cycles * steps + 1)
        mid = 0.5 * (time[1:] + time[:-1])
        alpha_mid = motion.alpha(mid)
        _, x = simulate_lag_states(params, time, alpha_mid, motion.alpha_rate(mid), SPEED, SEMICHORD)
        alpha_d = np.degrees(np.asarray(drive_angle(0.5 * (x[1:] + x[:-1]), alpha_mid, params)))[-steps:]
        assert 5.0 - 1e-9 <= alpha_d.min() and alpha_d.max() <= 25.0 + 1e-9, (drive, alpha_d.min(), alpha_d.max())
        history = simulate_pitching(params, motion, cycles=cycles, steps_per_cycle=steps)
        assert history.periodicity_error < 1e-9


def test_the_lagged_angle_takes_the_short_way_across_180_deg():
    """x = 179 deg, alpha = -179 deg: x moves up by a fraction of 2 deg (not down by 358)."""
    params = _section("lag")
    _, tau2 = time_constants(SPEED, SEMICHORD, params)
    x_next = lagged_angle_update(math.radians(179.0), math.radians(-179.0), 0.0, SPEED, SEMICHORD, tau2, params)
    assert math.degrees(x_next) == pytest.approx(179.0 + 2.0 * (1 - math.exp(-1.0)), rel=1e-12)
    pade = _section("pade")
    # 2 x - alpha = 2 (179) - (-179) = 537 deg = 177 deg, reached from alpha the short way (-183 deg)
    assert math.degrees(drive_angle(math.radians(179.0), math.radians(-179.0), pade)) == pytest.approx(-183.0)


def test_numpy_and_casadi_give_the_same_update():
    params = _section("pade")
    args = (0.7, 0.2, 0.25, 3.0, SPEED, SEMICHORD, 1e-3)
    numeric = lag_drive_update(*args[:6], args[6], params)
    symbols = [ca.SX.sym(n) for n in ("p", "x", "a", "r")]
    function = ca.Function("f", symbols, list(lag_drive_update(*symbols, SPEED, SEMICHORD, 1e-3, params)))
    np.testing.assert_allclose([float(v) for v in function(*args[:4])], [float(v) for v in numeric], rtol=1e-15)
    # the two-ended form is the midpoint form at node_inputs' midpoint inputs
    two_ended = lag_drive_step(0.7, 0.2, 0.25 - 1.5e-3, 0.25 + 1.5e-3, SPEED, SPEED, SEMICHORD, 1e-3, params)
    np.testing.assert_allclose([float(v) for v in two_ended], [float(v) for v in numeric], rtol=1e-14)
    # the steady state: alpha_d = x = alpha, p = p0(alpha)
    steady = lag_drive_update(float(p0(0.25, params)), 0.25, 0.25, 0.0, SPEED, SEMICHORD, 1e-3, params)
    assert [float(v) for v in steady] == pytest.approx([float(p0(0.25, params)), 0.25], abs=1e-15)


def test_aerofoil_files_carry_gk_drive_only_when_not_taylor(tmp_path):
    section = thin_symmetric_section()
    assert section.gk_drive == "taylor" and "gk_drive" not in section.to_dict()
    assert not uses_angle_lag(section)
    for drive in ANGLE_LAG_DRIVES:
        path = section.replace(gk_drive=drive).save_json(tmp_path / f"{drive}.json")
        assert AerofoilParameters.load_json(path).gk_drive == drive
        assert uses_angle_lag(AerofoilParameters.load_json(path))


def test_bad_gk_drive_values_are_named():
    data = thin_symmetric_section().to_dict() | {"gk_drive": "pad"}
    with pytest.raises(ValueError, match=r"bad.json: AerofoilParameters.gk_drive must be one of 'taylor', 'lag', "
                                         r"'pade', got 'pad'"):
        AerofoilParameters.from_dict(data, source="bad.json")
    with pytest.raises(ValueError, match=r"AerofoilParameters.t2 must be > 0 with gk_drive 'lag'"):
        thin_symmetric_section().replace(t2=0.0, gk_drive="lag")
    with pytest.raises(ValueError, match="gk_drive must be one of"):
        thin_symmetric_section().replace(gk_drive=None)
