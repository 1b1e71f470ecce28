"""``gk_drive`` in the studies: ``gkflight loops --gk-drive`` and ``gkflight identify-transient
--gk-drive`` override the aerofoil file's drive and record it; bad values are named.

* The loops study with a lagged-angle drive moves only the circulatory lag: at k = 1.40 (t2 = 3)
  the Taylor drive reads p0 at alpha - tau2 alpha_dot (down to 15 - 10 sqrt(1 + 4.2^2) = -28 deg,
  deep stall in p0), the lagged drives within 5..25 deg, so their mean p is higher.
* identify-transient --gk-drive recovers known delays of the drive from loops made with it.
"""
import json

import numpy as np
import pytest

from gkflight.cases.cli import main
from gkflight.cases.studies.loops import run_loops
from gkflight.dynamics.aerofoil import thin_symmetric_section
from gkflight.dynamics.pitching import PitchingMotion, simulate_pitching

SECTION = thin_symmetric_section().replace(t1=2.0, t2=3.0, clip_p0=True)


def test_loops_with_a_lagged_drive_keep_p0_out_of_the_taylor_drives_deep_stall():
    options = dict(cycles=3, steps_per_cycle=256)
    runs = {drive: run_loops(SECTION, [1.4], gk_drive=drive, **options) for drive in ("taylor", "lag", "pade")}
    assert {drive: r.parameters.gk_drive for drive, r in runs.items()} == {d: d for d in runs}
    mean_p = {drive: float(np.mean(r.histories[0].p)) for drive, r in runs.items()}
    assert mean_p["lag"] > mean_p["taylor"] + 0.05 and mean_p["pade"] > mean_p["taylor"] + 0.05, mean_p
    # the file's drive is the default, and the argument overrides it
    assert run_loops(SECTION.replace(gk_drive="pade"), [1.4], **options).parameters.gk_drive == "pade"
    with pytest.raises(ValueError, match=r"gk_drive must be one of 'taylor', 'lag', 'pade' or None, got 'padé'"):
        run_loops(SECTION, [1.4], gk_drive="padé")


def test_loops_cli_gk_drive_flag(tmp_path, capsys):
    path = SECTION.save_json(tmp_path / "section.json")
    common = ["--k", "1.4", "--cycles", "3", "--steps-per-cycle", "128", "--quiet", "--aerofoil", str(path)]
    assert main(["loops", "--out", str(tmp_path / "lag"), *common, "--gk-drive", "lag"]) == 0
    assert json.loads((tmp_path / "lag" / "summary.json").read_text())["gk_drive"] == "lag"
    assert main(["loops", "--out", str(tmp_path / "bad"), *common, "--gk-drive", "lagged"]) == 1
    assert "argument --gk-drive: invalid choice: 'lagged'" in capsys.readouterr().err


def _record(section, k, tmp_path):
    """A periodic c_l record of ``section`` at k (128 samples of the last loop), with its sidecar."""
    motion = PitchingMotion(15.0, 10.0, k, chord=0.25, airspeed=15.0)
    history = simulate_pitching(section, motion, cycles=40, steps_per_cycle=4096)
    sample = slice(0, 4096, 32)
    stem = tmp_path / f"k{round(1000 * k):04d}"
    phase = motion.angular_frequency * history.time[sample]
    lines = ["phase_rad,alpha_deg,cl"] + [f"{float(t)!r},{float(a)!r},{float(c)!r}" for t, a, c in
                                          zip(phase, history.alpha_deg[sample], history.cl[sample])]
    stem.with_suffix(".csv").write_text("\n".join(lines) + "\n")
    meta = {"semichord_m": 0.125, "airspeed_m_s": 15.0, "reynolds": 2.5e5, "section": "thin symmetric",
            "motion": {"kind": "sinusoid", "alpha_mean_deg": 15.0, "alpha_amplitude_deg": 10.0, "reduced_frequency": k},
            "source": "synthetic: the GK loops of the test's section"}
    stem.with_suffix(".meta.json").write_text(json.dumps(meta))
    return stem.with_suffix(".csv")


def test_identify_transient_cli_recovers_the_delays_of_a_lagged_drive(tmp_path):
    truth = SECTION.replace(gk_drive="pade", t1=3.0, t2=4.0)
    records = [str(_record(truth, k, tmp_path)) for k in (0.1, 0.3)]
    aerofoil = SECTION.save_json(tmp_path / "taylor.json")
    args = ["identify-transient", "--out", str(tmp_path / "fit"), "--quiet", "--records", *records, "--validate",
            "--aerofoil", str(aerofoil), "--target", "lift", "--gk-drive", "pade"]
    assert main(args) == 0
    summary = json.loads((tmp_path / "fit" / "summary.json").read_text())
    assert summary["gk_drive"] == "pade"
    assert (summary["t1"], summary["t2"]) == pytest.approx((3.0, 4.0), rel=2e-3), summary
    assert json.loads((tmp_path / "fit" / "aerofoil.json").read_text())["gk_drive"] == "pade"
