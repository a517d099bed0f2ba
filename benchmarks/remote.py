#!/usr/bin/env python
"""c3dxr over the network against the same file on the local disk: bytes fetched and time.

    python benchmarks/remote.py [--smoke] [--repeats N] [--out DIR] [--no-s3]

The script writes the benchmark's trial (``float.c3d`` of benchmarks/run.py: 100 markers x
20 000 frames, 32 analog channels x 10 subsamples, Intel float, 57.6 MB) and serves it from two
servers in this process on 127.0.0.1: an HTTP server honouring Range requests
(tests/support/servers.py) and moto's S3 server (when moto and s3fs are installed).  For the
local path, HTTP and S3 it times ``open_dataset(source)`` followed by loading 1% of the frames
(from the middle of the file) and, separately, the whole file, each once untimed first (the
page cache and the HTTP sessions warm) and then ``--repeats`` times.  The servers count the body
bytes they send: the table gives bytes fetched / bytes needed (the frames' bytes, plus the
header and parameter section for a whole open) and the remote / local time ratio.  Loopback has
no network latency or bandwidth limit: the ratios are the cost of the requests and of the
servers' own work (both in Python), a floor for a real network.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]  # run.py beside this file; tests.support in the checkout

from run import FULL, SMOKE, timed, trial  # noqa: E402

from tests.support.servers import RangeServer, Served  # noqa: E402

FRACTION = 0.01


def needed_bytes(path: Path, fraction: float | None) -> int:
    """The bytes a load needs: the header and parameter section (up to DATA_START) and the frames
    loaded (``fraction`` of them from the middle, or all)."""
    from c3dxr._records.reader import C3DFile

    with C3DFile.open(path) as c3d:
        n, frame_bytes, start = c3d.data.frame_count, c3d.data.layout.frame_bytes, c3d.data.data_offset
    count = n if fraction is None else max(1, round(n * fraction))
    return start + count * frame_bytes


def measure(source: Any, served: Served | None, repeats: int, options: dict[str, Any] | None) -> dict[str, Any]:
    """Times of the 1% and full loads of ``source``, and the bytes each fetched (per call)."""
    import c3dxr

    def open_and(fraction: float | None) -> Any:
        def run(src: Any) -> Any:
            with c3dxr.open_dataset(src, storage_options=options) as ds:
                n = ds.sizes["frame"]
                part = ds if fraction is None else ds.isel(frame=slice(n // 2, n // 2 + max(1, round(n * fraction))))
                return part.load()

        return run

    out = {}
    for label, fraction in (("1%", FRACTION), ("full", None)):
        fn = open_and(fraction)
        if served is not None:
            fn(source)
            served.reset()
            fn(source)
            fetched = served.bytes_sent
        else:
            fetched = None
        out[label] = {"time": timed(fn, (source,), repeats), "fetched": fetched}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="the smoke size of run.py (500 frames)")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per measurement (default 5)")
    parser.add_argument("--out", type=Path, help="folder to write remote.json into")
    parser.add_argument("--no-s3", action="store_true", help="leave out the S3 server (moto)")
    args = parser.parse_args(argv)

    import c3dxr

    layout = (SMOKE if args.smoke else FULL)["trial"]
    with tempfile.TemporaryDirectory() as work:
        path = Path(work) / "float.c3d"
        c3dxr.to_c3d(trial(layout), path, storage="float")
        data = path.read_bytes()
        needed = {"1%": needed_bytes(path, FRACTION), "full": needed_bytes(path, None)}
        results: dict[str, Any] = {"file_bytes": len(data), "needed": needed}
        results["local"] = measure(path, None, args.repeats, None)
        with RangeServer({"/float.c3d": data}) as server:
            results["http"] = measure(f"{server.url}/float.c3d", server.served, args.repeats, None)
        if not args.no_s3:
            try:
                import fsspec

                from tests.support.servers import s3_server
            except ImportError as exc:
                print(f"S3 left out: {exc}")
            else:
                with s3_server() as (options, served):
                    options = {k: v for k, v in options.items() if k != "skip_instance_cache"}  # as users have it
                    fs = fsspec.filesystem("s3", **options)
                    fs.mkdir("bench")
                    fs.pipe("bench/float.c3d", data)
                    results["s3"] = measure("s3://bench/float.c3d", served, args.repeats, options)

    print(
        f"file: {len(data) / 1e6:.1f} MB, {layout.frames} frames; needed: 1% {needed['1%']} B, full {needed['full']} B"
    )
    print(f"{'route':<8}{'load':<6}{'median s':>10}{'min s':>9}{'max s':>9}{'fetched/needed':>16}{'time / local':>14}")
    for route in ("local", "http", "s3"):
        if route not in results:
            continue
        for label in ("1%", "full"):
            row = results[route][label]
            t = row["time"]
            fetched = "" if row["fetched"] is None else f"{row['fetched'] / needed[label]:.3f}"
            local = results["local"][label]["time"]["median"]
            print(
                f"{route:<8}{label:<6}{t['median']:>10.4f}{t['min']:>9.4f}{t['max']:>9.4f}{fetched:>16}{t['median'] / local:>14.2f}"
            )
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "remote.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
