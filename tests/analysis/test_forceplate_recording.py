"""Force-platform baselines as a property of the recording, loaded baselines, bad plates.

Each case doctors a copy of c3d.org sample08 TESTAPI.c3d (two type-2 plates, ZERO = [1, 10],
450 frames at 50 Hz; its forces agree with ezc3d in test_forceplate) in ``tmp_path``: the
parameters are edited in a Dataset and written with ``to_c3d``, whose parameter round trip the
writer tests check.  The expected values are the file's own signals: a force with the baseline
is the force without it less the mean over the ZERO frames (the baseline is linear).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from tests.support.corpus import CORPUS

SAMPLE = CORPUS / "c3d.org/sample08/TESTAPI.c3d"
pytestmark = pytest.mark.skipif(not SAMPLE.is_file(), reason="corpus not available")


def doctored(tmp_path, **attrs) -> xr.Dataset:
    """TESTAPI with some FORCE_PLATFORM parameters replaced, written and opened again."""
    ds = c3dxr.open_dataset(SAMPLE, errors="ignore")
    ds.attrs.update({f"FORCE_PLATFORM:{k}": v for k, v in attrs.items()})
    path = tmp_path / "doctored.c3d"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        c3dxr.to_c3d(ds, path, overwrite=True)
    return c3dxr.open_dataset(path, errors="raise")


def test_slicing_does_not_move_the_baseline(tmp_path) -> None:
    ds = c3dxr.open_dataset(SAMPLE, errors="ignore")
    whole = ds.c3d.platforms()
    part = ds.sel(frame=slice(30, None))
    xr.testing.assert_allclose(part.c3d.platforms()["force"], whole["force"].sel(frame=slice(30, None)))
    # the baseline is the mean over frames 1-10 of the file, whichever frames are selected
    raw = ds.c3d.platforms(baseline=False)["force"]
    np.testing.assert_allclose(
        whole["force"].values, (raw - raw.sel(frame=slice(1, 10)).mean(("frame", "subsample"))).values, atol=1e-9
    )
    assert whole.attrs["baseline_frames"].tolist() == [1, 10]


def test_a_written_slice_points_zero_at_the_same_frames(tmp_path) -> None:
    ds = doctored(tmp_path, ZERO=np.array([40, 50], np.int16))
    whole = ds.c3d.platforms()
    assert whole["baselined"].all() and whole.attrs["baseline_frames"].tolist() == [40, 50]
    c3dxr.to_c3d(ds.sel(frame=slice(30, 200)), tmp_path / "part.c3d")
    back = c3dxr.open_dataset(tmp_path / "part.c3d", errors="raise")
    assert back.attrs["FORCE_PLATFORM:ZERO"].tolist() == [40 - 30 + 1, 50 - 30 + 1]  # the file counts from 30
    xr.testing.assert_allclose(back.c3d.platforms()["force"], whole["force"].sel(frame=slice(30, 200)))


def test_a_slice_without_the_zero_frames_is_written_without_a_baseline(tmp_path) -> None:
    ds = c3dxr.open_dataset(SAMPLE, errors="ignore")
    with pytest.warns(c3dxr.C3DWarning, match=r"baseline frames 1-10 are not among the frames written \(30-450\)"):
        c3dxr.to_c3d(ds.sel(frame=slice(30, None)), tmp_path / "late.c3d")
    back = c3dxr.open_dataset(tmp_path / "late.c3d", errors="raise")
    assert back.attrs["FORCE_PLATFORM:ZERO"].tolist() == [0, 0]
    assert "channel_baseline" not in back.coords


def test_a_loaded_baseline_is_skipped(tmp_path) -> None:
    """ZERO moved onto frames 300-315, where plate 1 carries the subject (its peak is at 308)."""
    ds = doctored(tmp_path, ZERO=np.array([300, 315], np.int16))
    with pytest.warns(c3dxr.C3DWarning, match=r"ZERO frames 300-315: plate 1 carries \d+ N there") as caught:
        result = ds.c3d.platforms()
    assert len(caught) == 1  # plate 2 is unloaded there: its baseline is removed
    raw = ds.c3d.platforms(baseline=False)
    assert result["baselined"].values.tolist() == [False, True]
    np.testing.assert_array_equal(result["force"].sel(platform=1).values, raw["force"].sel(platform=1).values)
    load = float(abs(raw["force"].sel(platform=1, axis="z").sel(frame=slice(300, 315))).mean())
    assert load > 500  # body weight: what the baseline would have removed (the old behaviour)
    with pytest.raises(c3dxr.C3DError, match="plate 1 carries"):
        ds.c3d.platforms(errors="raise")


def test_one_bad_plate_loses_only_itself(tmp_path) -> None:
    clean = c3dxr.open_dataset(SAMPLE, errors="ignore").c3d.platforms()
    channel = c3dxr.open_dataset(SAMPLE, errors="ignore").c3d.parameter("FORCE_PLATFORM:CHANNEL").copy()
    channel[:, 1] = 99  # plate 2 names channels the file lacks
    ds = doctored(tmp_path, CHANNEL=np.ravel(channel, order="F").astype(np.int16))
    with pytest.warns(c3dxr.C3DWarning, match=r"plate 2 names channels \[99, 99, 99, 99, 99, 99\].*plate 2 left out"):
        result = ds.c3d.platforms()
    assert result["platform"].values.tolist() == [1]
    xr.testing.assert_allclose(result["force"], clean["force"].sel(platform=[1]))
    with pytest.raises(c3dxr.C3DError, match="names channels"):
        ds.c3d.platforms(errors="raise")
    types = np.array([2, 9], np.int16)  # an unsupported type likewise
    with pytest.warns(c3dxr.C3DWarning, match="plate 2 is 9"):
        assert doctored(tmp_path, TYPE=types).c3d.platforms()["platform"].values.tolist() == [1]
