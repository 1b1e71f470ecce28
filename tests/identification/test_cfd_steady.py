"""Steady angles as URANS behind the convergence gate, on the wall-resolved transition set-up:
the mesh of the trials, the far-field meshes, the written case, bad input, the gated polar.

Tests marked ``cfd`` run OpenFOAM and skip with the reason when it is absent."""
import math

import numpy as np
import pytest

from gkflight.cases.cfd import CFD_DIR, TEMPLATE_DIR
from gkflight.cases.studies.cfd_steady import compare_with_reference, reference_polar, run_steady_sweep
from gkflight.identification import openfoam as of

needs_openfoam = pytest.mark.skipif(not of.openfoam_available(),
                                    reason="OpenFOAM not installed (apt-get install -y openfoam)")
TRIAL = CFD_DIR / "transition_trials" / "setup_t06b"


def _body(text: str) -> str:
    return text.split("// Written by gkflight (identification/openfoam.py).", 1)[1]


def test_default_resolved_mesh_is_the_trial_mesh_number_for_number(tmp_path):
    """The "resolved" level writes the blockMeshDict of trial t06b (48/112/32/64 cells, h1 1e-4 c,
    wall layer 0.05 c, LE cell 0.00225 c, wake outflow cell 0.01 c) character for character."""
    run = of.steady_urans_run(8.0, mesh="resolved")
    info = of.write_case(run, tmp_path / "a8", TEMPLATE_DIR)
    assert _body((tmp_path / "a8" / "system" / "blockMeshDict").read_text()) == \
        _body((TRIAL / "system" / "blockMeshDict").read_text())
    assert info["cells"] == 24576 and info["first_cell_height_c"] == pytest.approx(1e-4)
    assert info["leading_edge_cell_c"] == pytest.approx(0.00225) and info["wall_layer_cells"] == 32
    assert info["yplus_estimate"] <= 1.0


def test_urans_steady_case_writes_the_trial_solver_settings(tmp_path):
    run = of.steady_urans_run(8.0, mesh="resolved")
    of.write_case(run, tmp_path / "a8", TEMPLATE_DIR)
    case = tmp_path / "a8"
    control = (case / "system" / "controlDict").read_text()
    assert "application     pimpleFoam;" in control and "adjustTimeStep  yes;" in control
    convective = run.chord / run.airspeed
    assert f"endTime         {30 * convective:.10g};" in control
    assert f"writeInterval   {5 * convective:.10g};" in control  # a restart point every window
    assert f"maxDeltaT       {0.03 * convective:.6g};" in control and "maxCo           20;" in control
    schemes = (case / "system" / "fvSchemes").read_text()
    assert "default         Euler;" in schemes and "bounded" not in schemes
    solution = (case / "system" / "fvSolution").read_text()
    p_block, final_block = solution.split("pFinal")[0].split("    p\n")[1], solution.split("pFinal")[1].split("}")[0]
    assert "tolerance        1e-06;" in p_block and "relTol           0.05;" in p_block
    assert "tolerance        1e-06;" in final_block and "relTol           0.02;" in final_block
    assert not (case / "constant" / "dynamicMeshDict").exists()  # a fixed mesh
    assert "kOmegaSSTLM" in (case / "constant" / "turbulenceProperties").read_text()
    assert run.name == "steady_alpha+08.00_resolved_urans"
    assert {"steady_solver", "convective_times", "averaging_window_convective", "pressure_tolerance"} <= set(run.to_dict())


def test_simplefoam_and_pitching_cases_are_unchanged_by_the_urans_options(tmp_path):
    """The cases written before the URANS steady mode are the same cases (case.json and the
    pitching fvSolution: p 1e-7 / relTol 0.01, pFinal relTol 0)."""
    steady = of.steady_run(4.0).to_dict()
    assert not {"steady_solver", "convective_times", "averaging_window_convective", "pressure_tolerance"} & set(steady)
    pitching = of.pitching_run(0.35)
    assert "pressure_tolerance" not in pitching.to_dict() and "convective_times" not in pitching.to_dict()
    of.write_case(pitching, tmp_path / "p", TEMPLATE_DIR)
    solution = (tmp_path / "p" / "system" / "fvSolution").read_text()
    final_block = solution.split("pFinal")[1].split("}")[0]
    assert "tolerance        1e-07;" in solution.split("pFinal")[0] and "relTol           0.01;" in solution
    assert "relTol           0;" in final_block


