"""Opening and writing C3D wherever it lives: buffers, file objects, pipes, fsspec files and URLs
(memory://, zip://, file://, HTTP and S3 servers started here on 127.0.0.1), against the same
file opened by its path.

The expected values are the path's own Dataset (the memory-mapped route, which the corpus and
peer tests check against ezc3d and py-c3d), and for bytes fetched the data section's layout:
frames ``a:b`` occupy ``(b - a) * frame_bytes`` bytes from DATA_START (docs/format.md §8).
"""

from __future__ import annotations

import contextlib
import io
import os
import pickle
import threading
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.corpus import corpus_path, corpus_rows
from tests.support.servers import RangeServer
from tests.support.synthetic import c3d_bytes

fsspec = pytest.importorskip("fsspec")


def _one_per_kind() -> list:
    """The smallest corpus file of each processor type x storage (all six c3d.org combinations)."""
    chosen: dict[tuple[str, str], dict[str, str]] = {}
    for row in corpus_rows():
        if row["ezc3d_ok"] != "ok" and row["pyc3d_ok"] != "ok":
            continue  # malformed files have tests of their own
        key = (row["processor_type"], row["storage"])
        if key not in chosen or int(row["bytes"]) < int(chosen[key]["bytes"]):
            chosen[key] = row
    if not chosen:
        return [pytest.param(None, marks=pytest.mark.skip(reason="corpus not available"))]
    return [pytest.param(row, id=f"{row['processor_type']}-{row['storage']}") for _, row in sorted(chosen.items())]


KINDS = _one_per_kind()


def _open(source, **kwargs) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(source, **kwargs).load()


def _engine(source, **kwargs) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return xr.open_dataset(source, **kwargs).load()  # the engine guessed from the bytes or name


@pytest.fixture(scope="module")
def http() -> RangeServer:
    with RangeServer({}) as server:
        yield server


def _routes(path: Path, tmp_path: Path, http: RangeServer) -> dict[str, object]:
    """Every input kind holding the file at ``path``, by name."""
    data = path.read_bytes()
    fs = fsspec.filesystem("memory")
    fs.pipe(f"/routes/{path.name}", data)
    archive = (
        tmp_path / f"study-{len(list(tmp_path.iterdir()))}.zip"
    )  # a new one each time (fsspec caches the archive's filesystem)
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"trials/{path.name}", data)
    http.files[f"/{path.name}"] = data
    read, write = os.pipe()

    def feed() -> None:
        with contextlib.suppress(BrokenPipeError), open(write, "wb") as f:  # broken: a test that does not read it
            f.write(data)

    threading.Thread(target=feed, daemon=True).start()
    return {
        "bytes": data,
        "bytearray": bytearray(data),
        "memoryview": memoryview(data),
        "BytesIO": io.BytesIO(data),
        "file object": open(path, "rb"),  # noqa: SIM115 (closed by the test)
        "pipe": open(read, "rb"),  # noqa: SIM115
        "memory URL": f"memory://routes/{path.name}",
        "OpenFile": fsspec.open(f"memory://routes/{path.name}"),
        "zip URL": f"zip://trials/{path.name}::{archive}",
        "file URL": f"file://{path}",
        "HTTP URL": f"{http.url}/{path.name}",
    }


@pytest.mark.parametrize("row", KINDS)
def test_every_input_kind_opens_identical_to_the_path(row, tmp_path, http) -> None:
    path = corpus_path(row)
    expected = _open(path)
    for name, source in _routes(path, tmp_path, http).items():
        got = _open(source)
        xr.testing.assert_identical(got, expected)
        assert got.encoding["source"], name
        if hasattr(source, "close"):
            source.close()
    for name, source in _routes(path, tmp_path, http).items():
        if name == "pipe":
            continue  # the engine's guess does not read a stream that cannot seek (its bytes would be gone)
        xr.testing.assert_identical(_engine(source), expected)
        if hasattr(source, "close"):
            source.close()


@pytest.mark.parametrize("row", KINDS[:2])
def test_every_input_kind_works_with_dask_chunks_and_pickles(row, tmp_path, http) -> None:
    path = corpus_path(row)
    expected = _open(path)
    for source in _routes(path, tmp_path, http).values():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", c3dxr.C3DWarning)
            lazy = c3dxr.open_dataset(source, chunks={})
        again = pickle.loads(pickle.dumps(lazy))  # as a dask worker gets it
        xr.testing.assert_identical(again.load(), expected)
        if hasattr(source, "close"):
            source.close()


