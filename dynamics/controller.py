"""Feedback controllers flown inside the rollout (docs/tracking.md, "Flying closed loop").

A :class:`FeedbackController` is generic: a CasADi Function ``law`` of numbers

    (y (n_x), row (n_row), c_ref (15 x m), memory (n_mem)) -> (c (15 x m), memory_next)

evaluated every ``period_steps`` = m steps at t_j = j m h, plus its numeric tables: ``rows``
(one per controller period; the last row holds for every later period), the reference node
controls ``reference`` at t_-1, t_0, ... (the last row held beyond) and the law's initial
``memory``.  At t_j the law gets the measurement y of the state, the table row j and the
reference controls at the nodes t_j + h .. t_j + m h, and returns the controls flown at those
nodes.  What the law computes (tracking LQR, saturation) is the builder's business
(``ocp.tracking_law.tracking_controller``); dynamics flies it.

Sensing (:class:`Sensing`): full-state measurement y_j = x(t_j) + n_j with zero-mean Gaussian
noise n_j of a standard deviation per state entry (given per state group ``r, q, v, omega, p``
or per state name, in SI units; the quaternion's noise is added to its components, so a
standard deviation s is a rotation of about 2 s rad), drawn per controller period from
``numpy.random.default_rng(seed)``, and a delay of ``delay_periods`` whole controller periods:
the law at t_j sees y_{j-d} (y_0 before that) and, in the first ``measured`` entries of its row,
what that measurement is compared with from the row of the measured period j - d (row 0 before
t_d; a tracker's reference state at the measurement's time), the rest of the row from row j.
So a delayed measurement of a flight on the reference is no error: without a disturbance the
delayed loop flies the reference exactly as the undelayed one does.

:class:`ClosedLoop` is one rollout's controller state (law memory, the node controls of the
current period, the ring of delayed measurements), the same memory for the compiled driver
(``fast_driver.c``, ``fk_rollout_closed``) and for the reference rollout's Python loop
(:meth:`ClosedLoop.step_controls`), so the two fly the same law.
"""
from __future__ import annotations

import ctypes
import threading
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from .compiled import COMPILE_FLAGS, compile_library, generate_code
from .layouts import CONTROLS

__all__ = ["STATE_GROUPS", "Sensing", "sensing_from_spec", "load_noise_spec", "FeedbackController", "ClosedLoop",
           "compiled_law",
           "flown_controls"]

#: the state groups a noise specification may name (else a state name of the layout)
STATE_GROUPS = ("r", "q", "v", "omega", "p")


@dataclass(frozen=True)
class Sensing:
    """What the controller measures (module docstring): ``noise_std`` per state entry (empty:
    exact), ``delay_periods`` whole controller periods, ``seed`` of the noise."""

    noise_std: tuple = ()
    delay_periods: int = 0
    seed: int | tuple = 0

    def __post_init__(self):
        if int(self.delay_periods) != self.delay_periods or self.delay_periods < 0:
            raise ValueError(f"delay_periods must be a whole number of controller periods >= 0, "
                             f"got {self.delay_periods!r}")
        if any(not (np.isfinite(s) and s >= 0) for s in self.noise_std):
            raise ValueError(f"noise_std must be finite and >= 0, got {self.noise_std}")

    @property
    def noisy(self) -> bool:
        return any(s > 0 for s in self.noise_std)

    def noise(self, n_periods: int, n_x: int, seed=None) -> np.ndarray | None:
        """(n_periods, n_x) measurement noise (None when exact); ``seed`` overrides ``self.seed``."""
        if not self.noisy:
            return None
        if len(self.noise_std) != n_x:
            raise ValueError(f"noise_std has {len(self.noise_std)} entries, the state has {n_x}")
        seed = self.seed if seed is None else seed
        rng = np.random.default_rng(list(np.atleast_1d(seed).astype(int)))
        return rng.standard_normal((int(n_periods), n_x)) * np.asarray(self.noise_std, float)


def sensing_from_spec(layout, noise=None, delay_periods: int = 0, seed=0) -> Sensing:
    """Sensing of a state ``layout`` from ``noise`` {group or state name: standard deviation}
    (groups ``STATE_GROUPS``; a name overrides its group).  ValueError naming an unknown name."""
    std = np.zeros(layout.size)
    names = layout.names
    noise = dict(noise or {})
    unknown = [k for k in noise if k not in STATE_GROUPS and k not in names]
    if unknown:
        raise ValueError(f"noise: unknown state name(s) {', '.join(map(repr, unknown))}; use a group "
                         f"({', '.join(STATE_GROUPS)}) or a state name ({', '.join(names)})")
    for key in sorted(noise, key=lambda k: k not in STATE_GROUPS):      # groups first, names override
        value = float(noise[key])
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"noise: {key!r} = {noise[key]!r} must be a standard deviation >= 0")
        std[getattr(layout, key) if key in STATE_GROUPS else layout.index(key)] = value
    return Sensing(tuple(float(s) for s in std) if std.any() else (), int(delay_periods), seed)


