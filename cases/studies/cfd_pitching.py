"""Study ``gkflight cfd-pitching``: GK delays t1, t2 from OpenFOAM URANS of the pitching section.

Steps (every CFD case resumable under ``OUT/cases/<case>``; a rerun reuses finished cases):

1. steady sweep (simpleFoam, k-omega SST, wall functions) -> ``polar.csv``;
2. quasistatic re-identification of the section from the sweep, as the seed did for its CFD:
   c_l = p0 (E a + F) + (1 - p0) A sin(|a| + D), p0 of width w_plus, valid on the swept range
   (``valid_alpha_deg``), on the angles that settled (post-stall RANS iterations that keep
   oscillating have no steady solution: their averages are reported, not fitted);
3. pitching runs alpha = alpha_mean + amplitude sin(omega t) at each k (pimpleFoam, solid-body
   rotation about c/4), the first cycle discarded, the others phase-averaged ->
   ``records/<case>.csv`` + ``.meta.json`` (one periodic cycle, readable by
   ``gkflight identify-transient``) and the raw history ``histories/<case>.csv``;
4. t1, t2 fitted (IPOPT) to the c_l loops at k <= ``--fit-max-k``; loops above it (k = 1.40)
   only scored: the breakdown of the model;
5. ``loops.png`` (CFD loop, GK fit, quasistatic; seed Figs 3.5-3.8), ``polar.png``,
   ``summary.json`` (t1, t2, intervals, rms per k, dynamic/steady c_l,max, loop areas, wall
   time per case, mesh), ``aerofoil.json`` (the CFD section with the fitted delays).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gkflight.cases.cfd import TEMPLATE_DIR
from gkflight.cases.studies.arguments import Range, positive
from gkflight.cases.studies.run_folder import (output_folder, save_figure, use_headless_backend, write_json,
                                            write_parameters_if_converged)
from gkflight.dynamics.aerofoil import mixed, p0
from gkflight.dynamics.pitching import loop_area
from gkflight.identification import openfoam
from gkflight.identification.data import TimeHistory, read_record
from gkflight.identification.quasistatic import fit_drag_and_moment
from gkflight.identification.tables import ArgumentError, literal
from gkflight.dynamics.aerofoil import AerofoilParameters
from gkflight.identification.transient import SectionModel, TransientFit, fit_delays, fit_section_to_record

__all__ = ["COMMAND", "RESUMABLE", "HELP", "SEED_REDUCED_FREQUENCIES", "DEFAULT_STEADY_ALPHA_DEG", "FIT_MAX_K",
           "AVERAGED_CYCLES", "SETTLED_CL_STD", "SMOKE", "FULL_STUDY", "SMOKE_RUN_OPTIONS", "FLAGS", "SweepNotSettled", "SETUPS", "MAX_CONVECTIVE_TIMES", "CfdPitchingResult", "lift_slope", "plot_polar",
           "run_cfd_pitching", "aircraft_section_output", "add_arguments", "run"]

COMMAND = "cfd-pitching"
RESUMABLE = True  # reruns in place into its folder; finished cases are reused (cases/studies/run_folder.py)
HELP = "OpenFOAM URANS of the pitching section: steady sweep, pitching loops, GK delays t1, t2"
SEED_REDUCED_FREQUENCIES = (0.175, 0.35, 0.70, 1.40)
DEFAULT_STEADY_ALPHA_DEG = (0.0, 4.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 24.0, 28.0)
FIT_MAX_K = 0.70  # the seed's validity limit of the model
AVERAGED_CYCLES = 2  # the record of a case: the phase average of its last two complete cycles (never the first)
#: A steady angle whose c_l still oscillates by more than this (std over the last 25% of the
#: iterations) has no steady solution; its average is not used by the section fit.
SETTLED_CL_STD = 0.1
#: transition set-up: a steady URANS point not settled by then (c / U) is reported unsteady
MAX_CONVECTIVE_TIMES = 50.0

# --smoke: the whole chain on a very coarse mesh with short runs (it tests the chain; the numbers are not physics)
SMOKE = {"mesh": "smoke", "steady_alpha_deg": (0.0, 5.0, 10.0, 15.0, 20.0, 25.0), "reduced_frequencies": (0.7, 1.4),
         "cycles": 2.0, "steady_iterations": 60, "min_steps_per_cycle": 60, "outer_correctors": 2, "max_courant": 10.0,
         "settled_cl_std": math.inf}  # 60 iterations settle nothing: every angle is fitted
#: The full study's settings (those --smoke replaces when they are not given).
FULL_STUDY = {"mesh": "coarse", "steady_alpha_deg": DEFAULT_STEADY_ALPHA_DEG,
              "reduced_frequencies": SEED_REDUCED_FREQUENCIES, "cycles": 3.0, "settled_cl_std": SETTLED_CL_STD}
SMOKE_RUN_OPTIONS = ("steady_iterations", "min_steps_per_cycle", "outer_correctors", "max_courant")
#: The command-line flag of each Python argument an error may name (ArgumentError.with_flags).
FLAGS = {"reduced_frequencies": "--k", "cycles": "--cycles", "steady_alpha_deg": "--steady-alpha-deg",
         "processes": "--processes", "aircraft_section": "--aircraft-section", "settled_cl_std": "--settled-cl-std", "polar_file": "--polar"}


class SweepNotSettled(ArgumentError, RuntimeError):
    """Too few steady angles settled for the section fit (the message names ``settled_cl_std``)."""


@dataclass(frozen=True)
class CfdPitchingResult:
    fit: TransientFit
    polar: tuple  # SteadyResult per angle
    records: tuple  # one-cycle TimeHistory per k
    cases: tuple  # CaseResult per case (steady first)
    summary: dict
    files: dict


def _polar_record(polar, run: openfoam.CfdRun) -> TimeHistory:
    """The steady sweep as a quasi-steady record for the section fit (angles ascending)."""
    alpha = np.radians([s.alpha_deg for s in polar])
    return TimeHistory(time=np.arange(len(polar), dtype=float), alpha=alpha, cl=np.array([s.cl for s in polar]),
                       cd=np.array([s.cd for s in polar]), cm=np.array([s.cm for s in polar]),
                       semichord=run.semichord, airspeed=run.airspeed, reynolds=run.reynolds,
                       source="steady CFD sweep", description="steady CFD sweep")


def lift_slope(polar, max_alpha_deg: float = 5.0) -> float:
    """Least-squares c_l slope (per rad) through the steady points with |alpha| <= max_alpha_deg."""
    chosen = [s for s in polar if abs(s.alpha_deg) <= max_alpha_deg + 1e-9 and _settled(s, math.inf)]
    if len(chosen) < 2:
        return float("nan")
    slope, _ = np.polyfit(np.radians([s.alpha_deg for s in chosen]), [s.cl for s in chosen], 1)
    return float(slope)


def _settled(point, settled_cl_std: float) -> bool:
    """Used by the section fit: a gated URANS point (openfoam.SteadyPoint) that passed its gate,
    or a simpleFoam point whose c_l std over the last iterations is <= ``settled_cl_std``."""
    if isinstance(point, openfoam.SteadyPoint):
        return point.settled
    return point.cl_std <= settled_cl_std


def _spread(point) -> float:
    """c_l spread of a steady point: the gate's amplitude (URANS) or the iterations' std."""
    return point.gate.cl_amplitude if isinstance(point, openfoam.SteadyPoint) else point.cl_std


def plot_polar(polar, fit: TransientFit, settled_cl_std: float = SETTLED_CL_STD):
    import matplotlib.pyplot as plt

    params = fit.quasistatic_model.parameters if fit.quasistatic_model else fit.model.parameters
    alpha = np.radians(np.linspace(min(s.alpha_deg for s in polar), max(s.alpha_deg for s in polar), 300))
    model = np.asarray(fit.model.coefficient(alpha, np.asarray(p0(alpha, params)), params), dtype=float)
    figure, (ax_cl, ax_cd, ax_cm) = plt.subplots(1, 3, figsize=(14, 4))
    for chosen, style, label in (([s for s in polar if _settled(s, settled_cl_std)], "ko", "steady CFD, settled (fitted)"),
                                 ([s for s in polar if not _settled(s, settled_cl_std)], "ks",
                                  "steady CFD, still oscillating (mean +- std; not fitted)")):
        if chosen:
            ax_cl.errorbar([s.alpha_deg for s in chosen], [s.cl for s in chosen], yerr=[_spread(s) for s in chosen],
                           fmt=style, mfc="none" if style == "ks" else "k", ms=4, capsize=2, label=label)
    ax_cl.plot(np.degrees(alpha), model, "C0-", label="GK quasistatic fit")
    ax_cl.plot(np.degrees(alpha), 2 * math.pi * alpha, "k:", lw=0.8, label="2 pi alpha")
    ax_cl.set_xlabel("alpha (deg)")
    ax_cl.set_ylabel("c_l")
    ax_cl.set_ylim(min(-0.2, min(s.cl for s in polar) - 0.2), max(s.cl for s in polar) + 0.4)
    ax_cl.legend(fontsize=8)
    ax_cl.grid(alpha=0.3)
    fitted = fit.parameters  # the section file: c_d, c_m fitted with the c_l fit's p0
    p_quasistatic = np.asarray(p0(alpha, fitted))
    for axis, name, label in ((ax_cd, "drag", "c_d"), (ax_cm, "moment", "c_m")):
        values = [getattr(s, {"drag": "cd", "moment": "cm"}[name]) for s in polar]
        settled = [_settled(s, settled_cl_std) for s in polar]
        axis.plot([s.alpha_deg for s, ok in zip(polar, settled) if ok], [v for v, ok in zip(values, settled) if ok],
                  "ko", ms=4, label="steady CFD, settled (fitted)")
        axis.plot([s.alpha_deg for s, ok in zip(polar, settled) if not ok],
                  [v for v, ok in zip(values, settled) if not ok], "ks", mfc="none", ms=4, label="still oscillating")
        axis.plot(np.degrees(alpha), np.asarray(mixed(alpha, p_quasistatic, getattr(fitted, name), fitted), dtype=float),
                  "C0-", label="GK quasistatic fit")
        axis.set_xlabel("alpha (deg)")
        axis.set_ylabel(label)
        axis.legend(fontsize=8)
        axis.grid(alpha=0.3)
    figure.tight_layout()
    return figure


def _study_inputs(reduced_frequencies, cycles, steady_alpha_deg, fit_max_k: float, processes: int):
    """(k ascending, cycles per k, steady angles ascending), checked before any CFD."""
    reduced_frequencies = [float(k) for k in reduced_frequencies]
    cycles_per_k = [float(c) for c in (cycles if isinstance(cycles, (list, tuple)) else [cycles])]
    if len(cycles_per_k) == 1:
        cycles_per_k *= len(reduced_frequencies)
    if len(cycles_per_k) != len(reduced_frequencies):
        raise ArgumentError(f"{{cycles}}: give one number or one per k ({len(reduced_frequencies)}), "
                            f"got {len(cycles_per_k)}", cycles="cycles")
    pairs = sorted(zip(reduced_frequencies, cycles_per_k))
    reduced_frequencies, cycles_per_k = [k for k, _ in pairs], [c for _, c in pairs]
    steady_alpha_deg = sorted(float(a) for a in steady_alpha_deg)
    if not reduced_frequencies or min(reduced_frequencies) <= 0:
        raise ArgumentError(f"{{k}}: every reduced frequency k must be > 0, got {reduced_frequencies}",
                            k="reduced_frequencies")
    if not any(k <= fit_max_k for k in reduced_frequencies):
        raise ArgumentError(f"{{k}}: no reduced frequency <= {fit_max_k:g} to fit t1, t2 on", k="reduced_frequencies")
    if len(steady_alpha_deg) < 5:
        raise ArgumentError(f"{{alpha}}: the section fit needs >= 5 steady angles, got {len(steady_alpha_deg)}",
                            alpha="steady_alpha_deg")
    if min(cycles_per_k) < 2:
        raise ArgumentError(f"{{cycles}} must be >= 2 (the first cycle is start-up), got {min(cycles_per_k)}",
                            cycles="cycles")
    if processes < 1:
        raise ArgumentError(f"{{processes}} must be >= 1, got {processes}", processes="processes")
    return reduced_frequencies, cycles_per_k, steady_alpha_deg


def _read_aircraft_section(path) -> AerofoilParameters | None:
    """The aircraft's section file, read before any CFD (a bad file fails here)."""
    if path is None:
        return None
    try:
        return AerofoilParameters.load_json(path)
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ArgumentError("{section} " + literal(f"{path}: not a readable aerofoil parameter file ({error})"),
                            section="aircraft_section") from error


