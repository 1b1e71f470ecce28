"""Two-dimensional URANS of a pitching aerofoil with OpenFOAM, as data for the GK identification.

Engine (:mod:`.engine`): OpenFOAM v1912 from the Debian packages (``apt-get install -y openfoam``),
found by :func:`find_openfoam` (programs on the PATH, ``WM_PROJECT_DIR=/usr/share/openfoam``).
Nothing else in gkflight needs it.

Case (:class:`CfdRun`, written by :func:`write_case` from the dictionary templates of
``cases/cfd/templates``; :mod:`.case`):

* geometry: a NACA 4-digit section (closed trailing edge) or a Selig/Lednicer coordinate
  file (:mod:`gkflight.identification.section_geometry`);
* mesh (:mod:`.mesh`): a structured C-grid of six blockMesh blocks (upper/lower x front/rear/wake)
  with spline edges through the section, far field at ``farfield_chords`` chords; the first-cell
  height h1 follows from a target mean wall y+ with the flat-plate skin friction
  c_f = 0.026 Re_c^(-1/7) (Schlichting) calibrated on measured runs per wall function
  (:data:`WALL_FUNCTIONS`): y+_mean = a (y+_fp)^b,  y+_fp = (h1 / 2) U sqrt(c_f / 2) / nu
  (:func:`yplus_estimate`; Spalding: a = 1.477, b = 0.85);
* physics: incompressible k-omega SST, wall functions (nutUSpaldingWallFunction by default,
  or nutkWallFunction; kqRWallFunction, omegaWallFunction), or on a wall-resolved mesh
  (:func:`resolved_wall_mesh`, y+ <= 1, wall treatment "low_re") the Langtry-Menter transition
  model ``kOmegaSSTLM`` (``CfdRun(turbulence_model="kOmegaSSTLM", wall_function="low_re")``),
  free-stream far field; steady angles with simpleFoam, pitching with pimpleFoam and a
  solid-body rotation of the whole mesh about the quarter chord,
  alpha(t) = alpha_mean + amplitude sin(omega t) (the project's :class:`PitchingMotion`);
* output: ``forceCoeffs`` (c_l, c_d in wind axes, c_m about c/4 positive nose-up), ``yPlus``.

:func:`run_case` (:mod:`.runner`) meshes (blockMesh, checkMesh), runs (serial, or decomposePar +
mpirun), keeps the log, and resumes from the latest written time; :func:`read_force_history`
(:mod:`.results`) reads the forces of all restarts; :func:`cycle_record` phase-averages the cycles
after the first into a one-cycle periodic :class:`TimeHistory`; :func:`write_record` writes it as
``NAME.csv`` with the sidecar ``NAME.meta.json`` that
:func:`gkflight.identification.data.read_record` and ``gkflight identify-transient`` read.
:mod:`.polymesh` reads mesh points back from ``constant/polyMesh``.
"""
from gkflight.identification.openfoam.case import (C_MU, CASE_SPEC, FIELD_FILES, KINEMATIC_VISCOSITY_AIR,
                                                   PITCHING_ONLY_FIELDS, REYNOLDS_RANGE, TRANSITION_FIELDS,
                                                   TRANSITION_MODELS, TURBULENCE_INTENSITY_RANGE, TURBULENCE_MODELS,
                                                   MESH_MOTIONS, PRESSURE_TOLERANCES, STEADY_SOLVERS, TRANSITION_SETUP,
                                                   TRANSITION_PITCHING_COURANT, URANS_STEADY_FIELDS, CfdRun, pitching_run,
                                                   steady_run, steady_urans_run, transition_pitching_run,
                                                   transition_onset_momentum_thickness_reynolds, write_case)
from gkflight.identification.openfoam.engine import (INSTALL_HINT, PROJECT_DIR_CANDIDATES, CfdRunError, OpenFoam,
                                                     OpenFoamNotFound, find_openfoam, openfoam_available)
