"""The public functions: open_dataset, to_c3d and to_netcdf."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ._model.decode import dataset_from_file
from ._model.encode import records_from_dataset
from ._records.reader import C3DFile
from ._records.writer import ScaleMisfit, encode_file, write_file
from .error import ErrorPolicy

if TYPE_CHECKING:
    import xarray as xr


def open_dataset(
    path: str | os.PathLike[str],
    *,
    errors: ErrorPolicy = "warn",
    drop_variables: Iterable[str] | None = None,
    chunks: Any = None,
) -> xr.Dataset:
    """Open a C3D file as a labelled :class:`xarray.Dataset` (design.md §1).

    Only the header and parameters are read; the data variables decode the frames asked for
    when indexed, or all of them on ``.load()``.  ``chunks`` (as for :func:`xarray.open_dataset`:
    ``{}`` for the natural chunks, ``"auto"``, a dict) gives dask arrays instead.

    ``errors`` decides what happens to a repairable quirk of the file: ``"raise"`` refuses it
    with :class:`~c3dxr.C3DError`, ``"warn"`` repairs it with a :class:`~c3dxr.C3DWarning`,
    ``"ignore"`` repairs it silently.  Malformed files that cannot be repaired always raise.
    ``path`` is a path: bytes and streams raise :class:`TypeError`, as the xarray engine does.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(
            f"c3dxr opens C3D files by path (a str or os.PathLike), not {type(path).__name__}: "
            "write the bytes to a file and open that"
        )
    if chunks is not None:
        import xarray as xr

        return xr.open_dataset(path, engine="c3d", chunks=chunks, errors=errors, drop_variables=drop_variables)
    with C3DFile.open(path, errors=errors) as c3d:
        ds = dataset_from_file(c3d)
    ds.encoding["source"] = str(path)
    if drop_variables is not None:
        ds = ds.drop_vars(list(drop_variables), errors="ignore")
    return ds


def to_c3d(
    ds: xr.Dataset,
    path: str | os.PathLike[str],
    *,
    processor: str | None = None,
    storage: str | None = None,
    overwrite: bool = False,
    fsync: bool = True,
) -> None:
    """Write a Dataset of the design.md §1 shape as a C3D file.

    ``processor`` ("intel", "dec" or "mips") and ``storage`` ("float" or "integer") default to
    the ones the data came from (``c3d_processor`` / ``c3d_storage``), else Intel float.
    Integer storage keeps the Dataset's scales (POINT:SCALE, ``channel_scale`` and
    ``channel_offset``) where its values fit them: it tries them first, and if a value does not
    fit, writes again with scales chosen from the values' ranges.  The records are built and
    checked first; the data section is then encoded piece by piece into
    a temporary file beside ``path``, which is flushed to the disk (``os.fsync``) and renamed
    over ``path``, so a failure at any point leaves ``path`` as it was.  An existing file is
    replaced only with ``overwrite=True``.  ``fsync=False`` skips the flush, which is most of
    the time of a write to a fast disk: for batches of files that can be written again, as a
    crash of the machine soon after may then leave ``path`` empty or incomplete.  A Dataset
    that cannot become C3D raises :class:`~c3dxr.C3DError`; anything but a Dataset raises
    :class:`TypeError`, and a folder that does not exist :class:`FileNotFoundError` naming it.
    """
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        kind = type(ds).__name__
        hint = " (a DataArray becomes one with .to_dataset())" if isinstance(ds, xr.DataArray) else ""
        raise TypeError(f"to_c3d writes an xarray.Dataset of c3dxr's shape, not a {kind}{hint}")
    folder = Path(path).parent
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {os.fspath(path)}: the folder {folder} does not exist")
    try:  # the Dataset's own integer scales, unchecked: a round trip's values fit them
        records = records_from_dataset(ds, processor=processor, storage=storage, fit_scales=False)
        write_file(path, encode_file(records), overwrite=overwrite, fsync=fsync)
    except ScaleMisfit:  # a value they cannot store: scales fitted to the values' ranges
        records = records_from_dataset(ds, processor=processor, storage=storage)
        write_file(path, encode_file(records), overwrite=overwrite, fsync=fsync)


NETCDF3_ENGINES = ("scipy",)
NETCDF3_FORMATS = ("NETCDF3_64BIT", "NETCDF3_CLASSIC")


def netcdf3_obstacle(ds: xr.Dataset) -> str | None:
    """What in ``ds`` netCDF3 (xarray's scipy engine) cannot store, or None.

    netCDF3 attributes are one string or a 1-D array of signed numbers: a list of strings
    (POINT:LABELS beyond the coordinates, EVENT_CONTEXT:LABELS, …) and the unsigned 16-bit
    counts of ``ds.attrs`` have no netCDF3 form."""
    import numpy as np

    holders = [("the Dataset", ds.attrs)] + [(f"variable {name}", v.attrs) for name, v in ds.variables.items()]
    for where, attrs in holders:
        for key, value in attrs.items():
            if isinstance(value, (list, tuple)) and any(isinstance(v, str) for v in value):
                return f"attribute {key!r} of {where} is a list of strings"
            if isinstance(value, (np.ndarray, np.generic)) and value.dtype.kind == "u":
                return f"attribute {key!r} of {where} is unsigned ({value.dtype})"
    return None


def to_netcdf(
    ds: xr.Dataset, path: str | os.PathLike[str], *, engine: str | None = None, format: str | None = None
) -> None:
    """Write a Dataset of c3dxr as netCDF-4 (C3D -> netCDF -> C3D loses nothing).

    Parameters
    ----------
    ds
        The Dataset.
    path
        The file to write.
    engine, format
        As for :meth:`xarray.Dataset.to_netcdf`.

    ``engine`` defaults to ``"h5netcdf"``, installed with c3dxr (netCDF-4 holds every attribute
    c3dxr makes: lists of strings, unsigned counts).  netCDF3 (``engine="scipy"``, or a
    ``NETCDF3_*`` ``format``) cannot: then, unless the Dataset has none of those, this raises
    :class:`~c3dxr.C3DError` saying which attribute and what to use instead, where xarray
    would fail with a bare ``KeyError`` from scipy.

    Raises
    ------
    C3DError
        netCDF3 asked for, and an attribute it cannot hold.
    """
    from .error import C3DError

    engine = engine or ("scipy" if format in NETCDF3_FORMATS else "h5netcdf")
    if engine in NETCDF3_ENGINES or format in NETCDF3_FORMATS:
        obstacle = netcdf3_obstacle(ds)
        if obstacle is not None:
            raise C3DError(
                f"netCDF3 (engine {engine!r}) cannot store this Dataset: {obstacle}. Write netCDF-4 with "
                'engine="h5netcdf" (installed with c3dxr; pip install "c3dxr" or pip install h5netcdf) or "netcdf4"'
            )
    ds.to_netcdf(path, engine=engine, format=format)  # type: ignore[call-overload]
