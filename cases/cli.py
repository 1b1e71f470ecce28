"""The ``gkflight`` command: one subcommand per study in :mod:`gkflight.cases.studies`.

Each study module defines ``COMMAND`` (the subcommand name), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int`` (optional: ``RESUMABLE = True``, see
:func:`gkflight.cases.studies.run_folder.output_folder`).  The CLI is a thin layer: every study is
also a Python function returning a result object.

The CLI owns the output folder of every study: it checks ``--out`` before the study starts,
opens it with ``output_folder`` (``args.out`` is then the folder to write into, while
``args.out_target`` is the folder the user named: print that one) and moves the run into
place at the end.  Exit codes: 0 success, 1 any error (bad argument or input, failed solve or
step, file-system error), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM: handled as an
interruption, so the partial results are kept); every error is one line on stderr,
``gkflight STUDY: error: ...``, naming the folder the user gave (never the hidden one the run
writes into) and, for a file-system error, the file.  Options of common names are checked
before any work (``OPTION_CHECKS`` of ``gkflight.cases.studies.arguments``).  Solver logs go
into ``OUT/solver.log`` unless ``--verbose``.  Library errors name Python arguments
(``overwrite=True``); the CLI translates them to its flags (``ARGUMENT_FLAGS``, plus a study
module's own ``ARGUMENT_FLAGS``).
"""
from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
from pathlib import Path

from gkflight.cases.studies.arguments import OPTION_CHECKS, Range, step_count_problem
from gkflight.cases.studies.run_folder import SOLVER_LOG, output_folder, user_path
from gkflight.ocp.nlp import solver_log

# Study modules, in the order they are listed by ``gkflight --help``.
STUDY_MODULES = (
    "gkflight.cases.studies.loops",
    "gkflight.cases.studies.identify",
    "gkflight.cases.studies.identify_transient",
    "gkflight.cases.studies.simulate",
    "gkflight.cases.studies.stability",
    "gkflight.cases.studies.cobra",
    "gkflight.cases.studies.design",
    "gkflight.cases.studies.paper",
    "gkflight.cases.studies.cfd_pitching",
    "gkflight.cases.studies.cfd_steady",
    "gkflight.cases.studies.montecarlo",
    "gkflight.cases.studies.view",
)

EXIT_ERROR = 1
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's convention
EXIT_TERMINATED = 143   # 128 + SIGTERM
#: (phrase of a library error naming a Python argument, the same phrase naming the CLI flag), in
#: the order they are replaced; a study module may add its own (its ``ARGUMENT_FLAGS``, applied first)
ARGUMENT_FLAGS = (
    ("the output folder (out_dir)", "the output folder (--out)"),
    ("a folder of its own (out_dir)", "a folder of its own (--out DIR)"),
    ("another out_dir", "another --out"),
    ("overwrite=True", "--overwrite"),
)
__all__ = ["STUDY_MODULES", "EXIT_ERROR", "EXIT_INTERRUPTED", "EXIT_TERMINATED", "ARGUMENT_FLAGS", "SOLVER_LOG",
           "StudyFailed", "Terminated", "build_parser", "check_options", "cli_message", "main"]
# Arguments that do not describe the run's inputs (not recorded in the manifest).
_NOT_INPUTS = ("command", "run", "module", "out", "out_target", "quiet", "verbose", "overwrite")


