"""TRC marker files (OpenSim's, also written by Vicon, Cortex and markerless pipelines), both ways.

Surface layer: numpy, xarray and c3dxr's public API (:mod:`c3dxr.analysis.resample`, the errors),
never ``c3dxr._records``.

A TRC file is tab-separated text: ``PathFileType 4 (X/Y/Z) NAME``; a line of header keys
(DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames)
and a line of their values; ``Frame# Time`` followed by each marker's label (in the first of its
three columns); ``X1 Y1 Z1 X2 …``; then one row per frame: frame number, time in seconds and the
coordinates.  A gap is three empty cells (OpenSim reads empty cells and ``nan`` as NaN; every
row ends with a tab, as OpenSim writes it, so that trailing gaps keep their cells).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from ..analysis.resample import frame_times, point_rate
from ..analysis.table import TIME_COORD
from ..error import C3DError, ErrorPolicy, check_policy, report
from .text import formatted_rows, numbers, read_lines, write_text
from .transform import METRES, lab_to_opensim, length_scale, opensim_to_lab, rotation_matrix

HEADER_KEYS = (
    "DataRate",
    "CameraRate",
    "NumFrames",
    "NumMarkers",
    "Units",
    "OrigDataRate",
    "OrigDataStartFrame",
    "OrigNumFrames",
)
REQUIRED_KEYS = ("DataRate", "NumFrames", "NumMarkers", "Units")
GAP_CELLS = {"blank": "", "nan": "nan"}
RATE_TOLERANCE = 1e-3  # relative: a DataRate this close to the Time column's rate agrees with it


# -- writing ----------------------------------------------------------------------------------


def _length_units(points: xr.DataArray, ds: xr.Dataset) -> str:
    units = str(points.attrs.get("units") or ds.attrs.get("POINT:UNITS") or "").strip()
    if units not in METRES:
        raise C3DError(
            f"the points' length unit {units!r} is not one of {', '.join(METRES)}; set ds.points.attrs['units']"
        )
    return units


def _chosen(ds: xr.Dataset, points: Sequence[str] | None) -> xr.DataArray:
    """The points to write: the named ones, else those of point_type "marker" (all without it)."""
    if "points" not in ds or ds["points"].dims != ("frame", "point", "axis"):
        raise C3DError("a TRC file needs a `points` variable (frame, point, axis)")
    da = ds["points"]
    if points is not None:
        missing = [p for p in points if p not in set(ds["point"].values.tolist())]
        if missing:
            raise C3DError(f"no point(s) {missing} in the Dataset")
        return da.sel(point=list(points))
    if "point_type" in da.coords:
        da = da.isel(point=np.flatnonzero(da["point_type"].values == "marker"))
        if da.sizes["point"] == 0 and ds.sizes["point"]:
            raise C3DError("no point has point_type 'marker'; name the points to write with points=[...]")
    return da


def to_trc(
    ds: xr.Dataset,
    path: str | os.PathLike[str],
    *,
    rotation: str | Any,
    units: str = "m",
    points: Sequence[str] | None = None,
    gaps: str = "blank",
    overwrite: bool = False,
) -> None:
    """Write the markers of a Dataset as an OpenSim TRC file.

    Parameters
    ----------
    ds
        A Dataset of the C3D shape: ``points`` (frame, point, axis) with length ``units``, the
        ``frame`` and ``time`` coordinates (without ``time``, frame 1 is at 0 s and POINT:RATE
        gives the step).
    path
        The file to write.
    rotation
        The lab -> OpenSim rotation: a name of :data:`c3dxr.opensim.ROTATIONS` ("z-up",
        "z-up-y-forward", "y-up") or a 3 x 3 matrix (``v_opensim = R @ v_lab``).  Required:
        the lab's orientation is never guessed.
    units
        The TRC's length unit, "m" (OpenSim's) or "mm" (or "cm"); the points are converted.
    points
        The points to write, by label; by default those whose ``point_type`` is "marker"
        (model outputs such as angles are left out).
    gaps
        How a missing coordinate is written: "blank" (empty cells) or "nan".
    overwrite
        Replace an existing file.

    Raises
    ------
    C3DError
        For a Dataset without points (or whose points are all model outputs, unless named),
        an unknown unit or rotation, a label with a tab or a line break.
    FileExistsError
        When ``path`` exists and ``overwrite`` is false.
    """
    if gaps not in GAP_CELLS:
        raise ValueError(f"gaps must be one of {tuple(GAP_CELLS)}, not {gaps!r}")
    matrix = rotation_matrix(rotation)
    da = _chosen(ds, points)
    scale = length_scale(_length_units(da, ds), units)
    labels = [str(label) for label in da["point"].values]
    bad = [label for label in labels if any(c in label for c in "\t\r\n") or not label.strip()]
    if bad:
        raise C3DError(f"point labels {bad} cannot be TRC column labels (empty, or with a tab or line break)")
    rate = point_rate(ds)
    frames = np.asarray(ds["frame"].values, dtype=np.int64)
    time = frame_times(ds)
    n_frames, n_markers = da.sizes["frame"], len(labels)
    values = lab_to_opensim(da.transpose("frame", "point", "axis").values, matrix, scale).reshape(
        n_frames, 3 * n_markers
    )
    rows = formatted_rows(values, float32=da.dtype.itemsize <= 4, missing=GAP_CELLS[gaps])
    first = int(frames[0]) if n_frames else 1
    header = [rate, rate, n_frames, n_markers, units, rate, first, n_frames]
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
        "\t".join(HEADER_KEYS),
        "\t".join(f"{v:.12g}" if isinstance(v, float) else str(v) for v in header),
        "\t".join(["Frame#", "Time", *(f"{label}\t\t" for label in labels)]),
        "\t".join(["", "", *(f"X{i}\tY{i}\tZ{i}" for i in range(1, n_markers + 1))]) + "\t",
        "",
    ]
    lines += [f"{frame}\t{t!r}\t{row}\t" for frame, t, row in zip(frames.tolist(), time.tolist(), rows, strict=True)]
    write_text(path, lines, overwrite=overwrite)


# -- reading ----------------------------------------------------------------------------------


def _cells(line: str) -> list[str]:
    """A tab-separated line's cells, without the empty ones after the last tab(s)."""
    cells = line.split("\t")
    while cells and not cells[-1].strip():
        cells.pop()
    return [c.strip() for c in cells]


