"""Direct multiple shooting over a discrete step, with per-step derivative kernels.

The dynamics are one discrete step of fixed size h between nodes t_k = k h, given as

* a residual ``R(x_k, x_{k+1}, c_{k-1}, c_k, c_{k+1}) = 0`` (state size rows; zero iff
  x_{k+1} is the step's result; e.g. the aircraft's ``defect``) and/or
* an explicit step ``F(x_k, c_{k-1}, c_k, c_{k+1}) -> x_{k+1}`` (first output; e.g.
  ``aircraft.step``, or a Newton solve of R built here when only R is given).

The horizon is N shooting intervals of M steps (K = N M steps).  Controls live on the
step nodes -1..K+1 and are parametrised per interval by *channels* (:class:`ControlChannel`):

* ``linear``: node values u_i at the interval nodes t = i M h, piecewise linear between them;
* ``hermite``: value a_i and rate a'_i at the interval nodes, the cubic Hermite interpolant
  in between, whose exact derivative is written into the channel's rate entries (so a wing's
  joint-rate controls are the derivative of its angle controls, node by node).

A channel may drive several control entries (symmetric wings); entries no channel drives keep
the ``base_control`` value.  Outside the horizon the values are held, with rate 0 (as the
simulator's Hermite schedules): c_{-1}, c_{K+1} have the values of c_0, c_K.

Two forms (``form=``):

* ``"residual"`` (default; the faster one, see docs/ocp.md): every step state is a variable and
  every step's residual an equality constraint (discrete mechanics and optimal control);
* ``"nested"``: only the N+1 interval-node states are variables; the defect of interval i is
  x_{i+1} - F^M(x_i, controls), derivatives through the M explicit steps.

Derivatives (the expensive part of every IPOPT iteration) come from per-stage kernels: the
stage function of its local variables z (residual: z = [x_k, x_{k+1}, v_{k-1}, v_k, v_{k+1}],
v the channel values and rates at a node), its Jacobian and its Lagrangian-Hessian block, built
once in SX, ``map``-ped over all stages and scattered into the NLP's ``jac_g`` / ``hess_lag``
by constant sparse matrices (z is affine in the NLP variables).  The NLP is never expanded or
JIT-compiled as a whole; the mapped kernels can be C-compiled and cached
(``compile_kernels=True``, the rollout's ``compile_function``).

Objective and small constraints (final state, a pitch target at one node) are ordinary CasADi
expressions of a :class:`ProblemView`, differentiated by CasADi.  Variables are scaled by
nominal magnitudes, constraint rows by their Jacobian row norms at the initial guess.
Every solve goes through :class:`gkflight.ocp.nlp.NLPSolver`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sps

from .nlp import NLPResult, NLPSolver, ipopt_options

FORMS = ("residual", "nested")
CHANNEL_KINDS = ("linear", "hermite")


# ----------------------------------------------------------------------------------------
# problem description
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StepModel:
    """The discrete dynamics: state/control sizes, step size and the step as residual and/or Function.

    ``residual(x, x_next, c_prev, c, c_next) -> r`` (n_x rows), ``step(x, c_prev, c, c_next) ->
    x_next`` (first output).  At least one is needed; ``state_names`` label the residual rows
    (failure messages name the most violated one).  ``n_params`` > 0: both take a trailing
    model-parameter input theta (n_params), e.g. a homotopy parameter; the transcription passes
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
        return [kind.sym("theta", self.n_params)] if self.n_params else []

    def residual_function(self) -> ca.Function:
        """R(x, x_next, c_prev, c, c_next[, theta]); from the explicit step as x_next - F(...) if not given."""
        if self.residual is not None:
            return self.residual
        x, xn = ca.MX.sym("x", self.n_x), ca.MX.sym("x_next", self.n_x)
        cs = [ca.MX.sym(n, self.n_c) for n in ("c_prev", "c", "c_next")] + self._params(ca.MX)
        return ca.Function("step_defect", [x, xn, *cs], [xn - self.step(x, *cs)[0]])

    def step_function(self) -> ca.Function:
        """F(x, c_prev, c, c_next[, theta]) -> x_next; a Newton solve of the residual if no step is given."""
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
class ControlChannel:
    """One parametrised control: ``targets`` entries of the control vector get its value,
    ``rate_targets`` (hermite only) its time derivative.  Bounds hold at every time (hermite:
    by linear rows on the Bezier control points, since the cubic can overshoot its node values)."""

    name: str
    targets: tuple
    lower: float = -math.inf
    upper: float = math.inf
    nominal: float = 1.0
    kind: str = "linear"
    rate_targets: tuple = ()
    rate_lower: float = -math.inf
    rate_upper: float = math.inf
    rate_nominal: float = 1.0

    def __post_init__(self):
        if self.kind not in CHANNEL_KINDS:
            raise ValueError(f"channel {self.name!r}: kind must be one of {CHANNEL_KINDS}, got {self.kind!r}")
        if self.rate_targets and self.kind != "hermite":
            raise ValueError(f"channel {self.name!r}: rate targets need kind='hermite'")
        if not self.lower <= self.upper or not self.rate_lower <= self.rate_upper:
            raise ValueError(f"channel {self.name!r}: lower bound above upper bound")
        if not (self.nominal > 0 and self.rate_nominal > 0):
            raise ValueError(f"channel {self.name!r}: nominal values must be positive")

    @property
    def hermite(self) -> bool:
        return self.kind == "hermite"


@dataclass(frozen=True)
class NodeConstraint:
    """``lower <= function(x_k, c_k) <= upper`` at the given step indices (``steps``;
    None = every step 0..K).  In the nested form only interval-node steps exist."""

    name: str
    function: ca.Function
    lower: Sequence[float] | float
    upper: Sequence[float] | float
    steps: Sequence[int] | None = None


# ----------------------------------------------------------------------------------------
# interpolation
# ----------------------------------------------------------------------------------------
def hermite_weights(s: np.ndarray, duration: float):
    """Cubic Hermite basis on [0, 1] scaled to an interval of ``duration``:
    value = w0 a_0 + w1 a'_0 + w2 a_1 + w3 a'_1 and its time derivative (columns of two arrays)."""
    s = np.asarray(s, float)
    value = np.column_stack([2 * s**3 - 3 * s**2 + 1, (s**3 - 2 * s**2 + s) * duration,
                             -2 * s**3 + 3 * s**2, (s**3 - s**2) * duration])
    rate = np.column_stack([(6 * s**2 - 6 * s) / duration, 3 * s**2 - 4 * s + 1,
                            (-6 * s**2 + 6 * s) / duration, 3 * s**2 - 2 * s])
    return value, rate


