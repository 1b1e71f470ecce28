"""Aircraft step Function: symmetry, momentum, energy, GK vs quasistatic, AD Jacobians, errors."""
import math

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aerofoil import p0, p_update
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.schedule import ControlSchedule, node_controls
from tests.helpers.flight_checks import (check_momentum_conserved_with_moving_wings_aero_none,
                                        check_unpowered_glide_energy_balance, glide_energy_balance, schedule_from)


def test_mirror_symmetry_no_lateral_motion(level_flight):
    """Symmetric wings and controls from a symmetric state: no side velocity, roll or yaw (5 s)."""
    ac, x0, trim = level_flight("gk", 2e-3)
    times = [0.0, 0.5, 0.8, 2.0, 2.5, 5.0]
    schedule = schedule_from(time_s=times, throttle=[trim[0], trim[0], 0.8, 0.8, 0.4, 0.4],   # within 2.5 /s
                         elevator_deg=[math.degrees(trim[1])] * 2 + [-25.0, -25.0, -5.0, -5.0],
                         incidence_deg=[0.0, 0.0, 25.0, 25.0, 0.0, 0.0],
                         dihedral_deg=[0.0, 0.0, 20.0, 20.0, -10.0, 0.0],
                         sweep_deg=[0.0, 0.0, 10.0, 10.0, 0.0, 0.0])
    tr = sim.simulate(ac, x0, schedule, 5.0, chunk=2500)
    assert tr.steps == 2500
    assert np.degrees(np.abs(tr.alpha)).max() > 20  # the manoeuvre goes post-stall
    assert np.abs(tr.v_half[:, 1]).max() < 1e-10
    assert np.abs(tr.r[:, 1]).max() < 1e-10
    assert np.abs(tr.omega_half[:, [0, 2]]).max() < 1e-10
    assert np.abs(tr.q[:, [1, 3]]).max() < 1e-12
    # the strips of the two wings see the same flow
    left = [i for i, n in enumerate(tr.strip_names) if n.startswith("left_wing")]
    right = [i for i, n in enumerate(tr.strip_names) if n.startswith("right_wing")]
    np.testing.assert_allclose(tr.alpha[:, left], tr.alpha[:, right], atol=1e-12)
    np.testing.assert_allclose(tr.p[:, left], tr.p[:, right], atol=1e-12)


def test_momentum_conserved_with_moving_wings_aero_none(default_aircraft):
    check_momentum_conserved_with_moving_wings_aero_none(default_aircraft)


@pytest.mark.parametrize("aero, zero_moment", [("gk", True), ("quasistatic", True), ("gk", False)])
def test_unpowered_glide_energy_balance(aero, zero_moment, default_aircraft, h=2e-3):
    check_unpowered_glide_energy_balance(aero, zero_moment, default_aircraft, h)


def test_glide_energy_balance_is_second_order(default_aircraft):
    """The mismatch of the energy balance is a discretisation error: it falls 4x when h halves."""
    errors = []
    for h in (4e-3, 2e-3):
        d_energy, work, _, _ = glide_energy_balance("gk", False, h, default_aircraft)
        errors.append(np.abs(d_energy - work).max() / np.abs(work).max())
    assert 3.3 < errors[0] / errors[1] < 4.7, errors


