"""The corpus from a clone: the repository's manifest, the fetch step, and the copy in use.

The fetch step is tested against a local HTTP server on 127.0.0.1 that serves two small files
laid out as ``{repository}/{commit}/{path}``, as the public raw-file host does; the corpus in
use (when there is one) is checked file by file against the manifest's sizes and hashes.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import http.server
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.corpus import CORPUS, SHARED, corpus_params, corpus_path, corpus_rows
from tests.support.fetch import MANIFEST, fetch, manifest_rows, source_url

COLUMNS = ["file", "source_repo", "source_path", "commit", "bytes", "sha256"]


def test_manifest_names_where_each_file_comes_from() -> None:
    rows = manifest_rows()
    assert len(rows) == 123
    assert len({r["file"] for r in rows}) == len(rows)
    for row in rows:
        assert all(row[c] for c in COLUMNS), row["file"]
        assert len(row["commit"]) == 40 and int(row["commit"], 16) >= 0
        assert len(row["sha256"]) == 64 and int(row["sha256"], 16) >= 0


@pytest.mark.skipif(not (SHARED / "MANIFEST.tsv").is_file(), reason=f"no shared corpus at {SHARED}")
def test_manifest_is_the_shared_corpus_manifest() -> None:
    """The repository's copy says what the shared folder's MANIFEST.tsv says, row for row."""
    assert manifest_rows() == manifest_rows(SHARED / "MANIFEST.tsv")


@pytest.mark.parametrize("row", corpus_params())
def test_corpus_file_matches_the_manifest(row: dict[str, str]) -> None:
    data = corpus_path(row).read_bytes()
    assert len(data) == int(row["bytes"])
    assert hashlib.sha256(data).hexdigest() == row["sha256"]


def test_source_url_quotes_the_path() -> None:
    row = {"source_repo": "o/r", "commit": "c" * 40, "source_path": "a b/Gait - CGM2 1.c3d"}
    assert source_url(row, "http://h/") == f"http://h/o/r/{'c' * 40}/a%20b/Gait%20-%20CGM2%201.c3d"


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, Path, list[dict[str, str]]]]:
    """A server on 127.0.0.1 publishing two made-up files, and a manifest naming them."""
    files = {"one/a.c3d": b"first file\n" * 100, "two/sub dir/b.c3d": bytes(range(256)) * 4}
    root = tmp_path / "served"
    rows = []
    for n, (name, data) in enumerate(files.items()):
        row = {
            "file": name,
            "source_repo": f"owner{n}/repo",
            "source_path": f"data/{Path(name).name}",
            "commit": f"{n}" * 40,
            "bytes": str(len(data)),
            "sha256": hashlib.sha256(data).hexdigest(),
        }
        target = root / row["source_repo"] / row["commit"] / row["source_path"]
        target.parent.mkdir(parents=True)
        target.write_bytes(data)
        rows.append(row)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    handler.log_message = lambda *args: None  # type: ignore[attr-defined, method-assign]
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", tmp_path, rows
    finally:
        server.shutdown()
        server.server_close()


def _write_manifest(path: Path, rows: list[dict[str, str]]) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, delimiter="\t")
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_fetch_downloads_checks_and_lays_out_the_files(served: tuple[str, Path, list[dict[str, str]]]) -> None:
    pytest.importorskip("pooch")
    base, tmp, rows = served
    manifest = _write_manifest(tmp / "MANIFEST.tsv", rows)
    cache = tmp / "cache"
    assert fetch(cache, base=base, manifest=manifest) == 2
    for row in rows:
        assert hashlib.sha256((cache / row["file"]).read_bytes()).hexdigest() == row["sha256"]
    assert (cache / "MANIFEST.tsv").read_bytes() == manifest.read_bytes()  # written once complete


def test_fetch_refuses_a_file_whose_hash_differs(served: tuple[str, Path, list[dict[str, str]]]) -> None:
    pytest.importorskip("pooch")
    base, tmp, rows = served
    rows[1]["sha256"] = "0" * 64
    manifest = _write_manifest(tmp / "MANIFEST.tsv", rows)
    cache = tmp / "cache"
    with pytest.raises(ValueError, match="SHA256"):
        fetch(cache, base=base, manifest=manifest)
    assert not (cache / rows[1]["file"]).exists()
    assert not (cache / "MANIFEST.tsv").exists()  # an incomplete cache is not taken for the corpus


def test_corpus_rows_come_from_the_repository_manifest() -> None:
    if not (CORPUS / "MANIFEST.tsv").is_file():
        assert corpus_rows() == []
    else:
        assert corpus_rows() == manifest_rows(MANIFEST)
