"""Identification covariances behind the aerofoil dispersions (issue 14 item 4): the
Gauss-Newton covariance of the quasistatic shape predicts the scatter of refits to noisy
polars; the shipped delay covariance is the transient fit's and feeds ``wing_delays``."""
import json
import re

import numpy as np
import pytest

from gkflight.cases.campaigns import dispersions as dsp
from gkflight.cases.paths import AEROFOIL_DIR, CRITZOS_POLAR, load_aerofoil
from gkflight.dynamics.aerofoil import AerofoilParameters, quasistatic_coefficients
from gkflight.identification.data import Polar, read_polar_csv
from gkflight.identification.quasistatic import fit_quasistatic, pack, shape_covariance


def test_shape_covariance_predicts_the_scatter_of_refits():
    """Synthetic polars: the shipped shape's coefficients at the Critzos angles plus white noise
    (sigma 0.02); 20 unconstrained refits.  The scatter of the fitted parameters matches the
    Gauss-Newton standard deviations (median ratio within 20%, every one within a factor 2),
    and the residual standard deviation recovers sigma."""
    polar = read_polar_csv(CRITZOS_POLAR)
    truth = load_aerofoil()
    clean = [np.asarray(c) for c in quasistatic_coefficients(polar.alpha, truth)]
    rng = np.random.default_rng(3)
    sigma, estimates, predicted, residual_std = 0.02, [], [], []
    for _ in range(20):
        noisy = [c + sigma * rng.standard_normal(c.size) for c in clean]
        data = Polar(polar.alpha, *noisy, source="synthetic")
        fit = fit_quasistatic(data, initial=truth, base=truth, nonnegative_drag=False,
                              smoothing_deg=truth.smoothing_deg)
        assert fit.success
        report = shape_covariance(data, fit.parameters)
        estimates.append(pack(fit.parameters, ("lift", "drag", "moment")))
        predicted.append(report.covariance)
        residual_std.append(report.residual_std)
    assert report.rank == 26 and report.points == 3 * len(polar) and len(report.names) == 26
    ratio = np.std(estimates, axis=0, ddof=1) / np.sqrt(np.diag(np.mean(predicted, axis=0)))
    assert 0.8 < np.median(ratio) < 1.2 and np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    assert abs(np.mean(residual_std) / sigma - 1) < 0.05


def test_shipped_section_covariances_belong_to_the_shipped_sections():
    polar = read_polar_csv(CRITZOS_POLAR)
    for name in ("naca0012", "naca0012_seed_delays", "naca0012_cfd_delays"):   # the last: the default aircraft's
        section = AerofoilParameters.load_json(AEROFOIL_DIR / f"{name}.json")
        record = dsp.section_uncertainty(section.name)
        assert record is not None, name
        np.testing.assert_allclose(record["shape"], pack(section, ("lift", "drag", "moment")), rtol=0, atol=1e-12)
        np.testing.assert_allclose(record["shape_covariance"], shape_covariance(polar, section).covariance,
                                   rtol=1e-6, atol=1e-15)
    assert "delay_covariance" not in dsp.section_uncertainty(
        AerofoilParameters.load_json(AEROFOIL_DIR / "naca0012_seed_delays.json").name)


@pytest.mark.parametrize("name", ["naca0012", "naca0012_cfd_delays"])   # Glasgow fit; CFD fit (the default's)
def test_wing_delays_from_the_transient_fit(tmp_path, name):
    identified = AerofoilParameters.load_json(AEROFOIL_DIR / f"{name}.json")
    record = dsp.section_uncertainty(identified.name)
    cov = np.array(record["delay_covariance"])
    # the 95% intervals the parameter file quotes (its description, written by the fit; t1 6.220
    # [5.257, 7.184], t2 17.457 [15.418, 19.496] since the smooth model of issue 11): half-widths
    quoted = re.search(r"t1 ([\d.]+) \[([\d.]+), ([\d.]+)\], t2 ([\d.]+) \[([\d.]+), ([\d.]+)\]",
                       identified.description)
    t1, t1_low, t1_high, t2, t2_low, t2_high = (float(v) for v in quoted.groups())
    np.testing.assert_allclose(1.96 * np.sqrt(np.diag(cov)), [(t1_high - t1_low) / 2, (t2_high - t2_low) / 2],
                               atol=2e-3)
    assert (t1, t2) == pytest.approx((identified.t1, identified.t2), abs=1e-3)
    spec = dsp.parse_dispersions({"dispersions": {"wing_delays": {"source": "transient_fit", "scale": 2.0}}},
                                 "<test>", identified)
    np.testing.assert_allclose(dict(spec.distributions)["wing_delays"].moments[1], 4 * cov, rtol=1e-15)
    with pytest.raises(ValueError, match="regenerate"):
        dsp.parse_dispersions({"dispersions": {"wing_delays": {"source": "transient_fit"}}}, "<test>",
                              identified.replace(t1=identified.t1 + 0.5))
