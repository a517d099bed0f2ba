"""Force platforms: ground reaction force, moment, centre of pressure and free moment in the lab.

:func:`forces` turns the FORCE_PLATFORM group and the analog channels of a Dataset into one
Dataset with a ``platform`` dimension, at the analog rate (docs/format.md §7.4).

Layout.  Every variable is ``(frame, subsample, platform, axis)`` (``free_moment`` too: a lab
vector), the dims of ``analogs`` with ``channel`` replaced by ``platform`` and ``axis``: the
result shares the Dataset's ``frame`` / ``time`` / ``subsample`` coordinates, so it slices,
aligns and merges with it, and ``.mean("subsample")`` brings it to the point rate as it does for
the analog data.  ``platform`` holds the 1-based FORCE_PLATFORM column numbers (plate 3 is 3
even when an unsupported plate before it is left out).

Conventions.

- Lengths (CORNERS, ORIGIN, COP) are in POINT:UNITS; forces are taken to be newtons and moments
  newton x POINT:UNITS (the ``units`` attributes say so).  The analog values are used as the
  Dataset has them (physical units, ANALOG:UNITS not interpreted).
- Plate axes from the corners c1..c4 (lab coordinates, quadrants +x+y, -x+y, -x-y, +x-y):
  x = c1 - c2, z = x cross (c1 - c4), y = z cross x, normalised; ``rotation`` (plate -> lab, the
  plate axes as columns) and ``centre`` = mean of the corners, the centre of the working surface.
- CHANNEL entries are 1-based positions along the Dataset's ``channel`` dimension, which is in
  file (ANALOG:LABELS) order for a Dataset read from a file.
- ORIGIN, in plate coordinates.  Types 2 and 4: the vector from the transducer origin to the
  surface centre, oz < 0 when the transducer lies below the surface; a vector stored with
  oz > 0 (the old AMTI sign) is negated as a whole, as Visual3D and ezc3d do.  Type 3 (Kistler):
  (a, b, az0), sensor offsets and the depth of the sensor plane; a and b are distances and are
  used as stored, az0 is made negative when stored positive (see :func:`plate_origin`; ezc3d
  negates a and b as well there).  Type 1: only oz is defined and nothing uses it (the COP is
  given on the surface).
- Types: 1 (Fx Fy Fz COPx COPy Tz), 2 (Fx Fy Fz Mx My Mz about the transducer origin), 3 (the
  eight Kistler signals fx12 fx34 fy14 fy23 fz1..fz4), 4 (six raw signals times CAL_MATRIX, then
  as type 2).  Other types (5, 6, 7, 11, 12, 21, ...) are left out with a C3DWarning (``errors``).
  CAL_MATRIX (r, c, plate) in Fortran order: output_r = sum_c CAL[r, c] x signal_c; a type-4
  plate without one uses the identity, with a warning.
- ZERO = [first, last] counts the file's frames from 1: with ``baseline=True`` the mean of
  every force / moment signal over those frames (all subsamples) is subtracted before anything
  else.  first = 0 means 1; [0, 0], last < first (Vicon's [1, 0]) or no ZERO parameter mean no
  baseline.  The baseline is a property of the recording: :func:`c3dxr.open_dataset` gives the
  ZERO frames' channel means (read when first used) as the ``channel_baseline`` coordinate (its ``frames``
  attribute: the frame numbers they span), so any selection of frames gives the same forces
  (``to_c3d`` writes ZERO to point at the same frames).  A Dataset without that coordinate
  (built by hand) takes ZERO over its own frames, counted from the first it holds.  A plate
  already loaded over the baseline frames (``loaded_force``) keeps its signals as they are.
  Type 1's COP signals are positions, not loads: they are never shifted.
- ``moment`` is about the centre of the plate surface, in lab axes; ``moment_lab_origin`` the
  same wrench's moment about the lab origin (``moment + centre x force``: plates add up).
- ``centre_of_pressure`` lies on the surface, NaN where the normal force (plate z) is below
  ``threshold`` in magnitude or zero; ``free_moment`` (the couple about the plate normal at the
  COP, as a lab vector along that normal; its signed size Tz is
  ``(free_moment * rotation.sel(plate_axis="z")).sum("axis")``) is NaN there too.  Type 1's
  moment is ``(COP - centre) x F + T``, as for the other types.  Type 3 plates with a Kistler
  FORCE_PLATFORM:FPCOPPOLY (12 coefficients per plate) get its COP correction when
  ``cop_correction`` is true, as ezc3d applies it: Kistler's polynomial is in millimetres, so
  the COP is converted from POINT:UNITS (mm, cm or m; taken as mm otherwise) and back.

Analysis layer; imports numpy, xarray, :mod:`c3dxr._model.layout` (the strings of a text attribute) and :mod:`c3dxr.error`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from .._model.layout import attribute_strings
from ..error import C3DError, ErrorPolicy, check_policy, report

GROUP = "FORCE_PLATFORM"
SIGNALS = {1: 6, 2: 6, 3: 8, 4: 6}  # supported TYPE -> rows of CHANNEL it reads
LOADS = {1: (0, 1, 2, 5), 2: tuple(range(6)), 3: tuple(range(8)), 4: tuple(range(6))}  # baselined signals
DEFAULT_THRESHOLD = 10.0  # N: below it the centre of pressure is NaN
LOADED_FORCE = 50.0  # N: a ZERO baseline with a larger force means someone stood on the plate
MILLIMETRES = {"mm": 1.0, "cm": 10.0, "m": 1000.0}  # POINT:UNITS -> mm, for FPCOPPOLY
AXES = ("x", "y", "z")
VECTOR_DIMS = ("frame", "subsample", "platform", "axis")
VARIABLES = {  # name -> (long_name, units with {length} = POINT:UNITS)
    "force": ("force", "N"),
    "moment": ("moment about the centre of the plate surface", "N{length}"),
    "moment_lab_origin": ("moment about the lab origin", "N{length}"),
    "centre_of_pressure": ("centre of pressure, on the plate surface", "{length}"),
    "free_moment": ("free moment: the couple about the plate normal at the centre of pressure", "N{length}"),
}


@dataclass(frozen=True)
class Plate:
    """One supported plate's parameters, as used.

    Attributes
    ----------
    number
        Its 1-based FORCE_PLATFORM column.
    kind
        Its TYPE, 1-4.
    corners
        (3, 4) lab coordinates, corner k in column k.
    origin
        (3,) plate coordinates, after the sign convention of :func:`plate_origin`.
    channels
        0-based positions along the Dataset's ``channel`` dimension of the signals it reads.
    cal_matrix
        (6, 6) for type 4, else None.
    cop_poly
        (12,) Kistler FPCOPPOLY coefficients for type 3, or None.
    """

    number: int  # 1-based FORCE_PLATFORM column
    kind: int  # TYPE
    corners: np.ndarray  # (3, 4) lab coordinates, corner k in column k
    origin: np.ndarray  # (3,) plate coordinates, after the sign convention
    channels: np.ndarray  # (SIGNALS[kind],) 0-based positions along `channel`
    cal_matrix: np.ndarray | None  # (6, 6) for type 4
    cop_poly: np.ndarray | None  # (12,) Kistler FPCOPPOLY for type 3

    @property
    def centre(self) -> np.ndarray:
        return self.corners.mean(axis=1)

    @property
    def rotation(self) -> np.ndarray:
        return plate_rotation(self.corners)


# -- public ---------------------------------------------------------------------------------


def forces(
    ds: xr.Dataset,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    baseline: bool = True,
    loaded_force: float = LOADED_FORCE,
    cop_correction: bool = True,
    errors: ErrorPolicy = "warn",
) -> xr.Dataset:
    """Force, moment, centre of pressure and free moment of every supported plate, in the lab.

    The conventions (axes, ORIGIN signs, types, ZERO, thresholds) are in the module docstring.

    Parameters
    ----------
    ds
        A Dataset with ``analogs`` (frame, subsample, channel) and the FORCE_PLATFORM parameters
        as ``GROUP:NAME`` attributes.
    threshold
        The normal force (N, magnitude) below which the centre of pressure and the free moment
        are NaN.
    baseline
        Subtract each load signal's mean over the ZERO frames first.
    loaded_force
        N, magnitude: when the force a baseline would remove reaches it, the plate was loaded
        over the ZERO frames (a static trial, a calibration), so its baseline is skipped with a
        warning giving that force; the ``baselined`` coordinate says which plates had one.
    cop_correction
        Apply a Kistler FPCOPPOLY correction to type-3 plates that have one.
    errors
        What happens to a repairable quirk, as for :func:`c3dxr.open_dataset` (``"raise"``,
        ``"warn"`` with a :class:`~c3dxr.C3DWarning`, or ``"ignore"``): an unsupported TYPE, a
        CHANNEL naming channels the Dataset lacks, degenerate CORNERS or a bad CAL_MATRIX leave
        that plate out (the others are computed), a missing CAL_MATRIX gives the identity, a
        ZERO range outside the data or a loaded one removes no baseline.

    Returns
    -------
    xarray.Dataset
        ``force``, ``moment`` (about the surface centre), ``moment_lab_origin``,
        ``centre_of_pressure`` and ``free_moment``, each (frame, subsample, platform, axis)
        float64 in lab coordinates, with the plates' ``type``, ``corners``, ``centre``, ``origin``
        (plate coordinates, as used) and ``rotation`` (plate to lab) as coordinates.  A Dataset
        without plates gives ``platform`` of size 0.

    Raises
    ------
    C3DError
        When there is no ``analogs`` (frame, subsample, channel), when parameters no plate can use
        (too few CORNERS, ...), or a quirk under ``errors="raise"``.
    """
    errors = check_policy(errors)
    if "analogs" not in ds or ds["analogs"].dims != ("frame", "subsample", "channel"):
        raise C3DError("forces needs an `analogs` variable (frame, subsample, channel)")
    plates = read_plates(ds, errors)
    analogs = ds["analogs"]
    recorded = recorded_baseline(ds) if baseline else None
    first_last = baseline_frames(ds, errors) if baseline and recorded is None else None
    frames: tuple[int, int] | None = recorded[1] if recorded is not None else None
    if first_last is not None:  # frame numbers of the Dataset's positions first..last
        frames = (int(ds["frame"].values[first_last[0] - 1]), int(ds["frame"].values[first_last[1] - 1]))
    shape = (analogs.sizes["frame"], analogs.sizes["subsample"], len(plates), 3)
    out = {name: np.full(shape, np.nan) for name in VARIABLES}
    length = _length_unit(ds)
    baselined = np.zeros(len(plates), dtype=bool)
    for i, plate in enumerate(plates):
        signals = analogs.isel(channel=xr.DataArray(plate.channels, dims="signal")).values.astype(np.float64)
        means = None
        if recorded is not None:
            means = recorded[0][plate.channels]
        elif first_last is not None:
            means = signals[first_last[0] - 1 : first_last[1]].mean(axis=(0, 1))
        if means is not None and frames is not None and _unloaded(plate, means, frames, loaded_force, errors):
            signals = remove_baseline(signals, means, LOADS[plate.kind])
            baselined[i] = True
        wrench = lab_wrench(plate, signals.reshape(-1, signals.shape[-1]), threshold, cop_correction, length)
        for name, value in wrench.items():
            out[name][:, :, i] = value.reshape(shape[0], shape[1], 3)
    return _dataset(ds, plates, out, length, threshold, frames, baselined)


# -- parameters -----------------------------------------------------------------------------


def read_plates(ds: xr.Dataset, errors: ErrorPolicy = "warn") -> list[Plate]:
    """The supported plates of the FORCE_PLATFORM parameters.

    Parameters
    ----------
    ds
        The Dataset.
    errors
        The policy for unsupported types and other repairable quirks (see :func:`forces`).

    Returns
    -------
    list of Plate
        In FORCE_PLATFORM order, unsupported types left out (and reported).

    Raises
    ------
    C3DError
        As :func:`forces`.
    """
    used = _used(ds, errors)
    if used == 0:
        return []
    kinds = _per_plate(ds, "TYPE", (), used).astype(np.int64)
    corners = _per_plate(ds, "CORNERS", (3, 4), used)
    origins = _per_plate(ds, "ORIGIN", (3,), used)
    channels = _channel_table(ds, used)
    plates = []
    for p in range(used):
        kind = int(kinds[p])
        if kind not in SIGNALS:
            report(errors, f"{GROUP}:TYPE of plate {p + 1} is {kind}; only types 1-4 are supported: plate left out")
            continue
        try:  # a plate that cannot be used loses only itself
            plate_rotation(corners[:, :, p])
            plates.append(
                Plate(
                    number=p + 1,
                    kind=kind,
                    corners=corners[:, :, p],
                    origin=plate_origin(kind, origins[:, p]),
                    channels=_plate_channels(ds, channels, p, kind),
                    cal_matrix=_cal_matrix(ds, p, used, errors) if kind == 4 else None,
                    cop_poly=_cop_poly(ds, p) if kind == 3 else None,
                )
            )
        except C3DError as error:
            if errors == "raise":
                raise
            report(errors, f"{error}: plate {p + 1} left out")
    return plates


def plate_origin(kind: int, stored: np.ndarray) -> np.ndarray:
    """ORIGIN as used (plate coordinates), from its stored value.

    Types 2 and 4: the whole vector negated when oz > 0 (the old AMTI sign: then it points from
    the surface to the transducer).  Type 3: (a, b, az0) with az0 made negative (the sensor plane
    lies below the surface); a and b are kept as stored, since the Kistler formulas place sensor 1
    at (+a, +b) whatever sign the writer gave the depth.  Type 1: (0, 0, -|oz|), unused.

    Parameters
    ----------
    kind
        The plate's TYPE.
    stored
        Its three ORIGIN values.

    Returns
    -------
    numpy.ndarray
        (3,) float64.
    """
    o = np.asarray(stored, np.float64)
    if kind == 1:
        return np.array([0.0, 0.0, -abs(o[2])])
    if kind == 3:
        return np.array([o[0], o[1], -abs(o[2])])
    return -o if o[2] > 0 else o.copy()


def plate_rotation(corners: np.ndarray) -> np.ndarray:
    """The plate to lab rotation from the plate's corners.

    Parameters
    ----------
    corners
        (3, 4): the lab coordinates of corners c1-c4 as columns (docs/format.md §7.4).

    Returns
    -------
    numpy.ndarray
        (3, 3), the plate's unit x, y and z axes as columns.

    Raises
    ------
    C3DError
        When the corners do not span a plane.
    """
    c1, c2, _, c4 = np.asarray(corners, np.float64).T
    x = c1 - c2
    z = np.cross(x, c1 - c4)
    y = np.cross(z, x)
    axes = np.stack([x, y, z], axis=1)
    norms = np.linalg.norm(axes, axis=0)
    if not np.all(norms > 0):
        raise C3DError(f"{GROUP}:CORNERS {corners.T.tolist()} do not span a plane")
    return axes / norms


def baseline_frames(ds: xr.Dataset, errors: ErrorPolicy = "warn") -> tuple[int, int] | None:
    """The ZERO range as 1-based positions along ``frame``, or None for no baseline.

    Parameters
    ----------
    ds
        The Dataset.
    errors
        The policy for a range reaching beyond the frames the Dataset holds (cut to them, or no
        baseline when it starts after them).

    Returns
    -------
    tuple of int, or None
        (first, last); None without ZERO, for [0, 0], and when last < first (Vicon's [1, 0]).

    Raises
    ------
    C3DError
        When ZERO holds fewer than two values, or a quirk under ``errors="raise"``.
    """
    key = f"{GROUP}:ZERO"
    if key not in ds.attrs:
        return None
    zero = np.ravel(np.asarray(ds.attrs[key], np.int64))
    if zero.size < 2:
        raise C3DError(f"{key} holds {zero.size} values; it needs two (first and last frame)")
    first, last = max(int(zero[0]), 1), int(zero[1])
    if last < first:  # [0, 0] and Vicon's [1, 0]: no baseline
        return None
    n = ds.sizes["frame"]
    if first > n:
        report(errors, f"{key} = {zero[:2].tolist()} starts after the {n} frames held: no baseline removed")
        return None
    if last > n:
        report(errors, f"{key} = {zero[:2].tolist()} ends after the {n} frames held: baseline over frames {first}-{n}")
        last = n
    return first, last


def _used(ds: xr.Dataset, errors: ErrorPolicy) -> int:
    key = f"{GROUP}:USED"
    if key in ds.attrs:
        return int(np.ravel(ds.attrs[key])[0])
    if f"{GROUP}:TYPE" not in ds.attrs:
        return 0
    used = int(np.size(ds.attrs[f"{GROUP}:TYPE"]))
    report(errors, f"no {key}: {used} plates, one per {GROUP}:TYPE entry")
    return used


def _values(ds: xr.Dataset, name: str) -> np.ndarray:
    """A numeric parameter in its stored shape (a flat attribute of a hand-built Dataset as is)."""
    key = f"{GROUP}:{name}"
    if key not in ds.attrs:
        raise C3DError(f"no {key}: it is needed for the force platforms")
    value = ds.c3d.parameter(key)
    if isinstance(value, (str, list)):
        raise C3DError(f"{key} is text; it must be numeric")
    return np.asarray(value)


def _per_plate(ds: xr.Dataset, name: str, shape: tuple[int, ...], used: int) -> np.ndarray:
    """The first ``used`` plates' values of a parameter of stored shape (*shape, plates)."""
    flat = np.ravel(_values(ds, name), order="F")
    need = int(np.prod(shape, dtype=np.int64)) * used
    if flat.size < need:
        raise C3DError(f"{GROUP}:{name} holds {flat.size} values; {used} plates need {need}")
    return flat[:need].astype(np.float64).reshape((*shape, used), order="F")


def _channel_table(ds: xr.Dataset, used: int) -> np.ndarray:
    """CHANNEL as (rows, used): rows from its stored dimensions, else from its size."""
    value = _values(ds, "CHANNEL")
    rows = value.shape[0] if value.ndim >= 2 else value.size // used
    return _per_plate(ds, "CHANNEL", (rows,), used).astype(np.int64)


def _plate_channels(ds: xr.Dataset, table: np.ndarray, p: int, kind: int) -> np.ndarray:
    need, n = SIGNALS[kind], ds.sizes["channel"]
    if table.shape[0] < need:
        raise C3DError(f"{GROUP}:CHANNEL has {table.shape[0]} rows; plate {p + 1} (type {kind}) needs {need}")
    numbers = table[:need, p]
    bad = [int(k) for k in numbers if not 1 <= k <= n]
    if bad:
        raise C3DError(f"{GROUP}:CHANNEL of plate {p + 1} names channels {bad}; the Dataset has channels 1-{n}")
    return numbers - 1


def _cal_matrix(ds: xr.Dataset, p: int, used: int, errors: ErrorPolicy) -> np.ndarray:
    """Plate p's 6 x 6 CAL_MATRIX (the top-left block of an 8 x 8 one); identity when absent."""
    key = f"{GROUP}:CAL_MATRIX"
    blocks = _cal_blocks(np.asarray(ds.c3d.parameter(key)) if key in ds.attrs else np.zeros(0), used)
    if blocks.shape[2] <= p:
        report(errors, f"{key} has no matrix for plate {p + 1} (type 4): identity used")
        return np.eye(6)
    if blocks.shape[0] < 6 or blocks.shape[1] < 6:
        raise C3DError(f"{key} is {blocks.shape[0]} x {blocks.shape[1]} per plate; type 4 needs 6 x 6")
    return blocks[:6, :6, p].astype(np.float64)


def _cal_blocks(value: np.ndarray, used: int) -> np.ndarray:
    """CAL_MATRIX as (rows, columns, plates); a flat attribute (a hand-built Dataset) as square
    blocks of size / used values."""
    if value.ndim == 3 or value.size == 0:
        return value.reshape(value.shape if value.ndim == 3 else (0, 0, 0))
    side = int(round(np.sqrt(value.size / used)))
    if side * side * used != value.size:
        raise C3DError(f"CAL_MATRIX holds {value.size} values: not {used} square matrices")
    return value.reshape((side, side, used), order="F")


def _cop_poly(ds: xr.Dataset, p: int) -> np.ndarray | None:
    key = f"{GROUP}:FPCOPPOLY"
    if key not in ds.attrs:
        return None
    flat = np.ravel(np.asarray(ds.c3d.parameter(key), np.float64), order="F")
    return flat[12 * p : 12 * (p + 1)] if flat.size >= 12 * (p + 1) else None


def _units(template: str, length: str) -> str:
    """A variable's units: N, N x length or length; '' when it needs a length and POINT:UNITS is absent."""
    return template.format(length=length) if length or "{" not in template else ""


def _length_unit(ds: xr.Dataset) -> str:
    return (attribute_strings(ds.attrs.get("POINT:UNITS")) or [""])[0].strip()


# -- computation ----------------------------------------------------------------------------


def recorded_baseline(ds: xr.Dataset) -> tuple[np.ndarray, tuple[int, int]] | None:
    """The recording's baseline, read at open.

    Parameters
    ----------
    ds
        A Dataset; its ``channel_baseline`` coordinate holds each channel's mean over the
        file's ZERO frames.

    Returns
    -------
    tuple or None
        (means per channel, (first, last) frame numbers), or None for a Dataset without one
        (built by hand: then ZERO counts the Dataset's own frames, :func:`baseline_frames`) or
        whose FORCE_PLATFORM:ZERO was edited since (it no longer says the ``zero`` it was made
        from).
    """
    if "channel_baseline" not in ds.coords or ds["channel_baseline"].dims != ("channel",):
        return None
    attrs = ds["channel_baseline"].attrs
    frames, made_from = np.ravel(attrs.get("frames", [])), np.ravel(attrs.get("zero", []))
    zero = np.ravel(ds.attrs.get(f"{GROUP}:ZERO", []))
    if frames.size != 2 or zero.size < 2 or not np.array_equal(zero[:2], made_from):
        return None
    return np.asarray(ds["channel_baseline"].values, np.float64), (int(frames[0]), int(frames[1]))


def _unloaded(plate: Plate, means: np.ndarray, frames: tuple[int, int], limit: float, errors: ErrorPolicy) -> bool:
    """Whether the plate was unloaded over its baseline frames: the force of the mean signals
    (the load the baseline would remove) is below ``limit`` N; otherwise reported."""
    force = plate_wrench(plate, means[None, :])[0][0]
    size = float(np.linalg.norm(force))
    if size < limit:
        return True
    report(
        errors,
        f"{GROUP}:ZERO frames {frames[0]}-{frames[1]}: plate {plate.number} carries {size:.0f} N there (Fz {force[2]:.0f} N), "
        f"at least the {limit:g} N of a loaded plate: its baseline is not removed",
    )
    return False


def remove_baseline(signals: np.ndarray, means: np.ndarray, loads: tuple[int, ...]) -> np.ndarray:
    """Signals less their baseline means.

    Parameters
    ----------
    signals
        (frame, subsample, signal).
    means
        (signal): the baseline of each signal.
    loads
        The positions along ``signal`` to shift (a type-1 plate's COP signals are positions, not
        loads).

    Returns
    -------
    numpy.ndarray
        A new array of the shape of ``signals``.
    """
    out = signals.copy()
    loads_ = list(loads)
    out[..., loads_] -= means[loads_]
    return out


def plate_wrench(
    plate: Plate, signals: np.ndarray, cop_correction: bool = True, length: str = ""
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Force, moment, centre of pressure and free moment of one plate, in plate coordinates.

    The COP is computed wherever Fz is not zero (no threshold here).

    Parameters
    ----------
    plate
        The plate.
    signals
        (sample, signal): its channels, in the order of its type.
    cop_correction
        Apply the plate's Kistler FPCOPPOLY, when it has one.
    length
        POINT:UNITS, for the millimetres the Kistler polynomial is in.

    Returns
    -------
    tuple of numpy.ndarray
        Force, moment about the surface centre and COP relative to the centre, (sample, 3) each,
        and the free moment Tz, (sample,).
    """
    if plate.kind == 1:
        force = signals[:, :3]
        cop = np.stack([signals[:, 3], signals[:, 4], np.zeros(len(signals))], axis=1)
        tz = signals[:, 5]
        moment = np.cross(cop, force) + tz[:, None] * np.array([0.0, 0.0, 1.0])
        return force, moment, cop, tz
    if plate.kind == 3:
        force, moment = _kistler(signals, plate.origin)
    else:
        six = signals[:, :6] @ plate.cal_matrix.T if plate.cal_matrix is not None else signals[:, :6]
        force, moment = six[:, :3], six[:, 3:] + np.cross(six[:, :3], plate.origin)
    with np.errstate(divide="ignore", invalid="ignore"):
        fz = np.where(force[:, 2] == 0, np.nan, force[:, 2])
        cop = np.stack([-moment[:, 1] / fz, moment[:, 0] / fz, np.zeros(len(signals))], axis=1)
    if plate.cop_poly is not None and cop_correction:
        cop = _kistler_cop_correction(cop, plate.cop_poly, MILLIMETRES.get(length, 1.0))
    tz = moment[:, 2] - (cop[:, 0] * force[:, 1] - cop[:, 1] * force[:, 0])
    return force, moment, cop, tz


def _kistler(signals: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Type 3: force and moment about the surface centre from fx12 fx34 fy14 fy23 fz1 fz2 fz3 fz4."""
    fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = signals[:, :8].T
    a, b, az0 = origin
    force = np.stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4], axis=1)
    mx = b * (fz1 + fz2 - fz3 - fz4)
    my = a * (-fz1 + fz2 + fz3 - fz4)
    mz = b * (fx34 - fx12) + a * (fy14 - fy23)
    moment = np.stack([mx + az0 * force[:, 1], my - az0 * force[:, 0], mz], axis=1)
    return force, moment


