"""c3dxr.gap: the missing segments of each marker and the fraction of valid frames; against
gaps at known frames, and against a per-marker loop by hand on every corpus file."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import c3dxr
from c3dxr import gap
from tests.support.corpus import corpus_params, corpus_rows, open_corpus

FIRST, N = 11, 100  # frames 11..110
GAPS = {"LASI": [(11, 13), (30, 34), (60, 60), (108, 110)], "RASI": [], "SACR": [(50, 79)]}


def _trial() -> xr.Dataset:
    frames = np.arange(FIRST, FIRST + N)
    points = np.ones((N, len(GAPS), 3), np.float32)
    for k, runs in enumerate(GAPS.values()):
        for start, end in runs:
            points[start - FIRST : end - FIRST + 1, k] = np.nan
    return xr.Dataset(
        {"points": (("frame", "point", "axis"), points, {"units": "mm"})},
        coords={"frame": frames, "point": list(GAPS), "axis": ["x", "y", "z"]},
        attrs={"POINT:RATE": np.float32(50.0)},
    )


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> xr.Dataset:
    """The synthetic trial through to_c3d and back: invalid points come back NaN."""
    path = tmp_path_factory.mktemp("gap") / "gaps.c3d"
    c3dxr.to_c3d(_trial(), path)
    return c3dxr.open_dataset(path).load()


def test_known_gaps(trial: xr.Dataset) -> None:
    table = gap.gaps(trial)
    assert list(table.columns) == ["point", "start_frame", "end_frame", "length", "start_time", "end_time", "edge"]
    expected = [(p, s, e) for p, runs in GAPS.items() for s, e in runs]
    assert list(zip(table["point"], table["start_frame"], table["end_frame"], strict=True)) == expected
    np.testing.assert_array_equal(table["length"], [e - s + 1 for _, s, e in expected])
    np.testing.assert_allclose(table["start_time"], [(s - 1) / 50.0 for _, s, _ in expected])
    np.testing.assert_allclose(table["end_time"], [(e - 1) / 50.0 for _, _, e in expected])
    assert list(table["edge"]) == [True, False, False, True, False]
    long_only = gap.gaps(trial, min_length=5)
    assert list(long_only["length"]) == [5, 30]
    pd.testing.assert_frame_equal(trial.c3d.gaps(), table)


def test_valid_fraction(trial: xr.Dataset) -> None:
    fraction = gap.valid_fraction(trial)
    assert fraction.dims == ("point",)
    np.testing.assert_allclose(fraction.sel(point="LASI"), (N - 3 - 5 - 1 - 3) / N)
    np.testing.assert_allclose(fraction.sel(point="RASI"), 1.0)
    np.testing.assert_allclose(fraction.sel(point="SACR"), (N - 30) / N)
    xr.testing.assert_identical(trial.c3d.valid_fraction(), fraction)


def test_one_missing_axis_counts_and_extra_dims() -> None:
    ds = _trial()
    ds.points[5, 1, 2] = np.nan  # frame 16, RASI: only z missing
    table = gap.gaps(ds)
    assert ((table["point"] == "RASI") & (table["start_frame"] == 16) & (table["length"] == 1)).sum() == 1
    with pytest.raises(ValueError, match="select one first"):
        gap.gaps(xr.concat([ds, ds], dim="trial"))
    empty = gap.gaps(ds.isel(point=[1]).fillna(0.0))
    assert empty.empty and list(empty.columns) == gap.COLUMNS


def _runs_by_hand(missing: np.ndarray) -> list[tuple[int, int, int]]:
    """(point, first index, last index) of each run of True, by itertools.groupby per point."""
    out = []
    for k in range(missing.shape[1]):
        i = 0
        for is_gap, run in itertools.groupby(missing[:, k]):
            n = len(list(run))
            if is_gap:
                out.append((k, i, i + n - 1))
            i += n
    return out


ROWS = [r for r in corpus_rows() if int(r["n_points"] or 0) > 0 and int(r["n_frames"] or 0) > 0]


@pytest.mark.parametrize("row", corpus_params(ROWS))
def test_corpus_gaps_by_hand(row: dict[str, str]) -> None:
    ds = open_corpus(row).load()
    missing = np.isnan(ds.points.values).any(axis=-1)
    runs = _runs_by_hand(missing)
    table = gap.gaps(ds)
    frames, labels = ds.frame.values, ds.point.values
    assert list(table["point"]) == [labels[k] for k, _, _ in runs]
    np.testing.assert_array_equal(table["start_frame"], [frames[a] for _, a, _ in runs])
    np.testing.assert_array_equal(table["end_frame"], [frames[b] for _, _, b in runs])
    assert table["length"].sum() == missing.sum()
    np.testing.assert_allclose(gap.valid_fraction(ds).values, 1 - missing.mean(axis=0))


def test_no_frames() -> None:
    """gaps() of a Dataset without frames: an empty table, NaN fractions."""
    ds = _trial().isel(frame=slice(0, 0))
    assert gap.gaps(ds).empty
    assert np.isnan(gap.valid_fraction(ds).values).all()
