"""The compiled frame codec (c3dxr/_records/_framecodec.c) gives, bit for bit, what frames.py's numpy code
gives: on every corpus file's frames, and on generated words of every processor type and
storage, with the values that take the edge branches (non-finite coordinates, residual words
of -0.5, 32767.5, 65535, 2**31 and beyond, VAX reserved operands and tiny exponents, hostile
scales), point counts that leave the four-at-a-time loops a remainder, and strided views.

The numpy code is the reference: it is what every other test checked against the peers when
it was the only decoder, and it stays the fallback where the codec is not built.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from c3dxr._records import frames as data
from c3dxr._records.frames import (
    FrameLayout,
    camera_masks_from_words,
    decode_analogs,
    decode_coordinates,
    point_words,
    residuals_from_words,
)
from c3dxr._records.processor import PROCESSORS
from c3dxr._records.reader import C3DFile
from tests.support.corpus import corpus_params, corpus_path

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
COMPILED = data.framecodec


def test_the_codec_is_built():
    """The install builds the codec (a C compiler is part of the documented setup); set
    C3DXR_NO_FRAMECODEC=1 to run the suite where it cannot be built."""
    if os.environ.get("C3DXR_NO_FRAMECODEC") == "1":
        pytest.skip("C3DXR_NO_FRAMECODEC=1: the numpy code decodes")
    assert COMPILED is not None, "c3dxr._framecodec was not built (is a C compiler installed?)"


needs_codec = pytest.mark.skipif(COMPILED is None, reason="c3dxr._framecodec is not built")


def bits(a: np.ndarray) -> np.ndarray:
    """The array's bytes, so that NaNs compare by their bit patterns too."""
    a = np.ascontiguousarray(a)
    return a.view(np.uint8)


def decode_all(records: np.ndarray, analogs: np.ndarray | None, layout: FrameLayout, scale: float, analog_args=None):
    words = np.empty(records.shape[:-1], np.int16)
    xyz = decode_coordinates(records, layout, scale, words=words)
    out = {
        "words": point_words(records, layout, scale),
        "coordinate words": words,
        "xyz": xyz,
        "residuals": residuals_from_words(words, scale),
        "masks": camera_masks_from_words(words),
    }
    if analogs is not None:
        out["analogs"] = decode_analogs(analogs, layout, *analog_args)
    return out


def both_ways(monkeypatch, *args):
    compiled = decode_all(*args)
    with monkeypatch.context() as m:
        m.setattr(data, "framecodec", None)
        reference = decode_all(*args)
    for name, want in reference.items():
        got = compiled[name]
        assert got.dtype == want.dtype and got.shape == want.shape, name
        np.testing.assert_array_equal(bits(got), bits(want), err_msg=name)
    return compiled


@needs_codec
@pytest.mark.parametrize("row", corpus_params())
def test_corpus_frames_decode_alike(row, monkeypatch):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        f = C3DFile.open(corpus_path(row))
    d = f.data
    frames = f.raw_frames()
    analog_args = (d.analog_scale, d.analog_offset, d.gen_scale)
    both_ways(monkeypatch, frames["points"], frames["analogs"], d.layout, d.scale, analog_args)
    # strided views: every other frame, a point range that leaves a remainder, one channel range
    if d.layout.point_count > 1 and d.frame_count > 1:
        records = frames["points"][::2, 1:]
        both_ways(monkeypatch, records, None, d.layout, d.scale)
    if d.layout.channel_count > 1:
        part = slice(1, None, 2)
        args = (d.analog_scale[part], d.analog_offset[part], d.gen_scale)
        both_ways(monkeypatch, frames["points"][:0], frames["analogs"][:, :, part], d.layout, d.scale, args)


# -- generated words -------------------------------------------------------------------------

EDGE_FLOATS = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    -0.5,
    -1.5,
    0.5,
    255.0,
    256.0,
    32767.0,
    32767.5,
    32768.0,
    65535.0,
    65536.0,
    65536.5,
    2.0**31 - 128,
    2.0**31,
    3e9,
    1e38,
    -1e38,
    3.4e38,
    float("inf"),
    float("-inf"),
    float("nan"),
    1e-40,
    -1e-45,
    12345.678,
]
VAX_WORDS = [
    0x00000000,
    0x00008000,
    0x00008001,
    0x00000080,
    0x00000100,
    0x00010080,
    0xFFFF7FFF,
    0xFFFFFFFF,
    0x0000C080,
    0x000040C0,
    0x12344200,
]  # zero, reserved operands, exponents 1-2, extremes, values


