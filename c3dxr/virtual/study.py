"""Virtual-store layer: the trials of a study, and the names of their groups.

A study is a folder (searched recursively for ``*.c3d``, any case) or a list of files or URLs.
Each trial becomes a zarr group named by its path below the folder without the suffix
(``sub01/walk01``: nested groups), or by its file name for a list of files; the root group's
``c3dxr_trials`` attribute lists them in order.  With ``on_error="skip"`` a file c3dxr cannot
read is left out and named, with the reason, in the root's ``c3dxr_skipped`` attribute.

Imports: the standard library, :mod:`c3dxr.error` and :mod:`.reference`.
"""

from __future__ import annotations

import os
import posixpath
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Literal

from ..error import C3DError, ErrorPolicy
from .reference import CHUNK_BYTES, VirtualTrial, describe_trial

OnError = Literal["raise", "skip"]


def study_files(
    files: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
) -> list[tuple[str, str | os.PathLike[str]]]:
    """(group name, file) of each trial of a study, in order.

    Raises
    ------
    C3DError
        Two files that would make the same group name, or a folder without C3D files.
    """
    if isinstance(files, (str, os.PathLike)) and not (isinstance(files, str) and "://" in files):
        root = Path(files)
        if not root.is_dir():
            raise NotADirectoryError(f"{root}: not a folder of C3D files")
        found = sorted(p for p in root.rglob("*") if p.suffix.lower() == ".c3d" and p.is_file())
        if not found:
            raise C3DError(f"{root}: no .c3d files in this folder")
        named: list[tuple[str, str | os.PathLike[str]]] = [
            (p.relative_to(root).with_suffix("").as_posix(), p) for p in found
        ]
    else:
        entries = [files] if isinstance(files, str) else list(files)
        named = [(posixpath.splitext(posixpath.basename(os.fspath(f).rstrip("/")))[0], f) for f in entries]
    seen: dict[str, Any] = {}
    for name, file in named:
        if name in seen:
            raise C3DError(f"{seen[name]} and {file} would both be the group {name!r}")
        seen[name] = file
    return named


def study_trials(
    files: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    *,
    chunk_bytes: int = CHUNK_BYTES,
    errors: ErrorPolicy = "warn",
    on_error: OnError = "raise",
    storage_options: dict[str, Any] | None = None,
    skipped: dict[str, str] | None = None,
) -> Iterator[tuple[str, VirtualTrial]]:
    """(group name, description) of each trial that c3dxr reads; the skipped files' reasons go
    into ``skipped`` (path -> message) under ``on_error="skip"``.

    Raises
    ------
    C3DError
        A file c3dxr cannot read, under ``on_error="raise"``.
    """
    if on_error not in ("raise", "skip"):
        raise ValueError(f"on_error is {on_error!r}; expected 'raise' or 'skip'")
    for name, file in study_files(files):
        try:
            trial = describe_trial(file, chunk_bytes=chunk_bytes, errors=errors, storage_options=storage_options)
        except (C3DError, OSError) as error:
            if on_error == "raise":
                raise
            if skipped is not None:
                skipped[os.fspath(file)] = f"{type(error).__name__}: {error}"
            continue
        yield name, trial
