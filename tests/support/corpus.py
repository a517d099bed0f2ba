"""The real-file corpus: where it is, its manifest rows, and pytest params over them.

The files are looked for in ``$C3DXR_CORPUS`` or else ``../shared/c3d`` beside the checkout;
tests over them skip when neither holds the corpus.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORPUS = Path(os.environ.get("C3DXR_CORPUS", ROOT.parent / "shared" / "c3d"))
MANIFEST = CORPUS / "MANIFEST.tsv"


def corpus_rows() -> list[dict[str, str]]:
    """Rows of MANIFEST.tsv, or [] when the corpus is not beside this checkout."""
    if not MANIFEST.is_file():
        return []
    with open(MANIFEST, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f, delimiter="\t"))


def corpus_params(rows: list[dict[str, str]] | None = None) -> list:
    """pytest params over corpus files (id = path below the corpus), or one skipped param."""
    rows = corpus_rows() if rows is None else rows
    if not rows:
        return [pytest.param(None, marks=pytest.mark.skip(reason=f"corpus not found at {CORPUS}"))]
    return [pytest.param(row, id=row["file"]) for row in rows]


def corpus_path(row: dict[str, str]) -> Path:
    return CORPUS / row["file"]


def open_corpus(row: dict[str, str], **kwargs: object):
    """A corpus file's Dataset, the C3DWarnings of its repairs silenced."""
    import warnings

    import c3dxr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(corpus_path(row), **kwargs)  # type: ignore[arg-type]
