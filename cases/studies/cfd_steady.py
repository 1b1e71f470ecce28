"""Study ``gkflight cfd-steady``: the steady polar of a section from URANS steady points behind the
convergence gate (``identification.openfoam.steady_points``), on the wall-resolved transition set-up
(:data:`gkflight.identification.openfoam.TRANSITION_SETUP`), compared with a measured polar.

Each angle is its own resumable case under ``OUT/cases``; ``polar.csv`` holds every point,
settled or not (``settled`` 0: its mean, amplitude and Strouhal number are reported and it is not
part of the fitted polar); ``summary.json`` the set-up, the points, the cost and the comparison
with the reference polar (c_l at 4 and 8 deg, c_l,max, stall angle of the settled points).
:func:`farfield_study` runs one angle at several far-field distances, :func:`time_step_study` one
angle with the set-up's time-step limits scaled.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gkflight.cases.cfd import TEMPLATE_DIR
from gkflight.cases.studies.run_folder import output_folder, write_json
from gkflight.identification import openfoam
from gkflight.identification.tables import ArgumentError

__all__ = ["COMMAND", "RESUMABLE", "HELP", "DEFAULT_ALPHA_DEG", "DEFAULT_FARFIELD_CHORDS", "REFERENCE_POLAR",
           "MAX_CONVECTIVE_TIMES", "reference_polar", "compare_with_reference", "run_steady_sweep", "write_sweep", "farfield_study",
           "time_step_study",
           "FLAGS", "add_arguments", "run"]

COMMAND = "cfd-steady"
RESUMABLE = True
HELP = "OpenFOAM steady polar from gated URANS points (transition set-up), compared with measured data"
DEFAULT_ALPHA_DEG = (0.0, 4.0, 8.0, 10.0, 12.0, 14.0, 16.0)
#: far field of the default set-up (chords; the far-field study of docs/cfd.md)
DEFAULT_FARFIELD_CHORDS = openfoam.TRANSITION_SETUP["mesh"].farfield_chords
#: a point that has not settled by then is reported unsteady
MAX_CONVECTIVE_TIMES = 50.0
REFERENCE_POLAR = Path(__file__).resolve().parent.parent / "data" / "quasistatic" / "naca0012_sheldahl_klimas_re360000.csv"


def reference_polar(path=REFERENCE_POLAR) -> tuple[np.ndarray, np.ndarray]:
    """(alpha_deg, c_l) of a measured polar file ``alpha_deg,cl,...``."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    return np.asarray(data["alpha_deg"], dtype=float), np.asarray(data["cl"], dtype=float)


def _stall(alpha, cl) -> tuple[float, float]:
    """(alpha at c_l,max, c_l,max) over points sorted by angle."""
    i = int(np.argmax(cl))
    return float(alpha[i]), float(cl[i])


def compare_with_reference(alpha_deg, cl, reference=REFERENCE_POLAR) -> dict:
    """c_l at 4 and 8 deg (relative error), c_l,max (relative error) and the stall angle (angle of
    c_l,max, deg difference) of a polar against the reference over the reference's angles <= the
    largest given one.  Angles missing from ``alpha_deg`` give None."""
    alpha_deg, cl = np.asarray(alpha_deg, dtype=float), np.asarray(cl, dtype=float)
    order = np.argsort(alpha_deg)
    alpha_deg, cl = alpha_deg[order], cl[order]
    ref_alpha, ref_cl = reference_polar(reference)
    chosen = ref_alpha <= alpha_deg.max() + 1e-9
    out = {"reference": str(Path(reference).name)}
    for angle in (4.0, 8.0):
        hit = np.isclose(alpha_deg, angle)
        ref = float(np.interp(angle, ref_alpha, ref_cl))
        value = float(cl[np.argmax(hit)]) if hit.any() else None
        out[f"cl_{angle:g}"] = {"cfd": value, "reference": ref,
                                "relative_error": None if value is None else (value - ref) / ref}
    stall, cl_max = _stall(alpha_deg, cl)
    ref_stall, ref_max = _stall(ref_alpha[chosen], ref_cl[chosen])
    out["cl_max"] = {"cfd": cl_max, "reference": ref_max, "relative_error": (cl_max - ref_max) / ref_max}
    out["stall_alpha_deg"] = {"cfd": stall, "reference": ref_stall, "difference_deg": stall - ref_stall}
    return out


