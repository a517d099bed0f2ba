"""The 3D/analog data section: frame layout, and its words decoded and encoded.

A frame is ``point_count`` records of four words (X, Y, Z, W) followed by ``subsamples`` x
``channel_count`` analog words (docs/format.md §6).  One structured dtype describes a frame, so a
block of frames is a single ``np.frombuffer`` and every conversion is a whole-array operation.

The numpy code here defines every conversion.  The compiled frame codec (``_framecodec.c``)
computes the same values bit for bit in fewer passes; each function hands its arrays to the
codec when it is built and takes them (stored words of up to 3 dimensions, C-contiguous
outputs), and otherwise runs its numpy code.  The environment variable ``C3DXR_NO_FRAMECODEC=1``,
read at import, switches the codec off (``FRAMECODEC_STATUS`` says which code runs).

Record layer: imports numpy and the other record modules, never xarray.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from .processor import Processor

NO_FRAMECODEC = "C3DXR_NO_FRAMECODEC"  # set to 1: the numpy code decodes even where the codec is built


def _load_framecodec() -> tuple[ModuleType | None, str]:
    """The compiled frame codec (the same results as the numpy code here, in fewer passes), or
    None, and a line saying which code decodes and why."""
    if os.environ.get(NO_FRAMECODEC, "") not in ("", "0"):
        return None, f"numpy code ({NO_FRAMECODEC}={os.environ[NO_FRAMECODEC]} switched the compiled codec off)"
    try:
        from . import _framecodec
    except ImportError as error:  # built without a C compiler, or for another Python
        return None, f"numpy code (the compiled codec is not built: {error})"
    return _framecodec, f"compiled codec ({_framecodec.LOOPS} loops, {_framecodec.__file__})"


framecodec, FRAMECODEC_STATUS = _load_framecodec()

_POINT_RANGE_ERROR = "coordinates exceed the int16 range at this POINT:SCALE"


class StoredRangeError(ValueError):
    """Values that integer words cannot hold at the scales given."""


@dataclass(frozen=True)
class FrameLayout:
    """Shape of one frame: what the structured dtype is built from."""

    processor: Processor
    is_float: bool
    point_count: int
    subsamples: int
    channel_count: int
    unsigned_analogs: bool = False

    @property
    def dtype(self) -> np.dtype:
        if self.is_float:
            word = analog = self.processor.float_word
        else:
            word = self.processor.int16
            analog = self.processor.uint16 if self.unsigned_analogs else self.processor.int16
        return np.dtype(
            [
                ("points", word, (self.point_count, 4)),
                ("analogs", analog, (self.subsamples, self.channel_count)),
            ]
        )

    @property
    def vax(self) -> bool:
        """Whether the words are VAX F floats (float storage of a DEC file)."""
        return self.is_float and self.processor.name == "dec"

    @property
    def frame_bytes(self) -> int:
        """Bytes of one frame, by arithmetic: a hostile layout may be too big for a numpy dtype."""
        word = 4 if self.is_float else 2
        return word * (4 * self.point_count + self.subsamples * self.channel_count)


@dataclass
class PointData:
    """Decoded points of a block of frames."""

    points: np.ndarray  # (frame, point, axis) float32, NaN where invalid
    residuals: np.ndarray  # (frame, point) float32, NaN where invalid
    camera_masks: np.ndarray  # (frame, point) uint8


def _word_valid(raw: np.ndarray, layout: FrameLayout) -> tuple[np.ndarray, np.ndarray]:
    """The fourth word of each point record as stored (a view, or decoded for DEC) and where it
    marks a valid point.

    The word is an int16, or in float storage a float holding one (docs/format.md §6.3), negative for an
    invalid point.  In float files 32768..65535 is the int16 word written unsigned, so negative:
    Vicon Workstation writes missing points as 65535.0 at (0, 0, 0).  Beyond 16 bits only the
    sign counts.
    """
    w = raw[..., 3]
    if not layout.is_float:
        return w, w >= 0
    if layout.processor.name == "dec":
        w = layout.processor.decode_float(w)
    with np.errstate(invalid="ignore"):
        return w, (w > -1.0) & ((w < 32768) | (w >= 65536))  # NaN compares False: invalid


def _words(raw: np.ndarray, layout: FrameLayout) -> tuple[np.ndarray, np.ndarray]:
    """(valid, word): the word as an int32, 0 where invalid."""
    w, valid = _word_valid(raw, layout)
    if not layout.is_float:
        return valid, np.where(valid, w, 0).astype(np.int32)
    with np.errstate(invalid="ignore"):
        return valid, np.where(valid, np.clip(w, 0, 2**31 - 1), 0).astype(np.int32)


def _finite(raw: np.ndarray, layout: FrameLayout, magnitude: np.float32) -> np.ndarray | None:
    """Where X, Y and Z are all finite, or None when they cannot be otherwise."""
    xyz = raw[..., :3]
    if not layout.is_float:
        if np.isfinite(magnitude * np.float32(32768)):
            return None
        with np.errstate(over="ignore"):  # a hostile scale overflows to inf: the point is then invalid
            return np.asarray(np.isfinite(xyz.astype(np.float32) * magnitude).all(axis=-1))
    if layout.processor.name == "dec":  # VAX F has no infinity; its reserved operand decodes as NaN
        reserved = (xyz & 0xFF80) == 0x8000
        return ~(reserved[..., 0] | reserved[..., 1] | reserved[..., 2])
    return _all_finite(xyz)


def _all_finite(xyz: np.ndarray) -> np.ndarray:
    """Where the three values of the last axis are finite (three 1-D passes beat a reduction)."""
    return np.isfinite(xyz[..., 0]) & np.isfinite(xyz[..., 1]) & np.isfinite(xyz[..., 2])


def _validity(raw: np.ndarray, layout: FrameLayout, magnitude: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """(valid, word) of point records: the word as stored for integer storage (an int16 view,
    whose bits are the residual and mask as they are), as an int32 for float storage."""
    if layout.is_float:
        valid, word = _words(raw, layout)
    else:
        word, valid = _word_valid(raw, layout)
    finite = _finite(raw, layout, magnitude)
    if finite is not None:
        valid &= finite
    return valid, word


def _word_kind(layout: FrameLayout, analog: bool = False) -> int:
    """The compiled codec's name for the stored words of ``layout``."""
    codec: Any = framecodec
    if layout.is_float:
        return codec.KIND_VAX if layout.vax else codec.KIND_IEEE
    return codec.KIND_UINT16 if analog and layout.unsigned_analogs else codec.KIND_INT16


