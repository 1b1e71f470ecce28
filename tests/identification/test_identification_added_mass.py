"""Transient identification with added mass: recovery of known delays from synthetic loops whose
loads include Theodorsen's non-circulatory term, and ``identify-transient --added-mass``.

The synthetic records are built here independently of identification.transient: the lag by
dynamics.pitching.simulate_lag on a grid 8x finer than the samples, the apparent-mass normal force
of a plate pitching about its quarter chord written out, c_n,nc = pi b / U^2 (U cos(a) a' + b a'' / 2) cos(a).
"""
import json
import math

import numpy as np
import pytest

from gkflight.cases.cli import main
from gkflight.dynamics.aerofoil import AerofoilParameters, coefficients, thin_symmetric_section
from gkflight.dynamics.pitching import PitchingMotion, simulate_lag
from gkflight.identification.data import TimeHistory, read_record, write_record_metadata
from gkflight.identification.transient import SectionModel, fit_delays

TRUTH = thin_symmetric_section().replace(t1=2.0, t2=4.0)
CHORD, AIRSPEED = 0.25, 18.0
SAMPLES, SUBSTEPS, CYCLES = 128, 8, 4


def synthetic_loop(k, added_mass=True, noise=0.02, seed=0):
    """(time, alpha, c_n, c_t) of the last of CYCLES cycles of 15 +- 10 deg at k, sampled SAMPLES times."""
    motion = PitchingMotion(15.0, 10.0, k, chord=CHORD, airspeed=AIRSPEED)
    fine = np.arange(CYCLES * SAMPLES * SUBSTEPS + 1) * motion.period / (SAMPLES * SUBSTEPS)
    mid = 0.5 * (fine[1:] + fine[:-1])
    p = simulate_lag(TRUTH, fine, motion.alpha(mid), motion.alpha_rate(mid), AIRSPEED, motion.semichord)
    keep = slice((CYCLES - 1) * SAMPLES * SUBSTEPS, CYCLES * SAMPLES * SUBSTEPS, SUBSTEPS)
    time = fine[keep] - fine[keep][0]
    alpha, rate = motion.alpha(time), motion.alpha_rate(time)
    acceleration = -motion.angular_frequency ** 2 * (alpha - math.radians(15.0))
    cl, cd, _ = coefficients(alpha, p[keep], TRUTH)
    cn, ct = cl * np.cos(alpha) + cd * np.sin(alpha), cl * np.sin(alpha) - cd * np.cos(alpha)
    if added_mass:
        b = motion.semichord
        normal = AIRSPEED * np.cos(alpha) * rate + 0.5 * b * acceleration
        cn = cn + math.pi * b / AIRSPEED ** 2 * normal * np.cos(alpha)
    cn = cn + noise * np.max(np.abs(cn)) * np.random.default_rng(seed).standard_normal(cn.shape)
    return motion, time, alpha, cn, ct


def synthetic_record(k, seed=0):
    motion, time, alpha, cn, ct = synthetic_loop(k, seed=seed)
    cl = cn * np.cos(alpha) + ct * np.sin(alpha)
    return TimeHistory(time=time, alpha=alpha, cl=cl, cd=cn * np.sin(alpha) - ct * np.cos(alpha), cn=cn, ct=ct,
                       frequency_hz=1.0 / motion.period, reduced_frequency=k, semichord=motion.semichord,
                       airspeed=AIRSPEED, periodic=True, source=f"synthetic_added_mass_k{k}")


@pytest.fixture(scope="module")
def records():
    return [synthetic_record(k, seed=i) for i, k in enumerate((0.3, 0.5, 0.7))]


def test_delays_are_recovered_with_added_mass_and_missed_without(records):
    """Within 5 % with the non-circulatory term in the model; without it the fit absorbs that
    term into t1, t2 and misses one of them by more than 5 % (the tolerance can fail)."""
    start = SectionModel(TRUTH.replace(t1=1.4, t2=5.2), added_mass=True)
    fit = fit_delays(records, start, initial=(1.4, 5.2))
    assert fit.success, fit.message
    assert fit.t1 == pytest.approx(TRUTH.t1, rel=0.05) and fit.t2 == pytest.approx(TRUTH.t2, rel=0.05)
    assert fit.parameters.added_mass and fit.summary()["added_mass"] is True
    without = fit_delays(records, SectionModel(TRUTH), initial=(1.4, 5.2))
    assert without.success, without.message
    errors = (abs(without.t1 / TRUTH.t1 - 1), abs(without.t2 / TRUTH.t2 - 1))
    assert max(errors) > 0.05, (without.t1, without.t2)
    # the model with added mass explains the loops to the noise; without, it cannot
    assert max(s.rms_gk for s in fit.scores) < 0.75 * min(s.rms_gk for s in without.scores)


def test_identify_transient_added_mass_writes_it_into_the_aerofoil_file(tmp_path):
    """``--added-mass`` on generic records (phase_rad CSV + sidecar): the delays are recovered and
    aerofoil.json carries ``"added_mass": true`` (and reads back so)."""
    files = []
    for i, k in enumerate((0.3, 0.7)):
        motion, time, alpha, cn, ct = synthetic_loop(k, seed=10 + i)
        path = tmp_path / f"synthetic_k{k}.csv"
        phase = 2 * math.pi * time / motion.period
        np.savetxt(path, np.column_stack([phase, np.degrees(alpha), cn, ct]), delimiter=",",
                   header="phase_rad,alpha_deg,cn,ct", comments="", fmt="%.12g")
        write_record_metadata(path, semichord_m=motion.semichord, airspeed_m_s=AIRSPEED, motion=motion,
                              source="GK model with added mass")
        files.append(str(path))
    assert read_record(files[0]).periodic
    aerofoil = TRUTH.replace(t1=1.4, t2=5.2).save_json(tmp_path / "section.json")
    out = tmp_path / "out"
    assert main(["identify-transient", "--out", str(out), "--quiet", "--records", *files, "--validate",
                 "--aerofoil", str(aerofoil), "--added-mass"]) == 0
    fitted = AerofoilParameters.load_json(out / "aerofoil.json")
    assert fitted.added_mass is True
    assert fitted.t1 == pytest.approx(TRUTH.t1, rel=0.05) and fitted.t2 == pytest.approx(TRUTH.t2, rel=0.05)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["added_mass"] is True and summary["section_parameters"]["added_mass"] is True
