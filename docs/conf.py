"""Sphinx configuration of the pps3-pin documentation (built offline by ``scripts/docs``)."""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path[:0] = [str(DOCS / "_ext"), str(DOCS.parent)]

project = "pps3-pin"
author = "the pps3-pin authors"
copyright = "the pps3-pin authors, BSD-3-Clause"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "api_pages",  # docs/_ext: the API reference, one page per package, written from the packages at build time
    "cli_reference",  # docs/_ext: the flag tables of both command lines, from their argparse parsers
    "docstrings",  # docs/_ext: a docstring's short or outside name is shown as code (a page's must resolve)
    "notes_pages",  # docs/_ext: a warning in a page of docs/notes/ (written by others) is printed, not counted
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**/README.md", "results/readme-figures.md"]  # included by results.md

# "--force" stays two hyphens (no en dash), quotes stay straight: the pages are full of flags and code
smartquotes = False

html_theme = "furo"
html_title = "pps3-pin"
html_static_path: list[str] = []

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
# a docstring's short name found in two modules (``dynamics``) links to one
suppress_warnings = ["ref.python"]

# the API reference: every module of the three packages, found by walking them (docs/_ext/api_pages.py)
# a package's __all__ re-exports are documented where they are defined (once), not again on the package's page
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False,
                           "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True

# nitpicky: every cross-reference inside the project must resolve; names of other projects (numpy,
# Pinocchio, MuJoCo, the standard library) are not looked up (the build is offline, no intersphinx)
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(np|numpy|pin|pinocchio|mujoco|scipy|meshcat|argparse|pathlib|os|io|collections|typing|types"
               r"|threading|multiprocessing|concurrent|subprocess|socket|http|tornado|zmq|matplotlib|enum"
               r"|dataclasses|abc|contextlib|functools|tomllib|json|csv|signal)(\..*)?"),
    (r"py:.*", r"(Path|Any|Callable|Iterator|Iterable|Sequence|Mapping|ndarray|NDArray|ArrayLike|Model|Data"
               r"|SE3|MjModel|MjData|MjSpec|TextIO|BinaryIO|Self|Namespace|ArgumentParser|optional|array|"
               r"array_like|float|int|str|bool|tuple|list|dict|None|callable|sequence|iterable)"),
    (r"py:(class|obj|data)", r".*\.(T|F|E|_[A-Za-z0-9_]*)"),
]
