"""The multistart of the cobra (gkflight.ocp.multistart) on a small cobra: 2 + 1 + 1 strips,
h = 20 ms, N = 10 x M = 5 (1 s), 45 deg at 0.4 s.  This problem has at least three local optima
from these starts (objective 2.0238 from the trim rollout, 0.29605 from the perturbed rollout of
seed 4, 4.1514 from that of seed 2), so the minimum over the starts is neither the first start's
nor the last's."""
from __future__ import annotations

import json
import re
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.ocp.cobra import CobraSpec
from gkflight.ocp.multistart import (CobraBuild, MultistartResult, NamedStart, Optimum, default_starts,
                                     distinct_optima, gk_multistart, multistart,
                                     perturbed_rollout, write_optima)
from gkflight.ocp.strategy import Strategy
from tests.helpers.cobra import check_design

SMALL = CobraSpec(horizon_s=1.0, h=0.02, steps_per_interval=5, pitch_target_deg=45.0, pitch_time_s=0.4)
BUILD = CobraBuild(str(DEFAULT_AIRCRAFT), (2, 1, 1), "quasistatic", SMALL)
STARTS = (NamedStart("trim rollout, 30 quasi-Newton", quasi_newton_iter=30),
          NamedStart("seed 4", "perturbed", 30, seed=4, perturbation=0.3),
          NamedStart("seed 2", "perturbed", 30, seed=2, perturbation=0.3))


def _comparable(optimum) -> tuple:
    """An optimum without its timings (which vary from run to run)."""
    o = optimum.as_dict()
    return tuple((k, v) for k, v in o.items() if not k.endswith("time_s"))


@pytest.fixture(scope="module")
def problem():
    return BUILD()


@pytest.fixture(scope="module")
def serial(problem) -> MultistartResult:
    return multistart(problem, STARTS)


def test_multistart_returns_the_minimum_over_its_starts(serial, problem):
    objectives = [o.objective for o in serial.optima]
    assert [o.start for o in serial.optima] == [s.name for s in STARTS]
    assert all(o.converged and o.status == "Solve_Succeeded" for o in serial.optima)
    assert serial.best == int(np.argmin(objectives))
    assert serial.best_optimum.objective == min(objectives)
    # distinct optima were reached, and the best is not the trim rollout's
    assert max(objectives) > 2 * min(objectives)
    assert serial.best != 0 and serial.best != len(objectives) - 1
    assert serial.best_solution.objective == serial.best_optimum.objective
    check_design(problem, serial.best_solution, SMALL)   # the best meets every requirement of the spec
    for o in serial.optima:
        assert o.max_defect < 1e-9 and o.max_violation < 1e-8 and o.iterations > 0


def test_optima_are_json_records_with_the_start(serial, problem, tmp_path):
    path = write_optima(tmp_path / "best.json", serial, problem)
    data = json.loads(path.read_text())
    assert [row["start"] for row in data["optima"]] == [s.name for s in STARTS]
    assert data["best_start"] == serial.best_optimum.start
    assert data["best_objective"] == serial.best_optimum.objective
    assert {"objective", "status", "converged", "iterations", "wall_time_s", "max_defect"} <= set(data["optima"][0])
    with np.load(path.with_suffix(".npz")) as saved:
        assert np.array_equal(saved["w"], serial.best_solution.y * problem.transcription.nominal)
    # the saved best as the previous design: warm-started, it stays at that optimum
    again = multistart(problem, (NamedStart("previous", "file", path=str(path.with_suffix(".npz"))),))
    assert again.optima[0].converged and again.optima[0].iterations < 20
    assert abs(again.optima[0].objective - serial.best_optimum.objective) < 1e-6 * serial.best_optimum.objective


def test_unconverged_starts_are_marked_and_never_the_best(problem):
    result = multistart(problem, STARTS[:2], Strategy(max_iter=3))
    assert [o.status for o in result.optima] == ["Maximum_Iterations_Exceeded"] * 2
    assert not any(o.converged for o in result.optima)
    assert result.best is None and result.best_solution is None
    assert result.as_dict()["best_start"] is None


def test_perturbed_rollout_is_deterministic_for_a_seed(problem):
    a, b, c = (perturbed_rollout(problem, seed, 0.3) for seed in (4, 4, 5))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    trim = problem.initial_guess()
    assert np.all(np.isfinite(a)) and not np.array_equal(a, trim)
    ms = problem.transcription
    n_states = ms.n_w - ms.n_coefficients
    assert np.all(a[n_states:] >= ms.lbw[n_states:]) and np.all(a[n_states:] <= ms.ubw[n_states:])
    # the states are the rollout of the perturbed controls from the trim start
    assert np.array_equal(a[:ms.model.n_x], trim[:ms.model.n_x])


