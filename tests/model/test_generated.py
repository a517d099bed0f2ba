"""Generated files for what the real corpus lacks (docs/internals.md §6), written by the peers' writers
(py-c3d ``Writer``, ezc3d) and by ``tests/support/synthetic.py`` (c3dxr's own encoders).

(a) more than 65535 frames: POINT:LONG_FRAMES, TRIAL fields, or POINT:FRAMES = 65535 read to
    the end of the file, and the zero padding of the last block is never taken for frames;
(b) more than 255 points and channels: LABELS, LABELS2… (and SCALE2, OFFSET2…) in order;
(c) ANALOG:FORMAT = UNSIGNED: samples and offsets read as uint16;
(d) one recording in the six processor × storage combinations, and the c3d.org sample01 /
    sample08 files, which are one trial stored in each of those ways;
(e) DEC (VAX F) float parameters: zero, negative and tiny values exactly.

Expected values are the arrays given to the writers, or arithmetic from the format notes
(docs/format.md) written beside each test.
"""

from __future__ import annotations

import io
import struct
import warnings
from pathlib import Path

import c3d
import ezc3d
import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.parameter import CHAR
from c3dxr._records.reader import C3DFile
from tests.support.corpus import CORPUS, corpus_rows
from tests.support.peers import decode_pyc3d
from tests.support.synthetic import c3d_bytes

LONG = 70010  # frames: more than 65535, and (see below) the last block holds zero padding
PROCESSORS = ("intel", "dec", "mips")
COMBINATIONS = [(p, s) for p in PROCESSORS for s in ("int", "float")]
ENDIAN = {"intel": "<", "dec": "<", "mips": ">"}


def _open(tmp_path: Path, data: bytes, name: str = "generated.c3d", errors: str = "raise") -> xr.Dataset:
    """Write bytes to a file and open it; errors="raise" because these files must be clean."""
    path = tmp_path / name
    path.write_bytes(data)
    return c3dxr.open_dataset(path, errors=errors)


def _data_offset(data: bytes, processor: str = "intel") -> int:
    """Byte offset of the data section from header word 9 (docs/format.md §3), read by hand."""
    (block,) = struct.unpack(ENDIAN[processor] + "H", data[16:18])
    return (block - 1) * 512


def _phantom_frames(size: int, data_offset: int, frame_bytes: int, frames: int) -> int:
    """Whole frames of padding after the last real frame: they read as frames of zeros."""
    return (size - data_offset) // frame_bytes - frames


def _recording(rng: np.random.Generator, frames: int, points: int, scale: float = 1000.0) -> np.ndarray:
    xyz = rng.uniform(-scale, scale, (frames, points, 3))
    xyz[rng.random((frames, points)) < 0.1] = np.nan  # some invalid points
    return xyz


# -- (a) more than 65535 frames --------------------------------------------------------------


def test_long_file_written_by_pyc3d(tmp_path: Path) -> None:
    # py-c3d's Writer stores POINT:FRAMES = 65535, POINT:LONG_FRAMES = n (float) and the TRIAL
    # fields (docs/format.md §9, "what the peers emit").  2 float points + 1 float channel = 36 bytes a
    # frame (docs/format.md §6.1), so the padding of the last block can hold whole frames of zeros.
    rng = np.random.default_rng(1)
    points = np.zeros((LONG, 2, 5), np.float32)
    points[..., :3] = rng.uniform(-500, 500, (LONG, 2, 3))
    points[..., 3] = 2.0  # residual in units of |POINT:SCALE| = 1
    points[..., 4] = 5  # camera mask
    analog = rng.uniform(-5, 5, (LONG, 1, 1)).astype(np.float32)  # (frame, channel, sample)
    writer = c3d.Writer(point_rate=200.0, analog_rate=200.0, point_scale=-1.0)
    writer.set_point_labels(["A", "B"])
    writer.set_analog_labels(["X"])
    writer.set_analog_scales([1.0])
    writer.set_analog_offsets([0])
    writer.add_frames([(points[i], analog[i]) for i in range(LONG)])
    handle = io.BytesIO()
    writer.write(handle)
    data = handle.getvalue()
    assert _phantom_frames(len(data), _data_offset(data), 36, LONG) >= 1

    ds = _open(tmp_path, data)
    assert ds.sizes["frame"] == LONG
    assert ds.frame.values[0] == 1 and ds.frame.values[-1] == LONG
    np.testing.assert_array_equal(ds.points.values, points[..., :3])
    np.testing.assert_array_equal(ds.residuals.values, 2.0)
    np.testing.assert_array_equal(ds.camera_masks.values, 5)
    np.testing.assert_array_equal(ds.analogs.values[:, 0, 0], analog[:, 0, 0])