def test_gk_and_quasistatic_coincide_slow_differ_fast(level_flight):
    """A slow, attached pitch-up (alpha up to ~10 deg, where p0 already drops to ~0.95) flies
    the same with GK and quasistatic strips; a rapid pitch-up through stall does not."""
    h = 4e-3
    gk, x_gk, _ = level_flight("gk", h)
    qs, x_qs, trim = level_flight("quasistatic", h)
    wing = [i for i, n in enumerate(gk.strip_names) if "wing" in n]
    params = gk.strips[0].aerofoil
    elevator = math.degrees(trim[1])
    slow = schedule_from(time_s=[0, 0.5, 2.5, 4.5, 6.0], throttle=[trim[0], trim[0], 0.5, trim[0], trim[0]],
                     elevator_deg=[elevator, elevator, elevator - 3.0, elevator, elevator])
    a = sim.simulate(gk, x_gk, slow, 6.0)
    b = sim.simulate(qs, x_qs, slow, 6.0)
    assert np.degrees(np.abs(b.alpha[:, wing])).max() < 12  # attached
    # but p0 is not constant: 0.995 -> 0.975 (0.97 with the seed-form section, w_plus 1.03 against 1.07)
    assert p0(b.alpha[:, wing], params).min() < 0.98
    pitch_range = np.ptp(b.euler_deg[:, 1])
    assert pitch_range > 20  # a large, slow manoeuvre
    assert np.abs(a.euler_deg[:, 1] - b.euler_deg[:, 1]).max() < 5e-3 * pitch_range
    assert np.abs(a.p[1:, wing] - p0(a.alpha[:, wing], params)).max() < 0.01  # GK p follows p0
    fast = schedule_from(time_s=[0, 0.05, 0.35, 0.8, 1.1, 2.0], throttle=[trim[0], trim[0], 0.8, 0.8, 0.3, 0.3],
                     elevator_deg=[elevator, elevator, -30, -30, -3, -3],
                     incidence_deg=[0, 0, 35, 35, 0, 0])
    a = sim.simulate(gk, x_gk, fast, 2.0)
    b = sim.simulate(qs, x_qs, fast, 2.0)
    assert np.degrees(np.abs(a.alpha)).max() > 30  # through stall
    assert np.abs(a.p[1:, wing] - p0(a.alpha[:, wing], params)).max() > 0.5  # GK lags far behind p0
    assert np.abs(a.euler_deg[:, 1] - b.euler_deg[:, 1]).max() > 0.1 * np.ptp(b.euler_deg[:, 1])


def test_gk_states_follow_the_lag_update(level_flight):
    """Every strip's p_{k+1/2} = p0* + (p_{k-1/2} - p0*) exp(-h/tau1) with p0* = p0(alpha_k - tau2
    alpha_dot_k) and tau from U_k, the inputs at the node t_k from the recorded half-step alpha, U
    (alpha_k = alpha_{k-1/2} + wrap(alpha_{k+1/2} - alpha_{k-1/2})/2, U_k the mean), recomputed in
    numpy; alpha_dot is the wrapped half-step difference of alpha over h (docs/aircraft.md)."""
    ac, x0, trim = level_flight("gk", 2e-3)
    elevator = math.degrees(trim[1])
    schedule = schedule_from(time_s=[0, 0.05, 0.3, 0.6], throttle=[trim[0]] * 4,
                         elevator_deg=[elevator, elevator, -30, -30], incidence_deg=[0, 0, 40, 40],
                         dihedral_left_deg=[0, 0, 20, 20])
    tr = sim.simulate(ac, x0, schedule, 0.6)
    assert np.degrees(np.abs(tr.alpha)).max() > 25
    wrapped = np.angle(np.exp(1j * (tr.alpha[1:] - tr.alpha[:-1])))
    np.testing.assert_allclose(tr.alpha_rate[1:], wrapped / ac.h, rtol=1e-9, atol=1e-9)
    alpha_node = tr.alpha[:-1] + 0.5 * wrapped
    speed_node = 0.5 * (tr.U[:-1] + tr.U[1:])
    semichord = ac.semichords()
    for i, name in enumerate(ac.strip_names):
        params = ac.strip_aerofoils[i]
        # row k of tr.p is p_{k-1/2}; tr.alpha[k], tr.U[k] are of the interval [t_k, t_{k+1}]
        expected = p_update(tr.p[1:-1, i], alpha_node[:, i], tr.alpha_rate[1:, i], speed_node[:, i], semichord[i],
                            ac.h, params)
        np.testing.assert_allclose(tr.p[2:, i], expected, atol=1e-12, err_msg=name)
    assert np.ptp(tr.p) > 0.5  # the states really moved


