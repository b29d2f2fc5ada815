"""``fode verify``: Mittag-Leffler accuracy, sympy checks and EOC tables against exact solutions.

Exit status 0 only when every check passes (an EOC more than 0.1 below theory is a failure).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "Mittag-Leffler accuracy, sympy checks and EOC tables against exact solutions"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="coarser grids and fewer points (seconds)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="also write verification.md, verification.json and the EOC plot into DIR",
    )


def run(args: argparse.Namespace) -> int:
    from fode.reproduce.verification import format_text, run_verification, to_jsonable, write_report

    results = run_verification(quick=bool(args.quick))
    if args.out:
        out = Path(args.out)
        markdown = write_report(results, out)
        (out / "verification.md").write_text("# fode verification\n\n" + markdown + "\n")
    if args.json:
        print(json.dumps(to_jsonable(results)))
    else:
        print(format_text(results))
        if args.out:
            print(f"report written to {Path(args.out) / 'verification.md'}")
    return 0 if results["passed"] else 1