def _write_polar(steady_cases, out: Path, settled_cl_std: float) -> tuple:
    """Steady coefficients of each case, written as ``polar.csv`` (``settled``: used by the fit)."""
    polar = tuple(openfoam.steady_coefficients(case.history) for case in steady_cases)
    (out / "polar.csv").write_text("alpha_deg,cl,cd,cm,cl_std,iterations,settled\n" + "".join(
        f"{s.alpha_deg:.6g},{s.cl:.8g},{s.cd:.8g},{s.cm:.8g},{s.cl_std:.4g},{s.iterations},"
        f"{int(s.cl_std <= settled_cl_std)}\n" for s in polar))
    return polar


#: Set-ups of the study: "wall_function" (simpleFoam steady points, k-omega SST with wall
#: functions, the first shipped study) and "transition" (gated URANS steady points and pitching
#: runs on the wall-resolved Langtry-Menter set-up, openfoam.TRANSITION_SETUP).
SETUPS = ("wall_function", "transition")


def _transition_runs(steady_alpha_deg, pitching, common: dict, farfield_chords):
    """The steady URANS runs and the pitching runs ((k, cycles, motion options) each) of the transition set-up."""
    options = dict(common)
    mesh = options.pop("mesh")
    options.pop("wall_function", None)
    options["mesh"] = openfoam.mesh_spec(mesh) if farfield_chords is None else openfoam.with_farfield(mesh, farfield_chords)
    steady = [openfoam.steady_urans_run(a, **options) for a in steady_alpha_deg]
    transient = [openfoam.transition_pitching_run(k, cycles=c, **motion, **options) for k, c, motion in pitching]
    return steady, transient


