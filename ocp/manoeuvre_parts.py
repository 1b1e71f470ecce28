"""The parts of a manoeuvre spec (docs/manoeuvres.md): the quantities events name, the start,
the time grid, events, path constraints, state bounds, the terminal condition, tracking and the
objective, each read from its TOML table with checks that name the key (:class:`SpecError`).
:class:`~gkflight.ocp.manoeuvre.ManoeuvreSpec` assembles them.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields
from pathlib import Path

from gkflight.dynamics.airframe import JOINT_NAMES
from gkflight.dynamics.layouts import BASE_STATE_NAMES, SURFACE_CONTROLS, WING_SIDES

from .spec_file import TableReader, spec_field, table_of

__all__ = ["QUANTITIES", "LATERAL_QUANTITIES", "CHANNEL_NAMES", "COBRA_CHANNELS", "TERMINAL_KINDS",
           "HOMOTOPY_SCALES", "COBRA_KEYS", "JOINT_LIMIT_KEYS", "Quantity", "Start", "Timing", "Event",
           "PathConstraints", "StateBounds", "Terminal", "Tracking", "Objective", "Tracker", "check_range",
           "read_joint_limits", "read_tracking"]

INF = math.inf


@dataclass(frozen=True)
class Quantity:
    """What an event, tracking or terminal weight may name: its file unit and range
    (``open_low``: the low end excluded, as speed > 0)."""

    name: str
    unit: str
    low: float = -INF
    high: float = INF
    open_low: bool = False

    @property
    def suffix(self) -> str:
        """The key suffix of its values in the file (``_deg`` for angles)."""
        return "_deg" if self.unit == "deg" else ""

    def admits(self, value: float) -> bool:
        return (value > self.low if self.open_low else value >= self.low) and value <= self.high


#: Derived quantities (pitch = 2 atan2 form, valid beyond 90 deg; heading = body yaw and track =
#: atan2(v_east, v_north), both unwrapped from the start's 0 = north; alpha of O's velocity in
#: body axes) and every rigid-body state of the aircraft's layout, in SI.
QUANTITIES = {q.name: q for q in (
    [Quantity("pitch", "deg", -180.0, 180.0), Quantity("roll", "deg", -180.0, 180.0),
     Quantity("heading", "deg", -360.0, 360.0), Quantity("track", "deg", -360.0, 360.0),
     Quantity("flight_path", "deg", -90.0, 90.0), Quantity("alpha", "deg", -180.0, 180.0),
     Quantity("sideslip", "deg", -90.0, 90.0), Quantity("altitude", "m"), Quantity("north", "m"),
     Quantity("east", "m"), Quantity("speed", "m/s", 0.0, INF, open_low=True), Quantity("climb_rate", "m/s"),
     Quantity("roll_rate", "rad/s"), Quantity("pitch_rate", "rad/s"), Quantity("yaw_rate", "rad/s")]
    + [Quantity(n, {"r": "m", "q": "1", "v": "m/s", "o": "rad/s"}[n[0]]) for n in BASE_STATE_NAMES])}
#: Quantities that stay exactly 0 in symmetric flight from a symmetric start.
LATERAL_QUANTITIES = ("roll", "heading", "track", "sideslip", "east", "roll_rate", "yaw_rate", "r_east", "q1", "q3",
                      "v_east", "omega_x", "omega_z")
#: Control channels: a surface, a wing joint on both wings (symmetric), or one wing's joint.
CHANNEL_NAMES = SURFACE_CONTROLS + JOINT_NAMES + tuple(f"{j}_{s}" for j in JOINT_NAMES for s in WING_SIDES)
#: Today's cobra: throttle, elevator and the three joints symmetric (the rudder stays at the trim's).
COBRA_CHANNELS = ("throttle", "elevator") + JOINT_NAMES
TERMINAL_KINDS = ("passing", "trim", "none")
#: ``[path]`` tables of per-joint limits (joint name -> limit, on both wings): torque (N m), power (W)
JOINT_LIMIT_KEYS = ("joint_torque_max_n_m", "joint_power_max_w")
HOMOTOPY_SCALES = (0.01, 0.1, 0.3, 0.6, 1.0)
#: CobraSpec field -> (table, key) of the same value in a spec; the cobra's pitch event
#: (pitch_target_deg, pitch_time_s, also sink_after_s) and homotopy_scales are mapped apart.
COBRA_KEYS = {"speed_m_s": ("start", "speed_m_s"), "altitude_m": ("start", "altitude_m"),
              "horizon_s": ("time", "horizon_s"), "h": ("time", "h_s"),
              "steps_per_interval": ("time", "steps_per_interval"),
              "final_pitch_tol_deg": ("terminal", "pitch_tol_deg"),
              "final_pitch_rate_tol": ("terminal", "pitch_rate_tol_rad_s"),
              "final_path_tol_deg": ("terminal", "flight_path_tol_deg"),
              "final_speed_tol_m_s": ("terminal", "speed_tol_m_s"),
              "omega_max": ("state_bounds", "omega_max_rad_s"), "speed_max": ("state_bounds", "velocity_max_m_s"),
              "quaternion_max": ("state_bounds", "quaternion_max"), "weight_altitude": ("objective", "altitude"),
              "weight_sink": ("objective", "sink"), "weight_effort": ("objective", "effort"),
              "terminal": ("terminal", "kind"), "trim_speed_band_m_s": ("terminal", "speed_m_s"),
              "trim_flight_path_deg": ("terminal", "flight_path_deg"),
              "trim_fixed_point_tol": ("terminal", "fixed_point_tol"), "hold_s": ("terminal", "hold_s")}


def check_range(r: TableReader, key: str, values, quantity: Quantity) -> None:
    """Every finite value within the quantity's range (else: a target beyond a limit)."""
    for value in values or ():
        if value is not None and math.isfinite(value) and not quantity.admits(value):
            ends = ([f"{'>' if quantity.open_low else '>='} {quantity.low:g}"] if quantity.low > -INF else []) + (
                [f"<= {quantity.high:g}"] if quantity.high < INF else [])
            raise r.error(key, f"{quantity.name} = {value:g} {quantity.unit} is beyond its limit "
                               f"(must be {' and '.join(ends)})")


