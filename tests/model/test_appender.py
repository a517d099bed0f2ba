"""Model: C3DWriter, the appending writer.

A file appended in pieces must be byte for byte the file to_c3d writes of the same frames (the
parameters that count frames, LONG_FRAMES, the TRIAL fields and DATA_START made on close); an
exception inside the ``with`` leaves nothing at the target; values read back are the ones
appended (within half a stored step in integer storage, by the format's arithmetic).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

import c3dxr
from c3dxr._records.reader import C3DFile
from c3dxr._records.writer import TEMPORARY_TAG
from tests.support.corpus import corpus_params, corpus_rows, open_corpus

SAMPLES = [
    "anybody/ADL_Gait/2014001_C1_01.c3d",  # Intel float, events, force plates
    "c3d.org/sample01/Eb015pi.c3d",  # Intel integer
    "btk/others/Analysis.c3d",  # DEC float
    "btk/others/Gait.c3d",  # DEC integer
    "c3d.org/sample01/Eb015sr.c3d",  # MIPS float
    "c3d.org/sample01/Eb015si.c3d",  # MIPS integer
    "ezc3d/Kistler.c3d",  # integer, analogs only
    "c3d.org/sample22/BKINtechnologies.c3d",  # EVENTS group, 20 channels
]
ROWS = [row for row in corpus_rows() if row["file"] in SAMPLES]


@pytest.mark.parametrize("row", corpus_params(ROWS))
def test_appended_in_pieces_equals_written_in_one_go(row: dict[str, str], tmp_path: Path) -> None:
    ds = open_corpus(row)
    c3dxr.to_c3d(ds, tmp_path / "whole.c3d")
    with c3dxr.C3DWriter(tmp_path / "pieces.c3d", ds.isel(frame=slice(0, 0))) as out:
        for start in range(0, ds.sizes["frame"], 97):  # pieces that split no block on purpose
            out.append(ds.isel(frame=slice(start, start + 97)))
    assert (tmp_path / "pieces.c3d").read_bytes() == (tmp_path / "whole.c3d").read_bytes()


def _arrays(frames: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1000, 1000, (frames, 3, 3)).astype(np.float32)
    points[rng.random((frames, 3)) < 0.1] = np.nan
    return {
        "points": points,
        "residuals": np.where(np.isnan(points[..., 0]), np.nan, 0.5).astype(np.float32),
        "camera_masks": np.where(np.isnan(points[..., 0]), 0, 5).astype(np.uint8),
        "analogs": rng.uniform(-5, 5, (frames, 2, 2)).astype(np.float32),
    }


def _scratch_writer(target: object, **options: object) -> c3dxr.C3DWriter:
    return c3dxr.C3DWriter(
        target, point_labels=["A", "B", "C"], channel_labels=["X", "Y"], rate=50.0, subsamples=2, **options
    )  # type: ignore[arg-type]


def test_long_appended_crossing_65535_frames_equals_one_go(tmp_path: Path) -> None:
    """70 000 frames appended 9 000 at a time: the file passes 65535 frames midway, so on close
    the parameters gain LONG_FRAMES and the TRIAL fields; the file equals to_c3d of the whole."""
    values = _arrays(70_000)
    with _scratch_writer(tmp_path / "pieces.c3d") as out:
        for start in range(0, 70_000, 9_000):
            out.append_arrays(**{name: array[start : start + 9_000] for name, array in values.items()})
        assert out.frames == 70_000
    back = c3dxr.open_dataset(tmp_path / "pieces.c3d")
    assert back.sizes["frame"] == 70_000 and int(back.frame[-1]) == 70_000
    np.testing.assert_array_equal(back.points.values, values["points"])  # float storage keeps float32
    np.testing.assert_array_equal(back.analogs.values, values["analogs"])
    c3dxr.to_c3d(back.load(), tmp_path / "whole.c3d")
    assert (tmp_path / "pieces.c3d").read_bytes() == (tmp_path / "whole.c3d").read_bytes()
    with C3DFile.open(tmp_path / "pieces.c3d") as c3d:
        assert c3d.count("POINT", "FRAMES") == 65535
        assert c3d.real("POINT", "LONG_FRAMES") == 70_000
        assert c3d.parameter("TRIAL", "ACTUAL_END_FIELD") is not None


def test_integer_storage_from_keywords(tmp_path: Path) -> None:
    """Integer storage at the scales given: coordinates within half a step of POINT:SCALE,
    samples within half a step of their ANALOG:SCALE (stored = round(value / scale + offset))."""
    values = _arrays(500, seed=2)
    with _scratch_writer(
        tmp_path / "int.c3d",
        storage="integer",
        point_scale=0.05,
        channel_scale=[5 / 30000, 1e-3],
        channel_offset=[0, 10],
    ) as out:
        out.append_arrays(points=values["points"][:200], analogs=values["analogs"][:200])
        out.append_arrays(points=values["points"][200:], analogs=values["analogs"][200:])
    back = c3dxr.open_dataset(tmp_path / "int.c3d").load()
    assert back.attrs["c3d_storage"] == "integer" and float(back.attrs["POINT:SCALE"]) == pytest.approx(0.05)
    np.testing.assert_allclose(back.points.values, values["points"], atol=0.025 + 1e-4)
    np.testing.assert_allclose(back.analogs.values[..., 0], values["analogs"][..., 0], atol=5 / 60000 + 1e-6)
    np.testing.assert_allclose(back.analogs.values[..., 1], values["analogs"][..., 1], atol=5e-4 + 1e-6)


def test_integer_storage_needs_the_scales_first(tmp_path: Path) -> None:
    with pytest.raises(c3dxr.C3DError, match="integer storage needs the scales"):
        _scratch_writer(tmp_path / "int.c3d", storage="integer")


def test_an_exception_inside_the_with_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "capture.c3d"
    values = _arrays(100)
    with pytest.raises(KeyboardInterrupt), _scratch_writer(target) as out:
        out.append_arrays(points=values["points"])
        raise KeyboardInterrupt  # the capture stopped
    assert list(tmp_path.iterdir()) == []
    target.write_bytes(b"an older capture")
    with pytest.raises(RuntimeError), _scratch_writer(target, overwrite=True) as out:
        out.append_arrays(points=values["points"])
        raise RuntimeError
    assert target.read_bytes() == b"an older capture"
    assert not list(tmp_path.glob(f"*{TEMPORARY_TAG}"))


def test_refused_frames_keep_the_frames_before(tmp_path: Path) -> None:
    """Frames the file cannot hold raise C3DError naming them; the frames appended before
    them are written on close, as if the refused ones had not been offered."""
    values = _arrays(300, seed=3)
    with _scratch_writer(tmp_path / "out.c3d", storage="integer", point_scale=0.05, channel_scale=[1e-3, 1e-3]) as out:
        out.append_arrays(points=values["points"][:100])
        too_far = values["points"][100:200].copy()
        too_far[50, 0] = 5000.0  # 100 000 steps of 0.05: past int16
        with pytest.raises(c3dxr.C3DError, match="frames 101-200"):
            out.append_arrays(points=too_far)
        out.append_arrays(points=values["points"][100:200])
    back = c3dxr.open_dataset(tmp_path / "out.c3d")
    assert back.sizes["frame"] == 200
    np.testing.assert_allclose(back.points.values, values["points"][:200], atol=0.025 + 1e-4)


def test_frames_must_fit_the_layout(tmp_path: Path) -> None:
    ds = c3dxr.open_dataset(_written(tmp_path))
    with c3dxr.C3DWriter(tmp_path / "out.c3d", ds.isel(frame=slice(0, 0))) as out:
        with pytest.raises(c3dxr.C3DError, match="point"):
            out.append(ds.isel(point=[0, 1]))
        with pytest.raises(c3dxr.C3DError, match="other points"):
            out.append(ds.isel(point=[2, 1, 0]))
        out.append(ds.isel(frame=slice(0, 10)))
        with pytest.raises(c3dxr.C3DError, match="numbered 21..30; the file's next frames are 11..20"):
            out.append(ds.isel(frame=slice(20, 30)))
        with pytest.raises(c3dxr.C3DError, match="shape"):
            out.append_arrays(points=np.zeros((4, 2, 3)))
        out.append(ds.isel(frame=slice(10, 30)))
    again = c3dxr.open_dataset(tmp_path / "out.c3d")
    assert again.sizes["frame"] == 30 and int(again.frame[0]) == 1


def _written(tmp_path: Path) -> Path:
    path = tmp_path / "source.c3d"
    with _scratch_writer(path) as out:
        out.append_arrays(**_arrays(40))
    return path


def test_a_file_object_gets_the_same_bytes(tmp_path: Path) -> None:
    values = _arrays(1000, seed=4)
    buffer = io.BytesIO()
    with _scratch_writer(buffer) as out:
        out.append_arrays(**values)
    with _scratch_writer(tmp_path / "out.c3d") as out:
        out.append_arrays(**values)
    assert buffer.getvalue() == (tmp_path / "out.c3d").read_bytes()


def test_past_2_to_the_24_frames_written_and_read_back_exact(tmp_path: Path) -> None:
    """16 777 217 frames of one integer channel (2 bytes a frame), appended 4 Mi frames at a
    time: the TRIAL fields carry the exact count (the float32 LONG_FRAMES reads 16 777 216),
    every frame reads back, and a lazy rewrite gives the same bytes."""
    frames = (1 << 24) + 1
    target = tmp_path / "long.c3d"
    with c3dxr.C3DWriter(
        target, channel_labels=["A"], rate=1000.0, storage="integer", channel_scale=[1.0], channel_offset=[0]
    ) as out:
        for start in range(0, frames, 1 << 22):
            count = min(1 << 22, frames - start)
            samples = (np.arange(start, start + count) % 30001) - 15000  # known by arithmetic
            out.append_arrays(analogs=samples.astype(np.float32).reshape(count, 1, 1))
    with C3DFile.open(target) as c3d:
        assert np.float32(c3d.real("POINT", "LONG_FRAMES")) == np.float32(1 << 24)
    back = c3dxr.open_dataset(target)
    assert back.sizes["frame"] == frames and int(back.frame[-1]) == frames
    assert float(back.analogs[-1, 0, 0]) == (frames - 1) % 30001 - 15000
    c3dxr.to_c3d(back, tmp_path / "again.c3d")
    assert (tmp_path / "again.c3d").read_bytes() == target.read_bytes()
