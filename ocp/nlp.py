"""The one NLP solve path: build a CasADi ``nlpsol`` once, solve it, check its status.

Identification, trim and the manoeuvre designer all solve through :class:`NLPSolver`
(or the one-shot :func:`solve_nlp`), so set-up, status check, failure message and the
result object exist once.  A problem is CasADi's dict ``{"x", "f", "g", "p"}`` of symbols
and expressions (or a ready ``casadi.Function`` solver's problem); bounds default to
unbounded variables and equality constraints ``g = 0``.

Failure never passes silently: :attr:`NLPResult.success` is False unless the solver's
return status is one of ``accepted`` (default: IPOPT's ``Solve_Succeeded`` and
``Solved_To_Acceptable_Level``), and :meth:`NLPResult.raise_if_failed` turns that into a
``RuntimeError`` whose message names the problem, the status, the iteration count and,
when constraint names are given, the most violated constraint.

Ctrl-C (SIGINT, and SIGTERM when a Python handler is installed for it) is honoured inside the
solver: during a solve in the main thread the signal only sets a flag, an iteration callback
stops the solver at the end of the iteration (IPOPT's ``User_Requested_Stop``), and the
signal is then delivered to the handler it was meant for (``KeyboardInterrupt`` by default),
so an interrupted solve is an interrupted run, never an unconverged result.

Solver logs: inside :func:`solver_log` (the CLI opens it on the run folder's ``solver.log``
unless ``--verbose``), a verbose solver appends its per-iteration log to that file instead of
printing it on the terminal.
"""
from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

__all__ = ["ACCEPTED_STATUSES", "NLPResult", "NLPSolver", "ROUND_OFF_FACTOR", "constraint_violation", "ipopt_options",
           "scaled_constraint_tolerance", "solve_nlp", "solver_log", "solver_log_chosen"]

ACCEPTED_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


_SOLVER_LOGS: list = []   # the files of the open solver_log blocks, innermost last


@contextmanager
def solver_log(path):
    """Within the block, the verbose solvers built (``ipopt_options(verbose=True)``) append
    their per-iteration log to ``path`` instead of printing it on the terminal (``path`` None:
    on the terminal, chosen explicitly: :func:`solver_log_chosen` is then true too)."""
    _SOLVER_LOGS.append(None if path is None else str(path))
    try:
        yield path
    finally:
        _SOLVER_LOGS.pop()


def solver_log_chosen() -> bool:
    """Whether an enclosing :func:`solver_log` block has chosen where solver logs go."""
    return bool(_SOLVER_LOGS)


def ipopt_options(verbose: bool = False, max_iter: int = 3000, tol: float = 1e-9,
                  acceptable_tol: float = 1e-6, **extra) -> dict:
    """IPOPT options for ``nlpsol``: quiet unless ``verbose`` (then one line per iteration, on
    the terminal, or appended to the file of an open :func:`solver_log`).

    ``extra``: further IPOPT options by their IPOPT names (``constr_viol_tol=1e-10``), or
    ``nlpsol`` options by their full names passed as a dict in ``nlpsol_options``.
    """
    nlpsol_options = extra.pop("nlpsol_options", {})
    log = _SOLVER_LOGS[-1] if verbose and _SOLVER_LOGS else None
    options = {"ipopt.print_level": 5 if verbose and log is None else 0, "print_time": bool(verbose and log is None),
               "ipopt.sb": "yes", "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
               "ipopt.acceptable_tol": float(acceptable_tol)}
    if log is not None:
        options.update({"ipopt.output_file": log, "ipopt.file_print_level": 5, "ipopt.file_append": "yes"})
    options.update({f"ipopt.{key}": value for key, value in extra.items()})
    options.update(nlpsol_options)
    return options


#: the round-off level of a row of unit Jacobian norm at variables y: this times eps max(1, |y|inf)
#: (round-off in y moves the row by about eps |y|; the factor covers the sums of the row's terms)
ROUND_OFF_FACTOR = 100.0


