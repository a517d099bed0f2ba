#!/usr/bin/env python
"""A study of many trials, and three frames of a long file: open_trials and outer indexing.

    python benchmarks/study.py [--smoke] [--repeats N] [--trials N] [--work DIR] [--keep] [--out DIR]

1. Writes ``--trials`` trials (default 500) of benchmarks/run.py's synthetic walking trial, 20
   markers and 8 analog channels x 5 subsamples at 100 Hz, of lengths spread evenly over
   200-1000 frames (so that nearly every trial has a length of its own), each without one
   marker (the labels must be aligned), into ``--work DIR/study``.  Then times, each once
   untimed first and then ``--repeats`` times (medians): the eager stack
   (``open_trials(folder)``), the lazy one loaded (``open_trials(folder, chunks={}).load()``,
   dask's threads), and both on a ``dask.distributed`` LocalCluster of 1 and of 2 single-
   threaded worker processes on 127.0.0.1 (``parallel=True``; the cluster's start-up not
   timed).  It prints the lazy stack's chunks and tasks, and the distinct trial lengths (where
   a stack of each trial's own chunks would cut ``frame``).
2. Writes a long file (``--long-frames``, default 1 000 000 frames of 10 markers, no analogs:
   160 MB) and reads frames [0, n // 2, n - 1] of ``points`` through the outer indexing, against
   what the basic indexing did before (xarray turned the list into the slice from the first to
   the last frame, read that and picked the three): the time, the stored bytes the lazy array
   asked the file for (counted on ``FrameSource.read``) and tracemalloc's peak.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]  # run.py beside this file

from run import Layout, timed, trial  # noqa: E402

FULL = {"trials": 500, "shortest": 200, "longest": 1000, "long_frames": 1_000_000}
SMOKE = {"trials": 6, "shortest": 20, "longest": 60, "long_frames": 70_000}
MARKERS, CHANNELS, SUBSAMPLES = 20, 8, 5
LONG_MARKERS = 10


def trial_lengths(count: int, shortest: int, longest: int) -> list[int]:
    """``count`` lengths spread evenly over shortest..longest, in a shuffled order."""
    lengths = np.linspace(shortest, longest, count).round().astype(int)
    return [int(n) for n in np.random.default_rng(19).permutation(lengths)]


def make_study(folder: Path, lengths: list[int]) -> None:
    """One file per length, each without marker ``i % MARKERS`` (skipped when present)."""
    import c3dxr

    folder.mkdir(parents=True, exist_ok=True)
    for i, frames in enumerate(lengths):
        path = folder / f"trial{i:04d}.c3d"
        if path.exists():
            continue
        ds = trial(Layout(frames, MARKERS, CHANNELS, SUBSAMPLES), seed=i)
        c3dxr.to_c3d(ds.drop_isel(point=i % MARKERS), path, fsync=False)


def make_long(path: Path, frames: int) -> None:
    """The long file (skipped when present with that many frames)."""
    import c3dxr

    if path.exists():
        with c3dxr.open_dataset(path) as ds:
            if ds.sizes["frame"] == frames:
                return
    c3dxr.to_c3d(trial(Layout(frames, LONG_MARKERS, 0, 1)), path, fsync=False, overwrite=True)


def eager_stack(folder: Path) -> Any:
    import c3dxr

    return c3dxr.open_trials(folder)


def lazy_stack(folder: Path) -> Any:
    import c3dxr

    return c3dxr.open_trials(folder, chunks={}).load()


def eager_on_cluster(folder: Path) -> Any:
    import c3dxr

    return c3dxr.open_trials(folder, parallel=True)


def lazy_on_cluster(folder: Path) -> Any:
    import c3dxr

    return c3dxr.open_trials(folder, chunks={}, parallel=True).load()


def stack_shape(folder: Path, lengths: list[int]) -> dict[str, Any]:
    """The lazy stack's sizes, chunks and tasks per variable, and the distinct trial lengths."""
    import c3dxr

    ds = c3dxr.open_trials(folder, chunks={})
    return {
        "sizes": {str(k): int(v) for k, v in ds.sizes.items()},
        "frame_chunks": len(ds.chunks["frame"]),
        "chunks_per_variable": int(ds.points.data.npartitions),
        "tasks_per_variable": len(ds.points.data.dask),
        "distinct_lengths": len(set(lengths)),
        "stack_bytes": int(sum(ds[v].nbytes for v in ds.data_vars)),
    }


def run_study(folder: Path, lengths: list[int], repeats: int, log: Callable[[str], None]) -> dict[str, Any]:
    from dask.distributed import Client, LocalCluster

    log(f"  {len(lengths)} trials of {MARKERS} markers, {min(lengths)}-{max(lengths)} frames ...")
    make_study(folder, lengths)
    results: dict[str, Any] = {"shape": stack_shape(folder, lengths)}
    log("  eager and lazy stacks, dask's threads ...")
    results["eager"] = timed(eager_stack, (folder,), repeats)
    results["lazy"] = timed(lazy_stack, (folder,), repeats)
    for workers in (1, 2):
        log(f"  LocalCluster of {workers} worker(s) ...")
        with (
            LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
            ) as cluster,
            Client(cluster),
        ):
            results[f"eager, {workers} workers"] = timed(eager_on_cluster, (folder,), repeats)
            results[f"lazy, {workers} workers"] = timed(lazy_on_cluster, (folder,), repeats)
    return results


