"""Forward simulation of the aircraft: control schedules, rollout, trajectory container.

Control schedule: a JSON or CSV time table.  Columns (CSV header / JSON keys):
``time_s`` (required, increasing), ``throttle`` (0..1), ``elevator_deg``, ``rudder_deg``,
and wing angles either symmetric (``sweep_deg``, ``dihedral_deg``, ``incidence_deg``) or
per side (``sweep_left_deg``, ..., ``incidence_right_deg``).  Missing columns are 0;
unknown columns are errors.  Throttle, elevator and rudder are interpolated linearly;
wing angles by a monotone cubic Hermite (PCHIP) interpolant, so they are continuously
differentiable and their rates come from the same interpolant.  Outside the table the
end values are held (rates 0).  Angles and rates are checked against the joint limits of
the aircraft; a violation is a ValueError naming the file, column and time.

Rollout: the aircraft's ``rollout_step`` mapped over chunks of steps with
``Function.mapaccum`` (optionally C-compiled and cached), with a progress line on stderr.
A failed Newton solve raises :class:`SimulationError` naming the step; the trajectory up
to that step is attached to the exception (``error.trajectory``).
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import quaternion as quat
from . import variational as vi
from .compiled import compile_function
from .aircraft import ANGLE_NAMES, CONTROLS, Aircraft
from .airframe import JOINT_NAMES

SCHEDULE_COLUMNS = ("time_s", "throttle", "elevator_deg", "rudder_deg") + tuple(
    f"{j}_deg" for j in JOINT_NAMES) + tuple(f"{name}_deg" for name in ANGLE_NAMES)


class SimulationError(RuntimeError):
    """A failed step; ``trajectory`` holds the states up to (not including) the failed step."""

    def __init__(self, message, trajectory=None, step=None):
        super().__init__(message)
        self.trajectory = trajectory
        self.step = step


# ----------------------------------------------------------------------------------------
# schedules
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControlSchedule:
    """Time table of controls (radians inside), see module docstring."""

    time_s: np.ndarray
    throttle: np.ndarray
    elevator: np.ndarray
    rudder: np.ndarray
    angles: np.ndarray  # (n_times, 6) in ANGLE_NAMES order, rad
    source: str = "<schedule>"

    @classmethod
    def from_columns(cls, columns: dict, source: str = "<schedule>") -> "ControlSchedule":
        unknown = sorted(set(columns) - set(SCHEDULE_COLUMNS))
        if unknown:
            raise ValueError(f"{source}: unknown column(s) {', '.join(unknown)}; known: {', '.join(SCHEDULE_COLUMNS)}")
        if "time_s" not in columns:
            raise ValueError(f"{source}: missing column 'time_s'")
        try:
            t = np.asarray(columns["time_s"], dtype=float).ravel()
        except (TypeError, ValueError):
            raise ValueError(f"{source}: column 'time_s' must be numbers") from None
        n = t.size
        if n < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError(f"{source}: column 'time_s' must be finite and strictly increasing")

        def column(name, default=0.0):
            if name not in columns:
                return np.full(n, default)
            try:
                values = np.asarray(columns[name], dtype=float).ravel()
            except (TypeError, ValueError):
                raise ValueError(f"{source}: column '{name}' must be numbers") from None
            if values.size != n:
                raise ValueError(f"{source}: column '{name}' has {values.size} entries, time_s has {n}")
            if not np.all(np.isfinite(values)):
                raise ValueError(f"{source}: column '{name}' has a non-finite entry at "
                                 f"time {t[int(np.flatnonzero(~np.isfinite(values))[0])]} s")
            return values

        angles = np.zeros((n, 6))
        for i, name in enumerate(ANGLE_NAMES):
            joint = name.rsplit("_", 1)[0]
            if f"{name}_deg" in columns and f"{joint}_deg" in columns:
                raise ValueError(f"{source}: give either '{joint}_deg' or '{name}_deg', not both")
            key = f"{name}_deg" if f"{name}_deg" in columns else f"{joint}_deg"
            angles[:, i] = np.radians(column(key))
        return cls(t, column("throttle"), np.radians(column("elevator_deg")),
                   np.radians(column("rudder_deg")), angles, source)

    @classmethod
    def load(cls, path) -> "ControlSchedule":
        """Read a JSON (object of columns) or CSV (header row) schedule."""
        return cls.from_columns(read_schedule_columns(path), str(path))

    @classmethod
    def constant(cls, control, source="<constant>") -> "ControlSchedule":
        """Schedule holding one control vector (ControlLayout order) for all time."""
        c = np.asarray(control, float)
        return cls(np.array([0.0]), c[[0]], c[[1]], c[[2]], c[CONTROLS.angles][None, :], source)

    def sample(self, times) -> np.ndarray:
        """Controls (len(times), 15): linear surfaces, PCHIP wing angles and their rates."""
        times = np.asarray(times, float)
        out = np.zeros((times.size, CONTROLS.size))
        out[:, CONTROLS.throttle] = np.interp(times, self.time_s, self.throttle)
        out[:, CONTROLS.elevator] = np.interp(times, self.time_s, self.elevator)
        out[:, CONTROLS.rudder] = np.interp(times, self.time_s, self.rudder)
        if self.time_s.size < 2:
            out[:, CONTROLS.angles] = self.angles[0]
            return out
        from scipy.interpolate import PchipInterpolator

        clamped = np.clip(times, self.time_s[0], self.time_s[-1])
        inside = (times >= self.time_s[0]) & (times <= self.time_s[-1])
        spline = PchipInterpolator(self.time_s, self.angles, axis=0)
        out[:, CONTROLS.angles] = spline(clamped)
        out[:, CONTROLS.rates] = spline.derivative()(clamped) * inside[:, None]
        return out


def read_schedule_columns(path) -> dict:
    """Columns of a JSON (object of lists; a "description" string is ignored) or CSV
    (header row, '#' comment lines) schedule file, unconverted."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"schedule file {path} does not exist")
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{path}: not valid JSON ({error})") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a JSON object of columns")
        data.pop("description", None)
        return data
    with path.open(newline="") as fh:
        rows = [row for row in csv.reader(fh) if row and not row[0].lstrip().startswith("#")]
    if not rows:
        raise ValueError(f"{path}: empty schedule")
    header = [h.strip() for h in rows[0]]
    columns = {name: [] for name in header}
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}: row {line} has {len(row)} entries, header has {len(header)}")
        for name, value in zip(header, row):
            try:
                columns[name].append(float(value))
            except ValueError:
                raise ValueError(f"{path}: row {line}, column '{name}': not a number ({value!r})") from None
    return columns


