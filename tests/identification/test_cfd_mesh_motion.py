"""How a pitching CFD case moves its mesh (``CfdRun.mesh_motion``): the whole mesh as a solid body,
or the aerofoil alone with the far field fixed and the cells between morphing (docs/cfd.md,
"Mesh motion").  The test marked ``cfd`` runs OpenFOAM and skips with the reason without it."""
import math
import re

import numpy as np
import pytest

from gkflight.cases.cfd import TEMPLATE_DIR
from gkflight.identification import openfoam as of

needs_openfoam = pytest.mark.skipif(not of.openfoam_available(),
                                    reason="OpenFOAM not installed (apt-get install -y openfoam)")


def _entry(text: str, key: str) -> str:
    match = re.search(rf"^\s*{key}\s+([^;]+);", text, re.M)
    assert match, key
    return match.group(1).strip()


def test_morphing_case_moves_the_aerofoil_about_the_quarter_chord_and_fixes_the_far_field(tmp_path):
    run = of.pitching_run(1.4, mesh="smoke", mesh_motion="morphing")
    of.write_case(run, tmp_path / "morph", TEMPLATE_DIR)
    mesh_dict = (tmp_path / "morph" / "constant" / "dynamicMeshDict").read_text()
    assert _entry(mesh_dict, "motionSolver") == "displacementLaplacian"
    assert "inverseDistance (aerofoil)" in mesh_dict
    displacement = (tmp_path / "morph" / "0" / "pointDisplacement").read_text()
    aerofoil = displacement[displacement.index("aerofoil"):displacement.index("farfield")]
    farfield = displacement[displacement.index("farfield"):displacement.index("frontAndBack")]
    assert _entry(aerofoil, "type") == "angularOscillatingDisplacement"
    # the solid-body case's rotation, -amplitude sin(omega t) about +z through the quarter chord
    assert float(_entry(aerofoil, "amplitude")) == -math.radians(run.motion.alpha_amplitude_deg)
    assert float(_entry(aerofoil, "omega")) == pytest.approx(run.motion.angular_frequency, rel=1e-9)
    origin = [float(v) for v in _entry(aerofoil, "origin").strip("()").split()]
    assert origin == [0.25 * run.chord, 0.0, 0.0] and _entry(aerofoil, "axis") == "(0 0 1)"
    assert _entry(farfield, "type") == "fixedValue" and "uniform (0 0 0)" in farfield
    assert "cellDisplacement" in (tmp_path / "morph" / "system" / "fvSolution").read_text()
    # the default moves the whole mesh, with the files written before this option
    solid = of.pitching_run(1.4, mesh="smoke")
    of.write_case(solid, tmp_path / "solid", TEMPLATE_DIR)
    assert _entry((tmp_path / "solid" / "constant" / "dynamicMeshDict").read_text(), "motionSolver") == "solidBody"
    assert not (tmp_path / "solid" / "0" / "pointDisplacement").exists()
    assert "cellDisplacement" not in (tmp_path / "solid" / "system" / "fvSolution").read_text()


def test_mesh_motion_is_checked_and_recorded_only_where_it_matters():
    with pytest.raises(ValueError, match="mesh_motion"):
        of.pitching_run(0.7, mesh="smoke", mesh_motion="sliding")
    assert of.pitching_run(0.7, mesh="smoke", mesh_motion="morphing").to_dict()["mesh_motion"] == "morphing"
    # a solid-body case's record is the one written before the option (so same_run still holds)
    assert "mesh_motion" not in of.pitching_run(0.7, mesh="smoke").to_dict()
    # the two are different cases, so they get different case folders
    assert of.pitching_run(0.7, mesh="smoke").name == "pitch_15pm10_k0.7000_smoke"
    assert of.pitching_run(0.7, mesh="smoke", mesh_motion="morphing").name == "pitch_15pm10_k0.7000_smoke_morphing"
    # a steady angle does not move: no mesh_motion in its record, on either set-up
    assert "mesh_motion" not in of.steady_run(4.0, mesh="smoke", mesh_motion="morphing").to_dict()
    assert "mesh_motion" not in of.steady_urans_run(8.0).to_dict()
    assert of.TRANSITION_SETUP["mesh_motion"] == "morphing"



