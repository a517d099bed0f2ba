"""Sphinx configuration of the c3dxr documentation (build: see the README's
Development section).  The pages are MyST markdown; their ```python blocks are run by
tests/test_docs.py."""

from __future__ import annotations

import importlib.util
import os
import re
import tempfile
from pathlib import Path

import c3dxr

project = "c3dxr"
author = "the c3dxr authors"
copyright = "the c3dxr authors"
release = c3dxr.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_*.md"]
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3

autosummary_generate = False  # the API page lists its own autodoc entries; no generated stubs
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_type_aliases = {"ErrorPolicy": "c3dxr.error.ErrorPolicy"}
napoleon_google_docstring = False
napoleon_numpy_docstring = True
nitpicky = False

html_theme = "pydata_sphinx_theme"
html_title = f"c3dxr {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
}
html_static_path: list[str] = []


def sample_viewer() -> list[str]:
    """The trial of _walk.md exported as walk-viewer.html, copied beside the pages (viewing.md
    links to it); nothing when plotly is not installed."""
    if importlib.util.find_spec("plotly") is None:
        return []
    folder = Path(tempfile.mkdtemp(prefix="c3dxr-docs-viewer-"))
    code = re.search(r"```python\n(.*?)```", (Path(__file__).parent / "_walk.md").read_text(), re.S)[1]
    here = os.getcwd()
    os.chdir(folder)
    try:
        exec(compile(code, "_walk.md", "exec"), {"__name__": "docs_walk"})
        ds = c3dxr.open_dataset("walk.c3d")
        links = [("LASI", "RASI"), ("LASI", "LHEE"), ("RASI", "RHEE")]
        ds.c3d.view(links=links, title="walk.c3d").save("walk-viewer.html")
        ds.close()
        os.remove("walk.c3d")
    finally:
        os.chdir(here)
    return [str(folder)]


html_extra_path = sample_viewer()
