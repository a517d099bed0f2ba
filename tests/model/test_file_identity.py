"""The byte sources under a lazy Dataset: a local file that changes after opening, a changed
working directory, pickles in another process, forks while a lock is held, FIFOs.

Expected values are the Dataset of the same bytes opened from memory (no file involved).
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.source import LocalFile, MemoryBuffer, open_source
from tests.support.synthetic import c3d_bytes


def _trial(seed: int, frames: int = 400) -> bytes:
    rng = np.random.default_rng(seed)
    points = rng.normal(0, 100, size=(frames, 5, 3))
    analogs = rng.normal(0, 1, size=(frames, 2, 3))
    return c3d_bytes(points, analogs=analogs)


@pytest.fixture()
def trial(tmp_path):
    data = _trial(1)
    path = tmp_path / "trial.c3d"
    path.write_bytes(data)
    time.sleep(0.02)  # a rewrite below gets a later mtime even on a coarse (jiffy) clock
    return path, data


def _source_of(ds: xr.Dataset):
    return ds.points.variable._data.array.source.origin


def test_rewritten_in_place_before_the_first_read_is_refused(trial) -> None:
    path, data = trial
    ds = c3dxr.open_dataset(path)
    path.write_bytes(_trial(2))  # same size, other values: what cp over the file does
    assert path.stat().st_size == len(data)
    with pytest.raises(c3dxr.C3DError, match="changed since it was opened"):
        ds.load()


def test_truncated_before_the_first_read_is_refused_not_sigbus(trial) -> None:
    path, _ = trial
    ds = c3dxr.open_dataset(path)
    with open(path, "r+b") as f:
        f.truncate(3000)
    with pytest.raises(c3dxr.C3DError, match=r"changed since it was opened \(\d+ bytes then, 3000 now\)"):
        ds.load()


def test_replaced_by_a_rename_the_open_dataset_keeps_its_file(trial, tmp_path) -> None:
    path, data = trial
    expected = c3dxr.open_dataset(data).load()
    ds = c3dxr.open_dataset(path)
    other = tmp_path / "other.c3d"
    other.write_bytes(_trial(3))
    os.replace(other, path)  # the descriptor holds the file that was opened
    xr.testing.assert_identical(ds.load(), expected)


def test_a_chdir_before_the_first_read_changes_nothing(trial, monkeypatch) -> None:
    path, data = trial
    monkeypatch.chdir(path.parent)
    ds = c3dxr.open_dataset(path.name)
    monkeypatch.chdir("/")
    xr.testing.assert_identical(ds.load(), c3dxr.open_dataset(data).load())


def test_a_pickled_relative_path_opens_in_another_working_directory(trial, monkeypatch, tmp_path) -> None:
    path, data = trial
    monkeypatch.chdir(path.parent)
    pickled = tmp_path / "lazy.pickle"
    pickled.write_bytes(pickle.dumps(c3dxr.open_dataset(path.name, chunks={})))
    expected = c3dxr.open_dataset(data).points.values.astype(np.float64)
    child = subprocess.run(
        [
            sys.executable,
            "-c",
            "import pickle, sys; print(float(pickle.load(open(sys.argv[1], 'rb')).points.sum()))",
            str(pickled),
        ],
        cwd="/",
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert child.returncode == 0, child.stderr
    assert float(child.stdout) == pytest.approx(float(np.nansum(expected.astype(np.float32))), rel=1e-5)


def test_an_unpickled_source_refuses_a_file_changed_meanwhile(trial) -> None:
    path, _ = trial
    again = pickle.loads(pickle.dumps(open_source(path)))
    assert isinstance(again, LocalFile) and again._fd is None  # nothing opened until the first read
    path.write_bytes(_trial(4))
    with pytest.raises(c3dxr.C3DError, match="changed since it was opened"):
        again.read(0, 10)


def test_bytes_pickle_as_bytes() -> None:
    data = _trial(5)
    source = pickle.loads(pickle.dumps(open_source(bytearray(data))))
    assert isinstance(source, MemoryBuffer) and bytes(source.read(0, len(data))) == data


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this system")
def test_a_child_forked_while_the_locks_are_held_reads(trial) -> None:
    """A thread of the parent holds the frame source's and the file's locks at the fork; the
    child (where that thread does not exist) must still read, not wait for ever."""
    path, data = trial
    ds = c3dxr.open_dataset(path)
    frames, local = ds.points.variable._data.array.source, _source_of(ds)
    held, release = threading.Event(), threading.Event()

    def hold() -> None:
        with frames._lock, local._lock:
            held.set()
            release.wait(30)

    holder = threading.Thread(target=hold)
    holder.start()
    held.wait(10)
    expected = float(np.nansum(c3dxr.open_dataset(data).points.values))
    pid = os.fork()
    if pid == 0:  # the child: exit 0 only when it read the right values within 20 s
        signal.alarm(20)
        try:
            local.close()  # takes the file's lock
            ok = float(np.nansum(ds.load().points.values)) == expected
            os._exit(0 if ok else 1)
        except BaseException:
            os._exit(2)
    try:
        _, status = os.waitpid(pid, 0)
    finally:
        release.set()
        holder.join()
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, status


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_named_c3d_is_refused_without_blocking(tmp_path) -> None:
    fifo = tmp_path / "pipe.c3d"
    os.mkfifo(fifo)
    with pytest.raises(c3dxr.C3DError, match="not a regular file"):
        c3dxr.open_dataset(fifo)


# A file cut while a load reads it.  The child processes below report how they ended; a SIGBUS
# (what reading a memory map of a cut file gives) shows as a negative return code.

_CUT_AFTER_THE_FIRST_READ = """
import sys
import c3dxr
from c3dxr._model import lazy
from c3dxr._records import threads

