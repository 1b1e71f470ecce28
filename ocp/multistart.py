"""A multistart of a cobra problem over named starts: every optimum it reached, and the best one.

The cobra NLP has many local optima (docs/ocp.md, "Multistart"): which one IPOPT reaches depends
on the start and on the solver path.  :func:`multistart` solves the same problem from each
:class:`NamedStart` and returns an :class:`Optimum` record of every run (objective, status,
iterations, solve and wall time, the start, largest defect) and the best converged one
(:class:`MultistartResult`).

Starts (:func:`default_starts`):

* the trim rollout, solved by the exact Hessian (the study's path);
* the trim rollout by :func:`~gkflight.ocp.strategy.solve_two_phase` with different
  limited-memory lengths (quasi-Newton iterations before the exact-Hessian phase) and histories
  (pairs kept): each can lead to another optimum;
* rollouts of the trim controls perturbed by seeded Gaussian noise (``perturbation`` times each
  coefficient's nominal scale, clipped into the bounds), solved in two phases;
* a previous design (a solution.npz), warm-started primal-dual.

Every run uses the same constraint-row scaling (at the trim rollout, set before any solve), so
a start's optimum does not depend on which starts ran before it in the same process: serial,
thread and process executors give identical optima.  ``executor``: anything with
``map(function, items) -> list`` in order (the campaign engine's Dask executor, a
``concurrent.futures`` pool); None runs serially.  With an executor pass a picklable builder of
the problem (:class:`CobraBuild`) instead of the built problem: each worker thread or process
builds it once (a transcription is not safe to share across threads).  ``log_dir``: each start's
IPOPT log in its own file there, ``solver_start<i>.log`` (a worker process does not share the
caller's open :func:`~gkflight.ocp.nlp.solver_log`).
"""
from __future__ import annotations

import math
import threading
import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .nlp import solver_log
from .strategy import (Start, Strategy, polish, save_solution, solve_from_start, solve_gk_design, solve_two_phase,
                       start_from_file)

__all__ = ["GUESSES", "CobraBuild", "MultistartResult", "MultistartTask", "NamedStart", "Optimum", "default_starts",
           "distinct_optima", "gk_multistart", "multistart", "perturbed_rollout", "solve_named_start", "write_optima"]

#: what a start's initial point is
GUESSES = ("rollout", "perturbed", "file")


@dataclass(frozen=True)
class NamedStart:
    """One start of the multistart: its ``name``, the initial point (``guess``, GUESSES: the trim
    rollout, a ``perturbation``-scaled rollout of ``seed``, or the design in ``path``) and the
    solve: the exact Hessian alone (``quasi_newton_iter`` 0) or ``solve_two_phase`` with that many
    limited-memory iterations (``history`` pairs) first."""

    name: str
    guess: str = "rollout"
    quasi_newton_iter: int = 0
    seed: int | None = None
    perturbation: float = 0.1
    path: str | None = None
    history: int = 20

    def __post_init__(self):
        if self.guess not in GUESSES:
            raise ValueError(f"start {self.name!r}: guess must be one of {GUESSES}, got {self.guess!r}")
        if self.guess == "perturbed" and self.seed is None:
            raise ValueError(f"start {self.name!r}: a perturbed rollout needs a seed")
        if self.guess == "file" and not self.path:
            raise ValueError(f"start {self.name!r}: a file start needs path")
        if self.quasi_newton_iter < 0 or self.history < 1 or not (math.isfinite(self.perturbation)
                                                                    and self.perturbation >= 0):
            raise ValueError(f"start {self.name!r}: quasi_newton_iter and perturbation must be >= 0, history >= 1")


def default_starts(previous=None, quasi_newton_iters=(100, 200, 600), histories=(5, 10, 50), seeds=(0, 1),
                   perturbation: float = 0.1, seed_quasi_newton_iter: int = 200) -> tuple:
    """The trim rollout (exact Hessian; two-phase with each of ``quasi_newton_iters`` at 20
    limited-memory pairs, and with ``seed_quasi_newton_iter`` at each of ``histories`` pairs),
    the perturbed rollouts of ``seeds`` (two-phase, ``seed_quasi_newton_iter``) and ``previous``
    (a solution.npz, warm-started; skipped when None)."""
    starts = [NamedStart("trim rollout, exact Hessian")]
    starts += [NamedStart(f"trim rollout, {n} quasi-Newton then exact Hessian", quasi_newton_iter=int(n))
               for n in quasi_newton_iters]
    starts += [NamedStart(f"trim rollout, {seed_quasi_newton_iter} quasi-Newton (history {h}) then exact Hessian",
                          quasi_newton_iter=int(seed_quasi_newton_iter), history=int(h)) for h in histories]
    starts += [NamedStart(f"perturbed rollout (seed {s}, {perturbation:g}), {seed_quasi_newton_iter} quasi-Newton "
                          f"then exact Hessian", "perturbed", int(seed_quasi_newton_iter), int(s), perturbation)
               for s in seeds]
    if previous is not None:
        starts.append(NamedStart(f"previous design {Path(previous).name}", "file", path=str(previous)))
    return tuple(starts)