def _header(lines: list[str], path: str | os.PathLike[str]) -> dict[str, str]:
    if len(lines) < 5:
        raise C3DError(f"{path}: {len(lines)} lines; a TRC file has at least 5 header lines")
    if not lines[0].startswith("PathFileType"):
        raise C3DError(f"{path}: line 1: a TRC file starts with PathFileType, not {lines[0][:40]!r}")
    keys, values = _cells(lines[1]), _cells(lines[2])
    if len(values) != len(keys):
        raise C3DError(f"{path}: line 3: {len(values)} header values for the {len(keys)} keys of line 2")
    header = dict(zip(keys, values, strict=True))
    missing = [k for k in REQUIRED_KEYS if k not in header]
    if missing:
        raise C3DError(f"{path}: line 2: no {', '.join(missing)} among the header keys")
    return header


def _integer(header: dict[str, str], key: str, path: str | os.PathLike[str]) -> int:
    try:
        value = float(header[key])
    except ValueError:
        value = np.nan
    if not np.isfinite(value) or value != int(value) or value < 0:
        raise C3DError(f"{path}: line 3: {key} is {header[key]!r}, not a count")
    return int(value)


def _labels(lines: list[str], n_markers: int, path: str | os.PathLike[str]) -> list[str]:
    names = _cells(lines[3])
    if names[:2] != ["Frame#", "Time"]:
        raise C3DError(f"{path}: line 4: the labels line starts with Frame# and Time, not {names[:2]}")
    labels = [c for c in names[2:] if c]
    if len(labels) != n_markers:
        raise C3DError(f"{path}: line 4: {len(labels)} marker labels; line 3 says NumMarkers={n_markers}")
    if len(set(labels)) != len(labels):
        twice = sorted({label for label in labels if labels.count(label) > 1})
        raise C3DError(f"{path}: line 4: marker labels {twice} appear more than once")
    axes = [c for c in _cells(lines[4]) if c]
    if len(axes) != 3 * n_markers:
        raise C3DError(f"{path}: line 5: {len(axes)} coordinate names; {n_markers} markers need {3 * n_markers}")
    return labels


def _rows(lines: list[str], width: int, path: str | os.PathLike[str]) -> tuple[list[list[str]], list[int]]:
    """The data rows (after line 5, blank lines skipped) as cells, and their line numbers."""
    rows, where = [], []
    for number, line in enumerate(lines[5:], 6):
        if not line.strip():
            continue
        cells = line.split("\t")
        extra = cells[width:]
        if len(cells) < width or "".join(extra).strip():
            raise C3DError(
                f"{path}: line {number}: {len(_cells(line))} cells; Frame#, Time and the markers need {width}"
            )
        rows.append(cells[:width])
        where.append(number)
    return rows, where


