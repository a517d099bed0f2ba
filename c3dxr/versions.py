"""What c3dxr runs on: the versions of c3dxr, Python and the libraries it uses, and which frame
codec decodes (the compiled one, or the numpy code and why), for bug reports and for checking
an install (``c3dxr.show_versions()``, ``c3dxr doctor``).

A surface module: imports the standard library, :mod:`c3dxr.extras` and the record layer's
:mod:`c3dxr._records.frames` (which loads the codec); the libraries it reports on are looked up
by their installed metadata, not imported.
"""

from __future__ import annotations

import platform
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TextIO

from .extras import EXTRAS

REQUIRED = ("numpy", "xarray", "pandas")


def _version(distribution: str) -> str:
    try:
        return version(distribution)
    except PackageNotFoundError:
        return "not installed"


def version_report() -> list[tuple[str, str]]:
    """The lines :func:`show_versions` prints, as (name, value) pairs.

    Returns
    -------
    list of (str, str)
        ``c3dxr`` (version and folder), ``python``, ``frame codec`` (which code decodes the
        frames), the required libraries, then each optional library as ``name [extra]``.
    """
    from . import __version__
    from ._records.frames import FRAMECODEC_STATUS

    report = [
        ("c3dxr", f"{__version__} ({Path(__file__).resolve().parent})"),
        ("python", f"{platform.python_version()} ({platform.python_implementation()}, {platform.platform()})"),
        ("frame codec", FRAMECODEC_STATUS),
    ]
    report += [(name, _version(name)) for name in REQUIRED]
    report += [
        (f"{distribution} [{extra}]", _version(distribution))
        for extra, spec in EXTRAS.items()
        for distribution in spec.distributions
    ]
    return report


def show_versions(file: TextIO | None = None) -> None:
    """Print the versions of c3dxr, Python, numpy, xarray, pandas and the optional libraries,
    and which frame codec decodes the data.

    Parameters
    ----------
    file
        Where to print (default: standard output).

    Notes
    -----
    The frame codec line reads ``compiled codec (sse2 loops, …)`` or ``(scalar loops, …)`` when
    the compiled codec is active, and ``numpy code (…)`` with the reason when it is not: not
    built, or switched off by ``C3DXR_NO_FRAMECODEC=1``.  An optional library marked ``[NAME]``
    comes with ``pip install "c3dxr[NAME]"``.
    """
    out = sys.stdout if file is None else file
    report = version_report()
    width = max(len(name) for name, _ in report) + 1
    for name, value in report:
        print(f"{name + ':':<{width}} {value}", file=out)
