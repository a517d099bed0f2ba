"""Virtual-store layer: what a chunk of a virtual C3D store holds, and how its bytes decode.

A virtual store (docs/virtual.md §2) describes every array of a trial as chunks that are byte
ranges of the original C3D file, each decoded by the ``c3dxr`` codec with a configuration of
plain JSON values.  This module is the codec's one definition, shared by its zarr v3 form
(:mod:`.zarr_codec`) and its numcodecs form (:mod:`.numcodec`):

* ``points``, ``residuals``, ``camera_masks``, ``analogs``: a chunk is a run of whole frames of
  the data section (docs/format.md §6); every variable's chunk is the same run of bytes, and the
  configuration says which part of the frame the variable is and how it is scaled.  The frames
  decode with c3dxr's own frame layout code (:mod:`c3dxr._records.frames`), so the values are
  those of :func:`c3dxr.open_dataset`, bit for bit.
* ``rotations``, ``rotation_reliability``: a run of frames of the ROTATION section
  (docs/format.md §7.7), decoded by :class:`~c3dxr._records.rotation.RotationDescription`.
* ``range`` and ``values``: the small coordinates (frame numbers, times, labels, scales).  Their
  one chunk is the file's header block, whose C3D key byte is checked, and the values come from
  the configuration: a virtual store holds no bytes of its own (VirtualiZarr's manifests cannot).

Decoding gives the values' bytes, little-endian in C order, for a whole chunk: frames past the
end of the file's last run are padded (NaN, or 0 for camera masks), as zarr expects of an edge
chunk.  Encoding is refused: a chunk is a view of frames that hold every variable at once.

Imports: numpy, the standard library, the record layer and :mod:`c3dxr.error` only (not zarr
or numcodecs: both forms of the codec share it, and each loads only its own library).
"""

from __future__ import annotations

import base64
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._records.frames import (
    FrameLayout,
    camera_masks_from_words,
    decode_analogs,
    decode_coordinates,
    point_words,
    residuals_from_words,
)
from .._records.header import HEADER_KEY
from .._records.processor import PROCESSORS
from .._records.reader import DataDescription
from .._records.rotation import RotationDescription
from ..error import C3DError

CODEC_NAME = "c3dxr"  # the codec's name in zarr's registry and its id in numcodecs'
READ_ONLY = (  # why both forms of the codec refuse to encode
    "c3dxr codec: a virtual C3D store is read-only (a chunk is a run of frames that holds every "
    "variable); write a C3D file with c3dxr.to_c3d"
)

FRAME_KINDS = ("points", "residuals", "camera_masks", "analogs")
ROTATION_KINDS = ("rotations", "rotation_reliability")
KINDS = (*FRAME_KINDS, *ROTATION_KINDS, "range", "values")

# each kind's dtype of the decoded values (range and values say theirs in the configuration)
DTYPES: dict[str, np.dtype] = {
    "points": np.dtype("<f4"),
    "residuals": np.dtype("<f4"),
    "camera_masks": np.dtype("u1"),
    "analogs": np.dtype("<f4"),
    "rotations": np.dtype("<f4"),
    "rotation_reliability": np.dtype("<f4"),
}


def frames_config(data: DataDescription, kind: str, frames: int) -> dict[str, Any]:
    """The codec configuration of one data variable (``kind``) of a file, chunks of ``frames`` frames."""
    layout = data.layout
    config: dict[str, Any] = {
        "kind": kind,
        "processor": layout.processor.name,
        "storage": "float" if layout.is_float else "integer",
        "points": layout.point_count,
        "subsamples": layout.subsamples,
        "channels": layout.channel_count,
        "unsigned_analogs": layout.unsigned_analogs,
        "frames": frames,
    }
    if kind == "analogs":
        config["analog_scale"] = [float(v) for v in data.analog_scale]
        config["analog_offset"] = [float(v) for v in data.analog_offset]
        config["gen_scale"] = float(data.gen_scale)
    else:
        config["point_scale"] = float(data.scale)
    return config


def rotations_config(section: RotationDescription, kind: str, frames: int) -> dict[str, Any]:
    """The codec configuration of ``rotations`` or ``rotation_reliability``, chunks of ``frames`` frames."""
    return {
        "kind": kind,
        "processor": section.processor.name,
        "subsamples": section.subsamples,
        "segments": section.segments,
        "frames": frames,
    }


