"""The lifting line (dynamics/lifting_line.py) against known answers.

* Elliptic planform, c_l = 2 pi alpha, control points on the bound vortex (Prandtl's lifting
  line, discretised): CL_alpha = 2 pi AR / (AR + 2) within 2 %, induced drag CL^2 / (pi AR)
  within 3 %.
* Rectangular and 30-deg swept wings (AR 6), control points at 3/4 chord (Weissinger):
  CL_alpha within 5 % of AeroSandbox's vortex-lattice method (REFERENCE, produced by
  ``test_vortex_lattice_reference_is_reproduced`` where AeroSandbox is installed).
* Exact lift and rolling-moment symmetry in symmetric flight on the default aircraft's wings
  with a nonlinear GK c_l; the whole aircraft (fin without circulation, tail in the downwash); convergence with strip count; SX and numpy agree; the regularised
  kernel stays finite on vortex lines; bad layouts raise.
"""
import math

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import lifting_line as ll
from gkflight.dynamics.aerofoil import quasistatic_coefficients
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.strip import wing_strips

SPAN, CHORD, ASPECT_RATIO = 1.2, 0.2, 6.0
# AeroSandbox 4.2.10 VortexLatticeMethod, flat (NACA 0012 camber) wing, span 1.2 m, chord 0.2 m,
# streamwise sections, quarter-chord line swept 0 / 30 deg, alpha 2 deg, 80 x 12 cosine panels
# per half wing (40 x 8 gives 4.249 and 3.882: the reference is converged to 0.5 %).
REFERENCE_CL_ALPHA = {0.0: 4.2311, 30.0: 3.8634}


def planar_wing(span, chord_of_y, strips, sweep_deg=0.0):
    """(r, t, n, c, w, e) of a flat wing in body axes: cosine-spaced strips, streamwise chord
    t = +x, normal n = -z, quarter-chord line swept back by ``sweep_deg`` (span axis e along it)."""
    edges = 0.5 * span * np.cos(np.linspace(math.pi, 0.0, strips + 1))
    y, dy = 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)
    sweep = math.radians(sweep_deg)
    points = np.vstack([-np.abs(y) * math.tan(sweep), y, 0 * y])
    span_axis = np.vstack([-np.sign(y) * math.sin(sweep), np.sign(y) * math.cos(sweep), 0 * y])
    t = np.tile([[1.0], [0.0], [0.0]], (1, strips))
    n = np.tile([[0.0], [0.0], [-1.0]], (1, strips))
    return points, t, n, chord_of_y(y), dy / math.cos(sweep), span_axis


def freestream(alpha, speed=10.0):
    """Air velocity relative to the body (FRD) at angle of attack alpha, no sideslip."""
    return speed * np.array([[-math.cos(alpha)], [0.0], [-math.sin(alpha)]])


def wing_coefficients(geometry, control_points, alpha=math.radians(2.0), trailing="freestream"):
    """(CL, CD_induced, projected area) with c_l = 2 pi alpha; forces by Kutta-Joukowski."""
    points, t, n, chord, width, span_axis = geometry
    velocity = freestream(alpha)
    direction = ll.trailing_direction(trailing, velocity)
    shoes = ll.horseshoes(points, t, n, chord, width, control_points=control_points, span_axis=span_axis,
                          direction=direction)
    solution = ll.solve_circulation(shoes, velocity, lambda a: 2 * math.pi * a, direction)
    area = float(np.sum(chord * width * np.abs(span_axis[1])))
    q = 0.5 * float(np.sum(velocity ** 2))
    lift_axis = np.array([-math.sin(alpha), 0.0, -math.cos(alpha)])
    drag_axis = velocity.ravel() / np.linalg.norm(velocity)
    lift = ll.kutta_joukowski_forces(solution.gamma, shoes, velocity, 1.0).sum(axis=1) @ lift_axis
    on_bound = ll.influence_matrices(shoes, shoes.bound_midpoint, direction, exclude_self_bound=True)
    induced = ll.induced_velocity(on_bound, solution.gamma)
    drag = ll.kutta_joukowski_forces(solution.gamma, shoes, induced, 1.0).sum(axis=1) @ drag_axis
    return lift / (q * area), drag / (q * area), area