def test_default_setup_has_its_far_field_at_80_chords():
    run = of.steady_urans_run(4.0)
    assert run.mesh == of.with_farfield("resolved", 80.0) and run.name == "steady_alpha+04.00_resolved_ff80_urans"
    assert run.turbulence_model == "kOmegaSSTLM" and run.wall.resolved and run.yplus_estimate <= 1.0


def test_farfield_meshes_keep_the_wall_and_grow_the_outer_cells():
    base = of.mesh_spec("resolved")
    assert of.with_farfield("resolved", 16.0) is base
    rows = []
    for chords in (40.0, 80.0):
        mesh = of.with_farfield("resolved", chords)
        text, info = of.block_mesh_dict(of.Naca4.parse("naca0012"), mesh, 0.25, 3e5, of.wall_function("low_re"))
        rows.append(info)
        assert mesh.name == f"resolved_ff{chords:g}" and info["farfield_chords"] == chords
        assert info["wall_layer_cells"] == 32 and info["first_cell_height_c"] == pytest.approx(1e-4)
        assert info["wall_layer_growth_ratio"] == pytest.approx(1.1433, abs=1e-4)
        assert mesh.wake_outflow_cell_c == pytest.approx(0.01 * chords / 16)
        assert f"({0.25 + 0.25 * chords:.10g} 0 0)" in text  # the outflow at R behind the TE
    _, base_info = of.block_mesh_dict(of.Naca4.parse("naca0012"), base, 0.25, 3e5, of.wall_function("low_re"))
    for info in rows:  # the outer growth stays within 1 % of the 16 c mesh's
        assert info["normal_growth_ratio_outside_layer"] == pytest.approx(base_info["normal_growth_ratio_outside_layer"],
                                                                          rel=0.01)
    assert rows[0]["cells"] < rows[1]["cells"]


@pytest.mark.parametrize("options, message", [
    ({"averaging_window_convective": 0.5}, r"averaging_window_convective must be >= 1 convective time \(c / U\)"),
    ({"convective_times": 8.0}, r"convective_times must be >= two averaging windows \(2 x 5 c / U\), got 8"),
    ({"steady_solver": "rhoSimpleFoam"}, r"steady_solver must be one of simpleFoam, pimpleFoam"),
    ({"pressure_tolerance": "medium"}, r"pressure_tolerance must be one of tight, loose"),
    ({"wall_function": "spalding", "mesh": "coarse"}, r"transition model: it needs a wall-resolved mesh"),
    ({"turbulence_intensity": 0.15}, r"turbulence_intensity must be in 0.0001..0.1 \(0.01..10 %\)"),
    ({"turbulence_intensity": 1e-5}, r"turbulence_intensity must be in 0.0001..0.1 \(0.01..10 %\)"),
])
def test_bad_urans_input_is_a_clear_error(options, message):
    with pytest.raises(ValueError, match=message):
        of.steady_urans_run(8.0, **options)


def _point(alpha, cl, settled):
    gate = of.SteadyGate(settled, cl, 0.01, 0.0, cl, 0.0 if settled else 0.05, 0.0 if settled else 0.2,
                         math.nan if settled else 0.4, 5.0, 0.01, 30.0)
    return of.SteadyPoint(alpha, gate, f"a{alpha:g}", 100.0, 1000, 24576, {"mean": 0.5, "max": 2.0}, 50.0)


def test_unsettled_points_are_written_but_never_in_the_fitted_polar(tmp_path):
    points = [_point(8.0, 0.85, True), _point(16.0, 0.6, False), _point(4.0, 0.44, True)]
    assert [p.alpha_deg for p in of.settled_points(points)] == [4.0, 8.0]
    assert [p.cl_std for p in points] == [0.0, math.inf, 0.0]  # the pitching study's settled test drops 16 deg
    lines = of.polar_csv(points, tmp_path / "polar.csv").read_text().splitlines()
    assert lines[0].split(",") == list(of.POLAR_COLUMNS)
    assert [line.split(",")[0] for line in lines[1:]] == ["4", "8", "16"]
    assert lines[3].split(",")[4] == "0" and lines[3].split(",")[6] == "0.2"  # unsettled, with its amplitude


def test_comparison_with_the_measured_polar():
    alpha, cl = reference_polar()
    assert cl[alpha == 8.0][0] == pytest.approx(0.8542)
    exact = compare_with_reference(alpha[alpha <= 16], cl[alpha <= 16])
    assert exact["cl_4"]["relative_error"] == 0 and exact["cl_max"]["relative_error"] == 0
    assert exact["stall_alpha_deg"]["reference"] == 10.0 and exact["stall_alpha_deg"]["difference_deg"] == 0
    shifted = compare_with_reference([0, 4, 8, 12, 14], [0, 0.5, 0.8, 1.05, 0.7])
    assert shifted["cl_4"]["relative_error"] == pytest.approx(0.5 / 0.44 - 1)
    assert shifted["stall_alpha_deg"]["difference_deg"] == 2.0
    assert shifted["cl_max"]["relative_error"] == pytest.approx(1.05 / 0.9811 - 1)


