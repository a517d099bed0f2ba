"""Classes of real files other readers' test suites bring: no frame count, an analog rate that
is not a whole multiple of the point rate, no parameter section, truncated data; and the
messages and warnings a person reads about them.  Each file is generated with
``tests.support.synthetic.c3d_bytes`` and doctored where the class needs it.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.header import BLOCK
from c3dxr._records.reader import C3DFile
from tests.support.synthetic import c3d_bytes, patch_header

RNG = np.random.default_rng(2026)


def write(tmp_path, data: bytes, name: str = "brought.c3d"):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def test_zero_frames_declared_frames_present(tmp_path) -> None:
    """POINT:FRAMES 0 and header last frame 0 < first 1 (an EMG app's files), 300 whole frames
    written: all 300 are read, the zero padding of the last block is not."""
    points = RNG.normal(size=(300, 2, 3))
    analogs = RNG.normal(size=(300, 10, 3))
    data = c3d_bytes(points, analogs=analogs, extra={"POINT:FRAMES": 0})
    data = patch_header(data, last_frame=0)
    assert len(data) % BLOCK == 0 and (len(data) - C3DFile(data, errors="ignore").data.data_offset) > 300 * (
        2 * 16 + 120
    )
    path = write(tmp_path, data)
    with pytest.warns(c3dxr.C3DWarning, match="POINT:FRAMES is 0 .* holds 300 whole frames; read them all"):
        ds = c3dxr.open_dataset(path)
    assert ds.sizes["frame"] == 300 and ds["frame"].values[[0, -1]].tolist() == [1, 300]
    np.testing.assert_allclose(ds["points"].values, points, rtol=1e-6)
    np.testing.assert_allclose(ds["analogs"].values, analogs, rtol=1e-6)
    with pytest.raises(c3dxr.C3DError, match="POINT:FRAMES is 0"):
        c3dxr.open_dataset(path, errors="raise")


def test_zero_frames_declared_and_none_present(tmp_path) -> None:
    """No frame declared, none written: 0 frames and no warning."""
    data = patch_header(c3d_bytes(np.zeros((0, 2, 3)), extra={"POINT:FRAMES": 0}), last_frame=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert c3dxr.open_dataset(write(tmp_path, data)).sizes["frame"] == 0


def test_analog_rate_that_does_not_divide(tmp_path) -> None:
    """POINT:RATE 30, ANALOG:RATE 1000 (33.3 samples a frame): header word 10 says 33, so the
    samples are on 30 x 33 = 990 Hz; ANALOG:RATE is kept as stored and written back."""
    analogs = RNG.normal(size=(20, 33, 2))
    data = c3d_bytes(RNG.normal(size=(20, 1, 3)), analogs=analogs, point_rate=30.0, extra={"ANALOG:RATE": 1000.0})
    with pytest.warns(c3dxr.C3DWarning, match="33.3333 is not a whole number"):
        ds = c3dxr.open_dataset(write(tmp_path, data))
    assert ds.sizes["subsample"] == 33 and float(ds.attrs["ANALOG:RATE"]) == 1000.0
    assert c3dxr.resample.analog_rate(ds) == 990.0
    flat = ds.c3d.flat_analogs()
    np.testing.assert_allclose(np.diff(flat["sample_time"].values), 1 / 990.0, rtol=1e-9)
    assert flat.attrs["ANALOG:RATE"] == 990.0
    # the samples' times agree with the subsample dimension: sample k of frame f at time(f) + k/990
    np.testing.assert_allclose(flat["sample_time"].values[33], float(ds["time"][1]), rtol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        c3dxr.to_c3d(ds, tmp_path / "again.c3d")
        again = c3dxr.open_dataset(tmp_path / "again.c3d")
    xr.testing.assert_identical(again.load(), ds.load())


def test_rates_without_parameters(tmp_path) -> None:
    """A file whose parameter section holds no group: the rates are the header's float, 30.0."""
    data = bytearray(c3d_bytes(RNG.normal(size=(10, 2, 3)), point_rate=30.0))
    first = (data[0] - 1) * BLOCK
    data[first + 4 : C3DFile(bytes(data), errors="ignore").data.data_offset] = bytes(
        C3DFile(bytes(data), errors="ignore").data.data_offset - first - 4
    )  # an empty section: the preamble, then zeros
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        ds = c3dxr.open_dataset(write(tmp_path, bytes(data)))
    assert not [k for k in ds.attrs if ":" in k]
    assert c3dxr.resample.point_rate(ds) == 30.0  # was 30.000000000000107, from the time step
    assert ds.c3d.flat_analogs().attrs["POINT:RATE"] == 30.0


def test_truncated_file_names_the_byte(tmp_path) -> None:
    data = c3d_bytes(RNG.normal(size=(50, 4, 3)))
    offset = C3DFile(data, errors="raise").data.data_offset
    cut = offset + 20 * 64 + 10  # 4 points x 16 bytes a frame: 20 whole frames and 10 bytes
    with pytest.warns(c3dxr.C3DWarning, match=f"truncated: its data stop at byte {cut}, inside frame 21 of the 50"):
        ds = c3dxr.open_dataset(write(tmp_path, data[:cut]))
    assert ds.sizes["frame"] == 20


def test_warnings_point_at_the_callers_line(tmp_path) -> None:
    data = patch_header(c3d_bytes(np.zeros((5, 1, 3))), frame_rate=50.0)  # differs from POINT:RATE
    path = write(tmp_path, data)
    for how in (lambda: c3dxr.open_dataset(path), lambda: xr.open_dataset(path, engine="c3d")):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            how()
        assert caught and {w.filename for w in caught} == {__file__}


def test_messages_a_person_can_act_on(tmp_path) -> None:
    path = write(tmp_path, c3d_bytes(np.zeros((5, 1, 3))))
    ds = c3dxr.open_dataset(path)
    with pytest.raises(FileNotFoundError, match="the folder .*/missing_folder does not exist"):
        c3dxr.to_c3d(ds, tmp_path / "missing_folder" / "x.c3d")
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left anywhere
    with pytest.raises(TypeError, match="needs a Dataset|xarray.Dataset .* not a DataArray"):
        c3dxr.to_c3d(ds["points"], tmp_path / "x.c3d")
    with pytest.raises(TypeError, match="a path, bytes, a binary file object, an fsspec OpenFile or a URL, not int"):
        c3dxr.open_dataset(42)  # bytes and streams open (tests/surfaces/test_remote.py); this is none of them


def test_netcdf_from_the_main_install(tmp_path) -> None:
    """h5netcdf is a core dependency: the README's ds.to_netcdf("x.nc") works; netCDF-3
    (scipy) gets a C3DError saying what it cannot hold (here: dimensions of length 0) and what
    to use (tests/model/test_netcdf_engines.py writes a file that netCDF-3 holds)."""
    data = c3d_bytes(RNG.normal(size=(5, 2, 3)), extra={"FORCE_PLATFORM:USED": 0, "SUBJECTS:NAMES": ["A", "B"]})
    ds = c3dxr.open_dataset(write(tmp_path, data)).load()
    ds.to_netcdf(tmp_path / "x.nc")
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "x.nc").load(), ds)
    ds.c3d.to_netcdf(tmp_path / "y.nc")
    with pytest.raises(
        c3dxr.C3DError,
        match="netCDF-3 .* cannot store .*channel, event, header_event have length 0.*h5netcdf",
    ):
        ds.c3d.to_netcdf(tmp_path / "z.nc", engine="scipy")
    assert not (tmp_path / "z.nc").exists()


def test_convert_without_a_netcdf_engine_says_what_to_install(tmp_path, monkeypatch, capsys) -> None:
    import importlib.util

    from c3dxr import cli

    path = write(tmp_path, c3d_bytes(np.zeros((5, 1, 3))))
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "h5netcdf" else real(name, *a))
    status = cli.main(["convert", str(path), "-o", str(tmp_path / "x.nc")])
    err = capsys.readouterr().err
    assert status != 0 and "pip install" in err and "h5netcdf" in err and "Traceback" not in err
