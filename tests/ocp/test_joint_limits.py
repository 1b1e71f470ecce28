"""The wing joints' torque and power limits of a spec (``[path] joint_torque_max_n_m``,
``joint_power_max_w``; docs/manoeuvres.md, "Path constraints").

On a short pull-up of the reduced aircraft (2 + 1 + 1 strips, quasistatic), limits below the
free design's peaks (the dihedral's power at half its peak, the sweep's torque at 0.7 of its
peak) are met at every node by the limited design and are active there: its peaks, measured by
the actuator report (``dynamics.actuator_energy`` on the design's own trajectory, the same
definition the rows use), equal the limits to 1e-6 relative.  The design's path checks report
exactly those peaks.  Without the keys the NLP has no joint rows.
"""
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.actuator_energy import flight_actuator_energy
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.layouts import ANGLE_NAMES, WING_SIDES
from gkflight.ocp.design import build_design
from gkflight.ocp.design_checks import path_checks
from gkflight.ocp.evaluation import ocp_trajectory
from gkflight.ocp.manoeuvre import ManoeuvreSpec
from gkflight.ocp.spec_file import SpecError

#: a pull-up to 40 deg in 0.6 s: the dihedral and sweep joints work hard, the solve takes seconds
PULL_UP = {"name": "pull_up", "start": {"speed_m_s": 15.0},
           "time": {"horizon_s": 0.6, "h_s": 0.01, "steps_per_interval": 10},
           "controls": {"channels": ["throttle", "elevator", "sweep", "dihedral", "incidence"]},
           "events": [{"name": "pitch_up", "quantity": "pitch", "time_s": 0.6, "lower_deg": 40.0}],
           "terminal": {"kind": "none"}, "objective": {"effort": 0.1, "altitude": 1.0}}
POWER_FRACTION, TORQUE_FRACTION = 0.5, 0.7


def _design(aircraft, path, guess=None):
    problem = build_design(aircraft, ManoeuvreSpec.from_table(PULL_UP | {"path": path}, "<pull_up>"))
    solution = problem.solve(guess)
    assert solution.status == "Solve_Succeeded", solution.nlp.message
    report = flight_actuator_energy(aircraft.config, ocp_trajectory(problem, solution))
    return problem, solution, report


@pytest.fixture(scope="module")
def designs():
    """(aircraft, free design, limited design, limits): each design (problem, solution, report)."""
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(2, 1, 1), aero="quasistatic", h=0.01)
    free = _design(aircraft, {})
    peak_power, peak_torque = (dict(zip(ANGLE_NAMES, getattr(free[2], key))) for key in ("peak_power_w",
                                                                                           "peak_torque_n_m"))
    limits = {"joint_power_max_w": {"dihedral": POWER_FRACTION * peak_power["dihedral_left"]},
              "joint_torque_max_n_m": {"sweep": TORQUE_FRACTION * peak_torque["sweep_left"]}}
    problem, solution, _ = free
    limited = _design(aircraft, limits, solution.y * problem.transcription.nominal)   # from the free design
    return aircraft, free, limited, limits


def _peaks(report, key, joint):
    return [getattr(report, key)[ANGLE_NAMES.index(f"{joint}_{side}")] for side in WING_SIDES]


def test_limited_design_meets_its_joint_limits_at_every_node_and_they_are_active(designs):
    _, (free_problem, _, free), (problem, solution, report), limits = designs
    for key, name, table in (("peak_power_w", "dihedral", "joint_power_max_w"),
                             ("peak_torque_n_m", "sweep", "joint_torque_max_n_m")):
        limit = limits[table][name]
        assert min(_peaks(free, key, name)) > 1.4 * limit                 # the free design exceeds it
        peaks = _peaks(report, key, name)                                 # the max over every node 0..K-1
        assert max(peaks) <= limit * (1 + 1e-9), (name, peaks, limit)
        np.testing.assert_allclose(peaks, limit, rtol=1e-6, atol=0)       # active
    names = problem.transcription.nlp_problem()[4]
    K = problem.transcription.K
    assert sum(n.startswith("joint_power[") for n in names) == sum(n.startswith("joint_torque[") for n in names)
    assert sum(n.startswith("joint_power[") for n in names) == K * len(WING_SIDES)   # one joint, both wings
    assert not any(n.startswith("joint_") for n in free_problem.transcription.nlp_problem()[4])


def test_path_checks_report_the_actuator_peaks_of_the_design(designs):
    _, _, (problem, solution, report), _ = designs
    path = path_checks(problem, solution)
    for key, table in (("peak_power_w", "joint_power_max_w"), ("peak_torque_n_m", "joint_torque_max_n_m")):
        np.testing.assert_allclose([path[table][n] for n in ANGLE_NAMES], getattr(report, key), rtol=1e-12, atol=0)


def test_joint_limits_need_strip_theory_and_name_the_key():
    config = load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2).replace(induced="lifting-line")
    aircraft = build_aircraft(config, aero="quasistatic", h=0.01)
    spec = ManoeuvreSpec.from_table(PULL_UP | {"path": {"joint_power_max_w": {"sweep": 5.0}}}, "<pull_up>")
    with pytest.raises(SpecError) as error:
        build_design(aircraft, spec)
    assert error.value.key == "path.joint_power_max_w" and "strip theory" in str(error.value)