def scaled_constraint_tolerance(constr_viol_tol: float, row_scale, y) -> float:
    """IPOPT's ``constr_viol_tol`` on rows scaled by ``row_scale`` (g_scaled = s g, each of unit
    Jacobian norm) at the scaled variables ``y``: ``constr_viol_tol`` min(1, min s), so every
    row holds it unscaled, but never below the rows' round-off level ROUND_OFF_FACTOR eps
    max(1, |y|inf) (rows in large units, e.g. a force in N, have s << 1; the tolerance would sink
    below what any scaled row can reach and IPOPT stop at its acceptable level).  A row then holds
    max(constr_viol_tol, round-off / s) unscaled."""
    scale = np.asarray(row_scale, float)
    strict = float(constr_viol_tol) * min(1.0, float(scale.min())) if scale.size else float(constr_viol_tol)
    y = np.asarray(y, float)
    round_off = ROUND_OFF_FACTOR * np.finfo(float).eps * max(1.0, float(np.abs(y).max()) if y.size else 1.0)
    return max(strict, round_off)


@dataclass(frozen=True)
class NLPResult:
    """Outcome of one solve: primal/dual solution, status and cost of getting there."""

    name: str
    success: bool
    status: str
    message: str
    x: np.ndarray
    f: float
    g: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    iterations: int
    time_s: float
    max_violation: float
    most_violated: str | None = None
    stats: dict = field(default_factory=dict, repr=False, compare=False)

    def raise_if_failed(self) -> "NLPResult":
        """Return self when successful, else raise ``RuntimeError(self.message)``."""
        if not self.success:
            raise RuntimeError(self.message)
        return self