def _swap(layout: FrameLayout) -> bool:
    """Whether the stored words' byte order is not this machine's (VAX words read little-endian)."""
    order = "<" if layout.vax else layout.processor.byteorder
    return order != ("<" if sys.byteorder == "little" else ">")


def _codec(stored: np.ndarray, *arrays: np.ndarray) -> ModuleType | None:
    """The compiled codec if it takes these (stored words of any strides and at most 3
    dimensions, C-contiguous other arrays), else None: the numpy code then does the work."""
    if framecodec is not None and stored.ndim <= 3 and all(a.flags.c_contiguous for a in arrays):
        return framecodec
    return None


def _per_channel(values: np.ndarray, channels: int) -> np.ndarray:
    """A per-channel scale or offset as the compiled codec takes it: one contiguous entry each."""
    return np.ascontiguousarray(np.broadcast_to(values, (channels,)))


def _analog_range(layout: FrameLayout) -> tuple[int, int]:
    """The stored range of an integer analog sample."""
    return (0, 65535) if layout.unsigned_analogs else (-32768, 32767)


def _analog_range_error(layout: FrameLayout) -> StoredRangeError:
    low, high = _analog_range(layout)
    return StoredRangeError(f"analog samples exceed the range {low}..{high} at these ANALOG:SCALE/OFFSET")


def _records(raw: np.ndarray) -> np.ndarray:
    """Point records (..., 4) as the compiled codec takes them: (frame, point, 4)."""
    return raw.reshape(1, 1, 4) if raw.ndim == 1 else raw[:, None] if raw.ndim == 2 else raw


