"""xarray engines for OpenSim's files: ``xr.open_dataset(path, engine="trc")`` (TRC markers, as
:func:`c3dxr.open_trc`) and ``engine="sto"`` (MOT/STO tables, as :func:`c3dxr.open_sto`).

Surface layer, like :mod:`c3dxr.backend`: xarray instantiates every installed engine when it
guesses one, so the entrypoints have no-argument constructors and the readers are imported on
first use (importing the package ``c3dxr.opensim`` adds about 30 ms to ``import c3dxr``: numpy
and xarray only).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

from xarray.backends import BackendEntrypoint

from ..error import ErrorPolicy

TRC_SUFFIXES = (".trc",)
STO_SUFFIXES = (".mot", ".sto")
TRC_MAGIC = b"PathFileType"


def _path(filename_or_obj: Any, engine: str) -> str | os.PathLike[str]:
    if not isinstance(filename_or_obj, (str, os.PathLike)):
        raise TypeError(f"the {engine} engine opens paths, not {type(filename_or_obj).__name__}")
    return filename_or_obj


def _dropped(ds: Any, drop_variables: Iterable[str] | None) -> Any:
    return ds if drop_variables is None else ds.drop_vars(list(drop_variables), errors="ignore")


class TRCBackendEntrypoint(BackendEntrypoint):
    """xarray engine ``"trc"`` for TRC marker files: a Dataset of the C3D shape, with the
    keywords of :func:`c3dxr.open_trc` (``rotation`` to undo, ``units``, ``errors``)."""

    description = "Open TRC marker files (OpenSim, markerless pipelines) as C3D-shaped Datasets"
    url = "https://github.com/c3dxr/c3dxr"
    open_dataset_parameters = ("filename_or_obj", "drop_variables", "rotation", "units", "errors")

    def open_dataset(  # type: ignore[override]
        self,
        filename_or_obj: Any,
        *,
        drop_variables: Iterable[str] | None = None,
        rotation: str | Any | None = None,
        units: str | None = None,
        errors: ErrorPolicy = "warn",
    ) -> Any:
        from .trc import open_trc

        ds = open_trc(_path(filename_or_obj, "trc"), rotation=rotation, units=units, errors=errors)
        return _dropped(ds, drop_variables)

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        if not isinstance(filename_or_obj, (str, os.PathLike)):
            return False
        if str(filename_or_obj).lower().endswith(TRC_SUFFIXES):
            return True
        try:
            with open(filename_or_obj, "rb") as f:
                return f.read(len(TRC_MAGIC)) == TRC_MAGIC
        except OSError:
            return False


class STOBackendEntrypoint(BackendEntrypoint):
    """xarray engine ``"sto"`` for OpenSim's MOT/STO tables: a variable per column along ``time``."""

    description = "Open OpenSim MOT/STO tables (kinematics, dynamics, forces) along time"
    url = "https://github.com/c3dxr/c3dxr"
    open_dataset_parameters = ("filename_or_obj", "drop_variables")

    def open_dataset(  # type: ignore[override]
        self,
        filename_or_obj: Any,
        *,
        drop_variables: Iterable[str] | None = None,
    ) -> Any:
        from .sto import open_sto

        return _dropped(open_sto(_path(filename_or_obj, "sto")), drop_variables)

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        return isinstance(filename_or_obj, (str, os.PathLike)) and str(filename_or_obj).lower().endswith(STO_SUFFIXES)