def _csc_dm(matrix) -> ca.DM:
    m = sps.csc_matrix(matrix)
    m.sort_indices()
    return ca.DM(ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist()), m.data.tolist())


def _sparsity_triplets(sp: ca.Sparsity):
    rows, cols = sp.get_triplet()
    return np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)


def _expand_rows(csr: sps.csr_matrix, rows: np.ndarray):
    """For every entry of ``rows``: the (column, value) pairs of that CSR row, as flat arrays
    with the index of the originating entry."""
    starts, ends = csr.indptr[rows], csr.indptr[rows + 1]
    counts = ends - starts
    origin = np.repeat(np.arange(rows.size), counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    positions = np.repeat(starts, counts) + offsets
    return origin, csr.indices[positions].astype(np.int64), csr.data[positions]


# ----------------------------------------------------------------------------------------
# stage groups: one kernel, many stages, affine local variables
# ----------------------------------------------------------------------------------------
#: Target size of one derivative-kernel block (SX instructions) when the kernels are split
#: (``kernel_blocks="auto"``): gcc's time grows faster than linearly with the size of one C
#: function (9.9 MB, the 12-strip GK Hessian: 277 s at -O1, about 28 s/MB; 1.2 MB: about 12 s/MB),
#: so blocks of about 1 MB of C each (roughly 28 bytes per instruction) compile at the small-code
#: rate, in parallel, into one library (docs/ocp.md, "Compiled kernels").
KERNEL_BLOCK_INSTRUCTIONS = 20_000
#: gcc flags of split kernels (``compile_flags`` overrides): -O0 compiles a block of 45k
#: instructions (1.08 MB of C, 12 strips) in 2.2 s against 31.9 s at -O1 and 93.9 s at -O2, and
#: runs it 2.8x slower than -O1 (0.065 against 0.023 s over 350 steps); over a cold solve of
#: 40-150 iterations the compile time dominates (docs/ocp.md, "Compiled kernels").
KERNEL_BLOCK_FLAGS = ("-O0",)


def _packed_edges(costs: np.ndarray, target: float) -> list:
    """Edges 0 = e_0 < ... < e_B = len(costs) of contiguous blocks, each closed before its cost
    would exceed ``target`` (a block holds at least one item)."""
    edges, total = [0], 0.0
    for i, cost in enumerate(np.asarray(costs, float)):
        if total > 0 and total + cost > target:
            edges.append(i)
            total = 0.0
        total += cost
    return edges + [len(costs)]


class _KernelPiece:
    """One derivative kernel (or one block of it): ``function`` (mapped over the stages) whose
    output non-zeros, stage by stage, are the entries (``rows``, ``cols``) of the stage's local
    Jacobian or Hessian; ``mirror``: Hessian entries of the upper triangle only, each (i, j),
    i < j, also standing for (j, i)."""

    def __init__(self, function: ca.Function, rows: np.ndarray, cols: np.ndarray, mirror: bool = False,
                 instructions: int = 0):
        self.function, self.rows, self.cols, self.mirror = function, rows, cols, mirror
        self.instructions = int(instructions)   # of one stage (SX)

    @property
    def n_entries(self) -> int:
        return int(self.rows.size)


class _StageGroup:
    """``n_s`` evaluations of one Function r = F(z[, theta]) at z_s = S_s y + z0_s (y the scaled
    NLP variables; theta the model parameter, the same for every stage, not differentiated).

    Builds the mapped residual, Jacobian and Lagrangian-Hessian kernels and the constant sparse
    matrices that scatter their non-zeros into the NLP's Jacobian rows and (upper) Hessian.

    ``kernel_blocks`` (1: one Jacobian and one Hessian kernel; B > 1 or "auto"): the Jacobian
    split into row blocks (each ``jacobian(r[rows], z)``) and the Hessian into column blocks of
    its upper triangle (each the Jacobian of the Lagrangian's gradient rows 0..j with respect to
    the block's columns j, forward over reverse; entries i <= j kept), each its own SX Function,
    pruned to what its outputs need, so that compiled (``compile_kernels``) every block is a
    small C function (``KERNEL_BLOCK_INSTRUCTIONS``; "auto" picks the count from the unsplit
    kernels' sizes).  The blocks give the same derivatives to round-off.
    """

    def __init__(self, name: str, function: ca.Function, selection: sps.csr_matrix, offset: np.ndarray,
                 n_stages: int, row_names: Sequence[str], stage_labels: Sequence[str], n_y: int,
                 compile_kernels: bool = False, kernel_blocks=1, compile_flags=None):
        self.name, self.n_s, self.n_y = name, int(n_stages), int(n_y)
        self.n_z = int(function.size1_in(0))
        self.n_r = int(function.size1_out(0))
        self.n_q = int(function.size1_in(1)) if function.n_in() > 1 else 0
        self.selection, self.offset = selection.tocsr(), np.asarray(offset, float)
        self.row_names = [f"{name}[{label}].{row}" for label in stage_labels for row in row_names]
        kind = ca.SX
        z, lam, q = kind.sym("z", self.n_z), kind.sym("lam", self.n_r), kind.sym("theta", self.n_q)
        try:
            r = function(z, q) if self.n_q else function(z)
        except Exception:  # MX-only Functions (e.g. through a rootfinder): MX kernels
            kind = ca.MX
            z, lam, q = kind.sym("z", self.n_z), kind.sym("lam", self.n_r), kind.sym("theta", self.n_q)
            r = function(z, q) if self.n_q else function(z)
        jac = ca.jacobian(r, z)
        hess = ca.hessian(ca.dot(lam, r), z)[0]
        self.kernels = (ca.Function(f"{name}_r", [z, q], [r]), ca.Function(f"{name}_jac", [z, q], [jac]),
                        ca.Function(f"{name}_hess", [z, lam, q], [hess]))
        self.jac_sparsity = jac.sparsity()
        self.hess_sparsity = hess.sparsity()
        sizes = {"residual": self.kernels[0].n_instructions(), "jacobian": self.kernels[1].n_instructions(),
                 "hessian": self.kernels[2].n_instructions()} if kind is ca.SX else {}
        if kernel_blocks == "auto":
            jac_blocks = max(1, round(sizes.get("jacobian", 0) / KERNEL_BLOCK_INSTRUCTIONS))
            hess_blocks = max(1, round(sizes.get("hessian", 0) / KERNEL_BLOCK_INSTRUCTIONS))
        else:
            jac_blocks = hess_blocks = int(kernel_blocks)
        if (jac_blocks > 1 or hess_blocks > 1) and kind is not ca.SX:
            raise ValueError(f"{name}: kernel_blocks needs an SX stage Function")
        if jac_blocks < 1 or hess_blocks < 1:
            raise ValueError(f"{name}: kernel_blocks must be >= 1 or 'auto', got {kernel_blocks!r}")
        # theta is the same for every stage: not mapped (reduce_in)
        def mapped(kernel):
            return kernel.map(f"{kernel.name()}_map", "serial", self.n_s, [kernel.n_in() - 1], [])
        self.residual_kernel = mapped(self.kernels[0])
        jr, ji = _sparsity_triplets(self.jac_sparsity)
        if jac_blocks == 1:
            self.jacobian_pieces = [_KernelPiece(mapped(self.kernels[1]), jr, ji,
                                                 instructions=sizes.get("jacobian", 0))]
        else:
            self.jacobian_pieces = self._jacobian_blocks(r, z, q, jac_blocks, mapped)
        hi, hj = _sparsity_triplets(self.hess_sparsity)
        if hess_blocks == 1:
            self.hessian_pieces = [_KernelPiece(mapped(self.kernels[2]), hi, hj, instructions=sizes.get("hessian", 0))]
        else:
            self.hessian_pieces = self._hessian_blocks(r, z, lam, q, hess_blocks, mapped)
        #: SX instructions of one stage: residual, Jacobian, Hessian (unsplit) and of every block
        self.kernel_sizes = dict(sizes, jacobian_blocks=[p.instructions for p in self.jacobian_pieces],
                                 hessian_blocks=[p.instructions for p in self.hessian_pieces])
        self.compile_time_s = 0.0
        if compile_kernels:
            # the derivative kernels only: IPOPT's set-up differentiates g (nlp_grad, for the
            # multipliers) and a compiled external has no derivatives; the residual is cheap
            # (8.6k SX instructions a step against 349k for the Hessian at 12 strips, GK)
            start = time.perf_counter()
            self._compile(compile_flags)
            self.compile_time_s = time.perf_counter() - start
        self.row_scale = np.ones(self.n_s * self.n_r)
        self._build_scatter()

    def _jacobian_blocks(self, r, z, q, n_blocks, mapped):
        """Row blocks of the stage Jacobian of about equal cost (SX instructions of each row's own
        Jacobian, measured), contiguous."""
        costs = [ca.Function("row", [z, q], [ca.jacobian(r[i], z)]).n_instructions() for i in range(self.n_r)]
        pieces = []
        edges = _packed_edges(costs, sum(costs) / n_blocks)
        for b, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            block = ca.jacobian(r[lo:hi], z)
            br, bi = _sparsity_triplets(block.sparsity())
            kernel = ca.Function(f"{self.name}_jac{b}", [z, q], [block])
            pieces.append(_KernelPiece(mapped(kernel), br + lo, bi, instructions=kernel.n_instructions()))
        return pieces

    def _hessian_blocks(self, r, z, lam, q, n_blocks, mapped):
        """Column blocks of the upper triangle of the Lagrangian Hessian of about equal cost:
        block [j0, j1) is the Jacobian of the gradient's rows 0..j1-1 with respect to z[j0:j1]
        (forward over reverse: one directional derivative per column, which touches only what
        depends on that variable, so a column's cost is measured: the SX instructions of its
        own block), of which the entries i <= j are output (a vector)."""
        gradient = ca.gradient(ca.dot(lam, r), z)

        def block_function(lo, hi, name="column"):
            block = ca.jacobian(gradient[:hi], ca.vertcat(*[z[j] for j in range(lo, hi)]))
            rows, cols = _sparsity_triplets(block.sparsity())
            keep = rows <= cols + lo
            nz = [int(k) for k in np.flatnonzero(keep)]
            out = ca.vertcat(*[block.nz[k] for k in nz]) if nz else ca.SX(0, 1)
            return ca.Function(name, [z, lam, q], [out]), rows[keep], cols[keep] + lo
        costs = [block_function(j, j + 1)[0].n_instructions() for j in range(self.n_z)]
        edges = _packed_edges(costs, sum(costs) / n_blocks)
        pieces = []
        for b, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            kernel, rows, cols = block_function(lo, hi, f"{self.name}_hess{b}")
            pieces.append(_KernelPiece(mapped(kernel), rows, cols, mirror=True, instructions=kernel.n_instructions()))
        return pieces

    def _compile(self, flags):
        """C-compile the mapped derivative kernels: one piece as before (``compile_function``), several
        pieces as one library of one C unit each, compiled in parallel (``compile_library``)."""
        from gkflight.dynamics.compiled import compile_function, compile_library, find_compiler, generate_code
        pieces = self.jacobian_pieces + self.hessian_pieces
        if len(pieces) == 2:
            for piece in pieces:
                piece.function = compile_function(piece.function, flags=flags)
            return
        if find_compiler() is None:
            import warnings
            warnings.warn("no C compiler found; using the uncompiled CasADi kernels", stacklevel=3)
            return
        functions = [piece.function for piece in pieces]

        def units():
            made = []
            for function in functions:
                code = generate_code([function], function.name())
                made.append((code, tuple(used)))
            return made
        # the key: what is compiled (the serialised Functions), by which CasADi, with which flags
        used = list(KERNEL_BLOCK_FLAGS if flags is None else flags)
        key = "\n".join([ca.__version__, repr(used)] + [f.serialize() for f in functions])
        try:
            loaded = compile_library(units, f"{self.name}_kernels", lambda lib: [ca.external(f.name(), lib)
                                                                                 for f in functions],
                                     key_text=key)
        except RuntimeError as error:
            import warnings
            warnings.warn(f"{error}; using the uncompiled CasADi kernels", stacklevel=3)
            return
        for piece, function in zip(pieces, loaded):
            piece.function = function

    # -- constant scatter matrices --------------------------------------------------------
    def _build_scatter(self):
        n_s, n_z, n_r = self.n_s, self.n_z, self.n_r
        # Jacobian: entry e = (r, i) of stage s in piece b; its index among the kernels' output
        # non-zeros is offset_b + s n_b + e
        rows_, zrows, sources, offset = [], [], [], 0
        for piece in self.jacobian_pieces:
            n = piece.n_entries
            stage = np.repeat(np.arange(n_s), n)
            rows_.append(stage * n_r + np.tile(piece.rows, n_s))
            zrows.append(stage * n_z + np.tile(piece.cols, n_s))
            sources.append(offset + np.arange(n_s * n))
            offset += n_s * n
        rows, zrow, source = (np.concatenate(a) for a in (rows_, zrows, sources))
        self.n_jac_source = offset
        origin, cols, vals = _expand_rows(self.selection, zrow)
        self._jac_rows, self._jac_cols = rows[origin], cols
        self._jac_source, self._jac_coeff = source[origin], vals
        # Hessian: entry e = (i, j) (full symmetric; a mirrored piece's i < j also as (j, i));
        # contributes H_ij S_ia S_jb to (a, b), a <= b kept
        his, hjs, sources, offset = [], [], [], 0
        for piece in self.hessian_pieces:
            n = piece.n_entries
            stage = np.repeat(np.arange(n_s), n)
            i, j, src = stage * n_z + np.tile(piece.rows, n_s), stage * n_z + np.tile(piece.cols, n_s), \
                offset + np.arange(n_s * n)
            if piece.mirror:
                off = i != j
                i, j, src = np.concatenate([i, j[off]]), np.concatenate([j, i[off]]), np.concatenate([src, src[off]])
            his.append(i); hjs.append(j); sources.append(src)
            offset += n_s * n
        hi, hj, source = (np.concatenate(a) for a in (his, hjs, sources))
        self.n_hess_source = offset
        o1, a, va = _expand_rows(self.selection, hi)
        jrow = hj[o1]
        o2, b, vb = _expand_rows(self.selection, jrow)
        a, va, src = a[o2], va[o2], source[o1][o2]
        keep = a <= b
        self._hess_a, self._hess_b = a[keep], b[keep]
        self._hess_source, self._hess_coeff = src[keep], va[keep] * vb[keep]

    def jacobian_scatter(self, row_offset: int, n_rows: int):
        """(rows, cols, A) so that the group's Jacobian non-zeros (scaled rows) = A @ kernel non-zeros."""
        coeff = self._jac_coeff * self.row_scale[self._jac_rows]
        return self._jac_rows + row_offset, self._jac_cols, self._jac_source, coeff

    def hessian_scatter(self):
        return self._hess_a, self._hess_b, self._hess_source, self._hess_coeff

    # -- symbolic evaluation ------------------------------------------------------------------
    def local(self, y):
        return ca.reshape(ca.mtimes(_csc_dm(self.selection), y) + ca.DM(self.offset), self.n_z, self.n_s)

    def _theta(self, theta):
        return theta[:self.n_q] if self.n_q else ca.DM(0, 1)

    def residual(self, y, theta):
        return ca.vec(self.residual_kernel(self.local(y), self._theta(theta))) * ca.DM(self.row_scale)

    def jacobian_nonzeros(self, y, theta):
        z, q = self.local(y), self._theta(theta)
        return ca.vertcat(*[ca.vec(piece.function(z, q).nz[:]) for piece in self.jacobian_pieces])

    def hessian_nonzeros(self, y, lam, theta):
        lam_local = ca.reshape(lam * ca.DM(self.row_scale), self.n_r, self.n_s)
        z, q = self.local(y), self._theta(theta)
        return ca.vertcat(*[ca.vec(piece.function(z, lam_local, q).nz[:]) for piece in self.hessian_pieces])

    def jacobian_row_norms(self, y_value: np.ndarray, theta_value=()) -> np.ndarray:
        """Row norms of the group's (unscaled-row) Jacobian with respect to y at ``y_value``."""
        z = ca.DM((self.selection @ y_value + self.offset).reshape(self.n_s, self.n_z).T)
        q = ca.DM(np.asarray(theta_value, float)[:self.n_q])
        nz = np.concatenate([np.array(piece.function(z, q).nonzeros()) for piece in self.jacobian_pieces])
        values = nz[self._jac_source] * self._jac_coeff
        sums = np.zeros(self.n_s * self.n_r)
        np.add.at(sums, self._jac_rows, values**2)
        return np.sqrt(sums)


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
    warm-start another solve of the same transcription; ``model_parameter`` the theta it was
    solved at (empty without one).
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
    parameters: np.ndarray = field(repr=False)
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
    ``model_parameter``: the default theta of a model with ``n_params`` (``solve`` takes another).
    ``compile_kernels``: C-compile the derivative kernels (cached); ``kernel_blocks`` (1, B or
    "auto"): the dynamics' Jacobian and Hessian kernels split into B blocks each, small C
    functions (:class:`_StageGroup`); ``compile_flags``: gcc flags (default ``flags_for`` the code).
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
        self.channels = tuple(channels)
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate channel names in {names}")
        self.N, self.M = int(n_intervals), int(steps_per_interval)
        if self.N < 1 or self.M < 1:
            raise ValueError("need at least one interval and one step per interval")
        self.K = self.N * self.M
        self.h = float(model.h)
        n_x, n_c = model.n_x, model.n_c
        self.n_theta = int(model.n_params)
        self.model_parameter = self._theta_value(np.zeros(self.n_theta) if model_parameter is None
                                                 else model_parameter)
        self._theta = ca.MX.sym("theta", self.n_theta)
        self.base_control = np.asarray(base_control, float).ravel()
        if self.base_control.size != n_c:
            raise ValueError(f"base_control has {self.base_control.size} entries, the control {n_c}")
        for channel in self.channels:
            for index in tuple(channel.targets) + tuple(channel.rate_targets):
                if not 0 <= index < n_c:
                    raise ValueError(f"channel {channel.name!r}: control index {index} outside 0..{n_c - 1}")

        # ---- reduced node controls v (channel values and rates) and c = base + P v --------
        slots = []   # (channel, 'value'|'rate')
        for channel in self.channels:
            slots.append((channel, "value"))
            if channel.hermite:
                slots.append((channel, "rate"))
        self.n_v = len(slots)
        P = np.zeros((n_c, self.n_v))
        for j, (channel, what) in enumerate(slots):
            for index in (channel.targets if what == "value" else channel.rate_targets):
                P[index, j] = 1.0
        base = self.base_control.copy()
        base[np.any(P != 0, axis=1)] = 0.0
        self._P, self._base_reduced = P, base

        # ---- parameters u: per channel values (N+1) [and rates (N+1)] ----------------------
        # node -1..K+1 value of slot j = Phi_j @ u_channel
        self._param_slices = {}
        offset = 0
        for channel in self.channels:
            n = 2 * (self.N + 1) if channel.hermite else self.N + 1
            self._param_slices[channel.name] = slice(offset, offset + n)
            offset += n
        self.n_u = offset
        phi_value, phi_rate = self._interpolation_matrices()
        # V (n_v x (K+3)) = rows per slot; stack as matrix Q ((K+3) n_v x n_u), column-major in nodes
        blocks = []
        for channel, what in slots:
            sl = self._param_slices[channel.name]
            weights = (phi_value if what == "value" else phi_rate)[channel.hermite]
            block = sps.lil_matrix((self.K + 3, self.n_u))
            block[:, sl] = weights
            blocks.append(block.tocsr())
        Q = sps.lil_matrix(((self.K + 3) * self.n_v, self.n_u))
        node_rows = np.arange(self.K + 3) * self.n_v
        for j, block in enumerate(blocks):
            Q[node_rows + j, :] = block
        self._Q = Q.tocsr()   # vec(V) = Q u, V[:, j] the reduced control at node j - 1

        # ---- variables w = [states, u], nominal scaling y = w / d ---------------------------
        self.state_steps = tuple(range(self.K + 1)) if form == "residual" else tuple(
            i * self.M for i in range(self.N + 1))
        n_states = len(self.state_steps)
        self.n_w = n_states * n_x + self.n_u
        self._state_index = {k: j for j, k in enumerate(self.state_steps)}
        x_nominal = np.ones(n_x) if state_nominal is None else np.asarray(state_nominal, float)
        u_nominal = np.zeros(self.n_u)
        for channel in self.channels:
            sl = self._param_slices[channel.name]
            u_nominal[sl] = channel.nominal
            if channel.hermite:
                u_nominal[sl.start + self.N + 1:sl.stop] = channel.rate_nominal
        self.nominal = np.concatenate([np.tile(x_nominal, n_states), u_nominal])
        # bounds
        x_lo = np.full(n_x, -np.inf) if state_lower is None else np.asarray(state_lower, float)
        x_hi = np.full(n_x, np.inf) if state_upper is None else np.asarray(state_upper, float)
        lbw, ubw = np.tile(x_lo, n_states), np.tile(x_hi, n_states)
        u_lo, u_hi = np.full(self.n_u, -np.inf), np.full(self.n_u, np.inf)
        for channel in self.channels:
            sl = self._param_slices[channel.name]
            u_lo[sl], u_hi[sl] = channel.lower, channel.upper
            if channel.hermite:
                rs = slice(sl.start + self.N + 1, sl.stop)
                u_lo[rs], u_hi[rs] = channel.rate_lower, channel.rate_upper
        self.x_initial = None if x_initial is None else np.asarray(x_initial, float).ravel()
        if self.x_initial is not None:
            lbw[:n_x] = ubw[:n_x] = self.x_initial
        if fix_initial_controls:
            for channel in self.channels:
                sl = self._param_slices[channel.name]
                value = self.base_control[channel.targets[0]]
                u_lo[sl.start] = u_hi[sl.start] = value
                if channel.hermite:
                    rate = self.base_control[channel.rate_targets[0]] if channel.rate_targets else 0.0
                    u_lo[sl.start + self.N + 1] = u_hi[sl.start + self.N + 1] = rate
        self.lbw = np.concatenate([lbw, u_lo])
        self.ubw = np.concatenate([ubw, u_hi])

        # ---- symbols ---------------------------------------------------------------------
        y = ca.MX.sym("y", self.n_w)
        w = y * ca.DM(self.nominal)
        self._y = y
        u = w[n_states * n_x:]
        V = ca.reshape(ca.mtimes(_csc_dm(self._Q), u), self.n_v, self.K + 3)
        C = ca.repmat(ca.DM(self._base_reduced), 1, self.K + 3) + ca.mtimes(ca.DM(P), V)
        states = {k: w[j * n_x:(j + 1) * n_x] for j, k in enumerate(self.state_steps)}
        ch_values, ch_rates = {}, {}
        for channel in self.channels:
            sl = self._param_slices[channel.name]
            ch_values[channel.name] = u[sl.start:sl.start + self.N + 1]
            ch_rates[channel.name] = u[sl.start + self.N + 1:sl.stop] if channel.hermite else None
        self.view = ProblemView(self.h, self.N, self.M, self.state_steps, states, ch_values, ch_rates, C)

        # ---- stage groups ----------------------------------------------------------------
        self.groups = [self._dynamics_group(compile_kernels, kernel_blocks, compile_flags)]
        for constraint in constraints:
            self.groups.append(self._node_group(constraint, compile_kernels))
        self._group_bounds = [(np.zeros(self.groups[0].n_s * n_x), np.zeros(self.groups[0].n_s * n_x))]
        for constraint, group in zip(constraints, self.groups[1:]):
            lo = np.broadcast_to(np.asarray(constraint.lower, float), (group.n_s, group.n_r)).ravel()
            hi = np.broadcast_to(np.asarray(constraint.upper, float), (group.n_s, group.n_r)).ravel()
            self._group_bounds.append((lo, hi))
        # ---- small parts (CasADi AD) -------------------------------------------------------
        self.f_expr = ca.MX(0) if objective is None else objective(self.view)
        extra_g, extra_lo, extra_hi, extra_names = [], [], [], []
        for name_, builder, lo, hi in extra_constraints:
            expr = ca.vec(builder(self.view))
            extra_g.append(expr)
            extra_lo.append(np.broadcast_to(np.asarray(lo, float), expr.shape[0]))
            extra_hi.append(np.broadcast_to(np.asarray(hi, float), expr.shape[0]))
            extra_names += [name_] if expr.shape[0] == 1 else [f"{name_}[{i}]" for i in range(expr.shape[0])]
        # Hermite channels: node bounds do not bound the cubic in between.  On interval i its
        # Bezier control points are a_i, a_i + T a'_i / 3, a_{i+1} - T a'_{i+1} / 3, a_{i+1}, and
        # its rate's are a'_i, 3 (a_{i+1} - a_i) / T - a'_i - a'_{i+1}, a'_{i+1}; a curve lies in the
        # convex hull of its control points, so bounding the inner ones (linear rows, constant
        # Jacobian) bounds the angle and the rate at every time, for any re-simulation step.
        n_states = len(self.state_steps) * n_x
        T, N = self.M * self.h, self.N
        for channel in self.channels:
            if not channel.hermite:
                continue
            sl = self._param_slices[channel.name]
            value_col = lambda i: sl.start + i            # noqa: E731
            rate_col = lambda i: sl.start + N + 1 + i      # noqa: E731
            rows = []   # (name, {param column: coefficient}, lower, upper, nominal)
            for i in range(N):   # building only: three rows per interval
                rows.append((f"control[{channel.name}, interval {i}, first inner point]",
                             {value_col(i): 1.0, rate_col(i): T / 3}, channel.lower, channel.upper, channel.nominal))
                rows.append((f"control[{channel.name}, interval {i}, second inner point]",
                             {value_col(i + 1): 1.0, rate_col(i + 1): -T / 3}, channel.lower, channel.upper,
                             channel.nominal))
                rows.append((f"control[{channel.name} rate, interval {i}, inner point]",
                             {value_col(i + 1): 3 / T, value_col(i): -3 / T, rate_col(i): -1.0, rate_col(i + 1): -1.0},
                             channel.rate_lower, channel.rate_upper, channel.rate_nominal))
            rows = [r for r in rows if np.isfinite(r[2]) or np.isfinite(r[3])]
            if not rows:
                continue
            A = sps.lil_matrix((len(rows), self.n_w))
            for r, (name_, coefficients, lo, hi, nominal) in enumerate(rows):
                for col, value in coefficients.items():
                    A[r, n_states + col] = value * self.nominal[n_states + col] / nominal
                extra_lo.append(np.array([lo / nominal]))
                extra_hi.append(np.array([hi / nominal]))
                extra_names.append(name_)
            extra_g.append(ca.mtimes(_csc_dm(A.tocsr()), y))
        self.extra_g = ca.vertcat(*extra_g) if extra_g else ca.MX(0, 1)
        self.extra_lbg = np.concatenate(extra_lo) if extra_lo else np.zeros(0)
        self.extra_ubg = np.concatenate(extra_hi) if extra_hi else np.zeros(0)
        self.extra_names = extra_names
        self.compile_time_s = sum(g.compile_time_s for g in self.groups)
        self.build_time_s = time.perf_counter() - build_start
        self._solvers = {}
        self._scaled_for = None

    # -- interpolation ------------------------------------------------------------------------
    def _interpolation_matrices(self):
        """Values at nodes -1..K+1 from the parameters: {hermite: (K+3) x n_params} for values,
        and the Hermite rates; outside the horizon values are held, rates 0."""
        N, M, K, T = self.N, self.M, self.K, self.h * self.M
        s = np.arange(M) / M
        hv, hr = hermite_weights(s, T)
        lin_v = sps.lil_matrix((K + 3, N + 1))
        her_v = sps.lil_matrix((K + 3, 2 * (N + 1))); her_r = sps.lil_matrix((K + 3, 2 * (N + 1)))
        for i in range(N):   # building only: one row block per interval
            cols = [i, N + 1 + i, i + 1, N + 2 + i]
            for m in range(M):
                row = 1 + i * M + m
                lin_v[row, i], lin_v[row, i + 1] = 1 - s[m], s[m]
                for col, wv, wr in zip(cols, hv[m], hr[m]):
                    her_v[row, col] += wv
                    her_r[row, col] += wr
        for matrix in (lin_v, her_v):
            matrix[0, 0] = 1.0                        # node -1 held at node 0
            matrix[K + 1, N] = matrix[K + 2, N] = 1.0  # node K, and K+1 held at it
        her_r[K + 1, 2 * N + 1] = 1.0
        return {False: lin_v.tocsr(), True: her_v.tocsr()}, {True: her_r.tocsr()}

    # -- selections (local z of a stage as rows of a sparse matrix in y) -----------------
    def _state_rows(self, k: int) -> sps.csr_matrix:
        n_x = self.model.n_x
        j = self._state_index[k]
        cols = j * n_x + np.arange(n_x)
        return sps.csr_matrix((self.nominal[cols], (np.arange(n_x), cols)), shape=(n_x, self.n_w))

    def _control_rows(self, node: int) -> sps.csr_matrix:
        """Reduced control v at step node ``node`` (-1..K+1) as rows in y."""
        n_states = len(self.state_steps) * self.model.n_x
        rows = self._Q[(node + 1) * self.n_v:(node + 2) * self.n_v]
        rows = rows @ sps.diags(self.nominal[n_states:])
        return sps.hstack([sps.csr_matrix((self.n_v, n_states)), rows]).tocsr()

    def _reduced_to_full(self, function_of_c, n_controls_in: int, n_states_in: int, name: str, n_params: int = 0):
        """Wrap F(x..., c...[, theta]) into F(z[, theta]) with z = [x..., v...], c = base + P v
        (SX when possible)."""
        n_x = self.model.n_x
        n_z = n_states_in * n_x + n_controls_in * self.n_v
        for kind in (ca.SX, ca.MX):
            z = kind.sym("z", n_z)
            theta = [kind.sym("theta", n_params)] if n_params else []
            args = self._split(z, n_states_in, n_controls_in) + theta
            try:
                r = function_of_c(*args)
                break
            except Exception:
                if kind is ca.MX:
                    raise
        return ca.Function(name, [z, *theta], [r])

    def _split(self, z, n_states_in, n_controls_in):
        n_x = self.model.n_x
        xs = [z[i * n_x:(i + 1) * n_x] for i in range(n_states_in)]
        start = n_states_in * n_x
        cs = [ca.DM(self._base_reduced) + ca.mtimes(ca.DM(self._P), z[start + j * self.n_v:start + (j + 1) * self.n_v])
              for j in range(n_controls_in)]
        return xs + cs

    def _dynamics_group(self, compile_kernels, kernel_blocks=1, compile_flags=None):
        n_x, model = self.model.n_x, self.model
        if self.form == "residual":
            residual = model.residual_function()
            try:
                residual = residual.expand()
            except Exception:
                pass
            fn = self._reduced_to_full(lambda *args: residual(*args), 3, 2, "step_residual", self.n_theta)
            blocks, labels = [], []
            for k in range(self.K):
                blocks.append(sps.vstack([self._state_rows(k), self._state_rows(k + 1), self._control_rows(k - 1),
                                          self._control_rows(k), self._control_rows(k + 1)]))
                labels.append(f"step {k}")
            n_stages = self.K
        else:
            step = model.step_function()
            M = self.M

            def defect(x, xn, *cs):
                theta = list(cs[M + 3:])
                state = x
                for m in range(M):   # building only: M chained steps of one interval
                    state = step(state, cs[m], cs[m + 1], cs[m + 2], *theta)
                return xn - state
            fn = self._reduced_to_full(defect, M + 3, 2, "interval_defect", self.n_theta)
            blocks, labels = [], []
            for i in range(self.N):
                k0 = i * M
                blocks.append(sps.vstack([self._state_rows(k0), self._state_rows(k0 + M)]
                                         + [self._control_rows(k0 - 1 + m) for m in range(M + 3)]))
                labels.append(f"interval {i}")
            n_stages = self.N
        selection = sps.vstack(blocks).tocsr()
        return _StageGroup("dynamics", fn, selection, np.zeros(selection.shape[0]), n_stages,
                           model.state_names, labels, self.n_w, compile_kernels, kernel_blocks, compile_flags)

    def _node_group(self, constraint: NodeConstraint, compile_kernels):
        steps = self.state_steps if constraint.steps is None else tuple(int(k) for k in constraint.steps)
        for k in steps:
            if k not in self._state_index:
                raise ValueError(f"constraint {constraint.name!r}: step {k} is not a state variable of the "
                                 f"{self.form} form")
        function = constraint.function
        fn = self._reduced_to_full(lambda x, c: function(x, c), 1, 1, f"{constraint.name}_kernel")
        selection = sps.vstack([sps.vstack([self._state_rows(k), self._control_rows(k)]) for k in steps]).tocsr()
        n_r = int(function.size1_out(0))
        return _StageGroup(constraint.name, fn, selection, np.zeros(selection.shape[0]), len(steps),
                           [str(i) for i in range(n_r)], [f"step {k}" for k in steps], self.n_w, compile_kernels)

    # -- variables <-> arrays ----------------------------------------------------------------
    def pack(self, states, parameters) -> np.ndarray:
        """w from states at ``state_steps`` ((len, n_x) or all K+1 steps) and the parameter vector u."""
        states = np.asarray(states, float)
        if states.shape[0] == self.K + 1 and len(self.state_steps) != self.K + 1:
            states = states[list(self.state_steps)]
        return np.concatenate([states.ravel(), np.asarray(parameters, float).ravel()])

    def parameters_from_channels(self, values: dict, rates: dict | None = None) -> np.ndarray:
        """u from channel node values {name: (N+1,)} (and rates for hermite channels; default 0)."""
        u = np.zeros(self.n_u)
        for channel in self.channels:
            sl = self._param_slices[channel.name]
            value = np.broadcast_to(np.asarray(values.get(channel.name, self.base_control[channel.targets[0]]),
                                               float), self.N + 1)
            u[sl.start:sl.start + self.N + 1] = value
            if channel.hermite:
                rate = 0.0 if rates is None else rates.get(channel.name, 0.0)
                u[sl.start + self.N + 1:sl.stop] = np.broadcast_to(np.asarray(rate, float), self.N + 1)
        return u

    def node_controls(self, parameters) -> np.ndarray:
        """Full controls at nodes -1..K+1, array (K+3, n_c)."""
        V = (self._Q @ np.asarray(parameters, float)).reshape(self.K + 3, self.n_v)
        return self._base_reduced[None, :] + V @ self._P.T

    def controls_at(self, parameters, times) -> np.ndarray:
        """Full controls (len(times), n_c) of the same interpolants at arbitrary times (s; held,
        rate 0, outside [0, K h]): the designed controls sampled for a finer step."""
        t_raw = np.asarray(times, float).ravel()
        outside = (t_raw < 0.0) | (t_raw > self.K * self.h)
        t = np.clip(t_raw, 0.0, self.K * self.h)
        T = self.M * self.h
        i = np.minimum((t / T).astype(int), self.N - 1)
        s = np.clip(t / T - i, 0.0, 1.0)
        hv, hr = hermite_weights(s, T)
        values, rates = self.channels_of(parameters)
        reduced = np.zeros((t.size, self.n_v))
        j = 0
        for channel in self.channels:
            a = values[channel.name]
            if channel.hermite:
                b = rates[channel.name]
                basis = np.column_stack([a[i], b[i], a[i + 1], b[i + 1]])
                reduced[:, j] = np.sum(hv * basis, axis=1)
                reduced[:, j + 1] = np.where(outside, 0.0, np.sum(hr * basis, axis=1))
                j += 2
            else:
                reduced[:, j] = (1 - s) * a[i] + s * a[i + 1]
                j += 1
        return self._base_reduced[None, :] + reduced @ self._P.T

    def channels_of(self, parameters):
        values, rates = {}, {}
        for channel in self.channels:
            sl = self._param_slices[channel.name]
            values[channel.name] = np.asarray(parameters)[sl.start:sl.start + self.N + 1].copy()
            rates[channel.name] = np.asarray(parameters)[sl.start + self.N + 1:sl.stop].copy() if channel.hermite else None
        return values, rates

    def _theta_value(self, value) -> np.ndarray:
        theta = np.asarray(self.model_parameter if value is None else value, float).ravel()
        if theta.size != self.n_theta or not np.all(np.isfinite(theta)):
            raise ValueError(f"{self.name}: model parameter needs {self.n_theta} finite values, got {theta}")
        return theta

    def rollout(self, x0, parameters, model_parameter=None) -> np.ndarray:
        """States (K+1, n_x) of the explicit step under the parametrised controls (one mapaccum)."""
        C = self.node_controls(parameters).T
        F = self.model.step_function().mapaccum("shooting_rollout", self.K)
        theta = [np.tile(self._theta_value(model_parameter)[:, None], (1, self.K))] if self.n_theta else []
        X = np.array(F(np.asarray(x0, float), C[:, :self.K], C[:, 1:self.K + 1], C[:, 2:self.K + 2], *theta))
        return np.vstack([np.asarray(x0, float)[None, :], X.T])

    def initial_guess(self, x0, parameters, model_parameter=None) -> np.ndarray:
        """w from a rollout of the explicit step from x0 under ``parameters``."""
        return self.pack(self.rollout(x0, parameters, model_parameter), parameters)

    # -- NLP ------------------------------------------------------------------------------------
    def _scale_constraints(self, y0: np.ndarray, theta=None):
        theta = self._theta_value(theta)
        for group in self.groups:
            norms = group.jacobian_row_norms(y0, theta)
            group.row_scale = 1.0 / np.maximum(norms, 1e-8)
        self._scaled_for = y0.copy()

    def nlp_problem(self):
        """(problem dict, derivative Functions, lbg, ubg, names) of the scaled NLP."""
        y = self._y
        p = self._theta
        g_parts = [group.residual(y, p) for group in self.groups]
        n_rows = [group.n_s * group.n_r for group in self.groups]
        offsets = np.concatenate([[0], np.cumsum(n_rows)])
        n_kernel_rows = int(offsets[-1])
        n_g = n_kernel_rows + int(self.extra_g.shape[0])
        g = ca.vertcat(*g_parts, self.extra_g)
        # Jacobian: kernel part by scatter, extra part by CasADi
        rows, cols, srcs, coeffs, src_offset = [], [], [], [], 0
        nz_parts = []
        for group, row_offset in zip(self.groups, offsets[:-1]):
            r, c, s, a = group.jacobian_scatter(int(row_offset), n_g)
            rows.append(r); cols.append(c); srcs.append(s + src_offset); coeffs.append(a)
            src_offset += group.n_jac_source
            nz_parts.append(group.jacobian_nonzeros(y, p))
        jac_kernel = self._scatter_matrix(np.concatenate(rows), np.concatenate(cols), np.concatenate(srcs),
                                          np.concatenate(coeffs), src_offset, (n_g, self.n_w),
                                          ca.vertcat(*nz_parts))
        jac_extra = ca.jacobian(self.extra_g, y)
        jac = jac_kernel + ca.vertcat(ca.MX(n_kernel_rows, self.n_w), jac_extra) if self.extra_g.shape[0] else jac_kernel
        # Hessian of the Lagrangian (upper triangle)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
        a_, b_, s_, c_, src_offset, nz_parts = [], [], [], [], 0, []
        for group, row_offset in zip(self.groups, offsets[:-1]):
            a, b, s, coeff = group.hessian_scatter()
            a_.append(a); b_.append(b); s_.append(s + src_offset); c_.append(coeff)
            src_offset += group.n_hess_source
            nz_parts.append(group.hessian_nonzeros(y, lam_g[int(row_offset):int(row_offset) + group.n_s * group.n_r],
                                                   p))
        hess_kernel = self._scatter_matrix(np.concatenate(a_), np.concatenate(b_), np.concatenate(s_),
                                           np.concatenate(c_), src_offset, (self.n_w, self.n_w),
                                           ca.vertcat(*nz_parts))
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
        lbg = np.concatenate([lo for lo, _ in self._group_bounds] + [self.extra_lbg])
        ubg = np.concatenate([hi for _, hi in self._group_bounds] + [self.extra_ubg])
        scale = np.concatenate([group.row_scale for group in self.groups] + [np.ones(len(self.extra_names))])
        names = [n for group in self.groups for n in group.row_names] + self.extra_names
        return {"x": y, "f": f, "g": g, "p": p}, functions, lbg * scale, ubg * scale, names

    @staticmethod
    def _scatter_matrix(rows, cols, sources, coeffs, n_sources, shape, nonzeros):
        """MX matrix of ``shape`` whose non-zero (rows, cols) sums coeffs * nonzeros[sources]."""
        n_rows = shape[0]
        key = cols.astype(np.int64) * n_rows + rows.astype(np.int64)   # column-major order = CCS order
        unique, entry = np.unique(key, return_inverse=True)
        A = sps.csc_matrix((coeffs, (entry, sources)), shape=(unique.size, n_sources))
        sp = ca.Sparsity.triplet(shape[0], shape[1], (unique % n_rows).tolist(), (unique // n_rows).tolist())
        return ca.MX(sp, ca.mtimes(_csc_dm(A), nonzeros))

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
        theta = self._theta_value(model_parameter)
        if isinstance(guess, ShootingSolution):
            y0, lam_x, lam_g = guess.y, guess.lam_x if lam_x is None else lam_x, guess.lam_g if lam_g is None else lam_g
        else:
            w0 = np.asarray(guess, float).ravel()
            if w0.size != self.n_w:
                raise ValueError(f"guess has {w0.size} values, the NLP {self.n_w}")
            y0 = w0 / self.nominal
        if scale_constraints and self._scaled_for is None:
            self._scale_constraints(y0, theta)
        start = time.perf_counter()
        nlp_solver = self.solver(solver, options)
        setup_s = time.perf_counter() - start
        lbg, ubg = self._bounds_scaled()
        lby, uby = self.lbw / self.nominal, self.ubw / self.nominal
        cpu_start = time.process_time()
        result = nlp_solver.solve(np.clip(y0, lby, uby), lby, uby, lbg, ubg, p=theta if self.n_theta else None,
                                  lam_x0=lam_x, lam_g0=lam_g)
        return self._solution(result, setup_s, time.process_time() - cpu_start, theta)

    def _bounds_scaled(self):
        lbg = np.concatenate([lo for lo, _ in self._group_bounds] + [self.extra_lbg])
        ubg = np.concatenate([hi for _, hi in self._group_bounds] + [self.extra_ubg])
        scale = np.concatenate([group.row_scale for group in self.groups] + [np.ones(len(self.extra_names))])
        return lbg * scale, ubg * scale

    def _solution(self, result: NLPResult, setup_s: float, cpu_s: float, theta: np.ndarray) -> ShootingSolution:
        w = result.x * self.nominal
        n_states = len(self.state_steps) * self.model.n_x
        u = w[n_states:]
        node_states = w[:n_states].reshape(len(self.state_steps), self.model.n_x)
        dyn = self.groups[0]
        defect_scaled = result.g[:dyn.n_s * dyn.n_r]
        max_defect = float(np.max(np.abs(defect_scaled / dyn.row_scale))) if defect_scaled.size else 0.0
        if self.form == "residual":
            states = node_states
        else:
            states = self._fill_intervals(node_states, u, theta)
        values, rates = self.channels_of(u)
        return ShootingSolution(nlp=result, form=self.form, times=self.h * np.arange(self.K + 1), states=states,
                                controls=self.node_controls(u), channel_values=values, channel_rates=rates,
                                max_defect=max_defect, objective=result.f, parameters=u, y=result.x, lam_x=result.lam_x,
                                lam_g=result.lam_g, timing={"build_s": self.build_time_s,
                                                            "compile_s": self.compile_time_s,
                                                            "solver_setup_s": setup_s, "solve_s": result.time_s,
                                                            "solve_cpu_s": cpu_s}, model_parameter=theta)

    def _fill_intervals(self, node_states, u, theta):
        """Nested form: the steps inside each interval from its node state (one mapped rollout)."""
        C = self.node_controls(u).T
        F = self.model.step_function().mapaccum("interval_rollout", self.M).map(self.N)
        idx = np.arange(self.M)
        starts = np.arange(self.N) * self.M
        cp = np.hstack([C[:, s + idx] for s in starts])
        c = np.hstack([C[:, s + idx + 1] for s in starts])
        cn = np.hstack([C[:, s + idx + 2] for s in starts])
        extra = [np.tile(theta[:, None], (1, self.N * self.M))] if self.n_theta else []
        X = np.array(F(node_states[:-1].T, cp, c, cn, *extra))   # n_x x (N M)
        return np.vstack([node_states[:1], X.T])
