"""Wing-joint torques and actuator energy (dynamics.actuator_energy) against the energy balance.

The joints' work is the only energy the integrator does not account for otherwise: with the
aerodynamics off and the throttle at 0 it is the change of T + V (the aircraft's interval energy,
an independent evaluation of the Lagrangian), with quasistatic aerodynamics that less the
aerodynamic and propulsive work (the interval's aero_power, thrust_power).  The discretisation
is second order (the errors of two steps, measured 1.0e-5 and 2.5e-6 J in vacuum at 1 and 0.5 ms).
Analytic: in free fall in vacuum held joints need no torque (gravity loads every part alike).
"""
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.actuator_energy import (actuator_energy, flight_actuator_energy, joint_interval_function,
                                               joint_node_function, joint_torques)
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.layouts import ANGLE_NAMES
from gkflight.dynamics.schedule import ControlSchedule

#: symmetric sweep out and back, incidence up and down (deg), at a fixed throttle
MOTION = {"time_s": [0.0, 0.1, 0.4, 0.5, 0.8, 1.0], "sweep_deg": [0, 0, 30, 30, 10, 10],
          "incidence_deg": [0, 0, 0, 20, 20, 0]}


def flight(aero, h, throttle=0.0):
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero=aero, h=h)
    x0 = aircraft.initial_state() if aero == "none" else aircraft.level_flight_state(15.0)
    schedule = ControlSchedule.from_columns({**MOTION, "throttle": [throttle] * len(MOTION["time_s"])}, "<motion>")
    trajectory = sim.simulate(aircraft, x0, schedule, 1.0, check_limits=False, warn_alpha_range=False)
    return aircraft, trajectory


def balance(aircraft, states, controls):
    """(joints' work int sum_j P_j dt, change of T + V less the aerodynamic and propulsive work)."""
    previous = np.vstack([controls[:1], controls[:-1]])
    out = aircraft.interval.map(states.shape[0])(states.T, previous.T, controls.T)
    energy, external = np.array(out[6]).ravel(), np.array(out[4]).ravel() + np.array(out[5]).ravel()
    h = aircraft.h
    tau = joint_torques(aircraft.config, aircraft.aero, aircraft.h, states, controls)
    power = (tau * controls[:-1, CONTROLS.rates]).sum(axis=1)
    return h * power.sum(), energy[-1] - energy[0] - h * 0.5 * (external[1:] + external[:-1]).sum()


def test_joint_work_is_the_change_of_mechanical_energy_in_vacuum_to_second_order():
    errors = []
    for h in (1e-3, 5e-4):
        aircraft, trajectory = flight("none", h)
        states, controls = trajectory.states, trajectory.controls
        work, change = balance(aircraft, states, controls)
        errors.append(abs(work - change))
        report = actuator_energy(aircraft.config, aircraft.aero, aircraft.h, states, controls)
        assert abs(change) > 5e-3 and report.total_energy_j > 10 * abs(change)   # most work comes back
        assert errors[-1] < 1e-4 * report.total_energy_j
    assert 3.5 < errors[0] / errors[1] < 4.5, errors


@pytest.fixture(scope="module")
def quasistatic_flight():
    return flight("quasistatic", 1e-3, throttle=0.3)


def test_joint_work_closes_the_energy_balance_with_aerodynamics(quasistatic_flight):
    """Quasistatic strips: without the generalised aerodynamic force Q the balance would be off
    by far more than the discretisation error."""
    aircraft, trajectory = quasistatic_flight
    states, controls = trajectory.states, trajectory.controls
    work, change = balance(aircraft, states, controls)
    assert abs(work - change) < 1e-4 * abs(change)                     # measured 4.6e-5 relative
    previous = np.vstack([controls[:1], controls[:-1]])
    Q = np.array(joint_interval_function(aircraft.config, aircraft.aero, aircraft.h).map(states.shape[0])(states.T, previous.T, controls.T)[2]).T
    aero_work = aircraft.h * (0.5 * (Q[1:] + Q[:-1]) * controls[:-1, CONTROLS.rates]).sum()
    assert abs(aero_work) > 100 * abs(work - change)


