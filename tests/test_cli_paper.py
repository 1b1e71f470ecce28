"""End-to-end: ``gkflight paper`` on a reduced size runs the whole chain and writes every stage."""
import json

from gkflight.cases.cli import main


def test_paper_chain_on_reduced_size(tmp_path):
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--quiet", "--duration", "0.6", "--steps-per-cycle", "300"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # identification meets the accuracy on the shipped polar, delays are positive
    assert summary["quasistatic_fit"]["rms"]["lift"] <= 0.10  # drag-constrained fit (docs/identification.md)
    assert summary["delays"]["t1"] > 0 and summary["delays"]["t2"] > 0
    assert [loop["k"] for loop in summary["loops"]] == [0.175, 0.35, 0.7, 1.4]
    assert summary["flight"]["gk"]["max_pitch_deg"] > summary["flight"]["gk"]["min_pitch_deg"]
    assert 0 < summary["validity"]["k99_optimistic"] <= summary["validity"]["k99_conservative"]
    for stage in ("identify", "identify_transient", "loops", "simulate_gk", "simulate_quasistatic", "stability"):
        assert (out / stage / "summary.json").is_file(), stage
    assert (out / "gk_vs_quasistatic.png").stat().st_size > 10_000
    assert {m["name"] for m in summary["stability"]["modes"]} >= {"short period", "phugoid", "Dutch roll"}
