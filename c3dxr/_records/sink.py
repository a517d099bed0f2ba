"""Record layer: writing a file's bytes to a binary file object or an fsspec file or URL.

A local path goes through :func:`.writer.write_file` (a temporary file and a rename); the
targets here cannot be renamed into place, so the whole file is encoded in memory first and
written in one go only once every byte of it is known (docs/remote.md §4): a Dataset that
cannot become C3D writes nothing.  For an object store the one write is a single upload, which
the store makes visible whole or not at all; a file object gets one ``write`` call.
Imports: the standard library and the other record modules only (never xarray).
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from typing import Any

from .source import describe, is_fsspec_file, is_url, needs_fsspec


def is_stream_target(target: Any) -> bool:
    """Whether ``target`` is written here (a file object, an fsspec OpenFile or a URL), not as a
    local path."""
    return is_url(target) or is_fsspec_file(target) or (hasattr(target, "write") and not isinstance(target, str))


def write_target(
    target: Any,
    chunks: Iterable[bytes | memoryview],
    *,
    overwrite: bool = False,
    storage_options: dict[str, Any] | None = None,
) -> None:
    """Encode ``chunks`` to the end, then write them to ``target`` in one call.

    Parameters
    ----------
    target
        A binary file object (written at its position), an fsspec ``OpenFile`` or a URL.
    chunks
        The file's bytes in order (views that later chunks may overwrite: each is copied).
    overwrite
        For an OpenFile or URL: replace an existing file (checked just before the upload;
        an object store has no exclusive create).  A file object is always written.
    storage_options
        Options of the URL's filesystem.

    Raises
    ------
    FileExistsError
        The URL or OpenFile names an existing file and ``overwrite`` is False.
    TypeError
        A text stream, or storage_options for something that is not a URL.
    """
    name = describe(target)
    if storage_options and not is_url(target):
        raise TypeError(f"storage_options are for URLs; {name} is not one")
    if isinstance(target, io.TextIOBase):
        raise TypeError(f"{name}: a text stream; open it in binary mode ('wb')")
    if is_url(target) or is_fsspec_file(target):
        if is_url(target):
            fs, path = needs_fsspec().core.url_to_fs(target, **(storage_options or {}))
        else:
            fs, path = target.fs, target.path
        if not overwrite and fs.exists(path):
            raise FileExistsError(f"{name} exists; pass overwrite=True to replace it")
        data = _joined(chunks)
        fs.pipe_file(path, data)
        return
    data = _joined(chunks)
    target.write(data)
    flush = getattr(target, "flush", None)
    if callable(flush):
        flush()


def _joined(chunks: Iterable[bytes | memoryview]) -> bytes:
    """All chunks in one bytes object (each copied as it comes: the encoder reuses its buffers)."""
    out = bytearray()
    for chunk in chunks:
        out += chunk
    return bytes(out)
