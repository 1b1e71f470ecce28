"""Transient identification: recovery of t1, t2, the shipped Glasgow runs, failure reporting."""
import math

import numpy as np
import pytest

from gkflight.dynamics.aerofoil import AerofoilParameters, coefficients, mixed, p0, p_update, thin_symmetric_section
from gkflight.dynamics.pitching import simulate_lag
from gkflight.identification.data import TimeHistory, read_glasgow_run
from gkflight.identification.transient import SectionModel, fit_delays, identify_delays

SEMICHORD, AIRSPEED = 0.275, 40.0
SECTION = thin_symmetric_section().replace(t1=2.0, t2=4.0)


def synthetic_record(k, params, noise=0.02, seed=0, substeps=8, samples=128):
    """15 +- 10 deg pitching, GK rolled out on a grid 8x finer than the samples, 2% noise."""
    omega = k * AIRSPEED / SEMICHORD
    n_fine = samples * substeps
    t_fine = np.arange(3 * n_fine) * (2 * math.pi / omega) / n_fine
    alpha = lambda t: np.radians(15 + 10 * np.sin(omega * t))  # noqa: E731
    rate = lambda t: np.radians(10) * omega * np.cos(omega * t)  # noqa: E731
    h = t_fine[1]
    p = float(p0(alpha(0.0), params))
    ps = []
    for t in t_fine:
        ps.append(p)
        p = float(p_update(p, alpha(t + h / 2), rate(t + h / 2), AIRSPEED, SEMICHORD, h, params))
    keep = slice(2 * n_fine, 3 * n_fine, substeps)
    time = t_fine[keep] - t_fine[2 * n_fine]
    a = alpha(t_fine[keep])
    cn = SectionModel(params).coefficient(a, np.array(ps)[keep])
    cn = cn + noise * np.max(np.abs(cn)) * np.random.default_rng(seed).standard_normal(cn.shape)
    return TimeHistory(time=time, alpha=a, cl=cn * np.cos(a), cd=cn * np.sin(a), cn=cn, frequency_hz=omega / (2 * math.pi),
                       reduced_frequency=k, semichord=SEMICHORD, airspeed=AIRSPEED, periodic=True,
                       source=f"synthetic_k{k}")


@pytest.mark.parametrize("start", [(0.7, 1.3), (1.3, 0.7)])
def test_recovery_of_delays_from_start_30_percent_off(start):
    records = [synthetic_record(k, SECTION, seed=i) for i, k in enumerate((0.05, 0.1, 0.15))]
    fit = fit_delays(records, SectionModel(SECTION), initial=(start[0] * SECTION.t1, start[1] * SECTION.t2))
    assert fit.success, fit.message
    assert fit.t1 == pytest.approx(SECTION.t1, rel=0.05)
    assert fit.t2 == pytest.approx(SECTION.t2, rel=0.05)
    assert fit.t1_interval[0] < fit.t1 < fit.t1_interval[1]
    assert fit.t2_interval[0] < fit.t2 < fit.t2_interval[1]


def test_validation_records_are_only_scored():
    records = [synthetic_record(0.1, SECTION, seed=1)]
    other = synthetic_record(0.15, SECTION.replace(t1=8.0, t2=0.5), seed=2)  # very different delays
    alone = fit_delays(records, SectionModel(SECTION))
    with_validation = fit_delays(records, SectionModel(SECTION), validation=[other])
    assert (with_validation.t1, with_validation.t2) == (alone.t1, alone.t2)
    assert [s.role for s in with_validation.scores] == ["fit", "validation"]
    assert with_validation.scores[1].source == "synthetic_k0.15" and with_validation.scores[1].rms_gk > 0.05


def glasgow(run):
    return read_glasgow_run(f"cases/data/transient/glasgow_naca0012_{run}.csv")


@pytest.fixture(scope="module")
def deep_stall_records():
    return [glasgow(run) for run in (11012332, 11012432, 11012702, 11012802)]


def _independent_scores(record, params, quasistatic_params, direct, cycles):
    """RMS of the GK and quasistatic normal force along a periodic record (last of ``cycles``
    repetitions), computed here with dynamics.pitching.simulate_lag (one mapaccum call) instead
    of identification.transient."""
    n = len(record)
    spectrum = np.fft.rfft(record.alpha)
    spectrum[5:] = 0.0  # 4 harmonics
    rate = np.fft.irfft(1j * np.arange(spectrum.size) * 2 * math.pi * record.frequency_hz * spectrum, n)
    alpha_mid = 0.5 * (record.alpha + np.roll(record.alpha, -1))
    rate_mid = 0.5 * (rate + np.roll(rate, -1))
    time = np.arange(cycles * n + 1) / (n * record.frequency_hz)
    p = simulate_lag(params, time, np.tile(alpha_mid, cycles), np.tile(rate_mid, cycles), record.airspeed,
                     record.semichord, p_initial=float(p0(record.alpha[0], params)))[(cycles - 1) * n:cycles * n]

    def normal_force(parameters, p_values):
        if direct:
            return mixed(record.alpha, p_values, parameters.lift, parameters)
        cl, cd, _ = coefficients(record.alpha, p_values, parameters)
        return cl * np.cos(record.alpha) + cd * np.sin(record.alpha)

    measured = record.cn
    gk = normal_force(params, p)
    quasistatic = normal_force(quasistatic_params, p0(record.alpha, quasistatic_params))
    return np.sqrt(np.mean((gk - measured) ** 2)), np.sqrt(np.mean((quasistatic - measured) ** 2))


@pytest.mark.parametrize("aerofoil_json", [None, "cases/aerofoils/naca0012.json"])
def test_glasgow_deep_stall_gk_beats_quasistatic(deep_stall_records, aerofoil_json):
    aerofoil = AerofoilParameters.load_json(aerofoil_json) if aerofoil_json else None
    fit = identify_delays(deep_stall_records, validation=[glasgow(11012692)], aerofoil=aerofoil)
    assert fit.success, fit.message
    for value, interval in ((fit.t1, fit.t1_interval), (fit.t2, fit.t2_interval)):
        assert 0 < value < 1e3 and np.all(np.isfinite(interval)) and interval[0] < value < interval[1]
    assert [s.role for s in fit.scores] == ["fit"] * 4 + ["validation"]
    checked = 0
    for record, score in zip(deep_stall_records, fit.scores):
        rms_gk, rms_quasistatic = _independent_scores(record, fit.parameters, fit.quasistatic_model.parameters,
                                                      fit.model.direct, fit.record_cycles(record))
        assert score.rms_gk == pytest.approx(rms_gk, rel=1e-9) and score.rms_quasistatic == pytest.approx(
            rms_quasistatic, rel=1e-9), score
        if record.reduced_frequency >= 0.045:  # k = 0.050 (printed 0.0497), 0.100, 0.151
            assert rms_gk <= 0.7 * rms_quasistatic, score  # at least 30% lower
            checked += 1
    assert checked == 3


def test_ipopt_failure_is_reported(deep_stall_records):
    model = SectionModel(thin_symmetric_section())
    fit = fit_delays(deep_stall_records[1:2], model, max_iter=1)
    assert not fit.success and fit.status == "Maximum_Iterations_Exceeded"
    assert "Maximum_Iterations_Exceeded" in fit.message


def test_section_reidentification_failure_names_the_ipopt_status(deep_stall_records):
    from gkflight.identification.transient import fit_section_to_record

    with pytest.raises(RuntimeError, match="section re-identification failed: IPOPT returned Maximum_Iterations_Exceeded"):
        fit_section_to_record(deep_stall_records[0], max_iter=1)
