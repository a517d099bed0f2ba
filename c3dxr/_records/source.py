"""Record layer: where the bytes of a C3D file come from, the only place that reads them.

:func:`open_source` turns what a caller gives (a path, ``bytes`` / ``bytearray`` /
``memoryview``, a binary file object, an fsspec ``OpenFile``, a URL that fsspec understands)
into a :class:`ByteSource`: its size, and byte ranges read on demand.  Each kind reads in its
own way (docs/remote.md §2):

* a local path is opened at open, and identified (device, inode, size, modification time);
  ranges are read by positioned reads into buffers of their own (no memory map, so a file cut
  meanwhile gives a short read, never a SIGBUS), and every read checks that the file is still
  the one identified, so a file truncated or rewritten in place gives a :class:`~c3dxr.C3DError`
  instead of wrong values;
* a buffer is kept as it is;
* a seekable file object is read by ``seek`` and ``read`` (the caller keeps it open); a stream
  that cannot seek is read to its end once, at open;
* an fsspec file is read by ranged requests (``cat_file``), one per read, the recent ranges
  kept in a bounded cache so that the variables of one selection share one request.

Sources pickle as what they were opened from (an absolute path and its identity, a URL and its
filesystem's options, the bytes), never as an open descriptor or connection.  fsspec is imported only
for a URL or an ``OpenFile``.
Imports: the standard library, the errors module and :mod:`.threads` only (fsspec inside
functions; never numpy or xarray).
"""

from __future__ import annotations

import io
import os
import stat
import threading
import weakref
from collections import OrderedDict
from pathlib import Path
from typing import Any

from ..error import C3DError
from ..extras import require
from . import threads

HEAD_BYTES = 64 << 10  # the least a remote read fetches: the header and most parameter sections at once
CACHE_BYTES = 64 << 20  # remote bytes kept for the reads that follow (the other variables of a selection)


def needs_fsspec() -> Any:
    """The fsspec module, or an ImportError that names the extra providing it."""
    return require("remote", "reading or writing URLs and fsspec files")


def is_url(target: Any) -> bool:
    """Whether a string names a file through fsspec (``proto://…`` or a chained ``a::b``)."""
    if not isinstance(target, str):
        return False
    head = target.split("::", 1)[0]
    return "::" in target or ("://" in head and not head.startswith("file://"))


def is_fsspec_file(target: Any) -> bool:
    """Whether ``target`` is an fsspec ``OpenFile`` (told apart without importing fsspec)."""
    return all(hasattr(target, name) for name in ("fs", "path", "open")) and type(target).__name__ == "OpenFile"


def local_path(target: Any) -> str | None:
    """The local path ``target`` names (a path, a ``file://`` URL, an OpenFile of the local
    filesystem), or None for anything else."""
    if is_fsspec_file(target):
        protocol = target.fs.protocol
        return str(target.path) if "file" in (protocol if isinstance(protocol, tuple) else (protocol,)) else None
    if isinstance(target, str) and target.startswith("file://") and "::" not in target:
        return target[len("file://") :]
    if isinstance(target, (str, os.PathLike)) and not is_url(target):
        path = os.fspath(target)
        return path if isinstance(path, str) else None
    return None


def describe(target: Any) -> str:
    """A name for ``target`` in messages: its path, URL, or kind."""
    if isinstance(target, (str, os.PathLike)):
        return str(os.fspath(target))
    if is_fsspec_file(target):
        return str(target.full_name)
    if isinstance(target, (bytes, bytearray, memoryview)):
        return f"<{type(target).__name__} of {len(target)} bytes>"
    name = getattr(target, "name", None)
    return str(name) if isinstance(name, str) else f"<{type(target).__name__}>"


