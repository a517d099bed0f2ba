"""The edges of the atomic write: exclusive create (with and without hard links), symlinks,
permissions, stale temporaries and their automatic removal."""

from __future__ import annotations

import errno
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from c3dxr._records import writer
from c3dxr._records.writer import STALE_SECONDS, TEMPORARY_TAG, remove_stale_temporaries, write_file

pytestmark = pytest.mark.skipif(os.name != "posix", reason="symlinks, modes and signals as on POSIX")


@pytest.fixture()
def no_hard_links(monkeypatch):
    """A file system without hard links: link() fails as on FAT (EPERM), not with EEXIST."""

    def link(source, target, *args, **kwargs):
        raise PermissionError(errno.EPERM, "Operation not permitted", str(source), None, str(target))

    monkeypatch.setattr(os, "link", link)


def _race(target: Path, count: int = 8) -> list[str]:
    """``count`` writers without overwrite, released together once each has its temporary file."""
    barrier = threading.Barrier(count)
    outcomes: list[str] = []

    def chunks(k: int):
        barrier.wait()  # every writer has passed the early check: the link or the placeholder decides
        yield bytes([k]) * 1000

    def write(k: int) -> None:
        try:
            write_file(target, chunks(k), fsync=False)
            outcomes.append(f"wrote {k}")
        except FileExistsError:
            outcomes.append("refused")

    threads = [threading.Thread(target=write, args=(k,)) for k in range(count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return outcomes


@pytest.mark.parametrize("hard_links", [True, False])
def test_of_exclusive_writers_one_wins(tmp_path: Path, request, hard_links: bool) -> None:
    if not hard_links:
        request.getfixturevalue("no_hard_links")
    target = tmp_path / "out.c3d"
    outcomes = _race(target)
    winners = [o for o in outcomes if o.startswith("wrote")]
    assert len(winners) == 1 and outcomes.count("refused") == 7
    assert target.read_bytes() == bytes([int(winners[0].split()[1])]) * 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.c3d"]  # no temporary, no placeholder


def test_without_hard_links_existing_names_refused(tmp_path: Path, no_hard_links) -> None:
    target = tmp_path / "out.c3d"
    write_file(target, [b"first"], fsync=False)
    assert target.read_bytes() == b"first"
    with pytest.raises(FileExistsError):
        write_file(target, [b"second"], fsync=False)
    link = tmp_path / "dangling.c3d"
    link.symlink_to(tmp_path / "nowhere.c3d")
    with pytest.raises(FileExistsError):  # O_EXCL does not follow the link: the name exists
        writer._create(tmp_path / "unused", link)  # past the early check, as a racing writer is
    assert target.read_bytes() == b"first" and link.is_symlink() and not (tmp_path / "nowhere.c3d").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling.c3d", "out.c3d"]


def test_without_hard_links_a_failed_rename_leaves_no_placeholder(tmp_path: Path, no_hard_links, monkeypatch) -> None:
    def replace(source, target):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError, match="Input/output error"):
        write_file(tmp_path / "out.c3d", [b"data"], fsync=False)
    assert list(tmp_path.iterdir()) == []  # neither the empty placeholder nor the temporary


def _old_temporary(folder: Path, pid: int, age: float) -> Path:
    host = socket.gethostname().replace(".", "_")
    path = folder / f".out{pid}.c3d.{host}.{pid}.00aa11bb.{TEMPORARY_TAG}"
    path.write_bytes(b"partial")
    then = time.time() - age
    os.utime(path, (then, then))
    return path


def test_writes_remove_stale_temporaries(tmp_path: Path) -> None:
    dead = _dead_pid()
    stale = _old_temporary(tmp_path, dead, STALE_SECONDS + 60)
    recent = _old_temporary(tmp_path, _dead_pid(), 60)  # killed a minute ago: left for now
    running = _old_temporary(tmp_path, os.getppid(), STALE_SECONDS + 60)  # a live process's: kept
    write_file(tmp_path / "a.c3d", [b"a"], fsync=False)
    assert not stale.exists() and recent.exists() and running.exists()
    again = _old_temporary(tmp_path, dead, STALE_SECONDS + 60)
    write_file(tmp_path / "b.c3d", [b"b"], fsync=False)  # within the hour: the folder is not listed again
    assert again.exists()
    assert sorted(remove_stale_temporaries(tmp_path)) == sorted([again, recent])  # at once, whatever their age
    assert running.exists()


def test_dangling_symlink_is_not_replaced_without_overwrite(tmp_path: Path) -> None:
    link = tmp_path / "out.c3d"
    link.symlink_to(tmp_path / "nowhere.c3d")
    with pytest.raises(FileExistsError):  # as open(link, "x"): the name exists
        write_file(link, [b"new"], overwrite=False, fsync=False)
    assert link.is_symlink() and not (tmp_path / "nowhere.c3d").exists()
    write_file(link, [b"new"], overwrite=True, fsync=False)  # through the link: its target is created
    assert link.is_symlink() and (tmp_path / "nowhere.c3d").read_bytes() == b"new"
    assert not list(tmp_path.glob(f"*{TEMPORARY_TAG}"))


def test_symlink_written_through(tmp_path: Path) -> None:
    target = tmp_path / "data" / "real.c3d"
    target.parent.mkdir()
    target.write_bytes(b"old")
    link = tmp_path / "link.c3d"
    link.symlink_to(target)
    write_file(link, [b"new"], overwrite=True, fsync=False)
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes() == b"new"
    assert not list(target.parent.glob(f"*{TEMPORARY_TAG}")) and not list(tmp_path.glob(f"*{TEMPORARY_TAG}"))


def test_replaced_file_keeps_its_permissions(tmp_path: Path) -> None:
    target = tmp_path / "out.c3d"
    target.write_bytes(b"old")
    target.chmod(0o444)
    write_file(target, [b"new"], overwrite=True, fsync=False)
    assert target.read_bytes() == b"new" and target.stat().st_mode & 0o777 == 0o444
    fresh = tmp_path / "fresh.c3d"
    umask = os.umask(0o022)
    os.umask(umask)
    write_file(fresh, [b"x"], fsync=False)
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~umask


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_temporaries_removed(tmp_path: Path) -> None:
    host = socket.gethostname().replace(".", "_")
    dead = tmp_path / f".out.c3d.{host}.{_dead_pid()}.00aa11bb.{TEMPORARY_TAG}"
    mine = tmp_path / f".out.c3d.{host}.{os.getpid()}.00aa11bb.{TEMPORARY_TAG}"
    elsewhere = tmp_path / f".out.c3d.otherhost.1.00aa11bb.{TEMPORARY_TAG}"
    unrelated = tmp_path / ".out.c3d.part"
    for path in (dead, mine, elsewhere, unrelated):
        path.write_bytes(b"partial")
    assert remove_stale_temporaries(tmp_path) == [dead]
    assert not dead.exists() and mine.exists() and elsewhere.exists() and unrelated.exists()


def test_killed_writer_leaves_the_target_and_a_recognisable_temporary(tmp_path: Path) -> None:
    target = tmp_path / "out.c3d"
    target.write_bytes(b"original")
    script = (
        "import sys, time\n"
        "from c3dxr._records.writer import write_file\n"
        "def chunks():\n"
        "    yield b'x' * 4096\n"
        "    print('writing', flush=True)\n"
        "    time.sleep(60)\n"
        "    yield b'y'\n"
        f"write_file({str(target)!r}, chunks(), overwrite=True)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout is not None and child.stdout.readline().strip() == "writing"
    child.send_signal(signal.SIGKILL)
    child.wait()
    left = list(tmp_path.glob(f".out.c3d.*.{child.pid}.*.{TEMPORARY_TAG}"))
    assert len(left) == 1 and target.read_bytes() == b"original"
    deadline = time.monotonic() + 5
    while remove_stale_temporaries(tmp_path) != left and time.monotonic() < deadline:
        time.sleep(0.05)  # the killed process is reaped: its pid no longer exists
    assert not left[0].exists() and target.read_bytes() == b"original"
