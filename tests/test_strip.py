"""Strip theory: consistency with the section model and analytic wing kinematics."""
import math

import casadi as ca
import numpy as np
import pytest

from dynamics.aerofoil import coefficients, quasistatic_coefficients
from dynamics.aircraft import CONTROLS, build_aircraft
from dynamics.airframe import load_aircraft
from dynamics.strip import section_coefficients, section_flow, section_loads, wing_strips


@pytest.fixture(scope="module")
def config():
    return load_aircraft()


@pytest.mark.parametrize("alpha_deg", [4.0, 12.0, 35.0, -20.0, 150.0])
def test_strip_lift_sum_equals_section_lift(config, alpha_deg):
    """Straight wing, body at fixed velocity: sum of strip lifts = 1/2 rho U^2 S c_l(alpha)."""
    speed = 13.0
    alpha = math.radians(alpha_deg)
    v_body = ca.DM([speed * math.cos(alpha), 0.0, speed * math.sin(alpha)])  # air from below
    rho = config.environment.air_density_kg_m3
    params = config.wing.aerofoil
    p = 0.7  # any fixed separation state
    total_force = np.zeros(3)
    area = 0.0
    for side in (-1, 1):
        strips = wing_strips(config.wing, side, "w")
        for j in range(strips.count):
            t, n = ca.DM(strips.chord_axis[j]), ca.DM(strips.normal_axis[j])
            air = -v_body
            a, U, vt, vn = section_flow(air, t, n)
            assert float(a) == pytest.approx(alpha, abs=1e-14)
            assert float(U) == pytest.approx(speed, rel=1e-14)
            cl, cd, cm = section_coefficients(a, p, params)
            force, _ = section_loads(vt, vn, U, t, n, strips.chord_m[j], strips.width_m[j], cl, cd, cm, rho)
            total_force += np.array(force).ravel()
        area += strips.area_m2
    lift_direction = np.array([math.sin(alpha), 0.0, -math.cos(alpha)])
    cl_section = float(coefficients(alpha, p, params)[0])
    cd_section = float(coefficients(alpha, p, params)[1])
    expected_lift = 0.5 * rho * speed**2 * area * cl_section
    expected_drag = 0.5 * rho * speed**2 * area * cd_section
    drag_direction = -np.array(v_body).ravel() / speed
    assert total_force @ lift_direction == pytest.approx(expected_lift, rel=1e-10, abs=1e-10)
    assert total_force @ drag_direction == pytest.approx(expected_drag, rel=1e-10, abs=1e-10)
    semispan = config.wing.semispan_m
    assert area == pytest.approx(2 * semispan * 0.5 * (config.wing.root_chord_m + config.wing.tip_chord_m), rel=1e-12)


def test_geometric_alpha_at_every_strip():
    """Aircraft strip kinematics: straight wing and tail at incidence 0 see alpha = atan2(w, u)."""
    aircraft = build_aircraft(aero="quasistatic")
    theta = np.zeros(12)
    for alpha_deg in (5.0, 40.0, -60.0):
        a = math.radians(alpha_deg)
        alpha, U = aircraft.kinematics([10 * math.cos(a), 0.0, 10 * math.sin(a)], [0, 0, 0], theta)
        alpha, U = np.array(alpha).ravel(), np.array(U).ravel()
        lifting = [i for i, n in enumerate(aircraft.strip_names) if not n.startswith("vertical")]
        np.testing.assert_allclose(alpha[lifting], a, atol=1e-14)
        np.testing.assert_allclose(U[lifting], 10.0, rtol=1e-14)
        fin = [i for i, n in enumerate(aircraft.strip_names) if n.startswith("vertical")]
        np.testing.assert_allclose(alpha[fin], 0.0, atol=1e-14)


def _flapping(t):
    """Right-wing dihedral (constant rate) and incidence (sinusoid) with rates."""
    dihedral, dihedral_rate = 0.1 + 2.0 * t, 2.0
    incidence = 0.2 + 0.3 * math.sin(10 * t)
    incidence_rate = 3.0 * math.cos(10 * t)
    return dihedral, dihedral_rate, incidence, incidence_rate


def _control(t, sweep=0.0):
    dih, dih_rate, inc, inc_rate = _flapping(t)
    angles = [0.0, 0.0, 0.0, sweep, dih, inc]
    rates = [0.0, 0.0, 0.0, 0.0, dih_rate, inc_rate]
    return CONTROLS.pack(angles=angles, rates=rates)


def test_rotating_wing_kinematics_in_still_air():
    """Body fixed, still air, right wing flapping (dihedral rate) while pitching (incidence):
    strip on the hinge axis at distance rho from the hinge moves at rho * dihedral_rate normal
    to the span, so U = rho |Gamma_dot| and alpha = incidence - pi/2 (air from above)."""
    aircraft = build_aircraft(aero="gk")
    right = [i for i, n in enumerate(aircraft.strip_names) if n.startswith("right_wing")]
    strips = aircraft.strips[1]
    rho_i = np.abs(strips.quarter_chord_m[:, 1])
    for t in (0.0, 0.13, 0.4):
        c = _control(t)
        alpha, U = aircraft.kinematics([0, 0, 0], [0, 0, 0], c[CONTROLS.theta])
        alpha, U = np.array(alpha).ravel()[right], np.array(U).ravel()[right]
        dih, dih_rate, inc, _ = _flapping(t)
        np.testing.assert_allclose(U, rho_i * abs(dih_rate), rtol=1e-12)
        np.testing.assert_allclose(alpha, inc - math.pi / 2, atol=1e-12)
    # alpha-dot from the half-step difference (the quantity fed to the GK lag)
    errors = []
    for h in (2e-3, 1e-3):
        stepped = build_aircraft(aero="gk", h=h)
        new_interval = stepped._extras["new_interval"]
        t_k = 0.13
        nodes = [_control(t_k + j * h) for j in (-1, 0, 1)]
        x = np.zeros(aircraft.state_layout.size)
        x[3] = 1.0
        x_next = x[:13].copy()
        alpha_prev = np.array(stepped.interval(x, nodes[0], nodes[1])[0]).ravel()
        _, alpha_new, _, rate = new_interval(x, x_next, nodes[1], nodes[2], alpha_prev)
        rate = np.array(rate).ravel()[right]
        _, _, _, inc_rate = _flapping(t_k)
        errors.append(np.abs(rate - inc_rate).max())
    assert errors[1] < 1e-4
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)  # second order in h
