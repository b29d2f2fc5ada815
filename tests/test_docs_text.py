"""What the docs and the README say about themselves agrees, and the tutorials read well."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD = "sphinx-build -W -b html docs docs/_build/html"


def test_one_docs_build_command_with_warnings_as_errors():
    places = {
        "README.md": (ROOT / "README.md").read_text(),
        "docs/index.rst": (ROOT / "docs" / "index.rst").read_text(),
        "docs/conf.py": (ROOT / "docs" / "conf.py").read_text(),
    }
    for name, text in places.items():
        commands = set(re.findall(r"sphinx-build [^\n`]*", text))
        assert commands == {BUILD}, f"{name} builds the docs with {commands}, not {BUILD!r}"


SCRIPTS = sorted((ROOT / "docs").glob("*_src/*.py"))


def test_tutorial_and_gallery_lines_fit_the_code_boxes():
    assert len(SCRIPTS) >= 10
    long = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in SCRIPTS
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if len(line) > 88
    ]
    assert not long, f"lines over 88 characters: {long}"


def test_no_stray_output_of_a_blocks_last_expression():
    # sphinx-gallery prints "Out: <repr>" for a block ending in an expression (the scene
    # tutorial showed "Out: 552", the return value of Path.write_text); capture_repr = ()
    # turns that off
    conf = (ROOT / "docs" / "conf.py").read_text()
    assert re.search(r'"capture_repr":\s*\(\)', conf)
