"""The tracker with the unsteady lifting line (``induced = "unsteady-lifting-line"``, docs/tracking.md,
"Circulations"): the chart carries the circulations, the law does not feed them back (their gains
folded into the others' through the circulations at rest of the measured flow, whose Jacobians
equal finite differences), the hold's closed loop is stable and holds a level trim from an offset
start in an updraft where the open loop departs, and a strip-theory design (whose states carry no
circulations) is tracked on the lifting-line aircraft along its strip-theory flight, the circulations
at rest along it, closer than its controls fly open loop.  Few strips (6/4/2), quasistatic, h = 10 ms."""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.schedule import ControlSchedule, node_controls
from gkflight.ocp import tracking as tk
from gkflight.ocp.stability import from_chart, to_chart
from gkflight.ocp.trim import trim

BASE = load_aircraft(DEFAULT_AIRCRAFT).with_strips(6, 4, 2)
H = 0.01


@pytest.fixture(scope="module")
def level():
    """(aircraft, trim at 15 m/s, 1 s level reference, its gains) with the unsteady lifting line."""
    aircraft = build_aircraft(BASE.replace(induced="unsteady-lifting-line"), aero="quasistatic", h=H)
    op = trim(aircraft, 15.0)
    reference = tk.reference_from_schedule(aircraft, op.state, ControlSchedule.constant(op.control), 1.0)
    return aircraft, op, reference, tk.tracking_gains(aircraft, reference)


def _circulation_columns(gains) -> list:
    return [i for i, name in enumerate(gains.coordinates) if name.startswith("gamma:")]


def _attitude_error_deg(states, x_ref, n_gk) -> float:
    return max(float(np.abs(np.degrees(to_chart(x, x_ref, n_gk)[3:6])).max()) for x in states)


def test_the_chart_carries_the_circulations_and_the_law_does_not_feed_them_back(level):
    aircraft, op, reference, gains = level
    layout = aircraft.state_layout
    columns = _circulation_columns(gains)
    assert len(columns) == layout.n_gamma == aircraft.n_strips + 1
    assert np.all(np.isfinite(gains.gains)) and np.all(np.isfinite(gains.hold_gain))
    assert np.all(gains.gains[:, :, columns] == 0.0) and np.all(gains.hold_gain[:, columns] == 0.0)
    measured = tk.tracking_gains(aircraft, reference, circulations="measured")
    assert np.abs(measured.hold_gain[:, columns]).max() > 1e-2        # the full-state gain does act on them
    # the hold's closed loop is stable with either gain (the open loop's spiral is not)
    A, B = tk.linearise_trim(aircraft, op, gains.period_steps)
    radius = {name: max(abs(np.linalg.eigvals(A - B @ g))) for name, g in (
        ("open", np.zeros_like(gains.hold_gain)), ("at rest", gains.hold_gain), ("measured", measured.hold_gain))}
    assert radius["open"] > 1.0 and radius["at rest"] < 1.0 and radius["measured"] < 1.0
    # on the quasi-steady manifold (the circulations at their estimate) the folded gain is the full one
    S = tk.circulation_estimates(aircraft, A)
    z = np.random.default_rng(2).normal(size=len(gains.coordinates))
    z[columns] = 0.0
    on_manifold = z.copy()
    on_manifold[columns] = S @ z
    assert np.abs(S @ z).max() > 1e-2
    np.testing.assert_allclose(gains.hold_gain @ z, measured.hold_gain @ on_manifold, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match=r"circulations must be one of 'at_rest', 'measured', got 'estimated'"):
        tk.tracking_gains(aircraft, reference, circulations="estimated")


def test_a_gains_file_says_how_the_circulations_were_treated(level, tmp_path):
    """TrackingGains.circulations is the mode it was computed with, and a gains file keeps it (and
    the gains: the measured one acts on the circulations, the folded one does not)."""
    aircraft, _, reference, gains = level
    measured = tk.tracking_gains(aircraft, reference, circulations="measured")
    columns = _circulation_columns(gains)
    for original, mode in ((gains, "at_rest"), (measured, "measured")):
        assert original.circulations == mode
        loaded = tk.TrackingGains.load_npz(original.save_npz(tmp_path / f"{mode}.npz"), aircraft)
        assert loaded.circulations == mode
        np.testing.assert_array_equal(loaded.hold_gain, original.hold_gain)
    assert np.all(gains.hold_gain[:, columns] == 0.0) and np.abs(measured.hold_gain[:, columns]).max() > 1e-2


