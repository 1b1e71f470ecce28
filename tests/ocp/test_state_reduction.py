"""The carried state of symmetric flight (ocp.state_reduction): one aerodynamic state (GK p,
unsteady lifting line's Gamma) of each mirror pair, the duplicates rebuilt from their images, the
fin's odd circulations 0.  On the reduced GK aircraft (4 + 4 wing, 2 tail,
2 fin strips) and the shipped 12-strip GK design's problem (the trimmed finish): the state count
per node drops by the 5 duplicates exactly; at a symmetric point the NLP's objective and every
remaining row equal those of the layout that carried every p (1e-12), and each dropped row equals
its image's; the shipped design (saved with every p) maps onto the new layout and re-converges
primal-dual in a few iterations to its objective.
"""
import casadi as ca
import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import CONTROLS, Aircraft, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp.cobra import CobraSpec, build_cobra
from gkflight.ocp.state_reduction import (carried_states, embed_states, fold_matrix, odd_states, saved_layout,
                                          separation_mirrors, state_embedding, state_sources)
from gkflight.ocp.trim import level_flight_start

pytestmark = pytest.mark.skipif(not hasattr(Aircraft, "parametric"), reason="the GK cobra needs the parametric step")

#: the problem of the shipped GK design (cases/cobra/gk_solution.json: 12 strips, the trimmed finish)
SPEC = CobraSpec(h=0.01, steps_per_interval=10, terminal="trim", trim_speed_band_m_s=(13.0, 17.0))


@pytest.fixture(scope="module")
def aircraft():
    return build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2), aero="gk", h=SPEC.h)


@pytest.fixture(scope="module")
def problems(aircraft):
    """(the layout that carried every p, today's)."""
    return build_cobra(aircraft, SPEC, mirror=False), build_cobra(aircraft, SPEC)


def test_mirror_duplicates_are_the_right_wing_and_the_tails_starboard_half(aircraft):
    layout = aircraft.state_layout
    names = layout.names
    mirrors = {names[i]: names[j] for i, j in separation_mirrors(layout).items()}
    assert mirrors == {**{f"p:right_wing[{i}]": f"p:left_wing[{i}]" for i in range(4)},
                       "p:horizontal_tail[1]": "p:horizontal_tail[0]"}
    kept = carried_states(layout, lateral=False)
    assert len(kept) == 7 + 12 - 5 and len(carried_states(layout, lateral=False, mirror=False)) == 7 + 12
    assert carried_states(layout, lateral=True) == tuple(range(layout.size))     # asymmetric: every state
    x = np.arange(1.0, len(kept) + 1)
    full = np.array(ca.evalf(state_embedding(layout, kept)(ca.DM(x)))).ravel()
    np.testing.assert_array_equal(full, embed_states(layout, kept, x)[0])
    for name in ("r_east", "q1", "q3", "v_east", "omega_x", "omega_z"):
        assert full[layout.index(name)] == 0 and state_sources(layout, kept)[layout.index(name)] is None
    for duplicate, image in mirrors.items():
        assert full[layout.index(duplicate)] == full[layout.index(image)] != 0
    np.testing.assert_array_equal(full[list(kept)], x)
    for n in (len(kept), 7 + 12, layout.size):
        assert len(saved_layout(layout, n)) == n
    assert saved_layout(layout, 15) is None
    fold = fold_matrix(layout, carried_states(layout, lateral=False, mirror=False), kept)
    assert fold.shape == (14, 19) and fold.sum() == 19 and np.all(fold.sum(axis=1) >= 1)


def _nlp_values(problem, w, scale):
    """(objective, {row name: value}) of the unscaled NLP at w."""
    ms = problem.transcription
    ms.reset_constraint_scaling()
    _, functions, _, _, names = ms.nlp_problem()
    y = w / ms.nominal
    f = float(functions["grad_f"](y, [scale])[0])
    g = np.array(functions["jac_g"](y, [scale])[0]).ravel()
    return f, dict(zip(names, g))


