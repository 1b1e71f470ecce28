"""Run a case: mesh (blockMesh, checkMesh), solve (serial, or decomposePar + mpirun), keep the
logs, resume from the latest written time, reuse a finished case."""
from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time as clock
from dataclasses import dataclass
from pathlib import Path

from gkflight.identification.data import TimeHistory
from gkflight.identification.openfoam.case import CASE_SPEC, CfdRun, write_case
from gkflight.identification.openfoam.engine import CfdRunError, OpenFoam, find_openfoam
from gkflight.identification.openfoam.results import measured_yplus, read_force_history

__all__ = ["FINISHED_MARK", "FOAM_INVALID_PATH", "CaseResult", "check_mesh_report", "stored_run", "same_run", "extends_run", "run_case"]

FINISHED_MARK = "finished.json"


@dataclass(frozen=True)
class CaseResult:
    """A finished case: its folder, run, force history and cost."""

    case_dir: Path
    run: CfdRun
    history: TimeHistory
    wall_time_s: float
    cells: int
    processes: int
    time_steps: int
    reused: bool
    yplus: dict | None = None  # measured wall y+ on the aerofoil (measured_yplus)


def _log_tail(path: Path, lines: int = 15) -> str:
    if not path.exists():
        return "(no log)"
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


def _last_time(path: Path) -> float | None:
    """Latest ``Time = t`` in a solver log (read from its end)."""
    if not path.exists():
        return None
    with open(path, "rb") as handle:
        handle.seek(0, os.SEEK_END)
        handle.seek(max(0, handle.tell() - 20000))
        tail = handle.read().decode(errors="replace")
    times = re.findall(r"^Time = ([-+0-9.eE]+)", tail, re.MULTILINE)
    return float(times[-1]) if times else None


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


#: Characters OpenFOAM strips from a file name (fileName::stripInvalid): a case path holding one is
#: given to the programs through a symbolic link without them.
FOAM_INVALID_PATH = re.compile(r"[\s\"']")


@contextlib.contextmanager
def _foam_case_path(case: Path):
    """The path to run ``case`` from: the case itself, or, when its absolute path holds a
    character OpenFOAM strips (a space), a link to it in a fresh temporary folder (removed after)."""
    absolute = case.resolve()
    if not FOAM_INVALID_PATH.search(str(absolute)):
        yield case, []
        return
    folder = Path(tempfile.mkdtemp(prefix="gkflight-case-"))
    if FOAM_INVALID_PATH.search(str(folder)):
        raise CfdRunError(f"{case}: the case path holds a space or quote, which OpenFOAM cannot read, and so does "
                          f"the temporary folder {folder} (set TMPDIR to a path without one)")
    link = folder / "case"
    try:
        link.symlink_to(absolute, target_is_directory=True)
        yield link, ["-case", str(link)]
    finally:  # the link only, never its target
        link.unlink(missing_ok=True)
        folder.rmdir()


def _execute(engine: OpenFoam, args: list, case: Path, log_name: str, niceness: int, progress=None,
             end_time: float | None = None, label: str = "") -> None:
    """Run one OpenFOAM program in ``case`` appending to ``log_name``; progress every ~10 s.

    Ctrl-C terminates the program's process group and re-raises (the case stays resumable)."""
    with _foam_case_path(case) as (run_dir, case_option):
        _execute_in(engine, args + case_option, case, run_dir, log_name, niceness, progress, end_time, label)


