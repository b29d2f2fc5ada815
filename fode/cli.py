"""The ``fode`` command: one sub-command per module in :mod:`fode.commands`.

Each command module exposes ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int`` (the exit status). Modules are imported only when needed.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from fode import __version__

#: sub-command name -> module in fode.commands
COMMANDS: dict[str, str] = {
    "report": "report",
    "bench": "bench",
    "verify": "verify",
    "rebound": "rebound",
    "run": "run_scene",
    "convergence": "convergence",
    "export": "export",
}

_HELP = {
    "report": "run every study into a report folder (tables, PNG plots, Markdown index)",
    "bench": "work-precision table of every solver method (and pycaputo where installed)",
    "verify": "Mittag-Leffler accuracy, sympy checks and EOC tables against exact solutions",
    "rebound": "single-contact rebound analysis for one contact law",
    "run": "simulate a multiparticle scene read from a TOML file",
    "convergence": "EOC study of fode's methods on a problem from your own Python file (FILE.py:FUNCTION)",
    "export": "write a scene as a LAMMPS input (linear spring-dashpot scenes; the DEM cross-check)",
}


def build_parser(selected: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fode",
        description="fode: fractional differential equations for particle contacts.",
    )
    parser.add_argument("--version", action="version", version=f"fode {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in COMMANDS.items():
        p = sub.add_parser(name, help=_HELP[name], description=_HELP[name])
        if name == selected:
            importlib.import_module(f"fode.commands.{module}").add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    selected = next((a for a in argv if not a.startswith("-")), None)
    if selected not in COMMANDS:
        selected = None
    parser = build_parser(selected)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    module = importlib.import_module(f"fode.commands.{COMMANDS[args.command]}")
    return int(module.run(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
