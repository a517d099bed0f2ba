"""Files whose parameters the reader could not take as they are (text or arrays where a number
belongs, blank labels, a rate just off a whole multiple, scales whose words decode past
float32) write back: the writer uses what the reader used, keeps the stored parameter where
that still reads the same, and the data read back equal what was read.

Each case was found by the structured fuzz test (tests/surfaces/test_structured_fuzz.py); the
expected values come from the format (docs/format.md §6.6 for the fallbacks, §7.7 for the
ROTATION section) and from arithmetic on the stored words, never from c3dxr's own output.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.synthetic import c3d_bytes

RNG = np.random.default_rng(21)
XYZ = RNG.uniform(-100, 100, (12, 2, 3))


def _open(path: Path) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(path, errors="warn").load()


def _write_back(tmp_path: Path, data: bytes) -> tuple[xr.Dataset, xr.Dataset, Path]:
    source = tmp_path / "source.c3d"
    source.write_bytes(data)
    ds = _open(source)
    out = tmp_path / "back.c3d"
    c3dxr.to_c3d(ds, out)
    back = _open(out)
    for name in ("points", "residuals", "camera_masks", "analogs"):
        np.testing.assert_array_equal(back[name].values, ds[name].values, err_msg=name)
    return ds, back, out


@pytest.mark.parametrize("text", ["abc", ""])
def test_text_point_scale_uses_and_keeps_the_header_scale(tmp_path: Path, text: str) -> None:
    # POINT:SCALE stored as text: readers take header word 7-8 (-0.5 here, float storage), whose
    # magnitude scales the residual byte: 1 step of 0.5 reads 0.5
    data = c3d_bytes(XYZ, point_scale=-0.5, extra={"POINT:SCALE": text})
    ds, back, out = _write_back(tmp_path, data)
    np.testing.assert_array_equal(ds.residuals.values, 0.5)
    assert back.attrs["POINT:SCALE"] == text  # the stored text kept: the header still says -0.5
    with C3DFile.open(out) as c3d:
        assert c3d.header.scale == np.float32(-0.5)


def test_array_point_scale_uses_and_keeps_its_first_number(tmp_path: Path) -> None:
    data = c3d_bytes(XYZ, point_scale=-0.5, extra={"POINT:SCALE": np.array([-0.5, np.inf], np.float32)})
    ds, back, _ = _write_back(tmp_path, data)
    np.testing.assert_array_equal(ds.residuals.values, 0.5)  # readers take the first number
    np.testing.assert_array_equal(back.attrs["POINT:SCALE"], [-0.5, np.inf])


def test_array_gen_scale_uses_and_keeps_its_first_number(tmp_path: Path) -> None:
    # stored = real / (SCALE x 2); the reader takes GEN_SCALE's first number, 2 (the writer took 1)
    analogs = RNG.uniform(-1, 1, (12, 2, 1))
    gen = np.array([2.0, np.inf], np.float32)
    data = c3d_bytes(XYZ, analogs=analogs, analog_scale=[0.5], gen_scale=2.0, extra={"ANALOG:GEN_SCALE": gen})
    ds, back, _ = _write_back(tmp_path, data)
    np.testing.assert_allclose(ds.analogs.values, analogs, rtol=1e-6)
    np.testing.assert_array_equal(back.attrs["ANALOG:GEN_SCALE"], gen)


def test_text_analog_rate_without_channels_writes_back(tmp_path: Path) -> None:
    # before: "parameter RATE is char, not a number" from the header's word 10
    ds, back, _ = _write_back(tmp_path, c3d_bytes(XYZ, extra={"ANALOG:RATE": "fast"}))
    assert back.attrs["ANALOG:RATE"] == "fast" and back.sizes["channel"] == 0


def test_analog_rate_within_the_readers_rounding_is_kept(tmp_path: Path) -> None:
    # 65536 Hz at 100 Hz is 655.36 samples a frame: within 0.1% of 655, which readers take
    analogs = RNG.uniform(-1, 1, (12, 655, 1))
    ds, back, out = _write_back(tmp_path, c3d_bytes(XYZ, analogs=analogs, extra={"ANALOG:RATE": 65536.0}))
    assert ds.sizes["subsample"] == back.sizes["subsample"] == 655
    assert back.attrs["ANALOG:RATE"] == 65536.0
    with C3DFile.open(out) as c3d:
        assert c3d.header.analog_per_frame == 655


def test_subsamples_without_channels_write_back(tmp_path: Path) -> None:
    # 0 channels, 4 samples a frame in header word 10, ANALOG:RATE 0: readers take word 10
    ds, back, out = _write_back(tmp_path, c3d_bytes(XYZ, analogs=np.zeros((12, 4, 0)), extra={"ANALOG:RATE": 0.0}))
    assert ds.sizes["subsample"] == back.sizes["subsample"] == 4
    with C3DFile.open(out) as c3d:
        assert c3d.header.analog_per_frame == 4


def _with_rotations(segments: int, labels: list[str]) -> xr.Dataset:
    """A Dataset built from scratch with identity transforms for ``segments`` segments on 3
    frames, stored ROTATION:LABELS ``labels`` (the index made from them, as the reader makes it)."""
    from c3dxr._model.attributes import unique_labels

    rotations = np.broadcast_to(np.eye(4, dtype=np.float32), (3, 1, segments, 4, 4))
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), XYZ[:3]),
            "rotations": (("frame", "rotation_subsample", "segment", "row", "column"), rotations),
            "rotation_reliability": (("frame", "rotation_subsample", "segment"), np.zeros((3, 1, segments))),
        },
        coords={
            "point": ["P1", "P2"],
            "axis": ["x", "y", "z"],
            "segment": unique_labels(labels, "segment"),
            "segment_label": ("segment", labels),
        },
        attrs={"POINT:RATE": 100.0},
    )


def test_blank_segment_labels_stay_blank(tmp_path: Path) -> None:
    c3dxr.to_c3d(_with_rotations(2, ["", "pelvis"]), tmp_path / "blank.c3d")
    with C3DFile.open(tmp_path / "blank.c3d") as c3d:
        assert c3d.strings("ROTATION", "LABELS") == ["", "pelvis"]
    ds = _open(tmp_path / "blank.c3d")
    assert list(ds.segment.values) == ["segment1", "pelvis"] and list(ds.segment_label.values) == ["", "pelvis"]
    c3dxr.to_c3d(ds, tmp_path / "again.c3d")
    with C3DFile.open(tmp_path / "again.c3d") as c3d:
        assert c3d.strings("ROTATION", "LABELS") == ["", "pelvis"]


def test_many_blank_segments_keep_the_parameter_section_small(tmp_path: Path) -> None:
    # 20 000 blank labels take about 80 blocks; spelled out as segment1 … segment20000 they
    # would take about 370, past the 255 a parameter section can hold (a C3DError before)
    c3dxr.to_c3d(_with_rotations(20000, [""] * 20000), tmp_path / "many.c3d")
    ds = _open(tmp_path / "many.c3d")
    c3dxr.to_c3d(ds, tmp_path / "again.c3d")
    with C3DFile.open(tmp_path / "many.c3d") as first, C3DFile.open(tmp_path / "again.c3d") as second:
        assert second.header.data_start == first.header.data_start < 255
        assert second.strings("ROTATION", "LABELS") == [""] * 20000


def test_words_decoding_past_float32_write_back_in_integer_storage(tmp_path: Path) -> None:
    # ANALOG:SCALE 1e36: a stored word w decodes to w x 1e36 in float32, so every word past 340
    # in magnitude is ±inf; channel B (scale 0.01) is ordinary
    stored = np.array([[[0, 3], [340, -300]], [[341, 32767], [-341, -32768]]], np.float64)
    analogs = stored * [1e36, 0.01]
    data = c3d_bytes(XYZ[:2], analogs=analogs, storage="int", analog_scale=[1e36, 0.01])
    ds, back, out = _write_back(tmp_path, data)
    a = ds.analogs.values[..., 0]
    assert np.isposinf(a[1, 0]) and np.isneginf(a[1, 1]) and a[0, 0] == 0 and np.isfinite(a[0, 1])
    assert back.attrs["c3d_storage"] == "integer"
    np.testing.assert_array_equal(back.channel_scale.values, ds.channel_scale.values)


def test_infinite_samples_of_an_ordinary_scale_still_refused(tmp_path: Path) -> None:
    data = c3d_bytes(XYZ[:2], analogs=np.ones((2, 1, 2)), storage="int", analog_scale=[1e36, 0.01])
    (tmp_path / "source.c3d").write_bytes(data)
    ds = _open(tmp_path / "source.c3d")
    ds["analogs"][0, 0, 1] = np.inf  # channel A2: its scale cannot make an infinity
    with pytest.raises(c3dxr.C3DError, match="channel.s. A2 hold NaN or infinite"):
        c3dxr.to_c3d(ds, tmp_path / "out.c3d")