class ByteSource:
    """The bytes of one C3D file: its ``size`` and ranges read on demand.

    Indexing (``source[i]``, ``source[a:b]``) reads like ``bytes`` does; :meth:`read` gives a
    range as a buffer of exactly the bytes asked for.  Subclasses say how the bytes are reached.
    """

    name: str
    size: int

    def read(self, offset: int, length: int) -> memoryview | bytes:
        """Bytes ``offset:offset + length`` (a read-only buffer; a view where the kind allows).

        Raises
        ------
        C3DError
            The source holds fewer bytes than that (it changed, or a download was cut short).
        """
        if length <= 0:
            return b""
        if offset < 0 or offset + length > self.size:
            raise C3DError(f"{self.name}: bytes {offset}-{offset + length} lie past the end ({self.size} bytes)")
        data = self._fetch(offset, length)
        if len(data) != length:
            raise C3DError(
                f"{self.name}: reading bytes {offset}-{offset + length} gave {len(data)} bytes (the file changed after opening, or the transfer was cut short)"
            )
        return data

    def _fetch(self, offset: int, length: int) -> memoryview | bytes:
        raise NotImplementedError

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, key: int | slice) -> Any:
        if isinstance(key, slice):
            start, stop, step = key.indices(self.size)
            if step != 1:
                raise ValueError("a ByteSource reads contiguous ranges only")
            return self.read(start, stop - start) if stop > start else b""
        if key < 0:
            key += self.size
        if not 0 <= key < self.size:
            raise IndexError(f"byte {key} is past the end of {self.name} ({self.size} bytes)")
        return self.read(key, 1)[0]

    def close(self) -> None:  # noqa: B027  (most kinds hold nothing)
        """Release the descriptor or cache; a later read opens the file again (and checks it)."""

    def __enter__(self) -> ByteSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MemoryBuffer(ByteSource):
    """Bytes held in memory (``bytes``, a ``bytearray`` or ``memoryview`` copied, a stream read whole)."""

    def __init__(self, data: bytes | bytearray | memoryview, name: str = "<bytes>") -> None:
        self.data = data if isinstance(data, bytes) else bytes(data)  # a copy the caller cannot change
        self.name, self.size = name, len(self.data)
        self._view = memoryview(self.data)

    def _fetch(self, offset: int, length: int) -> memoryview:
        return self._view[offset : offset + length]

    def __reduce__(self) -> tuple[Any, ...]:
        return MemoryBuffer, (bytes(self.data), self.name)


READ_PIECE = 1 << 30  # the most one pread asks for (Linux reads at most 2 GiB - 4 KiB at a time)
OPEN_FILES = 128  # descriptors the local files of a process hold open at once (xarray's file cache size)

if hasattr(os, "pread"):
    _pread = os.pread
else:  # Windows: a seek and a read under one lock (the duplicates of a descriptor share its position)
    _SEEK_LOCK = threading.Lock()

    def _pread(fd: int, length: int, offset: int) -> bytes:
        with _SEEK_LOCK:
            os.lseek(fd, offset, os.SEEK_SET)
            return os.read(fd, length)


def read_range(fd: int, offset: int, length: int) -> bytes | memoryview:
    """Bytes ``offset:offset + length`` of an open file, by positioned reads: fewer only where the
    file ends sooner (it shrank).  A copy, so no page of the file is touched after it returns."""
    first = _pread(fd, min(length, READ_PIECE), offset)
    if len(first) == length or not first:
        return first
    buffer, done = bytearray(length), len(first)  # over a GiB, or a short read: fill it piece by piece
    buffer[:done] = first
    while done < length:
        piece = _pread(fd, min(length - done, READ_PIECE), offset + done)
        if not piece:
            return memoryview(buffer)[:done]
        buffer[done : done + len(piece)] = piece
        done += len(piece)
    return memoryview(buffer)


