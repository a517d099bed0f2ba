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


def _regular(sizes: tuple[int, ...]) -> bool:
    """All chunks the same size but the last, which is not larger."""
    return len(set(sizes[:-1])) <= 1 and sizes[-1] <= sizes[0]


@pytest.mark.parametrize(
    ("chunks", "frame_chunk", "trial_chunk"),
    [
        # the widest variable is analogs, 20 subsamples x 70 channels x 4 bytes = 5600 bytes a frame
        ({}, 3969, 3),  # the longest trial (Kistler, 3969 frames: 22.2 MB) in one chunk; 3 fit 64 MiB
        ({"frame": 1000}, 1000, 4),  # 5.6 MB a trial: all 4 fit 64 MiB
        ({"frame": 700, "trial": 2}, 700, 2),
        ("auto", 1000, 1),  # the limit below: 1000 frames of one trial
    ],
    ids=repr,
)
def test_lazy_stack_has_regular_chunks_and_equals_eager(trials, chunks, frame_chunk, trial_chunk) -> None:
    """Every trial padded to the longest and cut at the same frames: no chunk boundary at each
    trial's own length (the trials have 450, 500, 3969... frames), and the values are the eager
    stack's."""
    dask = pytest.importorskip("dask")
    with warnings.catch_warnings(), dask.config.set({"array.chunk-size": 1000 * 20 * 70 * 4}):
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        lazy = open_trials([CORPUS / f for f in FILES], chunks=chunks)
    sizes = lazy.chunks
    assert _regular(sizes["frame"]) and sizes["frame"][0] == frame_chunk
    assert _regular(sizes["trial"]) and sizes["trial"][0] == trial_chunk
    for name in ("points", "residuals", "camera_masks", "analogs"):
        assert lazy[name].chunks[1] == sizes["frame"]
    data = lazy.points.data
    assert len(data.dask) == data.npartitions + 1  # a task per chunk and the stack they read from
    xr.testing.assert_identical(lazy.compute(), trials)
    # selections dask folds into the reads of the chunks (ints, steps, a trial's last frames)
    for sel in ({"axis": 2}, {"trial": 1, "frame": 5}, {"trial": -1, "point": 3}, {"frame": slice(400, 3969, 7)}):
        xr.testing.assert_identical(lazy.isel(sel).compute(), trials.isel(sel))


def _study_with_bad_files(folder) -> list[str]:
    """Two good trials, a file that is not C3D and a C3D file cut in its parameters."""
    folder.mkdir()
    for i in (0, 1):
        (folder / f"t{i}.c3d").symlink_to(CORPUS / FILES[i])
    (folder / "notes.c3d").write_text("not a c3d file\n")
    (folder / "cut.c3d").write_bytes((CORPUS / FILES[0]).read_bytes()[:600])
    return ["cut.c3d", "notes.c3d"]


@pytest.mark.parametrize("chunks", [None, {}])
def test_on_error_skip_reports_the_skipped_files(tmp_path, chunks) -> None:
    bad = _study_with_bad_files(tmp_path / "study")
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)  # "skip" is silent (and errors="ignore" the quirks)
        ds = open_trials(tmp_path / "study", chunks=chunks, on_error="skip", errors="ignore")
    assert ds.sizes["trial"] == 2
    assert [s.rsplit("/", 1)[-1] for s in ds.attrs["skipped_files"]] == bad  # sorted, as the folder's files are
    assert len(ds.attrs["skipped_reasons"]) == 2
    assert "not a C3D file" in ds.attrs["skipped_reasons"][1]
    xr.testing.assert_identical(
        ds.drop_vars("source").drop_attrs(deep=False),
        open_trials([CORPUS / f for f in FILES[:2]], chunks=chunks, errors="ignore")
        .drop_vars("source")
        .drop_attrs(deep=False),
    )


def test_on_error_warn_names_each_file_and_raise_stops(tmp_path) -> None:
    bad = _study_with_bad_files(tmp_path / "study")
    with pytest.warns(c3dxr.C3DWarning) as caught:
        ds = open_trials(tmp_path / "study", on_error="warn", errors="ignore")
    skipped = [str(w.message) for w in caught if "open_trials skipped" in str(w.message)]
    assert len(skipped) == 2 and all(name in text for name, text in zip(bad, skipped, strict=True))
    assert ds.sizes["trial"] == 2
    with pytest.raises(c3dxr.C3DError, match="cut.c3d"):
        open_trials(tmp_path / "study", errors="ignore")  # on_error="raise" by default
    with pytest.raises(ValueError, match="on_error"):
        open_trials(tmp_path / "study", on_error="ignore")


def test_on_error_skip_with_no_file_left(tmp_path) -> None:
    (tmp_path / "a.c3d").write_text("nothing here")
    with pytest.raises(c3dxr.C3DError, match="none of the 1 files"):
        open_trials(tmp_path, on_error="skip")
