"""Monte Carlo dispersions and study (issue 14 items 4-5): all-zero dispersions reproduce the
nominal flight (checked against an independent simulate call), drawn parameters have the
configured covariance, dispersion-file errors name the field, the study resumes and extends."""
import json

import numpy as np
import pytest

from gkflight.cases.campaigns import dispersions as dsp
from gkflight.cases.campaigns import engine, flight
from gkflight.cases.paths import AEROFOIL_DIR, DEFAULT_AIRCRAFT, PITCH_UP_SCHEDULE
from gkflight.dynamics.aerofoil import AerofoilParameters
from gkflight.dynamics.airframe import load_aircraft

H = 2e-3
ZERO = {"fuselage_mass_kg": {"distribution": "normal", "sigma": 0.0},
        "wing_mass_kg": {"distribution": "uniform", "low": 0.0, "high": 0.0},
        "com_offset_m": {"distribution": "normal", "covariance": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]},
        "inertia_scale": {"distribution": "normal", "sigma": 0.0},
        "wing_delays": {"distribution": "normal", "sigma": [0.0, 0.0]},
        "pitch_deg": {"distribution": "normal", "sigma": 0.0}, "roll_deg": {"distribution": "normal", "sigma": 0.0},
        "yaw_deg": {"distribution": "normal", "sigma": 0.0}, "speed_m_s": {"distribution": "uniform", "low": 0, "high": 0},
        "wing_shape": {"distribution": "normal", "sigma": 0.0},
        "gust_amplitude_m_s": {"distribution": "normal", "sigma": 0.0},
        "gust_length_m": {"distribution": "uniform", "low": 10.0, "high": 10.0},
        "gust_onset_s": {"distribution": "uniform", "low": 0.1, "high": 0.1}}


@pytest.fixture(scope="module")
def config():
    return load_aircraft(DEFAULT_AIRCRAFT).with_strips(5, 1, 1)


def _cases(config, dispersions, runs, duration=0.3):
    from gkflight.cases.studies.montecarlo import build_cases

    spec = dsp.parse_dispersions({"dispersions": dispersions}, "<test>", config.wing.aerofoil)
    return build_cases(config, PITCH_UP_SCHEDULE, spec, runs, "gk", 15.0, duration, H, 3, record_every=1)


def test_all_zero_dispersions_fly_the_nominal_trajectory(config):
    from gkflight.dynamics import simulate as sim
    from gkflight.dynamics.aircraft import CONTROLS, build_aircraft
    from gkflight.dynamics.schedule import ControlSchedule
    from gkflight.ocp.trim import level_flight_start

    nominal, cases, _, _ = _cases(config, ZERO, 3)
    assert len({c.key for c in cases}) == 3   # distinct cases (index), all with zero draws
    # the nominal flight by an independent path: a fresh aircraft, its trim, simulate()
    aircraft = build_aircraft(config, aero="gk", h=H)
    x0, trim = level_flight_start(aircraft, 15.0)
    schedule = ControlSchedule.load(PITCH_UP_SCHEDULE, defaults={
        n: float(trim[CONTROLS.index(n)]) for n in ("throttle", "elevator", "rudder")})
    reference = sim.simulate(aircraft, x0, schedule, 0.3)
    nominal_states = flight.fly_case(nominal)["states"]
    # the cases fly the parametric step (nominal parameters, no wind): the baked step to 1e-9
    np.testing.assert_allclose(nominal_states, reference.states, rtol=0, atol=1e-9)
    for case in cases:
        result = flight.fly_case(case)
        np.testing.assert_array_equal(result["states"], nominal_states)
        assert not result["failed"]
    # and a non-zero draw of any one dispersion moves the flight
    for name in ("fuselage_mass_kg", "pitch_deg", "wing_delays", "gust_amplitude_m_s"):
        size = dsp.DISPERSIONS[name][0]
        moved = {**ZERO, name: {"distribution": "normal", "sigma": [0.05] * size if size > 1 else 0.05}}
        _, (case,), _, _ = _cases(config, moved, 1)
        assert np.abs(flight.fly_case(case)["states"] - reference.states).max() > 1e-6, name


