"""The documentation in docs/: every ```python block of every page runs, in page order, in a
fresh temporary folder per page; and the site builds in strict mode (warnings are errors).

The pages are MyST markdown.  A ```{include} FILE``` block is replaced by the file's text
before the blocks are extracted (the pages share docs/_walk.md, the block that writes the
sample trial), so what runs is what the rendered page shows.  Only ```python blocks are code
to run; ```bash blocks are shell commands and are not run, and any other fence naming Python
(```py, ```pycon, ```ipython, {code-block} python, {doctest}, ...) fails the test, so that no
sample is skipped silently.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
PAGES = sorted(p for p in DOCS.glob("*.md") if not p.name.startswith("_"))
FENCE = re.compile(r"^(?P<fence>`{3,}|~{3,})(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=fence)[ \t]*$", re.M | re.S)
RUN = "python"
NOT_RUN = {"bash", "text", "{toctree}", "{eval-rst}"}


def expand(text: str) -> str:
    """The page with each ```{include} FILE``` block replaced by that file's text."""

    def include(match: re.Match[str]) -> str:
        info = match["info"].strip()
        if not info.startswith("{include}"):
            return match[0]
        return (DOCS / info.removeprefix("{include}").strip()).read_text()

    return FENCE.sub(include, text)


def blocks(page: Path) -> list[tuple[int, str]]:
    """The page's ```python blocks as (number, code); fails on a fence it does not know."""
    out = []
    for number, match in enumerate(FENCE.finditer(expand(page.read_text())), 1):
        info = match["info"].strip()
        language = info.split()[0] if info else ""
        if language == RUN:
            out.append((number, match["body"]))
        elif language not in NOT_RUN:
            raise AssertionError(
                f"{page.name}: block {number} is fenced as {info!r}: neither run ({RUN}) nor known not to be code"
            )
    return out


def test_pages_are_found() -> None:
    names = {p.stem for p in PAGES}
    assert {
        "index",
        "data-model",
        "reading",
        "writing",
        "analysis",
        "many-trials",
        "viewing",
        "cli",
        "format",
        "comparison",
        "changelog",
        "api",
    } <= names
    assert sum(len(blocks(p)) for p in PAGES) >= 25


def test_no_other_code_syntax() -> None:
    """reST-style samples would not be run: the pages use ```python fences only."""
    for page in PAGES:
        text = page.read_text()
        for marker in (".. code-block::", ".. doctest::", ".. testcode::", "{code-block}", "{doctest}", ">>> "):
            assert marker not in text, f"{page.name} contains {marker!r}, which the tests would not run"


@pytest.mark.parametrize("page", PAGES, ids=[p.stem for p in PAGES])
def test_page_samples_run(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    samples = blocks(page)
    if not samples:
        assert page.stem in {"comparison", "changelog", "api"}, f"{page.name} has no python sample"
        return
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": f"docs_{page.stem.replace('-', '_')}"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a sample must not warn unless it catches the warning itself
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="(?!c3dxr)")
        for number, code in samples:
            try:
                exec(compile(code, f"{page.name}, block {number}", "exec"), namespace)
            except Exception as exc:
                raise AssertionError(f"{page.name}, block {number} failed: {exc!r}\n{code}") from exc


@pytest.mark.skipif(
    importlib.util.find_spec("sphinx") is None
    or importlib.util.find_spec("myst_parser") is None
    or importlib.util.find_spec("pydata_sphinx_theme") is None,
    reason="the docs extras are not installed: pip install '.[docs]'",
)
def test_strict_build(tmp_path: Path) -> None:
    """sphinx-build -W --keep-going -b html: any warning fails, the messages are shown."""
    out = tmp_path / "html"
    # TMPDIR: the viewer page that docs/conf.py exports goes to a temporary folder, here pytest's
    env = dict(os.environ, PYTHONWARNINGS="ignore::DeprecationWarning", TMPDIR=str(tmp_path))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            "-d",
            str(tmp_path / "doctrees"),
            str(DOCS),
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert result.returncode == 0, result.stderr + result.stdout
    for page in PAGES:
        assert (out / f"{page.stem}.html").is_file()
    assert "C3DAccessor.platforms" in (out / "api.html").read_text()
    if importlib.util.find_spec("plotly") is not None:  # the viewing page's exported sample viewer
        assert (out / "walk-viewer.html").stat().st_size > 1_000_000
    shutil.rmtree(out)