def test_symmetric_motion_loads_both_wings_alike_and_reports_per_joint(quasistatic_flight):
    aircraft, trajectory = quasistatic_flight
    report = flight_actuator_energy(aircraft.config, trajectory)
    assert report.joint_names == tuple(ANGLE_NAMES)
    for joint in ("sweep", "dihedral", "incidence"):
        left, right = ANGLE_NAMES.index(f"{joint}_left"), ANGLE_NAMES.index(f"{joint}_right")
        assert report.energy_j[left] == pytest.approx(report.energy_j[right], rel=1e-9)
        assert report.peak_torque_n_m[left] == pytest.approx(report.peak_torque_n_m[right], rel=1e-9)
    dihedral = ANGLE_NAMES.index("dihedral_left")
    assert report.energy_j[dihedral] == 0.0 and report.peak_torque_n_m[dihedral] > 0.0   # held: loaded, no work
    sweep = ANGLE_NAMES.index("sweep_left")
    assert 0 < report.positive_work_j[sweep] <= report.energy_j[sweep]
    assert report.total_energy_j == pytest.approx(sum(report.energy_j), rel=1e-12)
    assert max(report.peak_power_w) <= report.total_peak_power_w <= sum(report.peak_power_w)
    numbers = report.as_dict()
    assert numbers["energy_j"] == report.total_energy_j and set(numbers["joints"]) == set(ANGLE_NAMES)
    with pytest.raises(ValueError, match="the flight has 12 strips, the aircraft 40"):
        flight_actuator_energy(load_aircraft(DEFAULT_AIRCRAFT), trajectory)


def test_node_function_is_the_discrete_torque_and_the_reports_numbers(quasistatic_flight):
    """The symbolic node torque and power (the designer's limits) against the discrete
    Euler-Lagrange torque assembled here from the intervals' p, G and Q (module docstring), and
    the report's per-joint peaks, energy and positive work against them, to 1e-12."""
    aircraft, trajectory = quasistatic_flight
    states, controls = trajectory.states, trajectory.controls
    h, K = aircraft.h, states.shape[0] - 1
    previous = np.vstack([controls[:1], controls[:-1]])          # c_{-1} = c_0
    interval = joint_interval_function(aircraft.config, aircraft.aero, h).map(K + 1)
    p, G, Q = (np.array(a).T for a in interval(states.T, previous.T, controls.T))
    expected = (p[1:] - p[:-1]) / h - 0.5 * (G[1:] + G[:-1]) - 0.5 * (Q[1:] + Q[:-1])
    node = joint_node_function(aircraft.config, aircraft.aero, h).map(K)
    tau, power = (np.array(a).T for a in node(states[:-1].T, states[1:].T, previous[:-1].T, controls[:-1].T,
                                              controls[1:].T))
    scale = np.abs(expected).max()
    assert scale > 1.0                                            # N m: the joints are loaded
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-12 * scale)
    np.testing.assert_array_equal(power, tau * controls[:-1, CONTROLS.rates])
    report = actuator_energy(aircraft.config, aircraft.aero, h, states, controls)
    np.testing.assert_allclose(report.peak_torque_n_m, np.abs(tau).max(axis=0), rtol=1e-12, atol=0)
    np.testing.assert_allclose(report.peak_power_w, np.abs(power).max(axis=0), rtol=1e-12, atol=0)
    np.testing.assert_allclose(report.energy_j, h * np.abs(power).sum(axis=0), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(report.positive_work_j, h * np.maximum(power, 0).sum(axis=0), rtol=1e-12, atol=1e-15)


def test_held_joints_need_no_torque_in_free_fall():
    """Vacuum, gravity on, wings held at 20 deg sweep, 10 deg dihedral, 30 deg incidence, the
    aircraft dropped from rest: every part falls alike, so the joints carry nothing (while the
    weight of a wing about its hinge is m g |arm| ~ 0.6 N m)."""
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(2, 1, 1), aero="none", h=1e-3)
    schedule = ControlSchedule.from_columns({"time_s": [0.0, 1.0], "sweep_deg": [20.0, 20.0],
                                             "dihedral_deg": [10.0, 10.0], "incidence_deg": [30.0, 30.0]}, "<held>")
    trajectory = sim.simulate(aircraft, aircraft.initial_state(), schedule, 0.5, check_limits=False)
    tau = joint_torques(aircraft.config, aircraft.aero, aircraft.h, trajectory.states, trajectory.controls)
    assert np.abs(tau).max() < 1e-9
