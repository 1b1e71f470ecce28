"""Direct multiple shooting over a discrete step, with per-step derivative kernels.

The dynamics are one discrete step of fixed size h between nodes t_k = k h, given as

* a residual ``R(x_k, x_{k+1}, c_{k-1}, c_k, c_{k+1}) = 0`` (state size rows; zero iff
  x_{k+1} is the step's result; e.g. the aircraft's ``defect``) and/or
* an explicit step ``F(x_k, c_{k-1}, c_k, c_{k+1}) -> x_{k+1}`` (first output; e.g.
  ``aircraft.step``, or a Newton solve of R built here when only R is given).

The horizon is N shooting intervals of M steps (K = N M steps).  Controls live on the
step nodes -1..K+1 and are parametrised per interval by *channels*
(:mod:`gkflight.ocp.controls`: linear or cubic Hermite, whose rate entries are the exact
derivative of the angle, held with rate 0 outside the horizon); the NLP variables w = [states,
control coefficients] and their bounds are :mod:`gkflight.ocp.variables`.

Two forms (``form=``):

* ``"residual"`` (default; the faster one, see docs/ocp.md): every step state is a variable and
  every step's residual an equality constraint (discrete mechanics and optimal control);
* ``"nested"``: only the N+1 interval-node states are variables; the defect of interval i is
  x_{i+1} - F^M(x_i, controls), derivatives through the M explicit steps.

Derivatives (the expensive part of every IPOPT iteration) come from per-stage kernels
(:mod:`gkflight.ocp.kernels`): the stage function of its local variables z (residual: z =
[x_k, x_{k+1}, v_{k-1}, v_k, v_{k+1}], v the channel values and rates at a node), its Jacobian
and its Lagrangian-Hessian block, built once in SX, ``map``-ped over all stages and scattered
into the NLP's ``jac_g`` / ``hess_lag`` by constant sparse matrices (z is affine in the NLP
variables).  The NLP is never expanded or
JIT-compiled as a whole; the mapped kernels can be C-compiled and cached
(``compile_kernels=True``, the rollout's ``compile_function``).

Objective and small constraints (final state, a pitch target at one node) are ordinary CasADi
expressions of a :class:`ProblemView`, differentiated by CasADi.  Variables are scaled by
nominal magnitudes, constraint rows by their Jacobian row norms at the initial guess.
Every solve goes through :class:`gkflight.ocp.nlp.NLPSolver`.
"""
from __future__ import annotations

import time
from typing import Callable, Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sps

from .controls import CHANNEL_KINDS, ControlChannel, ControlParametrisation, hermite_weights
from .kernels import StageGroup, csc_dm, scatter_matrix, sx_capable
from .nlp import NLPResult, NLPSolver, ipopt_options
from .problem import NodeConstraint, ProblemView, ShootingSolution, StepModel
from .variables import VariableLayout

__all__ = ["CHANNEL_KINDS", "FORMS", "ControlChannel", "MultipleShooting", "NodeConstraint", "ProblemView",
           "ShootingSolution", "StepModel", "hermite_weights"]

FORMS = ("residual", "nested")


