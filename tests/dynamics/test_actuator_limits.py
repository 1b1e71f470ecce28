"""The optional actuator rate limits of a case file (dynamics.airframe): the elevator and rudder
(``flap_rate_deg_s``) and the throttle (``throttle_rate_per_s``).  Absent they are unlimited, so
older files keep their meaning; given, they must be finite and > 0, and a bad value is an error
naming the file and the dotted field.  The schedule check (dynamics.schedule) refuses a schedule
whose node controls move faster, naming the column, the step's times and the rate."""
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.airframe import load_aircraft
from gkflight.dynamics.schedule import ControlSchedule, check_control_limits, node_controls
from tests.helpers.cobra import reduced_case_file
from tests.helpers.rates import without_rate_fields

SECTIONS = {"horizontal_tail.flap_rate_deg_s": "[horizontal_tail]", "vertical_tail.flap_rate_deg_s": "[vertical_tail]",
            "propeller.throttle_rate_per_s": "[propeller]"}


def case_with(tmp_path, values: dict):
    """The default case file (aerofoil paths absolute) with no rate field but ``values``
    ({dotted field: TOML value text}), each written right under its table's header."""
    lines = without_rate_fields(reduced_case_file(tmp_path).read_text()).splitlines()
    out = []
    for line in lines:
        out.append(line)
        for dotted, text in values.items():
            if line.split("#")[0].strip() == SECTIONS[dotted]:
                out.append(f"{dotted.split('.')[-1]} = {text}")
    path = tmp_path / "rates.toml"
    path.write_text("\n".join(out) + "\n")
    return path


def test_absent_rate_limits_are_unlimited(tmp_path):
    config = load_aircraft(case_with(tmp_path, {}))
    assert math.isinf(config.horizontal_tail.flap_rate_deg_s) and config.horizontal_tail.flap_rate_deg_s > 0
    assert math.isinf(config.vertical_tail.flap_rate_deg_s) and math.isinf(config.propeller.throttle_rate_per_s)
    assert load_aircraft(DEFAULT_AIRCRAFT).horizontal_tail.flap_rate_deg_s > 0


def test_given_rate_limits_are_read(tmp_path):
    config = load_aircraft(case_with(tmp_path, {"horizontal_tail.flap_rate_deg_s": "300.0",
                                                "vertical_tail.flap_rate_deg_s": "250",
                                                "propeller.throttle_rate_per_s": "2.5"}))
    assert config.horizontal_tail.flap_rate_deg_s == 300.0 and config.vertical_tail.flap_rate_deg_s == 250.0
    assert config.propeller.throttle_rate_per_s == 2.5


@pytest.mark.parametrize("dotted", list(SECTIONS))
@pytest.mark.parametrize("text, message", [("0.0", r"out of range \(must be > 0.0\)"),
                                           ("-300.0", r"out of range \(must be > 0.0\)"),
                                           ("inf", "must be finite"), ("nan", "must be finite"),
                                           ('"fast"', "must be a number"), ("true", "must be a number")])
def test_bad_rate_limits_are_rejected_naming_file_and_field(tmp_path, dotted, text, message):
    path = case_with(tmp_path, {dotted: text})
    with pytest.raises(ValueError, match=rf"rates\.toml: field '{dotted}' .*{message}"):
        load_aircraft(path)


def limited(elevator=math.inf, rudder=math.inf, throttle=math.inf):
    """The default airframe with these rate limits (only its config: what the checks read)."""
    config = load_aircraft(DEFAULT_AIRCRAFT)
    config = config.replace(horizontal_tail=dataclasses.replace(config.horizontal_tail, flap_rate_deg_s=elevator),
                            vertical_tail=dataclasses.replace(config.vertical_tail, flap_rate_deg_s=rudder),
                            propeller=dataclasses.replace(config.propeller, throttle_rate_per_s=throttle))
    return SimpleNamespace(config=config)


def ramp(column, start, end, t_start=0.5, duration=0.02):
    """A schedule holding ``start`` and ramping linearly to ``end`` over ``duration`` from ``t_start``."""
    return ControlSchedule.from_columns({"time_s": [0.0, t_start, t_start + duration, 1.0],
                                         column: [start, start, end, end]}, "<ramp>")


def check(aircraft, schedule, h=1e-3, n_steps=1000):
    check_control_limits(aircraft, node_controls(schedule, n_steps, h), h * (np.arange(n_steps + 3) - 1), "<ramp>")


@pytest.mark.parametrize("column, start, end, rate, field", [
    ("elevator_deg", 0.0, 10.0, "500", "horizontal_tail.flap_rate_deg_s = 300"),
    ("rudder_deg", 5.0, -5.0, "-500", "vertical_tail.flap_rate_deg_s = 300"),
    ("throttle", 0.0, 0.14, "7", "propeller.throttle_rate_per_s = 2.5")])
def test_a_surface_or_throttle_faster_than_its_limit_is_named_with_time_and_rate(column, start, end, rate, field):
    """A 20 ms ramp from t = 0.5 s: 10 deg in 20 ms is 500 deg/s, 0.14 in 20 ms 7 per s; the
    first step on the ramp (0.5 s to 0.501 s) is reported; inside the limit, or without one, it
    passes."""
    schedule = ramp(column, start, end)
    unit = "/s" if column == "throttle" else "deg/s"
    with pytest.raises(ValueError, match=rf"<ramp>: {column} changes at {rate} {unit} from t = 0\.5 s to "
                                         rf"0\.501 s, exceeding the limit {field}"):
        check(limited(elevator=300.0, rudder=300.0, throttle=2.5), schedule)
    check(limited(), schedule)                                                 # unlimited: no error
    check(limited(elevator=500.0 * (1 + 1e-12), rudder=500.0 * (1 + 1e-12), throttle=7.0 * (1 + 1e-12)), schedule)


def test_step_rates_of_a_linear_schedule_never_exceed_its_table_rates():
    """The node controls at any h are the piecewise-linear interpolant's values, so a step that
    straddles a table time moves at a mean of the two segments' rates: a schedule within the
    limit on its table passes at steps that do not divide its spacing (here 0.7 ms)."""
    times = np.array([0.0, 0.1, 0.13, 0.2, 0.3])
    elevator = np.array([0.0, 0.0, 9.0, -12.0, -12.0])       # 300 deg/s on both ramps
    schedule = ControlSchedule.from_columns({"time_s": times, "elevator_deg": elevator}, "<ramp>")
    check(limited(elevator=300.0), schedule, h=7e-4, n_steps=500)
    with pytest.raises(ValueError, match="elevator_deg changes at"):
        check(limited(elevator=299.9), schedule, h=7e-4, n_steps=500)


def test_simulate_refuses_a_schedule_beyond_a_rate_limit_before_flying(tmp_path):
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.simulate import simulate

    config = load_aircraft(case_with(tmp_path, {"horizontal_tail.flap_rate_deg_s": "300.0"})).with_strips(2, 1, 1)
    aircraft = build_aircraft(config, aero="quasistatic", h=1e-3)
    with pytest.raises(ValueError, match=r"<ramp>: elevator_deg changes at 500 deg/s from t = 0\.5 s"):
        simulate(aircraft, np.zeros(aircraft.state_layout.size), ramp("elevator_deg", 0.0, 10.0), 1.0)
