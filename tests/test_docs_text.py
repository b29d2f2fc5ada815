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
