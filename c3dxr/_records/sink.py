"""Record layer: writing a file's bytes to a binary file object or an fsspec file or URL.

A local path goes through :func:`.writer.write_file` (a temporary file and a rename); the
targets here cannot be renamed into place.  A file object positioned at its end that can seek
(a file opened ``"wb"`` or ``"ab"``, a ``BytesIO``) is written piece by piece as the pieces are
encoded, and cut back to where it was if the writing fails, so a Dataset that cannot become C3D
leaves it as it was and memory stays bounded by a piece.  Any other target gets the whole file
encoded in memory first and written in one go only once every byte of it is known
(docs/remote.md §4): for an object store that one write is a single upload, which the store
makes visible whole or not at all; a stream that cannot seek gets one ``write`` call.
Imports: the standard library and the other record modules only (never xarray).
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .source import describe, is_fsspec_file, is_url, local_path, needs_fsspec


def is_stream_target(target: Any) -> bool:
    """Whether ``target`` is written here (a file object, an fsspec OpenFile or a URL), not as a
    local path."""
    return is_url(target) or is_fsspec_file(target) or (hasattr(target, "write") and not isinstance(target, str))


def writable_path(target: Any) -> str | None:
    """The local path a C3D file is written to, or None for a target written here.

    Parameters
    ----------
    target
        What a writer was given: a path, a file object, an fsspec OpenFile or a URL.

    Returns
    -------
    str or None
        The path, when ``target`` names a local file.

    Raises
    ------
    FileNotFoundError
        The path's folder does not exist (named, rather than the temporary file inside it).
    TypeError
        ``target`` is none of these.
    """
    path = local_path(target)
    if path is not None:
        if not Path(path).parent.is_dir():
            raise FileNotFoundError(f"cannot write {path}: the folder {Path(path).parent} does not exist")
    elif not is_stream_target(target):
        raise TypeError(
            f"a C3D file is written to a path, a binary file object, an fsspec OpenFile or a URL, not {type(target).__name__}"
        )
    return path


def write_target(
    target: Any,
    chunks: Iterable[bytes | memoryview],
    *,
    overwrite: bool = False,
    storage_options: dict[str, Any] | None = None,
) -> None:
    """Write ``chunks`` to ``target``: as they come to a file object at its end that can seek
    (cut back on failure), else encoded to the end and written in one call.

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
    if _at_end(target):
        _write_rewinding(target, chunks)
    else:
        target.write(_joined(chunks))
    flush = getattr(target, "flush", None)
    if callable(flush):
        flush()


def _joined(chunks: Iterable[bytes | memoryview]) -> bytes:
    """All chunks in one bytes object (each copied as it comes: the encoder reuses its buffers)."""
    out = bytearray()
    for chunk in chunks:
        out += chunk
    return bytes(out)


def _at_end(target: Any) -> bool:
    """Whether a file object can seek and stands at its end (so cutting it back to here after a
    failed write removes only what the write added)."""
    try:
        if not target.seekable():
            return False
        here = target.tell()
        end = target.seek(0, io.SEEK_END)
        target.seek(here)
    except (AttributeError, OSError, ValueError):
        return False
    return bool(here == end)


def _write_rewinding(target: Any, chunks: Iterable[bytes | memoryview]) -> None:
    """Write each chunk as it comes; if the encoding or the writing fails, cut the file back to
    where it started (then raise)."""
    start = target.tell()
    try:
        for chunk in chunks:
            target.write(chunk)
    except BaseException:
        target.seek(start)
        target.truncate()
        raise