def check_controls(aircraft: Aircraft, controls: np.ndarray, times: np.ndarray, source: str) -> None:
    """ValueError naming ``source``, the control and the time of the first limit violation."""
    config = aircraft.config
    limits = config.wing.limits
    tol = 1e-9

    def fail(name, index, value, bound):
        raise ValueError(f"{source}: {name} = {value:.6g} at t = {times[index]:.6g} s exceeds the limit {bound}")

    thr = controls[:, CONTROLS.throttle]
    bad = np.flatnonzero((thr < -tol) | (thr > 1 + tol))
    if bad.size:
        fail("throttle", bad[0], thr[bad[0]], "[0, 1]")
    for col, surface in ((CONTROLS.elevator, config.horizontal_tail), (CONTROLS.rudder, config.vertical_tail)):
        name = CONTROLS.names[col]
        deg = np.degrees(controls[:, col])
        bad = np.flatnonzero(np.abs(deg) > surface.flap_limit_deg + tol)
        if bad.size:
            fail(f"{name}_deg", bad[0], deg[bad[0]], f"+-{surface.flap_limit_deg} deg")
    for i, name in enumerate(ANGLE_NAMES):
        joint = name.rsplit("_", 1)[0]
        low, high = limits.angle_limits_deg(joint)
        deg = np.degrees(controls[:, CONTROLS.angles][:, i])
        bad = np.flatnonzero((deg < low - tol) | (deg > high + tol))
        if bad.size:
            fail(f"{name}_deg", bad[0], deg[bad[0]], f"wing.limits.{joint}_deg = [{low}, {high}]")
        rate = np.degrees(controls[:, CONTROLS.rates][:, i])
        rate_limit = limits.rate_limit_deg_s(joint)
        bad = np.flatnonzero(np.abs(rate) > rate_limit * (1 + 1e-9) + tol)
        if bad.size:
            fail(f"{name}_rate_deg_s", bad[0], rate[bad[0]], f"wing.limits.{joint}_rate_deg_s = {rate_limit}")


