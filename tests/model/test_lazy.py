"""Lazy reading: selections on the lazy Dataset equal the same selections on the loaded one,
also through dask and after pickling."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._model.lazy import CHUNK_BYTES, FrameSource
from c3dxr._records.reader import C3DFile
from tests.support.corpus import corpus_path, corpus_rows

# one file per processor x storage, with points and analogs, events, >255 points or channels
FILES = [
    "c3d.org/sample01/Eb015pi.c3d",
    "c3d.org/sample01/Eb015vr.c3d",
    "c3d.org/sample01/Eb015si.c3d",
    "c3d.org/sample01/Eb015sr.c3d",
    "c3d.org/sample01/Eb015vi.c3d",
    "ezc3d/Vicon.c3d",
    "opensim/jogging.c3d",
    "kineticstoolkit/many_analogs.c3d",
    "ezc3d/Kistler.c3d",
    "kineticstoolkit/walkingOptiTrack.c3d",
]


def _rows():
    rows = {r["file"]: r for r in corpus_rows()}
    return [pytest.param(rows[f], id=f) for f in FILES if f in rows] or [
        pytest.param(None, marks=pytest.mark.skip(reason="corpus not available"))
    ]


def _open(row, **kwargs) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(corpus_path(row), **kwargs)


def _pick(rng: np.random.Generator, options: list):
    return options[int(rng.integers(len(options)))]


def _selections(ds: xr.Dataset, rng: np.random.Generator, count: int) -> list[dict]:
    out = []
    for _ in range(count):
        sel: dict = {}
        n = ds.sizes["frame"]
        a, b = sorted(rng.integers(0, n + 1, 2))
        sel["frame"] = _pick(
            rng,
            [
                slice(a, b),
                slice(a, b, int(rng.integers(1, 7))),
                int(rng.integers(0, n)),
                list(rng.integers(0, n, 5)),
                slice(None, None, -3),
            ],
        )
        for dim in ("point", "channel", "subsample", "axis"):
            size = ds.sizes[dim]
            if size and rng.random() < 0.6:
                sel[dim] = _pick(
                    rng,
                    [
                        int(rng.integers(0, size)),
                        slice(int(rng.integers(0, size)), None),
                        sorted(set(rng.integers(0, size, 3).tolist())),
                    ],
                )
        out.append(sel)
    return out


@pytest.mark.parametrize("row", _rows())
def test_lazy_selections_equal_loaded(row) -> None:
    lazy = _open(row)
    assert all(not isinstance(v.variable._data, np.ndarray) for v in lazy.data_vars.values())  # nothing read
    loaded = _open(row).load()
    rng = np.random.default_rng(7)
    for sel in _selections(loaded, rng, 25):
        xr.testing.assert_identical(lazy.isel(sel), loaded.isel(sel))


@pytest.mark.parametrize("row", _rows())
def test_label_selection_equals_loaded(row) -> None:
    lazy, loaded = _open(row), _open(row).load()
    points = list(loaded.point.values[::3][:4])
    channels = list(loaded.channel.values[::2][:3])
    xr.testing.assert_identical(lazy.sel(point=points, channel=channels), loaded.sel(point=points, channel=channels))


@pytest.mark.parametrize("row", _rows())
def test_dask_and_pickle_equal_loaded(row) -> None:
    pytest.importorskip("dask")
    loaded = _open(row).load()
    chunked = _open(row, chunks={})
    assert chunked.points.chunks is not None
    xr.testing.assert_identical(chunked.compute(), loaded)
    xr.testing.assert_identical(pickle.loads(pickle.dumps(_open(row))).load(), loaded)
    xr.testing.assert_identical(pickle.loads(pickle.dumps(chunked)).compute(), loaded)
    sel = {"frame": slice(3, None, 5)}
    xr.testing.assert_identical(chunked.isel(sel).compute(), loaded.isel(sel))


def test_natural_chunks_are_advertised() -> None:
    rows = [r for r in corpus_rows() if r["file"] == "ezc3d/Kistler.c3d"]  # 3969 frames
    if not rows:
        pytest.skip("corpus not available")
    ds = _open(rows[0])
    with C3DFile.open(corpus_path(rows[0])) as c3d:
        frame_bytes = c3d.data.layout.frame_bytes  # 0 points, 16 channels x 10 int16 samples
    assert frame_bytes == 16 * 10 * 2
    frames = min(CHUNK_BYTES // frame_bytes, ds.sizes["frame"])
    assert ds.analogs.encoding["preferred_chunks"] == {"frame": frames, "subsample": 10, "channel": 16}
    assert ds.points.encoding["preferred_chunks"] == {"frame": frames, "point": 1, "axis": 3}  # 0 points


def test_reads_only_the_frames_asked_for(monkeypatch) -> None:
    """A selection of frames reads those frames' bytes only."""
    rows = [r for r in corpus_rows() if r["file"] == "ezc3d/Kistler.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    reads = []
    original = FrameSource.read

    def spy(self, start, stop):
        reads.append((start, stop))
        return original(self, start, stop)

    monkeypatch.setattr(FrameSource, "read", spy)
    ds = _open(rows[0])
    assert [r for r in reads if r[1] > r[0]] == []  # opening reads no frame
    zero = np.ravel(ds.attrs["FORCE_PLATFORM:ZERO"])  # [1, 10] in this file
    baseline = ds.isel(frame=slice(50, None))["channel_baseline"].values  # a slice of frames: the same ZERO frames
    assert [r for r in reads if r[1] > r[0]] == [(int(zero[0]) - 1, int(zero[1]))]  # the ZERO frames alone
    # the means of those frames, whatever frames the Dataset was cut to
    expected = ds.analogs.isel(frame=slice(int(zero[0]) - 1, int(zero[1]))).values.astype(np.float64).mean(axis=(0, 1))
    np.testing.assert_allclose(baseline, expected, rtol=1e-12)
    reads.clear()
    _ = ds.analogs.isel(frame=slice(100, 110)).values
    assert [r for r in reads if r[1] > r[0]] == [(100, 110)]


def test_file_truncated_after_opening(tmp_path) -> None:
    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    path = tmp_path / "trial.c3d"
    path.write_bytes(corpus_path(rows[0]).read_bytes())
    ds = c3dxr.open_dataset(path)
    _ = ds.points[:2].values  # the file is mapped now
    with open(path, "r+b") as f:  # another program cuts the file
        f.truncate(20000)
    with pytest.raises(c3dxr.C3DError, match="changed since it was opened"):
        ds.load()


@pytest.mark.parametrize("row", _rows())
def test_reads_in_many_blocks_on_threads_equal_one_block(row, monkeypatch) -> None:
    """Blocks of a few frames, decoded side by side on the decoding threads (every selection
    form: whole, strided, a point, a channel range), give what one block for the whole read
    gives."""
    from c3dxr._model import lazy
    from c3dxr._records import threads

    monkeypatch.setattr(lazy, "BLOCK_BYTES", 1 << 40)
    whole = _open(row).load()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        frame_bytes = C3DFile.open(corpus_path(row)).data.layout.frame_bytes
    monkeypatch.setattr(lazy, "BLOCK_BYTES", 3 * frame_bytes)
    monkeypatch.setattr(threads, "THREADS", 2)
    ds = _open(row)
    xr.testing.assert_identical(ds.load(), whole)
    n = ds.sizes["frame"]
    for selection in (
        {"frame": slice(1, n, 3)},
        {"frame": slice(None, None, -2)},
        {"point": 0},
        {"channel": slice(1, 4)},
    ):
        selection = {k: v for k, v in selection.items() if ds.sizes.get(k, 0) > 1}
        xr.testing.assert_identical(_open(row).isel(selection).load(), whole.isel(selection))


def _load_in_child(path: str, block_bytes: int, queue) -> None:
    from c3dxr._model import lazy

    lazy.BLOCK_BYTES = block_bytes
    with c3dxr.open_dataset(path) as ds:
        queue.put(float(np.nansum(ds.points.values)))


def test_forked_child_decodes_on_threads_of_its_own(monkeypatch) -> None:
    """A process forked after its parent started the decoding threads gets threads of its own
    (the parent's do not exist in the child: reusing their pool would wait forever)."""
    import multiprocessing

    from c3dxr._model import lazy
    from c3dxr._records import threads

    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork on this platform")
    path = str(corpus_path(rows[0]))
    block_bytes = 3 * C3DFile.open(path).data.layout.frame_bytes * 2
    monkeypatch.setattr(lazy, "BLOCK_BYTES", block_bytes)
    monkeypatch.setattr(threads, "THREADS", 2)
    expected = float(np.nansum(_open(rows[0]).points.values))  # the parent's pool now exists
    assert threads._POOL is not None
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_load_in_child, args=(path, block_bytes, queue))
    child.start()
    child.join(timeout=60)
    if child.is_alive():
        child.kill()
        pytest.fail("the forked child hung decoding on the parent's threads")
    assert child.exitcode == 0
    assert queue.get(timeout=5) == expected


@pytest.mark.parametrize("row", _rows()[:1])
def test_variables_decoded_side_by_side_work_out_the_words_once(row, monkeypatch) -> None:
    """Residuals and camera masks read at once from two threads (as dask computes them) share one
    pass over the point records: the second waits for the first's words."""
    import threading
    import time

    from c3dxr._model import lazy

    calls = []
    original = lazy.point_words

    def slow(records, *args, **kwargs):
        if len(records):  # not the zero-frame probe a read makes of the variable's shape
            calls.append(1)
            time.sleep(0.3)  # long enough for the other thread to ask for the same block
        return original(records, *args, **kwargs)

    monkeypatch.setattr(lazy, "point_words", slow)
    monkeypatch.setattr(lazy, "BLOCK_BYTES", 1 << 40)  # one block
    whole = _open(row).load()
    calls.clear()
    ds = _open(row)
    got = {}
    threads = [
        threading.Thread(target=lambda name=name: got.__setitem__(name, ds[name].values))
        for name in ("residuals", "camera_masks")
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1
    for name, values in got.items():
        np.testing.assert_array_equal(values, whole[name].values)
