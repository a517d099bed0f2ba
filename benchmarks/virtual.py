#!/usr/bin/env python
"""A C3D file read through a virtual zarr store against c3dxr.open_dataset of the file itself.

    python benchmarks/virtual.py [--smoke] [--repeats N] [--out DIR]

The script writes the benchmark's trial (``float.c3d`` of benchmarks/run.py: 100 markers x
20 000 frames, 32 analog channels x 10 subsamples, Intel float, 57.6 MB) and describes it as a
virtual store (c3dxr.virtual, docs/virtual.md) in two forms: kerchunk references (zarr format 2,
opened through fsspec's ``reference://``) and an Icechunk repository on the local disk (zarr
format 3), each with data chunks of 8 MiB of stored frames (the default) and of 1 MiB.  For
``open_dataset`` and each store it times the open alone (``xr.open_zarr`` / ``open_dataset``
without reading data), the open followed by loading 1% of the frames from the middle (all four
data variables), and the open followed by loading everything, each once untimed first (the
page cache warm) and then ``--repeats`` times; it also times building the references.  The
1% read of a store reads whole chunks: every data variable decodes the chunk's run of frames
(the frames hold every variable, so each of the four variables reads the same bytes).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]  # run.py beside this file

from run import FULL, SMOKE, environment, timed, trial  # noqa: E402

FRACTION = 0.01
VARIABLES = ("points", "residuals", "camera_masks", "analogs")
CHUNKS = {"8 MiB": 8 << 20, "1 MiB": 1 << 20}


def frames_part(ds: Any, fraction: float | None) -> Any:
    n = ds.sizes["frame"]
    if fraction is None:
        return ds[list(VARIABLES)]
    return ds[list(VARIABLES)].isel(frame=slice(n // 2, n // 2 + max(1, round(n * fraction))))


def icechunk_repository(path: Path, folder: Path, chunk_bytes: int) -> Any:
    """A repository at ``path`` holding the trials of ``folder`` as virtual references (committed)."""
    import icechunk

    from c3dxr.virtual import study_to_icechunk

    prefix = f"file://{folder.resolve().as_posix()}/"
    config = icechunk.RepositoryConfig.default()
    config.set_virtual_chunk_container(
        icechunk.VirtualChunkContainer(prefix, icechunk.local_filesystem_store(str(folder)))
    )
    credentials = icechunk.containers_credentials({prefix: None})
    storage = icechunk.local_filesystem_storage(str(path))
    repo = icechunk.Repository.create(storage, config, authorize_virtual_chunk_access=credentials)
    session = repo.writable_session("main")
    study_to_icechunk(folder, session.store, chunk_bytes=chunk_bytes)
    session.commit("the benchmark trial")
    return icechunk.Repository.open(storage, authorize_virtual_chunk_access=credentials)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="the smoke size of run.py (500 frames)")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per measurement (default 5)")
    parser.add_argument("--out", type=Path, help="folder to write virtual.json into")
    args = parser.parse_args(argv)

    import xarray as xr

    import c3dxr
    from c3dxr.virtual import kerchunk_references

    warnings.simplefilter("ignore", c3dxr.C3DWarning)
    layout = (SMOKE if args.smoke else FULL)["trial"]
    results: dict[str, Any] = {"environment": environment(), "smoke": args.smoke, "routes": {}}
    with tempfile.TemporaryDirectory() as work:
        folder = Path(work) / "trials"
        folder.mkdir()
        path = folder / "float.c3d"
        c3dxr.to_c3d(trial(layout), path, storage="float")
        results["file_bytes"] = path.stat().st_size
        openers: dict[str, Any] = {"open_dataset": lambda: c3dxr.open_dataset(path)}
        for label, chunk_bytes in CHUNKS.items():
            results[f"references {label}"] = timed(
                lambda b=chunk_bytes: kerchunk_references(path, chunk_bytes=b), (), args.repeats
            )
            refs = kerchunk_references(path, chunk_bytes=chunk_bytes)
            openers[f"kerchunk {label}"] = lambda refs=refs: xr.open_zarr("reference://", storage_options={"fo": refs})
            try:
                repo = icechunk_repository(Path(work) / f"repo-{chunk_bytes}", folder, chunk_bytes)
            except ImportError as exc:
                print(f"Icechunk left out: {exc}")
            else:
                openers[f"icechunk {label}"] = lambda repo=repo: xr.open_zarr(
                    repo.readonly_session("main").store, group="float", consolidated=False
                )
        for route, opener in openers.items():
            row = {"open": timed(lambda opener=opener: opener(), (), args.repeats)}
            for label, fraction in (("1%", FRACTION), ("full", None)):
                row[label] = timed(lambda o=opener, f=fraction: frames_part(o(), f).load(), (), args.repeats)
            results["routes"][route] = row

    results["load_average_end"] = environment()["load_average"]
    print(
        f"file: {results['file_bytes'] / 1e6:.1f} MB, {layout.frames} frames; load average "
        f"{results['environment']['load_average']} at the start, {results['load_average_end']} at the end"
    )
    for label in CHUNKS:
        t = results[f"references {label}"]
        print(f"building kerchunk references ({label} chunks): median {t['median']:.4f} s")
    base = results["routes"]["open_dataset"]
    print(f"{'route':<18}{'measure':<9}{'median s':>10}{'min s':>9}{'max s':>9}{'/ open_dataset':>16}")
    for route, row in results["routes"].items():
        for measure in ("open", "1%", "full"):
            t = row[measure]
            print(
                f"{route:<18}{measure:<9}{t['median']:>10.4f}{t['min']:>9.4f}{t['max']:>9.4f}{t['median'] / base[measure]['median']:>16.2f}"
            )
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "virtual.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