@dataclass(frozen=True)
class Optimum:
    """Where one start led: the start's ``start`` name, IPOPT's final ``status`` (``converged``:
    Solve_Succeeded), ``objective``, iterations and solve time summed over its IPOPT runs (the
    polish included), the wall time of the whole start (guess, solves; not a worker's build
    of the problem), the largest unscaled dynamics defect and constraint violation, and the
    most violated constraint by name."""

    start: str
    status: str
    converged: bool
    objective: float
    iterations: int
    solve_time_s: float
    wall_time_s: float
    max_defect: float
    max_violation: float
    most_violated: str | None = None

    def as_dict(self) -> dict:
        """JSON-ready (non-finite numbers as None)."""
        return {key: (None if isinstance(value, float) and not math.isfinite(value) else value)
                for key, value in asdict(self).items()}


@dataclass(frozen=True)
class MultistartResult:
    """Every optimum reached (``optima``, in the order of the starts), the index of the best
    converged one (``best``; None when none converged), its solution, the total wall time and
    every start's solution (``solutions``, None where a start gave none; empty when not kept)."""

    optima: tuple
    best: int | None
    best_solution: object = field(repr=False, compare=False)
    wall_time_s: float = 0.0
    solutions: tuple = field(default=(), repr=False, compare=False)

    @property
    def best_optimum(self) -> Optimum | None:
        return None if self.best is None else self.optima[self.best]

    def as_dict(self) -> dict:
        """summary.json's form: ``optima`` as a list of records, the best's start and objective."""
        best = self.best_optimum
        return {"optima": [o.as_dict() for o in self.optima], "best_start": None if best is None else best.start,
                "best_objective": None if best is None else best.objective, "wall_time_s": self.wall_time_s}


@dataclass(frozen=True)
class CobraBuild:
    """A picklable builder of a cobra problem (for process executors): the aircraft file, its
    strip counts (wing per side, tail, fin; None: the file's), the model and the spec."""

    aircraft_file: str
    strips: tuple | None = None
    aero: str = "quasistatic"
    spec: object = None

    def __call__(self):
        from gkflight.dynamics.aircraft import build_aircraft
        from gkflight.dynamics.airframe import load_aircraft
        from .cobra import CobraSpec, build_cobra
        spec = CobraSpec() if self.spec is None else self.spec
        config = load_aircraft(self.aircraft_file)
        if self.strips is not None:
            config = config.with_strips(*self.strips)
        return build_cobra(build_aircraft(config, aero=self.aero, h=spec.h), spec)


@dataclass(frozen=True)
class MultistartTask:
    """One item of the executor's map: the problem (built, or a builder), the start, the strategy."""

    problem: object = field(repr=False)
    start: NamedStart
    strategy: Strategy
    index: int = 0
    log_dir: str | None = None

    @property
    def key(self) -> str:   # the Dask executor's task key (the problem is not content-addressable)
        return f"start{self.index}"

    @property
    def log_path(self) -> Path | None:
        """The start's own IPOPT log (``log_dir``), or None: the caller's open solver log, if any."""
        return None if self.log_dir is None else Path(self.log_dir) / f"solver_{self.key}.log"


_BUILT: dict = {}          # (builder, thread) -> problem: one build per thread of each process
_BUILT_LOCK = threading.Lock()


def _problem_of(problem):
    """The built problem of ``problem`` (a CobraProblem, or a builder: built once per thread,
    since a transcription's evaluations share buffers and are not safe across threads), its
    constraint rows scaled at the trim rollout (the same scaling for every start)."""
    if not hasattr(problem, "transcription"):
        key = (problem, threading.get_ident())
        with _BUILT_LOCK:
            built = _BUILT.get(key)
        if built is None:
            built = problem()
            with _BUILT_LOCK:
                _BUILT[key] = built
        problem = built
    ms = problem.transcription
    if not ms.constraints_scaled:
        ms.scale_constraints(problem.initial_guess() / ms.nominal, problem.model_parameter())
    return problem


