"""Virtual-store layer: a C3D file described as zarr arrays whose chunks are its own bytes.

:func:`describe_trial` opens a file with c3dxr (header and parameters, and the few frames the
force-platform baseline needs), builds its Dataset as :func:`c3dxr.open_dataset` does, and
describes every variable of it as a :class:`VirtualArray`: dimensions, shape, chunks, dtype,
fill value, plain-JSON attributes, the ``c3dxr`` codec's configuration (:mod:`.chunk`) and the
byte range in the file of each chunk.  The data variables' chunks are runs of whole frames
(every variable of a run references the same bytes); the coordinates' single chunk is the
header block, their values held by the configuration (frame numbers and times as a range),
which the writers that keep bytes of their own write as they are (:attr:`VirtualArray.held_values`).  The writers (:mod:`.kerchunk`,
:mod:`.parser` for VirtualiZarr, :mod:`.icechunk`) turn a :class:`VirtualTrial` into their
format; none of them reads the frames.

Imports: numpy, the record and model layers, :mod:`.chunk` (never zarr).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._model.decode import dataset_from_file
from .._records.header import BLOCK
from .._records.reader import C3DFile
from .._records.source import ByteSource, is_url, local_path
from ..error import C3DError, ErrorPolicy
from .chunk import (
    FRAME_KINDS,
    ROTATION_KINDS,
    ChunkDecoder,
    frames_config,
    range_config,
    rotations_config,
    values_config,
)

CHUNK_BYTES = 8 << 20  # stored bytes of a data variable's chunk (a run of whole frames)


@dataclass
class VirtualArray:
    """One zarr array of a virtual trial."""

    dims: tuple[str, ...]
    shape: tuple[int, ...]
    chunks: tuple[int, ...]
    dtype: np.dtype
    codec: dict[str, Any]  # the c3dxr codec's configuration
    attrs: dict[str, Any] = field(default_factory=dict)
    refs: dict[tuple[int, ...], tuple[int, int]] = field(default_factory=dict)  # chunk index -> (offset, length)

    @property
    def held_values(self) -> np.ndarray | None:
        """The values of a coordinate the description holds (labels, scales, events: the
        ``values`` kind), which a store that keeps bytes of its own writes as they are; None for
        the arrays read from the file (data variables, and frame numbers and times, ranges as
        long as the recording)."""
        return ChunkDecoder(self.codec).values() if self.codec["kind"] == "values" else None

    @property
    def fill_value(self) -> Any:
        """What zarr gives for a chunk with no reference: NaN for floats, 0, or the empty string."""
        return np.nan if self.dtype.kind == "f" else "" if self.dtype.kind == "U" else 0


@dataclass
class VirtualTrial:
    """A C3D file as a zarr group: the group's attributes, its arrays, and the file's URL."""

    url: str  # where the chunks' bytes are (written in every reference)
    attrs: dict[str, Any]
    arrays: dict[str, VirtualArray]


def plain(value: Any) -> Any:
    """A value as plain JSON types (numpy arrays as lists, numpy scalars as Python numbers), so
    that the reference tools keep it as it is.

    Raises
    ------
    C3DError
        A value JSON cannot hold (bytes, an object).
    """
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()] if value.ndim else plain(value.item())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    raise C3DError(f"an attribute value of type {type(value).__name__} has no JSON form")


def file_url(target: str | os.PathLike[str]) -> str:
    """The URL the references name for a file: a URL as it is, a local path as ``file://`` and
    absolute, its characters as they are (fsspec, obstore and Icechunk read ``file:///a b.c3d``;
    none of them undoes the percent-encoding of ``file:///a%20b.c3d``)."""
    if isinstance(target, str) and is_url(target):
        return target
    path = local_path(target)
    if path is None:
        raise TypeError(f"a virtual store references files by path or URL, not {type(target).__name__}")
    posix = Path(os.path.abspath(path)).as_posix()
    return "file://" + (posix if posix.startswith("/") else "/" + posix)  # file:///C:/... on Windows


def describe_trial(
    source: str | os.PathLike[str] | ByteSource,
    *,
    url: str | None = None,
    chunk_bytes: int = CHUNK_BYTES,
    errors: ErrorPolicy = "warn",
    storage_options: dict[str, Any] | None = None,
) -> VirtualTrial:
    """Describe a C3D file as a virtual zarr group (docs/virtual.md §2).

    Parameters
    ----------
    source
        The file: a path, a URL fsspec understands, or an open byte source.
    url
        The location the references name; by default the file's own (``file://`` and absolute
        for a local path).  Needed when ``source`` is a byte source.
    chunk_bytes
        Stored bytes of a data variable's chunk: runs of ``chunk_bytes // frame size`` frames
        (at least one frame).
    errors
        The policy for the file's repairable quirks, as for :func:`c3dxr.open_dataset`.
    storage_options
        Options of a URL's filesystem, as fsspec takes them.

    Returns
    -------
    VirtualTrial
        The group's attributes and arrays, with every chunk's byte range.

    Raises
    ------
    C3DError
        A malformed file, or a quirk under ``errors="raise"``.
    """
    if url is None:
        if isinstance(source, ByteSource):
            raise TypeError("describe_trial of a byte source needs url=, the location the references name")
        url = file_url(source)
    if chunk_bytes < 1:
        raise ValueError(f"chunk_bytes is {chunk_bytes}; it must be positive")
    c3d = C3DFile.open(source, errors=errors, storage_options=storage_options)
    try:
        ds = dataset_from_file(c3d)
        data = c3d.data
        frames = max(1, chunk_bytes // max(data.layout.frame_bytes, 1))
        header = (c3d.base, min(BLOCK, c3d.size - c3d.base))
        arrays: dict[str, VirtualArray] = {}
        for name, variable in ds.variables.items():
            name = str(name)
            dims = tuple(str(d) for d in variable.dims)
            shape = tuple(int(n) for n in variable.shape)
            attrs = plain(dict(variable.attrs))
            if name in FRAME_KINDS or name in ROTATION_KINDS:
                per_chunk = frames
                if name in ROTATION_KINDS:
                    assert c3d.rotations is not None
                    per_chunk = max(1, chunk_bytes // max(c3d.rotations.frame_bytes, 1))
                    codec = rotations_config(c3d.rotations, name, per_chunk)
                else:
                    codec = frames_config(data, name, per_chunk)
                array = VirtualArray(
                    dims, shape, (per_chunk, *(max(n, 1) for n in shape[1:])), variable.dtype, codec, attrs
                )
                array.refs = _frame_refs(c3d, name, shape, per_chunk)
            else:
                array = _coordinate(name, np.asarray(variable.values), dims, attrs, c3d)
                if array.shape[0]:
                    array.refs = {(0,): header}
            arrays[name] = array
        attrs = plain(dict(ds.attrs))
        coordinates = [str(n) for n in ds.coords if (n,) != ds[n].dims]
        attrs["coordinates"] = " ".join(coordinates)
        return VirtualTrial(url, attrs, arrays)
    finally:
        c3d.close()


def _frame_refs(
    c3d: C3DFile, name: str, shape: tuple[int, ...], per_chunk: int
) -> dict[tuple[int, ...], tuple[int, int]]:
    """The byte range of each chunk of a data variable (none when the array is empty)."""
    if 0 in shape:
        return {}
    rest = (0,) * (len(shape) - 1)
    refs = {}
    for k in range(math.ceil(shape[0] / per_chunk)):
        start, stop = k * per_chunk, min((k + 1) * per_chunk, shape[0])
        if name in ROTATION_KINDS:
            assert c3d.rotations is not None
            offset, length = c3d.rotations.span(start, stop)
            if length == 0:  # past the frames a short section holds: zarr's fill value, NaN
                continue
        else:
            size = c3d.data.layout.frame_bytes
            offset, length = c3d.data.data_offset + start * size, (stop - start) * size
        refs[(k,) + rest] = (offset, length)
    return refs


def _coordinate(
    name: str, values: np.ndarray, dims: tuple[str, ...], attrs: dict[str, Any], c3d: C3DFile
) -> VirtualArray:
    """A coordinate as one chunk: frame numbers and times as ranges, the rest as values."""
    if values.ndim != 1:
        raise C3DError(f"{c3d.name}: coordinate {name} has {values.ndim} dimensions; a virtual store holds 1-D ones")
    count = values.size
    codec = values_config(values)
    if name == "frame" and count:
        codec = range_config(int(values[0]), int(values[0]) + count, values.dtype)
    elif name == "time" and count and c3d.data.point_rate > 0:
        steps = values * c3d.data.point_rate
        start = int(round(float(steps[0])))
        candidate = range_config(start, start + count, values.dtype, float(c3d.data.point_rate))
        exact = np.arange(start, start + count, dtype=values.dtype) / np.asarray(c3d.data.point_rate, values.dtype)
        if np.array_equal(exact, values):  # held as a range only when it gives the same values
            codec = candidate
    dtype = np.dtype(codec["dtype"])
    return VirtualArray(dims, (count,), (max(count, 1),), dtype, codec, attrs)
