"""Bytes and records layer: the codecs run both ways (property tests and exact examples).

- VAX F floats (docs/format.md §4.1): its byte examples, zero, the reserved operand, the
  tiny exponents 1 and 2 that IEEE float32 only holds as subnormals, and a bit-exact round trip
  of every float32 in the VAX range.
- Header, parameter section and frames: records → bytes → records gives the records back for
  every processor type (and storage), and bytes → records → bytes gives the bytes back.
"""

from __future__ import annotations

import math
import struct
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from c3dxr import C3DError
from c3dxr._records.frames import FrameLayout, PointData, decode_analogs, decode_points, encode_analogs, encode_points
from c3dxr._records.header import BLOCK, EVENT_SLOTS, Header, decode_header, encode_header
from c3dxr._records.parameter import (
    BYTE,
    CHAR,
    FLOAT,
    INT,
    Group,
    Parameter,
    ParameterSection,
    decode_parameters,
    encode_parameters,
)
from c3dxr._records.processor import DEC, PROCESSORS, float_to_vax, vax_to_float

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ALL = list(PROCESSORS.values())
IDS = [p.name for p in ALL]


def vax_bytes(value: float) -> bytes:
    return float_to_vax(np.array([value])).astype("<u4").tobytes()


def from_vax_bytes(raw: bytes) -> float:
    return float(vax_to_float(np.frombuffer(raw, "<u4"))[0])


def reference_vax(raw: bytes) -> float:
    """The scalar decoder of docs/format.md §4.1, written out independently of c3dxr."""
    w0, w1 = struct.unpack("<HH", raw)
    s, e, f = w0 >> 15, (w0 >> 7) & 0xFF, ((w0 & 0x7F) << 16) | w1
    if e == 0:
        return math.nan if s else 0.0
    v = math.ldexp(1.0 + f / 2**23, e - 129)
    return -v if s else v


# -- VAX F floats --------------------------------------------------------------------------

DOCUMENTED_EXAMPLES = [  # docs/format.md §4.1
    (1.0, "80 40 00 00"),
    (-1.0, "80 C0 00 00"),
    (0.5, "00 40 00 00"),
    (100.0, "C8 43 00 00"),
    # 2.5 = (1 + 2**21 / 2**23) * 2**(130 - 129): e = 130, f = 2**21, sign set:
    # w0 = 0x8000 | 130 << 7 | 2**21 >> 16 = 0xC120, w1 = 0 → bytes 20 C1 00 00.
    (-2.5, "20 C1 00 00"),
    (0.0, "00 00 00 00"),
]


@pytest.mark.parametrize(("value", "hexbytes"), DOCUMENTED_EXAMPLES)
def test_vax_documented_examples(value: float, hexbytes: str) -> None:
    raw = bytes.fromhex(hexbytes)
    assert vax_bytes(value) == raw
    assert from_vax_bytes(raw) == value


def test_vax_zero_ignores_fraction_and_reserved_operand_is_nan() -> None:
    # e = 0 with the sign clear is zero whatever the fraction; with the sign set it is the
    # "reserved operand" (docs/format.md §4.1), which has no float value.
    assert from_vax_bytes(bytes.fromhex("7F 00 FF FF")) == 0.0
    assert math.isnan(from_vax_bytes(bytes.fromhex("00 80 00 00")))
    assert math.isnan(from_vax_bytes(bytes.fromhex("7F 80 34 12")))


@pytest.mark.parametrize(
    ("hexbytes", "value"),
    [
        # e = 1, f = 0: 2**(1 - 129) = 2**-128, the smallest VAX number.
        ("80 00 00 00", 2.0**-128),
        # e = 1, f = 2**23 - 1: (2 - 2**-23) * 2**-128.
        ("FF 00 FF FF", (2 - 2**-23) * 2.0**-128),
        # e = 2, f = 1 (low word 1): (1 + 2**-23) * 2**-127.
        ("00 01 01 00", (1 + 2**-23) * 2.0**-127),
        # e = 2, sign set: -2**-127 (the peers' shortcut turns these into 0 or flips the sign).
        ("00 81 00 00", -(2.0**-127)),
        # Largest: e = 255, f = 2**23 - 1: (2 - 2**-23) * 2**126.
        ("FF 7F FF FF", (2 - 2**-23) * 2.0**126),
    ],
)
def test_vax_extremes_are_exact_in_float64(hexbytes: str, value: float) -> None:
    raw = bytes.fromhex(hexbytes)
    assert from_vax_bytes(raw) == value
    assert vax_bytes(value) == raw


