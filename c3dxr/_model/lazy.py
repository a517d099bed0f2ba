"""Lazy data variables: xarray BackendArrays that decode only the frames asked for.

Each array holds a :class:`FrameSource` (the file's byte source, and the data description); it
is thread-safe and picklable (as a path, URL or bytes, never an open descriptor or connection), so
dask workers read their own chunks.  The arrays take outer indexing: a list or a step of frames
reads those frames alone, in as few ranges as they need (:func:`frame_pieces`).  A read decodes
blocks of frames straight into the output, so the temporary memory stays bounded whatever the
selection; the blocks of a large read decode side by side on a few threads (the compiled codec
releases the GIL).  Every variable along ``frame`` advertises the file's one natural chunk.

Model layer; imports numpy, xarray's backend API, the record layer and :mod:`c3dxr.error`.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
from xarray.backends import BackendArray
from xarray.core import indexing

from .._records import threads
from .._records.frames import (
    camera_masks_from_words,
    decode_analogs,
    decode_coordinates,
    point_words,
    residuals_from_words,
)
from .._records.reader import DataDescription
from .._records.source import ByteSource

BLOCK_BYTES = 8 << 20  # stored bytes being decoded at a time, over all threads: bounds a read's temporaries
CHUNK_BYTES = 64 << 20  # stored bytes per natural dask chunk
GAP_BYTES = 64 << 10  # stored bytes between two frames asked for that one read may take in
WORDS_BYTES = 32 << 20  # point words kept for the other point variables (a few percent of a load)

VARIABLES: dict[str, tuple[tuple[str, ...], np.dtype]] = {
    "points": (("frame", "point", "axis"), np.dtype(np.float32)),
    "residuals": (("frame", "point"), np.dtype(np.float32)),
    "camera_masks": (("frame", "point"), np.dtype(np.uint8)),
    "analogs": (("frame", "subsample", "channel"), np.dtype(np.float32)),
}


class FrameSource:
    """The data section of one file, read through its :class:`~c3dxr._records.source.ByteSource`.

    The byte source is what the file was opened from (a local file, a buffer, a stream, an
    fsspec file); it pickles as what it was opened from, so dask workers read their own ranges.
    Each read takes the contiguous range of the frames asked for in one request (for a local
    file, a copy of its own that is freed once the block is decoded).  The locks are made anew
    in a forked child.
    """

    def __init__(self, origin: ByteSource, data: DataDescription) -> None:
        self.origin, self.data = origin, data
        self._lock = threading.Lock()
        self._words: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()  # recent blocks' point words
        self._pending: dict[tuple[int, int], threading.Event] = {}  # words being worked out, by block
        threads.renew_after_fork(self)

    def after_fork(self) -> None:
        """In a forked child: fresh locks and no claims (the parent's threads are not there to
        settle them)."""
        self._lock = threading.Lock()
        self._words, self._pending = OrderedDict(), {}

    def words(self, start: int, stop: int, records: Callable[[], np.ndarray]) -> np.ndarray:
        """:func:`~c3dxr.data.point_words` of frames ``start:stop`` (all points), kept for the
        next variable that decodes the same block: points, residuals and camera masks share them.
        ``records`` reads the block's point records, only when the words are not kept already.
        While another thread works them out (dask computes the variables side by side), this
        waits for its result instead of doing the same pass again."""
        key = (start, stop)
        while True:
            with self._lock:
                words = self._words.get(key)
                if words is not None:
                    self._words.move_to_end(key)
                    return words
                pending = self._pending.get(key)
                if pending is None:
                    self._pending[key] = threading.Event()
                    break
            pending.wait()  # then the words are kept, or their owner failed and this one claims them
        try:
            return self.keep_words(start, stop, point_words(records(), self.data.layout, self.data.scale))
        finally:
            self.settle(start, stop)

    def claim(self, start: int, stop: int) -> bool:
        """Whether the caller is to work out the words of frames ``start:stop``: nobody has them
        or is working them out.  A claim ends with :meth:`settle` (after :meth:`keep_words`)."""
        with self._lock:
            if (start, stop) in self._words or (start, stop) in self._pending:
                return False
            self._pending[(start, stop)] = threading.Event()
            return True

    def keep_words(self, start: int, stop: int, words: np.ndarray) -> np.ndarray:
        """Keep the point words of frames ``start:stop`` (all points) for :meth:`words`."""
        with self._lock:
            self._words[(start, stop)] = words
            self._words.move_to_end((start, stop))
            while sum(w.nbytes for w in self._words.values()) > WORDS_BYTES and len(self._words) > 1:
                self._words.popitem(last=False)
        return words

    def settle(self, start: int, stop: int) -> None:
        """End a claim on the words of frames ``start:stop``: the threads waiting for them go on."""
        with self._lock:
            pending = self._pending.pop((start, stop), None)
        if pending is not None:
            pending.set()

    def read(self, start: int, stop: int) -> np.ndarray:
        """Stored frames ``start:stop`` (0-based) as a structured array (a view of a map or
        buffer); the source refuses a file that changed since it was opened."""
        return self.data.frames(self.origin, start, stop)

    def close(self) -> None:
        """Release the file's descriptor or handle (a later read opens it again, and checks it)."""
        self.origin.close()

    def __getstate__(self) -> dict[str, Any]:
        return {"origin": self.origin, "data": self.data}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["origin"], state["data"])  # type: ignore[misc]

    def shape(self, variable: str) -> tuple[int, ...]:
        layout = self.data.layout
        sizes = {
            "frame": self.data.frame_count,
            "point": layout.point_count,
            "axis": 3,
            "subsample": layout.subsamples,
            "channel": layout.channel_count,
        }
        return tuple(sizes[d] for d in VARIABLES[variable][0])

    def block_frames(self) -> int:
        """Frames per decoded block: BLOCK_BYTES of stored data shared by the decoding threads."""
        return max(1, BLOCK_BYTES // threads.THREADS // max(self.data.layout.frame_bytes, 1))


class FrameArray(BackendArray):
    """One data variable of a file (points, residuals, camera_masks or analogs)."""

    def __init__(self, source: FrameSource, variable: str) -> None:
        self.source, self.variable = source, variable
        self.shape = source.shape(variable)
        self.dtype = VARIABLES[variable][1]

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.OUTER, self._read)

    def _read(self, key: tuple[Any, ...]) -> np.ndarray:
        """The outer selection ``key`` (an int, a slice or an array of frames, then the same per
        other dimension): the frames asked for are read in the pieces :func:`frame_pieces` makes
        of them, each decoded straight into its rows of the output."""
        frame_key, rest = key[0], key[1:]
        frames, inverse = selected_frames(frame_key, self.shape[0])
        inner = self._decode(lambda: self.source.read(0, 0), rest).shape[1:]
        out = np.empty((len(frames), *inner), dtype=self.dtype)
        pieces = frame_pieces(frames, self.source.data.layout.frame_bytes, self.source.block_frames())

        def piece(at: int) -> None:
            first, end = pieces[at]
            chosen = frames[first:end]
            low, high = int(chosen[0]), int(chosen[-1]) + 1
            if high - low == end - first:  # every frame of the range: decoded in place
                self._decode(lambda: self.source.read(low, high), rest, out[first:end], (low, high))
            else:
                self._decode(lambda: self.source.read(low, high)[chosen - low], rest, out[first:end])

        threads.side_by_side(piece, range(len(pieces)))
        if inverse is not None:
            out = out[inverse]
        return out[0] if isinstance(frame_key, (int, np.integer)) else out

    def _decode(
        self,
        frames: Callable[[], np.ndarray],
        rest: tuple[int | slice, ...],
        out: np.ndarray | None = None,
        block: tuple[int, int] | None = None,
    ) -> np.ndarray:
        """Decode this variable from a block of frames (into ``out`` if given); ``rest`` indexes
        the other dimensions.  ``frames`` reads the block, only if its bytes are needed (residuals
        and camera masks of a block whose point words are kept need none)."""
        data = self.source.data
        if self.variable == "analogs":
            channel = rest[1] if len(rest) > 1 else slice(None)
            samples = outer(frames()["analogs"], rest)
            scale, offset = data.analog_scale[channel], data.analog_offset[channel]
            return decode_analogs(samples, data.layout, scale, offset, data.gen_scale, out)
        point = rest[0] if rest else slice(None)
        # a whole block of whole frames shares its words between the point variables
        shared = block if _whole(point) else None
        if self.variable in ("residuals", "camera_masks"):
            if shared is not None:
                words = self.source.words(*shared, lambda: frames()["points"][:, point])
            else:
                words = point_words(frames()["points"][:, point], data.layout, data.scale)
            if self.variable == "residuals":
                return residuals_from_words(words, data.scale, out)
            return camera_masks_from_words(words, out)
        records = frames()["points"][:, point]
        words = np.empty(records.shape[:-1], dtype=np.int16)  # the coordinates' pass works them out too
        owner = shared is not None and self.source.claim(*shared)
        try:
            axis = tuple(rest[1:])
            if all(_whole(k) for k in axis):
                decoded = decode_coordinates(records, data.layout, data.scale, out, words)
            else:
                decoded = decode_coordinates(records, data.layout, data.scale, words=words)[(Ellipsis,) + axis]
            if shared is not None:
                self.source.keep_words(*shared, words)
        finally:
            if owner and shared is not None:
                self.source.settle(*shared)
        if out is None or decoded is out:
            return decoded
        out[...] = decoded
        return out