@dataclass(frozen=True)
class Start:
    """Trimmed straight flight along north at ``speed_m_s`` (``ocp.trim.trim``): the first node."""

    speed_m_s: float = spec_field("positive")
    flight_path_deg: float = spec_field("number", 0.0)
    altitude_m: float = spec_field("number", 100.0)

    @classmethod
    def read(cls, r: TableReader) -> "Start":
        start = cls(**r.fields(cls))
        if not abs(start.flight_path_deg) < 90:
            raise r.error("flight_path_deg", f"must be in (-90, 90), got {start.flight_path_deg:g}")
        r.finish()
        return start


@dataclass(frozen=True)
class Timing:
    """N intervals of M steps of h (horizon N M h); with ``free_final_time`` the horizon may vary
    in [horizon_min_s, horizon_max_s], ``horizon_s`` its first guess."""

    horizon_s: float = spec_field("positive")
    h_s: float = spec_field("positive")
    steps_per_interval: int = spec_field("count")
    free_final_time: bool = spec_field("bool", False)
    horizon_min_s: float | None = spec_field("positive", None)
    horizon_max_s: float | None = spec_field("positive", None)

    @property
    def n_intervals(self) -> int:
        return int(round(self.horizon_s / (self.h_s * self.steps_per_interval)))

    @property
    def event_horizon_s(self) -> float:
        """The latest time an event may name: inside every admissible horizon."""
        return self.horizon_min_s if self.free_final_time else self.horizon_s

    def node_step(self, time_s: float) -> int:
        """Step index of the interval node nearest ``time_s`` (as the cobra's pitch node)."""
        return int(round(time_s / (self.h_s * self.steps_per_interval))) * self.steps_per_interval

    @classmethod
    def read(cls, r: TableReader) -> "Timing":
        t = cls(**r.fields(cls))
        if t.n_intervals < 1 or abs(t.n_intervals * t.h_s * t.steps_per_interval - t.horizon_s) > 1e-9:
            raise r.error("horizon_s", f"{t.horizon_s:g} s is not a whole number of intervals of "
                                       f"{t.steps_per_interval} x {t.h_s:g} s")
        if r.get("intervals", "count", t.n_intervals) != t.n_intervals:
            raise r.error("intervals", f"contradicts horizon_s / (h_s steps_per_interval) = {t.n_intervals}")
        ends = [k for k in ("horizon_min_s", "horizon_max_s") if getattr(t, k) is not None]
        if t.free_final_time and len(ends) < 2:
            raise r.error(({"horizon_min_s", "horizon_max_s"} - set(ends)).pop(),
                          "free_final_time = true needs horizon_min_s and horizon_max_s")
        if ends and not t.free_final_time:
            raise r.error(ends[0], "needs free_final_time = true")
        if t.free_final_time and t.horizon_min_s > t.horizon_max_s:
            raise r.error("horizon_min_s", f"contradictory bounds: {t.horizon_min_s:g} > horizon_max_s "
                                           f"{t.horizon_max_s:g}")
        if t.free_final_time and not t.horizon_min_s <= t.horizon_s <= t.horizon_max_s:
            raise r.error("horizon_s", f"contradictory bounds: {t.horizon_s:g} s outside "
                                       f"[{t.horizon_min_s:g}, {t.horizon_max_s:g}] s")
        r.finish()
        return t

    def as_table(self) -> dict:
        table = table_of(self, ("horizon_s", "h_s", "steps_per_interval"))
        table["intervals"] = self.n_intervals
        return table | (table_of(self) if self.free_final_time else {})


