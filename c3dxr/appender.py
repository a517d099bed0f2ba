"""The appending writer: :class:`C3DWriter` takes frames a few at a time and finishes the file
on close.

The layout (labels, rates, storage, scales, parameters) comes from a template Dataset, or from
a few keywords for a file built from scratch.  Appended frames are encoded at once, with the
codecs :func:`c3dxr.to_c3d` uses, into an unnamed temporary file (gone when the process
ends, however it ends); on close the header and parameter section are made for the frames
written (POINT:FRAMES, LONG_FRAMES, TRIAL fields, DATA_START) and the file is written as
:func:`c3dxr.to_c3d` writes one: to a local path through a temporary file and a rename.  So a
file appended in pieces is byte for byte the file :func:`c3dxr.to_c3d` writes of the same
frames, and an exception inside the ``with`` leaves nothing at the target.

Surface layer; imports numpy, xarray, the model and record layers and :mod:`c3dxr.error`.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

from ._model.encode import STREAMED, Scales, frame_values, records_from_dataset
from ._model.words import source_words
from ._records.frames import PointData, encode_analogs, encode_points
from ._records.header import BLOCK
from ._records.sink import writable_path, write_target
from ._records.writer import ENCODE_BYTES, FileRecords, encode_start, keep_source_words, write_file
from .error import C3DError, C3DWarning

DIMS = {
    "points": ("frame", "point", "axis"),
    "residuals": ("frame", "point"),
    "camera_masks": ("frame", "point"),
    "analogs": ("frame", "subsample", "channel"),
}


class _Unwritten(BackendArray):
    """A data variable of the frames written, standing in for them while the parameters are
    made (never read: the scales are chosen, so no range is asked for)."""

    def __init__(self, shape: tuple[int, ...], dtype: np.dtype) -> None:
        self.shape, self.dtype = shape, dtype

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        raise C3DError("the frames of a C3DWriter are in its temporary file, not here")  # a bug if reached


class C3DWriter:
    """Write a C3D file frame by frame: a context manager for capture software and chunked
    conversion.

    Parameters
    ----------
    target
        A local path, a binary file object, an fsspec ``OpenFile`` or a URL, as for
        :func:`c3dxr.to_c3d`; nothing appears there before :meth:`close`.
    template
        A Dataset whose layout the file takes: its points and channels (labels, descriptions,
        units), subsamples, rates, scales, events and parameters (its frames are not written;
        a Dataset of a few frames, ``ds.isel(frame=slice(0, 0))`` or the whole of ``ds`` all
        do).  Without one the keywords below describe a file built from scratch.
    point_labels, channel_labels
        Without a template: the points' and channels' names.
    rate
        Without a template: the point rate in Hz.
    subsamples
        Without a template: analog samples per frame (ANALOG:RATE = rate x subsamples).
    units
        Without a template: POINT:UNITS.
    point_scale, channel_scale, channel_offset
        Without a template, for integer storage: POINT:SCALE (coordinate units per stored
        step) and each channel's ANALOG:SCALE and OFFSET.
    processor, storage
        As for :func:`c3dxr.to_c3d`.  Integer storage keeps the template's scales when its frames
        fit them, else fits them to its frames; a template without frames must carry them.
    overwrite, fsync, storage_options
        As for :func:`c3dxr.to_c3d`.

    Raises
    ------
    C3DError
        A layout that cannot become C3D, or integer storage without scales.
    FileExistsError
        The target exists and ``overwrite`` is False (checked again when the file is written).

    Examples
    --------
    >>> with c3dxr.C3DWriter("capture.c3d", point_labels=["A", "B"], rate=100.0) as out:  # doctest: +SKIP
    ...     for frames in stream:  # (n, 2, 3) arrays of coordinates
    ...         out.append_arrays(points=frames)
    """

    def __init__(
        self,
        target: str | os.PathLike[str] | Any,
        template: xr.Dataset | None = None,
        *,
        point_labels: Sequence[str] = (),
        channel_labels: Sequence[str] = (),
        rate: float | None = None,
        subsamples: int = 1,
        units: str = "mm",
        point_scale: float | None = None,
        channel_scale: Sequence[float] | np.ndarray | None = None,
        channel_offset: Sequence[float] | np.ndarray | None = None,
        processor: str | None = None,
        storage: str | None = None,
        overwrite: bool = False,
        fsync: bool = True,
        storage_options: dict[str, Any] | None = None,
    ) -> None:
        if template is None:
            template = _scratch_template(
                point_labels, channel_labels, rate, subsamples, units, point_scale, channel_scale, channel_offset
            )
        elif not isinstance(template, xr.Dataset):
            raise TypeError(f"template must be an xarray.Dataset, not {type(template).__name__}")
        if "rotations" in template:
            raise C3DError("C3DWriter does not write ROTATION sections; drop the rotations variable, or use to_c3d")
        self.target, self.overwrite, self.fsync, self.storage_options = target, overwrite, fsync, storage_options
        self.path = writable_path(target)
        if self.path is not None and not overwrite and os.path.lexists(self.path):
            raise FileExistsError(f"{self.path} exists; pass overwrite=True to replace it")
        self.template = template
        self.processor, self.storage = processor, storage or str(template.attrs.get("c3d_storage", "float"))
        records = self._template_records(template)
        self.layout = records.layout
        self.scales = Scales(records.scale, records.analog_scale, records.analog_offset)
        self.gen_scale = records.gen_scale
        self.sizes = {dim: template.sizes.get(dim, 0) for dim in ("point", "subsample", "channel")}
        self.sizes["subsample"] = template.sizes.get("subsample", 1)
        self.first_frame: int | None = None
        self.frames = 0  # frames written so far
        folder = Path(self.path).parent if self.path is not None else None
        self._spool: IO[bytes] | None = tempfile.TemporaryFile(dir=folder, prefix=".c3dxr-frames-")

    def _template_records(self, template: xr.Dataset) -> FileRecords:
        """The records of the template: its scales, checked against its frames."""
        has_frames = template.sizes.get("frame", 0) > 0
        if self.storage == "integer" and not has_frames:
            missing = [
                what
                for what, there in (
                    ("POINT:SCALE", "POINT:SCALE" in template.attrs or template.sizes.get("point", 0) == 0),
                    ("channel_scale", "channel_scale" in template.coords or template.sizes.get("channel", 0) == 0),
                )
                if not there
            ]
            if missing:
                raise C3DError(
                    f"integer storage needs the scales before the frames come: the template has no {' or '.join(missing)} "
                    "(give point_scale= and channel_scale=, or a template with frames to fit them to)"
                )
        with warnings.catch_warnings():  # about the template's own frames, which are not written
            warnings.simplefilter("ignore", C3DWarning)
            return records_from_dataset(template, processor=self.processor, storage=self.storage, fit_scales=has_frames)

    # -- frames ---------------------------------------------------------------------------

    def append(self, frames: xr.Dataset) -> None:
        """Append the frames of a Dataset with the template's points and channels (lazy or
        dask-backed ones are read a run of frames at a time).

        Parameters
        ----------
        frames
            Frames to write after those already written; its ``frame`` numbers, if it has
            them, must follow on from theirs.

        Raises
        ------
        C3DError
            Other points or channels than the template's, frame numbers that do not follow
            on, or values the storage cannot hold at the file's scales.
        """
        if not isinstance(frames, xr.Dataset):
            raise TypeError(f"append takes an xarray.Dataset of frames, not {type(frames).__name__}; see append_arrays")
        for dim, size in self.sizes.items():
            got = frames.sizes.get(dim, 1 if dim == "subsample" else 0)
            if got != size:
                raise C3DError(f"appended frames have {got} {dim}(s); the file has {size}")
        for coord in ("point", "channel"):
            if coord in frames.coords and coord in self.template.coords:
                if list(map(str, frames[coord].values)) != list(map(str, self.template[coord].values)):
                    raise C3DError(
                        f"appended frames have other {coord}s than the file: {list(frames[coord].values)[:5]}"
                    )
        count = frames.sizes.get("frame", 0)
        if "frame" in frames.coords and count:
            numbers = np.asarray(frames["frame"].values)
            if self.first_frame is None:
                self.first_frame = int(numbers[0])
            first = self.first_frame
            expected = np.arange(first + self.frames, first + self.frames + count)
            if not np.array_equal(numbers, expected):
                raise C3DError(
                    f"appended frames are numbered {numbers[0]}..{numbers[-1]}; the file's next frames are {expected[0]}..{expected[-1]}"
                )
        points, analogs = frame_values(frames, storage=self.storage)
        factor = (self.scales.analog * self.gen_scale).astype(np.float32)
        self._write(points, analogs, count, source_words(frames, self.layout, factor, self.scales.offset))

    def append_arrays(
        self,
        *,
        points: np.ndarray | None = None,
        residuals: np.ndarray | None = None,
        camera_masks: np.ndarray | None = None,
        analogs: np.ndarray | None = None,
    ) -> None:
        """Append frames given as arrays in the file's order (at least one of them).

        Parameters
        ----------
        points
            (frame, point, 3) coordinates, NaN for an invalid point (default: all invalid).
        residuals
            (frame, point) residuals (default 0).
        camera_masks
            (frame, point) camera bit masks, 0..127 (default 0).
        analogs
            (frame, subsample, channel) samples in physical units (default 0).

        Raises
        ------
        C3DError
            Arrays of other shapes than the file's frames, or values the storage cannot hold.
        """
        given = {"points": points, "residuals": residuals, "camera_masks": camera_masks, "analogs": analogs}
        arrays = {name: np.asarray(value) for name, value in given.items() if value is not None}
        if not arrays:
            raise C3DError("append_arrays needs at least one of points, residuals, camera_masks, analogs")
        count = next(iter(arrays.values())).shape[0] if next(iter(arrays.values())).ndim else 0
        p, s, c = self.sizes["point"], self.sizes["subsample"], self.sizes["channel"]
        shapes = {
            "points": (count, p, 3),
            "residuals": (count, p),
            "camera_masks": (count, p),
            "analogs": (count, s, c),
        }
        for name, array in arrays.items():
            if array.shape != shapes[name]:
                raise C3DError(f"{name} has shape {array.shape}; {count} frames of this file need {shapes[name]}")
        fills = {"points": np.float32(np.nan), "residuals": np.float32(0), "camera_masks": np.uint8(0)}
        for name, shape in shapes.items():  # the others, as to_c3d fills a missing variable
            arrays.setdefault(name, np.broadcast_to(fills.get(name, np.float32(0)), shape))
        frames = xr.Dataset({name: (DIMS[name], array) for name, array in arrays.items()})
        points_data, analog_values = frame_values(frames, storage=self.storage)
        self._write(points_data, analog_values, count)

    def _write(
        self,
        points: PointData,
        analogs: Any,
        count: int,
        stored: Callable[[int, int], np.ndarray | None] | None = None,
    ) -> None:
        """Encode ``count`` frames into the temporary file, ENCODE_BYTES at a time, keeping the
        ``stored`` words of a float-storage source where they decode to the values (as to_c3d)."""
        if self._spool is None:
            raise C3DError("this C3DWriter is closed")
        if self.first_frame is None and count:
            self.first_frame = self._first_number()
        step = max(1, ENCODE_BYTES // max(self.layout.frame_bytes, 1))
        buffer = np.zeros(min(step, count), dtype=self.layout.dtype)
        try:
            for start in range(0, count if self.layout.frame_bytes else 0, step):
                there = slice(start, min(start + step, count))
                piece = buffer[: there.stop - start]
                taken = PointData(points.points[there], points.residuals[there], points.camera_masks[there])
                samples = analogs[there]  # read once (a lazy source decodes them)
                try:
                    encode_points(taken, self.layout, self.scales.point, out=piece["points"])
                    encode_analogs(
                        samples,
                        self.layout,
                        self.scales.analog,
                        self.scales.offset,
                        self.gen_scale,
                        out=piece["analogs"],
                    )
                    words = stored(there.start, there.stop) if stored is not None else None
                    if words is not None:
                        keep_source_words(
                            words,
                            samples,
                            self.layout,
                            self.scales.analog,
                            self.scales.offset,
                            self.gen_scale,
                            piece["analogs"],
                        )
                except ValueError as exc:
                    raise C3DError(f"frames {self.frames + start + 1}-{self.frames + there.stop}: {exc}") from exc
                self._spool.write(piece.view(np.uint8).data)
        except BaseException:
            self._spool.seek(self.frames * self.layout.frame_bytes)  # the frames before stay written
            self._spool.truncate()
            raise
        self.frames += count

    def _first_number(self) -> int:
        """The first frame's number: the template's first frame, else 1."""
        if "frame" in self.template.coords and self.template.sizes.get("frame", 0):
            return int(self.template["frame"].values[0])
        return 1

    # -- the file -------------------------------------------------------------------------

    def close(self) -> None:
        """Write the file: header and parameters for the frames appended, then the frames.

        Raises
        ------
        C3DError
            The frames written cannot become C3D (for example more than the 16-bit counts allow).
        FileExistsError
            The target appeared meanwhile and ``overwrite`` is False.
        """
        if self._spool is None:
            return
        try:
            records = records_from_dataset(
                self._written(), processor=self.processor, storage=self.storage, fit_scales=False, scales=self.scales
            )
            head = encode_start(records)
            if self.path is not None:
                write_file(self.path, _chunks(head, self), overwrite=self.overwrite, fsync=self.fsync)
            else:
                write_target(
                    self.target, _chunks(head, self), overwrite=self.overwrite, storage_options=self.storage_options
                )
        finally:
            self.abort()

    def abort(self) -> None:
        """Drop the frames appended and write nothing (what leaving the ``with`` on an exception does)."""
        if self._spool is not None:
            self._spool.close()
            self._spool = None

    def _stored(self) -> Iterator[bytes]:
        """The encoded frames, ENCODE_BYTES at a time."""
        assert self._spool is not None
        self._spool.seek(0)
        while chunk := self._spool.read(ENCODE_BYTES):
            yield chunk

    def _written(self) -> xr.Dataset:
        """The template with the frames written in place of its own (data variables that are
        never read): what the parameters and header are made from."""
        ds = self.template.drop_vars([name for name, v in self.template.variables.items() if "frame" in v.dims])
        first = self.first_frame if self.first_frame is not None else self._first_number()
        frames = pd.RangeIndex(first, first + self.frames, name="frame")  # no array of every number
        coords: dict[str, Any] = {"frame": frames}
        if "time" in self.template.coords and self.template.sizes.get("frame", 0) >= 2:
            rate = 1.0 / float(np.median(np.diff(self.template["time"].values.astype(np.float64))))
            times = (np.arange(self.frames, dtype=np.float64)) / rate + float(self.template["time"].values[0])
            coords["time"] = ("frame", times)
        ds = ds.assign_coords(coords)
        shapes = {
            "frame": self.frames,
            "point": self.sizes["point"],
            "axis": 3,
            "subsample": self.sizes["subsample"],
            "channel": self.sizes["channel"],
        }
        for name in STREAMED:
            dims = DIMS[name]
            shape = tuple(shapes[d] for d in dims)
            dtype = np.dtype(np.uint8 if name == "camera_masks" else np.float32)
            attrs = self.template[name].attrs if name in self.template else {}
            ds[name] = xr.Variable(dims, indexing.LazilyIndexedArray(_Unwritten(shape, dtype)), attrs)
        return ds

    def __enter__(self) -> C3DWriter:
        return self

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


def _chunks(head: tuple[bytes, bytes], writer: C3DWriter) -> Iterator[bytes]:
    """The whole file: header, parameter section, the frames from the temporary file, padding."""
    yield from head
    yield from writer._stored()
    yield bytes(-(writer.frames * writer.layout.frame_bytes) % BLOCK)


def _scratch_template(
    point_labels: Sequence[str],
    channel_labels: Sequence[str],
    rate: float | None,
    subsamples: int,
    units: str,
    point_scale: float | None,
    channel_scale: Sequence[float] | np.ndarray | None,
    channel_offset: Sequence[float] | np.ndarray | None,
) -> xr.Dataset:
    """A Dataset without frames that has the layout the keywords describe."""
    if rate is None or not rate > 0:
        raise C3DError(f"a C3DWriter without a template needs rate= (the point rate in Hz, > 0), not {rate!r}")
    points, channels = list(map(str, point_labels)), list(map(str, channel_labels))
    coords: dict[str, Any] = {
        "point": points,
        "axis": ["x", "y", "z"],
        "channel": channels,
        "subsample": np.arange(subsamples),
    }
    if channel_scale is not None:
        coords["channel_scale"] = ("channel", np.asarray(channel_scale, np.float64))
    if channel_offset is not None:
        coords["channel_offset"] = ("channel", np.asarray(channel_offset, np.float64))
    attrs: dict[str, Any] = {"POINT:RATE": float(rate)}
    if point_scale is not None:
        attrs["POINT:SCALE"] = float(point_scale)
    data = {
        name: (DIMS[name], np.zeros((0, *(len(coords[d]) if d != "axis" else 3 for d in DIMS[name][1:]))))
        for name in STREAMED
    }
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    ds["points"].attrs["units"] = units
    return ds
