"""What the docs and the README say about themselves agrees, and the tutorials read well."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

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


def test_readme_pages_of_the_docs_are_valid_rst():
    # the docs show two README sections converted to rst; a "|y(T)|" in the text was taken
    # for an rst substitution and failed the -W build
    import sys

    docutils_core = pytest.importorskip("docutils.core")
    from docutils import nodes

    sys.path.insert(0, str(ROOT / "docs"))
    try:
        from _readme_sections import _inline, markdown_to_rst, readme_section
    finally:
        sys.path.remove(str(ROOT / "docs"))
    assert _inline("at most 1e-12 max(1, |y(T)|), `atol + rtol*|y|`") == (
        "at most 1e-12 max(1, \\|y(T)\\|), ``atol + rtol*|y|``"
    )
    for heading in ("Reproducing the paper", "What has been measured"):
        rst = markdown_to_rst(readme_section(ROOT / "README.md", heading))
        tree = docutils_core.publish_doctree(
            rst,
            settings_overrides={"report_level": 2, "halt_level": 5, "warning_stream": False},
        )
        found = [*tree.findall(nodes.system_message), *tree.parse_messages, *tree.transform_messages]
        errors = [m.astext()[:200] for m in found if m["level"] >= 2]
        assert not errors, f"{heading}: {errors}"