def _section_from_polar(polar, settled_cl_std: float, valid: tuple, run: openfoam.CfdRun, section_name: str):
    """Quasistatic re-identification from the settled steady angles: c_l by IPOPT, c_d and c_m by
    linear least squares with the c_l fit's p0.  Returns the model and its fit errors."""
    settled = [s for s in polar if _settled(s, settled_cl_std)]
    if len(settled) < 5:
        raise SweepNotSettled(f"only {len(settled)} of {len(polar)} steady angles settled (c_l std <= "
                              f"{settled_cl_std:g}); the section fit needs 5 (more iterations, other angles, or "
                              "{settled})", settled="settled_cl_std")
    section_model = fit_section_to_record(_polar_record(settled, run), target="lift", verbose=False)
    settled_alpha = np.radians([s.alpha_deg for s in settled])
    shapes = fit_drag_and_moment(settled_alpha, [s.cd for s in settled], [s.cm for s in settled],
                                 section_model.parameters, valid)
    lift_params = section_model.parameters
    lift_error = np.asarray(section_model.coefficient(settled_alpha, p0(settled_alpha, lift_params)),
                            dtype=float).ravel() - [s.cl for s in settled]
    section_fit = {"angles_deg": [round(s.alpha_deg, 9) for s in settled],
                   "rms": {"lift": float(np.sqrt(np.mean(lift_error ** 2))), **shapes.rms},
                   "max_error": {"lift": float(np.max(np.abs(lift_error))), **shapes.max_error},
                   "min_drag": shapes.min_drag}
    reynolds = run.reynolds
    angles = ', '.join(f'{a:g}' for a in section_fit['angles_deg'])
    section_model = type(section_model)(shapes.parameters.replace(
        valid_alpha_deg=valid, name=f"{section_name} CFD Re {reynolds:g}",
        description=f"{section_name} re-identified from steady OpenFOAM {run.turbulence_model} at Re {reynolds:g} "
                    f"({valid[0]:g}..{valid[1]:g} deg, settled angles {angles}): "
                    f"c_l by IPOPT, c_d (non-negative) and c_m by linear least squares with the c_l fit's p0; "
                    f"trailing-edge branches (|alpha| > 90 deg) are not identified"),
        "lift", True, f"re-identified from the steady CFD sweep ({valid[0]:g}..{valid[1]:g} deg)")
    return section_model, section_fit