@st.composite
def point_case(draw):
    processor = draw(st.sampled_from(list(PROCESSORS.values())))
    is_float = draw(st.booleans())
    frames, points = draw(st.integers(0, 5)), draw(st.integers(0, 11))
    layout = FrameLayout(processor, is_float, points, 1, 1)
    dtype = layout.dtype["points"].base
    n = frames * points * 4
    if is_float and processor.name == "dec":
        pool = st.one_of(st.sampled_from(VAX_WORDS), st.integers(0, 2**32 - 1))
        values = np.array(draw(st.lists(pool, min_size=n, max_size=n)), dtype=np.uint32).astype(dtype)
    elif is_float:
        pool = st.one_of(st.sampled_from(EDGE_FLOATS), st.floats(width=32, allow_nan=True))
        values = np.array(draw(st.lists(pool, min_size=n, max_size=n)), dtype=np.float32).astype(dtype)
    else:
        pool = st.one_of(st.sampled_from([-32768, -1, 0, 1, 255, 256, 32767]), st.integers(-32768, 32767))
        values = np.array(draw(st.lists(pool, min_size=n, max_size=n)), dtype=np.int16).astype(dtype)
    records = values.reshape(frames, points, 4)
    scale = draw(st.sampled_from([1.0, 0.1, -0.01, 1e-30, 1e30, 3e34, 0.0, float("nan"), float("inf")]))
    if draw(st.booleans()) and frames > 1:  # a strided view: every other frame
        records = records[::2]
    return records, layout, scale


@needs_codec
@SETTINGS
@given(point_case())
def test_generated_points_decode_alike(case):
    records, layout, scale = case
    with pytest.MonkeyPatch.context() as monkeypatch, np.errstate(all="ignore"):
        both_ways(monkeypatch, records, None, layout, scale)


@st.composite
def analog_case(draw):
    processor = draw(st.sampled_from(list(PROCESSORS.values())))
    is_float, unsigned = draw(st.booleans()), draw(st.booleans())
    frames, subsamples, channels = draw(st.integers(0, 4)), draw(st.integers(1, 3)), draw(st.integers(1, 9))
    layout = FrameLayout(processor, is_float, 0, subsamples, channels, unsigned_analogs=unsigned)
    dtype = layout.dtype["analogs"].base
    n = frames * subsamples * channels
    if is_float and processor.name == "dec":
        raw = draw(st.lists(st.one_of(st.sampled_from(VAX_WORDS), st.integers(0, 2**32 - 1)), min_size=n, max_size=n))
        values = np.array(raw, dtype=np.uint32)
    elif is_float:
        raw = draw(st.lists(st.one_of(st.sampled_from(EDGE_FLOATS), st.floats(width=32)), min_size=n, max_size=n))
        values = np.array(raw, dtype=np.float32)
    else:
        raw = draw(st.lists(st.integers(0, 65535), min_size=n, max_size=n))
        values = np.array(raw, dtype=np.uint16).view(np.int16)
    unsigned16 = dtype.kind == "u" and dtype.itemsize == 2
    samples = (values.view(np.uint16) if unsigned16 else values).astype(dtype)
    samples = samples.reshape(frames, subsamples, channels)
    factors = st.sampled_from([1.0, 0.5, -2.0, 1e-6, 0.0, 1e38])
    scale = np.array(draw(st.lists(factors, min_size=channels, max_size=channels)))
    offset = np.array(draw(st.lists(st.sampled_from([0, 0, 2048, -32768, 1.5]), min_size=channels, max_size=channels)))
    gen_scale = draw(st.sampled_from([1.0, 0.25, 3.0]))
    if draw(st.booleans()) and channels > 1:  # a strided view of the channels
        samples, scale, offset = samples[:, :, ::2], scale[::2], offset[::2]
    return samples, layout, (scale, offset, gen_scale)


@needs_codec
@SETTINGS
@given(analog_case())
def test_generated_analogs_decode_alike(case):
    samples, layout, args = case
    with pytest.MonkeyPatch.context() as monkeypatch, np.errstate(all="ignore"):
        empty = np.zeros((samples.shape[0], 0, 4), dtype=layout.dtype["points"].base)
        both_ways(monkeypatch, empty, samples, layout, 1.0, args)