# ----------------------------------------------------------------------------------------
# trajectory container
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Trajectory:
    """Simulated history.  Node quantities (index k = 0..N, time t):

    r, q, euler_deg (yaw, pitch, roll), com (inertial centre of mass), s, s_dot (joint
    angles/rates, ANGLE_NAMES order, rad), controls (ControlLayout), p (GK state per
    strip; empty for other aero modes), v, omega (mean of the adjacent half-step values).
    Half-step quantities (interval [t_k, t_{k+1}], time t_half): v_half, omega_half,
    alpha, U (per strip), alpha_rate (alpha_dot at t_k, per strip).
    """

    t: np.ndarray
    r: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    euler_deg: np.ndarray
    com: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    controls: np.ndarray
    p: np.ndarray
    t_half: np.ndarray
    v_half: np.ndarray
    omega_half: np.ndarray
    alpha: np.ndarray
    U: np.ndarray
    alpha_rate: np.ndarray
    states: np.ndarray
    strip_names: tuple
    h: float
    aero: str

    @property
    def steps(self) -> int:
        return self.t.size - 1

    def save_npz(self, path) -> Path:
        path = Path(path)
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        data["strip_names"] = np.array(self.strip_names)
        data["h"] = np.array(self.h)
        data["aero"] = np.array(self.aero)
        np.savez_compressed(path, **data)
        return path

    @classmethod
    def load_npz(cls, path) -> "Trajectory":
        with np.load(path) as data:
            values = {f.name: data[f.name] for f in dataclasses.fields(cls)}
        values["strip_names"] = tuple(str(s) for s in values["strip_names"])
        values["h"] = float(values["h"])
        values["aero"] = str(values["aero"])
        return cls(**values)

    def strip(self, name_or_index, quantity="alpha") -> np.ndarray:
        index = name_or_index if isinstance(name_or_index, int) else self.strip_names.index(name_or_index)
        return getattr(self, quantity)[:, index]


def build_trajectory(aircraft: Aircraft, states, controls, alpha, speed, rate, t0=0.0) -> Trajectory:
    """Trajectory from states x_0..x_N (N+1, n_x), node controls (N+1, 15) and half-step data."""
    states = np.asarray(states, float)
    n = states.shape[0] - 1
    h = aircraft.h
    t = t0 + h * np.arange(n + 1)
    r, q = states[:, 0:3], states[:, 3:7]
    v_half, w_half = states[1:, 7:10], states[1:, 10:13]
    v_state, w_state = states[:, 7:10], states[:, 10:13]
    v_nodes, w_nodes = v_state.copy(), w_state.copy()
    if n >= 1:
        v_nodes[:-1] = 0.5 * (v_state[:-1] + v_state[1:])
        w_nodes[:-1] = 0.5 * (w_state[:-1] + w_state[1:])
    yaw, pitch, roll = quat.to_euler(q / np.linalg.norm(q, axis=1, keepdims=True))
    euler = np.degrees(np.column_stack([yaw, pitch, roll]))
    s = controls[:, CONTROLS.angles]
    com_body = np.array(aircraft.centre_of_mass_body.map(n + 1)(s.T)).T
    com = r + quat.rotate(q, com_body)
    return Trajectory(t=t, r=r, q=q, v=v_nodes, omega=w_nodes, euler_deg=euler, com=com, s=s,
                      s_dot=controls[:, CONTROLS.rates], controls=controls,
                      p=states[:, aircraft.state_layout.p], t_half=t[:-1] + h / 2,
                      v_half=v_half, omega_half=w_half, alpha=np.asarray(alpha).reshape(n, -1),
                      U=np.asarray(speed).reshape(n, -1), alpha_rate=np.asarray(rate).reshape(n, -1),
                      states=states, strip_names=aircraft.strip_names, h=h, aero=aircraft.aero)


# ----------------------------------------------------------------------------------------
# rollout
# ----------------------------------------------------------------------------------------
# (id(aircraft), chunk, compile, cache_dir) -> (aircraft, Function).  The entry holds the
# aircraft itself, so its id cannot be reused by another aircraft while the entry exists.
_CHUNK_CACHE: dict = {}


