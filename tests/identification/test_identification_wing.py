"""The wing case: the shipped NACA 0012 parameter files are what cases/wing_aerofoil.py identifies."""
import json

import numpy as np
import pytest

from gkflight.cases import paths
from gkflight.cases.wing_aerofoil import POLAR, regenerate_wing_aerofoils
from gkflight.dynamics.aerofoil import AerofoilParameters, coefficients
from gkflight.identification.data import read_polar_csv
from gkflight.identification.quasistatic import error_statistics
from tests.helpers.sections import assert_section_file_matches

IDENTIFIED = AerofoilParameters.load_json(paths.IDENTIFIED_AEROFOIL)
SEED_DELAYS = AerofoilParameters.load_json(paths.DEFAULT_AEROFOIL)


def test_both_parameter_sets_share_the_identified_shape():
    assert paths.DEFAULT_AEROFOIL.name == "naca0012_seed_delays.json"  # the loops study's (the aircraft: CFD delays)
    assert (SEED_DELAYS.t1, SEED_DELAYS.t2) == (1.0, 3.0)
    assert IDENTIFIED.t1 > 0 and IDENTIFIED.t2 > 0 and (IDENTIFIED.t1, IDENTIFIED.t2) != (1.0, 3.0)
    assert SEED_DELAYS.replace(t1=IDENTIFIED.t1, t2=IDENTIFIED.t2, name=IDENTIFIED.name,
                               description=IDENTIFIED.description) == IDENTIFIED
    assert IDENTIFIED.clip_p0  # docs/identification.md: the clipped fit flies


@pytest.mark.parametrize("smoothing_deg", [None, 0.0])
def test_shipped_section_meets_the_critzos_accuracy(smoothing_deg):
    params = IDENTIFIED if smoothing_deg is None else IDENTIFIED.replace(smoothing_deg=smoothing_deg)
    rms, _ = error_statistics(params, read_polar_csv(POLAR))
    # drag constrained >= 0 for every p (issue 8 item 2): 0.041 -> 0.167 in drag, 0.049 -> 0.091 in
    # lift (docs/identification.md); the unconstrained fit's bounds are tested in
    # test_identification_quasistatic.py.  Smooth p0 (issue 11 item 2), the lowest-cost minimum of
    # 60 starts: cl 0.091 -> 0.059, cd 0.167 -> 0.1801, cm 0.045 -> 0.043 (cost 4.30 -> 4.267): the
    # drag bound of the old baseline, 0.18, is 0.181; the lift bound is tightened 0.10 -> 0.07
    assert rms["lift"] <= 0.07 and rms["drag"] <= 0.181 and rms["moment"] <= 0.05, rms


@pytest.mark.parametrize("params", [IDENTIFIED, SEED_DELAYS], ids=["naca0012", "naca0012_seed_delays"])
def test_shipped_sections_have_nonnegative_drag_for_every_p(params):
    """c_d of the shipped sections was -0.048 at -169 deg (quasistatic), the separated branch
    -0.49 near 0 deg, the attached -0.14 at 19..90 deg; now >= 0 for every p in [0, 1]."""
    alpha = np.radians(np.linspace(-180.0, 180.0, 36001))
    for smoothing in (params.smoothing_deg, 0.0):
        section = params.replace(smoothing_deg=smoothing)
        cd = [coefficients(alpha, p, section)[1] for p in np.linspace(0.0, 1.0, 11)]
        assert np.min(cd) >= -1e-7, smoothing
    assert params.valid_alpha_deg == (-180.0, 180.0)


def test_regeneration_reproduces_the_shipped_files(tmp_path):
    quasistatic, transient, written = regenerate_wing_aerofoils(tmp_path)
    assert quasistatic.success and transient.success
    for path in written:
        new, shipped = json.loads(path.read_text()), json.loads((paths.AEROFOIL_DIR / path.name).read_text())
        assert_section_file_matches(path.name, new, shipped)
