"""Per-stage derivative kernels of a transcription: one stage Function, many stages.

A :class:`StageGroup` holds ``n_s`` evaluations r_s = F(z_s[, q]) of one Function at local
variables z_s = S_s y + z0_s, affine in the scaled NLP variables y (q a model parameter shared
by every stage, not differentiated).  Built once in SX (MX for Functions SX cannot evaluate, see
:func:`sx_capable`): the stage residual, its Jacobian and its Lagrangian-Hessian block, each
``map``-ped over the stages (the derivatives on threads, :func:`map_stages`), and the constant
sparse matrices that scatter their non-zeros into the NLP's Jacobian rows and (upper) Hessian
(:func:`scatter_matrix`).  Unsplit derivative kernels merge common subexpressions
(``SX_OPTIONS``); the kernels can be split into blocks and C-compiled per stage (docs/ocp.md,
"Compiled kernels", "Speed").
"""
from __future__ import annotations

import time
from typing import Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sps

__all__ = ["KERNEL_BLOCK_FLAGS", "KERNEL_BLOCK_INSTRUCTIONS", "SX_CALL_NODES", "SX_OPTIONS", "KernelPiece",
           "StageGroup", "csc_dm", "expand_rows", "kernel_blocks_for", "kernel_threads", "map_stages", "packed_edges", "scatter_matrix",
           "sparsity_triplets", "sx_capable"]

#: CasADi 3.7 embeds a Function without an SX expansion (a rootfinder, an external) in an SX graph
#: as a call node (casadi pull request 3941), so with it every Function can be called with SX.
SX_CALL_NODES = tuple(int(v) for v in ca.__version__.split(".")[:2]) >= (3, 7)
#: Before it, only these Function classes evaluate with SX arguments (an MX Function when every
#: Function it calls is of these classes, recursively); e.g. a rootfinder does not.
SX_CAPABLE_CLASSES = ("SXFunction", "MXFunction")


def sx_capable(function: ca.Function) -> bool:
    """True when ``function`` can be called with SX arguments (decided from the CasADi version and
    the Function's call graph, before any build): always from CasADi 3.7 on (SX call nodes);
    before, an SX Function or an MX Function that calls only SX-capable Functions."""
    if SX_CALL_NODES or function.is_a("SXFunction"):
        return True
    if not function.is_a("MXFunction"):
        return False
    return all(any(f.is_a(kind) for kind in SX_CAPABLE_CLASSES) for f in function.find_functions())


def csc_dm(matrix) -> ca.DM:
    m = sps.csc_matrix(matrix)
    m.sort_indices()
    return ca.DM(ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist()), m.data.tolist())


def sparsity_triplets(sp: ca.Sparsity):
    rows, cols = sp.get_triplet()
    return np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)


def expand_rows(csr: sps.csr_matrix, rows: np.ndarray):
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
#: function, so blocks of about 1 MB of C each compile at the small-code rate, in parallel, into
#: one library (measurements: docs/ocp.md, "Compiled kernels").
KERNEL_BLOCK_INSTRUCTIONS = 20_000
#: gcc flags of split kernels (``compile_flags`` overrides): -O0 compiles far faster than -O1 and
#: the code runs slower, but over a cold solve the compile time dominates (measurements:
#: docs/ocp.md, "Compiled kernels").
KERNEL_BLOCK_FLAGS = ("-O0",)
def kernel_blocks_for(aero: str, compile_kernels: bool):
    """``kernel_blocks`` of a designer's kernels: compiled GK kernels split ("auto", at
    :data:`KERNEL_BLOCK_FLAGS`: their Hessian runs to millions of instructions, too large for one C
    function), compiled quasistatic ones whole (one C function each at ``compiled.flags_for``'s -O1
    for large code: compiled once per aircraft and h, then loaded from the cache; docs/ocp.md,
    "Speed"), uncompiled ones 1."""
    return "auto" if compile_kernels and aero == "gk" else 1


