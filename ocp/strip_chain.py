"""A GK design carried across strip counts with its multipliers: the start from a design of other
strips, and the strip chain through intermediate strip counts (docs/ocp.md, "Starts from a design
of other strips").

A GK design of another strip count has the same rigid-body states, controls and most rows as this
problem; its separation states differ.  Its primal point alone (``strategy.start_from_other_design``)
throws its multipliers away, and IPOPT then starts from a far KKT point.  Here the design's own NLP
is rebuilt on its strips (the same spec), its saved multipliers read onto it
(``strategy.load_warm_start``) and carried to this problem (``warm_start.duals_from_design``: the
costates of the rigid-body rows, the event and control rows; the aerodynamic states' 0).  The
solve is then a primal-dual warm start with the exact Hessian.

A large strip increment (4 + 2 + 2 -> 15 + 6 + 4 on the heading reversal) gives long first Newton
steps that the line search cuts to 1e-3; :func:`solve_strip_chain` goes through intermediate
strip counts instead, each from the last one's design and multipliers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import kernel_blocks_for
from .strategy import SolveOutcome, Start, Strategy, load_warm_start, saved_strips, solve_two_phase
from .warm_start import duals_from_design, guess_from_design

__all__ = ["CarriedDesign", "problem_on_strips", "carried_design", "carried_start", "start_from_other_strips",
           "solve_strip_chain"]


@dataclass(frozen=True)
class CarriedDesign:
    """A converged design of ``problem`` (states, control coefficients, scaled lam_x and lam_g):
    what :func:`duals_from_design` and ``guess_from_design`` read."""

    problem: object
    states: np.ndarray
    control_coefficients: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


def problem_on_strips(problem, strips, compile_kernels: bool = False):
    """The same spec's NLP (``build_design`` for a manoeuvre spec, else ``build_cobra``) on
    ``problem``'s aircraft with ``strips`` (wing per side, horizontal tail, vertical tail)."""
    from gkflight.dynamics.aircraft import build_aircraft

    from .cobra import build_cobra
    from .design import DesignProblem, build_design
    aircraft = problem.aircraft
    other = build_aircraft(aircraft.config.with_strips(*strips), aero=aircraft.aero, h=aircraft.h,
                           newton_tol=aircraft.newton_tol, max_iter=aircraft.max_iter)
    build = build_design if isinstance(problem, DesignProblem) else build_cobra
    return build(other, problem.spec, compile_kernels=compile_kernels,
                 kernel_blocks=kernel_blocks_for(aircraft.aero, compile_kernels))


def carried_design(path, problem) -> CarriedDesign | None:
    """The design file ``path`` (of ``problem``'s spec, N, M and channels) on its own NLP, rebuilt
    on its strips, with its multipliers; None when the file has no strips, the problem's strips,
    or no multipliers on that NLP."""
    from .state_reduction import n_carried_rigid
    from .strategy import design_strips_of
    strips = saved_strips(path)
    if strips is None or strips == design_strips_of(problem.aircraft.config):
        return None
    with np.load(path) as data:
        states = np.asarray(data["states"], float) if "states" in data.files else np.zeros((0, 0))
    rigid = n_carried_rigid(problem.aircraft.state_layout, problem.kept_states)
    if states.ndim != 2 or (problem.aircraft.state_layout.n_gk and states.shape[1] <= rigid):
        return None            # another model's design (no aerodynamic states): no NLP to rebuild for it
    source = problem_on_strips(problem, strips)
    w, lam_x, lam_g = load_warm_start(path, source) or (None, None, None)
    if lam_g is None:
        return None
    ms = source.transcription
    return CarriedDesign(source, states, w[ms.n_w - ms.n_coefficients:], lam_x, lam_g)


def carried_start(problem, design: CarriedDesign, description: str, strict: bool = False) -> Start:
    """The primal-dual start of ``problem`` from ``design`` (primal alone when the rows differ;
    ``strict``: a ValueError then)."""
    guess = guess_from_design(problem, design.states, design.control_coefficients)
    try:
        lam_x, lam_g = duals_from_design(problem, guess, design.problem, design)
    except ValueError:        # rows that depend on the strip count (e.g. a strip-alpha band)
        if strict:
            raise
        return Start(guess, description=description + ", primal (other rows)")
    return Start(guess, lam_x, lam_g, description=description + ", its multipliers carried over")


def start_from_other_strips(path, problem) -> Start | None:
    """The :class:`Start` of ``problem`` from a design file of other strips (module docstring),
    or None when ``path`` is no such file."""
    design = carried_design(path, problem)
    if design is None:
        return None
    strips = list(saved_strips(path))
    return carried_start(problem, design, f"{path} (designed on {strips} strips)")


def solve_strip_chain(problem, design: CarriedDesign, chain=(), strategy: Strategy = Strategy(), progress=None,
                      description: str = "design of other strips") -> SolveOutcome:
    """From the converged ``design`` of other strips (:func:`carried_design`), the same spec solved
    on each strip count of ``chain`` in turn and then on ``problem``, each stage from the last
    one's design and multipliers (:func:`_carried_start`), each a primal-dual warm start with the
    exact Hessian (``solve_two_phase`` with no quasi-Newton phase: every run is a recorded phase).
    A stage that does not converge ends the chain: the outcome is that stage's problem and
    solution."""
    stages = [problem_on_strips(problem, strips, strategy.compile_kernels) for strips in chain] + [problem]
    phases = []
    for stage in stages:
        start = carried_start(stage, design, description)
        solution, steps = solve_two_phase(stage, start.w, quasi_newton_iter=0, max_iter=strategy.max_iter,
                                          verbose=strategy.verbose, progress=progress, lam_x=start.lam_x,
                                          lam_g=start.lam_g, warm_start=start.lam_g is not None)
        phases += list(steps)
        if not solution.success or stage is problem:
            through = ", ".join(str(list(s)) for s in chain)
            return SolveOutcome(stage, solution, tuple(phases), sum(p.iterations for p in phases),
                                sum(p.solve_time_s for p in phases), 0, 0.0,
                                start.description + (f", through {through} strips" if chain else ""))
        design = CarriedDesign(stage, solution.states, solution.control_coefficients, solution.lam_x, solution.lam_g)
    raise AssertionError("unreachable: the last stage is the problem")
