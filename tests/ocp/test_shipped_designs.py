"""The shipped designs of the manoeuvre specs (cases/manoeuvres/designs/, docs/manoeuvres.md):
each converged, replays at its step to <= 1e-8 from the OCP's start (the simulator flying its
schedule against the OCP's states), keeps every node inside its path constraints and control
limits, and flown at 1 ms on the full aircraft from its own trim meets every event of its spec:
open loop, or else closed loop by its spec's ``[tracker]`` (ocp.design_tracking), the hold after
it within 5 deg of the final trim's pitch.  Full size: slow."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from gkflight.cases.paths import CASES_DIR, DEFAULT_AIRCRAFT
from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.design import build_design
from gkflight.ocp.design_checks import event_checks, path_checks
from gkflight.ocp.design_tracking import design_tracking_reference, fly_tracked
from gkflight.ocp.evaluation import evaluate_design
from gkflight.ocp.manoeuvre import ManoeuvreSpec
from gkflight.ocp.strategy import load_warm_start, saved_strips

DESIGNS = CASES_DIR / "manoeuvres" / "designs"
SHIPPED = sorted(path.name[:-len("_solution.npz")] for path in DESIGNS.glob("*_solution.npz"))


def _spec_and_aero(name: str):
    spec_name, aero = name.rsplit("_", 1)
    return ManoeuvreSpec.load(CASES_DIR / "manoeuvres" / f"{spec_name}.toml"), aero


def test_every_shipped_design_has_its_summary_with_the_optima():
    assert SHIPPED, "no design shipped"
    for name in SHIPPED:
        summary = json.loads((DESIGNS / f"{name}_summary.json").read_text())
        assert summary["converged"] and summary["solver_status"] == "Solve_Succeeded"
        best = min((o for o in summary["optima"] if o["converged"]), key=lambda o: o["objective"])
        assert best["start"] == summary["best_start"] and best["objective"] == pytest.approx(summary["objective"])
        # open loop, or closed loop by the spec's tracker (a design run without one has no tracked_1ms)
        assert summary["events_met_1ms"] or summary["tracked_1ms"]["events_met"], name


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_design_replays_meets_its_path_and_flies_its_events_at_1_ms(name):
    spec, aero = _spec_and_aero(name)
    solution_file = DESIGNS / f"{name}_solution.npz"
    config = load_aircraft(DEFAULT_AIRCRAFT)
    strips = saved_strips(solution_file)
    aircraft = build_aircraft(config.with_strips(*strips) if strips else config, aero=aero, h=spec.h)
    problem = build_design(aircraft, spec)
    with np.load(solution_file) as data:     # the design as shipped: its states and node controls
        assert str(data["status"]) == "Solve_Succeeded"
        solution = SimpleNamespace(states=data["states"], controls=data["controls"],
                                   times=spec.h * np.arange(data["states"].shape[0]))
    assert load_warm_start(solution_file, problem) is not None     # of this spec's NLP sizes
    evaluation = evaluate_design(problem, solution, config)
    assert evaluation.replay_error <= 1e-8
    # path constraints and control limits at every node
    path, p = path_checks(problem, solution), spec.path
    if p.load_factor_max is not None:
        assert path["load_factor_max"] <= p.load_factor_max + 1e-6
    if p.hinge_force_max_n is not None:
        assert max(path["hinge_force_max_n"]) <= p.hinge_force_max_n + 1e-6
    for key in ("joint_torque_max_n_m", "joint_power_max_w"):
        for joint, limit in getattr(p, key) or ():
            assert max(path[key][f"{joint}_{side}"] for side in ("left", "right")) <= limit * (1 + 1e-6), (key, joint)
    if p.altitude_min_m is not None:
        assert path["altitude_min_m"] >= p.altitude_min_m - 1e-6
    if p.body_alpha_deg is not None:
        assert p.body_alpha_deg[0] - 1e-6 <= path["body_alpha_min_deg"] <= path["body_alpha_max_deg"] <= \
            p.body_alpha_deg[1] + 1e-6
    C, limits = solution.controls, config.wing.limits
    for joint in ("sweep", "dihedral", "incidence"):
        low, high = np.radians(limits.angle_limits_deg(joint))
        rate = math.radians(limits.rate_limit_deg_s(joint))
        for side in ("left", "right"):
            assert np.all(C[:, CONTROLS.index(f"{joint}_{side}")] >= low - 1e-8)
            assert np.all(C[:, CONTROLS.index(f"{joint}_{side}")] <= high + 1e-8)
            assert np.abs(C[:, CONTROLS.index(f"{joint}_{side}_rate")]).max() <= rate + 1e-8
    assert np.all((C[:, CONTROLS.throttle] >= -1e-9) & (C[:, CONTROLS.throttle] <= 1 + 1e-9))
    # the events on the OCP and flown at 1 ms on the full aircraft
    X = problem.full_states(solution.states)
    for event in event_checks(spec, X, spec.h, problem.event_steps, spec.h):
        assert event["met"], event
    open_loop = event_checks(spec, evaluation.trajectory_1ms.states, 1e-3, problem.event_steps, spec.h)
    if evaluation.failure_1ms is None and all(event["met"] for event in open_loop):
        return
    # else it must fly closed loop by its spec's tracker, and hold the final trim after it
    assert spec.tracker is not None, open_loop
    fine = evaluation.aircraft_1ms
    reference = design_tracking_reference(fine, X, solution.controls, spec.h, spec.steps_per_interval,
                                          spec.tracker.reference)
    tracked = fly_tracked(fine, reference, spec.hold_s, spec.tracker.tracking_weights(), spec.h)
    assert tracked.failure is None
    for event in event_checks(spec, tracked.trajectory.states, 1e-3, problem.event_steps, spec.h):
        assert event["met"], event
    K, q = reference.steps, fine.state_layout.q
    pitch = np.degrees([quat.to_euler(v)[1] for v in tracked.trajectory.states[K:, q]])
    hold_pitch = math.degrees(quat.to_euler(tracked.gains.hold_state[q])[1])
    assert np.abs(pitch - hold_pitch).max() <= 5.0
