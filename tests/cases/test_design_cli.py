"""``gkflight design`` (cases/studies/design.py) on the reduced aircraft: the perch spec from the
trim rollout converges, meets its events and path constraints on the OCP, replays at its step to
round-off, writes the design files (summary.json with ``optima``, the schedule ``gkflight
simulate`` flies, the solver log in the run folder); a warm start from its own solution
converges at once; bad specs and options exit 1 naming the key or the flag."""
import json

import numpy as np
import pytest

from gkflight.cases.cli import main
from gkflight.cases.paths import CASES_DIR
from tests.helpers.cobra import reduced_case_file

PERCH = CASES_DIR / "manoeuvres" / "perch.toml"


@pytest.fixture(scope="module")
def perch_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("design")
    case = reduced_case_file(folder)
    out = folder / "perch"
    assert main(["design", str(PERCH), "--aircraft", str(case), "--starts", "rollout", "--out", str(out)]) == 0
    return case, out, json.loads((out / "summary.json").read_text())


def test_perch_design_meets_its_spec_on_the_ocp(perch_run):
    _, out, summary = perch_run
    assert summary["converged"] and summary["solver_status"] == "Solve_Succeeded"
    assert [o["start"] for o in summary["optima"]] == ["trim rollout, exact Hessian"]
    assert summary["optima"][0]["objective"] == pytest.approx(summary["objective"], rel=1e-12)
    assert summary["best_start"] == "trim rollout, exact Hessian"
    for event in summary["events"]:
        assert event["met"], event
    path = summary["path"]
    assert path["load_factor_max"] <= 8.0 + 1e-6
    assert max(path["hinge_force_max_n"]) <= 80.0 + 1e-6
    assert path["altitude_min_m"] >= 97.0 - 1e-6
    joints = summary["actuators"]["joints"]           # the design's own report, beside its path peaks
    for name, report in joints.items():
        assert report["peak_torque_n_m"] == pytest.approx(path["joint_torque_max_n_m"][name], rel=1e-12)
        assert report["peak_power_w"] == pytest.approx(path["joint_power_max_w"][name], rel=1e-12)
    assert summary["actuators"]["energy_j"] > 0 and len(joints) == 6
    assert summary["resimulation_error"]["ocp_h"] <= 1e-8
    for name in ("solution.npz", "schedule.csv", "trajectory.npz", "trajectory_1ms.npz", "side_view.png"):
        assert (out / name).exists(), name
    assert "Ipopt" in (out / "solver.log").read_text()


def test_gkflight_simulate_flies_the_designed_schedule_to_the_perch(perch_run, tmp_path):
    case, out, summary = perch_run
    fly = tmp_path / "fly"
    assert main(["simulate", "--aero", "quasistatic", "--aircraft", str(case), "--schedule", str(out / "schedule.csv"),
                 "--duration", "1.5", "--step-ms", "10", "--speed", "12", "--out", str(fly), "--quiet"]) == 0
    flown = np.load(fly / "trajectory.npz")
    ocp = np.load(out / "trajectory.npz")
    np.testing.assert_allclose(flown["r"][-1], ocp["r"][-1], rtol=0, atol=1e-6)


def test_a_warm_start_from_the_design_converges_at_once(perch_run, tmp_path):
    case, out, summary = perch_run
    again = tmp_path / "again"
    assert main(["design", str(PERCH), "--aircraft", str(case), "--starts", "warm", "--warm-start",
                 str(out / "solution.npz"), "--out", str(again), "--quiet"]) == 0
    rerun = json.loads((again / "summary.json").read_text())
    assert rerun["optima"][0]["start"] == "previous design solution.npz"
    assert rerun["objective"] == pytest.approx(summary["objective"], rel=1e-6)
    assert rerun["optima"][0]["iterations"] <= 10


@pytest.mark.parametrize("change, message", [
    (lambda text: text.replace("[time]", "[time]\ncolour = 1"), "time.colour: unknown key"),
    (lambda text: text.replace("time_s = 1.5", "time_s = 1.6", 1), "events[0].time_s: 1.6 s is outside the horizon"),
    (lambda text: text.replace('quantity = "speed"', 'quantity = "sped"'), "events[2].quantity: unknown quantity"),
])
def test_a_bad_spec_exits_1_naming_the_key(change, message, tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(change(PERCH.read_text()))
    assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    assert message in capsys.readouterr().err


def test_warm_starts_alone_need_a_file(tmp_path, capsys):
    assert main(["design", str(PERCH), "--starts", "warm", "--out", str(tmp_path / "out"), "--quiet"]) == 1
    assert "--starts warm needs --warm-start FILE" in capsys.readouterr().err


def test_a_strip_chain_needs_a_warm_start_and_strip_triples(tmp_path, capsys):
    assert main(["design", str(PERCH), "--aero", "gk", "--strip-chain", "4,2,2", "--out", str(tmp_path / "out"),
                 "--quiet"]) == 1
    assert "--strip-chain needs --warm-start FILE" in capsys.readouterr().err
    assert main(["design", str(PERCH), "--strip-chain", "4,2", "--out", str(tmp_path / "out2")]) == 1
    assert "expected WING,TAIL,FIN strip counts (positive integers), got '4,2'" in capsys.readouterr().err
