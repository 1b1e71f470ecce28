"""The faster derivative kernels and solve strategy give the old answers.

* Kernels (ocp.kernels): the thread map gives the serial map's derivatives bitwise; the merged
  common subexpressions of unsplit kernels (``SX_OPTIONS``) the unmerged kernels' to round-off,
  in fewer instructions; a compiled kernel loaded from the cache equals the freshly built SX kernel, one
  library serves every horizon of the same stage function and another stage function gets its own.
* On a reduced quasistatic cobra (tests/helpers/cobra.py): today's kernels (unmerged, serial)
  and the new ones (merged, on two threads) reach the same solution; from the trim rollout the
  default strategy (quasi-Newton, then the exact Hessian) converges to an optimum at least as
  good as the exact Hessian alone.
"""
import casadi as ca
import numpy as np
import pytest

import gkflight.ocp.kernels as kernels
from gkflight.ocp.cobra import CobraSpec, build_cobra
from gkflight.ocp.strategy import Start, Strategy, solve_from_start
from gkflight.ocp.transcription import ControlChannel, MultipleShooting, StepModel
from tests.helpers.cobra import check_design, reduced_quasistatic_aircraft

#: a short cobra: 1 s, h = 20 ms, N = 10 x M = 5, 45 deg at 0.4 s
SHORT = CobraSpec(horizon_s=1.0, h=0.02, steps_per_interval=5, pitch_target_deg=45.0, pitch_time_s=0.4)
#: the cobra's own spec (3.5 s, h = 10 ms, N = 35 x M = 10, 90 deg at 1.2 s)
COBRA = CobraSpec(h=0.01, steps_per_interval=10)


def small_model(h=0.05):
    """A nonlinear 3-state step residual with controls at three nodes."""
    x, xn = ca.SX.sym("x", 3), ca.SX.sym("x_next", 3)
    cs = [ca.SX.sym(n, 1) for n in ("cp", "c", "cn")]
    res = ca.vertcat(xn[0] - x[0] - h * xn[1], xn[1] - x[1] - h * (ca.sin(xn[0]) * xn[2] + cs[1][0] ** 2),
                     xn[2] - x[2] - h * ca.cos(x[1] * xn[2]) * cs[2][0] * ca.exp(ca.sin(xn[0]) * xn[2]))
    return StepModel(3, 1, h, residual=ca.Function("R", [x, xn, *cs], [res]))


def small_transcription(model, N=4, M=3, **options):
    return MultipleShooting(model, [ControlChannel("u", (0,))], [0.0], N, M, x_initial=[0.1, 0.2, 0.3],
                            objective=lambda v: ca.sumsqr(v.state(N * M)), **options)


def derivatives(ms, seed=2):
    """jac_g and hess_lag non-zeros at a random point with random multipliers."""
    y = np.random.default_rng(seed).normal(size=ms.n_w)
    ms.scale_constraints(y)
    _, functions, _, _, _ = ms.nlp_problem()
    lam = np.random.default_rng(seed + 1).standard_normal(functions["jac_g"].size1_out(0))
    return (np.array(functions["jac_g"](y, [])[1].nonzeros()),
            np.array(functions["hess_lag"](y, [], 0.5, lam).nonzeros()))


def test_thread_map_gives_the_serial_derivatives_bitwise(monkeypatch):
    values = []
    for threads in ("1", "2"):
        monkeypatch.setenv("GKFLIGHT_KERNEL_THREADS", threads)
        ms = small_transcription(small_model(), kernel_blocks=2)
        assert ms.groups[0].threads == int(threads)
        values.append(derivatives(ms))
    for a, b in zip(*values):
        assert np.abs(a).max() > 0
        np.testing.assert_array_equal(a, b)


def test_merged_subexpressions_give_the_same_derivatives_in_fewer_instructions(monkeypatch):
    merged = small_transcription(small_model())
    monkeypatch.setattr(kernels, "SX_OPTIONS", {})
    plain = small_transcription(small_model())
    assert merged.groups[0].kernel_sizes["hessian_blocks"][0] < plain.groups[0].kernel_sizes["hessian_blocks"][0]
    for a, b in zip(derivatives(plain), derivatives(merged)):
        assert np.abs(a).max() > 0
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-14 * np.abs(a).max())