def test_with_block_releases_every_kind(tmp_path, http) -> None:
    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    path = tmp_path / "trial.c3d"
    path.write_bytes(corpus_path(rows[0]).read_bytes())
    for name, source in _routes(path, tmp_path, http).items():
        with c3dxr.open_dataset(source) as ds:
            assert ds.points.isel(frame=slice(0, 3)).shape[0] == 3, name
    # the local file is let go at the end of the block: it can be replaced and opened anew
    with c3dxr.open_dataset(path) as ds:
        first = ds.points.values
        frames = ds.points.variable._data.array.source.origin  # the file's ByteSource
    assert frames._fd is None
    replacement = tmp_path / "other.c3d"
    replacement.write_bytes(corpus_path(rows[0]).read_bytes())
    os.replace(replacement, path)
    np.testing.assert_array_equal(c3dxr.open_dataset(path).points.values, first)
    with pytest.raises(c3dxr.C3DError, match="changed since it was opened"):
        ds.points.values  # the closed Dataset's file was replaced: refused, not read as if the same  # noqa: B018


# -- bytes fetched over HTTP and S3 -------------------------------------------------------


@pytest.fixture(scope="module")
def big() -> bytes:
    """A file of the benchmark's trial layout: 20 000 frames x 100 points, 32 channels x 10
    subsamples, float storage (57.6 MB)."""
    rng = np.random.default_rng(18)
    points = rng.normal(0, 500, size=(20_000, 100, 3)).astype(np.float32)
    analogs = rng.normal(0, 1, size=(20_000, 10, 32)).astype(np.float32)
    return c3d_bytes(points, analogs=analogs)


def _frame_bytes(data: bytes) -> int:
    with C3DFile(data) as c3d:
        return c3d.data.layout.frame_bytes


def test_http_selection_fetches_about_its_frames(big) -> None:
    frame_bytes = _frame_bytes(big)
    assert frame_bytes == 4 * (4 * 100 + 32 * 10)  # 4 words per point, 1 per sample, 4 bytes each
    local = c3dxr.open_dataset(big)
    with RangeServer({"/big.c3d": big}) as server:
        ds = c3dxr.open_dataset(f"{server.url}/big.c3d")
        assert server.served.bytes_sent <= 256 << 10  # the header and parameters only
        server.served.reset()
        part = ds.isel(frame=slice(7_000, 7_200)).load()  # 1% of the frames, all four variables
        needed = 200 * frame_bytes
        assert needed <= server.served.bytes_sent <= 1.5 * needed
        assert len(server.served.requests) == 1  # one range, shared by the four variables
        xr.testing.assert_identical(part, local.isel(frame=slice(7_000, 7_200)).load())
        server.served.reset()
        xr.testing.assert_identical(ds.load(), local.load())
        assert server.served.bytes_sent <= 1.05 * len(big)  # the whole file about once
        server.served.reset()
        server.files.update({f"/study/{k}.c3d": big for k in range(3)})
        stack = c3dxr.open_trials([f"{server.url}/study/{k}.c3d" for k in range(3)], chunks={})
        assert stack.sizes["trial"] == 3
        assert server.served.bytes_sent <= 3 * (256 << 10)  # the heads only: no file downloaded


@pytest.fixture(scope="module")
def s3_bucket(big):
    pytest.importorskip("s3fs")
    pytest.importorskip("moto.server")
    from tests.support.servers import s3_server

    with s3_server() as (options, served):
        fs = fsspec.filesystem("s3", **options)
        fs.mkdir("study")
        fs.pipe("study/big/big.c3d", big)
        yield fs, options, served


def test_s3_selection_fetches_about_its_frames(s3_bucket, big) -> None:
    fs, options, served = s3_bucket
    local = c3dxr.open_dataset(big)
    served.reset()
    ds = c3dxr.open_dataset("s3://study/big/big.c3d", storage_options=options)
    assert served.bytes_sent <= 256 << 10
    served.reset()
    part = ds.isel(frame=slice(12_000, 12_200)).load()
    needed = 200 * _frame_bytes(big)
    assert needed <= served.bytes_sent <= 1.5 * needed
    xr.testing.assert_identical(part, local.isel(frame=slice(12_000, 12_200)).load())
    # the lazy arrays pickle as the URL and options: unpickled, they fetch their own range
    pickled = pickle.dumps(ds)
    # the coordinates (time: 20 000 float64, 160 kB) and no data: the cache's 576 kB of frames stay behind
    assert len(pickled) < 300_000
    again = pickle.loads(pickled)
    xr.testing.assert_identical(again.isel(frame=[5, 19_999]).load(), local.isel(frame=[5, 19_999]).load())


