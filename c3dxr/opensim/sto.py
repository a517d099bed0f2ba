"""OpenSim MOT/STO tables: ground reaction forces for ExternalLoads written, any table read.

Surface layer: numpy, xarray and c3dxr's public API (:mod:`c3dxr.analysis.forceplate`,
:mod:`c3dxr.analysis.resample`, the errors), never ``c3dxr._records``.

A MOT/STO file is text: header lines (the table's name, ``key=value`` lines such as
``version=1``, ``nRows``, ``nColumns``, ``inDegrees``, ``DataType``), ``endheader``, a line of
column labels starting with ``time``, then one row per time, tab- or space-separated.
OpenSim's STOFileAdapter, Storage and the GUI read the layout :func:`to_sto` writes (version 1,
with nRows and nColumns).

Ground reaction forces (:func:`grf_table`) come from :func:`c3dxr.analysis.forceplate.forces`:
per plate (or per foot) nine columns named as in OpenSim's gait examples, ``P_ground_force_vx
vy vz`` (the force on the subject, N), ``P_ground_force_px py pz`` (its point of application,
the centre of pressure on the plate surface) and ``P_ground_torque_x y z`` (the free moment
about the plate normal at that point), where ``P`` is the plate number (``1_``, ``2_`` …) or
the foot's prefix (``r_``, ``l_``).  An ExternalForce reads them with force_identifier
``P_ground_force_v``, point_identifier ``P_ground_force_p`` and torque_identifier
``P_ground_torque_``, force and point expressed in ground.  Where the plate's normal force is
below the threshold (no centre of pressure) all nine columns are 0: OpenSim applies no load.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..analysis.forceplate import DEFAULT_THRESHOLD, forces
from ..analysis.resample import analog_rate, frame_times, interpolate
from ..error import C3DError, ErrorPolicy
from .text import formatted_rows, numbers, read_lines, write_text
from .transform import METRES, lab_to_opensim, length_scale, rotation_matrix

FORCE, POINT, TORQUE = "ground_force_v", "ground_force_p", "ground_torque_"
#: The nine columns of one plate or foot, after its prefix.
GRF_COLUMNS = tuple(f"{kind}{axis}" for kind in (FORCE, POINT, TORQUE) for axis in "xyz")
WRITTEN_KEYS = ("version", "nRows", "nColumns")  # computed by to_sto, never taken from attrs
TIME_COORD = {"units": "s", "long_name": "time"}


# -- ground reaction forces -------------------------------------------------------------------


def _resampled(values: np.ndarray, times: np.ndarray, rate: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The samples at ``rate`` (linear interpolation, NaN-aware) from the first sample's time;
    as they are when ``rate`` is None."""
    if rate is None or times.size == 0:
        return values, times
    if not rate > 0:
        raise ValueError(f"rate must be positive, not {rate!r}")
    count = int(np.floor((times[-1] - times[0]) * rate + 1e-9)) + 1
    new = times[0] + np.arange(count) / rate
    return interpolate(values, times, new), new


def _prefixes(plate_numbers: list[int], feet: Mapping[int, str] | None) -> dict[str, list[int]]:
    """Column prefix -> the positions along ``platform`` whose loads it holds."""
    if feet is None:
        return {f"{n}_": [i] for i, n in enumerate(plate_numbers)}
    unknown = sorted(set(feet) - set(plate_numbers))
    if unknown:
        raise C3DError(f"feet names plates {unknown}; the Dataset's supported plates are {plate_numbers}")
    out: dict[str, list[int]] = {}
    for plate, side in feet.items():
        out.setdefault(f"{side}_", []).append(plate_numbers.index(plate))
    return out


