#!/usr/bin/env python
"""c3dxr at scale: peak memory of writing and rewriting a recording far larger than a piece.

    python benchmarks/scale.py [--smoke] [--out DIR] [--work DIR]

1. ``big.c3d`` is generated with :class:`c3dxr.C3DWriter`, 20 000 frames at a time: 2 350 000
   frames of 100 markers and 8 analog channels x 10 subsamples, Intel float storage (1920 bytes
   a frame: 4.51 GB).
2. It is rewritten with ``to_c3d`` from ``open_dataset(path)`` (lazy) and from
   ``open_dataset(path, chunks={})`` (dask), each in a fresh child process, and each rewrite is
   compared with the source byte for byte.
3. ``frames.c3d`` holds 2^24 + 1 = 16 777 217 frames of one integer channel (2 bytes a frame),
   written with C3DWriter and read back: the frame count must be exact (the float32
   POINT:LONG_FRAMES alone would say 16 777 216) and the last sample right.

Every step runs in its own child process, which reports its peak resident memory (VmHWM, so
the pages of the memory-mapped source count too) and its memory after the imports; the
figure that matters is the difference, the memory the step itself added.  For the rewrites it
also reports the peak over the memory once the Dataset is open (its time coordinate, 8 bytes
a frame, is in memory before the write begins): what the writing itself added.  ``--smoke`` shrinks
the big file to 20 000 frames and the long one to 70 000 frames (past 65535: LONG_FRAMES and
TRIAL fields), so that the run takes seconds; the test suite runs it that way.  The files go
into ``--work`` (default: a temporary folder) and are removed at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIG_FRAMES, SMOKE_BIG_FRAMES = 2_350_000, 20_000
LONG_FRAMES, SMOKE_LONG_FRAMES = (1 << 24) + 1, 70_000
POINTS, CHANNELS, SUBSAMPLES = 100, 8, 10
PIECE = 20_000  # frames appended at a time


def status(key: str) -> int:
    """A /proc/self/status figure in bytes (VmRSS, VmHWM); 0 where there is no /proc."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def generate(path: Path, frames: int) -> None:
    """The big recording, appended PIECE frames at a time (random walk markers, noise analogs)."""
    import numpy as np

    import c3dxr

    rng = np.random.default_rng(19)
    labels = [f"M{i:03d}" for i in range(POINTS)]
    channels = [f"EMG{i}" for i in range(CHANNELS)]
    with c3dxr.C3DWriter(path, point_labels=labels, channel_labels=channels, rate=100.0, subsamples=SUBSAMPLES) as out:
        for start in range(0, frames, PIECE):
            count = min(PIECE, frames - start)
            points = rng.uniform(-2000, 2000, (count, POINTS, 3)).astype(np.float32)
            points[:, ::17] = np.nan  # some markers invalid
            out.append_arrays(
                points=points,
                residuals=np.full((count, POINTS), 0.75, np.float32),
                analogs=rng.standard_normal((count, SUBSAMPLES, CHANNELS)).astype(np.float32),
            )


def rewrite(path: Path, target: Path, how: str) -> dict[str, object]:
    """Rewrite ``path`` from the lazy or dask-backed Dataset; the RSS once it is open (its
    time coordinate, 8 bytes a frame, is in memory before the write begins)."""
    import c3dxr

    ds = c3dxr.open_dataset(path, chunks={} if how == "dask" else None)
    opened = status("VmRSS")
    c3dxr.to_c3d(ds, target)
    return {"opened": opened}


def long_count(path: Path, frames: int) -> dict[str, object]:
    """Write ``frames`` frames of one integer channel, read them back: count and last sample."""
    import numpy as np

    import c3dxr

    step = 1 << 22
    with c3dxr.C3DWriter(
        path, channel_labels=["A"], rate=1000.0, storage="integer", channel_scale=[1.0], channel_offset=[0]
    ) as out:
        for start in range(0, frames, step):
            count = min(step, frames - start)
            samples = (np.arange(start, start + count) % 30001) - 15000
            out.append_arrays(analogs=samples.astype(np.float32).reshape(count, 1, 1))
    back = c3dxr.open_dataset(path)
    last = float(back.analogs[-1, 0, 0])
    expected = float((frames - 1) % 30001 - 15000)
    return {
        "frames_written": frames,
        "frames_read": int(back.sizes["frame"]),
        "long_frames_parameter": float(np.float32(frames)),
        "last_sample_right": last == expected,
    }


