"""Sphinx configuration of the surereach documentation (build: python -m sphinx -W -b html docs docs/_build/html)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

import surereach  # noqa: E402

project = "surereach"
author = "the surereach developers"
release = version = surereach.__version__
extensions = ["sphinx.ext.autodoc", "sphinx.ext.mathjax", "sphinx-mathjax-offline", "numpydoc", "myst_nb", "surereach_docs"]
exclude_patterns = ["_build", "_ext", "**/.ipynb_checkpoints"]
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
# the tutorials run at every build, top to bottom; an error in one fails the build
nb_execution_mode = "force"
nb_execution_raise_on_error = True
nb_execution_timeout = 300
nb_merge_streams = True
autodoc_member_order = "bysource"
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
html_theme = "pydata_sphinx_theme"
html_title = f"surereach {release}"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2}
html_static_path: list[str] = []
# the site works offline: sphinx-mathjax-offline ships MathJax with the pages, so formulas
# typeset without a network (tests/test_site.py checks that no page loads from another host)
suppress_warnings = ["myst.header"]
