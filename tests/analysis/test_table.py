"""c3dxr.table: wide and long DataFrames indexed by time, and back to a Dataset exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import c3dxr
from c3dxr import table
from tests.support.corpus import corpus_params, corpus_rows, open_corpus

RATE, SUB = 200.0, 4


def _trial(first: int = 11) -> xr.Dataset:
    rng = np.random.default_rng(3)
    n = 12
    frames = np.arange(first, first + n)
    points = rng.normal(500, 100, (n, 3, 3)).astype(np.float32)
    points[4:6, 1] = np.nan
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points, {"units": "mm"}),
            "residuals": (("frame", "point"), rng.random((n, 3)).astype(np.float32), {"units": "mm"}),
            "camera_masks": (("frame", "point"), rng.integers(0, 127, (n, 3)).astype(np.uint8)),
            "analogs": (("frame", "subsample", "channel"), rng.normal(size=(n, SUB, 2)).astype(np.float32)),
        },
        coords={
            "frame": frames,
            "time": (
                "frame",
                (frames - 1) / RATE,
                {"units": "s", "long_name": "time of the frame on the EVENT:TIMES clock"},
            ),
            "point": ["LASI", "RASI", "SACR"],
            "axis": ["x", "y", "z"],
            "subsample": np.arange(SUB),
            "channel": ["Fz", "EMG"],
            "units": ("channel", ["N", "V"]),
            "point_description": ("point", ["left", "right", "sacrum"]),
        },
        attrs={"POINT:RATE": np.float32(RATE), "ANALOG:RATE": np.float32(RATE * SUB)},
    )


def test_wide_points_by_hand() -> None:
    ds = _trial()
    df = table.to_dataframe(ds)
    assert df.index.names == ["frame", "time"] and df.columns.names == ["point", "axis"]
    np.testing.assert_array_equal(df.index.get_level_values("time"), ds.time.values)
    np.testing.assert_array_equal(df.index.get_level_values("frame"), ds.frame.values)
    assert list(df.columns[:4]) == [("LASI", "x"), ("LASI", "y"), ("LASI", "z"), ("RASI", "x")]
    for point in ds.point.values:
        for axis in "xyz":
            np.testing.assert_array_equal(
                df[(point, axis)].to_numpy(), ds.points.values[:, list(ds.point.values).index(point), "xyz".index(axis)]
            )
    assert (df.dtypes == np.float32).all()
    assert df["RASI"]["z"].isna().sum() == 2


def test_wide_analogs_indexed_by_sample_time() -> None:
    ds = _trial()
    df = table.to_dataframe(ds, "analogs")
    assert df.columns.name == "channel" and list(df.columns) == ["Fz", "EMG"]
    assert df.index.names == ["frame", "subsample", "time"]
    by_hand = (ds.time.values[:, None] + np.arange(SUB)[None, :] / (RATE * SUB)).ravel()
    np.testing.assert_allclose(df.index.get_level_values("time"), by_hand, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(df.index.get_level_values("frame"), np.repeat(ds.frame.values, SUB))
    np.testing.assert_array_equal(df.index.get_level_values("subsample"), np.tile(np.arange(SUB), len(ds.frame)))
    np.testing.assert_array_equal(df["EMG"].to_numpy(), ds.analogs.values[:, :, 1].ravel())


def test_long_form_by_hand() -> None:
    ds = _trial()
    df = table.to_dataframe(ds, "points", form="long")
    assert list(df.columns) == ["frame", "point", "axis", "value"] and df.index.name == "time"
    assert len(df) == ds.points.size
    # row k is frame k // 9, point (k // 3) % 3, axis k % 3 (C order of (frame, point, axis))
    k = np.arange(len(df))
    np.testing.assert_array_equal(df["frame"], ds.frame.values[k // 9])
    np.testing.assert_array_equal(df["point"], ds.point.values[(k // 3) % 3])
    np.testing.assert_array_equal(df["axis"], np.array(list("xyz"))[k % 3])
    np.testing.assert_array_equal(df["value"], ds.points.values.ravel())
    np.testing.assert_array_equal(df.index.values, ds.time.values[k // 9])
    analogs = table.to_dataframe(ds, "analogs", form="long")
    assert list(analogs.columns) == ["frame", "subsample", "channel", "value"]
    np.testing.assert_array_equal(analogs["value"], ds.analogs.values.ravel())
    tidy = analogs[(analogs.channel == "Fz") & (analogs.subsample == 2)]
    np.testing.assert_array_equal(tidy["value"], ds.analogs.values[:, 2, 0])


@pytest.mark.parametrize("variable", ["points", "residuals", "camera_masks", "analogs"])
@pytest.mark.parametrize("form", ["wide", "long"])
def test_round_trip_exact(variable: str, form: str) -> None:
    ds = _trial()
    back = table.from_dataframe(table.to_dataframe(ds, variable, form=form))
    xr.testing.assert_identical(back[variable], ds[variable])
    assert back.attrs["POINT:RATE"] == RATE


@pytest.mark.parametrize("variable", ["points", "analogs"])
@pytest.mark.parametrize("form", ["wide", "long"])
def test_round_trip_without_attrs(variable: str, form: str) -> None:
    """A table that lost its attrs: values, labels, frames and time still come back (frames from
    round(time × rate) + 1); the coordinates that rode in the attrs do not."""
    ds = _trial()
    df = table.to_dataframe(ds, variable, form=form)
    df.attrs = {}
    rates = {"rate": RATE, "analog_rate": RATE * SUB} if variable == "analogs" and form == "wide" else {}
    back = table.from_dataframe(df, **rates)
    assert set(back.data_vars) == {variable}
    expected = ds[variable].reset_coords(drop=True).drop_attrs()
    xr.testing.assert_equal(back[variable].reset_coords(drop=True).drop_attrs(), expected)
    np.testing.assert_array_equal(back.time, ds.time)


def test_reordered_columns_and_missing_rows() -> None:
    """Columns in another order land by label, in the recorded order (the table's own order
    once the attrs are gone); a dropped column and a frame whose row was dropped are NaN."""
    ds = _trial()
    df = table.to_dataframe(ds)
    shuffled = df[df.columns[::-1]].drop(index=df.index[3]).drop(columns=[("RASI", "y")])
    back = table.from_dataframe(shuffled)["points"]
    np.testing.assert_array_equal(back.point, ds.point)
    expected = ds.points.values.copy()
    expected[3] = np.nan
    expected[:, 1, 1] = np.nan
    np.testing.assert_array_equal(back.values, expected)
    np.testing.assert_array_equal(back.frame, ds.frame)
    shuffled.attrs = {}
    back = table.from_dataframe(shuffled, rate=RATE)["points"]
    np.testing.assert_array_equal(back.point, ds.point.values[::-1])
    np.testing.assert_array_equal(back.axis, ["z", "y", "x"])
    np.testing.assert_array_equal(back.sel(point=ds.point.values, axis=list("xyz")).values, expected)


def test_from_dataframe_writes_a_c3d(tmp_path: Path) -> None:
    """A Dataset rebuilt from a table is a trial to_c3d writes and c3dxr reads back."""
    ds = _trial()
    rebuilt = table.from_dataframe(table.to_dataframe(ds))
    c3dxr.to_c3d(rebuilt, tmp_path / "table.c3d")
    read = c3dxr.open_dataset(tmp_path / "table.c3d")
    np.testing.assert_array_equal(read.frame, ds.frame)
    np.testing.assert_allclose(read.points.values, ds.points.values, rtol=1e-6)
    assert read.attrs["POINT:RATE"] == RATE


def test_accessor() -> None:
    ds = _trial()
    pd.testing.assert_frame_equal(
        ds.c3d.to_dataframe("analogs", form="long"), table.to_dataframe(ds, "analogs", form="long")
    )
    with pytest.raises(ValueError, match="form"):
        ds.c3d.to_dataframe(form="tidy")


# -- the corpus ----------------------------------------------------------------------------

ROWS = [r for r in corpus_rows() if int(r["n_frames"] or 0) > 0]


@pytest.mark.parametrize("row", corpus_params(ROWS))
def test_corpus_round_trip(row: dict[str, str]) -> None:
    """Every readable corpus file: points (wide) and analogs (long) to a table and back
    identical; the wide table's values are the array reshaped by hand."""
    ds = open_corpus(row).load()
    wide = table.to_dataframe(ds, "points")
    np.testing.assert_array_equal(wide.to_numpy(), ds.points.values.reshape(ds.sizes["frame"], -1))
    xr.testing.assert_identical(table.from_dataframe(wide)["points"], ds.points)
    if ds.sizes["channel"]:
        long = table.to_dataframe(ds, "analogs", form="long")
        assert len(long) == ds.analogs.size
        xr.testing.assert_identical(table.from_dataframe(long)["analogs"], ds.analogs)
