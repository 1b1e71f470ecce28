"""The fast rollout kernel: the aircraft's step flown by a compiled chord-Newton driver loop.

``fast_kernel(aircraft)`` derives three one-step kernels from ``aircraft.rollout_step`` itself
(no re-derivation: whatever the step's model, inputs and outputs are, they flow through):

1. the call of the variational step (``aircraft.integrator_step.function``, a CasADi rootfinder)
   inside ``rollout_step`` is replaced by the same step at given Newton unknowns z
   (``Step.at_unknowns``), so every output of the rollout step becomes an expression of
   (z, the step's inputs); the DEL residual R(z, inputs) is the step's own residual Function;
2. ``casadi.extract_parametric`` splits out every term that does not depend on z (the previous
   interval's momentum and loads, strip geometry at the nodes, ...): computed once per step
   (``fk_param``) instead of in every Newton iteration; with ``cached`` (an input's entries, the
   lifting line's node joint angles) the terms of those entries alone again (``fk_geom``: the
   influence coefficients), which the driver evaluates only when the entries change; with
   ``pairs`` (the lifting line's influence, ``induced.influence_pairs``) the terms that are its
   W_t, W_n entries come from ``fk_influence`` (``fast_influence.c``, one vectorised loop over the
   pairs with the SX operations in their order: the same numbers) and fk_geom keeps the
   per-horseshoe geometry;
3. ``fk_jac(z, s) -> (R, dR/dz, outputs)`` and ``fk_fin(z, s) -> (R, outputs)`` (CSE, SX).

The C driver ``fast_driver.c`` loops over steps and cases (chord Newton with a fresh Jacobian
when the contraction is slow, convergence tested on the residual alone, the outputs and health
of the final residual evaluation reused; see its header).  Driver and kernels are one C file,
compiled once into the verified compile cache (``compiled.compile_library``, keyed on the
code) and called through ctypes.

``FastKernel.rollout(x0s, inputs, n_steps)`` flies many cases in one call (the simulator's
chunks and ``gkflight.dynamics.batch`` both go through it); with ``loop=`` (a
``controller.ClosedLoop``) the driver's ``fk_rollout_closed`` makes the node controls by a
compiled feedback law every controller period (docs/tracking.md).  The reference path (``kernel="reference"`` in ``simulate.rollout_aircraft``) is the
CasADi rootfinder rollout; tests/dynamics/test_fast_rollout.py keeps the two in agreement.
"""
from __future__ import annotations

import ctypes
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from importlib import resources
from typing import Optional

import casadi as ca
import numpy as np

from . import variational as vi
from .cache import aircraft_cache
from .compiled import COMPILE_FLAGS, LARGE_CODE_BYTES, LARGE_CODE_FLAGS, compile_library, generate_code
from .layouts import CONTROLS

__all__ = ["DRIVER_SOURCE", "INFLUENCE_SOURCE", "INFLUENCE_FLAGS", "FAST_FLAGS", "JACOBIAN_FLAGS", "CONTRACTION", "CONTRACTION_EXTRA", "INFLUENCE_CACHED",
           "HISTORY", "STAT_NAMES", "KernelInterface",
           "KernelFunctions", "derive_kernel", "driver_source", "kernel_sources", "FastKernel", "KERNEL_VERSION",
           "compile_kernel", "fast_kernel", "influence_source", "influence_pairs_function"]