def elliptic(strips):
    root = 4 * SPAN / (math.pi * ASPECT_RATIO)
    return planar_wing(SPAN, lambda y: root * np.sqrt(1 - (2 * y / SPAN) ** 2), strips)


def test_elliptic_wing_meets_prandtl_lift_slope_and_induced_drag():
    alpha = math.radians(2.0)
    cl, cd, area = wing_coefficients(elliptic(80), "bound", alpha)
    aspect = SPAN ** 2 / area  # the strips' own aspect ratio (midpoint chords)
    assert abs(cl / alpha / (2 * math.pi * aspect / (aspect + 2)) - 1) <= 0.02, cl / alpha
    assert abs(cd / (cl ** 2 / (math.pi * aspect)) - 1) <= 0.03, cd / (cl ** 2 / (math.pi * aspect))


def test_elliptic_wing_converges_with_strip_count():
    alpha = math.radians(2.0)
    errors = []
    for strips in (10, 20, 40, 80):
        cl, _, area = wing_coefficients(elliptic(strips), "bound", alpha)
        aspect = SPAN ** 2 / area
        errors.append(abs(cl / alpha / (2 * math.pi * aspect / (aspect + 2)) - 1))
    assert all(b < 0.7 * a for a, b in zip(errors, errors[1:])), errors


@pytest.mark.parametrize("sweep_deg", [0.0, 30.0])
def test_rectangular_and_swept_wings_match_the_vortex_lattice_reference(sweep_deg):
    alpha = math.radians(2.0)
    slopes = []
    for strips in (20, 40, 80):
        cl, _, _ = wing_coefficients(planar_wing(SPAN, lambda y: np.full(y.shape, CHORD), strips, sweep_deg),
                                     "three_quarter", alpha)
        slopes.append(cl / alpha)
    assert abs(slopes[-1] / REFERENCE_CL_ALPHA[sweep_deg] - 1) <= 0.05, slopes
    assert abs(slopes[2] - slopes[1]) < abs(slopes[1] - slopes[0]), slopes  # converging with strips


def test_vortex_lattice_reference_is_reproduced():
    asb = pytest.importorskip("aerosandbox")
    for sweep_deg, expected in REFERENCE_CL_ALPHA.items():
        offset = math.tan(math.radians(sweep_deg)) * SPAN / 2
        section = asb.Airfoil("naca0012")
        wing = asb.Wing(symmetric=True, xsecs=[
            asb.WingXSec(xyz_le=[-0.25 * CHORD, 0, 0], chord=CHORD, airfoil=section),
            asb.WingXSec(xyz_le=[-0.25 * CHORD + offset, SPAN / 2, 0], chord=CHORD, airfoil=section)])
        plane = asb.Airplane(wings=[wing], s_ref=SPAN * CHORD, c_ref=CHORD, b_ref=SPAN)
        result = asb.VortexLatticeMethod(plane, asb.OperatingPoint(velocity=10, alpha=2.0),
                                         spanwise_resolution=80, chordwise_resolution=12).run()
        assert abs(result["CL"] / math.radians(2.0) / expected - 1) < 1e-3


def default_wings(joint_angles, control_points="three_quarter"):
    """Both wings of the default aircraft at ``joint_angles`` (body frame) and their sections."""
    config = load_aircraft(DEFAULT_AIRCRAFT)
    sets = [wing_strips(config.wing, side, name, wing_index=i)
            for i, (name, side) in enumerate((("left_wing", -1), ("right_wing", 1)))]
    columns = [ll.strip_set_columns(s, joint_angles) for s in sets]
    join = ca.horzcat if isinstance(joint_angles, ca.SX) else np.hstack
    points, t, n = (join(*[c[k] for c in columns]) if join is ca.horzcat else join([c[k] for c in columns])
                    for k in range(3))
    chord = np.concatenate([s.chord_m for s in sets])
    width = np.concatenate([s.width_m for s in sets])
    span_axis = ca.horzcat(*[ca.mtimes(s.placement(joint_angles, np.zeros(6))[0], ca.DM(s.span_axis.T))
                             for s in sets])
    if join is np.hstack:
        span_axis = np.asarray(ca.DM(span_axis))
    shoes = ll.horseshoes(points, t, n, chord, width, control_points=control_points, span_axis=span_axis)
    return config, shoes