def test_long_file_written_by_ezc3d(tmp_path: Path) -> None:
    # ezc3d writes POINT:FRAMES = 0xFFFF with neither LONG_FRAMES nor TRIAL and reads to the end
    # of the file (docs/format.md §8, ezc3d #303/#308): the reader must drop the zero frames of padding.
    rng = np.random.default_rng(2)
    xyz = rng.uniform(-500, 500, (3, 2, LONG))
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [200]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B"]
    c["data"]["points"] = np.concatenate([xyz, np.ones((1, 2, LONG))])
    path = tmp_path / "ezc3d_long.c3d"
    c.write(str(path))
    data = path.read_bytes()
    assert _phantom_frames(len(data), _data_offset(data), 32, LONG) >= 1  # 2 float points

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)  # ezc3d's empty ANALOG:BITS, etc.
        ds = c3dxr.open_dataset(path)
    assert ds.sizes["frame"] == LONG
    expected = xyz.transpose(2, 1, 0).astype(np.float32)  # ezc3d is (axis, point, frame)
    np.testing.assert_array_equal(ds.points.values, expected)


@pytest.mark.parametrize(
    ("variant", "extra", "first_frame"),
    [
        ("long_frames", {}, 1),  # FRAMES 65535, LONG_FRAMES and TRIAL (docs/format.md §9.7)
        ("trial_only", {"POINT:LONG_FRAMES": None}, 7),  # TRIAL end - start + 1 (docs/format.md §7.1.1 step 3)
        # FRAMES 65535 alone: read to the end of the file, less the padding
        (
            "to_end_of_file",
            {"POINT:LONG_FRAMES": None, "TRIAL:ACTUAL_START_FIELD": None, "TRIAL:ACTUAL_END_FIELD": None},
            1,
        ),
    ],
)
@pytest.mark.parametrize("processor", PROCESSORS)
def test_long_file_synthetic(tmp_path: Path, processor: str, variant: str, extra: dict, first_frame: int) -> None:
    rng = np.random.default_rng(3)
    xyz = _recording(rng, LONG, 1)
    # One integer point = 8 bytes a frame; every real frame has a non-zero residual word.
    data = c3d_bytes(xyz, processor=processor, storage="int", first_frame=first_frame, extra=extra)
    assert _phantom_frames(len(data), _data_offset(data, processor), 8, LONG) >= 1
    ds = _open(tmp_path, data)
    assert ds.sizes["frame"] == LONG
    assert ds.frame.values[0] == first_frame and ds.frame.values[-1] == first_frame + LONG - 1
    scale = 1000.0 / 32000  # synthetic.py's integer scale: max |coordinate| / 32000 (docs/format.md §9.3)
    np.testing.assert_allclose(ds.points.values, xyz, atol=scale, equal_nan=True)


@pytest.mark.parametrize(("first_frame", "frames"), [(60000, 10000), (100000, 10)])
def test_frame_numbers_past_65535(tmp_path: Path, first_frame: int, frames: int) -> None:
    # Fewer than 65535 frames whose numbers go past 65535: header word 5 (and word 4) clip at
    # 65535, TRIAL holds the real range (docs/format.md §3 notes), POINT:FRAMES the count.  That the
    # header range then disagrees with POINT:FRAMES is no quirk (errors="raise" must accept it).
    xyz = _recording(np.random.default_rng(9), frames, 2)
    data = c3d_bytes(xyz, first_frame=first_frame)
    ds = _open(tmp_path, data)
    np.testing.assert_array_equal(ds.frame.values, np.arange(first_frame, first_frame + frames))
    np.testing.assert_allclose(ds.points.values, xyz, rtol=1e-6, equal_nan=True)


