"""The ``ds.c3d`` accessor: C3D operations on any Dataset of the shape of docs/data-model.md.

Surface layer; imports numpy, xarray, :mod:`c3dxr._model.layout` and :mod:`c3dxr.error` at import time (it is loaded with the backend), the analysis modules and :mod:`c3dxr.api` inside its methods.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from ._model.layout import attribute_strings, layout_records
from .error import C3DError, ErrorPolicy


@xr.register_dataset_accessor("c3d")
class C3DAccessor:
    """C3D operations on a Dataset: ``to_c3d``, ``parameter`` (in its stored shape), resampling
    (``analogs_at_point_rate``, ``points_at_analog_rate``, ``flat_analogs``), tables
    (``to_dataframe``), events and cycles (``events``, ``between``, ``around``, ``gait_cycles``,
    ``normalize``, ``cycles``), gaps (``gaps``, ``valid_fraction``), force platforms
    (``platforms``), plots (``plot``, ``plot_cycles``, ``plot_forces``), the 3D viewer (``view``)
    and OpenSim files (``to_trc``, ``to_mot`` / ``to_sto``)."""

    def __init__(self, ds: xr.Dataset) -> None:
        self._ds = ds

    def to_c3d(
        self,
        target: str | os.PathLike[str] | Any,
        *,
        processor: str | None = None,
        storage: str | None = None,
        overwrite: bool = False,
        fsync: bool = True,
        storage_options: dict[str, Any] | None = None,
    ) -> None:
        """Write the Dataset as a C3D file: :func:`c3dxr.to_c3d`.

        Parameters
        ----------
        target
            A local path, a binary file object, an fsspec ``OpenFile`` or a URL.
        processor, storage, overwrite, fsync, storage_options
            As for :func:`c3dxr.to_c3d`.

        Raises
        ------
        C3DError
            When the Dataset cannot become C3D.
        FileExistsError
            When the target exists and ``overwrite`` is false.
        """
        from .api import to_c3d

        to_c3d(
            self._ds,
            target,
            processor=processor,
            storage=storage,
            overwrite=overwrite,
            fsync=fsync,
            storage_options=storage_options,
        )

    def to_netcdf(self, path: str | os.PathLike[str], *, engine: str | None = None, format: str | None = None) -> None:
        """Write the Dataset as netCDF-4 through h5netcdf (a dependency of c3dxr).
        netCDF-3 (``engine="scipy"``) is checked first: what it cannot hold (a dimension of
        length 0) raises :class:`~c3dxr.C3DError` naming it and the engine to use, where
        xarray's scipy engine would write a file it cannot read back.

        Parameters
        ----------
        path
            The file to write.
        engine, format
            As for :meth:`xarray.Dataset.to_netcdf`; ``engine`` defaults to ``"h5netcdf"``.

        Raises
        ------
        C3DError
            netCDF-3 asked for, and something it cannot store.
        """
        from .api import to_netcdf

        to_netcdf(self._ds, path, engine=engine, format=format)

    def parameter(self, key: str) -> Any:
        """A parameter attribute in its C3D shape.

        Parameters
        ----------
        key
            ``"GROUP:NAME"``.

        Returns
        -------
        numpy.ndarray, str or list of str
            Numbers as an array of the stored dimensions (Fortran order, e.g. FORCE_PLATFORM:CORNERS
            as (3, 4, USED)); one string as a ``str``, an array of strings (EVENT_CONTEXT:LABELS,
            held by the attribute as lines of one ``str``) as a list.

        Raises
        ------
        KeyError
            When the Dataset has no such attribute.
        C3DError
            When the attribute holds more or fewer values than its stored dimensions need, or the
            ``c3d_parameters`` layout is malformed.
        """
        if key not in self._ds.attrs:
            raise KeyError(f"no parameter attribute {key!r}")
        value = self._ds.attrs[key]
        entry = next((r for r in self._layout() if r.get("attribute") == key), None)
        if isinstance(value, (str, list)):  # an array of strings (stored rank 2 or more) as a list
            return attribute_strings(value) if isinstance(value, list) or (entry and len(entry["dims"]) >= 2) else value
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
        from ._model.attributes import unique_labels  # the record layer, loaded only when needed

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

    def analogs_at_point_rate(
        self,
        how: str | Callable[..., Any] = "mean",
        *,
        antialias: bool = False,
        cutoff: float | None = None,
        taps: int | None = None,
        variable: str = "analogs",
    ) -> xr.DataArray:
        """Analog data at the point rate, (frame, channel): :func:`c3dxr.analysis.resample.analogs_at_point_rate`.

        Parameters
        ----------
        how
            ``"mean"``, ``"first"``, ``"last"``, ``"median"``, ``"min"``, ``"max"``, ``"sum"``,
            ``"std"``, ``"var"``, ``"prod"``, or a function ``f(array, axis=...)``.
        antialias, cutoff, taps
            Low-pass filter first, with this -6 dB point (Hz) and length.
        variable
            The variable with a ``subsample`` dimension.

        Returns
        -------
        xarray.DataArray
            The variable without ``subsample``.

        Raises
        ------
        ValueError
            When the variable has no ``subsample`` dimension or ``how`` is not a reducer.
        """
        from .analysis.resample import analogs_at_point_rate

        return analogs_at_point_rate(self._ds, how, antialias=antialias, cutoff=cutoff, taps=taps, variable=variable)

    def points_at_analog_rate(self, *, variable: str = "points", flat: bool = True) -> xr.DataArray:
        """Points interpolated onto the analog sample times: :func:`c3dxr.analysis.resample.points_at_analog_rate`.

        Parameters
        ----------
        variable
            The variable along ``frame`` to interpolate.
        flat
            (sample, point, axis) when true, else (frame, subsample, point, axis).

        Returns
        -------
        xarray.DataArray
            The interpolated variable; NaN across gaps and after the last frame.
        """
        from .analysis.resample import points_at_analog_rate

        return points_at_analog_rate(self._ds, variable=variable, flat=flat)

    def flat_analogs(self, variable: str = "analogs") -> xr.DataArray:
        """Analog data as one (sample, channel) series with ``sample_time``: :func:`c3dxr.analysis.resample.flat_analogs`.

        Back with :func:`c3dxr.analysis.resample.frame_analogs`.

        Parameters
        ----------
        variable
            A variable along ``frame`` (and ``subsample``).

        Returns
        -------
        xarray.DataArray
            (sample, the variable's other dimensions).
        """
        from .analysis.resample import flat_analogs

        return flat_analogs(self._ds, variable)

    # -- tables (c3dxr.table) -------------------------------------------------------------

    def to_dataframe(self, variable: str = "points", *, form: str = "wide") -> Any:
        """A variable as a pandas DataFrame indexed by time: :func:`c3dxr.analysis.table.to_dataframe`.

        Back with :func:`c3dxr.analysis.table.from_dataframe`.

        Parameters
        ----------
        variable
            A variable along ``frame``.
        form
            ``"wide"`` or ``"long"``.

        Returns
        -------
        pandas.DataFrame
            The table, its ``attrs`` carrying what the way back needs.

        Raises
        ------
        ValueError
            When ``form`` is neither or the variable has no ``frame`` dimension.
        """
        from .analysis.table import to_dataframe

        return to_dataframe(self._ds, variable, form=form)

    # -- events (c3dxr.event) -------------------------------------------------------------

    def events(self) -> Any:
        """The events as a table sorted by time: :func:`c3dxr.analysis.event.events`.

        Returns
        -------
        pandas.DataFrame
            ``label``, ``context``, ``time``, ``frame``, ``in_data``.
        """
        from .analysis.event import events

        return events(self._ds)

    def between(
        self, start: float | str, end: float | str, *, context: str | None = None, occurrence: int = 0
    ) -> xr.Dataset:
        """The frames from one event to another, both included: :func:`c3dxr.analysis.event.between`.

        Parameters
        ----------
        start, end
            Times in seconds or event labels (``end``: the first such event after ``start``).
        context
            The context of labelled events, e.g. ``"Left"``.
        occurrence
            Which event labelled ``start``, 0 for the first.

        Returns
        -------
        xarray.Dataset
            The Dataset restricted to those frames.

        Raises
        ------
        KeyError
            When no event matches a label.
        """
        from .analysis.event import between

        return between(self._ds, start, end, context=context, occurrence=occurrence)

    def around(
        self,
        at: float | str,
        *,
        before: float = 0.0,
        after: float = 0.0,
        context: str | None = None,
        occurrence: int = 0,
    ) -> xr.Dataset:
        """The frames from ``before`` seconds before an event to ``after`` seconds after it:
        :func:`c3dxr.analysis.event.around`.

        Parameters
        ----------
        at
            A time in seconds or an event label.
        before, after
            Seconds to keep on either side.
        context, occurrence
            Which labelled event (see :meth:`between`).

        Returns
        -------
        xarray.Dataset
            The Dataset from ``before`` seconds before the event to ``after`` seconds after it.

        Raises
        ------
        KeyError
            When no event matches the label.
        """
        from .analysis.event import around

        return around(self._ds, at, before=before, after=after, context=context, occurrence=occurrence)

    def gait_cycles(self, *, context: str | None = None, strike: str = "Foot Strike", off: str = "Foot Off") -> Any:
        """Foot strike to next foot strike of each side, as a DataFrame: :func:`c3dxr.analysis.event.gait_cycles`.

        Parameters
        ----------
        context
            Only this context (side), e.g. ``"Left"``; every context when None.
        strike, off
            The labels of foot strikes and foot offs in this file.

        Returns
        -------
        pandas.DataFrame
            A row per cycle: ``context``, ``cycle``, ``start_time``, ``end_time``,
            ``start_frame``, ``end_frame``, ``off_time``, ``stance`` (%).
        """
        from .analysis.event import gait_cycles

        return gait_cycles(self._ds, context=context, strike=strike, off=off)

    def normalize(
        self,
        start: float | str,
        end: float | str,
        *,
        samples: int = 101,
        context: str | None = None,
        analog: str = "mean",
    ) -> xr.Dataset:
        """The data from ``start`` to ``end`` on 0–100 %: points by linear interpolation, analog
        data averaged over each step or interpolated: :func:`c3dxr.analysis.event.normalize`.

        Parameters
        ----------
        start, end
            Times in seconds or event labels.
        samples
            Points from 0 to 100 %.
        context
            The context of labelled events.
        analog
            ``"mean"`` (averaged over each output step) or ``"interpolate"``.

        Returns
        -------
        xarray.Dataset
            Along ``percent`` in place of ``frame`` (and ``subsample``).

        Raises
        ------
        ValueError, KeyError
            For fewer than 2 ``samples``, or a label no event has.
        """
        from .analysis.event import normalize

        return normalize(self._ds, start, end, samples=samples, context=context, analog=analog)

    def cycles(
        self,
        *,
        context: str | None = None,
        samples: int = 101,
        strike: str = "Foot Strike",
        off: str = "Foot Off",
        analog: str = "mean",
    ) -> xr.Dataset:
        """Every gait cycle time-normalised and stacked along ``cycle``: :func:`c3dxr.analysis.event.cycles`.

        Parameters
        ----------
        context
            Only this context's cycles; every context when None.
        samples
            Points from 0 to 100 % per cycle.
        strike, off
            The labels of foot strikes and foot offs in this file.
        analog
            As for :meth:`normalize`.

        Returns
        -------
        xarray.Dataset
            Dimensions ``cycle`` and ``percent``, with ``cycle_context``, ``cycle_start_time``,
            ``cycle_end_time`` and ``stance``.

        Raises
        ------
        KeyError
            When no context has two ``strike`` events.
        """
        from .analysis.event import cycles

        return cycles(self._ds, context=context, samples=samples, strike=strike, off=off, analog=analog)

    # -- gaps (c3dxr.gap) -----------------------------------------------------------------

    def gaps(self, variable: str = "points", *, min_length: int = 1) -> Any:
        """The missing segments of each point as a DataFrame: :func:`c3dxr.analysis.gap.gaps`.

        Parameters
        ----------
        variable
            A variable of dimensions (frame, point, axis) or (frame, point).
        min_length
            Runs shorter than this many frames are left out.

        Returns
        -------
        pandas.DataFrame
            ``point``, ``start_frame``, ``end_frame``, ``length``, ``start_time``,
            ``end_time``, ``edge``.
        """
        from .analysis.gap import gaps

        return gaps(self._ds, variable, min_length=min_length)

    def valid_fraction(self, variable: str = "points") -> xr.DataArray:
        """The fraction of frames in which each point is present: :func:`c3dxr.analysis.gap.valid_fraction`.

        Parameters
        ----------
        variable
            A variable of dimensions (frame, point, axis) or (frame, point).

        Returns
        -------
        xarray.DataArray
            (point) from 0 to 1.
        """
        from .analysis.gap import valid_fraction

        return valid_fraction(self._ds, variable)

    # -- force platforms (c3dxr.forceplate) -----------------------------------------------

    def platforms(
        self,
        *,
        threshold: float = 10.0,
        baseline: bool = True,
        loaded_force: float = 50.0,
        cop_correction: bool = True,
        errors: ErrorPolicy = "warn",
    ) -> xr.Dataset:
        """Force, moment, centre of pressure and free moment of each force plate in the lab frame:
        :func:`c3dxr.analysis.forceplate.forces`.

        Parameters
        ----------
        threshold
            The normal force (N) below which the centre of pressure and free moment are NaN.
        baseline
            Subtract the mean over the FORCE_PLATFORM:ZERO frames first.
        loaded_force
            The force (N) from which a plate counts as loaded over the ZERO frames: its baseline
            is then skipped, with a warning.
        cop_correction
            Apply a Kistler FPCOPPOLY correction where there is one.
        errors
            The quirk policy: ``"raise"``, ``"warn"`` or ``"ignore"``.

        Returns
        -------
        xarray.Dataset
            ``force``, ``moment``, ``moment_lab_origin``, ``centre_of_pressure``,
            ``free_moment``: (frame, subsample, platform, axis).

        Raises
        ------
        C3DError
            When there are no ``analogs`` or a plate's parameters cannot be used.
        """
        from .analysis.forceplate import forces

        return forces(
            self._ds,
            threshold=threshold,
            baseline=baseline,
            loaded_force=loaded_force,
            cop_correction=cop_correction,
            errors=errors,
        )

    # -- looking at the trial (c3dxr.view) ------------------------------------------------

    def plot(
        self,
        names: str | Sequence[str],
        *,
        axes: str | Sequence[str] = ("x", "y", "z"),
        events: bool = True,
        ax: Any = None,
    ) -> Any:
        """Points' coordinates or channels against time, the events as vertical lines.

        Parameters
        ----------
        names : str or sequence of str
            Point or channel labels, all in one unit (markers in mm and angles in deg do not mix).
        axes : str or sequence of str
            The coordinates drawn of each point (ignored for channels).
        events : bool
            Draw the trial's events.
        ax : matplotlib.axes.Axes, optional
            Where to draw; a new figure by default.

        Returns
        -------
        matplotlib.axes.Axes
            The Axes drawn into (:func:`c3dxr.view.plot.curves`).

        Raises
        ------
        KeyError
            A name that is neither a point nor a channel.
        ValueError
            Names in different units.
        ImportError
            Without matplotlib (``pip install "c3dxr[plot]"``).
        """
        from .view.plot import curves

        return curves(self._ds, names, axes=axes, events=events, ax=ax)

    def plot_cycles(self, name: str, *, axis: str = "z", samples: int = 101, ax: Any = None) -> Any:
        """A point's coordinate or a channel over the gait cycles on 0-100 %, mean ± SD per side.

        Parameters
        ----------
        name : str
            A point or channel label.
        axis : str
            The coordinate drawn of a point (ignored for a channel).
        samples : int
            Samples of the normalised cycle (101: one per 1 %).
        ax : matplotlib.axes.Axes, optional
            Where to draw; a new figure by default.

        Returns
        -------
        matplotlib.axes.Axes
            The Axes drawn into (:func:`c3dxr.view.plot.cycles`).

        Raises
        ------
        KeyError
            ``name`` is unknown, or the foot strikes make no cycle (two per side make one).
        ImportError
            Without matplotlib (``pip install "c3dxr[plot]"``).
        """
        from .view.plot import cycles

        return cycles(self._ds, name, axis=axis, samples=samples, ax=ax)

    def plot_forces(self, *, events: bool = True, threshold: float | None = None) -> Any:
        """Each force plate's Fx, Fy, Fz (N, lab axes) against time, one Axes per plate.

        Parameters
        ----------
        events : bool
            Draw the trial's events.
        threshold : float, optional
            As for :func:`c3dxr.analysis.forceplate.forces` (its default when None); it moves only
            the centre of pressure, which is not drawn.

        Returns
        -------
        numpy.ndarray
            The Axes of a new figure, one per plate (:func:`c3dxr.view.plot.forces`).

        Raises
        ------
        ValueError
            The trial has no supported force plate.
        ImportError
            Without matplotlib (``pip install "c3dxr[plot]"``).
        """
        from .view.plot import forces

        return forces(self._ds, events=events, threshold=threshold)

    def view(
        self,
        *,
        links: Sequence[tuple[str, str]] | None = None,
        up: str = "z",
        title: str | None = None,
        resolution: float | None = None,
        height: int = 600,
    ) -> Any:
        """The trial in the interactive 3D viewer: markers, links, plates and forces over a time slider.

        Parameters
        ----------
        links : sequence of (str, str), optional
            Point labels joined by a line; by default the ``viewer_links`` attribute ("LASI-RASI").
        up : {"z", "y"}
            The vertical lab axis.
        title : str, optional
            The page's title.
        resolution : float, optional
            The coordinates' grid step in the page, in their units (default: the largest axis
            range over 16 000).
        height : int
            Pixels of the inline view in a notebook.

        Returns
        -------
        c3dxr.view.viewer.Viewer
            Shown inline by Jupyter; ``.save("trial.html")`` writes a standalone page
            (:func:`c3dxr.view.viewer.view`).

        Raises
        ------
        C3DError
            The trial has no ``points`` of the (frame, point, axis) shape.
        KeyError
            A link names a point the trial lacks.
        ImportError
            Without plotly (``pip install "c3dxr[viewer]"``).
        """
        from .view.viewer import view

        return view(self._ds, links=links, up=up, title=title, resolution=resolution, height=height)

    # -- filters (c3dxr.analysis.filter) -------------------------------------------------

    def lowpass(
        self,
        cutoff: float,
        *,
        variable: str = "points",
        channels: str | Sequence[str] | None = None,
        order: int = 2,
        zero_lag: bool = True,
        correct: bool = True,
        min_length: int | None = None,
        errors: ErrorPolicy = "warn",
    ) -> xr.Dataset:
        """A low-pass Butterworth filter, zero lag, each valid segment on its own.

        Parameters
        ----------
        cutoff : float
            The cutoff in Hz: the two passes' gain there is 1/√2 with ``correct=True``.
        variable : str
            ``"points"`` (at POINT:RATE) or ``"analogs"`` (at ANALOG:RATE, the flat series).
        channels : str or sequence of str, optional
            The analog channels to filter, by label (default: all).
        order : int
            The order of one pass.
        zero_lag : bool
            Forward and backward (default), or forward only.
        correct : bool
            Design each pass at the cutoff corrected for two passes.
        min_length : int, optional
            The shortest segment filtered; shorter ones become NaN and are reported.
        errors : {"raise", "warn", "ignore"}
            What to do about segments too short to filter.

        Returns
        -------
        xarray.Dataset
            A copy with ``variable`` filtered: see :func:`c3dxr.analysis.filter.filter_dataset`.
        """
        return self._filter(cutoff, "lowpass", variable, channels, order, zero_lag, correct, min_length, errors)

    def highpass(
        self,
        cutoff: float,
        *,
        variable: str = "points",
        channels: str | Sequence[str] | None = None,
        order: int = 2,
        zero_lag: bool = True,
        correct: bool = True,
        min_length: int | None = None,
        errors: ErrorPolicy = "warn",
    ) -> xr.Dataset:
        """A high-pass Butterworth filter, zero lag, each valid segment on its own.

        Parameters
        ----------
        cutoff : float
            The cutoff in Hz.
        variable, channels, order, zero_lag, correct, min_length, errors
            As for :meth:`lowpass`.

        Returns
        -------
        xarray.Dataset
            A copy with ``variable`` filtered: see :func:`c3dxr.analysis.filter.filter_dataset`.
        """
        return self._filter(cutoff, "highpass", variable, channels, order, zero_lag, correct, min_length, errors)

    def bandpass(
        self,
        band: tuple[float, float],
        *,
        variable: str = "analogs",
        channels: str | Sequence[str] | None = None,
        order: int = 2,
        zero_lag: bool = True,
        correct: bool = True,
        min_length: int | None = None,
        errors: ErrorPolicy = "warn",
    ) -> xr.Dataset:
        """A band-pass Butterworth filter, zero lag, each valid segment on its own.

        Parameters
        ----------
        band : (float, float)
            The band's edges ``(low, high)`` in Hz.
        variable : str
            ``"analogs"`` (the default: band-passing is for signals such as EMG) or ``"points"``.
        channels, order, zero_lag, correct, min_length, errors
            As for :meth:`lowpass`.

        Returns
        -------
        xarray.Dataset
            A copy with ``variable`` filtered: see :func:`c3dxr.analysis.filter.filter_dataset`.
        """
        return self._filter(band, "bandpass", variable, channels, order, zero_lag, correct, min_length, errors)

    def _filter(
        self,
        cutoff: float | tuple[float, float],
        btype: str,
        variable: str,
        channels: str | Sequence[str] | None,
        order: int,
        zero_lag: bool,
        correct: bool,
        min_length: int | None,
        errors: ErrorPolicy,
    ) -> xr.Dataset:
        """The Butterworth filter behind :meth:`lowpass`, :meth:`highpass` and :meth:`bandpass`."""
        from .analysis.filter import filter_dataset

        return filter_dataset(
            self._ds,
            cutoff,
            btype=btype,  # type: ignore[arg-type]
            variable=variable,
            channels=channels,
            order=order,
            zero_lag=zero_lag,
            correct=correct,
            min_length=min_length,
            errors=errors,
        )

    # -- gap filling (c3dxr.analysis.fill) ------------------------------------------------

    def fill_gaps(
        self,
        *,
        method: str = "linear",
        max_gap: int | None = 10,
        edges: bool = False,
        points: str | Sequence[str] | None = None,
        donor: str | Mapping[str, str] | None = None,
        cluster: Sequence[str] | None = None,
        errors: ErrorPolicy = "warn",
    ) -> xr.Dataset:
        """Fill the marker gaps of at most ``max_gap`` frames.

        Parameters
        ----------
        method : {"linear", "cubic", "pattern", "rigid"}
            Interpolation (a line, a cubic spline), a donor marker's motion, or a rigid cluster.
        max_gap : int or None
            The longest gap filled, in frames (None: all).
        edges : bool
            Also fill the gaps at the first or last frame.
        points : str or sequence of str, optional
            The points to fill (default: all; the cluster for ``"rigid"``).
        donor : str or mapping of str to str, optional
            The donor for ``"pattern"`` (one, or one per point).
        cluster : sequence of str, optional
            The markers of one rigid segment for ``"rigid"``.
        errors : {"raise", "warn", "ignore"}
            What to do about short gaps that could not be filled.

        Returns
        -------
        xarray.Dataset
            A copy with the gaps filled and ``points_filled`` marking them; see
            :func:`c3dxr.analysis.fill.fill_gaps` (and what :func:`c3dxr.to_c3d` writes).
        """
        from .analysis.fill import fill_gaps

        return fill_gaps(
            self._ds,
            method=method,  # type: ignore[arg-type]
            max_gap=max_gap,
            edges=edges,
            points=points,
            donor=donor,
            cluster=cluster,
            errors=errors,
        )

    # -- EMG (c3dxr.analysis.emg) ---------------------------------------------------------

    def emg_rectify(self, channels: str | Sequence[str]) -> xr.Dataset:
        """The chosen analog channels rectified (absolute value): :func:`c3dxr.analysis.emg.rectify`.

        Parameters
        ----------
        channels : str or sequence of str
            The EMG channels, by label.

        Returns
        -------
        xarray.Dataset
            A copy with those channels rectified.
        """
        from .analysis.emg import rectify

        return rectify(self._ds, channels)

    def emg_envelope(
        self,
        channels: str | Sequence[str],
        *,
        band: tuple[float, float] | None = (20.0, 450.0),
        cutoff: float = 6.0,
        order: int = 2,
        correct: bool = True,
        min_length: int | None = None,
        errors: ErrorPolicy = "warn",
    ) -> xr.Dataset:
        """The linear envelope of the chosen channels: band-pass, rectify, low-pass.

        Parameters
        ----------
        channels : str or sequence of str
            The EMG channels, by label.
        band : (float, float) or None
            The band-pass edges in Hz (None: no band-pass).
        cutoff : float
            The envelope's low-pass cutoff in Hz.
        order, correct, min_length, errors
            As :meth:`lowpass`.

        Returns
        -------
        xarray.Dataset
            A copy with the envelopes: :func:`c3dxr.analysis.emg.envelope`.
        """
        from .analysis.emg import envelope

        return envelope(
            self._ds,
            channels,
            band=band,
            cutoff=cutoff,
            order=order,
            correct=correct,
            min_length=min_length,
            errors=errors,
        )

    def emg_rms(self, channels: str | Sequence[str], *, window: float = 0.05) -> xr.Dataset:
        """The root mean square of the chosen channels in a centred window of ``window`` seconds.

        Parameters
        ----------
        channels : str or sequence of str
            The EMG channels, by label.
        window : float
            The window in seconds.

        Returns
        -------
        xarray.Dataset
            A copy with the moving RMS: :func:`c3dxr.analysis.emg.moving_rms`.
        """
        from .analysis.emg import moving_rms

        return moving_rms(self._ds, channels, window=window)

    def emg_normalize(
        self,
        channels: str | Sequence[str],
        *,
        reference: xr.Dataset | float | Mapping[str, float] | None = None,
        scale: float = 100.0,
    ) -> xr.Dataset:
        """The chosen channels as a percentage (``scale``) of a reference.

        Parameters
        ----------
        channels : str or sequence of str
            The EMG channels, by label.
        reference : xarray.Dataset, float, mapping or None
            None: each channel's maximum in this Dataset; a Dataset (an MVC trial processed
            the same way): its maxima; a number or a mapping channel → number.
        scale : float
            The reference's value in the result.

        Returns
        -------
        xarray.Dataset
            A copy with those channels normalised: :func:`c3dxr.analysis.emg.normalize`.
        """
        from .analysis.emg import normalize

        return normalize(self._ds, channels, reference=reference, scale=scale)

    # -- OpenSim (c3dxr.opensim) ----------------------------------------------------------

    def to_trc(
        self,
        path: str | os.PathLike[str],
        *,
        rotation: str | Any,
        units: str = "m",
        points: Sequence[str] | None = None,
        gaps: str = "blank",
        overwrite: bool = False,
    ) -> None:
        """Write the markers as an OpenSim TRC file (:func:`c3dxr.opensim.to_trc`).

        Parameters
        ----------
        path : str or os.PathLike
            The file written.
        rotation : {"z-up", "z-up-y-forward", "y-up"} or (3, 3) array
            Lab to OpenSim axes; required, never guessed.
        units : {"m", "cm", "mm"}
            The file's length unit.
        points : sequence of str, optional
            The labels written; by default the points of type "marker".
        gaps : {"blank", "nan"}
            How a missing coordinate is written.
        overwrite : bool
            Replace an existing file.

        Raises
        ------
        C3DError
            No points to write, an unknown unit or rotation, or a label with a tab or line break.
        FileExistsError
            ``path`` exists and ``overwrite`` is false.
        """
        from .opensim.trc import to_trc

        to_trc(self._ds, path, rotation=rotation, units=units, points=points, gaps=gaps, overwrite=overwrite)

    def to_mot(
        self,
        path: str | os.PathLike[str],
        *,
        rotation: str | Any,
        units: str = "m",
        rate: float | None = None,
        feet: Mapping[int, str] | None = None,
        threshold: float = 10.0,  # forceplate.DEFAULT_THRESHOLD: not imported, the backend loads this module
        baseline: bool = True,
        errors: ErrorPolicy = "warn",
        overwrite: bool = False,
    ) -> None:
        """Write the force plates' ground reaction forces as a MOT file for OpenSim's ExternalLoads.

        Parameters
        ----------
        path : str or os.PathLike
            The file written.
        rotation : {"z-up", "z-up-y-forward", "y-up"} or (3, 3) array
            Lab to OpenSim axes, as for :meth:`to_trc`; required.
        units : {"m", "cm", "mm"}
            Unit of the points of application and of the torques (N x unit).
        rate : float, optional
            Every analog sample by default; else a rate in Hz, resampled linearly.
        feet : mapping of int to str, optional
            Plate number to a foot's column prefix (``{1: "r", 2: "l"}``); by default a prefix per
            plate (``1_``, ``2_``).
        threshold : float
            Normal force (N) below which a plate has no centre of pressure.
        baseline : bool
            Subtract each load signal's mean over the ZERO frames first.
        errors : {"raise", "warn", "ignore"}
            What a plate that cannot be used does (:func:`c3dxr.analysis.forceplate.forces`).
        overwrite : bool
            Replace an existing file.

        Raises
        ------
        C3DError
            No supported plate, ``feet`` naming a plate the trial lacks, or two plates of one foot
            loaded together (:func:`c3dxr.opensim.grf_table`).
        FileExistsError
            ``path`` exists and ``overwrite`` is false.
        """
        from .opensim.sto import to_mot

        to_mot(
            self._ds,
            path,
            rotation=rotation,
            units=units,
            rate=rate,
            feet=feet,
            threshold=threshold,
            baseline=baseline,
            errors=errors,
            overwrite=overwrite,
        )

    to_sto = to_mot

    def _layout(self) -> list[dict[str, Any]]:
        return layout_records(self._ds.attrs)
