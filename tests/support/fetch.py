"""Fetch the real-file corpus from its public repositories into a local cache.

``tests/corpus/MANIFEST.tsv`` names each file's source repository, path and commit, with its
size and sha256.  This module downloads every file from ``{base}/{repository}/{commit}/{path}``
(by default GitHub's raw-file host) with pooch, which checks the sha256 and keeps the file in
the cache, laid out as the manifest's ``file`` column says; the manifest is copied there last,
once every file is in place, so that :mod:`tests.support.corpus` takes the cache for a whole
corpus.  Files already in the cache with the right hash are not downloaded again.

Run it from the repository's root (pooch comes with the ``corpus`` extra)::

    pip install -e ".[test,corpus]"
    python -m tests.support.fetch                     # into the cache, then: python -m pytest
    python -m tests.support.fetch --base-url http://127.0.0.1:8000 --cache /tmp/corpus

Test-support module: imports the standard library and pooch only.
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = ROOT / "tests" / "corpus" / "MANIFEST.tsv"
RAW_BASE = "https://raw.githubusercontent.com"


def manifest_rows(manifest: Path = MANIFEST) -> list[dict[str, str]]:
    """The rows of a corpus manifest (tab-separated, one row per file, a header line first)."""
    with open(manifest, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f, delimiter="\t"))


def default_cache() -> Path:
    """``$C3DXR_CORPUS_CACHE``, else the user cache folder pooch chooses for c3dxr (``corpus`` in it).

    Raises
    ------
    ImportError
        Without ``$C3DXR_CORPUS_CACHE`` when pooch is not installed (the ``corpus`` extra).
    """
    if os.environ.get("C3DXR_CORPUS_CACHE"):
        return Path(os.environ["C3DXR_CORPUS_CACHE"])
    return Path(_pooch().os_cache("c3dxr")) / "corpus"


def source_url(row: dict[str, str], base: str = RAW_BASE) -> str:
    """Where a manifest row's file is published: ``{base}/{repository}/{commit}/{path}``, quoted."""
    return f"{base.rstrip('/')}/{row['source_repo']}/{row['commit']}/{quote(row['source_path'])}"


def fetch(cache: Path, *, base: str = RAW_BASE, manifest: Path = MANIFEST) -> int:
    """Download every file of ``manifest`` into ``cache`` and check its sha256.

    Parameters
    ----------
    cache
        The folder the corpus is laid out in (created when missing).
    base
        The URL under which ``{repository}/{commit}/{path}`` serves each file.
    manifest
        The corpus manifest to follow.

    Returns
    -------
    int
        The number of files in the cache once it is complete.

    Raises
    ------
    ImportError
        When pooch is not installed (the ``corpus`` extra).
    ValueError
        From pooch, when a downloaded file's sha256 differs from the manifest's (the file is
        not kept).
    """
    pooch = _pooch()
    rows = manifest_rows(manifest)
    for number, row in enumerate(rows, 1):
        target = cache / row["file"]
        pooch.retrieve(
            source_url(row, base),
            known_hash=f"sha256:{row['sha256']}",
            fname=target.name,
            path=target.parent,
            progressbar=False,
        )
        print(f"[{number}/{len(rows)}] {row['file']}", file=sys.stderr)
    shutil.copyfile(manifest, cache / "MANIFEST.tsv")
    return len(rows)


def _pooch():  # type: ignore[no-untyped-def]
    try:
        import pooch
    except ImportError as exc:
        raise ImportError('fetching the corpus needs pooch: pip install "c3dxr[corpus]"') from exc
    return pooch


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.support.fetch", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--base-url", default=RAW_BASE, help=f"where {{repository}}/{{commit}}/{{path}} are served (default {RAW_BASE})"
    )
    parser.add_argument(
        "--cache", type=Path, default=None, help="the folder to fill (default: $C3DXR_CORPUS_CACHE or the user cache)"
    )
    args = parser.parse_args(argv)
    cache = args.cache if args.cache is not None else default_cache()
    count = fetch(cache, base=args.base_url)
    print(f"{count} files in {cache}; tests find them there (or set C3DXR_CORPUS={cache})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