def test_vax_underflow_and_overflow() -> None:
    assert vax_bytes(2.0**-129) == bytes(4)  # below the smallest VAX number: zero
    # no VAX NaN: the reserved operand (sign set, exponent 0), which reads back as NaN
    assert vax_bytes(math.nan) == bytes.fromhex("00 80 00 00")
    assert math.isnan(from_vax_bytes(vax_bytes(math.nan)))
    assert vax_bytes(1e38 * 10) == bytes.fromhex("FF 7F FF FF")  # clamps to the largest
    assert vax_bytes(-math.inf) == bytes.fromhex("FF FF FF FF")


@SETTINGS
@given(st.integers(0, 2**32 - 1))
def test_vax_decode_matches_the_documented_routine(bits: int) -> None:
    raw = struct.pack("<I", bits)
    expected = reference_vax(raw)
    got = from_vax_bytes(raw)
    assert got == expected or (math.isnan(got) and math.isnan(expected))


def _vax_range_float32(value: float) -> bool:
    return value == 0 or 2.0**-128 <= abs(value) < 2.0**127


@SETTINGS
@given(st.floats(width=32, allow_nan=False, allow_infinity=False).filter(_vax_range_float32))
def test_vax_round_trips_every_float32_in_range(value: float) -> None:
    v32 = np.float32(value)
    words = float_to_vax(np.array([v32], dtype=np.float32))
    back = DEC.decode_float(words)[0]
    if v32 == 0:
        assert back == 0  # -0.0 has no VAX form: it becomes +0
    else:
        assert back.view(np.uint32) == v32.view(np.uint32)
    assert float(vax_to_float(words)[0]) == float(v32)  # and exactly, in float64


def test_vax_round_trips_a_dense_sample() -> None:
    # Every 4099th float32 bit pattern (a prime step, so the low fraction bits vary) from 2**-128
    # (bits 0x00200000, a subnormal) up to the last below 2**127 (bits 0x7F000000), both signs.
    bits = np.append(np.arange(0x00200000, 0x7F000000, 4099, dtype=np.uint32), np.uint32(0x7EFFFFFF))
    values = bits.view(np.float32)
    values = np.concatenate([values, -values])
    back = DEC.decode_float(float_to_vax(values))
    np.testing.assert_array_equal(back.view(np.uint32), values.view(np.uint32))


# -- header ---------------------------------------------------------------------------------

u16 = st.integers(0, 0xFFFF)
in_range_f32 = st.floats(width=32, allow_nan=False, allow_infinity=False).filter(_vax_range_float32)


@st.composite
def headers(draw: st.DrawFn) -> Header:
    return Header(
        parameter_block=draw(st.integers(0, 255)),
        key=draw(st.integers(0, 255)),
        point_count=draw(u16),
        analog_count=draw(u16),
        first_frame=draw(u16),
        last_frame=draw(u16),
        max_gap=draw(u16),
        scale=draw(in_range_f32),
        data_start=draw(u16),
        analog_per_frame=draw(u16),
        frame_rate=draw(in_range_f32),
        label_range_key=draw(u16),
        label_range_block=draw(u16),
        event_label_key=draw(u16),
        event_count=draw(st.integers(-32768, 32767)),
        event_times=np.array(draw(st.lists(in_range_f32, min_size=EVENT_SLOTS, max_size=EVENT_SLOTS)), np.float32),
        event_display=np.array(
            draw(st.lists(st.integers(0, 255), min_size=EVENT_SLOTS, max_size=EVENT_SLOTS)), np.uint8
        ),
        # a label's trailing NULs are padding: the record holds it without them
        event_labels=[
            label.rstrip(b"\x00")
            for label in draw(st.lists(st.binary(min_size=4, max_size=4), min_size=EVENT_SLOTS, max_size=EVENT_SLOTS))
        ],
        reserved=draw(st.binary(min_size=318, max_size=318)),
    )


