"""Record layer: a C3D file as records (header, parameters, a resolved description of its data).

:class:`C3DFile` reads a file through its :class:`~.source.ByteSource` (a local file read by
positioned reads, a buffer, a stream or ranged requests, see :mod:`.source`), which the lazy data keeps.  It locates the
sections, decodes the header and parameters, and resolves what the data section holds
(processor, storage, counts, rates, first frame, frame count, analog scaling) with the
cross-checks and repairs of the format notes (docs/format.md §6.5, §6.6, §7.1.1, §8).  Every
repair goes through the ``errors=`` policy.  Stored frames are arrays over the bytes the source
reads (:meth:`C3DFile.raw_frames`).  Writing, the same tables run backwards, is in :mod:`.writer`;
the ROTATION section in :mod:`.rotation`.

Imports: numpy and the other record modules only (never xarray).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..error import C3DError, ErrorPolicy, check_policy, report
from .frames import FrameLayout
from .header import BLOCK, HEADER_KEY, Header, decode_header
from .parameter import CHAR, FLOAT, INT, MAX_BLOCKS, Parameter, ParameterSection, decode_parameters
from .processor import BY_CODE, Processor
from .rotation import RotationDescription
from .source import ByteSource, MemoryBuffer, open_source

LONG_FRAMES_MARK = 65535  # POINT:FRAMES value meaning "see LONG_FRAMES or TRIAL"
FLOAT32_EXACT = 1 << 24  # float32 holds every whole number below this one; from it on, a count may be rounded
COUNT_FLOOR = 1024  # points or channels believed whatever the file: their arrays take about 0.3 MB


@dataclass
class DataDescription:
    """What the data section holds, after cross-checking header, parameters and file size."""

    layout: FrameLayout
    scale: float  # POINT:SCALE as used (sign gives the storage)
    point_rate: float
    analog_rate: float
    data_offset: int  # file byte offset of frame 1
    frame_count: int
    first_frame: int
    analog_scale: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per channel
    analog_offset: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gen_scale: float = 1.0

    def frames(self, source: ByteSource, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Structured array of stored frames ``start:stop`` (0-based), read from ``source`` in
        one range (a copy read from a local file, or a view of a buffer).

        Raises
        ------
        C3DError
            The source no longer holds those bytes (the file changed after opening).
        """
        stop = self.frame_count if stop is None else min(stop, self.frame_count)
        start = max(0, min(start, stop))
        dtype = self.layout.dtype
        if dtype.itemsize == 0:
            return np.zeros(stop - start, dtype=dtype)
        raw = source.read(self.data_offset + start * dtype.itemsize, (stop - start) * dtype.itemsize)
        return np.frombuffer(raw, dtype=dtype, count=stop - start)