DRIVER_SOURCE = resources.files(__package__).joinpath("fast_driver.c")  # packaged beside this module
#: the lifting line's influence as one loop over the pairs (fk_influence, its own unit)
INFLUENCE_SOURCE = resources.files(__package__).joinpath("fast_influence.c")
#: -fno-math-errno: sqrt/atan2/... need not set errno (results unchanged), so they inline.
FAST_FLAGS = COMPILE_FLAGS + ("-fno-math-errno",)
#: fk_influence: every operation of the SX expressions in their order (no fused multiply-adds),
#: so that the loop gives the CasADi VM's numbers
INFLUENCE_FLAGS = FAST_FLAGS + ("-ffp-contract=off",)
#: the Jacobian (6 x 6, several times the residual's instructions) is evaluated on refreshes only
#: (rarely: see ``CONTRACTION``), so it is compiled for compile time: -O1, and without gcc's dominator
#: optimisations and full redundancy elimination (passes whose time grows faster than linearly with
#: the size of one straight-line function), at the same evaluation time (dynamics/compiled.py
#: ``LARGE_CODE_FLAGS``; benchmarks/bench_aircraft.py measures it)
JACOBIAN_FLAGS = ("-O1", "-fno-tree-dominator-opts", "-fno-tree-fre", "-march=native", "-fno-math-errno")
#: chord Newton: a fresh Jacobian when one iteration reduces max|R| by less than this factor
#: (0.01: the fewest instructions per step on the pitch-up manoeuvre, benchmarks/bench_aircraft.py)
CONTRACTION = 0.01
#: the same for a step with more unknowns than the state's velocities (a lifting line's circulations:
#: its Jacobian and LU cost some 20 residuals, so slower contraction is accepted before a refresh;
#: 0.1 needed the fewest Jacobians and residuals on the pitch-up at 40 strips)
CONTRACTION_EXTRA = 0.1
#: the ``induced`` options whose influence coefficients (node joint angles alone) fk_geom caches
INFLUENCE_CACHED = ("lifting-line", "unsteady-lifting-line")
#: guesses the driver's first iterate extrapolates (FK_HISTORY in fast_driver.c)
HISTORY = 6
#: per case Jacobian statistics of a rollout: fresh Jacobians, residual evaluations, Newton
#: updates, updates retried from the previous iterate with a fresh Jacobian
STAT_NAMES = ("jacobians", "residuals", "updates", "retries")


@dataclass(frozen=True)
class KernelInterface:
    """Sizes and names of a compiled kernel (stored in the library as ``fk_meta``, read back by ``FastKernel``)."""

    input_names: tuple
    input_sizes: tuple
    output_names: tuple
    output_sizes: tuple
    n_z: int
    n_s: int
    newton_tol: float
    step_tol: float
    max_iter: int
    n_g: int = 0            # size of fk_geom's output (0: no cached part)
    key_input: int = 0      # fk_geom's input: entries key_offset .. + key_size of input key_input (after x)
    key_offset: int = 0
    key_size: int = 0
    n_pair: int = 0         # horseshoes of fk_influence (0: none): g ends with its W_t, W_n (n_pair^2 each)
    n_pair_inputs: int = 0  # size of fk_geom's second output, fk_influence's input


@dataclass(frozen=True)
class KernelFunctions:
    """The one-step kernels of ``fast_kernel`` (SX Functions) and the step's interface."""

    param: ca.Function   # (x, other inputs, g) -> (s, guess)
    geom: ca.Function    # (key) -> (g without the pairs' W_t, W_n; fk_influence's input)
    res: ca.Function     # (z, s) -> R
    jac: ca.Function     # (z, s) -> (R, dR/dz)
    out: ca.Function     # (z, R, s) -> outputs of rollout_step (health from the given R)
    interface: KernelInterface  # rollout_step's input/output names and sizes (first: x, x_next), Newton settings


def _calls_of(outputs, name: str):
    """(call node, its output nodes) of the Function ``name`` in the MX graph of ``outputs``."""
    seen, stack, call, used = set(), list(outputs), None, []
    while stack:
        node = stack.pop()
        key = node.__hash__()
        if key in seen:
            continue
        seen.add(key)
        if node.is_output() and node.dep(0).is_call() and node.dep(0).which_function().name() == name:
            used.append(node)
            if call is not None and node.dep(0).__hash__() != call.__hash__():
                raise ValueError(f"rollout_step calls {name} more than once; the fast kernel needs one solve")
            call = node.dep(0)
        for i in range(node.n_dep()):
            stack.append(node.dep(i))
    if call is None:
        raise ValueError(f"rollout_step does not call the variational step {name}")
    return call, used


