"""Outer indexing of the lazy arrays: a list or a step of frames reads those frames alone, in as
few ranges as they need, and decodes to what the whole file decodes to; and lazy reads nested
in a job of c3dxr's own decoding threads finish."""

from __future__ import annotations

import multiprocessing
import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._model import lazy
from c3dxr._model.lazy import FrameSource
from c3dxr._model.rotation import RotationArray
from c3dxr._records import threads
from c3dxr._records.reader import C3DFile
from tests.support.corpus import CORPUS
from tests.support.synthetic import c3d_bytes

FRAMES = 6000
POINTS, SUBSAMPLES, CHANNELS = 4, 2, 3
# float storage: 4 words of 4 bytes per point, 4 bytes per analog sample (docs/format.md §8)
FRAME_BYTES = POINTS * 16 + SUBSAMPLES * CHANNELS * 4


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[str, np.ndarray, np.ndarray]:
    """A float-storage file whose values say where they are: point p of frame f at x = f,
    y = p, z = f + p; analog channel c of subsample s at f + s / 10 + c / 100."""
    f = np.arange(FRAMES, dtype=np.float64)
    p = np.arange(POINTS, dtype=np.float64)
    points = np.stack(np.broadcast_arrays(f[:, None], p[None, :], f[:, None] + p[None, :]), -1)
    s, c = np.arange(SUBSAMPLES) / 10, np.arange(CHANNELS) / 100
    analogs = f[:, None, None] + s[None, :, None] + c[None, None, :]
    path = tmp_path_factory.mktemp("selection") / "long.c3d"
    path.write_bytes(c3d_bytes(points, analogs=analogs))
    return str(path), points.astype(np.float32), analogs.astype(np.float32)


@pytest.fixture
def reads(monkeypatch) -> list[tuple[int, int]]:
    """The (start, stop) frame ranges the lazy arrays ask the file for."""
    seen: list[tuple[int, int]] = []
    original = FrameSource.read

    def spy(self, start, stop):
        if stop > start:  # not the zero-frame probe of a read's shape
            seen.append((start, stop))
        return original(self, start, stop)

    monkeypatch.setattr(FrameSource, "read", spy)
    return seen


def test_frame_bytes_as_the_format_says(recording) -> None:
    with C3DFile.open(recording[0]) as c3d:
        assert c3d.data.layout.frame_bytes == FRAME_BYTES