class C3DFile:
    """Records of one C3D file, read from a :class:`~.source.ByteSource` (or a buffer)."""

    def __init__(
        self,
        buffer: ByteSource | bytes | bytearray | memoryview,
        *,
        errors: ErrorPolicy = "warn",
        name: str | None = None,
    ):
        self.errors = check_policy(errors)
        if not isinstance(buffer, ByteSource):
            buffer = MemoryBuffer(buffer, name or "<bytes>")
        self.source = buffer
        self.name = name or buffer.name
        self._undeclared = False  # no frame count declared (POINT:FRAMES 0, header last < first)
        self._rounded_long_frames = 0.0  # a LONG_FRAMES from 2^24 on without TRIAL fields (maybe rounded)
        self._buffer = buffer
        self.size = len(buffer)
        self.base = self._find_base()
        parameter_block = buffer[self.base]
        if parameter_block < 2:
            raise C3DError(
                f"{self.name}: header byte 0 gives parameter block {parameter_block}; C3D files put the parameter section at block 2 or later"
            )
        self.parameter_offset = self.base + (parameter_block - 1) * BLOCK
        if self.parameter_offset + 4 > self.size:
            raise C3DError(
                f"{self.name}: parameter section at byte {self.parameter_offset} lies past the end of the file ({self.size} bytes)"
            )
        self.processor = self._find_processor(buffer[self.parameter_offset + 3])
        self.header: Header = decode_header(bytes(buffer[self.base : self.base + BLOCK]), self.processor)
        self.parameters: ParameterSection = self._read_parameters(parameter_block)
        self.data = self._describe_data(parameter_block)
        self.rotations = self._describe_rotations()

    @classmethod
    def open(
        cls,
        target: str | os.PathLike[str] | Any,
        *,
        errors: ErrorPolicy = "warn",
        storage_options: dict[str, Any] | None = None,
    ) -> C3DFile:
        """Open a file wherever it is: a path (read by positioned reads), bytes, a file object, an fsspec
        ``OpenFile`` or a URL (see :func:`~.source.open_source`, which takes the same).

        Raises
        ------
        C3DError
            The file is empty, malformed, or (``errors="raise"``) has a repairable quirk.
        """
        source = open_source(target, storage_options=storage_options)
        try:
            return cls(source, errors=errors)
        except BaseException:
            source.close()
            raise

    def close(self) -> None:
        """Release the source's descriptor or handle (the lazy arrays of a Dataset share it)."""
        self.source.close()

    def __enter__(self) -> C3DFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- sections -------------------------------------------------------------------------

    def _find_base(self) -> int:
        """Offset of the header: 0, or past leading zero bytes (a Vicon quirk, docs/format.md §8)."""
        if self.size < 2:
            raise C3DError(f"{self.name}: {self.size} bytes is too short for a C3D header")
        limit = min(self.size, 64 * BLOCK)
        buf = bytes(self._buffer[:limit])  # one read, however the bytes are reached
        if buf[1] == HEADER_KEY and buf[0] != 0:
            return 0
        start = next((i for i in range(limit) if buf[i] != 0), None)
        if start is not None and start > 0 and start + 1 < len(buf) and buf[start + 1] == HEADER_KEY:
            report(self.errors, f"{self.name}: {start} zero bytes precede the header; skipped them")
            return start
        raise C3DError(f"{self.name}: byte 1 is 0x{buf[1]:02X}, not the C3D key 0x50: not a C3D file")

    def _find_processor(self, code: int) -> Processor:
        if code in BY_CODE:
            return BY_CODE[code]
        if code in (1, 2, 3):
            report(
                self.errors,
                f"{self.name}: processor byte at {self.parameter_offset + 3} is {code}, taken as {83 + code}",
            )
            return BY_CODE[83 + code]
        raise C3DError(
            f"{self.name}: processor byte at {self.parameter_offset + 3} is {code}; expected 84 (Intel), 85 (DEC) or 86 (MIPS)"
        )

    def _read_parameters(self, parameter_block: int) -> ParameterSection:
        end = min(self.size, self.parameter_offset + MAX_BLOCKS * BLOCK)
        if self.header.data_start > parameter_block:
            end = min(end, max(self.parameter_offset + BLOCK, self.base + (self.header.data_start - 1) * BLOCK))
        data = bytes(self._buffer[self.parameter_offset : end])
        return decode_parameters(data, self.processor, base=self.parameter_offset, errors=self.errors, where=self.name)

    # -- parameter access -----------------------------------------------------------------

    def parameter(self, group: str, name: str) -> Parameter | None:
        return self.parameters.get(group, name)

    def count(self, group: str, name: str) -> int | None:
        """A count or pointer parameter read unsigned (int16 bits as uint16), or None."""
        p = self.parameter(group, name)
        if p is None or p.type == CHAR or p.value.size == 0:
            return None
        first = p.numbers()[0]
        if p.type == INT:
            return int(np.int16(first).view(np.uint16))
        if p.type == FLOAT:
            return int(round(float(first))) if np.isfinite(first) and first >= 0 else None
        return int(np.int8(first).view(np.uint8))

    def _used(self, group: str) -> int | None:
        """GROUP:USED as a count, or None when missing or beyond the 65535 a count can be (a
        float can say more: 3e8 channels in a small file would size arrays by it)."""
        used = self.count(group, "USED")
        if used is not None and used > 0xFFFF:
            report(self.errors, f"{self.name}: {group}:USED is {used}, more than a count holds (65535); ignored")
            return None
        return used

    def real(self, group: str, name: str) -> float | None:
        p = self.parameter(group, name)
        if p is None or p.type == CHAR or p.value.size == 0:
            return None
        return float(p.numbers()[0])

    def strings(self, group: str, name: str) -> list[str]:
        """A char parameter and its continuations (NAME2, NAME3, …) as one list of strings."""
        out: list[str] = []
        for p in self.parts(group, name):
            out += p.strings() if p.type == CHAR else [str(v) for v in p.numbers()]
        return out

    def numbers(self, group: str, name: str) -> np.ndarray:
        """A numeric parameter and its continuations as one float64 array."""
        parts = [p.numbers().astype(np.float64) for p in self.parts(group, name) if p.type != CHAR]
        return np.concatenate(parts) if parts else np.zeros(0)

    def parts(self, group: str, name: str) -> list[Parameter]:
        """GROUP:NAME followed by its continuations GROUP:NAME2, GROUP:NAME3, …"""
        parts = []
        p = self.parameter(group, name)
        k = 2
        while p is not None:
            parts.append(p)
            p = self.parameter(group, f"{name}{k}")
            k += 1
        return parts

    # -- data description -----------------------------------------------------------------

    def _describe_data(self, parameter_block: int) -> DataDescription:
        """What the data section holds: rates, counts, storage, frames and analog scaling, each
        cross-checked between header and parameters (docs/format.md §8)."""
        h, name = self.header, self.name
        point_rate = self._point_rate()
        channels, subsamples, analog_rate = self._analog_sampling(point_rate)
        points = self._point_count()
        scale = self._point_scale()
        declared = self._declared_frames()
        data_offset = self._data_offset(parameter_block)
        unsigned = [s.upper() for s in self.strings("ANALOG", "FORMAT")][:1] == ["UNSIGNED"]
        available = max(self.size - data_offset, 0)

        def layout(is_float: bool, n_points: int) -> FrameLayout:
            return FrameLayout(self.processor, is_float, n_points, subsamples, channels, unsigned)

        if scale == 0 or not np.isfinite(scale):
            fits_int = layout(False, points).frame_bytes * declared <= available
            is_float = not fits_int
            report(
                self.errors,
                f"{name}: POINT:SCALE is {scale:g}; storage taken as {'float' if is_float else 'integer'} from the file size, scale 1",
            )
            scale = -1.0 if is_float else 1.0
        is_float = scale < 0
        points, channels = self._bounded_counts(points, channels, subsamples, 4 if is_float else 2, data_offset)
        if points != h.point_count:
            chosen = points
            if (
                h.point_count
                and layout(is_float, points).frame_bytes * declared
                > available
                >= layout(is_float, h.point_count).frame_bytes * declared
            ):
                chosen = h.point_count
            report(
                self.errors,
                f"{name}: header says {h.point_count} points, POINT:USED {points}; using {chosen}, which the file size supports",
            )
            points = chosen
        if channels and h.analog_count != channels * subsamples and channels * subsamples <= 0xFFFF:
            report(
                self.errors,
                f"{name}: header word 3 says {h.analog_count} analog samples per frame, ANALOG:USED x samples per frame is {channels * subsamples}; using the parameters",
            )

        frame_layout = layout(is_float, points)
        if frame_layout.frame_bytes > np.iinfo(np.int32).max:  # numpy's limit for one record
            raise C3DError(
                f"{name}: {points} points and {channels} channels x {subsamples} samples make frames of {frame_layout.frame_bytes} bytes, more than any file holds"
            )
        analog_scale, analog_offset, gen_scale = self._analog_scaling(channels, unsigned)
        first_frame = self._first_frame()
        if first_frame != h.first_frame and min(first_frame, 0xFFFF) != h.first_frame:
            report(
                self.errors,
                f"{name}: TRIAL:ACTUAL_START_FIELD says the first frame is {first_frame}, header word 4 {h.first_frame}; using the TRIAL field",
            )
        frame_count = self._fit_frames(declared, frame_layout, data_offset)
        return DataDescription(
            layout=frame_layout,
            scale=float(scale),
            point_rate=float(point_rate),
            analog_rate=float(analog_rate),
            data_offset=data_offset,
            frame_count=frame_count,
            first_frame=first_frame,
            analog_scale=analog_scale,
            analog_offset=analog_offset,
            gen_scale=gen_scale,
        )

    def _bounded_counts(
        self, points: int, channels: int, subsamples: int, word: int, data_offset: int
    ) -> tuple[int, int]:
        """POINT:USED and ANALOG:USED no larger than the file's bytes justify, so that the arrays
        sized by them (labels, scales, coordinates) stay in proportion to the file.

        A count is believed up to the labels the parameter section spells out (each takes bytes
        of the file; empty strings declared by dimensions take none), up to COUNT_FLOOR whatever
        the file, and, when one frame of the data section can hold them, up to what that frame
        holds (points first, then channels in the bytes left).  A count cut to what a frame
        holds leaves at least that frame in the file, so the Dataset writes back a file that
        reads the same; when no frame fits, the counts are cut to the labels or COUNT_FLOOR.
        Real files, with frames or labels, are never cut (docs/format.md §8).
        """
        available = max(self.size - data_offset, 0)
        named = {group: self._named_labels(group) for group in ("POINT", "ANALOG")}
        point_cap = max(named["POINT"], COUNT_FLOOR, available // (4 * word))
        new_points = min(points, point_cap)
        channel_cap = max(named["ANALOG"], COUNT_FLOOR, (available - 4 * word * new_points) // (subsamples * word))
        new_channels = min(channels, channel_cap)
        if word * (4 * new_points + subsamples * new_channels) > available:  # no frame of them: labels or the floor
            new_points = min(new_points, max(named["POINT"], COUNT_FLOOR))
            new_channels = min(new_channels, max(named["ANALOG"], COUNT_FLOOR))
        for group, kind, count, new in (
            ("POINT", "points", points, new_points),
            ("ANALOG", "analog channels", channels, new_channels),
        ):
            if new < count:
                report(
                    self.errors,
                    f"{self.name}: {count} {kind} declared, more than the file holds (the data section from byte {data_offset} has {available} bytes, {group}:LABELS names {named[group]}); using {new}",
                )
        return new_points, new_channels

    def _named_labels(self, group: str) -> int:
        """How many labels GROUP:LABELS (and LABELS2, …) spell out in bytes of the file."""
        return sum(
            int(np.prod(p.dims[1:], dtype=np.int64))
            for p in self.parts(group, "LABELS")
            if p.type == CHAR and p.dims and p.dims[0] > 0
        )

    def _point_rate(self) -> float:
        """POINT:RATE, or the header's frame rate where the parameter is missing or not positive
        (0 when neither is usable)."""
        h, name = self.header, self.name
        point_rate = self.real("POINT", "RATE")
        header_rate = h.frame_rate if np.isfinite(h.frame_rate) else 0.0
        if point_rate is None or not np.isfinite(point_rate) or point_rate <= 0:
            if header_rate > 0:
                if self.parameter("POINT", "RATE") is not None or self.parameter("POINT", "USED") is not None:
                    report(
                        self.errors,
                        f"{name}: POINT:RATE is missing or not positive; using the header's {h.frame_rate:g} Hz",
                    )
                return h.frame_rate
            return 0.0
        if header_rate > 0 and np.float32(point_rate) != np.float32(h.frame_rate):
            report(
                self.errors,
                f"{name}: header frame rate {h.frame_rate:g} Hz differs from POINT:RATE {point_rate:g} Hz; using POINT:RATE",
            )
        return point_rate

    def _analog_sampling(self, point_rate: float) -> tuple[int, int, float]:
        """(channels, samples per frame, analog rate): ANALOG:USED and the rates, or header words
        3 and 10 where the parameters are missing or do not make a whole number of samples."""
        h, name = self.header, self.name
        channels = self._used("ANALOG")
        if channels is None:
            channels = h.analog_count // h.analog_per_frame if h.analog_per_frame else 0
            if channels:
                report(self.errors, f"{name}: ANALOG:USED is missing; {channels} channels from header words 3 and 10")
        analog_rate = self.real("ANALOG", "RATE")
        if analog_rate is not None and not np.isfinite(analog_rate):
            analog_rate = 0.0  # unusable: handled as "not positive"
        subsamples = 0
        if analog_rate is not None and analog_rate > 0 and point_rate > 0:
            ratio = analog_rate / point_rate
            subsamples = int(round(ratio))
            if not 1 <= subsamples <= 0xFFFF or abs(ratio - subsamples) > 1e-3 * ratio:  # word 10 is 16-bit
                report(
                    self.errors,
                    f"{name}: ANALOG:RATE / POINT:RATE = {ratio:g} is not a whole number from 1 to 65535; using header word 10 ({h.analog_per_frame})",
                )
                subsamples = h.analog_per_frame
        else:
            subsamples = h.analog_per_frame
            if channels and (analog_rate is None or analog_rate <= 0):
                report(
                    self.errors,
                    f"{name}: ANALOG:RATE is missing or not positive; {subsamples} samples per frame from header word 10",
                )
        subsamples = max(subsamples, 1)
        if analog_rate is None or analog_rate <= 0:
            analog_rate = subsamples * point_rate
        if channels and h.analog_per_frame != subsamples:
            report(
                self.errors,
                f"{name}: header word 10 says {h.analog_per_frame} analog samples per frame, the rates say {subsamples}; using the rates",
            )
        return channels, subsamples, analog_rate

    def _point_count(self) -> int:
        """POINT:USED, or the header's count where the parameter is missing."""
        points = self._used("POINT")
        if points is None:
            points = self.header.point_count
            if self.parameter("POINT", "USED") is None and self.parameters.group("POINT") is not None:
                report(self.errors, f"{self.name}: POINT:USED is missing; {points} points from the header")
        return points

    def _point_scale(self) -> float:
        """POINT:SCALE (its sign gives the storage), or the header's where the parameter is missing."""
        h, name = self.header, self.name
        scale = self.real("POINT", "SCALE")
        if scale is None:
            return h.scale
        if h.scale != 0 and (scale < 0) != (h.scale < 0):
            report(
                self.errors,
                f"{name}: header scale {h.scale:g} and POINT:SCALE {scale:g} disagree on the storage; using POINT:SCALE",
            )
        elif np.float32(scale) != np.float32(h.scale):
            report(
                self.errors, f"{name}: header scale {h.scale:g} differs from POINT:SCALE {scale:g}; using POINT:SCALE"
            )
        return scale

    def _describe_rotations(self) -> RotationDescription | None:
        """The ROTATION section (docs/format.md §7.7), when ROTATION:USED and DATA_START say there
        is one, checked like the data section: counts of at most 65535, a whole RATE / POINT:RATE
        ratio, a start block past the parameter section.  Frames the section lacks read as NaN,
        as long as that padding is no larger than the file; otherwise the section is dropped
        (its parameters stay)."""
        name = self.name
        segments, block = self._used("ROTATION"), self.count("ROTATION", "DATA_START")
        if not segments or not block:
            return None
        offset = self.base + (block - 1) * BLOCK
        if offset < self.parameter_offset + BLOCK:
            report(
                self.errors, f"{name}: ROTATION:DATA_START {block} lies in the header or parameters; rotations dropped"
            )
            return None
        data_end = self.data.data_offset + self.data.frame_count * self.data.layout.frame_bytes
        if self.data.data_offset <= offset < data_end:
            report(
                self.errors,
                f"{name}: ROTATION:DATA_START {block} (byte {offset}) lies in the data section (bytes "
                f"{self.data.data_offset}-{data_end}); rotations dropped",
            )
            return None
        subsamples = self.count("ROTATION", "RATIO")
        if subsamples is not None and subsamples > 0xFFFF:
            report(self.errors, f"{name}: ROTATION:RATIO is {subsamples}, more than a count holds; using 1")
            subsamples = 1
        rate = self.real("ROTATION", "RATE")
        if not subsamples and rate is not None and self.data.point_rate > 0:
            ratio = rate / self.data.point_rate if np.isfinite(rate) else np.nan
            if np.isfinite(ratio) and 1 <= round(ratio) <= 0xFFFF and abs(ratio - round(ratio)) <= 1e-3 * ratio:
                subsamples = int(round(ratio))
            else:
                report(
                    self.errors,
                    f"{name}: ROTATION:RATE / POINT:RATE = {ratio:g} is not a whole number from 1 to 65535; using 1",
                )
        subsamples = max(subsamples or 1, 1)
        record = subsamples * segments * 17 * self.processor.float_word.itemsize
        if record > np.iinfo(np.int32).max:  # numpy's limit for one record, and more than any file holds
            report(
                self.errors,
                f"{name}: ROTATION frames of {record} bytes are more than any file holds; rotations dropped",
            )
            return None
        available = max(self.size - offset, 0) // record
        frames = self.data.frame_count
        if frames > available:
            padding = (frames - available) * record
            if padding > self.size:
                report(
                    self.errors,
                    f"{name}: the ROTATION section (from byte {offset}, {record} bytes a frame) holds {available} "
                    f"of {frames} frames; padding the rest would take {padding} bytes, more than the file: rotations dropped",
                )
                return None
            report(
                self.errors,
                f"{name}: the ROTATION section (from byte {offset}) holds {available} of {frames} frames; the rest are NaN",
            )
        return RotationDescription(self.processor, offset, min(frames, available), subsamples, segments)

    def _trial_field(self, name: str) -> int | None:
        p = self.parameter("TRIAL", name)
        if p is None or p.type != INT or p.value.size < 2:
            return None
        low, high = (int(v) for v in p.numbers()[:2].astype(np.int16).view(np.uint16))
        return low + 65536 * high

    def _first_frame(self) -> int:
        start = self._trial_field("ACTUAL_START_FIELD")
        return start if start is not None else self.header.first_frame

    def _declared_frames(self) -> int:
        """Frame count from the parameters (docs/format.md §7.1.1), before checking the file size."""
        h, name = self.header, self.name
        header_count = h.last_frame - h.first_frame + 1 if h.last_frame >= h.first_frame else 0
        p = self.parameter("POINT", "FRAMES")
        n = self.count("POINT", "FRAMES")
        if n is None or n == 0:
            if p is not None and n is None:
                report(self.errors, f"{name}: POINT:FRAMES is unusable; {header_count} frames from header words 4-5")
            if header_count == 0:
                self._undeclared = True  # none declared anywhere: _fit_frames reads what the file holds
            return header_count
        if n == LONG_FRAMES_MARK:
            long_frames = self.real("POINT", "LONG_FRAMES")
            start, end = self._trial_field("ACTUAL_START_FIELD"), self._trial_field("ACTUAL_END_FIELD")
            trial = end - start + 1 if start is not None and end is not None and end >= start else None
            if long_frames is not None and np.isfinite(long_frames) and long_frames >= n:
                if trial is not None and np.float32(trial) == np.float32(long_frames):
                    return trial  # exact, where the float32 LONG_FRAMES rounds counts past 2^24 (docs/format.md §7.1.1)
                if trial is not None:
                    report(
                        self.errors,
                        f"{name}: POINT:LONG_FRAMES says {long_frames:g} frames, TRIAL fields {start}-{end}; using LONG_FRAMES",
                    )
                elif long_frames >= FLOAT32_EXACT:
                    self._rounded_long_frames = float(np.float32(long_frames))
                return int(round(long_frames))
            if long_frames is not None:
                report(
                    self.errors,
                    f"{name}: POINT:LONG_FRAMES is {long_frames:g}, not a count of 65535 frames or more; ignored",
                )
            if start is not None and end is not None and end >= start:
                return end - start + 1
            return n
        clipped = h.last_frame == 65535 and self._first_frame() + n - 1 >= 65535  # word 5 can say no more
        if n != header_count and not clipped:
            report(
                self.errors,
                f"{name}: header frames {h.first_frame}-{h.last_frame} give {header_count} frames, POINT:FRAMES {n}; using POINT:FRAMES",
            )
        return n

    def _data_offset(self, parameter_block: int) -> int:
        """File offset of the data section: POINT:DATA_START or header word 9 (docs/format.md §6.5)."""
        h, name = self.header, self.name
        section_end = parameter_block + 1  # the parameter section is at least one block

        def usable(block: int | None) -> bool:
            return block is not None and block >= section_end and self.base + (block - 1) * BLOCK <= self.size

        from_parameter = self.count("POINT", "DATA_START")
        if from_parameter == h.data_start and usable(h.data_start):
            block = h.data_start
        elif usable(h.data_start):
            block = h.data_start
            report(
                self.errors,
                f"{name}: POINT:DATA_START is {'missing' if from_parameter is None else from_parameter}, header word 9 is {h.data_start}; using the header",
            )
        elif usable(from_parameter):
            assert from_parameter is not None
            block = from_parameter
            report(
                self.errors,
                f"{name}: header word 9 gives data block {h.data_start}, unusable; using POINT:DATA_START {block}",
            )
        else:
            raise C3DError(
                f"{name}: neither header word 9 ({h.data_start}) nor POINT:DATA_START ({from_parameter}) is a data block within the file"
            )
        return self.base + (block - 1) * BLOCK

    def _fit_frames(self, declared: int, layout: FrameLayout, data_offset: int) -> int:
        """Clamp the frame count to the complete frames the file holds."""
        frame_bytes = layout.frame_bytes
        if frame_bytes == 0:
            if declared > 65535:
                report(self.errors, f"{self.name}: {declared} frames declared with no data to hold them; kept 65535")
                return 65535
            return declared
        available = max(self.size - data_offset, 0) // frame_bytes
        if self.count("POINT", "FRAMES") == LONG_FRAMES_MARK and declared == LONG_FRAMES_MARK and available > declared:
            return self._strip_padding(available, layout, data_offset)
        if self._rounded_long_frames:  # LONG_FRAMES from 2^24 on alone: the frames the data hold, if it rounds them
            found = self._strip_padding(available, layout, data_offset)
            if float(np.float32(found)) == self._rounded_long_frames:
                return found
        if self._undeclared and available > 0:
            found = self._strip_padding(available, layout, data_offset)
            if found:
                h = self.header
                report(
                    self.errors,
                    f"{self.name}: POINT:FRAMES is 0 and header words 4-5 give frames {h.first_frame}-{h.last_frame} (none), but the data section (from byte {data_offset}) holds {found} whole frames; read them all",
                )
            return found
        if declared > available:
            end = data_offset + available * frame_bytes
            report(
                self.errors,
                f"{self.name}: the file is truncated: its data stop at byte {self.size}, inside frame {available + 1} of the {declared} declared (the data section starts at byte {data_offset}, {frame_bytes} bytes a frame); keeping the {available} complete frames, to byte {end}",
            )
            return available
        return declared

    def _strip_padding(self, count: int, layout: FrameLayout, data_offset: int) -> int:
        """Frames read to the end of the file, less trailing all-zero frames within the last block."""
        frame_bytes = layout.frame_bytes
        end = data_offset + count * frame_bytes
        while count > 0 and self.size - (end - frame_bytes) <= BLOCK and not any(self._buffer[end - frame_bytes : end]):
            count -= 1
            end -= frame_bytes
        return count

    def _analog_scaling(self, channels: int, unsigned: bool) -> tuple[np.ndarray, np.ndarray, float]:
        """Per-channel SCALE and OFFSET (padded to the channel count) and GEN_SCALE."""
        name = self.name
        scale = self.numbers("ANALOG", "SCALE")
        offset = self.numbers("ANALOG", "OFFSET")
        if unsigned:
            parts = [p for p in self.parts("ANALOG", "OFFSET") if p.type == INT]
            if parts:
                offset = np.concatenate([p.numbers().astype(np.int16).view(np.uint16) for p in parts]).astype(
                    np.float64
                )
        for label, values, fill in (("SCALE", scale, 1.0), ("OFFSET", offset, 0.0)):
            if len(values) < channels:
                report(
                    self.errors,
                    f"{name}: ANALOG:{label} has {len(values)} entries for {channels} channels; padded with {fill:g}",
                )
        scale = np.concatenate([scale[:channels], np.ones(max(channels - len(scale), 0))])
        offset = np.concatenate([offset[:channels], np.zeros(max(channels - len(offset), 0))])
        for label, values, fill in (("SCALE", scale, 1.0), ("OFFSET", offset, 0.0)):
            broken = ~np.isfinite(values)  # every sample of the channel would be NaN
            if broken.any():
                report(
                    self.errors,
                    f"{name}: ANALOG:{label} is not finite for channel(s) {', '.join(str(i + 1) for i in np.flatnonzero(broken)[:5])}; using {fill:g}",
                )
                values[broken] = fill
        gen_scale = self.real("ANALOG", "GEN_SCALE")
        if gen_scale is None:
            gen_scale = 1.0
        elif gen_scale == 0 or not np.isfinite(gen_scale):
            report(self.errors, f"{name}: ANALOG:GEN_SCALE is {gen_scale:g}; using 1")
            gen_scale = 1.0
        return scale, offset, gen_scale

    # -- frames ---------------------------------------------------------------------------

    def raw_frames(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Structured array of stored frames ``start:stop`` (0-based), over the bytes the
        source reads (a buffer's are not copied)."""
        return self.data.frames(self.source, start, stop)