@dataclass(frozen=True)
class Event:
    """``quantity`` (a QUANTITIES name) at the interval node nearest ``time_s``, or at every
    interval node with window_s[0] <= t <= window_s[1]: within target +- tolerance and within
    [lower, upper].  Values in the quantity's file unit (degrees for angles)."""

    name: str
    quantity: str
    time_s: float | None = None
    window_s: tuple | None = None
    target: float | None = None
    tolerance: float = 0.0
    lower: float | None = None
    upper: float | None = None

    margin: float = 0.0

    VALUES = ("target", "tolerance", "lower", "upper", "margin")   # file keys: these + the quantity's suffix

    def bounds(self) -> tuple:
        """(low, high) the event admits, file units (+-inf where open)."""
        low, high = (-INF if self.lower is None else self.lower), (INF if self.upper is None else self.upper)
        if self.target is not None:
            low, high = max(low, self.target - self.tolerance), min(high, self.target + self.tolerance)
        return low, high

    def design_bounds(self) -> tuple:
        """:meth:`bounds` shrunk by ``margin`` at each finite end: what the designer imposes, so that
        a flight of the design at another step (1 ms) still meets :meth:`bounds`."""
        low, high = self.bounds()
        return (low + self.margin if math.isfinite(low) else low, high - self.margin if math.isfinite(high) else high)

    def bounds_si(self) -> tuple:
        """:meth:`bounds` in SI (radians for angles)."""
        return tuple(math.radians(v) if QUANTITIES[self.quantity].suffix else v for v in self.bounds())

    def design_bounds_si(self) -> tuple:
        """:meth:`design_bounds` in SI (radians for angles)."""
        return tuple(math.radians(v) if QUANTITIES[self.quantity].suffix else v for v in self.design_bounds())

    def bound_key(self) -> str:
        """The file key of the value that sets the event's bounds (for error messages)."""
        name = "target" if self.target is not None else "lower" if self.lower is not None else "upper"
        return name + QUANTITIES[self.quantity].suffix

    @classmethod
    def read(cls, r: TableReader, index: int) -> "Event":
        name = r.get("quantity", "str")
        if name not in QUANTITIES:
            raise r.error("quantity", f"unknown quantity or state name {name!r}; known: {', '.join(QUANTITIES)}")
        quantity = QUANTITIES[name]
        unit = quantity.suffix
        for key in cls.VALUES:
            wrong, right = (key, key + unit) if unit else (key + "_deg", key)
            if r.has(wrong):
                raise r.error(wrong, f"{name} is in {quantity.unit}: use {right}")
        values = {key: r.get(key + unit, "number", 0.0 if key in ("tolerance", "margin") else None)
                  for key in cls.VALUES}
        e = cls(r.get("name", "str", f"{name}_{index}"), name, r.get("time_s", "number", None),
                r.get("window_s", "pair", None), **values)
        if not re.fullmatch(r"[A-Za-z](?:_?[A-Za-z0-9])*", e.name):
            raise r.error("name", f"{e.name!r}: an event name is letters, digits and single underscores, starting "
                                  "with a letter (it names the NLP's rows)")
        if (e.time_s is None) == (e.window_s is None):
            raise r.error("time_s", "give exactly one of time_s and window_s")
        if e.target is None and e.lower is None and e.upper is None:
            raise r.error("target" + unit, "an event needs a target or a lower or upper bound")
        for key in ("tolerance", "margin"):
            if getattr(e, key) < 0:
                raise r.error(key + unit, f"must be >= 0, got {getattr(e, key):g}")
        low, high = (-INF if e.lower is None else e.lower), (INF if e.upper is None else e.upper)
        if low > high:
            raise r.error("lower" + unit, f"contradictory bounds: lower {low:g} > upper {high:g}")
        if e.target is not None and not low <= e.target <= high:
            raise r.error("target" + unit, f"target {e.target:g} is outside its own bounds [{low:g}, {high:g}]")
        for key in ("target", "lower", "upper"):
            check_range(r, key + unit, (getattr(e, key),), quantity)
        design_low, design_high = e.design_bounds()
        if design_low > design_high:
            raise r.error("margin" + unit, f"contradictory bounds: a margin of {e.margin:g} leaves no band inside "
                                           f"[{low:g}, {high:g}]")
        r.finish()
        return e

    def as_table(self) -> dict:
        unit = QUANTITIES[self.quantity].suffix
        table = table_of(self, ("name", "quantity", "time_s", "window_s"))
        return table | {k + unit: v for k in self.VALUES if (v := getattr(self, k)) is not None
                        and not (k in ("tolerance", "margin") and v == 0)}


