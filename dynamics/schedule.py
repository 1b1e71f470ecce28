"""Control schedules: a time table of the aircraft's controls, its interpolation, reading,
writing and the joint/flap/throttle limit check (angles, throttle and rates).  Format (docs/aircraft.md, "Control schedules"):

JSON (object of columns, optional ``"description"`` and ``"interpolation"``) or CSV (header
row; ``#`` comment lines; ``# interpolation: hermite`` sets the interpolation); a UTF-8 byte
order mark is accepted.  Columns:

* ``time_s`` (required, strictly increasing), ``throttle`` (0..1);
* ``elevator_deg`` / ``elevator_rad``, ``rudder_deg`` / ``rudder_rad``;
* wing angles, symmetric (``sweep_deg``, ``dihedral_deg``, ``incidence_deg``) or per side
  (``sweep_left_deg``, ..., ``incidence_right_deg``), each also in radians (``sweep_rad``,
  ``sweep_left_rad``, ...);
* optional wing-angle rates in the same forms: ``sweep_rate_deg_s`` / ``sweep_rate_rad_s``,
  ``sweep_left_rate_deg_s`` / ``sweep_left_rate_rad_s``, ...

A control given twice (degrees and radians, or symmetric and per side) is an error, as is
an unknown column.  Missing controls take ``defaults`` (0 unless given).

Interpolation of the wing angles s(t) and rates s'(t) between table times t_i:

* ``pchip`` (default without rate columns): monotone cubic Hermite (PCHIP); rates are the
  interpolant's derivative.  Rate columns are not allowed.
* ``hermite`` (default with rate columns): cubic Hermite in angle and rate,
  s(t) = h00 s_i + h10 dt m_i + h01 s_{i+1} + h11 dt m_{i+1} with s = (t - t_i)/dt and the
  table rates m_i, so node rates are exactly the given ones and the angles' derivative
  (the manoeuvre designer's parametrisation); absent rate columns are 0.

Throttle, elevator and rudder are piecewise linear in both modes.  Outside the table the end
values are held with rates 0.  :meth:`ControlSchedule.save_csv` writes radians with
``repr`` floats, so :meth:`ControlSchedule.load` gives back the node controls bitwise.
"""
from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .aircraft import ANGLE_NAMES, CONTROLS, Aircraft
from .airframe import JOINT_NAMES, RATE_LIMIT_FIELDS

__all__ = ["INTERPOLATIONS", "SURFACE_NAMES", "SCHEDULE_COLUMNS", "ControlSchedule", "cubic_hermite",
           "read_schedule_file", "node_controls", "check_control_limits", "check_surface_rates"]

INTERPOLATIONS = ("pchip", "hermite")
SURFACE_NAMES = ("elevator", "rudder")


def _angle_columns(name: str) -> tuple:
    """(degree column, radian column) of a wing angle or surface ``name``."""
    return f"{name}_deg", f"{name}_rad"


def _rate_columns(name: str) -> tuple:
    """(degree/s column, radian/s column) of the rate of wing angle ``name``."""
    return f"{name}_rate_deg_s", f"{name}_rate_rad_s"


SCHEDULE_COLUMNS = (("time_s", "throttle")
                    + tuple(c for name in SURFACE_NAMES for c in _angle_columns(name))
                    + tuple(c for name in JOINT_NAMES + ANGLE_NAMES for c in _angle_columns(name))
                    + tuple(c for name in JOINT_NAMES + ANGLE_NAMES for c in _rate_columns(name)))


