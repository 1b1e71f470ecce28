"""The lagged-angle drive in the aircraft's step: a wing section with ``gk_drive = "pade"``.

* The state gains one lagged angle per wing strip (``StateLayout.lag``, names ``lag:<strip>``),
  the tail's Taylor-drive strips none.
* Along a flown elevator doublet the step's p and lagged angles are exactly the section model's
  (``angle_lag.lag_drive_step``) rolled along the step's own strip alpha and U (1e-12).
* The defect vanishes on the step, lag rows included.
* Trim at 15 m/s is the step's fixed point with every lagged angle at its strip's alpha.
"""
import dataclasses

import numpy as np
import pytest

from gkflight.cases.paths import AEROFOIL_DIR, DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.angle_lag import lag_drive_step
from gkflight.dynamics.aerofoil import AerofoilParameters
from gkflight.dynamics.layouts import CONTROLS
from gkflight.dynamics.simulate import rollout_aircraft
from gkflight.ocp.trim import trim

SECTION = AEROFOIL_DIR / "naca0012_cfd_delays_pade_added_mass.json"


@pytest.fixture(scope="module")
def lagged_aircraft():
    config = load_aircraft(DEFAULT_AIRCRAFT)
    wing = dataclasses.replace(config.wing, aerofoil=AerofoilParameters.load_json(SECTION))
    return build_aircraft(config.replace(wing=wing))


def test_the_state_carries_a_lagged_angle_per_wing_strip(lagged_aircraft):
    layout = lagged_aircraft.state_layout
    wing_strips = [n for n in layout.strip_names if "wing" in n]
    assert layout.lagged == tuple(wing_strips) and layout.n_lag == len(wing_strips) == 30
    assert layout.size == 13 + layout.n_p + layout.n_lag and layout.gk == slice(13, layout.size)
    assert layout.names[layout.lag] == tuple(f"lag:{n}" for n in wing_strips)


def _doublet_flight(aircraft, steps=60):
    x0 = aircraft.level_flight_state(15.0, pitch=0.06)
    controls = np.tile(CONTROLS.symmetric(throttle=0.11, elevator=-0.074), (steps + 3, 1))
    controls[10:30, CONTROLS.elevator] -= 0.15
    controls[30:50, CONTROLS.elevator] += 0.15
    return x0, controls, rollout_aircraft(aircraft, x0, controls, steps, kernel="reference")


def test_the_steps_gk_states_are_the_section_models_along_the_flight(lagged_aircraft):
    aircraft = lagged_aircraft
    layout = aircraft.state_layout
    x0, controls, flight = _doublet_flight(aircraft)
    before = aircraft.interval(x=x0, c_prev=controls[0], c=controls[0])
    alpha = np.vstack([np.array(before["alpha"]).ravel(), flight.alpha])
    speed = np.vstack([np.array(before["U"]).ravel(), flight.U])
    assert np.ptp(np.degrees(alpha[:, 0])) > 0.5  # the doublet moves the wing's angle
    semichords = aircraft.semichords()
    states = flight.states
    for j, name in enumerate(layout.lagged):
        i = layout.strip_names.index(name)
        params = aircraft.strip_aerofoils[i]
        p, x = states[0, layout.p][i], states[0, layout.lag][j]
        for k in range(len(flight.alpha)):
            p, x = (float(v) for v in lag_drive_step(p, x, alpha[k, i], alpha[k + 1, i], speed[k, i], speed[k + 1, i],
                                                      semichords[i], aircraft.h, params))
            assert states[k + 1, layout.lag][j] == pytest.approx(x, abs=1e-12)
            assert states[k + 1, layout.p][i] == pytest.approx(p, abs=1e-12)


def test_the_defect_vanishes_on_the_step_lag_rows_included(lagged_aircraft):
    aircraft = lagged_aircraft
    layout = aircraft.state_layout
    _, controls, flight = _doublet_flight(aircraft, steps=20)
    k = 12
    defect = np.array(aircraft.defect(x=flight.states[k], x_next=flight.states[k + 1], c_prev=controls[k - 1],
                                      c=controls[k], c_next=controls[k + 1])["defect"]).ravel()
    assert defect.size == layout.size
    assert np.max(np.abs(defect[layout.lag])) < 1e-14 and np.max(np.abs(defect)) < 1e-9
    moved = flight.states[k + 1].copy()
    moved[layout.lag] += 1e-3
    bad = np.array(aircraft.defect(x=flight.states[k], x_next=moved, c_prev=controls[k - 1], c=controls[k],
                                   c_next=controls[k + 1])["defect"]).ravel()
    np.testing.assert_allclose(bad[layout.lag], 1e-3, rtol=1e-9)


def test_trim_is_the_fixed_point_with_the_lagged_angles_at_alpha(lagged_aircraft):
    aircraft = lagged_aircraft
    layout = aircraft.state_layout
    op = trim(aircraft, 15.0)
    alpha = np.array(aircraft.interval(x=op.state, c_prev=op.control, c=op.control)["alpha"]).ravel()
    lagged = [layout.strip_names.index(n) for n in layout.lagged]
    np.testing.assert_allclose(op.state[layout.lag], alpha[lagged], rtol=0, atol=1e-14)
    x_next = np.array(aircraft.step(x=op.state, c_prev=op.control, c=op.control, c_next=op.control)["x_next"]).ravel()
    assert np.max(np.abs(x_next[layout.gk] - op.state[layout.gk])) < 1e-12


def test_the_designer_refuses_lagged_angles_by_name(lagged_aircraft):
    from gkflight.ocp.cobra import longitudinal_model

    with pytest.raises(ValueError, match=r"the designer does not take lagged-angle drives .*left_wing\[0\]"):
        longitudinal_model(lagged_aircraft)
