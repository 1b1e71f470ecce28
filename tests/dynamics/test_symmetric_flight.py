"""The aircraft's Functions for symmetric flight (``Aircraft.symmetric``: the mirror images' strip
flows reflected, not computed; docs/ocp.md, "Symmetric flight"): on a mirror-symmetric state and
controls they equal the full Functions to round-off, for strip theory, the lifting line and the
unsteady lifting line, quasistatic and GK; off symmetry they differ; the images are the right ones."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aero_model import AeroModel
from gkflight.dynamics.strip import mirror_images
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.layouts import JOINT_NAMES
from gkflight.ocp.state_reduction import carried_states, embed_states

BASE = load_aircraft(DEFAULT_AIRCRAFT)
STRIPS = (3, 3, 2)  # an odd tail: its middle strip is its own image


def symmetric_controls(rng) -> np.ndarray:
    """Mirror-symmetric controls: throttle, elevator, rudder 0, each joint angle and rate the same
    on both wings (the mirror maps joint_left to joint_right with sign +1)."""
    c = np.zeros(CONTROLS.size)
    c[CONTROLS.surface_index("throttle")] = 0.3
    c[CONTROLS.surface_index("elevator")] = np.radians(-4.0)
    joints = c[CONTROLS.joints]  # a view
    half = len(JOINT_NAMES)
    angles = rng.uniform(-0.2, 0.2, half)
    rates = rng.uniform(-1.0, 1.0, half)
    joints[CONTROLS.joint_angles] = np.concatenate([angles, angles])
    joints[CONTROLS.joint_rates] = np.concatenate([rates, rates])
    return c


def symmetric_state(aircraft, rng, speed=14.0, pitch=0.35) -> np.ndarray:
    """Level flight pitched up with a pitch rate and a sink, every aerodynamic state symmetric."""
    layout = aircraft.state_layout
    x = aircraft.level_flight_state(speed, pitch)
    x[layout.index("v_down")] = 1.5
    x[layout.index("omega_y")] = 0.8
    kept = carried_states(layout, lateral=False, mirror=True)
    carried = x[list(kept)]
    for j, i in enumerate(kept):
        name = layout.names[i]
        if name.startswith("p:"):
            carried[j] = rng.uniform(0.2, 0.95)
        elif name.startswith("gamma:"):
            carried[j] = rng.uniform(0.1, 0.6)
    return embed_states(layout, kept, carried)[0]


@pytest.fixture(scope="module")
def aircraft():
    cache = {}

    def get(aero, induced):
        if (aero, induced) not in cache:
            cache[aero, induced] = build_aircraft(BASE.with_strips(*STRIPS).replace(induced=induced), aero=aero, h=5e-3)
        return cache[aero, induced]

    return get


def test_images_are_the_right_wing_and_the_tails_second_half():
    strips = build_aircraft(BASE.with_strips(*STRIPS), aero="none").strips
    assert mirror_images(strips) == {3: 0, 4: 1, 5: 2, 8: 6}  # left 0-2, right 3-5, tail 6-8, fin 9-10


def test_reflected_flows_are_the_computed_ones_in_symmetric_flight(aircraft):
    """Every field of every strip's interval flow, images reflected against all computed."""
    plane = aircraft("gk", "none")
    rng = np.random.default_rng(3)
    x, c_a, c_b = symmetric_state(plane, rng), symmetric_controls(rng), symmetric_controls(rng)
    layout = plane.state_layout
    q = x[layout.q]
    args = (ca.DM(q), ca.DM(q), ca.DM(x[layout.v]), ca.DM(x[layout.omega]), ca.DM(c_a[CONTROLS.joints]),
            ca.DM(c_b[CONTROLS.joints]))
    full = AeroModel(plane.config, plane.strips, "gk", plane.h).flow(*args)
    imaged = AeroModel(plane.config, plane.strips, "gk", plane.h, mirrored=True).flow(*args)
    for name in ("alpha", "airspeed", "v_t", "v_n", "air_velocity", "point", "point_velocity", "chord_axis",
                 "normal_axis", "rotation_rate"):
        for k, (a, b) in enumerate(zip(getattr(full, name), getattr(imaged, name))):
            np.testing.assert_allclose(np.array(ca.evalf(b), float), np.array(ca.evalf(a), float), rtol=0,
                                       atol=1e-13, err_msg=f"{name}[{k}]")


