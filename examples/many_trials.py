"""Many trials: a folder of C3D files into one Dataset along ``trial``, written to netCDF and to
zarr in parallel on a dask.distributed LocalCluster.

The workers decode the files (``open_trials(..., parallel=True)``: each task returns its trial
as numpy arrays), the stack is written to one netCDF file, and to zarr by the workers, a
chunk per trial.  For sessions larger than memory, ``chunks={}`` keeps the arrays lazy instead
(the workers then decode each chunk as it is written), at a much higher scheduling cost.

The trials are made here (marker sets differ between them, as they do between sessions);
point the script at your own folder with ``python examples/many_trials.py FOLDER``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr
from dask.distributed import Client, LocalCluster

import c3dxr

MARKERS = ["LASI", "RASI", "LPSI", "RPSI", "LKNE", "RKNE", "LANK", "RANK"]


def make_trials(folder: Path, count: int = 8) -> None:
    """Write ``count`` short walking-like trials, each missing one marker of the set."""
    rng = np.random.default_rng(1)
    for i in range(count):
        frames = 150 + 10 * i
        labels = [m for k, m in enumerate(MARKERS) if k != i % len(MARKERS)]
        path = np.cumsum(np.full(frames, 12.0))  # walking 1.2 m/s along x at 100 Hz
        points = np.stack(
            [
                np.stack([path + 40 * k, np.full(frames, 100.0 * k), np.full(frames, 900.0)], -1)
                for k in range(len(labels))
            ],
            axis=1,
        )
        points += rng.normal(0, 0.5, points.shape)
        trial = xr.Dataset(
            {"points": (("frame", "point", "axis"), points.astype(np.float32), {"units": "mm"})},
            coords={"point": labels},
            attrs={"POINT:RATE": 100.0},
        )
        c3dxr.to_c3d(trial, folder / f"walk{i:02d}.c3d", overwrite=True)


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="c3dxr-trials-"))
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else work / "trials"
    if len(sys.argv) == 1:
        folder.mkdir()
        make_trials(folder)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster):
        ds = c3dxr.open_trials(folder, parallel=True)  # decoded by the workers
        print(ds, "\n")
        ds.to_netcdf(work / "trials.nc", engine="h5netcdf")
        # written by the workers, one trial per chunk
        ds.chunk({"trial": 1, "frame": -1, "point": -1, "channel": -1}).to_zarr(
            work / "trials.zarr", mode="w", zarr_format=2
        )
    print("wrote", work / "trials.nc", "and", work / "trials.zarr")
    back = xr.open_dataset(work / "trials.nc", engine="h5netcdf")
    lasi = back.points.sel(point="LASI", axis="x")
    print("LASI x at frame 0, per trial (NaN where the trial has no LASI):", lasi.isel(frame=0).values.round(1))
    xr.testing.assert_equal(xr.open_zarr(work / "trials.zarr").points.load(), back.points.load())


if __name__ == "__main__":
    main()