# ----------------------------------------------------------------------------------------
# the transcription
# ----------------------------------------------------------------------------------------
class MultipleShooting:
    """Direct multiple shooting of ``model`` over ``n_intervals`` x ``steps_per_interval`` steps.

    ``x_initial``: fixed initial state (None: free, bounded by the state bounds).
    ``objective(view) -> MX`` scalar; ``constraints``: :class:`NodeConstraint` (kernel-derived)
    and ``extra_constraints``: list of (name, callable(view) -> MX, lower, upper) (CasADi AD; keep
    them small).  ``state_lower/upper/nominal`` (n_x) hold at every state variable.
    ``fix_initial_controls``: channel values (and rates) at node 0 fixed to ``base_control``.
    ``model_parameter``: the default q of a model with ``n_params`` (``solve`` takes another).
    ``compile_kernels``: C-compile the derivative kernels (cached); ``kernel_blocks`` (1, B or
    "auto"): the dynamics' Jacobian and Hessian kernels split into B blocks each, small C
    functions (:class:`~gkflight.ocp.kernels.StageGroup`); ``compile_flags``: gcc flags.
    """

    def __init__(self, model: StepModel, channels: Sequence[ControlChannel], base_control,
                 n_intervals: int, steps_per_interval: int, *, form: str = "residual",
                 x_initial=None, objective: Callable | None = None,
                 constraints: Sequence[NodeConstraint] = (), extra_constraints: Sequence = (),
                 state_lower=None, state_upper=None, state_nominal=None,
                 fix_initial_controls: bool = False, compile_kernels: bool = False,
                 kernel_blocks=1, compile_flags=None, model_parameter=None, name: str = "shooting"):
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        build_start = time.perf_counter()
        self.model, self.form, self.name = model, form, name
        self.N, self.M = int(n_intervals), int(steps_per_interval)
        if self.N < 1 or self.M < 1:
            raise ValueError("need at least one interval and one step per interval")
        self.K = self.N * self.M
        self.h = float(model.h)
        self.n_model_parameters = int(model.n_params)
        self.model_parameter = self.model_parameter_value(np.zeros(self.n_model_parameters)
                                                          if model_parameter is None else model_parameter)
        self._q = ca.MX.sym("theta", self.n_model_parameters)
        base = np.asarray(base_control, float).ravel()
        if base.size != model.n_c:
            raise ValueError(f"base_control has {base.size} entries, the control {model.n_c}")
        self.controls = ControlParametrisation(channels, base, self.N, self.M, self.h)
        self.x_initial = None if x_initial is None else np.asarray(x_initial, float).ravel()
        state_steps = range(self.K + 1) if form == "residual" else (i * self.M for i in range(self.N + 1))
        self.variables = VariableLayout.build(self.controls, model.n_x, state_steps, state_lower=state_lower,
                                              state_upper=state_upper, state_nominal=state_nominal,
                                              x_initial=self.x_initial, fix_initial_controls=fix_initial_controls)
        self._y = ca.MX.sym("y", self.n_w)
        self.view = self._problem_view()
        self.groups = [self._dynamics_group(compile_kernels, kernel_blocks, compile_flags)]
        self.groups += [self._node_group(constraint, compile_kernels) for constraint in constraints]
        self._group_bounds = [(np.zeros(self.groups[0].n_s * model.n_x), np.zeros(self.groups[0].n_s * model.n_x))]
        for constraint, group in zip(constraints, self.groups[1:]):
            lo = np.broadcast_to(np.asarray(constraint.lower, float), (group.n_s, group.n_r)).ravel()
            hi = np.broadcast_to(np.asarray(constraint.upper, float), (group.n_s, group.n_r)).ravel()
            self._group_bounds.append((lo, hi))
        self.f_expr = ca.MX(0) if objective is None else objective(self.view)
        self._small_constraints(extra_constraints)
        self.compile_time_s = sum(g.compile_time_s for g in self.groups)
        self.build_time_s = time.perf_counter() - build_start
        self._solvers = {}
        self._scaled_for = None

    # -- sizes and layout -----------------------------------------------------------------------
    @property
    def channels(self) -> tuple:
        return self.controls.channels

    @property
    def base_control(self) -> np.ndarray:
        return self.controls.base_control

    @property
    def state_steps(self) -> tuple:
        return self.variables.state_steps

    @property
    def n_w(self) -> int:
        return self.variables.n_w

    @property
    def n_coefficients(self) -> int:
        """Number of control coefficients (the tail of w)."""
        return self.controls.n_coefficients

    @property
    def nominal(self) -> np.ndarray:
        return self.variables.nominal

    @property
    def lbw(self) -> np.ndarray:
        return self.variables.lower

    @property
    def ubw(self) -> np.ndarray:
        return self.variables.upper

    @property
    def solvers(self) -> dict:
        """The NLP solvers built so far, by (plugin, options) key (one build serves every solve)."""
        return dict(self._solvers)

    def _problem_view(self) -> ProblemView:
        w = self._y * ca.DM(self.nominal)
        n_x, n_states = self.model.n_x, self.variables.n_state_values
        C, ch_values, ch_rates = self.controls.symbolic(w[n_states:])
        states = {k: w[j * n_x:(j + 1) * n_x] for j, k in enumerate(self.state_steps)}
        return ProblemView(self.h, self.N, self.M, self.state_steps, states, ch_values, ch_rates, C)

    def _small_constraints(self, extra_constraints) -> None:
        """The extra constraints (CasADi AD of the view) and the channels' bound rows
        (linear in y, :meth:`~gkflight.ocp.controls.ControlParametrisation.bound_rows`)."""
        extra_g, extra_lo, extra_hi, extra_names = [], [], [], []
        for name_, builder, lo, hi in extra_constraints:
            expr = ca.vec(builder(self.view))
            extra_g.append(expr)
            extra_lo.append(np.broadcast_to(np.asarray(lo, float), expr.shape[0]))
            extra_hi.append(np.broadcast_to(np.asarray(hi, float), expr.shape[0]))
            extra_names += [name_] if expr.shape[0] == 1 else [f"{name_}[{i}]" for i in range(expr.shape[0])]
        n_states = self.variables.n_state_values
        for channel in self.channels:
            rows = self.controls.bound_rows(channel)
            if not rows:
                continue
            A = sps.lil_matrix((len(rows), self.n_w))
            for r, (name_, coefficients, lo, hi, nominal) in enumerate(rows):
                for col, value in coefficients.items():
                    A[r, n_states + col] = value * self.nominal[n_states + col] / nominal
                extra_lo.append(np.array([lo / nominal]))
                extra_hi.append(np.array([hi / nominal]))
                extra_names.append(name_)
            extra_g.append(ca.mtimes(csc_dm(A.tocsr()), self._y))
        self.extra_g = ca.vertcat(*extra_g) if extra_g else ca.MX(0, 1)
        self.extra_lbg = np.concatenate(extra_lo) if extra_lo else np.zeros(0)
        self.extra_ubg = np.concatenate(extra_hi) if extra_hi else np.zeros(0)
        self.extra_names = extra_names

    # -- stage groups (local z of a stage as rows of a sparse matrix in y) -------------------
    def _state_rows(self, k: int) -> sps.csr_matrix:
        return self.variables.state_rows(k)

    def _control_rows(self, node: int) -> sps.csr_matrix:
        return self.variables.control_rows(self.controls, node)

    def _reduced_to_full(self, function_of_c, n_controls_in: int, n_states_in: int, name: str, sx: bool,
                         n_params: int = 0):
        """Wrap F(x..., c...[, q]) into F(z[, q]) with z = [x..., v...], c = base + P v; in SX when
        ``sx`` (every Function it calls is SX-capable), else MX."""
        kind = ca.SX if sx else ca.MX
        n_x, n_v = self.model.n_x, self.controls.n_v
        z = kind.sym("z", n_states_in * n_x + n_controls_in * n_v)
        q = [kind.sym("theta", n_params)] if n_params else []
        xs = [z[i * n_x:(i + 1) * n_x] for i in range(n_states_in)]
        start = n_states_in * n_x
        cs = [self.controls.full_control(z[start + j * n_v:start + (j + 1) * n_v]) for j in range(n_controls_in)]
        return ca.Function(name, [z, *q], [function_of_c(*xs, *cs, *q)])

    def _dynamics_group(self, compile_kernels, kernel_blocks=1, compile_flags=None) -> StageGroup:
        model, M = self.model, self.M
        if self.form == "residual":
            residual = model.residual_function()
            sx = sx_capable(residual)
            if sx:
                residual = residual.expand()
            fn = self._reduced_to_full(lambda *args: residual(*args), 3, 2, "step_residual", sx,
                                       self.n_model_parameters)
            blocks = [sps.vstack([self._state_rows(k), self._state_rows(k + 1), self._control_rows(k - 1),
                                  self._control_rows(k), self._control_rows(k + 1)]) for k in range(self.K)]
            labels, n_stages = [f"step {k}" for k in range(self.K)], self.K
        else:
            step = model.step_function()

            def defect(x, xn, *cs):
                q = list(cs[M + 3:])
                state = x
                for m in range(M):   # building only: M chained steps of one interval
                    state = step(state, cs[m], cs[m + 1], cs[m + 2], *q)
                return xn - state
            fn = self._reduced_to_full(defect, M + 3, 2, "interval_defect", sx_capable(step), self.n_model_parameters)
            blocks = [sps.vstack([self._state_rows(i * M), self._state_rows(i * M + M)]
                                 + [self._control_rows(i * M - 1 + m) for m in range(M + 3)]) for i in range(self.N)]
            labels, n_stages = [f"interval {i}" for i in range(self.N)], self.N
        selection = sps.vstack(blocks).tocsr()
        return StageGroup("dynamics", fn, selection, np.zeros(selection.shape[0]), n_stages,
                          model.state_names, labels, self.n_w, compile_kernels, kernel_blocks, compile_flags)

    def _node_group(self, constraint: NodeConstraint, compile_kernels) -> StageGroup:
        steps = self.state_steps if constraint.steps is None else tuple(int(k) for k in constraint.steps)
        states, controls = tuple(constraint.state_offsets), tuple(constraint.control_offsets)
        for k in steps:
            for o in states:
                if not self.variables.has_state(k + o):
                    raise ValueError(f"constraint {constraint.name!r}: step {k + o} is not a state variable of the "
                                     f"{self.form} form")
            if not all(-1 <= k + o <= self.K + 1 for o in controls):
                raise ValueError(f"constraint {constraint.name!r}: a control of step {k} lies outside nodes -1..K+1")
        function = constraint.function
        fn = self._reduced_to_full(lambda *args: function(*args), len(controls), len(states),
                                   f"{constraint.name}_kernel", sx_capable(function))
        selection = sps.vstack([sps.vstack([self._state_rows(k + o) for o in states]
                                           + [self._control_rows(k + o) for o in controls]) for k in steps]).tocsr()
        n_r = int(function.size1_out(0))
        return StageGroup(constraint.name, fn, selection, np.zeros(selection.shape[0]), len(steps),
                          [str(i) for i in range(n_r)], [f"step {k}" for k in steps], self.n_w, compile_kernels)

    # -- variables <-> arrays ----------------------------------------------------------------
    def pack(self, states, control_coefficients) -> np.ndarray:
        """w from states at ``state_steps`` ((len, n_x) or all K+1 steps) and the coefficients u."""
        return self.variables.pack(states, control_coefficients, self.K)

    def coefficients_from_channels(self, values: dict, rates: dict | None = None) -> np.ndarray:
        """u from channel node values {name: (N+1,)} (and rates for hermite channels; default 0)."""
        return self.controls.coefficients_from_channels(values, rates)

    def node_controls(self, control_coefficients) -> np.ndarray:
        """Full controls at nodes -1..K+1, array (K+3, n_c)."""
        return self.controls.node_controls(control_coefficients)

    def controls_at(self, control_coefficients, times) -> np.ndarray:
        """Full controls (len(times), n_c) of the same interpolants at arbitrary times (s)."""
        return self.controls.controls_at(control_coefficients, times)

    def channels_of(self, control_coefficients):
        """({name: node values}, {name: node rates or None}) of the coefficients."""
        return self.controls.channels_of(control_coefficients)

    def model_parameter_value(self, value) -> np.ndarray:
        """The model parameter q as an array (``value``, default the one given at construction)."""
        q = np.asarray(self.model_parameter if value is None else value, float).ravel()
        if q.size != self.n_model_parameters or not np.all(np.isfinite(q)):
            raise ValueError(f"{self.name}: model parameter needs {self.n_model_parameters} finite values, got {q}")
        return q

    def _model_parameter_columns(self, q: np.ndarray, n: int) -> list:
        return [np.tile(q[:, None], (1, n))] if self.n_model_parameters else []

    def rollout(self, x0, control_coefficients, model_parameter=None) -> np.ndarray:
        """States (K+1, n_x) of the explicit step under the parametrised controls (one mapaccum)."""
        C = self.node_controls(control_coefficients).T
        F = self.model.step_function().mapaccum("shooting_rollout", self.K)
        q = self._model_parameter_columns(self.model_parameter_value(model_parameter), self.K)
        X = np.array(F(np.asarray(x0, float), C[:, :self.K], C[:, 1:self.K + 1], C[:, 2:self.K + 2], *q))
        return np.vstack([np.asarray(x0, float)[None, :], X.T])

    def initial_guess(self, x0, control_coefficients, model_parameter=None) -> np.ndarray:
        """w from a rollout of the explicit step from x0 under ``control_coefficients``."""
        return self.pack(self.rollout(x0, control_coefficients, model_parameter), control_coefficients)

    # -- constraint scaling and multipliers ----------------------------------------------------
    @property
    def constraints_scaled(self) -> bool:
        """True once the constraint rows are scaled (the first solve, or :meth:`scale_constraints`)."""
        return self._scaled_for is not None

    def scale_constraints(self, y0: np.ndarray, model_parameter=None) -> None:
        """Scale every kernel row by 1 / its Jacobian row norm at the scaled variables ``y0``
        (and ``model_parameter``); the first solve does this at its guess."""
        q = self.model_parameter_value(model_parameter)
        for group in self.groups:
            norms = group.jacobian_row_norms(y0, q)
            group.row_scale = 1.0 / np.maximum(norms, 1e-8)
        self._scaled_for = np.array(y0, float)

    def reset_constraint_scaling(self) -> None:
        """Forget the row scaling: the next solve scales at its guess again (as a fresh build)."""
        self._scaled_for = None

    def row_scale(self) -> np.ndarray:
        """Scale of every constraint row (g_scaled = scale g; the small rows are unscaled)."""
        return np.concatenate([group.row_scale for group in self.groups] + [np.ones(len(self.extra_names))])

    def multipliers_by_group(self, lam_g) -> tuple:
        """(per stage group its unscaled multipliers, the small rows' multipliers) of the scaled
        constraint multipliers ``lam_g`` (lambda = scaled multiplier x row scale)."""
        parts, offset = [], 0
        for group in self.groups:
            n = group.n_s * group.n_r
            parts.append(lam_g[offset:offset + n] * group.row_scale)
            offset += n
        return parts, lam_g[offset:]

    def multipliers_from_groups(self, parts, extra) -> np.ndarray:
        """Scaled lam_g from per-group unscaled multipliers and the small rows' (the inverse of
        :meth:`multipliers_by_group`); ValueError when the sizes differ from this NLP's rows."""
        if [np.size(p) for p in parts] != [g.n_s * g.n_r for g in self.groups] or np.size(extra) != len(self.extra_names):
            raise ValueError(f"{self.name}: multipliers of other constraint rows than this NLP's")
        return np.concatenate([part / group.row_scale for part, group in zip(parts, self.groups)] + [extra])

    def scaled_constraint_bounds(self) -> tuple:
        """(lbg, ubg) of the scaled rows."""
        lbg = np.concatenate([lo for lo, _ in self._group_bounds] + [self.extra_lbg])
        ubg = np.concatenate([hi for _, hi in self._group_bounds] + [self.extra_ubg])
        scale = self.row_scale()
        return lbg * scale, ubg * scale

    # -- NLP ------------------------------------------------------------------------------------
    def _kernel_jacobian(self, y, p, offsets, n_g):
        """jac_g of the kernel rows: every group's Jacobian non-zeros scattered (constant matrix)."""
        rows, cols, srcs, coeffs, src_offset, nz_parts = [], [], [], [], 0, []
        for group, row_offset in zip(self.groups, offsets[:-1]):
            r, c, s, a = group.jacobian_scatter(int(row_offset), n_g)
            rows.append(r); cols.append(c); srcs.append(s + src_offset); coeffs.append(a)
            src_offset += group.n_jac_source
            nz_parts.append(group.jacobian_nonzeros(y, p))
        return scatter_matrix(np.concatenate(rows), np.concatenate(cols), np.concatenate(srcs),
                              np.concatenate(coeffs), src_offset, (n_g, self.n_w), ca.vertcat(*nz_parts))

    def _kernel_hessian(self, y, p, lam_g, offsets):
        """Upper Hessian of the kernel rows' Lagrangian part, scattered like the Jacobian."""
        a_, b_, s_, c_, src_offset, nz_parts = [], [], [], [], 0, []
        for group, row_offset in zip(self.groups, offsets[:-1]):
            a, b, s, coeff = group.hessian_scatter()
            a_.append(a); b_.append(b); s_.append(s + src_offset); c_.append(coeff)
            src_offset += group.n_hess_source
            nz_parts.append(group.hessian_nonzeros(y, lam_g[int(row_offset):int(row_offset) + group.n_s * group.n_r],
                                                   p))
        return scatter_matrix(np.concatenate(a_), np.concatenate(b_), np.concatenate(s_),
                              np.concatenate(c_), src_offset, (self.n_w, self.n_w), ca.vertcat(*nz_parts))

    def nlp_problem(self):
        """(problem dict, derivative Functions, lbg, ubg, names) of the scaled NLP."""
        y, p = self._y, self._q
        g_parts = [group.residual(y, p) for group in self.groups]
        offsets = np.concatenate([[0], np.cumsum([group.n_s * group.n_r for group in self.groups])])
        n_kernel_rows = int(offsets[-1])
        n_g = n_kernel_rows + int(self.extra_g.shape[0])
        g = ca.vertcat(*g_parts, self.extra_g)
        jac_kernel = self._kernel_jacobian(y, p, offsets, n_g)
        jac_extra = ca.jacobian(self.extra_g, y)
        jac = jac_kernel + ca.vertcat(ca.MX(n_kernel_rows, self.n_w), jac_extra) if self.extra_g.shape[0] else jac_kernel
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
        hess_kernel = self._kernel_hessian(y, p, lam_g, offsets)
        small = lam_f * self.f_expr
        if self.extra_g.shape[0]:
            small = small + ca.dot(lam_g[n_kernel_rows:], self.extra_g)
        hess = ca.triu(hess_kernel + ca.triu(ca.hessian(small, y)[0]))
        f = self.f_expr
        functions = {
            "grad_f": ca.Function("grad_f", [y, p], [f, ca.gradient(f, y)], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("jac_g", [y, p], [g, jac], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function("hess_lag", [y, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"],
                                    ["triu_hess_gamma_x_x"]),
        }
        lbg, ubg = self.scaled_constraint_bounds()
        names = [n for group in self.groups for n in group.row_names] + self.extra_names
        return {"x": y, "f": f, "g": g, "p": p}, functions, lbg, ubg, names

    def solver(self, solver: str = "ipopt", options: dict | None = None) -> NLPSolver:
        key = (solver, repr(sorted((options or {}).items())))
        if key not in self._solvers:
            problem, functions, _, _, names = self.nlp_problem()
            opts = dict(ipopt_options() if options is None else options)
            if "grad_f" in ca.nlpsol_options(solver):   # custom derivatives where the plugin takes them
                opts.update(functions)
            self._solvers[key] = NLPSolver(self.name, problem, solver, opts, constraint_names=names)
        return self._solvers[key]

    def solve(self, guess, *, lam_x=None, lam_g=None, options: dict | None = None, solver: str = "ipopt",
              scale_constraints: bool = True, model_parameter=None) -> ShootingSolution:
        """Solve from ``guess`` (w, unscaled; or a ShootingSolution of this transcription to warm
        start primal and dual: pass IPOPT ``warm_start_init_point='yes'`` in ``options``) at the
        model parameter ``model_parameter`` (default: the one given at construction).  The
        constraint rows are scaled once, at the first solve's guess and parameter, so that the
        multipliers of one solve warm-start the next."""
        q = self.model_parameter_value(model_parameter)
        if isinstance(guess, ShootingSolution):
            y0, lam_x, lam_g = guess.y, guess.lam_x if lam_x is None else lam_x, guess.lam_g if lam_g is None else lam_g
        else:
            w0 = np.asarray(guess, float).ravel()
            if w0.size != self.n_w:
                raise ValueError(f"guess has {w0.size} values, the NLP {self.n_w}")
            y0 = w0 / self.nominal
        if scale_constraints and not self.constraints_scaled:
            self.scale_constraints(y0, q)
        start = time.perf_counter()
        nlp_solver = self.solver(solver, options)
        setup_s = time.perf_counter() - start
        lbg, ubg = self.scaled_constraint_bounds()
        lby, uby = self.lbw / self.nominal, self.ubw / self.nominal
        cpu_start = time.process_time()
        result = nlp_solver.solve(np.clip(y0, lby, uby), lby, uby, lbg, ubg, p=q if self.n_model_parameters else None,
                                  lam_x0=lam_x, lam_g0=lam_g)
        return self._solution(result, setup_s, time.process_time() - cpu_start, q)

    def _solution(self, result: NLPResult, setup_s: float, cpu_s: float, q: np.ndarray) -> ShootingSolution:
        node_states, u = self.variables.split(result.x * self.nominal)
        dyn = self.groups[0]
        defect_scaled = result.g[:dyn.n_s * dyn.n_r]
        max_defect = float(np.max(np.abs(defect_scaled / dyn.row_scale))) if defect_scaled.size else 0.0
        states = node_states if self.form == "residual" else self._fill_intervals(node_states, u, q)
        values, rates = self.channels_of(u)
        timing = {"build_s": self.build_time_s, "compile_s": self.compile_time_s, "solver_setup_s": setup_s,
                  "solve_s": result.time_s, "solve_cpu_s": cpu_s}
        return ShootingSolution(nlp=result, form=self.form, times=self.h * np.arange(self.K + 1), states=states,
                                controls=self.node_controls(u), channel_values=values, channel_rates=rates,
                                max_defect=max_defect, objective=result.f, control_coefficients=u, y=result.x,
                                lam_x=result.lam_x, lam_g=result.lam_g, timing=timing, model_parameter=q)

    def _fill_intervals(self, node_states, u, q):
        """Nested form: the steps inside each interval from its node state (one mapped rollout)."""
        C = self.node_controls(u).T
        F = self.model.step_function().mapaccum("interval_rollout", self.M).map(self.N)
        idx = np.arange(self.M)
        starts = np.arange(self.N) * self.M
        cp = np.hstack([C[:, s + idx] for s in starts])
        c = np.hstack([C[:, s + idx + 1] for s in starts])
        cn = np.hstack([C[:, s + idx + 2] for s in starts])
        X = np.array(F(node_states[:-1].T, cp, c, cn, *self._model_parameter_columns(q, self.N * self.M)))
        return np.vstack([node_states[:1], X.T])
