"""Looking at a trial: quick matplotlib plots (:mod:`c3dxr.view.plot`) and the 3D viewer
(:mod:`c3dxr.view.viewer`).

A surface layer above :mod:`c3dxr.analysis`: it may import the analysis modules, xarray, numpy
and pandas, and its optional dependencies (matplotlib for the plots, plotly for the viewer) only
inside the functions that need them, through :func:`require`, so that ``import c3dxr`` never
needs them.
"""

from __future__ import annotations

import importlib
from types import ModuleType


def require(module: str, extra: str, feature: str) -> ModuleType:
    """Import an optional dependency, or raise ImportError naming the extra that installs it.

    Parameters
    ----------
    module
        The module to import (``"matplotlib.pyplot"``).
    extra
        The c3dxr extra that installs it (``"plot"``).
    feature
        What needs it, for the message (``"ds.c3d.plot"``).

    Returns
    -------
    ModuleType
        The imported module.

    Raises
    ------
    ImportError
        When the module is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError as error:
        top = module.split(".")[0]
        raise ImportError(f'{feature} needs {top}, which is not installed: pip install "c3dxr[{extra}]"') from error