@dataclass(frozen=True)
class PathConstraints:
    """Bounds at every step: load factor (g), body and strip alpha, altitude floor (m), speed band
    (m/s), force through each wing-root hinge (N), and per wing joint (``JOINT_LIMIT_KEYS``:
    (joint, limit) pairs in JOINT_NAMES order, each on both wings) the actuator torque (N m) and
    mechanical power (W).  None: not constrained."""

    load_factor_min: float | None = spec_field("number", None)
    load_factor_max: float | None = spec_field("positive", None)
    body_alpha_deg: tuple | None = spec_field("pair", None)
    strip_alpha_deg: tuple | None = spec_field("pair", None)
    altitude_min_m: float | None = spec_field("number", None)
    speed_m_s: tuple | None = spec_field("pair", None)
    hinge_force_max_n: float | None = spec_field("positive", None)
    joint_torque_max_n_m: tuple | None = None
    joint_power_max_w: tuple | None = None

    @classmethod
    def read(cls, r: TableReader, start: Start) -> "PathConstraints":
        p = cls(**r.fields(cls), **{key: read_joint_limits(r, key) for key in JOINT_LIMIT_KEYS})
        steady = math.cos(math.radians(start.flight_path_deg))   # the start's load factor
        low, high = (-INF if p.load_factor_min is None else p.load_factor_min), p.load_factor_max or INF
        if low > high:
            raise r.error("load_factor_min", f"contradictory bounds: {low:g} > load_factor_max {high:g}")
        if not low <= steady <= high:
            raise r.error("load_factor_min" if low > steady else "load_factor_max",
                          f"excludes the start's steady load factor {steady:.6g}")
        for key in ("body_alpha_deg", "strip_alpha_deg"):
            check_range(r, key, getattr(p, key), QUANTITIES["alpha"])
        check_range(r, "speed_m_s", p.speed_m_s, QUANTITIES["speed"])
        if p.speed_m_s is not None and not p.speed_m_s[0] <= start.speed_m_s <= p.speed_m_s[1]:
            raise r.error("speed_m_s", f"excludes the start speed {start.speed_m_s:g} m/s")
        if p.altitude_min_m is not None and p.altitude_min_m >= start.altitude_m:
            raise r.error("altitude_min_m", f"{p.altitude_min_m:g} m is not below the start altitude "
                                            f"{start.altitude_m:g} m")
        r.finish()
        return p

    def as_table(self) -> dict:
        """The file's ``[path]`` table (the joint limits as sub-tables joint -> limit)."""
        table = table_of(self, [f.name for f in fields(self) if f.name not in JOINT_LIMIT_KEYS])
        return table | {key: dict(limits) for key in JOINT_LIMIT_KEYS if (limits := getattr(self, key)) is not None}

    def band(self, quantity: str) -> tuple | None:
        """The path band (file units) on an event quantity, or None."""
        floor = None if self.altitude_min_m is None else (self.altitude_min_m, INF)
        return {"speed": self.speed_m_s, "alpha": self.body_alpha_deg, "altitude": floor}.get(quantity)


