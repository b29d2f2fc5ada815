"""``fode verify``: Mittag-Leffler accuracy, sympy checks and EOC tables against exact solutions.

Exit status 0 only when every check passes (an EOC more than 0.1 below theory is a failure).
"""

from __future__ import annotations

import argparse
import json
import sys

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
    from fode.outputs import announce, check_output_dir, output_set, sigterm_as_sigint, write_text
    from fode.reproduce.verification import format_text, run_verification, to_jsonable, write_report

    try:
        out = check_output_dir(args.out, "--out") if args.out is not None else None
    except ValueError as exc:
        print(f"fode verify: error: {exc}", file=sys.stderr)
        return 2
    results = None
    write_error = None
    try:
        with sigterm_as_sigint(), output_set(out, "verification", EXPECTED) as outputs:
            results = run_verification(quick=bool(args.quick))
            if out is not None:
                try:
                    markdown = write_report(results, out)
                    write_text(out / "verification.md", "# fode verification\n\n" + markdown + "\n")
                except OSError as exc:
                    write_error = exc
                    outputs.finish(False, "write-failed", str(exc))
    except KeyboardInterrupt:
        print("fode verify: interrupted" + (f"; {out} is marked partial" if out else ""), file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(to_jsonable(results)))
    else:
        print(format_text(results))
    if outputs is not None:
        announce("fode verify", [*outputs.files, outputs.manifest], args.json)
    if write_error is not None:
        missing = [n for n in EXPECTED if not (out / n).exists()]
        print(f"fode verify: error: not written: {', '.join(missing)} ({write_error})", file=sys.stderr)
        return 1
    return 0 if results["passed"] else 1


#: the files ``fode verify --out DIR`` writes (then ``verification.manifest.json``)
EXPECTED = ("verification.json", "verification_eoc.png", "verification.md")
