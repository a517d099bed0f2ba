"""One frame chunking for every variable and coordinate of a Dataset, on every ``chunks=`` form,
for a file of more than one natural chunk (64 MiB of frames)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._model.lazy import CHUNK_BYTES
from c3dxr._records.reader import C3DFile
from tests.support.synthetic import c3d_bytes

dask = pytest.importorskip("dask")

FRAMES, POINTS, SUBSAMPLES, CHANNELS = 50_000, 8, 20, 16
FRAME_BYTES = POINTS * 16 + SUBSAMPLES * CHANNELS * 4  # float storage (docs/format.md §8): 1408
NATURAL = CHUNK_BYTES // FRAME_BYTES  # 47662 frames: the file holds 70 MB, two natural chunks
ANALOG_FRAME = SUBSAMPLES * CHANNELS * 4  # decoded float32 analogs per frame: the widest variable


@pytest.fixture(scope="module")
def long_file(tmp_path_factory) -> str:
    rng = np.random.default_rng(19)
    points = rng.normal(0, 500, (FRAMES, POINTS, 3)).astype(np.float32)
    analogs = rng.normal(0, 1, (FRAMES, SUBSAMPLES, CHANNELS)).astype(np.float32)
    path = tmp_path_factory.mktemp("chunks") / "long.c3d"
    path.write_bytes(c3d_bytes(points, analogs=analogs))
    return str(path)


def _frame_chunks(ds: xr.Dataset) -> dict[str, tuple[int, ...]]:
    return {
        name: var.chunks[var.dims.index("frame")]
        for name, var in ds.variables.items()
        if "frame" in var.dims and var.chunks
    }


def test_the_file_is_larger_than_a_natural_chunk(long_file) -> None:
    with C3DFile.open(long_file) as c3d:
        assert c3d.data.layout.frame_bytes == FRAME_BYTES
        assert c3d.data.frame_count * FRAME_BYTES > CHUNK_BYTES


@pytest.mark.parametrize(
    ("chunks", "limit", "expected"),
    [
        ({}, None, NATURAL),
        ("auto", "16MiB", 16 * 2**20 // ANALOG_FRAME),  # 13107: less than a natural chunk fits
        ("auto", "200MiB", FRAMES),  # three natural chunks fit: the whole file
        ({"frame": "auto"}, "16MiB", 16 * 2**20 // ANALOG_FRAME),
        ({"frame": 10_000}, None, 10_000),
        ({"point": 3}, None, NATURAL),  # frame left out: the natural chunk
        ({"channel": "auto"}, None, NATURAL),
        (20_000, None, 20_000),
    ],
    ids=lambda v: repr(v),
)
def test_every_variable_shares_one_frame_chunking(long_file, chunks, limit, expected) -> None:
    with dask.config.set({"array.chunk-size": limit or dask.config.get("array.chunk-size")}):
        ds = c3dxr.open_dataset(long_file, chunks=chunks)
    sizes = ds.chunks  # raised "inconsistent chunks" before, for {} and "auto"
    per_variable = _frame_chunks(ds)
    assert {"points", "residuals", "camera_masks", "analogs", "time"} <= per_variable.keys()
    assert set(per_variable.values()) == {sizes["frame"]}
    assert sizes["frame"][0] == min(expected, FRAMES)
    assert sum(sizes["frame"]) == FRAMES
    # the values across a chunk boundary are the lazy file's
    around = {"frame": slice(expected - 2, expected + 2)}
    xr.testing.assert_identical(ds.isel(around).compute(), c3dxr.open_dataset(long_file).isel(around).load())


def test_xarray_engine_natural_chunks_are_one_chunking(long_file) -> None:
    """Through ``xr.open_dataset`` each variable is chunked by what it advertises: the same
    natural frame chunk for all, time and the data variables alike."""
    ds = xr.open_dataset(long_file, engine="c3d", chunks={})
    assert set(_frame_chunks(ds).values()) == {(NATURAL, FRAMES - NATURAL)}
    assert ds.chunks["frame"] == (NATURAL, FRAMES - NATURAL)


def test_chunk_names_follow_the_file_and_the_request(long_file) -> None:
    """The same file and request name the same dask arrays; another request, other names."""
    a = c3dxr.open_dataset(long_file, chunks={}).points.data.name
    assert c3dxr.open_dataset(long_file, chunks={}).points.data.name == a
    assert c3dxr.open_dataset(long_file, chunks={"frame": 1000}).points.data.name != a
