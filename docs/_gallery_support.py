"""Helpers for sphinx-gallery: arguments for the example scripts and a scraper for their PNGs.

Every script in ``examples/`` takes ``--quick`` (the gallery's short settings) and ``--out DIR``
(its output folder) and writes its figures there as PNG files; the scraper below puts the
files a code block wrote into the gallery page.
"""
from __future__ import annotations

import shutil
from pathlib import Path

OUTPUT_ROOT = Path(__file__).resolve().parent / "_build" / "example-output"
_seen: dict[str, set[Path]] = {}


def _output_folder(src_file: str) -> Path:
    return OUTPUT_ROOT / Path(src_file).stem


def example_argv(script_name: str, gallery_conf: dict) -> list[str]:
    """Command-line arguments for one gallery script (tutorials take none)."""
    path = Path(script_name)
    if path.parent.name == "tutorials_src" or path.name.startswith("plot_"):
        return []
    out = _output_folder(script_name)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    return ["--quick", "--out", str(out)]


def output_folder_scraper(block, block_vars: dict, gallery_conf: dict) -> str:
    """Embed the PNGs an example wrote into its output folder since the last code block."""
    from sphinx_gallery.scrapers import figure_rst

    src = block_vars["src_file"]
    folder = _output_folder(src)
    if not folder.is_dir():
        return ""
    seen = _seen.setdefault(src, set())
    new = sorted(p for p in folder.rglob("*.png") if p not in seen)
    seen.update(new)
    image_paths = []
    for png, target in zip(new, block_vars["image_path_iterator"]):
        shutil.copyfile(png, target)
        image_paths.append(target)
    return figure_rst(image_paths, gallery_conf["src_dir"])
