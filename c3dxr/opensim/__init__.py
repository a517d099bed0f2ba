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

The conventions are in docs/opensim.md.
"""

from __future__ import annotations

from .loads import to_external_loads
from .sto import grf_table, open_mot, open_sto, to_mot, to_sto
from .transform import ROTATIONS, rotation_matrix
from .trc import open_trc, to_trc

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
