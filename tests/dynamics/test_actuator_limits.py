"""The optional actuator rate limits of a case file (dynamics.airframe): the elevator and rudder
(``flap_rate_deg_s``) and the throttle (``throttle_rate_per_s``).  Absent they are unlimited, so
older files keep their meaning; given, they must be finite and > 0, and a bad value is an error
naming the file and the dotted field."""
import math

import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.dynamics.airframe import load_aircraft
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
