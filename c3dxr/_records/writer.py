"""Record layer: writing a C3D file, the reader's records run backwards.

:class:`FileRecords` holds everything a file is written from; :func:`encode_file` yields its bytes
in order (the data section encoded piece by piece on the worker threads); :func:`write_file` puts
them on disk atomically (a temporary file beside the target, then a rename).
Imports: numpy and the other record modules only (never xarray).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import socket
import stat
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..error import C3DError
from . import threads
from .frames import FrameLayout, PointData, StoredRangeError, decode_analogs, encode_analogs, encode_points
from .header import BLOCK, Header, encode_header
from .parameter import CHAR, INT, NUMBER_DTYPES, ParameterSection, encode_parameters, fits_type, stored_number
from .processor import Processor

ENCODE_BYTES = 4 << 20  # data-section bytes encoded at a time while writing (one buffer, reused)


@dataclass
class FileRecords:
    """Everything a C3D file is written from: the reader's records, run backwards."""

    header: Header
    parameters: ParameterSection
    processor: Processor
    layout: FrameLayout
    scale: float
    points: PointData  # each array may be anything sliced by runs of frames into numpy (a lazy source)
    analogs: np.ndarray  # (frame, subsample, channel) in physical units; likewise
    analog_scale: np.ndarray
    analog_offset: np.ndarray
    gen_scale: float
    rotations: np.ndarray | None = None  # stored ROTATION words (frame, subsample, segment, 17)
    scales_fitted: bool = True  # the integer scales were checked against the values' ranges
    # float storage: the source file's stored analog words of frames start:stop (None where it
    # has none), kept wherever they decode to the very value written
    source_analogs: Callable[[int, int], np.ndarray | None] | None = None


class ScaleMisfit(C3DError):
    """A value that the integer scales of records not fitted to the values cannot store."""


def encode_file(records: FileRecords) -> Iterator[bytes | memoryview]:
    """The file's bytes in order: header, parameter section, the data section in pieces, its
    zero padding to a block, and a ROTATION section when there is one.

    The parameter section goes at block 2 and the data right after it; header word 9 and
    POINT:DATA_START (when the section has it) both point there.  A ROTATION section follows
    the data, on a block of its own, with ROTATION:DATA_START pointing at it.  The data pieces
    (about ENCODE_BYTES each) are views of two buffers that later pieces overwrite, each piece
    encoded while the one before it is written: write each before asking for the next.  A
    C3DError (data that the storage cannot hold) can come from any piece: a
    :class:`ScaleMisfit` when the records' scales were not fitted to the values.
    """
    yield from encode_start(records)
    data_size = records.points.points.shape[0] * records.layout.dtype.itemsize
    yield from _data_pieces(records)
    yield bytes(-data_size % BLOCK)  # the last block zero-padded
    if records.rotations is not None:
        rotations = records.rotations.tobytes()
        yield rotations + bytes(-len(rotations) % BLOCK)