def test_step_jacobians_match_finite_differences_post_stall():
    """AD Jacobians of the step (through the Newton rootfinder) vs central differences."""
    ac = build_aircraft(DEFAULT_AIRCRAFT, aero="gk", h=2e-3, newton_tol=1e-14, max_iter=40)
    pitch = math.radians(35)
    c = CONTROLS.pack(throttle=0.6, elevator=math.radians(-12), rudder=math.radians(3),
                      angles=np.radians([5, 10, 15, 3, 12, 20]), rates=np.radians([20, -30, 40, 10, 5, -50]))
    x = ac.initial_state(position=(0, 0, -50), attitude=np.array([math.cos(pitch / 2), 0.01, math.sin(pitch / 2), 0.02]) /
                         np.linalg.norm([math.cos(pitch / 2), 0.01, math.sin(pitch / 2), 0.02]),
                         velocity=(11.0, 1.0, 0.5), angular_velocity=(0.3, 0.8, -0.2), control=c)
    x[ac.state_layout.p] = np.linspace(0.2, 0.6, ac.state_layout.n_p)  # partly separated
    alpha = np.degrees(np.array(ac.interval(x, c, c)[0]).ravel())
    assert alpha.max() > 25  # post-stall
    X = ca.MX.sym("x", ac.state_layout.size)
    C = [ca.MX.sym(n, CONTROLS.size) for n in ("cp", "c", "cn")]
    x_next = ac.step(X, *C)[0]
    inputs = ca.vertcat(X, *C)
    jac = ca.Function("step_jacobian", [X, *C], [ca.jacobian(x_next, inputs)])
    f = ca.Function("f", [X, *C], [x_next])
    z0 = np.concatenate([x, c, c, c])
    n_x = x.size
    split = lambda z: (z[:n_x], z[n_x:n_x + 15], z[n_x + 15:n_x + 30], z[n_x + 30:])
    J = np.array(jac(*split(z0)))
    health = np.array(ac.step(x, c, c, c)[1]).ravel()
    assert health[0] < 1e-12
    J_fd = np.zeros_like(J)
    for i in range(z0.size):
        # step balancing round-off (eps |x| / d, |x| ~ 50 m here) against truncation (d^2):
        # d = 1e-6 leaves ~1e-8 of round-off on the small control columns
        d = 3e-5 * max(1.0, abs(z0[i]))
        zp, zm = z0.copy(), z0.copy()
        zp[i] += d
        zm[i] -= d
        J_fd[:, i] = (np.array(f(*split(zp))).ravel() - np.array(f(*split(zm))).ravel()) / (2 * d)
    scale = np.abs(J).max(axis=0, initial=0) + 1e-3 * np.abs(J).max()
    rel = np.abs(J - J_fd).max(axis=0) / scale
    assert rel.max() < 1e-6, f"worst column {int(rel.argmax())}: {rel.max():.3g}"


@pytest.fixture(scope="module")
def pitch_up_post_stall(level_flight):
    """Default aircraft (GK, h = 1 ms) 0.75 s into the shipped pitch-up: wings at 30 deg, p in [0.04, 1]
    (0.7 s with the seed's t1 = 1; the CFD delay t1 = 4.73 separates the flow later)."""
    from gkflight.cases.paths import PITCH_UP_SCHEDULE
    from gkflight.dynamics.schedule import node_controls

    ac, x0, _ = level_flight("gk", 1e-3)
    schedule = ControlSchedule.load(PITCH_UP_SCHEDULE)
    k = 750
    tr = sim.simulate(ac, x0, schedule, k * ac.h)
    controls = node_controls(schedule, k + 1, ac.h)  # row j is node j - 1
    return ac, tr.states[k], controls[k], controls[k + 1], controls[k + 2], tr.alpha[k - 1], tr.p[k]