def _pitching_records(pitching_runs, solve, out: Path, section_name: str, engine_version: str):
    """Solve each pitching case; write its one-cycle record (with sidecar) and raw history; read
    the record back as a user's identify-transient does.  Returns (cases, records, spreads)."""
    cases, records, spreads = [], [], []
    (out / "records").mkdir(exist_ok=True)
    (out / "histories").mkdir(exist_ok=True)
    for run in pitching_runs:
        case = solve(run)
        record, spread = openfoam.cycle_record(case.history, run.motion, discard_cycles=1,
                                               average_last=AVERAGED_CYCLES)
        path = openfoam.write_record(record, out / "records" / f"{run.name}.csv", section=section_name, motion=run.motion,
                                     source=f"gkflight cfd-pitching: OpenFOAM {engine_version} pimpleFoam k-omega SST, "
                                            f"mesh {run.mesh.name} ({run.mesh.cells} cells); {record.description}")
        openfoam.write_history_csv(case.history, out / "histories" / f"{run.name}.csv")
        cases.append(case)
        records.append(read_record(path))
        spreads.append(spread)
    return cases, records, spreads


def _per_k(records, pitching_cases, spreads, fit: TransientFit, steady_cl_max: float) -> list[dict]:
    rows = []
    for record, case, spread in zip(records, pitching_cases, spreads):
        score = next(s for s in fit.scores if s.name == record.name)
        rows.append({"k": record.reduced_frequency, "role": score.role, "case": case.run.name,
                     "rms_gk": score.rms_gk, "rms_quasistatic": score.rms_quasistatic,
                     "cl_max": float(record.cl.max()), "cl_max_over_steady": float(record.cl.max() / steady_cl_max),
                     "loop_area": loop_area(record.alpha, record.cl), "cycle_to_cycle_cl_spread": spread,
                     "cycle_changes": openfoam.cycle_changes(case.history, case.run.motion),
                     "wall_time_s": case.wall_time_s, "time_steps": case.time_steps,
                     "cycles": case.run.cycles, "wall_time_per_cycle_s": case.wall_time_s / case.run.cycles,
                     "yplus": case.yplus,
                     "reused": case.reused})
    return rows


