"""The lifting line and added mass inside the aircraft's step (dynamics/induced.py): options off
leave the step as it was, symmetric flight stays exactly symmetric, trim and linearisation work,
the step's derivatives are exact, added mass has Theodorsen's plunge load, bad input is named."""
from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import induced
from gkflight.dynamics.aero_model import interval_flow
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft, build_strips
from gkflight.dynamics.airframe import load_aircraft

BASE = load_aircraft(DEFAULT_AIRCRAFT)
LIFTING_LINE = BASE.replace(induced="lifting-line")


def case_file(tmp_path, top="", wing="", tail=""):
    """The default case file with extra lines at the top level, in [wing] and in [horizontal_tail]
    (aerofoil paths made absolute, so the copy can live anywhere)."""
    text = Path(DEFAULT_AIRCRAFT).read_text()
    folder = Path(DEFAULT_AIRCRAFT).resolve().parent.parent / "aerofoils"
    text = text.replace('"../aerofoils/', f'"{folder}/')
    for table, line in (("wing", wing), ("horizontal_tail", tail)):
        text = re.sub(rf"^(\[{table}\][^\n]*\n)", lambda m: m.group(1) + line + "\n", text, count=1, flags=re.M)
    path = tmp_path / "aircraft.toml"
    path.write_text(top + "\n" + text)
    return path


def moving_state(aircraft):
    """A state away from trim (pitching and rolling), so that every load term is exercised."""
    x = aircraft.initial_state(position=(0.0, 0.0, -100.0), attitude=(math.cos(0.05), 0.0, math.sin(0.05), 0.0),
                               velocity=(14.0, 0.5, 1.0), angular_velocity=(0.3, 0.8, -0.2))
    return x


def test_options_off_leave_the_step_unchanged(tmp_path):
    """Explicit ``induced = "none"`` and ``added_mass = false`` are the case file without them: no
    extra Newton unknowns, no node load, the same step to the last bit; the lifting line changes it."""
    path = case_file(tmp_path, top='induced = "none"', wing="added_mass = false", tail="added_mass = false")
    explicit = load_aircraft(path)
    assert explicit.induced == "none" and not explicit.wing.added_mass and not explicit.horizontal_tail.added_mass
    a, b = build_aircraft(BASE, aero="quasistatic"), build_aircraft(explicit, aero="quasistatic")
    assert a.step_residual.n_extra == b.step_residual.n_extra == 0
    assert a.integrator_step.function.serialize() == b.integrator_step.function.serialize()
    x = moving_state(a)
    c = CONTROLS.symmetric(throttle=0.3, elevator=-0.05)
    assert np.array_equal(np.array(a.step(x, c, c, c)[0]), np.array(b.step(x, c, c, c)[0]))
    changed = build_aircraft(BASE.with_strips(4, 2, 2).replace(induced="lifting-line"), aero="quasistatic")
    plain = build_aircraft(BASE.with_strips(4, 2, 2), aero="quasistatic")
    assert changed.step_residual.n_extra == 2 * (2 * 4 + 2 + 2 + 1)
    difference = np.array(changed.step(x, c, c, c)[0]) - np.array(plain.step(x, c, c, c)[0])
    assert np.max(np.abs(difference)) > 1e-6


def test_symmetric_flight_gives_exactly_symmetric_lift_and_no_rolling_moment():
    """Default aircraft, GK, wings at sweep 20, dihedral 10, incidence 5 deg, alpha 6 deg: with the
    lifting line the interval has no side force, rolling or yawing moment beyond round-off, and the
    step keeps the lateral velocity and rates at zero."""
    aircraft = build_aircraft(LIFTING_LINE, aero="gk")
    c = CONTROLS.symmetric(throttle=0.2, elevator=-0.05, sweep=math.radians(20), dihedral=math.radians(10),
                           incidence=math.radians(5))
    pitch = math.radians(6.0)
    x = aircraft.initial_state(position=(0.0, 0.0, -100.0), attitude=(math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0),
                               velocity=(15.0, 0.0, 0.0), control=c)
    out = aircraft.interval(x, c, c)
    force, torque = np.array(out[2]).ravel(), np.array(out[3]).ravel()
    assert abs(force[2]) > 10.0
    assert abs(force[1]) <= 1e-12 * abs(force[2]), force
    assert abs(torque[0]) <= 1e-12 * abs(force[2]), torque
    assert abs(torque[2]) <= 1e-12 * abs(force[2]), torque
    x_next, health = (np.array(v).ravel() for v in aircraft.step(x, c, c, c))
    layout = aircraft.state_layout
    assert health[0] <= 1e-10
    assert abs(x_next[layout.v][1]) <= 1e-13 and np.all(np.abs(x_next[layout.omega][[0, 2]]) <= 1e-12), x_next