def assert_headers_equal(a: Header, b: Header) -> None:
    for name, value in vars(a).items():
        other = getattr(b, name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, other, err_msg=name)
        else:
            assert value == other, name


@pytest.mark.parametrize("processor", ALL, ids=IDS)
@SETTINGS
@given(header=headers())
def test_header_round_trip(processor, header: Header) -> None:
    raw = encode_header(header, processor)
    assert len(raw) == BLOCK
    decoded = decode_header(raw, processor)
    assert_headers_equal(decoded, header)
    assert encode_header(decoded, processor) == raw


def test_header_word_positions() -> None:
    # docs/format.md §3 byte offsets, written by hand for an Intel and a MIPS header.
    header = Header(point_count=0x0102, first_frame=7, data_start=11, scale=-1.0, frame_rate=50.0, event_count=2)
    intel = encode_header(header, PROCESSORS["intel"])
    mips = encode_header(header, PROCESSORS["mips"])
    dec = encode_header(header, PROCESSORS["dec"])
    assert intel[:2] == mips[:2] == bytes([2, 0x50])
    assert intel[2:4] == b"\x02\x01" and mips[2:4] == b"\x01\x02"
    assert intel[6:8] == b"\x07\x00" and intel[16:18] == b"\x0b\x00"
    assert intel[12:16] == struct.pack("<f", -1.0) and mips[12:16] == struct.pack(">f", -1.0)
    assert dec[12:16] == bytes.fromhex("80 C0 00 00")  # -1.0 in VAX F (docs/format.md §4.1)
    assert intel[20:24] == struct.pack("<f", 50.0)
    assert intel[298:300] == struct.pack("<H", 12345) and intel[300:302] == b"\x02\x00"


def test_header_too_short_is_an_error() -> None:
    with pytest.raises(C3DError):
        decode_header(bytes(100), PROCESSORS["intel"])


# -- parameter section ----------------------------------------------------------------------

NAMES = st.text("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_", min_size=1, max_size=12)
DESCRIPTIONS = st.text(max_size=40).filter(lambda s: len(s.encode("utf-8")) <= 255)