def _summary(settings: dict, polar, steady_cases, pitching_cases, per_k, fit: TransientFit, section_fit: dict,
             run: openfoam.CfdRun, engine_version: str) -> dict:
    """summary.json: the inputs (``settings``, in order), the fit, the section fit, per k and per angle."""
    steady_cl_max = max(s.cl for s in polar if _settled(s, settings["settled_cl_std"]))
    mesh_info = openfoam.block_mesh_dict(run.geometry, run.mesh, run.chord, run.reynolds, run.wall)[1]
    cycles_per_k = settings["cycles_per_k"]
    return {"section": settings["section"], "section_geometry": settings["section_geometry"],
            "reynolds": settings["reynolds"], "chord_m": settings["chord_m"], "airspeed_m_s": run.airspeed, "alpha_mean_deg": settings["alpha_mean_deg"],
            "alpha_amplitude_deg": settings["alpha_amplitude_deg"],
            "cycles": cycles_per_k[0] if len(set(cycles_per_k)) == 1 else cycles_per_k,
            "averaged_cycles": AVERAGED_CYCLES,
            "setup": settings["setup"], "smoke": settings["smoke"], "fit_max_k": settings["fit_max_k"], "openfoam_version": engine_version,
            "wall_function": run.wall.law(),
            "mesh": {"level": run.mesh.name, **mesh_info}, "run_settings": settings["run_options"],
            "t1": fit.t1, "t2": fit.t2, "t1_interval_95": list(fit.t1_interval),
            "t2_interval_95": list(fit.t2_interval), "success": fit.success, "status": fit.status,
            "message": fit.message, "lift_slope_per_rad": lift_slope(polar),
            "lift_slope_over_2pi": lift_slope(polar) / (2 * math.pi), "steady_cl_max": steady_cl_max,
            "steady_alpha_cl_max_deg": max(polar, key=lambda s: s.cl).alpha_deg,
            "section_parameters": fit.parameters.to_dict(), "section_fit": section_fit, "per_k": per_k,
            "settled_cl_std": settings["settled_cl_std"],
            "steady": [{"alpha_deg": s.alpha_deg, "cl": s.cl, "cd": s.cd, "cm": s.cm,
                        **({"cl_amplitude": s.gate.cl_amplitude, "strouhal": s.gate.strouhal,
                            "cl_change_last_window": s.gate.relative_change, "end_convective": s.gate.end_convective}
                           if isinstance(s, openfoam.SteadyPoint) else {"cl_std": s.cl_std}),
                        "used_in_section_fit": _settled(s, settings["settled_cl_std"]), "wall_time_s": c.wall_time_s,
                        "yplus": c.yplus} for s, c in zip(polar, steady_cases)],
            "wall_time_s_total": sum(c.wall_time_s for c in steady_cases + pitching_cases)}


def _write_outputs(out: Path, summary: dict, fit: TransientFit, fit_records, scored, polar, settled_cl_std: float,
                   aircraft, aircraft_section, figures: bool) -> dict:
    """summary.json (with the aircraft section's delays), aerofoil.json if converged, the figures."""
    aircraft_file = None
    if aircraft is not None:
        summary["aircraft_section"], aircraft_file = _aircraft_section_delays(
            aircraft, Path(aircraft_section), fit_records, scored, out, fit)
    files = {"summary": write_json(out / "summary.json", summary), "polar": out / "polar.csv"}
    if aircraft_file is not None:
        files["aircraft_section"] = aircraft_file
    write_parameters_if_converged(fit, out, files)
    if figures:
        from gkflight.cases.studies.identify_transient import plot_loops

        use_headless_backend()
        files["loops_figure"] = save_figure(plot_loops(fit, fit_records, scored), out / "loops.png")
        files["polar_figure"] = save_figure(plot_polar(polar, fit, settled_cl_std), out / "polar.png")
    return files