@pytest.mark.parametrize("storage", ["int", "float"])
def test_padding_is_not_counted_as_frames(tmp_path: Path, storage: str) -> None:
    # A declared frame count is kept even when the zero padding of the last block could hold
    # more whole frames: 1000 frames of one point are 8000 (int) or 16000 (float) bytes, leaving
    # 192 or 384 bytes of padding = 24 phantom frames.
    xyz = _recording(np.random.default_rng(4), 1000, 1)
    data = c3d_bytes(xyz, storage=storage)
    frame_bytes = 8 if storage == "int" else 16
    assert _phantom_frames(len(data), _data_offset(data), frame_bytes, 1000) == 24
    ds = _open(tmp_path, data)
    assert ds.sizes["frame"] == 1000


def test_exactly_65535_frames_without_long_frames(tmp_path: Path) -> None:
    # POINT:FRAMES = 65535 with no LONG_FRAMES nor TRIAL is a genuine 65535 (docs/format.md §7.1.1 step 3).
    xyz = _recording(np.random.default_rng(5), 65535, 1)
    extra = {"POINT:LONG_FRAMES": None, "TRIAL:ACTUAL_START_FIELD": None, "TRIAL:ACTUAL_END_FIELD": None}
    data = c3d_bytes(xyz, storage="int", extra=extra)
    assert _phantom_frames(len(data), _data_offset(data), 8, 65535) >= 1
    assert _open(tmp_path, data).sizes["frame"] == 65535


# -- (b) more than 255 points or channels ----------------------------------------------------


def test_many_points_and_channels_written_by_ezc3d(tmp_path: Path) -> None:
    n_points, n_channels, n_frames, n_sub = 300, 260, 3, 2
    rng = np.random.default_rng(6)
    point_labels = [f"M{i:03d}" for i in range(n_points)]
    channel_labels = [f"CH{i:03d}" for i in range(n_channels)]
    xyz = rng.uniform(-1000, 1000, (3, n_points, n_frames))
    analogs = rng.uniform(-10, 10, (1, n_channels, n_frames * n_sub))
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = point_labels
    c["parameters"]["ANALOG"]["RATE"]["value"] = [100 * n_sub]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = channel_labels
    c["data"]["points"] = np.concatenate([xyz, np.ones((1, n_points, n_frames))])
    c["data"]["analogs"] = analogs
    path = tmp_path / "ezc3d_many.c3d"
    c.write(str(path))

    with C3DFile.open(path) as f:  # ezc3d split the labels at 255 (docs/format.md §7.1)
        assert f.parameter("POINT", "LABELS").dims[1] == 255
        assert f.parameter("POINT", "LABELS2").dims[1] == n_points - 255
        assert f.parameter("ANALOG", "LABELS2").dims[1] == n_channels - 255
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        ds = c3dxr.open_dataset(path)
    assert list(ds.point.values) == point_labels
    assert list(ds.channel.values) == channel_labels
    np.testing.assert_array_equal(ds.points.values, xyz.transpose(2, 1, 0).astype(np.float32))
    # ezc3d's analogs are (1, channel, sample) with sample = frame * n_sub + subsample
    expected = analogs[0].T.reshape(n_frames, n_sub, n_channels).astype(np.float32)
    np.testing.assert_array_equal(ds.analogs.values, expected)