def child(step: str, args: list[str]) -> dict[str, object]:
    """Run one step in this (child) process and report its figures."""
    import dask.array  # noqa: F401
    import xarray  # noqa: F401

    import c3dxr  # noqa: F401  (imports before the baseline)

    baseline = status("VmRSS")
    started = time.perf_counter()
    result: dict[str, object] = {}
    if step == "generate":
        generate(Path(args[0]), int(args[1]))
    elif step == "rewrite":
        result = rewrite(Path(args[0]), Path(args[1]), args[2])
    elif step == "long":
        result = long_count(Path(args[0]), int(args[1]))
    result.update(seconds=time.perf_counter() - started, baseline=baseline, peak=status("VmHWM"))
    return result


def run_child(step: str, *args: object) -> dict[str, object]:
    out = subprocess.run(
        [sys.executable, __file__, "--child", step, *map(str, args)], capture_output=True, text=True, check=False
    )
    if out.returncode != 0:
        raise SystemExit(f"step {step} failed:\n{out.stderr[-4000:]}")
    return json.loads(out.stdout.splitlines()[-1])


def same_bytes(a: Path, b: Path, piece: int = 64 << 20) -> bool:
    if a.stat().st_size != b.stat().st_size:
        return False
    with open(a, "rb") as f, open(b, "rb") as g:
        while True:
            x, y = f.read(piece), g.read(piece)
            if x != y:
                return False
            if not x:
                return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="small files: a run of seconds, to check the script runs")
    parser.add_argument("--out", type=Path, help="folder to write scale.json into")
    parser.add_argument("--work", type=Path, help="folder for the generated files (default: a temporary folder)")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    options = parser.parse_args(argv)
    if options.child:
        print(json.dumps(child(options.child[0], options.child[1:])))
        return 0

    big_frames = SMOKE_BIG_FRAMES if options.smoke else BIG_FRAMES
    long_frames = SMOKE_LONG_FRAMES if options.smoke else LONG_FRAMES
    made = options.work is None
    work = Path(tempfile.mkdtemp(prefix="c3dxr-scale-")) if made else options.work
    work.mkdir(parents=True, exist_ok=True)
    big, again, frames = work / "big.c3d", work / "again.c3d", work / "frames.c3d"
    report: dict[str, object] = {"smoke": options.smoke, "big_frames": big_frames}
    rows = []
    try:
        figures = run_child("generate", big, big_frames)
        size = big.stat().st_size
        report["big_bytes"] = size
        rows.append(("generate with C3DWriter", figures, True))
        report["generate"] = figures
        for how in ("lazy", "dask"):
            figures = run_child("rewrite", big, again, how)
            figures["equal"] = same_bytes(big, again)
            again.unlink()
            rows.append((f"rewrite {how}", figures, figures["equal"]))
            report[f"rewrite_{how}"] = figures
        figures = run_child("long", frames, long_frames)
        figures["equal"] = figures["frames_read"] == long_frames and figures["last_sample_right"]
        rows.append((f"{long_frames} frames written, read back", figures, figures["equal"]))
        report["long"] = figures
    finally:
        for path in (big, again, frames):
            path.unlink(missing_ok=True)
        if made:
            shutil.rmtree(work, ignore_errors=True)

    print(f"big file: {big_frames} frames, {size / 1e9:.3f} GB ({size} bytes)")
    print(f"{'measure':<40} {'seconds':>9} {'peak memory MB':>15} {'added MB':>9} {'over open MB':>13} {'right':>6}")
    for name, figures, right in rows:
        peak, baseline = int(figures["peak"]), int(figures["baseline"])  # type: ignore[call-overload]
        opened = f"{(peak - int(figures['opened'])) / 1e6:13.1f}" if "opened" in figures else f"{'':>13}"  # type: ignore[call-overload]
        print(
            f"{name:<40} {float(figures['seconds']):9.2f} {peak / 1e6:15.1f} {(peak - baseline) / 1e6:9.1f} {opened} {str(bool(right)):>6}"  # type: ignore[arg-type]
        )
    long = report["long"]
    print(
        f"frame count: {long['frames_read']} read of {long['frames_written']} written (LONG_FRAMES float32: {long['long_frames_parameter']:.0f})"
    )  # type: ignore[index]
    if options.out:
        options.out.mkdir(parents=True, exist_ok=True)
        (options.out / "scale.json").write_text(json.dumps(report, indent=2))
    return 0 if all(right for _, _, right in rows) else 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    sys.exit(main())