def derive_kernel(rollout_step: ca.Function, step: vi.Step, cached: tuple | None = None,
                  pairs: ca.Function | None = None) -> KernelFunctions:
    """The kernels of the module docstring from ``rollout_step`` (x, ...) -> (x_next, ...) and the
    variational step it calls; ``cached`` = (input name, slice): the entries whose terms fk_geom
    computes (None: fk_geom has no output); ``pairs``: (key) -> (p, W_t, W_n) of
    ``induced.influence_pairs``, whose W entries among those terms fk_influence computes
    (``_pair_split``)."""
    if step.at_unknowns is None:
        raise ValueError("the variational step has no at_unknowns Function (build it with variational.build_step)")
    f = rollout_step
    inputs = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outputs = f.call(inputs, True, False)
    call, used = _calls_of(outputs, step.function.name())
    x, thetas, u = (call.dep(i) for i in range(call.n_dep()))
    n_z = step.at_unknowns.size1_in(0)
    z, residual_given = ca.MX.sym("z", n_z), ca.MX.sym("residual", n_z)
    at_z = vi.step_outputs(step.residual, z, x, thetas, u, res=residual_given)
    outputs = ca.graph_substitute(outputs, used, [at_z[node.which_output()] for node in used])
    residual, = step.residual.residual.call([z, x, thetas, u])
    guess = vi.newton_guess(x, n_z - 6)
    expanded = ca.Function("fk_all", [z, residual_given] + inputs, [residual, guess] + outputs).expand()
    z_sx, residual_sx_in = ca.SX.sym("z", n_z), ca.SX.sym("residual", n_z)
    inputs_sx = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    residual_sx, guess_sx, *outputs_sx = expanded.call([z_sx, residual_sx_in] + inputs_sx)
    outputs_sx = [ca.densify(ca.vec(o)) for o in outputs_sx]
    sizes = [int(o.numel()) for o in outputs_sx]
    stacked = ca.vertcat(residual_sx, *outputs_sx)
    if cached is not None:  # the lifting line's step builds its influence and flows in more than one place
        stacked = ca.cse(stacked)
    lifted, symbols, parametric = ca.extract_parametric(stacked, ca.vertcat(*[ca.vec(i) for i in inputs_sx]),
                                                       {"extract_trivial": True})
    s = ca.vertcat(*symbols) if symbols else ca.SX.sym("s", 0)
    s_value = ca.vertcat(*parametric) if parametric else ca.SX(0, 1)
    parts = ca.vertsplit(lifted, np.cumsum([0, n_z] + sizes).tolist())
    residual_z, outputs_z = ca.densify(parts[0]), [ca.densify(o) for o in parts[1:]]
    options = {"cse": True}
    key_input, key = 0, slice(0, 0)
    if cached is not None:
        name, key = cached
        key_input = f.name_in().index(name)
    key_sx = inputs_sx[key_input][key]
    g_symbols, g_values = [], []
    if cached is not None:
        s_value, g_symbols, g_values = ca.extract_parametric(ca.densify(s_value), key_sx, {"extract_trivial": True})
    g = ca.vertcat(*g_symbols) if g_symbols else ca.SX.sym("g", 0)
    g_value = ca.vertcat(*g_values) if g_values else ca.SX(0, 1)
    g, g_value, pair_value, n_pair, (replaced, by) = _pair_split(g, g_value, key_sx, pairs)
    if replaced:
        s_value = ca.substitute(s_value, ca.vertcat(*replaced), ca.vertcat(*by))
    geom = ca.Function("fk_geom", [key_sx], [ca.densify(g_value), ca.densify(pair_value)], options)
    param = ca.Function("fk_param", inputs_sx + [g], [ca.densify(s_value), ca.densify(guess_sx)], options)
    res = ca.Function("fk_res", [z_sx, s], [residual_z], options)
    jac = ca.Function("fk_jac", [z_sx, s], [residual_z, ca.densify(ca.jacobian(residual_z, z_sx))], options)
    out = ca.Function("fk_out", [z_sx, residual_sx_in, s], outputs_z, options)
    interface = KernelInterface(tuple(f.name_in()), tuple(int(f.numel_in(i)) for i in range(f.n_in())),
                                tuple(f.name_out()), tuple(sizes), n_z, int(s.numel()), step.newton_tol,
                                step.step_tol, step.max_iter, int(g.numel()), max(key_input - 1, 0),
                                int(key.start or 0), int(key_sx.numel()), n_pair, int(pair_value.numel()))
    return KernelFunctions(param, geom, res, jac, out, interface)


