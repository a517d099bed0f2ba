#!/usr/bin/env python
"""c3dxr against ezc3d, py-c3d and raw numpy I/O.

    python benchmarks/run.py [--smoke] [--repeats N] [--out DIR] [--work DIR]

The script writes its own test files (into a temporary folder unless --work is given), then
times every reader and writer in this one process.  Each measurement runs once untimed first,
so the OS page cache holds the file for all of them: the figures are warm-cache figures, for
c3dxr, the peers and the raw numpy reads alike.  Peak memory is measured in a fresh child
process per reader: the rise of its peak RSS during the read over its RSS after the imports and
a warm-up read of a 2 KB file (see child_memory for why that is VmHWM on Linux).

Files (full size; --smoke shrinks them so that the run takes seconds):

* ``float.c3d``:   100 markers x 20 000 frames at 100 Hz, 32 analog channels x 10 subsamples,
  Intel float storage: 57.6 MB.  About 5% of the points invalid (occlusion gaps), residuals
  around 1 mm, random camera masks; force-plate, EMG and auxiliary analog signals.
* ``integer.c3d``: the same trial in integer storage (28.8 MB).
* ``long.c3d``:    the same layout over 350 000 frames (more than 65535): about 1 GB, written in
  pieces through the records layer, so that generating it needs about 1.7 GB, not several GB.
* ``tiny.c3d``:    a ~2 KB trial, for the cost of opening a file whatever its size.

It prints one table of medians (with min and max) and ratios, then the summary ratios in which
docs/comparison.md §3 states c3dxr's targets (the limits live there, not here); ``--out DIR``
also writes them as ``DIR/benchmark.json``.  The test suite runs it with ``--smoke --repeats 1`` only to show that it still runs; its figures are not checked.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import gc
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

VARIABLES = ("points", "residuals", "camera_masks", "analogs")
RATE = 100.0  # Hz, point rate of every generated trial
POINT_SCALE = 0.1  # mm: POINT:SCALE of the generated trials (integer storage: 0.1 mm steps)
REPO = Path(__file__).resolve().parents[1]
PIECE_FRAMES = 65_536  # frames encoded at a time for the long file (the first piece must be long)


@dataclasses.dataclass(frozen=True)
class Layout:
    frames: int
    points: int
    channels: int
    subsamples: int

    @property
    def file_bytes(self) -> int:
        """Bytes of the data section in float storage (4 words per point, 1 per sample)."""
        return self.frames * 4 * (4 * self.points + self.channels * self.subsamples)


FULL = {"trial": Layout(20_000, 100, 32, 10), "long": Layout(350_000, 100, 32, 10), "many": Layout(1_000, 50, 16, 10)}
SMOKE = {"trial": Layout(500, 100, 32, 10), "long": Layout(70_000, 2, 2, 1), "many": Layout(50, 5, 2, 2)}
TRIALS = {"full": 100, "smoke": 4}  # trials stacked into one netCDF file through dask
TINY = Layout(10, 3, 2, 2)  # ~2 KB with header and parameters


# -- test files ---------------------------------------------------------------------------


def channel_names(n: int) -> tuple[list[str], list[str]]:
    """Labels and units of n analog channels: two force plates, then EMG, then auxiliary."""
    plates = [
        (f"{q}{p}", "Nmm" if q.startswith("M") else "N") for p in (1, 2) for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    ]
    emg = [(f"EMG{k}", "V") for k in range(1, 17)]
    aux = [(f"AUX{k}", "V") for k in range(1, max(n - 28, 0) + 1)]
    pairs = (plates + emg + aux)[:n]
    return [label for label, _ in pairs], [unit for _, unit in pairs]


def trial(layout: Layout, first_frame: int = 1, seed: int = 0):
    """A synthetic walking trial as a Dataset: frames first_frame .. first_frame + frames - 1.

    Markers sway around a treadmill walker (|coordinates| < 3 m, so 0.1 mm integer steps fit),
    each marker is occluded in gaps of 1-60 frames covering about 5% of its frames, residuals
    follow a gamma distribution around 1.2 mm, camera masks are random.  Analog channels are
    force-plate forces and moments, EMG bursts and slow auxiliary signals.
    """
    import xarray as xr

    frames, n_points, n_channels, n_sub = layout.frames, layout.points, layout.channels, layout.subsamples
    rng = np.random.default_rng([seed, first_frame])
    shape_rng = np.random.default_rng(seed)  # the same markers in every piece of a long file
    t = (np.arange(first_frame, first_frame + frames) - 1) / RATE
    omega = 2 * np.pi / 1.1  # gait cycle of 1.1 s

    base = shape_rng.uniform([-300, -300, 50], [300, 300, 1800], size=(n_points, 3))
    amplitude = shape_rng.uniform([50, 5, 5], [250, 30, 40], size=(n_points, 3))
    phase = shape_rng.uniform(0, 2 * np.pi, size=(n_points, 3))
    harmonic = np.array([1.0, 1.0, 2.0])  # vertical motion at twice the gait frequency
    drift = 600 * np.sin(2 * np.pi * t / 60)[:, None]  # walking forward and back over a minute
    points = np.empty((frames, n_points, 3), np.float32)
    for axis in range(3):
        wave = np.sin(omega * harmonic[axis] * t[:, None] + phase[None, :, axis])
        values = base[None, :, axis] + amplitude[None, :, axis] * wave + rng.normal(0, 0.2, (frames, n_points))
        points[..., axis] = values + (drift if axis == 0 else 0)

    invalid = np.zeros((frames, n_points), bool)
    mean_gap = 20
    for p in range(n_points):
        for start in rng.integers(0, frames, size=rng.poisson(0.05 * frames / mean_gap)):
            invalid[start : start + rng.integers(1, 2 * mean_gap), p] = True
    points[invalid] = np.nan
    residuals = rng.gamma(4.0, 0.3, size=(frames, n_points)).astype(np.float32)
    residuals[invalid] = np.nan
    masks = rng.integers(1, 128, size=(frames, n_points), dtype=np.uint8)
    masks[invalid] = 0

    labels, units = channel_names(n_channels)
    ta = t[:, None] + np.arange(n_sub)[None, :] / (RATE * n_sub)  # (frame, subsample) seconds
    analogs = np.empty((frames, n_sub, n_channels), np.float32)
    for c, label in enumerate(labels):
        plate_phase = 0.0 if label.endswith("1") else np.pi
        stance = np.clip(np.sin(omega * ta + plate_phase), 0, None) ** 1.5
        if label.startswith("Fz"):
            signal = 750 * stance
        elif label.startswith("F"):
            signal = 90 * stance * np.sin(2 * omega * ta + c)
        elif label.startswith("M"):
            signal = 4.0e4 * stance * np.cos(omega * ta + c)
        elif label.startswith("EMG"):
            signal = 4e-4 * (0.2 + stance) * rng.standard_normal(ta.shape)
        else:
            signal = 2.5 + 0.5 * np.sin(2 * np.pi * 0.1 * ta + c)
        noise = 0.5 if label.startswith("F") else 20.0 if label.startswith("M") else 1e-5
        analogs[..., c] = signal + rng.normal(0, noise, ta.shape)

    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points, {"units": "mm"}),
            "residuals": (("frame", "point"), residuals, {"units": "mm"}),
            "camera_masks": (("frame", "point"), masks),
            "analogs": (("frame", "subsample", "channel"), analogs),
        },
        coords={
            "frame": np.arange(first_frame, first_frame + frames),
            "point": [f"M{k:03d}" for k in range(1, n_points + 1)],
            "axis": ["x", "y", "z"],
            "channel": labels,
            "units": ("channel", units),
        },
        attrs={"POINT:RATE": np.float32(RATE), "POINT:SCALE": np.float32(-POINT_SCALE)},
    )


def write_long(path: Path, layout: Layout) -> None:
    """Write a long float file piece by piece, so that its size does not set the memory needed.

    Each piece of PIECE_FRAMES frames is encoded by c3dxr's records layer (records_from_dataset
    and encode_file, what to_c3d runs); their data sections are concatenated.  Float storage
    encodes every frame alike (POINT:SCALE is fixed, ANALOG:SCALE is 1), so the pieces join into
    one data section.  The header and parameters are the first piece's, which is itself a long
    file (more than 65535 frames): only POINT:LONG_FRAMES and TRIAL:ACTUAL_END_FIELD depend on
    the frame count beyond that, and they are set to the whole file's before encoding them.
    """
    import c3dxr
    from c3dxr._model.encode import records_from_dataset
    from c3dxr._records.frames import PointData
    from c3dxr._records.writer import encode_file

    if layout.frames <= PIECE_FRAMES:
        c3dxr.to_c3d(trial(layout, seed=1), path, storage="float", overwrite=True)
        return
    frame_bytes = layout.file_bytes // layout.frames
    template = None
    part = path.with_suffix(".part")
    with open(part, "wb") as f:
        for start in range(0, layout.frames, PIECE_FRAMES):
            piece = dataclasses.replace(layout, frames=min(PIECE_FRAMES, layout.frames - start))
            records = records_from_dataset(trial(piece, first_frame=1 + start, seed=1), storage="float")
            chunks = encode_file(records)
            header, parameters = next(chunks), next(chunks)
            if template is None:
                empty = PointData(
                    records.points.points[:0], records.points.residuals[:0], records.points.camera_masks[:0]
                )
                template = dataclasses.replace(records, points=empty, analogs=records.analogs[:0])
                placeholder = len(header) + len(parameters)
                f.write(bytes(placeholder))  # rewritten at the end
            remaining = piece.frames * frame_bytes  # the data pieces without the padding to a block
            for chunk in chunks:
                written = f.write(memoryview(chunk)[:remaining])
                remaining -= written
            del records, chunks
        f.write(bytes(-f.tell() % 512))
        last = layout.frames  # the first frame is 1
        long_frames = template.parameters.get("POINT", "LONG_FRAMES")
        end_field = template.parameters.get("TRIAL", "ACTUAL_END_FIELD")
        if long_frames is None or end_field is None:
            raise RuntimeError("the first piece should have POINT:LONG_FRAMES and TRIAL:ACTUAL_END_FIELD")
        long_frames.value = np.full(long_frames.value.shape, last, np.float32)
        end_field.value = np.array([last & 0xFFFF, last >> 16], np.uint16).view(np.int16).reshape(end_field.value.shape)
        header, parameters, *_ = encode_file(template)
        if len(header) + len(parameters) != placeholder:
            raise RuntimeError("the parameter section changed size when its frame count was set")
        f.seek(0)
        f.write(header + parameters)
    part.replace(path)


def make_files(work: Path, sizes: dict[str, Layout]) -> dict[str, Path]:
    import c3dxr

    paths = {name: work / f"{name}.c3d" for name in ("float", "integer", "long", "tiny")}
    ds = trial(sizes["trial"])
    c3dxr.to_c3d(ds, paths["float"], storage="float", overwrite=True)
    c3dxr.to_c3d(ds, paths["integer"], storage="integer", overwrite=True)
    c3dxr.to_c3d(trial(TINY, seed=2), paths["tiny"], storage="float", overwrite=True)
    write_long(paths["long"], sizes["long"])
    for path in paths.values():  # c3dxr reads them without repairing anything
        c3dxr.open_dataset(path, errors="raise").close()
    check_long(paths["long"], sizes["long"])
    return paths


def check_long(path: Path, layout: Layout) -> None:
    """The long file opens with its frame count, and its last frames are the generated ones."""
    import c3dxr

    with c3dxr.open_dataset(path) as ds:
        if ds.sizes["frame"] != layout.frames:
            raise RuntimeError(f"the long file opens with {ds.sizes['frame']} frames, not {layout.frames}")
        tail = ds.points.isel(frame=slice(-50, None)).values
    start = (layout.frames - 1) // PIECE_FRAMES * PIECE_FRAMES  # first frame (0-based) of the last piece
    expected = trial(dataclasses.replace(layout, frames=layout.frames - start), first_frame=1 + start, seed=1)
    if not np.array_equal(tail, expected.points.values[-50:], equal_nan=True):
        raise RuntimeError("the long file's last frames are not the generated ones")


# -- readers and writers (each returns what it read, so that freeing it is not timed) -------


def raw_read(path: Path) -> np.ndarray:
    return np.fromfile(path, dtype=np.uint8)


def output_floor(specs: list[tuple[tuple[int, ...], np.dtype]]) -> list[np.ndarray]:
    """Allocate and fill arrays of the shapes and dtypes a full load returns: no decoder can
    return them faster, so this bounds from below what the raw read is compared with."""
    arrays = [np.empty(shape, dtype) for shape, dtype in specs]
    for a in arrays:
        a.fill(1)
    return arrays


def c3dxr_open(path: Path) -> Any:
    import c3dxr

    ds = c3dxr.open_dataset(path)
    ds.close()
    return ds


def c3dxr_load(path: Path) -> list[np.ndarray]:
    """Open and load in full: the four data variables as numpy arrays."""
    import c3dxr

    with c3dxr.open_dataset(path) as ds:
        ds.load()
        return [ds[name].values for name in VARIABLES]


def c3dxr_load_dask(path: Path) -> list[np.ndarray]:
    """Open with the natural dask chunks and compute (the threaded scheduler: 2 cores here)."""
    import c3dxr

    with c3dxr.open_dataset(path, chunks={}) as ds:
        ds.load()
        return [ds[name].values for name in VARIABLES]


def c3dxr_load_fraction(path: Path, fraction: float) -> list[np.ndarray]:
    """Open and load ``fraction`` of the frames, from the middle of the file."""
    import c3dxr

    with c3dxr.open_dataset(path) as ds:
        n = ds.sizes["frame"]
        count = max(1, round(n * fraction))
        part = ds.isel(frame=slice(n // 2, n // 2 + count)).load()
        return [part[name].values for name in VARIABLES]


def ezc3d_read(path: Path) -> Any:
    import ezc3d

    return ezc3d.c3d(str(path))


def pyc3d_read(path: Path) -> int:
    """py-c3d: every frame with its analog data (read_frames exhausted); returns the count."""
    import c3d

    count = 0
    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in c3d.Reader(handle).read_frames():
            count += 1
    return count


class FreshPaths:
    """A new file name in ``folder`` for every call, all removed by :meth:`remove`.

    Every timed write goes to a new file: writing over an existing one would add the cost of
    freeing it, and on ext4 a rename or truncation over a file also flushes the new data to the
    disk (its ``auto_da_alloc`` heuristic), which a plain ``tofile`` of a new file does not."""

    def __init__(self, folder: Path, stem: str) -> None:
        self.folder, self.stem, self.made = folder, stem, []

    def __call__(self) -> Path:
        path = self.folder / f"{self.stem}{len(self.made)}"
        self.made.append(path)
        return path

    def remove(self) -> None:
        for path in self.made:
            path.unlink(missing_ok=True)
        self.made.clear()


def c3dxr_write(ds: Any, paths: FreshPaths) -> None:
    """to_c3d as it is called by default: the file is flushed to disk (fsync) before its rename."""
    import c3dxr

    c3dxr.to_c3d(ds, paths())


def c3dxr_write_no_fsync(ds: Any, paths: FreshPaths) -> None:
    """to_c3d(fsync=False): what numpy.tofile does, leaving the flush to the system."""
    import c3dxr

    c3dxr.to_c3d(ds, paths(), fsync=False)


def raw_write(data: np.ndarray, paths: FreshPaths) -> None:
    data.tofile(paths())


def raw_write_fsync(data: np.ndarray, paths: FreshPaths) -> None:
    """numpy.tofile and os.fsync: what to_c3d does to make its file durable before renaming."""
    with open(paths(), "wb") as f:
        data.tofile(f)
        f.flush()
        os.fsync(f.fileno())


READERS: dict[str, Callable[[Path], Any]] = {"c3dxr": c3dxr_load, "ezc3d": ezc3d_read, "py-c3d": pyc3d_read}


# -- timing -------------------------------------------------------------------------------


def timed(fn: Callable[..., Any], args: tuple[Any, ...], repeats: int) -> dict[str, Any]:
    """Median, min and max seconds of ``repeats`` calls ``fn(*args)``, after one untimed call
    (which warms the page cache and the library's first-call state)."""
    fn(*args)
    samples = []
    for _ in range(repeats):
        gc.collect()
        start = time.perf_counter()
        result = fn(*args)
        samples.append(time.perf_counter() - start)
        del result  # freeing what was read is not timed
    return {"median": statistics.median(samples), "min": min(samples), "max": max(samples), "samples": samples}


def timed_in_turn(
    writers: dict[str, tuple[Callable[..., Any], Any]], paths: FreshPaths, repeats: int
) -> dict[str, dict[str, Any]]:
    """Like :func:`timed` for writers ``fn(value, paths)``, run in turn: each round calls every
    writer once (the first round untimed), then removes the round's files.  So every writer
    writes into the page-cache memory the previous round freed: in a virtual machine that hands
    freed memory back to its host, whichever writer ran first on fresh memory would otherwise pay
    for touching it (several times the time of the write itself)."""
    samples: dict[str, list[float]] = {name: [] for name in writers}
    for round_ in range(repeats + 1):
        for name, (fn, value) in writers.items():
            gc.collect()
            start = time.perf_counter()
            fn(value, paths)
            if round_:
                samples[name].append(time.perf_counter() - start)
        paths.remove()
    return {
        name: {"median": statistics.median(s), "min": min(s), "max": max(s), "samples": s}
        for name, s in samples.items()
    }


def available(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def run_timings(paths: dict[str, Path], work: Path, repeats: int, log: Callable[[str], None]) -> dict[str, Any]:
    import c3dxr

    results: dict[str, Any] = {}
    fast = max(repeats, 5) * 4  # the opens take milliseconds: more samples for a stable median

    def measure(key: str, fn: Callable[..., Any], *args: Any, n: int = repeats) -> None:
        log(f"  {key} ...")
        results[key] = timed(fn, args, n)

    for kind in ("float", "integer"):
        path = paths[kind]
        measure(f"{kind}/raw fromfile", raw_read, path)
        with c3dxr.open_dataset(path) as ds:
            specs = [(ds[name].shape, ds[name].dtype) for name in VARIABLES]
        measure(f"{kind}/output floor", output_floor, specs)
        measure(f"{kind}/c3dxr open+load", c3dxr_load, path)
        measure(f"{kind}/c3dxr open+load (dask)", c3dxr_load_dask, path)
        if available("ezc3d"):
            measure(f"{kind}/ezc3d", ezc3d_read, path)
        if available("c3d"):
            measure(f"{kind}/py-c3d", pyc3d_read, path)
        with c3dxr.open_dataset(path) as ds:
            loaded = ds.load()
        data = raw_read(path)  # the file's bytes: raw writes write as many
        writers = {
            "raw tofile": (raw_write, data),
            "raw tofile+fsync": (raw_write_fsync, data),
            "c3dxr to_c3d": (c3dxr_write, loaded),
            "c3dxr to_c3d fsync=False": (c3dxr_write_no_fsync, loaded),
        }
        log(f"  {kind}: the four writes in turn ...")
        for name, r in timed_in_turn(writers, FreshPaths(work, "written."), repeats).items():
            results[f"{kind}/{name}"] = r
        del loaded, data

    long, tiny = paths["long"], paths["tiny"]
    measure("tiny/c3dxr open", c3dxr_open, tiny, n=fast)
    measure("long/c3dxr open", c3dxr_open, long, n=fast)
    measure("long/raw fromfile", raw_read, long)
    measure("long/c3dxr open+load", c3dxr_load, long)
    measure("long/c3dxr open+load 1%", c3dxr_load_fraction, long, 0.01, n=fast)
    return results


def make_trials(folder: Path, count: int, layout: Layout) -> None:
    """``count`` trials of one layout, each without a different marker (so labels must align)."""
    import c3dxr

    folder.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        ds = trial(layout, seed=i)
        c3dxr.to_c3d(ds.drop_isel(point=i % layout.points), folder / f"trial{i:03d}.c3d", overwrite=True)


def trials_to_netcdf(folder: Path, out: Path, chunks: Any, parallel: bool) -> None:
    """Open every trial of ``folder`` with open_trials and write the stack to one netCDF file."""
    import c3dxr

    ds = c3dxr.open_trials(folder, chunks=chunks, parallel=parallel)
    ds.to_netcdf(out, engine="h5netcdf")
    out.unlink()


def run_trials(work: Path, count: int, layout: Layout, repeats: int, log: Callable[[str], None]) -> dict[str, Any]:
    """100 trials to one netCDF file: without dask, then on LocalClusters of 1 and 2 single-
    threaded worker processes (start-up not timed), with the files decoded in the tasks
    (``parallel=True``) and, once each, as lazy dask arrays (``chunks={}``)."""
    from dask.distributed import Client, LocalCluster

    folder, out = work / "trials", work / "trials.nc"
    log(f"  {count} trials of {layout.points} markers x {layout.frames} frames ...")
    make_trials(folder, count, layout)
    results = {"trials/no dask": timed(trials_to_netcdf, (folder, out, None, False), repeats)}
    for workers in (1, 2):
        log(f"  trials -> netCDF, {workers} worker(s) ...")
        with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster):
            results[f"trials/{workers} workers"] = timed(trials_to_netcdf, (folder, out, None, True), repeats)
            results[f"trials/{workers} workers, lazy"] = timed(trials_to_netcdf, (folder, out, {}, True), 1)
    shutil.rmtree(folder, ignore_errors=True)
    return results


# -- peak memory --------------------------------------------------------------------------


def nbytes(value: Any) -> int:
    """Bytes of the numpy arrays in what a reader returned (ezc3d: nested dicts of arrays)."""
    if isinstance(value, np.ndarray):
        return value.nbytes
    if isinstance(value, (list, tuple)):
        return sum(nbytes(v) for v in value)
    if hasattr(value, "keys"):
        return sum(nbytes(value[k]) for k in value.keys())
    return 0


def proc_status_kib(field: str) -> int | None:
    """A field of /proc/self/status in KiB (Linux), or None."""
    with contextlib.suppress(OSError, ValueError, IndexError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return None


def max_rss_bytes() -> int:
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss if sys.platform == "darwin" else rss * 1024  # Linux reports KiB


def reset_peak_rss() -> bool:
    """Reset this process's peak RSS to its current RSS (Linux 4.0+), if the kernel lets us.

    Needed because a child process starts with its parent's ru_maxrss: fork and exec carry the
    high-water mark over, so a child spawned by this (large) process would report our peak.
    """
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return proc_status_kib("VmHWM") is not None


def child_memory(reader: str, path: Path, warmup: Path) -> None:
    """In a fresh process: how far one read raises the peak RSS above the RSS before it.

    The baseline is taken after the imports and a warm-up read of a 2 KB file (which loads the
    library's lazy imports and first-call state).  The peak is VmHWM after resetting it at the
    baseline; where that is impossible, ru_maxrss (which may then include the imports' peak).
    ``READER-alloc`` instead reports tracemalloc's peak: memory allocated through Python and
    numpy, which leaves out the page cache's pages and a C++ reader's allocations.
    """
    allocations = reader.endswith("-alloc")
    fn = READERS[reader.removesuffix("-alloc")]
    fn(warmup)
    gc.collect()
    if allocations:
        tracemalloc.start()
    if reset_peak_rss():
        baseline, method = proc_status_kib("VmRSS") * 1024, "VmHWM after clear_refs"
    else:
        baseline, method = max_rss_bytes(), "ru_maxrss"
    result = fn(path)
    if allocations:
        peak, method = baseline + tracemalloc.get_traced_memory()[1], "tracemalloc peak"
    elif method == "ru_maxrss":
        peak = max_rss_bytes()
    else:
        peak = proc_status_kib("VmHWM") * 1024
    print(
        json.dumps(
            {"method": method, "baseline": baseline, "peak": peak, "rise": peak - baseline, "returned": nbytes(result)}
        )
    )


def measure_memory(reader: str, path: Path, warmup: Path) -> dict[str, Any]:
    command = [sys.executable, str(Path(__file__).resolve()), "--child-memory", reader, str(path), str(warmup)]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["file"] = path.stat().st_size
    return result


def run_memory(paths: dict[str, Path], log: Callable[[str], None]) -> dict[str, Any]:
    peers = {"ezc3d": "ezc3d", "py-c3d": "c3d"}
    results = {}
    for kind in ("float", "integer", "long"):
        # the peers hold several times the file in memory: not run on the 1 GB file
        readers = ["c3dxr", "c3dxr-alloc"] + ([p for p in peers if available(peers[p])] if kind != "long" else [])
        for reader in readers:
            log(f"  {kind}/{reader} peak memory ...")
            results[f"{kind}/{reader}"] = measure_memory(reader, paths[kind], paths["tiny"])
    return results


# -- report -------------------------------------------------------------------------------


def seconds(value: float) -> str:
    return f"{value * 1e3:.2f} ms" if value < 1 else f"{value:.3f} s"


def megabytes(value: float) -> str:
    return f"{value / 1e6:.1f} MB" if value >= 1e5 else f"{value / 1e3:.1f} KB"


def ratio(a: float, b: float) -> float:
    return a / b if b else float("inf")


def per(a: float, b: float) -> str:
    return f"{a / b:.2f}x" if b else "-"


def table(times: dict[str, Any], memory: dict[str, Any]) -> str:
    """The results as one text table: medians (min-max) and ratios to the reference row."""
    reference = {
        "output floor": "raw fromfile",
        "c3dxr open+load": "raw fromfile",
        "c3dxr open+load (dask)": "raw fromfile",
        "ezc3d": "raw fromfile",
        "py-c3d": "raw fromfile",
        "c3dxr open+load 1%": "c3dxr open+load",
        "raw tofile+fsync": "raw tofile",
        "c3dxr to_c3d": "raw tofile+fsync",
        "c3dxr to_c3d fsync=False": "raw tofile",
    }
    lines = [f"{'file':<8} {'measure':<24} {'median':>10} {'min':>10} {'max':>10}  ratio", "-" * 80]
    for key, r in times.items():
        kind, name = key.split("/", 1)
        ref = reference.get(name)
        if kind == "long" and name == "c3dxr open":
            ref = "tiny/c3dxr open"
        against = f"{kind}/{ref}" if ref and "/" not in ref else ref
        text = ""
        if against in times:
            text = f"{ratio(r['median'], times[against]['median']):7.2f}x  vs {against.split('/', 1)[1]}"
            if kind == "long" and name == "c3dxr open":
                text += " (2 KB file)"
        lines.append(
            f"{kind:<8} {name:<24} {seconds(r['median']):>10} {seconds(r['min']):>10} {seconds(r['max']):>10}  {text}"
        )
    lines += [
        "",
        f"{'file':<8} {'peak memory: rise during the read':<34} {'rise':>10} {'returned':>10}  "
        f"{'rise/returned':>13} {'rise/file':>9}",
        "-" * 86,
    ]
    for key, m in memory.items():
        kind, reader = key.split("/", 1)
        name = "c3dxr (allocations, tracemalloc)" if reader == "c3dxr-alloc" else f"{reader} (RSS)"
        lines.append(
            f"{kind:<8} {name:<34} {megabytes(m['rise']):>10} {megabytes(m['returned']):>10}  "
            f"{per(m['rise'], m['returned']):>13} {per(m['rise'], m['file']):>9}"
        )
    return "\n".join(lines)


def summary(times: dict[str, Any], memory: dict[str, Any]) -> list[dict[str, Any]]:
    """The ratios c3dxr is judged by, as measured (their limits are in docs/comparison.md §3)."""

    def median(key: str) -> float:
        return times[key]["median"]

    rows = []
    for kind in ("float", "integer"):
        rows.append(
            {
                "ratio": f"open + full load, {kind} file / raw read",
                "value": ratio(median(f"{kind}/c3dxr open+load"), median(f"{kind}/raw fromfile")),
            }
        )
    for kind in ("float", "integer"):  # like with like: tofile leaves the flush to the system
        rows.append(
            {
                "ratio": f"write, {kind} file, to_c3d(fsync=False) / raw tofile",
                "value": ratio(median(f"{kind}/c3dxr to_c3d fsync=False"), median(f"{kind}/raw tofile")),
            }
        )
        rows.append(
            {
                "ratio": f"write, {kind} file, to_c3d (fsync, default) / raw tofile+fsync",
                "value": ratio(median(f"{kind}/c3dxr to_c3d"), median(f"{kind}/raw tofile+fsync")),
            }
        )
    rows.append(
        {
            "ratio": "open (header + parameters), long file / 2 KB file",
            "value": ratio(median("long/c3dxr open"), median("tiny/c3dxr open")),
        }
    )
    rows.append(
        {
            "ratio": "loading 1% of the frames of the long file / loading all",
            "value": ratio(median("long/c3dxr open+load 1%"), median("long/c3dxr open+load")),
        }
    )
    for kind in ("float", "integer", "long"):
        for reader, how in (("c3dxr", "RSS"), ("c3dxr-alloc", "allocations only")):
            m = memory[f"{kind}/{reader}"]
            rows.append(
                {
                    "ratio": f"peak memory of a full load, {kind} file, {how} / returned",
                    "value": ratio(m["rise"], m["returned"]),
                }
            )
    for kind in ("float", "integer"):  # what bounds the load: writing the arrays it returns
        rows.append(
            {
                "ratio": f"output floor (fill arrays as returned), {kind} file / raw read",
                "value": ratio(median(f"{kind}/output floor"), median(f"{kind}/raw fromfile")),
            }
        )
    for how in ("", ", lazy"):
        if f"trials/1 workers{how}" in times:
            what = "decoded in the tasks" if not how else "lazy arrays"
            rows.append(
                {
                    "ratio": f"100 trials to one netCDF via dask, {what}: 1 worker / 2",
                    "value": ratio(median(f"trials/1 workers{how}"), median(f"trials/2 workers{how}")),
                }
            )
    return rows


def summary_lines(rows: list[dict[str, Any]]) -> str:
    lines = [f"{'summary ratio (limits: docs/comparison.md §3)':<72} {'measured':>9}", "-" * 82]
    for row in rows:
        value = "-" if row["value"] is None else f"{row['value']:.3f}x"
        lines.append(f"{row['ratio']:<72} {value:>9}")
    return "\n".join(lines)


def environment() -> dict[str, Any]:
    import xarray as xr

    import c3dxr

    versions = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "xarray": xr.__version__,
        "c3dxr": c3dxr.__version__,
    }
    for module in ("ezc3d", "c3d", "dask"):
        with contextlib.suppress(ImportError):
            versions[module] = getattr(__import__(module), "__version__", "?")
    commit = None
    with contextlib.suppress(OSError, subprocess.SubprocessError):  # the checkout measured, if any
        git = ["git", "-C", str(REPO)]
        commit = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run([*git, "status", "--porcelain", "--", "c3dxr"], capture_output=True, text=True).stdout
        commit = (commit + (" + uncommitted changes to c3dxr/" if dirty.strip() else "")) or None
    load = [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    from c3dxr._records.frames import FRAMECODEC_STATUS

    return {
        "machine": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_average": load,
        "versions": versions,
        "frame codec": FRAMECODEC_STATUS,  # C3DXR_NO_FRAMECODEC=1 measures the numpy code
        "commit": commit,
    }


# -- main ---------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="tiny files: a run of seconds, to check the script runs")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per measurement (default 5)")
    parser.add_argument("--out", type=Path, help="folder to write benchmark.json into")
    parser.add_argument("--work", type=Path, help="folder for the generated files (default: a temporary folder)")
    parser.add_argument(
        "--keep", action="store_true", help="keep the generated files in --work, and reuse them on the next run"
    )
    parser.add_argument("--child-memory", nargs=3, metavar=("READER", "PATH", "WARMUP"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child_memory:
        reader, path, warmup = args.child_memory
        child_memory(reader, Path(path), Path(warmup))
        return 0
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")

    def log(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    sizes = SMOKE if args.smoke else FULL
    temporary = args.work is None
    work = Path(tempfile.mkdtemp(prefix="c3dxr-bench-")) if temporary else args.work.resolve()
    if REPO in (work, *work.parents):
        parser.error(f"--work {work} is inside the repository; generated files go elsewhere")
    work.mkdir(parents=True, exist_ok=True)
    names = ("float", "integer", "long", "tiny")
    manifest = work / "benchmark-files.json"
    env = environment()
    wanted = json.dumps({k: dataclasses.asdict(v) for k, v in sizes.items()} | {"tiny": dataclasses.asdict(TINY)})
    try:
        paths = {name: work / f"{name}.c3d" for name in names}
        if manifest.is_file() and manifest.read_text() == wanted and all(p.is_file() for p in paths.values()):
            log(f"reusing the test files kept in {work}")
        else:
            log(f"generating test files in {work} ...")
            started = time.perf_counter()
            paths = make_files(work, sizes)
            log(f"  done in {time.perf_counter() - started:.1f} s")
            if args.keep:
                manifest.write_text(wanted)
        file_sizes = {kind: path.stat().st_size for kind, path in paths.items()}
        log(f"timing ({args.repeats} repeats, after one untimed call each: warm page cache) ...")
        times = run_timings(paths, work, args.repeats, log)
        if available("dask") and available("distributed") and available("h5netcdf"):
            count = TRIALS["smoke" if args.smoke else "full"]
            times |= run_trials(work, count, sizes["many"], min(args.repeats, 3), log)
        log("peak memory (a fresh process per measurement) ...")
        memory = run_memory(paths, log)
    finally:
        if temporary:
            shutil.rmtree(work, ignore_errors=True)
        elif not args.keep:
            for name in names:
                (work / f"{name}.c3d").unlink(missing_ok=True)
            manifest.unlink(missing_ok=True)

    env["load_average_end"] = [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    rows = summary(times, memory)
    trial_layout, long_layout = sizes["trial"], sizes["long"]
    print(
        f"c3dxr benchmark{' (smoke sizes)' if args.smoke else ''}: {env['cpus']} CPUs, {env['machine']}, "
        f"load average {env['load_average']} at the start, {env['load_average_end']} at the end"
    )
    print("  " + ", ".join(f"{k} {v}" for k, v in env["versions"].items()) + f"; c3dxr at {env['commit']}")
    print(f"  frame codec: {env['frame codec']}")
    print(
        f"  float / integer: {trial_layout.points} markers x {trial_layout.frames} frames at {RATE:g} Hz, "
        f"{trial_layout.channels} channels x {trial_layout.subsamples} subsamples; "
        f"long: {long_layout.points} markers x {long_layout.frames} frames, "
        f"{long_layout.channels} x {long_layout.subsamples}"
    )
    print("  files: " + ", ".join(f"{k} {megabytes(v)}" for k, v in file_sizes.items()))
    print(
        f"  {args.repeats} timed calls each after an untimed one (OS page cache warm for every reader); "
        "times are medians, ratios of medians"
    )
    print()
    print(table(times, memory))
    print()
    print(summary_lines(rows))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        report = {
            "smoke": args.smoke,
            "repeats": args.repeats,
            "environment": env,
            "layouts": {k: dataclasses.asdict(v) for k, v in sizes.items()},
            "file_bytes": file_sizes,
            "page_cache": "warm",
            "times": times,
            "memory": memory,
            "summary": rows,
        }
        (args.out / "benchmark.json").write_text(json.dumps(report, indent=2))
        print(f"\nwrote {args.out / 'benchmark.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
