"""Many trials along a ``trial`` dimension, aligned by label."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr.trial import open_trials
from tests.support.corpus import CORPUS

# different label sets, lengths, point rates and subsample counts
FILES = ["c3d.org/sample01/Eb015pi.c3d", "ezc3d/Vicon.c3d", "c3d.org/sample01/Eb015vr.c3d", "ezc3d/Kistler.c3d"]
pytestmark = pytest.mark.skipif(not all((CORPUS / f).is_file() for f in FILES), reason="corpus not available")


def _single(name: str) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(CORPUS / name).load()


@pytest.fixture(scope="module")
def trials() -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return open_trials([CORPUS / f for f in FILES]).load()


def test_labels_aligned_by_name(trials) -> None:
    assert trials.sizes["trial"] == len(FILES)
    singles = [_single(f) for f in FILES]
    assert set(trials.point.values) == set().union(*(set(s.point.values) for s in singles))
    assert set(trials.channel.values) == set().union(*(set(s.channel.values) for s in singles))
    for i, single in enumerate(singles):
        n = single.sizes["frame"]
        one = trials.isel(trial=i)
        assert one.source.item().endswith(FILES[i])
        np.testing.assert_array_equal(one.frame_number[:n], single.frame)
        np.testing.assert_array_equal(one.time[:n], single.time)
        for var in ("points", "residuals", "camera_masks"):
            np.testing.assert_array_equal(one[var].sel(point=single.point).isel(frame=slice(0, n)), single[var])
        got = one.analogs.sel(channel=single.channel).isel(
            frame=slice(0, n), subsample=slice(0, single.sizes["subsample"])
        )
        np.testing.assert_array_equal(got, single.analogs)
        # what the trial lacks is NaN (points, analogs) or 0 (camera masks)
        missing = sorted(set(trials.point.values) - set(single.point.values))
        assert np.isnan(one.points.sel(point=missing)).all()
        assert (one.camera_masks.sel(point=missing) == 0).all()
        assert np.isnan(one.points.isel(frame=slice(n, None))).all()
        assert np.isnan(one.analogs.isel(subsample=slice(single.sizes["subsample"], None))).all()


def test_identical_files_keep_their_parameters(tmp_path) -> None:
    for i in range(3):
        (tmp_path / f"t{i}.c3d").symlink_to(CORPUS / FILES[0])
    stacked = open_trials(tmp_path)
    single = _single(FILES[0])
    assert stacked.sizes["trial"] == 3
    assert stacked.attrs.keys() == single.attrs.keys()  # every parameter agrees, so all are kept
    for key, value in single.attrs.items():
        np.testing.assert_array_equal(stacked.attrs[key], value)
    np.testing.assert_array_equal(stacked.points.isel(trial=2).sel(point=single.point), single.points)


def test_parallel_on_dask_equals_serial(trials) -> None:
    pytest.importorskip("dask")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        lazy = open_trials([CORPUS / f for f in FILES], chunks={}, parallel=True)
    assert lazy.points.chunks is not None
    xr.testing.assert_identical(lazy.compute(), trials)


def test_parallel_without_chunks_decodes_in_the_tasks(trials) -> None:
    """parallel=True without chunks: the tasks decode their files and return numpy arrays."""
    pytest.importorskip("dask")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        eager = open_trials([CORPUS / f for f in FILES], parallel=True)
    assert all(isinstance(v.data, np.ndarray) for v in eager.variables.values())
    xr.testing.assert_identical(eager, trials)


def test_no_files(tmp_path) -> None:
    with pytest.raises(FileNotFoundError):
        open_trials(tmp_path)
