"""Session-wide fixtures: aircraft of the default case file, each built once per session.

Building an aircraft (symbolic step, Newton rootfinder) takes about a second and many tests
fly the same one, so they share it: ``default_aircraft(aero, h, gravity)`` builds
``build_aircraft(DEFAULT_AIRCRAFT, aero=aero, h=h, gravity=gravity)`` on first use and returns the same object
afterwards; ``level_flight(aero, h)`` adds ``gkflight.ocp.trim.level_flight_start(aircraft, 15 m/s)``.
An ``Aircraft`` is a frozen dataclass of CasADi Functions, so sharing it is safe; a test that
needs a modified case file, other Newton options or a fresh object builds its own.
"""
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.ocp.trim import level_flight_start

LEVEL_FLIGHT_SPEED = 15.0


@pytest.fixture(scope="session")
def default_aircraft():
    """Factory (aero="gk", h=1e-3, gravity=None) -> the default aircraft, built once per arguments."""
    built = {}

    def get(aero="gk", h=1e-3, gravity=None):
        key = (aero, float(h), None if gravity is None else float(gravity))
        if key not in built:
            built[key] = build_aircraft(DEFAULT_AIRCRAFT, aero=aero, h=h, gravity=gravity)
        return built[key]

    return get


@pytest.fixture(scope="session")
def level_flight(default_aircraft):
    """Factory (aero, h) -> (aircraft, x0, trim control) of steady level flight at 15 m/s."""
    solved = {}

    def get(aero="gk", h=1e-3):
        key = (aero, float(h))
        if key not in solved:
            aircraft = default_aircraft(aero, h)
            solved[key] = (aircraft, *level_flight_start(aircraft, LEVEL_FLIGHT_SPEED))
        return solved[key]

    return get