def test_drawn_parameters_have_the_configured_covariance():
    cov = np.array([[4e-6, 1e-6, -2e-6], [1e-6, 1e-6, 0.0], [-2e-6, 0.0, 9e-6]])
    spec = dsp.parse_dispersions({"dispersions": {
        "com_offset_m": {"distribution": "normal", "mean": [0.001, 0, 0], "covariance": cov.tolist()},
        "speed_m_s": {"distribution": "uniform", "low": -0.5, "high": 1.5},
        "wing_delays": {"distribution": "normal", "sigma": [0.3, 0.0]}}}, "<test>")
    n = 6000
    draws = [spec.draw(5, i) for i in range(n)]
    com = np.array([d.get("com_offset_m") for d in draws])
    speed = np.array([d.get("speed_m_s") for d in draws])
    delays = np.array([d.get("wing_delays") for d in draws])
    # sample covariance within 5 standard errors, se(c_ij) = sqrt((c_ii c_jj + c_ij^2) / n)
    se = np.sqrt((np.outer(np.diag(cov), np.diag(cov)) + cov ** 2) / n)
    assert np.all(np.abs(np.cov(com.T) - cov) < 5 * se)
    assert np.all(np.abs(com.mean(axis=0) - [0.001, 0, 0]) < 5 * np.sqrt(np.diag(cov) / n))
    assert abs(speed.var() - 4 / 12) < 5 * np.sqrt(4 / 12 ** 2 * 0.8 / n) * 4 and speed.min() >= -0.5
    assert abs(delays[:, 0].std() - 0.3) < 0.3 * 5 / np.sqrt(2 * n) and np.all(delays[:, 1] == 0)
    # deterministic: the same (seed, index) gives the same draw, another index another one
    assert spec.draw(5, 17) == draws[17] and spec.draw(5, 18) != draws[17] and spec.draw(6, 17) != draws[17]
    mean, covariance = dict(spec.distributions)["speed_m_s"].moments
    assert mean[0] == 0.5 and covariance[0, 0] == pytest.approx(4 / 12)


@pytest.mark.parametrize("entry, message", [
    ({"mass": {}}, "field 'dispersions.mass' is unknown"),
    ({"pitch_deg": {"distribution": "gauss", "sigma": 1}}, "dispersions.pitch_deg.distribution"),
    ({"pitch_deg": {"distribution": "normal"}}, "exactly one of 'sigma' and 'covariance'"),
    ({"com_offset_m": {"distribution": "normal", "sigma": [1, 2]}}, "dispersions.com_offset_m.sigma"),
    ({"com_offset_m": {"distribution": "normal", "covariance": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}},
     "positive semi-definite"),
    ({"speed_m_s": {"distribution": "uniform", "low": 1, "high": 0}}, "low <= high"),
    ({"speed_m_s": {"distribution": "normal", "sigma": -1}}, "must be >= 0"),
    ({"wing_delays": {"source": "transient_fit"}}, "has no transient-fit covariance"),
])
def test_dispersion_file_errors_name_the_file_and_field(tmp_path, entry, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"dispersions": entry}))
    seed_section = AerofoilParameters.load_json(AEROFOIL_DIR / "naca0012_seed_delays.json")  # no delay covariance
    with pytest.raises(ValueError, match="bad.json") as error:
        dsp.load_dispersions(path, seed_section)
    assert message in str(error.value)


def test_shipped_default_dispersions_parse():
    spec = dsp.load_dispersions(dsp.DEFAULT_DISPERSIONS, load_aircraft(DEFAULT_AIRCRAFT).wing.aerofoil)
    assert set(dict(spec.distributions)) == set(dsp.DISPERSIONS) and spec.gust_shape == "1-cosine"