def _whole(key: Any) -> bool:
    """Whether an index of one dimension takes all of it (``slice(None)``)."""
    return isinstance(key, slice) and key == slice(None)


def outer(array: np.ndarray, keys: tuple[Any, ...]) -> np.ndarray:
    """``array`` (frames first) indexed by one key per following dimension, each on its own
    (outer indexing: two arrays of indices select their product, as xarray means them)."""
    axis = 1
    for key in keys:
        array = array[(slice(None),) * axis + (key,)]
        axis += 0 if isinstance(key, (int, np.integer)) else 1
    return array


def selected_frames(key: Any, count: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The frames an outer key of the frame dimension asks for, increasing and each once, and
    the positions that put them back in the key's order (None when they are in it).

    Parameters
    ----------
    key
        An int, a slice, or an array of frame indices (as xarray's outer indexing passes them:
        not negative, not decreasing).
    count
        Frames in the file.

    Returns
    -------
    tuple
        (frames, inverse): ``frames[inverse]`` are the key's frames in its order.
    """
    if isinstance(key, slice):
        start, stop, step = key.indices(count)
        frames = np.arange(start, stop, step, dtype=np.int64)
        return (frames, None) if step > 0 else (frames[::-1], np.arange(len(frames))[::-1])
    frames = np.atleast_1d(np.asarray(key, dtype=np.int64))
    frames = np.where(frames < 0, frames + count, frames)
    if len(frames) < 2 or bool((np.diff(frames) > 0).all()):
        return frames, None
    unique, inverse = np.unique(frames, return_inverse=True)
    return unique, inverse.reshape(-1)


def frame_pieces(frames: np.ndarray, frame_bytes: int, span: int) -> list[tuple[int, int]]:
    """Pieces of the increasing ``frames``, as (first, end) positions in it, each read in one
    range: a run of frames next to each other is one piece, and runs closer than GAP_BYTES of
    stored frames join one (reading the few frames between costs less than another request);
    no piece spans more than ``span`` frames (a decoded block's bounded temporaries).

    Parameters
    ----------
    frames
        Frame indices, increasing, each once.
    frame_bytes
        Stored bytes of one frame.
    span
        Most frames one piece may range over (its first to its last, inclusive).

    Returns
    -------
    list of tuple
        (first, end) positions in ``frames``, covering it in order.
    """
    gap = GAP_BYTES // max(frame_bytes, 1)  # frames a piece may skip between two asked for
    if not len(frames) or frames[-1] - frames[0] == len(frames) - 1:  # every frame of a range: no gap
        breaks = np.zeros(0, dtype=np.int64)
    else:
        breaks = np.flatnonzero(np.diff(frames) > gap + 1) + 1
    bounds = np.r_[0, breaks, len(frames)]
    pieces = []
    for first, end in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
        while first < end:
            stop = first + int(np.searchsorted(frames[first:end], frames[first] + max(span, 1)))
            pieces.append((first, stop))
            first = stop
    return pieces


def natural_frames(data: DataDescription) -> int:
    """Frames per natural chunk of a file: CHUNK_BYTES of stored frames (at least 1, at most
    the file's frames).  Every variable along ``frame`` advertises it."""
    per_chunk = max(1, CHUNK_BYTES // max(data.layout.frame_bytes, 1))
    return max(1, min(per_chunk, data.frame_count))


def preferred_chunks(dims: tuple[str, ...], shape: tuple[int, ...], frames: int) -> dict[str, int]:
    """The ``preferred_chunks`` encoding of a variable along ``frame``: ``frames`` per chunk,
    whole along every other dimension (at least 1: dask cannot size a chunk of 0)."""
    chunks = {dim: max(size, 1) for dim, size in zip(dims, shape, strict=True)}
    chunks["frame"] = frames
    return chunks


def lazy_variable(source: FrameSource, variable: str, attrs: dict[str, Any] | None = None) -> Any:
    """An xarray Variable of the file's data, decoded on access (natural chunks advertised)."""
    import xarray as xr

    backend = FrameArray(source, variable)
    dims = VARIABLES[variable][0]
    chunks = preferred_chunks(dims, backend.shape, natural_frames(source.data))
    return xr.Variable(dims, indexing.LazilyIndexedArray(backend), attrs, encoding={"preferred_chunks": chunks})