def test_carried_layout_gives_the_same_nlp_at_a_symmetric_point(aircraft, problems):
    """Variables per node 19 -> 14 (n_w by 351 x 5); at a perturbed symmetric point (the trim
    rollout off the dynamics; the old layout's duplicates copied from their images) and delay
    scale 0.7, the objective and every row of the new NLP equal the old one's (1e-12); every row
    the new one drops is a mirror duplicate's and equals its image's row (the mirror symmetry)."""
    old, new = problems
    layout, K = aircraft.state_layout, new.transcription.K
    assert (old.transcription.model.n_x, new.transcription.model.n_x) == (19, 14)
    assert old.transcription.n_w - new.transcription.n_w == (K + 1) * 5
    w = new.initial_guess()
    rng = np.random.default_rng(3)
    w = w * (1 + 0.02 * rng.standard_normal(w.size)) + 1e-3 * rng.standard_normal(w.size)
    n_new, n_old = (K + 1) * 14, (K + 1) * 19
    full = embed_states(layout, new.kept_states, w[:n_new].reshape(K + 1, 14))
    w_old = np.concatenate([full[:, list(old.kept_states)].ravel(), w[n_new:]])
    assert w_old.size == n_old + new.transcription.n_coefficients
    np.testing.assert_array_equal(new.full_states(w_old[:n_old].reshape(K + 1, 19)), full)   # a saved design's states
    np.testing.assert_array_equal(old.full_states(w_old[:n_old].reshape(K + 1, 19)), full)
    f_old, g_old = _nlp_values(old, w_old, 0.7)
    f_new, g_new = _nlp_values(new, w, 0.7)
    assert f_new == pytest.approx(f_old, rel=1e-12, abs=0)
    assert set(g_new) <= set(g_old)
    scale = max(1.0, max(abs(v) for v in g_old.values()))
    for name, value in g_new.items():
        assert abs(value - g_old[name]) <= 1e-12 * scale, name
    dropped = set(g_old) - set(g_new)
    mirrors = {layout.names[i]: layout.names[j] for i, j in separation_mirrors(layout).items()}
    assert len(dropped) == 5 * K + 5                   # the duplicates' defect rows and fixed-point rows
    for name in dropped:
        head, state = name.rsplit(".p:", 1)
        image = f"{head}.{mirrors['p:' + state]}"
        assert abs(g_old[name] - g_old[image]) <= 1e-12 * max(1.0, abs(g_old[image])), name
    assert max(abs(g_old[name]) for name in dropped) > 1e-4       # off the dynamics: a real comparison


@pytest.mark.slow
def test_shipped_design_saved_with_every_p_reconverges_on_the_carried_layout(problems, tmp_path):
    """cases/cobra/gk_solution.npz (19 states a node) loads onto the 14-state layout with its
    multipliers (a duplicate's added to its image's, the fin's p fixed-point rows, which the
    problem now leaves out, dropped) and re-converges primal-dual in at most 4 iterations to its
    objective (1e-8 relative; 2 iterations with the fin's rows: without those dependent rows IPOPT's
    first step from the same KKT residual, 0.30, is 1.6e-3 instead of 4e-7); saved in the new layout, the design file is the
    a design file to track as the shipped one is (load_design: its states pass the step check with
    the duplicates rebuilt, and the flight of its controls is its states to 1e-8)."""
    from gkflight.cases.studies.cobra import SHIPPED_GK_SOLUTION
    from gkflight.ocp.design_reference import load_design
    from gkflight.ocp.strategy import load_warm_start, save_solution
    with np.load(SHIPPED_GK_SOLUTION) as data:
        assert data["states"].shape[1] == 19
    _, new = problems
    new.transcription.reset_constraint_scaling()
    w, lam_x, lam_g = load_warm_start(SHIPPED_GK_SOLUTION, new)
    assert w.size == new.transcription.n_w and lam_x is not None and lam_g is not None
    solution = new.solve(w, lam_x=lam_x, lam_g=lam_g, warm_start=True)
    assert solution.status == "Solve_Succeeded" and solution.iterations <= 4, solution.iterations
    assert solution.objective == pytest.approx(0.07016527919827865, rel=1e-8)      # gk_solution.json best_objective
    saved = save_solution(tmp_path / "carried.npz", new, solution)
    with np.load(saved) as data:
        assert data["states"].shape[1] == 14
    for path, states in ((SHIPPED_GK_SOLUTION, np.load(SHIPPED_GK_SOLUTION)["states"]), (saved, solution.states)):
        reference = load_design(new.aircraft, path)       # its states pass the step check, duplicates rebuilt
        assert reference.states.shape == (351, new.aircraft.state_layout.size)
        assert np.abs(reference.states - new.full_states(states)).max() <= 1e-8, path