def _point_row(point: openfoam.SteadyPoint) -> dict:
    g = point.gate
    return {"alpha_deg": point.alpha_deg, "settled": g.settled, "cl": g.cl, "cd": g.cd, "cm": g.cm,
            "cl_change_last_window": g.relative_change, "cl_amplitude": g.cl_amplitude, "strouhal": g.strouhal,
            "window_convective": g.window_convective, "end_convective": g.end_convective, "yplus": point.yplus,
            "time_steps": point.time_steps, "cpu_time_s": point.cpu_time_s, "wall_time_s": point.wall_time_s, "cells": point.cells,
            "case": point.case_name}


def _solve_points(runs, cases_root: Path, max_convective_times: float, niceness: int, say, done=None) -> list:
    """The gated points of ``runs``: the finished cases first (reused), then the others in the given
    order; ``done(points)`` after each."""
    engine = openfoam.find_openfoam()
    finished = [run for run in runs if (cases_root / run.name / openfoam.FINISHED_MARK).exists()]
    points = []
    for run in finished + [run for run in runs if run not in finished]:
        points.append(openfoam.run_steady_point(run, cases_root / run.name, TEMPLATE_DIR, progress=say, engine=engine,
                                                max_convective_times=max_convective_times, niceness=niceness))
        if done is not None:
            done(points)
    return points


def run_steady_sweep(out_dir, *, alpha_deg=DEFAULT_ALPHA_DEG, farfield_chords: float | None = DEFAULT_FARFIELD_CHORDS,
                     mesh: str = openfoam.DEFAULT_RESOLVED_MESH, max_convective_times: float = MAX_CONVECTIVE_TIMES,
                     niceness: int = 0, cases_dir=None, run_options: dict | None = None, verbose: bool = True,
                     overwrite: bool = False) -> dict:
    """The gated steady points at ``alpha_deg``, solved in the order given (resumable),
    ``polar.csv`` and ``summary.json`` (by angle); ``farfield_chords`` None keeps the far field of ``mesh``."""
    alpha_deg = [float(a) for a in alpha_deg]
    if not alpha_deg:
        raise ArgumentError("{alpha}: give at least one angle", alpha="alpha_deg")
    spec = openfoam.mesh_spec(mesh) if farfield_chords is None else openfoam.with_farfield(mesh, farfield_chords)
    runs = [openfoam.steady_urans_run(a, mesh=spec, **(run_options or {})) for a in alpha_deg]  # bad input fails here
    first, *_ = runs
    if max_convective_times < first.convective_times:
        raise ArgumentError(f"{{max}} must be >= the run's {first.convective_times:g} convective times, got "
                            f"{max_convective_times!r}", max="max_convective_times")
    say = (lambda message: print(message, flush=True)) if verbose else None
    with output_folder(out_dir, COMMAND, overwrite=overwrite, resumable=True) as out:
        cases_root = Path(cases_dir) if cases_dir is not None else out / "cases"
        summaries = []  # polar.csv and summary.json rewritten as each point finishes

        def write(points):
            summaries.append(write_sweep(out, first, points, max_convective_times))
        _solve_points(runs, cases_root, max_convective_times, niceness, say, done=write)
    return summaries[-1]


def write_sweep(out: Path, run: openfoam.CfdRun, points, max_convective_times: float) -> dict:
    """``out/polar.csv`` and ``out/summary.json`` of gated points (``run``: one of their runs, for
    the set-up and the mesh); returns the summary."""
    openfoam.polar_csv(points, out / "polar.csv")
    points = sorted(points, key=lambda p: p.alpha_deg)
    settled = openfoam.settled_points(points)
    _, mesh_info = openfoam.block_mesh_dict(run.geometry, run.mesh, run.chord, run.reynolds, run.wall)
    setup = {key: value for key, value in run.to_dict().items() if key not in ("alpha_deg", "convective_times")}
    summary = {"setup": setup, "mesh": mesh_info,
               "max_convective_times": max_convective_times, "points": [_point_row(p) for p in points],
               "settled_alpha_deg": [p.alpha_deg for p in settled],
               "unsettled_alpha_deg": [p.alpha_deg for p in points if not p.settled],
               "wall_time_s_total": sum(p.wall_time_s for p in points),
               "cpu_time_s_total": sum(p.cpu_time_s for p in points),
               "cpu_time_s_per_point_mean": float(np.mean([p.cpu_time_s for p in points])),
               "wall_time_s_per_point_mean": float(np.mean([p.wall_time_s for p in points]))}
    if len(settled) >= 2:
        summary["validation"] = compare_with_reference([p.alpha_deg for p in settled], [p.cl for p in settled])
    write_json(out / "summary.json", summary)
    return summary


