"""Apparent-mass loads (dynamics/added_mass.py): Theodorsen's non-circulatory terms.

* Pure plunge h = h0 sin(w t): c_l,nc = -pi b w^2 h0 sin(w t) / U^2 exactly, numpy and CasADi.
* The quarter-chord moment equals Theodorsen's moment about the pivot transferred to c/4, and
  one motion described about two pivots gives the same loads.
* A section pitching in a steady stream takes the plunge the aircraft's step takes:
  h_ddot + U alpha_dot is the rate of change of w = U sin(alpha).
* ``added_mass`` of an aerofoil file: absent when false (files unchanged), read back when true.
* GK + added mass against the shipped CFD loops (NACA 0012, 15 +- 10 deg, Re 3e5, section
  naca0012_cfd_delays.json), scored with the loops study: the target (c_l RMS <= 0.45 at
  k = 1.40, k <= 0.70 no worse than GK alone) is met with the (1,1) Pade drive of the delayed angle
  (``gk_drive = "pade"``) and the delays refitted with added mass on k <= 0.70 (k = 1.40 unseen),
  the shipped naca0012_cfd_delays_pade_added_mass.json; the Taylor drive (GK's) and the (0,1) lag
  drive, refitted alike, miss it (strict xfails that record by how much), and the improvements
  that do hold are asserted.
"""
import math

import casadi as ca
import numpy as np
import pytest

from gkflight.cases.cfd import CFD_DIR
from gkflight.cases.studies.loops import run_loops
from gkflight.dynamics.added_mass import (QUARTER_CHORD_PIVOT, apparent_mass_per_span, noncirculatory_coefficients,
                                          noncirculatory_lift, noncirculatory_moment, pitching_coefficients,
                                          pitching_plunge_acceleration)
from gkflight.dynamics.aerofoil import GK_DRIVES, AerofoilParameters, thin_symmetric_section
from gkflight.identification.data import read_record
from gkflight.identification.transient import SectionModel, fit_delays

SHIPPED = CFD_DIR / "naca0012_re3e5"


def test_pure_plunge_gives_the_analytic_lift_exactly():
    b, speed, h0, omega = 0.125, 18.0, 0.03, 2 * math.pi * 7.0
    t = np.linspace(0.0, 0.5, 101)
    h_ddot = -omega ** 2 * h0 * np.sin(omega * t)
    expected = -math.pi * b * omega ** 2 * h0 * np.sin(omega * t) / speed ** 2
    np.testing.assert_allclose(noncirculatory_lift(h_ddot, 0.0, 0.0, speed, b), expected, rtol=1e-14, atol=1e-16)
    x = ca.SX.sym("h_ddot")
    symbolic = ca.Function("cl", [x], [noncirculatory_lift(x, 0.0, 0.0, speed, b)])
    np.testing.assert_allclose(np.asarray(symbolic(h_ddot[7])).item(), expected[7], rtol=1e-14)
    # the dimensional lift of a plunging plate is the apparent mass times the acceleration
    rho = 1.2
    lift = noncirculatory_lift(h_ddot, 0.0, 0.0, speed, b) * 0.5 * rho * speed ** 2 * 2 * b
    np.testing.assert_allclose(lift, apparent_mass_per_span(rho, b) * h_ddot, rtol=1e-14, atol=1e-16)


@pytest.mark.parametrize("pivot", [-0.5, 0.0, 0.3])
def test_quarter_chord_moment_is_theodorsens_pivot_moment_transferred(pivot):
    """Theodorsen: M_a = -pi rho b^2 (-a b h'' + U b (1/2 - a) a' + b^2 (1/8 + a^2) a''); about c/4
    (a b + b/2 ahead of the pivot) M_c/4 = M_a - b (a + 1/2) L."""
    rho, b, speed = 1.2, 0.125, 18.0
    h_ddot, alpha_dot, alpha_ddot = 3.1, -2.2, 150.0
    q_c = 0.5 * rho * speed ** 2 * 2 * b
    lift = noncirculatory_lift(h_ddot, alpha_dot, alpha_ddot, speed, b, pivot) * q_c
    m_pivot = -math.pi * rho * b ** 2 * (-pivot * b * h_ddot + speed * b * (0.5 - pivot) * alpha_dot
                                         + b ** 2 * (0.125 + pivot ** 2) * alpha_ddot)
    moment = noncirculatory_moment(h_ddot, alpha_dot, alpha_ddot, speed, b, pivot) * q_c * 2 * b
    assert moment == pytest.approx(m_pivot - b * (pivot + 0.5) * lift, rel=1e-13)