def load_noise_spec(path) -> dict:
    """{group or state name: standard deviation} from a JSON file (an object of numbers), for
    :func:`sensing_from_spec`; ValueError naming the file."""
    import json
    from pathlib import Path

    try:
        spec = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: not a readable JSON noise file ({error})") from None
    if not isinstance(spec, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                             for v in spec.values()):
        raise ValueError(f"{path}: a noise file is a JSON object of standard deviations, "
                         '{"omega": 0.01, "v": 0.1, ...}')
    return spec


@dataclass(frozen=True)
class FeedbackController:
    """A feedback law and its tables (module docstring).  ``h`` and ``state_names`` are the
    aircraft's it was made for; ``limits`` (lower, upper) of the 15 controls, for reports."""

    law: ca.Function
    rows: np.ndarray
    reference: np.ndarray
    memory: np.ndarray
    period_steps: int
    h: float
    state_names: tuple
    limits: tuple = ()
    sensing: Sensing = field(default_factory=Sensing)
    source: str = "<controller>"
    #: leading entries of a row that go with the measurement (module docstring)
    measured: int = 0

    def __post_init__(self):
        m = int(self.period_steps)
        f = self.law
        expected = [(len(self.state_names), 1), (self.rows.shape[1], 1), (CONTROLS.size, m), (self.memory.size, 1)]
        if m < 1 or f.n_in() != 4 or f.n_out() != 2 or [f.size_in(i) for i in range(4)] != expected \
                or f.size_out(0) != (CONTROLS.size, m) or f.size_out(1) != (self.memory.size, 1):
            raise ValueError(f"{self.source}: the law must map (y {expected[0]}, row {expected[1]}, c_ref "
                             f"{expected[2]}, memory {expected[3]}) -> (c {expected[2]}, memory_next)")
        if self.rows.ndim != 2 or self.rows.shape[0] < 1 or self.reference.ndim != 2 \
                or self.reference.shape[1] != CONTROLS.size or self.reference.shape[0] < 2:
            raise ValueError(f"{self.source}: rows must be (n_periods, n_row), reference (n_nodes >= 2, 15)")
        if not 0 <= int(self.measured) <= self.rows.shape[1]:
            raise ValueError(f"{self.source}: measured = {self.measured} must be in [0, {self.rows.shape[1]}] "
                             f"(entries of a row)")

    @property
    def period_s(self) -> float:
        return self.period_steps * self.h

    def with_sensing(self, sensing: Sensing) -> "FeedbackController":
        return replace(self, sensing=sensing)

    def check_aircraft(self, aircraft) -> None:
        """ValueError unless the controller was made for this aircraft's state and step."""
        if tuple(aircraft.state_layout.names) != tuple(self.state_names) or abs(aircraft.h - self.h) > 1e-15:
            raise ValueError(f"{self.source}: controller made for another aircraft (h = {self.h:g} s, "
                             f"{len(self.state_names)} states; this aircraft: h = {aircraft.h:g} s, "
                             f"{aircraft.state_layout.size} states)")

    def node_controls(self, n_steps: int) -> np.ndarray:
        """(n_steps + 3, 15) reference node controls at t_-1 .. t_{n_steps+1} (the last one held)."""
        rows = np.minimum(np.arange(int(n_steps) + 3), self.reference.shape[0] - 1)
        return self.reference[rows].copy()

    def start(self, x0s, n_steps: int, seeds=None, cache_dir=None) -> "ClosedLoop":
        """The closed-loop state of B cases from x0s (B, n_x); ``seeds`` one noise seed per case
        (default: ``sensing.seed`` for one case, (seed, b) for case b of several); ``cache_dir``
        of the compiled law."""
        return ClosedLoop(self, np.atleast_2d(np.asarray(x0s, float)), int(n_steps), seeds, cache_dir)


_LAWS: dict = {}
_LAWS_LOCK = threading.Lock()


def compiled_law(law: ca.Function, cache_dir=None) -> tuple:
    """(library, address of the law, address of its work-size function): ``law`` C-generated as
    ``fk_law`` and compiled once into the compile cache (``compiled.compile_library``)."""
    text = law.serialize()
    with _LAWS_LOCK:
        if (text, str(cache_dir)) in _LAWS:
            return _LAWS[text, str(cache_dir)]
        renamed = ca.Function("fk_law", [law.sx_in(i) for i in range(law.n_in())], law.call(law.sx_in()))
        library = compile_library(generate_code([renamed], "fk_law"), "fk_law", ctypes.CDLL, cache_dir,
                                  COMPILE_FLAGS)
        addresses = (library, ctypes.cast(library.fk_law, ctypes.c_void_p).value,
                     ctypes.cast(library.fk_law_work, ctypes.c_void_p).value)
        _LAWS[text, str(cache_dir)] = addresses
        return addresses


def flown_controls(c_prev, c, c_next) -> np.ndarray:
    """(n + 3, 15) node controls t_-1 .. t_{n+1} from one case's per-step inputs (n, 15) each."""
    return np.vstack([c_prev[:1], c, c_next[-1:], c_next[-1:]])


