"""End-to-end: ``gkflight loops`` on a reduced size writes its summary, figures and arrays."""
import json

import numpy as np

from cases.cli import main


def test_loops_study_writes_outputs(tmp_path):
    out = tmp_path / "loops"
    code = main(["loops", "--out", str(out), "--quiet", "--k", "0.05", "0.35", "--cycles", "3",
                 "--steps-per-cycle", "400"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [loop["k"] for loop in summary["loops"]] == [0.05, 0.35]
    slow, fast = summary["loops"]
    assert fast["cl_max"] > slow["cl_max"] > 0  # dynamic overshoot grows with k in deep stall
    assert fast["stall_delay_deg"] > slow["stall_delay_deg"]
    for name in ("loops.png", "p0.png", "components.png"):
        assert (out / name).stat().st_size > 10_000
    arrays = np.load(out / "loops.npz")
    assert arrays["k0p35_cl"].shape == (401,)


def test_loops_reports_bad_aerofoil_file(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"lift": 1}')
    assert main(["loops", "--out", str(tmp_path / "o"), "--aerofoil", str(bad), "--quiet"]) == 1
    assert "bad.json" in capsys.readouterr().err