@needs_codec
def test_codec_refuses_mismatched_buffers():
    """Wrong output sizes and kinds are a ValueError from the codec, never a write out of bounds."""
    from c3dxr._records import _framecodec as codec

    records = np.zeros((3, 5, 4), np.float32)
    with pytest.raises(ValueError, match="words"):
        codec.point_words(records, codec.KIND_IEEE, False, 1.0, np.empty(14, np.int16))
    with pytest.raises(ValueError, match="xyz"):
        codec.point_coordinates(records, codec.KIND_IEEE, False, 1.0, np.empty(15, np.int16), np.empty(44, np.float32))
    with pytest.raises(ValueError, match="kind"):
        codec.point_words(records, 7, False, 1.0, np.empty(15, np.int16))
    with pytest.raises(ValueError, match="4 words"):
        codec.point_words(np.zeros((3, 5, 3), np.float32), codec.KIND_IEEE, False, 1.0, np.empty(15, np.int16))
    with pytest.raises(ValueError, match="out"):
        codec.decode_analogs(
            np.zeros((2, 1, 3), np.int16),
            codec.KIND_INT16,
            False,
            np.zeros(3, np.float32),
            np.ones(3, np.float32),
            np.empty(5, np.float32),
        )


@needs_codec
@pytest.mark.parametrize(
    "argument, value",
    [
        ("offset", np.zeros(2, np.float32)),  # one channel short
        ("factor", np.ones(4, np.float32)),  # one channel too many
        ("offset", None),
        ("factor", None),
        ("out", None),
        ("offset", np.zeros(3, np.float64)),  # 8-byte items
    ],
)
def test_decode_analogs_refuses_bad_arguments(argument, value):
    """A missing or misfitting offset, factor or out is a ValueError naming it: the error path
    releases only the buffers it got (it used to release uninitialised ones, and crash)."""
    from c3dxr._records import _framecodec as codec

    arguments = {"offset": np.zeros(3, np.float32), "factor": np.ones(3, np.float32), "out": np.empty(6, np.float32)}
    arguments[argument] = value
    with pytest.raises(ValueError, match=argument if value is not None else "required"):
        codec.decode_analogs(
            np.zeros((2, 1, 3), np.int16),
            codec.KIND_INT16,
            False,
            arguments["offset"],
            arguments["factor"],
            arguments["out"],
        )


@needs_codec
@pytest.mark.parametrize("processor", sorted(PROCESSORS))
@pytest.mark.parametrize("is_float", [False, True])
@pytest.mark.parametrize("lead", [1, 3])
def test_unaligned_frames_decode_alike(processor, is_float, lead, monkeypatch):
    """Frames that start an odd number of bytes into the buffer (a DATA_START block followed by
    odd-sized frames, or a file with odd leading bytes) leave every word unaligned: the codec
    reads them as it reads aligned ones (run under UBSan in CI, which reports misaligned loads)."""
    layout = FrameLayout(PROCESSORS[processor], is_float, 5, 2, 9)
    rng = np.random.default_rng(lead)
    frames = np.zeros(7, layout.dtype)
    if is_float and processor == "dec":
        frames["points"] = layout.processor.encode_float(rng.normal(0, 100, frames["points"].shape))
        frames["analogs"] = layout.processor.encode_float(rng.normal(0, 100, frames["analogs"].shape))
    else:
        frames["points"] = rng.integers(-300, 300, frames["points"].shape)
        frames["analogs"] = rng.integers(-3000, 3000, frames["analogs"].shape)
    buffer = bytes(lead) + frames.tobytes()
    unaligned = np.frombuffer(buffer, layout.dtype, offset=lead)
    assert unaligned["analogs"].ctypes.data % 2 == 1  # the words really are unaligned
    args = (np.full(9, 0.5), np.arange(9.0), 1.0)
    both_ways(monkeypatch, unaligned["points"], unaligned["analogs"], layout, 0.1, args)