def _pair_split(g, g_value, key, pairs):
    """(g, the values of its first part, fk_influence's input, its horseshoes, substitution): ``g``
    (the cached terms' symbols, ``g_value`` their expressions of ``key``) reordered as [terms
    fk_geom computes, W_t, W_n of ``pairs`` (row-major)].  A term that is an entry W (their values
    agree bit for bit at three keys: the same SX operations) takes its W slot; a term that is -W
    (the step's products simplify W Gamma with W = -X to -(X Gamma)) is replaced by -(its slot)
    in fk_param (the substitution (symbols, expressions)), exact since negation is.  Without
    ``pairs``, or when no term is an entry, g is returned as it is."""
    empty = ca.SX(0, 1)
    if pairs is None or g.numel() == 0:
        return g, g_value, empty, 0, ([], [])
    p_value, w_t, w_n = pairs(key)
    count = int(round(math.sqrt(w_t.numel())))
    terms = ca.Function("terms", [key], [g_value])
    entries = ca.Function("entries", [key], [ca.vertcat(w_t, w_n)])
    keys = np.random.default_rng(0).uniform(-0.5, 0.5, (3, key.numel()))
    t_num = np.column_stack([np.array(terms(k)).ravel() for k in keys])
    e_num = np.column_stack([np.array(entries(k)).ravel() for k in keys])
    where = {}
    for sign in (1.0, -1.0):
        for m, row in enumerate(sign * e_num):
            where.setdefault(row.tobytes(), []).append((m, sign))
    slots = [ca.SX.sym(f"w_{m}") for m in range(2 * count * count)]
    taken, rest, replaced, by = set(), [], [], []
    for k, row in enumerate(t_num):
        (m, sign), *others = where.get(row.tobytes(), [(None, 0.0)])
        if m is not None and not others and m not in taken and np.any(row != 0.0):
            taken.add(m)
            if sign > 0:
                slots[m] = g[k]
            else:
                replaced.append(g[k])
                by.append(-slots[m])
        else:
            rest.append(k)
    if len(rest) == g.numel():
        return g, g_value, empty, 0, ([], [])
    return (ca.vertcat(*[g[k] for k in rest], *slots), ca.vertcat(*[g_value[k] for k in rest]), p_value, count,
            (replaced, by))


#: the library's ``fk_meta`` names the Newton unknowns' size ``n_w`` (libraries in the compile cache
#: are shared between versions, so the stored name stays); ``KernelInterface`` calls it ``n_z``
_STORED_NAMES = {"n_z": "n_w"}


def _stored_meta(kernels: KernelInterface) -> dict:
    return {_STORED_NAMES.get(k, k): v for k, v in dataclasses.asdict(kernels).items()}


def _read_meta(meta: dict) -> KernelInterface:
    stored = {v: k for k, v in _STORED_NAMES.items()}
    return KernelInterface(**{stored.get(k, k): tuple(v) if isinstance(v, list) else v for k, v in meta.items()})


def _prototypes(names) -> str:
    return "\n".join(
        f"int {n}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);\n"
        f"int {n}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);" for n in names)


