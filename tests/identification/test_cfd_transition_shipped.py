"""The shipped steady polar of the transition set-up (cases/cfd/naca0012_re3e5_transition) against
the Sheldahl-Klimas NACA 0012 table at Re 3.6e5 (cases/data): c_l at 4 and 8 deg within 10 %,
c_l,max within 15 %, stall angle within 2 deg, over the points that passed the gate (no OpenFOAM
needed)."""
import json

import numpy as np
import pytest

from gkflight.cases.cfd import CFD_DIR
from gkflight.cases.studies.cfd_steady import compare_with_reference
from gkflight.identification import openfoam as of

SHIPPED = CFD_DIR / "naca0012_re3e5_transition"


def shipped_polar():
    data = np.genfromtxt(SHIPPED / "polar.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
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
    assert summary["validation"] == pytest.approx(validation())


def test_shipped_lift_at_4_and_8_deg_is_within_10_percent_of_sheldahl_klimas():
    check = validation()
    for angle in ("cl_4", "cl_8"):
        assert check[angle]["cfd"] is not None, f"{angle}: no settled point"
        assert abs(check[angle]["relative_error"]) <= 0.10, check[angle]


def test_shipped_cl_max_within_15_percent_and_stall_within_2_deg_of_sheldahl_klimas():
    check = validation()
    assert abs(check["cl_max"]["relative_error"]) <= 0.15, check["cl_max"]
    assert abs(check["stall_alpha_deg"]["difference_deg"]) <= 2.0, check["stall_alpha_deg"]
