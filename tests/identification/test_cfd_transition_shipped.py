"""The shipped steady polars of the transition set-up (cases/cfd/naca0012_re3e5_transition: the sweep on
the medium C-grid, ``polar/``, and the fine level, ``mesh_fine/``) against the Sheldahl-Klimas NACA 0012
table at Re 3.6e5 (cases/data): c_l at 4 and 8 deg within 10 %, c_l,max within 15 %, stall angle within
2 deg, over the points that passed the gate (no OpenFOAM needed)."""
import json

import numpy as np
import pytest

from gkflight.cases.cfd import CFD_DIR
from gkflight.cases.studies.cfd_steady import compare_with_reference
from gkflight.identification import openfoam as of

SHIPPED = CFD_DIR / "naca0012_re3e5_transition"
LEVELS = ("polar", "mesh_fine")   # the medium-level sweep, the fine level


def shipped_polar(level):
    data = np.atleast_1d(np.genfromtxt(SHIPPED / level / "polar.csv", delimiter=",", names=True, dtype=None,
                                       encoding="utf-8"))
    assert list(data.dtype.names) == list(of.POLAR_COLUMNS)
    return data


def validation(level):
    data = shipped_polar(level)
    settled = data["settled"] == 1
    return compare_with_reference(data["alpha_deg"][settled], data["cl"][settled])


@pytest.mark.parametrize("level", LEVELS)
def test_shipped_polar_is_gated_and_its_summary_says_which_points_settled(level):
    data = shipped_polar(level)
    summary = json.loads((SHIPPED / level / "summary.json").read_text())
    assert sorted(summary["settled_alpha_deg"]) == sorted(data["alpha_deg"][data["settled"] == 1].tolist())
    assert sorted(summary["unsettled_alpha_deg"]) == sorted(data["alpha_deg"][data["settled"] == 0].tolist())
    changes = data["cl_change_last_window"]
    assert np.all(changes[data["settled"] == 1] < 0.01) and np.all(changes[data["settled"] == 0] >= 0.01)
    assert np.all(data["yplus_mean"] <= 1.0)  # the wall resolved at every point
    recomputed = validation(level)
    for key, entry in summary["validation"].items():  # the summary's comparison is the polar's
        if isinstance(entry, dict):
            assert {k: v for k, v in entry.items() if v is None} == {k: v for k, v in recomputed[key].items() if v is None}
            assert {k: v for k, v in entry.items() if v is not None} == pytest.approx(
                {k: v for k, v in recomputed[key].items() if v is not None}, rel=1e-5, abs=1e-5)  # csv: 6 digits


#: What the shipped polars measure.  Medium (``polar/``): settled c_l(8) = 0.880 (+3.0 %), c_l(10) = 0.996
#: (+1.6 %); 0 and 4 deg unsteady (amplitude 0.12); c_l,max 1.224 at 14 deg (+24.8 % against 0.981), the stall
#: between 14 (settled, 1.224) and 16 deg (settled, 0.592): 4 deg later than the table's 10 deg; not mesh-converged
#: there.  Fine (``mesh_fine/``, 4-14 deg): c_l(4) = 0.480 (+9.2 %, its mean settled, shedding +-0.095),
#: c_l(8) = 0.874 (+2.3 %), c_l(10) 1.039, c_l,max 1.146 at 12 deg (+16.8 %), stalled at 14 deg (1.001,
#: shedding): the stall 2 deg after the table's.
NOT_YET = {
    "polar": ("medium level: c_l(8) = 0.880 (+3.0 % vs 0.854), 4 deg unsteady (no settled point); c_l,max 1.224 at "
              "14 deg (+24.8 % vs 0.981) and the stall 4 deg late (16 deg: 0.592), not mesh-converged there: the fine "
              "level stalls by 14 deg (docs/cfd.md, mesh convergence)"),
    "mesh_fine": ("fine level: c_l,max 1.146 at 12 deg (+16.8 % vs 0.981, bound 15 %), the stall at 12 deg (2 deg "
                  "after the table's: within its bound)"),
}


#: Which validation tests each level fails today (strict: a level that starts passing must be moved out).
EXPECTED_FAILURES = {"polar": ("lift", "maximum"), "mesh_fine": ("maximum",)}


def _levels_expected_to_fail(test):
    """LEVELS, each marked a strict xfail where it fails ``test`` today."""
    return [pytest.param(level, marks=pytest.mark.xfail(strict=True, reason=NOT_YET[level]))
            if test in EXPECTED_FAILURES[level] else level for level in LEVELS]