def _kistler_cop_correction(cop: np.ndarray, poly: np.ndarray, mm: float) -> np.ndarray:
    """Kistler's COP correction: ax -= ((P1 ay^4 + P2 ay^2 + P3) ax^3 + (P4 ay^4 + P5 ay^2 + P6) ax),
    likewise ay with the y coefficients, on coordinates in millimetres."""
    x, y = cop[:, 0] * mm, cop[:, 1] * mm
    px, py = poly[:6], poly[6:]
    dx = (px[0] * y**4 + px[1] * y**2 + px[2]) * x**3 + (px[3] * y**4 + px[4] * y**2 + px[5]) * x
    dy = (py[0] * x**4 + py[1] * x**2 + py[2]) * y**3 + (py[3] * x**4 + py[4] * x**2 + py[5]) * y
    return np.stack([(x - dx) / mm, (y - dy) / mm, cop[:, 2]], axis=1)


def lab_wrench(
    plate: Plate, signals: np.ndarray, threshold: float, cop_correction: bool = True, length: str = ""
) -> dict[str, np.ndarray]:
    """One plate's output variables in the lab frame.

    Parameters
    ----------
    plate, signals, cop_correction, length
        As for :func:`plate_wrench`.
    threshold
        The normal force below which the COP and free moment are NaN.

    Returns
    -------
    dict of str to numpy.ndarray
        ``force``, ``moment``, ``moment_lab_origin``, ``centre_of_pressure`` and ``free_moment``,
        (sample, 3) each.
    """
    force, moment, cop, tz = plate_wrench(plate, signals, cop_correction, length)
    rotation, centre = plate.rotation, plate.centre
    loaded = np.abs(force[:, 2]) >= threshold
    loaded &= force[:, 2] != 0
    lab_force, lab_moment = force @ rotation.T, moment @ rotation.T
    return {
        "force": lab_force,
        "moment": lab_moment,
        "moment_lab_origin": lab_moment + np.cross(centre, lab_force),
        "centre_of_pressure": np.where(loaded[:, None], cop @ rotation.T + centre, np.nan),
        "free_moment": np.where(loaded[:, None], tz[:, None] * rotation[:, 2], np.nan),
    }


