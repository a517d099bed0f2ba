"""Many trials as one Dataset along a ``trial`` dimension, labels aligned by name.

Surface layer; imports numpy, xarray, :mod:`c3dxr.api`, and dask when asked to.
"""

from __future__ import annotations

import functools
import os
import stat
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from ._records.source import is_url, needs_fsspec
from .api import open_dataset
from .error import C3DError, ErrorPolicy
from .extras import require

# Per-file dimensions whose entries mean different things in each trial: left out.
PER_FILE_DIMS = ("event", "header_event")
ALIGNED_DIMS = ("frame", "point", "subsample", "channel")  # joined by label: the outer join pads them
FILL_VALUES: dict[str, Any] = {  # what a trial lacks reads as
    "camera_masks": 0,
    "points": np.nan,
    "residuals": np.nan,
    "analogs": np.nan,
    "units": "",
    "point_type": "",
    "point_units": "",
}
STACK_BASE = 256 << 20  # bytes an eager stack may always take ...
STACK_FACTOR = 16  # ... plus this many times the bytes its trials hold
CHUNK_BYTES = 64 << 20  # bytes per chunk of the padding that stands for a variable a trial lacks


def as_trial(ds: xr.Dataset) -> xr.Dataset:
    """One file's Dataset prepared for stacking along ``trial``.

    Frames are indexed 0, 1, ... from the trial's start (the file's frame numbers and times kept
    as ``frame_number`` and ``time``), events dropped (they differ per file), and the per-point
    and per-channel texts kept only where all trials will agree (units).

    Parameters
    ----------
    ds
        A Dataset of :func:`c3dxr.open_dataset`.

    Returns
    -------
    xarray.Dataset
        With a scalar ``source`` coordinate naming the file.
    """
    source = ds.encoding.get("source", "")
    ds = ds.drop_dims([d for d in PER_FILE_DIMS if d in ds.dims])
    numbers = ds["frame"].values
    ds = ds.drop_vars("frame").assign_coords(frame=np.arange(len(numbers)), frame_number=("frame", numbers))
    dropped = [
        c
        for c in (
            "point_description",
            "channel_description",
            "point_label",
            "channel_label",
            "channel_scale",
            "channel_offset",
            "channel_baseline",  # per file; a stack takes the ZERO frames of each trial's own frames
        )
        if c in ds.coords
    ]
    ds = ds.drop_vars(dropped).assign_coords(source=str(source))
    small = {name: ds[name].variable.load() for name in ds.coords if name not in ds.indexes}  # never dask
    empty = {name: ds[name].load() for name in ds.data_vars if ds[name].size == 0}  # dask cannot chunk size 0
    return ds.assign_coords(small).assign(empty)


