"""Helpers for sphinx-gallery: run an example script of ``examples/`` and show its PNGs.

The gallery pages (``docs/gallery_src/plot_*.py``) call :func:`run_example` with the
script's command-line arguments (short settings, so that the documentation builds in
minutes). The script writes its figures into an output folder;
:func:`output_folder_scraper` puts the PNG files that a code block wrote into the page.
"""

from __future__ import annotations

import runpy
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
EXAMPLES = DOCS.parent / "examples"
OUTPUT_ROOT = DOCS / "_build" / "example-output"
_current: dict[str, Path] = {}
_seen: set[Path] = set()


def run_example(script: str, *args: str) -> Path:
    """Run ``python examples/<script> <args> --out <folder>`` in this process.

    Returns the output folder."""
    out = OUTPUT_ROOT / Path(script).stem
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    _current["out"] = out
    argv = [str(EXAMPLES / script), *args, "--out", str(out)]
    saved, saved_path = sys.argv, list(sys.path)
    sys.argv = argv
    sys.path.insert(
        0, str(EXAMPLES)
    )  # the scripts import their shared helpers (_common)
    try:
        runpy.run_path(argv[0], run_name="__main__")
    finally:
        sys.argv, sys.path[:] = saved, saved_path
    return out


def output_folder_scraper(block, block_vars: dict, gallery_conf: dict) -> str:
    """Embed the PNGs that the last :func:`run_example` wrote and no block showed."""
    from sphinx_gallery.scrapers import figure_rst

    out = _current.get("out")
    if out is None or not out.is_dir():
        return ""
    new = sorted(p for p in out.rglob("*.png") if p not in _seen)
    _seen.update(new)
    image_paths = []
    for png, target in zip(new, block_vars["image_path_iterator"], strict=False):
        shutil.copyfile(png, target)
        image_paths.append(target)
    return figure_rst(image_paths, gallery_conf["src_dir"])
