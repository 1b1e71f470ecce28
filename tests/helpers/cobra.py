"""Checks shared by the quasistatic and the GK cobra tests (test_cobra, test_cobra_gk, test_design,
test_cobra_unsteady, test_trimmed_finish, test_shipped_lifting_line_cobras): a design meets every
requirement, a flown design recovers, a trimmed design holds level, the reduced case file both fly,
and a spec's NLP is the cobra's."""
import math

import numpy as np

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.ocp.cobra import pitch_of
from gkflight.ocp.evaluation import design_metrics

def check_flown_cobra_recovers(case, schedule, aero, out) -> float:
    """``gkflight simulate --aero AERO`` flies ``schedule`` at 1 ms from its own trim: it passes
    85 deg and recovers (final pitch within 10 deg of trim, flight path above -10 deg).  Returns
    the flown maximum pitch (deg)."""
    from gkflight.cases.cli import main
    assert main(["simulate", "--aero", aero, "--aircraft", str(case), "--schedule", str(schedule),
                 "--duration", "3.5", "--step-ms", "1", "--out", str(out), "--quiet"]) == 0
    flown = np.load(out / "trajectory.npz")
    pitch = np.degrees(pitch_of(flown["q"]))
    v = flown["v_half"][-1]
    assert pitch.max() >= 85.0
    assert abs(pitch[-1] - pitch[0]) <= 10.0
    assert math.degrees(math.atan2(-v[2], v[0])) > -10.0
    return float(pitch.max())


def check_design(problem, solution, spec):
    assert solution.success and solution.status == "Solve_Succeeded", solution.nlp.message
    m = design_metrics(problem, solution)
    assert m["pitch_at_target_node_deg"] >= spec.pitch_target_deg - 1e-6
    assert abs(m["final_pitch_deg"] - m["trim_pitch_deg"]) <= spec.final_pitch_tol_deg + 1e-6
    assert abs(m["final_pitch_rate_rad_s"]) <= spec.final_pitch_rate_tol + 1e-8
    assert abs(m["final_flight_path_deg"]) <= spec.final_path_tol_deg + 1e-6
    assert abs(m["final_speed_m_s"] - spec.speed_m_s) <= spec.final_speed_tol_m_s + 1e-8
    assert m["max_abs_omega_rad_s"] <= spec.omega_max + 1e-8
    ms = problem.transcription
    w = solution.y * ms.nominal
    assert np.all(w >= ms.lbw - 1e-8) and np.all(w <= ms.ubw + 1e-8)
    C, aircraft = solution.controls, problem.aircraft
    limits = aircraft.config.wing.limits
    for i, joint in enumerate(("sweep", "dihedral", "incidence")):
        low, high = np.radians(limits.angle_limits_deg(joint))
        rate = math.radians(limits.rate_limit_deg_s(joint))
        assert np.all(C[:, 3 + i] >= low - 1e-8) and np.all(C[:, 3 + i] <= high + 1e-8)
        assert np.abs(C[:, 9 + i]).max() <= rate + 1e-8
    assert np.all((C[:, 0] >= -1e-9) & (C[:, 0] <= 1 + 1e-9))
    np.testing.assert_array_equal(C[:, 3:6], C[:, 6:9])            # symmetric wings
    return m


def reduced_quasistatic_aircraft(h: float = 0.01):
    """The default aircraft on 4 + 2 + 2 strips, quasistatic, at step ``h``: the reduced aircraft
    of the cobra, trimmed-finish, tracking and closed-loop tests."""
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.airframe import load_aircraft

    return build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="quasistatic", h=h)


