"""Flight condition and argument ranges (issue 8, item 5).

Before: ``--speed -15`` "trimmed" with throttle -0.12 and flew backwards, ``--speed 0`` ended in
a numpy reshape message, and a failed trim silently started "untrimmed, wings level, pitch 0".
Now every physical argument is range-checked with a message naming the option (nothing is
created), a trim needing a control outside its limits is an error, and the untrimmed start
is an explicit ``--untrimmed``.
"""
import json
import re

import pytest

from gkflight.cases.cli import main
from gkflight.cases.paths import CASES_DIR as CASES
from gkflight.cases.studies.simulate import run_simulation

BAD_ARGUMENTS = [
    ("simulate", "--speed", "-15", "must be > 0 m/s, got -15"),
    ("simulate", "--speed", "0", "must be > 0 m/s, got 0"),
    ("simulate", "--speed", "nan", "must be a finite number, got nan"),
    ("simulate", "--duration", "0", "must be > 0 s, got 0"),
    ("simulate", "--duration", "inf", "must be a finite number, got inf"),
    ("simulate", "--step-ms", "-1", "must be > 0 ms, got -1"),
    ("simulate", "--step-ms", "5000", "must be <= 1000 ms, got 5000"),
    ("simulate", "--gravity", "-9.81", "must be >= 0 m/s^2, got -9.81"),
    ("loops", "--k", "-0.35", "must be > 0, got -0.35"),
    ("loops", "--k", "0", "must be > 0, got 0"),
    ("loops", "--alpha-mean-deg", "400", "must be <= 180 deg, got 400"),
    ("loops", "--alpha-amplitude-deg", "-10", "must be >= 0 deg, got -10"),
    ("loops", "--chord", "0", "must be > 0 m, got 0"),
    ("loops", "--airspeed", "-15", "must be > 0 m/s, got -15"),
    ("loops", "--cycles", "0", "must be >= 1, got 0"),
    ("loops", "--steps-per-cycle", "4", "must be >= 8, got 4"),
    ("paper", "--duration", "-3", "must be > 0 s, got -3"),
    ("paper", "--steps-per-cycle", "2.5", "must be an integer, got '2.5'"),
    ("identify", "--smoothing-deg", "-1", "must be >= 0 deg, got -1"),
    ("identify", "--max-iter", "0", "must be >= 1, got 0"),
    ("identify-transient", "--max-iter", "-5", "must be >= 1, got -5"),
]


@pytest.mark.parametrize("study, option, value, message", BAD_ARGUMENTS)
def test_out_of_range_argument_names_the_option(tmp_path, capsys, study, option, value, message):
    out = tmp_path / "out"
    assert main([study, "--out", str(out), "--quiet", option, value]) == 1
    assert f"gkflight {study}: error: argument {option}: {message}" in capsys.readouterr().err
    assert not out.exists()


def test_python_api_checks_the_same_ranges():
    with pytest.raises(ValueError, match=r"^speed: must be > 0 m/s, got -15$"):
        run_simulation(speed=-15.0)
    with pytest.raises(ValueError, match=r"^duration: must be > 0 s, got 0$"):
        run_simulation(duration=0.0)


@pytest.fixture(scope="module")
def small_case(tmp_path_factory):
    """The default aircraft with 4 strips per wing (fast to build)."""
    text = (CASES / "aircraft" / "default.toml").read_text().replace("strips = 15", "strips = 4")
    path = tmp_path_factory.mktemp("case") / "case.toml"
    path.write_text(text.replace('"../aerofoils/', f'"{CASES / "aerofoils"}/'))
    return path


def test_trim_outside_the_throttle_limit_is_an_error(tmp_path, capsys, small_case):
    """At 30 m/s the propeller (T = throttle T_max (1 - V / V_zero)) is past its zero-thrust speed
    (28 m/s) and level flight would need a negative throttle (formerly flown): the trim (bounded
    by the limits, gkflight.ocp.trim) ends at the throttle's lower limit, an error naming the
    control, its limit and the solver status, no folder."""
    out = tmp_path / "out"
    code = main(["simulate", "--out", str(out), "--aircraft", str(small_case), "--speed", "30",
                 "--duration", "0.1", "--no-compile", "--quiet"])
    assert code == 1
    error = capsys.readouterr().err
    assert error.startswith("gkflight simulate: error: level-flight trim at 30 m/s")
    assert re.search(r"controls at their limits: throttle = 0 \(lower limit\); .*ipopt", error), error
    assert "--untrimmed" in error
    assert not out.exists()


def test_failed_trim_is_an_error_unless_untrimmed(tmp_path, capsys, small_case):
    """At 5 m/s there is no steady level flight (the trim's Newton fails): formerly a silent
    untrimmed start, now an error; --untrimmed asks for that start explicitly and says so."""
    out = tmp_path / "out"
    argv = ["simulate", "--out", str(out), "--aircraft", str(small_case), "--speed", "5",
            "--duration", "0.1", "--step-ms", "2", "--no-compile", "--quiet"]
    assert main(argv) == 1
    error = capsys.readouterr().err
    assert "level-flight trim at 5 m/s" in error and "no trim at 5 m/s" in error and "ipopt" in error
    assert "--untrimmed" in error and not out.exists()
    assert main(argv + ["--untrimmed"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["start"] == "untrimmed, wings level, pitch 0" and summary["initial_speed_m_s"] == 5
    assert summary["level_flight_controls"]["pitch_deg"] == 0.0 and summary["steps"] == 50


def test_library_errors_name_python_arguments_and_the_cli_its_flags(tmp_path, capsys, small_case):
    """A Python caller is told the Python argument (untrimmed=True, out_dir, overwrite=True), not a
    CLI flag; the CLI prints the same errors with its flags (cli.ARGUMENT_FLAGS)."""
    options = dict(aircraft_file=str(small_case), speed=5.0, duration=0.1, h=2e-3, compile=False)
    with pytest.raises(ValueError, match=r"pass untrimmed=True to start untrimmed") as error:
        run_simulation(**options)
    assert "--untrimmed" not in str(error.value)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me\n")
    with pytest.raises(ValueError, match=r"choose another out_dir or pass overwrite=True to replace them") as error:
        run_simulation(out_dir=foreign, **options)
    assert "--out" not in str(error.value) and "--overwrite" not in str(error.value)
    assert main(["simulate", "--out", str(foreign), "--aircraft", str(small_case), "--quiet"]) == 1
    assert "choose another --out or pass --overwrite to replace them" in capsys.readouterr().err
    assert (foreign / "notes.txt").read_text() == "keep me\n"


@pytest.mark.parametrize("strips, message", [(["0", "2", "2"], "strips of the wing must be a whole number in 1..1000, got 0"),
                                             (["4", "2", "1001"], "strips of the vertical tail must be a whole number "
                                                                   "in 1..1000, got 1001")])
def test_design_strip_counts_out_of_range_are_errors_before_any_output(tmp_path, capsys, strips, message):
    """``gkflight cobra --strips`` (and ``AircraftConfig.with_strips`` under it, as ``gkflight design
    --strips``): a strip count outside a case file's 1..1000 is an error naming the surface, and
    nothing is created (before, with_strips took 0 strips silently)."""
    from gkflight.dynamics.airframe import load_aircraft
    out = tmp_path / "out"
    assert main(["cobra", "--out", str(out), "--quiet", "--strips", *strips]) == 1
    assert message in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(ValueError, match="strips of the horizontal tail must be a whole number"):
        load_aircraft(CASES / "aircraft" / "default.toml").with_strips(4, 2.5, 2)