def run_cfd_pitching(out_dir, *, section: str = "naca0012", reynolds: float = 3e5, chord: float = 0.25,
                     reduced_frequencies=None, alpha_mean_deg: float = 15.0,
                     alpha_amplitude_deg: float = 10.0, cycles=None,
                     steady_alpha_deg=None, mesh=None, fit_max_k: float = FIT_MAX_K,
                     settled_cl_std: float | None = None, processes: int = 1, niceness: int = 0, cases_dir=None,
                     wall_function: str = openfoam.DEFAULT_WALL_FUNCTION, aircraft_section=None,
                     templates=TEMPLATE_DIR,
                     run_options: dict | None = None, verbose: bool = True, figures: bool = True,
                     smoke: bool = False, overwrite: bool = False, setup: str = "wall_function",
                     farfield_chords: float | None = None,
                     max_convective_times: float = MAX_CONVECTIVE_TIMES, polar_file=None) -> CfdPitchingResult:
    """Run (or reuse) the steady sweep and the pitching cases, fit t1, t2, write the outputs.

    ``mesh``, ``steady_alpha_deg``, ``reduced_frequencies``, ``cycles`` and ``settled_cl_std``
    not given (None) are the full study's (:data:`FULL_STUDY`), or with ``smoke`` the smoke
    test's (:data:`SMOKE`); a value given is used and checked either way.  ``out_dir`` follows the
    output-folder contract (:func:`gkflight.cases.studies.run_folder.output_folder`) in its in-place
    mode: finished cases in it are reused (each case folder is named by its run), so its inputs are
    not compared with an earlier run's (the CLI's ``RESUMABLE`` mode).

    ``setup`` (:data:`SETUPS`) "transition": the steady angles are gated URANS points
    (:func:`openfoam.run_steady_point`, continued up to ``max_convective_times`` c / U; only the
    settled ones are fitted) and every case runs on the wall-resolved Langtry-Menter set-up
    (``mesh`` a key of ``openfoam.RESOLVED_MESH_LEVELS`` or a MeshSpec, default the set-up's, the
    "resolved" level with its far field at 80 c; ``farfield_chords`` None keeps the mesh's far field).
    ``polar_file`` (transition set-up): an earlier sweep's ``polar.csv`` of the same set-up and mesh, whose
    points are read back (:func:`openfoam.read_polar_points`) instead of run; its angles are the
    sweep's unless ``steady_alpha_deg`` is given."""
    if polar_file is not None and setup != "transition":
        raise ArgumentError(f"{{polar_file}} reads a gated URANS sweep: it needs setup 'transition', got {literal(repr(setup))}",
                            polar_file="polar_file")
    if polar_file is not None and steady_alpha_deg is None:
        steady_alpha_deg = tuple(openfoam.polar_angles_deg(polar_file))
    defaults = SMOKE if smoke else FULL_STUDY
    mesh, steady_alpha_deg, reduced_frequencies, cycles, settled_cl_std = (
        defaults[key] if value is None else value for key, value in (
            ("mesh", mesh), ("steady_alpha_deg", steady_alpha_deg), ("reduced_frequencies", reduced_frequencies),
            ("cycles", cycles), ("settled_cl_std", settled_cl_std)))
    run_options = {**({key: SMOKE[key] for key in SMOKE_RUN_OPTIONS} if smoke else {}), **(run_options or {})}
    reduced_frequencies, cycles_per_k, steady_alpha_deg = _study_inputs(reduced_frequencies, cycles, steady_alpha_deg,
                                                                        fit_max_k, processes)
    aircraft = _read_aircraft_section(aircraft_section)
    # load: every run is built (bad input fails here, before CFD), then the engine and the folder
    if setup not in SETUPS:
        raise ArgumentError(f"{{setup}} must be one of {', '.join(SETUPS)}, got {setup!r}", setup="setup")
    common = dict(section=section, reynolds=reynolds, chord=chord, wall_function=wall_function, **run_options,
                  mesh=openfoam.TRANSITION_SETUP["mesh"] if setup == "transition" and mesh == FULL_STUDY["mesh"] else mesh)
    motions = [(k, c, {"alpha_mean_deg": alpha_mean_deg, "alpha_amplitude_deg": alpha_amplitude_deg})
               for k, c in zip(reduced_frequencies, cycles_per_k)]
    if setup == "transition":
        steady_runs, pitching_runs = _transition_runs(steady_alpha_deg, motions, common, farfield_chords)
    else:
        steady_runs = [openfoam.steady_run(a, **common) for a in steady_alpha_deg]
        pitching_runs = [openfoam.pitching_run(k, cycles=c, **motion, **common) for k, c, motion in motions]
    geometry = steady_runs[0].geometry
    section_name = geometry.name  # a NACA name, or the name line of a coordinate file
    engine = openfoam.find_openfoam()
    with output_folder(out_dir, COMMAND, overwrite=overwrite, resumable=True) as out:
        cases_root = Path(cases_dir) if cases_dir is not None else out / "cases"
        say = (lambda message: print(message, flush=True)) if verbose else None

        def solve(run):
            return openfoam.run_case(run, cases_root / run.name, templates, engine=engine, processes=processes,
                                     niceness=niceness, progress=say)

        # run: the steady sweep and the section it gives, then the pitching cases
        if polar_file is not None:
            steady_cases = openfoam.read_polar_points(polar_file, steady_runs)
            polar = tuple(steady_cases)
            openfoam.polar_csv(polar, out / "polar.csv")
        elif setup == "transition":
            steady_cases = [openfoam.run_steady_point(run, cases_root / run.name, templates, engine=engine,
                                                      max_convective_times=max_convective_times, processes=processes,
                                                      niceness=niceness, progress=say) for run in steady_runs]
            polar = tuple(steady_cases)
            openfoam.polar_csv(polar, out / "polar.csv")
        else:
            steady_cases = [solve(run) for run in steady_runs]
            polar = _write_polar(steady_cases, out, settled_cl_std)
        section_model, section_fit = _section_from_polar(polar, settled_cl_std,
                                                         (steady_alpha_deg[0], steady_alpha_deg[-1]),
                                                         steady_runs[0], section_name)
        pitching_cases, records, spreads = _pitching_records(pitching_runs, solve, out, section_name, engine.version)
        # evaluate: t1, t2 on the loops at k <= fit_max_k, the others scored
        fit_records = [r for r in records if r.reduced_frequency <= fit_max_k + 1e-12]
        scored = [r for r in records if r.reduced_frequency > fit_max_k + 1e-12]
        fit = fit_delays(fit_records, section_model, validation=scored, verbose=False)
        per_k = _per_k(records, pitching_cases, spreads, fit, max(s.cl for s in polar if _settled(s, settled_cl_std)))
        settings = {"section": section_name, "section_geometry": geometry.describe(), "reynolds": reynolds,
                    "chord_m": chord, "alpha_mean_deg": alpha_mean_deg, "alpha_amplitude_deg": alpha_amplitude_deg,
                    "cycles_per_k": cycles_per_k, "smoke": smoke, "fit_max_k": fit_max_k, "run_options": run_options,
                    "settled_cl_std": settled_cl_std, "setup": setup}
        summary = _summary(settings, polar, steady_cases, pitching_cases, per_k, fit, section_fit, steady_runs[0],
                           engine.version)
        # write
        files = _write_outputs(out, summary, fit, fit_records, scored, polar, settled_cl_std, aircraft,
                               aircraft_section, figures)
    return CfdPitchingResult(fit, polar, tuple(records), tuple(steady_cases + pitching_cases), summary, files)


