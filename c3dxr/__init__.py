"""c3dxr: C3D motion-capture files as labelled xarray Datasets.

The public surface is this package's top level (:func:`open_dataset`, :func:`to_c3d`,
:func:`open_trials`, :func:`show_versions`, the errors), the ``ds.c3d`` accessor, the xarray backend and the
command line; the analysis modules are :mod:`c3dxr.analysis`.  Everything but the errors
and the accessor is imported on first use (PEP 562), so that ``import c3dxr.backend``, which
xarray does for every installed engine, stays light.  The analysis modules' import paths from
before they moved into :mod:`c3dxr.analysis` (``c3dxr.resample``, ``c3dxr.table``,
``c3dxr.event``, ``c3dxr.gap``, and ``c3dxr.platform`` for :mod:`c3dxr.analysis.forceplate`)
still import them, through :class:`_ModuleAliases`.  The layers are described in
``docs/internals.md``.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from importlib.metadata import PackageNotFoundError, version
from types import ModuleType
from typing import TYPE_CHECKING, Any

from . import accessor as _accessor  # noqa: F401  (registers ds.c3d)
from .error import C3DError, C3DWarning

if TYPE_CHECKING:
    from . import opensim, virtual
    from ._records.writer import remove_stale_temporaries
    from .analysis import event, forceplate, gap, resample, table
    from .api import open_dataset, to_c3d
    from .appender import C3DWriter
    from .opensim import open_mot, open_sto, open_trc
    from .trial import open_trials
    from .versions import show_versions

try:
    __version__ = version("c3dxr")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

# name -> (module, attribute or None for the module itself)
_LAZY = {
    "open_dataset": ("c3dxr.api", "open_dataset"),
    "to_c3d": ("c3dxr.api", "to_c3d"),
    "C3DWriter": ("c3dxr.appender", "C3DWriter"),
    "remove_stale_temporaries": ("c3dxr._records.writer", "remove_stale_temporaries"),
    "open_trials": ("c3dxr.trial", "open_trials"),
    # OpenSim's text formats (c3dxr.opensim)
    "opensim": ("c3dxr.opensim", None),
    "open_trc": ("c3dxr.opensim.trc", "open_trc"),
    "open_mot": ("c3dxr.opensim.sto", "open_sto"),
    "open_sto": ("c3dxr.opensim.sto", "open_sto"),
    "show_versions": ("c3dxr.versions", "show_versions"),
    # C3D files as virtual zarr stores (the virtual extra)
    "virtual": ("c3dxr.virtual", None),
}


# old module path -> where the module is now (no file at the old path: c3dxr/platform.py shadowed
# the standard library's platform module for code run from inside the package folder)
_MOVED = {
    "c3dxr.event": "c3dxr.analysis.event",
    "c3dxr.forceplate": "c3dxr.analysis.forceplate",
    "c3dxr.platform": "c3dxr.analysis.forceplate",
    "c3dxr.gap": "c3dxr.analysis.gap",
    "c3dxr.resample": "c3dxr.analysis.resample",
    "c3dxr.table": "c3dxr.analysis.table",
}
# the analysis modules as attributes too: c3dxr.resample, c3dxr.platform (the old name of forceplate), ...
_LAZY.update({old.removeprefix("c3dxr."): (new, None) for old, new in _MOVED.items()})


class _ModuleAliases(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``import c3dxr.resample`` (and the others of ``_MOVED``) gives the module at its new path:
    the same module object, under both names in ``sys.modules``."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        return importlib.util.spec_from_loader(fullname, self) if fullname in _MOVED else None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(_MOVED[spec.name])

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the module was executed under its new name."""


if not any(isinstance(finder, _ModuleAliases) for finder in sys.meta_path):
    sys.meta_path.append(_ModuleAliases())


def __getattr__(name: str) -> Any:
    try:
        module, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'c3dxr' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "C3DError",
    "C3DWriter",
    "C3DWarning",
    "__version__",
    "event",
    "forceplate",
    "gap",
    "open_dataset",
    "open_mot",
    "open_sto",
    "open_trc",
    "open_trials",
    "opensim",
    "remove_stale_temporaries",
    "resample",
    "show_versions",
    "table",
    "to_c3d",
    "virtual",
]
