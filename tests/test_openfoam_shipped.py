"""The shipped OpenFOAM study (cases/cfd/naca0012_re3e5): physics checks of the CFD and a
re-computation of the identification from the shipped files (no OpenFOAM needed)."""
import json
import math

import numpy as np
import pytest

from gkflight.cases.cfd import CFD_DIR
from gkflight.dynamics.aerofoil import AerofoilParameters
from gkflight.dynamics.pitching import loop_area
from gkflight.identification import openfoam as of
from gkflight.identification.data import read_polar_csv, read_record
from gkflight.cases.cli import main

SHIPPED = CFD_DIR / "naca0012_re3e5"


@pytest.fixture(scope="module")
def summary():
    return json.loads((SHIPPED / "summary.json").read_text())


@pytest.fixture(scope="module")
def records():
    loaded = [read_record(path) for path in sorted((SHIPPED / "records").glob("*.csv"))]
    return {record.reduced_frequency: record for record in loaded}


def test_steady_lift_slope_is_within_15_percent_of_thin_aerofoil_theory():
    polar = read_polar_csv(SHIPPED / "polar.csv")
    small = np.abs(polar.alpha_deg) <= 5.0
    assert small.sum() >= 2
    slope = np.polyfit(polar.alpha[small], polar.cl[small], 1)[0]
    assert abs(slope / (2 * math.pi) - 1) <= 0.15, slope / (2 * math.pi)


def test_dynamic_stall_at_k0175_overshoots_the_steady_maximum_with_a_clockwise_loop(records):
    polar = read_polar_csv(SHIPPED / "polar.csv")
    record = records[0.175]
    assert record.periodic and len(record) == 128
    assert record.cl.max() >= 1.15 * polar.cl.max(), (record.cl.max(), polar.cl.max())
    assert loop_area(record.alpha, record.cl) > 0.05  # positive: upstroke above downstroke


def test_records_cover_the_seed_frequencies_and_carry_their_motion(records, summary):
    assert sorted(records) == [0.175, 0.35, 0.7, 1.4]
    for k, record in records.items():
        motion = of.pitching_run(k, reynolds=summary["reynolds"], chord=summary["chord_m"], mesh="coarse").motion
        assert np.allclose(record.alpha, motion.alpha(record.time), atol=1e-9)  # alpha(t) is the motion's
        assert abs(record.airspeed - summary["airspeed_m_s"]) < 1e-12


def test_identify_transient_reproduces_the_shipped_delays_from_the_shipped_files(records, summary, tmp_path):
    """gkflight identify-transient on the shipped records (sidecars) with the shipped section
    refits the summary's t1, t2: the files alone carry everything the identification needs."""
    params = AerofoilParameters.load_json(SHIPPED / "aerofoil.json")
    assert tuple(params.valid_alpha_deg) == (min(s["alpha_deg"] for s in summary["steady"]),
                                             max(s["alpha_deg"] for s in summary["steady"]))
    assert abs(params.t1 - summary["t1"]) < 1e-9 and abs(params.t2 - summary["t2"]) < 1e-9
    files = sorted((SHIPPED / "records").glob("*.csv"))
    fit_files = [str(f) for f in files if read_record(f).reduced_frequency <= 0.70 + 1e-12]
    scored = [str(f) for f in files if read_record(f).reduced_frequency > 0.70 + 1e-12]
    assert main(["identify-transient", "--records", *fit_files, "--validate", *scored, "--aerofoil",
                 str(SHIPPED / "aerofoil.json"), "--target", "lift", "--quiet", "--out", str(tmp_path / "d")]) == 0
    fit = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert abs(fit["t1"] - summary["t1"]) < 1e-4 * summary["t1"]
    assert abs(fit["t2"] - summary["t2"]) < 1e-4 * max(summary["t2"], 1.0)
    # the model's breakdown: at k = 1.40 the GK error is a larger share of the loop than at 0.175
    rms = {row["k"]: row["rms_gk"] for row in fit["records"]}
    k_low, k_high = min(rms, key=lambda k: abs(k - 0.175)), min(rms, key=lambda k: abs(k - 1.4))
    assert rms[k_high] / np.ptp(records[1.4].cl) > rms[k_low] / np.ptp(records[0.175].cl)
