#!/usr/bin/env python
"""The 3D viewer's page for the benchmark trial: its size, the time to build it, the time to its
first frame in headless Chromium, and how many frames a second it draws while playing.

    python benchmarks/viewer.py [--smoke] [--play SECONDS] [--loads N] [--out DIR]

The trial is run.py's synthetic walk (100 markers x 20 000 frames at 100 Hz, 32 analog channels
x 10 subsamples; --smoke: 500 frames) with two type-2 force plates on its first twelve channels,
so that the page carries ground reaction vectors too.  Printed:

* the page's size, and its parts: plotly.js (from the plotly wheel), the markers' deflated
  16-bit deltas, the ground reactions, the rest (JSON and the viewer's own HTML and script);
* ``ds.c3d.view()`` time (median of 3, the Dataset loaded beforehand) and ``save``;
* in Debian's Chromium (headless, software WebGL: the CI machine has no GPU), the time from
  navigation start to the first frame drawn (``performance.now()`` at the end of the first
  ``Plotly.newPlot``; decoding the data included), median of ``--loads`` fresh page loads (3);
* then playing at 1x for ``--play`` seconds: frames drawn per second, the frames the clock
  advanced per second (the recording's rate when playback keeps up with the clock), and the
  JavaScript time of one frame's update (``Plotly.restyle``), which bounds the frame rate even
  where drawing costs nothing (a GPU).
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "benchmarks")]

from run import FULL, SMOKE, trial  # noqa: E402

import c3dxr  # noqa: E402
from tests.support.browser import start_browser  # noqa: E402


def with_plates(ds):
    """The trial with two type-2 plates (600 x 400 mm, side by side) on channels 1-6 and 7-12."""
    corners = []
    for cx in (-300.0, 300.0):
        corners += [cx + 300, 200, 0, cx - 300, 200, 0, cx - 300, -200, 0, cx + 300, -200, 0]
    return ds.assign_attrs(
        {
            "FORCE_PLATFORM:USED": np.int16(2),
            "FORCE_PLATFORM:TYPE": np.array([2, 2], np.int16),
            "FORCE_PLATFORM:CORNERS": np.array(corners, np.float32),
            "FORCE_PLATFORM:ORIGIN": np.array([0, 0, -40] * 2, np.float32),
            "FORCE_PLATFORM:CHANNEL": np.arange(1, 13, dtype=np.int16),
        }
    )


def part_sizes(page: str) -> dict[str, int]:
    data = json.loads(re.search(r'<script id="c3dxr-data" type="application/json">(.*?)</script>', page, re.S)[1])
    plotly = len(re.search(r"<script>(.*?)</script>", page, re.S)[1])
    points, reactions = len(data["points"]), len(data["reactions"])
    return {
        "plotly.js": plotly,
        "markers": points,
        "ground reactions": reactions,
        "rest": len(page.encode()) - plotly - points - reactions,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="500 frames: seconds, to check the script runs")
    parser.add_argument("--play", type=float, default=10.0, help="seconds of playback measured (default 10)")
    parser.add_argument("--loads", type=int, default=3, help="page loads timed to the first frame (default 3)")
    parser.add_argument("--out", type=Path, help="folder to write viewer.json into")
    args = parser.parse_args(argv)
    layout = (SMOKE if args.smoke else FULL)["trial"]
    work = Path(tempfile.mkdtemp(prefix="c3dxr-viewer-bench-"))
    source = work / "trial.c3d"
    c3dxr.to_c3d(with_plates(trial(layout)), source)  # opened from a file, as a user's trial is
    ds = c3dxr.open_dataset(source).load()
    results: dict[str, object] = {"frames": layout.frames, "markers": layout.points}

    builds = []
    for _ in range(3):
        started = time.perf_counter()
        viewer = ds.c3d.view()
        builds.append(time.perf_counter() - started)
    results["view_seconds"] = statistics.median(builds)
    results["html_bytes"] = viewer.size
    results["parts_bytes"] = part_sizes(viewer.html)
    page = work / "trial.html"
    started = time.perf_counter()
    viewer.save(page)
    results["save_seconds"] = time.perf_counter() - started

    print(f"trial: {layout.points} markers x {layout.frames} frames, 2 plates")
    print(f"page: {viewer.size / 2**20:.2f} MiB ({viewer.size} bytes)")
    for name, size in results["parts_bytes"].items():  # type: ignore[union-attr]
        print(f"  {name:18s} {size / 2**20:6.2f} MiB")
    print(f"ds.c3d.view(): {results['view_seconds']:.2f} s (median of 3); save: {results['save_seconds']:.3f} s")

    browser, reason = start_browser(width=1000, height=700)
    if browser is None:
        print(f"browser timings skipped: {reason}")
    else:
        with browser:
            firsts = []
            for _ in range(args.loads):
                browser.open(Path("/dev/null"))  # a fresh page load each time
                browser.open(page)
                browser.wait_for("window.c3dxrViewer && (window.c3dxrViewer.ready || window.c3dxrViewer.error)", 120)
                if browser.evaluate("window.c3dxrViewer.error"):
                    raise SystemExit(f"the page failed: {browser.evaluate('window.c3dxrViewer.error')}")
                firsts.append(float(browser.evaluate("window.c3dxrViewer.firstFrameMs")) / 1000)
            results["first_frame_seconds"] = statistics.median(firsts)
            results["first_frame_all"] = firsts
            print(
                f"time to first frame: {statistics.median(firsts):.2f} s (median of 3: {', '.join(f'{t:.2f}' for t in firsts)})"
            )
            state = "[window.c3dxrViewer.renders, window.c3dxrViewer.frame, window.c3dxrViewer.restyleMs]"
            before = browser.evaluate(state)
            browser.evaluate("window.c3dxrViewer.play()")
            started = time.perf_counter()
            time.sleep(args.play)
            after = browser.evaluate(state)
            elapsed = time.perf_counter() - started
            browser.evaluate("window.c3dxrViewer.pause()")
            results["drawn_per_second"] = (after[0] - before[0]) / elapsed
            results["clock_frames_per_second"] = (after[1] - before[1]) / elapsed
            results["restyle_ms"] = (after[2] - before[2]) / max(after[0] - before[0], 1)
            results["console_errors"] = browser.errors
            print(
                f"playing at 1x for {elapsed:.1f} s: {results['drawn_per_second']:.1f} frames drawn per second, "
                f"the clock advanced {results['clock_frames_per_second']:.1f} frames per second "
                f"(recording: {float(ds.attrs['POINT:RATE']):g} Hz)"
            )
            print(
                f"  JavaScript time per frame (Plotly.restyle of markers, links and vectors, before the GPU or "
                f"software rasteriser draws): {results['restyle_ms']:.1f} ms"
            )
            print(f"console errors: {len(browser.errors)}")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "viewer.json").write_text(json.dumps(results, indent=2))
    page.unlink()
    source.unlink()
    work.rmdir()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