def reduced_case_file(tmp_path):
    """The default case file with 4 + 4 wing, 2 tail and 2 fin strips (aerofoil paths absolute)."""
    text = DEFAULT_AIRCRAFT.read_text()
    folder = DEFAULT_AIRCRAFT.parent
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if key == "aerofoil_file":
            relative = line.split('"')[1]
            line = f'aerofoil_file = "{(folder / relative).resolve()}"'
        elif key == "strips":
            line = "strips = " + {"[wing]": "4", "[horizontal_tail]": "2", "[vertical_tail]": "2"}[section]
        elif line.startswith("["):
            section = line.split("#")[0].strip()
        lines.append(line)
    path = tmp_path / "reduced.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def assert_same_nlp(cobra, design):
    """The two problems have the same NLP: row names, variable bounds and scales, the trim rollout,
    the scaled row bounds, and bitwise the same objective gradient, Jacobian and Lagrangian Hessian
    at a point near it."""
    a, b = cobra.transcription, design.transcription
    _, fa, _, _, names_a = a.nlp_problem()
    _, fb, _, _, names_b = b.nlp_problem()
    assert names_a == names_b
    for name in ("lbw", "ubw", "nominal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    w0 = cobra.initial_guess()
    np.testing.assert_array_equal(w0, design.initial_guess())
    a.scale_constraints(w0 / a.nominal)
    b.scale_constraints(w0 / b.nominal)
    for bounds_a, bounds_b in zip(a.scaled_constraint_bounds(), b.scaled_constraint_bounds()):
        np.testing.assert_array_equal(bounds_a, bounds_b)
    rng = np.random.default_rng(0)
    y = w0 / a.nominal * (1 + 1e-3 * rng.standard_normal(a.n_w))
    lam = rng.standard_normal(len(names_a))
    for key, args in (("grad_f", (y, [])), ("jac_g", (y, [])), ("hess_lag", (y, [], 1.0, lam))):
        out_a, out_b = fa[key](*args), fb[key](*args)
        out_a, out_b = (out if isinstance(out, (list, tuple)) else [out] for out in (out_a, out_b))
        for value_a, value_b in zip(out_a, out_b):
            assert value_a.sparsity() == value_b.sparsity()
            np.testing.assert_array_equal(value_a.full(), value_b.full())
    a.reset_constraint_scaling()
    b.reset_constraint_scaling()


def fly_design_with_hold(config, path, aero: str, spec, closed: bool = False):
    """The trimmed design file ``path`` flown at 1 ms on ``config`` (model ``aero``): open loop
    with its last controls held for ``spec.hold_s``, and (``closed``) with the tracker's default
    gains (its hold: the level trim at the reference's final speed and wing angles).  Returns
    (the open-loop flight, {"open": hold numbers, "closed": ...}), the numbers against the
    design's final pitch."""
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.schedule import ControlSchedule
    from gkflight.ocp import tracking as tk
    from gkflight.ocp.evaluation import fly_with_hold, hold_numbers
    with np.load(path) as data:
        states, controls = data["states"], data["controls"]
        h, N, M = float(data["h"]), int(data["n_intervals"]), int(data["steps_per_interval"])
    aircraft = build_aircraft(config, aero=aero, h=1e-3)
    nodes = M * np.arange(N + 1)
    schedule = ControlSchedule.from_node_controls(h * nodes, controls[nodes + 1], "hermite", source=str(path))
    level = math.degrees(float(pitch_of(np.array([states[-1, 2], 0.0, states[-1, 3], 0.0]))))
    flight, failure = fly_with_hold(aircraft, schedule, spec)
    assert failure is None, failure
    out = {"open": hold_numbers(flight, spec.horizon_s, level)}
    if closed:
        reference = tk.load_design(aircraft, path, compile=True)
        gains = tk.tracking_gains(aircraft, reference)
        n = reference.steps + int(round(spec.hold_s / aircraft.h))
        tracked = sim.simulate(aircraft, reference.states[0], None, n * aircraft.h, compile=True,
                               controller=gains.controller(aircraft))
        out["closed"] = hold_numbers(tracked, spec.horizon_s, level)
    return flight, out


def replay_and_rest(aircraft, path):
    """(every step's states in the full layout, replay error, fixed-point residual) of the trimmed
    design file ``path`` on ``aircraft`` (its h): the simulator's flight of its schedule against
    its states (max |difference|), and max |step(x, c, c, c) - x - [h v, 0]| at its last node
    with the held controls, over every state."""
    from gkflight.ocp.design_reference import load_design
    from gkflight.ocp.evaluation import fixed_point_residual
    from gkflight.ocp.state_reduction import embed_states, saved_layout
    with np.load(path) as data:
        states, controls = data["states"], data["controls"]
        final = controls[int(data["n_intervals"]) * int(data["steps_per_interval"]) + 1]
    layout = aircraft.state_layout
    full = embed_states(layout, saved_layout(layout, states.shape[1]), states)
    replay = float(np.abs(load_design(aircraft, path, check=True).states - full).max())
    return full, replay, fixed_point_residual(aircraft, full[-1], final)