def test_three_frames_of_a_long_file_read_three_frames(recording, reads) -> None:
    path, points, analogs = recording
    n = FRAMES
    wanted = [0, n // 2, n - 1]
    ds = c3dxr.open_dataset(path)
    got = ds.points.isel(frame=wanted).values
    assert sorted(reads) == [(0, 1), (n // 2, n // 2 + 1), (n - 1, n)]  # 3 frames of bytes, not 6000
    np.testing.assert_array_equal(got, points[wanted])
    reads.clear()
    np.testing.assert_array_equal(ds.analogs.isel(frame=wanted).values, analogs[wanted])
    assert sum(stop - start for start, stop in reads) == 3


def test_a_wide_step_reads_each_frame_alone(recording, reads) -> None:
    path, points, _ = recording
    step = lazy.GAP_BYTES // FRAME_BYTES + 2  # more stored bytes between two frames than one read takes in
    ds = c3dxr.open_dataset(path)
    got = ds.points.isel(frame=slice(5, None, step)).values
    frames = np.arange(5, FRAMES, step)
    assert sorted(reads) == [(int(f), int(f) + 1) for f in frames]
    np.testing.assert_array_equal(got, points[frames])


def test_a_narrow_step_reads_ranges_but_decodes_the_frames_asked_for(recording, reads, monkeypatch) -> None:
    path, points, _ = recording
    decoded = []
    original = lazy.decode_coordinates

    def count(records, *args, **kwargs):
        decoded.append(len(records))
        return original(records, *args, **kwargs)

    monkeypatch.setattr(lazy, "decode_coordinates", count)
    ds = c3dxr.open_dataset(path)
    got = ds.points.isel(frame=slice(1, None, 3)).values
    frames = np.arange(1, FRAMES, 3)
    np.testing.assert_array_equal(got, points[frames])
    assert sum(decoded) == len(frames)  # frames between the ones asked for are not decoded
    assert min(start for start, _ in reads) == 1 and max(stop for _, stop in reads) == frames[-1] + 1
    assert sum(stop - start for start, stop in reads) == frames[-1] + 1 - frames[0]  # the span once, no frame twice


def test_unsorted_repeated_and_other_dimensions(recording) -> None:
    """Outer selections on every dimension at once equal the same selection of the values the
    file was written from (and of the eager Dataset)."""
    path, points, analogs = recording
    ds = c3dxr.open_dataset(path)
    eager = c3dxr.open_dataset(path).load()
    frames = [4000, 7, 7, 5999, 1]
    pts, axes, subs, chans = [3, 0], [2, 0], [1, 0], [2, 0]
    got = ds.points.isel(frame=frames, point=pts, axis=axes).values
    np.testing.assert_array_equal(got, points[np.ix_(frames, pts, axes)])
    got = ds.analogs.isel(frame=frames, subsample=subs, channel=chans).values
    np.testing.assert_array_equal(got, analogs[np.ix_(frames, subs, chans)])
    for sel in (
        {"frame": frames, "point": 1},
        {"frame": slice(None, None, -700), "channel": [1, 2]},
        {"frame": 4321, "point": [2, 1]},
    ):
        xr.testing.assert_identical(ds.isel(sel).load(), eager.isel(sel))


ROTATION_SAMPLE = CORPUS / "ezc3d/C3DRotationExample.c3d"  # 340 frames of 21 segments


@pytest.mark.skipif(not ROTATION_SAMPLE.is_file(), reason="corpus not available")
def test_rotation_frames_read_alone(monkeypatch) -> None:
    seen: list[int] = []
    original = RotationArray._stored

    def spy(self, start, stop):
        seen.append(stop - start)
        return original(self, start, stop)

    eager = c3dxr.open_dataset(ROTATION_SAMPLE).load()
    monkeypatch.setattr(RotationArray, "_stored", spy)
    ds = c3dxr.open_dataset(ROTATION_SAMPLE)
    n = ds.sizes["frame"]
    wanted = [0, n // 2, n - 1]
    for name in ("rotations", "rotation_reliability"):
        seen.clear()
        xr.testing.assert_identical(ds[name].isel(frame=wanted).load(), eager[name].isel(frame=wanted))
        assert seen == [1, 1, 1]  # three frames of the section, not the 340 between
    sel = {"frame": [300, 2, 2], "segment": [5, 1], "row": 3}
    xr.testing.assert_identical(ds.rotations.isel(sel).load(), eager.rotations.isel(sel))


def _nested_reads(path: str, queue) -> None:
    """In a child: each of four jobs on c3dxr's decoding threads reads a lazy variable whose
    read spans many decode blocks (the jobs' own blocks then ask for the same threads)."""
    threads.THREADS = 2
    lazy.BLOCK_BYTES = 2 * 5 * FRAME_BYTES  # 5 frames per block per thread: 1200 blocks
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        ds = c3dxr.open_dataset(path)
        sums: dict[int, float] = {}
        threads.side_by_side(lambda k: sums.__setitem__(k, float(ds.points[:, k].sum())), range(4))
    queue.put(sums)


def test_lazy_reads_inside_a_job_of_the_decoding_threads_finish(recording) -> None:
    """Formerly a deadlock: the jobs held both threads while waiting for their own blocks."""
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork on this platform")
    path, points, _ = recording
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_nested_reads, args=(path, queue))
    child.start()
    child.join(timeout=60)
    if child.is_alive():
        child.kill()
        pytest.fail("reading lazily inside a job on the decoding threads hung")
    assert child.exitcode == 0
    sums = queue.get(timeout=5)
    # point k: x = f, y = k, z = f + k over 6000 frames, summed in float32 by xarray: compare to numpy's sum
    assert sums == {k: float(points[:, k].sum()) for k in range(4)}