def test_cached_kernels_equal_fresh_ones_and_serve_every_horizon(tmp_path, monkeypatch):
    """compile_kernels with blocks: the library loaded from the cache gives the SX kernels'
    derivatives; the same stage function over another horizon (N) loads the same library (the
    cache key is the stage kernels, not their map); another step (h) compiles its own."""
    monkeypatch.setenv("GKFLIGHT_CACHE", str(tmp_path))
    monkeypatch.setenv("GKFLIGHT_COMPILE_JOBS", "1")
    first = small_transcription(small_model(), N=4, kernel_blocks=3, compile_kernels=True)
    assert first.compile_time_s > 0 and len(list(tmp_path.glob("dynamics_kernels_*.so"))) == 1
    for N in (4, 6):
        cached = small_transcription(small_model(), N=N, kernel_blocks=3, compile_kernels=True)
        pieces = cached.groups[0].jacobian_pieces + cached.groups[0].hessian_pieces
        assert all(p.stage.class_name() == "External" for p in pieces)
        assert len(list(tmp_path.glob("dynamics_kernels_*.so"))) == 1
        fresh = small_transcription(small_model(), N=N, kernel_blocks=3)
        for a, b in zip(derivatives(fresh), derivatives(cached)):
            assert np.abs(a).max() > 0
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-14 * np.abs(a).max())
    small_transcription(small_model(h=0.04), N=4, kernel_blocks=3, compile_kernels=True)
    assert len(list(tmp_path.glob("dynamics_kernels_*.so"))) == 2


@pytest.fixture(scope="module")
def short_aircraft():
    return reduced_quasistatic_aircraft(SHORT.h)


def test_new_kernels_reach_the_old_solution_on_a_reduced_cobra(short_aircraft):
    """Today's kernels (unmerged, serial map) and the new ones (merged, two threads): from the
    trim rollout by the exact Hessian, the same optimum to the solver's tolerance (their
    round-off differs, so IPOPT's iterates do after some iterations: 45 against 39 measured)."""
    runs = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(kernels, "SX_OPTIONS", {})
        patch.setenv("GKFLIGHT_KERNEL_THREADS", "1")
        old = build_cobra(short_aircraft, SHORT)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("GKFLIGHT_KERNEL_THREADS", "2")
        new = build_cobra(short_aircraft, SHORT)
    sizes = [problem.transcription.groups[0].kernel_sizes["hessian_blocks"] for problem in (old, new)]
    assert sizes[1][0] < sizes[0][0]
    for problem in (old, new):
        runs.append(problem.solve())
    assert runs[0].status == runs[1].status == "Solve_Succeeded"
    assert abs(runs[1].objective - runs[0].objective) <= 1e-9 * abs(runs[0].objective)
    scale = np.abs(runs[0].y).max()
    np.testing.assert_allclose(runs[1].y, runs[0].y, rtol=0, atol=1e-6 * scale)


@pytest.mark.slow
def test_default_strategy_from_the_rollout_is_two_phase_and_at_least_as_good():
    """Strategy() on the reduced cobra (4 + 2 + 2 strips, the cobra's spec): from the trim rollout,
    quasi-Newton then the exact Hessian (two IPOPT runs), to a design meeting every requirement
    whose objective is at most the exact Hessian's alone (measured: 0.482 against 21.8).  Not so
    on every problem: on SHORT the two are within 0.05 %, either way with the quasi-Newton length."""
    problem = build_cobra(reduced_quasistatic_aircraft(COBRA.h), COBRA)
    assert Strategy().start_quasi_newton_iter(Start()) > 0
    assert Strategy().start_quasi_newton_iter(Start(w=problem.initial_guess())) == 0
    two_phase = solve_from_start(problem, Start(), Strategy())
    exact = solve_from_start(problem, Start(), Strategy(rollout_quasi_newton_iter=0))
    assert len(two_phase.phases) == 2 and exact.phases == ()
    check_design(problem, two_phase.solution, COBRA)
    check_design(problem, exact.solution, COBRA)
    assert two_phase.solution.objective <= exact.solution.objective * (1 + 1e-6)