@pytest.mark.parametrize("level", _levels_expected_to_fail("lift"))
def test_shipped_lift_at_4_and_8_deg_is_within_10_percent_of_sheldahl_klimas(level):
    check = validation(level)
    for angle in ("cl_4", "cl_8"):
        assert check[angle]["cfd"] is not None, f"{angle}: no settled point"
        assert abs(check[angle]["relative_error"]) <= 0.10, check[angle]


@pytest.mark.parametrize("level", _levels_expected_to_fail("maximum"))
def test_shipped_cl_max_within_15_percent_and_stall_within_2_deg_of_sheldahl_klimas(level):
    check = validation(level)
    data = shipped_polar(level)  # the maximum is a maximum only with a point beyond it (settled or not)
    assert data["alpha_deg"].max() > check["stall_alpha_deg"]["cfd"], "no point beyond the largest c_l"
    assert abs(check["cl_max"]["relative_error"]) <= 0.15, check["cl_max"]
    assert abs(check["stall_alpha_deg"]["difference_deg"]) <= 2.0, check["stall_alpha_deg"]


def test_the_fine_level_places_the_stall_within_its_bound_and_the_maximum_above_the_table():
    """What the fine level meets today, pinned so a regression of the shipped data fails: its stall
    angle within 2 deg of the table's, its c_l(8) within 10 %, and its c_l,max above the table's
    (the transition model's laminar bubble keeps the flow attached longer than the wind tunnel)."""
    check = validation("mesh_fine")
    assert abs(check["stall_alpha_deg"]["difference_deg"]) <= 2.0, check["stall_alpha_deg"]
    assert abs(check["cl_8"]["relative_error"]) <= 0.10, check["cl_8"]
    assert 0.0 < check["cl_max"]["relative_error"] <= 0.20, check["cl_max"]


def _medium_time_steps():
    """(full-step row, half-step row) of the medium level in time_step_study.json."""
    rows = {row["step_factor"]: row for row in json.loads((SHIPPED / "time_step_study.json").read_text())["levels"]["medium"]}
    return rows[1.0], rows[0.5]


def test_time_step_study_is_the_sweeps_point_and_a_smaller_step():
    """time_step_study.json: its full-step row is the shipped sweep's 8 deg point (the same case),
    the half-step row ran with both limits halved and a smaller mean step, and each row's last
    window is its gate's c_l."""
    full, half = _medium_time_steps()
    sweep = shipped_polar("polar")
    eight = sweep[sweep["alpha_deg"] == 8.0][0]
    assert full["case"] == eight["case"] and full["cl"] == pytest.approx(float(eight["cl"]), rel=1e-6)
    assert half["max_courant"] == full["max_courant"] / 2 and half["max_step_convective"] == full["max_step_convective"] / 2
    assert half["mean_step_convective"] < 0.6 * full["mean_step_convective"]
    for row in (full, half):
        assert row["windows"][-1]["cl"] == pytest.approx(row["cl"], rel=1e-9)


@pytest.mark.xfail(strict=True, reason="halving the time step turns the medium level's settled 8 deg point (c_l "
                   "0.880) into a shedding flow (window means 0.61-0.80, c_d 0.065-0.11), docs/cfd.md 'Time step'")
def test_medium_level_steady_point_does_not_depend_on_the_time_step():
    """At 8 deg the half-step point settles too, within 2 % of the full step's c_l."""
    full, half = _medium_time_steps()
    assert half["settled"] and half["cl"] == pytest.approx(full["cl"], rel=0.02)


def test_shipped_k0175_loop_of_the_transition_set_up():
    """The k = 0.175 loop on the transition set-up (15 +- 10 deg, medium C-grid, cycles 2-3 of 3
    averaged; ``pitching/``): its dynamic c_l,max between 1.3 and 2.5 times the settled steady
    c_l,max of the same mesh (``polar/``), and a loop area above 0.05 (measured loops of deep stall
    give 1.4-2.2)."""
    from gkflight.dynamics.pitching import loop_area
    from gkflight.identification.data import read_record

    record = read_record(SHIPPED / "pitching" / "pitch_15pm10_k0.1750_resolved_ff80.csv")
    assert record.reduced_frequency == pytest.approx(0.175)
    data = shipped_polar("polar")
    steady_cl_max = data["cl"][data["settled"] == 1].max()
    ratio = record.cl.max() / steady_cl_max
    assert 1.3 <= ratio <= 2.5, ratio
    assert loop_area(record.alpha, record.cl) > 0.05