@pytest.mark.cfd
@pytest.mark.slow
@needs_openfoam
def test_post_stall_point_with_a_short_window_is_reported_unsteady(tmp_path):
    """A post-stall angle (20 deg) with a window of 1 c / U on the smoke-size resolved mesh sheds:
    it is reported unsteady (amplitude, Strouhal) and is not part of the fitted polar."""
    mesh = of.resolved_wall_mesh("smoke", 3e5, 0.25)
    summary = run_steady_sweep(tmp_path / "out", alpha_deg=(20.0,), mesh=mesh, farfield_chords=None,
                               max_convective_times=6.0, niceness=19,
                               run_options={"convective_times": 6.0, "averaging_window_convective": 1.0},
                               verbose=False)
    (row,) = summary["points"]
    assert not row["settled"] and row["cl_change_last_window"] >= 0.01
    assert row["cl_amplitude"] > 0.01 and math.isfinite(row["strouhal"])
    assert summary["settled_alpha_deg"] == [] and summary["unsettled_alpha_deg"] == [20.0]
    assert "validation" not in summary
    lines = (tmp_path / "out" / "polar.csv").read_text().splitlines()
    assert lines[1].split(",")[4] == "0"


def test_sustained_freestream_turbulence_writes_the_decay_control_of_the_far_field_values(tmp_path):
    run = of.steady_urans_run(8.0, mesh="resolved", sustain_freestream_turbulence=True)
    of.write_case(run, tmp_path / "dc", TEMPLATE_DIR)
    text = (tmp_path / "dc" / "constant" / "turbulenceProperties").read_text()
    k = 1.5 * (run.turbulence_intensity * run.airspeed) ** 2
    omega = math.sqrt(k) / (of.C_MU ** 0.25 * run.turbulence_length_scale_c * run.chord)
    assert "kOmegaSSTLMCoeffs" in text and "decayControl    yes;" in text
    assert f"kInf            {k:.8g};" in text and f"omegaInf        {omega:.8g};" in text
    assert f"internalField   uniform {k:.8g};" in (tmp_path / "dc" / "0" / "k").read_text()  # the same far field
    assert run.name.endswith("_urans_sustained") and run.to_dict()["sustain_freestream_turbulence"] is True
    plain = of.steady_urans_run(8.0, mesh="resolved")
    assert "sustain_freestream_turbulence" not in plain.to_dict()
    of.write_case(plain, tmp_path / "plain", TEMPLATE_DIR)
    assert "decayControl" not in (tmp_path / "plain" / "constant" / "turbulenceProperties").read_text()


@pytest.mark.cfd
@pytest.mark.slow
@needs_openfoam
def test_default_transition_setup_at_4_deg_has_the_thin_aerofoil_lift_slope_on_a_resolved_wall(tmp_path):
    """One gated steady angle on the default set-up (:data:`openfoam.TRANSITION_SETUP`): it settles,
    c_l / alpha (c_l(0) = 0 by symmetry) is within 10 % of 2 pi, and the measured mean wall y+ is
    <= 1 (about 10 min of one core)."""
    run = of.steady_urans_run(4.0)
    point = of.run_steady_point(run, tmp_path / run.name, TEMPLATE_DIR, max_convective_times=50.0, niceness=19)
    assert point.settled, point.gate
    slope = point.cl / math.radians(4.0)
    assert abs(slope / (2 * math.pi) - 1) <= 0.10, slope / (2 * math.pi)
    assert point.yplus["mean"] <= 1.0, point.yplus


def test_solver_cpu_time_adds_the_last_execution_time_of_every_restart(tmp_path):
    log = ("\n// gkflight: pimpleFoam (2026-12-24 08:00:00)\nTime = 0.1\nExecutionTime = 10.5 s  ClockTime = 20 s\n"
           "Time = 0.2\nExecutionTime = 21.25 s  ClockTime = 41 s\n"
           "\n// gkflight: pimpleFoam (2026-12-24 09:00:00)\nTime = 0.3\nExecutionTime = 4 s  ClockTime = 9 s\n")
    (tmp_path / "log.pimpleFoam").write_text(log)
    assert of.solver_cpu_time(tmp_path, "pimpleFoam") == pytest.approx(25.25)
    assert of.solver_cpu_time(tmp_path, "simpleFoam") == 0.0