#: Options of the unsplit SX derivative kernels: common subexpressions merged (``cse``): the
#: same derivatives to round-off in fewer instructions.  The residual is left as
#: it is: differentiating a merged residual gives a smaller Hessian still, but other round-off,
#: which on the ill-conditioned cobra KKT systems sends IPOPT along other iterates than the
#: unsplit and the uncompiled kernels (measurements: docs/ocp.md, "Speed").
SX_OPTIONS = {"cse": True}


def packed_edges(costs: np.ndarray, target: float) -> list:
    """Edges 0 = e_0 < ... < e_B = len(costs) of contiguous blocks, each closed before its cost
    would exceed ``target`` (a block holds at least one item)."""
    edges, total = [0], 0.0
    for i, cost in enumerate(np.asarray(costs, float)):
        if total > 0 and total + cost > target:
            edges.append(i)
            total = 0.0
        total += cost
    return edges + [len(costs)]


class KernelPiece:
    """One derivative kernel (or one block of it): ``stage`` the Function of one stage (an external
    when compiled) and ``function`` its map over the stages, whose output non-zeros, stage by
    stage, are the entries (``rows``, ``cols``) of the stage's local Jacobian or Hessian;
    ``mirror``: Hessian entries of the upper triangle only, each (i, j), i < j, also standing for
    (j, i)."""

    def __init__(self, stage: ca.Function, rows: np.ndarray, cols: np.ndarray, mirror: bool = False,
                 instructions: int = 0):
        self.stage, self.rows, self.cols, self.mirror = stage, rows, cols, mirror
        self.function = None   # the map over the stages (StageGroup)
        self.instructions = int(instructions)   # of one stage (SX)

    @property
    def n_entries(self) -> int:
        return int(self.rows.size)


def kernel_threads() -> int:
    """Threads of the mapped derivative kernels: ``$GKFLIGHT_KERNEL_THREADS``, else the CPUs this
    process may run on (``taskset -c 1`` gives 1; :func:`gkflight.dynamics.compiled.available_cpus`)."""
    from gkflight.dynamics.compiled import available_cpus
    return available_cpus("GKFLIGHT_KERNEL_THREADS")


def map_stages(kernel: ca.Function, n_stages: int, threads: int = 1) -> ca.Function:
    """``kernel`` (last input q, the same for every stage) mapped over ``n_stages`` stages: the
    other inputs and the outputs one column per stage; ``threads`` > 1: CasADi's thread map (the
    stages shared among that many threads, each with its own work memory)."""
    name = f"{kernel.name()}_map"
    if threads <= 1:
        return kernel.map(name, "serial", n_stages, [kernel.n_in() - 1], [])
    inner = kernel.map(n_stages, "thread", int(threads))
    args = [ca.MX.sym(kernel.name_in(i), kernel.size1_in(i), n_stages) for i in range(kernel.n_in() - 1)]
    q = ca.MX.sym(kernel.name_in(kernel.n_in() - 1), kernel.size1_in(kernel.n_in() - 1))
    return ca.Function(name, args + [q], inner.call(args + [ca.repmat(q, 1, n_stages)]))


