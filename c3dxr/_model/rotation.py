"""Model layer: the lazy ``rotations`` and ``rotation_reliability`` variables.

An xarray BackendArray over the ROTATION section (:class:`~c3dxr._records.rotation.RotationDescription`)
that reads and decodes only the frames asked for, through the file's byte source (which
refuses a file that changed since it was opened).  Frames past the stored ones (a short
section) read as NaN.  Imports: numpy, xarray's backend classes, the record layer and
:mod:`c3dxr._model.lazy` (the frame selection and chunks every lazy variable shares).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from xarray.backends import BackendArray
from xarray.core import indexing

from .._records.rotation import RotationDescription
from .._records.source import ByteSource
from . import lazy
from .lazy import frame_pieces, outer, preferred_chunks, selected_frames

DIMS = {
    "rotations": ("frame", "rotation_subsample", "segment", "row", "column"),
    "rotation_reliability": ("frame", "rotation_subsample", "segment"),
}


class RotationArray(BackendArray):
    """One of the two rotation variables of a file: frames decoded when indexed."""

    def __init__(self, source: ByteSource, section: RotationDescription, frame_count: int, variable: str) -> None:
        self.source, self.section, self.variable = source, section, variable
        inner = (section.subsamples, section.segments) + ((4, 4) if variable == "rotations" else ())
        self.shape = (frame_count, *inner)
        self.dtype = np.dtype(np.float32)

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.OUTER, self._read)

    def _stored(self, start: int, stop: int) -> bytes | memoryview:
        """The bytes of stored frames ``start:stop`` (clipped to the stored ones); the source
        refuses a file that changed since it was opened (C3DError)."""
        return self.source.read(*self.section.span(start, stop))

    def _read(self, key: tuple[Any, ...]) -> np.ndarray:
        """The outer selection ``key``: the stored frames asked for read in the pieces
        :func:`~c3dxr._model.lazy.frame_pieces` makes of them (frames alone, not the ones
        between), the others NaN."""
        frame_key, rest = key[0], key[1:]
        frames, inverse = selected_frames(frame_key, self.shape[0])
        out = np.full((len(frames), *self.shape[1:]), np.nan, dtype=self.dtype)
        held = int(np.searchsorted(frames, self.section.frame_count))  # frames[:held] are stored
        span = max(1, lazy.BLOCK_BYTES // max(self.section.frame_bytes, 1))  # bounded temporaries
        for first, end in frame_pieces(frames[:held], self.section.frame_bytes, span):
            chosen = frames[first:end]
            low = int(chosen[0])
            matrices, reliability = self.section.decode(self._stored(low, int(chosen[-1]) + 1))
            values = matrices if self.variable == "rotations" else reliability
            out[first:end] = values[chosen - low]
        if inverse is not None:
            out = out[inverse]
        out = outer(out, rest)
        if isinstance(frame_key, (int, np.integer)):
            return out[0]
        return out


def rotation_variables(
    source: ByteSource, section: RotationDescription, frame_count: int, chunk_frames: int
) -> dict[str, Any]:
    """The two lazy Variables of the ROTATION section, ``frame_count`` frames long, advertising
    ``chunk_frames`` frames per chunk (the file's natural chunk, shared by every variable along
    ``frame``)."""
    import xarray as xr

    out = {}
    for variable, dims in DIMS.items():
        backend = RotationArray(source, section, frame_count, variable)
        encoding = {"preferred_chunks": preferred_chunks(dims, backend.shape, chunk_frames)}
        out[variable] = xr.Variable(dims, indexing.LazilyIndexedArray(backend), encoding=encoding)
    return out
