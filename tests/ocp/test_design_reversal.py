"""The heading reversal (cases/manoeuvres/heading_reversal.toml, docs/manoeuvres.md): an
asymmetric spec.

* Its NLP carries every state and leaves the rudder and each wing's joints free beyond the
  fixed first node, each per-wing channel on its own coefficients.
* Mirror symmetry: the plain trim rollout (no bias) keeps every lateral state exactly 0, so the
  designer's first guess needs the spec's rollout bias to leave the symmetric manifold; with it
  the guess turns (heading beyond 90 deg at the horizon).
* The shipped design breaks the symmetry for real: the two wings' joints differ by tens of
  degrees, and the heading and track at the horizon are 180 +- 5 deg on the OCP and at 1 ms
  (the rudder is free in the NLP; the optimum barely uses it).
* A design on the reduced aircraft (2 + 1 + 1 strips) converges from the shipped one and meets
  the heading events (slow).
"""
import json

import numpy as np
import pytest

from gkflight.cases.paths import CASES_DIR, DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.design import build_design
from gkflight.ocp.design_checks import event_checks
from gkflight.ocp.design_quantities import quantity_function
from gkflight.ocp.manoeuvre import ManoeuvreSpec
from gkflight.ocp.strategy import load_warm_start

SPEC = CASES_DIR / "manoeuvres" / "heading_reversal.toml"
DESIGN = CASES_DIR / "manoeuvres" / "designs" / "heading_reversal_quasistatic"
LATERAL = ("r_east", "q1", "q3", "v_east", "omega_x", "omega_z")
PER_WING = ("sweep_left", "sweep_right", "dihedral_left", "dihedral_right", "incidence_left", "incidence_right")


@pytest.fixture(scope="module")
def problem():
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(2, 1, 1), aero="quasistatic", h=0.01)
    return build_design(aircraft, ManoeuvreSpec.load(SPEC))


def _states(problem, w):
    ms = problem.transcription
    return problem.full_states(w[:(ms.K + 1) * ms.model.n_x].reshape(ms.K + 1, ms.model.n_x))


def test_reversal_nlp_frees_the_rudder_and_each_wing(problem):
    ms, spec = problem.transcription, problem.spec
    assert ms.model.n_x == problem.aircraft.state_layout.size and spec.asymmetric
    n_states = ms.n_w - ms.n_coefficients
    slices = ms.controls.slices
    for name in ("rudder",) + PER_WING:
        sl = slices[name]
        low, high = ms.lbw[n_states:][sl], ms.ubw[n_states:][sl]
        free = np.flatnonzero(high > low)
        assert free.size >= ms.N, name          # every node but the fixed first one
    for joint in ("sweep", "dihedral", "incidence"):   # left and right on their own coefficients
        left, right = slices[f"{joint}_left"], slices[f"{joint}_right"]
        assert set(range(left.start, left.stop)).isdisjoint(range(right.start, right.stop))


def test_plain_rollout_is_symmetric_and_the_biased_one_turns(problem):
    ms = problem.transcription
    names = problem.aircraft.state_layout.names
    lateral = [names.index(n) for n in LATERAL]
    values = {ch.name: problem.trim_control[target] for ch in ms.channels for target, *_ in (ch.targets,)}
    plain = ms.initial_guess(problem.x0[list(problem.kept_states)], ms.coefficients_from_channels(values))
    assert np.max(np.abs(_states(problem, plain)[:, lateral])) == 0.0       # mirror symmetry, exactly
    biased = _states(problem, problem.initial_guess())
    heading = quantity_function("heading")
    assert float(heading(biased[-1, :13])) > 90.0
    assert np.max(np.abs(biased[:, lateral])) > 1.0


def test_shipped_reversal_breaks_the_symmetry_for_real():
    summary = json.loads(DESIGN.with_name(DESIGN.name + "_summary.json").read_text())
    assert summary["converged"] and summary["design_strips"] == [15, 6, 4]
    for checks in (summary["events"], summary["events_1ms"]):
        by_name = {e["name"]: e for e in checks}
        for name in ("reversed_track", "reversed_heading"):
            assert by_name[name]["met"] and abs(abs(by_name[name]["values"][0]) - 180.0) <= 5.0
        assert by_name["high_alpha"]["met"] and min(by_name["high_alpha"]["values"]) >= 40.0
    with np.load(DESIGN.with_name(DESIGN.name + "_solution.npz")) as data:
        C = data["controls"]
    for joint in ("sweep", "dihedral", "incidence"):
        difference = C[:, CONTROLS.index(f"{joint}_left")] - C[:, CONTROLS.index(f"{joint}_right")]
        assert np.degrees(np.abs(difference).max()) > 10.0, joint


@pytest.mark.slow
def test_reduced_reversal_converges_from_the_shipped_design_and_reverses(problem):
    w, lam_x, lam_g = load_warm_start(DESIGN.with_name(DESIGN.name + "_solution.npz"), problem)
    solution = problem.solve(w, lam_x=lam_x, lam_g=lam_g, warm_start=lam_g is not None, max_iter=300)
    assert solution.status == "Solve_Succeeded" and solution.max_defect <= 1e-8
    spec = problem.spec
    checks = event_checks(spec, problem.full_states(solution.states), spec.h, problem.event_steps, spec.h)
    for event in checks:
        assert event["met"], event
    heading = {e["name"]: e["values"][0] for e in checks}["reversed_heading"]
    assert abs(abs(heading) - 180.0) <= 5.0