@pytest.mark.parametrize("control_points", ll.CONTROL_POINTS)
@pytest.mark.parametrize("trailing", ll.TRAILING)
def test_symmetric_flight_gives_exactly_symmetric_lift_and_no_rolling_moment(control_points, trailing):
    """Default aircraft's wings, symmetric sweep 20, dihedral 10, incidence 5 deg, alpha 8 deg
    (GK quasistatic c_l, nonlinear there): mirror strips carry the same circulation and the
    rolling moment vanishes to round-off."""
    angles = np.radians([20.0, 10.0, 5.0] * 2)
    config, shoes = default_wings(angles, control_points)
    section = config.wing.aerofoil
    velocity = freestream(math.radians(8.0), 15.0)  # 13 deg geometric at the root: c_l bends over
    solution = ll.solve_circulation(shoes, velocity, lambda a: quasistatic_coefficients(a, section)[0],
                                    ll.trailing_direction(trailing, velocity))
    half = shoes.count // 2
    gamma = solution.gamma
    # both wings' strips run root -> tip, so left strip i mirrors right strip i
    np.testing.assert_allclose(gamma[:half], gamma[half:], rtol=0, atol=1e-12 * np.max(np.abs(gamma)))
    np.testing.assert_allclose(solution.alpha[:half], solution.alpha[half:], rtol=0, atol=1e-12)
    forces = ll.kutta_joukowski_forces(gamma, shoes, velocity, config.environment.air_density_kg_m3)
    moment = np.cross(shoes.bound_midpoint.T, forces.T).sum(axis=0)
    total = forces.sum(axis=1)
    assert abs(total[1]) <= 1e-12 * abs(total[2]) and abs(moment[0]) <= 1e-12 * abs(total[2]) * SPAN
    assert np.all(gamma > 0) and total[2] < 0  # lifting (up is -z)


def default_wing_lift_slope(control_points, carry_through):
    """(CL_alpha, aspect ratio, section slope a0) of the default aircraft's two wings, GK
    quasistatic section, central difference at +-2 deg; ``carry_through`` adds one strip of root
    chord across the fuselage gap between the hinges (the fuselage carries the wings' lift)."""
    config, shoes = default_wings(np.zeros(6), control_points)
    chord, width = np.asarray(shoes.chord), np.linalg.norm(shoes.bound_vector, axis=0)
    if carry_through:
        gap = 2 * config.wing.hinge_point_m[1]
        add = lambda block, column: np.hstack([block, np.reshape(column, (3, 1))])
        shoes = ll.horseshoes(add(shoes.bound_midpoint, [0.0, 0.0, 0.0]), add(shoes.chord_axis, [1.0, 0.0, 0.0]),
                              add(shoes.normal_axis, [0.0, 0.0, -1.0]), np.append(chord, config.wing.root_chord_m),
                              np.append(width, gap), control_points=control_points)
        chord, width = np.append(chord, config.wing.root_chord_m), np.append(width, gap)
    area = float(np.sum(chord * width))
    lift = lambda a: quasistatic_coefficients(a, config.wing.aerofoil)[0]
    cl = []
    for alpha in np.radians([-2.0, 2.0]):
        velocity = freestream(alpha, 15.0)
        solution = ll.solve_circulation(shoes, velocity, lift, ll.trailing_direction("freestream", velocity))
        force = ll.kutta_joukowski_forces(solution.gamma, shoes, velocity, 1.0).sum(axis=1)
        cl.append(force @ np.array([-math.sin(alpha), 0.0, -math.cos(alpha)]) / (0.5 * 15.0 ** 2 * area))
    a0 = (float(lift(math.radians(2.0))) - float(lift(math.radians(-2.0)))) / math.radians(4.0)
    return (cl[1] - cl[0]) / math.radians(4.0), config.wing.span_m ** 2 / area, a0


