"""``fode report``: run every study section into one folder with a Markdown index.

Each section is a function ``report_section(out_dir: Path, quick: bool)`` returning Markdown,
or ``(markdown, passed)`` where the section runs checks (it writes its own PNG/CSV/JSON files
into ``out_dir``). The exit status is 1 when a section raised or its checks did not pass.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time

#: (title, "module:function"), in report order
SECTIONS: list[tuple[str, str]] = [
    ("Solvers: work-precision", "fode.reproduce.work_precision:report_section"),
    ("Verification", "fode.reproduce.verification:report_section"),
    ("Single-contact rebound", "fode.reproduce.rebound:report_section"),
    ("Multiparticle scenes (paper Figs. 3-7)", "fode.reproduce.scenes:report_section"),
    ("Reproducing the paper", "fode.reproduce.table:report_section"),
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="fode-report", help="output folder (default: fode-report/)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="small grids: 72 s CPU (the full report: about 470 s CPU); the wall time grows "
        "with the machine's load (README: Quick start)",
    )
    parser.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="WORD",
        help="run only the sections whose title contains WORD (repeatable)",
    )


def run(args: argparse.Namespace) -> int:
    from fode.outputs import announce, check_output_dir, output_set, sigterm_as_sigint, write_text

    sections = SECTIONS
    try:  # every flag is checked before any output is begun
        if args.only:
            if any(not w.strip() for w in args.only):
                raise ValueError("--only needs a word of a section title, got an empty one")
            sections = [s for s in SECTIONS if any(w.lower() in s[0].lower() for w in args.only)]
            if not sections:
                titles = "; ".join(s[0] for s in SECTIONS)
                raise ValueError(f"--only {' '.join(args.only)} matches no section; the sections: {titles}")
        out = check_output_dir(args.out, "--out")
    except ValueError as exc:
        print(f"fode report: error: {exc}", file=sys.stderr)
        return 2
    parts = ["# fode report", ""]
    failed: list[str] = []
    try:
        # index.manifest.json is written last: every file of the report with its SHA-256
        with sigterm_as_sigint(), output_set(out, "index", ["index.md"]) as outputs:
            assert outputs is not None
            for i, (title, target) in enumerate(sections, 1):
                print(f"[{i}/{len(sections)}] {title} ...", flush=True)
                start = time.perf_counter()
                module_name, func_name = target.split(":")
                try:
                    func = getattr(importlib.import_module(module_name), func_name)
                    body = func(out, args.quick)
                    if isinstance(body, tuple):  # (markdown, passed): a section with checks
                        body, passed = body
                        if not passed:
                            failed.append(title)
                            print("    FAILED: some of its checks did not pass", flush=True)
                except Exception as exc:  # a failed section is reported, and the exit status says so
                    failed.append(title)
                    body = f"**This section failed:** `{type(exc).__name__}: {exc}`"
                    print(f"    FAILED: {type(exc).__name__}: {exc}", flush=True)
                elapsed = time.perf_counter() - start
                print(f"    done in {elapsed:.1f} s", flush=True)
                parts += [f"## {title}", "", body.strip(), "", f"_Section time: {elapsed:.1f} s._", ""]
            if failed:
                parts.insert(2, f"**{len(failed)} section(s) failed; see each section.**\n")
            index = out / "index.md"
            try:
                write_text(index, "\n".join(parts))
            except OSError as exc:
                print(f"fode report: error: {index} was not written ({exc})", file=sys.stderr)
                failed.append("index.md")
            if failed:
                outputs.finish(False, "incomplete", f"failed: {', '.join(failed)}")
    except KeyboardInterrupt:
        print(
            f"fode report: interrupted; {out / 'index.manifest.json'} marks the report partial",
            file=sys.stderr,
        )
        return 130
    announce("fode report", [*outputs.files, outputs.manifest])
    return 1 if failed else 0
