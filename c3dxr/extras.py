"""The optional dependencies: which extra of ``pip install "c3dxr[NAME]"`` brings each, and the
error that names the extra when a feature needs a package that is not installed.

A surface module (beside :mod:`c3dxr.api` and :mod:`c3dxr.cli`); imports only the standard
library, so that asking whether a package is there never imports it.
"""

from __future__ import annotations

import importlib.util
from typing import NamedTuple


class Extra(NamedTuple):
    """An extra of the ``c3dxr`` distribution."""

    module: str  # the module c3dxr imports from it
    distributions: tuple[str, ...]  # what it installs (as pyproject.toml lists them)
    brings: str  # the features that need it


EXTRAS = {
    "dask": Extra("dask", ("dask", "distributed"), "lazy chunked arrays (chunks=...), open_trials(parallel=True)"),
    "zarr": Extra("zarr", ("zarr",), "zarr output (c3dxr convert -f zarr)"),
    "parquet": Extra("pyarrow", ("pyarrow",), "parquet output (c3dxr convert -f parquet)"),
    "netcdf": Extra("h5netcdf", ("h5netcdf",), "netCDF-4 output (ds.to_netcdf, c3dxr convert -f nc)"),
}


def installed(extra: str) -> bool:
    """Whether the module that ``extra`` brings can be imported (it is not imported here)."""
    return importlib.util.find_spec(EXTRAS[extra].module) is not None


def require(extra: str, feature: str) -> None:
    """Check that the package ``feature`` needs is installed.

    Parameters
    ----------
    extra
        The extra that brings it, a key of :data:`EXTRAS`.
    feature
        What the caller is about to do, for the message (``"writing zarr"``).

    Raises
    ------
    ModuleNotFoundError
        When it is not installed, with a message naming the extra to install.
    """
    if not installed(extra):
        module = EXTRAS[extra].module
        raise ModuleNotFoundError(
            f'{feature} needs the {module} package, which is not installed: pip install "c3dxr[{extra}]"',
            name=module,
        )