@dataclass(frozen=True)
class ControlSchedule:
    """Time table of controls (SI units, radians), see module docstring.

    ``angles`` and ``rates`` are (n_times, 6) in ANGLE_NAMES order; ``rates`` is None for
    ``pchip`` (derived from the interpolant) and required for ``hermite``.
    """

    time_s: np.ndarray
    throttle: np.ndarray
    elevator: np.ndarray
    rudder: np.ndarray
    angles: np.ndarray
    source: str = "<schedule>"
    rates: np.ndarray | None = None
    interpolation: str = "pchip"

    def __post_init__(self):
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"{self.source}: interpolation must be one of {INTERPOLATIONS}, "
                             f"got {self.interpolation!r}")
        n = np.size(self.time_s)
        if (self.rates is None) != (self.interpolation == "pchip"):
            raise ValueError(f"{self.source}: rates are given exactly when the interpolation is 'hermite'")
        for name in ("throttle", "elevator", "rudder"):
            if np.shape(getattr(self, name)) != (n,):
                raise ValueError(f"{self.source}: {name} must have {n} entries (one per time)")
        for name in ("angles", "rates"):
            value = getattr(self, name)
            if value is not None and np.shape(value) != (n, len(ANGLE_NAMES)):
                raise ValueError(f"{self.source}: {name} must be ({n}, {len(ANGLE_NAMES)})")

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_columns(cls, columns: dict, source: str = "<schedule>", interpolation: str | None = None,
                     defaults: dict | None = None) -> "ControlSchedule":
        """Schedule from a dict of columns (names as in the module docstring).

        ``interpolation`` None: ``hermite`` if any rate column is given, else ``pchip``.
        ``defaults``: values (SI, rad) for "throttle", "elevator", "rudder" absent from the table.
        """
        unknown = sorted(set(columns) - set(SCHEDULE_COLUMNS))
        if unknown:
            raise ValueError(f"{source}: unknown column(s) {', '.join(unknown)}; known: {', '.join(SCHEDULE_COLUMNS)}")
        unknown = sorted(set(defaults or {}) - {"throttle", "elevator", "rudder"})
        if unknown:
            raise ValueError(f"{source}: defaults only for throttle, elevator, rudder, got {', '.join(unknown)}")
        defaults = {"throttle": 0.0, "elevator": 0.0, "rudder": 0.0, **(defaults or {})}
        if "time_s" not in columns:
            raise ValueError(f"{source}: missing column 'time_s'")
        try:
            t = np.asarray(columns["time_s"], dtype=float).ravel()
        except (TypeError, ValueError):
            raise ValueError(f"{source}: column 'time_s' must be numbers") from None
        n = t.size
        if n < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError(f"{source}: column 'time_s' must be finite and strictly increasing")

        def column(name):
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

        def angular(candidates, default):
            """Column (rad or rad/s) from the first present of ``candidates`` (pairs (deg, rad)
            of alternatives); an error if more than one is present."""
            present = [name for pair in candidates for name in pair if name in columns]
            if len(present) == 2:
                raise ValueError(f"{source}: give either '{present[0]}' or '{present[1]}', not both")
            if len(present) > 2:
                raise ValueError(f"{source}: give only one of {', '.join(repr(p) for p in present)}")
            if not present:
                return None if default is None else np.full(n, float(default))
            name = present[0]
            values = column(name)
            return values if "_rad" in name else np.radians(values)

        rate_given = any(name in columns for name in JOINT_NAMES + ANGLE_NAMES
                         for name in _rate_columns(name))
        if interpolation is None:
            interpolation = "hermite" if rate_given else "pchip"
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"{source}: interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}")
        if interpolation == "pchip" and rate_given:
            raise ValueError(f"{source}: rate columns need interpolation 'hermite' (pchip derives the rates)")

        angles = np.zeros((n, len(ANGLE_NAMES)))
        rates = np.zeros((n, len(ANGLE_NAMES))) if interpolation == "hermite" else None
        for i, name in enumerate(ANGLE_NAMES):
            joint = name.rsplit("_", 1)[0]
            angles[:, i] = angular((_angle_columns(joint), _angle_columns(name)), 0.0)
            if rates is not None:
                rates[:, i] = angular((_rate_columns(joint), _rate_columns(name)), 0.0)
        if rates is not None:
            _check_rates_move_angles(columns, t, angles, rates, source)
        throttle = column("throttle") if "throttle" in columns else np.full(n, float(defaults["throttle"]))
        elevator = angular((_angle_columns("elevator"),), defaults["elevator"])
        rudder = angular((_angle_columns("rudder"),), defaults["rudder"])
        return cls(t, throttle, elevator, rudder, angles, source, rates, interpolation)

    @classmethod
    def from_node_controls(cls, time_s, controls, interpolation: str = "hermite",
                           source: str = "<schedule>") -> "ControlSchedule":
        """Schedule through node controls (n_times, 15) (ControlLayout order) at ``time_s``;
        ``hermite`` keeps the rates of ``controls``, ``pchip`` drops them."""
        c = np.array(controls, dtype=float, ndmin=2)
        if c.shape[1] != CONTROLS.size:
            raise ValueError(f"{source}: controls must have {CONTROLS.size} columns, got {c.shape[1]}")
        rates = c[:, CONTROLS.rates].copy() if interpolation == "hermite" else None
        return cls(np.array(time_s, dtype=float).ravel(), c[:, CONTROLS.throttle].copy(),
                   c[:, CONTROLS.elevator].copy(), c[:, CONTROLS.rudder].copy(),
                   c[:, CONTROLS.angles].copy(), source, rates, interpolation)

    @classmethod
    def load(cls, path, defaults: dict | None = None) -> "ControlSchedule":
        """Read a JSON or CSV schedule file (see module docstring)."""
        columns, interpolation = read_schedule_file(path)
        return cls.from_columns(columns, str(path), interpolation, defaults)

    @classmethod
    def constant(cls, control, source="<constant>") -> "ControlSchedule":
        """Schedule holding one control vector (ControlLayout order) for all time."""
        return cls.from_node_controls([0.0], control, "pchip", source)

    # -- output ------------------------------------------------------------------------
    def table_controls(self) -> np.ndarray:
        """The table itself as controls (n_times, 15), ControlLayout order (rates: the given
        ones for ``hermite``, the interpolant's for ``pchip``)."""
        if self.rates is None:
            return self.sample(self.time_s)
        out = np.zeros((self.time_s.size, CONTROLS.size))
        out[:, CONTROLS.throttle], out[:, CONTROLS.elevator] = self.throttle, self.elevator
        out[:, CONTROLS.rudder] = self.rudder
        out[:, CONTROLS.angles], out[:, CONTROLS.rates] = self.angles, self.rates
        return out

    def save_csv(self, path, description: str | None = None) -> Path:
        """Write the schedule as CSV in radians (``repr`` floats: read back bitwise equal)."""
        path = Path(path)
        header = ["time_s", "throttle", "elevator_rad", "rudder_rad"] + [f"{n}_rad" for n in ANGLE_NAMES]
        table = [self.time_s, self.throttle, self.elevator, self.rudder] + list(self.angles.T)
        if self.rates is not None:
            header += [f"{n}_rate_rad_s" for n in ANGLE_NAMES]
            table += list(self.rates.T)
        lines = [f"# {line}" for line in (description or "").splitlines()]
        lines.append(f"# interpolation: {self.interpolation}")
        lines.append(",".join(header))
        lines += [",".join(repr(float(v)) for v in row) for row in zip(*table)]
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return path

    # -- interpolation -----------------------------------------------------------------
    def sample(self, times) -> np.ndarray:
        """Controls (len(times), 15): linear surfaces, wing angles and rates interpolated."""
        times = np.asarray(times, float)
        out = np.zeros((times.size, CONTROLS.size))
        out[:, CONTROLS.throttle] = np.interp(times, self.time_s, self.throttle)
        out[:, CONTROLS.elevator] = np.interp(times, self.time_s, self.elevator)
        out[:, CONTROLS.rudder] = np.interp(times, self.time_s, self.rudder)
        if self.time_s.size < 2:
            out[:, CONTROLS.angles] = self.angles[0]
            return out
        clamped = np.clip(times, self.time_s[0], self.time_s[-1])
        inside = (times >= self.time_s[0]) & (times <= self.time_s[-1])
        if self.interpolation == "hermite":
            angles, rates = cubic_hermite(self.time_s, self.angles, self.rates, clamped)
        else:
            from scipy.interpolate import PchipInterpolator

            spline = PchipInterpolator(self.time_s, self.angles, axis=0)
            angles, rates = spline(clamped), spline.derivative()(clamped)
        out[:, CONTROLS.angles] = angles
        out[:, CONTROLS.rates] = rates * inside[:, None]
        return out