# -- output ---------------------------------------------------------------------------------


def _dataset(
    ds: xr.Dataset,
    plates: list[Plate],
    out: dict[str, np.ndarray],
    length: str,
    threshold: float,
    baseline_frames: tuple[int, int] | None,
    baselined: np.ndarray,
) -> xr.Dataset:
    numbers = [p.number for p in plates]
    plate_axes = np.stack([p.rotation for p in plates]) if plates else np.zeros((0, 3, 3))
    coords = {
        "frame": ds["frame"],
        "subsample": ds["subsample"],
        "platform": ("platform", np.array(numbers, np.int64)),
        "axis": ("axis", list(AXES)),
        "plate_axis": ("plate_axis", list(AXES)),
        "corner": ("corner", np.arange(1, 5)),
        "type": ("platform", np.array([p.kind for p in plates], np.int64)),
        "baselined": ("platform", baselined),
        "corners": (
            ("platform", "corner", "axis"),
            np.stack([p.corners.T for p in plates]) if plates else np.zeros((0, 4, 3)),
        ),
        "centre": (("platform", "axis"), np.stack([p.centre for p in plates]) if plates else np.zeros((0, 3))),
        "origin": (("platform", "plate_axis"), np.stack([p.origin for p in plates]) if plates else np.zeros((0, 3))),
        "rotation": (("platform", "axis", "plate_axis"), plate_axes),
    }
    if "time" in ds.coords:
        coords["time"] = ds["time"]
    variables = {
        name: xr.Variable(VECTOR_DIMS, out[name], {"long_name": text, "units": _units(unit, length)})
        for name, (text, unit) in VARIABLES.items()
    }
    attrs = {
        "cop_threshold": float(threshold),
        "baseline_frames": np.array(baseline_frames if baseline_frames else [], np.int64),
    }
    return xr.Dataset(variables, coords, attrs)
