"""The seed's comparison closed loop: the shipped quasistatic cobra (40 strips) tracked by the GK
aircraft (ocp.design_reference.quasistatic_design_reference, at the design's h = 10 ms).

Open loop the GK aircraft flies the quasistatic design's controls far off the manoeuvre (on the
default aircraft it pitches through 108 deg: the lag holds the lift on where the design relies on
separation to stop the pitch-up); tracked along the design's quasistatic flight, with the GK
separation at p0 along it, it flies the manoeuvre.
"""
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.ocp import tracking as tk
from gkflight.ocp.cobra import pitch_of
from tests.helpers.closed_loop import QS_DESIGN, fly_closed_loop


@pytest.fixture(scope="module")
def gk():
    return build_aircraft(DEFAULT_AIRCRAFT, aero="gk", h=0.01)


@pytest.fixture(scope="module")
def reference(gk):
    return tk.load_design(gk, QS_DESIGN)


def _pitch_deg(aircraft, states):
    layout = aircraft.state_layout
    return np.degrees(pitch_of(states[:, layout.q]))


def test_reference_is_the_quasistatic_flight_with_separation_at_p0(gk, reference):
    qs = build_aircraft(DEFAULT_AIRCRAFT, aero="quasistatic", h=0.01)
    flight = tk.load_design(qs, QS_DESIGN)
    layout = gk.state_layout
    rigid = [layout.index(name) for name in qs.state_layout.names]
    np.testing.assert_allclose(reference.states[1:, rigid], flight.states[1:], rtol=0, atol=0)
    np.testing.assert_allclose(reference.states[0, rigid], flight.states[0], rtol=0, atol=1e-9)   # GK trim
    np.testing.assert_array_equal(reference.controls, flight.controls)
    p = reference.states[:, layout.p]
    assert np.all((p >= 0) & (p <= 1)) and p.min() < 0.05 and p.max() > 0.95    # separates and reattaches


def test_feedback_flies_the_quasistatic_design_on_the_gk_aircraft(gk, reference):
    """Open loop the GK flight of the design's controls misses its peak pitch by > 15 deg (measured
    17.9).  Closed loop (the design's 10 ms step) the pitch peaks within 2 deg of the quasistatic
    flight's (0.5), follows it within 7 deg through the pull-up to 1.5 s (5.7), and the 3 s hold
    stays within 5 deg of the final trim's pitch (2.8) and ends within 0.5 deg of it (0.12)."""
    gains = tk.tracking_gains(gk, reference)
    n, hold_periods = reference.steps, int(round(3.0 / gk.h))
    closed, _ = fly_closed_loop(gk, gains, reference.states[0], n + hold_periods)
    open_loop = tk.load_design(gk, QS_DESIGN, check=False).states      # its controls flown by the GK aircraft
    wanted = _pitch_deg(gk, reference.states)
    flown, unfed = _pitch_deg(gk, closed[:n + 1]), _pitch_deg(gk, open_loop)
    assert abs(unfed.max() - wanted.max()) > 15.0
    assert abs(flown.max() - wanted.max()) <= 2.0
    pull_up = int(round(1.5 / gk.h)) + 1
    assert np.abs(flown[:pull_up] - wanted[:pull_up]).max() <= 7.0
    trim_pitch = float(np.degrees(pitch_of(gains.hold_state[gk.state_layout.q])))
    hold = _pitch_deg(gk, closed[n:])
    assert np.abs(hold - trim_pitch).max() <= 5.0
    assert abs(hold[-1] - trim_pitch) <= 0.5
