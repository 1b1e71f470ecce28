"""The shipped cobras designed with induced flow (``cases/cobra/lifting_line_18/``, quasistatic and
GK: the unsteady lifting line on 18 strips, ``cases/aircraft/lifting_line_18_strips.toml``, the
trimmed finish):
each replays at its h to <= 1e-8, reaches 90 deg pitch at the target node, finishes at the step's
fixed point with the circulations (and the GK p) at rest, and, flown at 1 ms with its last controls held for
3 s, passes 85 deg and stays within 5 deg of level (docs/ocp.md, "The unsteady lifting line")."""
import math

import numpy as np
import pytest

from gkflight.cases.paths import AIRCRAFT_DIR, CASES_DIR
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.cobra import CobraSpec, pitch_of
from tests.helpers.cobra import fly_design_with_hold, replay_and_rest

AIRCRAFT = AIRCRAFT_DIR / "lifting_line_18_strips.toml"
DESIGNS = CASES_DIR / "cobra" / "lifting_line_18"
SHIPPED = ("quasistatic", "gk")
SPEC = CobraSpec(h=0.01, steps_per_interval=10, terminal="trim", trim_speed_band_m_s=(13.0, 17.0))


@pytest.mark.slow
@pytest.mark.parametrize("aero", SHIPPED)
def test_shipped_lifting_line_cobra_replays_and_finishes_at_rest(aero):
    with np.load(DESIGNS / f"{aero}_solution.npz") as data:
        h = float(data["h"])
    aircraft = build_aircraft(load_aircraft(AIRCRAFT), aero=aero, h=h)
    layout = aircraft.state_layout
    assert layout.n_gamma > 0                                           # the circulations are states
    full, replay, rest = replay_and_rest(aircraft, DESIGNS / f"{aero}_solution.npz")
    assert replay <= 1e-8                                               # the simulator's flight at h
    node = int(round(SPEC.pitch_time_s / h))
    q = full[node, layout.q]
    assert math.degrees(float(pitch_of(np.array([q[0], 0.0, q[2], 0.0])))) >= 90.0 - 1e-6
    assert rest <= SPEC.trim_fixed_point_tol                            # Gamma = Gamma* too
    assert 13.0 - 1e-6 <= np.linalg.norm(full[-1, layout.v]) <= 17.0 + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("aero", SHIPPED)
def test_shipped_lifting_line_cobra_holds_level_at_1ms(aero):
    flight, hold = fly_design_with_hold(load_aircraft(AIRCRAFT), DESIGNS / f"{aero}_solution.npz", aero, SPEC)
    assert flight.euler_deg[: int(round(SPEC.horizon_s / 1e-3)), 1].max() >= 85.0     # the cobra at 1 ms
    assert hold["open"]["max_pitch_deviation_deg"] <= 5.0, hold
    assert hold["open"]["max_flight_path_deviation_deg"] <= 5.0, hold