def open_trc(
    path: str | os.PathLike[str],
    *,
    rotation: str | Any | None = None,
    units: str | None = None,
    errors: ErrorPolicy = "warn",
) -> xr.Dataset:
    """Read a TRC file as a Dataset of the C3D shape, ready for :func:`c3dxr.to_c3d`.

    Parameters
    ----------
    path
        The TRC file.
    rotation
        The lab -> OpenSim rotation the file was written with (as for :func:`to_trc`): its
        inverse is applied, giving lab coordinates.  None keeps the file's axes.
    units
        The length unit of the result ("mm", "cm" or "m"); None keeps the file's.
    errors
        A DataRate that disagrees with the Time column (kineticstoolkit writes frames / step)
        or frame numbers that do not count up by one are repaired (the Time column's rate,
        frames renumbered from the first) with a :class:`~c3dxr.C3DWarning` ("warn"), silently
        ("ignore"), or refused with a :class:`~c3dxr.C3DError` ("raise").

    Returns
    -------
    xarray.Dataset
        ``points`` (frame, point, axis) float64 with NaN for gaps (a point with any empty
        coordinate is missing as a whole, as in C3D), ``residuals`` (0, NaN for gaps),
        ``camera_masks`` (0) and an empty ``analogs``; ``frame`` from the Frame# column,
        ``time`` from the Time column; POINT:RATE and POINT:UNITS attributes.

    Raises
    ------
    C3DError
        For a header that disagrees with the table (NumMarkers, NumFrames), ragged rows,
        missing columns or a cell that is not a number, naming the line.
    """
    errors = check_policy(errors)
    lines = read_lines(path)
    header = _header(lines, path)
    n_markers, n_frames = _integer(header, "NumMarkers", path), _integer(header, "NumFrames", path)
    labels = _labels(lines, n_markers, path)
    rows, where = _rows(lines, 2 + 3 * n_markers, path)
    if len(rows) != n_frames:
        raise C3DError(f"{path}: line 3: NumFrames={n_frames} but the table has {len(rows)} rows")
    columns = ["Frame#", "Time", *(f"{label} {axis}" for label in labels for axis in "XYZ")]
    table = numbers(rows, where, columns, path)
    frames, time = table[:, 0], table[:, 1]
    if not np.isfinite(table[:, :2]).all() or (frames != np.round(frames)).any():
        line = where[int(np.flatnonzero(~np.isfinite(table[:, :2]).all(1) | (frames != np.round(frames)))[0])]
        raise C3DError(f"{path}: line {line}: Frame# must be a whole number and Time a number")
    if (np.diff(time) <= 0).any():
        line = where[int(np.flatnonzero(np.diff(time) <= 0)[0]) + 1]
        raise C3DError(f"{path}: line {line}: the Time column does not increase")
    rate = _rate(header, time, path, errors)
    first = int(frames[0]) if n_frames else 1
    if (np.diff(frames) != 1).any():
        report(errors, f"{path}: the Frame# column does not count up by one; frames renumbered {first}..")
    points = table[:, 2:].reshape(n_frames, n_markers, 3)
    file_units = header["Units"].strip()
    target = file_units if units is None else units
    if units is not None and file_units not in METRES:
        raise C3DError(
            f"{path}: line 3: Units {file_units!r} is not one of {', '.join(METRES)}: cannot convert to {units}"
        )
    if rotation is not None or units is not None:
        points = opensim_to_lab(
            points,
            np.eye(3) if rotation is None else rotation_matrix(rotation),
            length_scale(file_units, target),
        )
    return _dataset(points, first, time, labels, rate, target, path)


def _rate(header: dict[str, str], time: np.ndarray, path: str | os.PathLike[str], errors: ErrorPolicy) -> float:
    """DataRate, or the Time column's rate where they disagree (repaired per ``errors``)."""
    try:
        stated = float(header["DataRate"])
    except ValueError:
        stated = np.nan
    if time.size < 2:
        if not stated > 0:
            raise C3DError(f"{path}: line 3: DataRate is {header['DataRate']!r}, not a rate")
        return stated
    measured = (time.size - 1) / float(time[-1] - time[0])  # the mean step: robust to rounded times
    if stated > 0 and abs(stated - measured) <= RATE_TOLERANCE * measured:
        return stated
    report(
        errors,
        f"{path}: line 3: DataRate {header['DataRate']} disagrees with the Time column ({measured:g} Hz); using {measured:g} Hz",
    )
    return measured


def _dataset(
    points: np.ndarray,
    first: int,
    time: np.ndarray,
    labels: list[str],
    rate: float,
    units: str,
    path: str | os.PathLike[str],
) -> xr.Dataset:
    n_frames, n_points = points.shape[:2]
    gap = np.isnan(points).any(axis=2)
    points = np.where(gap[:, :, None], np.nan, points)  # a point is missing as a whole (as in C3D)
    unit_attrs = {"units": units}
    ds = xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points, unit_attrs),
            "residuals": (("frame", "point"), np.where(gap, np.nan, 0.0).astype(np.float32), unit_attrs),
            "camera_masks": (("frame", "point"), np.zeros((n_frames, n_points), np.uint8)),
            "analogs": (("frame", "subsample", "channel"), np.zeros((n_frames, 1, 0), np.float32)),
        },
        coords={
            "frame": pd.RangeIndex(first, first + n_frames, name="frame"),
            "time": ("frame", time, TIME_COORD),
            "point": ("point", np.array(labels, dtype=str)),
            "axis": ("axis", np.array(["x", "y", "z"])),
            "channel": ("channel", np.array([], dtype="<U1")),
            "subsample": ("subsample", np.zeros(1, np.int64)),
            "point_type": ("point", np.array(["marker"] * n_points, dtype="<U6")),
            "point_units": ("point", np.array([units] * n_points, dtype=str)),
        },
        attrs={"POINT:RATE": rate, "POINT:UNITS": units},
    )
    ds.encoding["source"] = str(path)
    return ds