def _execute_in(engine: OpenFoam, args: list, case: Path, run_dir: Path, log_name: str, niceness: int, progress,
                end_time: float | None, label: str) -> None:
    log_path = case / log_name
    command = (["nice", "-n", str(niceness)] if niceness > 0 else []) + args
    with open(log_path, "a") as log:
        log.write(f"\n// gkflight: {' '.join(command)} ({clock.strftime('%Y-%m-%d %H:%M:%S')})\n")
        log.flush()
        # through the link, PWD names it: OpenFOAM takes the logical cwd ($PWD) when it is the cwd
        environment = engine.environment if run_dir == case else {**engine.environment, "PWD": str(run_dir)}
        process = subprocess.Popen(command, cwd=run_dir, stdout=log, stderr=subprocess.STDOUT, env=environment,
                                   start_new_session=True)
        started = clock.monotonic()
        previous_handler = None
        if threading.current_thread() is threading.main_thread():  # kill -TERM: stop the program too
            previous_handler = signal.signal(signal.SIGTERM, _raise_interrupt)
        try:
            last_report = started
            while process.poll() is None:
                clock.sleep(0.5)
                if progress is not None and end_time and clock.monotonic() - last_report >= 10.0:
                    last_report = clock.monotonic()
                    current = _last_time(log_path)
                    if current is not None:
                        progress(f"{label}: t = {current:.5g} / {end_time:.5g} ({100 * current / end_time:.0f}%), "
                                 f"{last_report - started:.0f} s")
        except BaseException:
            try:
                os.killpg(process.pid, signal.SIGTERM)
                process.wait(timeout=30)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                os.killpg(process.pid, signal.SIGKILL)
            raise
        finally:
            if previous_handler is not None:
                signal.signal(signal.SIGTERM, previous_handler)
    if process.returncode != 0:
        raise CfdRunError(f"{case}: {Path(args[0]).name} failed (exit code {process.returncode}); log {log_path}; "
                          f"last lines:\n{_log_tail(log_path)}")


def check_mesh_report(log_text: str) -> tuple[bool, list[str]]:
    """(passed, failed-check lines) of a checkMesh log."""
    failures = [line.strip() for line in log_text.splitlines() if line.strip().startswith("***")]
    return ("Mesh OK." in log_text and not failures), failures


def _written_times(case: Path) -> list[float]:
    times = []
    for entry in case.iterdir():
        try:
            value = float(entry.name)
        except ValueError:
            continue
        if entry.is_dir() and value > 0:
            times.append(value)
    return sorted(times)


def stored_run(spec_path: Path) -> dict | None:
    """The run of a case folder; cases written before the y+ calibration have no
    ``mesh.yplus_calibration`` / ``yplus_exponent``: their wall cell was the flat-plate sizing (1, 1);
    cases written before the choice of wall function have no ``wall_function``: "log"
    (nutkWallFunction)."""
    try:
        run = json.loads(spec_path.read_text())["run"]
        run["mesh"].setdefault("yplus_calibration", 1.0)
        run["mesh"].setdefault("yplus_exponent", 1.0)
        run["mesh"].setdefault("wake_outflow_cell_c", None)  # fields added later, their defaults
        run["mesh"].setdefault("accept_high_aspect_ratio", False)
        run.setdefault("wall_function", "log")
        return run
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def same_run(spec_path: Path, run: CfdRun) -> bool:
    return stored_run(spec_path) == json.loads(json.dumps(run.to_dict()))


def _length_field(run: CfdRun) -> str | None:
    """The field that sets how long a run lasts and can grow: cycles (pitching), convective_times
    (a steady URANS angle); None for simpleFoam."""
    if run.urans_steady:
        return "convective_times"
    return None if run.steady else "cycles"


def extends_run(spec_path: Path, run: CfdRun) -> bool:
    """True if the stored case is ``run`` with fewer cycles (or convective times of a steady
    URANS angle): it can be continued to more."""
    stored, wanted, key = stored_run(spec_path), json.loads(json.dumps(run.to_dict())), _length_field(run)
    if stored is None or key is None or key not in stored:
        return False
    return stored[key] < wanted[key] and {**stored, key: wanted[key]} == wanted


