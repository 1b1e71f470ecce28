"""Steady angles run as URANS behind the convergence gate (:func:`steady_gate`), and the polar
they make: a point runs ``convective_times`` c / U from uniform flow, then one averaging window
more at a time until the gate passes or ``max_convective_times`` is reached; a point that does
not settle is kept as unsteady (mean, amplitude, dominant Strouhal number) and never enters the
fitted polar (:func:`settled_points`)."""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path

from gkflight.identification.openfoam.case import CASE_SPEC, CfdRun
from gkflight.identification.openfoam.results import GATE_TOLERANCE, SteadyGate, solver_cpu_time, steady_gate
from gkflight.identification.openfoam.runner import run_case, same_run, stored_run

__all__ = ["SteadyPoint", "run_steady_point", "settled_points", "POLAR_COLUMNS", "polar_csv", "read_polar_points", "polar_angles_deg"]


@dataclass(frozen=True)
class SteadyPoint:
    """One gated steady angle: the gate over its last window, its cost and measured wall y+."""

    alpha_deg: float
    gate: SteadyGate
    case_name: str
    wall_time_s: float
    time_steps: int
    cells: int
    yplus: dict | None
    cpu_time_s: float = math.nan  # the solver's CPU time (all restarts); wall_time_s depends on the load

    @property
    def settled(self) -> bool:
        return self.gate.settled

    @property
    def cl(self) -> float:
        return self.gate.cl

    @property
    def cd(self) -> float:
        return self.gate.cd

    @property
    def cm(self) -> float:
        return self.gate.cm

    @property
    def cl_std(self) -> float:
        """0 for a settled point, infinite otherwise (the pitching study's settled test)."""
        return 0.0 if self.settled else math.inf


def run_steady_point(run: CfdRun, case_dir, templates, *, max_convective_times: float | None = None,
                     progress=None, **options) -> SteadyPoint:
    """Run (or reuse, or resume) the steady URANS angle ``run`` and gate it; while the gate fails
    and the run is shorter than ``max_convective_times`` (default: ``run.convective_times``, no
    extension), continue it by one averaging window.  ``options`` go to :func:`run_case`."""
    if not run.urans_steady:
        raise ValueError(f"{run.name}: run_steady_point needs a steady URANS run (steady_solver='pimpleFoam')")
    limit = run.convective_times if max_convective_times is None else float(max_convective_times)
    if limit < run.convective_times:
        raise ValueError(f"max_convective_times ({limit:g}) must be >= the run's convective_times "
                         f"({run.convective_times:g})")
    say = progress or (lambda message: None)
    spec = Path(case_dir) / CASE_SPEC
    stored = stored_run(spec) if spec.exists() else None
    if stored and stored.get("convective_times", 0) > run.convective_times:  # extended by an earlier sweep
        longer = replace(run, convective_times=min(float(stored["convective_times"]), limit))
        run = longer if same_run(spec, longer) else run
    while True:
        result = run_case(run, case_dir, templates, progress=progress, **options)
        gate = steady_gate(result.history, run.averaging_window_convective)
        say(f"{run.name}: c_l {gate.cl:.4f} at {gate.end_convective:.1f} c/U, change over the last window "
            f"{100 * gate.relative_change:.2f} % ({'settled' if gate.settled else 'not settled'})")
        if gate.settled or run.convective_times + 1e-9 >= limit:
            break
        run = replace(run, convective_times=min(run.convective_times + run.averaging_window_convective, limit))
    return SteadyPoint(run.alpha_deg, gate, run.name, result.wall_time_s, result.time_steps, result.cells,
                       result.yplus, solver_cpu_time(case_dir, run.application))


def settled_points(points) -> list[SteadyPoint]:
    """The points that passed the gate (the fitted polar), by angle."""
    return sorted((p for p in points if p.settled), key=lambda p: p.alpha_deg)


