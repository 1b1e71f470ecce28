"""Simulation layer: case-file and schedule errors, Newton failure, NPZ, CLI end to end."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from cases.cli import main
from dynamics import simulate as sim
from dynamics.aircraft import CONTROLS, build_aircraft
from dynamics.airframe import DEFAULT_AIRCRAFT_FILE, load_aircraft

DEFAULT_TEXT = DEFAULT_AIRCRAFT_FILE.read_text()


def _case(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text.replace('"../aerofoils/', f'"{DEFAULT_AIRCRAFT_FILE.parent.parent / "aerofoils"}/'))
    return path


def test_default_case_file_loads():
    config = load_aircraft()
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


def test_schedule_beyond_joint_limit_names_file_and_column(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"time_s": [0, 1, 2], "incidence_right_deg": [0, 60, 100]}))
    ac = build_aircraft(aero="none", h=5e-3)
    x0 = ac.level_flight_state(15.0)
    with pytest.raises(ValueError) as error:
        sim.simulate(ac, x0, sim.ControlSchedule.load(path), 2.0)
    assert str(path) in str(error.value) and "incidence_right_deg" in str(error.value)
    path.write_text(json.dumps({"time_s": [0, 1], "flap_deg": [0, 1]}))
    with pytest.raises(ValueError, match="unknown column"):
        sim.ControlSchedule.load(path)


def test_schedule_csv_pchip_is_c1_with_consistent_rates(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("# test\ntime_s,throttle,dihedral_deg,sweep_left_deg\n0,0.2,0,0\n0.5,0.4,20,5\n1.0,0.4,-10,0\n")
    schedule = sim.ControlSchedule.load(path)
    t = np.linspace(0.0, 1.0, 2001)
    c = schedule.sample(t)
    i = CONTROLS.index("dihedral_right")
    angle, rate = c[:, i], c[:, CONTROLS.rates][:, i - 3]
    assert angle[1000] == pytest.approx(math.radians(20))
    np.testing.assert_allclose(np.gradient(angle, t)[5:-5], rate[5:-5], atol=2e-3)
    assert np.abs(np.diff(rate)).max() < 0.05  # continuous rates
    assert c[:, CONTROLS.index("sweep_right")].max() == 0.0
    assert c[500, CONTROLS.throttle] == pytest.approx(0.3)


def test_newton_failure_mid_run_names_step_and_keeps_trajectory(tmp_path):
    ac = build_aircraft(aero="quasistatic", h=5e-3)
    x0, trim = sim.level_flight_start(ac, 15.0)
    n = 60
    controls = np.tile(trim, (n + 3, 1))
    controls[40 + 2, CONTROLS.throttle] = np.nan  # node 41 poisons step 40
    with pytest.raises(sim.SimulationError) as error:
        sim.rollout(ac, x0, controls, n, chunk=25)
    assert error.value.step == 40
    assert "step 40" in str(error.value)
    kept = error.value.trajectory
    assert kept.steps == 40 and np.all(np.isfinite(kept.states))
    kept.save_npz(tmp_path / "partial.npz")
    again = sim.Trajectory.load_npz(tmp_path / "partial.npz")
    np.testing.assert_array_equal(again.states, kept.states)
    assert again.strip_names == kept.strip_names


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
    # bad input through the CLI: clear message, exit code 1
    assert main(["simulate", "--out", str(out), "--aircraft", str(tmp_path / "nope.toml"), "--quiet"]) == 1