def aircraft_section_output(path) -> str:
    """File name of the aircraft section with the CFD delays: the section file's stem (a
    ``_seed_delays`` suffix dropped) + ``_cfd_delays.json``."""
    stem = Path(path).stem
    return f"{stem.removesuffix('_seed_delays')}_cfd_delays.json"


def _aircraft_section_delays(aircraft: AerofoilParameters, path: Path, fit_records, scored, out: Path,
                             cfd_fit: TransientFit):
    """t1, t2 refitted on the same CFD loops with the aircraft's own quasistatic shape held (its
    c_l from its c_l, c_d, c_m shapes; not re-identified), so the delays written with that shape
    are the ones that fit the loops with it.  Returns the summary entry and the written file
    (None if the fit did not converge)."""
    model = SectionModel(aircraft, "lift", direct=False, description=f"aircraft section {path.name} (shape held)")
    fit = fit_delays(fit_records, model, validation=scored, verbose=False)
    entry = {"file": str(path), "name": aircraft.name, "t1": fit.t1, "t2": fit.t2,
             "t1_interval_95": list(fit.t1_interval), "t2_interval_95": list(fit.t2_interval),
             "success": fit.success, "status": fit.status,
             "per_k": [{"k": score.reduced_frequency, "role": score.role, "rms_gk": score.rms_gk,
                        "rms_quasistatic": score.rms_quasistatic} for score in fit.scores],
             "output": None}
    target = out / aircraft_section_output(path)
    if not fit.success:
        target.unlink(missing_ok=True)
        return entry, None
    params = aircraft.replace(
        t1=fit.t1, t2=fit.t2, name=target.stem,
        description=(f"{aircraft.name}: the quasistatic shape of {path.name} with t1 = {fit.t1:.3f}, t2 = {fit.t2:.3f} "
                     f"fitted by gkflight cfd-pitching to the CFD c_l loops at k <= {max(r.reduced_frequency for r in fit_records):g} "
                     f"with this shape held (the CFD's own steady shape gives t1 = {cfd_fit.t1:.3f}, t2 = {cfd_fit.t2:.3f}); "
                     f"shape: {aircraft.description}"))
    entry["output"] = target.name
    return entry, params.save_json(target)


