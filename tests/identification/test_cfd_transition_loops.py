"""The shipped pitching loops of the transition set-up at Co <= 5 (cases/cfd/naca0012_re3e5_transition/
pitching: 15 +- 10 deg, the medium resolved C-grid, far field 80 c, mesh morphing; summary.json lists
them; docs/cfd.md, "The time step of a pitching run").  No OpenFOAM needed: these read the shipped
records and raw force histories."""
import json

import numpy as np
import pytest

from gkflight.cases.cfd import CFD_DIR
from gkflight.dynamics.pitching import loop_area
from gkflight.identification import openfoam as of
from gkflight.identification.data import read_record

PITCHING = CFD_DIR / "naca0012_re3e5_transition" / "pitching"
SUMMARY = json.loads((PITCHING / "summary.json").read_text())
CASES = sorted(SUMMARY["cases"].items(), key=lambda item: item[1]["k"])
#: A step of a clean run changes c_l by at most 0.17 (measured at Co 5); the Co 20 runs' spikes
#: changed it by 9.7-2,587 in a step.
STEP_CHANGE = 0.2


def history(name):
    data = np.genfromtxt(PITCHING / "histories" / f"{name}.csv", delimiter=",", names=True)
    return data["time_s"], data["cl"]


@pytest.mark.parametrize("name,row", CASES, ids=[name for name, _ in CASES])
def test_shipped_loop_is_its_case_clean_and_summarised(name, row):
    """Each record is the phase average of the last two complete cycles (never the first) of its
    morphing case at Co 5; the raw history has no spike; the summary's numbers are the record's."""
    run = of.transition_pitching_run(row["k"], cycles=row["planned_cycles"])
    assert name == run.name and name.endswith("_morphing") and row["record"] == f"{name}.csv"
    assert row["max_courant"] == of.TRANSITION_PITCHING_COURANT
    record = read_record(PITCHING / row["record"])
    assert record.periodic and len(record) == 128 and record.reduced_frequency == pytest.approx(row["k"])
    assert np.all(np.isfinite(record.cl)) and np.all(np.isfinite(record.cm))
    assert record.cl.max() == pytest.approx(row["cl_max"], rel=1e-6)
    assert loop_area(record.alpha, record.cl) == pytest.approx(row["loop_area"], rel=1e-6)
    assert row["loop_area"] > 0.05  # a dynamic-stall loop, not a line
    t, cl = history(name)
    period = run.motion.period
    complete = int(np.floor(t[-1] / period + 0.005))
    assert complete == row["cycles"] >= 3 and len(row["cycle_changes"]) == complete - 1
    after_start = t > 0.05 * period  # the impulsive start from uniform flow
    assert np.max(np.abs(np.diff(cl[after_start]))) == pytest.approx(row["largest_step_cl_change"], rel=1e-6)
    assert row["largest_step_cl_change"] < STEP_CHANGE
    # the record is the mean of the last two cycles, sampled at 128 phases
    phases = np.arange(128) * period / 128
    last = [np.interp((complete - j) * period + phases, t, cl) for j in (2, 1)]
    assert np.allclose(record.cl, 0.5 * (last[0] + last[1]), atol=2e-7)  # the csv's 8 digits
    assert np.max(np.abs(last[1] - last[0])) == pytest.approx(row["last_cycle_change_max"], rel=1e-6)