class LocalFile(ByteSource):
    """A local file, held open and identified by (device, inode, size, mtime).

    Reads are positioned reads (``os.pread``) into buffers of their own, never views of a memory
    map: a file cut by another program, even while a block is being read, gives a short read
    (a :class:`~c3dxr.C3DError`), never a SIGBUS.  After each read the open file's size and
    modification time (``fstat`` of the descriptor held) are checked against those recorded at
    open: a file truncated or rewritten in place is refused instead of read as it is now.  A
    file replaced by a rename does not disturb a Dataset already open while its descriptor is
    held (it holds the old file), and :meth:`close` lets it go, so the path can then be replaced
    on every system.  Closed, unpickled in another process, or let go because the process's
    local files hold OPEN_FILES descriptors (the least recently read goes first, as in xarray's
    file cache), the source opens the path again at the next read and refuses it if it is no
    longer the same file.  A source that is garbage-collected unclosed closes its descriptor.
    """

    def __init__(self, path: str | os.PathLike[str], *, identity: tuple[int, int, int, int] | None = None) -> None:
        self.path = Path(os.path.abspath(path))  # absolute: a later chdir, or another process, finds it
        self.name = str(path)
        self._lock = threading.Lock()
        self._fd: int | None = None
        self._closer: weakref.finalize | None = None
        self.identity = identity
        with self._lock:
            self._descriptor()
        _held_recently(self)
        threads.renew_after_fork(self)

    def _descriptor(self) -> int:
        """The open file's descriptor, opening and identifying the file first if needed (the
        caller holds the lock)."""
        if self._fd is not None:
            return self._fd
        try:
            if not stat.S_ISREG(os.stat(self.path).st_mode):  # a FIFO would block the open
                raise C3DError(f"{self.name}: not a regular file")
            fd = os.open(self.path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
        except FileNotFoundError as exc:
            raise C3DError(f"{self.name}: no such file (it was there at open)") from exc
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                raise C3DError(f"{self.name}: not a regular file")
            identity = (info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns)
            if self.identity is not None and identity != self.identity:
                raise C3DError(f"{self.name}: the file changed since it was opened (size, inode or time differ)")
            if info.st_size == 0:
                raise C3DError(f"{self.name}: the file is empty")
        except BaseException:
            os.close(fd)
            raise
        self._fd, self.identity, self.size = fd, identity, info.st_size
        self._closer = weakref.finalize(self, os.close, fd)  # closed once: by close(), or when collected
        return fd

    def check(self, fd: int) -> None:
        """Refuse a file that changed since it was identified (truncated, rewritten in place).

        Parameters
        ----------
        fd
            A descriptor of the file (the one held, or a duplicate of it).

        Raises
        ------
        C3DError
            Its size or modification time differ from those recorded at open.
        """
        assert self.identity is not None
        info = os.fstat(fd)
        size, mtime = self.identity[2:]
        if info.st_size != size:
            raise C3DError(f"{self.name}: the file changed since it was opened ({size} bytes then, {info.st_size} now)")
        if info.st_mtime_ns != mtime:
            raise C3DError(f"{self.name}: the file changed since it was opened (it was written to in place)")

    def _fetch(self, offset: int, length: int) -> bytes | memoryview:
        with self._lock:  # a duplicate that a close() in another thread cannot take away mid-read
            fd = os.dup(self._descriptor())
        _held_recently(self)
        try:
            data = read_range(fd, offset, length)
            self.check(fd)  # after the read: a change before or during it is seen
        finally:
            os.close(fd)
        return data

    def close(self) -> None:
        with self._lock:
            closer, self._fd, self._closer = self._closer, None, None
        if closer is not None:
            closer()

    def after_fork(self) -> None:
        """In a forked child: a fresh lock (a thread of the parent may have held this one)."""
        self._lock = threading.Lock()

    def __reduce__(self) -> tuple[Any, ...]:
        return _opened_again, (str(self.path), self.name, self.identity, self.size)


_RECENT: OrderedDict[int, weakref.ref[LocalFile]] = OrderedDict()  # id -> source, least recently read first
_RECENT_LOCK = threading.Lock()


def _held_recently(source: LocalFile) -> None:
    """Note that ``source`` holds a descriptor and was just read; past OPEN_FILES sources, close
    the least recently read (outside the sources' own locks, so two cannot wait on each other)."""
    with _RECENT_LOCK:
        _RECENT[id(source)] = weakref.ref(source)
        _RECENT.move_to_end(id(source))
        let_go = []
        while len(_RECENT) > OPEN_FILES:
            other = _RECENT.popitem(last=False)[1]()
            if other is not None:
                let_go.append(other)
    for other in let_go:
        other.close()


def _opened_again(path: str, name: str, identity: tuple[int, int, int, int], size: int) -> LocalFile:
    """A pickled :class:`LocalFile`, opened again at its first read (and checked then)."""
    source = LocalFile.__new__(LocalFile)
    source.path, source.name, source.identity, source.size = Path(path), name, identity, size
    source._lock, source._fd, source._closer = threading.Lock(), None, None
    threads.renew_after_fork(source)
    return source


class StreamSource(ByteSource):
    """A seekable binary file object, read by ``seek`` and ``read`` (the caller keeps it open).

    The C3D file starts at byte 0 of the stream, as for xarray's other engines.  Pickled, it
    becomes the bytes it holds (a file object cannot travel to another process).
    """

    def __init__(self, stream: Any, name: str) -> None:
        self.stream, self.name = stream, name
        self._lock = threading.Lock()
        self.size = stream.seek(0, io.SEEK_END)
        threads.renew_after_fork(self)

    def _fetch(self, offset: int, length: int) -> bytes:
        with self._lock:
            if getattr(self.stream, "closed", False):
                raise C3DError(f"{self.name}: the file object was closed")
            self.stream.seek(offset)
            return self.stream.read(length)

    def after_fork(self) -> None:
        """In a forked child: a fresh lock (a thread of the parent may have held this one)."""
        self._lock = threading.Lock()

    def __reduce__(self) -> tuple[Any, ...]:
        return MemoryBuffer, (bytes(self.read(0, self.size)), self.name)


class RemoteFile(ByteSource):
    """A file of an fsspec filesystem, read by ranged requests (``fs.cat_file``).

    Each read fetches its range in one request (at least HEAD_BYTES, so that the header and
    the parameter section come in one); up to CACHE_BYTES of recent ranges are kept, so the
    data variables of one selection, which read the same frames, share one request.  The size
    is asked once, at open; a response shorter than asked is refused (a cut transfer).
    """

    def __init__(self, fs: Any, path: str, name: str, *, size: int | None = None) -> None:
        self.fs, self.path, self.name = fs, path, name
        self._lock = threading.Lock()
        self._cache: OrderedDict[int, bytes] = OrderedDict()  # start offset -> bytes fetched there
        if size is None:
            try:
                size = fs.size(path)
            except FileNotFoundError as exc:
                raise FileNotFoundError(f"{name}: no such file") from exc
            if size is None:
                raise C3DError(f"{name}: the server does not say the file's size")
        self.size = int(size)
        threads.renew_after_fork(self)

    def _fetch(self, offset: int, length: int) -> memoryview | bytes:
        with self._lock:
            for start, data in self._cache.items():
                if start <= offset and offset + length <= start + len(data):
                    self._cache.move_to_end(start)
                    return memoryview(data)[offset - start : offset - start + length]
        end = min(self.size, offset + max(length, HEAD_BYTES))
        try:
            data = self.fs.cat_file(self.path, start=offset, end=end)
        except FileNotFoundError as exc:
            raise C3DError(f"{self.name}: the file is gone (it was there at open)") from exc
        except Exception as exc:  # the filesystem's own (a connection closed mid-body, a timeout): say which file
            raise C3DError(f"{self.name}: reading bytes {offset}-{end} failed: {type(exc).__name__}: {exc}") from exc
        if len(data) != end - offset:
            raise C3DError(
                f"{self.name}: asked for bytes {offset}-{end}, received {len(data)} bytes (the transfer was cut short, or the file changed)"
            )
        with self._lock:
            self._cache[offset] = data
            while sum(len(d) for d in self._cache.values()) > CACHE_BYTES and len(self._cache) > 1:
                self._cache.popitem(last=False)
        return memoryview(data)[:length]

    def close(self) -> None:
        with self._lock:
            self._cache.clear()

    def after_fork(self) -> None:
        """In a forked child: a fresh lock (a thread of the parent may have held this one)."""
        self._lock = threading.Lock()

    def __reduce__(self) -> tuple[Any, ...]:
        return _remote_again, (self.fs, self.path, self.name, self.size)


def _remote_again(fs: Any, path: str, name: str, size: int) -> RemoteFile:
    """A pickled :class:`RemoteFile`: the filesystem (which pickles as its options) and the path."""
    return RemoteFile(fs, path, name, size=size)


def open_source(target: Any, *, storage_options: dict[str, Any] | None = None) -> ByteSource:
    """The :class:`ByteSource` of what a caller gave as a C3D file.

    Parameters
    ----------
    target
        A local path (``str`` or ``os.PathLike``); ``bytes``, ``bytearray`` or ``memoryview``;
        a binary file object (read in place when it can seek, else read to its end now); an
        fsspec ``OpenFile``; or a URL that fsspec understands (``s3://``, ``https://``,
        ``zip://member::archive.zip``, ``memory://``, chained URLs).
    storage_options
        Options of the URL's filesystem (credentials, endpoint, …), as fsspec takes them.

    Returns
    -------
    ByteSource
        Opened: a path is open (and identified), a URL's size is known.

    Raises
    ------
    C3DError
        An empty source, a path that is not a regular file, a stream that is not binary.
    FileNotFoundError
        No file at the path or URL.
    ImportError
        A URL or OpenFile without fsspec installed (the message names the extra).
    TypeError
        Something that is none of the above.
    """
    if isinstance(target, ByteSource):
        return target
    name = describe(target)
    if storage_options and not is_url(target):
        raise TypeError(f"storage_options are for URLs; {name} is not one")
    if isinstance(target, (bytes, bytearray, memoryview)):
        source: ByteSource = MemoryBuffer(target, name)
    elif is_url(target):
        fsspec = needs_fsspec()
        fs, path = fsspec.core.url_to_fs(target, **(storage_options or {}))
        source = RemoteFile(fs, path, name)
    elif local_path(target) is not None:
        path = local_path(target)
        assert path is not None
        if not os.path.exists(path):
            raise FileNotFoundError(f"{path}: no such file")
        source = LocalFile(path)
    elif is_fsspec_file(target):
        source = RemoteFile(target.fs, target.path, name)
    elif isinstance(target, (str, os.PathLike)):
        raise TypeError("paths are str or os.PathLike of str; bytes are read as the file's contents")
    elif hasattr(target, "read"):
        source = _stream_source(target, name)
    else:
        raise TypeError(
            f"a C3D file is a path, bytes, a binary file object, an fsspec OpenFile or a URL, not {type(target).__name__}"
        )
    if source.size == 0:
        raise C3DError(f"{name}: the file is empty")
    return source


def _stream_source(stream: Any, name: str) -> ByteSource:
    """A file object's source: read in place if it can seek, else read to its end now."""
    if isinstance(stream, io.TextIOBase):
        raise C3DError(f"{name}: a text stream; open the file in binary mode ('rb')")
    seekable = getattr(stream, "seekable", None)
    if callable(seekable) and seekable():
        return StreamSource(stream, name)
    data = stream.read()
    if not isinstance(data, (bytes, bytearray)):
        raise C3DError(f"{name}: reading it gave {type(data).__name__}, not bytes; open it in binary mode")
    return MemoryBuffer(bytes(data), name)


def head(target: Any, count: int) -> bytes:
    """The first ``count`` bytes of a file object at byte 0, its position left as it was (b"" if
    it cannot seek: a stream's bytes must not be consumed by a guess)."""
    try:
        if not target.seekable():
            return b""
        position = target.tell()
        target.seek(0)
        try:
            data = target.read(count)
        finally:
            target.seek(position)
    except (OSError, ValueError, AttributeError):
        return b""
    return data if isinstance(data, bytes) else b""
