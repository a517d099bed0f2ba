"""The real-file corpus: where it is, its manifest rows, and pytest params over them.

The manifest is ``tests/corpus/MANIFEST.tsv`` in this repository: one row per file with its
source repository, path and commit, size, sha256 and what the file declares (processor type,
storage, counts, rates, notes, whether the peers read it).  The files themselves are looked
for, in this order, in

1. ``$C3DXR_CORPUS``, when it is set;
2. ``../shared/c3d`` beside the checkout (the project's shared copy; CI uses it);
3. the cache that ``python -m tests.support.fetch`` fills from the files' public repositories
   (``$C3DXR_CORPUS_CACHE``, else the user cache folder of pooch).

A folder counts as the corpus when it holds ``MANIFEST.tsv`` (the fetch step writes it last);
tests over the corpus skip when none does.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.support.fetch import MANIFEST, default_cache, manifest_rows

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "c3d"


def _locate() -> Path:
    if os.environ.get("C3DXR_CORPUS"):
        return Path(os.environ["C3DXR_CORPUS"])
    if (SHARED / "MANIFEST.tsv").is_file():
        return SHARED
    try:
        return default_cache()
    except ImportError:  # no pooch, no cache: the shared path is named in the skip reasons
        return SHARED


CORPUS = _locate()


def corpus_rows() -> list[dict[str, str]]:
    """Rows of the repository's manifest, or [] when no corpus folder was found."""
    if not (CORPUS / "MANIFEST.tsv").is_file():
        return []
    return manifest_rows(MANIFEST)


def corpus_params(rows: list[dict[str, str]] | None = None) -> list:
    """pytest params over corpus files (id = path below the corpus), or one skipped param."""
    rows = corpus_rows() if rows is None else rows
    if not rows:
        reason = f"corpus not found at {CORPUS} (set C3DXR_CORPUS, or run python -m tests.support.fetch)"
        return [pytest.param(None, marks=pytest.mark.skip(reason=reason))]
    return [pytest.param(row, id=row["file"]) for row in rows]


def corpus_path(row: dict[str, str]) -> Path:
    """Where a manifest row's file is in the corpus folder."""
    return CORPUS / row["file"]


def open_corpus(row: dict[str, str], **kwargs: object):
    """A corpus file's Dataset, the C3DWarnings of its repairs silenced."""
    import warnings

    import c3dxr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(corpus_path(row), **kwargs)  # type: ignore[arg-type]