@pytest.mark.parametrize("control_points", ll.CONTROL_POINTS)
def test_default_wing_lift_slope_falls_from_strip_theory_to_the_finite_wing_value(control_points):
    """Default aircraft's wings (taper 0.67, AR 5.5 with the fuselage gap bridged): the lifting-line
    CL_alpha is within 5 % of the elliptic-wing estimate with the section slope a0 (Prandtl's
    a0 / (1 + a0 / (pi AR)) on the bound line, Helmbold's a0 AR / (2 + sqrt(AR^2 + 4)) at 3/4
    chord), far below strip theory (a0); without carry-through the fuselage gap sheds a root
    vortex pair and the slope falls further."""
    slope, aspect, a0 = default_wing_lift_slope(control_points, carry_through=True)
    estimate = a0 / (1 + a0 / (math.pi * aspect)) if control_points == "bound" else \
        a0 * aspect / (2 + math.sqrt(aspect ** 2 + 4))
    assert abs(slope / estimate - 1) <= 0.05, (slope, estimate, aspect)
    assert slope < 0.8 * a0
    gap_slope, _, _ = default_wing_lift_slope(control_points, carry_through=False)
    assert gap_slope < 0.9 * slope, (gap_slope, slope)


def test_symbolic_geometry_matches_numpy_and_has_exact_derivatives():
    """The residual with the joint angles as SX equals the numeric one, and its Jacobian with
    respect to the angles (sweep moves the influence coefficients) matches central differences."""
    gamma = np.linspace(0.2, 0.5, 30)
    velocity = freestream(math.radians(6.0), 15.0)
    direction = ll.trailing_direction("body")
    angles = ca.SX.sym("angles", 6)
    lift = lambda a: 2 * math.pi * a
    _, shoes_sym = default_wings(angles)
    residual = ll.circulation_residual(gamma, shoes_sym, velocity, lift, direction)
    function = ca.Function("r", [angles], [residual, ca.jacobian(residual, angles)])
    at = np.radians([15.0, 5.0, 3.0, 10.0, -5.0, 2.0])
    value, jacobian = (np.asarray(v) for v in function(at))
    _, shoes_num = default_wings(at)
    numeric = ll.circulation_residual(gamma, shoes_num, velocity, lift, direction)
    np.testing.assert_allclose(value.ravel(), numeric, rtol=1e-12, atol=1e-12)
    step = 1e-6
    for k in range(6):
        e = np.zeros(6)
        e[k] = step
        fd = (ll.circulation_residual(gamma, default_wings(at + e)[1], velocity, lift, direction)
              - ll.circulation_residual(gamma, default_wings(at - e)[1], velocity, lift, direction)) / (2 * step)
        np.testing.assert_allclose(jacobian[:, k], fd, rtol=1e-5, atol=1e-7)
    assert np.linalg.norm(jacobian[:, 0]) > 1e-3  # sweep moves the residual


def test_projected_influence_gives_the_effective_flow_of_the_full_induced_velocity():
    """V_t + W_t Gamma, V_n + W_n Gamma (the influence projected on the strips' axes first) is the
    effective flow of V + W Gamma to round-off, numeric and symbolic, with the 3/4-chord self-wash."""
    angles = np.radians([15.0, 5.0, 3.0, 10.0, -5.0, 2.0])
    _, shoes = default_wings(angles)
    direction = ll.trailing_direction("body")
    velocity = np.broadcast_to(freestream(math.radians(6.0), 15.0), (3, shoes.count))
    gamma = np.linspace(0.2, 0.5, shoes.count)
    matrices = ll.influence_matrices(shoes, shoes.control, direction)
    full = ll.effective_flow(shoes, velocity, ll.induced_velocity(matrices, gamma), gamma)
    projected = ll.projected_influence(matrices, shoes.chord_axis, shoes.normal_axis)
    v_t = np.sum(velocity * shoes.chord_axis, axis=0)
    v_n = np.sum(velocity * shoes.normal_axis, axis=0)
    for got, want in zip(ll.projected_flow(shoes, v_t, v_n, projected, gamma), full):
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    g = ca.SX.sym("gamma", shoes.count)
    symbolic = ll.projected_flow(shoes, ca.DM(v_t).T, ca.DM(v_n).T,
                                 tuple(ca.DM(w) for w in projected), g)
    values = ca.Function("flow", [g], list(symbolic))(gamma)
    for got, want in zip(values, full):
        np.testing.assert_allclose(np.asarray(got).ravel(), want, rtol=1e-13, atol=1e-13)