class StudyFailed(RuntimeError):
    """A study returned a non-zero exit code (it printed its own error)."""

    def __init__(self, code: int):
        super().__init__(f"the study ended with exit code {code}")
        self.code = code


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread: the run ends as interrupted (its partial results kept)."""


def _terminate(signum, frame):
    raise Terminated("terminated (SIGTERM)")


class _Parser(argparse.ArgumentParser):
    """argparse with the documented error form (one line, no usage block: ``-h`` shows it) and
    exit code 1 (argparse's own is 2)."""

    def error(self, message):
        self.exit(EXIT_ERROR, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="gkflight",
        description="Transient post-stall flight simulation with Goman-Khrabrov aerofoil models.",
    )
    commands = parser.add_subparsers(dest="command", metavar="STUDY", parser_class=_Parser)
    for module_name in STUDY_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name != module_name:  # a real missing dependency: report it
                raise
            continue  # study not built in this checkout
        sub = commands.add_parser(module.COMMAND, help=module.HELP, description=module.HELP)
        sub.add_argument("--out", required=True, metavar="DIR",
                         help="output folder (created; replaced by each run of the same study)")
        sub.add_argument("--overwrite", action="store_true",
                         help="replace an output folder holding another study's results or other files")
        sub.add_argument("--quiet", action="store_true", help="no progress output")
        sub.add_argument("--verbose", action="store_true",
                         help=f"solver logs (IPOPT's per-iteration tables) on the terminal; default: into OUT/{SOLVER_LOG}")
        module.add_arguments(sub)
        sub.set_defaults(run=module.run, module=module)
    return parser


def check_options(args) -> str | None:
    """The first problem of an option of ``args`` named in ``OPTION_CHECKS``, as
    ``argument --flag: ...`` (None if every one is fine)."""
    for dest, check in OPTION_CHECKS.items():
        value = getattr(args, dest, None)
        if value is None or (isinstance(value, list) and not value):
            continue
        values = value if isinstance(value, list) and isinstance(check, Range) else [value]
        try:
            for item in values:
                if isinstance(check, Range):
                    problem = check.problem(float(item))
                    if problem:
                        raise argparse.ArgumentTypeError(problem)
                else:
                    check(item)
        except argparse.ArgumentTypeError as error:
            return f"argument --{dest.replace('_', '-')}: {error}"
    duration = getattr(args, "duration", None)
    if isinstance(duration, (int, float)):
        return step_count_problem(float(duration), float(getattr(args, "step_ms", None) or 1.0))
    return None


def cli_message(error: BaseException, module=None, folder=None, target=None, last_file=None) -> str:
    """The CLI's text of ``error``: the file of an OSError (``last_file``, the run's file written
    last, when the error names none), Python arguments named as the flags of ``module``'s study
    (``ARGUMENT_FLAGS``), the run's own ``folder`` named as ``target``, the folder the user gave."""
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        text = f"{error.filename}: {error.strerror}"
    elif isinstance(error, OSError) and error.strerror and last_file is not None:
        text = f"{error.strerror} (the file written last: {last_file})"
    elif isinstance(error, MemoryError):
        text = f"not enough memory for this run ({error or 'MemoryError'}); give smaller sizes or durations"
    else:
        text = str(error) or type(error).__name__
    if folder is not None and target is not None:
        text = user_path(text, Path(folder), Path(target))
    for python, flag in tuple(getattr(module, "ARGUMENT_FLAGS", ())) + ARGUMENT_FLAGS:
        text = text.replace(python, flag)
    return text


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args, unknown = parser.parse_known_args(argv)
    except SystemExit as exit_:  # -h, or a rejected argument (already printed)
        return int(exit_.code or 0)
    if args.command is None:
        parser.print_help()
        return 2
    prefix = f"gkflight {args.command}: error:"
    if unknown:
        print(f"{prefix} unrecognized arguments: {' '.join(unknown)}", file=sys.stderr)
        return EXIT_ERROR
    resumable = bool(getattr(args.module, "RESUMABLE", False))
    # recorded in the manifest; a resumable study decides itself what it can reuse (so its
    # options are not compared with the previous run's)
    inputs = None if resumable else {k: v for k, v in vars(args).items() if k not in _NOT_INPUTS}
    if resumable and hasattr(args.module, "ENGINE_OPTIONS"):   # recorded and compared, except how it runs
        inputs = {k: v for k, v in vars(args).items() if k not in _NOT_INPUTS + tuple(args.module.ENGINE_OPTIONS)}
    problem = check_options(args)
    if problem:
        print(f"{prefix} {problem}", file=sys.stderr)
        return EXIT_ERROR
    args.out_target = args.out
    outcome = {}
    previous = _handle_sigterm()
    try:
        with output_folder(args.out, args.command, overwrite=args.overwrite, resumable=resumable,
                           inputs=inputs, outcome=outcome) as out:
            args.out = str(out)
            with solver_log(None if args.verbose else out / SOLVER_LOG):
                code = int(args.run(args) or 0)
            if code:
                raise StudyFailed(code)
    except StudyFailed as failed:
        return failed.code
    except KeyboardInterrupt as interrupt:
        kept = outcome.get("kept")
        where = (f"partial results kept in {kept}, marked \"interrupted\"" if kept is not None else
                 f"nothing was written, {args.out_target} is as it was")
        what = "terminated" if isinstance(interrupt, Terminated) else "interrupted"
        print(f"{prefix} {what} ({where})", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(interrupt, Terminated) else EXIT_INTERRUPTED
    except Exception as error:  # noqa: BLE001 - no traceback reaches the user: one line naming the cause
        text = cli_message(error, args.module, args.out, args.out_target, outcome.get("last_file"))
        if not isinstance(error, (ValueError, OSError, RuntimeError, MemoryError)):
            text = f"{type(error).__name__}: {text} (an unexpected error: please report it)"
        print(f"{prefix} {text}", file=sys.stderr)
        return EXIT_ERROR
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if not args.quiet:
        print(f"gkflight {args.command}: outputs in {args.out_target}")
    return 0


def _handle_sigterm():
    """Install the SIGTERM handler (main thread only); the previous handler, to restore, or None."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _terminate)


if __name__ == "__main__":
    sys.exit(main())
