"""The ROTATION section (C-Motion 4x4 transforms): read against ezc3d, written back."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.corpus import CORPUS

SAMPLE = CORPUS / "ezc3d/C3DRotationExample.c3d"  # Theia3D: 21 segments, 340 frames, RATIO 1
pytestmark = pytest.mark.skipif(not SAMPLE.is_file(), reason="corpus not available")


def test_rotations_agree_with_ezc3d() -> None:
    ezc3d = pytest.importorskip("ezc3d")
    ds = c3dxr.open_dataset(SAMPLE, errors="raise")
    assert ds.rotations.dims == ("frame", "rotation_subsample", "segment", "row", "column")
    assert ds.sizes["segment"] == 21 and list(ds.segment.values[:2]) == ["worldbody_4X4", "pelvis_4X4"]
    peer = ezc3d.c3d(str(SAMPLE))["data"]["rotations"]  # (row, column, segment, frame)
    ours = ds.rotations.isel(rotation_subsample=0).transpose("row", "column", "segment", "frame").values
    # ezc3d writes NaN matrices where the reliability is negative (its Rotation.cpp); compare the rest
    reliable = ds.rotation_reliability.isel(rotation_subsample=0).transpose("segment", "frame").values >= 0
    np.testing.assert_array_equal(ours[:, :, reliable], peer[:, :, reliable])
    assert np.isnan(peer[:, :, ~reliable][:3]).all()
    # a transform's last row is (0, 0, 0, 1) where it is reliable
    np.testing.assert_array_equal(
        ds.rotations.values[..., 3, :][reliable.T[:, None, :]], [[0, 0, 0, 1]] * int(reliable.sum())
    )


def test_rotations_written_back(tmp_path) -> None:
    ds = c3dxr.open_dataset(SAMPLE)
    c3dxr.to_c3d(ds, tmp_path / "same.c3d")
    xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "same.c3d"), ds)
    part = ds.isel(segment=[1, 4], frame=slice(10, 60))
    c3dxr.to_c3d(part, tmp_path / "part.c3d", processor="dec")
    back = c3dxr.open_dataset(tmp_path / "part.c3d", errors="raise")
    xr.testing.assert_identical(back.rotations, part.rotations)
    xr.testing.assert_identical(back.rotation_reliability, part.rotation_reliability)
    with C3DFile.open(tmp_path / "part.c3d") as c3d:
        assert c3d.count("ROTATION", "USED") == 2
        assert c3d.strings("ROTATION", "LABELS") == list(part.segment.values)
        assert c3d.rotations.offset >= c3d.data.data_offset + 50 * c3d.data.layout.frame_bytes  # after the data