def perturbed_rollout(problem, seed: int, perturbation: float = 0.1) -> np.ndarray:
    """w of a rollout from the start of the trim controls' coefficients plus seeded noise:
    c + perturbation * nominal(c) * N(0, 1), clipped into the coefficient bounds (the fixed
    initial node stays at the trim)."""
    ms = problem.transcription
    trim = problem.initial_guess()
    n_states = ms.n_w - ms.n_coefficients
    coefficients = trim[n_states:]
    noise = np.random.default_rng(int(seed)).standard_normal(coefficients.size)
    perturbed = np.clip(coefficients + perturbation * ms.nominal[n_states:] * noise,
                        ms.lbw[n_states:], ms.ubw[n_states:])
    return ms.initial_guess(problem.x0[list(problem.kept_states)], perturbed, problem.model_parameter())


def _guess(problem, start: NamedStart) -> Start:
    if start.guess == "rollout":
        return Start(problem.initial_guess(), description=start.name)
    if start.guess == "perturbed":
        return Start(perturbed_rollout(problem, start.seed, start.perturbation), description=start.name)
    loaded = start_from_file(start.path, problem, strict=True)
    return Start(loaded.w, loaded.lam_x, loaded.lam_g, description=start.name)


def _run(problem, start: NamedStart, strategy: Strategy) -> tuple:
    """(solution, iterations, solve time) of one start (converged runs polished)."""
    initial = _guess(problem, start)
    if not np.all(np.isfinite(initial.w)):
        return None, 0, 0.0
    if start.quasi_newton_iter == 0:
        outcome = solve_from_start(problem, initial, strategy)
        return (outcome.solution, outcome.iterations + outcome.polish_iterations,
                outcome.solve_time_s + outcome.polish_time_s)
    solution, phases = solve_two_phase(problem, initial.w, quasi_newton_iter=start.quasi_newton_iter,
                                       history=start.history, max_iter=strategy.max_iter,
                                       verbose=strategy.verbose)
    iterations, solve_time = sum(p.iterations for p in phases), sum(p.solve_time_s for p in phases)
    if solution.success:
        solution, more, seconds = polish(problem, solution, strategy)
        iterations, solve_time = iterations + more, solve_time + seconds
    return solution, iterations, solve_time


def solve_named_start(task: MultistartTask) -> tuple:
    """(Optimum, solution or None) of one task (the function the executor maps); a start whose
    guess is not finite (a diverged perturbed rollout) is an Optimum of status
    ``Invalid_Start``."""
    problem = _problem_of(task.problem)   # a worker's build is not the start's time
    began = time.perf_counter()
    with nullcontext() if task.log_path is None else solver_log(task.log_path):
        solution, iterations, solve_time = _run(problem, task.start, task.strategy)
    wall = time.perf_counter() - began
    if solution is None:
        return Optimum(task.start.name, "Invalid_Start", False, math.nan, 0, 0.0, wall, math.nan, math.nan,
                       "the start's rollout is not finite"), None
    nlp = solution.nlp
    return Optimum(task.start.name, solution.status, solution.status == "Solve_Succeeded", float(solution.objective),
                   int(iterations), float(solve_time), wall, float(solution.max_defect), float(nlp.max_violation),
                   nlp.most_violated), solution


def _best(optima) -> int | None:
    """Index of the lowest converged objective (the first of equal ones)."""
    converged = [i for i, o in enumerate(optima) if o.converged]
    return min(converged, key=lambda i: optima[i].objective) if converged else None