def encode_start(records: FileRecords) -> tuple[bytes, bytes]:
    """The header and the parameter section of the file (POINT:DATA_START and header word 9
    pointing at the data, which follows them; ROTATION:DATA_START past the data): what comes
    before the data section, for a file of ``records.points.points.shape[0]`` frames."""
    proc, section = records.processor, records.parameters
    data_start = 2 + len(encode_parameters(section, proc)) // BLOCK
    _point("POINT", "DATA_START", section, data_start)  # without it, header word 9 alone locates the data
    widened = 2 + len(encode_parameters(section, proc)) // BLOCK  # a BYTE pointer that became INT
    if widened != data_start:
        data_start = widened
        _point("POINT", "DATA_START", section, data_start)
    dtype = records.layout.dtype
    frame_count = records.points.points.shape[0]
    data_size = frame_count * dtype.itemsize
    if records.rotations is not None:
        rotation_start = data_start + -(-data_size // BLOCK)
        if rotation_start > 0xFFFF:
            raise C3DError(
                f"the ROTATION section would start at block {rotation_start}, past the 65535 of ROTATION:DATA_START"
            )
        if not _point("ROTATION", "DATA_START", section, rotation_start):
            raise C3DError("the parameter section has no ROTATION:DATA_START to point at the rotations")
    parameters = encode_parameters(section, proc)
    header = records.header
    header.parameter_block, header.data_start = 2, data_start
    return encode_header(header, proc), parameters


def _data_pieces(records: FileRecords) -> Iterator[memoryview]:
    """The data section in pieces of about ENCODE_BYTES, each encoded on the worker threads
    (into the other of two buffers) while the one before it is being written.

    Each piece's values are taken here, in the calling thread, before its encoding starts: a
    slice of a numpy array is a view, and a lazy source (which may decode on the worker
    threads itself) reads just those frames, so the memory held is two pieces' worth."""
    layout, points = records.layout, records.points
    frame_count = points.points.shape[0] if layout.frame_bytes else 0
    step = max(1, ENCODE_BYTES // max(layout.frame_bytes, 1))
    starts = range(0, frame_count, step)
    buffers = [np.zeros(min(step, frame_count), dtype=layout.dtype) for _ in starts[:2]]

    def encode(values: tuple[PointData, np.ndarray, np.ndarray | None], there: slice, piece: np.ndarray) -> None:
        """Frames ``there`` of a piece's values into ``piece``."""
        taken, analogs, stored = values
        encode_points(
            PointData(taken.points[there], taken.residuals[there], taken.camera_masks[there]),
            layout,
            records.scale,
            out=piece["points"],
        )
        encode_analogs(
            analogs[there],
            layout,
            records.analog_scale,
            records.analog_offset,
            records.gen_scale,
            out=piece["analogs"],
        )
        if stored is not None:
            keep_source_words(
                stored[there],
                analogs[there],
                layout,
                records.analog_scale,
                records.analog_offset,
                records.gen_scale,
                piece["analogs"],
            )

    def begin(k: int) -> tuple[np.ndarray, Callable[[], None]]:
        """Start encoding piece ``k``: its buffer, and the function that waits for it."""
        start, stop = starts[k], min(starts[k] + step, frame_count)
        piece = buffers[k % 2][: stop - start]
        there = slice(start, stop)
        values = (
            PointData(points.points[there], points.residuals[there], points.camera_masks[there]),
            records.analogs[there],
            records.source_analogs(start, stop) if records.source_analogs is not None else None,
        )
        part = -(-(stop - start) // threads.THREADS)  # frames each thread encodes

        def job(at: int) -> None:
            encode(values, slice(at, at + part), piece[at : at + part])

        return piece, threads.start(job, range(0, stop - start, part))

    following, k = (begin(0) if starts else None), 0
    try:
        while following is not None:
            (piece, finish), following = following, None
            try:
                finish()
            except StoredRangeError as exc:
                raise (C3DError if records.scales_fitted else ScaleMisfit)(f"data section: {exc}") from exc
            except ValueError as exc:
                raise C3DError(f"data section: {exc}") from exc
            k += 1
            if k < len(starts):
                following = begin(k)  # into the other buffer, while this piece is written
            yield piece.view(np.uint8).data
    finally:  # a write that stopped early: no encoding goes on after it
        if following is not None:
            with contextlib.suppress(Exception):
                following[1]()


def keep_source_words(
    stored: np.ndarray,
    values: np.ndarray,
    layout: FrameLayout,
    scale: np.ndarray,
    offset: np.ndarray,
    gen_scale: float,
    out: np.ndarray,
) -> None:
    """Put a source's stored analog words into ``out`` (the encoded words of ``values``)
    wherever they decode to exactly the values written (bit for bit for float32 values: the
    same NaN, the same zero's sign)."""
    decoded = decode_analogs(stored, layout, scale, offset, gen_scale)
    values = np.asarray(values)
    if values.dtype == np.float32:
        same = decoded.view(np.uint32) == values.view(np.uint32)
    else:
        same = (decoded == values) & (np.signbit(decoded) == np.signbit(values)) | np.isnan(decoded) & np.isnan(values)
    np.copyto(out, stored, where=same)


def _point(group: str, name: str, section: ParameterSection, block: int) -> bool:
    """Set a block pointer parameter (as uint16 bits), if the section has it."""
    pointer = section.get(group, name)
    if pointer is None:
        return False
    if pointer.type == CHAR or not fits_type(block, pointer.type):  # else the stored type is kept
        pointer.type = INT
    pointer.value = np.full(tuple(pointer.dims), stored_number(block, pointer.type), dtype=NUMBER_DTYPES[pointer.type])
    return True


TEMPORARY_TAG = "c3dxr-partial"  # in the name of every temporary file: .NAME.HOST.PID.TOKEN.c3dxr-partial
STALE_SECONDS = 3600.0  # a dead writer's temporary this old is removed by the next write into its folder
_SWEPT: dict[str, float] = {}  # folder -> when (time.monotonic) a write last removed stale temporaries there


def write_file(
    path: str | os.PathLike[str], chunks: Iterable[bytes | memoryview], *, overwrite: bool = False, fsync: bool = True
) -> None:
    """Write bytes to ``path`` through a temporary file in the same folder and a rename, so a
    failure (of the writing, or of ``chunks`` as they are produced) leaves no partial file and
    an existing file is replaced whole or not at all.  ``fsync`` flushes the temporary file to
    the disk before the rename, so that a crash of the machine cannot leave a partial file.

    Without ``overwrite`` the temporary file is hard-linked to ``path``, which fails when any
    file (or link, even a dangling one) of that name exists, at that moment: of two writers,
    one gets :class:`FileExistsError`.  A file system without hard links (FAT, exFAT, some
    network shares) is just as exclusive: an empty placeholder takes the name by an exclusive
    create (``O_CREAT | O_EXCL``), and the rename then replaces it; meanwhile the name holds an
    empty file, never a partial one.  With ``overwrite``, a ``path`` that is a symbolic link is
    written through: the file it points to is replaced (or created), the link stays.  A replaced
    file keeps its permission bits; a new one gets 0o666 less the umask.  The temporary file's
    name says it is c3dxr's, on which host and by which process; after a write, the
    temporaries that killed writers of this host left in the folder more than STALE_SECONDS
    ago are removed (at most once per STALE_SECONDS and folder; :func:`remove_stale_temporaries`).
    """
    path = Path(path)
    if not overwrite and os.path.lexists(path):  # as O_CREAT | O_EXCL: a link, even dangling, exists
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    if overwrite and path.is_symlink():
        path = Path(os.path.realpath(path))  # write through the link (a dangling one names its target)
    temporary = path.parent / f".{path.name}.{_host()}.{os.getpid()}.{secrets.token_hex(4)}.{TEMPORARY_TAG}"
    # os.open rather than mkstemp: the file gets the usual permissions (0o666 less the umask)
    fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            for chunk in chunks:
                f.write(chunk)
            f.flush()
            if overwrite:
                with contextlib.suppress(FileNotFoundError):
                    os.chmod(f.fileno(), stat.S_IMODE(os.stat(path).st_mode))
            if fsync:
                os.fsync(f.fileno())
        if overwrite:
            os.replace(temporary, path)
        else:
            _create(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
    _sweep(path.parent)


def _create(temporary: Path, path: Path) -> None:
    """Move ``temporary`` to ``path`` only if no file of that name exists, atomically: a hard
    link fails with FileExistsError when it does; without hard links, an exclusive create of an
    empty placeholder does, and the rename replaces the placeholder."""
    try:
        os.link(temporary, path)
    except FileExistsError:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it") from None
    except OSError:  # no hard links here (FAT, some network shares): EPERM, ENOTSUP, ...
        placeholder = _claim(path)
        try:
            os.replace(temporary, path)
        except BaseException:
            with contextlib.suppress(OSError):  # the placeholder, if it is still the one made here
                info = os.lstat(path)
                if (info.st_dev, info.st_ino) == placeholder:
                    os.unlink(path)
            raise
        return
    os.unlink(temporary)


def _claim(path: Path) -> tuple[int, int]:
    """Take ``path`` with an empty file by an exclusive create (refused when any file or link of
    that name exists, at that moment) and return its (device, inode)."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    except FileExistsError:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it") from None
    try:
        info = os.fstat(fd)
    finally:
        os.close(fd)
    return info.st_dev, info.st_ino


def _sweep(folder: Path) -> None:
    """After a write: remove the stale temporaries of ``folder`` (those of writers of this host
    that died more than STALE_SECONDS ago), once per STALE_SECONDS and folder in a process, so
    that writing many files into one folder does not list it each time.  Never fails the write."""
    key, now = os.path.abspath(folder), time.monotonic()
    last = _SWEPT.get(key)
    if last is not None and now - last < STALE_SECONDS:
        return
    _SWEPT[key] = now
    with contextlib.suppress(OSError):
        remove_stale_temporaries(folder, older_than=STALE_SECONDS)


def remove_stale_temporaries(folder: str | os.PathLike[str], *, older_than: float = 0.0) -> list[Path]:
    """Remove the temporary files that writers on this host left in ``folder`` when they were
    killed (their process is gone), and return their paths.  Temporaries of running writers, of
    other hosts, and files this process may not remove are left alone.

    Every write does this too, for the temporaries last written to more than an hour ago
    (``older_than=3600``), in the folder it wrote into (at most once an hour per folder): the
    age guards against a writer of another PID namespace (a container sharing the folder and
    the host name), whose process id means nothing here.  On Windows nothing is removed:
    ``os.kill(pid, 0)`` ends a process there instead of asking whether it exists.

    Parameters
    ----------
    folder
        The folder of the written files.
    older_than
        Seconds since a temporary was last written to, below which it is kept.

    Returns
    -------
    list of Path
        The files removed.
    """
    host = _host()
    removed = []
    for candidate in Path(folder).glob(f".*.{TEMPORARY_TAG}"):
        parts = candidate.name.split(".")
        if len(parts) < 6 or parts[-4] != host or not parts[-3].isdigit():
            continue
        if _running(int(parts[-3])):
            continue
        with contextlib.suppress(FileNotFoundError, PermissionError):
            if older_than > 0 and time.time() - candidate.stat().st_mtime < older_than:
                continue
            candidate.unlink()
            removed.append(candidate)
    return removed


def _running(pid: int) -> bool:
    """Whether a process of that id exists on this host (always True on Windows, where
    ``os.kill(pid, 0)`` would terminate the process instead of asking about it)."""
    if pid == os.getpid() or os.name == "nt":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's), or cannot tell: keep its files
    return True


def _host() -> str:
    """This host's name as it goes into temporary names (dots, which separate their parts, as _)."""
    return socket.gethostname().replace(".", "_")
