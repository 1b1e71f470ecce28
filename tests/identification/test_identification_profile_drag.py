"""Quasistatic fit of the profile drag form (drag_form "profile"): the shipped Critzos polar with p0
saturated (the shipped wing section's options), recovery, the regenerated file, and errors."""
import json
import math

import numpy as np
import pytest

from gkflight.cases import paths
from gkflight.cases.wing_aerofoil import CFD_DELAY_STEM, FILE_STEMS, POLAR, regenerate_wing_aerofoils
from gkflight.dynamics.aerofoil import CoefficientShape, coefficients, quasistatic_coefficients, thin_symmetric_section
from gkflight.identification.data import ArgumentError, Polar, read_polar_csv
from gkflight.identification.quasistatic import fit_drag_and_moment, fit_quasistatic
from tests.helpers.sections import assert_section_file_matches

BASE = thin_symmetric_section().replace(clip_p0=True, drag_form="profile")  # as cases/wing_aerofoil.py fits
GRID = np.radians(np.linspace(-180.0, 180.0, 36001))  # 0.01 deg


@pytest.fixture(scope="module")
def critzos():
    polar = read_polar_csv(POLAR)
    return polar, fit_quasistatic(polar, base=BASE)


def test_critzos_profile_fit_accuracy(critzos):
    """The seed's form kept >= 0 by constraints fits c_d with RMS 0.180 (c_d(0) = 0, c_d(20 deg) = 0.58);
    the profile form fits all three coefficients as the unconstrained seed fit did, with c_d >= 0."""
    polar, fit = critzos
    assert fit.success, fit.message
    assert fit.rms["drag"] <= 0.045 and fit.rms["lift"] <= 0.065 and fit.rms["moment"] <= 0.045, fit.rms
    assert all("unconstrained_status" not in start for start in fit.starts)  # each start solved once
    # the profile floor: measured c_d 0.0086 at 0 deg and 0.2645 at 20 deg (Critzos)
    cd = quasistatic_coefficients(np.radians([0.0, 20.0]), fit.parameters)[1]
    assert 0.004 <= cd[0] <= 0.02 and 0.2 <= cd[1] <= 0.36, cd


def test_critzos_profile_fit_has_nonnegative_drag_for_every_p(critzos):
    _, fit = critzos
    for params in (fit.parameters, fit.parameters.replace(smoothing_deg=0.0)):
        for p in np.linspace(0.0, 1.0, 11):
            assert np.min(coefficients(GRID, p, params)[1]) >= 0.0, p
        assert np.min(quasistatic_coefficients(GRID, params)[1]) >= 0.0
    assert min(fit.min_drag_branch.values()) >= 0.0 and set(fit.min_drag_branch) == {"attached", "separated"}


def test_fitting_drag_costs_lift_nothing(critzos):
    """The shared p0 still fits lift: the joint fit's lift RMS is within 2% of a fit that (nearly)
    ignores drag and moment, where the seed's constrained form costs lift 0.048 -> 0.059."""
    polar, fit = critzos
    lift_only = fit_quasistatic(polar, base=BASE, weights={"drag": 1e-4, "moment": 1e-4})
    assert lift_only.success
    assert fit.rms["lift"] <= 1.02 * lift_only.rms["lift"], (fit.rms, lift_only.rms)


def test_recovery_of_a_profile_drag_from_a_start_30_percent_off():
    truth = BASE.replace(lift=CoefficientShape(A=1.1, B=2.0, C=math.pi, D=math.pi, E=6.0, F=0.0, G=4.5, H=0.0),
                         drag=CoefficientShape(A=2.0, B=0.95, C=0.0, D=0.1, E=0.3, F=0.012, G=2.0, H=0.03),
                         moment=CoefficientShape(A=-0.55, B=0.8, C=math.pi, D=0.2, E=0.0, F=-0.01, G=1.8, H=-0.03),
                         w_plus=1.1, w_minus=1.4, smoothing_deg=0.5)
    alpha = np.radians(np.arange(-180.0, 180.0, 1.0))
    rng = np.random.default_rng(3)
    # 2% noise of each value (so the 0.012 floor is measured as a real polar measures it)
    cl, cd, cm = (c * (1.0 + 0.02 * rng.standard_normal(c.shape)) for c in quasistatic_coefficients(alpha, truth))
    start = truth.replace(drag=CoefficientShape(*(0.7 * v for v in truth.drag.as_tuple())), w_plus=1.3, w_minus=1.0)
    fit = fit_quasistatic(Polar(alpha=alpha, cl=cl, cd=cd, cm=cm, source="synthetic"), initial=start, base=truth,
                          smoothing_deg=0.5)
    assert fit.success, fit.message
    found = fit.parameters.drag
    for letter, tolerance in (("A", 0.02), ("B", 0.02), ("F", 0.1), ("H", 0.1), ("G", 0.1)):
        assert getattr(found, letter) == pytest.approx(getattr(truth.drag, letter), rel=tolerance), letter
    assert fit.parameters.w_plus == pytest.approx(1.1, rel=0.03)
    assert fit.parameters.w_minus == pytest.approx(1.4, rel=0.05)


def test_profile_fit_errors():
    polar = read_polar_csv(POLAR)
    with pytest.raises(ArgumentError, match="nonnegative_drag=False applies to the seed's drag form only"):
        fit_quasistatic(polar, base=BASE, nonnegative_drag=False)
    with pytest.raises(ValueError, match="initial start 1 has drag_form 'seed', base 'profile'"):
        fit_quasistatic(polar, base=BASE, initial=thin_symmetric_section())
    with pytest.raises(ValueError, match="fit_drag_and_moment fits the seed's drag form"):
        fit_drag_and_moment(np.radians([0.0, 5.0, 10.0, 15.0]), [0.01] * 4, [0.0] * 4, BASE)


def test_regeneration_reproduces_the_profile_drag_files(tmp_path):
    """cases/aerofoils/naca0012_profile_drag*.json and the section the default aircraft flies,
    naca0012_cfd_delays.json (that shape with the CFD delays), are what `python -m
    gkflight.cases.wing_aerofoil --drag-form profile` writes (the seed-form naca0012*.json are not
    touched by it)."""
    quasistatic, transient, written = regenerate_wing_aerofoils(tmp_path, drag_form="profile")
    assert quasistatic.success and transient.success
    assert [p.name for p in written] == [f"{FILE_STEMS['profile']}.json", f"{FILE_STEMS['profile']}_seed_delays.json",
                                         f"{CFD_DELAY_STEM}.json"]
    for path in written:
        new, shipped = json.loads(path.read_text()), json.loads((paths.AEROFOIL_DIR / path.name).read_text())
        assert shipped["drag_form"] == "profile"
        assert_section_file_matches(path.name, new, shipped)