def run_case(run: CfdRun, case_dir, templates, *, engine: OpenFoam | None = None, processes: int = 1,
             niceness: int = 0, progress=None) -> CaseResult:
    """Mesh, check and solve ``run`` in ``case_dir``; resume an interrupted case from its latest
    written time; reuse a finished one.  A folder holding a different run is an error.

    ``processes`` > 1 decomposes (method simple) and runs with mpirun.  ``progress`` is a
    callable receiving one-line messages.  Logs: ``log.blockMesh``, ``log.checkMesh``,
    ``log.<solver>`` (appended across restarts)."""
    engine = engine or find_openfoam()
    case = Path(case_dir)
    spec_path = case / CASE_SPEC
    say = progress or (lambda message: None)
    finished = case / FINISHED_MARK
    if spec_path.exists() and extends_run(spec_path, run):  # more cycles of a case: continue it
        key = _length_field(run)
        say(f"{run.name}: extending {key} from {stored_run(spec_path)[key]:g} to {getattr(run, key):g}")
        finished.unlink(missing_ok=True)
    elif spec_path.exists() and not same_run(spec_path, run):
        raise ValueError(f"{case}: holds a different CFD case ({spec_path}); use another folder or remove it")
    if finished.exists():
        say(f"{run.name}: finished earlier, reused ({case})")
        mark = json.loads(finished.read_text())
        history = read_force_history(case, run)
        return CaseResult(case, run, history, mark["wall_time_s"], mark["cells"], mark["processes"],
                          mark["time_steps"], True, measured_yplus(case, run))
    if not spec_path.exists():
        if case.exists() and any(case.iterdir()):
            raise ValueError(f"{case}: folder is not empty and holds no {CASE_SPEC}; choose an empty folder")
        write_case(run, case, templates, processes)
    else:  # resuming: processes may differ from the first attempt
        write_case(run, case, templates, processes)
    timing_path = case / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else {"wall_time_s": 0.0, "segments": []}
    if not (case / "constant" / "polyMesh" / "faces").exists():
        say(f"{run.name}: blockMesh ({run.mesh.cells} cells)")
        _execute(engine, [engine.program("blockMesh")], case, "log.blockMesh", niceness)
        _execute(engine, [engine.program("checkMesh")], case, "log.checkMesh", niceness)
        passed, failures = check_mesh_report((case / "log.checkMesh").read_text(errors="replace"))
        if (not passed and run.mesh.accept_high_aspect_ratio and failures
                and all(line.startswith("***High aspect ratio cells") for line in failures)):
            say(f"{run.name}: checkMesh: {failures[0]} (accepted: MeshSpec.accept_high_aspect_ratio)")
            passed = True
        if not passed:
            raise CfdRunError(f"{case}: checkMesh failed: {'; '.join(failures) or 'no Mesh OK'} (log.checkMesh)")
    application = run.application
    solver = [engine.program(application)]
    if processes > 1:
        if not (case / "processor0").exists():
            _execute(engine, [engine.program("decomposePar"), "-force"], case, "log.decomposePar", niceness)
        solver = [shutil.which("mpirun", path=engine.environment.get("PATH")) or "mpirun", "-np", str(processes),
                  *solver, "-parallel"]
    start = clock.monotonic()
    resumed_from = max(_written_times(case), default=0.0)
    say(f"{run.name}: {application}{' (resumed at t = %.5g)' % resumed_from if resumed_from else ''}, "
        f"{processes} process(es)")
    try:
        _execute(engine, solver, case, f"log.{application}", niceness, progress, run.end_time, run.name)
    finally:
        elapsed = clock.monotonic() - start
        timing["wall_time_s"] += elapsed
        timing["segments"].append({"from": resumed_from, "wall_time_s": elapsed, "processes": processes})
        timing_path.write_text(json.dumps(timing, indent=2) + "\n")
    history = read_force_history(case, run)
    # OpenFOAM stops once t >= end - dt / 2: the last step may fall short by half a step
    if history.time[-1] < run.end_time - run.max_time_step:
        raise CfdRunError(f"{case}: {application} ended at t = {history.time[-1]:.6g} before {run.end_time:.6g}; "
                          f"log log.{application}")
    yplus = measured_yplus(case, run)
    mark = {"wall_time_s": timing["wall_time_s"], "cells": run.mesh.cells, "processes": processes,
            "time_steps": int(len(history)), "yplus": yplus, "end_time": float(history.time[-1])}
    finished.write_text(json.dumps(mark, indent=2) + "\n")
    for directory in case.glob("processor*"):  # results are in postProcessing; free the disk
        shutil.rmtree(directory, ignore_errors=True)
    return CaseResult(case, run, history, timing["wall_time_s"], run.mesh.cells, processes, len(history), False, yplus)

