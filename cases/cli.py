"""The ``gkflight`` command: one subcommand per study in :mod:`cases.studies`.

Each study module defines ``COMMAND`` (the subcommand name), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``.  The CLI is a thin layer: every
study is also a Python function returning a result object.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# Study modules, in the order they are listed by ``gkflight --help``.
STUDY_MODULES = (
    "gkflight.cases.studies.loops",
    "gkflight.cases.studies.identify",
    "gkflight.cases.studies.identify_transient",
    "gkflight.cases.studies.simulate",
    "gkflight.cases.studies.stability",
    "gkflight.cases.studies.paper",
    "gkflight.cases.studies.cfd_pitching",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gkflight",
        description="Transient post-stall flight simulation with Goman-Khrabrov aerofoil models.",
    )
    commands = parser.add_subparsers(dest="command", metavar="STUDY")
    for module_name in STUDY_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name != module_name:  # a real missing dependency: report it
                raise
            continue  # study not built in this checkout
        sub = commands.add_parser(module.COMMAND, help=module.HELP, description=module.HELP)
        sub.add_argument("--out", required=True, help="output directory (created if missing)")
        sub.add_argument("--quiet", action="store_true", help="no progress output")
        module.add_arguments(sub)
        sub.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except (ValueError, FileNotFoundError, RuntimeError) as error:
        print(f"gkflight {args.command}: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