POLAR_COLUMNS = ("alpha_deg", "cl", "cd", "cm", "settled", "cl_change_last_window", "cl_amplitude", "strouhal",
                 "window_convective", "end_convective", "yplus_mean", "yplus_max", "time_steps", "cpu_time_s", "wall_time_s", "case")


def polar_csv(points, path) -> Path:
    """``path``: one row per point (:data:`POLAR_COLUMNS`), settled or not, by angle."""
    lines = [",".join(POLAR_COLUMNS)]
    for p in sorted(points, key=lambda p: p.alpha_deg):
        g, y = p.gate, p.yplus or {}
        lines.append(f"{p.alpha_deg:g},{g.cl:.6g},{g.cd:.6g},{g.cm:.6g},{int(g.settled)},{g.relative_change:.4g},"
                     f"{g.cl_amplitude:.4g},{g.strouhal:.4g},{g.window_convective:g},{g.end_convective:.4g},"
                     f"{y.get('mean', math.nan):.4g},{y.get('max', math.nan):.4g},{p.time_steps},{p.cpu_time_s:.1f},"
                     f"{p.wall_time_s:.1f},{p.case_name}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def read_polar_points(path, runs) -> list[SteadyPoint]:
    """The points of an earlier sweep's ``polar.csv`` (:func:`polar_csv`), one per run of ``runs``
    (steady URANS runs), matched by case name, so the file must come from the same set-up, mesh
    and angles.  The file keeps neither the gate's tolerance (:data:`GATE_TOLERANCE` is assumed)
    nor the previous window's mean (nan); everything the polar, the section fit and a summary use
    is read back as written."""
    path = Path(path)
    rows = _polar_rows(path)
    points = []
    for run in runs:
        if run.name not in rows:
            raise ValueError(f"{path}: no row for case {run.name} (alpha {run.alpha_deg:g} deg): the polar must come "
                             "from a sweep of the same set-up, mesh and angles")
        line, row = rows[run.name]
        try:
            value = {c: float(row[c]) for c in POLAR_COLUMNS if c != "case"}
        except ValueError as error:
            raise ValueError(f"{path}: line {line} (case {run.name}): {error}") from None
        if abs(value["alpha_deg"] - run.alpha_deg) > 1e-9:
            raise ValueError(f"{path}: line {line}: alpha_deg {value['alpha_deg']:g} for case {run.name} "
                             f"(alpha {run.alpha_deg:g} deg)")
        gate = SteadyGate(bool(value["settled"]), value["cl"], value["cd"], value["cm"], math.nan,
                          value["cl_change_last_window"], value["cl_amplitude"], value["strouhal"],
                          value["window_convective"], GATE_TOLERANCE, value["end_convective"])
        yplus = {"mean": value["yplus_mean"], "max": value["yplus_max"]}
        points.append(SteadyPoint(run.alpha_deg, gate, run.name, value["wall_time_s"], int(value["time_steps"]),
                                  run.mesh.cells, yplus, value["cpu_time_s"]))
    return points


def polar_angles_deg(path) -> list[float]:
    """The angles of a ``polar.csv`` (:func:`polar_csv`), in file order."""
    path = Path(path)
    out = []
    for line, row in _polar_rows(path).values():
        try:
            out.append(float(row["alpha_deg"]))
        except ValueError as error:
            raise ValueError(f"{path}: line {line}: alpha_deg: {error}") from None
    return out


def _polar_rows(path: Path) -> dict:
    """{case: (line number, row)} of a polar.csv with every column of :data:`POLAR_COLUMNS`."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such polar file")
    with path.open(newline="") as handle:
        table = csv.DictReader(handle)
        missing = [c for c in POLAR_COLUMNS if c not in (table.fieldnames or ())]
        if missing:
            raise ValueError(f"{path}: line 1: missing column(s) {', '.join(missing)} (a polar.csv of a transition "
                             "sweep has " + ",".join(POLAR_COLUMNS) + ")")
        return {row["case"]: (line, row) for line, row in enumerate(table, start=2)}
