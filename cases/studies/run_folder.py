"""The run-folder contract of the studies (the output folder of a run) and their shared writers:
summary.json, figures, arrays.

The output-folder contract (:func:`output_folder`): a study's folder always describes exactly
one run.  The run writes into a fresh hidden folder beside the target
(``.NAME.partial-XXXXXX``); at the end, whether it finished, failed or was interrupted, a
``manifest.json`` listing the run's files is written and the folder replaces the target.  A
failed or interrupted run keeps what it has, marked ``"failed": true`` or
``"interrupted": true`` in ``summary.json``; a run that wrote nothing leaves the target as it
was.  A target holding another study's results (or files not written by gkflight) is refused
unless ``overwrite``.  A run killed without warning (SIGKILL, power loss) is found by the
next run of the same target (:func:`recover_stale_runs`): its hidden folder becomes a visible
``NAME.killed-<time>`` with its partial results and a manifest.  Each open folder holds a
record of its writer (``.gkflight-owner.json``: host, pid): a second run of the same target
while the first is alive is refused (a lock), and a folder whose writer is gone is a dead
run's.  An in-place (resumable) folder gets its manifest (status ``running``) when it is
opened, so after a kill the next run recognises it as its own and resumes.  Errors name the
folder the user gave, never the hidden one.

For study authors: the CLI already opens the folder for every study (``gkflight.cases.cli``):
``run(args)`` writes everything under ``args.out`` and names ``args.out_target`` in messages
(the folder the user gave).  A study module with ``RESUMABLE = True`` gets the in-place mode,
its CLI options recorded as the inputs.  The study's Python entry point wraps its writing in
``with output_folder(out_dir, COMMAND, overwrite=overwrite) as out:`` so that Python callers
get the same contract; called from the CLI, that inner call just uses the open folder.
"""
from __future__ import annotations

import datetime
import json
import os
import shutil
import socket
import sys
import tempfile
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Iterator

import numpy as np

__all__ = ["MANIFEST", "SUMMARY", "SOLVER_LOG", "folder_solver_log", "STALE_OLD_AGE_S", "check_output_target", "recover_stale_runs", "output_folder",
           "open_folders", "FolderBusy", "user_path", "prepare_output", "moved", "write_json", "write_parameters_if_converged", "save_figure",
           "use_headless_backend"]

MANIFEST = "manifest.json"
SUMMARY = "summary.json"
SOLVER_LOG = "solver.log"   # the solvers' per-iteration logs of a run
OWNER = ".gkflight-owner.json"  # in a staging folder: which process writes it (stale-run recovery)
STALE_OLD_AGE_S = 60.0  # a ``.NAME.old-*`` folder older than this is a leftover of a killed swap

# Resolved paths of the folders runs are writing into now: a study called on one of them
# (by the CLI, which opened the folder already, or by a study calling another into its own
# folder) writes there directly instead of staging again.
_OPEN_FOLDERS: set = set()


class FolderBusy(ValueError):
    """Another live process is writing the run folder (the lock of :func:`output_folder`)."""


def open_folders() -> frozenset:
    """Resolved paths of the run folders open now (``output_folder`` calls not yet finished)."""
    return frozenset(_OPEN_FOLDERS)


def prepare_output(out_dir) -> Path:
    """Create ``out_dir`` (and parents) and return it as a Path (no run contract: see output_folder)."""
    path = Path(out_dir)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _previous_run(path: Path) -> dict | None:
    """manifest.json of a folder (or a legacy summary.json carrying ``study``); None if neither."""
    for name in (MANIFEST, SUMMARY):
        try:
            data = json.loads((path / name).read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and isinstance(data.get("study"), str):
            return data
    return None


def check_output_target(target, study: str, *, overwrite: bool = False, resumable: bool = False,
                        inputs: dict | None = None) -> Path:
    """ValueError (before anything is created) unless ``study`` may write its run into ``target``.

    Refused: an empty name; a path that is a file; a folder containing the current directory;
    unless ``overwrite``: a folder with another study's results, with files not written by a
    gkflight run, or (``resumable``) with a run of the same study from other ``inputs``.
    """
    if target is None or not str(target).strip():
        raise ValueError("the output folder (out_dir) must not be empty")
    path = Path(target)
    if path.exists() and not path.is_dir():
        raise ValueError(f"output folder {path}: exists and is not a folder")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"output folder {path}: {parent} is a file, not a folder")
    resolved = path.resolve()
    if not path.exists() or resolved in _OPEN_FOLDERS:
        return path
    if resolved == Path.cwd().resolve() or resolved in Path.cwd().resolve().parents or resolved == Path.home():
        raise ValueError(f"output folder {path}: contains the current or home directory; "
                         "give a folder of its own (out_dir)")
    entries = sorted(p.name for p in path.iterdir())
    if not entries or overwrite:
        return path
    previous = _previous_run(path)
    if previous is None:
        shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
        raise ValueError(f"output folder {path}: holds files not written by a gkflight run ({shown}); "
                         "choose another out_dir or pass overwrite=True to replace them")
    if previous["study"] != study:
        raise ValueError(f"output folder {path}: holds the results of 'gkflight {previous['study']}'; "
                         f"choose another out_dir for 'gkflight {study}' or pass overwrite=True to replace them")
    if resumable and inputs is not None and previous.get("inputs") not in (None, _jsonable(inputs)):
        old = previous["inputs"]
        changed = sorted(k for k in set(old) | set(_jsonable(inputs)) if old.get(k) != _jsonable(inputs).get(k))
        raise ValueError(f"output folder {path}: holds a 'gkflight {study}' run with other inputs "
                         f"({', '.join(changed)}); it resumes only with the same ones: choose another "
                         "out_dir or pass overwrite=True to start afresh")
    return path