def test_cfd_pitching_refuses_an_unknown_setup_before_any_cfd(tmp_path):
    from gkflight.cases.studies.cfd_pitching import run_cfd_pitching

    with pytest.raises(ValueError, match=r"setup must be one of wall_function, transition, got 'les'"):
        run_cfd_pitching(tmp_path / "x", setup="les", verbose=False)
    assert not (tmp_path / "x").exists()


SHIPPED_POLAR = CFD_DIR / "naca0012_re3e5_transition" / "polar" / "polar.csv"


def _setup_runs(angles):
    """The steady URANS runs of the default transition set-up (the shipped sweep's names)."""
    return [of.steady_urans_run(a, **of.TRANSITION_SETUP) for a in angles]


def test_a_polar_read_back_is_the_polar_that_was_written(tmp_path):
    runs = _setup_runs((4.0, 16.0))
    written = [of.SteadyPoint(r.alpha_deg, _point(r.alpha_deg, cl, ok).gate, r.name, 123.4, 4321, r.mesh.cells,
                              {"mean": 0.61, "max": 2.5}, 77.5) for r, cl, ok in zip(runs, (0.44, 0.6), (True, False))]
    path = of.polar_csv(written, tmp_path / "polar.csv")
    read = of.read_polar_points(path, runs[::-1])  # matched by case, in the runs' order
    assert [p.alpha_deg for p in read] == [16.0, 4.0]
    for a, b in zip(written[::-1], read):
        assert (b.settled, b.cl, b.cd, b.cm, b.case_name, b.time_steps, b.cells) == \
               (a.settled, a.cl, a.cd, a.cm, a.case_name, a.time_steps, a.cells)
        assert (b.gate.cl_amplitude, b.gate.relative_change, b.gate.window_convective, b.gate.end_convective) == \
               (a.gate.cl_amplitude, a.gate.relative_change, a.gate.window_convective, a.gate.end_convective)
        assert math.isnan(b.gate.strouhal) == math.isnan(a.gate.strouhal)
        assert (b.wall_time_s, b.cpu_time_s, b.yplus) == (a.wall_time_s, a.cpu_time_s, a.yplus)
    assert [p.cl_std for p in read] == [math.inf, 0.0]  # the unsettled point stays out of a fitted polar
    assert of.polar_angles_deg(path) == [4.0, 16.0]


def test_the_shipped_sweep_reads_back_and_writes_the_same_file(tmp_path):
    angles = of.polar_angles_deg(SHIPPED_POLAR)
    points = of.read_polar_points(SHIPPED_POLAR, _setup_runs(angles))
    assert [p.alpha_deg for p in of.settled_points(points)] == [8.0, 10.0, 12.0, 14.0, 16.0]
    again = of.polar_csv(points, tmp_path / "polar.csv")
    assert again.read_text() == SHIPPED_POLAR.read_text()


def test_a_polar_of_another_setup_or_a_bad_file_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match=r"no row for case steady_alpha\+08\.00_resolved_coarse_urans "
                                         r"\(alpha 8 deg\): the polar must come from a sweep of the same set-up"):
        of.read_polar_points(SHIPPED_POLAR, [of.steady_urans_run(8.0, **{**of.TRANSITION_SETUP, "mesh": "resolved_coarse"})])
    lines = SHIPPED_POLAR.read_text().splitlines()
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([lines[0], lines[1], lines[2].replace(",0.389456,", ",x,")]) + "\n")
    with pytest.raises(ValueError, match=r"bad\.csv: line 3 \(case steady_alpha\+04\.00_resolved_ff80_urans\): "):
        of.read_polar_points(bad, _setup_runs((4.0,)))
    bad.write_text(lines[0].replace(",strouhal", "") + "\n")
    with pytest.raises(ValueError, match=r"bad\.csv: line 1: missing column\(s\) strouhal"):
        of.read_polar_points(bad, _setup_runs((4.0,)))
    with pytest.raises(FileNotFoundError, match=r"nothere\.csv: no such polar file"):
        of.polar_angles_deg(tmp_path / "nothere.csv")


def test_cfd_pitching_reads_a_polar_only_on_the_transition_setup(tmp_path):
    from gkflight.cases.studies.cfd_pitching import run_cfd_pitching

    with pytest.raises(ValueError, match=r"^polar_file reads a gated URANS sweep: it needs setup 'transition', "
                                         r"got 'wall_function'"):
        run_cfd_pitching(tmp_path / "x", polar_file=SHIPPED_POLAR, verbose=False)
    assert not (tmp_path / "x").exists()
