"""The public functions: open_dataset, to_c3d and to_netcdf.

Surface layer; imports the model and record layers and :mod:`c3dxr.error`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from ._model.chunking import chunk_dataset
from ._model.decode import dataset_from_file
from ._model.encode import records_from_dataset
from ._records.reader import C3DFile
from ._records.sink import writable_path, write_target
from ._records.source import describe, local_path
from ._records.writer import ScaleMisfit, encode_file, write_file
from .error import ErrorPolicy
from .extras import require

if TYPE_CHECKING:
    import xarray as xr


def open_dataset(
    source: str | os.PathLike[str] | bytes | bytearray | memoryview | Any,
    *,
    errors: ErrorPolicy = "warn",
    drop_variables: Iterable[str] | None = None,
    chunks: Any = None,
    storage_options: dict[str, Any] | None = None,
) -> xr.Dataset:
    """Open a C3D file as a labelled :class:`xarray.Dataset` (docs/data-model.md).

    Only the header and parameters are read; the data variables decode the frames asked for
    when indexed, or all of them on ``.load()``.

    Parameters
    ----------
    source
        Where the file is: a local path (opened, and read as needed); ``bytes``, ``bytearray`` or
        ``memoryview``; a binary file object (read in place when it can seek, from its byte 0;
        a stream that cannot seek is read to its end at once); an fsspec ``OpenFile``; or a URL
        that fsspec understands (``s3://``, ``https://``, ``zip://member.c3d::archive.zip``,
        ``memory://``, chained URLs), read by ranged requests (docs/remote.md).
    errors
        What happens to a repairable quirk of the file: ``"raise"`` refuses it with
        :class:`~c3dxr.C3DError`, ``"warn"`` repairs it with a :class:`~c3dxr.C3DWarning`,
        ``"ignore"`` repairs it silently.  Malformed files that cannot be repaired always raise.
    drop_variables
        Variables to leave out.
    chunks
        Dask arrays instead of lazy numpy ones, with one chunking along ``frame`` for every
        variable and coordinate: ``{}`` the file's natural chunk (64 MiB of stored frames);
        ``"auto"`` as many frames as keep the widest variable's chunk within dask's
        ``array.chunk-size``; a dict by dimension (``frame`` left out: the natural chunk;
        ``"auto"`` for another dimension: whole); an int, along every dimension (docs/reading.md,
        "Chunks").  Needs dask (``c3dxr[dask]``).
    storage_options
        Options of a URL's filesystem (credentials, ``endpoint_url``, …), as fsspec takes them.

    Returns
    -------
    xarray.Dataset
        Lazy; ``ds.close()`` (or leaving ``with open_dataset(...) as ds:``) releases the file's
        descriptor, and a later read opens the file again and checks it is the same file.

    Raises
    ------
    C3DError
        The file is empty, malformed, or changed after opening; or a quirk under ``errors="raise"``.
    FileNotFoundError
        No file at the path or URL.
    ImportError
        A URL or OpenFile without fsspec (the message names the extra ``c3dxr[remote]``), or
        ``chunks`` without dask (``c3dxr[dask]``).
    TypeError
        ``source`` is none of the kinds above.
    """
    if chunks is not None:
        require("dask", "open_dataset(chunks=...)")
        from dask.base import tokenize

        lazy = open_dataset(source, errors=errors, drop_variables=drop_variables, storage_options=storage_options)
        path = local_path(source)
        identity: Any = source
        if path is not None:  # a local file: its path, and what tells a rewritten file from it
            stat = os.stat(path)
            identity = (os.path.abspath(path), stat.st_mtime_ns, stat.st_size)
        token = tokenize(identity, errors, sorted(drop_variables or ()), storage_options, chunks)
        return chunk_dataset(lazy, chunks, token=token)
    c3d = C3DFile.open(source, errors=errors, storage_options=storage_options)
    try:
        ds = dataset_from_file(c3d)
    except BaseException:
        c3d.close()
        raise
    ds.encoding["source"] = describe(source)
    if drop_variables is not None:
        ds = ds.drop_vars(list(drop_variables), errors="ignore")
    ds.set_close(c3d.close)
    return ds


def to_c3d(
    ds: xr.Dataset,
    target: str | os.PathLike[str] | Any,
    *,
    processor: str | None = None,
    storage: str | None = None,
    overwrite: bool = False,
    fsync: bool = True,
    storage_options: dict[str, Any] | None = None,
) -> None:
    """Write a Dataset of the docs/data-model.md shape as a C3D file.

    Parameters
    ----------
    ds
        The Dataset (as :func:`open_dataset` gives, sliced, edited or built from scratch).
    target
        A local path; a binary file object (``BytesIO``, a file opened ``"wb"``), written at
        its position; an fsspec ``OpenFile``; or a URL (``s3://…``, ``memory://…``).
    processor
        ``"intel"``, ``"dec"`` or ``"mips"``; default the one the data came from
        (``c3d_processor``), else Intel.
    storage
        ``"float"`` or ``"integer"``; default the one the data came from, else float.
    overwrite
        Replace an existing file (a path, OpenFile or URL); a file object is always written.
    fsync
        For a local path: flush the temporary file to the disk before the rename.
    storage_options
        Options of a URL's filesystem, as fsspec takes them.

    Raises
    ------
    C3DError
        The Dataset cannot become C3D (nothing is written, whatever the target).
    FileExistsError
        The target exists and ``overwrite`` is False.

    Notes
    -----
    Integer storage keeps the Dataset's scales (POINT:SCALE, ``channel_scale`` and
    ``channel_offset``) where its values fit them: it tries them first, and if a value does not
    fit, writes again with scales chosen from the values' ranges.  The records are built and
    checked first.  A lazy or dask-backed Dataset is read a run of frames at a time (about
    4 MB) as it is encoded, and its ranges, when the scales are fitted, in one pass before: its
    memory stays bounded whatever its size (docs/writing.md, "Long recordings").  To a local
    path (a ``file://`` URL or a local OpenFile too) the data section
    is then encoded piece by piece into a temporary file beside the target, which is flushed
    to the disk (``os.fsync``) and renamed over it, so a failure at any point leaves the path as
    it was; ``fsync=False`` skips the flush, which is most of the time of a write to a fast
    disk: for batches of files that can be written again, as a crash of the machine soon after
    may then leave the file empty or incomplete.  A file object that can seek, positioned at
    its end, is written piece by piece too and cut back to where it was if the write fails; to
    another file object or a URL the whole file is encoded in memory first and written in one
    call (one upload for an object store, which appears whole or not at all); see
    docs/remote.md §4.  Anything but a Dataset raises
    :class:`TypeError`, and a local folder that does not exist :class:`FileNotFoundError`
    naming it.  An existing file is replaced only with
    ``overwrite=True`` (without it, neither is a file created meanwhile by another writer, nor a
    symbolic link); with it, a local symbolic link is written through, and a replaced file
    keeps its permission bits.  A writer killed midway leaves a temporary file that
    :func:`c3dxr.remove_stale_temporaries` removes.
    """
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        kind = type(ds).__name__
        hint = " (a DataArray becomes one with .to_dataset())" if isinstance(ds, xr.DataArray) else ""
        raise TypeError(f"to_c3d writes an xarray.Dataset of c3dxr's shape, not a {kind}{hint}")
    path = writable_path(target)

    def write(records: Any) -> None:
        if path is not None:
            write_file(path, encode_file(records), overwrite=overwrite, fsync=fsync)
        else:
            write_target(target, encode_file(records), overwrite=overwrite, storage_options=storage_options)

    try:  # the Dataset's own integer scales, unchecked: a round trip's values fit them
        write(records_from_dataset(ds, processor=processor, storage=storage, fit_scales=False))
    except ScaleMisfit:  # a value they cannot store: scales fitted to the values' ranges
        write(records_from_dataset(ds, processor=processor, storage=storage))


NETCDF3_ENGINES = ("scipy",)
NETCDF3_FORMATS = ("NETCDF3_64BIT", "NETCDF3_CLASSIC")


def netcdf3_obstacle(ds: xr.Dataset) -> str | None:
    """What in ``ds`` netCDF-3 (xarray's scipy engine, or a ``NETCDF3_*`` format) cannot store, or None.

    The attributes of :func:`open_dataset` are netCDF-3 types (one string, signed numbers; its
    uint8 and int64 variables are written as int8 and int32, and read back so).  What is left: a dimension of
    length 0 (a file without events, analog channels, ...), which netCDF-3 has no way to say
    (length 0 marks its one unlimited dimension: scipy then writes a file it cannot read back),
    and what a user may add: a list of strings or an unsigned or 64-bit number above the
    signed 32-bit range in an attribute."""
    import numpy as np

    empty = [str(name) for name, size in ds.sizes.items() if size == 0]
    if empty:
        return f"the dimension{'s' if len(empty) > 1 else ''} {', '.join(empty)} {'have' if len(empty) > 1 else 'has'} length 0"
    holders = [("the Dataset", ds.attrs)] + [(f"variable {name}", v.attrs) for name, v in ds.variables.items()]
    for where, attrs in holders:
        for key, value in attrs.items():
            if isinstance(value, (list, tuple)) and any(isinstance(v, str) for v in value):
                return f"attribute {key!r} of {where} is a list of strings"
            if isinstance(value, (np.ndarray, np.generic)) and value.dtype.kind in "iu" and value.size:
                if value.max() > np.iinfo(np.int32).max or value.min() < np.iinfo(np.int32).min:
                    return f"attribute {key!r} of {where} holds {value.dtype} values outside the signed 32-bit range"
    return None


def to_netcdf(
    ds: xr.Dataset, path: str | os.PathLike[str], *, engine: str | None = None, format: str | None = None
) -> None:
    """Write a Dataset of c3dxr as netCDF (C3D -> netCDF -> C3D loses nothing).

    Parameters
    ----------
    ds
        The Dataset.
    path
        The file to write.
    engine, format
        As for :meth:`xarray.Dataset.to_netcdf`.

    ``engine`` defaults to ``"h5netcdf"``, installed with c3dxr: netCDF-4 holds every Dataset
    c3dxr makes.  A Dataset of :func:`open_dataset` writes through ``ds.to_netcdf`` with any
    engine (h5netcdf, netcdf4, scipy) and reads back identical, except that netCDF-3
    (``engine="scipy"``, or a ``NETCDF3_*`` ``format``) has no dimension of length 0, which
    most files have (no events, no header events, no analog channels): this function then
    raises :class:`~c3dxr.C3DError` saying which and what to use instead, where xarray's scipy
    engine writes a file it cannot read back.

    Raises
    ------
    C3DError
        netCDF-3 asked for, and something it cannot hold (see :func:`netcdf3_obstacle`).
    """
    from .error import C3DError

    engine = engine or ("scipy" if format in NETCDF3_FORMATS else "h5netcdf")
    if engine in NETCDF3_ENGINES or format in NETCDF3_FORMATS:
        obstacle = netcdf3_obstacle(ds)
        if obstacle is not None:
            raise C3DError(
                f"netCDF-3 (engine {engine!r}) cannot store this Dataset: {obstacle}. Write netCDF-4 with "
                'engine="h5netcdf" (installed with c3dxr; pip install "c3dxr" or pip install h5netcdf) or "netcdf4"'
            )
    ds.to_netcdf(path, engine=engine, format=format)  # type: ignore[call-overload]