class StageGroup:
    """``n_s`` evaluations of one Function r = F(z[, q]) at z_s = S_s y + z0_s (y the scaled
    NLP variables; q the model parameter, the same for every stage, not differentiated).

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
                 compile_kernels: bool = False, kernel_blocks=1, compile_flags=None, threads=None):
        self.name, self.n_s, self.n_y = name, int(n_stages), int(n_y)
        self.n_z = int(function.size1_in(0))
        self.n_r = int(function.size1_out(0))
        self.n_q = int(function.size1_in(1)) if function.n_in() > 1 else 0
        self.selection, self.offset = selection.tocsr(), np.asarray(offset, float)
        self.row_names = [f"{name}[{label}].{row}" for label in stage_labels for row in row_names]
        kind = ca.SX if sx_capable(function) else ca.MX   # MX: a rootfinder before CasADi 3.7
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
        #: threads of the mapped derivative kernels, at most one a stage (an MX kernel, e.g. a
        #: rootfinder's, stays serial)
        threads = kernel_threads() if threads is None else int(threads)
        if threads < 1:
            raise ValueError(f"{name}: threads must be >= 1, got {threads!r}")
        self.threads = min(threads, self.n_s) if kind is ca.SX else 1
        self.residual_kernel = map_stages(self.kernels[0], self.n_s)
        jr, ji = sparsity_triplets(self.jac_sparsity)
        if jac_blocks == 1:
            kernel, size = self._merged(self.kernels[1])
            self.jacobian_pieces = [KernelPiece(kernel, jr, ji, instructions=size)]
        else:
            self.jacobian_pieces = self._jacobian_blocks(r, z, q, jac_blocks)
        hi, hj = sparsity_triplets(self.hess_sparsity)
        if hess_blocks == 1:
            kernel, size = self._merged(self.kernels[2])
            self.hessian_pieces = [KernelPiece(kernel, hi, hj, instructions=size)]
        else:
            self.hessian_pieces = self._hessian_blocks(r, z, lam, q, hess_blocks)
        #: SX instructions of one stage: residual, Jacobian, Hessian (unsplit) and of every block
        self.kernel_sizes = dict(sizes, jacobian_blocks=[p.instructions for p in self.jacobian_pieces],
                                 hessian_blocks=[p.instructions for p in self.hessian_pieces])
        self.compile_time_s = 0.0
        if compile_kernels:
            # the derivative kernels only: IPOPT's set-up differentiates g (nlp_grad, for the
            # multipliers) and a compiled external has no derivatives; the residual is small
            # against the Hessian
            start = time.perf_counter()
            self._compile(compile_flags)
            self.compile_time_s = time.perf_counter() - start
        for piece in self.jacobian_pieces + self.hessian_pieces:
            piece.function = map_stages(piece.stage, self.n_s, self.threads)
        self.row_scale = np.ones(self.n_s * self.n_r)
        self._build_scatter()

    @staticmethod
    def _merged(kernel: ca.Function) -> tuple:
        """(kernel, instructions) of an unsplit derivative kernel: with ``SX_OPTIONS`` (merged
        common subexpressions) when SX.  Split blocks are left unmerged: merging the 40-strip GK
        blocks costs more CPU than it saves in their -O0 compile and a cold solve's evaluations
        (docs/ocp.md, "Speed")."""
        if not kernel.is_a("SXFunction"):
            return kernel, 0
        merged = ca.Function(kernel.name(), kernel.sx_in(), kernel.call(kernel.sx_in()), SX_OPTIONS)
        return merged, merged.n_instructions()

    def _jacobian_blocks(self, r, z, q, n_blocks):
        """Row blocks of the stage Jacobian of about equal cost (SX instructions of each row's own
        Jacobian, measured), contiguous."""
        costs = [ca.Function("row", [z, q], [ca.jacobian(r[i], z)]).n_instructions() for i in range(self.n_r)]
        pieces = []
        edges = packed_edges(costs, sum(costs) / n_blocks)
        for b, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            block = ca.jacobian(r[lo:hi], z)
            br, bi = sparsity_triplets(block.sparsity())
            kernel = ca.Function(f"{self.name}_jac{b}", [z, q], [block])
            pieces.append(KernelPiece(kernel, br + lo, bi, instructions=kernel.n_instructions()))
        return pieces

    def _hessian_blocks(self, r, z, lam, q, n_blocks):
        """Column blocks of the upper triangle of the Lagrangian Hessian of about equal cost:
        block [j0, j1) is the Jacobian of the gradient's rows 0..j1-1 with respect to z[j0:j1]
        (forward over reverse: one directional derivative per column, which touches only what
        depends on that variable, so a column's cost is measured: the SX instructions of its
        own block), of which the entries i <= j are output (a vector)."""
        gradient = ca.gradient(ca.dot(lam, r), z)

        def block_function(lo, hi, name="column"):
            block = ca.jacobian(gradient[:hi], ca.vertcat(*[z[j] for j in range(lo, hi)]))
            rows, cols = sparsity_triplets(block.sparsity())
            keep = rows <= cols + lo
            nz = [int(k) for k in np.flatnonzero(keep)]
            out = ca.vertcat(*[block.nz[k] for k in nz]) if nz else ca.SX(0, 1)
            return ca.Function(name, [z, lam, q], [out]), rows[keep], cols[keep] + lo
        costs = [block_function(j, j + 1)[0].n_instructions() for j in range(self.n_z)]
        edges = packed_edges(costs, sum(costs) / n_blocks)
        pieces = []
        for b, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            kernel, rows, cols = block_function(lo, hi, f"{self.name}_hess{b}")
            pieces.append(KernelPiece(kernel, rows, cols, mirror=True, instructions=kernel.n_instructions()))
        return pieces

    def _compile(self, flags):
        """C-compile the stage derivative kernels (mapped afterwards, serially or on threads): one
        piece as before (``compile_function``), several pieces as one library of one C unit each,
        compiled in parallel (``compile_library``).  The cache key is what is compiled (the
        serialised stage Functions, so the same aircraft and channels at any N and M share it),
        by which CasADi, with which flags."""
        from gkflight.dynamics.compiled import compile_function, compile_library, find_compiler, generate_code
        pieces = self.jacobian_pieces + self.hessian_pieces
        if len(pieces) == 2:
            for piece in pieces:
                piece.stage = compile_function(piece.stage, flags=flags)
            return
        if find_compiler() is None:
            import warnings
            warnings.warn("no C compiler found; using the uncompiled CasADi kernels", stacklevel=3)
            return
        functions = [piece.stage for piece in pieces]

        def units():
            return [(generate_code([function], function.name()), tuple(used)) for function in functions]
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
            piece.stage = function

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
        origin, cols, vals = expand_rows(self.selection, zrow)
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
        o1, a, va = expand_rows(self.selection, hi)
        jrow = hj[o1]
        o2, b, vb = expand_rows(self.selection, jrow)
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
        return ca.reshape(ca.mtimes(csc_dm(self.selection), y) + ca.DM(self.offset), self.n_z, self.n_s)

    def _model_parameter(self, value):
        return value[:self.n_q] if self.n_q else ca.DM(0, 1)

    def residual(self, y, model_parameter):
        return ca.vec(self.residual_kernel(self.local(y), self._model_parameter(model_parameter))) * ca.DM(self.row_scale)

    def jacobian_nonzeros(self, y, model_parameter):
        z, q = self.local(y), self._model_parameter(model_parameter)
        return ca.vertcat(*[ca.vec(piece.function(z, q).nz[:]) for piece in self.jacobian_pieces])

    def hessian_nonzeros(self, y, lam, model_parameter):
        lam_local = ca.reshape(lam * ca.DM(self.row_scale), self.n_r, self.n_s)
        z, q = self.local(y), self._model_parameter(model_parameter)
        return ca.vertcat(*[ca.vec(piece.function(z, lam_local, q).nz[:]) for piece in self.hessian_pieces])

    def jacobian_row_norms(self, y_value: np.ndarray, model_parameter=()) -> np.ndarray:
        """Row norms of the group's (unscaled-row) Jacobian with respect to y at ``y_value``."""
        z = ca.DM((self.selection @ y_value + self.offset).reshape(self.n_s, self.n_z).T)
        q = ca.DM(np.asarray(model_parameter, float)[:self.n_q])
        nz = np.concatenate([np.array(piece.function(z, q).nonzeros()) for piece in self.jacobian_pieces])
        values = nz[self._jac_source] * self._jac_coeff
        sums = np.zeros(self.n_s * self.n_r)
        np.add.at(sums, self._jac_rows, values**2)
        return np.sqrt(sums)



def scatter_matrix(rows, cols, sources, coeffs, n_sources, shape, nonzeros):
    """MX matrix of ``shape`` whose non-zero (rows, cols) sums coeffs * nonzeros[sources]."""
    n_rows = shape[0]
    key = cols.astype(np.int64) * n_rows + rows.astype(np.int64)   # column-major order = CCS order
    unique, entry = np.unique(key, return_inverse=True)
    A = sps.csc_matrix((coeffs, (entry, sources)), shape=(unique.size, n_sources))
    sp = ca.Sparsity.triplet(shape[0], shape[1], (unique % n_rows).tolist(), (unique // n_rows).tolist())
    return ca.MX(sp, ca.mtimes(csc_dm(A), nonzeros))