def test_thread_pool_gives_the_serial_optima(problem, serial):
    """Two threads, each with its own build: the same optima, bit for bit, as the serial run (and
    as a second run with the same seeds: deterministic).  A built problem is refused with an
    executor (sharing one transcription across threads gives NaNs)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        with pytest.raises(ValueError, match="builder"):
            multistart(problem, STARTS, executor=pool)
        threaded = multistart(BUILD, STARTS, executor=pool)
    assert [_comparable(o) for o in threaded.optima] == [_comparable(o) for o in serial.optima]
    assert threaded.best == serial.best


def test_process_pool_gives_the_serial_optima(serial, tmp_path, capfd):
    """Each process builds the problem from the picklable builder; the rows are scaled at the
    trim rollout in every process, so a start's optimum does not depend on where it ran or
    which starts ran before it there.  With ``log_dir`` each start's IPOPT log is its own file
    there, with its iterations, and nothing reaches the terminal."""
    starts = STARTS[1:]
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = multistart(BUILD, starts, executor=pool, log_dir=tmp_path)
    by_name = {o.start: _comparable(o) for o in serial.optima}
    assert [_comparable(o) for o in pooled.optima] == [by_name[s.name] for s in starts]
    captured = capfd.readouterr()
    assert "iter" not in captured.out and "Ipopt" not in captured.out + captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["solver_start0.log", "solver_start1.log"]
    for index, optimum in enumerate(pooled.optima):
        text = (tmp_path / f"solver_start{index}.log").read_text()
        # both phases of the start (quasi-Newton, exact Hessian) and the polish: IPOPT's tables, whose
        # iteration counts add up to the start's
        counts = re.findall(r"Number of Iterations\.+:\s*(\d+)", text)
        assert len(counts) >= 2 and sum(map(int, counts)) == optimum.iterations
    with pytest.raises(ValueError, match="not a folder"):
        multistart(BUILD, starts, log_dir=tmp_path / "missing")


def test_named_starts_are_checked():
    with pytest.raises(ValueError, match="seed"):
        NamedStart("x", "perturbed")
    with pytest.raises(ValueError, match="path"):
        NamedStart("x", "file")
    with pytest.raises(ValueError, match="guess"):
        NamedStart("x", "random")
    with pytest.raises(ValueError, match="history"):
        NamedStart("x", quasi_newton_iter=10, history=0)
    with pytest.raises(ValueError, match="unique"):
        multistart(None, (NamedStart("x"), NamedStart("x")))
    names = [s.name for s in default_starts("previous.npz")]
    assert len(set(names)) == len(names) == 10


def _optimum(name, objective, converged=True):
    return Optimum(name, "Solve_Succeeded" if converged else "Maximum_Iterations_Exceeded", converged, objective,
                   10, 1.0, 1.0, 1e-12, 1e-12)


def test_distinct_optima_are_the_best_converged_once_each():
    """Best first; an objective within rel_tol of a better one's is the same optimum; unconverged
    starts and starts without a kept solution are never chosen; at most ``count``."""
    optima = (_optimum("a", 2.0), _optimum("b", 0.5), _optimum("c", 0.5 * (1 + 1e-9)), _optimum("d", 0.1, False),
              _optimum("e", 1.0), _optimum("f", 0.2))
    solutions = ("sa", "sb", "sc", "sd", "se", None)
    result = MultistartResult(optima, 1, "sb", 0.0, solutions)
    assert distinct_optima(result, 10) == (1, 4, 0)
    assert distinct_optima(result, 2) == (1, 4)
    assert distinct_optima(result, 10, rel_tol=1e-12) == (1, 2, 4, 0)
    assert distinct_optima(MultistartResult(optima, 1, "sb"), 3) == ()   # no solutions kept


def test_multistart_keeps_every_start_solution(serial):
    assert len(serial.solutions) == len(STARTS)
    for optimum, solution in zip(serial.optima, serial.solutions):
        assert solution.objective == optimum.objective


@pytest.fixture(scope="module")
def gk_problem():
    return CobraBuild(str(DEFAULT_AIRCRAFT), (2, 1, 1), "gk", SMALL)()


def test_gk_multistart_starts_from_each_distinct_quasistatic_optimum(serial, gk_problem):
    """A GK path from each of the two best quasistatic optima (0.296 from seed 4, then 2.02 from
    the trim rollout), the best GK optimum kept (on this small problem both reach 0.85606); a
    path runs alone on a fresh problem exactly as after the other (the rows are scaled at the
    trim rollout before the first path, not at the first path's start)."""
    strategy = Strategy(continuation_strips=None)
    result, outcomes = gk_multistart(gk_problem, serial, strategy, count=2)
    order = distinct_optima(serial, 2)
    assert [serial.optima[i].start for i in order] == ["seed 4", "trim rollout, 30 quasi-Newton"]
    assert len(result.optima) == len(outcomes) == 2
    for optimum, i in zip(result.optima, order):
        assert optimum.start.startswith(f"quasistatic optimum of {serial.optima[i].start!r}")
        assert optimum.converged and optimum.max_defect < 1e-9
    objectives = [o.objective for o in result.optima]
    assert result.best == int(np.argmin(objectives)) and result.best_solution.objective == min(objectives)
    check_design(gk_problem, result.best_solution, SMALL)
    second = order[1]
    alone = MultistartResult((serial.optima[second],), 0, serial.solutions[second], 0.0, (serial.solutions[second],))
    again, _ = gk_multistart(CobraBuild(str(DEFAULT_AIRCRAFT), (2, 1, 1), "gk", SMALL)(), alone, strategy, count=1)
    assert again.optima[0].iterations == result.optima[1].iterations
    assert again.optima[0].objective == pytest.approx(objectives[1], rel=1e-12)
    with pytest.raises(ValueError, match="no converged optimum"):
        gk_multistart(gk_problem, MultistartResult(serial.optima, serial.best, serial.best_solution), strategy)
