"""The ``ds.c3d`` accessor: C3D operations on any Dataset of the design.md §1 shape."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
import xarray as xr

from ._model.attributes import LAYOUT_ATTR, unique_labels
from .error import C3DError


@xr.register_dataset_accessor("c3d")
class C3DAccessor:
    """C3D operations on a Dataset: ``to_c3d``, ``parameter`` (in its stored shape), resampling
    (``analogs_at_point_rate``, ``points_at_analog_rate``, ``flat_analogs``), tables
    (``to_dataframe``), events and cycles (``events``, ``between``, ``around``, ``gait_cycles``,
    ``normalize``, ``cycles``), gaps (``gaps``, ``valid_fraction``) and force platforms
    (``platforms``)."""

    def __init__(self, ds: xr.Dataset) -> None:
        self._ds = ds

    def to_c3d(self, path: str | os.PathLike[str], **kwargs: Any) -> None:
        """Write the Dataset as a C3D file; the keywords are those of :func:`c3dxr.to_c3d`."""
        from .api import to_c3d

        to_c3d(self._ds, path, **kwargs)

    def to_netcdf(self, path: str | os.PathLike[str], *, engine: str | None = None, format: str | None = None) -> None:
        """Write the Dataset as netCDF-4 through h5netcdf (a dependency of c3dxr); netCDF3
        (``engine="scipy"``) raises :class:`~c3dxr.C3DError` naming the attribute it cannot
        hold and the engine to use, rather than scipy's ``KeyError``.

        Parameters
        ----------
        path
            The file to write.
        engine, format
            As for :meth:`xarray.Dataset.to_netcdf`; ``engine`` defaults to ``"h5netcdf"``.

        Raises
        ------
        C3DError
            netCDF3 asked for, and an attribute it cannot store.
        """
        from .api import to_netcdf

        to_netcdf(self._ds, path, engine=engine, format=format)

    def parameter(self, key: str) -> Any:
        """A parameter attribute in its C3D shape: numbers as an array of the stored dimensions
        (Fortran order, e.g. FORCE_PLATFORM:CORNERS as (3, 4, USED)), strings as stored."""
        if key not in self._ds.attrs:
            raise KeyError(f"no parameter attribute {key!r}")
        value = self._ds.attrs[key]
        if isinstance(value, (str, list)):
            return value
        entry = next((r for r in self._layout() if r.get("attribute") == key), None)
        dims = tuple(entry["dims"]) if entry else np.shape(value)
        array = np.asarray(value)
        if array.size != int(np.prod(dims, dtype=np.int64)):
            raise C3DError(f"{key} holds {array.size} values; its stored dimensions {dims} need more or fewer")
        return array.reshape(dims, order="F")

    def subject(self, name: str) -> xr.Dataset:
        """The points of one subject of a file whose labels carry subject prefixes
        (SUBJECTS:USES_PREFIXES, ``A22:LANK``), indexed by the bare labels (``LANK``); the
        stored labels stay in ``point_label``, so ``to_c3d`` writes them as they were.

        Parameters
        ----------
        name
            A value of the ``point_subject`` coordinate (a SUBJECTS:NAMES entry).

        Raises
        ------
        KeyError
            No such subject (the message lists the subjects there are).
        """
        ds = self._ds
        if "point_subject" not in ds.coords:
            raise KeyError("the Dataset has no point_subject coordinate: its labels carry no subject prefixes")
        subjects = ds["point_subject"].values
        chosen = np.flatnonzero(subjects == name)
        if chosen.size == 0:
            raise KeyError(f"no subject {name!r}; the subjects are {sorted(set(subjects.tolist()) - {''})}")
        part = ds.isel(point=chosen)
        if "point_label" not in part.coords:
            part = part.assign_coords(point_label=("point", part["point"].values))
        return part.assign_coords(point=("point", unique_labels(part["point_name"].values.tolist(), "point")))

    def point_type(self, kind: str, variable: str = "points") -> xr.DataArray:
        """The points of one ``point_type`` ("marker", "angle", "force", …) with that type's
        units as the ``units`` attribute (POINT:ANGLE_UNITS for angles, …), so that a plot
        through xarray labels angles ``deg`` rather than the markers' ``mm``.

        Parameters
        ----------
        kind
            A value of the ``point_type`` coordinate.
        variable
            ``"points"`` or ``"residuals"``.

        Raises
        ------
        KeyError
            No point of that type (the message lists the types the Dataset has).
        """
        ds = self._ds
        types = ds["point_type"].values if "point_type" in ds.coords else np.full(ds.sizes.get("point", 0), "marker")
        chosen = types == kind
        if not chosen.any():
            raise KeyError(f"no point of type {kind!r}; the types here are {sorted(set(types.tolist()))}")
        da = ds[variable].isel(point=np.flatnonzero(chosen))
        units = set(da["point_units"].values.tolist()) if "point_units" in da.coords else set()
        if len(units) == 1:
            da.attrs = {**da.attrs, "units": units.pop()}
        return da

    # -- resampling (c3dxr.resample) ------------------------------------------------------

    def analogs_at_point_rate(self, how: Any = "mean", **kwargs: Any) -> xr.DataArray:
        """Analog data at the point rate, (frame, channel): see :func:`c3dxr.resample.analogs_at_point_rate`
        (``how="mean" | "first" | …`` or a function; ``antialias=True`` low-pass filters first)."""
        from .analysis.resample import analogs_at_point_rate

        return analogs_at_point_rate(self._ds, how, **kwargs)

    def points_at_analog_rate(self, **kwargs: Any) -> xr.DataArray:
        """Points interpolated onto the analog sample times: see :func:`c3dxr.resample.points_at_analog_rate`."""
        from .analysis.resample import points_at_analog_rate

        return points_at_analog_rate(self._ds, **kwargs)

    def flat_analogs(self, variable: str = "analogs") -> xr.DataArray:
        """Analog data as one (sample, channel) series with ``sample_time``; back with
        :func:`c3dxr.resample.frame_analogs`."""
        from .analysis.resample import flat_analogs

        return flat_analogs(self._ds, variable)

    # -- tables (c3dxr.table) -------------------------------------------------------------

    def to_dataframe(self, variable: str = "points", *, form: str = "wide") -> Any:
        """A variable as a pandas DataFrame indexed by time, ``form="wide"`` or ``"long"``; back
        with :func:`c3dxr.table.from_dataframe`."""
        from .analysis.table import to_dataframe

        return to_dataframe(self._ds, variable, form=form)

    # -- events (c3dxr.event) -------------------------------------------------------------

    def events(self) -> Any:
        """The events as a DataFrame: label, context, time, frame, in_data."""
        from .analysis.event import events

        return events(self._ds)

    def between(self, start: float | str, end: float | str, **kwargs: Any) -> xr.Dataset:
        """The frames from one event (a time or a label, ``context=``) to another."""
        from .analysis.event import between

        return between(self._ds, start, end, **kwargs)

    def around(self, at: float | str, **kwargs: Any) -> xr.Dataset:
        """The frames from ``before`` seconds before an event to ``after`` seconds after it."""
        from .analysis.event import around

        return around(self._ds, at, **kwargs)

    def gait_cycles(self, **kwargs: Any) -> Any:
        """Foot strike to next foot strike of each side, as a DataFrame (``context=`` for one side)."""
        from .analysis.event import gait_cycles

        return gait_cycles(self._ds, **kwargs)

    def normalize(self, start: float | str, end: float | str, **kwargs: Any) -> xr.Dataset:
        """The data from ``start`` to ``end`` on 0–100 % (``samples=101``): points by linear
        interpolation, analog data averaged over each step (``analog="mean"``) or interpolated."""
        from .analysis.event import normalize

        return normalize(self._ds, start, end, **kwargs)

    def cycles(self, **kwargs: Any) -> xr.Dataset:
        """Every gait cycle time-normalised and stacked along ``cycle``."""
        from .analysis.event import cycles

        return cycles(self._ds, **kwargs)

    # -- gaps (c3dxr.gap) -----------------------------------------------------------------

    def gaps(self, **kwargs: Any) -> Any:
        """The missing segments of each point as a DataFrame: point, start_frame, end_frame, length, …"""
        from .analysis.gap import gaps

        return gaps(self._ds, **kwargs)

    def valid_fraction(self) -> xr.DataArray:
        """(point) the fraction of frames in which each point is present."""
        from .analysis.gap import valid_fraction

        return valid_fraction(self._ds)

    # -- force platforms (c3dxr.platform) -------------------------------------------------

    def platforms(self, **kwargs: Any) -> xr.Dataset:
        """Force, moment, centre of pressure and free moment of each force plate in the lab frame,
        (frame, subsample, platform, axis): see :func:`c3dxr.platform.forces` (``threshold=``,
        ``baseline=``, ``loaded_force=``, ``cop_correction=``, ``errors=``)."""
        from .analysis.forceplate import forces

        return forces(self._ds, **kwargs)

    def _layout(self) -> list[dict[str, Any]]:
        raw = self._ds.attrs.get(LAYOUT_ATTR)
        return json.loads(raw)["records"] if raw else []
