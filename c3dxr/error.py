"""Exceptions, warnings and the ``errors=`` policy shared by every layer.

Shared by every layer; imports the standard library only.
"""

from __future__ import annotations

import importlib.util
import inspect
import os
import warnings
from typing import Literal

ErrorPolicy = Literal["raise", "warn", "ignore"]
POLICIES: tuple[str, ...] = ("raise", "warn", "ignore")


def _package_dir(name: str) -> str | None:
    spec = importlib.util.find_spec(name)
    locations = spec.submodule_search_locations if spec is not None else None
    return os.path.join(next(iter(locations)), "") if locations else None


# Frames in these folders are the libraries'; a warning names the first frame outside them.
_LIBRARY_DIRS: tuple[str, ...] = tuple(
    d
    for d in (os.path.join(os.path.dirname(os.path.abspath(__file__)), ""), *map(_package_dir, ("xarray", "dask")))
    if d
)


class C3DError(ValueError):
    """A C3D file (or a Dataset meant to become one) is malformed; the message says what and where."""


class C3DWarning(UserWarning):
    """A quirk of a C3D file was tolerated and repaired; the message says what was done."""


def check_policy(errors: str) -> ErrorPolicy:
    """Validate an ``errors=`` argument and return it."""
    if errors not in POLICIES:
        raise ValueError(f"errors must be one of {POLICIES}, not {errors!r}")
    return errors  # type: ignore[return-value]


def report(errors: ErrorPolicy, message: str) -> None:
    """Apply the policy to a repairable quirk: raise it, warn about it, or stay silent.

    The warning points at the caller's line (the first frame outside c3dxr, xarray and
    dask), as xarray's own warnings do, so that a filter or a notebook shows where the file
    was opened."""
    if errors == "raise":
        raise C3DError(message)
    if errors == "warn":
        warnings.warn(message, C3DWarning, stacklevel=user_stack_level())


def user_stack_level() -> int:
    """The ``stacklevel`` of :func:`warnings.warn` that names the first frame outside the
    libraries (c3dxr, xarray, dask) when called from the function that warns."""
    level, frame = 1, inspect.currentframe()
    frame = frame.f_back if frame is not None else None  # the function calling this one warns
    while frame is not None and frame.f_code.co_filename.startswith(_LIBRARY_DIRS):
        level += 1
        frame = frame.f_back
    return level
