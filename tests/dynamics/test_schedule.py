"""Control schedules: hermite interpolation, radian and rate columns, exact CSV round trip,
UTF-8 BOM, designed controls flown through the CLI; alpha-range excursions of a flight."""
import json
import math
import warnings

import numpy as np
import pytest

from gkflight.cases.paths import DEFAULT_AIRCRAFT
from gkflight.cases.cli import main
from gkflight.cases.studies.simulate import run_simulation
from gkflight.dynamics import simulate as sim
from gkflight.dynamics.aircraft import ANGLE_NAMES, CONTROLS
from gkflight.dynamics.schedule import ControlSchedule, cubic_hermite

AEROFOILS = DEFAULT_AIRCRAFT.parent.parent / "aerofoils"


def _designed_controls(n=9, seed=3):
    """Node times and controls (n, 15) with awkward floats (not short decimals), within limits."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.05, 0.15, n - 1)]) / 3.0
    c = np.zeros((n, CONTROLS.size))
    c[:, CONTROLS.throttle] = rng.uniform(0.1, 0.9, n)
    c[:, CONTROLS.elevator] = rng.uniform(-0.3, 0.3, n)
    c[:, CONTROLS.rudder] = rng.uniform(-0.1, 0.1, n) / 7.0
    c[:, CONTROLS.angles] = rng.uniform(-0.15, 0.3, (n, 6))
    c[:, CONTROLS.rates] = rng.uniform(-1.0, 1.0, (n, 6)) / 3.0
    return t, c


def test_csv_round_trip_is_bitwise(tmp_path):
    t, c = _designed_controls()
    schedule = ControlSchedule.from_node_controls(t, c, source="designer")
    path = schedule.save_csv(tmp_path / "schedule.csv", description="designed\ntwo lines")
    again = ControlSchedule.load(path)
    assert again.interpolation == "hermite"
    assert again.time_s.tobytes() == t.tobytes()
    assert again.table_controls().tobytes() == c.tobytes()  # every node control, bitwise (rad, rad/s)
    # a pchip schedule round-trips too (no rate columns written, the same interpolant)
    pchip = ControlSchedule.from_node_controls(t, c, interpolation="pchip")
    back = ControlSchedule.load(pchip.save_csv(tmp_path / "pchip.csv"))
    assert back.interpolation == "pchip" and back.rates is None
    assert back.angles.tobytes() == c[:, CONTROLS.angles].tobytes()
    times = np.linspace(t[0] - 0.1, t[-1] + 0.1, 301)
    assert back.sample(times).tobytes() == pchip.sample(times).tobytes()


def test_hermite_sample_is_exact_at_the_nodes_and_linear_in_the_surfaces():
    t, c = _designed_controls()
    schedule = ControlSchedule.from_node_controls(t, c)
    assert schedule.sample(t).tobytes() == c.tobytes()  # the last node included
    middle = schedule.sample(0.5 * (t[:-1] + t[1:]))
    for name in ("throttle", "elevator", "rudder"):
        i = CONTROLS.index(name)
        np.testing.assert_allclose(middle[:, i], 0.5 * (c[:-1, i] + c[1:, i]), rtol=0, atol=1e-15)
    # outside the table: end values held, rates 0
    outside = schedule.sample([t[0] - 1.0, t[-1] + 1.0])
    np.testing.assert_array_equal(outside[:, CONTROLS.angles], c[[0, -1]][:, CONTROLS.angles])
    assert np.all(outside[:, CONTROLS.rates] == 0.0)


def test_hermite_reproduces_a_cubic_and_its_derivative():
    """A cubic with its exact derivative as node rates is reproduced exactly (to round-off)
    anywhere, and the returned rate is its derivative: the interpolant is the cubic Hermite."""
    rng = np.random.default_rng(0)
    nodes = np.sort(rng.uniform(0.0, 2.0, 7))
    coeffs = rng.normal(size=(4, 6))

    def cubic(t):
        t = np.asarray(t)[:, None]
        return coeffs[0] + coeffs[1] * t + coeffs[2] * t ** 2 + coeffs[3] * t ** 3

    def slope(t):
        t = np.asarray(t)[:, None]
        return coeffs[1] + 2 * coeffs[2] * t + 3 * coeffs[3] * t ** 2

    times = np.linspace(nodes[0], nodes[-1], 1001)
    y, dy = cubic_hermite(nodes, cubic(nodes), slope(nodes), times)
    np.testing.assert_allclose(y, cubic(times), rtol=0, atol=1e-12)
    np.testing.assert_allclose(dy, slope(times), rtol=0, atol=1e-11)


def test_hermite_rates_are_the_angles_derivative_and_differ_from_pchip():
    t, c = _designed_controls()
    schedule = ControlSchedule.from_node_controls(t, c)
    times = np.linspace(t[0], t[-1], 20001)
    sampled = schedule.sample(times)
    angles, rates = sampled[:, CONTROLS.angles], sampled[:, CONTROLS.rates]
    # central differences (error step^2 y'''/6 < 2e-5), away from the nodes (y'' jumps there)
    step = times[1] - times[0]
    smooth = np.min(np.abs(times[:, None] - t[None, :]), axis=1) > 2 * step
    smooth[[0, -1]] = False
    np.testing.assert_allclose(np.gradient(angles, times, axis=0)[smooth], rates[smooth], atol=1e-4)
    pchip = ControlSchedule.from_node_controls(t, c, interpolation="pchip").sample(t)
    assert np.abs(pchip[:, CONTROLS.rates] - c[:, CONTROLS.rates]).max() > 0.1  # a different interpolant


def test_degree_and_radian_columns_agree_and_conflicts_are_named(tmp_path):
    deg = ControlSchedule.from_columns({"time_s": [0, 1], "sweep_deg": [0, 10], "elevator_deg": [-3, 5],
                                        "sweep_rate_deg_s": [0, 4], "incidence_left_deg": [0, 1.5],
                                        "incidence_left_rate_deg_s": [1, 2]})
    rad = ControlSchedule.from_columns({"time_s": [0, 1], "sweep_rad": np.radians([0, 10]).tolist(),
                                        "elevator_rad": np.radians([-3, 5]).tolist(),
                                        "sweep_rate_rad_s": np.radians([0, 4]).tolist(),
                                        "incidence_left_rad": np.radians([0, 1.5]).tolist(),
                                        "incidence_left_rate_rad_s": np.radians([1, 2]).tolist()})
    assert deg.interpolation == rad.interpolation == "hermite"
    np.testing.assert_array_equal(deg.table_controls(), rad.table_controls())
    left = ANGLE_NAMES.index("incidence_left")
    assert rad.rates[1, left] == math.radians(2) and rad.rates[1, ANGLE_NAMES.index("incidence_right")] == 0.0
    for columns, message in [
        ({"time_s": [0, 1], "sweep_deg": [0, 1], "sweep_rad": [0, 0.01]}, "either 'sweep_deg' or 'sweep_rad'"),
        ({"time_s": [0, 1], "elevator_deg": [0, 1], "elevator_rad": [0, 0.01]}, "'elevator_deg' or 'elevator_rad'"),
        ({"time_s": [0, 1], "sweep_rate_deg_s": [0, 1], "sweep_left_rate_rad_s": [0, 1]},
         "either 'sweep_rate_deg_s' or 'sweep_left_rate_rad_s'"),
        ({"time_s": [0, 1], "sweep_rate_deg": [0, 1]}, "unknown column(s) sweep_rate_deg"),
    ]:
        with pytest.raises(ValueError, match=r"<x>: .*" + message.replace("(", r"\(").replace(")", r"\)")):
            ControlSchedule.from_columns(columns, "<x>")
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"interpolation": "pchip", "time_s": [0, 1], "sweep_rate_deg_s": [0, 1]}))
    with pytest.raises(ValueError, match="rate columns need interpolation 'hermite'"):
        ControlSchedule.load(path)
    path = tmp_path / "s.csv"
    path.write_text("time_s,sweep_deg\n# interpolation: cubic\n0,0\n1,1\n")
    with pytest.raises(ValueError, match=r"s\.csv: line 2: interpolation must be one of"):
        ControlSchedule.load(path)


def test_schedule_files_with_a_utf8_byte_order_mark_load(tmp_path):
    csv_path = tmp_path / "bom.csv"
    csv_path.write_text("time_s,throttle,sweep_deg\n0,0.2,0\n1,0.4,10\n", encoding="utf-8-sig")
    assert csv_path.read_bytes()[:3] == b"\xef\xbb\xbf"
    schedule = ControlSchedule.load(csv_path)
    assert schedule.throttle.tolist() == [0.2, 0.4] and schedule.angles[1, 0] == math.radians(10)
    json_path = tmp_path / "bom.json"
    json_path.write_text(json.dumps({"time_s": [0, 1], "throttle": [0.2, 0.4]}), encoding="utf-8-sig")
    assert ControlSchedule.load(json_path).throttle.tolist() == [0.2, 0.4]


def test_designed_schedule_flies_through_the_cli_with_its_node_controls(tmp_path):
    """save_csv -> gkflight simulate --schedule: at a step that divides the table spacing the
    flown controls at the table times are the table's (angles, hermite rates, surfaces)."""
    case = tmp_path / "case.toml"
    case.write_text(DEFAULT_AIRCRAFT.read_text().replace("strips = 15", "strips = 4")
                    .replace('"../aerofoils/', f'"{AEROFOILS}/'))
    h, spacing = 2e-3, 0.05
    t = spacing * np.arange(7)
    c = np.zeros((t.size, CONTROLS.size))
    c[:, CONTROLS.throttle] = [0.2, 0.2, 0.3, 0.3, 0.25, 0.22, 0.22]   # within the 2.5 /s throttle rate
    c[:, CONTROLS.elevator] = np.radians([-4, -4, -12, -15, -8, -5, -5])
    incidence = np.radians([0, 2, 8, 12, 9, 4, 3])
    rates = np.radians([0, 90, 110, 20, -80, -60, 0])
    for side in ("left", "right"):
        c[:, CONTROLS.index(f"incidence_{side}")] = incidence
        c[:, CONTROLS.index(f"incidence_{side}_rate")] = rates
    path = ControlSchedule.from_node_controls(t, c).save_csv(tmp_path / "schedule.csv")
    out = tmp_path / "out"
    assert main(["simulate", "--out", str(out), "--aircraft", str(case), "--schedule", str(path),
                 "--duration", "0.3", "--step-ms", "2", "--no-compile", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["schedule_interpolation"] == "hermite" and not summary["failed"]
    data = np.load(out / "trajectory.npz")
    nodes = np.rint(t / h).astype(int)
    np.testing.assert_allclose(data["controls"][nodes], c, rtol=0, atol=1e-12)
    assert data["t"][nodes] == pytest.approx(t, abs=1e-15)


def _narrow_section_case(tmp_path, valid):
    """4-strip default aircraft whose wing section is only valid on ``valid`` (deg)."""
    section = json.loads((AEROFOILS / "naca0012_cfd_delays.json").read_text())
    section["valid_alpha_deg"] = list(valid)
    section["name"] = "narrow-range-test"
    (tmp_path / "narrow.json").write_text(json.dumps(section))
    text = DEFAULT_AIRCRAFT.read_text().replace("strips = 15", "strips = 4")
    text = text.replace('"../aerofoils/naca0012_cfd_delays.json"', f'"{tmp_path / "narrow.json"}"')
    case = tmp_path / "case.toml"
    case.write_text(text.replace('"../aerofoils/', f'"{AEROFOILS}/'))
    return case


def test_alpha_leaving_the_valid_range_warns_once_per_strip_and_is_counted(tmp_path):
    """Two incidence pulses with a wing section valid on -6..5 deg only: one AlphaRangeWarning
    per wing strip that leaves it (name, time), none for the full-range tail sections, and
    summary.json counts the excursions (two per wing strip) as an independent count on the
    saved alpha does."""
    low, high = -6.0, 5.0
    case = _narrow_section_case(tmp_path, (low, high))
    schedule = tmp_path / "pulses.json"
    schedule.write_text(json.dumps({"time_s": [0, 0.2, 0.35, 0.55, 0.7, 0.9, 1.05, 1.4],
                                    "incidence_deg": [0, 0, 14, 14, 0, 0, 14, 14]}))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run_simulation(tmp_path / "out", aircraft_file=case, schedule_file=schedule, duration=1.4,
                                h=2e-3, compile=False)
    messages = [str(w.message) for w in caught if issubclass(w.category, sim.AlphaRangeWarning)]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())["alpha_range_excursions"]
    data = np.load(tmp_path / "out" / "trajectory.npz")
    alpha_deg = np.degrees(data["alpha"])
    names = [str(n) for n in data["strip_names"]]
    expected_total, expected, tail_outside = 0, {}, False
    for i, name in enumerate(names):
        outside = (alpha_deg[:, i] < low) | (alpha_deg[:, i] > high)
        if not name.startswith(("left_wing", "right_wing")):  # tails: full-range section
            tail_outside |= bool(outside.any())
            continue
        runs = int(outside[0]) + int(np.count_nonzero(np.diff(outside.astype(int)) == 1))
        if runs:
            expected[name] = (runs, int(outside.sum()), float(data["t_half"][np.argmax(outside)]))
            expected_total += runs
    assert expected and tail_outside  # the tails leave -6..5 deg too, but their section covers it
    assert all(runs == 2 for runs, _, _ in expected.values())  # two pulses: two excursions each
    assert summary["total"] == expected_total > 0
    assert set(summary["strips"]) == set(expected)
    for name, (runs, steps, first) in expected.items():
        entry = summary["strips"][name]
        assert (entry["count"], entry["steps_outside"]) == (runs, steps)
        assert entry["first_time_s"] == pytest.approx(first, abs=1e-12)
        assert entry["section"] == "narrow-range-test" and entry["valid_alpha_deg"] == [low, high]
    assert len(messages) == len(expected)  # once per strip
    for name, (_, _, first) in expected.items():
        assert sum(f"strip {name}:" in m and f"t = {first:.6g} s" in m for m in messages) == 1
    assert result.summary["alpha_range_excursions"] == summary


def test_shipped_sections_report_no_excursions(level_flight):
    ac, x0, trim = level_flight("quasistatic", 5e-3)
    schedule = ControlSchedule.from_columns({"time_s": [0, 0.1, 0.3], "throttle": [trim[0]] * 3,
                                             "elevator_deg": np.degrees([trim[1], trim[1], -0.4]).tolist(),
                                             "incidence_deg": [0, 0, 30]})
    with warnings.catch_warnings():
        warnings.simplefilter("error", sim.AlphaRangeWarning)
        tr = sim.simulate(ac, x0, schedule, 0.3)
    assert np.degrees(np.abs(tr.alpha)).max() > 20  # far from attached flow, still inside -180..180
    assert sim.alpha_range_excursions(tr, ac.strip_aerofoils) == ()


def test_cli_quiet_reports_alpha_excursions_in_one_line(tmp_path, capsys):
    """``gkflight simulate --quiet``: the per-strip AlphaRangeWarnings become one stderr line
    naming the strip count, and summary.json still counts every excursion."""
    from gkflight.cases.cli import main

    case = _narrow_section_case(tmp_path, (-6.0, 5.0))
    schedule = tmp_path / "pulse.json"
    schedule.write_text(json.dumps({"time_s": [0, 0.1, 0.25, 0.4], "incidence_deg": [0, 0, 14, 14]}))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(["simulate", "--aircraft", str(case), "--schedule", str(schedule), "--duration", "0.4",
                     "--step-ms", "2", "--quiet", "--out", str(tmp_path / "out")])
    assert code == 0
    assert not [w for w in caught if issubclass(w.category, sim.AlphaRangeWarning)]
    strips = json.loads((tmp_path / "out" / "summary.json").read_text())["alpha_range_excursions"]["strips"]
    assert strips
    lines = [line for line in capsys.readouterr().err.splitlines() if "valid range" in line]
    assert lines == [f"gkflight simulate: warning: alpha left the sections' valid range on {len(strips)} "
                     "strip(s); see alpha_range_excursions in summary.json"]


@pytest.mark.parametrize("columns, message", [
    ({"time_s": [0, 1, 2], "incidence_deg": [0, 0, 0], "incidence_rate_deg_s": [250, 250, 250]},
     r"s\.csv: column 'incidence_rate_deg_s' = 250 at t = 0 s \(row 1\) moves the wing, but 'incidence_deg' is "
     r"0 deg at every time"),
    ({"time_s": [0, 1, 2], "sweep_left_rate_deg_s": [0, 30, 0]},
     r"column 'sweep_left_rate_deg_s' = 30 at t = 1 s \(row 2\) moves the wing, but no angle column "
     r"\('sweep_deg' or 'sweep_left_deg'\) gives it"),
])
def test_rates_that_move_a_wing_the_angles_keep_still_are_an_error(tmp_path, columns, message):
    """A rate on an angle the table holds constant: the Hermite curve would leave that angle
    (to 11 deg with 250 deg/s over 0.46 s intervals) although the table never gives it."""
    path = tmp_path / "s.csv"
    path.write_text(",".join(columns) + "\n" + "\n".join(",".join(str(v) for v in row)
                                                          for row in zip(*columns.values())) + "\n")
    with pytest.raises(ValueError, match=message):
        ControlSchedule.load(path)
    # consistent rates (the angles move) load
    columns = dict(columns, **{name.replace("_rate_deg_s", "_deg"): [0, 5, 20]
                               for name in columns if name.endswith("_rate_deg_s")})
    path.write_text(",".join(columns) + "\n" + "\n".join(",".join(str(v) for v in row)
                                                          for row in zip(*columns.values())) + "\n")
    assert ControlSchedule.load(path).interpolation == "hermite"


def test_a_folder_as_schedule_is_named_a_folder(tmp_path):
    with pytest.raises(ValueError, match=f"schedule file {tmp_path} is a folder, not a JSON or CSV file"):
        ControlSchedule.load(tmp_path)


def test_a_limit_violation_at_the_start_is_reported_at_t_0():
    """The node before t = 0 holds the start's controls: the error names t = 0, not t = -h."""
    from gkflight.dynamics.aircraft import build_aircraft
    from gkflight.dynamics.schedule import check_control_limits, node_controls
    from gkflight.cases.paths import DEFAULT_AIRCRAFT
    from gkflight.dynamics.airframe import load_aircraft

    aircraft = build_aircraft(load_aircraft(DEFAULT_AIRCRAFT).with_strips(2, 1, 1), aero="quasistatic", h=1e-3)
    schedule = ControlSchedule.from_columns({"time_s": [0, 1], "throttle": [1.5, 0.5]}, "<t>")
    with pytest.raises(ValueError, match=r"<t>: throttle = 1\.5 at t = 0 s exceeds the limit \[0, 1\]"):
        check_control_limits(aircraft, node_controls(schedule, 10, 1e-3), 1e-3 * (np.arange(13) - 1), "<t>")