def test_one_motion_about_two_pivots_gives_the_same_loads():
    """Plunge (down) of the pivot at a b: h_a = h_c4 + (a + 1/2) b alpha, so the same plate
    motion written about the quarter chord and about a = 0.3 gives the same c_l and c_m."""
    b, speed = 0.125, 18.0
    h_ddot_c4, alpha_dot, alpha_ddot = -4.0, 1.5, -90.0
    a = 0.3
    about_c4 = noncirculatory_coefficients(h_ddot_c4, alpha_dot, alpha_ddot, speed, b)
    about_a = noncirculatory_coefficients(h_ddot_c4 + (a + 0.5) * b * alpha_ddot, alpha_dot, alpha_ddot, speed, b, a)
    np.testing.assert_allclose(about_a, about_c4, rtol=1e-13)
    assert QUARTER_CHORD_PIVOT == -0.5


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="airspeed must be > 0"):
        noncirculatory_lift(1.0, 0.0, 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="semichord must be > 0"):
        noncirculatory_moment(1.0, 0.0, 0.0, 10.0, -0.1)
    with pytest.raises(ValueError, match="pivot must be finite"):
        noncirculatory_lift(1.0, 0.0, 0.0, 10.0, 0.1, float("nan"))


def test_pitching_section_plunge_makes_the_rate_of_change_of_the_normal_stream():
    """h_ddot + U alpha_dot = d/dt (U sin alpha) (the aircraft's h_ddot = w_dot - U alpha_dot), by
    central differences of a pitching history; to first order in alpha the plunge vanishes."""
    speed, omega = 18.0, 60.0
    t = np.linspace(0.0, 0.2, 4001)
    alpha = np.radians(15.0 + 10.0 * np.sin(omega * t))
    rate = np.radians(10.0) * omega * np.cos(omega * t)
    w_dot = np.gradient(speed * np.sin(alpha), t)
    inner = slice(1, -1)
    np.testing.assert_allclose((pitching_plunge_acceleration(alpha, rate, speed) + speed * rate)[inner],
                               w_dot[inner], rtol=0, atol=2e-4 * np.max(np.abs(w_dot)))
    assert abs(pitching_plunge_acceleration(1e-4, 2.0, speed)) < 1e-7 * speed * 2.0
    alpha_ddot = 5.0
    cl, cm = pitching_coefficients(0.3, 2.0, alpha_ddot, speed, 0.125)
    h_ddot = speed * (math.cos(0.3) - 1.0) * 2.0
    assert (cl, cm) == pytest.approx(noncirculatory_coefficients(h_ddot, 2.0, alpha_ddot, speed, 0.125), rel=1e-14)


def test_aerofoil_files_carry_added_mass_only_when_true(tmp_path):
    section = thin_symmetric_section()
    assert "added_mass" not in section.to_dict() and not section.added_mass
    path = section.replace(added_mass=True).save_json(tmp_path / "with.json")
    assert AerofoilParameters.load_json(path).added_mass is True
    data = section.to_dict() | {"added_mass": "yes"}
    with pytest.raises(ValueError, match="bad.json: AerofoilParameters.added_mass must be true or false, got 'yes'"):
        AerofoilParameters.from_dict(data, source="bad.json")


SECTION_FILE = SHIPPED / "naca0012_cfd_delays.json"
#: The shipped section of the target: the (1,1) Pade drive with added mass, delays refitted on k <= 0.70.
PADE_SECTION_FILE = SHIPPED / "naca0012_cfd_delays_pade_added_mass.json"
FIT_MAX_K = 0.70  # as the CFD study: delays fitted on k <= 0.70, k = 1.40 scored unseen


def _rms_against(records, params, added_mass):
    """c_l RMS per record of the loops study's periodic loop (15 +- 10 deg about c/4, the
    record's U and chord) against the record's phase-averaged CFD cycle."""
    result = run_loops(params, [r.reduced_frequency for r in records], chord=2 * records[0].semichord,
                       airspeed=records[0].airspeed, steps_per_cycle=2048, added_mass=added_mass)
    out = []
    for record, motion, history in zip(records, result.motions, result.histories):
        phase = np.mod(np.asarray(record.time), motion.period)
        out.append(float(np.sqrt(np.mean((np.interp(phase, history.time, history.cl) - record.cl) ** 2))))
    return out


def _loop_rms():
    """{k: (rms GK, rms GK + added mass, rms GK + added mass with refitted delays)} of c_l against
    the shipped CFD records with the aircraft's CFD-identified section, and the refits by drive: t1, t2
    by the transient identification with added mass on, on the loops at k <= 0.70, shape held,
    for the Taylor drive (the refit of the table) and the lagged-angle drives "lag" and "pade"
    ({drive: (fit, rms per k)})."""
    params = AerofoilParameters.load_json(SECTION_FILE)
    records = sorted((read_record(p) for p in (SHIPPED / "records").glob("*.csv")), key=lambda r: r.reduced_frequency)
    fit_records = [r for r in records if r.reduced_frequency <= FIT_MAX_K + 1e-12]
    unseen = [r for r in records if r.reduced_frequency > FIT_MAX_K + 1e-12]
    refits = {}
    for drive in GK_DRIVES:
        refit = fit_delays(fit_records, SectionModel(params.replace(gk_drive=drive), "lift", added_mass=True),
                           validation=unseen)
        assert refit.success, (drive, refit.message)
        assert refit.parameters.added_mass and refit.parameters.gk_drive == drive
        rms = _rms_against(records, refit.parameters, True)
        refits[drive] = (refit, {r.reduced_frequency: rms[i] for i, r in enumerate(records)})
    columns = [_rms_against(records, params, False), _rms_against(records, params, True)]
    taylor = refits["taylor"][1]
    return ({r.reduced_frequency: (columns[0][i], columns[1][i], taylor[r.reduced_frequency])
             for i, r in enumerate(records)}, refits)


