"""The optional dependencies of the analysis modules, imported when a function needs them.

Layer: analysis; imports only the standard library and :mod:`c3dxr.extras` (which names the
extras in its errors).  scipy is the ``analysis`` extra
(``pip install "c3dxr[analysis]"``): the filters, the spline and pattern fills and the EMG
steps need it, the rest of c3dxr does not.
"""

from __future__ import annotations

from types import ModuleType

from ..extras import require


def scipy_module(name: str) -> ModuleType:
    """A scipy submodule, or an ImportError naming the extra that installs scipy.

    Parameters
    ----------
    name : str
        The submodule, e.g. ``"signal"`` or ``"interpolate"``.

    Returns
    -------
    module
        ``scipy.<name>``.

    Raises
    ------
    ImportError
        scipy is not installed; the message says ``pip install "c3dxr[analysis]"``.
    """
    return require("analysis", f"this (scipy.{name})", f"scipy.{name}")