def open_trials(
    paths: str | os.PathLike[str] | Sequence[Any],
    *,
    errors: ErrorPolicy = "warn",
    chunks: Any = None,
    parallel: bool = False,
    storage_options: dict[str, Any] | None = None,
) -> xr.Dataset:
    """Open many C3D files as one Dataset along ``trial``, aligned by point and channel name.

    ``paths`` is a list of files, a folder (its ``*.c3d`` files, sorted) or a glob pattern,
    local or a URL (``"s3://bucket/study/*.c3d"``, a folder URL); a list may hold paths, URLs
    and fsspec ``OpenFile`` objects.  URLs are opened with ``storage_options`` and read in
    place by ranged requests (see :func:`c3dxr.open_dataset`): nothing is downloaded whole.  A
    point or channel missing from a trial is NaN there, as are the frames past a shorter trial's
    end; ``frame`` counts from each trial's start, and ``frame_number``, ``time`` (trial, frame)
    and ``source`` (trial) say where each value came from.  Parameters that differ between the
    trials are left out of the attributes; those all trials share are kept.

    Parameters
    ----------
    paths
        A list of files, a folder (its ``*.c3d`` files, sorted) or a glob pattern, local or a
        URL; a list may hold paths, URLs and fsspec ``OpenFile`` objects.
    errors
        The quirk policy of :func:`c3dxr.open_dataset`, for every file.
    chunks
        Dask arrays, as for :func:`c3dxr.open_dataset` (``{}`` for the files' natural chunks).
    parallel
        Open the files as dask tasks, on a ``dask.distributed`` cluster when a client is active.
        Without ``chunks`` each task also decodes its file, so that the decoding runs in parallel
        and the tasks return numpy arrays; with ``chunks`` the arrays stay lazy and decode wherever
        they are computed.
    storage_options
        Options of the URLs' filesystem, as fsspec takes them.

    Returns
    -------
    xarray.Dataset
        The trials stacked along ``trial``.

    Raises
    ------
    FileNotFoundError
        When ``paths`` names no C3D file.
    C3DError
        When a file is malformed (or has a quirk, under ``errors="raise"``).
    ImportError
        With ``parallel=True`` when dask is not installed (the message names the ``dask``
        extra); with ``chunks``, xarray's own error.
    """
    files = _remote_files(paths, storage_options) if isinstance(paths, str) and is_url(paths) else _files(paths)
    if not files:
        raise FileNotFoundError(f"no C3D file in {paths!r}")

    def one(path: Any) -> xr.Dataset:
        options = storage_options if is_url(path) else None
        return as_trial(open_dataset(path, errors=errors, chunks=chunks, storage_options=options))

    def loaded(path: Any) -> xr.Dataset:
        return one(path).load()

    if parallel:
        require("dask", "open_trials(parallel=True)")
        import dask

        task = one if chunks is not None else loaded
        datasets = list(dask.compute(*[dask.delayed(task)(f) for f in files]))
    else:
        datasets = [one(f) for f in files]
    if chunks is None:
        _check_stack_size(datasets)
    else:
        datasets = _aligned_lazily(datasets)
    return xr.combine_nested(
        datasets,
        concat_dim="trial",
        join="outer",
        coords="different",
        data_vars="all",
        compat="equals",
        fill_value=FILL_VALUES,
        combine_attrs=_common_attrs,
    )


def _union(datasets: list[xr.Dataset]) -> dict[str, pd.Index]:
    """The index of each aligned dimension over all trials (as the outer join makes it)."""
    out: dict[str, pd.Index] = {}
    for dim in ALIGNED_DIMS:
        indexes = [ds.indexes[dim] for ds in datasets if dim in ds.indexes]
        if indexes:
            out[dim] = functools.reduce(lambda a, b: a.union(b), indexes)
    return out


def _stored_bytes(sizes: Mapping[Any, int]) -> int:
    """Bytes of the four data variables of a trial of these sizes (float32 points, residuals,
    analogs; uint8 camera masks)."""
    frames, points = sizes.get("frame", 0), sizes.get("point", 0)
    return frames * (points * (3 * 4 + 4 + 1) + sizes.get("subsample", 0) * sizes.get("channel", 0) * 4)


def _check_stack_size(datasets: list[xr.Dataset]) -> None:
    """Refuse an eager stack out of proportion to the trials: every trial is padded to the
    longest and to all labels, so a short file declaring many frames next to one with many
    points would ask for the product of the two."""
    union = {dim: len(index) for dim, index in _union(datasets).items()}
    stack = len(datasets) * _stored_bytes(union)
    held = sum(_stored_bytes(ds.sizes) for ds in datasets)
    if stack > STACK_BASE + STACK_FACTOR * held:
        raise C3DError(
            f"the aligned stack of {len(datasets)} trials would take {stack / 2**20:.0f} MiB for the "
            f"{held / 2**20:.0f} MiB they hold ({union.get('frame', 0)} frames x {union.get('point', 0)} points "
            f"x {union.get('channel', 0)} channels each); pass chunks={{}} to build it lazily"
        )


def _aligned_lazily(datasets: list[xr.Dataset]) -> list[xr.Dataset]:
    """The trials reindexed to the labels and frames of all of them, every data variable a dask
    array that costs only what is read: xarray's reindex of a dask array builds a mask the size
    of the result, and of a variable with no element (numpy: dask cannot chunk it) the whole
    padded array."""
    union = _union(datasets)
    out = []
    for ds in datasets:
        padded = {
            name: _padded(ds, ds[name].variable, union, FILL_VALUES.get(str(name), np.nan)) for name in ds.data_vars
        }
        rest = ds.drop_vars(list(ds.data_vars))
        rest = rest.reindex({d: union[d] for d in union if d in rest.dims}, fill_value=FILL_VALUES)
        out.append(rest.assign(padded))
    return out