def point_words(raw: np.ndarray, layout: FrameLayout, scale: float) -> np.ndarray:
    """The fourth words of point records reduced to what the residuals and masks need: int16,
    ``mask << 8 | residual byte`` for a valid point and -1 for an invalid one (a negative word,
    or X, Y, Z not all finite).  One array serves coordinates, residuals and camera masks."""
    magnitude = np.float32(abs(scale))
    if (codec := _codec(raw)) is not None:
        out = np.empty(raw.shape[:-1], dtype=np.int16)
        codec.point_words(_records(raw), _word_kind(layout), _swap(layout), float(magnitude), out)
        return out
    valid, word = _validity(raw, layout, magnitude)
    if layout.is_float:
        packed = (((word >> 8) & 0x7F) << 8 | (word & 0xFF)).astype(np.int16)
    else:
        packed = np.array(word, dtype=np.int16)  # a valid int16 word is already mask << 8 | byte
    packed[~valid] = -1
    return packed


def decode_coordinates(
    raw: np.ndarray,
    layout: FrameLayout,
    scale: float,
    out: np.ndarray | None = None,
    words: np.ndarray | None = None,
) -> np.ndarray:
    """X, Y, Z of point records (shape (..., 4)) as float32 (..., 3), NaN where invalid.

    Integer storage scales the stored values by ``|scale|``; float storage keeps them.  If
    ``words`` (int16, the records' shape without the last axis) is given, it receives the
    records' :func:`point_words`, which the same pass works out.
    """
    magnitude = np.float32(abs(scale))
    if out is None:
        out = np.empty((*raw.shape[:-1], 3), dtype=np.float32)
    if words is None:
        words = np.empty(raw.shape[:-1], dtype=np.int16)
    if (codec := _codec(raw, words, out)) is not None:
        kind, swap = _word_kind(layout), _swap(layout)
        codec.point_coordinates(_records(raw), kind, swap, float(magnitude), words, out)
        return out
    words[...] = point_words(raw, layout, scale)
    if layout.is_float:
        if layout.processor.name == "dec":
            out[...] = layout.processor.decode_float(raw[..., :3])
        else:
            np.copyto(out, raw[..., :3], casting="unsafe")
    else:
        with np.errstate(over="ignore"):
            np.multiply(raw[..., :3], magnitude, out=out, casting="unsafe")
    out[words < 0] = np.nan
    return out


def residuals_from_words(words: np.ndarray, scale: float, out: np.ndarray | None = None) -> np.ndarray:
    """Residuals from :func:`point_words`: the low byte x ``|scale|``, float32, NaN where invalid."""
    magnitude = np.float32(abs(scale))
    if out is None:
        out = np.empty(words.shape, dtype=np.float32)
    if (codec := _codec(words, words, out)) is not None:  # the words must be contiguous too
        codec.word_residuals(words, float(magnitude), out)
        return out
    with np.errstate(over="ignore"):
        np.multiply(words & 0xFF, magnitude, out=out, casting="unsafe")
    out[words < 0] = np.nan
    return out


