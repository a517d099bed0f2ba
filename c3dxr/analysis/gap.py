"""Gaps in marker trajectories: the missing segments of each point, and how complete each is.

A point is missing in a frame when any of its coordinates is NaN (c3dxr reads an invalid
point, residual word < 0, as NaN on all three axes).

Analysis layer; imports numpy, pandas and xarray.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

COLUMNS = ["point", "start_frame", "end_frame", "length", "start_time", "end_time", "edge"]


def missing(ds: xr.Dataset, variable: str = "points") -> xr.DataArray:
    """Where each point is missing: any of its coordinates NaN.

    Parameters
    ----------
    ds
        The Dataset.
    variable
        A variable of dimensions (frame, point, axis) or (frame, point).

    Returns
    -------
    xarray.DataArray
        (frame, point) booleans, True where the point is missing.

    Raises
    ------
    ValueError
        When the variable has dimensions besides frame, point and axis.
    """
    da = ds[variable]
    other = [d for d in da.dims if d not in ("frame", "point", "axis")]
    if other:
        raise ValueError(f"{variable} has dimensions {other} besides frame, point, axis: select one first")
    return da.isnull().any("axis") if "axis" in da.dims else da.isnull()


def runs(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs of consecutive True values along the last axis of a 2-D boolean array.

    Parameters
    ----------
    flags : numpy.ndarray
        (series, sample) booleans.

    Returns
    -------
    series, start, stop : numpy.ndarray
        One entry per run, sorted by series, then by start: the row, the first sample of the
        run and one past its last (so ``stop - start`` is its length).
    """
    flags = np.asarray(flags, dtype=bool)
    edges = np.diff(np.pad(flags.astype(np.int8), ((0, 0), (1, 1))), axis=1)  # +1 where a run starts, -1 after it ends
    series, start = np.nonzero(edges == 1)  # row-major: by series, then by sample
    _, stop = np.nonzero(edges == -1)  # one past the last sample of the run, paired in the same order
    return series, start, stop


def gaps(ds: xr.Dataset, variable: str = "points", *, min_length: int = 1) -> pd.DataFrame:
    """The missing segments: one row per run of consecutive missing frames of a point.

    Parameters
    ----------
    ds, variable
        As for :func:`missing`.
    min_length
        Runs shorter than this many frames are left out.

    Returns
    -------
    pandas.DataFrame
        Columns ``point``, ``start_frame`` and ``end_frame`` (absolute frame numbers, both
        included), ``length`` (frames), ``start_time`` / ``end_time`` (s) and ``edge`` (the run
        touches the first or last frame, so it cannot be interpolated across); sorted by point, in
        the Dataset's point order, then by frame.

    Raises
    ------
    ValueError
        As :func:`missing`.
    """
    gone = missing(ds, variable).transpose("point", "frame").values
    n_points, n_frames = gone.shape
    frames = np.asarray(ds["frame"].values, dtype=np.int64)
    time = np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.coords else np.full(n_frames, np.nan)
    point_index, start, stop = runs(gone)
    length = stop - start
    keep = length >= min_length
    point_index, start, stop, length = point_index[keep], start[keep], stop[keep], length[keep]
    labels = np.asarray(ds["point"].values) if "point" in ds.coords else np.arange(n_points)
    return pd.DataFrame(
        {
            "point": labels[point_index],
            "start_frame": frames[start],
            "end_frame": frames[stop - 1],
            "length": length.astype(np.int64),
            "start_time": time[start],
            "end_time": time[stop - 1],
            "edge": (start == 0) | (stop == n_frames),
        },
        columns=COLUMNS,
    )


def valid_fraction(ds: xr.Dataset, variable: str = "points") -> xr.DataArray:
    """The fraction of frames in which each point is present.

    Parameters
    ----------
    ds, variable
        As for :func:`missing`.

    Returns
    -------
    xarray.DataArray
        (point) from 0 to 1, NaN when there are no frames.

    Raises
    ------
    ValueError
        As :func:`missing`.
    """
    gone = missing(ds, variable)
    n = gone.sizes["frame"]
    present = (~gone).sum("frame").astype(np.float64)
    present = present / n if n else present * np.nan
    return present.rename("valid_fraction").assign_attrs(long_name="fraction of frames in which the point is present")
