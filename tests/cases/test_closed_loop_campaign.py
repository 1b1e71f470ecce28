"""The closed-loop campaign machinery (``gkflight montecarlo --closed-loop``) at CI size: 8
dispersed starts of the reduced GK aircraft (12 strips, h = 10 ms) flying its shipped design
(cases/cobra/gk_solution.npz), open and closed loop on the same draws, with a 1 s hold; the
controller travels to a dask worker once (a worker plugin), the cases name it by key.  Also
``gkflight simulate --track``'s study on a reduced quasistatic aircraft flying the shipped
quasistatic cobra's controls, and its bad input.
"""
import json
import re

import numpy as np
import pytest

from gkflight.cases.campaigns import dispersions as dsp
from gkflight.cases.campaigns import engine, flight
from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.aircraft import build_aircraft
from gkflight.dynamics.airframe import load_aircraft
from gkflight.ocp import tracking as tk

QS_DESIGN = DEFAULT_AIRCRAFT.parent.parent / "cobra" / "quasistatic_solution.npz"
GK_DESIGN = DEFAULT_AIRCRAFT.parent.parent / "cobra" / "gk_solution.npz"
H = 0.01
#: start dispersions only (the default file's parameter dispersions are the 1000-case campaign's)
STARTS = {"speed_m_s": {"distribution": "normal", "sigma": 0.5}, "pitch_deg": {"distribution": "normal", "sigma": 1.0},
          "roll_deg": {"distribution": "normal", "sigma": 1.0}}


@pytest.fixture(scope="module")
def config():
    return load_aircraft(DEFAULT_AIRCRAFT).with_strips(4, 2, 2)


@pytest.fixture(scope="module")
def gains_file(config, tmp_path_factory):
    """Gains of the 40-strip design's controls flown on the reduced aircraft (check=False)."""
    aircraft = build_aircraft(config, aero="quasistatic", h=H)
    reference = tk.load_design(aircraft, QS_DESIGN, check=False, compile=True)
    return tk.tracking_gains(aircraft, reference).save_npz(tmp_path_factory.mktemp("gains") / "gains.npz")


def test_closed_loop_campaign_is_not_worse_than_open_loop(config, tmp_path):
    from gkflight.cases.studies.closed_loop_campaign import run_closed_loop_montecarlo

    spec = dsp.parse_dispersions({"dispersions": STARTS}, "<test>", config.wing.aerofoil)
    out = tmp_path / "mc"
    flight.CONTROLLERS.clear()          # the worker's copy must come from the plugin, not this process
    with engine.make_executor(workers=1) as executor:
        result = run_closed_loop_montecarlo(out, GK_DESIGN, runs=8, dispersions_file=spec, aircraft_file=config,
                                            aero="gk", h=H, compile=True, hold_s=1.0, hold_tol_deg=10.0,
                                            executor=executor)
        pids = executor.worker_pids()
    assert len(pids) == 1
    summary = json.loads((out / "summary.json").read_text())
    for name in ("gains.npz", "cases_open.csv", "cases_closed.csv", "fans.png", "tracking_error.png",
                 "control_usage.png", "replay.html", "index.html"):
        assert (out / name).is_file(), name
    page = (out / "replay.html").read_text()
    data = json.loads(re.search(r'<script id="gk-data" type="application/json">(.*?)</script>', page, re.S).group(1))
    labels = [track["label"] for track in data["tracks"]]   # both fans, every draw
    assert labels == [f"{loop} loop, {name}" for loop in ("open", "closed")
                      for name in ["nominal"] + [f"case {i}" for i in range(8)]]
    assert summary["runs"] == 8 and summary["computed"] == 18
    opened, closed = summary["open_loop"], summary["closed_loop"]
    # the same draws: the cases differ only in the loop
    assert [c.draw for c in result.open_cases] == [c.draw for c in result.closed_cases]
    # nominal: the closed loop is the open-loop flight through the manoeuvre
    assert closed["nominal"]["max_pitch_error_deg"] <= 1e-6
    assert closed["nominal"]["success"]
    # this design does not end at a trim: the hold's transient stays within 10 deg (pitch 9.3, path 7.1
    # measured), so the 1 s hold is judged at 10 deg here
    assert closed["success_count"] >= opened["success_count"] and closed["success_count"] >= 6
    assert closed["success_rate_95"][0] <= closed["success_rate"] <= closed["success_rate_95"][1]
    stats = ("max_pitch_error_deg", "hold_max_pitch_deviation_deg")
    for name in stats:
        assert closed["statistics"][name]["median"] < opened["statistics"][name]["median"], name
    # a rerun reuses every case
    again = run_closed_loop_montecarlo(out, GK_DESIGN, runs=8, dispersions_file=spec, aircraft_file=config,
                                       aero="gk", h=H, compile=True, hold_s=1.0, hold_tol_deg=10.0, workers=0)
    assert again.summary["computed"] == 0 and again.summary["reused"] == 18