def _dims(draw: st.DrawFn, rank: st.SearchStrategy[int]) -> tuple[int, ...]:
    """Dimensions of at most 40 elements, sometimes with an empty (0) dimension."""
    dims: list[int] = []
    for _ in range(draw(rank)):
        size = int(np.prod(dims, dtype=np.int64)) if dims else 1
        dims.append(draw(st.integers(0, max(0, 40 // max(size, 1)))))
    return tuple(dims)


def _float_values(processor) -> st.SearchStrategy[float]:
    if processor.name == "dec":
        # VAX F has no NaN/infinity; values below 2**-126 decode to float32 subnormals, which
        # hold fewer bits than VAX (see test_generated.py for tiny DEC values), so the
        # records → bytes → records identity holds for zero and normal float32 values.
        return st.floats(width=32, allow_nan=False, allow_infinity=False).filter(
            lambda v: v == 0 or 2.0**-126 <= abs(v) < 2.0**127
        )
    return st.floats(width=32)


@st.composite
def parameters(draw: st.DrawFn, processor, group_id: int) -> Parameter:
    type_ = draw(st.sampled_from([CHAR, BYTE, INT, FLOAT]))
    if type_ == CHAR:
        dims = _dims(draw, st.integers(0, 3))
        length, shape = (dims[0], dims[1:]) if dims else (1, ())
        count = int(np.prod(shape, dtype=np.int64))
        value = np.empty(count, dtype=object)
        value[:] = draw(st.lists(st.binary(min_size=length, max_size=length), min_size=count, max_size=count))
        value = value.reshape(shape, order="F")
    else:
        dims = _dims(draw, st.integers(0, 7))
        count = int(np.prod(dims, dtype=np.int64))
        if type_ == FLOAT:
            items = draw(st.lists(_float_values(processor), min_size=count, max_size=count))
            dtype = np.float32
        else:
            bits = 8 if type_ == BYTE else 16
            items = draw(st.lists(st.integers(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1), min_size=count, max_size=count))
            dtype = np.int8 if type_ == BYTE else np.int16
        value = np.array(items, dtype=dtype).reshape(dims, order="F")
    return Parameter(group_id, draw(NAMES), type_, dims, value, draw(st.booleans()), draw(DESCRIPTIONS))


@st.composite
def sections(draw: st.DrawFn, processor) -> ParameterSection:
    """A well-formed section: unique group ids and names, unique parameter names per group."""
    ids = draw(st.lists(st.integers(1, 127), min_size=1, max_size=4, unique=True))
    names = draw(st.lists(NAMES, min_size=len(ids), max_size=len(ids), unique=True))
    records: list[Group | Parameter] = [
        Group(i, name, draw(st.booleans()), draw(DESCRIPTIONS)) for i, name in zip(ids, names, strict=True)
    ]
    for _ in range(draw(st.integers(0, 10))):
        param = draw(parameters(processor, draw(st.sampled_from(ids))))
        if all(not isinstance(r, Parameter) or (r.group_id, r.name) != (param.group_id, param.name) for r in records):
            records.append(param)
    order = draw(st.permutations(range(len(records))))  # parameters may precede their group
    return ParameterSection(
        records=[records[i] for i in order],
        first_byte=draw(st.integers(0, 255)),
        second_byte=draw(st.integers(0, 255)),
    )


def assert_records_equal(a: Group | Parameter, b: Group | Parameter) -> None:
    assert type(a) is type(b)
    if isinstance(a, Group):
        assert a == b
        return
    assert isinstance(b, Parameter)
    assert (a.group_id, a.name, a.type, a.dims, a.locked, a.description) == (
        b.group_id,
        b.name,
        b.type,
        b.dims,
        b.locked,
        b.description,
    )
    assert a.value.shape == b.value.shape
    if a.type == CHAR:
        assert [bytes(x) for x in a.value.ravel()] == [bytes(x) for x in b.value.ravel()]
    else:
        assert a.value.dtype == b.value.dtype
        np.testing.assert_array_equal(a.value, b.value)


@pytest.mark.parametrize("processor", ALL, ids=IDS)
@SETTINGS
@given(data=st.data())
def test_parameter_section_round_trip(processor, data: st.DataObject) -> None:
    section = data.draw(sections(processor))
    raw = encode_parameters(section, processor)
    assert len(raw) % BLOCK == 0 and raw[2] == len(raw) // BLOCK and raw[3] == processor.code
    decoded = decode_parameters(raw, processor, errors="raise")
    assert (decoded.first_byte, decoded.second_byte) == (section.first_byte, section.second_byte)
    assert decoded.block_count == len(raw) // BLOCK
    assert len(decoded.records) == len(section.records)
    for got, expected in zip(decoded.records, section.records, strict=True):
        assert_records_equal(got, expected)
    assert encode_parameters(decoded, processor) == raw


def test_parameter_record_bytes_match_the_format_notes() -> None:
    # The worked bytes of docs/format.md §5.3 (as ezc3d emits them), as the last records of a section.
    section = ParameterSection(
        records=[
            Group(1, "POINT"),
            Parameter(1, "USED", INT, (), np.array(2, np.int16), locked=True),
            Parameter(1, "LABELS", CHAR, (2, 2), np.array([b"a ", b"bb"], dtype=object)),
        ]
    )
    raw = encode_parameters(section, PROCESSORS["intel"])
    body = raw[4:]
    assert body.startswith(bytes.fromhex("05 FF 50 4F 49 4E 54 03 00 00"))
    body = body[10:]
    assert body.startswith(bytes.fromhex("FC 01 55 53 45 44 07 00 02 00 02 00 00"))
    body = body[13:]
    # The last record's offset is 0 (end of section) where the example of docs/format.md §5.3 has 11.
    assert body.startswith(bytes.fromhex("06 01") + b"LABELS" + bytes.fromhex("00 00 FF 02 02 02") + b"a bb" + b"\x00")


def test_a_record_past_65535_bytes_is_written_last() -> None:
    # an INT array of 255 x 255 values takes 130 050 bytes, past what a record's 16-bit offset
    # of the next record can say: only the last record (offset 0) can be that large
    big = Parameter(1, "USED", INT, (255, 255), np.ones((255, 255), np.int16))
    after = Parameter(1, "ZERO", INT, (2,), np.array([1, 10], np.int16))
    section = ParameterSection(records=[Group(1, "FORCE_PLATFORM"), big, after])
    raw = encode_parameters(section, PROCESSORS["intel"])
    decoded = decode_parameters(raw, PROCESSORS["intel"], errors="raise")
    assert [r.name for r in decoded.records] == ["FORCE_PLATFORM", "ZERO", "USED"]
    np.testing.assert_array_equal(decoded.get("FORCE_PLATFORM", "USED").value, big.value)
    two = ParameterSection(records=[Group(1, "FORCE_PLATFORM"), big, replace(big, name="CORNERS"), after])
    with pytest.raises(C3DError, match="records 'USED', 'CORNERS' are larger than 65535 bytes"):
        encode_parameters(two, PROCESSORS["intel"])


# -- frames ----------------------------------------------------------------------------------

STORAGES = [(p, s) for p in ALL for s in ("float", "int")]
STORAGE_IDS = [f"{p.name}-{s}" for p, s in STORAGES]


@st.composite
def frame_records(draw: st.DrawFn, is_float: bool):
    """Points, stored analog samples and scaling of a few frames, as a writer would give them."""
    n_frames, n_points = draw(st.integers(0, 5)), draw(st.integers(0, 4))
    n_sub, n_channels = draw(st.integers(1, 3)), draw(st.integers(0, 3))
    scale = float(np.float32(draw(st.floats(0.001, 10.0))))
    limit = float(np.float32(32000 * scale))  # keeps integer coordinates within int16
    width = 32 if is_float else 64  # float storage holds float32 values; VAX has no subnormals
    shape = (n_frames, n_points)
    points = draw(
        arrays(np.float64, (*shape, 3), elements=st.floats(-limit, limit, width=width, allow_subnormal=False))
    )
    invalid = draw(arrays(np.bool_, shape))
    steps = draw(arrays(np.int64, shape, elements=st.integers(0, 255)))
    masks = draw(arrays(np.uint8, shape, elements=st.integers(0, 127)))
    points[invalid] = np.nan
    residuals = np.where(invalid, np.nan, steps * scale)
    masks = np.where(invalid, 0, masks).astype(np.uint8)
    stored = draw(arrays(np.int64, (n_frames, n_sub, n_channels), elements=st.integers(-32768, 32767)))
    analog_scale = draw(arrays(np.float64, n_channels, elements=st.floats(1e-4, 10)))
    offset = draw(arrays(np.int64, n_channels, elements=st.integers(-2048, 2048)))
    gen_scale = draw(st.floats(0.1, 10))
    return scale, PointData(points, residuals, masks), stored, analog_scale, offset, gen_scale


@pytest.mark.parametrize(("processor", "storage"), STORAGES, ids=STORAGE_IDS)
@SETTINGS
@given(data=st.data())
def test_frames_round_trip(processor, storage: str, data: st.DataObject) -> None:
    is_float = storage == "float"
    scale, points, stored, analog_scale, offset, gen_scale = data.draw(frame_records(is_float))
    n_frames, n_points = points.camera_masks.shape
    n_sub, n_channels = stored.shape[1:]
    layout = FrameLayout(processor, is_float, n_points, n_sub, n_channels)
    signed_scale = -scale if is_float else scale
    # physical values of these stored samples (docs/format.md §6.4), with decode_analogs' float32 factor
    factor = (analog_scale * gen_scale).astype(np.float32).astype(np.float64)
    real = (stored - offset) * factor

    frames = np.zeros(n_frames, layout.dtype)
    frames["points"] = encode_points(points, layout, signed_scale)
    frames["analogs"] = encode_analogs(real, layout, analog_scale, offset, gen_scale)
    raw = frames.tobytes()
    assert len(raw) == n_frames * layout.frame_bytes
    again = np.frombuffer(raw, layout.dtype) if raw else np.zeros(n_frames, layout.dtype)
    got = decode_points(again["points"], layout, signed_scale)

    invalid = np.isnan(points.points).any(axis=-1)
    np.testing.assert_array_equal(np.isnan(got.points).any(axis=-1), invalid)
    if is_float:  # float storage keeps float32 coordinates bit for bit
        np.testing.assert_array_equal(got.points, points.points.astype(np.float32))
    else:  # integer storage rounds to the nearest step of |POINT:SCALE| (float32 scale) ...
        step = np.float64(np.float32(scale))
        decoded = got.points[~invalid].astype(np.float64)
        # ... and the decoded float32 value is rounded too: half an ulp, 2**-24 of its magnitude
        bound = step / 2 * (1 + 1e-6) + np.abs(decoded) * 2.0**-24 + 1e-9
        assert np.all(np.abs(decoded - points.points[~invalid]) <= bound)
    np.testing.assert_allclose(got.residuals, points.residuals, rtol=1e-6, equal_nan=True)
    np.testing.assert_array_equal(got.camera_masks, points.camera_masks)

    analogs = decode_analogs(again["analogs"], layout, analog_scale, offset, gen_scale)
    np.testing.assert_allclose(analogs, real, rtol=1e-6, atol=1e-6 * np.max(np.abs(factor), initial=0))
    if not is_float:  # integer samples come back exactly
        np.testing.assert_array_equal(again["analogs"].astype(np.int64), stored)

    # bytes → records → bytes: decoding and encoding again gives the same bytes
    frames2 = np.zeros(n_frames, layout.dtype)
    frames2["points"] = encode_points(got, layout, signed_scale)
    frames2["analogs"] = encode_analogs(analogs, layout, analog_scale, offset, gen_scale)
    if is_float:
        assert frames2["points"].tobytes() == frames["points"].tobytes()
    else:
        assert frames2.tobytes() == raw


def test_point_word_packing() -> None:
    # docs/format.md §6.2: W = 0x0503 → camera mask 5, residual 3 steps; W < 0 → invalid.
    layout = FrameLayout(PROCESSORS["intel"], False, 2, 1, 0)
    raw = np.array([[[10, -20, 30, 0x0503], [1, 2, 3, -1]]], dtype="<i2")
    got = decode_points(raw, layout, 0.5)
    np.testing.assert_array_equal(got.points[0, 0], [5.0, -10.0, 15.0])
    assert got.residuals[0, 0] == 1.5 and got.camera_masks[0, 0] == 5
    assert np.isnan(got.points[0, 1]).all() and np.isnan(got.residuals[0, 1]) and got.camera_masks[0, 1] == 0
    # Float storage holds the same word as a float value; -1.0 marks an invalid point (docs/format.md §6.3).
    layout = FrameLayout(PROCESSORS["intel"], True, 2, 1, 0)
    raw = np.array([[[1.5, 2.5, 3.5, 1283.0], [0, 0, 0, -1.0]]], dtype="<f4")
    got = decode_points(raw, layout, -0.25)
    np.testing.assert_array_equal(got.points[0, 0], [1.5, 2.5, 3.5])
    assert got.residuals[0, 0] == 0.75 and got.camera_masks[0, 0] == 5
    assert np.isnan(got.points[0, 1]).all()
