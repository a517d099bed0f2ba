"""Tables through CSV and back, and every accessor method on empty data.

The files are generated with ``c3d_bytes``: 3 points, 2 channels at 8 samples a frame, 100 Hz,
first frame 0 (some systems count from 0), points missing in some frames.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import c3dxr
from c3dxr import table
from tests.support.synthetic import c3d_bytes

RNG = np.random.default_rng(7)


@pytest.fixture
def ds(tmp_path) -> xr.Dataset:
    points = RNG.normal(300, 50, (30, 3, 3))
    points[4:7, 1] = np.nan
    data = c3d_bytes(points, analogs=RNG.normal(size=(30, 8, 2)), first_frame=0, channel_labels=["Fz", "EMG"])
    (tmp_path / "zero.c3d").write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(tmp_path / "zero.c3d").load()


@pytest.mark.parametrize("variable", ["points", "residuals", "camera_masks", "analogs"])
def test_wide_csv_round_trip(tmp_path, ds, variable) -> None:
    """to_csv, a plain pd.read_csv, from_dataframe: the values, frame numbers (from 0) and
    times come back; residuals and camera masks need variable= (CSV loses the column names)."""
    df = ds.c3d.to_dataframe(variable)
    assert "frame" in df.index.names
    if variable == "points":  # the CLI's flat LASI:x columns, as in parquet
        df.columns = [f"{p}:{a}" for p, a in df.columns]
    df.to_csv(tmp_path / "t.csv")
    read = pd.read_csv(tmp_path / "t.csv")
    assert read.columns[0] == "frame"
    named = {"variable": variable} if variable in ("residuals", "camera_masks") else {}
    back = table.from_dataframe(read, **named)[variable]
    expected = ds[variable]
    assert back.dims == expected.dims
    np.testing.assert_array_equal(back["frame"].values, ds["frame"].values)  # 0..29, not 1..30
    np.testing.assert_allclose(back["time"].values, ds["time"].values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.values.astype(np.float64), expected.values.astype(np.float64), rtol=1e-7)
    for dim in back.dims[1:]:
        assert back[dim].values.astype(str).tolist() == expected[dim].values.astype(str).tolist()


def test_points_table_with_its_two_header_rows(tmp_path, ds) -> None:
    """The points table as to_dataframe makes it (point x axis columns) straight to_csv: a plain
    pd.read_csv (one header row: LASI, LASI.1, LASI.2, the axis and index-name rows as data)
    and from_dataframe give the points back, gaps and frame numbers from 0 included; so does
    pandas' own two-row read."""
    ds.c3d.to_dataframe("points").to_csv(tmp_path / "p.csv")
    for read in (
        pd.read_csv(tmp_path / "p.csv"),
        pd.read_csv(tmp_path / "p.csv", header=[0, 1], index_col=[0, 1]),
    ):
        back = table.from_dataframe(read)["points"]
        assert back.dims == ("frame", "point", "axis")
        assert back["point"].values.tolist() == ds["point"].values.tolist()
        np.testing.assert_array_equal(back["frame"].values, ds["frame"].values)
        np.testing.assert_allclose(back.values, ds["points"].values.astype(np.float64), rtol=1e-7)
        assert np.isnan(back.values[4:7, 1]).all()


def test_points_labels_like_pandas_renamed_repeats(tmp_path, ds) -> None:
    """Labels P1 and P1.1: pandas names the repeated header cells P1.2, P1.3, P1.1.1, P1.1.2
    (around the names the header has), and the first cell of each point keeps its label."""
    renamed = ds.assign_coords(point=["P1", "P1.1", "P3"])
    renamed.c3d.to_dataframe("points").to_csv(tmp_path / "p.csv")
    back = table.from_dataframe(pd.read_csv(tmp_path / "p.csv"))
    assert back["point"].values.tolist() == ["P1", "P1.1", "P3"]
    np.testing.assert_allclose(back["points"].values, ds["points"].values.astype(np.float64), rtol=1e-7)
    lines = (tmp_path / "p.csv").read_text().splitlines()
    lines[1] = lines[1].replace("x,y,z", "y,x,z", 1)  # a header edited by hand: no longer x, y, z per point
    (tmp_path / "p.csv").write_text("\n".join(lines))
    with pytest.raises(ValueError, match=r"header=\[0, 1\], index_col=\[0, 1\]"):
        table.from_dataframe(pd.read_csv(tmp_path / "p.csv"))


