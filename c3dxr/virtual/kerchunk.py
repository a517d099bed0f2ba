"""Virtual-store layer: kerchunk references (zarr format 2) of a trial or of a whole study.

The references are the JSON dict of fsspec's reference file system (``{"version": 1, "refs":
...}``, docs/virtual.md §1): each array's ``.zarray`` names the ``c3dxr`` filter
(:mod:`.numcodec`) with its configuration, ``.zattrs`` its attributes and dimensions, and
each chunk key the ``[url, offset, length]`` of its bytes in the C3D file; the small
coordinates the description holds (labels, scales, events) are inlined, plain zarr.  Opened with
``xr.open_zarr("reference://", storage_options={"fo": refs}, consolidated=False)``, or saved
as JSON and named by its path as ``fo``.

Imports: the standard library, numpy, :mod:`.reference` and :mod:`.study`.
"""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Iterable
from typing import Any

import numpy as np

from .._records.source import ByteSource
from ..error import ErrorPolicy
from .chunk import CODEC_NAME
from .reference import CHUNK_BYTES, VirtualArray, VirtualTrial, describe_trial
from .study import OnError, study_trials


def _json(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"))


def _array_refs(prefix: str, array: VirtualArray, url: str) -> dict[str, Any]:
    """The entries of one array: its metadata, and its chunks' references (or, for the values
    the description holds, the chunk itself, inlined as kerchunk does: ``base64:...``)."""
    fill, held = array.fill_value, array.held_values
    zarray = {
        "zarr_format": 2,
        "shape": list(array.shape),
        "chunks": list(array.chunks),
        "dtype": array.dtype.newbyteorder("<").str if array.dtype.itemsize > 1 else array.dtype.str,
        # floats: NaN, what a missing chunk reads as; none for the others, which xarray would
        # otherwise mask (a camera mask of 0 is a value, not a gap)
        "fill_value": "NaN" if isinstance(fill, float) and np.isnan(fill) else None,
        "order": "C",
        "filters": None if held is not None else [{"id": CODEC_NAME, **array.codec}],
        "compressor": None,
        "dimension_separator": ".",
    }
    refs: dict[str, Any] = {
        f"{prefix}.zarray": _json(zarray),
        f"{prefix}.zattrs": _json({**array.attrs, "_ARRAY_DIMENSIONS": list(array.dims)}),
    }
    if held is not None:
        if held.size:
            refs[f"{prefix}0"] = "base64:" + base64.b64encode(held.astype(array.dtype).tobytes()).decode("ascii")
        return refs
    for index, (offset, length) in array.refs.items():
        refs[prefix + ".".join(str(i) for i in index)] = [url, offset, length]
    return refs


def consolidate(refs: dict[str, Any], group: str = "") -> None:
    """Add ``.zmetadata`` to a group: the metadata of everything below it, in one key.  zarr
    then opens the group without listing the reference file system (whose listing zarr's
    fsspec store asks for with a leading ``/`` that the reference file system does not know)."""
    prefix = f"{group}/" if group else ""
    metadata = {
        key[len(prefix) :]: json.loads(value)
        for key, value in refs.items()
        if key.startswith(prefix) and key.rsplit("/", 1)[-1] in (".zgroup", ".zattrs", ".zarray")
    }
    refs[f"{prefix}.zmetadata"] = _json({"zarr_consolidated_format": 1, "metadata": metadata})


def trial_refs(trial: VirtualTrial, group: str = "") -> dict[str, Any]:
    """The reference entries of one trial, its keys under ``group`` (``""``: the root), with
    the group's consolidated metadata."""
    prefix = f"{group}/" if group else ""
    refs: dict[str, Any] = {f"{prefix}.zgroup": _json({"zarr_format": 2}), f"{prefix}.zattrs": _json(trial.attrs)}
    for name, array in trial.arrays.items():
        refs.update(_array_refs(f"{prefix}{name}/", array, trial.url))
    consolidate(refs, group)
    return refs


def kerchunk_references(
    source: str | os.PathLike[str] | ByteSource,
    *,
    url: str | None = None,
    chunk_bytes: int = CHUNK_BYTES,
    errors: ErrorPolicy = "warn",
    storage_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Kerchunk references (zarr format 2) of one C3D file, its variables at the root.

    Parameters
    ----------
    source
        The file: a path, a URL fsspec understands, or an open byte source (with ``url``).
    url
        The location the references name; by default the file's own (``file://`` URL).
    chunk_bytes
        Stored bytes of a data variable's chunk (a run of whole frames).
    errors
        The policy for the file's repairable quirks, as for :func:`c3dxr.open_dataset`.
    storage_options
        Options of a URL's filesystem, as fsspec takes them (for reading it now).

    Returns
    -------
    dict
        ``{"version": 1, "refs": {...}}``, plain JSON: ``json.dump`` saves it.

    Raises
    ------
    C3DError
        A malformed file, or a quirk under ``errors="raise"``.
    """
    trial = describe_trial(source, url=url, chunk_bytes=chunk_bytes, errors=errors, storage_options=storage_options)
    return {"version": 1, "refs": trial_refs(trial)}


def study_references(
    files: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    *,
    chunk_bytes: int = CHUNK_BYTES,
    errors: ErrorPolicy = "warn",
    on_error: OnError = "raise",
    storage_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Kerchunk references of a study: one group per trial (docs/virtual.md §3).

    Parameters
    ----------
    files
        A folder (searched recursively for ``*.c3d``), or a list of paths or URLs.
    chunk_bytes
        Stored bytes of a data variable's chunk (a run of whole frames).
    errors
        The policy for the files' repairable quirks, as for :func:`c3dxr.open_dataset`.
    on_error
        ``"raise"``: a file c3dxr cannot read stops the build; ``"skip"``: it is left out and
        named, with the reason, in the root group's ``c3dxr_skipped`` attribute.
    storage_options
        Options of the URLs' filesystem, as fsspec takes them.

    Returns
    -------
    dict
        ``{"version": 1, "refs": {...}}``; the root group's ``c3dxr_trials`` attribute lists
        the groups.

    Raises
    ------
    C3DError
        A file c3dxr cannot read (``on_error="raise"``), or two files with the same group name.
    """
    refs: dict[str, Any] = {}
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
        refs.update(trial_refs(trial, name))
        names.append(name)
        parts = name.split("/")
        for depth in range(1, len(parts)):  # the folders above a trial are groups too
            refs.setdefault("/".join(parts[:depth]) + "/.zgroup", _json({"zarr_format": 2}))
    root = {"c3dxr_trials": names, **({"c3dxr_skipped": skipped} if skipped else {})}
    refs.update({".zgroup": _json({"zarr_format": 2}), ".zattrs": _json(root)})
    consolidate(refs)
    return {"version": 1, "refs": refs}