def lift_slope_and_ratio(aircraft):
    """(CL_alpha on the wing area, L/D, short-period root) at the 15 m/s level trim."""
    from gkflight.ocp import stability as st
    from gkflight.ocp.trim import trim

    op = trim(aircraft, 15.0)
    assert op.residual < 1e-9
    der = st.moment_derivatives(aircraft, op)
    wing = aircraft.config.wing
    area = wing.semispan_m * (wing.root_chord_m + wing.tip_chord_m)
    dynamic = 0.5 * aircraft.config.environment.air_density_kg_m3 * 15.0 ** 2
    alpha = op.values["pitch"]  # level flight: alpha = pitch
    slope = (-der["Z_alpha"] * math.cos(alpha) + der["X_alpha"] * math.sin(alpha)) / (dynamic * area)
    out = aircraft.interval(op.state, op.control, op.control)
    f = np.array(out[2]).ravel()
    prop = aircraft.config.propeller
    thrust = op.values["throttle"] * prop.max_thrust_n * (1 - 15.0 / prop.zero_thrust_speed_m_s)
    lift = -f[2] * math.cos(alpha) + f[0] * math.sin(alpha)
    drag = thrust - (f[0] * math.cos(alpha) + f[2] * math.sin(alpha))
    system = st.linearise(aircraft, op)
    short = st.find_mode(st.modes(system), "short period")
    return slope, lift / drag, short, st.static_margin(aircraft, op)


def test_trim_and_linearisation_work_with_the_lifting_line():
    """Quasistatic aircraft with fewer strips: the lifting line trims, linearises and has a stable
    short period; it lowers the lift slope (finite wing) and L/D (induced drag) below strip theory's."""
    config = BASE.with_strips(6, 4, 2)
    slope, ratio, short, margin = lift_slope_and_ratio(build_aircraft(config, aero="quasistatic"))
    slope_ll, ratio_ll, short_ll, margin_ll = lift_slope_and_ratio(
        build_aircraft(config.replace(induced="lifting-line"), aero="quasistatic"))
    assert short.stable and short_ll.stable
    assert 0.55 * slope < slope_ll < 0.85 * slope, (slope, slope_ll)
    assert ratio_ll < 0.8 * ratio, (ratio, ratio_ll)
    assert 0.0 < margin_ll.static_margin < margin.static_margin, (margin, margin_ll)


@pytest.mark.slow
def test_gk_separation_is_driven_by_the_effective_angle():
    """GK with the lifting line, trimmed at 12 m/s: the trim's p (``p0_of_interval``: p0 of the
    effective angle, circulations solved at that p) is a fixed point of the step, and it differs
    from p0 of the geometric angle by the induced angle's share; the geometric GK update
    (``new_interval``) would move p away from it."""
    from gkflight.dynamics.strip import quasistatic_separation
    from gkflight.ocp.trim import trim

    aircraft = build_aircraft(LIFTING_LINE.with_strips(6, 4, 2), aero="gk")
    op = trim(aircraft, 12.0)
    assert op.residual < 1e-9
    x, c = op.state, op.control
    layout = aircraft.state_layout
    x_next = np.array(aircraft.step(x, c, c, c)[0]).ravel()
    np.testing.assert_allclose(x_next[layout.p], x[layout.p], rtol=0, atol=1e-12)
    alpha, airspeed = (np.array(v).ravel() for v in aircraft.interval(x, c, c)[:2])
    aerofoils = [s.aerofoil for s in aircraft.strips for _ in range(s.count)]
    geometric = np.array([float(quasistatic_separation(a, f)) for a, f in zip(alpha, aerofoils)])
    assert np.max(np.abs(x[layout.p] - geometric)) > 5e-3
    strip_theory = aircraft.new_interval(x=x, x_next=x_next[layout.base], c=c, c_next=c, alpha_prev=alpha,
                                         U_prev=airspeed)["p_next"]
    assert np.max(np.abs(np.array(strip_theory).ravel() - x[layout.p])) > 1e-4