def grf_table(
    ds: xr.Dataset,
    *,
    rotation: str | Any,
    units: str = "m",
    rate: float | None = None,
    feet: Mapping[int, str] | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    baseline: bool = True,
    errors: ErrorPolicy = "warn",
) -> xr.Dataset:
    """The ground reaction forces of the force plates as an OpenSim table (dimension ``time``).

    Parameters
    ----------
    ds
        A Dataset of the C3D shape with FORCE_PLATFORM parameters and analog channels.
    rotation
        The lab -> OpenSim rotation, as for :func:`c3dxr.opensim.to_trc` (required).
    units
        Length unit of the points of application and of the torques (N x unit): "m" (OpenSim's),
        "mm" or "cm".
    rate
        None for every analog sample; a rate in Hz resamples linearly from the first sample
        (a centre of pressure next to a sample without one is dropped, not invented).
    feet
        None for a prefix per plate (``1_``, ``2_`` … the FORCE_PLATFORM numbers); else a map
        from plate number to a foot's prefix (``{1: "r", 2: "l"}``; plates left out are not
        written).  A foot may have several plates if they are never loaded at the same time.
    threshold, baseline, errors
        As for :func:`c3dxr.analysis.forceplate.forces`.

    Returns
    -------
    xarray.Dataset
        A variable per column (``1_ground_force_vx`` …), float64 along ``time`` (seconds on the
        clock of the Dataset's ``time``), with ``units`` attributes.

    Raises
    ------
    C3DError
        When the Dataset has no supported plate, ``feet`` names a plate it lacks, or two plates
        of one foot are loaded at the same time.
    """
    matrix = rotation_matrix(rotation)
    plates = forces(ds, threshold=threshold, baseline=baseline, errors=errors)
    plate_numbers = [int(n) for n in plates["platform"].values]
    if not plate_numbers:
        raise C3DError("the Dataset has no supported force plate (FORCE_PLATFORM:USED, TYPE 1-4)")
    length = str(plates["centre_of_pressure"].attrs.get("units", ""))
    if length not in METRES:
        raise C3DError(f"POINT:UNITS is {length!r}; the plates' lengths need mm, cm or m: set ds.attrs['POINT:UNITS']")
    scale = length_scale(length, units)
    sub = np.arange(ds.sizes["subsample"]) / analog_rate(ds)
    times = (frame_times(ds)[:, None] + sub[None, :]).reshape(-1)
    dims = ("frame", "subsample", "platform", "axis")
    flat = {
        name: plates[name].transpose(*dims).values.reshape(times.size, len(plate_numbers), 3)
        for name in plates.data_vars
    }
    wrench = np.concatenate(
        [
            lab_to_opensim(flat["force"], matrix),
            lab_to_opensim(flat["centre_of_pressure"], matrix, scale),
            lab_to_opensim(flat["free_moment"], matrix, scale),
        ],
        axis=-1,
    )  # (sample, platform, 9)
    wrench, times = _resampled(wrench, times, rate)
    loaded = ~np.isnan(wrench[..., 3:6]).any(axis=-1)  # (sample, platform): a centre of pressure
    wrench = np.where(loaded[..., None], wrench, 0.0)
    column_units = ["N"] * 3 + [units] * 3 + [f"N{units}"] * 3
    variables = {}
    for prefix, members in _prefixes(plate_numbers, feet).items():
        together = loaded[:, members].sum(axis=1) > 1
        if together.any():
            both = [plate_numbers[i] for i in members if loaded[int(np.argmax(together)), i]]
            at = times[int(np.argmax(together))]
            raise C3DError(
                f"plates {both} of foot {prefix[:-1]!r} are loaded together at {at:.4f} s; give each its own prefix"
            )
        values = wrench[:, members].sum(axis=1)
        for k, (column, unit) in enumerate(zip(GRF_COLUMNS, column_units, strict=True)):
            variables[f"{prefix}{column}"] = ("time", values[:, k], {"units": unit})
    return xr.Dataset(variables, coords={"time": ("time", times, TIME_COORD)}, attrs={"inDegrees": "no"})