@pytest.mark.parametrize("processor", PROCESSORS)
def test_many_points_and_channels_synthetic(tmp_path: Path, processor: str) -> None:
    n_points, n_channels, n_frames = 520, 300, 4  # LABELS, LABELS2 and LABELS3 for the points
    rng = np.random.default_rng(7)
    point_labels = [f"M{i}" for i in range(n_points)]  # lengths 2-4: each piece has its own width
    channel_labels = [f"CHANNEL_{i}" for i in range(n_channels)]
    scales = (np.arange(n_channels) + 1) / 1000  # distinct per channel: a shifted SCALE2 shows
    offsets = np.arange(n_channels) - 150
    analogs = rng.uniform(-1, 1, (n_frames, 1, n_channels)) * scales * 1000
    xyz = _recording(rng, n_frames, n_points)
    data = c3d_bytes(
        xyz,
        analogs=analogs,
        point_labels=point_labels,
        channel_labels=channel_labels,
        processor=processor,
        storage="int",
        analog_scale=scales,
        analog_offset=offsets,
    )
    ds = _open(tmp_path, data)
    assert list(ds.point.values) == point_labels
    assert list(ds.channel.values) == channel_labels
    np.testing.assert_allclose(ds.channel_scale.values, scales, rtol=1e-7)
    np.testing.assert_array_equal(ds.channel_offset.values, offsets)
    # integer storage: within half a step of |POINT:SCALE| and of each channel's SCALE
    np.testing.assert_allclose(ds.points.values, xyz, atol=1000 / 32000 / 2 * 1.0001, equal_nan=True)
    assert np.all(np.abs(ds.analogs.values - analogs) <= scales / 2 * 1.0001)


# -- (c) unsigned analogs --------------------------------------------------------------------

STORED = np.array(  # uint16 samples as stored, (frame, subsample, channel)
    [
        [[0, 40000, 65535], [32768, 65535, 1]],
        [[65535, 0, 40000], [1, 39999, 0]],
    ]
)
OFFSETS = np.array([32768, 40000, 0])  # > 32767: only meaningful read as uint16 (docs/format.md §6.4)
SCALES = np.array([0.01, 0.5, 2.0])
GEN_SCALE = 0.5


@pytest.mark.parametrize("processor", PROCESSORS)
def test_unsigned_analogs(tmp_path: Path, processor: str) -> None:
    # real = (stored - OFFSET) * SCALE * GEN_SCALE with stored and OFFSET read as uint16
    expected = (STORED - OFFSETS) * SCALES * GEN_SCALE
    assert expected[0, 0, 0] == -163.84 and expected[0, 0, 1] == 0.0 and expected[0, 0, 2] == 65535.0
    xyz = np.zeros((2, 1, 3))
    data = c3d_bytes(
        xyz,
        analogs=expected,
        processor=processor,
        storage="int",
        analog_scale=SCALES,
        analog_offset=OFFSETS,
        gen_scale=GEN_SCALE,
        unsigned=True,
    )
    # The file holds exactly these uint16 words (read by hand: one int point, 8 bytes, then
    # 2 x 3 samples per frame, docs/format.md §6.1).
    e = ENDIAN[processor]
    frame = np.dtype([("point", e + "i2", (4,)), ("analog", e + "u2", (2, 3))])
    raw = np.frombuffer(data, frame, count=2, offset=_data_offset(data, processor))
    np.testing.assert_array_equal(raw["analog"], STORED)

    with C3DFile(data, errors="raise") as f:
        assert f.data.layout.unsigned_analogs
        np.testing.assert_array_equal(f.parameter("ANALOG", "OFFSET").value.view(np.uint16), OFFSETS)
    ds = _open(tmp_path, data)
    np.testing.assert_allclose(ds.analogs.values, expected, rtol=1e-6)
    np.testing.assert_array_equal(ds.channel_offset.values, OFFSETS)

    # py-c3d honours FORMAT = UNSIGNED too (docs/format.md §6.4)
    peer = decode_pyc3d(tmp_path / "generated.c3d")
    np.testing.assert_allclose(peer.analogs, expected, rtol=1e-6)