def test_defect_vanishes_on_the_step_and_its_jacobian_gives_the_step_jacobian(pitch_up_post_stall):
    """Residual form of the step (DMOC): defect(x, step(x)) = 0; by the implicit function theorem
    d step/d(x, c) = -(d defect/d x_next)^-1 d defect/d(x, c), compared with AD through Newton."""
    ac, x, cp, c, cn, alpha, p = pitch_up_post_stall
    layout = ac.state_layout
    assert np.degrees(alpha).max() > 25 and p.min() < 0.1 and p.max() > 0.9  # post-stall, separating
    assert ac.defect.is_a("SXFunction")
    x_next = np.array(ac.step(x, cp, c, cn)[0]).ravel()
    defect = np.array(ac.defect(x, x_next, cp, c, cn)).ravel()
    assert defect.shape == (layout.size,)
    momentum_scale = ac.multibody.total_mass * np.linalg.norm(x[layout.v])  # |P| ~ 27 N s
    momentum_rows = np.concatenate([defect[layout.v], defect[layout.omega]])  # the DEL equation
    assert np.abs(momentum_rows).max() <= 1e-10 * momentum_scale  # Newton to 1e-12
    assert np.abs(defect[layout.r]).max() <= 1e-14 and np.abs(defect[layout.q]).max() <= 1e-14
    assert np.abs(defect[layout.p]).max() <= 1e-14
    # Jacobians at the solution
    X, Xn = ca.SX.sym("x", layout.size), ca.SX.sym("x_next", layout.size)
    Cs = [ca.SX.sym(n, CONTROLS.size) for n in ("cp", "c", "cn")]
    d = ac.defect(X, Xn, *Cs)
    inputs = ca.vertcat(X, *Cs)
    jac = ca.Function("defect_jacobians", [X, Xn, *Cs], [ca.jacobian(d, Xn), ca.jacobian(d, inputs)])
    J_next, J_in = (np.array(m) for m in jac(x, x_next, cp, c, cn))
    sigma = np.linalg.svd(J_next, compute_uv=False)
    assert sigma.min() > 1e-6 * sigma.max()  # nonsingular (measured ratio 7e-5)
    Xm = ca.MX.sym("x", layout.size)
    Cm = [ca.MX.sym(n, CONTROLS.size) for n in ("cp", "c", "cn")]
    step_jac = ca.Function("step_jacobian", [Xm, *Cm], [ca.jacobian(ac.step(Xm, *Cm)[0], ca.vertcat(Xm, *Cm))])
    J_step = np.array(step_jac(x, cp, c, cn))
    J_ift = -np.linalg.solve(J_next, J_in)
    scale = np.abs(J_step).max(axis=0) + 1e-3 * np.abs(J_step).max()
    assert (np.abs(J_ift - J_step).max(axis=0) / scale).max() < 1e-8


@pytest.mark.parametrize("block", ["r", "q", "v", "omega", "p"])
def test_defect_detects_a_perturbed_next_state(pitch_up_post_stall, block):
    """A perturbation of any block of x_next gives a defect of the perturbation's size."""
    ac, x, cp, c, cn, _, _ = pitch_up_post_stall
    x_next = np.array(ac.step(x, cp, c, cn)[0]).ravel()
    sl = getattr(ac.state_layout, block)
    perturbed = x_next.copy()
    perturbed[sl] += 1e-6 * np.linspace(1.0, 2.0, sl.stop - sl.start)
    defect = np.array(ac.defect(x, perturbed, cp, c, cn)).ravel()
    assert np.abs(defect).max() > 1e-8


def test_valid_alpha_bounds_and_excursions_per_strip():
    """A wing section identified on -10..20 deg only: its strips (and only they) carry that range,
    and alpha beyond it is flagged strip by strip (the simulator's warning builds on this)."""
    import dataclasses

    config = load_aircraft(DEFAULT_AIRCRAFT)
    narrow = dataclasses.replace(config.wing.aerofoil, valid_alpha_deg=(-10.0, 20.0))
    ac = build_aircraft(config.replace(wing=dataclasses.replace(config.wing, aerofoil=narrow)), aero="quasistatic")
    low, high = ac.valid_alpha_bounds
    wing = np.array([name.startswith(("left_wing", "right_wing")) for name in ac.strip_names])
    assert wing.sum() == 2 * config.wing.strips and low.shape == high.shape == (ac.n_strips,)
    np.testing.assert_allclose(np.degrees(low), np.where(wing, -10.0, -180.0), atol=1e-12)
    np.testing.assert_allclose(np.degrees(high), np.where(wing, 20.0, 180.0), atol=1e-12)
    alpha_deg = np.linspace(-40.0, 50.0, 7)[:, None] + np.linspace(0.0, 5.0, ac.n_strips)[None, :]
    outside = ac.outside_valid_alpha(np.radians(alpha_deg))
    expected = wing[None, :] & ((alpha_deg < -10.0) | (alpha_deg > 20.0))
    np.testing.assert_array_equal(outside, expected)
    assert outside.any() and not outside[:, ~wing].any()
    with pytest.raises(ValueError, match="strips"):
        ac.outside_valid_alpha(np.zeros(ac.n_strips - 1))