@pytest.mark.parametrize("processor", sorted(PROCESSORS))
@pytest.mark.parametrize("storage", ["float", "int"])
def test_numpy_fallback_loads_the_same_dataset(processor, storage, tmp_path, monkeypatch):
    """Without the codec a file opens and loads to the same Dataset (the suite otherwise runs
    with the codec, so this is where the whole numpy path is exercised)."""
    import c3dxr
    from tests.support.synthetic import c3d_bytes

    rng = np.random.default_rng(7)
    points = rng.normal(0, 500, (40, 6, 3))
    points[rng.random((40, 6)) < 0.2] = np.nan
    path = tmp_path / "t.c3d"
    path.write_bytes(c3d_bytes(points, analogs=rng.normal(0, 2, (40, 3, 5)), processor=processor, storage=storage))
    with c3dxr.open_dataset(path) as ds:
        compiled = ds.load()
    monkeypatch.setattr(data, "framecodec", None)
    with c3dxr.open_dataset(path) as ds:
        fallback = ds.load()
    xr_testing = pytest.importorskip("xarray.testing")
    xr_testing.assert_identical(compiled, fallback)
    assert np.isnan(fallback.points.values).any() and np.isfinite(fallback.points.values).any()


# -- encoding ----------------------------------------------------------------------------------


def encode_both(monkeypatch, points, layout, scale, analogs=None, analog_args=None):
    """encode_points / encode_analogs with the codec and with numpy: the same bytes, or the same
    ValueError message, for each."""
    from c3dxr._records.frames import encode_analogs, encode_points

    def run():
        """Each field's bytes, or its ValueError message: a misfit of one leaves the other checked."""
        frames = np.zeros(points.points.shape[0], layout.dtype)
        results = []
        for field, encode in (
            ("points", lambda out: encode_points(points, layout, scale, out=out)),
            ("analogs", lambda out: analogs is not None and encode_analogs(analogs, layout, *analog_args, out=out)),
        ):
            try:
                encode(frames[field])
                results.append(frames[field].tobytes())
            except ValueError as exc:
                results.append(str(exc))
        return results

    compiled = run()
    with monkeypatch.context() as m:
        m.setattr(data, "framecodec", None)
        reference = run()
    assert compiled == reference


@st.composite
def encode_case(draw):
    from c3dxr._records.frames import PointData

    processor = draw(st.sampled_from(list(PROCESSORS.values())))
    is_float = draw(st.booleans())
    # counts that reach the codec's four-points and eight-samples loops and leave remainders
    frames, points = draw(st.integers(0, 4)), draw(st.integers(0, 11))
    subsamples, channels = draw(st.integers(1, 2)), draw(st.integers(0, 19))
    unsigned = draw(st.booleans()) and not is_float
    layout = FrameLayout(processor, is_float, points, subsamples, channels, unsigned_analogs=unsigned)
    coordinate = st.one_of(st.sampled_from(EDGE_FLOATS), st.floats(-4000, 4000, width=32))
    xyz = np.array(draw(st.lists(coordinate, min_size=frames * points * 3, max_size=frames * points * 3)), np.float32)
    residual = st.one_of(st.sampled_from([0.0, -0.0, 0.5, 1.5, 2.5, 255.4, 300.0, -3.0]), st.floats(width=32))
    res = np.array(draw(st.lists(residual, min_size=frames * points, max_size=frames * points)), np.float32)
    masks = np.array(draw(st.lists(st.integers(0, 255), min_size=frames * points, max_size=frames * points)), np.uint8)
    point_data = PointData(xyz.reshape(frames, points, 3), res.reshape(frames, points), masks.reshape(frames, points))
    scale = draw(st.sampled_from([-1.0, -0.01, 0.1, 0.05, 1.0, 1e-30, 7.0]))
    n = frames * subsamples * channels
    if draw(st.booleans()):  # any values: many fall outside the stored range
        value = st.one_of(st.sampled_from(EDGE_FLOATS), st.floats(-40000, 70000, width=32))
        factors, offsets = [1.0, 0.5, 0.0, 1e-3, -2.0], [0, 0, 2048, 32768, -5]
    else:  # values that fit, NaN and half steps among them, so that whole rows get encoded
        value = st.one_of(st.sampled_from([np.nan, 0.5, -0.5, 1.5, 2.5, -0.0]), st.floats(-300, 300, width=32))
        factors, offsets = [1.0, 0.5, -2.0, 0.05], [32768] if unsigned else [0, 2048, -5]
    analogs = np.array(draw(st.lists(value, min_size=n, max_size=n)), np.float32).reshape(frames, subsamples, channels)
    analog_scale = np.array(draw(st.lists(st.sampled_from(factors), min_size=channels, max_size=channels)))
    offset = np.array(draw(st.lists(st.sampled_from(offsets), min_size=channels, max_size=channels)))
    gen_scale = draw(st.sampled_from([1.0, 0.25]))
    return point_data, layout, scale, analogs, (analog_scale, offset, gen_scale)