def driver_source(kernels: KernelInterface) -> str:
    """The driver unit: sizes, the kernels' prototypes, ``fk_meta`` and ``fast_driver.c``."""
    n_in = len(kernels.input_sizes) - 1
    meta = json.dumps(_stored_meta(kernels)).replace("\\", "\\\\").replace('"', '\\"')
    return "\n".join([
        "/* fast rollout driver (dynamics/fast_rollout.py, dynamics/fast_driver.c) */",
        "#define casadi_real double", "#define casadi_int long long int",
        '#define CASADI_SYMBOL_EXPORT __attribute__ ((visibility ("default")))',
        f"#define FK_NW {kernels.n_z}", f"#define FK_NX {kernels.input_sizes[0]}",
        f"#define FK_NS {kernels.n_s}", f"#define FK_NIN {n_in}", f"#define FK_NOUT {len(kernels.output_sizes)}",
        f"#define FK_HISTORY {HISTORY}", f"#define FK_NFREE {vi.UNKNOWN_EXTRA.start}",
        f"#define FK_NG {kernels.n_g}", f"#define FK_KEY_IN {kernels.key_input}",
        f"#define FK_KEY_OFF {kernels.key_offset}", f"#define FK_KEY_N {kernels.key_size}",
        f"#define FK_PAIR_N {kernels.n_pair}", f"#define FK_PAIR_NP {kernels.n_pair_inputs}",
        "void fk_influence(const double* p, double* w_t, double* w_n);",
        f"static const int FK_IN_SIZE[{max(n_in, 1)}] = {{{', '.join(map(str, kernels.input_sizes[1:])) or '0'}}};",
        f"static const int FK_OUT_SIZE[{len(kernels.output_sizes)}] = {{{', '.join(map(str, kernels.output_sizes))}}};",
        _prototypes(("fk_param", "fk_geom", "fk_res", "fk_jac", "fk_out")),
        f'CASADI_SYMBOL_EXPORT const char* fk_meta(void) {{ return "{meta}"; }}',
        DRIVER_SOURCE.read_text()])


def kernel_sources(kernels: KernelFunctions) -> list:
    """The C units (source, flags), compiled in parallel into one library: the per-step kernels
    (``FAST_FLAGS``), the influence, the Jacobian, called only on refreshes (``JACOBIAN_FLAGS``), and
    the driver."""
    def flags(code):  # a lifting line's units can be large: -O1, as for any large generated code (compiled.py)
        return FAST_FLAGS if len(code) <= LARGE_CODE_BYTES else LARGE_CODE_FLAGS + ("-fno-math-errno",)

    # the influence (fk_geom, on steps with moving joints) in its own unit, and the per-step kernels
    # split when large, so that their size does not lower the optimisation of the kernels every step
    # and iteration calls
    step = generate_code([kernels.param, kernels.res, kernels.out], "fast_step")
    units = [step] if len(step) <= LARGE_CODE_BYTES else [
        generate_code([kernels.param], "fast_step"), generate_code([kernels.res, kernels.out], "fast_newton")]
    units.append(generate_code([kernels.geom], "fast_geometry"))
    return [(unit, flags(unit)) for unit in units] + [
        (generate_code([kernels.jac], "fast_jacobian"), JACOBIAN_FLAGS), (driver_source(kernels.interface), FAST_FLAGS),
        (influence_source(kernels.interface), INFLUENCE_FLAGS)]


def influence_source(kernels: KernelInterface) -> str:
    """The unit of ``fk_influence`` for ``kernels.n_pair`` horseshoes (none: an empty function)."""
    return "\n".join([f"#define FK_PAIR_N {kernels.n_pair}", f"#define FK_FOUR_PI {4.0 * math.pi!r}",
                      INFLUENCE_SOURCE.read_text()])


