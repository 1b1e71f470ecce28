"""End-to-end CLI runs of the identification studies (shipped defaults)."""
import json

from cases.cli import main
from dynamics.aerofoil import AerofoilParameters


def test_identify_cli(tmp_path):
    assert main(["identify", "--out", str(tmp_path), "--quiet"]) == 0
    for name in ("aerofoil.json", "summary.json", "quasistatic_fit.png", "direct_p.png", "polar_fit.csv"):
        assert (tmp_path / name).is_file(), name
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["rms"]) == {"lift", "drag", "moment"} and set(summary["max_error"]) == set(summary["rms"])
    AerofoilParameters.load_json(tmp_path / "aerofoil.json")


def test_identify_transient_cli(tmp_path):
    data = "cases/data/transient/glasgow_naca0012_"
    args = ["identify-transient", "--out", str(tmp_path), "--quiet", "--records", data + "11012332.csv",
            data + "11012702.csv", "--validate", data + "11012672.csv", "--aerofoil", "cases/aerofoils/naca0012.json"]
    assert main(args) == 0
    for name in ("summary.json", "aerofoil.json", "loops.png", "error_vs_k.png", "loops.csv"):
        assert (tmp_path / name).is_file(), name
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["t1"] > 0 and summary["t2"] >= 0 and len(summary["t1_interval_95"]) == 2
    assert set(summary["rms"]) == {"glasgow_naca0012_11012332", "glasgow_naca0012_11012702", "glasgow_naca0012_11012672"}
