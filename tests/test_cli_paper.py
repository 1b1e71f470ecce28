"""End-to-end: ``gkflight paper`` on a reduced size runs the whole chain and writes every stage."""
import json

from gkflight.cases.cli import main


def test_paper_chain_on_reduced_size(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--quiet", "--duration", "0.6", "--steps-per-cycle", "300"]) == 0
    assert capsys.readouterr().out == ""  # --quiet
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
    # the cobra stages: the quasistatic design, and it flown with GK (the seed's comparison)
    flown = summary["cobra_comparison"]["flights"]["quasistatic_design"]
    assert set(flown) >= {"gk", "quasistatic"} and flown["gk"]["failed"] is None
    assert (out / "cobra_gk" / "gk_vs_quasistatic.png").is_file()


def test_paper_interrupted_keeps_the_finished_stages(tmp_path, capsys, monkeypatch):
    """Ctrl-C during the flight stage: exit 130; the identification and loops stages are kept,
    the top summary and manifest say "interrupted", and no flight folder pretends to exist."""
    from gkflight.cases.studies import simulate

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate, "run_simulation", interrupt)
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--quiet", "--duration", "0.2", "--steps-per-cycle", "100"]) == 130
    assert "gkflight paper: error: interrupted" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary == {"study": "paper", "interrupted": True, "error": "interrupted"}
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    listed = {entry["path"] for entry in manifest["files"]}
    for stage in ("identify", "identify_transient", "loops"):
        assert f"{stage}/summary.json" in listed and (out / stage / "summary.json").is_file()
    assert not any(name.startswith("simulate") for name in listed)
    assert sorted(p.name for p in out.iterdir()) == ["identify", "identify_transient", "loops", "manifest.json",
                                                      "summary.json"]