def test_regularised_kernel_is_finite_and_differentiable_on_vortex_lines():
    points, t, n, chord, width, span_axis = planar_wing(SPAN, lambda y: np.full(y.shape, CHORD), 4)
    shoes = ll.horseshoes(points, t, n, chord, width)
    x = ca.SX.sym("x", 3)
    direction = ll.trailing_direction("body")
    velocity = ca.vertcat(*[w for w in ll.influence_matrices(shoes, x, direction)])
    function = ca.Function("v", [x], [velocity, ca.jacobian(velocity, x)])
    start, end = shoes.bound_start[:, 1], shoes.bound_end[:, 1]
    for where in (start, end, 0.5 * (start + end), start + np.array([-0.3, 0.0, 0.0])):  # ends, bound, leg
        for out in function(where):
            assert np.all(np.isfinite(np.asarray(out))), where
    far = ll.influence_matrices(shoes, np.array([[0.0], [0.0], [-0.05]]), direction)
    assert np.all(np.isfinite(np.vstack(far)))


def test_bad_layouts_raise_clear_errors():
    points, t, n, chord, width, span_axis = planar_wing(SPAN, lambda y: np.full(y.shape, CHORD), 6)
    zero = width.copy()
    zero[2] = 0.0
    with pytest.raises(ValueError, match=r"width: strip 2 has zero"):
        ll.horseshoes(points, t, n, chord, zero)
    doubled = points.copy()
    doubled[:, 4] = doubled[:, 3]
    with pytest.raises(ValueError, match=r"control points of strips 3 and 4 coincide"):
        ll.horseshoes(doubled, t, n, chord, width)
    with pytest.raises(ValueError, match="control_points must be one of"):
        ll.horseshoes(points, t, n, chord, width, control_points="tip")
    with pytest.raises(ValueError, match="trailing must be one of"):
        ll.trailing_direction("wake")
    with pytest.raises(ValueError, match="core_fraction"):
        ll.horseshoes(points, t, n, chord, width, core_fraction=0.0)


def aircraft_horseshoes(joint_angles, sets=None, control_points="three_quarter"):
    """Horseshoes of the default aircraft's strip sets (wings, tail, fin) in the body frame."""
    from gkflight.dynamics.aircraft import build_strips

    sets = sets or build_strips(load_aircraft(DEFAULT_AIRCRAFT))
    columns = [ll.strip_set_columns(s, joint_angles) for s in sets]
    points, t, n = (np.hstack([c[k] for c in columns]) for k in range(3))
    chord = np.concatenate([s.chord_m for s in sets])
    width = np.concatenate([s.width_m for s in sets])
    names = [name for s in sets for name in s.strip_names()]
    return names, ll.horseshoes(points, t, n, chord, width, control_points=control_points)


def carry_through_strip(config):
    """One strip of root chord across the fuselage gap between the wing hinges (body frame), so
    that the wings' lift is carried across the fuselage instead of shedding a root vortex pair."""
    from gkflight.dynamics.strip import StripSet

    wing = config.wing
    return StripSet(name="carry_through", component="fuselage",
                    quarter_chord_m=np.array([[wing.quarter_chord_x_m, 0.0, 0.0]]),
                    chord_axis=np.array([[1.0, 0.0, 0.0]]), normal_axis=np.array([[0.0, 0.0, -1.0]]),
                    span_axis=np.array([[0.0, 1.0, 0.0]]), chord_m=np.array([wing.root_chord_m]),
                    width_m=np.array([2 * wing.hinge_point_m[1]]), aerofoil=wing.aerofoil)


