"""Sphinx configuration of fode's documentation.

Build with ``sphinx-build -W -b html docs docs/_build/html`` after
``pip install '.[docs]'``. The build needs no network: MathJax is served from the
``sphinx-mathjax-offline`` package, the tutorials and the gallery are executed locally
by sphinx-gallery.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import fode

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS))  # the local gallery helpers (_gallery_support)

from _gallery_support import output_folder_scraper  # noqa: E402
from _readme_sections import write_pages  # noqa: E402

# the reproduction table and the measured figures live in the README; show the same text
# here
write_pages(
    ROOT / "README.md",
    DOCS,
    {
        "reproduction": ("Reproducing the paper", "Reproducing the paper"),
        "performance": ("Measured performance", "What has been measured"),
    },
)

project = "fode"
author = "the fode developers"
copyright = "2026, the fode developers"
release = fode.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.doctest",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
    "sphinx-mathjax-offline",
]

# numpydoc-style docstrings, read by napoleon (lenient with the one-line docstrings of
# small helpers, strict enough to render Parameters/Returns/Raises sections)
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
# an Attributes section as a field list: no duplicate of autodoc's members
napoleon_use_ivar = True
napoleon_preprocess_types = False

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {
    "members": True,
    "undoc-members": False,
    "show-inheritance": False,
}
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_member_order = "bysource"

doctest_global_setup = "import numpy as np\nimport fode"

# Executed tutorials (docs/tutorials_src) and the gallery of the paper's figures
# (docs/gallery_src, which runs the scripts of examples/ with short settings); the
# scraper collects the PNGs the scripts write.
sphinx_gallery_conf = {
    "examples_dirs": [str(DOCS / "tutorials_src"), str(DOCS / "gallery_src")],
    "gallery_dirs": ["tutorials", "gallery"],
    "filename_pattern": r".*\.py$",
    "ignore_pattern": r"__init__\.py$",
    "image_scrapers": ("matplotlib", output_folder_scraper),
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    # no "Out:" for a block's last expression (e.g. the character count of a write_text
    # call): the tutorials print what they mean to show
    "capture_repr": (),
    "abort_on_example_error": True,
    "plot_gallery": os.environ.get("FODE_DOCS_PLOT_GALLERY", "True"),
}

templates_path = ["_templates"]
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "tutorials_src", "gallery_src"]

html_theme = "furo"
html_title = f"fode {release}"
html_static_path = []
html_theme_options = {"source_repository": "", "navigation_with_keys": True}

nitpicky = False
suppress_warnings = ["config.cache"]
