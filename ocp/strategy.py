"""Solving a cobra problem from a start with a strategy: warm starts, the delay homotopy,
two-phase solves, the strip continuation and the polish (docs/ocp.md).

* :func:`solve_homotopy`: the GK delays scaled by lambda from near 0 to 1, each step warm-started
  primal-dual from the last (halving a failed step);
* :func:`solve_two_phase`: a limited-memory quasi-Newton phase, then the exact Hessian;
* :func:`solve_gk_from_quasistatic`: the GK cobra from a quasistatic design (two-phase, on an
  aircraft of many strips through the strip continuation: the two phases on a coarse aircraft,
  then the exact Hessian from that design and its multipliers; or the homotopy);
* :func:`solve_gk_design`: the GK design of a manoeuvre spec from its quasistatic design (the
  same strategies; the strip continuation's coarse NLP built by the spec designer,
  :func:`design_strip_continuation`);
* :func:`solve_from_start`: one solve from a start (a warm start from a solution file: primal
  and dual), then the polish.

Every strategy returns a :class:`SolveOutcome`; files of designs are :func:`save_solution` /
:func:`load_warm_start`.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from gkflight.dynamics.files import read_npz

from .cobra import CobraProblem, build_cobra
from .fixed_point import SIDESLIP_SEPARATION
from .kernels import kernel_blocks_for
from .state_reduction import FIXED_POINT_ROW, carried_states, fold_matrix, picked_columns, state_sources
from .warm_start import guess_from_design, guess_from_quasistatic, refresh_separation

__all__ = ["COMPILE_ABOVE_STRIPS", "CONTINUATION_STRIPS", "GK_QUASI_NEWTON_ITER", "GK_SOLVERS", "ROLLOUT_QUASI_NEWTON_ITER", "SolveOutcome", "SolvePhase",
           "Start", "Strategy", "design_strip_continuation", "design_strips_of", "gk_start_description",
           "load_warm_start", "polish", "save_solution", "saved_strips", "solve_from_start",
           "solve_gk_design", "solve_gk_from_quasistatic", "solve_homotopy", "solve_two_phase",
           "start_from_file", "start_from_other_design"]

#: strategies of the GK cobra from a quasistatic design
GK_SOLVERS = ("two-phase", "homotopy")
#: quasi-Newton iterations before the exact Hessian of a cold solve from the trim rollout
#: (``Strategy.rollout_quasi_newton_iter``): the exact Hessian alone from the rollout reaches a
#: far worse local optimum of the quasistatic cobra, in more time (docs/ocp.md, "Speed")
ROLLOUT_QUASI_NEWTON_ITER = 100
#: quasi-Newton iterations of the GK two-phase solve from a quasistatic design
#: (``Strategy.gk_quasi_newton_iter``; on the coarse aircraft of the strip continuation)
GK_QUASI_NEWTON_ITER = 600
#: GK from the quasistatic design on a larger aircraft: solve_two_phase on these strips (wing per
#: side, tail, fin) first, then the exact Hessian from that design (docs/ocp.md)
CONTINUATION_STRIPS = (4, 2, 2)
#: ``compile_kernels="auto"`` of the studies: GK designs on more strips than this compile their
#: derivative kernels (split, -O0): above it an uncompiled Hessian costs several times a compiled
#: one, and the compile (once, then cached) pays for itself within a solve (docs/ocp.md)
COMPILE_ABOVE_STRIPS = 12


@dataclass(frozen=True)
class SolvePhase:
    """One IPOPT run of a multi-solve strategy: a delay-homotopy step or a phase of a two-phase solve."""

    delay_scale: float
    status: str
    iterations: int
    solve_time_s: float
    max_defect: float

    def as_dict(self) -> dict:
        return asdict(self)


def _record_step(steps: list, scale: float, solution, progress, checkpoint) -> None:
    """Append the SolvePhase of ``solution`` at ``scale``; call ``progress(step)`` and
    ``checkpoint(step, solution)`` when given (solve_homotopy and solve_two_phase)."""
    steps.append(SolvePhase(scale, solution.status, solution.iterations, solution.solve_time_s, solution.max_defect))
    if progress is not None:
        progress(steps[-1])
    if checkpoint is not None:
        checkpoint(steps[-1], solution)


def solve_homotopy(problem, guess, scales=None, *, step_max_iter: int = 60, max_halvings: int = 4,
                   refresh: bool = False, max_iter: int = 500, verbose: bool = False, progress=None,
                   checkpoint=None, resume=None, **solve_options) -> tuple:
    """(solution, steps): the GK cobra solved along the delay scales ``scales`` (default
    ``spec.homotopy_scales``, ending at 1), the first from ``guess`` (e.g.
    :func:`guess_from_quasistatic`; up to ``max_iter`` iterations), every later one warm-started
    primal-dual from the last converged one (``refresh``: its p recomputed at the new scale,
    :func:`refresh_separation`).  A step that does not converge within ``step_max_iter``
    iterations is retried at the midpoint of the last converged scale and its target (at most
    ``max_halvings`` times in a row; then the failed step is returned, success False).
    ``progress(step)`` is called after each solve; ``steps`` lists them all (failed tries too).
    ``checkpoint(step, solution)`` after each solve too (e.g. save it: a long homotopy can be
    resumed); ``resume``: a converged solution of an earlier run at ``scales[0]`` to resume from
    (that scale is then not solved again, the next one warm-starts from it)."""
    if not problem.delay_homotopy:
        raise ValueError("solve_homotopy needs a GK cobra built with delay_homotopy=True")
    targets = list(problem.spec.homotopy_scales if scales is None else (float(s) for s in scales))
    nominal = problem.transcription.nominal
    steps, converged, converged_scale, halvings = [], None, None, 0
    if resume is not None:
        if not resume.success:
            raise ValueError(f"the homotopy can resume only from a converged solution, not {resume.status}")
        converged, converged_scale = resume, targets.pop(0)

    while targets:
        scale = targets[0]
        if converged is None:
            start = refresh_separation(problem, guess, scale) if refresh else guess
            solution = problem.solve(start, delay_scale=scale, max_iter=max_iter, verbose=verbose, **solve_options)
        else:
            w = converged.y * nominal
            start = refresh_separation(problem, w, scale) if refresh else w
            solution = problem.solve(start, lam_x=converged.lam_x, lam_g=converged.lam_g, warm_start=True,
                                     delay_scale=scale, max_iter=step_max_iter, verbose=verbose, **solve_options)
        _record_step(steps, scale, solution, progress, checkpoint)
        if solution.success:
            converged, converged_scale, halvings = solution, scale, 0
            targets.pop(0)
        elif converged is None or halvings >= max_halvings:
            return solution, tuple(steps)
        else:
            halvings += 1
            targets.insert(0, 0.5 * (converged_scale + scale))
    return converged, tuple(steps)


def solve_two_phase(problem, guess, *, delay_scale=None, quasi_newton_iter: int = 600,
                    max_iter: int = 500, history: int = 20, verbose: bool = False, progress=None,
                    checkpoint=None, **solve_options) -> tuple:
    """(solution, steps): the cobra solved at one delay scale (default 1, the real delays) from
    ``guess`` (e.g. :func:`guess_from_quasistatic`) in two IPOPT runs: a limited-memory
    quasi-Newton phase (``hessian_approximation=limited-memory``, ``history`` pairs) of up to
    ``quasi_newton_iter`` iterations, then the exact Hessian, warm-started primal-dual from it at
    its last barrier parameter (up to ``max_iter`` iterations).  The second phase is skipped only
    if the first already reports ``Solve_Succeeded``; ``quasi_newton_iter=0`` skips the first (a
    start near the optimum, e.g. a design at fewer strips: the exact Hessian alone, cold).

    Why (measured on the GK cobra, docs/ocp.md): far from the GK optimum the exact Lagrangian
    Hessian is strongly indefinite (IPOPT adds 0.1-50 to its diagonal at most iterations), so
    exact-Hessian steps are short and the iterates wander; the quasi-Newton approximation is
    positive definite by construction, an iteration costs no Hessian, and it descends steadily;
    near the optimum the exact Hessian converges where the quasi-Newton one stalls.
    ``progress(step)`` / ``checkpoint(step, solution)`` after each phase (``SolvePhase`` records,
    ``delay_scale`` the scale solved)."""
    scale = 1.0 if delay_scale is None else float(delay_scale)
    solve_scale = scale if problem.delay_homotopy else None   # a problem without the homotopy takes none
    steps = []
    if quasi_newton_iter <= 0:
        only = problem.solve(guess, delay_scale=solve_scale, max_iter=max_iter, verbose=verbose, **solve_options)
        _record_step(steps, scale, only, progress, checkpoint)
        return only, tuple(steps)
    first = problem.solve(guess, delay_scale=solve_scale, max_iter=quasi_newton_iter,
                          verbose=verbose, hessian_approximation="limited-memory",
                          limited_memory_max_history=int(history), **solve_options)
    _record_step(steps, scale, first, progress, checkpoint)
    if first.status == "Solve_Succeeded":
        return first, tuple(steps)
    mu = first.nlp.stats.get("iterations", {}).get("mu", [1e-6])
    second = problem.solve(first, warm_start=True, delay_scale=solve_scale,
                           max_iter=max_iter, verbose=verbose, mu_init=float(max(mu[-1], 1e-9)), **solve_options)
    _record_step(steps, scale, second, progress, checkpoint)
    return second, tuple(steps)


# ----------------------------------------------------------------------------------------
# starts and strategies
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Start:
    """Where a solve starts: unscaled variables ``w`` (None: the trim rollout), the multipliers
    of a converged solve (``lam_x``, ``lam_g``; a primal-dual warm start) and what it is."""

    w: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)
    description: str = "trim rollout"


@dataclass(frozen=True)
class Strategy:
    """Options of a cobra solve: IPOPT iteration limit, the GK strategy from a quasistatic design
    (``gk_solver``, GK_SOLVERS), the strip counts (wing per side, tail, fin) of the strip
    continuation (None: none), ``compile_kernels`` of its coarse build, IPOPT's output, the
    quasi-Newton phase of :func:`solve_from_start` from a start without multipliers."""

    max_iter: int = 500
    gk_solver: str = "two-phase"
    continuation_strips: tuple | None = CONTINUATION_STRIPS
    compile_kernels: bool = False
    verbose: bool = False
    #: a start without multipliers (e.g. a design of another finish) first runs this many
    #: quasi-Newton iterations (solve_two_phase); 0: the exact Hessian alone
    quasi_newton_iter: int = 0
    #: the trim rollout (``Start()``) when ``quasi_newton_iter`` is 0: this many quasi-Newton
    #: iterations first (0: the exact Hessian alone)
    rollout_quasi_newton_iter: int = ROLLOUT_QUASI_NEWTON_ITER
    #: the GK cobra from a quasistatic design ("two-phase"): quasi-Newton iterations first
    gk_quasi_newton_iter: int = GK_QUASI_NEWTON_ITER

    def __post_init__(self):
        if self.gk_solver not in GK_SOLVERS:
            raise ValueError(f"gk_solver must be 'two-phase' or 'homotopy', got {self.gk_solver!r}")
        for name in ("quasi_newton_iter", "rollout_quasi_newton_iter", "gk_quasi_newton_iter"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")

    def start_quasi_newton_iter(self, start: "Start") -> int:
        """Quasi-Newton iterations before the exact Hessian from ``start`` (0: none): none from a
        start with multipliers, ``rollout_quasi_newton_iter`` from the trim rollout unless
        ``quasi_newton_iter`` is set, else ``quasi_newton_iter``."""
        if start.lam_g is not None:
            return 0
        return self.quasi_newton_iter or (self.rollout_quasi_newton_iter if start.w is None else 0)


@dataclass(frozen=True)
class SolveOutcome:
    """The design a strategy reached: its ``problem`` (the coarse one when the strip
    continuation's coarse solve failed) and ``solution``, every IPOPT run of the strategy
    (``phases``; empty for a single solve), iteration and time totals, the polish, the start."""

    problem: CobraProblem
    solution: object
    phases: tuple
    iterations: int
    solve_time_s: float
    polish_iterations: int
    polish_time_s: float
    start: str


def polish(problem: CobraProblem, solution, strategy: Strategy) -> tuple:
    """(solution, iterations, time): a primal-dual warm start from a converged point (a few IPOPT
    iterations) drives the unscaled defects down by about two orders, so the design replays to
    round-off level over all its steps; the polished point is kept only if it converges."""
    polished = problem.solve(solution, warm_start=True, max_iter=strategy.max_iter, verbose=strategy.verbose)
    return (polished if polished.success else solution), polished.iterations, polished.solve_time_s


def _outcome(problem, solution, phases, start: str, strategy: Strategy, polish_it: bool = True) -> SolveOutcome:
    if phases:
        iterations, solve_time_s = sum(p.iterations for p in phases), sum(p.solve_time_s for p in phases)
    else:
        iterations, solve_time_s = solution.iterations, solution.solve_time_s
    polish_iterations, polish_time_s = 0, 0.0
    if polish_it and solution.success:
        solution, polish_iterations, polish_time_s = polish(problem, solution, strategy)
    return SolveOutcome(problem, solution, tuple(phases), iterations, solve_time_s, polish_iterations,
                        polish_time_s, start)


def solve_from_start(problem: CobraProblem, start: Start, strategy: Strategy = Strategy()) -> SolveOutcome:
    """One solve from ``start`` (warm-started primal-dual when it has multipliers), then the
    polish of a converged solve that started without multipliers; :func:`solve_two_phase`
    instead of the one solve when ``strategy.start_quasi_newton_iter(start)`` > 0 (by default
    from the trim rollout)."""
    guess = problem.initial_guess() if start.w is None else start.w
    quasi_newton_iter = strategy.start_quasi_newton_iter(start)
    if quasi_newton_iter > 0:
        solution, phases = solve_two_phase(problem, guess, quasi_newton_iter=quasi_newton_iter,
                                           max_iter=strategy.max_iter, verbose=strategy.verbose)
        return _outcome(problem, solution, phases, start.description + ", quasi-Newton then exact Hessian", strategy)
    solution = problem.solve(guess, lam_x=start.lam_x, lam_g=start.lam_g, warm_start=start.lam_g is not None,
                             max_iter=strategy.max_iter, verbose=strategy.verbose)
    return _outcome(problem, solution, (), start.description, strategy, polish_it=start.lam_g is None)


def _continuation_strips(problem: CobraProblem, strategy: Strategy):
    """The strips of the continuation, or None: not two-phase, none asked, no more strips than
    those, or the circulations of an unsteady lifting line in the state (a design does not move
    across strip counts with them: the influence couples every strip)."""
    strips = strategy.continuation_strips
    if strategy.gk_solver != "two-phase" or strips is None or problem.aircraft.state_layout.n_gamma:
        return None
    return strips if problem.aircraft.n_strips > 2 * strips[0] + strips[1] + strips[2] else None


def _strip_continuation(problem, quasistatic, strips, strategy, progress, build=build_cobra, verbose=False,
                        duals_optional=False) -> tuple:
    """(problem, solution, phases): the two phases on the aircraft of ``strips`` (its NLP by
    ``build`` of ``problem.spec``), then the exact Hessian alone from that design and its
    multipliers on the design aircraft (primal only converges far slower at many strips; with
    ``duals_optional`` primal only when the two NLPs' rows differ); a failed coarse solve is
    returned as the outcome."""
    from gkflight.dynamics.aircraft import build_aircraft
    aircraft = problem.aircraft
    coarse_aircraft = build_aircraft(aircraft.config.with_strips(*strips), aero=aircraft.aero, h=aircraft.h)
    coarse = build(coarse_aircraft, problem.spec, compile_kernels=strategy.compile_kernels,
                   kernel_blocks=kernel_blocks_for(aircraft.aero, strategy.compile_kernels))
    coarse_guess = guess_from_quasistatic(coarse, quasistatic.states, quasistatic.control_coefficients)
    coarse_solution, coarse_phases = solve_two_phase(coarse, coarse_guess, max_iter=strategy.max_iter,
                                                     quasi_newton_iter=strategy.gk_quasi_newton_iter,
                                                     verbose=verbose, progress=progress)
    if not coarse_solution.success:
        return coarse, coarse_solution, coarse_phases
    from .strip_chain import CarriedDesign, carried_start     # strip_chain builds on this module
    design = CarriedDesign(coarse, coarse_solution.states, coarse_solution.control_coefficients,
                           coarse_solution.lam_x, coarse_solution.lam_g)
    start = carried_start(problem, design, "coarse design", strict=not duals_optional)
    solution, phases = solve_two_phase(problem, start.w, quasi_newton_iter=0, max_iter=strategy.max_iter,
                                       verbose=verbose, progress=progress, lam_x=start.lam_x, lam_g=start.lam_g,
                                       warm_start=start.lam_g is not None)
    return problem, solution, coarse_phases + phases


def gk_start_description(problem: CobraProblem, strategy: Strategy = Strategy()) -> str:
    """What :func:`solve_gk_from_quasistatic` starts from and how (known before the solve)."""
    strips = _continuation_strips(problem, strategy)
    if strategy.gk_solver == "homotopy":
        return "quasistatic design, delay homotopy"
    if strips is not None:
        return (f"quasistatic design, quasi-Newton then exact Hessian on {list(strips)} strips, then the exact "
                f"Hessian from that design (strip continuation)")
    return "quasistatic design, quasi-Newton then exact Hessian at the real delays"


def solve_gk_from_quasistatic(problem: CobraProblem, quasistatic, strategy: Strategy = Strategy(),
                              progress=None) -> SolveOutcome:
    """The GK cobra ``problem`` from the converged quasistatic design ``quasistatic`` (a
    ShootingSolution of the same N, M and channels) by ``strategy.gk_solver``: "two-phase" at the
    real delays (through the strip continuation on an aircraft of more strips than
    ``strategy.continuation_strips``) or "homotopy" in the delays; without a parametric step
    (no delay homotopy) one solve at the real delays.  ``progress(phase)`` after every IPOPT run."""
    guess = guess_from_quasistatic(problem, quasistatic.states, quasistatic.control_coefficients)
    if not problem.delay_homotopy:
        solution = problem.solve(guess, max_iter=strategy.max_iter, verbose=strategy.verbose)
        return _outcome(problem, solution, (), "quasistatic design (no delay homotopy: no parametric step)",
                        strategy)
    strips, start = _continuation_strips(problem, strategy), gk_start_description(problem, strategy)
    if strategy.gk_solver == "homotopy":
        solution, phases = solve_homotopy(problem, guess, max_iter=strategy.max_iter, verbose=False, progress=progress)
    elif strips is not None:
        problem, solution, phases = _strip_continuation(problem, quasistatic, strips, strategy, progress)
    else:
        solution, phases = solve_two_phase(problem, guess, max_iter=strategy.max_iter, verbose=False,
                                           quasi_newton_iter=strategy.gk_quasi_newton_iter, progress=progress)
    return _outcome(problem, solution, phases, start, strategy)


# ----------------------------------------------------------------------------------------
# GK designs of a manoeuvre spec (the strip continuation through the spec designer)
# ----------------------------------------------------------------------------------------
def design_strip_continuation(problem, quasistatic, strips, strategy: Strategy = Strategy(), progress=None) -> tuple:
    """(problem, solution, phases) of the GK design ``problem`` (a
    :class:`~gkflight.ocp.design.DesignProblem`) from the converged quasistatic design
    ``quasistatic`` of the same spec: the cobra's strip continuation with the coarse NLP built by
    ``build_design`` of the same spec, its multipliers carried over when the two NLPs have the
    same rows (else primal only, e.g. a strip-alpha path band); a failed coarse solve is returned."""
    from .design import build_design
    return _strip_continuation(problem, quasistatic, strips, strategy, progress, build=build_design,
                               verbose=strategy.verbose, duals_optional=True)


def solve_gk_design(problem, quasistatic, strategy: Strategy = Strategy(), progress=None) -> SolveOutcome:
    """The GK design of a spec from its converged quasistatic design ``quasistatic`` (a
    ShootingSolution of the same spec, N, M and channels, any strip count), as the GK cobra's
    :func:`solve_gk_from_quasistatic`: on an aircraft of more strips than
    ``strategy.continuation_strips`` by :func:`design_strip_continuation`, else (fewer strips,
    the homotopy, no parametric step) by :func:`solve_gk_from_quasistatic` itself."""
    strips = _continuation_strips(problem, strategy)
    if strips is None or not problem.delay_homotopy:
        return solve_gk_from_quasistatic(problem, quasistatic, strategy, progress)
    start = gk_start_description(problem, strategy)
    problem, solution, phases = design_strip_continuation(problem, quasistatic, strips, strategy, progress)
    return _outcome(problem, solution, phases, start, strategy)


# ----------------------------------------------------------------------------------------
# design files
# ----------------------------------------------------------------------------------------
def load_warm_start(path, problem: CobraProblem):
    """(w, lam_x, lam_g) from a solution.npz of a transcription of the same sizes, else None
    (multipliers None when the constraint rows differ).  The saved lam_g is of the saved solve's
    scaled rows: with its ``row_scale`` it is unscaled and scaled by ``problem``'s row scales,
    set at w first if unset (as the first solve from w would), so the warm start is the saved
    point's KKT point on this problem too (files without ``row_scale``: lam_g as saved).  A file
    of symmetric flight saved with every GK state p (before the mirror duplicates were dropped,
    :mod:`gkflight.ocp.state_reduction`) is mapped onto the problem's layout: its carried states'
    values, and the multipliers of a duplicate's rows and bounds added to its image's (the
    duplicate's row is its image's in symmetric flight, so the sum keeps the KKT point; the fin's p
    fixed-point rows of a file saved with them are dropped: the point is then near the KKT point, the
    dropped rows being dependent on the others).  Multipliers of fixed-point rows the problem leaves
    out (:func:`~gkflight.ocp.fixed_point.aerodynamic_row_states`) are dropped, by the row names the
    file records (``extra_row_names``; files without them: every p row).  A design
    of the same N, M and channels but other strips or aerodynamic states (e.g. without the
    circulations of ``problem``'s unsteady lifting line, or of another strip count) gives its primal
    start alone (:func:`start_from_other_design`)."""
    data = read_npz(path, required=("n_w", "w", "lam_x", "lam_g"), finite=("w",), what="warm-start file")
    ms = problem.transcription
    w, lam_x, lam_g = data["w"], data["lam_x"], data["lam_g"]
    rescale = "row_scale" in data and data["row_scale"].size == lam_g.size
    if rescale:
        lam_g = lam_g * data["row_scale"]          # the saved rows' unscaled multipliers
    row_names = [str(name) for name in data["extra_row_names"]] if "extra_row_names" in data else None
    if int(data["n_w"]) != ms.n_w:
        mapped = _onto_carried_layout(problem, w, lam_x, lam_g, row_names)
        if mapped is None:
            other = start_from_other_design(problem, w, data["states"]) if "states" in data else None
            return None if other is None else (other, None, None)
        w, lam_x, lam_g = mapped
    elif lam_g.size != ms.solver().n_g:        # the same layout, other fixed-point rows (aerodynamic_row_states)
        kept = problem.kept_states
        lam_g = _folded_rows(problem, kept, np.eye(len(kept)), lam_g, row_names)
    if lam_x is None or lam_g is None or lam_x.size != ms.n_w or lam_g.size != ms.solver().n_g:
        return w, None, None
    if rescale:
        if not ms.constraints_scaled:
            ms.scale_constraints(w / ms.nominal, problem.model_parameter())
        lam_g = lam_g / ms.row_scale()
    return w, lam_x, lam_g


def start_from_other_design(problem: CobraProblem, w, states):
    """Variables w of ``problem`` from a saved design of the same N, M and channels, of any strip
    count and aerodynamic states (``w``; its ``states`` at every step in the carried layout it was
    solved in, whose leading columns are the longitudinal rigid-body states): its rigid-body
    states and controls, with this problem's p and Gamma rolled out along them
    (:func:`~gkflight.ocp.warm_start.guess_from_design`; a design of another model or strip count,
    whose multipliers are not this problem's); None for any other design."""
    ms = problem.transcription
    states = np.asarray(states, float)
    if states.ndim != 2 or states.shape[0] != ms.K + 1:
        return None
    n_saved_states = len(ms.variables.state_steps) * states.shape[1]
    if w.size != n_saved_states + ms.n_coefficients:
        return None
    return guess_from_design(problem, states, w[n_saved_states:])


def _onto_carried_layout(problem: CobraProblem, w, lam_x, lam_g, row_names=None):
    """(w, lam_x, lam_g) of a saved point of the symmetric problem that carried every p on
    ``problem``'s carried layout; None for any other size (other N, M, channels or states); the
    multipliers None when their sizes do not fit that layout."""
    ms, layout, kept = problem.transcription, problem.aircraft.state_layout, problem.kept_states
    saved = carried_states(layout, lateral=False, mirror=False)
    n_steps, n_saved = len(ms.variables.state_steps), len(saved)
    if saved == kept or any(i not in saved for i in kept) or w.size != n_steps * n_saved + ms.n_coefficients:
        return None
    pick, fold = picked_columns(saved, kept), fold_matrix(layout, saved, kept)

    def mapped(v, states):
        return np.concatenate([states(v[:n_steps * n_saved].reshape(n_steps, n_saved)).ravel(), v[n_steps * n_saved:]])
    w_mapped = mapped(w, lambda X: X[:, pick])
    lam_x = mapped(lam_x, lambda X: X @ fold.T) if lam_x.size == w.size else None
    return w_mapped, lam_x, _folded_rows(problem, saved, fold, lam_g, row_names)


def _folded_rows(problem: CobraProblem, saved: tuple, fold: np.ndarray, lam_g, row_names=None):
    """Row multipliers of the saved layout ``saved`` on ``problem``'s rows: the dynamics rows
    folded by ``fold`` (per stage), the node constraints' as saved, the small rows by name
    (``row_names`` as saved, else those of a file saved with every p row; a mirror duplicate's
    fixed-point row added to its image's, the multipliers of rows the problem leaves out dropped);
    None when the sizes differ."""
    ms, layout, kept = problem.transcription, problem.aircraft.state_layout, problem.kept_states
    dynamics_group, *node_groups = ms.groups
    n_s, n_saved = dynamics_group.n_s, len(saved)
    n_node = sum(group.n_s * group.n_r for group in node_groups)
    names = list(ms.extra_names)
    block = [j for j, n in enumerate(names) if n.startswith(FIXED_POINT_ROW + "p:")]   # the fixed point's p rows
    saved_names = names
    if row_names is not None:
        saved_names = row_names
    elif block:
        saved_names = (names[:min(block)] + [FIXED_POINT_ROW + layout.names[i] for i in saved
                                             if layout.names[i].startswith("p:")] + names[max(block) + 1:])
        if lam_g.size != n_s * n_saved + n_node + len(saved_names):   # saved after the fin's p rows were left out
            saved_names = [name for name in saved_names if not name.startswith(FIXED_POINT_ROW + SIDESLIP_SEPARATION)]
    if lam_g.size != n_s * n_saved + n_node + len(saved_names):
        return None
    sources = state_sources(layout, kept)
    slot = {name: j for j, name in enumerate(names)}
    extra = np.zeros(len(names))
    for name, value in zip(saved_names, lam_g[n_s * n_saved + n_node:]):
        if name.startswith(FIXED_POINT_ROW + "p:"):
            name = FIXED_POINT_ROW + layout.names[kept[sources[layout.index(name[len(FIXED_POINT_ROW):])]]]
        if name in slot:              # else a row the problem leaves out (the fin's, aerodynamic_row_states'): dropped
            extra[slot[name]] += value
    dynamics = lam_g[:n_s * n_saved].reshape(n_s, n_saved) @ fold.T
    return np.concatenate([dynamics.ravel(), lam_g[n_s * n_saved:n_s * n_saved + n_node], extra])


def start_from_file(path, problem: CobraProblem, strict: bool = False) -> Start | None:
    """The :class:`Start` of a solution.npz; None if there is no such file or it has other sizes
    (``strict``: a missing file or one of other sizes is a ValueError naming it).  A GK design of
    other strips starts primal-dual (``strip_chain.start_from_other_strips``), else primal alone."""
    if path is None or (not strict and not Path(path).exists()):
        return None
    loaded = load_warm_start(path, problem)
    if loaded is None:
        if strict:
            raise ValueError(f"{path}: warm start has other sizes than this problem (N, M, state)")
        return None
    w, lam_x, lam_g = loaded
    if lam_g is None:                # a design of other strips: its multipliers through its own NLP
        from .strip_chain import start_from_other_strips     # strip_chain builds on this module
        carried = start_from_other_strips(path, problem)
        if carried is not None:
            return carried
    return Start(w, lam_x, lam_g, description=str(path))


def save_solution(path, problem: CobraProblem, solution) -> Path:
    """solution.npz: primal (unscaled w) and dual (of the scaled rows, with their ``row_scale`` and
    the names of the rows after the dynamics and node constraints, ``extra_row_names``),
    states, controls, sizes, the strip counts of the design's aircraft (wing per side, horizontal
    tail, vertical tail) and the model parameter."""
    ms, config = problem.transcription, problem.aircraft.config
    np.savez_compressed(path, n_w=ms.n_w, w=solution.y * ms.nominal, lam_x=solution.lam_x, lam_g=solution.lam_g,
                        row_scale=ms.row_scale(), extra_row_names=np.array(ms.extra_names),
                        states=solution.states, controls=solution.controls, h=ms.h, n_intervals=ms.N,
                        steps_per_interval=ms.M, status=solution.status,
                        strips=np.array(design_strips_of(config)),
                        model_parameter=np.asarray(solution.model_parameter, float))
    return Path(path)


def design_strips_of(config) -> tuple:
    """(wing per side, horizontal tail, vertical tail) strip counts of an AircraftConfig."""
    return (config.wing.strips, config.horizontal_tail.strips, config.vertical_tail.strips)


def saved_strips(path):
    """The strip counts a solution.npz was designed with (None for files that do not record them)."""
    with np.load(path) as data:
        return tuple(int(v) for v in data["strips"]) if "strips" in data.files else None
