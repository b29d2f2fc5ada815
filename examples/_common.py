"""Shared bits of the example scripts: the output folder option and a short summary."""

from __future__ import annotations

import argparse
from pathlib import Path

#: default output folder of every example (git-ignored)
DEFAULT_OUT = "fode-examples"


def parser(doc: str) -> argparse.ArgumentParser:
    """An argument parser whose description is the script docstring's first paragraph."""
    first = " ".join(doc.strip().split("\n\n")[0].split())
    return argparse.ArgumentParser(description=first, formatter_class=argparse.ArgumentDefaultsHelpFormatter)


def add_out(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out", default=DEFAULT_OUT, help="output folder for the figures and data (created if missing)"
    )


def out_dir(args) -> Path:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def report_written(out: Path, names) -> None:
    """Print the files written (instead of the report's Markdown)."""
    for name in names:
        print(f"  wrote {out / name}")
