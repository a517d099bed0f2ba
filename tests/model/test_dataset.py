"""Model layer: the Dataset contract of docs/data-model.md, the xarray backend and netCDF round trips."""

from __future__ import annotations

import io
import json
import shutil
import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._model.layout import LAYOUT_ATTR
from c3dxr._records.parameter import CHAR, Group
from c3dxr._records.reader import C3DFile
from c3dxr.backend import C3DBackendEntrypoint
from tests.support.corpus import corpus_params, corpus_path, corpus_rows

SAMPLE = "c3d.org/sample01/Eb015pi.c3d"
# MANIFEST gives POINT:USED; where the header disagrees and the file size fits only the header's
# count, the header's is used (c3dxr/_records/reader.py).  kyowadengyo: header word 2 = 11, POINT:USED = 12, and
# 152 declared frames of 11 points fill the data section, while 12 points would need more bytes.
POINT_COUNT_EXCEPTIONS = {"c3d.org/sample27/kyowadengyo.c3d": 11}


def _open(row: dict[str, str]) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(corpus_path(row))


def _sample_row() -> dict[str, str]:
    rows = [r for r in corpus_rows() if r["file"] == SAMPLE]
    if not rows:
        pytest.skip("corpus not available")
    return rows[0]


@pytest.mark.parametrize("row", corpus_params())
def test_contract(row: dict[str, str]) -> None:
    """Dims, variables, dtypes and coordinates as docs/data-model.md names them."""
    ds = _open(row)
    rotations = {"rotations", "rotation_reliability"} if "ROTATION" in row["notes"] else set()
    assert set(ds.data_vars) == {"points", "residuals", "camera_masks", "analogs"} | rotations
    assert ds.points.dims == ("frame", "point", "axis")
    assert ds.residuals.dims == ("frame", "point")
    assert ds.camera_masks.dims == ("frame", "point") and ds.camera_masks.dtype == np.uint8
    assert ds.analogs.dims == ("frame", "subsample", "channel")
    assert ds.points.dtype == np.float32 and ds.analogs.dtype == np.float32
    assert list(ds.axis.values) == ["x", "y", "z"]
    assert list(ds.subsample.values) == list(range(ds.sizes["subsample"]))
    assert ds.indexes["point"].is_unique and ds.indexes["channel"].is_unique
    assert ds.sizes["point"] == POINT_COUNT_EXCEPTIONS.get(row["file"], int(row["n_points"]))
    assert ds.sizes["channel"] == int(row["n_analog_channels"])
    frames = ds.frame.values
    assert np.array_equal(frames, np.arange(frames[0], frames[0] + len(frames))) if len(frames) else True
    # invalid points are NaN in all three coordinates and in the residual, with no cameras
    invalid = np.isnan(ds.points.values).any(axis=-1)
    assert np.isnan(ds.points.values[invalid]).all()
    assert np.isnan(ds.residuals.values[invalid]).all()
    assert not ds.camera_masks.values[invalid].any()
    assert not np.isnan(ds.residuals.values[~invalid]).any()


@pytest.mark.parametrize("row", corpus_params())
def test_netcdf_round_trip_is_identical(row: dict[str, str]) -> None:
    """to_netcdf then open_dataset gives the same Dataset, down to attribute and coordinate dtypes."""
    ds = _open(row)
    back = xr.open_dataset(io.BytesIO(ds.to_netcdf(engine="h5netcdf")), engine="h5netcdf").load()
    xr.testing.assert_identical(ds, back)
    for name, value in ds.attrs.items():
        other = back.attrs[name]
        assert type(value) is type(other), name
        assert getattr(value, "dtype", None) == getattr(other, "dtype", None), name
    for name in ds.variables:
        assert ds[name].dtype == back[name].dtype, name