def range_config(start: int, stop: int, dtype: np.dtype, divisor: float | None = None) -> dict[str, Any]:
    """The configuration of ``arange(start, stop)`` in ``dtype``, divided by ``divisor`` if given."""
    return {
        "kind": "range",
        "dtype": np.dtype(dtype).newbyteorder("<").str,
        "start": start,
        "stop": stop,
        "divisor": divisor,
    }


def values_config(values: np.ndarray) -> dict[str, Any]:
    """The configuration of a small 1-D array held in it: strings as a list, numbers as their
    little-endian bytes in base64 (exact for every value, NaN payloads too)."""
    values = np.asarray(values)
    dtype = (
        values.dtype.newbyteorder("<")
        if values.dtype.kind != "U"
        else np.dtype(f"<U{max(values.dtype.itemsize // 4, 1)}")
    )
    config: dict[str, Any] = {"kind": "values", "dtype": dtype.str, "count": int(values.size)}
    if values.dtype.kind == "U":
        config["strings"] = [str(v) for v in values.ravel()]
    else:
        config["base64"] = base64.b64encode(values.astype(dtype).tobytes()).decode("ascii")
    return config


def _field(config: Mapping[str, Any], name: str, kind: type | tuple[type, ...]) -> Any:
    """``config[name]``, checked to be of ``kind`` (a bool is not an int here)."""
    value = config.get(name)
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or isinstance(value, bool) and bool not in kinds:
        expected = " or ".join(k.__name__ for k in kinds)
        raise C3DError(f"c3dxr codec configuration: {name!r} is {value!r}; expected {expected}")
    return value


