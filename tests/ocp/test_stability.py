"""Linearised stability (gkflight.ocp.stability): exact discrete linearisation against the
nonlinear simulator, mode classification, symmetry, the phugoid against Lanchester."""
import dataclasses
import math
import warnings

import control
import numpy as np
import pytest

from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.ocp import stability as st
from gkflight.ocp.modal_fit import fit_damped_modes
from gkflight.ocp.trim import trim

DEG = math.pi / 180


@pytest.fixture(scope="module")
def fine(default_aircraft):
    """h = 1 ms: (aircraft, trim, exact system, modes by name)."""
    ac = default_aircraft("gk", 1e-3)
    op = trim(ac, 15.0)
    system = st.linearise(ac, op)
    return ac, op, system, {m.name: m for m in st.modes(system)}


@pytest.fixture(scope="module")
def coarse(default_aircraft):
    """h = 10 ms, for the long nonlinear flights (2,000-2,500 steps instead of 20,000)."""
    ac = default_aircraft("gk", 1e-2)
    op = trim(ac, 15.0)
    system = st.linearise(ac, op, memory=False)
    return ac, op, system, {m.name: m for m in st.modes(system)}


def fly(ac, op, x0, steps, controls=None):
    controls = np.tile(op.control, (steps + 3, 1)) if controls is None else controls
    tr = sim.rollout_aircraft(ac, x0, controls, steps)
    return tr, st.chart_history(ac, op, tr.states)


# ---------------------------------------------------------------------------------------
def test_system_is_a_python_control_statespace(fine):
    ac, op, system, _ = fine
    n_phys = 12 - 3 + ac.state_layout.n_p
    assert isinstance(system, control.StateSpace) and system.dt == ac.h
    assert system.nstates == n_phys + 24 and system.ninputs == 9 and system.noutputs == n_phys
    assert list(system.input_labels) == list(st.INPUT_NAMES)
    assert system.state_labels[:9] == ["rot_x", "rot_y", "rot_z", "airspeed", "alpha", "beta",
                                       "roll_rate", "pitch_rate", "yaw_rate"]
    reduced = st.linearise(ac, op, memory=False)
    wn, zeta, poles = control.damp(reduced, doprint=False)
    assert np.isfinite(wn).all() and poles.size == n_phys
    response = control.step_response(reduced, T=np.arange(200) * ac.h, input=st.INPUT_NAMES.index("elevator"))
    assert np.asarray(response.outputs).shape[-1] == 200
    response = control.step_response(system, T=np.arange(200) * ac.h, input=st.INPUT_NAMES.index("elevator"))
    assert np.isfinite(np.asarray(response.outputs)).all()


def test_input_memory_roots_are_exactly_zero_and_apart(fine):
    ac, op, system, _ = fine
    assert np.array_equal(st.memory_roots(system), np.zeros(24))
    # the memory does not feed back: the physical roots are those of the reduced form
    reduced = st.linearise(ac, op, memory=False)
    np.testing.assert_array_equal(st.physical_block(system)[0], np.asarray(reduced.A))
    roots = st.continuous_roots(system)
    assert roots.size == system.nstates - 24 and np.isfinite(roots).all()


def test_minimal_attitude_chart_has_no_quaternion_norm_root(fine):
    """Roots at z = 1: four-component Jacobian = 3 position + heading + quaternion norm; the
    minimal chart (position kept) has the same minus the norm."""
    ac, op, _, _ = fine
    full = np.linalg.eigvals(st.full_state_jacobian(ac, op))
    chart = np.linalg.eigvals(np.asarray(st.linearise(ac, op, position=True, memory=False).A))
    near = lambda z: int(np.sum(np.abs(z - 1) < 1e-9))  # noqa: E731
    assert near(full) == 5
    assert near(chart) == 4
    # everything else agrees: the chart is a change of coordinates
    rest_full = np.sort_complex(full[np.abs(full - 1) >= 1e-9])
    rest_chart = np.sort_complex(chart[np.abs(chart - 1) >= 1e-9])
    np.testing.assert_allclose(rest_full, rest_chart, atol=1e-9)