@dataclass(frozen=True)
class StateBounds:
    """Box bounds |omega_i|, |v_i|, |q_i| (inactive at a solution; they keep the iterates where
    the quaternion increment is well conditioned)."""

    omega_max_rad_s: float = spec_field("positive", 20.0)
    velocity_max_m_s: float = spec_field("positive", 40.0)
    quaternion_max: float = spec_field("positive", 1.1)

    def limit(self, quantity: str) -> float | None:
        """The bound on a state quantity (by its group), or None."""
        groups = {"o": self.omega_max_rad_s, "v": self.velocity_max_m_s, "q": self.quaternion_max}
        aliases = {"roll_rate": "omega_x", "pitch_rate": "omega_y", "yaw_rate": "omega_z", "climb_rate": "v_down"}
        quantity = aliases.get(quantity, quantity)
        return groups.get(quantity[0]) if quantity in BASE_STATE_NAMES else None


@dataclass(frozen=True)
class Terminal:
    """The state at the horizon.  ``passing``: the start trim's pitch within ``pitch_tol_deg``,
    |pitch rate| <= ``pitch_rate_tol_rad_s``, the start's flight path within
    ``flight_path_tol_deg``, the start speed within ``speed_tol_m_s``.  ``trim``: the step's fixed
    point (residual <= ``fixed_point_tol``) of a trim with its speed in the ``speed_m_s`` band at
    ``flight_path_deg``; wing rates zero and the controls at the trim's when asked; flown on for
    ``hold_s``.  ``none``: the events alone define the end."""

    kind: str = "none"
    pitch_tol_deg: float | None = spec_field("positive", stored=None)
    pitch_rate_tol_rad_s: float | None = spec_field("positive", stored=None)
    flight_path_tol_deg: float | None = spec_field("positive", stored=None)
    speed_tol_m_s: float | None = spec_field("positive", stored=None)
    speed_m_s: tuple | None = spec_field("pair", stored=None)
    flight_path_deg: float | None = spec_field("number", 0.0, stored=None)
    wing_rates_zero: bool | None = spec_field("bool", True, stored=None)
    controls_at_trim: bool | None = spec_field("bool", True, stored=None)
    fixed_point_tol: float | None = spec_field("positive", 1e-9, stored=None)
    hold_s: float | None = spec_field("number", 3.0, stored=None)

    PASSING = ("pitch_tol_deg", "pitch_rate_tol_rad_s", "flight_path_tol_deg", "speed_tol_m_s")
    TRIM = ("speed_m_s", "flight_path_deg", "wing_rates_zero", "controls_at_trim", "fixed_point_tol", "hold_s")

    @classmethod
    def read(cls, r: TableReader, path: PathConstraints) -> "Terminal":
        kind = r.get("kind", "str")
        if kind not in TERMINAL_KINDS:
            raise r.error("kind", f"unknown terminal kind {kind!r}; known: {', '.join(TERMINAL_KINDS)}")
        keys = {"passing": cls.PASSING, "trim": cls.TRIM, "none": ()}[kind]
        values = r.fields(cls, skip=[f.name for f in fields(cls) if f.name not in keys])
        t = cls(kind, **{f.name: values.get(f.name) for f in fields(cls)[1:]})
        if kind == "trim":
            check_range(r, "speed_m_s", t.speed_m_s, QUANTITIES["speed"])
            band = path.speed_m_s
            if band is not None and (t.speed_m_s[1] < band[0] or t.speed_m_s[0] > band[1]):
                raise r.error("speed_m_s", f"contradictory bounds: the trim band {list(t.speed_m_s)} misses "
                                           f"path.speed_m_s {list(band)}")
            if not abs(t.flight_path_deg) < 90:
                raise r.error("flight_path_deg", f"must be in (-90, 90), got {t.flight_path_deg:g}")
            if t.hold_s < 0:
                raise r.error("hold_s", f"must be >= 0, got {t.hold_s:g}")
        r.finish()
        return t


