"""Model layer: the Dataset of a C3D file written by xarray's own ``ds.to_netcdf`` with every
netCDF engine that is installed (h5netcdf, netcdf4, scipy's netCDF-3), read back identical
and written back to the same C3D file."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr.api import to_netcdf
from tests.support.synthetic import c3d_bytes, patch_header

RNG = np.random.default_rng(11)
ENGINES = [
    pytest.param(engine, marks=pytest.mark.skipif(importlib.util.find_spec(module) is None, reason=f"{module} missing"))
    for engine, module in (("h5netcdf", "h5netcdf"), ("netcdf4", "netCDF4"), ("scipy", "scipy"))
]


def _full_file(tmp_path) -> tuple[object, xr.Dataset]:
    """A file with no dimension of length 0 (points, channels, events, header events) and the
    attributes netCDF-3 had no form for: arrays of strings (EVENT_CONTEXT:LABELS, SUBJECTS:NAMES),
    an unsigned count above 32767 (EVENT_CONTEXT:USED = 40000, stored as its int16 bits)."""
    n = 6
    points = RNG.normal(size=(n, 2, 3))
    masks = np.array([[0x41, 0x7F]] * n, dtype=np.uint8)  # cameras 1 and 7; all seven a residual word holds
    times = np.array([[0.0, 0.01], [0.0, 0.03]]).T  # EVENT:TIMES (2, events): minutes, seconds
    extra = {
        "EVENT:USED": 2,
        "EVENT:TIMES": times,
        "EVENT:LABELS": ["Foot Strike", "Foot Off"],
        "EVENT:CONTEXTS": ["Left", "Left"],
        "EVENT_CONTEXT:LABELS": ["Left", "Right", "General"],
        "SUBJECTS:NAMES": ["A22", "B7"],
        "MANUFACTURER:COMPANY": "Lab",
        "EVENT_CONTEXT:USED": 40000,  # an unsigned count (docs/format.md §5.4) past int16's range
    }
    data = c3d_bytes(points, camera_masks=masks, analogs=RNG.normal(size=(n, 2, 3)), extra=extra)
    slots = np.zeros(18, np.float32)
    slots[0] = 0.02
    display = np.zeros(18, np.uint8)
    display[0] = 1
    labels = [b"FS  "] + [b""] * 17
    data = patch_header(data, event_count=1, event_times=slots, event_display=display, event_labels=labels)
    path = tmp_path / "full.c3d"
    path.write_bytes(data)
    return path, c3dxr.open_dataset(path, errors="raise").load()


def test_attributes_have_netcdf3_forms(tmp_path) -> None:
    """Arrays of strings are one str of lines, unsigned counts int32 (40000 is 40000), and
    ds.c3d.parameter gives the list back."""
    _, ds = _full_file(tmp_path)
    assert ds.attrs["EVENT_CONTEXT:LABELS"] == "Left\nRight\nGeneral"
    assert ds.c3d.parameter("EVENT_CONTEXT:LABELS") == ["Left", "Right", "General"]
    assert ds.attrs["MANUFACTURER:COMPANY"] == "Lab"  # one string stays one string
    assert ds.attrs["EVENT_CONTEXT:USED"] == 40000 and ds.attrs["EVENT_CONTEXT:USED"].dtype == np.int32
    assert not [k for k, v in ds.attrs.items() if isinstance(v, list) or np.asarray(v).dtype.kind == "u"]
    assert ds.camera_masks.dtype == np.uint8 and int(ds.camera_masks.max()) == 0x7F


@pytest.mark.parametrize("engine", ENGINES)
def test_xarray_to_netcdf_with_every_engine(tmp_path, engine) -> None:
    """xarray's own ds.to_netcdf(path, engine=...) then xr.open_dataset gives the same Dataset,
    dtypes included (narrowed by netCDF-3), and to_c3d of it the same file."""
    path, ds = _full_file(tmp_path)
    ds.to_netcdf(tmp_path / "x.nc", engine=engine)
    with xr.open_dataset(tmp_path / "x.nc", engine=engine) as opened:
        back = opened.load()
    xr.testing.assert_identical(back, ds)
    # netCDF-3 has neither unsigned nor 64-bit integers (uint8 reads back int8, int64 int32)
    # nor strings (char arrays, read back as str objects)
    narrowed = {np.dtype(np.uint8): np.int8, np.dtype(np.int64): np.int32} if engine == "scipy" else {}
    for name in ds.variables:
        dtype = ds[name].dtype
        if engine == "scipy" and dtype.kind == "U":
            assert back[name].dtype == object, name
        else:
            assert back[name].dtype == narrowed.get(dtype, dtype), name
    for key, value in ds.attrs.items():
        assert type(back.attrs[key]) is type(value), key
    c3dxr.to_c3d(back, tmp_path / "again.c3d")
    xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "again.c3d").load(), ds)
    assert c3dxr.open_dataset(tmp_path / "again.c3d").attrs["EVENT_CONTEXT:LABELS"] == "Left\nRight\nGeneral"


def test_a_string_with_a_newline_of_its_own_stays_a_list(tmp_path) -> None:
    """Joined, ["a\\nb", "c"] would read back as three strings: that array stays a list, and
    writes back as the two strings it was."""
    data = c3d_bytes(np.zeros((2, 1, 3)), extra={"MANUFACTURER:NOTES": ["a\nb", "c"]})
    (tmp_path / "n.c3d").write_bytes(data)
    ds = c3dxr.open_dataset(tmp_path / "n.c3d")
    assert ds.attrs["MANUFACTURER:NOTES"] == ["a\nb", "c"]
    c3dxr.to_c3d(ds, tmp_path / "back.c3d")
    assert c3dxr.open_dataset(tmp_path / "back.c3d").attrs["MANUFACTURER:NOTES"] == ["a\nb", "c"]


def test_an_edited_array_of_strings_writes_its_new_count(tmp_path) -> None:
    """A str of lines or a list written into an array-of-strings attribute: as many strings."""
    path, ds = _full_file(tmp_path)
    for edit in ("Left\nRight", ["Left", "Right", "General", "Other"]):
        ds.attrs["EVENT_CONTEXT:LABELS"] = edit
        c3dxr.to_c3d(ds, tmp_path / "edited.c3d", overwrite=True)
        back = c3dxr.open_dataset(tmp_path / "edited.c3d")
        expected = edit.split("\n") if isinstance(edit, str) else edit
        assert back.c3d.parameter("EVENT_CONTEXT:LABELS") == expected


def test_netcdf3_and_empty_dimensions(tmp_path) -> None:
    """A dimension of length 0 (here: no events, no analog channel) has no netCDF-3 form:
    c3dxr's to_netcdf says so and what to use, writing nothing; netCDF-4 takes it."""
    data = c3d_bytes(RNG.normal(size=(4, 2, 3)))
    (tmp_path / "e.c3d").write_bytes(data)
    ds = c3dxr.open_dataset(tmp_path / "e.c3d").load()
    with pytest.raises(c3dxr.C3DError, match=r"netCDF-3 .*dimensions .*channel.*length 0.*h5netcdf"):
        ds.c3d.to_netcdf(tmp_path / "z.nc", engine="scipy")
    with pytest.raises(c3dxr.C3DError, match="netCDF-3"):
        to_netcdf(ds, tmp_path / "z.nc", format="NETCDF3_64BIT")
    assert not (tmp_path / "z.nc").exists()
    ds.c3d.to_netcdf(tmp_path / "y.nc")
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "y.nc").load(), ds)