class ChunkDecoder:
    """The decoding a codec configuration describes (see the module's notes).

    Parameters
    ----------
    config
        The configuration, as :func:`frames_config`, :func:`rotations_config`,
        :func:`range_config` or :func:`values_config` make it.

    Raises
    ------
    C3DError
        A configuration that names no kind of this codec, or lacks what its kind needs.
    """

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.config = dict(config)
        kind = config.get("kind")
        if kind not in KINDS:
            raise C3DError(f"c3dxr codec configuration: kind {kind!r} is none of {', '.join(KINDS)}")
        self.kind: str = kind
        self.dtype: np.dtype = DTYPES.get(kind, np.dtype("<f8"))  # range and values: set below
        if self.kind in FRAME_KINDS or self.kind in ROTATION_KINDS:
            name = _field(config, "processor", str)
            if name not in PROCESSORS:
                raise C3DError(f"c3dxr codec configuration: processor {name!r} is none of {', '.join(PROCESSORS)}")
            self.processor = PROCESSORS[name]
            self.frames = _field(config, "frames", int)
            if self.frames < 1:
                raise C3DError(f"c3dxr codec configuration: {self.frames} frames a chunk")
        if self.kind in FRAME_KINDS:
            self.layout = FrameLayout(
                self.processor,
                _field(config, "storage", str) == "float",
                _field(config, "points", int),
                _field(config, "subsamples", int),
                _field(config, "channels", int),
                bool(config.get("unsigned_analogs", False)),
            )
            if self.kind == "analogs":
                self.analog_scale = np.array(_field(config, "analog_scale", list), dtype=np.float64)
                self.analog_offset = np.array(_field(config, "analog_offset", list), dtype=np.float64)
                self.gen_scale = float(_field(config, "gen_scale", (int, float)))
                if not len(self.analog_scale) == len(self.analog_offset) == self.layout.channel_count:
                    raise C3DError(
                        f"c3dxr codec configuration: {len(self.analog_scale)} scales and {len(self.analog_offset)} offsets for {self.layout.channel_count} channels"
                    )
            else:
                self.point_scale = float(_field(config, "point_scale", (int, float)))
            self.frame_bytes = self.layout.frame_bytes
        elif self.kind in ROTATION_KINDS:
            self.section = RotationDescription(
                self.processor, 0, 0, _field(config, "subsamples", int), _field(config, "segments", int)
            )
            self.frame_bytes = self.section.frame_bytes
        else:
            try:
                self.dtype = np.dtype(_field(config, "dtype", str))
            except TypeError as error:
                raise C3DError(f"c3dxr codec configuration: dtype {config['dtype']!r}: {error}") from None

    @property
    def inner(self) -> tuple[int, ...]:
        """A frame's shape in this variable (sizes of 0 too), for the frame kinds."""
        if self.kind in ROTATION_KINDS:
            return (self.section.subsamples, self.section.segments, *((4, 4) if self.kind == "rotations" else ()))
        layout = self.layout
        return {
            "points": (layout.point_count, 3),
            "residuals": (layout.point_count,),
            "camera_masks": (layout.point_count,),
            "analogs": (layout.subsamples, layout.channel_count),
        }[self.kind]

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape of a decoded chunk (at least 1 along every dimension, as zarr's chunks)."""
        c = self.config
        if self.kind == "range":
            return (max(_field(c, "stop", int) - _field(c, "start", int), 1),)
        if self.kind == "values":
            return (max(_field(c, "count", int), 1),)
        return (self.frames, *(max(n, 1) for n in self.inner))

    def decode(self, data: bytes | memoryview | np.ndarray) -> np.ndarray:
        """The values of one chunk from its bytes in the file, as a little-endian array of
        :attr:`shape` (frames past the stored ones padded: NaN, 0 for camera masks).

        Raises
        ------
        C3DError
            Bytes that are not a whole number of frames of this layout, more frames than a
            chunk holds, or (coordinates) not the header block of a C3D file.
        """
        buffer = np.ascontiguousarray(np.frombuffer(data, dtype=np.uint8)).data
        if self.kind in ("range", "values"):
            return self._coordinate(buffer)
        count, rest = divmod(len(buffer), self.frame_bytes) if self.frame_bytes else (0, len(buffer))
        if rest or count > self.frames:
            raise C3DError(
                f"c3dxr codec: a chunk of {len(buffer)} bytes is not 1 to {self.frames} whole frames of {self.frame_bytes} bytes (the references do not match the file)"
            )
        fill = 0 if self.kind == "camera_masks" else np.nan
        out = np.full(self.shape, fill, dtype=self.dtype.newbyteorder("="))
        if count and all(self.inner):  # a variable of no points or channels has nothing to decode
            self._frames(buffer, count, out[:count])
        return out.astype(self.dtype, copy=False)

    def _frames(self, buffer: memoryview, count: int, out: np.ndarray) -> None:
        """Decode ``count`` stored frames into ``out`` (C-contiguous, native order)."""
        if self.kind in ROTATION_KINDS:
            matrices, reliability = self.section.decode(buffer)
            out[...] = matrices if self.kind == "rotations" else reliability
            return
        raw = np.frombuffer(buffer, dtype=self.layout.dtype, count=count)
        if self.kind == "analogs":
            decode_analogs(raw["analogs"], self.layout, self.analog_scale, self.analog_offset, self.gen_scale, out)
        elif self.kind == "points":
            decode_coordinates(raw["points"], self.layout, self.point_scale, out)
        else:
            words = point_words(raw["points"], self.layout, self.point_scale)
            if self.kind == "residuals":
                residuals_from_words(words, self.point_scale, out)
            else:
                camera_masks_from_words(words, out)

    def _coordinate(self, buffer: memoryview) -> np.ndarray:
        """A range or values chunk: checks that its bytes are a C3D header block."""
        if len(buffer) < 2 or buffer[1] != HEADER_KEY:
            raise C3DError(
                "c3dxr codec: a coordinate's chunk is not the header block of a C3D file (byte 1 is not 0x50): the references do not match the file"
            )
        values = self.values()
        out = np.zeros(self.shape, dtype=self.dtype)
        out[: values.size] = values
        return out

    def values(self) -> np.ndarray:
        """The values a range or values configuration holds (no bytes needed).

        Raises
        ------
        C3DError
            A frame kind, which needs the chunk's bytes, or values that are not ``count`` many.
        """
        c = self.config
        if self.kind == "range":
            values = np.arange(_field(c, "start", int), _field(c, "stop", int), dtype=self.dtype)
            divisor = c.get("divisor")
            return values if divisor is None else values / np.asarray(divisor, dtype=self.dtype)
        if self.kind != "values":
            raise C3DError(f"c3dxr codec: {self.kind} values are decoded from the file's frames")
        if "strings" in c:
            values = np.array(_field(c, "strings", list), dtype=self.dtype)
        else:
            values = np.frombuffer(base64.b64decode(_field(c, "base64", str)), dtype=self.dtype)
        if values.size != _field(c, "count", int):
            raise C3DError(f"c3dxr codec configuration: {values.size} values, count says {c['count']}")
        return values
