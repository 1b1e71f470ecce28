"""Manoeuvre spec files (ocp/manoeuvre.py, docs/manoeuvres.md): the shipped specs validate and
round-trip through TOML; cobra.toml is today's CobraSpec field by field (its trimmed-finish
variant is not); every class of bad spec gets a SpecError naming the file and the dotted key."""
import copy
import dataclasses
import math
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest

from gkflight.ocp.cobra import CobraSpec
from gkflight.ocp.manoeuvre import COBRA_CHANNELS, COBRA_KEYS, ManoeuvreSpec, Terminal
from gkflight.ocp.spec_file import SpecError, toml_text
from gkflight.cases.paths import CASES_DIR

SPECS = CASES_DIR / "manoeuvres"
SHIPPED = ("cobra", "perch", "heading_reversal")


def _table(name):
    return tomllib.loads((SPECS / f"{name}.toml").read_text(encoding="utf-8"))


def _assert_equal_fields(a, b, where=""):
    """Dataclasses equal field by field, recursively, with equal types (no int for a float)."""
    assert type(a) is type(b), where
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            if f.compare:
                _assert_equal_fields(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_equal_fields(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _set(*path_and_value):
    """A change of the table: set the value at the path (keys and indices)."""
    *path, value = path_and_value

    def change(data):
        node = data
        for part in path[:-1]:
            node = node[part]
        node[path[-1]] = value
    return change


def _delete(*path):
    def change(data):
        node = data
        for part in path[:-1]:
            node = node[part]
        del node[path[-1]]
    return change


def _event(**event):
    def change(data):
        data.setdefault("events", []).append(event)
    return change


def _both(*changes):
    def change(data):
        for c in changes:
            c(data)
    return change


# ----------------------------------------------------------------------------------------
# shipped specs and the round trip
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_spec_round_trips_through_toml(name, tmp_path):
    spec = ManoeuvreSpec.load(SPECS / f"{name}.toml")
    assert spec.name == name and spec.source.endswith(f"{name}.toml")
    text = spec.to_toml()
    written = tmp_path / f"{name}.toml"
    written.write_text(text, encoding="utf-8")
    again = ManoeuvreSpec.load(written)
    assert again == spec
    _assert_equal_fields(again, spec)
    assert again.description == spec.description
    assert again.to_toml() == text   # the writer is a fixed point


def test_shipped_specs_ask_what_their_manoeuvres_need():
    perch, reversal = (ManoeuvreSpec.load(SPECS / f"{n}.toml") for n in ("perch", "heading_reversal"))
    arrival = {e.quantity: e for e in perch.events}
    assert arrival["speed"].bounds()[1] <= 4.0 and arrival["pitch"].bounds()[0] >= 45.0
    assert all(e.time_s == perch.time.horizon_s for e in perch.events) and perch.terminal.kind == "none"
    assert not perch.asymmetric and reversal.asymmetric and "rudder" in reversal.controls
    assert {"sweep_left", "sweep_right", "incidence_left", "incidence_right"} <= set(reversal.controls)
    track = next(e for e in reversal.events if e.quantity == "track")
    assert track.bounds() == (175.0, 185.0)
    np.testing.assert_allclose(track.bounds_si(), np.radians([175.0, 185.0]), rtol=0, atol=1e-15)
    assert reversal.terminal.kind == "trim" and reversal.terminal.speed_m_s == (13.0, 17.0)
    window = next(e for e in reversal.events if e.quantity == "alpha")
    assert window.window_s == (0.8, 1.6) and window.bounds() == (40.0, math.inf)


# ----------------------------------------------------------------------------------------
# today's cobra
# ----------------------------------------------------------------------------------------
def test_cobra_toml_is_the_default_cobra_spec_field_by_field():
    spec = ManoeuvreSpec.load(SPECS / "cobra.toml")
    cobra = spec.cobra_spec()
    default = CobraSpec()
    for f in dataclasses.fields(CobraSpec):
        assert type(getattr(cobra, f.name)) is type(getattr(default, f.name)), f.name
        assert getattr(cobra, f.name) == getattr(default, f.name), f.name
    assert cobra == default and cobra.n_intervals == spec.time.n_intervals
    _assert_equal_fields(ManoeuvreSpec.from_cobra_spec(default), spec)
    # the pitch node: the interval node nearest pitch_time_s, as build_cobra places it
    M = default.steps_per_interval
    assert spec.time.node_step(spec.events[0].time_s) == int(round(default.pitch_time_s / (default.h * M))) * M
    assert spec.controls == COBRA_CHANNELS


def test_every_cobra_spec_field_has_its_key():
    """A field added to CobraSpec without a key in the spec would be lost by from_cobra_spec."""
    mapped = set(COBRA_KEYS) | {"pitch_target_deg", "pitch_time_s", "homotopy_scales"}
    assert mapped == {f.name for f in dataclasses.fields(CobraSpec)}


def test_any_cobra_spec_survives_spec_and_toml():
    cobra = CobraSpec(speed_m_s=14.0, altitude_m=80.0, horizon_s=3.0, h=0.005, steps_per_interval=8,
                      pitch_target_deg=80.0 + 1 / 3, pitch_time_s=1.0, final_pitch_tol_deg=2.0,
                      final_pitch_rate_tol=math.pi / 60, final_path_tol_deg=4.0, final_speed_tol_m_s=0.1 + 0.2,
                      omega_max=15.0, speed_max=35.0, quaternion_max=1.2, weight_altitude=2e-7, weight_sink=0.5,
                      weight_effort=1 / 7, homotopy_scales=(0.1, 0.5, 1.0))   # floats that need every digit
    spec = ManoeuvreSpec.from_cobra_spec(cobra, name="steep")
    again = ManoeuvreSpec.from_table(tomllib.loads(spec.to_toml()))
    assert again == spec and again.cobra_spec() == cobra
    _assert_equal_fields(again.cobra_spec(), cobra)


def test_cobra_with_a_trimmed_finish_differs_only_in_its_terminal(tmp_path):
    passing = ManoeuvreSpec.load(SPECS / "cobra.toml")
    data = _table("cobra")
    data["terminal"] = {"kind": "trim", "speed_m_s": [13.0, 17.0]}
    file = tmp_path / "cobra_trim.toml"
    file.write_text(ManoeuvreSpec.from_table(data).to_toml(), encoding="utf-8")
    trimmed = ManoeuvreSpec.load(file)
    assert trimmed == passing.with_terminal(Terminal("trim", speed_m_s=(13.0, 17.0)))
    assert trimmed.terminal == Terminal("trim", speed_m_s=(13.0, 17.0), flight_path_deg=0.0, wing_rates_zero=True,
                                        controls_at_trim=True, fixed_point_tol=1e-9, hold_s=3.0)
    assert trimmed != passing and dataclasses.replace(trimmed, terminal=passing.terminal) == passing
    cobra = trimmed.cobra_spec()       # the trimmed finish of build_cobra
    assert cobra == CobraSpec(terminal="trim", trim_speed_band_m_s=(13.0, 17.0))
    _assert_equal_fields(ManoeuvreSpec.from_cobra_spec(cobra), trimmed)
    assert ManoeuvreSpec.from_table(tomllib.loads(trimmed.to_toml())).cobra_spec() == cobra
    for key in ("wing_rates_zero", "controls_at_trim"):       # a trim CobraSpec cannot express
        other = trimmed.with_terminal(dataclasses.replace(trimmed.terminal, **{key: False}))
        with pytest.raises(SpecError, match="not expressible as a CobraSpec") as error:
            other.cobra_spec()
        assert error.value.key == f"terminal.{key}"
    data["terminal"] = {"kind": "none"}
    file.write_text(ManoeuvreSpec.from_table(data).to_toml(), encoding="utf-8")
    with pytest.raises(SpecError, match=r"terminal\.kind: not expressible as a CobraSpec") as error:
        ManoeuvreSpec.load(file).cobra_spec()
    assert error.value.key == "terminal.kind" and str(file) in str(error.value)


def _without_events(data):
    del data["events"]


NOT_COBRA = [("perch", None, "events"), ("heading_reversal", None, "events"), ("cobra", _without_events, "events"),
             ("cobra", _set("events", 0, "quantity", "alpha"), "events[0]"),
             ("cobra", _set("controls", "channels", ["throttle", "elevator", "rudder"]), "controls.channels"),
             ("cobra", _set("start", "flight_path_deg", 5.0), "start.flight_path_deg"),
             ("cobra", _set("path", {"load_factor_max": 6.0}), "path"),
             ("cobra", _set("objective", "terminal", {"speed": 1.0}), "objective"),
             ("cobra", _set("objective", "sink_after_s", 1.0), "objective.sink_after_s")]


@pytest.mark.parametrize("name, change, key", NOT_COBRA, ids=[k for *_, k in NOT_COBRA])
def test_other_manoeuvres_are_not_cobra_specs(name, change, key):
    data = _table(name)
    if change is not None:
        change(data)
    with pytest.raises(SpecError, match="not expressible as a CobraSpec") as error:
        ManoeuvreSpec.from_table(data, f"{name}.toml").cobra_spec()
    assert error.value.key == key


# ----------------------------------------------------------------------------------------
# bad specs: each class of error names the key
# ----------------------------------------------------------------------------------------
BAD = [
    # unknown keys
    ("cobra", _set("colour", "red"), "colour", "unknown key"),
    ("cobra", _set("time", "horizon", 3.5), "time.horizon", "unknown key"),
    ("cobra", _set("events", 0, "targte_deg", 90.0), "events[0].targte_deg", "unknown key"),
    ("cobra", _set("objective", "terminal", {"spede": 1.0}), "objective.terminal.spede", "unknown quantity"),
    ("cobra", _set("terminal", {"kind": "trim", "speed_m_s": [13.0, 17.0], "pitch_tol_deg": 3.0}),
     "terminal.pitch_tol_deg", "unknown key"),
    # an event time outside the horizon
    ("cobra", _set("events", 0, "time_s", 3.6), "events[0].time_s", "outside the horizon"),
    ("cobra", _set("events", 0, "time_s", -0.1), "events[0].time_s", "outside the horizon"),
    ("cobra", _both(_delete("events", 0, "time_s"), _set("events", 0, "window_s", [3.0, 3.6])),
     "events[0].window_s", "outside the horizon"),
    ("cobra", _set("objective", "sink_after_s", 4.0), "objective.sink_after_s", "outside the horizon"),
    ("cobra", _set("time", {"horizon_s": 3.5, "h_s": 0.01, "steps_per_interval": 10, "free_final_time": True,
                            "horizon_min_s": 1.0, "horizon_max_s": 4.0}), "events[0].time_s", "outside the horizon"),
    ("cobra", _both(_delete("events", 0, "time_s"), _set("events", 0, "window_s", [1.21, 1.29])),
     "events[0].window_s", "no interval node"),
    # contradictory bounds
    ("cobra", _set("events", 0, "upper_deg", 80.0), "events[0].lower_deg", "contradictory"),
    ("cobra", _both(_delete("events", 0, "lower_deg"), _set("events", 0, "target_deg", 95.0),
                    _set("events", 0, "upper_deg", 92.0)), "events[0].target_deg", "outside its own bounds"),
    ("cobra", _both(_delete("events", 0, "time_s"), _set("events", 0, "window_s", [2.0, 1.0])),
     "events[0].window_s", "contradictory"),
    ("cobra", _set("path", {"speed_m_s": [20.0, 10.0]}), "path.speed_m_s", "contradictory"),
    ("perch", _set("events", 0, "margin", 0.3), "events[0].margin", "contradictory bounds: a margin"),
    ("perch", _set("events", 3, "margin_deg", -1.0), "events[3].margin_deg", "must be >= 0"),
    ("perch", _set("events", 3, "margin", 1.0), "events[3].margin", "use margin_deg"),
    ("cobra", _set("path", {"speed_m_s": [16.0, 20.0]}), "path.speed_m_s", "excludes the start speed"),
    ("cobra", _set("terminal", {"kind": "trim", "speed_m_s": [17.0, 13.0]}), "terminal.speed_m_s", "contradictory"),
    ("cobra", _both(_set("path", {"speed_m_s": [10.0, 16.0]}), _set("terminal", {"kind": "trim", "speed_m_s": [17.0, 19.0]})),
     "terminal.speed_m_s", "misses path.speed_m_s"),
    ("cobra", _set("path", {"load_factor_min": 3.0, "load_factor_max": 2.0}), "path.load_factor_min", "contradictory"),
    ("cobra", _set("path", {"load_factor_max": 0.5}), "path.load_factor_max", "steady load factor"),
    ("cobra", _set("path", {"altitude_min_m": 100.0}), "path.altitude_min_m", "not below the start"),
    ("cobra", _both(_set("path", {"speed_m_s": [10.0, 20.0]}), _event(quantity="speed", time_s=3.5, upper=5.0)),
     "events[1].upper", "misses the path band"),
    ("cobra", _set("time", {"horizon_s": 3.5, "h_s": 0.01, "steps_per_interval": 10, "free_final_time": True,
                            "horizon_min_s": 4.0, "horizon_max_s": 3.0}), "time.horizon_min_s", "contradictory"),
    ("cobra", _set("time", {"horizon_s": 3.5, "h_s": 0.01, "steps_per_interval": 10, "free_final_time": True,
                            "horizon_min_s": 3.6, "horizon_max_s": 4.0}), "time.horizon_s", "contradictory"),
    ("cobra", _set("time", {"horizon_s": 3.5, "h_s": 0.01, "steps_per_interval": 10, "free_final_time": True,
                            "horizon_min_s": 3.0}), "time.horizon_max_s", "needs horizon_min_s and horizon_max_s"),
    ("cobra", _set("time", "horizon_min_s", 3.0), "time.horizon_min_s", "needs free_final_time"),
    ("cobra", _set("time", "intervals", 30), "time.intervals", "contradicts"),
    ("cobra", _set("time", "horizon_s", 3.55), "time.horizon_s", "whole number of intervals"),
    ("cobra", _set("controls", "channels", ["throttle", "sweep", "sweep_left"]), "controls.channels[1]", "per wing"),
    ("cobra", _set("controls", "channels", ["throttle", "throttle"]), "controls.channels[1]", "twice"),
    ("cobra", _event(name="pitch_target", quantity="speed", time_s=1.0, lower=5.0), "events[1].name", "used twice"),
    ("cobra", _event(name="slow-down", quantity="speed", time_s=1.0, lower=5.0), "events[1].name", "single underscores"),
    # a target beyond a limit
    ("cobra", _event(quantity="alpha", time_s=1.0, lower_deg=200.0), "events[1].lower_deg", "beyond its limit"),
    ("cobra", _set("path", {"strip_alpha_deg": [-190.0, 60.0]}), "path.strip_alpha_deg", "beyond its limit"),
    ("cobra", _event(quantity="speed", time_s=1.0, target=0.0), "events[1].target", "beyond its limit"),
    ("cobra", _event(quantity="speed", time_s=1.0, upper=-1.0), "events[1].upper", "beyond its limit"),
    ("cobra", _set("start", "speed_m_s", 0.0), "start.speed_m_s", "positive"),
    ("cobra", _event(quantity="omega_y", time_s=1.0, target=25.0), "events[1].target", "state bound"),
    ("cobra", _event(quantity="heading", time_s=3.0, target_deg=90.0), "events[1].target_deg", "symmetric controls"),
    ("cobra", _event(quantity="pitch_rate", time_s=1.0, target=25.0), "events[1].target", "state bound"),
    ("cobra", _event(quantity="climb_rate", time_s=1.0, lower=45.0), "events[1].lower", "state bound"),
    ("cobra", _event(quantity="yaw_rate", time_s=1.0, lower=0.5), "events[1].lower", "symmetric controls"),
    ("cobra", _set("terminal", {"kind": "trim", "speed_m_s": [0.0, 17.0]}), "terminal.speed_m_s", "beyond its limit"),
    ("cobra", _set("objective", "effort", -0.1), "objective.effort", ">= 0"),
    ("cobra", _set("objective", "sink", math.inf), "objective.sink", "finite"),
    ("cobra", _set("objective", "terminal", {"speed": -1.0}), "objective.terminal.speed", ">= 0"),
    ("cobra", _set("objective", "tracking", {"weight": -1.0, "reference": "r.csv", "quantities": ["pitch"]}),
     "objective.tracking.weight", ">= 0"),
    ("cobra", _set("objective", "time", 1.0), "objective.time", "free_final_time"),
    ("cobra", _set("solver", "homotopy_scales", [0.1, 0.5]), "solver.homotopy_scales", "to 1"),
    # unknown state or quantity names
    ("cobra", _set("events", 0, "quantity", "pitchh"), "events[0].quantity", "unknown quantity or state name"),
    ("cobra", _event(quantity="omega_q", time_s=1.0, target=0.0), "events[1].quantity", "unknown quantity or state"),
    ("cobra", _event(quantity="p:left_wing[0]", time_s=1.0, target=0.5), "events[1].quantity",
     "unknown quantity or state"),
    ("cobra", _set("objective", "terminal", {"load_factor": 1.0}), "objective.terminal.load_factor", "unknown quantity"),
    ("cobra", _set("controls", "channels", ["throttle", "flaps"]), "controls.channels[1]", "unknown control channel"),
    ("cobra", _set("terminal", "kind", "trimmed"), "terminal.kind", "unknown terminal kind"),
    ("cobra", _set("objective", "tracking", {"weight": 1.0, "reference": "ref.csv", "quantities": ["pich"]}),
     "objective.tracking.quantities[0]", "unknown quantity"),
    ("cobra", _set("objective", "tracking", {"weight": 1.0, "reference": "missing.csv", "quantities": ["pitch"]}),
     "objective.tracking.reference", "cannot read"),
    # wrong types and units
    ("cobra", _set("time", "horizon_s", "3.5"), "time.horizon_s", "expected a number"),
    ("cobra", _set("time", "steps_per_interval", 10.0), "time.steps_per_interval", "positive integer"),
    ("cobra", _set("controls", "channels", "throttle"), "controls.channels", "expected an array"),
    ("cobra", _set("events", 0, "time_s", True), "events[0].time_s", "expected a number"),
    ("cobra", _set("events", 0, "lower_deg", math.nan), "events[0].lower_deg", "expected a number"),
    ("cobra", _set("events", {"quantity": "pitch"}), "events", "array of tables"),
    ("cobra", _set("start", [15.0]), "start", "expected a table"),
    ("cobra", _set("path", {"speed_m_s": [10.0, 12.0, 20.0]}), "path.speed_m_s", "[low, high]"),
    ("cobra", _set("time", "free_final_time", 1), "time.free_final_time", "boolean"),
    ("cobra", _event(quantity="speed", time_s=1.0, upper_deg=4.0), "events[1].upper_deg", "use upper"),
    ("cobra", _both(_delete("events", 0, "lower_deg"), _set("events", 0, "lower", 1.5)), "events[0].lower",
     "use lower_deg"),
    ("cobra", _delete("start", "speed_m_s"), "start.speed_m_s", "required"),
    ("cobra", _delete("terminal", "kind"), "terminal.kind", "required"),
    ("heading_reversal", _delete("terminal", "speed_m_s"), "terminal.speed_m_s", "required"),
    # the joints' torque and power limits: positive, per known joint, as a table
    ("perch", _set("path", "joint_torque_max_n_m", {"sweep": -1.0}), "path.joint_torque_max_n_m.sweep", "positive"),
    ("perch", _set("path", "joint_power_max_w", {"dihedral": 0.0}), "path.joint_power_max_w.dihedral", "positive"),
    ("perch", _set("path", "joint_power_max_w", {"dihedral": math.inf}), "path.joint_power_max_w.dihedral",
     "positive"),
    ("perch", _set("path", "joint_torque_max_n_m", {"incidence": "2"}), "path.joint_torque_max_n_m.incidence",
     "expected a number"),
    ("perch", _set("path", "joint_torque_max_n_m", {"twist": 1.0}), "path.joint_torque_max_n_m.twist",
     "unknown joint 'twist'"),
    ("heading_reversal", _set("path", "joint_power_max_w", {"sweep_left": 5.0}), "path.joint_power_max_w.sweep_left",
     "unknown joint"),
    ("perch", _set("path", "joint_power_max_w", 5.0), "path.joint_power_max_w", "expected a table of joint limits"),
    ("perch", _set("path", "joint_torque_max_n_m", {}), "path.joint_torque_max_n_m", "names no joint"),
    ("perch", _set("path", "joint_torque_n_m", {"sweep": 1.0}), "path.joint_torque_n_m", "unknown key"),
    # the rollout bias: a channel of the spec, in its unit
    ("perch", _set("solver", "rollout_bias", {"rudder_deg": 1.0}), "solver.rollout_bias.rudder_deg",
     "not a control channel"),
    ("heading_reversal", _set("solver", "rollout_bias", {"rudder": 1.0}), "solver.rollout_bias.rudder",
     "use rudder_deg"),
    ("heading_reversal", _set("solver", "rollout_bias", {"throttle_deg": 0.1}), "solver.rollout_bias.throttle_deg",
     "use throttle"),
    ("heading_reversal", _set("solver", "rollout_bias", {"rudder_deg": "2"}), "solver.rollout_bias.rudder_deg",
     "expected a number"),
]


@pytest.mark.parametrize("name, change, key, reason", BAD, ids=[f"{key}-{reason}" for _, _, key, reason in BAD])
def test_bad_spec_names_the_key(name, change, key, reason, tmp_path):
    data = copy.deepcopy(_table(name))
    change(data)
    file = tmp_path / f"bad_{name}.toml"
    file.write_text(_toml_of(data), encoding="utf-8")
    with pytest.raises(SpecError) as error:
        ManoeuvreSpec.load(file)
    assert error.value.key == key, str(error.value)
    assert str(error.value).startswith(f"{file}: {key}: ") and reason in str(error.value)


def _toml_of(data) -> str:
    """TOML text of a (possibly invalid) table, by the spec writer's own emitter."""
    return toml_text(data)


def test_tracking_reference_is_read_next_to_the_spec(tmp_path):
    data = _table("cobra")
    data["objective"]["tracking"] = {"weight": 0.5, "reference": "reference.csv", "quantities": ["pitch", "speed"]}
    (tmp_path / "reference.csv").write_text("time_s,pitch_deg,speed\n0.0,5.0,15.0\n", encoding="utf-8")
    file = tmp_path / "tracked.toml"
    file.write_text(_toml_of(data), encoding="utf-8")
    spec = ManoeuvreSpec.load(file)
    assert spec.objective.tracking.quantities == ("pitch", "speed") and ManoeuvreSpec.load(file) == spec
    (tmp_path / "reference.csv").write_text("time_s,pitch,speed\n0.0,5.0,15.0\n", encoding="utf-8")
    with pytest.raises(SpecError, match=r"objective\.tracking\.reference: .* has no column pitch_deg"):
        ManoeuvreSpec.load(file)


def test_free_final_time_spec(tmp_path):
    data = _table("cobra")
    data["time"].update(free_final_time=True, horizon_min_s=3.0, horizon_max_s=4.5)
    data["objective"]["time"] = 0.5
    spec = ManoeuvreSpec.from_table(data)
    assert spec.time.free_final_time and spec.time.event_horizon_s == 3.0
    assert ManoeuvreSpec.from_table(tomllib.loads(spec.to_toml())) == spec
    with pytest.raises(SpecError) as error:
        spec.cobra_spec()
    assert error.value.key == "time.free_final_time"


def test_joint_limits_are_optional_and_round_trip_in_joint_order(tmp_path):
    data = _table("perch")
    assert ManoeuvreSpec.from_table(data).path.joint_torque_max_n_m is None       # absent: no limit
    data["path"]["joint_torque_max_n_m"] = {"incidence": 1.5, "sweep": 3}
    data["path"]["joint_power_max_w"] = {"dihedral": 8.0}
    spec = ManoeuvreSpec.from_table(data)
    assert spec.path.joint_torque_max_n_m == (("sweep", 3.0), ("incidence", 1.5))
    assert spec.path.joint_power_max_w == (("dihedral", 8.0),)
    file = tmp_path / "limited.toml"
    file.write_text(spec.to_toml(), encoding="utf-8")
    again = ManoeuvreSpec.load(file)
    assert again == spec
    _assert_equal_fields(again, spec)
    cobra = _table("cobra")
    cobra["path"] = {"joint_power_max_w": {"sweep": 5.0}}
    with pytest.raises(SpecError) as error:
        ManoeuvreSpec.from_table(cobra).cobra_spec()   # a CobraSpec has no path constraints
    assert error.value.key == "path"


def test_syntax_and_missing_files_name_the_file(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text('name = "x"\n[time\nh_s = 0.01\n', encoding="utf-8")
    with pytest.raises(SpecError, match=r"broken\.toml: <syntax>: .*line 2"):
        ManoeuvreSpec.load(broken)
    with pytest.raises(SpecError, match=r"absent\.toml: <file>: cannot read"):
        ManoeuvreSpec.load(tmp_path / "absent.toml")


def test_spec_against_the_aircraft(default_aircraft):
    spec = ManoeuvreSpec.load(SPECS / "heading_reversal.toml")
    spec.check_aircraft(default_aircraft("quasistatic", 0.01))   # the shipped sections cover +-180 deg
    with pytest.raises(SpecError) as error:
        spec.check_aircraft(SimpleNamespace(h=0.001, valid_alpha_bounds=(np.full(3, -np.pi), np.full(3, np.pi))))
    assert error.value.key == "time.h_s"
    narrow = SimpleNamespace(h=0.01, valid_alpha_bounds=(np.radians([-20.0, -25.0]), np.radians([30.0, 25.0])))
    with pytest.raises(SpecError, match="beyond the model's range") as error:
        spec.check_aircraft(narrow)
    assert error.value.key == "path.body_alpha_deg"
    data = _table("heading_reversal")
    del data["path"]["body_alpha_deg"]
    data["path"]["strip_alpha_deg"] = [-20.0, 26.0]
    with pytest.raises(SpecError) as error:
        ManoeuvreSpec.from_table(data, "reversal.toml").check_aircraft(narrow)
    assert error.value.key == "path.strip_alpha_deg" and str(error.value).startswith("reversal.toml: ")
    data["path"]["strip_alpha_deg"] = [-20.0, 25.0]
    with pytest.raises(SpecError) as error:   # now the alpha >= 40 deg event is beyond the range
        ManoeuvreSpec.from_table(data, "reversal.toml").check_aircraft(narrow)
    assert error.value.key == "events[0].lower_deg"