@pytest.mark.slow
def test_fast_rollout_with_the_lifting_line_reproduces_the_reference_through_a_wing_ramp():
    """GK with the lifting line (6, 4, 2 strips), the pitch-up from 0.05 s through its wing ramp
    (0.3 s; past the stall, from about 0.37 s, the reference's Newton fails too: several roots):
    the compiled driver (circulations extrapolated from the last steps' solutions, the influence
    coefficients recomputed only on steps whose node joint angles change) gives every state of the
    CasADi rootfinder's rollout to 1e-9, and the same states in chunks of 37 steps."""
    from gkflight.cases.paths import PITCH_UP_SCHEDULE
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.schedule import ControlSchedule, node_controls
    from gkflight.ocp.trim import level_flight_start

    aircraft = build_aircraft(LIFTING_LINE.with_strips(6, 4, 2), aero="gk")
    x0, _ = level_flight_start(aircraft, 15.0)
    spec = json.loads(PITCH_UP_SCHEDULE.read_text())
    columns = {k: v for k, v in spec.items() if k != "description"}
    columns["time_s"] = [0.0] + [t - 0.45 for t in spec["time_s"][1:]]  # the ramps from 0.05 s
    n = 300
    controls = node_controls(ControlSchedule.from_columns(columns, "<early pitch-up>"), n, aircraft.h)
    assert np.ptp(controls[:, CONTROLS.angles]) > 0.3  # the wings move
    reference = sim.rollout_aircraft(aircraft, x0, controls, n, kernel="reference")
    fast = sim.rollout_aircraft(aircraft, x0, controls, n, compile=True, kernel="fast", chunk=n)
    pieces = sim.rollout_aircraft(aircraft, x0, controls, n, compile=True, kernel="fast", chunk=37)
    assert np.abs(fast.states - reference.states).max() < 1e-9
    np.testing.assert_array_equal(fast.states, pieces.states)


def test_step_derivatives_with_the_lifting_line_and_added_mass_match_finite_differences():
    """d x_next / d(x, c_next) of the step with the lifting line and added mass on every surface
    (the Newton unknowns include the circulations; derivatives by the implicit-function theorem)
    against central differences."""
    config = BASE.with_strips(4, 2, 2).replace(induced="lifting-line")
    config = config.replace(wing=dataclasses.replace(config.wing, added_mass=True),
                            horizontal_tail=dataclasses.replace(config.horizontal_tail, added_mass=True),
                            vertical_tail=dataclasses.replace(config.vertical_tail, added_mass=True))
    aircraft = build_aircraft(config, aero="gk")
    x0 = moving_state(aircraft)
    c = CONTROLS.symmetric(throttle=0.3, elevator=-0.05, sweep=0.2, dihedral=0.1, incidence=0.05)
    c_next = c.copy()
    c_next[CONTROLS.index("incidence_right")] += 0.01
    x, cn = ca.MX.sym("x", x0.size), ca.MX.sym("c_next", CONTROLS.size)
    x_next = aircraft.step(x, c, c, cn)[0]
    jac = ca.Function("j", [x, cn], [ca.jacobian(x_next, x), ca.jacobian(x_next, cn)])
    jx, jc = (np.array(m) for m in jac(x0, c_next))

    def step(xv, cv):
        return np.array(aircraft.step(xv, c, c, cv)[0]).ravel()

    layout = aircraft.state_layout
    eps = 1e-6
    for k in (layout.v.start + 2, layout.omega.start + 1, layout.p.start + 3):
        e = np.zeros(x0.size)
        e[k] = eps
        fd = (step(x0 + e, c_next) - step(x0 - e, c_next)) / (2 * eps)
        np.testing.assert_allclose(jx[:, k], fd, rtol=1e-5, atol=1e-7)
    for name in ("incidence_right", "sweep_left_rate"):
        k = CONTROLS.index(name)
        e = np.zeros(CONTROLS.size)
        e[k] = eps
        fd = (step(x0, c_next + e) - step(x0, c_next - e)) / (2 * eps)
        np.testing.assert_allclose(jc[:, k], fd, rtol=1e-5, atol=1e-7)


