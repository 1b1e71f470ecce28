"""The shipped steady polar of the transition set-up (cases/cfd/naca0012_re3e5_transition/polar) against
the Sheldahl-Klimas NACA 0012 table at Re 3.6e5 (cases/data): c_l at 4 and 8 deg within 10 %,
c_l,max within 15 %, stall angle within 2 deg, over the points that passed the gate (no OpenFOAM
needed)."""
import json

import numpy as np
import pytest

from gkflight.cases.cfd import CFD_DIR
from gkflight.cases.studies.cfd_steady import compare_with_reference
from gkflight.identification import openfoam as of

SHIPPED = CFD_DIR / "naca0012_re3e5_transition" / "polar"


def shipped_polar():
    data = np.atleast_1d(np.genfromtxt(SHIPPED / "polar.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"))
    assert list(data.dtype.names) == list(of.POLAR_COLUMNS)
    return data


def validation():
    data = shipped_polar()
    settled = data["settled"] == 1
    return compare_with_reference(data["alpha_deg"][settled], data["cl"][settled])


def test_shipped_polar_is_gated_and_its_summary_says_which_points_settled():
    data = shipped_polar()
    summary = json.loads((SHIPPED / "summary.json").read_text())
    assert sorted(summary["settled_alpha_deg"]) == sorted(data["alpha_deg"][data["settled"] == 1].tolist())
    assert sorted(summary["unsettled_alpha_deg"]) == sorted(data["alpha_deg"][data["settled"] == 0].tolist())
    changes = data["cl_change_last_window"]
    assert np.all(changes[data["settled"] == 1] < 0.01) and np.all(changes[data["settled"] == 0] >= 0.01)
    assert np.all(data["yplus_mean"] <= 1.0)  # the wall resolved at every point
    recomputed = validation()
    for key, entry in summary["validation"].items():  # the summary's comparison is the polar's
        if isinstance(entry, dict):
            assert {k: v for k, v in entry.items() if v is None} == {k: v for k, v in recomputed[key].items() if v is None}
            assert {k: v for k, v in entry.items() if v is not None} == pytest.approx(
                {k: v for k, v in recomputed[key].items() if v is not None}, rel=1e-5, abs=1e-5)  # csv: 6 digits


#: What the shipped polar measures: settled c_l(8) = 0.880
#: (+3.0 %), c_l(10) = 0.996 (+1.6 %); 0 and 4 deg unsteady (amplitude 0.12); c_l,max 1.224 at 14 deg (+24.8 % against 0.981), the
#: stall between 14 (settled, 1.224) and 16 deg (settled, 0.592): 4 deg later than the table's 10 deg.
NOT_YET = ("shipped polar: c_l(8) = 0.880 (+3.0 % vs 0.854), 4 deg unsteady (no settled point); c_l,max 1.224 at "
           "14 deg (+24.8 % vs 0.981) and the stall 4 deg late (16 deg: 0.592) on the medium mesh, which is not converged "
           "there: the fine mesh stalls by 14 deg (c_l 1.001, docs/cfd.md, mesh convergence)")


@pytest.mark.xfail(strict=True, reason=NOT_YET)
def test_shipped_lift_at_4_and_8_deg_is_within_10_percent_of_sheldahl_klimas():
    check = validation()
    for angle in ("cl_4", "cl_8"):
        assert check[angle]["cfd"] is not None, f"{angle}: no settled point"
        assert abs(check[angle]["relative_error"]) <= 0.10, check[angle]


@pytest.mark.xfail(strict=True, reason=NOT_YET)
def test_shipped_cl_max_within_15_percent_and_stall_within_2_deg_of_sheldahl_klimas():
    check = validation()
    data = shipped_polar()  # the maximum is a maximum only with a point beyond it (settled or not)
    assert data["alpha_deg"].max() > check["stall_alpha_deg"]["cfd"], "no point beyond the largest c_l"
    assert abs(check["cl_max"]["relative_error"]) <= 0.15, check["cl_max"]
    assert abs(check["stall_alpha_deg"]["difference_deg"]) <= 2.0, check["stall_alpha_deg"]
