"""Model layer: the lazy ``rotations`` and ``rotation_reliability`` variables.

An xarray BackendArray over the ROTATION section (:class:`~c3dxr._records.rotation.RotationDescription`)
that reads and decodes only the frames asked for, through the file's byte source (which
refuses a file that changed since it was opened).  Frames past the stored ones (a short
section) read as NaN.  Imports: numpy, xarray's backend classes and the record layer.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from xarray.backends import BackendArray
from xarray.core import indexing

from .._records.rotation import RotationDescription
from .._records.source import ByteSource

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
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._read)

    def _stored(self, start: int, stop: int) -> bytes | memoryview:
        """The bytes of stored frames ``start:stop`` (clipped to the stored ones); the source
        refuses a file that changed since it was opened (C3DError)."""
        return self.source.read(*self.section.span(start, stop))

    def _read(self, key: tuple[int | slice, ...]) -> np.ndarray:
        frame_key, rest = key[0], key[1:]
        frames = np.atleast_1d(np.arange(self.shape[0])[frame_key])
        out = np.full((len(frames), *self.shape[1:]), np.nan, dtype=self.dtype)
        held = frames < self.section.frame_count
        if held.any():
            low, high = int(frames[held].min()), int(frames[held].max()) + 1
            matrices, reliability = self.section.decode(self._stored(low, high))
            values = matrices if self.variable == "rotations" else reliability
            out[held] = values[frames[held] - low]
        out = out[(slice(None),) + tuple(rest)]
        return out[0] if isinstance(frame_key, (int, np.integer)) else out


def rotation_variables(source: ByteSource, section: RotationDescription, frame_count: int) -> dict[str, Any]:
    """The two lazy Variables of the ROTATION section, ``frame_count`` frames long."""
    import xarray as xr

    out = {}
    for variable, dims in DIMS.items():
        backend = RotationArray(source, section, frame_count, variable)
        out[variable] = xr.Variable(dims, indexing.LazilyIndexedArray(backend))
    return out