def test_open_trials_over_s3_on_a_two_worker_cluster(s3_bucket, tmp_path) -> None:
    distributed = pytest.importorskip("distributed")
    rows = [r for r in corpus_rows() if r["file"].startswith("c3d.org/sample01/")][:3]
    if len(rows) < 3:
        pytest.skip("corpus not available")
    fs, options, served = s3_bucket
    folder = tmp_path / "study"
    folder.mkdir()
    for row in rows:
        data = corpus_path(row).read_bytes()
        (folder / corpus_path(row).name).write_bytes(data)
        fs.pipe(f"study/trials/{corpus_path(row).name}", data)
    expected = c3dxr.open_trials(folder).load().drop_vars("source")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0", host="127.0.0.1"
        ) as cluster,
        distributed.Client(cluster),
    ):
        tasks = c3dxr.open_trials("s3://study/trials/*.c3d", storage_options=options, parallel=True)
        served.reset()
        lazy = c3dxr.open_trials("s3://study/trials/*.c3d", storage_options=options, chunks={}, parallel=True)
        assert served.bytes_sent <= 3 * (256 << 10)  # the stack is built from the heads: no file downloaded
        computed = lazy.compute()  # the chunks read on the workers, from the pickled URL and options
    assert list(tasks.source.values) == [f"s3://study/trials/{corpus_path(r).name}" for r in rows]
    xr.testing.assert_identical(tasks.drop_vars("source"), expected)
    xr.testing.assert_identical(computed.drop_vars("source"), expected)


# -- outputs ---------------------------------------------------------------------------------


@pytest.mark.parametrize("row", KINDS)
def test_to_c3d_writes_the_same_bytes_to_every_output_kind(row, tmp_path) -> None:
    ds = _open(corpus_path(row))
    c3dxr.to_c3d(ds, tmp_path / "path.c3d")
    expected = (tmp_path / "path.c3d").read_bytes()
    buffer = io.BytesIO()
    c3dxr.to_c3d(ds, buffer)
    with open(tmp_path / "object.c3d", "wb") as f:
        c3dxr.to_c3d(ds, f)
    c3dxr.to_c3d(ds, f"memory://out/{row['file']}")
    c3dxr.to_c3d(ds, fsspec.open(f"memory://open/{row['file']}", "wb"))
    c3dxr.to_c3d(ds, f"file://{tmp_path}/url.c3d")
    memory = fsspec.filesystem("memory")
    outputs = {
        "BytesIO": buffer.getvalue(),
        "file object": (tmp_path / "object.c3d").read_bytes(),
        "memory URL": memory.cat(f"/out/{row['file']}"),
        "OpenFile": memory.cat(f"/open/{row['file']}"),
        "file URL": (tmp_path / "url.c3d").read_bytes(),
    }
    for name, data in outputs.items():
        assert data == expected, name
    xr.testing.assert_identical(_open(buffer.getvalue()), _open(tmp_path / "path.c3d"))


def test_to_c3d_to_s3_and_refusals_write_nothing(s3_bucket, monkeypatch) -> None:
    fs, options, _ = s3_bucket
    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    ds = _open(corpus_path(rows[0]))
    c3dxr.to_c3d(ds, "s3://study/out/a.c3d", storage_options=options)
    xr.testing.assert_identical(_open("s3://study/out/a.c3d", storage_options=options), ds)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        c3dxr.to_c3d(ds, "s3://study/out/a.c3d", storage_options=options)

    # the encoding fails in the second piece of the data section: nothing reaches any target
    from c3dxr._records import writer

    monkeypatch.setattr(writer, "ENCODE_BYTES", 50 * 4 * (4 * ds.sizes["point"]))
    calls = []
    original = writer.encode_analogs

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise ValueError("a sample the storage cannot hold")
        return original(*args, **kwargs)

    monkeypatch.setattr(writer, "encode_analogs", failing)
    buffer = io.BytesIO()
    with pytest.raises(c3dxr.C3DError, match="data section"):
        c3dxr.to_c3d(ds, buffer)
    assert buffer.getvalue() == b""
    calls.clear()
    with pytest.raises(c3dxr.C3DError, match="data section"):
        c3dxr.to_c3d(ds, "s3://study/out/b.c3d", storage_options=options)
    assert not fs.exists("study/out/b.c3d")


# -- bad input -------------------------------------------------------------------------------


