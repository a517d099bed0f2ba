"""Careless Datasets written: coordinates decide the order, non-finite values and bad
attributes end in a correct file or a C3DError, never another exception or silent loss."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.synthetic import c3d_bytes

RNG = np.random.default_rng(5)
XYZ = RNG.uniform(-100, 100, (12, 2, 3))
ANALOGS = RNG.uniform(-1, 1, (12, 3, 2))


def _read(tmp_path: Path, data: bytes, name: str = "in.c3d") -> xr.Dataset:
    path = tmp_path / name
    path.write_bytes(data)
    return c3dxr.open_dataset(path, errors="raise").load()


@pytest.fixture
def ds(tmp_path: Path) -> xr.Dataset:
    return _read(tmp_path, c3d_bytes(XYZ, analogs=ANALOGS, storage="int", analog_scale=[0.001, 0.002]))


def _round_trip(tmp_path: Path, ds: xr.Dataset, **options: str) -> xr.Dataset:
    c3dxr.to_c3d(ds, tmp_path / "out.c3d", overwrite=True, **options)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(tmp_path / "out.c3d").load()


def test_axis_written_by_label(tmp_path: Path, ds: xr.Dataset) -> None:
    back = _round_trip(tmp_path, ds.isel(axis=[2, 0, 1]))
    assert list(back.axis.values) == ["x", "y", "z"]
    np.testing.assert_array_equal(back.points.values, ds.points.values)  # z stays z


def test_subsamples_written_by_label(tmp_path: Path, ds: xr.Dataset) -> None:
    back = _round_trip(tmp_path, ds.isel(subsample=[2, 1, 0]))
    np.testing.assert_array_equal(back.analogs.values, ds.analogs.values)


def test_axis_labels_that_are_not_xyz_refused(ds: xr.Dataset, tmp_path: Path) -> None:
    with pytest.raises(c3dxr.C3DError, match="axis labels"):
        c3dxr.to_c3d(ds.assign_coords(axis=["a", "b", "c"]), tmp_path / "out.c3d")
    with pytest.raises(c3dxr.C3DError, match="subsample labels"):
        c3dxr.to_c3d(ds.isel(subsample=[0, 2]), tmp_path / "out.c3d")


def test_frame_step_becomes_the_rate(tmp_path: Path) -> None:
    # one analog sample per frame: frames every 2 are samples at half the rates, evenly spaced
    ds = _read(tmp_path, c3d_bytes(XYZ, analogs=ANALOGS[:, :1], point_rate=100.0))
    part = ds.isel(frame=slice(2, None, 2))  # frames 3, 5, …, 11 at 0.02, 0.04, … s
    back = _round_trip(tmp_path, part)
    assert float(back.attrs["POINT:RATE"]) == 50.0
    with C3DFile.open(tmp_path / "out.c3d") as c3d:
        assert c3d.data.point_rate == 50.0 and c3d.data.analog_rate == 50.0
    # every frame keeps its time: (frame - 1) / rate, frames 3, 5, … become 2, 3, …
    np.testing.assert_allclose(back.time.values, part.time.values)
    np.testing.assert_array_equal(back.frame.values, np.arange(2, 2 + part.sizes["frame"]))
    np.testing.assert_array_equal(back.points.values, part.points.values)


def test_frames_that_cannot_be_written_refused(tmp_path: Path, ds: xr.Dataset) -> None:
    out = tmp_path / "out.c3d"
    with pytest.raises(c3dxr.C3DError, match="ascend"):
        c3dxr.to_c3d(ds.isel(frame=slice(None, None, -1)), out)
    with pytest.raises(c3dxr.C3DError, match="ascend"):
        c3dxr.to_c3d(ds.isel(frame=[0, 1, 3]), out)
    with pytest.raises(c3dxr.C3DError, match="not evenly"):  # 3 analog samples a frame, frames every 2
        c3dxr.to_c3d(ds.isel(frame=slice(None, None, 2)), out)
    with pytest.raises(c3dxr.C3DError, match="keeps their times"):  # frames 2, 4, …: times 0.01, 0.03 s
        c3dxr.to_c3d(ds.isel(frame=slice(1, None, 2), subsample=[0]).assign_coords(subsample=[0]), out)
    assert not out.exists()


@pytest.mark.parametrize("value", [np.inf, -np.inf, np.nan])
def test_non_finite_analogs_in_integer_storage_refused(tmp_path: Path, ds: xr.Dataset, value: float) -> None:
    bad = ds.copy(deep=True)
    bad.analogs[3, 1, 1] = value
    with pytest.raises(c3dxr.C3DError, match="integer storage cannot hold"):
        c3dxr.to_c3d(bad, tmp_path / "out.c3d")
    back = _round_trip(tmp_path, bad, storage="float")  # float storage holds them as they are
    np.testing.assert_array_equal(back.analogs.values, bad.analogs.values)


@pytest.mark.parametrize("storage", ["float", "integer"])
def test_infinite_channel_scale_keeps_the_values(tmp_path: Path, ds: xr.Dataset, storage: str) -> None:
    bad = ds.assign_coords(channel_scale=("channel", np.array([np.inf, 0.002], np.float32)))
    back = _round_trip(tmp_path, bad, storage=storage)
    assert np.isfinite(back.channel_scale.values).all()
    # integer storage re-fits channel A1's scale to its values: within half of the new step
    step = float(back.channel_scale[0]) if storage == "integer" else 0.0
    np.testing.assert_allclose(back.analogs.values, bad.analogs.values, atol=step / 2 + 1e-6)


def test_gen_scale_nan_written_as_read(tmp_path: Path) -> None:
    data = c3d_bytes(XYZ, analogs=ANALOGS, analog_scale=[0.5, 0.25], gen_scale=2.0)
    path = tmp_path / "nan.c3d"
    # GEN_SCALE stored as NaN: the reader takes 1 (docs/format.md §6.6), so do writes
    patched = data.replace(np.float32(2.0).tobytes() + b"\x00", np.float32(np.nan).tobytes() + b"\x00", 1)
    path.write_bytes(patched)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        ds = c3dxr.open_dataset(path).load()
    assert np.isnan(ds.attrs["ANALOG:GEN_SCALE"])
    expected = (ANALOGS / 2.0).astype(np.float32)  # stored = real / (SCALE x 2), decoded with GEN_SCALE 1
    np.testing.assert_allclose(ds.analogs.values, expected, rtol=1e-6)
    back = _round_trip(tmp_path, ds)  # before: every sample NaN (written with GEN_SCALE NaN)
    np.testing.assert_array_equal(back.analogs.values, ds.analogs.values)


def _layout_without(ds: xr.Dataset, key: str) -> str:
    layout = json.loads(ds.attrs["c3d_parameters"])
    del layout["records"][1][key]
    return json.dumps(layout)


BAD_ATTRIBUTES = {
    "string POINT:RATE": ("POINT:RATE", "100"),
    "array POINT:RATE": ("POINT:RATE", np.array([100.0, 200.0])),
    "string POINT:SCALE": ("POINT:SCALE", "x"),
    "array GEN_SCALE": ("ANALOG:GEN_SCALE", np.array([1.0, 2.0])),
    "non-ASCII name": ("POINT:ÜBER", 1.0),
    "layout not JSON": ("c3d_parameters", "{"),
    "layout of a list": ("c3d_parameters", "[]"),
    "header not JSON": ("c3d_header", "{"),
    "header of a list": ("c3d_header", "[1]"),
    "header field of text": ("c3d_header", json.dumps({"max_gap": "x"})),
    "header reserved not hex": ("c3d_header", json.dumps({"reserved": "zz"})),
    "POINT:RATE overflowing ANALOG:RATE": ("POINT:RATE", np.float32(3e38)),
}


@pytest.mark.parametrize("name", list(BAD_ATTRIBUTES))
def test_bad_attributes_raise_c3derror(tmp_path: Path, ds: xr.Dataset, name: str) -> None:
    key, value = BAD_ATTRIBUTES[name]
    # a file's Dataset, or (for values a file's Dataset may hold as the file had them) one built
    # from scratch, where no layout says what the attribute was
    scratch = key in ("POINT:SCALE", "ANALOG:GEN_SCALE") or key == "POINT:RATE" and isinstance(value, (str, np.ndarray))
    bad = xr.Dataset({"points": ds.points}, attrs={"POINT:RATE": 100.0}) if scratch else ds.copy()
    bad.attrs[key] = value
    with pytest.raises(c3dxr.C3DError):
        c3dxr.to_c3d(bad, tmp_path / "out.c3d")
    assert not (tmp_path / "out.c3d").exists()


def test_unusable_rate_of_a_file_writes_back(tmp_path: Path) -> None:
    # POINT:RATE stored as text: the reader takes the header's rate, and the writer the same
    data = c3d_bytes(XYZ, point_rate=60.0, extra={"POINT:RATE": "sixty"})
    path = tmp_path / "text.c3d"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        ds = c3dxr.open_dataset(path).load()
    assert ds.attrs["POINT:RATE"] == "sixty"
    back = _round_trip(tmp_path, ds)
    np.testing.assert_allclose(back.time.values, np.arange(12) / 60.0, rtol=1e-6)  # the header's 60 Hz
    np.testing.assert_array_equal(back.points.values, ds.points.values)


def test_tampered_layout_entries_raise_c3derror(tmp_path: Path, ds: xr.Dataset) -> None:
    for key in ("type", "dims", "locked"):
        with pytest.raises(c3dxr.C3DError, match="c3d_parameters"):
            c3dxr.to_c3d(ds.assign_attrs(c3d_parameters=_layout_without(ds, key)), tmp_path / "out.c3d")


def test_stored_dims_with_a_leading_zero_write(tmp_path: Path, ds: xr.Dataset) -> None:
    layout = json.loads(ds.attrs["c3d_parameters"])
    entry = next(r for r in layout["records"] if r.get("parameter") == "GEN_SCALE")
    entry["dims"] = [0, 1]  # an empty array in the layout; the attribute holds one number
    back = _round_trip(tmp_path, ds.assign_attrs(c3d_parameters=json.dumps(layout)))
    np.testing.assert_array_equal(back.analogs.values, ds.analogs.values)


def test_subsample_counts_outside_the_format_refused(tmp_path: Path, ds: xr.Dataset) -> None:
    with pytest.raises(c3dxr.C3DError, match="subsample has length 0"):
        c3dxr.to_c3d(ds.isel(subsample=slice(0, 0)), tmp_path / "out.c3d")
    many = xr.Dataset(
        {"analogs": (("frame", "subsample", "channel"), np.zeros((2, 70000, 1), np.float32))},
        attrs={"POINT:RATE": 1.0},
    )
    with pytest.raises(c3dxr.C3DError, match="subsample has length 70000"):
        c3dxr.to_c3d(many, tmp_path / "out.c3d")


@pytest.mark.parametrize("storage", ["float", "integer"])
@pytest.mark.parametrize("value", [np.inf, -np.inf])
def test_infinite_coordinates_refused(tmp_path: Path, ds: xr.Dataset, storage: str, value: float) -> None:
    bad = ds.copy(deep=True)
    bad.points[4, 1, 2] = value  # point 2 (z) of the fifth frame
    label = str(bad.point.values[1])
    out = tmp_path / "out.c3d"
    with pytest.raises(c3dxr.C3DError, match=rf"points {label} hold infinite coordinates \(1 in all\)"):
        c3dxr.to_c3d(bad, out, storage=storage)
    assert not out.exists()
    # NaN is the format's invalid point: written as such, read back NaN with the rest unchanged
    fixed = bad.assign(points=bad.points.where(np.isfinite(bad.points)))
    back = _round_trip(tmp_path, fixed, storage=storage)
    assert np.isnan(back.points.values[4, 1]).all() and not np.isnan(back.points.values[4, 0]).any()


@pytest.mark.parametrize("storage", ["float", "integer"])
@pytest.mark.parametrize("value", [np.inf, -np.inf])
def test_infinite_residuals_refused(tmp_path: Path, ds: xr.Dataset, storage: str, value: float) -> None:
    bad = ds.copy(deep=True)
    bad.residuals[2, 0] = value  # before: written as residual 0, silently
    label = str(bad.point.values[0])
    with pytest.raises(c3dxr.C3DError, match=rf"residuals of points {label} are infinite \(1 in all\)"):
        c3dxr.to_c3d(bad, tmp_path / "out.c3d", storage=storage)
    assert not (tmp_path / "out.c3d").exists()


def test_residuals_of_a_scale_past_float32_write_back(tmp_path: Path) -> None:
    # |POINT:SCALE| 3e36: residual byte b reads b x 3e36 in float32, an infinity from b = 114 up
    residuals = np.array([[3e36, 3e38, np.inf]] * 2)  # bytes 1, 100 and (clamped) 255
    data = c3d_bytes(XYZ[:2, :1].repeat(3, axis=1), residuals=residuals, point_scale=-3e36)
    ds = _read(tmp_path, data)
    np.testing.assert_array_equal(
        ds.residuals.values[0], np.float32([3e36, np.float32(100) * np.float32(3e36), np.inf])
    )
    back = _round_trip(tmp_path, ds)
    np.testing.assert_array_equal(back.residuals.values, ds.residuals.values)


def test_dec_float_storage_holds_nan_and_refuses_infinities(tmp_path: Path) -> None:
    ds = _read(tmp_path, c3d_bytes(XYZ, analogs=ANALOGS, processor="dec"))
    nan = ds.copy(deep=True)
    nan.analogs[3, 1, 1] = np.nan  # stored as the VAX reserved operand, which reads as NaN
    back = _round_trip(tmp_path, nan)
    np.testing.assert_array_equal(back.analogs.values, nan.analogs.values)
    infinite = ds.copy(deep=True)
    infinite.analogs[3, 1, 1] = np.inf  # before: written as the largest VAX float, 1.7e38
    with pytest.raises(c3dxr.C3DError, match="channel.s. A2 hold infinite samples, which DEC float storage"):
        c3dxr.to_c3d(infinite, tmp_path / "inf.c3d")
    assert not (tmp_path / "inf.c3d").exists()


def test_dec_float_words_decoding_past_float32_write_back(tmp_path: Path) -> None:
    # ANALOG:SCALE 10: the stored VAX float 1.7e38 reads 1.7e39, an infinity in float32
    analogs = np.array([[[1e38, 1.0]], [[1.7e39, 2.0]]])
    ds = _read(tmp_path, c3d_bytes(XYZ[:2], analogs=analogs, processor="dec", analog_scale=[10.0, 1.0]))
    assert np.isposinf(ds.analogs.values[1, 0, 0]) and ds.analogs.values[0, 0, 0] == np.float32(1e38)
    back = _round_trip(tmp_path, ds)
    np.testing.assert_array_equal(back.analogs.values, ds.analogs.values)
