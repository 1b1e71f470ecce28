"""Manoeuvres from a spec file: :class:`ManoeuvreSpec`, read from TOML (docs/manoeuvres.md).

A spec holds the start (a trim: speed, flight path, altitude), the time grid (N intervals of M
steps of h, optionally a free final time), the control channels, events (targets or bounds on
a quantity at a time or over a window), path constraints, state bounds, the terminal condition
(``passing``: back near the start's trim, today's cobra; ``trim``: a trimmed finish; ``none``),
the objective's weighted terms and the GK delay-homotopy scales.  SI throughout; angles in
degrees in keys ending ``_deg``.  Fields hold the file's values, so :meth:`ManoeuvreSpec.to_toml`
reads back to an equal spec.  Every check raises :class:`SpecError` naming the file and the
dotted key (``events[2].time_s``).  :meth:`ManoeuvreSpec.from_cobra_spec` and
:meth:`ManoeuvreSpec.cobra_spec` map :class:`~gkflight.ocp.cobra.CobraSpec` both ways.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from gkflight.dynamics.airframe import JOINT_NAMES
from gkflight.dynamics.layouts import WING_SIDES

from .manoeuvre_parts import (CHANNEL_NAMES, COBRA_CHANNELS, COBRA_KEYS, HOMOTOPY_SCALES, JOINT_LIMIT_KEYS,
                              LATERAL_QUANTITIES, QUANTITIES, TERMINAL_KINDS, Event, Objective, PathConstraints,
                              Quantity, Start, StateBounds, Terminal, Timing, Tracker, Tracking)
from .spec_file import SpecError, TableReader, table_of, toml_text

__all__ = ["QUANTITIES", "LATERAL_QUANTITIES", "CHANNEL_NAMES", "COBRA_CHANNELS", "TERMINAL_KINDS",
           "HOMOTOPY_SCALES", "COBRA_KEYS", "JOINT_LIMIT_KEYS", "Quantity", "Start", "Timing", "Event",
           "PathConstraints", "StateBounds", "Terminal", "Tracking", "Objective", "ManoeuvreSpec"]


def _read_controls(r: TableReader) -> tuple:
    channels = r.get("channels", "strings")
    if not channels:
        raise r.error("channels", "needs at least one control channel")
    for i, name in enumerate(channels):
        if name not in CHANNEL_NAMES:
            raise r.error(f"channels[{i}]", f"unknown control channel {name!r}; known: {', '.join(CHANNEL_NAMES)}")
        if name in channels[:i]:
            raise r.error(f"channels[{i}]", f"{name!r} is listed twice")
        if name in JOINT_NAMES and any(f"{name}_{side}" in channels for side in WING_SIDES):
            raise r.error(f"channels[{i}]", f"{name!r} moves both wings and cannot also be given per wing")
    r.finish()
    return channels


def _asymmetric(channels) -> bool:
    return any(c not in COBRA_CHANNELS for c in channels)


def _check_event(r: TableReader, e: Event, timing: Timing, path: PathConstraints, bounds: StateBounds,
                 asymmetric: bool) -> None:
    """An event against the rest of the spec: inside the horizon, on a node, reachable."""
    end, interval = timing.event_horizon_s, timing.h_s * timing.steps_per_interval
    if e.time_s is not None and not 0 <= e.time_s <= end:
        raise r.error("time_s", f"{e.time_s:g} s is outside the horizon [0, {end:g}] s")
    if e.window_s is not None:
        (t0, t1), window = e.window_s, list(e.window_s)
        if t0 < 0 or t1 > end:
            raise r.error("window_s", f"{window} s is outside the horizon [0, {end:g}] s")
        if math.floor(t1 / interval + 1e-9) < math.ceil(t0 / interval - 1e-9):
            raise r.error("window_s", f"{window} s holds no interval node (every {interval:g} s)")
    low, high = e.bounds()
    if e.quantity in LATERAL_QUANTITIES and not asymmetric and not low <= 0 <= high:
        raise r.error(e.bound_key(), f"{e.quantity} stays 0 with symmetric controls (controls.channels has "
                                     f"no rudder or per-wing channel)")
    band = path.band(e.quantity)
    if band is not None and (high < band[0] or low > band[1]):
        raise r.error(e.bound_key(), f"contradictory bounds: [{low:g}, {high:g}] misses the path band "
                                     f"[{band[0]:g}, {band[1]:g}]")
    limit = bounds.limit(e.quantity)
    if limit is not None and (low > limit or high < -limit):
        raise r.error(e.bound_key(), f"{e.quantity} in [{low:g}, {high:g}] is beyond its state bound +-{limit:g}")


def _read_bias(r: TableReader, channels) -> tuple:
    """``[solver.rollout_bias]``: (channel, offset) pairs, file units (``_deg`` for angle channels)."""
    out = []
    for key in list(r.table):
        name = key.removesuffix("_deg")
        if name not in channels:
            raise r.error(key, f"not a control channel of this spec ({', '.join(channels)})")
        if (name == "throttle") == key.endswith("_deg"):
            raise r.error(key, f"use {'throttle' if name == 'throttle' else name + '_deg'}")
        value = r.get(key, "number")
        if not math.isfinite(value):
            raise r.error(key, f"must be finite, got {value:g}")
        out.append((name, value))
    r.finish()
    return tuple(out)


def _read_solver(r: TableReader, channels) -> tuple:
    """(homotopy scales, rollout bias) of ``[solver]``."""
    scales = r.get("homotopy_scales", "numbers", HOMOTOPY_SCALES)
    if not scales or scales[0] <= 0 or scales[-1] != 1.0 or any(a >= b for a, b in zip(scales, scales[1:])):
        raise r.error("homotopy_scales", f"must increase from > 0 to 1, got {list(scales)}")
    bias = _read_bias(r.sub("rollout_bias"), channels)
    r.finish()
    return scales, bias


def _bias_table(bias) -> dict:
    return {name if name == "throttle" else f"{name}_deg": value for name, value in bias}


@dataclass(frozen=True)
class ManoeuvreSpec:
    """A manoeuvre: start, time grid, control channels, events, path and state bounds, terminal
    condition, objective and the GK delay-homotopy scales.  :meth:`load` and :meth:`from_table`
    validate; ``description`` and ``source`` take no part in equality."""

    name: str
    start: Start
    time: Timing
    controls: tuple
    events: tuple = ()
    path: PathConstraints = PathConstraints()
    state_bounds: StateBounds = StateBounds()
    terminal: Terminal = Terminal()
    objective: Objective = Objective()
    homotopy_scales: tuple = HOMOTOPY_SCALES
    #: (channel, offset) added to the trim's control in the trim rollout, the designer's first
    #: guess (file units): an asymmetric spec's rollout then leaves the symmetric manifold, on
    #: which a lateral event's gradient vanishes by symmetry
    rollout_bias: tuple = ()
    #: how the design is flown closed loop at 1 ms (None: open loop only)
    tracker: Tracker | None = None
    description: str = field(default="", compare=False)
    source: str = field(default="<table>", compare=False)

    @property
    def asymmetric(self) -> bool:
        """True when a channel moves the rudder or one wing alone (lateral motion possible)."""
        return _asymmetric(self.controls)

    # the flight numbers the evaluation and the flight studies read, by CobraSpec's names
    @property
    def speed_m_s(self) -> float:
        return self.start.speed_m_s

    @property
    def altitude_m(self) -> float:
        return self.start.altitude_m

    @property
    def horizon_s(self) -> float:
        return self.time.horizon_s

    @property
    def h(self) -> float:
        return self.time.h_s

    @property
    def steps_per_interval(self) -> int:
        return self.time.steps_per_interval

    @property
    def hold_s(self) -> float:
        """How long the flight studies fly on after the horizon (the trimmed finish's; else 0)."""
        return self.terminal.hold_s if self.terminal.kind == "trim" else 0.0

    @property
    def trim_flight_path_deg(self) -> float:
        return self.terminal.flight_path_deg if self.terminal.kind == "trim" else self.start.flight_path_deg

    @classmethod
    def load(cls, path) -> "ManoeuvreSpec":
        """The spec of a TOML file (SpecError naming the file and the key, or a syntax error's line)."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
        except OSError as error:
            raise SpecError(str(path), "<file>", f"cannot read: {error.strerror or error}") from None
        except tomllib.TOMLDecodeError as error:
            raise SpecError(str(path), "<syntax>", str(error)) from None
        return cls.from_table(data, str(path), path.parent)

    @classmethod
    def from_table(cls, data: dict, source: str = "<table>", folder=None) -> "ManoeuvreSpec":
        """The spec of a parsed TOML table (``folder``: where relative file names resolve)."""
        r = TableReader(source, data)
        name, description = r.get("name", "str", Path(source).stem), r.get("description", "str", "")
        start, timing = Start.read(r.sub("start")), Timing.read(r.sub("time"))
        controls = _read_controls(r.sub("controls"))
        path = PathConstraints.read(r.sub("path"), start)
        bounds = r.sub("state_bounds").build(StateBounds)
        events = []
        for i, reader in enumerate(r.array("events")):
            event = Event.read(reader, i)
            if any(e.name == event.name for e in events):
                raise reader.error("name", f"event name {event.name!r} is used twice")
            _check_event(reader, event, timing, path, bounds, _asymmetric(controls))
            events.append(event)
        terminal = Terminal.read(r.sub("terminal"), path)
        objective = Objective.read(r.sub("objective"), timing, None if folder is None else Path(folder))
        scales, bias = _read_solver(r.sub("solver"), controls)
        tracker = Tracker.read(r.sub("tracker")) if r.has("tracker") else None
        r.finish()
        return cls(name, start, timing, controls, tuple(events), path, bounds, terminal, objective, scales, bias,
                   tracker, description, source)

    def as_table(self) -> dict:
        """The file's tables (:meth:`from_table` of it gives an equal spec)."""
        table = {"name": self.name} | ({"description": self.description} if self.description else {})
        table |= {"start": table_of(self.start), "time": self.time.as_table(),
                  "controls": {"channels": list(self.controls)}}
        table |= {"path": self.path.as_table()} if self.path.as_table() else {}
        table |= {"state_bounds": table_of(self.state_bounds), "terminal": table_of(self.terminal),
                  "objective": self.objective.as_table(), "solver": {"homotopy_scales": list(self.homotopy_scales)}}
        if self.rollout_bias:
            table["solver"]["rollout_bias"] = _bias_table(self.rollout_bias)
        if self.tracker is not None:
            table["tracker"] = self.tracker.as_table()
        return table | ({"events": [e.as_table() for e in self.events]} if self.events else {})

    def to_toml(self) -> str:
        """The spec as TOML text (:meth:`load` of it gives an equal spec)."""
        return toml_text(self.as_table())

    def with_terminal(self, terminal: Terminal) -> "ManoeuvreSpec":
        """This spec with another terminal condition, validated (e.g. the cobra's trimmed finish)."""
        return type(self).from_table(self.as_table() | {"terminal": table_of(terminal)}, self.source,
                                     Path(self.source).parent)

    def check_aircraft(self, aircraft) -> None:
        """SpecError if ``aircraft`` cannot fly the spec as asked: another step h, or an angle of
        attack (strip or body band, alpha event) outside the range every strip's section was
        identified on (``aircraft.valid_alpha_bounds``)."""
        if abs(aircraft.h - self.time.h_s) > 1e-15:
            raise SpecError(self.source, "time.h_s", f"{self.time.h_s:g} s differs from the aircraft's step "
                                                     f"{aircraft.h:g} s")
        lows, highs = aircraft.valid_alpha_bounds
        low, high = math.degrees(max(lows)), math.degrees(min(highs))
        checks = [(f"path.{k}", getattr(self.path, k)) for k in ("strip_alpha_deg", "body_alpha_deg")]
        checks += [(f"events[{i}].{e.bound_key()}", e.bounds()) for i, e in enumerate(self.events)
                   if e.quantity == "alpha"]
        for key, values in checks:
            finite = [v for v in values or () if math.isfinite(v)]
            if any(not low <= v <= high for v in finite):
                raise SpecError(self.source, key, f"alpha {finite} deg is beyond the model's range "
                                                  f"[{low:g}, {high:g}] deg (valid_alpha_deg of its sections)")

    @classmethod
    def from_cobra_spec(cls, cobra, name: str = "cobra") -> "ManoeuvreSpec":
        """The spec of a :class:`~gkflight.ocp.cobra.CobraSpec` (:meth:`cobra_spec` gives it back)."""
        table = {"name": name, "start": {"flight_path_deg": 0.0}, "time": {}, "state_bounds": {},
                 "controls": {"channels": list(COBRA_CHANNELS)}, "terminal": {"kind": "passing"},
                 "objective": {"sink_after_s": cobra.pitch_time_s},
                 "solver": {"homotopy_scales": list(cobra.homotopy_scales)},
                 "events": [{"name": "pitch_target", "quantity": "pitch", "time_s": cobra.pitch_time_s,
                             "lower_deg": cobra.pitch_target_deg}]}
        table["terminal"]["kind"] = cobra.terminal
        own = {"passing": Terminal.PASSING, "trim": Terminal.TRIM}[cobra.terminal]
        for name_in_cobra, (section, key) in COBRA_KEYS.items():
            if section != "terminal" or key in own:   # a terminal takes only its kind's keys
                value = getattr(cobra, name_in_cobra)
                table[section][key] = list(value) if isinstance(value, tuple) else value
        return cls.from_table(table, f"<CobraSpec {name}>")

    def cobra_spec(self):
        """The :class:`~gkflight.ocp.cobra.CobraSpec` of this spec; SpecError naming the first key a
        CobraSpec cannot express (it is one pitch lower bound at one time, the symmetric
        channels, level start, fixed horizon, no path constraints, the passing or trimmed finish)."""
        from gkflight.ocp.cobra import CobraSpec   # not at the top: ocp.cobra may come to build on this module
        e, o, t = (self.events or (None,))[0], self.objective, self.terminal
        pitch_event = e is not None and (e.name, e.quantity, e.window_s, e.target, e.upper) == (
            "pitch_target", "pitch", None, None, None) and e.lower is not None
        for key, bad, message in (
                ("events", len(self.events) != 1, "it has exactly one event"),
                ("events[0]", not pitch_event, "its event is pitch_target, a pitch lower bound at one time"),
                ("controls.channels", self.controls != COBRA_CHANNELS, f"its channels are {list(COBRA_CHANNELS)}"),
                ("start.flight_path_deg", self.start.flight_path_deg != 0, "it starts in level flight"),
                ("time.free_final_time", self.time.free_final_time, "its horizon is fixed"),
                ("path", self.path != PathConstraints(), "it has no path constraints"),
                ("terminal.kind", t.kind not in ("passing", "trim"), "it has the passing or the trimmed finish"),
                ("terminal.wing_rates_zero", t.kind == "trim" and not t.wing_rates_zero, "its trim has wing rates 0"),
                ("terminal.controls_at_trim", t.kind == "trim" and not t.controls_at_trim,
                 "its last controls are the trim's"),
                ("objective", bool(o.time or o.tracking or o.terminal), "no time, tracking or terminal terms"),
                ("solver.rollout_bias", bool(self.rollout_bias), "its first guess is the trim rollout"),
                ("objective.sink_after_s", o.sink_after_s != getattr(e, "time_s", None), "sink starts at the event")):
            if bad:
                raise SpecError(self.source, key, f"not expressible as a CobraSpec: {message}")
        table = self.as_table()
        return CobraSpec(**{name: table[section][key] for name, (section, key) in COBRA_KEYS.items()
                            if key in table[section]},      # the other finish's keys: CobraSpec's defaults
                         pitch_target_deg=e.lower, pitch_time_s=e.time_s, homotopy_scales=self.homotopy_scales)
