"""A design tracked along its own states (design_reference.resampled_design, ocp.design_tracking)
and the hold turned to the design's final track (design_reference.turned, final_trim).

The resampled reference is the linear interpolation of the design's states, the staggered ones
(v, omega, p over [t_{k-1}, t_k]) between their midpoints: checked exactly at a half step.
Tracked along it at 5 ms, the 12-strip GK cobra (designed at 10 ms) stays nearer its design
than its own 5 ms flight does.  A turned trim is the same fixed point of the step, flying along
the turned track; the hold after a reversal faces the reversed track.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from gkflight.cases.paths import CASES_DIR, DEFAULT_AIRCRAFT
from gkflight.cases.studies.tracking_plots import pitch_deg, wrapped_deg
from gkflight.dynamics import quaternion as quat
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp import design_reference as dr
from gkflight.ocp import tracking as tk
from gkflight.ocp.design_tracking import fly_tracked
from gkflight.ocp.manoeuvre import ManoeuvreSpec
from gkflight.ocp.riccati import TrackingWeights
from gkflight.ocp.spec_file import SpecError
from gkflight.ocp.trim import trim
from tests.helpers.closed_loop import fly_closed_loop, reduced_quasistatic_aircraft

GK_DESIGN = CASES_DIR / "cobra" / "gk_solution.npz"        # 4 + 2 + 2 strips, h = 10 ms


@pytest.fixture(scope="module")
def half_step():
    """The 12-strip GK cobra's aircraft at 5 ms, the design's file and states."""
    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=0.005)
    design = tk.load_design(build_aircraft(aircraft.config, aero="gk", h=0.01), GK_DESIGN, kind="design")
    return aircraft, design


def test_resampled_design_interpolates_the_staggered_states_between_midpoints(half_step):
    aircraft, design = half_step
    layout = aircraft.state_layout
    reference = tk.load_design(aircraft, GK_DESIGN, kind="design")
    X, Y = design.states, reference.states
    assert reference.steps == 2 * design.steps and reference.design_h == 0.01
    # r and q at the design's nodes t_k = k h: its own values (q was unit already)
    for part in (layout.r, layout.q):
        np.testing.assert_allclose(Y[2:-1:2, part], X[1:-1, part], rtol=0, atol=1e-13)
    # v, omega, p over [t_{j-1}, t_j] at the half step: t_j - h/4 lies between the midpoints
    # t_k - h/2 and t_k + h/2 of the design's rows k and k + 1, a quarter of the way
    staggered = np.r_[np.arange(layout.size)[layout.v], np.arange(layout.size)[layout.omega],
                      np.arange(layout.size)[layout.p]]
    expected = 0.75 * X[1:-1, staggered] + 0.25 * X[2:, staggered]
    np.testing.assert_allclose(Y[2:-1:2][:, staggered], expected, rtol=0, atol=1e-12)
    # the first state is the 5 ms aircraft's own trim, the controls the designed schedule at 5 ms
    np.testing.assert_allclose(Y[0], tk.load_design(aircraft, GK_DESIGN).states[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(reference.controls[1::2], design.controls[1:-1], rtol=0, atol=1e-12)


def test_tracking_the_design_keeps_the_finer_flight_nearer_the_design(half_step):
    """Pitch against the design at its nodes: the 5 ms flight of the controls drifts by the
    step's difference; the tracker along the design's states corrects it."""
    aircraft, design = half_step
    q = aircraft.state_layout.q
    flight = tk.load_design(aircraft, GK_DESIGN)
    reference = tk.load_design(aircraft, GK_DESIGN, kind="design")
    gains = tk.tracking_gains(aircraft, reference, period_s=0.01)
    states, _ = fly_closed_loop(aircraft, gains, reference.states[0], design.steps)

    def drift(Z):
        return np.abs(wrapped_deg(pitch_deg(Z[::2, q]) - pitch_deg(design.states[:, q]))).max()

    open_loop, closed_loop = drift(flight.states), drift(states)
    assert open_loop > 0.5                       # the 10 ms design is not the 5 ms flight
    assert closed_loop < 0.2 * open_loop, (closed_loop, open_loop)


def test_reference_kind_is_checked():
    aircraft = reduced_quasistatic_aircraft()
    with pytest.raises(ValueError, match=r"reference kind must be one of 'flight', 'design', got 'states'"):
        tk.load_design(aircraft, GK_DESIGN, kind="states")
    with pytest.raises(ValueError, match=r"gk_solution.npz: a reference of the design's own states needs its checks"):
        tk.load_design(aircraft, GK_DESIGN, check=False, kind="design")
    coarse = build_aircraft(aircraft.config, aero="quasistatic", h=0.03)
    with pytest.raises(dr.DesignError, match=r"design's step h = 0.01 s is not a whole multiple of the aircraft's 0.03 s"):
        dr.resampled_design(coarse, np.zeros((11, coarse.state_layout.size)), np.zeros((13, 15)), 0.01, 5, "x")


@pytest.mark.parametrize("yaw", [0.7, math.pi, -2.2])
def test_a_turned_trim_is_the_same_fixed_point_along_the_turned_track(yaw):
    aircraft = reduced_quasistatic_aircraft()
    layout = aircraft.state_layout
    point = trim(aircraft, 14.0)
    turned = dr.turned(aircraft, point, yaw)
    x, c = turned.state, turned.control
    x_next = x.copy()
    x_next[layout.r] += aircraft.h * x[layout.v]
    residual = np.abs(np.array(aircraft.defect(x, x_next, c, c, c)).ravel()).max()
    assert residual <= 1e-12
    v = x[layout.v]
    assert wrapped_deg(math.degrees(math.atan2(v[1], v[0]) - yaw)) == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(v) == pytest.approx(14.0, rel=1e-14)
    _, pitch, roll = quat.to_euler(x[layout.q])
    _, pitch0, roll0 = quat.to_euler(point.state[layout.q])
    assert (float(pitch), float(roll)) == pytest.approx((float(pitch0), float(roll0)), abs=1e-14)
    assert pitch_deg(x[layout.q], yaw)[0] == pytest.approx(math.degrees(float(pitch0)), abs=1e-12)


def test_the_hold_after_a_reversal_faces_the_reversed_track():
    """final_trim of a reference that ends flying south: the hold flies south (a north-facing
    hold would be a 180 deg attitude error to the tracker)."""
    aircraft = reduced_quasistatic_aircraft()
    layout = aircraft.state_layout
    south = dr.turned(aircraft, trim(aircraft, 14.0), math.pi)
    controls = np.tile(south.control, (3, 1))
    hold = dr.final_trim(aircraft, dr.Reference(np.vstack([south.state, south.state]), controls, aircraft.h))
    v = hold.state[layout.v]
    assert v[0] == pytest.approx(-14.0, rel=1e-9) and abs(v[1]) <= 1e-9
    np.testing.assert_allclose(hold.state[layout.q], south.state[layout.q], rtol=0, atol=1e-9)


def test_the_tracker_of_a_spec_is_read_and_checked():
    spec = ManoeuvreSpec.load(CASES_DIR / "manoeuvres" / "heading_reversal.toml")
    assert spec.tracker.reference == "design"
    assert spec.tracker.tracking_weights() == TrackingWeights(rate_fraction=0.5)
    table = spec.as_table()
    assert ManoeuvreSpec.from_table(table, spec.source) == spec
    for bad, message in [({"reference": "open"}, r"tracker.reference: unknown reference 'open'"),
                         ({"weights": {"rate_frac": 1.0}}, r"tracker.weights.rate_frac: unknown weight"),
                         ({"weights": {"rate_fraction": -1.0}}, r"tracker.weights.rate_fraction: must be a positive"),
                         ({"weights": {"headroom": 1}}, r"tracker.weights.headroom: expected a boolean"),
                         ({"period": 1}, r"tracker.period: unknown key")]:
        with pytest.raises(SpecError, match=message):
            ManoeuvreSpec.from_table(table | {"tracker": bad}, "x.toml")


def test_fly_tracked_holds_the_turned_trim():
    """A reference that is the south-facing trim held: the closed loop from it stays there (the
    hold's gains and its trim agree), to round-off of the step."""
    aircraft = reduced_quasistatic_aircraft()
    south = dr.turned(aircraft, trim(aircraft, 14.0), math.pi)
    K = 20
    states = np.tile(south.state, (K + 1, 1))
    states[:, aircraft.state_layout.index("r_north")] -= 14.0 * aircraft.h * np.arange(K + 1)
    reference = dr.Reference(states, np.tile(south.control, (K + 3, 1)), aircraft.h, aircraft.h)
    flight = fly_tracked(aircraft, reference, 0.5, TrackingWeights(), aircraft.h, compile=False)
    assert flight.failure is None
    moved = np.abs(flight.trajectory.states[:, aircraft.state_layout.q] - south.state[aircraft.state_layout.q]).max()
    assert moved <= 1e-6


def test_tracking_numbers_of_a_flight_south_are_those_of_the_flight_north():
    """tracking_metrics of a flight that is its reference, flying the turned trim south: no pitch
    error (not 360 deg of wrap-around) and the hold's pitch the trim's (not 180 deg minus it)."""
    from gkflight.cases.studies.tracking_plots import tracking_metrics
    aircraft = reduced_quasistatic_aircraft()
    layout, K = aircraft.state_layout, 10
    numbers = []
    for yaw in (0.0, math.pi):
        point = dr.turned(aircraft, trim(aircraft, 14.0), yaw)
        states = np.tile(point.state, (K + 1, 1))
        controls = np.tile(point.control, (K + 2, 1))
        controller = SimpleNamespace(period_steps=1, state_names=layout.names, rows=states, h=aircraft.h,
                                     limits=(np.full(15, -np.inf), np.full(15, np.inf)))
        flight = SimpleNamespace(states=states, q=states[:, layout.q], t=aircraft.h * np.arange(K + 1),
                                 controls=controls, steps=K, h=aircraft.h)
        numbers.append(tracking_metrics(flight, controller, hold_start_s=5 * aircraft.h))
    north, south = numbers
    assert south["max_pitch_error_deg"] == pytest.approx(0.0, abs=1e-9)
    assert south["hold_pitch_deg"] == pytest.approx(north["hold_pitch_deg"], abs=1e-9)
    assert south["hold_max_pitch_deviation_deg"] == pytest.approx(0.0, abs=1e-9)