def add_arguments(parser) -> None:
    parser.add_argument("--section", default="naca0012",
                        help="NACA 4-digit name (closed trailing edge) or a coordinate file FILE.dat (Selig or Lednicer)")
    parser.add_argument("--re", type=float, default=3e5, dest="reynolds", help="chord Reynolds number (5e4..5e6)")
    parser.add_argument("--chord", type=positive("m"), default=0.25, help="chord (m); U = Re nu / c with nu = 1.5e-5 m^2/s")
    parser.add_argument("--k", type=float, nargs="+", default=None, dest="k",
                        help="reduced frequencies k = omega b / U of the pitching runs (default "
                             f"{' '.join(f'{k:g}' for k in SEED_REDUCED_FREQUENCIES)})")
    parser.add_argument("--alpha-mean-deg", type=Range(-180.0, 180.0, unit="deg"), default=15.0)
    parser.add_argument("--alpha-amplitude-deg", type=Range(0.0, 180.0, unit="deg"), default=10.0)
    parser.add_argument("--cycles", type=float, nargs="+", default=None,
                        help="pitching cycles per case: one number, or one per k (the last two are averaged; "
                             "more cycles of a finished case continue it)")
    parser.add_argument("--steady-alpha-deg", type=float, nargs="+", default=None,
                        help="angles of the steady sweep")
    parser.add_argument("--mesh", default=None, choices=[*openfoam.MESH_LEVELS, *openfoam.RESOLVED_MESH_LEVELS],
                        help="mesh level (default coarse; with --setup transition: resolved)")
    parser.add_argument("--setup", default="wall_function", choices=SETUPS,
                        help="wall_function (simpleFoam steady points, k-omega SST, wall functions) or transition "
                             "(gated URANS steady points, Langtry-Menter on a wall-resolved mesh)")
    parser.add_argument("--farfield-chords", type=float, default=None,
                        help="transition set-up: far-field distance (chords; default: the mesh's, 16)")
    parser.add_argument("--max-convective-times", type=float, default=MAX_CONVECTIVE_TIMES,
                        help="transition set-up: a steady point not settled by then (c / U) is reported unsteady")
    parser.add_argument("--polar", default=None, metavar="FILE", dest="polar_file",
                        help="transition set-up: read the steady sweep back from an earlier run's polar.csv (same "
                             "set-up and mesh) instead of running it; its angles unless --steady-alpha-deg is given")
    parser.add_argument("--fit-max-k", type=float, default=FIT_MAX_K, help="fit t1, t2 on k <= this; score the rest")
    parser.add_argument("--settled-cl-std", type=float, default=None,
                        help="steady angles whose c_l oscillates more (std, last 25%% of iterations) are not fitted")
    parser.add_argument("--wall-function", default=openfoam.DEFAULT_WALL_FUNCTION, choices=list(openfoam.WALL_FUNCTIONS),
                        help="aerofoil wall treatment: spalding (nutUSpaldingWallFunction, default) or log "
                             "(nutkWallFunction, the meshes before)")
    parser.add_argument("--aircraft-section", default=None, metavar="FILE",
                        help="an aircraft's aerofoil parameter file: t1, t2 are also fitted to the CFD loops with its "
                             "quasistatic shape held, written as OUT/<stem>_cfd_delays.json")
    parser.add_argument("--processes", type=int, default=1, help="MPI processes per case (decomposePar, simple)")
    parser.add_argument("--nice", type=int, default=0, help="run the OpenFOAM programs under nice -n N")
    parser.add_argument("--cases", default=None, metavar="DIR", help="case folder (default OUT/cases; resumable)")
    parser.add_argument("--smoke", action="store_true",
                        help="very coarse mesh, short runs, k = 0.7 and 1.4 (about a minute; tests the chain only); "
                             "--mesh, --k, --cycles, --steady-alpha-deg and --settled-cl-std given are kept")


def run(args) -> int:
    try:
        result = run_cfd_pitching(args.out, section=args.section, reynolds=args.reynolds, chord=args.chord,
                                  reduced_frequencies=args.k, alpha_mean_deg=args.alpha_mean_deg,
                                  alpha_amplitude_deg=args.alpha_amplitude_deg, cycles=args.cycles,
                                  steady_alpha_deg=args.steady_alpha_deg, mesh=args.mesh, fit_max_k=args.fit_max_k,
                                  settled_cl_std=args.settled_cl_std, processes=args.processes, niceness=args.nice,
                                  cases_dir=args.cases, wall_function=args.wall_function,
                                  aircraft_section=args.aircraft_section,
                                  verbose=not args.quiet, smoke=args.smoke, setup=args.setup,
                                  farfield_chords=args.farfield_chords, max_convective_times=args.max_convective_times,
                                  polar_file=args.polar_file)
    except ArgumentError as error:  # the same message with the command line's flags
        raise ValueError(error.with_flags(FLAGS)) from None
    fit = result.fit
    if not fit.success:
        print(f"gkflight cfd-pitching: error: {fit.message} (no aerofoil.json written; see {args.out}/summary.json)",
              file=sys.stderr)
        return 1
    if not args.quiet:
        s = result.summary
        print(f"cfd-pitching: t1 = {fit.t1:.3f} [{fit.t1_interval[0]:.3f}, {fit.t1_interval[1]:.3f}], t2 = {fit.t2:.3f} "
              f"[{fit.t2_interval[0]:.3f}, {fit.t2_interval[1]:.3f}] (95%); steady lift slope "
              f"{s['lift_slope_over_2pi']:.3f} x 2 pi, c_l,max {s['steady_cl_max']:.3f}")
        for row in s["per_k"]:
            print(f"  k {row['k']:.3f} ({row['role']}): rms GK {row['rms_gk']:.4f}, quasistatic "
                  f"{row['rms_quasistatic']:.4f}; c_l,max {row['cl_max']:.3f} ({row['cl_max_over_steady']:.2f} x steady), "
                  f"loop area {row['loop_area']:.3f}; {row['wall_time_s']:.0f} s")
        if "aircraft_section" in s:
            entry = s["aircraft_section"]
            print(f"  with the shape of {entry['file']} held: t1 = {entry['t1']:.3f} [{entry['t1_interval_95'][0]:.3f}, "
                  f"{entry['t1_interval_95'][1]:.3f}], t2 = {entry['t2']:.3f} [{entry['t2_interval_95'][0]:.3f}, "
                  f"{entry['t2_interval_95'][1]:.3f}] ({entry['status']}; "
                  f"{'wrote ' + entry['output'] if entry['output'] else 'no file written'})")
        print(f"wrote {args.out}")
    return 0
