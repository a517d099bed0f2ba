"""OpenSim's text formats: TRC marker files and MOT/STO tables, both ways.

Surface layer, beside :mod:`c3dxr.analysis`: these modules may import numpy, pandas, xarray and
c3dxr's public API (the analysis modules, the errors), never ``c3dxr._records`` or
``c3dxr._model``.  :mod:`~c3dxr.opensim.trc` writes and reads TRC files,
:mod:`~c3dxr.opensim.sto` MOT/STO tables (ground reaction forces for ExternalLoads, and any
OpenSim table read back), :mod:`~c3dxr.opensim.transform` holds the lab -> OpenSim rotation
and unit change both use, :mod:`~c3dxr.opensim.text` the line handling and safe writing
they share, and :mod:`~c3dxr.opensim.backend` the xarray engines ``trc`` and ``sto``.  The conventions are in docs/opensim.md.
"""

from __future__ import annotations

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
    "to_mot",
    "to_sto",
    "to_trc",
]
