"""One frame chunking for a whole Dataset: the ``chunks=`` forms resolved to explicit chunks.

xarray sizes each variable's chunks on its own: ``"auto"`` gives every variable a frame chunk
of its own size (a point variable's frames weigh less than the analogs'), so ``ds.chunks``
refuses the Dataset.  Here a request becomes one chunk size along ``frame`` for every variable
and coordinate: the file's natural chunk (``{}``), dask's ``array.chunk-size`` for the widest
variable (``"auto"``, in whole natural chunks where they fit), or the frames asked for.

Model layer; imports numpy, and dask's configuration when ``"auto"`` is asked for.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from typing import Any

import numpy as np

FRAME = "frame"


def widest_frame_bytes(sizes: Mapping[Hashable, int], variables: Mapping[Hashable, Any]) -> int:
    """Bytes of one frame of the widest variable along ``frame`` (its itemsize times the sizes
    of its other dimensions, in ``sizes``); at least 1."""
    widest = 1
    for var in variables.values():
        if FRAME in var.dims:
            across = int(np.prod([sizes[d] for d in var.dims if d != FRAME], dtype=np.int64))
            widest = max(widest, across * var.dtype.itemsize)
    return widest


def dask_chunk_bytes() -> int:
    """dask's ``array.chunk-size``, in bytes: what ``"auto"`` chunks are sized to."""
    from dask import config
    from dask.utils import parse_bytes

    limit = config.get("array.chunk-size")
    return parse_bytes(limit) if isinstance(limit, str) else int(limit)


def auto_frames(widest: int, natural: int, frames: int) -> int:
    """Frames per chunk for ``"auto"``: as many as keep the widest variable's chunk within
    dask's ``array.chunk-size``, in whole natural chunks when one fits (so that no chunk splits
    a natural one), at least 1 and at most the frames there are."""
    fitting = max(1, dask_chunk_bytes() // max(widest, 1))
    if fitting >= natural:
        fitting -= fitting % natural
    return max(1, min(fitting, max(frames, 1)))


def frame_chunks(
    chunks: int | str | Mapping[Any, Any],
    *,
    natural: int,
    widest: int,
    frames: int,
    dims: tuple[Hashable, ...],
) -> dict[Hashable, Any]:
    """The explicit chunks, by dimension, that a ``chunks=`` request means for a Dataset.

    Parameters
    ----------
    chunks
        ``{}`` (natural chunks), ``"auto"``, an int (that many per chunk along every dimension,
        as xarray means it) or a dict by dimension (its ``frame`` entry may be ``"auto"`` or
        left out for the natural chunk; ``"auto"`` for another dimension means whole).
    natural
        Frames per natural chunk of the source.
    widest
        Bytes of one frame of the widest variable (:func:`widest_frame_bytes`).
    frames
        Frames of the Dataset.
    dims
        The Dataset's dimensions.

    Returns
    -------
    dict
        Chunks by dimension, ``frame`` always among them, for :meth:`xarray.Dataset.chunk`.

    Raises
    ------
    ValueError
        ``chunks`` is none of these forms.
    """
    if isinstance(chunks, (int, np.integer)) and not isinstance(chunks, bool):
        return dict.fromkeys(dims, int(chunks))
    if isinstance(chunks, str):
        if chunks != "auto":
            raise ValueError(f'chunks must be {{}}, "auto", an int or a dict by dimension, not {chunks!r}')
        return {FRAME: auto_frames(widest, natural, frames)}
    if not isinstance(chunks, Mapping):
        raise ValueError(f'chunks must be {{}}, "auto", an int or a dict by dimension, not {chunks!r}')
    out: dict[Hashable, Any] = {dim: (-1 if size == "auto" else size) for dim, size in chunks.items() if dim != FRAME}
    asked = chunks.get(FRAME)
    if asked is None:
        out[FRAME] = natural
    elif asked == "auto":
        out[FRAME] = auto_frames(widest, natural, frames)
    else:
        out[FRAME] = asked
    return out


def chunk_dataset(ds: Any, chunks: int | str | Mapping[Any, Any], *, token: str) -> Any:
    """``ds`` (a lazy Dataset of one file) as dask arrays with one frame chunking.

    Parameters
    ----------
    ds
        The lazy Dataset; its variables along ``frame`` advertise the natural chunk in their
        ``preferred_chunks`` encoding.
    chunks
        The request, as :func:`frame_chunks` takes it.
    token
        What names the file's dask arrays (the same file and request give the same names).

    Returns
    -------
    xarray.Dataset
        Every variable and coordinate along ``frame`` chunked alike.
    """
    frames = int(ds.sizes.get(FRAME, 0))
    natural = next(
        (
            int(v.encoding["preferred_chunks"][FRAME])
            for v in ds.variables.values()
            if FRAME in v.encoding.get("preferred_chunks", {})
        ),
        max(frames, 1),
    )
    plan = frame_chunks(
        chunks, natural=natural, widest=widest_frame_bytes(ds.sizes, ds.variables), frames=frames, dims=tuple(ds.dims)
    )
    return ds.chunk(plan, name_prefix="open_dataset-", token=token)