def test_residuals_without_variable_say_what_to_pass(tmp_path, ds) -> None:
    ds.c3d.to_dataframe("residuals").to_csv(tmp_path / "r.csv")
    with pytest.raises(ValueError, match="pass variable="):
        table.from_dataframe(pd.read_csv(tmp_path / "r.csv"))


def test_times_print_without_float_noise(tmp_path, ds) -> None:
    """Sample k of frame f at (f / 100 + k / 800) s: CSV holds the short decimals."""
    ds.c3d.to_dataframe("analogs").to_csv(tmp_path / "a.csv")
    times = pd.read_csv(tmp_path / "a.csv", dtype=str)["time"]
    assert times[:4].tolist() == ["0.0", "0.00125", "0.0025", "0.00375"]
    assert max(len(t) for t in times) <= len("0.36875")  # 29/100 + 7/800 = 0.29875 at most


def test_parquet_and_csv_share_the_columns(tmp_path, ds) -> None:
    pytest.importorskip("pyarrow")
    from c3dxr import cli

    assert cli.main(["convert", str(tmp_path / "zero.c3d"), "-o", str(tmp_path / "t.csv")]) == 0
    assert cli.main(["convert", str(tmp_path / "zero.c3d"), "-o", str(tmp_path / "t.parquet")]) == 0
    csv, parquet = pd.read_csv(tmp_path / "t.csv", index_col=[0, 1]), pd.read_parquet(tmp_path / "t.parquet")
    assert csv.columns.tolist() == parquet.columns.tolist() and csv.index.names == parquet.index.names
    for frame in (csv, parquet):
        np.testing.assert_array_equal(table.from_dataframe(frame)["frame"], ds["frame"])


EMPTY = {
    "no frames": dict(points=np.zeros((0, 2, 3)), analogs=np.zeros((0, 4, 2))),
    "no points": dict(points=np.zeros((5, 0, 3)), analogs=np.ones((5, 4, 2))),
    "no channels": dict(points=np.ones((5, 2, 3)), analogs=np.zeros((5, 1, 0))),
}


@pytest.mark.parametrize("case", list(EMPTY))
def test_every_accessor_method_on_empty_data(tmp_path, case) -> None:
    arrays = EMPTY[case]
    (tmp_path / "e.c3d").write_bytes(c3d_bytes(arrays["points"], analogs=arrays["analogs"]))
    ds = c3dxr.open_dataset(tmp_path / "e.c3d", errors="raise")
    n_frames, n_sub = arrays["analogs"].shape[:2]
    assert ds.c3d.points_at_analog_rate().sizes["sample"] == n_frames * n_sub
    assert ds.c3d.analogs_at_point_rate().sizes["frame"] == n_frames
    assert ds.c3d.flat_analogs().sizes["sample"] == n_frames * n_sub
    for variable in ("points", "residuals", "camera_masks", "analogs"):
        for form in ("wide", "long"):
            df = ds.c3d.to_dataframe(variable, form=form)
            assert len(df) == (
                n_frames * (n_sub if variable == "analogs" else 1) if form == "wide" else ds[variable].size
            )
            xr.testing.assert_equal(
                table.from_dataframe(df)[variable].reset_coords(drop=True), ds[variable].reset_coords(drop=True)
            )
    assert ds.c3d.events().empty and ds.c3d.gaps().empty  # no event; no point missing anywhere
    assert ds.c3d.valid_fraction().sizes["point"] == ds.sizes["point"]
    assert ds.c3d.platforms().sizes["platform"] == 0
    with pytest.raises(KeyError, match="no gait cycle: .* labels \\[\\]"):
        ds.c3d.cycles()
    with pytest.warns(UserWarning, match="no gait cycle"):
        assert ds.c3d.gait_cycles().empty
    assert ds.c3d.normalize(0.0, 0.01, samples=3).sizes["percent"] == 3
    ds.c3d.to_netcdf(tmp_path / "e.nc")
    c3dxr.to_c3d(ds, tmp_path / "e2.c3d")
    xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "e2.c3d", errors="raise").load(), ds.load())