path = sys.argv[1]
threads.THREADS = 1
lazy.BLOCK_BYTES = 50 * (4 * 4 * 5 + 4 * 2 * 3)  # 50 frames a block: 8 blocks
reads = []
original = lazy.FrameSource.read

def cut_after_the_first(self, start, stop):
    frames = original(self, start, stop)
    if stop > start:  # not the empty read that gives the decoded shape
        reads.append((start, stop))
    if len(reads) == 1 and stop > start:  # the block's bytes are read, not yet decoded: cut the file under them
        with open(path, "r+b") as f:
            f.truncate(512)  # the header's block only: every page of the frames is gone
    return frames

lazy.FrameSource.read = cut_after_the_first
ds = c3dxr.open_dataset(path)
try:
    ds.points.values
except c3dxr.C3DError as error:
    print(reads, error)
    sys.exit(0)
sys.exit(3)  # read without a complaint: wrong
"""


def test_cut_between_reading_a_block_and_decoding_it(trial) -> None:
    """The first block is decoded from the bytes already read (a copy, not pages of the file
    that are gone), the next block's read is refused."""
    path, _ = trial
    child = subprocess.run(
        [sys.executable, "-c", _CUT_AFTER_THE_FIRST_READ, str(path)], capture_output=True, text=True, timeout=120
    )
    assert child.returncode == 0, (child.returncode, child.stderr[-2000:])
    assert (
        child.stdout.startswith("[(0, 50)] ")
        and "changed since it was opened (43008 bytes then, 512 now)" in child.stdout
    )


_CUT_WHILE_LOADING = """
import os, random, sys, threading, time
import c3dxr

path, data = sys.argv[1], open(sys.argv[1], "rb").read()
outcomes = {"loaded": 0, "refused": 0}
for attempt in range(int(sys.argv[2])):
    with open(path, "wb") as f:
        f.write(data)
    ds = c3dxr.open_dataset(path)
    delay = random.Random(attempt).uniform(0, float(sys.argv[3]))

    def cut():
        time.sleep(delay)
        with open(path, "r+b") as f:
            f.truncate(4096)

    cutter = threading.Thread(target=cut)
    cutter.start()
    try:
        ds.load()
        outcomes["loaded"] += 1  # the cut came after the last read
    except c3dxr.C3DError as error:
        assert "changed since it was opened" in str(error) or "gave" in str(error), error
        outcomes["refused"] += 1
    cutter.join()
    ds.close()
print(outcomes["loaded"], outcomes["refused"])
"""


def test_cut_at_random_moments_of_multithreaded_loads(tmp_path) -> None:
    """Another program truncates the file at a random moment of a load on all threads (most
    cuts land while blocks are being read and decoded): every load ends loaded or refused."""
    rng = np.random.default_rng(7)
    path = tmp_path / "big.c3d"
    path.write_bytes(c3d_bytes(rng.normal(0, 100, size=(20000, 60, 3)), analogs=rng.normal(0, 1, size=(20000, 10, 8))))
    # Loading the 26 MB file takes tens of milliseconds; the cuts are spread over 30 ms.
    child = subprocess.run(
        [sys.executable, "-c", _CUT_WHILE_LOADING, str(path), "40", "0.03"], capture_output=True, text=True, timeout=300
    )
    assert child.returncode == 0, (child.returncode, child.stderr[-2000:])
    loaded, refused = map(int, child.stdout.split())
    assert loaded + refused == 40 and refused > 0


def test_reads_in_pieces_and_short_reads(tmp_path, monkeypatch) -> None:
    """A range longer than one positioned read asks for is read in pieces; a file shorter than
    the range gives what it holds (the source then refuses it)."""
    from c3dxr._records import source

    data = np.random.default_rng(9).integers(0, 256, 10_000, dtype=np.uint8).tobytes()
    path = tmp_path / "bytes.bin"
    path.write_bytes(data)
    monkeypatch.setattr(source, "READ_PIECE", 1000)
    fd = os.open(path, os.O_RDONLY)
    try:
        assert bytes(source.read_range(fd, 500, 8000)) == data[500:8500]  # 8 pieces
        assert bytes(source.read_range(fd, 9500, 2000)) == data[9500:]  # past the end: what there is
    finally:
        os.close(fd)
