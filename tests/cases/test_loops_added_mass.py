"""``gkflight loops`` with added mass: the loop moves by Theodorsen's non-circulatory c_l, c_m of
the sinusoid (written out here for a pitch about the quarter chord), the default follows the
aerofoil file, and the CLI flag is recorded in the summary."""
import json
import math

import numpy as np
import pytest

from gkflight.cases.cli import main
from gkflight.cases.studies.loops import run_loops
from gkflight.dynamics.aerofoil import thin_symmetric_section

SECTION = thin_symmetric_section().replace(t1=2.0, t2=3.0)


def test_added_mass_adds_theodorsens_pitching_loads_to_the_loop():
    chord, speed, k = 0.25, 18.0, 0.7
    options = dict(chord=chord, airspeed=speed, cycles=3, steps_per_cycle=400)
    plain = run_loops(SECTION, [k], **options)
    added = run_loops(SECTION, [k], added_mass=True, **options)
    assert not plain.added_mass and added.added_mass
    history, base, motion = added.histories[0], plain.histories[0], added.motions[0]
    np.testing.assert_array_equal(history.p, base.p)  # the circulatory part is untouched
    np.testing.assert_array_equal(history.cd, base.cd)
    b, alpha, rate = 0.5 * chord, history.alpha, history.alpha_rate
    acceleration = -(k * speed / b) ** 2 * (alpha - math.radians(15.0))
    cl = math.pi * b / speed ** 2 * (speed * np.cos(alpha) * rate + 0.5 * b * acceleration)
    cm = -math.pi * b / (2 * speed ** 2) * (0.5 * speed * (np.cos(alpha) + 1.0) * rate + 0.375 * b * acceleration)
    np.testing.assert_allclose(history.cl - base.cl, cl, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(history.cm - base.cm, cm, rtol=1e-10, atol=1e-12)
    assert np.ptp(history.cl - base.cl) > 0.5  # about pi k A (1 + k/2) peak to peak at k = 0.7
    assert added.summaries[0].cl_max == pytest.approx(history.cl.max(), rel=1e-12)
    # the default is the aerofoil file's
    assert run_loops(SECTION.replace(added_mass=True), [k], **options).added_mass
    assert not run_loops(SECTION.replace(added_mass=True), [k], added_mass=False, **options).added_mass


def test_loops_cli_added_mass_flag(tmp_path):
    """Each flag overrides the aerofoil file's setting (its default is run_loops', tested above)."""
    common = ["--k", "0.7", "--cycles", "3", "--steps-per-cycle", "200", "--quiet"]
    runs = {"on": (SECTION, "--added-mass"), "off": (SECTION.replace(added_mass=True), "--no-added-mass")}
    flags = {}
    for name, (section, flag) in runs.items():
        out = tmp_path / name
        path = section.save_json(tmp_path / f"{name}.json")
        assert main(["loops", "--out", str(out), *common, "--aerofoil", str(path), flag]) == 0
        flags[name] = json.loads((out / "summary.json").read_text())["added_mass"]
    assert flags == {"on": True, "off": False}
