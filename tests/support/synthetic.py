"""Build C3D file bytes from records with c3dxr's own encoders (test helper).

:func:`c3d_bytes` writes one consistent file (docs/format.md §9): header words equal to the
parameters, POINT:DATA_START pointing at the data, POINT:FRAMES / LONG_FRAMES / TRIAL fields
for any frame count (docs/format.md §7.1.1), labels and per-channel arrays split into NAME, NAME2, … at 255
entries, ANALOG:FORMAT = UNSIGNED when asked.  Extra parameters are added, or replace the
default ones, from a ``{"GROUP:NAME": value}`` mapping (``None`` removes one).  Tests that want
a malformed file start from these bytes and patch them (see :func:`patch_header`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from c3dxr._records.frames import FrameLayout, PointData, encode_analogs, encode_points
from c3dxr._records.header import BLOCK, Header, decode_header, encode_header
from c3dxr._records.parameter import BYTE, CHAR, FLOAT, INT, Group, Parameter, ParameterSection, encode_parameters
from c3dxr._records.processor import PROCESSORS, Processor

SPLIT = 255  # entries per LABELS / LABELS2 / … piece (docs/format.md §7.1)


def char_parameter(group_id: int, name: str, strings: str | Sequence[str]) -> Parameter:
    """A char parameter: one string, dims (L,), or a list of strings, dims (L, n)."""
    items = [strings] if isinstance(strings, str) else list(strings)
    length = max([1, *(len(s.encode("utf-8")) for s in items)])
    value = np.empty(len(items), dtype=object)
    value[:] = [s.encode("utf-8").ljust(length, b" ") for s in items]
    if isinstance(strings, str):
        return Parameter(group_id, name, CHAR, (length,), value.reshape(()))
    return Parameter(group_id, name, CHAR, (length, len(items)), value)


def parameter(group_id: int, name: str, value: object) -> Parameter:
    """A parameter whose type follows the value: str / list of str → char, numpy dtype or
    Python float → float32, Python int or integer dtype → int16 (int8 → byte)."""
    if isinstance(value, str) or (isinstance(value, (list, tuple)) and value and isinstance(value[0], str)):
        return char_parameter(group_id, name, value)  # type: ignore[arg-type]
    array = np.asarray(value)
    if array.dtype == np.int8:
        type_, dtype = BYTE, np.int8
    elif np.issubdtype(array.dtype, np.integer):
        type_, dtype = INT, np.int16
        array = array.astype(np.int64).astype(np.uint16).view(np.int16)  # 40000 → its int16 bits
    else:
        type_, dtype = FLOAT, np.float32
    return Parameter(group_id, name, type_, array.shape, array.astype(dtype))


def _split(group_id: int, name: str, values: list[str] | np.ndarray) -> list[Parameter]:
    """NAME, NAME2, NAME3, … with 255 entries each except the last (always at least NAME)."""
    pieces = [values[i : i + SPLIT] for i in range(0, len(values), SPLIT)] or [values]
    make = char_parameter if isinstance(values, list) else parameter
    return [make(group_id, name + (str(k + 1) if k else ""), piece) for k, piece in enumerate(pieces)]


def _trial_field(frame: int) -> np.ndarray:
    """TRIAL:ACTUAL_*_FIELD: [low, high] 16-bit words of a frame number (docs/format.md §7.1.1)."""
    return np.array([frame & 0xFFFF, frame >> 16], dtype=np.int64)


def c3d_bytes(
    points: np.ndarray,
    *,
    residuals: np.ndarray | None = None,
    camera_masks: np.ndarray | None = None,
    analogs: np.ndarray | None = None,
    point_rate: float = 100.0,
    point_labels: Sequence[str] | None = None,
    channel_labels: Sequence[str] | None = None,
    processor: str = "intel",
    storage: str = "float",
    point_scale: float | None = None,
    analog_scale: Sequence[float] | np.ndarray | None = None,
    analog_offset: Sequence[int] | np.ndarray | None = None,
    gen_scale: float = 1.0,
    unsigned: bool = False,
    first_frame: int = 1,
    extra: Mapping[str, object] | None = None,
    records: Sequence[Group | Parameter] = (),
) -> bytes:
    """A complete C3D file holding these records.

    ``points`` is (frame, point, 3), NaN where a point is invalid; ``residuals`` and
    ``camera_masks`` are (frame, point) (default: residual 1 step, no cameras); ``analogs`` is
    (frame, subsample, channel) in physical units, stored as
    ``real / (SCALE · GEN_SCALE) + OFFSET``.  ``storage`` is ``"float"`` or ``"int"``; the integer
    POINT:SCALE defaults to max |coordinate| / 32000 (docs/format.md §9.3).  ``extra`` sets
    parameters by ``GROUP:NAME``; ``records`` are appended to the section as they are (repeated
    names too).
    """
    proc: Processor = PROCESSORS[processor]
    points = np.asarray(points, dtype=np.float64)
    n_frames, n_points = points.shape[:2]
    analogs = np.zeros((n_frames, 1, 0)) if analogs is None else np.asarray(analogs, dtype=np.float64)
    n_sub, n_channels = analogs.shape[1:]
    is_float = storage == "float"
    if point_scale is None:
        biggest = float(np.nanmax(np.abs(points), initial=0.0))
        point_scale = -1.0 if is_float else (biggest / 32000 or 1.0)
    scale = -abs(point_scale) if is_float else abs(point_scale)
    analog_scale = np.ones(n_channels) if analog_scale is None else np.asarray(analog_scale, np.float64)
    analog_offset = np.zeros(n_channels, np.int64) if analog_offset is None else np.asarray(analog_offset, np.int64)
    point_labels = [f"P{i + 1}" for i in range(n_points)] if point_labels is None else list(point_labels)
    channel_labels = [f"A{i + 1}" for i in range(n_channels)] if channel_labels is None else list(channel_labels)
    if residuals is None:
        residuals = np.where(np.isnan(points).any(axis=-1), np.nan, abs(scale))
    if camera_masks is None:
        camera_masks = np.zeros((n_frames, n_points), np.uint8)

    layout = FrameLayout(proc, is_float, n_points, n_sub, n_channels, unsigned)
    frames = np.zeros(n_frames, dtype=layout.dtype)
    frames["points"] = encode_points(PointData(points, residuals, camera_masks), layout, scale)
    frames["analogs"] = encode_analogs(analogs, layout, analog_scale, analog_offset, gen_scale)

    last_frame = first_frame + n_frames - 1
    long = n_frames >= 65535
    section = ParameterSection()
    section.records = [
        Group(1, "POINT"),
        replace(parameter(1, "USED", n_points), locked=True),
        replace(parameter(1, "SCALE", np.float32(scale)), locked=True),
        replace(parameter(1, "RATE", np.float32(point_rate)), locked=True),
        replace(parameter(1, "DATA_START", 0), locked=True),  # patched below
        replace(parameter(1, "FRAMES", 65535 if long else n_frames), locked=True),
        *([parameter(1, "LONG_FRAMES", np.float32(n_frames))] if long else []),
        *_split(1, "LABELS", point_labels),
        *_split(1, "DESCRIPTIONS", [" "] * n_points),
        parameter(1, "UNITS", "mm"),
        Group(2, "ANALOG"),
        replace(parameter(2, "USED", n_channels), locked=True),
        *_split(2, "LABELS", channel_labels),
        *_split(2, "DESCRIPTIONS", [" "] * n_channels),
        parameter(2, "GEN_SCALE", np.float32(gen_scale)),
        *_split(2, "SCALE", analog_scale.astype(np.float32)),
        *_split(2, "OFFSET", analog_offset),
        *_split(2, "UNITS", ["V"] * n_channels),
        replace(parameter(2, "RATE", np.float32(point_rate * n_sub)), locked=True),
        parameter(2, "FORMAT", "UNSIGNED" if unsigned else "SIGNED"),
        parameter(2, "BITS", 16),
        Group(3, "TRIAL"),
        parameter(3, "ACTUAL_START_FIELD", _trial_field(first_frame)),
        parameter(3, "ACTUAL_END_FIELD", _trial_field(last_frame)),
    ]
    for key, value in (extra or {}).items():
        _set(section, key, value)
    section.records += list(records)

    parameter_bytes = encode_parameters(section, proc)
    data_start = 2 + len(parameter_bytes) // BLOCK
    _set(section, "POINT:DATA_START", data_start)
    parameter_bytes = encode_parameters(section, proc)

    header = Header(  # docs/format.md §9.2; defaults: parameters at block 2, key 0x50, word 150 = 12345
        point_count=n_points,
        analog_count=(n_channels * n_sub) & 0xFFFF,  # word 3 overflows (docs/format.md §3)
        first_frame=min(first_frame, 65535),
        last_frame=min(last_frame, 65535),
        scale=scale,
        data_start=data_start,
        analog_per_frame=n_sub,
        frame_rate=point_rate,
    )
    data = frames.tobytes()
    data += bytes(-len(data) % BLOCK)
    return encode_header(header, proc) + parameter_bytes + data


def _set(section: ParameterSection, key: str, value: object) -> None:
    """Replace GROUP:NAME (keeping its place and lock flag) or append it, creating the group;
    a value of None removes it."""
    group_name, name = key.upper().split(":")
    group = section.group(group_name)
    if group is None:
        group = Group(max((g.id for g in section.groups()), default=0) + 1, group_name)
        section.records.append(group)
    new = None if value is None else parameter(group.id, name, value)
    for i, record in enumerate(section.records):
        if isinstance(record, Parameter) and record.group_id == group.id and record.name == name:
            if new is None:
                del section.records[i]
            else:
                section.records[i] = replace(new, locked=record.locked)
            return
    if new is not None:
        section.records.append(new)


def patch_header(data: bytes, processor: str = "intel", **fields: object) -> bytes:
    """The same file with some header fields (names of :class:`c3dxr._records.header.Header`) changed."""
    proc = PROCESSORS[processor]
    header = replace(decode_header(data[:BLOCK], proc), **fields)
    return encode_header(header, proc) + data[BLOCK:]
