"""Hostile files read: sizes bounded by the file, the ROTATION section checked and lazy,
open_trials bounded and regular files only."""

from __future__ import annotations

import io
import os
import threading
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._model.rotation import RotationArray
from c3dxr._records.header import decode_header
from c3dxr._records.parameter import CHAR, Group, Parameter, ParameterSection, decode_parameters, encode_parameters
from c3dxr._records.processor import PROCESSORS
from c3dxr._records.reader import COUNT_FLOOR
from c3dxr._records.rotation import encode_rotations
from c3dxr.trial import open_trials
from tests.support.synthetic import c3d_bytes, patch_header

XYZ = np.random.default_rng(3).uniform(-100, 100, (20, 2, 3))


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _open(path: Path, errors: str = "ignore") -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(path, errors=errors)


def test_empty_strings_bounded_by_the_section() -> None:
    # dims (0, 255, 255, 255, 255): 4.2e9 strings of no byte each, in a record of 11 bytes
    intel = PROCESSORS["intel"]
    hostile = Parameter(1, "LABELS", CHAR, (0, 255, 255, 255, 255), np.empty(0, object))
    data = encode_parameters(ParameterSection([Group(1, "POINT"), hostile]), intel)
    with pytest.raises(c3dxr.C3DError, match="empty strings, more than the 512 bytes"):
        decode_parameters(data, intel, errors="raise")
    assert decode_parameters(data, intel, errors="ignore").records == [Group(1, "POINT")]  # those before it kept
    for shape in ((3,), (40, 40)):  # 3, and 1600 empty strings (more than the section's 512 bytes): valid
        fine = Parameter(1, "UNITS", CHAR, (0, *shape), np.empty(0, object))
        section = decode_parameters(encode_parameters(ParameterSection([Group(1, "POINT"), fine]), intel), intel)
        assert section.records[1].value.shape == shape and set(section.records[1].value.ravel()) == {b""}


@pytest.mark.parametrize("used", [3e8, 1e6])
def test_float_counts_beyond_16_bits_ignored(tmp_path: Path, used: float) -> None:
    path = _write(tmp_path / "f.c3d", c3d_bytes(XYZ, extra={"ANALOG:USED": np.float32(used)}))
    with pytest.raises(c3dxr.C3DError, match="more than a count holds"):
        c3dxr.open_dataset(path, errors="raise")
    assert _open(path).sizes["channel"] == 0  # header words 3 and 10 say no analogs


def _peak_of_open_and_load(data: bytes) -> tuple[xr.Dataset, int]:
    """The Dataset of ``data``, loaded, and the peak of Python and numpy allocations meanwhile."""
    _open(c3d_bytes(XYZ, analogs=np.zeros((20, 1, 2)))).load()  # imports and caches first
    tracemalloc.start()
    try:
        ds = c3dxr.open_dataset(data, errors="ignore").load()
        return ds, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("storage", ["int", "float"])
def test_counts_bounded_by_the_file(storage: str) -> None:
    # 65535 channels (ANALOG:USED) or points (POINT:USED and header word 2) in a file of 1.5 KB
    # (int) or 2 KB (float) whose data section (from byte 1024) cannot hold one frame of them,
    # and whose labels name 2 points and no channel: cut to the floor of 1024 the reader
    # believes whatever the file.
    for group, dim, extra, header in (
        ("ANALOG", "channel", {"ANALOG:USED": 65535, "ANALOG:RATE": 100.0}, {}),
        ("POINT", "point", {"POINT:USED": 65535}, {"point_count": 65535}),
    ):
        data = patch_header(c3d_bytes(XYZ, storage=storage, extra=extra), **header)
        kind = "analog channels" if group == "ANALOG" else "points"
        with pytest.raises(c3dxr.C3DError, match=f"65535 {kind} declared, more than the file holds"):
            c3dxr.open_dataset(data, errors="raise")
        ds, peak = _peak_of_open_and_load(data)
        assert ds.sizes[dim] == COUNT_FLOOR == 1024 and ds.sizes["frame"] == 0
        # about 0.3 MiB for 1024 labels, scales and the like (before: 18-19 MiB for 65535)
        assert peak < 2**20, (group, peak)