def chunk_function(aircraft: Aircraft, chunk: int, compile: bool = False, cache_dir=None):
    """mapaccum of ``aircraft.rollout_step`` over ``chunk`` steps (optionally compiled, cached)."""
    key = (id(aircraft), int(chunk), bool(compile), str(cache_dir) if compile else None)
    cached = _CHUNK_CACHE.get(key)
    if cached is None or cached[0] is not aircraft:
        function = aircraft.rollout_step.mapaccum(f"aircraft_chunk_{int(chunk)}", int(chunk))
        if compile:
            function = compile_function(function, cache_dir)
        cached = _CHUNK_CACHE[key] = (aircraft, function)
    return cached[1]


def node_controls(schedule: ControlSchedule, n_steps: int, h: float, t0: float = 0.0) -> np.ndarray:
    """Controls at the nodes t_{-1} .. t_{N+1}: array (N+3, 15); row j is node j - 1."""
    return schedule.sample(t0 + h * (np.arange(n_steps + 3) - 1))


def rollout(aircraft: Aircraft, x0, controls, n_steps: int, chunk: int = 1000, compile: bool = False,
            cache_dir=None, progress: bool = False, health_tol: float = 1e-8, t0: float = 0.0) -> Trajectory:
    """Simulate ``n_steps`` steps from x0 with node controls (N+3, 15) (see ``node_controls``).

    Raises SimulationError at the first failed step with the trajectory up to it.
    """
    x0 = np.asarray(x0, float).ravel()
    if x0.size != aircraft.state_layout.size:
        raise ValueError(f"x0 has {x0.size} entries, the state has {aircraft.state_layout.size}")
    controls = np.asarray(controls, float)
    if controls.shape != (n_steps + 3, CONTROLS.size):
        raise ValueError(f"controls must be ({n_steps + 3}, {CONTROLS.size}), got {controls.shape}")
    chunk = int(max(1, min(chunk, n_steps)))
    function = chunk_function(aircraft, chunk, compile, cache_dir)
    n_strips = aircraft.n_strips
    states = np.zeros((n_steps + 1, x0.size))
    alpha = np.zeros((n_steps, n_strips))
    speed = np.zeros((n_steps, n_strips))
    rate = np.zeros((n_steps, n_strips))
    states[0] = x0
    start = time.perf_counter()
    k0 = 0
    x = x0
    C = controls.T
    while k0 < n_steps:
        m = min(chunk, n_steps - k0)
        idx = np.arange(k0, k0 + chunk)
        idx = np.minimum(idx, n_steps - 1)  # pad the last chunk by repeating its last step
        X, H, A, U, R = function(x, C[:, idx], C[:, idx + 1], C[:, idx + 2])
        X, H = np.array(X)[:, :m], np.array(H)[:, :m]
        states[k0 + 1:k0 + 1 + m] = X.T
        alpha[k0:k0 + m] = np.array(A)[:, :m].T
        speed[k0:k0 + m] = np.array(U)[:, :m].T
        rate[k0:k0 + m] = np.array(R)[:, :m].T
        try:
            vi.check_health(H, tol=health_tol, first_step=k0)
            if not np.all(np.isfinite(X)):
                bad = int(np.flatnonzero(~np.all(np.isfinite(X), axis=0))[0])
                raise RuntimeError(f"variational step {k0 + bad}: non-finite state")
        except RuntimeError as error:
            step = _failed_step(H, X, health_tol, k0)
            traj = build_trajectory(aircraft, states[:step + 1], controls[1:step + 2], alpha[:step],
                                    speed[:step], rate[:step], t0)
            raise SimulationError(f"simulation failed at step {step} (t = {t0 + step * aircraft.h:.6g} s): "
                                  f"{error}; the trajectory up to that step is kept", traj, step) from None
        x = X[:, -1]
        k0 += m
        if progress:
            elapsed = time.perf_counter() - start
            print(f"\rsimulate: {100 * k0 / n_steps:5.1f}% ({k0}/{n_steps} steps, "
                  f"{k0 / max(elapsed, 1e-9):,.0f} steps/s)", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return build_trajectory(aircraft, states, controls[1:n_steps + 2], alpha, speed, rate, t0)


def _failed_step(H, X, tol, k0):
    res, phi = H
    bad = ~(res <= tol) | ~(phi < 1.0) | ~np.all(np.isfinite(X), axis=0)
    return k0 + int(np.argmax(bad))


def simulate(aircraft: Aircraft, x0, schedule: ControlSchedule, duration: float, check_limits: bool = True,
             **rollout_options) -> Trajectory:
    """Roll out ``duration`` seconds under ``schedule`` (limits checked at every node)."""
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration}")
    n_steps = int(round(duration / aircraft.h))
    if n_steps < 1:
        raise ValueError(f"duration {duration} s is shorter than one step h = {aircraft.h} s")
    controls = node_controls(schedule, n_steps, aircraft.h)
    if check_limits:
        check_controls(aircraft, controls, aircraft.h * (np.arange(n_steps + 3) - 1), schedule.source)
    return rollout(aircraft, x0, controls, n_steps, **rollout_options)