def _check_rates_move_angles(columns, t, angles, rates, source) -> None:
    """ValueError naming the columns and the time if a wing angle is the same at every time of
    the table while its rate is not zero: the rates only shape the curve between the tabulated
    angles, so they would move the wing away from the angle the table gives (and back)."""
    for i, name in enumerate(ANGLE_NAMES):
        joint = name.rsplit("_", 1)[0]
        moving = np.flatnonzero(rates[:, i] != 0.0)
        if not moving.size or np.ptp(angles[:, i]) != 0.0:
            continue
        rate_column = next(c for c in _rate_columns(joint) + _rate_columns(name) if c in columns)
        angle_column = next((c for c in _angle_columns(joint) + _angle_columns(name) if c in columns), None)
        row = int(moving[0])
        value = rates[row, i] if rate_column.endswith("_rad_s") else np.degrees(rates[row, i])
        given = (f"'{angle_column}' is {np.degrees(angles[0, i]):.6g} deg at every time" if angle_column else
                 f"no angle column ('{_angle_columns(joint)[0]}' or '{_angle_columns(name)[0]}') gives it: 0 deg "
                 "at every time")
        raise ValueError(f"{source}: column '{rate_column}' = {value:.6g} at t = {t[row]:.6g} s (row {row + 1}) "
                         f"moves the wing, but {given}; the rates only shape the curve between the tabulated "
                         "angles: give the angles the wing passes through, or rates 0")