def test_counts_cut_to_one_frame_write_back_the_same() -> None:
    # 20 frames of 2 points and 250 channels in integer storage: 16 + 500 bytes a frame, 10320
    # bytes padded to 21 blocks (10752 bytes) after the parameters.  Declaring 65535 channels,
    # the section holds one frame of (10752 - 16) // 2 = 5368 channels: read so, as one frame.
    data = c3d_bytes(XYZ, analogs=np.zeros((20, 1, 250)), storage="int", extra={"ANALOG:USED": 65535})
    data_start = (decode_header(data[:512], PROCESSORS["intel"]).data_start - 1) * 512
    assert len(data) - data_start == 10752
    ds = _open(data).load()
    assert ds.sizes["channel"] == 5368 and ds.sizes["frame"] == 1
    back = _open(_written(ds)).load()  # the frame written holds the channels: read back the same
    assert back.sizes == ds.sizes
    np.testing.assert_array_equal(back.analogs.values, ds.analogs.values)


def _written(ds: xr.Dataset) -> bytes:
    out = io.BytesIO()
    c3dxr.to_c3d(ds, out)
    return out.getvalue()


def test_counts_kept_for_labelled_channels_and_points_without_frames() -> None:
    # a template of 300 labelled points and channels and no frame: each label takes bytes
    labels = [f"L{k}" for k in range(300)]
    data = c3d_bytes(np.zeros((0, 300, 3)), analogs=np.zeros((0, 1, 300)), point_labels=labels, channel_labels=labels)
    ds = c3dxr.open_dataset(data, errors="raise")
    assert ds.sizes["point"] == ds.sizes["channel"] == 300 and ds.sizes["frame"] == 0


def _rotation_file(frames_stored: int, **extra: object) -> bytes:
    """20 frames of data, then a ROTATION section of 2 segments holding ``frames_stored`` frames."""
    base = c3d_bytes(XYZ, extra={"ROTATION:USED": 2, "ROTATION:DATA_START": 0, **extra})
    block = len(base) // 512 + 1
    patched = c3d_bytes(XYZ, extra={"ROTATION:USED": 2, "ROTATION:DATA_START": block, **extra})
    matrices = np.broadcast_to(
        np.eye(4) * np.arange(1, frames_stored + 1)[:, None, None, None, None], (frames_stored, 1, 2, 4, 4)
    )
    words = encode_rotations(matrices, np.zeros((frames_stored, 1, 2)), PROCESSORS["intel"])
    return patched + words.tobytes()


def test_rotations_lazy_and_short_section_padded(tmp_path: Path) -> None:
    path = _write(tmp_path / "r.c3d", _rotation_file(15))
    with pytest.warns(c3dxr.C3DWarning, match="holds 15 of 20 frames; the rest are NaN"):
        ds = c3dxr.open_dataset(path)
    assert isinstance(ds.rotations.variable._data.array, RotationArray)  # not decoded at open
    # matrix k of frame k (diagonal k, k, k, k): a strided selection decodes the frames asked for
    np.testing.assert_array_equal(ds.rotations[2:12:3, 0, 1, 0, 0].values, [3, 6, 9, 12])
    loaded = ds.rotations.values
    assert np.isnan(loaded[15:]).all() and (loaded[14, 0, 0] == np.eye(4) * 15).all()
    # descending: frames 19, 15 (past the stored 15: NaN), 11, 7, 3 (values 12, 8, 4)
    np.testing.assert_array_equal(ds.rotations[::-4, 0, 0, 1, 1].values, [np.nan, np.nan, 12, 8, 4])