from gkflight.identification.openfoam.mesh import (DEFAULT_WALL_FUNCTION, FLAT_PLATE_WALL_CELL, MESH_LEVELS,
                                                   RESOLVED_WAKE_ASPECT_RATIO, RESOLVED_WALL_MAX_GROWTH, SPAN_CHORDS, WALL_FUNCTION_YPLUS_RANGE, WALL_FUNCTIONS,
                                                   YPLUS_COEFFICIENT, YPLUS_EXPONENT, MeshSpec, WallFunction,
                                                   block_mesh_dict, first_cell_height, flat_plate_yplus,
                                                   geometric_ratio, mesh_first_cell_height, mesh_spec,
                                                   resolved_wall_mesh, skin_friction, wall_function, yplus_estimate,
                                                   DEFAULT_RESOLVED_MESH, RESOLVED_MESH_LEVELS, with_farfield)
from gkflight.identification.openfoam.polymesh import read_patch_points
from gkflight.identification.openfoam.results import (SteadyGate, SteadyResult, cycle_changes, cycle_record, force_files,
                                                      measured_yplus, read_force_history, read_yplus_rows,
                                                      solver_cpu_time, steady_coefficients, GATE_TOLERANCE, steady_gate, window_means,
                                                      write_history_csv, write_record)
from gkflight.identification.openfoam.runner import (FINISHED_MARK, FOAM_INVALID_PATH, CaseResult, check_mesh_report, extends_run,
                                                     run_case, same_run, stored_run)
from gkflight.identification.openfoam.steady_points import (POLAR_COLUMNS, SteadyPoint, polar_angles_deg, polar_csv,
                                                    read_polar_points, run_steady_point, settled_points)
from gkflight.identification.quasistatic import SteadyShapeFit, fit_drag_and_moment
from gkflight.identification.section_geometry import (CoordinateSection, Naca4, SectionFileError,
                                                      distance_to_polyline, is_coordinate_file, section_geometry)

__all__ = [
    # engine
    "INSTALL_HINT", "PROJECT_DIR_CANDIDATES", "OpenFoamNotFound", "CfdRunError", "OpenFoam", "find_openfoam",
    "openfoam_available",
    # mesh
    "SPAN_CHORDS", "WALL_FUNCTION_YPLUS_RANGE", "skin_friction", "WallFunction", "WALL_FUNCTIONS",
    "DEFAULT_WALL_FUNCTION", "YPLUS_COEFFICIENT", "YPLUS_EXPONENT", "wall_function", "flat_plate_yplus",
    "first_cell_height", "yplus_estimate", "MeshSpec", "FLAT_PLATE_WALL_CELL", "MESH_LEVELS", "mesh_spec",
    "geometric_ratio", "mesh_first_cell_height", "RESOLVED_WALL_MAX_GROWTH", "RESOLVED_WAKE_ASPECT_RATIO",
    "resolved_wall_mesh", "block_mesh_dict", "DEFAULT_RESOLVED_MESH", "RESOLVED_MESH_LEVELS", "with_farfield",
    # case
    "KINEMATIC_VISCOSITY_AIR", "REYNOLDS_RANGE", "CASE_SPEC", "CfdRun", "PITCHING_ONLY_FIELDS", "pitching_run",
    "steady_run", "FIELD_FILES", "write_case", "TURBULENCE_MODELS", "TRANSITION_MODELS", "TURBULENCE_INTENSITY_RANGE",
    "C_MU", "TRANSITION_FIELDS", "transition_onset_momentum_thickness_reynolds", "STEADY_SOLVERS",
    "MESH_MOTIONS", "PRESSURE_TOLERANCES", "TRANSITION_SETUP", "URANS_STEADY_FIELDS", "steady_urans_run",
    "TRANSITION_PITCHING_COURANT", "transition_pitching_run",
    # steady_points
    "SteadyPoint", "run_steady_point", "settled_points", "POLAR_COLUMNS", "polar_csv", "read_polar_points", "polar_angles_deg",
    # runner
    "FINISHED_MARK", "FOAM_INVALID_PATH", "CaseResult", "check_mesh_report", "stored_run", "same_run", "extends_run", "run_case",
    # results
    "force_files", "read_force_history", "read_yplus_rows", "measured_yplus", "SteadyResult",
    "steady_coefficients", "SteadyGate", "GATE_TOLERANCE", "steady_gate", "window_means", "cycle_record", "cycle_changes",
    "write_record", "write_history_csv", "solver_cpu_time",
    # polymesh
    "read_patch_points",
    # kept here for the callers of the single module this package was
    "SteadyShapeFit", "fit_drag_and_moment", "CoordinateSection", "Naca4", "SectionFileError",
    "distance_to_polyline", "is_coordinate_file", "section_geometry",
]