def test_transition_pitching_runs_at_the_pitching_courant_limit(tmp_path):
    """The transition set-up's pitching cases run at Co <= 5, its steady points at Co <= 20; a
    run's own max_courant still wins (docs/cfd.md, "the time step of a pitching run")."""
    run = of.transition_pitching_run(0.7, cycles=3)
    assert run.max_courant == of.TRANSITION_PITCHING_COURANT < of.TRANSITION_SETUP["max_courant"]
    assert of.steady_urans_run(8.0).max_courant == of.TRANSITION_SETUP["max_courant"]
    assert (run.mesh_motion, run.turbulence_model, run.pressure_tolerance) == ("morphing", "kOmegaSSTLM", "loose")
    assert run.wall.resolved and run.mesh == of.TRANSITION_SETUP["mesh"]
    of.write_case(run, tmp_path / "case", TEMPLATE_DIR)
    assert float(_entry((tmp_path / "case" / "system" / "controlDict").read_text(), "maxCo")) == 5.0
    assert of.transition_pitching_run(0.7, max_courant=10.0).max_courant == 10.0

@pytest.mark.cfd
@needs_openfoam
def test_morphing_mesh_turns_the_aerofoil_rigidly_and_keeps_the_far_field(tmp_path):
    """A quarter of a k = 1.4 cycle on the smoke mesh (the case writes its fields every quarter): the aerofoil's points are its first points
    turned by -amplitude sin(omega t) about the quarter chord (to the solver's tolerance), the far
    field's have not moved."""
    run = of.pitching_run(1.4, mesh="smoke", mesh_motion="morphing", cycles=0.25)
    case = tmp_path / run.name
    result = of.run_case(run, case, TEMPLATE_DIR, niceness=10)
    assert np.all(np.isfinite(result.history.cl))
    times = sorted((p for p in case.iterdir() if re.fullmatch(r"[0-9.e+-]+", p.name) and p.name != "0"),
                   key=lambda p: float(p.name))
    last = times[-1]
    t = float(last.name)
    assert t == pytest.approx(run.end_time, rel=1e-6)
    angle = -math.radians(run.motion.alpha_amplitude_deg) * math.sin(run.motion.angular_frequency * t)
    assert abs(angle) > math.radians(5.0)          # a real rotation, not a few degrees
    c, s = math.cos(angle), math.sin(angle)
    origin = np.array([0.25 * run.chord, 0.0])
    before = of.read_patch_points(case)[:, :2] - origin
    after = of.read_patch_points(case, time=last.name)[:, :2] - origin
    turned = before @ np.array([[c, s], [-s, c]])
    assert np.max(np.abs(after - turned)) < 1e-9 * run.chord
    far_before, far_after = of.read_patch_points(case, "farfield"), of.read_patch_points(case, "farfield", last.name)
    assert np.array_equal(far_before, far_after)
    with pytest.raises(FileNotFoundError, match="no mesh points"):
        of.read_patch_points(case, time="0")


@pytest.mark.cfd
@needs_openfoam
def test_morphing_and_solid_body_give_the_same_loads_where_the_far_field_is_near(tmp_path):
    """Half a k = 1.4 cycle on the smoke mesh (far field at 10 c, where the solid-body far field
    moves at about 5 U): the two mesh motions are two ways to pitch the same section, and their
    c_l and c_m agree (measured within 0.02 and 0.007; on the wall-function study's 16 c coarse
    mesh within 0.01)."""
    histories = {}
    for motion in of.MESH_MOTIONS:
        run = of.pitching_run(1.4, mesh="smoke", mesh_motion=motion, cycles=0.5)
        histories[motion] = of.run_case(run, tmp_path / run.name, TEMPLATE_DIR, niceness=10).history
    solid, morphing = histories["solid_body"], histories["morphing"]
    t = np.linspace(0.05, 0.5, 40) * 2 * math.pi / run.motion.angular_frequency
    cl = [np.interp(t, h.time, h.cl) for h in (solid, morphing)]
    cm = [np.interp(t, h.time, h.cm) for h in (solid, morphing)]
    assert np.ptp(cl[0]) > 2.0                      # a loop: c_l from about 2.5 down to 0
    assert np.max(np.abs(cl[0] - cl[1])) < 0.05
    assert np.max(np.abs(cm[0] - cm[1])) < 0.02