@pytest.fixture(scope="module")
def unsteady():
    """The reduced GK aircraft with the unsteady lifting line (13 circulations in its state)."""
    config = load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2).replace(induced="unsteady-lifting-line")
    return build_aircraft(config, aero="gk", h=SPEC.h)


def test_the_mirror_reduction_of_the_circulations_is_exact(unsteady):
    """One circulation of each mirror pair is carried (the right wing's Gamma is the left wing's, the
    tail's starboard half its port half), the carry-through's (even) too, and the fin's (odd: its
    Gamma flips sign in the mirror) none: 20 states a node.  At a symmetric point off the dynamics
    (wings swept, dihedral, incidence and their rates moving), every row of the aircraft's defect
    the reduction drops is its image's row (duplicates) or 0 (lateral and odd states) to 1e-12 of
    the largest, so the carried rows vanish exactly when the whole defect does; and the step keeps a
    symmetric state symmetric (duplicates equal to their images, lateral states and the fin's Gamma
    0, 1e-12)."""
    layout = unsteady.state_layout
    names = layout.names
    mirrors = {names[i]: names[j] for i, j in separation_mirrors(layout).items()}
    assert {k: v for k, v in mirrors.items() if k.startswith("gamma:")} == {
        **{f"gamma:right_wing[{i}]": f"gamma:left_wing[{i}]" for i in range(4)},
        "gamma:horizontal_tail[1]": "gamma:horizontal_tail[0]"}
    assert [names[i] for i in odd_states(layout)] == ["gamma:vertical_tail[0]", "gamma:vertical_tail[1]"]
    kept = carried_states(layout, lateral=False)
    assert [names[i] for i in kept if names[i].startswith("gamma:")] == [
        *(f"gamma:left_wing[{i}]" for i in range(4)), "gamma:horizontal_tail[0]", "gamma:carry_through[0]"]
    assert len(kept) == 7 + 7 + 6 and saved_layout(layout, len(kept)) == kept
    zero = [layout.index(name) for name in ("r_east", "q1", "q3", "v_east", "omega_x", "omega_z")] + list(
        odd_states(layout))
    assert all(state_sources(layout, kept)[i] is None for i in zero)

    x0, _ = level_flight_start(unsteady, 15.0)
    c = CONTROLS.symmetric(throttle=0.3, elevator=-0.05, sweep=0.2, dihedral=0.1, incidence=0.05,
                           sweep_rate=0.5, dihedral_rate=-0.3, incidence_rate=0.4)
    rng = np.random.default_rng(5)
    x, x_next = (x0[list(kept)] * (1 + 0.05 * rng.standard_normal(len(kept))) for _ in range(2))
    full, full_next = embed_states(layout, kept, np.vstack([x, x_next]))
    defect = np.array(unsteady.defect(full, full_next, c, c, c)).ravel()
    scale = np.abs(defect).max()
    assert np.abs(defect[list(kept)]).max() > 1e-3                     # off the dynamics: a real comparison
    for duplicate, image in separation_mirrors(layout).items():
        assert abs(defect[duplicate] - defect[image]) <= 1e-12 * scale, names[duplicate]
    assert np.abs(defect[zero]).max() <= 1e-12 * scale

    stepped = np.array(unsteady.step(full, c, c, c)[0]).ravel()
    assert np.abs(stepped[layout.gamma]).max() > 0.1
    for duplicate, image in separation_mirrors(layout).items():
        assert abs(stepped[duplicate] - stepped[image]) <= 1e-12, names[duplicate]
    assert np.abs(stepped[zero]).max() <= 1e-12
    np.testing.assert_allclose(embed_states(layout, kept, stepped[list(kept)])[0], stepped, rtol=0, atol=1e-12)