def cubic_hermite(nodes, values, slopes, times):
    """Cubic Hermite interpolant through (nodes, values) with derivatives ``slopes`` and its
    derivative at ``times`` (inside [nodes[0], nodes[-1]]).  values/slopes (n, m) -> (len(times), m).

    y = h00 y_i + h10 dt m_i + h01 y_{i+1} + h11 dt m_{i+1}, s = (t - t_i)/dt,
    h00 = 2s^3 - 3s^2 + 1, h10 = s^3 - 2s^2 + s, h01 = -2s^3 + 3s^2, h11 = s^3 - s^2.
    Exact at the nodes: s = 0 (s = 1 at the last node) gives y_i and m_i bitwise.
    """
    nodes, values, slopes = np.asarray(nodes, float), np.asarray(values, float), np.asarray(slopes, float)
    times = np.asarray(times, float)
    i = np.clip(np.searchsorted(nodes, times, side="right") - 1, 0, nodes.size - 2)
    dt = (nodes[i + 1] - nodes[i])[:, None]
    s = (times - nodes[i])[:, None] / dt
    y0, y1 = values[i], values[i + 1]
    m0, m1 = slopes[i], slopes[i + 1]
    s2, s3 = s * s, s * s * s
    y = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * dt * m0 + (3 * s2 - 2 * s3) * y1 + (s3 - s2) * dt * m1
    dy = (6 * s2 - 6 * s) * (y0 - y1) / dt + (3 * s2 - 4 * s + 1) * m0 + (3 * s2 - 2 * s) * m1
    return y, dy