def test_modes_are_classified_from_their_shapes(fine):
    ac, _, _, by_name = fine
    ms = st.modes(st.linearise(ac, trim(ac, 15.0)))
    names = [m.name for m in ms]
    for name in ("short period", "phugoid", "roll subsidence", "spiral", "Dutch roll"):
        assert names.count(name) == 1, names
    assert names.count("aerodynamic lag") == ac.state_layout.n_p   # one real GK lag root per strip
    sp, dr, roll = by_name["short period"], by_name["Dutch roll"], by_name["roll subsidence"]
    assert sp.participation["alpha"] + sp.participation["pitch_rate"] > 0.95
    assert dr.participation["beta"] + dr.participation["yaw_rate"] > 0.95
    # roll rate 0.924, GK states 0.072: the wing's lag roots (U / (t1 b) = 21-32 /s with the CFD delay
    # t1 = 4.73) lie near the roll root (-39 /s), so the lag now shares the roll mode (roll rate 0.992
    # with the seed's t1 = 1, lag roots beyond -100 /s)
    assert roll.participation["roll_rate"] > 0.9
    assert roll.participation["roll_rate"] + roll.participation["gk"] > 0.99
    assert by_name["phugoid"].participation["speed"] + by_name["phugoid"].participation["pitch"] > 0.95
    assert by_name["spiral"].participation["bank_heading"] > 0.95
    # the two fast pairs: the short period is the well-damped one (zeta 0.79), the Dutch roll 0.36
    assert sp.zeta > dr.zeta + 0.3
    assert by_name["spiral"].s.real > 0 and by_name["spiral"].s.imag == 0
    lag = [m for m in ms if m.name == "aerodynamic lag"]
    # slowest: the wing root's U / (t1 b) = 15 / (4.73 x 0.15) = 21 /s (beyond 100 /s with the seed's t1 = 1)
    assert all(m.participation["gk"] > 0.5 and m.s.real < -15 for m in lag)


def test_longitudinal_and_lateral_separate_exactly(fine):
    ac, op, system, _ = fine
    split = st.split(system)
    assert split.coupling < 1e-14
    lon, lat = split.longitudinal, split.lateral
    assert {"airspeed", "alpha", "pitch_rate", "rot_y"} <= set(lon.state_labels)
    assert {"beta", "roll_rate", "yaw_rate", "rot_x", "rot_z"} <= set(lat.state_labels)
    assert lon.nstates + lat.nstates == system.nstates
    assert set(lon.input_labels) == {"throttle", "elevator", "sweep", "dihedral", "incidence"}
    assert set(lat.input_labels) == {"rudder", "sweep_diff", "dihedral_diff", "incidence_diff"}
    lon_names = {m.name for m in st.modes(lon)}
    lat_names = {m.name for m in st.modes(lat)}
    assert lon_names == {"short period", "phugoid", "aerodynamic lag"}
    assert lat_names == {"roll subsidence", "spiral", "Dutch roll", "neutral", "aerodynamic lag"}
    both = np.concatenate([st.continuous_roots(lon), st.continuous_roots(lat)])
    np.testing.assert_allclose(np.sort_complex(both), np.sort_complex(st.continuous_roots(system)), atol=1e-8)
    # an asymmetric point (left wing swept 10 deg) couples them: the test can fail
    asymmetric = dataclasses.replace(op, control=op.control + 10 * DEG * np.eye(CONTROLS.size)[CONTROLS.index("sweep_left")])
    assert st.split(st.linearise(ac, asymmetric)).coupling > 1e-4


def test_roots_agree_between_1_ms_and_10_ms(fine, coarse):
    for name in ("short period", "phugoid", "roll subsidence", "spiral", "Dutch roll"):
        a, b = fine[3][name].s, coarse[3][name].s
        assert abs(a - b) / abs(a) < 0.02, name


def test_linear_system_matches_nonlinear_elevator_doublet(fine):
    """0.2 deg elevator doublet (0.25 s up, 0.25 s down) flown 1.5 s by the nonlinear simulator
    and by the exact linear system: the perturbations agree within 0.5% (measured 0.03-0.15%,
    growing linearly with the amplitude: 0.14-0.8% at 1 deg).  The reduced form without control
    memory is off by 6% in pitch rate: the memory matters."""
    ac, op, system, _ = fine
    n = 1500
    t_nodes = ac.h * (np.arange(n + 3) - 1)
    doublet = 0.2 * DEG * (((t_nodes >= 0.1) & (t_nodes < 0.35)) * 1.0 - ((t_nodes >= 0.35) & (t_nodes < 0.6)))
    controls = np.tile(op.control, (n + 3, 1))
    controls[:, CONTROLS.elevator] += doublet
    _, xi = fly(ac, op, op.state, n, controls)
    u = np.zeros((9, n))
    u[st.INPUT_NAMES.index("elevator")] = doublet[2:n + 2]          # u_k = c_{k+1}
    names = list(system.output_labels)

    def errors(linear_system):
        linear = np.asarray(control.forced_response(linear_system, T=np.arange(n) * ac.h, U=u).outputs)
        return {name: np.abs(xi[:n, names.index(name)] - linear[names.index(name)]).max()
                / np.abs(xi[:n, names.index(name)]).max() for name in ("airspeed", "alpha", "pitch_rate", "rot_y")}

    exact = errors(system)
    assert max(exact.values()) < 0.005, exact
    assert errors(st.linearise(ac, op, memory=False))["pitch_rate"] > 0.02
    assert np.abs(xi[:n, names.index("beta")]).max() < 1e-12          # symmetric: no lateral motion


