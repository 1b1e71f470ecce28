"""Prescribed pitching: GK loops against an independent ODE integration and the quasistatic limit."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dynamics.aerofoil import p0, p_rate, quasistatic_coefficients, thin_symmetric_section
from dynamics.pitching import (PitchingMotion, loop_area, simulate_lag, simulate_pitching,
                               simulate_prescribed)

PARAMS = thin_symmetric_section()


def _reference_p(motion, cycles, times):
    """High-accuracy solution of tau1 dp/dt = p0(alpha - tau2 alpha_dot) - p (DOP853, rtol 1e-12)."""
    def rate(t, y):
        return [float(p_rate(y[0], motion.alpha(t), motion.alpha_rate(t), motion.airspeed, motion.semichord, PARAMS))]

    solution = solve_ivp(rate, [0.0, cycles * motion.period], [float(p0(motion.alpha(0.0), PARAMS))],
                         method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
    return solution.sol(times)[0]


@pytest.mark.parametrize("k", [0.175, 0.7])
def test_pitching_loop_matches_independent_ode_integration(k):
    motion = PitchingMotion(15.0, 10.0, k)
    cycles = 4
    history = simulate_pitching(PARAMS, motion, cycles=cycles, steps_per_cycle=12000)
    reference = _reference_p(motion, cycles, history.time + (cycles - 1) * motion.period)
    assert np.max(np.abs(history.p - reference)) < 1e-6


def test_exponential_update_is_second_order():
    motion = PitchingMotion(12.0, 8.0, 0.35)
    errors = []
    for steps in (500, 1000, 2000):
        history = simulate_pitching(PARAMS, motion, cycles=2, steps_per_cycle=steps)
        errors.append(np.max(np.abs(history.p - _reference_p(motion, 2, history.time + motion.period))))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


def test_loop_collapses_onto_quasistatic_curve_as_k_goes_to_zero():
    differences = []
    for k in (0.1, 0.01, 0.001):
        history = simulate_pitching(PARAMS, PitchingMotion(15.0, 10.0, k), cycles=3, steps_per_cycle=4000)
        cl_quasistatic = quasistatic_coefficients(history.alpha, PARAMS)[0]
        differences.append(np.max(np.abs(history.cl - cl_quasistatic)))
    assert differences[0] > differences[1] > differences[2]
    assert differences[2] < 0.02 * differences[0]


def test_stall_delay_and_hysteresis_at_k_0175():
    history = simulate_pitching(PARAMS, PitchingMotion(15.0, 10.0, 0.175))
    quasistatic_max = np.max(quasistatic_coefficients(np.radians(np.linspace(5, 25, 2001)), PARAMS)[0])
    assert history.cl.max() > quasistatic_max + 0.1
    assert loop_area(history.alpha, history.cl) > 0.01
    # stall (cl maximum) happens at a higher angle than quasistatic stall
    stall_dynamic = history.alpha[np.argmax(history.cl)]
    grid = np.radians(np.linspace(5, 25, 2001))
    stall_quasistatic = grid[np.argmax(quasistatic_coefficients(grid, PARAMS)[0])]
    assert stall_dynamic > stall_quasistatic


def test_deep_stall_cl_max_grows_with_reduced_frequency():
    cl_max = [simulate_pitching(PARAMS, PitchingMotion(15.0, 10.0, k)).cl.max() for k in (0.175, 0.35, 0.70)]
    assert cl_max[0] < cl_max[1] < cl_max[2]


def test_prescribed_series_replays_a_sinusoid():
    motion = PitchingMotion(15.0, 10.0, 0.175)
    reference = simulate_pitching(PARAMS, motion, cycles=5, steps_per_cycle=4000)
    samples = reference.time[:-1:40]
    replay = simulate_prescribed(PARAMS, samples, motion.alpha(samples), motion.airspeed, motion.chord,
                                 steps_per_sample=40, periodic=True, p_initial=reference.p[0])
    # cubic periodic spline of 100 samples per cycle: alpha errors ~1e-7, p follows
    assert np.max(np.abs(replay.p - reference.p[:-1:40][: replay.p.size])) < 1e-4


def test_bad_input_is_rejected_with_field_names():
    with pytest.raises(ValueError, match="chord"):
        PitchingMotion(15.0, 10.0, 0.1, chord=-0.2)
    with pytest.raises(ValueError, match="airspeed"):
        PitchingMotion(15.0, 10.0, 0.1, airspeed=0.0)
    with pytest.raises(ValueError, match="alpha"):
        simulate_lag(PARAMS, [0, 1, 2], [0.1, float("inf")], [0, 0], 10.0, 0.1)
    with pytest.raises(ValueError, match="alpha_mean_deg"):
        PitchingMotion(float("nan"), 10.0, 0.1)