def test_a_case_without_its_controller_is_named(config, gains_file):
    from gkflight.cases.studies.closed_loop_campaign import build_tracked_cases

    spec = dsp.parse_dispersions({"dispersions": STARTS}, "<test>", config.wing.aerofoil)
    _, closed, *_ = build_tracked_cases(gains_file, config, spec, runs=1, aero="quasistatic", h=H, compile=True)
    flight.CONTROLLERS.clear()
    with pytest.raises(RuntimeError, match=r"case -1: controller \w+ was not shipped to this process"):
        flight.fly_case(closed[0])


def test_simulate_track_study(config, gains_file, tmp_path):
    from gkflight.cases.studies.simulate import run_simulation

    result = run_simulation(tmp_path / "sim", config, aero="quasistatic", h=H, track=gains_file, hold_s=1.0,
                            compile=True)
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    tracking = summary["tracking"]
    assert tracking["reference"] == "flight"
    assert tracking["max_pitch_error_deg"] <= 1e-6 and tracking["hold_max_pitch_deviation_deg"] < 5.0
    assert summary["duration_s"] == pytest.approx(result.trajectory.t[-1]) and result.trajectory.t[-1] > 4.0
    for name in ("tracking_error.png", "control_usage.png", "trajectory.npz"):
        assert (tmp_path / "sim" / name).is_file(), name
    lower, upper = tk.control_limits(result.aircraft)
    assert np.all(result.trajectory.controls >= lower) and np.all(result.trajectory.controls <= upper)


def test_simulate_track_bad_input(config, gains_file, tmp_path):
    from gkflight.cases.studies.simulate import run_simulation

    noise = tmp_path / "noise.json"
    noise.write_text(json.dumps({"omega": 0.01, "pitch": 0.1}))
    with pytest.raises(ValueError, match=r"noise.json: noise: unknown state name\(s\) 'pitch'"):
        run_simulation(None, config, aero="quasistatic", h=H, track=gains_file, noise_file=noise)
    with pytest.raises(ValueError, match=r"reference must be one of flight, design, got 'states'"):
        run_simulation(None, config, aero="quasistatic", h=H, track=gains_file, reference="states")
    with pytest.raises(ValueError, match=r"gains computed for a controller period of 0.01 s, not period_s = 0.02 s"):
        run_simulation(None, config, aero="quasistatic", h=H, track=gains_file, controller_period_s=0.02)
    with pytest.raises(ValueError, match=r"period_s = 0.015 s is not a whole multiple of the aircraft's step"):
        run_simulation(None, config, aero="quasistatic", h=H, track=gains_file, controller_period_s=0.015)
    with pytest.raises(tk.DesignError, match=r"quasistatic_solution.npz: the design's states do not follow this "
                                             r"aircraft's step"):
        run_simulation(None, load_aircraft(DEFAULT_AIRCRAFT).with_gravity(9.0), aero="quasistatic", h=H,
                       track=QS_DESIGN)          # its strips, another aircraft
    with pytest.raises(tk.DesignError, match=r"quasistatic_solution.npz: field strips = \(15, 6, 4\).*\(4, 2, 2\)"):
        run_simulation(None, config, aero="gk", h=H, track=GK_DESIGN.with_name("quasistatic_solution.npz"))
    with pytest.raises(ValueError, match=r"gains computed for another aircraft: strips \(4, 2, 2\)"):
        run_simulation(None, load_aircraft(DEFAULT_AIRCRAFT).with_strips(3, 2, 2), aero="quasistatic", h=H,
                       track=gains_file)


def test_campaign_noise_is_seeded_per_case(config, gains_file, tmp_path):
    from gkflight.cases.studies.closed_loop_campaign import build_tracked_cases

    spec = dsp.parse_dispersions({"dispersions": STARTS}, "<test>", config.wing.aerofoil)
    noise = tmp_path / "noise.json"
    noise.write_text(json.dumps({"omega": 0.02, "r_down": 0.05}))
    common = dict(runs=1, aero="quasistatic", h=H, compile=True, hold_s=0.5)
    _, exact, *_, exact_controller = build_tracked_cases(gains_file, config, spec, **common)
    _, noisy, *_, noisy_controller = build_tracked_cases(gains_file, config, spec, noise_file=noise, delay_periods=1,
                                                         **common)
    assert noisy_controller.sensing.delay_periods == 1 and noisy[0].controller_key != exact[0].controller_key
    flight.install_controller(exact_controller)
    flight.install_controller(noisy_controller)
    nominal = [flight.fly_case(noisy[0]) for _ in range(2)] + [flight.fly_case(exact[0])]
    np.testing.assert_array_equal(nominal[0]["states"], nominal[1]["states"])      # the nominal case (index -1)
    assert np.abs(nominal[0]["states"] - nominal[2]["states"]).max() > 1e-6
    dispersed = flight.fly_case(noisy[1])
    assert not dispersed["failed"] and np.all(np.isfinite(dispersed["states"]))
