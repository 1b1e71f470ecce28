"""Quasistatic identification: recovery, the shipped Critzos polar, failure reporting."""
import math

import numpy as np
import pytest

from dynamics.aerofoil import CoefficientShape, quasistatic_coefficients, thin_symmetric_section
from identification.data import Polar, read_polar_csv
from identification.quasistatic import direct_p, fit_quasistatic

TRUTH = thin_symmetric_section().replace(
    lift=CoefficientShape(A=1.1, B=2.0, C=math.pi, D=math.pi, E=6.0, F=0.0, G=4.5, H=0.0),
    drag=CoefficientShape(A=2.0, B=1.1, C=0.0, D=-0.2, E=0.0, F=0.02, G=0.0, H=0.08),
    moment=CoefficientShape(A=-0.55, B=0.8, C=math.pi, D=0.2, E=0.0, F=-0.01, G=1.8, H=-0.03),
    w_plus=1.1, w_minus=1.4)


def synthetic_polar(params, noise=0.02, seed=1):
    alpha = np.radians(np.arange(-180.0, 180.0, 1.0))
    clean = quasistatic_coefficients(alpha, params)
    rng = np.random.default_rng(seed)
    cl, cd, cm = (c + noise * np.max(np.abs(c)) * rng.standard_normal(c.shape) for c in clean)
    return Polar(alpha=alpha, cl=cl, cd=cd, cm=cm, source="synthetic")


def scaled(params, factor):
    shapes = {n: CoefficientShape(*(factor * v for v in params.shape(n).as_tuple())) for n in ("lift", "drag", "moment")}
    return params.replace(w_plus=factor * params.w_plus, w_minus=factor * params.w_minus, **shapes)


def test_recovery_from_start_30_percent_off():
    fit = fit_quasistatic(synthetic_polar(TRUTH), initial=scaled(TRUTH, 1.3), smoothing_deg=0.5)
    assert fit.success, fit.message
    p = fit.parameters
    assert p.lift.E == pytest.approx(TRUTH.lift.E, rel=0.02)
    assert p.lift.G == pytest.approx(TRUTH.lift.G, rel=0.02)
    assert p.moment.G == pytest.approx(TRUTH.moment.G, rel=0.02)
    assert p.w_plus == pytest.approx(TRUTH.w_plus, rel=0.05)
    assert p.w_minus == pytest.approx(TRUTH.w_minus, rel=0.05)


def test_critzos_polar_accuracy_with_one_p0():
    polar = read_polar_csv("cases/data/quasistatic/naca0012_critzos_tn3361.csv")
    fit = fit_quasistatic(polar)
    assert fit.success, fit.message
    assert set(fit.coefficients) == {"lift", "drag", "moment"}
    assert fit.rms["lift"] <= 0.07 and fit.rms["drag"] <= 0.05 and fit.rms["moment"] <= 0.05, fit.rms
    assert fit.parameters.lift.E == pytest.approx(2 * math.pi, rel=0.15)  # thin-aerofoil slope
    # direct p: the attached region is near p = 1, deep stall near p = 0
    direct = direct_p(polar, fit.parameters)["lift"]
    assert np.median(direct.p[direct.edge_alpha_deg <= 8]) == pytest.approx(1.0, abs=0.15)
    assert np.median(direct.p[(direct.edge_alpha_deg >= 40) & ~direct.trailing_edge]) == pytest.approx(0.0, abs=0.1)


def test_ipopt_failure_is_reported():
    polar = read_polar_csv("cases/data/quasistatic/naca0012_critzos_tn3361.csv")
    fit = fit_quasistatic(polar, max_iter=1)
    assert not fit.success
    assert fit.status == "Maximum_Iterations_Exceeded"
    assert "Maximum_Iterations_Exceeded" in fit.message and "failed" in fit.message