def to_mot(
    ds: xr.Dataset,
    path: str | os.PathLike[str],
    *,
    rotation: str | Any,
    units: str = "m",
    rate: float | None = None,
    feet: Mapping[int, str] | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    baseline: bool = True,
    errors: ErrorPolicy = "warn",
    overwrite: bool = False,
) -> None:
    """Write the ground reaction forces as a MOT file for OpenSim's ExternalLoads.

    Parameters
    ----------
    ds, rotation, units, rate, feet, threshold, baseline, errors
        As for :func:`grf_table`, which makes the table written.
    path, overwrite
        As for :func:`to_sto`, which writes it.

    Raises
    ------
    C3DError
        As :func:`grf_table` does.
    FileExistsError
        When ``path`` exists and ``overwrite`` is false.
    """
    table = grf_table(
        ds,
        rotation=rotation,
        units=units,
        rate=rate,
        feet=feet,
        threshold=threshold,
        baseline=baseline,
        errors=errors,
    )
    to_sto(table, path, overwrite=overwrite)


# -- any table --------------------------------------------------------------------------------


def to_sto(
    table: xr.Dataset, path: str | os.PathLike[str], *, name: str | None = None, overwrite: bool = False
) -> None:
    """Write a Dataset of ``time`` series as an OpenSim MOT/STO file.

    Parameters
    ----------
    table
        A Dataset with a ``time`` coordinate; each data variable along ``time`` alone becomes a
        column.  Its scalar attributes become ``key=value`` header lines (``inDegrees``
        defaults to ``no``), and the lines of ``description`` (those without ``=``) free
        header lines, as :func:`open_sto` reads them.
    path
        The file to write.
    name
        The table's name, the first header line; by default ``table.attrs["name"]``, else the
        file's name.
    overwrite
        Replace an existing file.

    Raises
    ------
    C3DError
        For a variable with other dimensions, or a label with a tab, space or line break.
    FileExistsError
        When ``path`` exists and ``overwrite`` is false.
    """
    if "time" not in table.coords or table["time"].dims != ("time",):
        raise C3DError("an OpenSim table needs a `time` coordinate along a `time` dimension")
    other = [str(k) for k, v in table.data_vars.items() if v.dims != ("time",)]
    if other:
        raise C3DError(f"variables {other} are not along `time` alone; an STO column holds one number per time")
    labels = [str(k) for k in table.data_vars]
    bad = [label for label in labels if not label or any(c.isspace() for c in label)]
    if bad:
        raise C3DError(f"labels {bad} cannot be STO column labels (empty, or with white space)")
    meta = {"inDegrees": "no"}
    meta.update(
        {str(k): str(v) for k, v in table.attrs.items() if np.ndim(v) == 0 and k not in ("name", "description")}
    )
    values = np.column_stack(
        [np.asarray(table["time"].values, np.float64)] + [np.asarray(table[k].values, np.float64) for k in labels]
    )
    counts = {"version": "1", "nRows": str(values.shape[0]), "nColumns": str(values.shape[1])}
    lines = [name or str(table.attrs.get("name") or Path(path).name)]
    lines += [f"{k}={v}" for k, v in counts.items()]
    lines += [f"{k}={v}" for k, v in meta.items() if k not in WRITTEN_KEYS and "\n" not in v and "=" not in k]
    description = str(table.attrs.get("description", ""))
    lines += [line for line in description.splitlines() if line.strip() and "=" not in line]
    lines += ["endheader", "\t".join(["time", *labels])]
    lines += formatted_rows(values, float32=False, missing="nan")
    write_text(path, lines, overwrite=overwrite)


def _header(lines: list[str], path: str | os.PathLike[str]) -> tuple[int, dict[str, str], dict[str, int]]:
    """The line index of ``endheader``, the header's attributes and the lines of its keys."""
    end = next((i for i, line in enumerate(lines) if line.strip().lower() == "endheader"), None)
    if end is None:
        raise C3DError(f"{path}: no endheader line; not an OpenSim MOT/STO file")
    attrs: dict[str, str] = {}
    where: dict[str, int] = {}
    description = []
    for i, line in enumerate(lines[:end]):
        if "=" in line:
            key, value = (part.strip() for part in line.split("=", 1))
            attrs[key], where[key] = value, i + 1
        elif i == 0 and line.strip():
            attrs["name"] = line.strip()
        elif line.strip():
            description.append(line.strip())
    if description:
        attrs["description"] = "\n".join(description)
    return end, attrs, where