class ClosedLoop:
    """The controller state of one rollout of B cases (module docstring).  Per case, ``cmem``
    holds [law memory | node controls t_{jm-1} .. t_{jm+m} | (delay + 1) measurements]."""

    CONTROL_INPUTS = ("c_prev", "c", "c_next")

    def __init__(self, controller: FeedbackController, x0s, n_steps: int, seeds=None, cache_dir=None):
        self.controller, self.cache_dir = controller, cache_dir
        c, m, n_x = controller, controller.period_steps, x0s.shape[1]
        self.n_cases, self.n_x, self.k = x0s.shape[0], n_x, 0
        self.n_lmem = c.memory.size
        self.delay = int(c.sensing.delay_periods)
        n_periods = -(-int(n_steps) // m) + 1
        if seeds is None:
            seeds = [c.sensing.seed] if self.n_cases == 1 else [(*np.atleast_1d(c.sensing.seed), b)
                                                                for b in range(self.n_cases)]
        if len(seeds) != self.n_cases:
            raise ValueError(f"{len(seeds)} noise seeds for {self.n_cases} cases")
        noise = [c.sensing.noise(n_periods, n_x, s) for s in seeds]
        self.noise = None if noise[0] is None else np.ascontiguousarray(np.stack(noise))
        self.cmem = np.zeros((self.n_cases, self.n_lmem + (m + 2) * CONTROLS.size + (self.delay + 1) * n_x))
        self.cmem[:, :self.n_lmem] = c.memory
        self.window[:, :2] = c.reference[:2]
        self.rows = np.ascontiguousarray(c.rows, float)
        self.reference = np.ascontiguousarray(c.reference, float)

    @property
    def window(self) -> np.ndarray:
        """(B, m + 2, 15) view of the node controls t_{jm-1} .. t_{jm+m} of the current period."""
        m, n = self.controller.period_steps, CONTROLS.size
        return self.cmem[:, self.n_lmem:self.n_lmem + (m + 2) * n].reshape(self.n_cases, m + 2, n)

    @property
    def ring(self) -> np.ndarray:
        """(B, delay + 1, n_x) view of the measurements of the last delay + 1 periods."""
        return self.cmem[:, self.n_lmem + (self.controller.period_steps + 2) * CONTROLS.size:].reshape(
            self.n_cases, self.delay + 1, self.n_x)

    def driver_arguments(self, n_cases: int, input_names, n_steps: int) -> tuple:
        """The closed-loop arguments of ``fk_rollout_closed`` for the next ``n_steps`` steps."""
        if n_cases != self.n_cases:
            raise ValueError(f"closed loop started for {self.n_cases} cases, flown with {n_cases}")
        missing = [n for n in self.CONTROL_INPUTS if n not in input_names]
        if missing:
            raise ValueError(f"the step has no control input(s) {missing}")
        _, law, work = compiled_law(self.controller.law, self.cache_dir)
        p = ctypes.POINTER(ctypes.c_double)
        noise = self.noise
        args = (law, work, self.k, self.controller.period_steps, self.delay, self.rows.shape[0],
                self.rows.shape[1], int(self.controller.measured), self.rows.ctypes.data_as(p), self.reference.shape[0], 0,
                self.reference.ctypes.data_as(p), self.n_lmem, 0 if noise is None else noise.shape[1],
                None if noise is None else noise.ctypes.data_as(p), self.cmem.shape[1],
                self.cmem.ctypes.data_as(p), *(list(input_names).index(n) for n in self.CONTROL_INPUTS))
        self.k += int(n_steps)
        return args

    def step_controls(self, b: int, x) -> tuple:
        """(c_prev, c, c_next) of step ``self.k`` of case b from its state x (the reference
        rollout's loop, the driver's logic in Python; one case at a time: advances ``self.k``)."""
        c, m, k = self.controller, self.controller.period_steps, self.k
        window, ring = self.window[b], self.ring[b]
        o = k % m
        if o == 0:
            j = k // m
            if j > 0:
                window[:2] = window[m:m + 2]
            ring[j % (self.delay + 1)] = np.asarray(x, float) + (
                self.noise[b, j] if self.noise is not None and j < self.noise.shape[1] else 0.0)
            y = ring[max(j - self.delay, 0) % (self.delay + 1)]
            nodes = np.minimum(j * m + np.arange(1, m + 1) + 1, self.reference.shape[0] - 1)
            last = self.rows.shape[0] - 1
            row = self.rows[min(j, last)].copy()
            row[:c.measured] = self.rows[min(max(j - self.delay, 0), last), :c.measured]
            controls, memory = c.law(y, row, self.reference[nodes].T, self.cmem[b, :self.n_lmem])
            window[2:] = np.array(controls).T
            self.cmem[b, :self.n_lmem] = np.array(memory).ravel()
        self.k += 1
        return window[o].copy(), window[o + 1].copy(), window[o + 2].copy()