@dataclass(frozen=True)
class Tracking:
    """``weight`` per (unit^2 s) of the deviation of ``quantities`` from the columns of the CSV
    ``reference`` (``time_s`` and one column per quantity, ``_deg`` for angles; its path
    relative to the spec file)."""

    weight: float = spec_field("weight")
    reference: str = spec_field("str")
    quantities: tuple = spec_field("strings")


@dataclass(frozen=True)
class Objective:
    """Weighted terms: ``effort`` on the normalised control rates (per s); ``altitude`` per m^2 of
    final-altitude change; ``sink`` per (m/s)^2 s of vertical speed at the interval nodes after
    the one nearest ``sink_after_s``; ``time`` per s of horizon (free final time); ``tracking``;
    ``terminal``: (quantity, weight) pairs on the squared final deviation (file units) from the
    terminal condition's value."""

    effort: float = spec_field("weight", 0.0)
    altitude: float = spec_field("weight", 0.0)
    sink: float = spec_field("weight", 0.0)
    sink_after_s: float = spec_field("number", 0.0)
    time: float = spec_field("weight", 0.0)
    tracking: Tracking | None = None
    terminal: tuple = ()

    @classmethod
    def read(cls, r: TableReader, timing: Timing, folder: Path | None) -> "Objective":
        values = r.fields(cls)
        if not 0 <= values["sink_after_s"] <= timing.event_horizon_s:
            raise r.error("sink_after_s", f"{values['sink_after_s']:g} s is outside the horizon "
                                          f"[0, {timing.event_horizon_s:g}] s")
        if values["time"] and not timing.free_final_time:
            raise r.error("time", "a minimum-time weight needs time.free_final_time = true")
        tracking = read_tracking(r.sub("tracking"), folder) if r.has("tracking") else None
        weights = r.sub("terminal")
        for name in weights.table:
            if name not in QUANTITIES:
                raise weights.error(name, f"unknown quantity or state name {name!r}; known: {', '.join(QUANTITIES)}")
        r.finish()
        return cls(**values, tracking=tracking, terminal=tuple((k, weights.get(k, "weight")) for k in weights.table))

    def as_table(self) -> dict:
        table = table_of(self, ("effort", "altitude", "sink", "sink_after_s", "time"))
        if self.tracking is not None:
            table["tracking"] = table_of(self.tracking)
        return table | ({"terminal": dict(self.terminal)} if self.terminal else {})