def _padded(ds: xr.Dataset, var: xr.Variable, union: dict[str, pd.Index], fill: Any) -> xr.Variable:
    """``var`` as a dask array along the union of each aligned dimension: its own entries, and a
    block of ``fill`` per run of labels it lacks: lazy, no mask."""
    import dask.array as da

    data = var.data
    if not isinstance(data, da.Array):
        per_frame = max(1, int(np.prod(var.shape[1:], dtype=np.int64)) * var.dtype.itemsize)
        frames = max(1, min(var.shape[0] if var.shape else 1, CHUNK_BYTES // per_frame))
        data = da.from_array(np.asarray(data), chunks=(frames, *(max(n, 1) for n in var.shape[1:])))
    for axis, dim in enumerate(var.dims):
        if dim not in union or ds.indexes[dim].equals(union[dim]):
            continue
        positions = ds.indexes[dim].get_indexer(union[dim])
        present = positions >= 0
        if not np.array_equal(positions[present], np.arange(len(ds.indexes[dim]))):
            data = da.take(data, positions[present], axis=axis)  # the trial's own entries in the union's order
        pieces, at = [], 0
        # runs of present and missing entries: the missing ones are blocks of fill
        edges = np.flatnonzero(np.diff(present.astype(np.int8))) + 1
        for low, high in zip(np.r_[0, edges], np.r_[edges, len(present)], strict=True):
            if present[low]:
                pieces.append(data[(slice(None),) * axis + (slice(at, at + high - low),)])
                at += high - low
            else:
                shape = tuple(high - low if k == axis else n for k, n in enumerate(data.shape))
                across = int(np.prod([n for k, n in enumerate(shape) if k != axis], dtype=np.int64))
                along = max(1, CHUNK_BYTES // max(1, across * var.dtype.itemsize))
                chunks = tuple(min(n, along) if k == axis else max(n, 1) for k, n in enumerate(shape))
                pieces.append(da.full(shape, fill, dtype=var.dtype, chunks=chunks))
        data = da.concatenate(pieces, axis=axis) if pieces else data
    return xr.Variable(var.dims, data, var.attrs, var.encoding)


def _common_attrs(attrs: list[dict[str, Any]], context: Any = None) -> dict[str, Any]:
    """The attributes every trial has with the same value."""
    first, *others = attrs
    return {k: v for k, v in first.items() if all(k in o and _same(o[k], v) for o in others)}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    return bool(a == b)


def _remote_files(url: str, storage_options: dict[str, Any] | None) -> list[Any]:
    """The files a URL names, as fsspec OpenFiles sorted by path: a glob's matches, a folder's
    ``*.c3d`` files, or the one file."""
    fsspec = needs_fsspec()
    fs, path = fsspec.core.url_to_fs(url, **(storage_options or {}))
    if not any(c in path for c in "*?[") and fs.isdir(path):
        path = path.rstrip("/") + "/*.c3d"
    elif not any(c in path for c in "*?["):
        return list(fsspec.open_files(url, **(storage_options or {})))
    matches = fs.glob(path, detail=True)  # one listing; its entries say which are files
    return [fsspec.core.OpenFile(fs, name) for name, info in sorted(matches.items()) if info.get("type") == "file"]


def _files(paths: str | os.PathLike[str] | Sequence[Any]) -> list[Any]:
    """The files to open: a folder's or a pattern's regular ``*.c3d`` files only (a FIFO or a
    device of that name would block the reading, or never end); a list as given."""
    if isinstance(paths, (str, os.PathLike)):
        path = Path(paths)
        if path.is_dir():
            return sorted(str(p) for p in path.iterdir() if p.suffix.lower() == ".c3d" and _regular(p))
        if path.exists():
            return [str(path)]
        return sorted(
            str(p)
            for p in Path(path.anchor or ".").glob(str(path.relative_to(path.anchor)) if path.anchor else str(path))
            if _regular(p)
        )
    return [p if is_url(p) or not isinstance(p, (str, os.PathLike)) else str(p) for p in paths]


def _regular(path: Path) -> bool:
    """Whether ``path`` is (or links to) a regular file: checked without opening it."""
    try:
        return stat.S_ISREG(path.stat().st_mode)
    except OSError:
        return False
