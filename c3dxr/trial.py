"""Many trials as one Dataset along a ``trial`` dimension, labels aligned by name.

Surface layer; imports numpy, xarray, :mod:`c3dxr.api`, and dask when asked to.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ._records.source import is_url, needs_fsspec
from .api import open_dataset
from .error import ErrorPolicy

# Per-file dimensions whose entries mean different things in each trial: left out.
PER_FILE_DIMS = ("event", "header_event")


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
        try:
            import dask
        except ImportError as exc:
            raise ImportError('open_trials(parallel=True) needs dask: pip install "c3dxr[dask]"') from exc

        task = one if chunks is not None else loaded
        datasets = list(dask.compute(*[dask.delayed(task)(f) for f in files]))
    else:
        datasets = [one(f) for f in files]
    return xr.combine_nested(
        datasets,
        concat_dim="trial",
        join="outer",
        coords="different",
        data_vars="all",
        compat="equals",
        fill_value={
            "camera_masks": 0,
            "points": np.nan,
            "residuals": np.nan,
            "analogs": np.nan,
            "units": "",
            "point_type": "",
            "point_units": "",
        },
        combine_attrs=_common_attrs,
    )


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
    if isinstance(paths, (str, os.PathLike)):
        path = Path(paths)
        if path.is_dir():
            return sorted(str(p) for p in path.iterdir() if p.suffix.lower() == ".c3d")
        if path.exists():
            return [str(path)]
        return sorted(
            str(p)
            for p in Path(path.anchor or ".").glob(str(path.relative_to(path.anchor)) if path.anchor else str(path))
        )
    return [p if is_url(p) or not isinstance(p, (str, os.PathLike)) else str(p) for p in paths]