def test_empty_sources_are_refused() -> None:
    read, write = os.pipe()
    os.close(write)
    fsspec.filesystem("memory").pipe("/empty/e.c3d", b"")
    for source in (b"", io.BytesIO(), open(read, "rb"), "memory://empty/e.c3d"):  # noqa: SIM115
        with pytest.raises(c3dxr.C3DError, match="empty"):
            c3dxr.open_dataset(source)


def test_http_errors_name_the_url(big) -> None:
    with RangeServer({"/big.c3d": big, "/cut.c3d": big}, cut={"/cut.c3d": 100_000}) as server:
        with pytest.raises(FileNotFoundError, match="missing.c3d"):
            c3dxr.open_dataset(f"{server.url}/missing.c3d")
        ds = c3dxr.open_dataset(f"{server.url}/cut.c3d")  # the first range is cut short too
        with pytest.raises(c3dxr.C3DError, match="cut.c3d"):
            ds.isel(frame=slice(0, 1000)).load()


def test_truncated_file_behind_a_url_is_refused(tmp_path) -> None:
    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    data = corpus_path(rows[0]).read_bytes()
    memory = fsspec.filesystem("memory")
    memory.pipe("/cut/t.c3d", data)
    ds = c3dxr.open_dataset("memory://cut/t.c3d")
    memory.pipe("/cut/t.c3d", data[:20_000])  # the object shrinks under the open Dataset
    with pytest.raises(c3dxr.C3DError, match="memory:///?cut/t.c3d"):
        ds.load()


def test_other_bad_inputs() -> None:
    with pytest.raises(c3dxr.C3DError, match="binary mode"):
        c3dxr.open_dataset(io.StringIO("not bytes"))
    with pytest.raises(TypeError, match="not int"):
        c3dxr.open_dataset(42)
    with pytest.raises(c3dxr.C3DError, match="not a C3D file"):
        c3dxr.open_dataset(io.BytesIO(b"\x00" * 1000))
    with pytest.raises(TypeError, match="storage_options are for URLs"):
        c3dxr.open_dataset(b"\x02\x50", storage_options={"anon": True})


def test_the_engine_guesses_streams_by_their_magic_bytes() -> None:
    from c3dxr.backend import C3DBackendEntrypoint

    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    data = corpus_path(rows[0]).read_bytes()
    engine = C3DBackendEntrypoint()
    stream = io.BytesIO(data)
    stream.seek(10)
    assert engine.guess_can_open(stream) and stream.tell() == 10  # read at byte 0, put back
    assert engine.guess_can_open(data) and engine.guess_can_open(memoryview(data))
    assert not engine.guess_can_open(io.BytesIO(b"\x89HDF\r\n\x1a\n" + bytes(1000)))
    assert not engine.guess_can_open(b"CDF\x01" + bytes(1000))
    assert engine.guess_can_open("zip://trials/a.c3d::study.zip") and engine.guess_can_open("s3://b/a.C3D")
    assert not engine.guess_can_open("s3://b/a.nc")


def test_a_url_without_fsspec_names_the_extra(monkeypatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "fsspec", None)  # import fsspec now fails
    with pytest.raises(ImportError, match=r"c3dxr\[remote\]"):
        c3dxr.open_dataset("s3://bucket/trial.c3d")


def test_the_command_line_takes_urls(tmp_path, http, capsys) -> None:
    import json

    from c3dxr.cli import main

    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    path = corpus_path(rows[0])
    routes = _routes(path, tmp_path, http)
    assert main(["info", "--json", str(path)]) == 0
    expected = json.loads(capsys.readouterr().out)[0]
    for name in ("zip URL", "HTTP URL"):
        url = routes[name]
        assert main(["info", "--json", url]) == 0, name
        summary = json.loads(capsys.readouterr().out)[0]
        assert summary.pop("file") == url
        assert summary == {k: v for k, v in expected.items() if k != "file"}
        assert main(["params", url, "-g", "POINT"]) == 0
        assert "LABELS" in capsys.readouterr().out
        assert main(["validate", url]) == 0
        assert capsys.readouterr().out.startswith(f"{url}: OK")
    assert main(["convert", routes["HTTP URL"], "-o", str(tmp_path / "converted.c3d")]) == 0
    capsys.readouterr()
    xr.testing.assert_identical(_open(tmp_path / "converted.c3d"), _open(path))
    for route in routes.values():
        if hasattr(route, "close"):
            route.close()
    assert main(["info", f"{http.url}/missing.c3d"]) == 1
    assert "missing.c3d" in capsys.readouterr().err