def test_the_circulation_estimates_are_the_derivatives_of_the_circulations_at_rest(level):
    """S z (the fixed point of the period map's circulation block, m = 1) equals the change of the
    circulations at rest (p0_of_interval: the steady lifting line's solve, another Function) when
    the state moves by z in the chart and the memory's controls by theirs (central differences)."""
    aircraft, op, reference, gains = level
    layout, m = aircraft.state_layout, gains.period_steps
    A, _ = tk.linearise_along(aircraft, reference.states, reference.controls, m)
    S = tk.circulation_estimates(aircraft, A)
    assert S.shape == (reference.steps // m, layout.n_gamma, len(gains.coordinates))
    n_xi = len(tk.tracked_names(aircraft))
    E = tk.chart_selection(aircraft)
    rng = np.random.default_rng(4)
    z = rng.normal(size=len(gains.coordinates)) * 1e-2
    z[_circulation_columns(gains)] = 0.0
    memory = dict(zip(tk.memory_names(), z[n_xi:]))
    start = layout.gamma.start - layout.gk.start
    x_ref, c = reference.states[0], op.control

    def rest(scale):
        x = np.array(from_chart(ca.DM(E @ (scale * z[:n_xi])), ca.DM(x_ref), layout.n_gk)).ravel()
        node = c.copy()
        for name in tk.memory_names()[:9]:          # c[k]: the deviation at t_j; m = 1: t_j - h is c[k-1]'s
            node[CONTROLS.index(name[5:])] += scale * memory[name]
        before = c.copy()
        for name in tk.memory_names()[9:18]:
            before[CONTROLS.index(name[7:])] += scale * memory[name]
        rate_names = [f"{n[5:]}_rate" for n in tk.memory_names()[3:9]]
        for name, rate in zip(rate_names, tk.memory_names()[3:9]):
            angle = rate[5:]
            node[CONTROLS.index(name)] += scale * (memory[rate] - memory[f"c[k-1]:{angle}"]) / H
            before[CONTROLS.index(name)] += scale * (memory[f"c[k-1]:{angle}"] - memory[f"c[k-2]:{angle}"]) / H
        return np.array(aircraft.p0_of_interval(x, before, node)).ravel()[start:start + layout.n_gamma]

    assert m == 1
    difference = (rest(1e-3) - rest(-1e-3)) / 2e-3
    estimate = S[0] @ z
    assert np.abs(estimate).max() > 1e-3
    np.testing.assert_allclose(estimate, difference, rtol=0, atol=1e-6 * np.abs(estimate).max() + 1e-9)


def test_the_closed_loop_holds_the_level_trim_from_an_offset_start_in_an_updraft(level):
    aircraft, op, reference, gains = level
    layout = aircraft.state_layout
    x0 = reference.states[0].copy()
    x0[layout.v] *= 16.0 / 15.0
    x0[layout.omega] = (0.2, 0.3, -0.2)
    n = 300
    wind = np.zeros((n + 1, 3))
    wind[20:40, 2] = -1.0                                   # 0.2 s of 1 m/s updraft (NED: up is -down)
    closed = sim.rollout_aircraft(aircraft, x0, None, n, controller=gains.controller(aircraft), wind=wind)
    opened = sim.rollout_aircraft(aircraft, x0, np.tile(op.control, (n + 3, 1)), n, wind=wind)
    errors = {name: _attitude_error_deg(flight.states, op.state, layout.n_gk)
              for name, flight in (("closed", closed), ("open", opened))}
    assert errors["open"] > 1.0
    assert errors["closed"] < 0.1 * errors["open"]
    final = {name: abs(float(to_chart(flight.states[-1], op.state, layout.n_gk)[2]))
             for name, flight in (("closed", closed), ("open", opened))}   # altitude deviation (m)
    assert final["closed"] < 0.5 * final["open"]


def _strip_theory_design(path, twin) -> None:
    """A 1 s pull-up of the strip-theory ``twin`` saved as a design file (10 intervals of 10 steps)."""
    op = trim(twin, 15.0)
    N, M = 10, 10
    times = H * M * np.arange(N + 1)
    nodes = np.tile(op.control, (N + 1, 1))
    nodes[2:5, CONTROLS.elevator] -= 0.08
    schedule = ControlSchedule.from_node_controls(times, nodes, "hermite")
    controls = node_controls(schedule, N * M, H)
    flight = sim.rollout_aircraft(twin, op.state, controls, N * M)
    np.savez(path, states=flight.states, controls=controls, h=H, n_intervals=N, steps_per_interval=M,
             strips=np.array((6, 4, 2)))


def test_a_strip_theory_design_is_tracked_on_the_lifting_line_aircraft_closer_than_open_loop(level, tmp_path):
    aircraft = level[0]
    layout = aircraft.state_layout
    twin = build_aircraft(BASE, aero="quasistatic", h=H)
    path = tmp_path / "strip_theory.npz"
    _strip_theory_design(path, twin)
    reference = tk.design_reference(aircraft, path)
    design = tk.load_design(twin, path)
    shared = [layout.index(name) for name in twin.state_layout.names]
    np.testing.assert_array_equal(reference.states[:, shared], design.states)
    K, C = reference.steps, reference.controls
    rest = np.array(aircraft.p0_of_interval.map(K + 1)(reference.states.T, C[:-2].T, C[1:-1].T)).T
    np.testing.assert_array_equal(reference.states[:, layout.gamma], rest[:, -layout.n_gamma:])
    assert np.all(reference.states[:, layout.gamma][:, :12] > 0.1)           # the wings lift
    gains = tk.gains_from_file(aircraft, path)
    np.testing.assert_array_equal(gains.reference_states, reference.states)
    x0 = reference.states[0]
    closed = sim.rollout_aircraft(aircraft, x0, None, K, controller=gains.controller(aircraft))
    opened = sim.rollout_aircraft(aircraft, x0, C, K)
    end = {name: np.abs(to_chart(flight.states[-1], reference.states[-1], layout.n_gk)[2:9])
           for name, flight in (("closed", closed), ("open", opened))}  # altitude, attitude, airspeed, alpha, beta
    assert end["open"][0] > 0.2 and np.degrees(end["open"][1:4]).max() > 1.0
    assert end["closed"][0] < 0.5 * end["open"][0]
    assert np.degrees(end["closed"][1:4]).max() < 0.5 * np.degrees(end["open"][1:4]).max()


def test_a_lagged_gk_drive_is_tracked_with_its_lagged_angles_in_the_chart():
    """The lagged drive's angles (``lag:`` group) are chart coordinates like p: the gains are finite,
    the hold's closed loop is stable and holds the trim from an offset start far closer than open loop."""
    wing = dataclasses.replace(BASE.wing, aerofoil=BASE.wing.aerofoil.replace(gk_drive="lag"))
    aircraft = build_aircraft(BASE.replace(wing=wing), aero="gk", h=H)
    layout = aircraft.state_layout
    assert layout.n_lag == 12
    op = trim(aircraft, 15.0)
    reference = tk.reference_from_schedule(aircraft, op.state, ControlSchedule.constant(op.control), 1.0)
    gains = tk.tracking_gains(aircraft, reference)
    assert sum(name.startswith("lag:") for name in gains.coordinates) == 12
    assert np.all(np.isfinite(gains.gains))
    A, B = tk.linearise_trim(aircraft, op, gains.period_steps)
    assert max(abs(np.linalg.eigvals(A - B @ gains.hold_gain))) < 1.0
    x0 = reference.states[0].copy()
    x0[layout.v] *= 16.0 / 15.0
    x0[layout.omega] = (0.2, 0.3, -0.2)
    n = reference.steps
    closed = sim.rollout_aircraft(aircraft, x0, None, n, controller=gains.controller(aircraft))
    opened = sim.rollout_aircraft(aircraft, x0, reference.controls, n)
    errors = {name: _attitude_error_deg(flight.states, op.state, layout.n_gk)
              for name, flight in (("closed", closed), ("open", opened))}
    assert errors["open"] > 1.0 and errors["closed"] < 0.2 * errors["open"]   # measured 0.25 against 2.16 deg
