"""Simulation layer: case-file and schedule errors, Newton failure, NPZ, CLI end to end."""
import json
import math
import re

import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT, LIFTING_LINE_AIRCRAFT
from gkflight.cases.cli import main
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.schedule import ControlSchedule
from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from tests.helpers.flight_checks import (check_level_flight_start_stays_level,
                                        check_newton_failure_mid_run_names_step_and_keeps_trajectory,
                                        check_violent_wing_motion_mid_run_fails_at_that_step)

DEFAULT_TEXT = DEFAULT_AIRCRAFT.read_text()


def _case(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text.replace('"../aerofoils/', f'"{DEFAULT_AIRCRAFT.parent.parent / "aerofoils"}/'))
    return path


def test_default_case_file_loads():
    config = load_aircraft(DEFAULT_AIRCRAFT)
    assert 1.3 <= config.wing.span_m <= 1.5
    weight = config.total_mass_kg * config.environment.gravity_m_s2
    assert config.propeller.max_thrust_n / weight == pytest.approx(1.5, rel=0.05)
    assert config.strip_count >= 40


@pytest.mark.parametrize("edit, message", [
    (("strips = 15", ""), "missing field 'wing.strips'"),
    (("strips = 15", "strips = 15\nstrip_count = 3"), "unknown field(s) 'wing.strip_count'"),
    (("span_m = 1.40", "span_m = -1.40"), "'wing.span_m'"),
    (("mass_kg = 0.25", "mass_kg = 0.0"), "'wing.mass.mass_kg'"),
    (("air_density_kg_m3 = 1.225", "air_density_kg_m3 = \"dense\""), "'environment.air_density_kg_m3'"),
    (("flap_effectiveness = 0.55", "flap_effectiveness = 1.55", 1), "'horizontal_tail.flap_effectiveness'"),
    (("sweep_deg = [-20.0, 45.0]", "sweep_deg = [45.0, -20.0]"), "'wing.limits.sweep_deg'"),
    # a whole table missing or unknown, at the top level and nested
    (("[propeller]", "[propeller_unused]"), "unknown field(s) 'propeller_unused'"),
    (("[wing.limits]", "[wing.limit]"), "unknown field(s) 'wing.limit'"),
    (("[wing.limits]\nsweep_deg = [-20.0, 45.0]         # positive: tip aft\n", "[wing.limits]\n"),
     "missing field 'wing.limits.sweep_deg'"),
    # wrong types and shapes
    (("strips = 15", "strips = 15.5"), "'wing.strips' must be an integer"),
    (("strips = 15", "strips = true"), "'wing.strips' must be an integer"),
    (("centre_of_mass_m = [-0.04, 0.26, 0.0]", "centre_of_mass_m = [-0.04, 0.26]"),
     "'wing.mass.centre_of_mass_m' must be a list of 3 numbers"),
    (("air_density_kg_m3 = 1.225", "air_density_kg_m3 = nan"), "'environment.air_density_kg_m3' must be finite"),
    # out of range: plain bounds and the physical checks
    (("gravity_m_s2 = 9.80665", "gravity_m_s2 = -9.8"), "'environment.gravity_m_s2' = -9.8 is out of range"),
    (("incidence_deg = 0.0\nstrips = 6", "incidence_deg = 45.0\nstrips = 6"), "'horizontal_tail.incidence_deg'"),
    (("sweep_rate_deg_s = 200.0", "sweep_rate_deg_s = 0.0"), "'wing.limits.sweep_rate_deg_s'"),
    (("inertia_kg_m2 = [0.0086, 0.0014, 0.0098, 0.0, 0.0, 0.0]", "inertia_kg_m2 = [0.0086, 0.0014, 0.0098, 0.01, 0.0, 0.0]"),
     "'wing.mass.inertia_kg_m2' is not positive definite"),
    (("inertia_kg_m2 = [0.0086, 0.0014, 0.0098, 0.0, 0.0, 0.0]", "inertia_kg_m2 = [0.0086, 0.0014, 0.0198, 0.0, 0.0, 0.0]"),
     "'wing.mass.inertia_kg_m2' violates the triangle inequality"),
    (("axis = [1.0, 0.0, 0.0]", "axis = [1.0, 0.1, 0.0]"), "'propeller.axis' must be a unit vector"),
    (("hinge_point_m = [0.0, 0.06, 0.0]", "hinge_point_m = [0.0, -0.06, 0.0]"), "'wing.hinge_point_m[1]' must be > 0"),
    (("span_m = 1.40", "span_m = 0.10"), "'wing.span_m' must exceed twice the hinge offset"),
    (('aerofoil_file = "../aerofoils/naca0012_cfd_delays.json"', 'aerofoil_file = "../aerofoils/nope.json"'),
     "'wing.aerofoil_file' names"),
])
def test_bad_case_file_names_file_and_field(tmp_path, edit, message):
    old, new = edit[0], edit[1]
    count = edit[2] if len(edit) > 2 else -1
    text = DEFAULT_TEXT.replace(old, new, count)
    assert text != DEFAULT_TEXT
    path = _case(tmp_path, text)
    with pytest.raises(ValueError) as error:
        load_aircraft(path)
    assert str(path) in str(error.value)
    assert message in str(error.value)