_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class FastKernel:
    """A compiled fast-step driver (``fast_kernel``): ``rollout`` flies cases through it."""

    def __init__(self, library_path: str, load_time_s: float = 0.0):
        self.library_path = library_path
        self.load_time_s = load_time_s
        self._lib = ctypes.CDLL(library_path)
        self._lib.fk_meta.restype = ctypes.c_char_p
        meta = json.loads(self._lib.fk_meta().decode())
        self.kernels = _read_meta(meta)
        fn = self._lib.fk_rollout
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_int, ctypes.c_int, _DOUBLE_P, ctypes.POINTER(_DOUBLE_P), ctypes.POINTER(_DOUBLE_P),
                       _DOUBLE_P, ctypes.c_double, ctypes.c_double, ctypes.c_int, ctypes.c_double,
                       ctypes.POINTER(ctypes.c_longlong)]
        self._fn = fn
        closed = self._lib.fk_rollout_closed
        closed.restype = ctypes.c_int
        closed.argtypes = fn.argtypes + [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                         ctypes.c_int, ctypes.c_int, ctypes.c_int, _DOUBLE_P, ctypes.c_int,
                                         ctypes.c_longlong,
                                         _DOUBLE_P, ctypes.c_int, ctypes.c_int, _DOUBLE_P, ctypes.c_int, _DOUBLE_P,
                                         ctypes.c_int, ctypes.c_int, ctypes.c_int]
        self._closed = closed

    @property
    def memory_size(self) -> int:
        k = self.kernels
        return k.n_z * k.n_z + k.n_z + 1 + HISTORY * k.n_z + 1 + k.n_g + k.key_size + 1

    def new_memory(self, n_cases: int = 1) -> np.ndarray:
        """Jacobian memory of ``n_cases`` cases (none yet): pass it from chunk to chunk."""
        return np.zeros((n_cases, self.memory_size))

    def rollout(self, x0s, inputs, n_steps: int, memory=None, stats=None, tol=None, step_tol=None,
                max_iter=None, contraction: float | None = None, loop=None) -> list:
        """Fly ``n_steps`` steps of each case: x0s (B, n_x), inputs one array (B, n_steps, n_i) per input
        after x (rollout_step order).  Returns the outputs, one array (B, n_steps, n_o) each
        (rollout_step order: x_next, health, ...).  ``memory`` (B, memory_size) is updated in place;
        ``stats`` (B, 4) int64 is incremented (STAT_NAMES).  ``loop``: a
        ``controller.ClosedLoop`` (the feedback law makes the node controls; the control inputs
        are overwritten with the flown ones, its memory carried from call to call).  ``contraction``:
        the driver's kappa (None: ``CONTRACTION``, or ``CONTRACTION_EXTRA`` with extra unknowns)."""
        k = self.kernels
        if contraction is None:
            contraction = CONTRACTION if k.n_z == vi.UNKNOWN_EXTRA.start else CONTRACTION_EXTRA
        x0s = np.ascontiguousarray(x0s, float)
        n_cases = x0s.shape[0]
        if x0s.shape != (n_cases, k.input_sizes[0]):
            raise ValueError(f"x0 must be ({n_cases}, {k.input_sizes[0]}), got {x0s.shape}")
        arrays = []
        for name, size, value in zip(k.input_names[1:], k.input_sizes[1:], inputs):
            value = np.ascontiguousarray(value, float)
            if value.shape != (n_cases, n_steps, size):
                raise ValueError(f"input {name} must be ({n_cases}, {n_steps}, {size}), got {value.shape}")
            arrays.append(value)
        if len(arrays) != len(k.input_names) - 1:
            raise ValueError(f"{len(k.input_names) - 1} inputs needed ({', '.join(k.input_names[1:])})")
        outputs = [np.empty((n_cases, n_steps, size)) for size in k.output_sizes]
        memory = self.new_memory(n_cases) if memory is None else memory
        if memory.shape != (n_cases, self.memory_size) or memory.dtype != float or not memory.flags.c_contiguous:
            raise ValueError("memory must come from new_memory(n_cases)")
        stats = np.zeros((n_cases, 4), np.int64) if stats is None else stats
        if n_steps == 0:
            return outputs
        in_ptrs = (_DOUBLE_P * max(len(arrays), 1))(*[a.ctypes.data_as(_DOUBLE_P) for a in arrays])
        out_ptrs = (_DOUBLE_P * len(outputs))(*[o.ctypes.data_as(_DOUBLE_P) for o in outputs])
        common = (n_cases, int(n_steps), x0s.ctypes.data_as(_DOUBLE_P), in_ptrs, out_ptrs,
                  memory.ctypes.data_as(_DOUBLE_P), k.newton_tol if tol is None else float(tol),
                  k.step_tol if step_tol is None else float(step_tol),
                  k.max_iter if max_iter is None else int(max_iter), float(contraction),
                  stats.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong)))
        if loop is None:
            status = self._fn(*common)
        else:
            status = self._closed(*common, *loop.driver_arguments(n_cases, k.input_names[1:], n_steps))
            for i, name in enumerate(k.input_names[1:]):       # the flown controls, back to the caller
                if name in loop.CONTROL_INPUTS and arrays[i] is not inputs[i]:
                    inputs[i][...] = arrays[i]
        if status == -2:
            raise RuntimeError("fast rollout driver: the feedback law failed")
        if status != 0:
            raise MemoryError("fast rollout driver: out of memory")
        return outputs