@pytest.fixture(scope="module")
def loops_and_refits():
    return _loop_rms()


@pytest.fixture(scope="module")
def loop_rms(loops_and_refits):
    return loops_and_refits[0]


def test_identification_scores_the_unseen_loop_periodic(loops_and_refits):
    """The refit's score of the unseen k = 1.40 record (its own rollout along the record's 128
    samples) is the periodic loop's: the loops study's RMS within 0.01 (four repetitions from
    p0, the fit's own rollout, leave a tenth of the start-up transient at this k and score 0.04 lower);
    for every drive."""
    _, refits = loops_and_refits
    for drive, (refit, rms) in refits.items():
        unseen = [s for s in refit.scores if s.role == "validation"]
        assert len(unseen) == 1 and unseen[0].reduced_frequency == pytest.approx(1.4)
        assert unseen[0].rms_gk == pytest.approx(rms[1.4], abs=0.01), (drive, unseen[0], rms)


def test_added_mass_reduces_the_k140_lift_error(loop_rms):
    """At k = 1.40 the apparent-mass lift (about 1.9 in c_l peak to peak) is the largest missing
    term: adding it removes at least a third of GK's c_l RMS."""
    gk, with_added_mass, _ = loop_rms[1.4]
    assert with_added_mass < (2 / 3) * gk, loop_rms


def test_delays_refitted_with_added_mass_improve_the_fitted_and_the_unseen_loops(loop_rms):
    """With the non-circulatory load in the model the circulatory delays need not absorb it:
    refitted on k <= 0.70, they fit k = 0.35 and 0.70 better than GK alone does, and at the unseen
    k = 1.40 they keep at least the third of the error that added mass removes."""
    for k in (0.35, 0.70):
        gk, _, refitted = loop_rms[k]
        assert refitted < gk, (k, loop_rms)
    gk, _, refitted = loop_rms[1.4]
    assert refitted < (2 / 3) * gk, loop_rms


def _meets_target(loop_rms, refitted: dict):
    """The target: c_l RMS <= 0.45 at k = 1.40, and at each k <= 0.70 no worse than GK alone."""
    assert refitted[1.4] <= 0.45, (refitted, loop_rms)
    for k, (gk, _, _) in loop_rms.items():
        if k <= FIT_MAX_K + 1e-12:
            assert refitted[k] <= gk, (k, refitted, loop_rms)


def test_added_mass_meets_the_loop_target(loop_rms, loops_and_refits):
    """GK + added mass with the (1,1) Pade drive of the delayed angle, delays refitted on k <= 0.70,
    meets the target at every k (k = 1.40 unseen); the shipped section is that refit."""
    refit, rms = loops_and_refits[1]["pade"]
    _meets_target(loop_rms, rms)
    shipped = AerofoilParameters.load_json(PADE_SECTION_FILE)
    assert shipped.gk_drive == "pade" and shipped.added_mass
    assert (shipped.t1, shipped.t2) == pytest.approx((refit.t1, refit.t2), rel=1e-6)
    assert shipped.replace(t1=refit.t1, t2=refit.t2, name="", description="") == refit.parameters.replace(
        name="", description="")


@pytest.mark.xfail(strict=True, reason="GK + Theodorsen added mass with the delays refitted on k <= 0.70 reaches c_l "
                                       "RMS 0.503 at k = 1.40 (target 0.45) and 0.290 at k = 0.175 (GK alone 0.287): "
                                       "the error left at k = 1.40 is the mean c_l of GK's separation lag")
def test_taylor_drive_with_added_mass_meets_the_loop_target(loop_rms, loops_and_refits):
    _meets_target(loop_rms, loops_and_refits[1]["taylor"][1])


@pytest.mark.xfail(strict=True, reason="the (0,1) Pade drive (a first-order lag of the angle) with added mass, delays "
                                       "refitted on k <= 0.70, reaches 0.225 at k = 1.40 but 0.2896 at k = 0.175, "
                                       "against GK alone 0.2874")
def test_lag_drive_with_added_mass_meets_the_loop_target(loop_rms, loops_and_refits):
    _meets_target(loop_rms, loops_and_refits[1]["lag"][1])


def test_the_lagged_drives_meet_the_k140_bound(loops_and_refits):
    """Both lagged-angle drives bring the unseen k = 1.40 loop under the 0.45 bound, and improve k = 0.35
    and 0.70 over the Taylor drive's refit."""
    refits = loops_and_refits[1]
    for drive in ("lag", "pade"):
        rms = refits[drive][1]
        assert rms[1.4] <= 0.45, (drive, rms)
        for k in (0.35, 0.70):
            assert rms[k] < refits["taylor"][1][k], (drive, k, rms)
