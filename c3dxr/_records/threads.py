"""The threads that decode and encode blocks of frames side by side.

The compiled codec releases the GIL in its loops, so the blocks of one large read or write run
on a few threads.  The pool is made on first use in each process: a forked child gets a pool of
its own, as the parent's threads do not exist there.  Work started from one of the pool's own
threads (a job that itself reads a lazy array) runs in that thread: queued behind the jobs
that wait for it, it would never start.

Record layer; imports the standard library only.
"""

from __future__ import annotations

import os
import threading
import weakref
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any

THREADS = min(4, os.cpu_count() or 1)  # threads working on the blocks of one read or write

_POOL: tuple[int, ThreadPoolExecutor] | None = None  # (the process it belongs to, the pool)
_POOL_LOCK = threading.Lock()
_ON_POOL = threading.local()  # .active is True in the pool's threads
_FORK_RENEWED: weakref.WeakSet[Any] = weakref.WeakSet()  # objects whose after_fork() a forked child calls


def renew_after_fork(owner: Any) -> None:
    """Have ``owner.after_fork()`` called in every child this process forks from now on (while
    ``owner`` lives): there it makes its locks anew, as a thread of the parent that held one at
    the fork does not exist in the child to release it."""
    _FORK_RENEWED.add(owner)


def _renew_in_child() -> None:
    for owner in list(_FORK_RENEWED):
        owner.after_fork()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_renew_in_child)


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL[0] != os.getpid():
            pool = ThreadPoolExecutor(THREADS, thread_name_prefix="c3dxr-frames", initializer=_mark_pool_thread)
            _POOL = (os.getpid(), pool)
        return _POOL[1]


def _mark_pool_thread() -> None:
    _ON_POOL.active = True


def on_pool_thread() -> bool:
    """Whether this thread is one of the pool's (its jobs then run here, not on the pool)."""
    return getattr(_ON_POOL, "active", False)


def start(job: Callable[[int], None], starts: Sequence[int]) -> Callable[[], None]:
    """Start ``job(start)`` for each start: on the pool when it has more than one thread (so the
    caller goes on meanwhile), else, or when called from a pool thread, here and now.  Returns
    the function that waits for them all and then raises the first exception a job raised."""
    if THREADS > 1 and not on_pool_thread():
        pool = _pool()
        futures = [pool.submit(job, start) for start in starts]

        def finish() -> None:
            wait(futures)
            for future in futures:
                future.result()

        return finish
    error: BaseException | None = None
    try:
        for start in starts:
            job(start)
    except Exception as exc:  # raised by finish(), as from the pool
        error = exc

    def finish_here() -> None:
        if error is not None:
            raise error

    return finish_here


def side_by_side(job: Callable[[int], None], starts: Sequence[int]) -> None:
    """``job(start)`` for each start, on the pool's threads when there are several starts (as
    :func:`start` runs them), a single one in this thread; the first exception a job raises is
    raised here, after the others ended."""
    if len(starts) > 1:
        start(job, starts)()
    elif starts:
        job(starts[0])