@dataclass(frozen=True)
class Tracker:
    """``[tracker]``: the design's closed-loop flight at 1 ms by the time-varying LQR
    (docs/tracking.md): along ``reference`` (``design_reference.REFERENCE_KINDS``: "design", its own
    states resampled to 1 ms, or "flight", the 1 ms flight of its controls), with ``weights``
    ((field, value) pairs of ``riccati.TrackingWeights``, ``[tracker.weights]``) over the defaults."""

    reference: str = spec_field("str", "design")
    weights: tuple = ()

    @classmethod
    def read(cls, r: TableReader) -> "Tracker":
        from gkflight.ocp.design_reference import REFERENCE_KINDS
        from gkflight.ocp.riccati import TrackingWeights
        values = r.fields(cls)
        if values["reference"] not in REFERENCE_KINDS:
            raise r.error("reference", f"unknown reference {values['reference']!r}; known: {', '.join(REFERENCE_KINDS)}")
        w, known = r.sub("weights"), {f.name: f for f in fields(TrackingWeights)}
        pairs = []
        for name in w.table:
            if name not in known:
                raise w.error(name, f"unknown weight (known: {', '.join(known)})")
            pairs.append((name, w.get(name, "bool" if known[name].type in (bool, "bool") else "positive")))
        r.finish()
        return cls(values["reference"], tuple(pairs))

    def tracking_weights(self):
        from gkflight.ocp.riccati import TrackingWeights
        return TrackingWeights(**dict(self.weights))

    def as_table(self) -> dict:
        return {"reference": self.reference} | ({"weights": dict(self.weights)} if self.weights else {})


def read_tracking(r: TableReader, folder: Path | None) -> Tracking:
    tracking = Tracking(**r.fields(Tracking))
    for i, name in enumerate(tracking.quantities):
        if name not in QUANTITIES:
            raise r.error(f"quantities[{i}]", f"unknown quantity or state name {name!r}")
    file = (folder or Path.cwd()) / tracking.reference
    try:
        columns = {c.strip() for c in file.read_text(encoding="utf-8-sig").splitlines()[0].split(",")}
    except (OSError, IndexError):
        raise r.error("reference", f"cannot read the reference {str(file)!r}") from None
    missing = [c for c in ["time_s"] + [q + QUANTITIES[q].suffix for q in tracking.quantities] if c not in columns]
    if missing:
        raise r.error("reference", f"{file} has no column {', '.join(missing)}")
    r.finish()
    return tracking


def read_joint_limits(r: TableReader, key: str) -> tuple | None:
    """``[path.<key>]``: joint name (JOINT_NAMES) -> a positive limit on both wings, as (joint,
    limit) pairs in JOINT_NAMES order; None when the key is absent."""
    if not r.has(key):
        return None
    if not isinstance(r.table[key], dict):
        raise r.error(key, f"expected a table of joint limits ({', '.join(f'{j} = ...' for j in JOINT_NAMES)}), "
                           f"got {r.table[key]!r}")
    limits = r.sub(key)
    if not limits.table:
        raise r.error(key, f"names no joint (known: {', '.join(JOINT_NAMES)}); leave the key out for no limit")
    for name in limits.table:
        if name not in JOINT_NAMES:
            raise limits.error(name, f"unknown joint {name!r}; known: {', '.join(JOINT_NAMES)} (each limit holds "
                                     f"on both wings)")
    out = tuple((name, limits.get(name, "positive")) for name in JOINT_NAMES if name in limits.table)
    limits.finish()
    return out
