"""Virtual-store layer: a study written into an Icechunk repository, its frames as virtual chunks.

:func:`study_to_icechunk` writes each trial of a study (:mod:`.study`) as a zarr v3 group of a
writable Icechunk store: its arrays with the metadata of :func:`~.parser.array_metadata`
(codecs ``[bytes, c3dxr]``), and each chunk as a virtual reference to its byte range in the
C3D file; the small coordinates the description holds (labels, scales, events) are written as
real chunks, with no codec.  The caller makes the repository (with a virtual chunk container
for the files' location) and commits the session: docs/virtual.md §3.  The references carry the time of
writing (rounded up to the second) as their checksum, so Icechunk refuses to read a file
modified afterwards.

Imports: zarr and icechunk (inside the function), :mod:`c3dxr.extras`, :mod:`.parser`,
:mod:`.reference` and :mod:`.study`.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable
from datetime import datetime, timedelta, timezone
from typing import Any

from ..error import ErrorPolicy
from ..extras import require
from .parser import array_metadata
from .reference import CHUNK_BYTES
from .study import OnError, study_trials


def study_to_icechunk(
    files: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    store: Any,
    *,
    chunk_bytes: int = CHUNK_BYTES,
    errors: ErrorPolicy = "warn",
    on_error: OnError = "raise",
    storage_options: dict[str, Any] | None = None,
) -> list[str]:
    """Write a study into an Icechunk store: one group per trial, its frames virtual references.

    Parameters
    ----------
    files
        A folder (searched recursively for ``*.c3d``), or a list of paths or URLs.
    store
        A writable ``icechunk.IcechunkStore`` (``repository.writable_session(branch).store``);
        the caller commits the session.  Its repository needs a virtual chunk container whose
        prefix holds the files' URLs (``file:///...`` for local files).
    chunk_bytes
        Stored bytes of a data variable's chunk (a run of whole frames).
    errors
        The policy for the files' repairable quirks, as for :func:`c3dxr.open_dataset`.
    on_error
        ``"raise"``: a file c3dxr cannot read stops the writing; ``"skip"``: it is left out and
        named, with the reason, in the root group's ``c3dxr_skipped`` attribute.
    storage_options
        Options of the URLs' filesystem, as fsspec takes them (for reading them now).

    Returns
    -------
    list of str
        The groups written, also in the root group's ``c3dxr_trials`` attribute.

    Raises
    ------
    C3DError
        A file c3dxr cannot read (``on_error="raise"``), or two files with the same group name.
    ModuleNotFoundError
        zarr or icechunk is not installed (the message names the extra ``c3dxr[virtual]``).
    """
    zarr = require("virtual", "writing an Icechunk store", "zarr")
    icechunk = require("virtual", "writing an Icechunk store", "icechunk")
    from zarr.errors import UnstableSpecificationWarning

    # Icechunk keeps whole seconds: the next one, so that a file written in this second passes
    written = datetime.now(timezone.utc).replace(microsecond=0) + timedelta(seconds=1)
    root = zarr.open_group(store, mode="a", zarr_format=3)
    names: list[str] = []
    skipped: dict[str, str] = {}
    for name, trial in study_trials(
        files,
        chunk_bytes=chunk_bytes,
        errors=errors,
        on_error=on_error,
        storage_options=storage_options,
        skipped=skipped,
    ):
        group = root.require_group(name)
        group.attrs.update(trial.attrs)
        for array_name, array in trial.arrays.items():
            metadata = array_metadata(array)
            held = array.held_values  # small coordinates: written as they are, no codec
            with warnings.catch_warnings():  # fixed-length strings: see array_metadata
                warnings.simplefilter("ignore", UnstableSpecificationWarning)
                created = group.create_array(
                    array_name,
                    shape=metadata.shape,
                    dtype=metadata.data_type,
                    chunks=metadata.chunks,
                    fill_value=metadata.fill_value,
                    serializer=metadata.codecs[0],
                    compressors=None if held is not None else metadata.codecs[1:],
                    filters=None,
                    dimension_names=metadata.dimension_names,
                    attributes=metadata.attributes,
                    overwrite=True,
                )
            if held is not None:
                if held.size:
                    created[...] = held
                continue
            chunks = [
                icechunk.VirtualChunkSpec(list(index), trial.url, offset, length, last_updated_at_checksum=written)
                for index, (offset, length) in array.refs.items()
            ]
            if chunks:
                store.set_virtual_refs(f"{name}/{array_name}", chunks)
        names.append(name)
    root.attrs.update({"c3dxr_trials": names, **({"c3dxr_skipped": skipped} if skipped else {})})
    return names