def test_short_period_fitted_to_the_nonlinear_response(fine):
    """0.5 deg pitch perturbation flown 1.5 s; two damped pairs fitted to alpha and pitch rate
    (t >= 0.05 s, after the GK lag roots): the short period's wn and zeta within 5%."""
    ac, op, system, by_name = fine
    tr, xi = fly(ac, op, st.state_from_chart(ac, op, {"rot_y": 0.5 * DEG}), 1500)
    names = list(system.output_labels)
    keep = tr.t >= 0.05
    signals = np.vstack([xi[keep, names.index("alpha")], xi[keep, names.index("pitch_rate")]]) / DEG
    fit = fit_damped_modes(tr.t[keep], signals, pairs=2)
    s = max(fit.s, key=abs)
    sp = by_name["short period"]
    assert abs(s) == pytest.approx(sp.wn, rel=0.05)
    assert -s.real / abs(s) == pytest.approx(sp.zeta, rel=0.05)


def test_phugoid_fitted_and_spiral_rate_from_the_nonlinear_response(coarse):
    ac, op, system, by_name = coarse
    names = list(system.output_labels)
    # phugoid: +0.3 m/s, 25 s; one damped pair fitted to airspeed and pitch after 3 s
    tr, xi = _phugoid_flight(ac, op)
    keep = tr.t >= 3.0
    fit = fit_damped_modes(tr.t[keep], np.vstack([xi[keep, names.index("airspeed")],
                                                      xi[keep, names.index("rot_y")] / DEG]), pairs=1)
    ph = by_name["phugoid"]
    assert abs(fit.s[0]) == pytest.approx(ph.wn, rel=0.05)
    assert -fit.s[0].real / abs(fit.s[0]) == pytest.approx(ph.zeta, rel=0.05)
    # spiral: bank 1e-4 rad, 20 s; the bank angle grows at the spiral root's rate
    from gkflight.dynamics import quaternion as quat
    x0 = op.state.copy()
    x0[3:7] = np.asarray(quat.multiply(op.state[3:7], quat.from_axis_angle(np.array([1.0, 0, 0]), 1e-4)), float)
    tr, _ = fly(ac, op, x0, 2000)
    late = tr.t >= 8.0
    rate = np.polyfit(tr.t[late], np.log(np.abs(tr.euler_deg[late, 2])), 1)[0]
    spiral = by_name["spiral"].s.real
    assert spiral > 0.03                                  # unstable at neutral wings (0.072 1/s)
    assert rate == pytest.approx(spiral, rel=0.05)


_FLOWN: dict = {}


def _phugoid_flight(ac, op, seconds=25.0):
    """The nonlinear response to +0.3 m/s from the trim ``op`` (flown once per aircraft and trim)."""
    key = (id(ac), op.state.tobytes(), seconds)
    if key not in _FLOWN or _FLOWN[key][0] is not ac:
        _FLOWN[key] = (ac, fly(ac, op, st.state_from_chart(ac, op, {"airspeed": 0.3}), int(round(seconds / ac.h))))
    return _FLOWN[key][1]


def _phugoid_lift_factor(ac, op, system, seconds=25.0):
    """(n, eigen ratio) of the phugoid: n = 2 + (L_alpha / L) Re(d alpha / dV) V from the simulated
    phugoid; omega / omega_Lanchester = wn / (sqrt 2 g / V) from the eigenvalue."""
    names = list(system.output_labels)
    phugoid = {m.name: m for m in st.modes(system)}["phugoid"]
    tr, xi = _phugoid_flight(ac, op, seconds)
    keep = tr.t >= 3.0
    fit = fit_damped_modes(tr.t[keep], np.vstack([xi[keep, names.index("airspeed")],
                                                      xi[keep, names.index("alpha")],
                                                      xi[keep, names.index("pitch_rate")]]), pairs=1)
    a_speed, a_alpha, a_q = fit.amplitudes[:, 0]
    derivatives = st.moment_derivatives(ac, op)
    g = ac.config.environment.gravity_m_s2
    lift = ac.multibody.total_mass * g
    n = 2 + (abs(derivatives["Z_alpha"]) / lift) * (a_alpha / a_speed).real * op.speed
    return n, phugoid.wn / (math.sqrt(2) * g / op.speed), (a_speed, a_alpha, a_q), derivatives