def test_signed_analogs_read_the_same_bits_as_negative(tmp_path: Path) -> None:
    # The same words without FORMAT = UNSIGNED: 40000 is the int16 -25536 (40000 - 65536).
    stored = np.array([[[-25536, 1000]]])
    offsets = np.array([-25536, 0])
    expected = (stored - offsets) * 0.25
    data = c3d_bytes(
        np.zeros((1, 0, 3)), analogs=expected, storage="int", analog_scale=[0.25, 0.25], analog_offset=offsets
    )
    raw = np.frombuffer(data, "<i2", count=2, offset=_data_offset(data))
    np.testing.assert_array_equal(raw, [-25536, 1000])
    np.testing.assert_allclose(_open(tmp_path, data).analogs.values, expected)


# -- (d) one recording in every processor × storage ------------------------------------------


def _six_files() -> tuple[dict[tuple[str, str], bytes], dict[str, np.ndarray], float]:
    rng = np.random.default_rng(8)
    n_frames, n_points, n_sub, n_channels = 20, 5, 3, 4
    xyz = _recording(rng, n_frames, n_points)
    scale = 0.05  # POINT:SCALE magnitude for both storages (residuals are in its units)
    residuals = np.where(np.isnan(xyz).any(-1), np.nan, rng.integers(1, 200, (n_frames, n_points)) * scale)
    masks = np.where(np.isnan(xyz).any(-1), 0, rng.integers(0, 128, (n_frames, n_points))).astype(np.uint8)
    analog_scale = np.array([0.001, 0.01, 0.1, 1.0])
    analogs = rng.uniform(-1000, 1000, (n_frames, n_sub, n_channels)) * analog_scale
    record = {
        "points": xyz,
        "residuals": residuals,
        "camera_masks": masks,
        "analogs": analogs,
        "analog_scale": analog_scale,
    }
    files = {
        (p, s): c3d_bytes(
            xyz,
            residuals=residuals,
            camera_masks=masks,
            analogs=analogs,
            processor=p,
            storage=s,
            point_scale=scale,
            analog_scale=analog_scale,
            analog_offset=[3, -2, 0, 100],
            gen_scale=2.0,
            first_frame=11,
        )
        for p, s in COMBINATIONS
    }
    return files, record, scale


def test_six_combinations_decode_equal(tmp_path: Path) -> None:
    files, record, scale = _six_files()
    decoded = {key: _open(tmp_path, data, f"{key[0]}-{key[1]}.c3d") for key, data in files.items()}
    step = scale  # integer coordinates are round(value / |SCALE|): within step / 2 (docs/format.md §6.2)
    analog_step = record["analog_scale"] * 2.0  # SCALE * GEN_SCALE per channel
    for (processor, storage), ds in decoded.items():
        assert ds.attrs["c3d_processor"] == processor
        same_storage = decoded[("intel", storage)]
        for name in ("points", "residuals", "camera_masks", "analogs"):
            # the same storage in another byte order / float format is the same numbers
            np.testing.assert_array_equal(ds[name].values, same_storage[name].values, err_msg=f"{processor} {name}")
        np.testing.assert_array_equal(ds.frame.values, np.arange(11, 31))
        # both storages against the recording: float32 for float storage, a half step for int
        invalid = np.isnan(record["points"]).any(-1)
        np.testing.assert_array_equal(np.isnan(ds.points.values).any(-1), invalid)
        tolerance = step / 2 * 1.0001 if storage == "int" else 1e-4
        np.testing.assert_allclose(ds.points.values, record["points"], atol=tolerance, equal_nan=True)
        np.testing.assert_allclose(ds.residuals.values, record["residuals"], rtol=1e-6, equal_nan=True)
        np.testing.assert_array_equal(ds.camera_masks.values, record["camera_masks"])
        analog_tolerance = analog_step / 2 * 1.0001 if storage == "int" else 1e-6 * np.abs(record["analogs"]).max()
        assert np.all(np.abs(ds.analogs.values - record["analogs"]) <= analog_tolerance)
    # int against float: the quantisation step bounds the difference
    for processor in PROCESSORS:
        a, b = decoded[(processor, "int")], decoded[(processor, "float")]
        assert np.nanmax(np.abs(a.points.values - b.points.values)) <= step / 2 * 1.0001 + 1e-4


