"""The optional dependencies: which extra of ``pip install "c3dxr[NAME]"`` brings each, and the
error that names the extra when a feature needs a package that is not installed.

Shared by every layer, like :mod:`c3dxr.error` (the record layer's URL sources, the analysis
modules, :mod:`c3dxr.view`, the surfaces); imports only the standard library, and an optional
package only when :func:`require` is asked for it.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType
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
    "plot": Extra("matplotlib", ("matplotlib",), "quick plots (ds.c3d.plot, plot_cycles, plot_forces)"),
    "viewer": Extra("plotly", ("plotly",), "the 3D viewer (ds.c3d.view, c3dxr view)"),
    "analysis": Extra("scipy", ("scipy",), "filters, gap fills and EMG (ds.c3d.lowpass, fill_gaps, emg_*)"),
    "remote": Extra("fsspec", ("fsspec", "aiohttp", "s3fs"), "URLs, archives and object stores (https://, s3://)"),
    "virtual": Extra(
        "zarr",
        ("zarr", "numcodecs", "virtualizarr", "icechunk"),
        "virtual zarr stores of C3D files (c3dxr.virtual: kerchunk references, VirtualiZarr, Icechunk)",
    ),
}


def installed(extra: str) -> bool:
    """Whether the module that ``extra`` brings can be imported (it is not imported here)."""
    return importlib.util.find_spec(EXTRAS[extra].module) is not None


def require(extra: str, feature: str, module: str | None = None) -> ModuleType:
    """Import an optional dependency, or say which extra installs it.

    Parameters
    ----------
    extra
        The extra that brings it, a key of :data:`EXTRAS`.
    feature
        What the caller is about to do, for the message (``"writing zarr"``).
    module
        The module to import (``"matplotlib.pyplot"``); by default the extra's own.

    Returns
    -------
    ModuleType
        The imported module.

    Raises
    ------
    ModuleNotFoundError
        When it is not installed, with a message naming the extra to install.
    """
    name = EXTRAS[extra].module if module is None else module
    try:
        return importlib.import_module(name)
    except ImportError as error:
        top = name.split(".")[0]
        raise ModuleNotFoundError(
            f'{feature} needs the {top} package, which is not installed: pip install "c3dxr[{extra}]"', name=top
        ) from error
