"""Sphinx configuration of the scara_mj documentation (``pip install ".[docs]"``, then
``sphinx-build -W -b html docs docs/_build/html``: warnings are errors)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

from scara_mj import __version__  # noqa: E402

project = "scara_mj"
author = "the scara_mj developers"
copyright = "2026, the scara_mj developers"
release = version = __version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
    "scara_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "Thumbs.db",
    ".DS_Store",
    "tutorials/README.rst",
    "auto_tutorials/*.ipynb",
    "auto_tutorials/*.py",
    "auto_tutorials/*.zip",
    "auto_tutorials/*.json",
]
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath", "colon_fence"]
# ref.python: the words of a NumPy-style type ("(3,) float, n = 6 (z, e, e'))") become
# cross-references, and a word like "z" names attributes of two classes: not a link we meant.
suppress_warnings = ["myst.header", "ref.python"]

# API reference: autodoc with numpydoc-style sections (napoleon), every public module.
autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True, "undoc-members": False}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_inherit_docstrings = True
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
nitpicky = False

html_theme = "furo"
html_title = f"scara_mj {release}"
html_static_path = ["_static"]

# Tutorials: scripts executed at build time (each under a minute on 2 cores), their figures,
# videos and printed output embedded.
sphinx_gallery_conf = {
    "examples_dirs": "tutorials",
    "gallery_dirs": "auto_tutorials",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "image_scrapers": ("matplotlib", "scara_docs.gif_scraper"),
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "show_memory": False,
    "min_reported_time": 0,
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib", "scara_docs.clear_media"),
}

os.environ.setdefault("MPLBACKEND", "Agg")
templates_path = ["_templates"]
napoleon_use_ivar = True
