"""The design's reserve for the feedback (CobraSpec.wing_angle_reserve_deg): the wing angles of a
design stay that far inside the case file's joint limits, so that a tracker has authority left
(docs/tracking.md, "A reserve for the feedback").

CI size: the reduced quasistatic cobra with the trimmed finish (12 strips, h = 10 ms,
N = 35 x M = 10), whose sweep rides its forward limit without the reserve.
"""
import math

import numpy as np
import pytest

from gkflight.dynamics.aircraft import CONTROLS
from gkflight.dynamics.layouts import JOINT_NAMES
from gkflight.ocp.cobra import LIMIT_MARGIN, CobraSpec, build_cobra, symmetric_channels
from tests.helpers.cobra import reduced_quasistatic_aircraft

BAND = (13.0, 17.0)
RESERVE_DEG = 5.0
SPEC = CobraSpec(h=0.01, steps_per_interval=10, terminal="trim", trim_speed_band_m_s=BAND)
RESERVED = CobraSpec(h=0.01, steps_per_interval=10, terminal="trim", trim_speed_band_m_s=BAND,
                     wing_angle_reserve_deg=RESERVE_DEG)


@pytest.fixture(scope="module")
def aircraft():
    return reduced_quasistatic_aircraft(SPEC.h)


def _angle_room_deg(aircraft, controls) -> dict:
    """Smallest distance (deg) of each joint's angle, both wings, to its case-file limits."""
    limits = aircraft.config.wing.limits
    room = {}
    for joint in JOINT_NAMES:
        low, high = limits.angle_limits_deg(joint)
        values = np.degrees(controls[:, [CONTROLS.index(f"{joint}_{side}") for side in ("left", "right")]])
        room[joint] = float(min((values - low).min(), (high - values).min()))
    return room


def test_reserve_shrinks_only_the_wing_angle_bounds(aircraft):
    plain = {c.name: c for c in symmetric_channels(aircraft)}
    reserved = {c.name: c for c in symmetric_channels(aircraft, math.radians(RESERVE_DEG))}
    limits = aircraft.config.wing.limits
    for joint in JOINT_NAMES:
        low, high = (math.radians(a) for a in limits.angle_limits_deg(joint))
        assert reserved[joint].lower == pytest.approx(low + LIMIT_MARGIN + math.radians(RESERVE_DEG), abs=1e-15)
        assert reserved[joint].upper == pytest.approx(high - LIMIT_MARGIN - math.radians(RESERVE_DEG), abs=1e-15)
        assert (reserved[joint].rate_lower, reserved[joint].rate_upper) == (plain[joint].rate_lower,
                                                                            plain[joint].rate_upper)
    for name in ("throttle", "elevator"):
        assert reserved[name] == plain[name]


def test_spec_records_and_checks_the_reserve():
    assert "wing_angle_reserve_deg" not in SPEC.as_dict()          # summaries as before the option
    assert RESERVED.as_dict()["wing_angle_reserve_deg"] == RESERVE_DEG
    for bad in (-1.0, 10.0, math.nan):
        with pytest.raises(ValueError, match="wing_angle_reserve_deg"):
            CobraSpec(wing_angle_reserve_deg=bad)


def test_reserved_design_keeps_its_wing_angles_inside_the_reserve_which_binds(aircraft):
    """Solved with the reserve, every node's wing angle is >= RESERVE_DEG inside the limits, and
    the reserve is active (some angle sits on it): without the reserve the same problem's sweep
    uses the band the reserve takes away."""
    plain = build_cobra(aircraft, SPEC, compile_kernels=True).solve(max_iter=1000)
    assert plain.success, plain.status
    assert min(_angle_room_deg(aircraft, plain.controls).values()) < RESERVE_DEG - 0.5
    solution = build_cobra(aircraft, RESERVED, compile_kernels=True).solve(max_iter=1000)
    assert solution.success, solution.status
    room = _angle_room_deg(aircraft, solution.controls)
    assert min(room.values()) >= RESERVE_DEG - 1e-6
    assert min(room.values()) <= RESERVE_DEG + 1e-4
    assert solution.max_defect < 1e-9