@pytest.mark.parametrize("trailing", ll.TRAILING)
def test_whole_aircraft_is_symmetric_and_the_tail_sits_in_the_wing_downwash(trailing):
    """Wings (bridged across the fuselage), tail and fin in symmetric flight at alpha 6 deg: the
    fin carries no circulation, no side force, tail strips mirror about the centre line, and
    every tail strip's effective angle lies below that of the tail alone, by more than 1 deg at
    the centre (the wings' downwash)."""
    from gkflight.dynamics.aircraft import build_strips

    config = load_aircraft(DEFAULT_AIRCRAFT)
    sets = build_strips(config) + (carry_through_strip(config),)
    velocity = freestream(math.radians(6.0), 15.0)
    direction = ll.trailing_direction(trailing, velocity)
    lift = lambda a: 2 * math.pi * a
    names, shoes = aircraft_horseshoes(np.zeros(6), sets)
    solution = ll.solve_circulation(shoes, velocity, lift, direction)
    fin = [i for i, name in enumerate(names) if name.startswith("vertical_tail")]
    tail = [i for i, name in enumerate(names) if name.startswith("horizontal_tail")]
    scale = np.max(np.abs(solution.gamma))
    assert np.max(np.abs(solution.gamma[fin])) <= 1e-12 * scale
    np.testing.assert_allclose(solution.gamma[tail], solution.gamma[tail][::-1], rtol=0, atol=1e-12 * scale)
    forces = ll.kutta_joukowski_forces(solution.gamma, shoes, velocity, 1.0)
    assert abs(forces.sum(axis=1)[1]) <= 1e-12 * abs(forces.sum(axis=1)[2])
    _, tail_only = aircraft_horseshoes(np.zeros(6), [s for s in sets if s.name == "horizontal_tail"])
    alone = ll.solve_circulation(tail_only, velocity, lift, direction)
    downwash = alone.alpha - solution.alpha[tail]
    centre = np.argsort(np.abs(shoes.control[1, tail]))[:2]
    assert np.all(downwash > 0) and np.all(downwash[centre] > math.radians(1.0)), np.degrees(downwash)


def test_circulations_inside_a_rootfinder_have_exact_sensitivities():
    """The residual as an implicit function Gamma(joint angles, air velocity) (CasADi Newton
    rootfinder, as in an implicit step): its derivatives by the implicit-function theorem match
    central differences of the standalone solve."""
    angles = ca.SX.sym("angles", 6)
    speed_w = ca.SX.sym("w")  # vertical air velocity component: the angle of attack
    gamma = ca.SX.sym("gamma", 30)
    velocity = ca.vertcat(-15.0, 0.0, -speed_w)
    direction = ll.trailing_direction("freestream", velocity)
    _, shoes = default_wings(angles)
    lift = lambda a: 2 * math.pi * a
    residual = ll.circulation_residual(gamma, shoes, velocity, lift, direction)
    parameters = ca.vertcat(angles, speed_w)
    solver = ca.rootfinder("gamma", "newton", ca.Function("r", [gamma, parameters], [residual]),
                           {"abstol": 1e-13})
    g = ca.MX.sym("g0", 30)
    x = ca.MX.sym("x", 7)
    solution = solver(g, x)
    sensitivity = ca.Function("s", [g, x], [solution, ca.jacobian(solution, x)])
    at = np.concatenate([np.radians([15.0, 5.0, 3.0, 15.0, 5.0, 3.0]), [1.2]])
    value, jacobian = (np.asarray(v) for v in sensitivity(np.full(30, 0.2), at))

    def solve(point):
        _, numeric = default_wings(point[:6])
        v = np.array([[-15.0], [0.0], [-point[6]]])
        return ll.solve_circulation(numeric, v, lift, ll.trailing_direction("freestream", v)).gamma

    np.testing.assert_allclose(value.ravel(), solve(at), rtol=1e-10, atol=1e-12)
    for k in (0, 2, 6):  # left sweep, left incidence, angle of attack
        e = np.zeros(7)
        e[k] = 1e-6
        fd = (solve(at + e) - solve(at - e)) / 2e-6
        np.testing.assert_allclose(jacobian[:, k], fd, rtol=1e-5, atol=1e-8)