def read_schedule_file(path) -> tuple:
    """(columns, interpolation or None) of a JSON (object of lists; "description" ignored,
    "interpolation" read) or CSV (header row, '#' comments, '# interpolation: NAME')
    schedule file, unconverted.  A UTF-8 byte order mark is accepted."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"schedule file {path} is a folder, not a JSON or CSV file")
    if not path.is_file():
        raise FileNotFoundError(f"schedule file {path} does not exist")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not UTF-8 text ({error})") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"{path}: not valid JSON ({error})") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a JSON object of columns")
        data.pop("description", None)
        interpolation = data.pop("interpolation", None)
        if interpolation is not None and interpolation not in INTERPOLATIONS:
            raise ValueError(f"{path}: field 'interpolation' must be one of {INTERPOLATIONS}, got {interpolation!r}")
        return data, interpolation
    interpolation = None
    rows = []
    for line, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1):
        if not row:
            continue
        if row[0].lstrip().startswith("#"):
            comment = ",".join(row).lstrip()[1:].strip()
            key, sep, value = comment.partition(":")
            if sep and key.strip() == "interpolation":
                if value.strip() not in INTERPOLATIONS:
                    raise ValueError(f"{path}: line {line}: interpolation must be one of {INTERPOLATIONS}, "
                                     f"got {value.strip()!r}")
                interpolation = value.strip()
            continue
        rows.append((line, row))
    if not rows:
        raise ValueError(f"{path}: empty schedule")
    header = [h.strip() for h in rows[0][1]]
    columns = {name: [] for name in header}
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise ValueError(f"{path}: line {line} has {len(row)} entries, header has {len(header)}")
        for name, value in zip(header, row):
            try:
                columns[name].append(float(value))
            except ValueError:
                raise ValueError(f"{path}: line {line}, column '{name}': not a number ({value!r})") from None
    return columns, interpolation


def node_controls(schedule: ControlSchedule, n_steps: int, h: float, t0: float = 0.0) -> np.ndarray:
    """Controls at the nodes t_{-1} .. t_{N+1}: array (N+3, 15); row j is node j - 1."""
    return schedule.sample(t0 + h * (np.arange(n_steps + 3) - 1))


def check_surface_rates(aircraft: Aircraft, controls: np.ndarray, times: np.ndarray, source: str) -> None:
    """ValueError naming ``source``, the column, the step's times and the rate of the first step
    on which the throttle, elevator or rudder moves faster than the case file's limit
    (``airframe.RATE_LIMIT_FIELDS``; unlimited when absent)."""
    config = aircraft.config
    controls, times = np.atleast_2d(controls), np.asarray(times, float)
    if times.size < 2:
        return
    for control, (table, field_name) in RATE_LIMIT_FIELDS.items():
        limit = config.rate_limit(control)
        if np.isinf(limit):
            continue
        rate = np.diff(controls[:, CONTROLS.index(control)]) / np.diff(times)
        bad = np.flatnonzero(np.abs(rate) > limit * (1 + 1e-9) + 1e-9)
        if bad.size:
            j, given = bad[0], getattr(getattr(config, table), field_name)
            name, unit, scale = ("throttle", "/s", 1.0) if control == "throttle" else (f"{control}_deg", "deg/s",
                                                                                        180.0 / np.pi)
            raise ValueError(f"{source}: {name} changes at {scale * rate[j]:.6g} {unit} from t = {times[j]:.6g} s to "
                             f"{times[j + 1]:.6g} s, exceeding the limit {table}.{field_name} = {given:g}")


def check_control_limits(aircraft: Aircraft, controls: np.ndarray, times: np.ndarray, source: str,
                         surface_rates: bool = True) -> None:
    """ValueError naming ``source``, the control and the time of the first limit violation: the
    angle, throttle and joint-rate limits at every node, and (``surface_rates``) the throttle's
    and the surfaces' rate limits on every step, (c_{j+1} - c_j) / (t_{j+1} - t_j) of the node
    controls (what the step flies; piecewise linear in a schedule, so the table's own rates
    bound them)."""
    config = aircraft.config
    limits = config.wing.limits
    tol = 1e-9

    def first(bad):
        """The first violation in the run's time (a node before t = 0 holds the start's value)."""
        later = bad[times[bad] >= 0.0]
        return later[0] if later.size else bad[0]

    def fail(name, index, value, bound):
        raise ValueError(f"{source}: {name} = {value:.6g} at t = {times[index]:.6g} s exceeds the limit {bound}")

    thr = controls[:, CONTROLS.throttle]
    bad = np.flatnonzero((thr < -tol) | (thr > 1 + tol))
    if bad.size:
        fail("throttle", first(bad), thr[first(bad)], "[0, 1]")
    for col, surface in ((CONTROLS.elevator, config.horizontal_tail), (CONTROLS.rudder, config.vertical_tail)):
        name = CONTROLS.names[col]
        deg = np.degrees(controls[:, col])
        bad = np.flatnonzero(np.abs(deg) > surface.flap_limit_deg + tol)
        if bad.size:
            fail(f"{name}_deg", first(bad), deg[first(bad)], f"+-{surface.flap_limit_deg} deg")
    for i, name in enumerate(ANGLE_NAMES):
        joint = name.rsplit("_", 1)[0]
        low, high = limits.angle_limits_deg(joint)
        deg = np.degrees(controls[:, CONTROLS.angles][:, i])
        bad = np.flatnonzero((deg < low - tol) | (deg > high + tol))
        if bad.size:
            fail(f"{name}_deg", first(bad), deg[first(bad)], f"wing.limits.{joint}_deg = [{low}, {high}]")
        rate = np.degrees(controls[:, CONTROLS.rates][:, i])
        rate_limit = limits.rate_limit_deg_s(joint)
        bad = np.flatnonzero(np.abs(rate) > rate_limit * (1 + 1e-9) + tol)
        if bad.size:
            fail(f"{name}_rate_deg_s", first(bad), rate[first(bad)], f"wing.limits.{joint}_rate_deg_s = {rate_limit}")
    if surface_rates:
        check_surface_rates(aircraft, controls, times, source)
