"""The convergence gate of steady angles run as URANS (identification.openfoam.steady_gate)."""
import math

import numpy as np
import pytest

from gkflight.identification.data import TimeHistory
from gkflight.identification.openfoam import steady_gate

CHORD, AIRSPEED = 0.25, 18.0
CONVECTIVE = CHORD / AIRSPEED  # s


def history(cl_of_tau, end_convective, steps_per_convective=50):
    tau = np.linspace(0.0, end_convective, int(end_convective * steps_per_convective) + 1)
    cl = cl_of_tau(tau)
    return TimeHistory(time=tau * CONVECTIVE, alpha=np.full_like(tau, math.radians(8.0)), cl=cl, cd=0.02 + 0 * tau,
                       cm=0.01 + 0 * tau, semichord=CHORD / 2, airspeed=AIRSPEED, source="synthetic")


def wagner_like(tau):  # lift build-up after an impulsive start, a slow mode of 3 c/U
    return 0.75 * (1 - 0.3 * np.exp(-tau / 3.0))


def test_converging_start_settles_only_once_the_window_means_agree():
    late = steady_gate(history(wagner_like, 20.0), window_convective=5.0)
    assert late.settled and late.relative_change < 0.01
    assert late.cl == pytest.approx(0.75, rel=2e-3) and late.cd == pytest.approx(0.02) and late.cm == pytest.approx(0.01)
    early = steady_gate(history(wagner_like, 8.0), window_convective=3.0)
    assert not early.settled and early.relative_change > 0.01


def test_oscillating_point_is_unsettled_with_its_amplitude_and_frequency():
    # a post-stall-like oscillation slower than the window: consecutive window means differ
    gate = steady_gate(history(lambda tau: 0.8 + 0.3 * np.sin(2 * np.pi * 0.15 * tau), 12.0), window_convective=2.0)
    assert not gate.settled
    # a fast shedding on a converged mean: settled, amplitude and Strouhal number reported
    fast = steady_gate(history(lambda tau: 0.5 + 0.035 * np.sin(2 * np.pi * 8.3 * tau), 24.0, 200), window_convective=5.0)
    assert fast.settled and fast.cl == pytest.approx(0.5, abs=1e-3)
    assert fast.cl_amplitude == pytest.approx(0.035, rel=0.02)
    assert fast.strouhal == pytest.approx(8.3, abs=0.2)  # the window's frequency resolution is 1 / 5


def test_bad_windows_are_errors_naming_the_argument():
    with pytest.raises(ValueError, match="window_convective must be >= 1 convective time"):
        steady_gate(history(wagner_like, 20.0), window_convective=0.5)
    with pytest.raises(ValueError, match="needs two windows of 5"):
        steady_gate(history(wagner_like, 8.0), window_convective=5.0)
    with pytest.raises(ValueError, match="tolerance"):
        steady_gate(history(wagner_like, 20.0), tolerance=0.0)


def test_window_means_are_the_gates_windows_back_from_the_end():
    """window_means: on a non-uniform time grid (a Courant-limited step), the time means over windows
    counted back from the end: the last is the gate's c_l, the one before its previous window's;
    a shedding of whole periods in each window averages out (mean 0.8, standard deviation
    amplitude / sqrt 2), a ramp's window mean is its mid-window value; a window starting within
    the run's first window (the start-up from uniform flow, here 3-8 c/U) is left out."""
    from gkflight.identification.openfoam import window_means
    tau = np.sort(np.concatenate([np.linspace(0.0, 23.0, 4001), np.linspace(10.0, 10.3, 997)]))   # uneven steps
    shedding = TimeHistory(time=tau * CONVECTIVE, alpha=np.full_like(tau, math.radians(8.0)),
                           cl=0.8 + 0.2 * np.sin(2 * np.pi * 2.0 * tau), cd=0.01 + 0.001 * tau, cm=0 * tau,
                           semichord=CHORD / 2, airspeed=AIRSPEED, source="synthetic")
    windows = window_means(shedding, 5.0)
    assert [w["from_convective"] for w in windows] == pytest.approx([8.0, 13.0, 18.0])
    gate = steady_gate(shedding, window_convective=5.0)
    assert windows[-1]["cl"] == pytest.approx(gate.cl, abs=1e-12)
    assert windows[-2]["cl"] == pytest.approx(gate.cl_previous, abs=1e-12)
    for w in windows:
        assert w["cl"] == pytest.approx(0.8, abs=2e-4)
        assert w["cl_std"] == pytest.approx(0.2 / math.sqrt(2), rel=2e-3)
        # the window ends at its first and last samples (steps of up to 0.006 c/U here)
        assert w["cd"] == pytest.approx(0.01 + 0.001 * (w["from_convective"] + 2.5), abs=0.001 * 0.006)