def _split(line: str) -> list[str]:
    """A line's cells: tab-separated (empty cells kept, but not after the last) when it has a
    tab, else separated by white space (OpenSim 3 wrote both)."""
    cells = [c.strip() for c in line.split("\t")] if "\t" in line else line.split()
    while cells and not cells[-1]:
        cells.pop()
    return cells


def _count(attrs: dict[str, str], key: str, actual: int, line: int | None, path: str | os.PathLike[str]) -> None:
    if key not in attrs:
        return
    try:
        stated = int(float(attrs[key]))
    except ValueError:
        raise C3DError(f"{path}: line {line}: {key}={attrs[key]!r} is not a count") from None
    if stated != actual:
        raise C3DError(f"{path}: line {line}: {key}={stated} but the table has {actual}")


def open_sto(path: str | os.PathLike[str]) -> xr.Dataset:
    """Read an OpenSim MOT/STO file (inverse kinematics, inverse dynamics, forces, any table).

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    xarray.Dataset
        A variable per column along ``time`` (float64 seconds, the ``time`` coordinate), or
        (time, axis) for ``DataType=Vec3`` files; the header's ``key=value`` lines (and
        ``name``, ``description``) as attributes.  ``ds.interp(time=trial.time)`` puts it on a
        C3D trial's frames.

    Raises
    ------
    C3DError
        Without ``endheader`` or a first column ``time``, for ragged rows, duplicate labels,
        cells that are not numbers, or nRows / nColumns that disagree with the table, naming
        the line.
    """
    lines = read_lines(path)
    end, attrs, where = _header(lines, path)
    body = [(i + 1, line) for i, line in enumerate(lines[end + 1 :], end + 1) if line.strip()]
    if not body:
        raise C3DError(f"{path}: no column labels after endheader (line {end + 1})")
    label_line, text = body[0]
    labels = _split(text)
    if labels[0].lower() != "time":
        raise C3DError(f"{path}: line {label_line}: the first column is {labels[0]!r}; OpenSim tables start with time")
    twice = sorted({label for label in labels if labels.count(label) > 1})
    if twice:
        raise C3DError(f"{path}: line {label_line}: labels {twice} appear more than once")
    rows, line_numbers = [], []
    for number, line in body[1:]:
        cells = _split(line)
        if len(cells) != len(labels):
            raise C3DError(
                f"{path}: line {number}: {len(cells)} cells for the {len(labels)} columns of line {label_line}"
            )
        rows.append(cells)
        line_numbers.append(number)
    _count(attrs, "nRows", len(rows), where.get("nRows"), path)
    _count(attrs, "nColumns", len(labels), where.get("nColumns"), path)
    kind = attrs.get("DataType", "double")
    if kind == "double":
        table = numbers(rows, line_numbers, labels, path)
        variables: dict[str, Any] = {label: ("time", table[:, j]) for j, label in enumerate(labels[1:], 1)}
    elif kind == "Vec3":
        width = 1 + 3 * (len(labels) - 1)
        split = [[row[0], *(part for cell in row[1:] for part in cell.split(","))] for row in rows]
        ragged = next((n for n, row in zip(line_numbers, split, strict=True) if len(row) != width), None)
        if ragged is not None:
            raise C3DError(f"{path}: line {ragged}: a Vec3 cell does not hold three numbers")
        columns = ["time", *(f"{label} {axis}" for label in labels[1:] for axis in "xyz")]
        table = numbers(split, line_numbers, columns, path)
        vectors = table[:, 1:].reshape(len(rows), len(labels) - 1, 3)
        variables = {label: (("time", "axis"), vectors[:, j]) for j, label in enumerate(labels[1:])}
    else:
        raise C3DError(f"{path}: line {where['DataType']}: DataType={kind} is not read (double and Vec3 are)")
    coords: dict[str, Any] = {"time": ("time", table[:, 0], TIME_COORD)}
    if kind == "Vec3":
        coords["axis"] = ("axis", np.array(["x", "y", "z"]))
    ds = xr.Dataset(variables, coords=coords, attrs=attrs)
    ds.encoding["source"] = str(path)
    return ds


open_mot = open_sto