def camera_masks_from_words(words: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Camera masks from :func:`point_words`: bits 8-14 (cameras 1-7), 0 where invalid."""
    if out is None:
        out = np.empty(words.shape, dtype=np.uint8)
    if (codec := _codec(words, words, out)) is not None:  # the words must be contiguous too
        codec.word_masks(words, out)
        return out
    np.copyto(out, (words >> 8) & 0x7F, casting="unsafe")
    out[words < 0] = 0
    return out


def decode_points(raw: np.ndarray, layout: FrameLayout, scale: float) -> PointData:
    """Decode the ``points`` field of a block of frames (shape (frame, point, 4))."""
    words = np.empty(raw.shape[:-1], dtype=np.int16)
    xyz = decode_coordinates(raw, layout, scale, words=words)  # fills words too
    return PointData(xyz, residuals_from_words(words, scale), camera_masks_from_words(words))


def decode_analogs(
    raw: np.ndarray,
    layout: FrameLayout,
    scale: np.ndarray,
    offset: np.ndarray,
    gen_scale: float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Decode the ``analogs`` field (shape (frame, subsample, channel)) to physical units.

    ``real = (stored - OFFSET) * SCALE * GEN_SCALE`` per channel, as float32.  The per-channel
    factor is rounded to float32 once, and ``stored - OFFSET`` is exact, so an integer sample is
    recovered exactly by ``round(real / factor + OFFSET)``.
    """
    with np.errstate(invalid="ignore", over="ignore"):  # hostile scales or samples: inf / NaN, no warning
        factor = (np.asarray(scale, np.float64) * gen_scale).astype(np.float32)
        offset32 = np.asarray(offset, np.float64).astype(np.float32)
    if out is None:
        out = np.empty(raw.shape, dtype=np.float32)
    if (codec := _codec(raw, out)) is not None and raw.ndim == 3:
        offset32, factor = _per_channel(offset32, raw.shape[-1]), _per_channel(factor, raw.shape[-1])
        codec.decode_analogs(raw, _word_kind(layout, analog=True), _swap(layout), offset32, factor, out)
        return out
    if layout.vax:
        out[...] = layout.processor.decode_float(raw)
    else:
        np.copyto(out, raw, casting="unsafe")
    with np.errstate(invalid="ignore", over="ignore"):
        if np.any(offset32 != 0):
            np.subtract(out, offset32, out=out)
        if np.any(factor != 1):
            np.multiply(out, factor, out=out)
    return out


def encode_points(data: PointData, layout: FrameLayout, scale: float, out: np.ndarray | None = None) -> np.ndarray:
    """Encode points into the ``points`` field of a block of frames: the inverse of decode_points.

    Invalid points (NaN coordinates) are written with coordinates 0 and W = -1.  Valid points
    get W = mask << 8 | residual byte, the residual rounded in units of ``|scale|`` and clamped
    to 0..255 (an infinite one too; NaN is 0); integer coordinates are rounded (never
    truncated) to ``value / |scale|``.  The work is in the values' own precision (float32 for a decoded Dataset: a decoded value is
    within 1e-7 relative of stored x scale, far from the half step where rounding could
    change).  ``out`` (the frames' field) is written in place.
    """
    magnitude = np.float32(abs(scale))
    xyz = np.asarray(data.points)
    xyz = xyz if xyz.dtype.kind == "f" else xyz.astype(np.float64)  # float32 stays float32
    if out is None:
        out = np.empty((*xyz.shape[:-1], 4), dtype=layout.dtype["points"].base)
    residuals, masks = np.asarray(data.residuals), np.asarray(data.camera_masks)
    codec = _codec(out, xyz, residuals, masks)
    decoded_form = xyz.dtype == np.float32 and residuals.dtype == np.float32 and masks.dtype == np.uint8
    scalable = layout.is_float or (np.isfinite(magnitude) and magnitude > 0)
    if codec is not None and decoded_form and scalable and out.ndim == 3 and not layout.vax:
        kind = codec.KIND_IEEE if layout.is_float else codec.KIND_INT16
        if not codec.encode_points(xyz, residuals, masks, kind, _swap(layout), float(magnitude), out):
            raise StoredRangeError(_POINT_RANGE_ERROR)
        return out
    valid = _all_finite(xyz)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # few, small temporaries
        residual = np.array(data.residuals, dtype=np.float32)
        if magnitude:
            residual /= magnitude
        np.rint(residual, out=residual)
        residual[np.isnan(residual)] = 0
        np.clip(residual, 0, 255, out=residual)
    word = np.asarray(data.camera_masks).astype(np.int32) & 0x7F
    word <<= 8
    word |= residual.astype(np.int32)
    word[~valid] = -1
    if layout.vax:
        out[..., :3] = layout.processor.encode_float(np.where(valid[..., None], xyz, 0.0))
        out[..., 3] = layout.processor.encode_float(word.astype(np.float64))
        return out
    if layout.is_float:
        np.copyto(out[..., :3], xyz, casting="unsafe")
        out[..., 3] = word
    else:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            stored = np.rint(xyz / magnitude)
        stored[~valid] = 0
        if stored.size and (stored.min() < -32768 or stored.max() > 32767):
            raise StoredRangeError(_POINT_RANGE_ERROR)
        np.copyto(out[..., :3], stored, casting="unsafe")
        out[..., 3] = word
    out[..., :3][~valid] = 0
    return out


def _words_decoding_to(
    values: np.ndarray, stored: np.ndarray, layout: FrameLayout, factor: np.ndarray, offset: np.ndarray
) -> None:
    """Integer words for the infinite samples of ``values``, set in ``stored``: the highest,
    lowest or offset word, the first that decode_analogs turns into the sample.  Only a factor
    that is itself not finite, or large enough for a word to decode past float32, has such
    words (a file c3dxr read holds them); a sample no word decodes to is left infinite, for
    the range check to refuse.  (NaN is stored as 0, as the compiled codec stores it.)"""
    low, high = _analog_range(layout)
    offset32 = np.broadcast_to(offset.astype(np.float32), values.shape[-1:])
    factor32 = np.broadcast_to(factor.astype(np.float32), values.shape[-1:])
    wanted = np.isinf(values)
    for word in (np.full_like(offset32, high), np.full_like(offset32, low), np.clip(np.rint(offset32), low, high)):
        decoded = (word - offset32) * factor32  # float32, as decode_analogs computes it
        found = wanted & (decoded == values)
        stored[found] = np.broadcast_to(word, values.shape)[found]
        wanted &= ~found
    stored[wanted] = np.inf


def encode_analogs(
    values: np.ndarray,
    layout: FrameLayout,
    scale: np.ndarray,
    offset: np.ndarray,
    gen_scale: float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Encode physical analog values (frame, subsample, channel): the inverse of decode_analogs.

    ``stored = real / (SCALE x GEN_SCALE) + OFFSET``: none of it when the factors are 1 and 0;
    float64 for float storage (so a decoded float sample encodes back to its stored value);
    the values' own precision for integer storage (float32 for a decoded Dataset, where the
    rounding to whole numbers has room to spare).  Where an integer factor is so large that
    words decode to infinities, infinite samples get such words.
    """
    factor = (np.asarray(scale, np.float64) * gen_scale).astype(np.float32)
    factor = np.where(factor == 0, np.float32(1), factor)  # SCALE 0: every sample decodes to 0
    offset = np.asarray(offset, np.float64)
    identity = bool(np.all(factor == 1) and np.all(offset == 0))
    if out is None:
        out = np.empty(np.shape(values), dtype=layout.dtype["analogs"].base)
    values = np.asarray(values)
    codec = _codec(out, values)
    with np.errstate(over="ignore", invalid="ignore"):  # a factor whose words decode past float32
        overflowing = not layout.is_float and not np.isfinite(factor * np.float32(65535)).all()
    compiled = values.dtype == np.float32 and out.ndim == 3 and not layout.vax and not overflowing
    if codec is not None and compiled:
        offset64, factor32 = _per_channel(offset, out.shape[-1]), _per_channel(factor, out.shape[-1])
        kind = _word_kind(layout, analog=True)
        if not codec.encode_analogs(values, kind, _swap(layout), identity, offset64, factor32, out):
            raise _analog_range_error(layout)
        return out
    if layout.is_float:
        stored = np.asarray(values, np.float64) / factor + offset if not identity else np.asarray(values)
        if layout.processor.name == "dec":
            out[...] = layout.processor.encode_float(stored)
        else:
            np.copyto(out, stored, casting="unsafe")
        return out
    stored = np.array(values, dtype=np.result_type(np.asarray(values).dtype, np.float32))  # a float copy
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if not identity:
            stored /= factor.astype(stored.dtype)
            stored += offset.astype(stored.dtype)
        if overflowing:
            _words_decoding_to(values, stored, layout, factor, offset)
        stored[np.isnan(stored)] = 0  # a missing sample is stored as the offset's zero
        np.rint(stored, out=stored)
    low, high = _analog_range(layout)
    if stored.size and (stored.min() < low or stored.max() > high):
        raise _analog_range_error(layout)
    np.copyto(out, stored, casting="unsafe")
    return out