def test_missing_aerofoil_file_is_named(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(DEFAULT_TEXT)  # relative aerofoil path does not exist next to tmp
    with pytest.raises(ValueError, match="wing.aerofoil_file"):
        load_aircraft(path)


def test_a_variant_case_file_is_its_base_with_its_own_fields_over_it(tmp_path):
    """``base = "..."``: every field the variant does not set is the base's, sub-tables field by
    field; the variant's aerofoil files are relative to the variant, the base's to the base."""
    base = load_aircraft(DEFAULT_AIRCRAFT)
    shipped = load_aircraft(LIFTING_LINE_AIRCRAFT)
    assert shipped.induced == "unsteady-lifting-line" and base.induced == "none"
    assert shipped.wing.aerofoil == base.wing.aerofoil and shipped.wing.strips == base.wing.strips
    (tmp_path / "sections").mkdir()
    section = DEFAULT_AIRCRAFT.parent.parent / "aerofoils" / "thin_symmetric.json"
    (tmp_path / "sections" / "wing.json").write_text(section.read_text())
    variant = tmp_path / "variant.toml"
    variant.write_text(f'base = "{DEFAULT_AIRCRAFT}"\n[wing]\nstrips = 5\naerofoil_file = "sections/wing.json"\n'
                       '[wing.limits]\nsweep_rate_deg_s = 100.0\n')
    config = load_aircraft(variant)
    assert config.wing.strips == 5 and config.wing.limits.sweep_rate_deg_s == 100.0
    assert config.wing.limits.dihedral_rate_deg_s == base.wing.limits.dihedral_rate_deg_s
    assert config.wing.span_m == base.wing.span_m and config.name == base.name
    assert config.wing.aerofoil == load_aircraft(DEFAULT_AIRCRAFT).horizontal_tail.aerofoil  # the variant's file
    assert config.horizontal_tail.aerofoil == base.horizontal_tail.aerofoil
    # the base's aerofoil files are named absolutely in the variant's config: the rest is the base
    assert config.replace(wing=base.wing, horizontal_tail=base.horizontal_tail, vertical_tail=base.vertical_tail,
                          source=base.source) == base


@pytest.mark.parametrize("text, message", [
    ('base = "missing.toml"\n', "missing.toml (the base of"),
    ('base = "variant.toml"\n', "field 'base' makes a cycle"),
    ("base = 3\n", "field 'base' must be the path of another case file"),
])
def test_a_bad_base_is_named(tmp_path, text, message):
    variant = tmp_path / "variant.toml"
    variant.write_text(text)
    with pytest.raises((ValueError, FileNotFoundError)) as error:
        load_aircraft(variant)
    assert message in str(error.value) and str(variant) in str(error.value)


@pytest.fixture(scope="module")
def unpowered_aircraft(default_aircraft):
    return default_aircraft("none", 5e-3)


@pytest.mark.parametrize("columns, message", [
    # joint angle beyond wing.limits.incidence_deg = [-20, 90] (the PCHIP passes 90 at t = 1.70 s)
    ({"time_s": [0, 1, 2], "incidence_right_deg": [0, 60, 100]},
     r"incidence_right_deg = 90\.\d+ at t = 1\.70\d* s exceeds the limit wing\.limits\.incidence_deg"),
    # within the angle limits, but 0 -> 40 deg in 0.1 s is a rate of 400 deg/s > 200 deg/s
    ({"time_s": [0, 0.5, 0.6, 2], "sweep_deg": [0, 0, 40, 40]},
     r"sweep_left_rate_deg_s = .* exceeds the limit wing\.limits\.sweep_rate_deg_s = 200"),
    ({"time_s": [0, 1.0, 1.1], "dihedral_left_deg": [0, 0, 40]},
     r"dihedral_left_rate_deg_s = .* at t = 1\.\d+ s exceeds the limit wing\.limits\.dihedral_rate_deg_s"),
    ({"time_s": [0, 1], "elevator_deg": [0, -35]}, r"elevator_deg = -3\d.* exceeds the limit \+-30"),
    ({"time_s": [0, 1], "rudder_deg": [0, 31]}, r"rudder_deg = 3\d.* exceeds the limit \+-30"),
    ({"time_s": [0, 1], "throttle": [0.5, 1.2]}, r"throttle = 1\.\d+ .* exceeds the limit \[0, 1\]"),
])
def test_schedule_beyond_limits_names_file_column_and_time(tmp_path, unpowered_aircraft, columns, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(columns))
    x0 = unpowered_aircraft.level_flight_state(15.0)
    with pytest.raises(ValueError, match=message) as error:
        sim.simulate(unpowered_aircraft, x0, ControlSchedule.load(path), 2.0)
    assert str(path) in str(error.value)


def test_schedule_rate_limit_is_checked_on_the_interpolated_rates(unpowered_aircraft):
    """The same move is accepted when slow enough: the check uses the PCHIP rates, not the
    node-to-node slopes of the table alone."""
    ac = unpowered_aircraft
    x0 = ac.level_flight_state(15.0)
    ok = ControlSchedule.from_columns({"time_s": [0, 0.1, 0.5], "sweep_deg": [0, 0, 40]}, "<ok>")
    rates = np.degrees(ok.sample(np.linspace(0, 0.5, 501))[:, CONTROLS.rates])
    assert 100 < np.abs(rates).max() <= 200
    sim.simulate(ac, x0, ok, 0.05)  # no error
    # 0 -> 30 deg in 0.2 s between flat segments: mean slope 150 deg/s, but the PCHIP (zero end
    # slopes) peaks at 1.5 x 150 = 225 deg/s > 200 deg/s
    steep = ControlSchedule.from_columns({"time_s": [0, 0.1, 0.3, 0.5], "sweep_deg": [0, 0, 30, 30]}, "<steep>")
    with pytest.raises(ValueError, match="sweep_left_rate_deg_s"):
        sim.simulate(ac, x0, steep, 0.5)


@pytest.mark.parametrize("columns, message", [
    ({"time_s": [0, 1], "flap_deg": [0, 1]}, "unknown column"),
    ({"throttle": [0, 1]}, "missing column 'time_s'"),
    ({"time_s": [0, 1, 1], "throttle": [0, 1, 1]}, "'time_s' must be finite and strictly increasing"),
    ({"time_s": [0, 1], "throttle": [0, 0.5, 1]}, "column 'throttle' has 3 entries, time_s has 2"),
    ({"time_s": [0, 1], "elevator_deg": [0, None]}, "column 'elevator_deg' has a non-finite entry at time 1"),
    ({"time_s": [0, 1], "sweep_deg": [0, 1], "sweep_left_deg": [0, 1]}, "either 'sweep_deg' or 'sweep_left_deg'"),
])
def test_bad_schedule_columns_name_the_column(tmp_path, columns, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(columns))
    with pytest.raises(ValueError, match=re.escape(message)) as error:
        ControlSchedule.load(path)
    assert str(path) in str(error.value)


def test_schedule_csv_pchip_is_c1_with_consistent_rates(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("# test\ntime_s,throttle,dihedral_deg,sweep_left_deg\n0,0.2,0,0\n0.5,0.4,20,5\n1.0,0.4,-10,0\n")
    schedule = ControlSchedule.load(path)
    t = np.linspace(0.0, 1.0, 2001)
    c = schedule.sample(t)
    i = CONTROLS.index("dihedral_right")
    angle, rate = c[:, i], c[:, CONTROLS.rates][:, i - 3]
    assert angle[1000] == pytest.approx(math.radians(20))
    np.testing.assert_allclose(np.gradient(angle, t)[5:-5], rate[5:-5], atol=2e-3)
    assert np.abs(np.diff(rate)).max() < 0.05  # continuous rates
    assert c[:, CONTROLS.index("sweep_right")].max() == 0.0
    assert c[500, CONTROLS.throttle] == pytest.approx(0.3)


@pytest.fixture(scope="module")
def quasistatic_aircraft(level_flight):
    return level_flight("quasistatic", 5e-3)


def test_newton_failure_mid_run_names_step_and_keeps_trajectory(tmp_path, quasistatic_aircraft):
    check_newton_failure_mid_run_names_step_and_keeps_trajectory(tmp_path, quasistatic_aircraft)


def test_level_flight_start_stays_level(quasistatic_aircraft):
    check_level_flight_start_stays_level(quasistatic_aircraft)


@pytest.mark.parametrize("rate", [5e4, 1e6])
def test_violent_wing_motion_mid_run_fails_at_that_step(quasistatic_aircraft, rate):
    check_violent_wing_motion_mid_run_fails_at_that_step(quasistatic_aircraft, rate)


def test_cli_simulate_end_to_end(tmp_path):
    case = _case(tmp_path, DEFAULT_TEXT.replace("strips = 15", "strips = 4"))
    out = tmp_path / "out"
    code = main(["simulate", "--out", str(out), "--aircraft", str(case), "--duration", "0.6",
                 "--step-ms", "2", "--no-compile", "--quiet"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 300 and not summary["failed"]
    assert summary["strips"] == 18
    for name in ("attitude", "altitude_speed", "alpha", "wing_angles", "side_view"):
        assert (out / f"{name}.png").stat().st_size > 1000
    data = np.load(out / "trajectory.npz")
    for key in ("t", "r", "q", "v", "omega", "euler_deg", "com", "s", "s_dot", "controls", "alpha", "U", "p"):
        assert key in data.files
    assert data["p"].shape == (301, 18) and data["alpha"].shape == (300, 18)
    # the replay, its ACMI twin and the run page come with every flight: the ACMI track is the
    # trajectory's own path (NED, decimated to 100 Hz), and the page links the replay
    from gkflight.cases.studies.acmi import read_acmi

    record = read_acmi(out / "flight.acmi")
    (track,) = record.positions.values()
    np.testing.assert_allclose(track[-1], data["r"][-1], atol=0.01)
    assert "href='replay.html'" in (out / "index.html").read_text()
    assert "gk-data" in (out / "replay.html").read_text()
    # bad input through the CLI: clear message, exit code 1
    assert main(["simulate", "--out", str(out), "--aircraft", str(tmp_path / "nope.toml"), "--quiet"]) == 1


def test_cli_simulate_failure_keeps_trajectory_and_summary(tmp_path):
    """A physical failure through the study: at 15 m/s with h = 0.6 s the pitch-up excites a
    short-period motion far faster than the step (the trimmed start itself is a fixed point),
    until one step calls for more rotation than the quaternion increment can represent
    (|phi| = 1.7 >= 1, step 3).  Exit code 1, the error names the step, and the trajectory up to it and
    a summary marked failed are still written."""
    case = _case(tmp_path, DEFAULT_TEXT.replace("strips = 15", "strips = 4"))
    out = tmp_path / "out"
    code = main(["simulate", "--out", str(out), "--aircraft", str(case), "--duration", "3",
                 "--step-ms", "600", "--speed", "15", "--no-compile", "--quiet"])
    assert code == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] and 0 < summary["steps"] < 7
    steps = summary["steps"]
    assert f"failed at step {steps} " in summary["failure"] and "|phi|" in summary["failure"]
    data = np.load(out / "trajectory.npz")
    assert data["t"].size == steps + 1 and np.all(np.isfinite(data["states"]))


def test_chunk_cache_never_serves_another_aircraft():
    """The compiled-chunk cache (``dynamics.cache``) is keyed by the aircraft object; ids are
    recycled once an aircraft is freed, so an entry must go with its aircraft and never be served to
    a new object at the same id: each aircraft gets its own rollout."""
    first = build_aircraft(DEFAULT_AIRCRAFT, aero="none", h=5e-3, gravity=0.0)
    f_first = sim.chunk_function(first, 10)
    second = build_aircraft(DEFAULT_AIRCRAFT, aero="none", h=1e-2, gravity=0.0)
    f_second = sim.chunk_function(second, 10)
    assert f_second is not f_first
    x0 = second.initial_state(velocity=(3.0, 0.0, 0.0))
    controls = np.zeros((CONTROLS.size, 10))
    states = np.array(f_second(x0, controls, controls, controls)[0])
    assert states[0, -1] == pytest.approx(3.0 * 10 * 1e-2, rel=1e-9)  # its own step h = 10 ms
    assert sim.chunk_function(first, 10) is f_first


def test_aircraft_cache_forgets_a_freed_object_at_a_recycled_id():
    """An entry goes with its object: a new object at the recycled id builds its own value."""
    import gc

    from gkflight.dynamics.cache import aircraft_cache, cached_keys

    class Owner:
        pass

    owner = Owner()
    assert aircraft_cache(owner, "key", lambda: "first") == "first"
    assert aircraft_cache(owner, "key", lambda: "rebuilt") == "first"
    assert cached_keys(owner) == ("key",)
    ident = id(owner)
    del owner
    gc.collect()
    others = [Owner() for _ in range(200)]
    recycled = [o for o in others if id(o) == ident]
    for other in recycled or others[:1]:
        assert cached_keys(other) == ()
        assert aircraft_cache(other, "key", lambda: "second") == "second"


def test_progress_in_a_log_is_lines_without_carriage_returns(quasistatic_aircraft, capsys):
    """Off a terminal (pytest's captured stderr) the rollout's progress is whole lines, about one
    per tenth of the flight, with no carriage return (which turns a log into one huge line)."""
    aircraft, x0, trim = quasistatic_aircraft
    schedule = ControlSchedule.from_columns({"time_s": [0.0, 1.0], "throttle": [trim[0]] * 2,
                                             "elevator_deg": [np.degrees(trim[1])] * 2}, "<progress test>")
    sim.simulate(aircraft, x0, schedule, 0.5, chunk=10, progress=True)   # 100 steps in 10 chunks
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("simulate:")]
    assert "\r" not in err and 1 <= len(lines) <= 11 and "100/100 steps" in lines[-1]