def three_frames(path: Path, before: bool) -> np.ndarray:
    """Frames [0, n // 2, n - 1] of ``points``: by outer indexing, or ``before`` as the basic
    indexing read them (the slice from the first to the last, then the three picked)."""
    import c3dxr

    with c3dxr.open_dataset(path) as ds:
        n = ds.sizes["frame"]
        wanted = [0, n // 2, n - 1]
        if before:
            return ds.points.isel(frame=slice(0, n)).values[wanted]
        return ds.points.isel(frame=wanted).values


def run_outer(path: Path, frames: int, repeats: int, log: Callable[[str], None]) -> dict[str, Any]:
    from c3dxr._model.lazy import FrameSource
    from c3dxr._records.reader import C3DFile

    log(f"  long file of {frames} frames x {LONG_MARKERS} markers ...")
    make_long(path, frames)
    with C3DFile.open(path) as c3d:
        frame_bytes = c3d.data.layout.frame_bytes
    asked: list[int] = []
    original = FrameSource.read

    def counted(self: Any, start: int, stop: int) -> Any:
        asked.append(max(stop - start, 0) * frame_bytes)
        return original(self, start, stop)

    out: dict[str, Any] = {"file_bytes": path.stat().st_size, "frame_bytes": frame_bytes}
    for name, before in (("outer", False), ("before", True)):
        FrameSource.read = counted  # type: ignore[method-assign]
        try:
            asked.clear()
            got = three_frames(path, before)
            read = sum(asked)
        finally:
            FrameSource.read = original  # type: ignore[method-assign]
        tracemalloc.start()
        three_frames(path, before)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        out[name] = {"bytes_read": read, "peak": peak, "time": timed(three_frames, (path, before), repeats)}
        out[name]["values"] = got
    np.testing.assert_array_equal(out["outer"].pop("values"), out["before"].pop("values"))
    return out


def report(study: dict[str, Any], outer: dict[str, Any]) -> str:
    shape = study["shape"]
    lines = [
        f"stack: {shape['sizes']}, {shape['stack_bytes'] / 1e6:.0f} MB; lazy: {shape['frame_chunks']} frame "
        f"chunk(s), {shape['chunks_per_variable']} chunks and {shape['tasks_per_variable']} tasks per variable "
        f"(the trials have {shape['distinct_lengths']} distinct lengths)",
        "",
        f"{'measure':<28}{'median':>10}{'min':>10}{'max':>10}{'/ eager':>10}",
    ]
    eager = study["eager"]["median"]
    for name in ("eager", "lazy", "eager, 1 workers", "lazy, 1 workers", "eager, 2 workers", "lazy, 2 workers"):
        t = study[name]
        lines.append(
            f"{'stack ' + name:<28}{t['median']:>9.2f}s{t['min']:>9.2f}s{t['max']:>9.2f}s{t['median'] / eager:>10.2f}"
        )
    for kind in ("eager", "lazy"):
        lines.append(
            f"{kind}: 1 worker / 2 workers = {study[f'{kind}, 1 workers']['median'] / study[f'{kind}, 2 workers']['median']:.2f}"
        )
    lines += ["", f"3 frames of a {outer['file_bytes'] / 1e6:.0f} MB file ({outer['frame_bytes']} bytes a frame):"]
    lines.append(f"{'read':<28}{'median':>10}{'bytes read':>14}{'peak':>12}")
    for name in ("outer", "before"):
        o = outer[name]
        lines.append(f"{name:<28}{o['time']['median'] * 1e3:>8.2f}ms{o['bytes_read']:>14}{o['peak'] / 1e6:>10.1f}MB")
    lines.append(
        f"before / outer: {outer['before']['time']['median'] / outer['outer']['time']['median']:.0f}x the time, "
        f"{outer['before']['bytes_read'] / max(outer['outer']['bytes_read'], 1):.0f}x the bytes"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, to check that the script runs")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--trials", type=int, default=None, help="trials in the study (default 500; smoke 6)")
    parser.add_argument("--long-frames", type=int, default=None, help="frames of the long file")
    parser.add_argument("--work", type=Path, default=None, help="where the files go (default: a temporary folder)")
    parser.add_argument("--keep", action="store_true", help="keep the files in --work and reuse them next time")
    parser.add_argument("--out", type=Path, default=None, help="also write DIR/study.json")
    args = parser.parse_args(argv)
    sizes = dict(SMOKE if args.smoke else FULL)
    if args.trials is not None:
        sizes["trials"] = args.trials
    if args.long_frames is not None:
        sizes["long_frames"] = args.long_frames
    work = args.work or Path(tempfile.mkdtemp(prefix="c3dxr-study-"))
    work.mkdir(parents=True, exist_ok=True)

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    warnings.simplefilter("ignore")  # the cluster's start-up notes
    started = time.perf_counter()
    try:
        lengths = trial_lengths(sizes["trials"], sizes["shortest"], sizes["longest"])
        study = run_study(work / "study", lengths, args.repeats, log)
        outer = run_outer(work / "long.c3d", sizes["long_frames"], args.repeats, log)
    finally:
        if not args.keep:
            shutil.rmtree(work / "study", ignore_errors=True)
            (work / "long.c3d").unlink(missing_ok=True)
            if args.work is None:
                shutil.rmtree(work, ignore_errors=True)
    print(report(study, outer))
    print(f"\n(total {time.perf_counter() - started:.0f} s; smoke: {args.smoke})")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        data = {"smoke": args.smoke, "sizes": sizes, "study": study, "outer": outer}
        (args.out / "study.json").write_text(json.dumps(data, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