def _column(value, size: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(size, default)
    array = np.asarray(ca.DM(value) if isinstance(value, (ca.DM, ca.SX, ca.MX)) else value, dtype=float).ravel()
    if array.size == 1 and size != 1:
        return np.full(size, float(array[0]))
    if array.size != size:
        raise ValueError(f"expected {size} values, got {array.size}")
    return array


def constraint_violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> np.ndarray:
    """Per-row violation max(lbg - g, g - ubg, 0)."""
    return np.maximum(np.maximum(lbg - g, g - ubg), 0.0)


class _StopFlag(ca.Callback):
    """Iteration callback of nlpsol: returns 1 (stop the solver) once ``signum`` is set."""

    def __init__(self, name: str, n_x: int, n_g: int, n_p: int):
        ca.Callback.__init__(self)
        self.sizes = {"x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "f": 1, "lam_p": n_p}
        self.signum = None
        self.construct(name, {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.sizes.get(ca.nlpsol_out(i), 0), 1)

    def eval(self, arg):
        return [1 if self.signum is not None else 0]


def _stop_flag(name: str, problem) -> "_StopFlag | None":
    """The iteration callback for ``problem`` (a dict of symbols), or None when its sizes are unknown."""
    if not isinstance(problem, dict) or "x" not in problem:
        return None
    def size(key):
        value = problem.get(key)
        return 0 if value is None else int(value.numel()) if hasattr(value, "numel") else int(np.size(value))

    return _StopFlag(f"{name}_stop_flag", size("x"), size("g"), size("p"))


@contextmanager
def _signals_stop(flag: "_StopFlag | None"):
    """During the block (main thread only): SIGINT (and a Python-handled SIGTERM) set ``flag``;
    afterwards the signal goes to its previous handler (KeyboardInterrupt for SIGINT)."""
    if flag is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    flag.signum = None
    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(signum)
        if callable(handler):
            previous[signum] = signal.signal(signum, lambda number, frame: setattr(flag, "signum", number))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        caught, flag.signum = flag.signum, None
        if caught is not None:
            previous[caught](caught, None)


class NLPSolver:
    """An ``nlpsol`` built once and solved many times (multistarts, warm starts, sweeps).

    ``constraint_names``: one name per row of g (or None), used in failure messages.
    """

    def __init__(self, name: str, problem: dict, solver: str = "ipopt", options: dict | None = None,
                 constraint_names: Sequence[str] | None = None, accepted: Sequence[str] = ACCEPTED_STATUSES):
        self.name = name
        self.plugin = solver
        options = dict(ipopt_options() if options is None else options)
        self._stop = None if "iteration_callback" in options else _stop_flag(name, problem)
        if self._stop is not None:
            options["iteration_callback"] = self._stop
        self.solver = ca.nlpsol(name, solver, problem, options)
        self.n_x = int(self.solver.size1_in("x0"))
        self.n_g = int(self.solver.size1_in("lbg"))
        self.n_p = int(self.solver.size1_in("p"))
        if constraint_names is not None and len(constraint_names) != self.n_g:
            raise ValueError(f"{name}: {len(constraint_names)} constraint names for {self.n_g} constraints")
        self.constraint_names = None if constraint_names is None else tuple(constraint_names)
        self.accepted = tuple(accepted)

    def solve(self, x0, lbx=None, ubx=None, lbg=None, ubg=None, p=None, lam_x0=None, lam_g0=None) -> NLPResult:
        """Solve from ``x0`` (and optional multipliers for a warm start); never raises on failure."""
        lbg_, ubg_ = _column(lbg, self.n_g, 0.0), _column(ubg, self.n_g, 0.0)
        arguments = {"x0": _column(x0, self.n_x, 0.0), "lbx": _column(lbx, self.n_x, -np.inf),
                     "ubx": _column(ubx, self.n_x, np.inf), "lbg": lbg_, "ubg": ubg_}
        if self.n_p:
            arguments["p"] = _column(p, self.n_p, np.nan)
            if np.isnan(arguments["p"]).any():
                raise ValueError(f"{self.name}: parameter vector p missing or not finite")
        if lam_x0 is not None:
            arguments["lam_x0"] = _column(lam_x0, self.n_x, 0.0)
        if lam_g0 is not None:
            arguments["lam_g0"] = _column(lam_g0, self.n_g, 0.0)
        start = time.perf_counter()
        with _signals_stop(self._stop):
            solution = self.solver(**arguments)
        elapsed = time.perf_counter() - start
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", -1))
        success = status in self.accepted
        g = np.array(solution["g"]).ravel()
        violation = constraint_violation(g, lbg_, ubg_) if g.size else np.zeros(0)
        worst = None
        if violation.size and violation.max() > 0:
            row = int(np.argmax(violation))
            worst = self.constraint_names[row] if self.constraint_names else f"g[{row}]"
        max_violation = float(violation.max()) if violation.size else 0.0
        if success:
            message = f"{self.name}: {self.plugin} {status} in {iterations} iterations ({elapsed:.2f} s)"
        else:
            message = (f"{self.name}: {self.plugin} returned {status} after {iterations} iterations "
                       f"({elapsed:.2f} s)")
            if worst is not None:
                message += f"; most violated constraint {worst} by {max_violation:.3g}"
        return NLPResult(name=self.name, success=success, status=status, message=message,
                         x=np.array(solution["x"]).ravel(), f=float(solution["f"]), g=g,
                         lam_x=np.array(solution["lam_x"]).ravel(), lam_g=np.array(solution["lam_g"]).ravel(),
                         iterations=iterations, time_s=elapsed, max_violation=max_violation,
                         most_violated=worst, stats=dict(stats))


def solve_nlp(name: str, problem: dict, x0, *, lbx=None, ubx=None, lbg=None, ubg=None, p=None,
              lam_x0=None, lam_g0=None, solver: str = "ipopt", options: dict | None = None,
              constraint_names: Sequence[str] | None = None,
              accepted: Sequence[str] = ACCEPTED_STATUSES) -> NLPResult:
    """Build and solve once: ``NLPSolver(name, problem, ...).solve(x0, ...)``."""
    return NLPSolver(name, problem, solver, options, constraint_names, accepted).solve(
        x0, lbx, ubx, lbg, ubg, p, lam_x0, lam_g0)