@pytest.mark.parametrize("aero, induced", [("quasistatic", "none"), ("gk", "none"), ("gk", "lifting-line"),
                                           ("gk", "unsteady-lifting-line"), ("quasistatic", "unsteady-lifting-line")])
def test_symmetric_step_and_defect_equal_the_full_ones_on_a_symmetric_state(aircraft, aero, induced):
    plane = aircraft(aero, induced)
    rng = np.random.default_rng(7)
    x = symmetric_state(plane, rng)
    cs = [symmetric_controls(rng) for _ in range(3)]
    x_next, health = plane.step(x, *cs)
    mirrored_next, mirrored_health = plane.symmetric.step(x, *cs)
    health, mirrored_health = np.array(health, float).ravel(), np.array(mirrored_health, float).ravel()
    assert health[0] < 1e-9 and mirrored_health[0] < 1e-9  # both Newton solves converged
    assert mirrored_health[1] == pytest.approx(health[1], rel=1e-9, abs=1e-15)
    scale = np.maximum(1.0, np.abs(np.array(x_next, float).ravel()))
    np.testing.assert_allclose(np.array(mirrored_next, float).ravel() / scale, np.array(x_next, float).ravel() / scale,
                               rtol=0, atol=1e-11)
    other = symmetric_state(plane, rng, speed=13.0, pitch=0.4)  # any symmetric x_next: a non-zero defect
    full = np.array(plane.defect(x, other, *cs), float).ravel()
    mirrored = np.array(plane.symmetric.defect(x, other, *cs), float).ravel()
    assert np.max(np.abs(full)) > 1e-3
    np.testing.assert_allclose(mirrored, full, rtol=0, atol=1e-11 * np.max(np.abs(full)))


def test_off_symmetry_the_symmetric_defect_is_not_the_aircrafts(aircraft):
    """A roll rate breaks the mirror: the reflected flows are then wrong, as documented."""
    plane = aircraft("gk", "none")
    rng = np.random.default_rng(11)
    x = symmetric_state(plane, rng)
    x[plane.state_layout.index("omega_x")] = 0.5
    cs = [symmetric_controls(rng) for _ in range(3)]
    other = symmetric_state(plane, rng, speed=13.0)
    full = np.array(plane.defect(x, other, *cs), float).ravel()
    mirrored = np.array(plane.symmetric.defect(x, other, *cs), float).ravel()
    assert np.max(np.abs(mirrored - full)) > 1e-3


def test_symmetric_parametric_defect_equals_the_parametric_one(aircraft):
    plane = aircraft("gk", "none")
    rng = np.random.default_rng(5)
    x, other = symmetric_state(plane, rng), symmetric_state(plane, rng, speed=13.0)
    cs = [symmetric_controls(rng) for _ in range(3)]
    parameters, calm = plane.parameters(), np.zeros(3)
    full = np.array(plane.parametric.defect(x, other, *cs, parameters, calm, calm), float).ravel()
    mirrored = np.array(plane.symmetric_parametric.defect(x, other, *cs, parameters, calm, calm), float).ravel()
    np.testing.assert_allclose(mirrored, full, rtol=0, atol=1e-11 * np.max(np.abs(full)))


def test_the_symmetric_lifting_line_leaves_out_the_images_rows(aircraft):
    """The influence of symmetric flight has the rows of the strips that are not images (and the
    carry-through's); the preconditioner, which needs every row, is the full one."""
    plane = aircraft("gk", "unsteady-lifting-line")
    joints = ca.DM(symmetric_controls(np.random.default_rng(2))[CONTROLS.joints])
    full = AeroModel(plane.config, plane.strips, "gk", plane.h)
    mirrored = AeroModel(plane.config, plane.strips, "gk", plane.h, mirrored=True)
    n = plane.n_strips + 1
    assert full.node_influence(joints).projected[0].shape == (n, n)
    assert mirrored.node_influence(joints).projected[0].shape == (n - 4, n)  # 3 right-wing strips, 1 tail strip
    assert mirrored.node_influence(joints, every_row=True).projected[0].shape == (n, n)
    np.testing.assert_allclose(mirrored.circulation_preconditioner, full.circulation_preconditioner, rtol=0, atol=1e-14)