@pytest.mark.parametrize("speed", [12.0, 15.0, 20.0])
def test_phugoid_is_070_of_lanchester_because_alpha_drops_with_speed(coarse, speed):
    """The phugoid's frequency is 0.71 of Lanchester's sqrt(2) g / V.  With lift
    L = L_alpha (alpha - alpha_0) V^2 / V*^2 its restoring force is n L dV / V with
    n = 2 + (L_alpha / L) (d alpha / dV) V, so omega / omega_L = sqrt(n / 2): d alpha and dV
    from the simulated phugoid predict the eigenvalue's ratio within 5%.  (L / L_alpha =
    2.95 deg at 15 m/s, not the trim alpha 3.47 deg: the tail's trim download moves the
    aircraft's zero-lift angle to +0.5 deg; measured ratios 0.700, 0.697, 0.695.)"""
    ac = coarse[0]
    op = trim(ac, speed)
    system = st.linearise(ac, op, memory=False)
    n, ratio, _, _ = _phugoid_lift_factor(ac, op, system)
    assert ratio == pytest.approx(0.71, abs=0.02)
    assert math.sqrt(n / 2) == pytest.approx(ratio, rel=0.05)


def test_pitch_damping_sets_the_phugoid_alpha_swing(coarse):
    """What sets d alpha: the quasi-steady moment balance M_alpha d alpha + M_q q + M_V dV = 0
    with the AD derivatives predicts the simulated d alpha within 5%; M_V = 0 (thrust line
    through the centre of mass, aerodynamic moments ~ V^2 at M = 0), so pitch damping alone
    sets it.  Test-only variant: the tail at half the arm with twice the area (same tail
    volume, pitch damping ~ S l^2 halved) moves the phugoid towards Lanchester, as predicted."""
    ac, op, system, _ = coarse
    n, ratio, (a_speed, a_alpha, a_q), der = _phugoid_lift_factor(ac, op, system)
    assert abs(der["M_V"]) < 1e-9 * abs(der["M_q"])
    predicted = -(der["M_q"] * a_q + der["M_V"] * a_speed) / der["M_alpha"]
    assert abs(predicted - a_alpha) < 0.05 * abs(a_alpha)
    config = ac.config
    tail = config.horizontal_tail
    k = math.sqrt(2.0)
    near = config.replace(horizontal_tail=dataclasses.replace(
        tail, root_quarter_chord_m=(tail.root_quarter_chord_m[0] / 2, 0.0, 0.0),
        span_m=tail.span_m * k, root_chord_m=tail.root_chord_m * k, tip_chord_m=tail.tip_chord_m * k))
    variant = build_aircraft(near, aero="quasistatic", h=ac.h)
    op_v = trim(variant, 15.0)
    n_v, ratio_v, _, der_v = _phugoid_lift_factor(variant, op_v, st.linearise(variant, op_v, memory=False))
    assert abs(der_v["M_q"]) < 0.6 * abs(der["M_q"])
    assert ratio_v > ratio + 0.05                        # 0.70 -> 0.78
    assert math.sqrt(n_v / 2) == pytest.approx(ratio_v, rel=0.05)


def test_static_margin_and_neutral_point(fine):
    """Moving the centre of mass to the computed neutral point makes the static margin vanish
    (re-trimmed there); the default margin is 0.30 mean aerodynamic chords."""
    ac, op, _, _ = fine
    sm = st.static_margin(ac, op)
    assert 0.1 < sm.static_margin < 0.5 and sm.dM_dalpha < 0
    assert sm.mac_m == pytest.approx(2 / 3 * (0.09 + 0.06 + 0.04) / 0.5)
    config = ac.config
    fus = config.fuselage
    dx = (sm.neutral_point_x_m - sm.centre_of_mass_x_m) * config.total_mass_kg / fus.mass.mass_kg
    moved = config.replace(fuselage=dataclasses.replace(fus, mass=dataclasses.replace(
        fus.mass, centre_of_mass_m=tuple(np.add(fus.mass.centre_of_mass_m, (dx, 0, 0))))))
    ac_np = build_aircraft(moved, aero="quasistatic", h=1e-2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        at_np = st.static_margin(ac_np, trim(ac_np, 15.0))
    assert at_np.centre_of_mass_x_m == pytest.approx(sm.neutral_point_x_m, abs=1e-12)
    assert abs(at_np.static_margin) < 0.01