def test_added_mass_of_a_plunge_acceleration_is_theodorsens():
    """Pure plunge: the body's downward velocity grows by dv over one step (zero rates and joint
    angles): each wing strip with added mass gets L_nc = pi rho b^2 w dv / h upwards (-z), the
    tail without it nothing."""
    config = BASE.replace(wing=dataclasses.replace(BASE.wing, added_mass=True))
    strips = build_strips(config)
    q, zero, joints = ca.DM([1, 0, 0, 0]), ca.DM.zeros(3), ca.DM.zeros(CONTROLS.joints.stop - CONTROLS.joints.start)
    h, dv = 1e-3, 1e-3
    previous = interval_flow(strips, q, q, ca.DM([15.0, 0.0, 0.0]), zero, joints, joints)
    current = interval_flow(strips, q, q, ca.DM([15.0, 0.0, dv]), zero, joints, joints)
    rho = config.environment.air_density_kg_m3
    force, torque = (np.array(ca.evalf(v)).ravel() for v in induced.added_mass_loads(strips, previous, current, h, rho))
    wings = [s for s in strips if s.is_wing]
    expected = sum(float(np.sum(math.pi * rho * (s.chord_m / 2) ** 2 * s.width_m)) for s in wings) * dv / h
    np.testing.assert_allclose(-force[2], expected, rtol=1e-6)
    assert abs(force[0]) < 1e-3 * expected and abs(force[1]) < 1e-12 * expected
    assert abs(torque[0]) < 1e-12 * expected  # the two wings mirror


def test_added_mass_vanishes_in_steady_flight():
    """At constant velocity and rates the added-mass load is zero: the step equals the one without."""
    with_mass = BASE.with_strips(4, 2, 2)
    with_mass = with_mass.replace(wing=dataclasses.replace(with_mass.wing, added_mass=True))
    a = build_aircraft(with_mass, aero="quasistatic")
    b = build_aircraft(BASE.with_strips(4, 2, 2), aero="quasistatic")
    assert a.step_residual.n_extra == 0
    from gkflight.ocp.trim import trim

    op = trim(b, 15.0)
    x, c = op.state, op.control
    step_a, step_b = (np.array(m.step(x, c, c, c)[0]).ravel() for m in (a, b))
    np.testing.assert_allclose(step_a, step_b, rtol=0, atol=1e-12)
    moving = moving_state(a)
    assert np.max(np.abs(np.array(a.step(moving, c, c, c)[0]) - np.array(b.step(moving, c, c, c)[0]))) > 1e-9


def test_bad_options_and_layouts_raise_clear_errors(tmp_path):
    with pytest.raises(ValueError, match=r"aircraft.toml: field 'induced' = 'vortex' is not one of 'none', 'lifting-line'"):
        load_aircraft(case_file(tmp_path, top='induced = "vortex"'))
    with pytest.raises(ValueError, match=r"aircraft.toml: field 'wing.added_mass' must be true or false"):
        load_aircraft(case_file(tmp_path, wing='added_mass = "yes"'))
    # a five-strip tail of the wing's root chord on the wing's quarter-chord line: its centre strip
    # sits where the carry-through does
    tail = dataclasses.replace(BASE.horizontal_tail, root_quarter_chord_m=(0.0, 0.0, 0.0), strips=5,
                               root_chord_m=BASE.wing.root_chord_m, tip_chord_m=BASE.wing.root_chord_m)
    clash = LIFTING_LINE.replace(horizontal_tail=tail, source="clash.toml")
    with pytest.raises(ValueError, match=r"clash.toml: field 'induced' = 'lifting-line' cannot be used with this "
                                         r"strip layout: control points of strips horizontal_tail\[2\] and "
                                         r"carry_through\[0\] coincide"):
        build_aircraft(clash, aero="quasistatic")
    strips = build_strips(BASE)
    zero = dataclasses.replace(strips[2], width_m=np.where(np.arange(strips[2].count) == 1, 0.0, strips[2].width_m))
    with pytest.raises(ValueError, match=r"width: strip horizontal_tail\[1\] has zero or negative length"):
        induced.check_lifting_line_layout(BASE, strips[:2] + (zero,) + strips[3:])
