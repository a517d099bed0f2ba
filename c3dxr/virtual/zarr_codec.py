"""Virtual-store layer: the ``c3dxr`` codec in zarr v3's form, a bytes-to-bytes codec.

Registered with zarr through the ``zarr.codecs`` entry point (``pyproject.toml``), so that
``xr.open_zarr`` of a virtual store (zarr format 3: Icechunk, a VirtualiZarr ManifestStore, a
reference file system) finds it by name wherever c3dxr is installed; importing this module
registers it too (``zarr.registry.register_codec``), for a checkout that is not installed.  An array's codecs are
``[bytes (little-endian), c3dxr]``: reading a chunk, this codec turns the bytes of a run of
frames in the C3D file into the bytes of the decoded values (:mod:`.chunk`), which the bytes
codec then views as the array's chunk.  Being bytes-to-bytes, it survives VirtualiZarr's
conversion to zarr format 2, where it becomes the numcodecs filter of :mod:`.numcodec`.

Imports: zarr, numpy and :mod:`.chunk`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from zarr.abc.codec import BytesBytesCodec
from zarr.core.array_spec import ArraySpec
from zarr.core.buffer import Buffer
from zarr.core.common import JSON, parse_named_configuration
from zarr.registry import register_codec

from ..error import C3DError
from .chunk import CODEC_NAME, READ_ONLY, ChunkDecoder


@dataclass(frozen=True)
class C3DChunkCodec(BytesBytesCodec):
    """Decodes a chunk of a C3D file's frames (or a small coordinate) with c3dxr's own code.

    Parameters
    ----------
    configuration
        What the chunk holds and how it is stored (see :mod:`c3dxr.virtual.chunk`).

    Raises
    ------
    C3DError
        The configuration does not describe a chunk of this codec.
    """

    is_fixed_size = False
    configuration: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_decoder", ChunkDecoder(self.configuration))

    @classmethod
    def from_dict(cls, data: dict[str, JSON]) -> C3DChunkCodec:
        """The codec of an entry of an array's ``codecs`` metadata (``{"name": "c3dxr", ...}``)."""
        _, configuration = parse_named_configuration(data, CODEC_NAME)
        return cls(configuration=dict(configuration or {}))

    def to_dict(self) -> dict[str, JSON]:
        """The codec's entry in an array's ``codecs`` metadata."""
        return {"name": CODEC_NAME, "configuration": dict(self.configuration)}

    def __hash__(self) -> int:
        return hash(repr(sorted(self.configuration.items())))

    def _decode_sync(self, chunk_bytes: Buffer, chunk_spec: ArraySpec) -> Buffer:
        decoder: ChunkDecoder = self._decoder  # type: ignore[attr-defined]
        if tuple(chunk_spec.shape) != decoder.shape:
            raise C3DError(
                f"c3dxr codec: the array's chunks are {tuple(chunk_spec.shape)}, the configuration's {decoder.shape}"
            )
        values = decoder.decode(chunk_bytes.as_numpy_array())
        return chunk_spec.prototype.buffer.from_bytes(values.tobytes())

    async def _decode_single(self, chunk_bytes: Buffer, chunk_spec: ArraySpec) -> Buffer:
        return self._decode_sync(chunk_bytes, chunk_spec)

    async def _encode_single(self, chunk_bytes: Buffer, chunk_spec: ArraySpec) -> Buffer | None:
        raise C3DError(READ_ONLY)

    def compute_encoded_size(self, input_byte_length: int, chunk_spec: ArraySpec) -> int:
        raise NotImplementedError("the c3dxr codec's chunks are stored frames, whose size the values do not give")


register_codec(CODEC_NAME, C3DChunkCodec)
