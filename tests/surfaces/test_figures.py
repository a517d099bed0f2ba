"""docs/make_figures.py, the script that regenerates the analysis page's committed PNGs, still
runs on the page's trial and writes every figure the page shows."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_the_figures_script_writes_the_pages_figures(tmp_path: Path) -> None:
    pytest.importorskip("scipy.signal")
    pytest.importorskip("matplotlib")
    script = runpy.run_path(str(DOCS / "make_figures.py"), run_name="figures")
    written = script["figures"](tmp_path)
    shown = set(re.findall(r"\]\(figures/([\w-]+\.png)\)", (DOCS / "analysis.md").read_text()))
    assert shown == {p.name for p in written} == {"fill.png", "filter.png", "emg.png"}
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (DOCS / "figures" / path.name).is_file()
