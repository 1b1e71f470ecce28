"""The problem description and result of a transcription: the discrete step, node constraints,
the symbolic view handed to objective and small constraints, and the solution.

Used by :class:`gkflight.ocp.transcription.MultipleShooting` (which re-exports these names).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from .nlp import NLPResult

__all__ = ["NodeConstraint", "ProblemView", "ShootingSolution", "StepModel"]


# ----------------------------------------------------------------------------------------
# problem description
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StepModel:
    """The discrete dynamics: state/control sizes, step size and the step as residual and/or Function.

    ``residual(x, x_next, c_prev, c, c_next) -> r`` (n_x rows), ``step(x, c_prev, c, c_next) ->
    x_next`` (first output).  At least one is needed; ``state_names`` label the residual rows
    (failure messages name the most violated one).  ``n_params`` > 0: both take a trailing
    model-parameter input q (n_params), e.g. a homotopy parameter; the transcription passes
    it as the NLP parameter p (a value per solve, not a variable), so one build serves every value.
    """

    n_x: int
    n_c: int
    h: float
    residual: ca.Function | None = None
    step: ca.Function | None = None
    state_names: tuple = ()
    n_params: int = 0

    def __post_init__(self):
        if self.residual is None and self.step is None:
            raise ValueError("StepModel needs a residual or a step Function")
        if not (math.isfinite(self.h) and self.h > 0):
            raise ValueError(f"step size h must be positive, got {self.h}")
        if not self.state_names:
            object.__setattr__(self, "state_names", tuple(f"x{i}" for i in range(self.n_x)))
        if len(self.state_names) != self.n_x:
            raise ValueError(f"{len(self.state_names)} state names for {self.n_x} states")
        if self.n_params < 0:
            raise ValueError(f"n_params must be >= 0, got {self.n_params}")
        for function, n_in, what in ((self.residual, 5, "residual"), (self.step, 4, "step")):
            if function is not None and function.n_in() != n_in + (self.n_params > 0):
                raise ValueError(f"{what} Function has {function.n_in()} inputs; expected {n_in}"
                                 + (" + the model parameter" if self.n_params else ""))

    def _params(self, kind):
        # the symbol's name is part of the serialised kernels (the compiled-kernel cache key)
        return [kind.sym("theta", self.n_params)] if self.n_params else []

    def residual_function(self) -> ca.Function:
        """R(x, x_next, c_prev, c, c_next[, q]); from the explicit step as x_next - F(...) if not given."""
        if self.residual is not None:
            return self.residual
        x, xn = ca.MX.sym("x", self.n_x), ca.MX.sym("x_next", self.n_x)
        cs = [ca.MX.sym(n, self.n_c) for n in ("c_prev", "c", "c_next")] + self._params(ca.MX)
        return ca.Function("step_defect", [x, xn, *cs], [xn - self.step(x, *cs)[0]])

    def step_function(self) -> ca.Function:
        """F(x, c_prev, c, c_next[, q]) -> x_next; a Newton solve of the residual if no step is given."""
        if self.step is not None:
            if self.step.n_out() == 1:
                return self.step
            x = ca.MX.sym("x", self.n_x)
            cs = [ca.MX.sym(n, self.n_c) for n in ("c_prev", "c", "c_next")] + self._params(ca.MX)
            return ca.Function("step_state", [x, *cs], [self.step(x, *cs)[0]])
        xn, x = ca.MX.sym("x_next", self.n_x), ca.MX.sym("x", self.n_x)
        cs = [ca.MX.sym(n, self.n_c) for n in ("c_prev", "c", "c_next")] + self._params(ca.MX)
        rf = ca.rootfinder("step_newton", "newton", ca.Function(
            "r", [xn, ca.vertcat(x, *cs)], [self.residual(x, xn, *cs)]), {"abstol": 1e-14, "max_iter": 50})
        return ca.Function("step_from_residual", [x, *cs], [rf(x, ca.vertcat(x, *cs))])




@dataclass(frozen=True)
class NodeConstraint:
    """``lower <= function(x_k, c_k) <= upper`` at the given step indices (``steps``;
    None = every step 0..K).  In the nested form only interval-node steps exist.

    ``state_offsets`` / ``control_offsets``: the stencil, the function's inputs are the states
    x_{k+o} and then the controls c_{k+o} of these offsets (default x_k, c_k; e.g. (0, 1) and
    (-1, 0, 1): the stencil of the step, for rows that need the next interval)."""

    name: str
    function: ca.Function
    lower: Sequence[float] | float
    upper: Sequence[float] | float
    steps: Sequence[int] | None = None
    state_offsets: tuple = (0,)
    control_offsets: tuple = (0,)

    def __post_init__(self):
        n_in = len(self.state_offsets) + len(self.control_offsets)
        if not self.state_offsets or self.function.n_in() != n_in:
            raise ValueError(f"constraint {self.name!r}: its Function has {self.function.n_in()} inputs, the "
                             f"stencil {n_in} (at least one state)")




# ----------------------------------------------------------------------------------------
# the symbolic view handed to objective and extra constraints
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ProblemView:
    """Symbols of one transcription: states at the steps that are variables, channel values
    and rates at the interval nodes, all node controls, times.  ``state(k)`` for k in ``state_steps``."""

    h: float
    n_intervals: int
    steps_per_interval: int
    state_steps: tuple
    _states: dict
    channel_values: dict
    channel_rates: dict
    node_controls: ca.MX     # n_c x (K + 3): nodes -1 .. K+1

    @property
    def n_steps(self) -> int:
        return self.n_intervals * self.steps_per_interval

    @property
    def interval_duration(self) -> float:
        return self.h * self.steps_per_interval

    def state(self, k: int) -> ca.MX:
        k = int(k) % (self.n_steps + 1) if k < 0 else int(k)
        if k not in self._states:
            raise ValueError(f"state at step {k} is not a variable of this form (interval nodes are)")
        return self._states[k]

    def control(self, k: int) -> ca.MX:
        """Control vector at step node k (-1 .. K+1)."""
        return self.node_controls[:, int(k) + 1]


# ----------------------------------------------------------------------------------------
# result
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ShootingSolution:
    """A solved (or failed) transcription.

    ``states`` (K+1, n_x) at every step (nested form: interval-node states of the NLP, the
    steps between them by the explicit step), ``controls`` (K+3, n_c) at nodes -1..K+1,
    ``channel_values`` / ``channel_rates`` {name: (N+1,)} at the interval nodes,
    ``max_defect`` the largest unscaled dynamics residual.  ``y, lam_x, lam_g`` (scaled)
    warm-start another solve of the same transcription; ``model_parameter`` the model
    parameter q it was solved at (empty without one).
    """

    nlp: NLPResult
    form: str
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    channel_values: dict
    channel_rates: dict
    max_defect: float
    objective: float
    control_coefficients: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    lam_x: np.ndarray = field(repr=False)
    lam_g: np.ndarray = field(repr=False)
    timing: dict = field(default_factory=dict)
    model_parameter: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def success(self) -> bool:
        return self.nlp.success

    @property
    def status(self) -> str:
        return self.nlp.status

    @property
    def iterations(self) -> int:
        return self.nlp.iterations

    @property
    def solve_time_s(self) -> float:
        return self.nlp.time_s


