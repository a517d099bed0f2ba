"""The xarray backend: ``xr.open_dataset(source, engine="c3d")`` and :func:`open_dataset`.

xarray instantiates every installed engine when it guesses one, so this module imports
nothing heavy at import time (the record layer's source module, standard library only, is
imported inside the functions) and the entrypoint has a no-argument constructor.

Surface layer; imports xarray's backend API and :mod:`c3dxr.error` at import time, the record
layer's source module and :mod:`c3dxr.api` inside its methods.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

from xarray.backends import BackendEntrypoint

from .error import ErrorPolicy

SUFFIXES = (".c3d",)
PROCESSOR_CODES = (84, 85, 86)
BLOCK = 512


def _is_c3d_start(head: bytes, parameter_byte: bytes) -> bool:
    """Header key 0x50 in byte 1, and a processor code in byte 3 of the block byte 0 points at."""
    return (
        len(head) >= 2
        and head[1] == 0x50
        and head[0] >= 2
        and parameter_byte[:1] in [bytes([c]) for c in PROCESSOR_CODES]
    )


def _looks_like_c3d(path: str | os.PathLike[str]) -> bool:
    """Whether a local file starts as a C3D file does."""
    try:
        with open(path, "rb") as f:
            head = f.read(2)
            if len(head) < 2 or head[0] < 2:
                return False
            f.seek((head[0] - 1) * BLOCK + 3)
            code = f.read(1)
    except OSError:
        return False
    return _is_c3d_start(head, code)


def _bytes_look_like_c3d(data: bytes | bytearray | memoryview) -> bool:
    """Whether a buffer starts as a C3D file does."""
    head = bytes(data[:2])
    if len(head) < 2 or head[0] < 2:
        return False
    at = (head[0] - 1) * BLOCK + 3
    return _is_c3d_start(head, bytes(data[at : at + 1]))


def _stream_looks_like_c3d(stream: Any) -> bool:
    """Whether a seekable binary file object starts (at byte 0) as a C3D file does; its position
    is left where it was, and a stream that cannot seek is not read (its bytes would be lost)."""
    from ._records.source import head

    start = head(stream, 2)
    if len(start) < 2 or start[0] < 2:
        return False
    return _bytes_look_like_c3d(head(stream, (start[0] - 1) * BLOCK + 4))


class C3DBackendEntrypoint(BackendEntrypoint):
    """The xarray engine ``"c3d"`` for C3D motion-capture files.

    Registered as the ``xarray.backends`` entry point ``c3d``, so that ``xr.open_dataset(path)``
    finds it by itself; its constructor takes no argument, as xarray requires.
    """

    description = "Open C3D motion-capture files (points, analogs, parameters, events)"
    url = "https://github.com/c3dxr/c3dxr"
    open_dataset_parameters = ("filename_or_obj", "drop_variables", "errors", "storage_options")

    def open_dataset(  # type: ignore[override]
        self,
        filename_or_obj: Any,
        *,
        drop_variables: Iterable[str] | None = None,
        errors: ErrorPolicy = "warn",
        storage_options: dict[str, Any] | None = None,
    ) -> Any:
        """Open a C3D file: a path, bytes, a binary file object, an fsspec OpenFile or a URL
        (see :func:`c3dxr.open_dataset`, which takes the same arguments)."""
        from .api import open_dataset

        return open_dataset(
            filename_or_obj, errors=errors, drop_variables=drop_variables, storage_options=storage_options
        )

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        """Whether the source looks like C3D: by its magic bytes (a local file, a buffer, a
        seekable file object), else by its name (``*.c3d``; for a chained URL, its first part)."""
        if isinstance(filename_or_obj, (bytes, bytearray, memoryview)):
            return _bytes_look_like_c3d(filename_or_obj)
        if hasattr(filename_or_obj, "read") and not isinstance(filename_or_obj, (str, os.PathLike)):
            return _stream_looks_like_c3d(filename_or_obj)
        name = getattr(filename_or_obj, "path", filename_or_obj)  # an fsspec OpenFile: its path
        if not isinstance(name, (str, os.PathLike)):
            return False
        if isinstance(name, os.PathLike) or "://" not in str(name):
            if _looks_like_c3d(name):
                return True
        return str(name).split("::", 1)[0].lower().endswith(SUFFIXES)
