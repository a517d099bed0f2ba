"""Gap filling of marker trajectories: interpolation, and the fills that use other markers.

Layer: analysis; imports numpy, xarray, the errors module, :mod:`.gap` (which frames are
missing, and the runs of them) and :mod:`.optional` (scipy.interpolate, the ``analysis``
extra, for the interpolating methods).

A gap is a run of frames in which a point is missing (:func:`c3dxr.analysis.gap.missing`).
Only gaps of at most ``max_gap`` frames are filled, and a gap touching the first or last frame
only when ``edges=True``.  The methods:

- ``"linear"``: a straight line between the valid frames on either side (at an edge, the line
  through the two nearest valid frames, extrapolated).
- ``"cubic"``: the not-a-knot cubic spline through every valid frame of the point
  (``scipy.interpolate.CubicSpline``; extrapolated at an edge).
- ``"pattern"``: the motion of a ``donor`` marker, offset so as to meet the point at both ends
  of the gap: ``point(t) = donor(t) + offset(t)``, the offset going linearly from its value in
  the frame before the gap to its value in the frame after it (constant at an edge).  The donor
  must be present throughout the gap and in those frames.
- ``"rigid"``: from the other markers of a rigid ``cluster`` (three or more present throughout
  the gap and in the frames on either side): in each gap frame the rotation and translation
  that best carry the cluster from a reference frame onto that frame (least squares, the
  Kabsch method by singular value decomposition) carry the point's reference position along.
  The references are the frames before and after the gap, the two estimates blended linearly
  as the pattern fill's offsets are (one reference at an edge).  Exact for a rigid cluster.

Filled samples are marked in the boolean ``points_filled`` (frame, point) variable (kept and
extended by later fills), and their ``residuals`` and ``camera_masks`` are set to 0: written by
:func:`c3dxr.to_c3d` they are valid points whose residual byte is 0, which the format reserves
for points that were interpolated or otherwise computed rather than measured (docs/format.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
import xarray as xr

from ..error import C3DError, ErrorPolicy, check_policy, report
from .gap import missing, runs
from .optional import scipy_module

Method = Literal["linear", "cubic", "pattern", "rigid"]
METHODS: tuple[str, ...] = ("linear", "cubic", "pattern", "rigid")
FILLED = "points_filled"
#: Fewest other cluster markers a rigid-body fill uses.
RIGID_MARKERS = 3
#: How many unfilled gaps a report names before it counts the rest.
NAMED = 5


def fill_gaps(
    ds: xr.Dataset,
    *,
    method: Method = "linear",
    max_gap: int | None = 10,
    edges: bool = False,
    points: str | Sequence[str] | None = None,
    donor: str | Mapping[str, str] | None = None,
    cluster: Sequence[str] | None = None,
    errors: ErrorPolicy = "warn",
) -> xr.Dataset:
    """Fill the gaps of the points (see the module docstring for the methods).

    Parameters
    ----------
    ds : xarray.Dataset
        A Dataset with ``points`` (frame, point, axis), one trial or an ``open_trials`` stack
        (each trial filled on its own); numpy or dask (computed trial by trial, lazily).
    method : {"linear", "cubic", "pattern", "rigid"}
        How to fill.
    max_gap : int or None
        The longest gap filled, in frames; None fills every gap.
    edges : bool
        Also fill gaps that touch the first or last frame.
    points : str or sequence of str, optional
        The points to fill (default: every point; for ``"rigid"``, the cluster's markers).
    donor : str or mapping of str to str
        For ``"pattern"``: the donor marker of every point filled, or a mapping point → donor.
    cluster : sequence of str
        For ``"rigid"``: the markers of one rigid segment (four or more, so that each can be
        filled from three others).
    errors : {"raise", "warn", "ignore"}
        For gaps that could not be filled although short enough (a donor or cluster missing
        in them, too few valid frames for the interpolation): raise :class:`c3dxr.C3DError`,
        warn with a :class:`c3dxr.C3DWarning` naming them (default), or neither.

    Returns
    -------
    xarray.Dataset
        A copy with the gaps filled in ``points``, ``points_filled`` marking the filled
        samples, and ``residuals`` and ``camera_masks`` 0 there.

    Raises
    ------
    ValueError
        An unknown method, a negative ``max_gap``, a method's missing ``donor`` or ``cluster``.
    KeyError
        A point, donor or cluster marker that is not in the Dataset.
    c3dxr.C3DError
        Unfilled gaps under ``errors="raise"``.
    ImportError
        scipy is not installed (``pip install "c3dxr[analysis]"``), for ``"linear"`` and ``"cubic"``.
    """
    errors = check_policy(errors)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {method!r}")
    if max_gap is not None and (int(max_gap) != max_gap or max_gap < 0):
        raise ValueError(f"max_gap must be a whole number of frames (or None), not {max_gap!r}")
    if "points" not in ds:
        raise KeyError("no variable 'points' in the Dataset")
    check_points(ds)
    labels = [str(p) for p in ds["point"].values.tolist()] if "point" in ds.coords else []
    position = {label: k for k, label in enumerate(labels)}

    def index(label: str, role: str) -> int:
        if label not in position:
            raise KeyError(f"no point {label!r} ({role}); the points are {labels}")
        return position[label]

    if method == "rigid":
        if cluster is None or len(cluster) < RIGID_MARKERS + 1:
            raise ValueError(
                f"a rigid-body fill needs a cluster of {RIGID_MARKERS + 1} or more markers, not {cluster!r}"
            )
        members = [index(m, "cluster marker") for m in cluster]
        targets = members if points is None else [index(p, "point to fill") for p in _as_list(points)]
        donors: dict[int, int] = {}
    else:
        members = []
        targets = list(range(len(labels))) if points is None else [index(p, "point to fill") for p in _as_list(points)]
        donors = {}
        if method == "pattern":
            if donor is None:
                raise ValueError("a pattern fill needs donor= (a marker, or a mapping point -> donor)")
            for t in targets:
                name = donor if isinstance(donor, str) else donor.get(labels[t])
                if name is not None and name != labels[t]:
                    donors[t] = index(name, "donor")
            targets = sorted(donors)
    if method in ("linear", "cubic"):
        scipy_module("interpolate")  # the ImportError naming the extra before any work

    plan = _Plan(method, None if max_gap is None else int(max_gap), edges, targets, donors, members, labels, errors)
    da = ds["points"]
    if da.chunks is not None:
        da = da.chunk({"frame": -1, "point": -1, "axis": -1})
    filled, mask = xr.apply_ufunc(
        plan.apply,
        da,
        input_core_dims=[["frame", "point", "axis"]],
        output_core_dims=[["frame", "point", "axis"], ["frame", "point"]],
        dask="parallelized",
        output_dtypes=[np.result_type(da.dtype, np.float32), np.bool_],
        keep_attrs=True,
    )
    if FILLED in ds:
        mask = mask | ds[FILLED].astype(bool)
    mask = mask.transpose(*[d for d in da.dims if d != "axis"])
    mask.attrs = {"long_name": "the point was filled (not measured) in this frame", "method": method}
    out = ds.assign({"points": filled.transpose(*da.dims), FILLED: mask})
    for name in ("residuals", "camera_masks"):
        if name in ds:
            out[name] = ds[name].where(~mask, ds[name].dtype.type(0)).astype(ds[name].dtype)
    return out


def _as_list(points: str | Sequence[str]) -> list[str]:
    return [points] if isinstance(points, str) else list(points)


class _Plan:
    """What to fill and how; :meth:`apply` does it on (…, frame, point, axis) arrays."""

    def __init__(
        self,
        method: str,
        max_gap: int | None,
        edges: bool,
        targets: list[int],
        donors: dict[int, int],
        members: list[int],
        labels: list[str],
        errors: ErrorPolicy,
    ) -> None:
        self.method, self.max_gap, self.edges = method, max_gap, edges
        self.targets, self.donors, self.members = targets, donors, members
        self.labels, self.errors = labels, errors

    def apply(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fill each (frame, point, axis) block of ``values``; the filled values and the mask."""
        dtype = np.result_type(values.dtype, np.float32)
        out = np.array(values, dtype=dtype)
        mask = np.zeros(values.shape[:-1], dtype=bool)
        unfilled: list[str] = []
        for lead in np.ndindex(*values.shape[:-3]):
            unfilled += self._fill_one(out[lead], mask[lead], trial=lead)
        if unfilled:
            more = f" and {len(unfilled) - NAMED} more" if len(unfilled) > NAMED else ""
            report(
                self.errors, f"{len(unfilled)} gap(s) not filled ({self.method}): {'; '.join(unfilled[:NAMED])}{more}"
            )
        return out, mask

    def _fill_one(self, xyz: np.ndarray, mask: np.ndarray, *, trial: tuple[int, ...]) -> list[str]:
        """Fill one trial's (frame, point, axis) in place; the reasons for the gaps left."""
        n_frames = xyz.shape[0]
        if n_frames == 0 or not self.targets:
            return []
        gone = missing(xr.Dataset({"points": (("frame", "point", "axis"), xyz)})).values  # (frame, point)
        series, start, stop = runs(gone.T)
        chosen = np.isin(series, self.targets)
        if self.max_gap is not None:
            chosen &= stop - start <= self.max_gap
        if not self.edges:
            chosen &= (start > 0) & (stop < n_frames)
        where = f" of trial {trial}" if trial else ""
        unfilled: list[str] = []
        splines: dict[int, object] = {}
        for p, s, e in zip(series[chosen].tolist(), start[chosen].tolist(), stop[chosen].tolist(), strict=True):
            if self.method in ("linear", "cubic"):
                if p not in splines:
                    splines[p] = self._spline(xyz[:, p], ~gone[:, p])
                fitted = splines[p]
                if fitted is None:
                    need = 2 if self.method == "linear" else 4
                    unfilled.append(f"{self.labels[p]}{where}: fewer than {need} valid frames")
                    continue
                values = fitted(np.arange(s, e, dtype=np.float64))  # type: ignore[operator]
                reason = None
            elif self.method == "pattern":
                values, reason = _pattern(xyz, gone, p, self.donors[p], s, e)
            else:
                values, reason = _rigid(xyz, gone, p, [m for m in self.members if m != p], s, e)
            if values is None:
                unfilled.append(f"{self.labels[p]}{where} frames {s}-{e - 1} (0-based): {reason}")
                continue
            xyz[s:e, p] = values
            mask[s:e, p] = True
        return unfilled

    def _spline(self, track: np.ndarray, valid: np.ndarray) -> object | None:
        interpolate = scipy_module("interpolate")
        frames = np.flatnonzero(valid).astype(np.float64)
        known = np.asarray(track[valid], dtype=np.float64)
        if self.method == "linear":
            if frames.size < 2:
                return None
            return interpolate.make_interp_spline(frames, known, k=1, axis=0)
        if frames.size < 4:
            return None
        return interpolate.CubicSpline(frames, known, axis=0, bc_type="not-a-knot")


def _anchors(n_frames: int, start: int, stop: int) -> tuple[int | None, int | None]:
    """The frames just before and just after a gap, None past an edge."""
    return (start - 1 if start > 0 else None), (stop if stop < n_frames else None)


def _blend(start: int, stop: int, before: np.ndarray | None, after: np.ndarray | None) -> np.ndarray:
    """(gap frame, 3) a linear blend from ``before`` (at frame start - 1) to ``after`` (at
    frame stop), per frame of the gap; either alone when the other is None.  Each of
    ``before``, ``after`` is (3,) or (gap frame, 3)."""
    if before is None:
        return np.broadcast_to(after, (stop - start, 3))  # type: ignore[arg-type]
    if after is None:
        return np.broadcast_to(before, (stop - start, 3))
    w = (np.arange(start, stop) - (start - 1)) / (stop - (start - 1))
    return (1 - w)[:, None] * before + w[:, None] * after


def _pattern(
    xyz: np.ndarray, gone: np.ndarray, target: int, donor: int, start: int, stop: int
) -> tuple[np.ndarray | None, str]:
    before, after = _anchors(xyz.shape[0], start, stop)
    frames = [f for f in (before, after) if f is not None]
    if not frames:
        return None, "the point has no valid frame"
    if gone[start:stop, donor].any() or any(gone[f, donor] for f in frames):
        return None, "the donor is missing in the gap or next to it"
    offset = [None if f is None else xyz[f, target].astype(np.float64) - xyz[f, donor] for f in (before, after)]
    return xyz[start:stop, donor] + _blend(start, stop, offset[0], offset[1]), ""


def _rigid(
    xyz: np.ndarray, gone: np.ndarray, target: int, others: list[int], start: int, stop: int
) -> tuple[np.ndarray | None, str]:
    before, after = _anchors(xyz.shape[0], start, stop)
    frames = [f for f in (before, after) if f is not None]
    if not frames:
        return None, "the point has no valid frame"
    span = slice(min(start, *frames), max(stop, *(f + 1 for f in frames)))  # the gap and its references
    usable = [m for m in others if not gone[span, m].any()]
    if len(usable) < RIGID_MARKERS:
        return None, f"{len(usable)} cluster markers present throughout (need {RIGID_MARKERS})"
    current = xyz[start:stop][:, usable].astype(np.float64)  # (gap frame, marker, 3)
    estimates: list[np.ndarray | None] = []
    for f in (before, after):
        if f is None:
            estimates.append(None)
            continue
        reference = xyz[f, usable].astype(np.float64)
        rotation, translation = _kabsch(reference, current)
        estimates.append(np.einsum("kij,j->ki", rotation, xyz[f, target].astype(np.float64)) + translation)
    return _blend(start, stop, estimates[0], estimates[1]), ""


def _kabsch(reference: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the rotation R (k, 3, 3) and translation t (k, 3) minimising
    ``|R · reference + t - current[k]|²`` over the markers (reference (m, 3), current (k, m, 3))."""
    ref_centre = reference.mean(axis=0)
    cur_centre = current.mean(axis=1)
    cross = np.einsum("mi,kmj->kij", reference - ref_centre, current - cur_centre[:, None, :])
    u, _, vt = np.linalg.svd(cross)
    sign = np.sign(np.linalg.det(np.einsum("kji,klj->kil", vt, u)))  # det(V Uᵀ): -1 for a reflection
    sign[sign == 0] = 1.0
    fix = np.ones((cross.shape[0], 3))
    fix[:, 2] = sign
    rotation = np.einsum("kji,kj,klj->kil", vt, fix, u)  # V · diag(1, 1, d) · Uᵀ
    translation = cur_centre - np.einsum("kij,j->ki", rotation, ref_centre)
    return rotation, translation


def check_points(ds: xr.Dataset) -> None:
    """Check that ``ds.points`` is (…, frame, point, axis) with 3 axes.

    Parameters
    ----------
    ds : xarray.Dataset
        A Dataset with ``points``.

    Raises
    ------
    c3dxr.C3DError
        ``points`` lacks one of those dimensions, or its axis is not of length 3.
    """
    da = ds["points"]
    if not {"frame", "point", "axis"} <= set(da.dims) or da.sizes["axis"] != 3:
        raise C3DError(f"points has dimensions {dict(da.sizes)}; a fill needs frame, point and 3 axes")
