"""OpenSim's files: TRC markers, MOT/STO tables and ExternalLoads, written and read.

Surface layer, beside :mod:`c3dxr.analysis`: these modules may import numpy, pandas, xarray and
c3dxr's public API (the analysis modules, the errors), never ``c3dxr._records`` or
``c3dxr._model``.

- :mod:`~c3dxr.opensim.trc`: TRC marker files, both ways;
- :mod:`~c3dxr.opensim.sto`: MOT/STO tables, ground reaction forces written in ExternalLoads'
  layout and any OpenSim table read;
- :mod:`~c3dxr.opensim.loads`: the ExternalLoads XML that applies a force file to a model;
- :mod:`~c3dxr.opensim.transform`: the lab -> OpenSim rotation and unit change they share;
- :mod:`~c3dxr.opensim.text`: line handling, number formatting and safe writing;
- :mod:`~c3dxr.opensim.backend`: the xarray engines ``trc`` and ``sto``.

The conventions are in docs/opensim.md.  The names below are imported on first use (PEP 562):
xarray imports :mod:`~c3dxr.opensim.backend`, and so this package, whenever it guesses an
engine, and that must not load the writers and the analysis modules they use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .loads import to_external_loads
    from .sto import grf_table, open_mot, open_sto, to_mot, to_sto
    from .transform import ROTATIONS, rotation_matrix
    from .trc import open_trc, to_trc

_LAZY = {  # name -> the module of this package that holds it
    "ROTATIONS": "transform",
    "grf_table": "sto",
    "open_mot": "sto",
    "open_sto": "sto",
    "open_trc": "trc",
    "rotation_matrix": "transform",
    "to_external_loads": "loads",
    "to_mot": "sto",
    "to_sto": "sto",
    "to_trc": "trc",
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'c3dxr.opensim' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "ROTATIONS",
    "grf_table",
    "open_mot",
    "open_sto",
    "open_trc",
    "rotation_matrix",
    "to_external_loads",
    "to_mot",
    "to_sto",
    "to_trc",
]