@pytest.mark.parametrize("row", corpus_params())
def test_every_parameter_is_kept(row: dict[str, str]) -> None:
    """The c3d_parameters layout lists every record of the file in order, and each value is held
    by exactly one attribute or coordinate."""
    ds = _open(row)
    layout = json.loads(ds.attrs[LAYOUT_ATTR])["records"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        with C3DFile.open(corpus_path(row)) as c3d:
            records = list(c3d.parameters.records)
    assert len(layout) == len(records)
    attributes = set()
    for entry, record in zip(layout, records, strict=True):
        assert entry["description"] == record.description
        assert entry["locked"] == record.locked
        if isinstance(record, Group):
            assert (entry["group"], entry["id"]) == (record.name, record.id)
            continue
        assert (entry["parameter"], entry["group_id"]) == (record.name, record.group_id)
        assert (entry["type"], tuple(entry["dims"])) == (record.type, record.dims)
        assert ("attribute" in entry) != ("coordinate" in entry)
        if "coordinate" in entry:
            assert entry["coordinate"] in ds.coords
            continue
        attributes.add(entry["attribute"])
        value = ds.attrs[entry["attribute"]]
        if record.type == CHAR:
            strings = [s.replace("\x00", "") for s in record.strings()]
            # an array of strings (rank 2 or more) is one str of lines, netCDF-3's one text type
            # (a list only when a string holds a newline itself); a single string is the str
            if isinstance(value, list):
                assert value == strings
            elif len(record.dims) >= 2:
                assert value.split("\n") == (strings or [""])
            else:
                assert [value] == (strings or [""])
        else:
            assert np.array_equal(
                np.atleast_1d(value).astype(np.float64), record.numbers().astype(np.float64), equal_nan=True
            )
    parameter_attrs = {k for k in ds.attrs if ":" in k}
    assert parameter_attrs == attributes


def test_time_is_on_the_event_clock() -> None:
    """An EVENT:TIMES time t falls on the frame whose time is t (Vicon: t = (frame - 1) / rate)."""
    rows = [r for r in corpus_rows() if r["file"] == "cgm2-uploader/ClinicalGaitExample/with_events/Gait - CGM2 1.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    ds = _open(rows[0])
    assert ds.sizes["event"] > 0
    rate = float(ds.attrs["POINT:RATE"])
    for t in ds.event_time.values:
        frame = ds.sel(frame=int(round(t * rate)) + 1)
        assert abs(float(frame.time) - t) < 0.5 / rate
    # events lie inside the trial: the first frame of this trimmed trial is not frame 1
    assert ds.frame.values[0] > 1
    assert ds.time.values[0] <= ds.event_time.values.min() <= ds.event_time.values.max() <= ds.time.values[-1]


def test_backend_is_picked_automatically(tmp_path) -> None:
    row = _sample_row()
    direct = c3dxr.open_dataset(corpus_path(row))
    xr.testing.assert_identical(xr.open_dataset(corpus_path(row)), direct)
    xr.testing.assert_identical(xr.open_dataset(corpus_path(row), engine="c3d"), direct)
    renamed = tmp_path / "trial.dat"  # no .c3d suffix: found by the magic byte
    shutil.copyfile(corpus_path(row), renamed)
    assert C3DBackendEntrypoint().guess_can_open(renamed)
    xr.testing.assert_identical(xr.open_dataset(renamed), direct)


def test_backend_guess_rejects_other_files(tmp_path) -> None:
    other = tmp_path / "notes.txt"
    other.write_text("APPLE PIE\n" * 100)
    assert not C3DBackendEntrypoint().guess_can_open(other)
    assert C3DBackendEntrypoint().guess_can_open(tmp_path / "missing.c3d")  # by suffix
    assert not C3DBackendEntrypoint().guess_can_open(b"bytes")


def test_drop_variables() -> None:
    row = _sample_row()
    ds = xr.open_dataset(corpus_path(row), engine="c3d", drop_variables=["analogs"])
    assert "analogs" not in ds and "points" in ds


def test_labels_and_units_of_sample01() -> None:
    """Expected values as py-c3d 0.6.0 decodes this file (labels, units, rates, header events)."""
    ds = _open(_sample_row())
    assert list(ds.point.values[:4]) == ["RFT1", "RFT2", "RFT3", "LFT1"]
    assert ds.points.attrs["units"] == "mm"
    assert ds.attrs["POINT:RATE"] == np.float32(50.0) and ds.attrs["ANALOG:RATE"] == np.float32(200.0)
    assert ds.sizes["subsample"] == 4
    assert list(ds.header_event_label.values) == ["RIC", "RHS", "RTO"]


def test_unknown_errors_policy() -> None:
    with pytest.raises(ValueError, match="errors must be one of"):
        c3dxr.open_dataset(corpus_path(_sample_row()), errors="loud")  # type: ignore[arg-type]


def test_point_types_from_vicon_lists() -> None:
    """POINT:ANGLES, FORCES, MOMENTS, POWERS name the model outputs; the rest are markers."""
    rows = [r for r in corpus_rows() if r["file"] == "btk/PiG/PiG_Motion3_FF.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    ds = _open(rows[0])
    with C3DFile.open(corpus_path(rows[0])) as c3d:
        lists = {
            kind: c3d.strings("POINT", name)
            for name, kind in (("ANGLES", "angle"), ("FORCES", "force"), ("MOMENTS", "moment"), ("POWERS", "power"))
        }
        units = {kind: c3d.strings("POINT", f"{kind.upper()}_UNITS")[0] for kind in lists}
    for kind, members in lists.items():
        chosen = ds.sel(point=ds.point_type == kind)
        assert list(chosen.point.values) == members
        assert set(chosen.point_units.values) == {units[kind]}
    markers = ds.sel(point=ds.point_type == "marker")
    assert markers.sizes["point"] == ds.sizes["point"] - sum(map(len, lists.values()))
    assert set(markers.point_units.values) == {ds.attrs["POINT:UNITS"]}
