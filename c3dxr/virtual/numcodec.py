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
from .chunk import CODEC_NAME, READ_ONLY, ChunkDecoder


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
        """The filter's ``.zarray`` entry: its id and configuration."""
        return {"id": self.codec_id, **self.configuration}

    def decode(self, buf: Any, out: Any = None) -> Any:
        """The values of a chunk.

        Parameters
        ----------
        buf
            The chunk's bytes in the C3D file (any buffer).
        out
            Where to copy the values, if given.

        Returns
        -------
        numpy.ndarray
            The chunk's values, little-endian, of the chunk's whole shape (or ``out``).

        Raises
        ------
        C3DError
            Bytes that are not what the configuration describes (see :meth:`.ChunkDecoder.decode`).
        """
        values = self._decoder.decode(ensure_contiguous_ndarray(buf).view(np.uint8))
        return values if out is None else ndarray_copy(values, out)

    def encode(self, buf: Any) -> Any:
        """Refused: a chunk is a run of frames that holds every variable.

        Raises
        ------
        C3DError
            Always.
        """
        raise C3DError(READ_ONLY)


register_codec(C3DChunkFilter)