@pytest.mark.parametrize(("processor", "storage"), COMBINATIONS)
def test_six_combinations_match_pyc3d(tmp_path: Path, processor: str, storage: str) -> None:
    files, _, _ = _six_files()
    ds = _open(tmp_path, files[(processor, storage)])
    peer = decode_pyc3d(tmp_path / "generated.c3d")  # py-c3d reads all three processor types
    np.testing.assert_allclose(ds.points.values, peer.points, rtol=1e-6, equal_nan=True)
    np.testing.assert_allclose(ds.residuals.values, peer.residuals, rtol=1e-6, equal_nan=True)
    np.testing.assert_array_equal(ds.camera_masks.values, peer.camera_masks)
    np.testing.assert_allclose(ds.analogs.values, peer.analogs, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(ds.frame.values, peer.frames)


SAMPLE01 = ["pi", "vi", "si", "pr", "vr", "sr"]  # p = PC (Intel), v = VAX (DEC), s = SGI (MIPS);
#                                                    i = integer, r = real (float) storage
SAMPLE08 = ["TESTAPI", "TESTBPI", "TESTCPI", "TESTDPI"]


def _corpus(relative: str) -> Path:
    if not any(row["file"] == relative for row in corpus_rows()):
        pytest.skip(f"corpus file {relative} not available")
    return CORPUS / relative


def _load(path: Path) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(path)


def test_sample01_six_files_decode_equal() -> None:
    files = {k: _load(_corpus(f"c3d.org/sample01/Eb015{k}.c3d")) for k in SAMPLE01}
    ref = files["pi"]
    with C3DFile.open(_corpus("c3d.org/sample01/Eb015pi.c3d")) as f:
        scale = abs(f.real("POINT", "SCALE"))  # 0.0833… (1/12): the integer coordinate step
        used = f.count("ANALOG", "USED")  # ANALOG:SCALE holds more entries than used channels
        channel_step = np.abs(f.numbers("ANALOG", "SCALE")[:used] * f.real("ANALOG", "GEN_SCALE"))
    for key, ds in files.items():
        # Same processor-independent numbers within a storage: pi = vi = si and pr = vr = sr.
        same = files["p" + key[1]]
        for name in ("points", "residuals", "camera_masks", "analogs"):
            np.testing.assert_array_equal(ds[name].values, same[name].values, err_msg=f"{key} {name}")
        # Integer against real storage.  The real files hold the integer trial converted to
        # floats, so a coordinate can differ by at most half an integer step |POINT:SCALE| / 2
        # (a writer rounds value / scale to the nearest integer, docs/format.md §6.2 / §9.9), and an
        # analog sample by half a step SCALE * GEN_SCALE of its channel.  (In these files the
        # decoded values turn out identical; the bound is what the format promises.)
        np.testing.assert_array_equal(np.isnan(ds.points.values), np.isnan(ref.points.values))
        assert np.nanmax(np.abs(ds.points.values - ref.points.values)) <= scale / 2
        assert np.nanmax(np.abs(ds.residuals.values - ref.residuals.values)) <= scale / 2
        np.testing.assert_array_equal(ds.camera_masks.values, ref.camera_masks.values)
        assert np.all(np.abs(ds.analogs.values - ref.analogs.values) <= channel_step / 2)
        assert list(ds.point.values) == list(ref.point.values)
        assert list(ds.channel.values) == list(ref.channel.values)
        assert ds.attrs["c3d_storage"] == ("integer" if key[1] == "i" else "float")


def test_sample08_files_decode_equal_to_eb015pi() -> None:
    # Sample08 is Eb015pi with the sections moved: TESTBPI puts the parameters at block 11 and
    # the data at block 20, TESTCPI has foreign blocks between parameters and data, TESTDPI
    # puts the parameters at block 7 (docs/format.md §2).  Located through the pointers, the parameters
    # and frames are those of Eb015pi, except POINT:DATA_START, which follows the data.
    ref_path = _corpus("c3d.org/sample01/Eb015pi.c3d")
    ref = _load(ref_path)
    ref_params = _parameter_values(ref_path)
    for name in SAMPLE08:
        path = _corpus(f"c3d.org/sample08/{name}.c3d")
        ds = _load(path)
        for var in ("points", "residuals", "camera_masks", "analogs"):
            np.testing.assert_array_equal(ds[var].values, ref[var].values, err_msg=f"{name} {var}")
        np.testing.assert_array_equal(ds.frame.values, ref.frame.values)
        params = _parameter_values(path)
        assert params.keys() == ref_params.keys()
        differ = {k for k in params if params[k] != ref_params[k]}
        assert differ <= {("POINT", "DATA_START")}, name
        with C3DFile.open(path) as f:
            assert f.data.data_offset == (f.count("POINT", "DATA_START") - 1) * 512


def _parameter_values(path: Path) -> dict[tuple[str, str], tuple]:
    with C3DFile.open(path) as f:
        groups = {g.id: g.name for g in f.parameters.groups()}
        out = {}
        for p in f.parameters.parameters():
            value = [bytes(v) for v in p.value.ravel()] if p.type == CHAR else p.value.ravel().tolist()
            out[(groups[p.group_id], p.name)] = (p.type, p.dims, value)
        return out


# -- (e) DEC float parameters ----------------------------------------------------------------

DEC_VALUES = {  # value: its VAX F bytes, by hand from docs/format.md §4.1
    # 0 is the all-zero word (e = 0, sign clear)
    0.0: "00 00 00 00",
    # -2.5 = -(1 + 2**21 / 2**23) * 2**(130 - 129): w0 = 0x8000 | 130 << 7 | 0x20 = 0xC120
    -2.5: "20 C1 00 00",
    # 2**-128 = 2**(1 - 129), e = 1, f = 0: w0 = 1 << 7 = 0x0080 (a float32 subnormal, exact)
    2.0**-128: "80 00 00 00",
    # -3 * 2**-129 = -(1 + 2**22 / 2**23) * 2**-128: e = 1, w0 = 0x8000 | 0x80 | 0x40 = 0x80C0
    -3 * 2.0**-129: "C0 80 00 00",
    # 1e30: any large normal value (exact float32 value of 1e30)
    float(np.float32(1e30)): None,
}


def test_dec_float_parameters_decode_exactly(tmp_path: Path) -> None:
    values = np.array(list(DEC_VALUES), np.float32)
    extra = {"TEST:SCALAR_ZERO": np.float32(0.0), "TEST:SCALAR_NEG": np.float32(-2.5), "TEST:VALUES": values}
    data = c3d_bytes(np.zeros((2, 1, 3)), processor="dec", extra=extra)
    for value, hexbytes in DEC_VALUES.items():
        if hexbytes is not None:
            assert bytes.fromhex(hexbytes) in data, value
    with C3DFile(data, errors="raise") as f:
        assert f.processor.name == "dec"
        got = f.parameter("TEST", "VALUES").value
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got.view(np.uint32), values.view(np.uint32))
        assert f.real("TEST", "SCALAR_ZERO") == 0.0  # py-c3d's scalar helper gives -1.7e38 here
        assert f.real("TEST", "SCALAR_NEG") == -2.5
        assert f.real("POINT", "SCALE") == -1.0 and f.header.scale == -1.0
        assert f.real("POINT", "RATE") == 100.0 and f.header.frame_rate == 100.0
    assert data[12:16] == bytes.fromhex("80 C0 00 00")  # header scale -1.0 in VAX F (docs/format.md §4.1)
    ds = _open(tmp_path, data)
    np.testing.assert_array_equal(ds.attrs["TEST:VALUES"], values)


def test_dec_corpus_parameters_equal_intel() -> None:
    # Eb015vi / vr are Eb015pi / pr written by a VAX: every float parameter (POINT:SCALE and
    # RATE, ANALOG:SCALE and GEN_SCALE, force plate corners, …) is the same number.
    for storage in "ir":
        dec = _parameter_values(_corpus(f"c3d.org/sample01/Eb015v{storage}.c3d"))
        intel = _parameter_values(_corpus(f"c3d.org/sample01/Eb015p{storage}.c3d"))
        assert dec == intel