@needs_codec
@SETTINGS
@given(encode_case())
def test_generated_frames_encode_alike(case):
    points, layout, scale, analogs, analog_args = case
    with pytest.MonkeyPatch.context() as monkeypatch, np.errstate(all="ignore"):
        encode_both(monkeypatch, points, layout, scale, analogs, analog_args)


# stored values at the ends of the int16 range, then just past them (rounding half to even)
FITTING_ENDS = [-32768.0, -32768.5, -32767.5, 32767.0, 32767.4, 32766.5]
MISFITTING_ENDS = [-32768.6, -32769.0, 32767.5, 32768.0]


@needs_codec
@pytest.mark.parametrize("processor", ["intel", "mips"])  # both byte orders of int16 words
@pytest.mark.parametrize("unsigned", [False, True])
def test_analog_range_ends_encode_alike(processor, unsigned, monkeypatch):
    """Each end value in each position of a 19-channel row (the codec's eight-sample loop twice,
    then three left over): the same words, or the same refusal."""
    from c3dxr._records.frames import PointData

    layout = FrameLayout(PROCESSORS[processor], False, 0, 2, 19, unsigned_analogs=unsigned)
    offset = np.full(19, 32768.0 if unsigned else 0.0)  # stored = value + offset
    no_points = PointData(np.empty((1, 0, 3), np.float32), np.empty((1, 0), np.float32), np.empty((1, 0), np.uint8))
    for value in FITTING_ENDS + MISFITTING_ENDS:
        for position in range(2 * 19):
            samples = np.linspace(-100, 100, 2 * 19, dtype=np.float32)
            samples[position] = value
            args = (np.ones(19), offset, 1.0)
            encode_both(monkeypatch, no_points, layout, 1.0, samples.reshape(1, 2, 19), args)


@needs_codec
@pytest.mark.parametrize("processor", ["intel", "mips"])
def test_coordinate_range_ends_encode_alike(processor, monkeypatch):
    """Each end value as each coordinate of 7 points (the codec's four-point loop, then three
    left over), in a valid point and in one made invalid by a NaN coordinate."""
    from c3dxr._records.frames import PointData

    layout = FrameLayout(PROCESSORS[processor], False, 7, 1, 0)
    for value in FITTING_ENDS + MISFITTING_ENDS:
        for position in range(7 * 3):
            for invalid in (False, True):
                xyz = np.linspace(-1000, 1000, 7 * 3, dtype=np.float32)
                xyz[position] = value
                if invalid:  # the out-of-range coordinate of an invalid point is not stored
                    xyz[position - position % 3 + (position + 1) % 3] = np.nan
                points = PointData(xyz.reshape(1, 7, 3), np.full((1, 7), 2.5, np.float32), np.full((1, 7), 5, np.uint8))
                encode_both(monkeypatch, points, layout, 1.0)


@needs_codec
@pytest.mark.parametrize("row", corpus_params())
def test_corpus_datasets_encode_alike(row, monkeypatch):
    """A corpus file's decoded Dataset encodes to the same frames, in its own storage and in the
    other one (integer storage at the scale the writer would choose)."""
    from c3dxr._records.frames import PointData

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        f = C3DFile.open(corpus_path(row))
    d = f.data
    frames = f.raw_frames()
    words = np.empty(frames["points"].shape[:-1], np.int16)
    xyz = decode_coordinates(frames["points"], d.layout, d.scale, words=words)
    points = PointData(xyz, residuals_from_words(words, d.scale), camera_masks_from_words(words))
    analogs = decode_analogs(frames["analogs"], d.layout, d.analog_scale, d.analog_offset, d.gen_scale)
    args = (d.analog_scale, d.analog_offset, d.gen_scale)
    encode_both(monkeypatch, points, d.layout, d.scale, analogs, args)
    for processor in PROCESSORS.values():
        other = FrameLayout(
            processor, not d.layout.is_float, d.layout.point_count, d.layout.subsamples, d.layout.channel_count
        )
        largest = np.nanmax(np.abs(xyz[np.isfinite(xyz)]), initial=0.0)
        scale = -abs(d.scale) if other.is_float else max(float(largest) / 32000, 1e-6)
        with np.errstate(all="ignore"):
            encode_both(monkeypatch, points, other, scale, analogs, args)