def test_montecarlo_study_resumes_and_extends(config, tmp_path):
    from gkflight.cases.studies.montecarlo import run_montecarlo

    spec = dsp.parse_dispersions({"dispersions": {"pitch_deg": {"distribution": "normal", "sigma": 2.0}}})
    common = dict(schedule_file=PITCH_UP_SCHEDULE, dispersions_file=spec, workers=0, aircraft_file=config,
                  duration=0.3, h=H)
    out = tmp_path / "mc"
    first = run_montecarlo(out, runs=3, **common)
    assert first.summary["computed"] == 4 and first.summary["reused"] == 0
    for name in ("summary.json", "cases.csv", "histograms.png", "fan.png", "replay.html", "index.html"):
        assert (out / name).is_file(), name
    page = (out / "replay.html").read_text()
    assert page.count('"label": "case ') + page.count('"label":"case ') == 3 and "nominal" in page  # the fan
    assert len(list((out / "cases").glob("*.npz"))) == 4
    rows = (out / "cases.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[1].startswith("-1,")
    again = run_montecarlo(out, runs=5, **common)
    assert again.summary["computed"] == 2 and again.summary["reused"] == 4
    for a, b in zip(first.results, again.results):
        assert a["max_pitch_deg"] == b["max_pitch_deg"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 5 and 0 <= summary["success_rate"] <= 1
    # the pitch-up is no cobra: the default criterion (pitch above 85 deg) fails every case
    assert summary["success_count"] == 0
    assert summary["statistics"]["max_pitch_deg"]["max"] < 85


def test_parametric_dispersions_reach_one_kernel(config):
    """On the parametric step every case flies the one nominal aircraft: the draw becomes its
    parameter vector (layout names) and the gust its interval winds; a gust or a section-shape
    draw moves the flight, and the aircraft is built once."""
    nominal, cases, aircraft, _ = _cases(config, {
        "gust_amplitude_m_s": {"distribution": "uniform", "low": 1.0, "high": 2.0},
        "gust_length_m": {"distribution": "uniform", "low": 3.0, "high": 3.0},
        "gust_onset_s": {"distribution": "uniform", "low": 0.05, "high": 0.05},
        "wing_shape": {"source": "quasistatic_fit"},
        "com_offset_m": {"distribution": "normal", "sigma": [0.004, 0.0, 0.0]}}, 2)
    layout = aircraft.parameter_layout
    case = cases[0]
    p = flight.case_parameters(aircraft, case)
    shape = case.draw.get("wing_shape")
    for side in ("left_wing", "right_wing"):
        assert p[layout.index(f"{side}.lift.A")] == layout.nominal[layout.index(f"{side}.lift.A")] + shape[0]
        assert p[layout.index(f"{side}.w_minus")] == layout.nominal[layout.index(f"{side}.w_minus")] + shape[25]
    assert p[layout.index("fuselage.com_x_m")] == layout.nominal[layout.index("fuselage.com_x_m")] + \
        case.draw.get("com_offset_m")[0]
    n = int(round(case.duration_s / case.h))
    wind = flight.case_wind(case, n)
    amplitude, duration = case.draw.get("gust_amplitude_m_s"), 3.0 / case.start.speed_m_s
    assert wind.shape == (n + 1, 3) and np.all(wind[:, :2] == 0)
    assert -wind[:, 2].min() == pytest.approx(amplitude, rel=1e-3)          # 1-cosine peak, an updraft
    inside = (np.arange(n + 1) - 0.5) * case.h
    assert np.all(wind[(inside < 0.05) | (inside > 0.05 + duration), 2] == 0)
    before = flight.worker_build_count()
    base = flight.fly_case(nominal)["states"]
    moved = [flight.fly_case(c)["states"] for c in cases]
    assert flight.worker_build_count() - before <= 1
    assert all(np.abs(m - base).max() > 1e-6 for m in moved)


def test_success_criterion_checks_each_condition():
    criterion = flight.SuccessCriterion()      # pitch >= 85, final pitch within 10 of trim, final path >= -10
    assert criterion.holds(90.0, 5.0, 3.6, -5.0, False)
    assert not criterion.holds(84.9, 5.0, 3.6, -5.0, False)
    assert not criterion.holds(90.0, 13.7, 3.6, -5.0, False) and not criterion.holds(90.0, -6.5, 3.6, -5.0, False)
    assert not criterion.holds(90.0, 5.0, 3.6, -10.1, False)
    assert not criterion.holds(90.0, 5.0, 3.6, -5.0, True)             # a failed step never succeeds
    lenient = flight.SuccessCriterion(0.0, 20.0, -20.0)
    assert lenient.holds(3.0, 1.0, 3.6, -2.0, False)
