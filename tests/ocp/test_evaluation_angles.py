"""Pitch and flight path of the design evaluation (ocp/evaluation.py) in 3-D.

The summary numbers take the spec's own quantities (the events'): in symmetric flight they are
the planar angles the summaries always had (2 atan2(q2, q0), beyond 90 deg; atan2(-v_down,
v_north)) to 1e-12; a flight heading south (yawed 180 deg) in level flight has flight path 0
and the pitch of the same flight heading north (the planar forms gave 180 deg and a pitch
through the yaw).
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from gkflight.dynamics import quaternion as quat
from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import StateLayout, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.layouts import BASE_STATE_NAMES
from gkflight.ocp.evaluation import design_metrics, flight_angle_deg, hold_numbers, is_symmetric, trim_finish_numbers
from gkflight.ocp.trim import level_flight_start

SPEED = 15.0


def _flight(yaw: float, pitch_deg, path_deg):
    """(q, v): attitudes (n, 4) at the pitches and velocities (n, 3) at the flight paths (deg),
    wings level, heading and track ``yaw`` (rad)."""
    q = np.array([quat.from_euler(yaw, math.radians(p), 0.0) for p in pitch_deg])
    gamma = np.radians(path_deg)
    v = SPEED * np.column_stack([np.cos(gamma) * math.cos(yaw), np.cos(gamma) * math.sin(yaw), -np.sin(gamma)])
    return q, v


def _planar(q, v):
    """The planar forms the summaries used before (symmetric flight only)."""
    return np.degrees(2 * np.arctan2(q[:, quat.Q2], q[:, quat.Q0])), np.degrees(np.arctan2(-v[:, quat.DOWN],
                                                                                         v[:, quat.NORTH]))


def _problem_and_solution(q, v, asymmetric: bool):
    """A design's stand-ins for design_metrics: full states of the rigid body, node times."""
    n = q.shape[0]
    X = np.zeros((n, len(BASE_STATE_NAMES)))
    X[:, StateLayout.q], X[:, StateLayout.v] = q, v
    layout = SimpleNamespace(q=StateLayout.q, v=StateLayout.v, omega=StateLayout.omega, index=BASE_STATE_NAMES.index)
    problem = SimpleNamespace(full_states=lambda states: states, aircraft=SimpleNamespace(state_layout=layout),
                              spec=SimpleNamespace(asymmetric=asymmetric), pitch_node_step=n // 2,
                              trim_pitch=math.radians(3.0))
    return problem, SimpleNamespace(states=X, times=0.01 * np.arange(n))


PITCH_DEG = [3.0, 40.0, 89.9999, 90.0, 95.0, 120.0, 170.0, 60.0, -20.0, 4.0]
PATH_DEG = [0.0, 10.0, 30.0, 45.0, 60.0, 20.0, -10.0, -40.0, -5.0, 1.5]


def test_symmetric_flight_gives_the_planar_numbers():
    q, v = _flight(0.0, PITCH_DEG, PATH_DEG)
    pitch, path = _planar(q, v)
    np.testing.assert_allclose(flight_angle_deg("pitch", q, True), pitch, rtol=0, atol=1e-12)
    np.testing.assert_allclose(flight_angle_deg("flight_path", v), path, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pitch, PITCH_DEG, rtol=0, atol=1e-9)       # beyond 90 deg
    metrics = design_metrics(*_problem_and_solution(q, v, asymmetric=False))
    assert metrics["max_pitch_deg"] == pytest.approx(pitch.max(), abs=1e-12)
    assert metrics["final_pitch_deg"] == pytest.approx(pitch[-1], abs=1e-12)
    assert metrics["pitch_at_target_node_deg"] == pytest.approx(pitch[len(pitch) // 2], abs=1e-12)
    assert metrics["final_flight_path_deg"] == pytest.approx(path[-1], abs=1e-12)
    trajectory = SimpleNamespace(t=0.01 * np.arange(len(q)), q=q, t_half=0.01 * np.arange(len(q)), v_half=v,
                                 r=np.zeros((len(q), 3)))
    held = hold_numbers(trajectory, 0.05, 3.0)
    assert held["max_pitch_deviation_deg"] == pytest.approx(np.abs(pitch[5:] - 3.0).max(), abs=1e-12)
    assert held["max_flight_path_deviation_deg"] == pytest.approx(np.abs(path[5:]).max(), abs=1e-12)


def test_level_flight_heading_south_has_flight_path_0_and_the_pitch_of_heading_north():
    pitch_deg, level = [3.0, 25.0, 60.0, -15.0, 4.5], [0.0] * 5
    q_north, v_north = _flight(0.0, pitch_deg, level)
    q_south, v_south = _flight(math.pi, pitch_deg, level)
    assert np.abs(_planar(q_south, v_south)[1]).min() == pytest.approx(180.0)   # what the planar form said
    np.testing.assert_allclose(flight_angle_deg("flight_path", v_south), 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(flight_angle_deg("pitch", q_south, False), flight_angle_deg("pitch", q_north, False),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(flight_angle_deg("pitch", q_south, False), pitch_deg, rtol=0, atol=1e-12)
    north = design_metrics(*_problem_and_solution(q_north, v_north, asymmetric=True))
    south = design_metrics(*_problem_and_solution(q_south, v_south, asymmetric=True))
    for key in ("max_pitch_deg", "final_pitch_deg", "pitch_at_target_node_deg", "final_flight_path_deg",
                "final_speed_m_s"):
        assert south[key] == pytest.approx(north[key], abs=1e-12), key
    assert south["final_flight_path_deg"] == pytest.approx(0.0, abs=1e-12)
    assert is_symmetric(SimpleNamespace()) and not is_symmetric(SimpleNamespace(asymmetric=True))


def test_trimmed_finish_heading_south_is_level_and_the_same_fixed_point():
    """The trim of the start turned to heading south (q' = q_z(180 deg) q, v' = R_z(180 deg) v)
    as a design's last node: flight path as heading north (not 180 deg), the same fixed-point
    residual (the dynamics do not depend on the heading)."""
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(2, 1, 1), aero="quasistatic", h=0.01)
    x0, c = level_flight_start(aircraft, SPEED)
    layout, turn = aircraft.state_layout, quat.from_euler(math.pi, 0.0, 0.0)
    south = x0.copy()
    south[layout.q] = np.asarray(quat.multiply(turn, x0[layout.q])).ravel()
    south[layout.v] = np.asarray(quat.rotate(turn, x0[layout.v])).ravel()
    numbers = {}
    for name, x in (("north", x0), ("south", south)):
        problem = SimpleNamespace(full_states=lambda states: states, aircraft=aircraft,
                                  spec=SimpleNamespace(asymmetric=True))
        numbers[name] = trim_finish_numbers(problem, SimpleNamespace(states=np.array([x]), controls=np.array([c, c])))
    assert numbers["south"]["flight_path_deg"] == pytest.approx(numbers["north"]["flight_path_deg"], abs=1e-9)
    assert abs(numbers["north"]["flight_path_deg"]) < 1e-6
    assert numbers["south"]["fixed_point_residual"] < 1e-9
    assert numbers["south"]["speed_m_s"] == pytest.approx(SPEED, rel=1e-12)