def multistart(problem, starts, strategy: Strategy = Strategy(), executor=None, progress=None,
               log_dir=None) -> MultistartResult:
    """Solve ``problem`` (a CobraProblem, or a picklable builder of one; a builder with an
    executor) from every start of ``starts`` (NamedStart, names unique) through ``executor.map`` (None:
    serially, in order); ``progress(optimum)`` after each start of a serial run.  A built
    problem whose rows are already scaled (it was solved before) keeps that scaling; ``log_dir``
    (an existing folder): every start's IPOPT log there (module docstring)."""
    starts = tuple(starts)
    names = [s.name for s in starts]
    if len(set(names)) != len(names):
        raise ValueError(f"multistart: start names must be unique, got {names}")
    if not starts:
        raise ValueError("multistart: no starts")
    began = time.perf_counter()
    if hasattr(problem, "transcription"):
        if executor is not None:
            raise ValueError("multistart: with an executor pass a builder of the problem (CobraBuild), not a "
                             "built one: a built problem is not safe to share across threads or processes")
        _problem_of(problem)   # rows scaled at the trim rollout before any solve
    if log_dir is not None and not Path(log_dir).is_dir():
        raise ValueError(f"multistart: log_dir {str(log_dir)!r} is not a folder")
    if log_dir is not None:
        strategy = replace(strategy, verbose=True)
        log_dir = str(Path(log_dir).resolve())
    tasks = [MultistartTask(problem, start, strategy, i, log_dir) for i, start in enumerate(starts)]
    if executor is None:
        results = []
        for task in tasks:
            optimum, solution = solve_named_start(task)
            results.append((optimum, solution))
            if progress is not None:
                progress(optimum)
    else:
        results = list(executor.map(solve_named_start, tasks))
    optima = tuple(optimum for optimum, _ in results)
    solutions = [solution for _, solution in results]
    best = _best(optima)
    return MultistartResult(optima, best, None if best is None else solutions[best], time.perf_counter() - began,
                            tuple(solutions))


def distinct_optima(result: MultistartResult, count: int, rel_tol: float = 1e-6) -> tuple:
    """Indices of ``result``'s converged optima with a kept solution, best first, one for each
    objective (objectives within ``rel_tol`` of a better one's count as the same optimum), at
    most ``count``."""
    order = sorted((i for i, o in enumerate(result.optima) if o.converged and i < len(result.solutions)
                    and result.solutions[i] is not None), key=lambda i: result.optima[i].objective)
    kept = []
    for i in order:
        value = result.optima[i].objective
        if all(abs(value - result.optima[j].objective) > rel_tol * max(abs(value), 1e-300) for j in kept):
            kept.append(i)
    return tuple(kept[:max(int(count), 0)])


def gk_multistart(problem, quasistatic: MultistartResult, strategy: Strategy = Strategy(), count: int = 3,
                  progress=None, phase_progress=None) -> tuple:
    """(MultistartResult, every path's SolveOutcome) of the GK design ``problem`` from each of the
    ``count`` best distinct optima of the quasistatic multistart ``quasistatic`` of the same spec
    (:func:`distinct_optima`), each by :func:`~gkflight.ocp.strategy.solve_gk_design`: one
    :class:`Optimum` per quasistatic optimum (converged: ``Solve_Succeeded`` on ``problem`` itself,
    not on a coarse continuation stage), the best kept.  ``problem``'s rows are scaled at its trim
    rollout before the first path, so a path's optimum does not depend on the paths before it.
    ``progress(optimum)`` after each path, ``phase_progress(phase)`` after each of its IPOPT runs."""
    chosen = distinct_optima(quasistatic, count)
    if not chosen:
        raise ValueError("gk_multistart: the quasistatic multistart has no converged optimum with its solution")
    _problem_of(problem)
    began = time.perf_counter()
    optima, solutions, outcomes = [], [], []
    for i in chosen:
        source = quasistatic.optima[i]
        started = time.perf_counter()
        outcome = solve_gk_design(problem, quasistatic.solutions[i], strategy, phase_progress)
        solution = outcome.solution
        converged = solution.status == "Solve_Succeeded" and outcome.problem is problem
        objective = float(solution.objective) if math.isfinite(solution.objective) else math.nan
        optimum = Optimum(f"quasistatic optimum of {source.start!r} (objective {source.objective:.6g}); {outcome.start}",
                          solution.status, converged, objective, outcome.iterations + outcome.polish_iterations,
                          outcome.solve_time_s + outcome.polish_time_s, time.perf_counter() - started,
                          float(solution.max_defect), float(solution.nlp.max_violation), solution.nlp.most_violated)
        optima.append(optimum)
        solutions.append(solution if converged else None)
        outcomes.append(outcome)
        if progress is not None:
            progress(optimum)
    best = _best(optima)
    return MultistartResult(tuple(optima), best, None if best is None else solutions[best],
                            time.perf_counter() - began, tuple(solutions)), tuple(outcomes)


def write_optima(path, result: MultistartResult, problem=None) -> Path:
    """``result.as_dict()`` as JSON at ``path``; with ``problem``, the best solution as the
    solution.npz beside it (same stem, ``.npz``)."""
    import json
    path = Path(path)
    path.write_text(json.dumps(result.as_dict(), indent=2) + "\n")
    if problem is not None and result.best_solution is not None:
        save_solution(path.with_suffix(".npz"), _problem_of(problem), result.best_solution)
    return path