@pytest.mark.parametrize(
    "extra, message",
    [
        ({"ROTATION:USED": 255, "ROTATION:RATIO": 255}, "more than the file: rotations dropped"),
        ({"ROTATION:RATE": np.float32(np.inf), "ROTATION:RATIO": None}, "not a whole number"),
        ({"ROTATION:RATIO": np.float32(70000)}, "more than a count holds"),
    ],
)
def test_hostile_rotation_parameters(tmp_path: Path, extra: dict, message: str) -> None:
    data = _rotation_file(20, **{k: v for k, v in extra.items() if v is not None})
    path = _write(tmp_path / "r.c3d", data)
    with pytest.raises(c3dxr.C3DError, match=message):
        c3dxr.open_dataset(path, errors="raise")
    ds = _open(path).load()
    assert ds.sizes["frame"] == 20 and ds.points.shape == (20, 2, 3)


def test_truncated_rotation_section(tmp_path: Path) -> None:
    whole = _rotation_file(20)
    # half the section cut off: 10 frames of 136 bytes missing, NaN padding smaller than the file
    path = _write(tmp_path / "half.c3d", whole[: -10 * 2 * 68])
    ds = _open(path).load()
    assert np.isnan(ds.rotations.values[10:]).all() and not np.isnan(ds.rotations.values[:10]).any()
    # all of it cut off (ROTATION:DATA_START past the end): 2720 bytes of NaN for a 2560 byte file
    path = _write(tmp_path / "none.c3d", whole[: -20 * 2 * 68])
    with pytest.raises(c3dxr.C3DError, match="holds 0 of 20 frames.*rotations dropped"):
        c3dxr.open_dataset(path, errors="raise")
    ds = _open(path).load()
    assert "rotations" not in ds and ds.sizes["frame"] == 20
    assert ds.attrs["ROTATION:USED"] == 2  # the parameters stay


def test_trials_skip_fifos(tmp_path: Path) -> None:
    _write(tmp_path / "a.c3d", c3d_bytes(XYZ))
    os.mkfifo(tmp_path / "b.c3d")
    found: list[xr.Dataset] = []
    reader = threading.Thread(target=lambda: found.append(open_trials(tmp_path)), daemon=True)
    reader.start()
    reader.join(60)
    assert found and found[0].sizes["trial"] == 1  # the FIFO is no trial, and blocks nothing
    with pytest.raises(c3dxr.C3DError, match="not a regular file"):
        c3dxr.open_dataset(tmp_path / "b.c3d")


def _amplifying_trials(tmp_path: Path) -> Path:
    # 1 KB declaring 65535 frames (no data to hold: kept), next to 2000 points in 2 frames
    folder = tmp_path / "trials"
    folder.mkdir()
    no_trial = {"TRIAL:ACTUAL_START_FIELD": None, "TRIAL:ACTUAL_END_FIELD": None}
    _write(folder / "a.c3d", c3d_bytes(np.zeros((1, 0, 3)), extra={"POINT:FRAMES": 65535, **no_trial}))
    _write(folder / "b.c3d", c3d_bytes(np.ones((2, 2000, 3))))
    return folder


def test_trials_eager_stack_bounded(tmp_path: Path) -> None:
    folder = _amplifying_trials(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        with pytest.raises(c3dxr.C3DError, match="pass chunks"):
            open_trials(folder)  # 2 x 65535 x 2000 x 17 bytes: 4.2 GiB for 0.1 MiB of data


def test_trials_lazy_stack_costs_what_is_read(tmp_path: Path) -> None:
    folder = _amplifying_trials(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        tracemalloc.start()
        try:
            ds = open_trials(folder, chunks={})
            corner = ds.points.isel(frame=slice(0, 3), point=slice(0, 2)).values
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert ds.sizes["frame"] == 65535 and ds.sizes["point"] == 2000
    assert peak < 128 * 2**20  # was 5.3 GiB: the padding of trial a, made in full
    # trial a has no points: NaN; trial b holds ones in its 2 frames, NaN after them
    assert np.isnan(corner[0]).all()
    np.testing.assert_array_equal(corner[1, :2], 1.0)
    assert np.isnan(corner[1, 2]).all()