#: bump when the driver's interface changes (part of the cache key)
KERNEL_VERSION = "fast-kernel 6"   # 2: fk_rollout_closed; 3: its n_measured; 4: fk_geom; 5: cached kernels CSE'd, fk_geom's own unit; 6: fk_influence


def compile_kernel(rollout_step: ca.Function, step: vi.Step, cache_dir: Optional[str] = None,
                   cached: tuple | None = None, pairs: ca.Function | None = None) -> FastKernel:
    """Compile (or load from the cache) the fast driver of ``rollout_step`` (``cached``, ``pairs``: as
    in ``derive_kernel``).  The cache key is the serialised ``rollout_step`` with the driver source
    and flags, so a cache hit needs neither the kernel derivation nor code generation."""
    start = time.perf_counter()
    key_text = "\n".join([KERNEL_VERSION, " ".join(FAST_FLAGS), " ".join(JACOBIAN_FLAGS), DRIVER_SOURCE.read_text(),
                          INFLUENCE_SOURCE.read_text(), step.function.name(),
                          repr((step.newton_tol, step.step_tol, step.max_iter)), repr(cached),
                          "" if pairs is None else pairs.serialize(), rollout_step.serialize()])
    path = compile_library(lambda: kernel_sources(derive_kernel(rollout_step, step, cached, pairs)), "fast_step",
                           lambda lib: (ctypes.CDLL(lib).fk_meta, lib)[1], cache_dir, FAST_FLAGS, key_text)
    return FastKernel(path, time.perf_counter() - start)


def fast_kernel(aircraft, cache_dir: Optional[str] = None, parametric: bool = False) -> FastKernel:
    """The compiled fast kernel of ``aircraft.rollout_step`` (``parametric``: of
    ``aircraft.parametric.rollout_step``, parameters and winds as inputs), built once per aircraft
    object and cache folder (``cache.aircraft_cache``).  With the lifting line the influence
    coefficients (functions of the node joint angles, ``c[CONTROLS.angles]``) are cached:
    recomputed only on steps where those angles change."""
    def build():
        functions = aircraft.parametric if parametric else aircraft
        cached = pairs = None
        if aircraft.config.induced in INFLUENCE_CACHED:
            cached, pairs = ("c", CONTROLS.angles), influence_pairs_function(aircraft)
        return compile_kernel(functions.rollout_step, functions.integrator_step, cache_dir, cached, pairs)
    return aircraft_cache(aircraft, ("fast_kernel", str(cache_dir), bool(parametric)), build)


def influence_pairs_function(aircraft) -> ca.Function:
    """(key) -> (p, W_t, W_n) (``induced.influence_pairs``) of the lifting line at the node joint
    angles key = c[CONTROLS.angles] (the other controls zero: the influence depends on the angles
    alone, which ``derive_kernel``'s match of the terms checks)."""
    from .aero_model import AeroModel
    from .induced import influence_pairs

    key = ca.SX.sym("key", len(range(CONTROLS.size)[CONTROLS.angles]))
    c = ca.SX.zeros(CONTROLS.size)
    c[CONTROLS.angles] = key
    model = AeroModel(aircraft.config, aircraft.strips, aircraft.aero, aircraft.h)
    return ca.Function("influence_pairs", [key], list(influence_pairs(model.node_influence(c[CONTROLS.joints]))))
