"""Virtual-store layer: the ``c3dxr`` codec in numcodecs' form, for stores of zarr format 2.

Kerchunk references (docs/virtual.md §1) are zarr format 2: each data variable's chunk is a run
of frames of the C3D file, and this codec, the array's one filter, decodes it (:mod:`.chunk`)
to the values' little-endian bytes.  Registered with numcodecs through the ``numcodecs.codecs``
entry point (``pyproject.toml``), so zarr finds it by its id wherever c3dxr is installed; importing
this module registers it too (``numcodecs.register_codec``), for a checkout that is not installed.

Imports: numcodecs, numpy and :mod:`.chunk`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numcodecs.abc import Codec
from numcodecs.compat import ensure_contiguous_ndarray, ndarray_copy
from numcodecs.registry import register_codec

from ..error import C3DError
from .chunk import CODEC_NAME, ChunkDecoder


class C3DChunkFilter(Codec):
    """Decodes a chunk of a C3D file's frames (or a small coordinate) with c3dxr's own code.

    Parameters
    ----------
    configuration
        What the chunk holds and how it is stored (see :mod:`c3dxr.virtual.chunk`): the keys of
        the filter's entry in ``.zarray`` other than ``id``.

    Raises
    ------
    C3DError
        The configuration does not describe a chunk of this codec.
    """

    codec_id = CODEC_NAME

    def __init__(self, configuration: Mapping[str, Any]) -> None:
        self.configuration = dict(configuration)
        self._decoder = ChunkDecoder(self.configuration)

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> C3DChunkFilter:
        """The filter of a ``.zarray`` entry (its ``id`` left out)."""
        return cls({key: value for key, value in config.items() if key != "id"})

    def get_config(self) -> dict[str, Any]:
        return {"id": self.codec_id, **self.configuration}

    def decode(self, buf: Any, out: Any = None) -> Any:
        values = self._decoder.decode(ensure_contiguous_ndarray(buf).view(np.uint8))
        return values if out is None else ndarray_copy(values, out)

    def encode(self, buf: Any) -> Any:
        raise C3DError(
            "c3dxr codec: a virtual C3D store is read-only (a chunk is a run of frames that holds every variable); write a C3D file with c3dxr.to_c3d"
        )


register_codec(C3DChunkFilter)
