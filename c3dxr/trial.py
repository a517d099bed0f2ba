"""Many trials as one Dataset along a ``trial`` dimension, labels aligned by name.

Surface layer; imports numpy, pandas, xarray, :mod:`c3dxr.api`, the model layer's chunking, the
record layer's source names, and dask when asked to.
"""

from __future__ import annotations

import functools
import os
import stat
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
import xarray as xr

from ._model.chunking import dask_chunk_bytes, frame_chunks, widest_frame_bytes
from ._records.source import describe, is_url, needs_fsspec
from .api import open_dataset
from .error import C3DError, C3DWarning, ErrorPolicy, user_stack_level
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
CHUNK_BYTES = 64 << 20  # bytes of the widest variable per natural frame chunk of a lazy stack
ON_ERROR = ("raise", "skip", "warn")  # what a file that cannot be opened does to the stack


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
    on_error: Literal["raise", "skip", "warn"] = "raise",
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
        Dask arrays with one frame chunking for the whole stack: every trial is padded to the
        longest, and ``frame`` is cut at the same places in every trial and variable, so that
        the chunks are regular.  ``{}``: 64 MiB of the widest variable per chunk (whole trials,
        as many as fit, for most studies); ``"auto"``: dask's ``array.chunk-size`` instead; an
        int, or a dict by dimension (``{"frame": 1000, "trial": 50}``), as for
        :func:`c3dxr.open_dataset` (``trial`` left out: as many as fit the chunk's bytes).
        Each chunk reads only the frames and labels its trials hold.
    parallel
        Open the files as dask tasks, on a ``dask.distributed`` cluster when a client is active.
        Without ``chunks`` each task also decodes its file, so that the decoding runs in parallel
        and the tasks return numpy arrays; with ``chunks`` the arrays stay lazy and decode wherever
        they are computed.
    on_error
        What a file that cannot be opened (malformed, missing, unreadable; or a quirk under
        ``errors="raise"``) does: ``"raise"`` its error; ``"skip"`` leaves it out, naming it
        in the stack's ``skipped_files`` attribute and the reason in ``skipped_reasons`` (the
        same order); ``"warn"`` does the same and warns (:class:`~c3dxr.C3DWarning`) for each.
    storage_options
        Options of the URLs' filesystem, as fsspec takes them.

    Returns
    -------
    xarray.Dataset
        The trials stacked along ``trial``; ``skipped_files`` and ``skipped_reasons`` attributes
        when a file was left out.

    Raises
    ------
    FileNotFoundError
        When ``paths`` names no C3D file.
    C3DError
        When a file is malformed (or has a quirk, under ``errors="raise"``) and ``on_error`` is
        ``"raise"``; when no file could be opened.
    ValueError
        ``on_error`` is none of the three.
    ImportError
        With ``parallel=True`` when dask is not installed (the message names the ``dask``
        extra); with ``chunks``, xarray's own error.
    """
    if on_error not in ON_ERROR:
        raise ValueError(f"on_error must be one of {ON_ERROR}, not {on_error!r}")
    files = _remote_files(paths, storage_options) if isinstance(paths, str) and is_url(paths) else _files(paths)
    if not files:
        raise FileNotFoundError(f"no C3D file in {paths!r}")

    def one(path: Any) -> xr.Dataset:  # lazy: the stack chunks it (dask's own chunks would not line up)
        options = storage_options if is_url(path) else None
        return as_trial(open_dataset(path, errors=errors, storage_options=options))

    def loaded(path: Any) -> xr.Dataset:
        return one(path).load()

    if parallel:
        require("dask", "open_trials(parallel=True)")
        import dask

        task = one if chunks is not None else loaded
        opened = list(dask.compute(*[dask.delayed(_attempt)(task, f, on_error, loaded=task is loaded) for f in files]))
    else:
        opened = [_attempt(one, f, on_error) for f in files]
    datasets = [o.dataset for o in opened if o.dataset is not None]
    skipped = [o.skipped for o in opened if o.skipped is not None]
    for name, reason in skipped if on_error == "warn" else ():
        warnings.warn(f"open_trials skipped {name}: {reason}", C3DWarning, stacklevel=user_stack_level())
    if not datasets:
        raise C3DError(f"none of the {len(files)} files opened; the first, {skipped[0][0]}: {skipped[0][1]}")
    if chunks is not None:
        require("dask", "open_trials(chunks=...)")
        stack = _stacked_lazily(datasets, chunks)
    else:
        _check_stack_size(datasets)
        stack = _combined(datasets)
    if skipped:
        stack.attrs["skipped_files"] = [name for name, _ in skipped]
        stack.attrs["skipped_reasons"] = [reason for _, reason in skipped]
    return stack


class Opened:
    """What opening one trial gave: its Dataset, or (the file's name, why it failed).

    A plain holder, so that ``dask.distributed`` sizing a task's result does not size the
    Dataset through its data (which reads a lazy trial whole): it counts the bytes of a loaded
    trial only."""

    def __init__(self, dataset: xr.Dataset | None, skipped: tuple[str, str] | None, *, loaded: bool) -> None:
        self.dataset, self.skipped, self.loaded = dataset, skipped, loaded

    def __sizeof__(self) -> int:
        held = self.dataset.nbytes if self.loaded and self.dataset is not None else 0
        return object.__sizeof__(self) + held


def _attempt(task: Any, path: Any, on_error: str, *, loaded: bool = False) -> Opened:
    """``task(path)``, or (the file's name, why it failed) when it fails as a bad or missing file
    does and ``on_error`` is not ``"raise"``; ``loaded``: the task loads the trial."""
    try:
        return Opened(task(path), None, loaded=loaded)
    except (C3DError, OSError) as exc:
        if on_error == "raise":
            raise
        return Opened(None, (describe(path), f"{type(exc).__name__}: {exc}"), loaded=loaded)


def _union(datasets: list[xr.Dataset], dims: Sequence[Any] = ALIGNED_DIMS) -> dict[Any, pd.Index]:
    """The index of each of ``dims`` over all trials (as the outer join makes it)."""
    out: dict[Any, pd.Index] = {}
    for dim in dict.fromkeys(dims):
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


def _stacked_lazily(datasets: list[xr.Dataset], chunks: Any) -> xr.Dataset:
    """The trials stacked along ``trial`` on the labels and frames of all of them, every data
    variable one dask array with regular chunks: ``frame`` cut at one frame chunking for the
    whole stack (every trial padded to the longest), as many trials per chunk as fit the same
    bytes (unless ``chunks`` names ``trial``), every other dimension whole unless ``chunks``
    says otherwise.  Each chunk reads the frames and labels its trial
    holds and fills the rest; nothing is read until a chunk is computed, and no mask or padding
    is made beforehand."""
    union = _union(datasets, [d for ds in datasets for d in ds.indexes])
    sizes: dict[Any, int] = {}
    for ds in datasets:  # dimensions without labels at their largest, the labelled ones as the union
        sizes.update({d: max(n, sizes.get(d, 0)) for d, n in ds.sizes.items()})
    sizes.update({dim: len(index) for dim, index in union.items()})
    frames = sizes.get("frame", 0)
    widest = widest_frame_bytes(sizes, {name: ds[name].variable for ds in datasets for name in ds.data_vars})
    natural = max(1, min(CHUNK_BYTES // widest, max(frames, 1)))  # the stack's natural chunk
    plan = frame_chunks(chunks, natural=natural, widest=widest, frames=frames, dims=(*sizes, "trial"))
    if "trial" not in plan:  # as many trials per chunk as its bytes allow: few tasks for many short trials
        budget = dask_chunk_bytes() if _asks_auto(chunks) else CHUNK_BYTES
        along = plan["frame"]
        along = max(along) if isinstance(along, tuple) else frames if along in (None, -1) else along
        plan["trial"] = max(1, min(len(datasets), budget // max(1, along * widest)))
    names = list(dict.fromkeys(name for ds in datasets for name in ds.data_vars))
    rests = [
        ds.drop_vars(list(ds.data_vars)).reindex({d: union[d] for d in union if d in ds.dims}, fill_value=FILL_VALUES)
        for ds in datasets
    ]
    stack = _combined(rests)
    return stack.assign({name: _stacked(datasets, name, union, sizes, plan) for name in names})


def _asks_auto(chunks: Any) -> bool:
    """Whether a ``chunks=`` request sizes the frame chunks to dask's ``array.chunk-size``."""
    return chunks == "auto" or (isinstance(chunks, Mapping) and chunks.get("frame") == "auto")


def _stacked(
    datasets: list[xr.Dataset],
    name: Any,
    union: dict[Any, pd.Index],
    sizes: Mapping[Any, int],
    plan: Mapping[Any, Any],
) -> xr.Variable:
    """Data variable ``name`` of every trial as one dask array (trial, ...), chunked as ``plan``
    says (a variable with no element: numpy, as dask cannot chunk it)."""
    import dask.array as da

    held = [ds[name].variable if name in ds.data_vars else None for ds in datasets]
    template = next(v for v in held if v is not None)
    shape = tuple(sizes[d] for d in template.dims)
    fill = FILL_VALUES.get(str(name), np.nan)
    trials = [
        None if var is None else PaddedTrial(var, _positions(ds, var, union), shape, fill)
        for ds, var in zip(datasets, held, strict=True)
    ]
    stack = PaddedStack(trials, shape, template.dtype, fill)
    dims = ("trial", *template.dims)
    attrs = _common_attrs([v.attrs for v in held if v is not None])
    if 0 in stack.shape:
        return xr.Variable(dims, stack[()], attrs, template.encoding)
    chunks = (plan.get("trial", 1), *(plan["frame"] if d == "frame" else plan.get(d, -1) for d in template.dims))
    data = da.from_array(stack, chunks=chunks, name=False, meta=np.empty((0,) * stack.ndim, template.dtype))
    return xr.Variable(dims, data, attrs, template.encoding)


def _positions(ds: xr.Dataset, var: xr.Variable, union: dict[Any, pd.Index]) -> dict[int, Any]:
    """Where the stack's entries are in ``var``, by axis: the trial's index of each of the
    union's labels (-1: it lacks it), or for ``frame`` and dimensions without labels the count
    of the first entries it holds.  Axes on which the trial has the stack's entries are left out."""
    positions: dict[int, Any] = {}
    for axis, dim in enumerate(var.dims):
        if dim in union and dim != "frame":
            if not ds.indexes[dim].equals(union[dim]):
                positions[axis] = ds.indexes[dim].get_indexer(union[dim])
        else:  # frame: 0, 1, ... in every trial (as_trial); the first n are its own
            positions[axis] = var.shape[axis]
    return positions


class PaddedTrial:
    """One variable of one trial on the stack's labels and frames: the entries the trial holds
    read from its lazy variable (the frames and labels asked for alone), its fill value
    elsewhere.  Picklable, as the lazy variable is."""

    def __init__(self, var: xr.Variable, positions: dict[int, Any], shape: tuple[int, ...], fill: Any) -> None:
        self.var, self.positions, self.shape, self.fill = var, positions, shape, fill

    def _own(self, axis: int, key: slice) -> tuple[np.ndarray, np.ndarray]:
        """(where in the selection, which of the trial's own entries) along one axis."""
        wanted = np.arange(self.shape[axis])[key]
        pos = self.positions.get(axis)
        if pos is None:
            return np.arange(len(wanted)), wanted
        if isinstance(pos, int):  # the trial's first ``pos``, then none
            held = np.flatnonzero(wanted < pos)
            return held, wanted[held]
        own = pos[wanted]
        held = np.flatnonzero(own >= 0)
        return held, own[held]

    def __getitem__(self, key: tuple[slice, ...]) -> np.ndarray:
        """The block ``key`` (a slice per axis) of the padded variable."""
        shape = tuple(len(range(*k.indices(n))) for n, k in zip(self.shape, key, strict=True))
        out = np.full(shape, self.fill, dtype=self.var.dtype)
        found = [self._own(axis, k) for axis, k in enumerate(key)]
        if all(len(own) for _, own in found):
            values = np.asarray(self.var[tuple(_as_slice(own) for _, own in found)].values)
            target: Any = tuple(_as_slice(place) for place, _ in found)
            if sum(not isinstance(t, slice) for t in target) > 1:  # numpy pairs arrays up, not outer
                target = np.ix_(*(place for place, _ in found))
            out[target] = values
        return out


class PaddedStack:
    """The :class:`PaddedTrial` of each trial along a first ``trial`` axis (None: the trial
    lacks the variable, all fill): what dask reads a stacked variable's chunks from."""

    def __init__(self, trials: list[PaddedTrial | None], shape: tuple[int, ...], dtype: np.dtype, fill: Any) -> None:
        self.trials, self.fill, self.dtype = trials, fill, dtype
        self.shape = (len(trials), *shape)
        self.ndim = len(self.shape)

    def __getitem__(self, key: tuple[int | slice, ...]) -> np.ndarray:
        """The block ``key`` (a slice or an int per axis, trials first: dask folds a selection
        into the read of a chunk)."""
        key = tuple(key) + (slice(None),) * (self.ndim - len(key))
        blocks = tuple(slice(k, k + 1) if isinstance(k, (int, np.integer)) else k for k in key)
        rest = tuple(slice(*k.indices(n)) for k, n in zip(blocks[1:], self.shape[1:], strict=True))
        shape = tuple(len(range(*k.indices(n))) for n, k in zip(self.shape, blocks, strict=True))
        out = np.empty(shape, dtype=self.dtype)
        for at, trial in enumerate(range(*blocks[0].indices(self.shape[0]))):
            padded = self.trials[trial]
            out[at] = np.full(shape[1:], self.fill, self.dtype) if padded is None else padded[rest]
        return out[tuple(0 if isinstance(k, (int, np.integer)) else slice(None) for k in key)]


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A run of consecutive increasing indices as a slice (read as a range), else the indices."""
    if len(index) and index[-1] - index[0] == len(index) - 1 and bool((np.diff(index) == 1).all()):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


def _combined(datasets: list[xr.Dataset]) -> xr.Dataset:
    """The trials stacked along ``trial``: outer join of the labels, missing values filled with
    FILL_VALUES, the attributes the trials share."""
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