def _run_files(folder: Path) -> list:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.is_file() and p.name not in (MANIFEST, OWNER))


def _owner_record(folder: Path) -> dict | None:
    try:
        owner = json.loads((folder / OWNER).read_text())
    except (OSError, ValueError):
        return None
    return owner if isinstance(owner, dict) else None


def _process_alive(owner: dict, folder: Path) -> bool:
    """False only when ``owner`` ran on this host and its process no longer exists (or is this
    process, which no longer has ``folder`` open)."""
    if owner.get("host") != socket.gethostname():
        return True
    if owner.get("pid") == os.getpid():
        return folder.resolve() in _OPEN_FOLDERS
    try:
        os.kill(int(owner["pid"]), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, KeyError, TypeError, ValueError):
        return True
    return True


def recover_stale_runs(target, study: str) -> list:
    """Make visible what runs of ``target`` killed without warning (SIGKILL, power loss) left hidden.

    - ``.NAME.partial-*`` whose writing process is gone: renamed to ``NAME.killed-<UTC time>``
      with a manifest (status "interrupted"), so its partial results are kept and seen.
    - ``.NAME.old-*/NAME`` (a kill between the two renames of the final swap): restored as
      ``NAME`` if that is missing, otherwise removed (the swap had finished).
    Returns the folders acted on; each is reported on stderr.
    """
    path = Path(target)
    parent = path.parent
    if not parent.is_dir():
        return []
    acted = []
    for staging in sorted(parent.glob(f".{path.name}.partial-*")):
        owner = _owner_record(staging)
        if owner is None:  # no writer record: one that has not written it yet, or one that could not
            if time.time() - staging.stat().st_mtime < STALE_OLD_AGE_S:
                continue
            owner = {}
        elif _process_alive(owner, staging):
            if owner.get("pid") != os.getpid():
                raise FolderBusy(f"output folder {path}: another run (process {owner.get('pid')} on "
                                 f"{owner.get('host')}, started {owner.get('started_utc')}) is writing it now; "
                                 f"wait for it or choose another out_dir (if that run is gone, remove {staging})")
            continue
        if not _run_files(staging):  # the dead run wrote nothing worth keeping
            shutil.rmtree(staging, ignore_errors=True)
            acted.append(staging)
            continue
        stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        visible = parent / f"{path.name}.killed-{stamp}"
        try:
            _finish(staging, owner.get("study", study), "interrupted",
                    f"killed: process {owner.get('pid')} ended without finishing", None, owner.get("started_utc"))
        except OSError:
            pass  # a full disk: the folder is still made visible, without its manifest
        (staging / OWNER).unlink(missing_ok=True)
        os.rename(staging, visible)
        print(f"note: a run of {path} started {owner.get('started_utc')} was killed before it finished; "
              f"its partial results are in {visible}", file=sys.stderr)
        acted.append(visible)
    for old in sorted(parent.glob(f".{path.name}.old-*")):
        if time.time() - old.stat().st_mtime < STALE_OLD_AGE_S:
            continue  # possibly a swap in progress right now
        kept = old / path.name
        if kept.is_dir() and not path.exists():
            os.rename(kept, path)
            print(f"note: restored {path} from {old} (a run was killed while replacing it)", file=sys.stderr)
            acted.append(path)
        shutil.rmtree(old, ignore_errors=True)
        acted.append(old)
    return acted