def farfield_study(root, *, alpha_deg: float = 8.0, farfield_chords=(16.0, 40.0, 80.0),
                   mesh: str = openfoam.DEFAULT_RESOLVED_MESH, max_convective_times: float = MAX_CONVECTIVE_TIMES,
                   niceness: int = 0, progress=None, run_options: dict | None = None) -> list[dict]:
    """One gated steady angle at each far-field distance (:func:`openfoam.with_farfield`); resumable under ``root``."""
    runs = [openfoam.steady_urans_run(alpha_deg, mesh=openfoam.with_farfield(mesh, r), **(run_options or {}))
            for r in farfield_chords]
    points = _solve_points(runs, Path(root), max_convective_times, niceness, progress)
    return [{"farfield_chords": run.mesh.farfield_chords, **_point_row(p)} for run, p in zip(runs, points)]


def time_step_study(root, *, alpha_deg: float = 8.0, mesh: str = openfoam.DEFAULT_RESOLVED_MESH,
                    step_factors=(1.0, 0.5), max_convective_times: float = MAX_CONVECTIVE_TIMES,
                    niceness: int = 0, progress=None) -> list[dict]:
    """One gated steady angle with the set-up's time-step limits (its largest Courant number and
    step, ``TRANSITION_SETUP``) times each of ``step_factors``, resumable under ``root`` (factor 1:
    the sweep's own case; 0.5: ``<case>_dt_half``, else ``<case>_dt<factor>``).  Each row: the
    limits, the mean step (c/U), the gate, and the means of c_l and c_d over every window."""
    engine, base, root = openfoam.find_openfoam(), openfoam.TRANSITION_SETUP, Path(root)
    rows = []
    for factor in step_factors:
        run = openfoam.steady_urans_run(alpha_deg, mesh=openfoam.with_farfield(mesh, DEFAULT_FARFIELD_CHORDS),
                                        max_courant=base["max_courant"] * factor,
                                        max_step_convective=base["max_step_convective"] * factor)
        suffix = "" if factor == 1 else "_dt_half" if factor == 0.5 else f"_dt{factor:g}"
        case = root / f"{run.name}{suffix}"
        point = openfoam.run_steady_point(run, case, TEMPLATE_DIR, progress=progress, engine=engine,
                                          max_convective_times=max_convective_times, niceness=niceness)
        windows = openfoam.window_means(openfoam.read_force_history(case, run), run.averaging_window_convective)
        rows.append({"step_factor": factor, "max_courant": run.max_courant,
                     "max_step_convective": run.max_step_convective,
                     "mean_step_convective": point.gate.end_convective / point.time_steps, **_point_row(point),
                     "windows": windows})
    return rows


def add_arguments(parser) -> None:
    parser.add_argument("--alpha-deg", type=float, nargs="+", default=list(DEFAULT_ALPHA_DEG), help="steady angles")
    parser.add_argument("--farfield-chords", type=float, default=DEFAULT_FARFIELD_CHORDS,
                        help="far-field distance (chords); the wake and outer cells grow with it")
    parser.add_argument("--mesh", default=openfoam.DEFAULT_RESOLVED_MESH, choices=list(openfoam.RESOLVED_MESH_LEVELS))
    parser.add_argument("--max-convective-times", type=float, default=MAX_CONVECTIVE_TIMES,
                        help="a point not settled by then (c / U) is reported unsteady")
    parser.add_argument("--sustain-freestream-turbulence", action="store_true",
                        help="k-omega SST decay control: the far-field turbulence reaches the section undecayed")
    parser.add_argument("--nice", type=int, default=0, help="run the OpenFOAM programs under nice -n N")
    parser.add_argument("--cases", default=None, metavar="DIR", help="case folder (default OUT/cases; resumable)")


FLAGS = {"alpha_deg": "--alpha-deg", "max_convective_times": "--max-convective-times"}


def run(args) -> int:
    try:
        summary = run_steady_sweep(args.out, alpha_deg=args.alpha_deg, farfield_chords=args.farfield_chords,
                                   mesh=args.mesh, max_convective_times=args.max_convective_times, niceness=args.nice,
                                   cases_dir=args.cases, verbose=not args.quiet,
                                   run_options={"sustain_freestream_turbulence": args.sustain_freestream_turbulence})
    except ArgumentError as error:
        raise ValueError(error.with_flags(FLAGS)) from None
    if not args.quiet:
        for row in summary["points"]:
            state = "settled" if row["settled"] else (f"UNSTEADY (amplitude {row['cl_amplitude']:.3f}, "
                                                      f"St {row['strouhal']:.3g})")
            print(f"  alpha {row['alpha_deg']:g}: c_l {row['cl']:.4f}, c_d {row['cd']:.5f}, {state}")
        print(f"wrote {args.out}")
    return 0
