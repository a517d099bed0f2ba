"""Virtual-store layer: the VirtualiZarr parser of C3D files, and zarr v3 metadata of a trial.

:class:`C3DParser` follows VirtualiZarr 2's parser protocol (``parser(url, registry)`` returns
a ``ManifestStore``), so that ``virtualizarr.open_virtual_dataset(url, parser=C3DParser(),
registry=registry)`` gives a virtual Dataset of a C3D file (docs/virtual.md §4).  The file is
read through the registry's object store (:class:`ObjectStoreFile`, ranged reads), described by
:func:`~.reference.describe_trial`, and each of its arrays becomes a ``ManifestArray``: zarr v3
metadata whose codecs are ``[bytes, c3dxr]`` (:func:`array_metadata`) and a chunk manifest of
the byte ranges.  :mod:`.icechunk` writes the same metadata.

Imports: zarr, virtualizarr and obspec (inside the functions that need them), numpy,
:mod:`c3dxr.extras`, the record layer and :mod:`.reference`.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

from .._records.source import ByteSource
from ..error import C3DError, ErrorPolicy
from ..extras import require
from .reference import CHUNK_BYTES, VirtualArray, VirtualTrial, describe_trial


class ObjectStoreFile(ByteSource):
    """A file of an obspec object store (what VirtualiZarr's registry resolves a URL to), read
    by ranged requests; its size asked once, with ``head``."""

    def __init__(self, store: Any, path: str, name: str) -> None:
        self.store, self.path, self.name = store, path, name
        try:
            self.size = int(store.head(path)["size"])
        except FileNotFoundError as error:
            raise FileNotFoundError(f"{name}: no such file") from error

    def _fetch(self, offset: int, length: int) -> bytes:
        try:
            return bytes(self.store.get_range(self.path, start=offset, length=length))
        except FileNotFoundError as error:
            raise C3DError(f"{self.name}: the file is gone (it was there at open)") from error


def grid_shape(array: VirtualArray) -> tuple[int, ...]:
    """How many chunks a manifest has along each dimension: at least one (VirtualiZarr's
    writers cannot iterate over an empty manifest; an empty array's one entry stays unset)."""
    return tuple(max(math.ceil(n / c), 1) for n, c in zip(array.shape, array.chunks, strict=True))


def array_metadata(array: VirtualArray) -> Any:
    """The zarr v3 metadata of an array: ``[bytes (little-endian), c3dxr]`` codecs, its
    dimension names and attributes.  (zarr warns that fixed-length strings have no v3
    specification yet; the labels are such strings, and that warning is silenced here.)"""
    from zarr.codecs import BytesCodec
    from zarr.core.metadata.v3 import ArrayV3Metadata
    from zarr.dtype import parse_data_type
    from zarr.errors import UnstableSpecificationWarning

    from .zarr_codec import C3DChunkCodec

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableSpecificationWarning)
        dtype = parse_data_type(array.dtype, zarr_format=3)
        return ArrayV3Metadata(
            shape=array.shape,
            data_type=dtype,
            chunk_grid={"name": "regular", "configuration": {"chunk_shape": array.chunks}},
            chunk_key_encoding={"name": "default", "configuration": {"separator": "/"}},
            fill_value=array.fill_value,
            codecs=[BytesCodec(endian="little"), C3DChunkCodec(configuration=array.codec)],
            attributes=array.attrs,
            dimension_names=array.dims,
            storage_transformers=(),
        )


def manifest_group(trial: VirtualTrial) -> Any:
    """A VirtualiZarr ``ManifestGroup`` of a trial: its arrays' metadata and chunk manifests."""
    from virtualizarr.manifests import ChunkManifest, ManifestArray, ManifestGroup

    arrays = {}
    for name, array in trial.arrays.items():
        entries = {
            ".".join(str(i) for i in index): {"path": trial.url, "offset": offset, "length": length}
            for index, (offset, length) in array.refs.items()
        }
        manifest = ChunkManifest(entries=entries, shape=grid_shape(array))
        arrays[name] = ManifestArray(metadata=array_metadata(array), chunkmanifest=manifest)
    return ManifestGroup(arrays=arrays, attributes=trial.attrs)


class C3DParser:
    """VirtualiZarr's parser of C3D files: a ``ManifestStore`` of one file's variables.

    Parameters
    ----------
    chunk_bytes
        Stored bytes of a data variable's chunk (a run of whole frames).
    errors
        The policy for the file's repairable quirks, as for :func:`c3dxr.open_dataset`.

    Examples
    --------
    ``virtualizarr.open_virtual_dataset("file:///data/walk.c3d", parser=C3DParser(),
    registry=ObjectStoreRegistry({"file://": LocalStore()}))``
    """

    def __init__(self, *, chunk_bytes: int = CHUNK_BYTES, errors: ErrorPolicy = "warn") -> None:
        self.chunk_bytes, self.errors = chunk_bytes, errors

    def __call__(self, url: str, registry: Any) -> Any:
        """The ``ManifestStore`` of the C3D file at ``url``, read through ``registry``.

        Parameters
        ----------
        url
            The file's URL, with its scheme (``file:///...``, ``s3://bucket/...``).
        registry
            An ``obspec_utils.registry.ObjectStoreRegistry`` that resolves the URL to a store.

        Returns
        -------
        virtualizarr.manifests.ManifestStore
            The file's variables as manifest arrays, the Dataset's attributes on the group.

        Raises
        ------
        C3DError
            A malformed file, or a quirk under ``errors="raise"``.
        """
        manifests = require("virtual", "parsing C3D files for VirtualiZarr", "virtualizarr.manifests")
        store, path = registry.resolve(url)
        source = ObjectStoreFile(store, path, url)
        trial = describe_trial(source, url=url, chunk_bytes=self.chunk_bytes, errors=self.errors)
        return manifests.ManifestStore(group=manifest_group(trial), registry=registry)