def _finish(folder: Path, study: str, status: str, error: str | None, inputs, started: str,
            target: Path | None = None) -> None:
    """Mark summary.json of a failed/interrupted run and write manifest.json into ``folder``;
    a summary naming ``folder`` (the hidden one) names ``target`` instead, where it will be."""
    if target is not None and folder != target and (folder / SUMMARY).is_file():
        text = (folder / SUMMARY).read_text()
        named = user_path(text, folder, target)
        if named != text:
            (folder / SUMMARY).write_text(named)
    if status != "complete":
        try:
            summary = json.loads((folder / SUMMARY).read_text())
            summary = summary if isinstance(summary, dict) else {}
        except (OSError, ValueError):
            summary = {}
        summary.setdefault("study", study)
        summary[status] = True
        summary.setdefault("error", error)
        write_json(folder / SUMMARY, summary)
    write_json(folder / MANIFEST, _manifest(folder, study, status, error, inputs, started, _now()))


def _manifest(folder: Path, study: str, status: str, error, inputs, started: str, finished) -> dict:
    return {"study": study, "status": status, "failed": status == "failed",
            "interrupted": status == "interrupted", "error": error, "started_utc": started,
            "finished_utc": finished, "inputs": inputs,
            "files": [{"path": name, "bytes": (folder / name).stat().st_size} for name in _run_files(folder)]}


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _replace_folder(staging: Path, target: Path) -> None:
    """Move ``staging`` to ``target``, replacing a previous ``target`` (removed once replaced)."""
    if not target.exists():
        os.rename(staging, target)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    os.rename(target, old / target.name)
    try:
        os.rename(staging, target)
    except OSError:
        os.rename(old / target.name, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _make_parents(parent: Path) -> list:
    """mkdir -p ``parent``; returns the folders created (deepest last)."""
    created = []
    for folder in reversed([parent, *parent.parents]):
        if not folder.exists():
            created.append(folder)
    parent.mkdir(parents=True, exist_ok=True)
    return created


@contextmanager
def output_folder(target, study: str, *, overwrite: bool = False, resumable: bool = False,
                  inputs: dict | None = None, outcome: dict | None = None) -> Iterator[Path]:
    """The folder a run of ``study`` writes into; on exit it becomes ``target`` (module docstring).

    Use it around everything a study writes::

        with output_folder(out_dir, "cobra", overwrite=overwrite) as out:
            write_json(out / "summary.json", summary)     # every file under ``out``

    - Checks ``target`` first (:func:`check_output_target`: ValueError, nothing created).
    - Default: ``out`` is a fresh folder beside ``target``; on exit (normal, exception or
      KeyboardInterrupt) ``manifest.json`` (study, status complete/failed/interrupted, error,
      inputs, the files with their sizes) is written into it and it replaces ``target``.  On an
      exception ``summary.json`` gets ``"failed": true`` (``"interrupted": true`` for
      KeyboardInterrupt) and ``"error"`` (a minimal one is written if the run wrote none) and
      the exception propagates.  If the run wrote no file at all, ``target`` is left as it was
      (and no folder is created).
    - ``resumable=True``: ``out`` is ``target`` itself (created if missing), so a rerun with the
      same ``inputs`` (recorded in the manifest; other inputs are refused unless ``overwrite``)
      finds and reuses what an earlier run finished; the manifest is rewritten at the end.
    - A ``target`` already open (the CLI opened it, or a study calls another into its own
      folder) is used as it is: the outer call writes the manifest.
    - ``outcome`` (a dict, filled in): ``status``; ``kept``, the folder holding the run's files
      afterwards (None if nothing was kept); ``last_file``, on an OSError naming no file, the
      run's file written last (the one a full disk cut short, as a rule).
    - Another live run of ``target`` is refused (:class:`FolderBusy`, a ValueError).
    """
    if Path(target).resolve() not in _OPEN_FOLDERS:
        recover_stale_runs(target, study)
    path = check_output_target(target, study, overwrite=overwrite, resumable=resumable, inputs=inputs)
    if path.resolve() in _OPEN_FOLDERS:
        yield path
        return
    inputs = None if inputs is None else _jsonable(inputs)
    started = _now()
    outcome = {} if outcome is None else outcome
    outcome.update(target=path, kept=None, status=None, last_file=None)
    folder, created = _open_folder(path, study, resumable and not (overwrite and path.exists()), inputs, started)
    key = folder.resolve()
    _OPEN_FOLDERS.add(key)
    status, error = "complete", None
    try:
        yield folder
    except KeyboardInterrupt:
        status, error = "interrupted", "interrupted"
        raise
    except BaseException as exc:
        status, error = "failed", user_path(str(exc) or type(exc).__name__, folder, path)
        if isinstance(exc, OSError) and exc.filename is None:
            newest = _newest_file(folder)
            outcome["last_file"] = None if newest is None else path / newest.relative_to(folder)
        raise
    finally:
        _OPEN_FOLDERS.discard(key)
        outcome["status"] = status
        if status != "complete" and not _run_files(folder) and (folder != path or path in created):
            shutil.rmtree(folder, ignore_errors=True)
            for parent in reversed(created):  # no empty folders left for a run that wrote nothing
                try:
                    parent.rmdir()
                except FileNotFoundError:
                    continue
                except OSError:
                    break
        else:
            # a failure here (a full disk) leaves the owner record: the next run finds a dead
            # run's folder; the run's own error, if any, is the one reported
            try:
                _finish(folder, study, status, error, inputs, started, path)
                finished = True
            except OSError:
                if status == "complete":
                    raise
                finished = False
            if finished:
                (folder / OWNER).unlink(missing_ok=True)
                if folder != path:
                    _replace_folder(folder, path)
                outcome["kept"] = path


def _open_folder(path: Path, study: str, in_place: bool, inputs, started: str) -> tuple:
    """(the folder the run writes into, the folders created for it): ``path`` itself
    (``in_place``, locked, its manifest "running") or a fresh hidden staging folder beside it,
    each with its writer record.  An OSError names ``path``, the folder the user gave."""
    owner = {"pid": os.getpid(), "host": socket.gethostname(), "study": study, "started_utc": started}
    _lock_in_place(path, resuming=in_place)
    try:
        created = _make_parents(path.parent)
        if not path.exists():
            created.append(path)
        if in_place:
            path.mkdir(exist_ok=True)
            write_json(path / OWNER, owner)
            write_json(path / MANIFEST, _manifest(path, study, "running", None, inputs, started, None))
            return path, created
        folder = Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-", dir=path.parent))
        write_json(folder / OWNER, owner)
        return folder, created
    except OSError as error:
        raise type(error)(error.errno, f"cannot create the output folder: {error.strerror}", str(path)) from None


def _lock_in_place(path: Path, resuming: bool) -> None:
    """FolderBusy if a live process writes the in-place folder ``path``; a note if a dead one
    did and this run (``resuming``) goes on from what it left."""
    owner = _owner_record(path) if path.is_dir() else None
    if owner is None:
        return
    if _process_alive(owner, path):
        raise FolderBusy(f"output folder {path}: another run (process {owner.get('pid')} on {owner.get('host')}, "
                         f"started {owner.get('started_utc')}) is writing it now; wait for it or choose another "
                         f"out_dir (if that run is gone, remove {path / OWNER})")
    if resuming:
        print(f"note: the run of {path} started {owner.get('started_utc')} was killed before it finished; "
              "resuming it", file=sys.stderr)


def _newest_file(folder: Path) -> Path | None:
    files = [folder / name for name in _run_files(folder)]
    return max(files, key=lambda p: p.stat().st_mtime_ns) if files else None


def user_path(text: str, folder, target) -> str:
    """``text`` (an error message) with the run's own folder ``folder`` named as ``target``, the
    folder the user gave."""
    folder, target = Path(folder), Path(target)
    if folder == target:
        return text
    for form in sorted({str(folder.resolve()), str(folder), os.path.join(".", str(folder))}, key=len, reverse=True):
        text = text.replace(form, str(target))
    return text


def moved(files: dict, folder: Path, target) -> dict:
    """``files`` (name -> path under ``folder``, the folder a run wrote into) as paths under ``target``."""
    return {name: Path(target) / Path(path).relative_to(folder) for name, path in files.items()}


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if np.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def write_json(path, data: dict) -> Path:
    """Write ``data`` as indented JSON (numpy types converted, non-finite -> null)."""
    path = Path(path)
    path.write_text(json.dumps(_jsonable(data), indent=2) + "\n")
    return path


def write_parameters_if_converged(fit, out: Path, files: dict) -> None:
    """``out/aerofoil.json`` from ``fit.parameters`` (recorded in ``files``) only if ``fit.success``.

    A parameter file that every other command accepts is written only for a converged fit;
    after a failure one left from an earlier run is removed: it does not belong to this summary.
    """
    path = out / "aerofoil.json"
    if fit.success:
        files["aerofoil"] = fit.parameters.save_json(path)
    elif path.exists():
        path.unlink()


def save_figure(figure, path) -> Path:
    """Save a matplotlib figure as PNG at 150 dpi and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    figure.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(figure)
    return path


def use_headless_backend() -> None:
    """Select matplotlib's Agg backend (studies never open windows)."""
    import matplotlib

    matplotlib.use("Agg")


def folder_solver_log(out):
    """Context: the verbose solvers within log to ``out``/solver.log, unless ``out`` is None or
    a caller has chosen already (:func:`gkflight.ocp.nlp.solver_log_chosen`: the CLI's run folder,
    or the terminal for ``--verbose``)."""
    from gkflight.ocp.nlp import solver_log, solver_log_chosen   # casadi: not at the CLI's start-up
    return nullcontext() if out is None or solver_log_chosen() else solver_log(Path(out) / SOLVER_LOG)
