"""Data variables read a run of frames at a time, so that a lazy or dask-backed Dataset is
written without holding it whole.

:class:`FramePieces` stands for one data variable in the file's order (frame first, axis x y z,
subsample 0..n-1): sliced along its frames it reads, converts and checks only those frames, in
the thread that asks (a lazy c3dxr variable decodes on the worker threads itself, so it must not
be read from one).  :class:`ValueRanges` works out what fitting integer scales needs (the
largest point coordinate, each channel's least and greatest sample) in one pass over the pieces
of every variable that is not in memory, and by whole-array reductions over those that are.

Model layer; imports numpy, xarray and the record layer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cached_property
from typing import Any

import numpy as np
import xarray as xr

from .._records.writer import ENCODE_BYTES


def held_in_memory(variable: xr.Variable) -> bool:
    """Whether ``variable``'s values are a numpy array already (not a lazy backend array or a
    dask array).  xarray tells this without loading the values only through the private
    ``Variable._in_memory`` (what its own ``load`` consults)."""
    return bool(variable._in_memory)


class FramePieces:
    """One data variable, read a run of frames at a time in the file's order.

    Parameters
    ----------
    variable
        The variable, its dimensions already in the file's order (frame first).
    orders
        ``(axis, positions)`` pairs: ``np.take`` of the positions along the axis puts the
        labels of that dimension in the file's order.
    prepare
        Converts and checks the values of a run of frames (raises C3DError on values the
        file cannot hold); returns the array to encode.
    """

    def __init__(
        self,
        variable: xr.Variable,
        orders: Sequence[tuple[int, np.ndarray]],
        prepare: Callable[[np.ndarray], np.ndarray],
    ) -> None:
        self.variable, self.orders, self.prepare = variable, tuple(orders), prepare
        self.shape: tuple[int, ...] = tuple(variable.shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, frames: slice) -> np.ndarray:
        if not isinstance(frames, slice):
            raise TypeError(f"FramePieces are read by runs of frames (a slice), not {frames!r}")
        values = np.asarray(self.variable[frames].values)
        for axis, positions in self.orders:
            values = np.take(values, positions, axis=axis)
        return self.prepare(values)


def piece_frames(frame_bytes: int) -> int:
    """Frames read at a time: about the writer's ENCODE_BYTES of values (at least one frame)."""
    return max(1, ENCODE_BYTES // max(frame_bytes, 1))


class ValueRanges:
    """The value ranges that integer scales are fitted to, worked out on first use.

    Parameters
    ----------
    points
        The point coordinates (frame, point, axis): a numpy array or :class:`FramePieces`.
    analogs
        The analog samples (frame, subsample, channel), likewise.
    """

    def __init__(self, points: Any, analogs: Any) -> None:
        self.points, self.analogs = points, analogs

    @cached_property
    def _ranges(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(largest |coordinate|, least and greatest sample per channel): one pass over the
        runs of frames of the variables not in memory, reductions over the others."""
        channels = self.analogs.shape[-1]
        largest, least, most = 0.0, np.full(channels, np.inf), np.full(channels, -np.inf)
        streamed = [v for v in (self.points, self.analogs) if isinstance(v, FramePieces)]
        if not isinstance(self.points, FramePieces):
            largest = float(_largest(self.points))
        if not isinstance(self.analogs, FramePieces):
            least, most = _channel_extrema(self.analogs)
        if streamed:
            per_frame = sum(int(np.prod(v.shape[1:])) * 4 for v in streamed)
            step = piece_frames(per_frame)
            for start in range(0, len(streamed[0]), step):
                there = slice(start, start + step)
                if isinstance(self.points, FramePieces):
                    largest = max(largest, float(_largest(self.points[there])))
                if isinstance(self.analogs, FramePieces):
                    low, high = _channel_extrema(self.analogs[there])
                    least, most = np.fmin(least, low), np.fmax(most, high)
        return largest, least, most

    def largest_point(self) -> float:
        """The largest magnitude of the finite point coordinates (0 when there is none)."""
        return self._ranges[0]

    def channel_extrema(self) -> tuple[np.ndarray, np.ndarray]:
        """Each channel's least and greatest sample, NaN skipped (inf and -inf for a channel
        without any)."""
        return self._ranges[1], self._ranges[2]


def _column_reduce(reduce: np.ufunc, values: np.ndarray, rows: int = 64) -> np.ndarray:
    """``reduce`` (np.fmin or np.fmax, which skip NaN) of each column of 2-D ``values``.

    numpy reduces along the first axis one row at a time; taking ``rows`` rows as one wide row
    first, then those partial results, gives the same values many times faster for the few
    columns (channels) and many rows (samples) here."""
    empty = np.inf if reduce is np.fmin else -np.inf
    count, width = values.shape
    head = count // rows * rows if width else 0
    wide = values[:head].reshape(head // rows, width * rows)
    partial = reduce.reduce(wide, axis=0, initial=empty).reshape(rows, width)
    return reduce(reduce.reduce(partial, axis=0, initial=empty), reduce.reduce(values[head:], axis=0, initial=empty))


def _channel_extrema(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least and greatest sample of each channel of (frame, subsample, channel) values, as float64."""
    if values.shape[-1] == 0 or values.size == 0:
        return np.full(values.shape[-1], np.inf), np.full(values.shape[-1], -np.inf)
    flat = np.reshape(values, (-1, values.shape[-1]))
    return tuple(_column_reduce(reduce, flat).astype(np.float64) for reduce in (np.fmin, np.fmax))  # type: ignore[return-value]


def _largest(values: np.ndarray) -> np.floating:
    """The largest magnitude of the finite values (0 when there is none).

    Two reductions that skip NaN give it, unless an infinity is among the values: only then
    are the infinities masked out, in a pass more."""
    low = np.fmin.reduce(values, axis=None, initial=np.inf)
    high = np.fmax.reduce(values, axis=None, initial=-np.inf)
    if np.isfinite(low) and np.isfinite(high):
        return np.maximum(np.abs(low), np.abs(high))
    magnitude = np.abs(values)
    return np.fmax.reduce(np.where(np.isinf(magnitude), np.nan, magnitude), axis=None, initial=0.0)