# ----------------------------------------------------------------------------------------
# plots
# ----------------------------------------------------------------------------------------
def default_plot_strips(trajectory: Trajectory) -> list:
    names = trajectory.strip_names
    wanted = []
    for prefix in ("left_wing", "right_wing", "horizontal_tail"):
        group = [n for n in names if n.startswith(prefix)]
        if group:
            wanted += [group[0], group[-1]] if prefix != "horizontal_tail" else [group[len(group) // 2]]
    return wanted


def plot_trajectory(trajectory: Trajectory, aircraft: Aircraft | None = None, strips=None, side_views: int = 8):
    """Figures (dict name -> matplotlib Figure): attitude, altitude_speed, alpha, wing_angles,
    side_view (if ``aircraft`` is given)."""
    import matplotlib.pyplot as plt

    tr = trajectory
    figures = {}
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, label in enumerate(("yaw", "pitch", "roll")):
        ax.plot(tr.t, tr.euler_deg[:, i], label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("Euler angle (deg)")
    ax.legend()
    ax.grid(True)
    figures["attitude"] = fig

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a1.plot(tr.t, -tr.r[:, 2], label="O")
    a1.plot(tr.t, -tr.com[:, 2], "--", label="centre of mass")
    a1.set_ylabel("altitude (m)")
    a1.legend()
    a1.grid(True)
    a2.plot(tr.t_half, np.linalg.norm(tr.v_half, axis=1))
    a2.set_ylabel("speed |v| (m/s)")
    a2.set_xlabel("t (s)")
    a2.grid(True)
    figures["altitude_speed"] = fig

    fig, ax = plt.subplots(figsize=(7, 4))
    for name in strips or default_plot_strips(tr):
        ax.plot(tr.t_half, np.degrees(tr.strip(name, "alpha")), label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("strip alpha (deg)")
    ax.legend(fontsize=8)
    ax.grid(True)
    figures["alpha"] = fig

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate(ANGLE_NAMES):
        ax.plot(tr.t, np.degrees(tr.s[:, i]), "-" if "left" in name else "--", label=name)
    ax.plot(tr.t, np.degrees(tr.controls[:, CONTROLS.elevator]), ":", label="elevator")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("angle (deg)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True)
    figures["wing_angles"] = fig

    if aircraft is not None:
        figures["side_view"] = plot_side_view(tr, aircraft, side_views)
    return figures


def _outline_body(aircraft: Aircraft, s) -> list:
    """Polylines (body frame) of the aircraft: fuselage, left wing root/tip chords, tails."""
    from .multibody import joint_rotation

    config = aircraft.config
    lines = []
    nose = np.array(config.propeller.position_m)
    tail = np.array(config.horizontal_tail.root_quarter_chord_m) - [0.75 * config.horizontal_tail.root_chord_m, 0, 0]
    lines.append(np.array([nose, tail]))
    for strip_set in aircraft.strips:
        idx = [0, strip_set.count - 1]
        if strip_set.component == "fuselage":
            rot, hinge = np.eye(3), np.zeros(3)
        else:
            side = -1 if strip_set.component == "left_wing" else 1
            i = 0 if side < 0 else 1
            rot = np.array(joint_rotation(side, *s[3 * i:3 * i + 3]))
            hinge = np.array(strip_set.hinge_m)
        for j in idx:
            c = strip_set.chord_m[j]
            qc = strip_set.quarter_chord_m[j]
            t = strip_set.chord_axis[j]
            le, te = qc + 0.25 * c * t, qc - 0.75 * c * t
            lines.append(np.array([hinge + rot @ le, hinge + rot @ te]))
    return lines


def plot_side_view(trajectory: Trajectory, aircraft: Aircraft, count: int = 8):
    """Side view (north vs altitude) of the aircraft outline at ``count`` instants."""
    import matplotlib.pyplot as plt

    tr = trajectory
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(tr.r[:, 0], -tr.r[:, 2], color="0.7", lw=1)
    for k in np.linspace(0, tr.steps, max(count, 2)).astype(int):
        for line in _outline_body(aircraft, tr.s[k]):
            pts = tr.r[k] + quat.rotate(tr.q[k], line)
            ax.plot(pts[:, 0], -pts[:, 2], "k-", lw=1)
        ax.annotate(f"{tr.t[k]:.2f} s", (tr.r[k, 0], -tr.r[k, 2]), fontsize=7,
                    xytext=(0, 8), textcoords="offset points")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("north (m)")
    ax.set_ylabel("altitude (m)")
    ax.grid(True)
    return fig


# ----------------------------------------------------------------------------------------
# starting condition
# ----------------------------------------------------------------------------------------
def level_flight_start(aircraft: Aircraft, speed: float, altitude: float = 100.0, sweep: float = 0.0,
                       dihedral: float = 0.0, incidence: float = 0.0, guess=(0.05, -0.05, 0.3)):
    """Steady wings-level flight along north at ``speed``: solves for (pitch, elevator, throttle)
    so that force and pitching moment (with gravity, about O) vanish, with the GK states at
    their quasistatic value.  x0 is a fixed point of the discrete step (up to the advance of
    the position by h V); a starting condition for simulations, not the trim study
    (ocp/trim.py).  Returns (x0, control); ValueError if no solution is found.
    """
    import casadi as ca

    unknown = ca.SX.sym("trim", 3)
    pitch, elevator, throttle = unknown[0], unknown[1], unknown[2]
    c = ca.SX.zeros(CONTROLS.size)
    c[CONTROLS.throttle], c[CONTROLS.elevator] = throttle, elevator
    for i in range(2):
        c[3 + 3 * i], c[4 + 3 * i], c[5 + 3 * i] = sweep, dihedral, incidence
    q = quat.from_euler(0.0, pitch, 0.0)
    base = ca.vertcat(0, 0, -altitude, q, speed, 0, 0, 0, 0, 0)
    n_p = aircraft.state_layout.n_p
    p0_fn = aircraft.p0_of_interval
    x = base if n_p == 0 else ca.vertcat(base, p0_fn(ca.vertcat(base, ca.SX.zeros(n_p)), c, c))
    out = aircraft.interval(x, c, c)
    force, torque = out[2], out[3]
    mass, com, _ = aircraft.multibody.mass_properties(np.array([sweep, dihedral, incidence] * 2))
    g_body = quat.rotate_inverse(q, ca.DM([0, 0, mass * aircraft.config.environment.gravity_m_s2]))
    total_force = force + g_body
    total_torque = torque + ca.cross(ca.DM(com), g_body)
    res = ca.vertcat(total_force[0], total_force[2], total_torque[1])
    solver = ca.rootfinder("level_flight", "newton", ca.Function("r", [unknown], [res]),
                           {"abstol": 1e-10, "max_iter": 50, "error_on_fail": False})
    sol = np.array(solver(ca.DM(guess))).ravel()
    check = np.array(ca.Function("c", [unknown], [res])(sol)).ravel()
    if not np.all(np.isfinite(sol)) or np.abs(check).max() > 1e-6:
        raise ValueError(f"no steady level flight found at {speed} m/s (residual {np.abs(check).max():.3g})")
    control = CONTROLS.pack(sol[2], sol[1], 0.0, [sweep, dihedral, incidence] * 2, np.zeros(6))
    # The trim state itself (v_{-1/2} = (V, 0, 0), omega = 0, p = p0) is a fixed point of the
    # discrete step: gravity and the loads balance over each whole interval.  (initial_state
    # would add gravity's half-step impulse alone and start the aircraft slightly unbalanced.)
    x0 = np.array(ca.Function("trim_state", [unknown], [x])(sol)).ravel()
    return x0, control
