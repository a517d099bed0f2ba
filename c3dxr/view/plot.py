"""Quick matplotlib plots of a trial: curves against time, normalised cycles, plate forces.

Surface layer (see :mod:`c3dxr.view`): imports xarray, numpy, :mod:`c3dxr.analysis`,
:mod:`c3dxr._model.layout` (the strings of a text attribute) and, inside
the functions, matplotlib (the ``plot`` extra).  Each function draws into the Axes it is given
(``ax=``) or into a new figure of matplotlib's default size, and returns what it drew into.

- :func:`curves`: markers' coordinates or analog channels against time, the events as vertical
  lines (colour by side, line style by label);
- :func:`cycles`: one variable over the gait cycles, normalised to 0-100 %, mean ± SD per side;
- :func:`forces`: each force plate's Fx, Fy, Fz (lab axes, newtons) against time.

Units come from the Dataset: POINT:UNITS for markers, POINT:ANGLE_UNITS (deg when absent) for
the labels of POINT:ANGLES, likewise FORCES, MOMENTS and POWERS; the ``units`` coordinate for
channels.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr

from .._model.layout import attribute_strings
from ..analysis.event import cycles as stacked_cycles
from ..analysis.event import events as event_table
from ..analysis.forceplate import forces as plate_forces
from ..analysis.resample import analog_rate, flat_analogs
from ..extras import require

SIDE_COLOURS = {"left": "tab:red", "right": "tab:green"}  # the usual gait-lab colours
OTHER_SIDE = "tab:gray"
LABEL_STYLES = {"foot strike": "-", "foot off": "--"}
OTHER_LABEL = ":"
#: point_type -> (POINT:<list>, units when the file gives none)
POINT_KINDS = {
    "angle": ("ANGLES", "deg"),
    "force": ("FORCES", "N"),
    "moment": ("MOMENTS", "Nmm"),
    "power": ("POWERS", "W"),
}


def _pyplot() -> Any:
    return require("plot", "c3dxr's plots", "matplotlib.pyplot")


def _strings(value: Any) -> list[str]:
    return [s.strip() for s in attribute_strings(value)]


def point_units(ds: xr.Dataset, label: str) -> str:
    """The units of one point: its ``point_units`` coordinate (read from POINT:ANGLE_UNITS and the
    like for the labels of POINT:ANGLES, FORCES, MOMENTS, POWERS), else POINT:UNITS; an angle,
    force, moment or power point whose file names no units gets deg, N, Nmm or W.

    Parameters
    ----------
    ds
        The trial.
    label
        A label along ``point``.

    Returns
    -------
    str
        The units, ``""`` when the Dataset gives none.
    """
    kind = str(ds["point_type"].sel(point=label).values) if "point_type" in ds.coords else "marker"
    for name, (list_name, _) in POINT_KINDS.items():  # a list the point_type coordinate did not take
        if label in _strings(ds.attrs.get(f"POINT:{list_name}")):
            kind = name
    if "point_units" in ds.coords:
        units = str(ds["point_units"].sel(point=label).values).strip()
        if units:
            return units
    if kind in POINT_KINDS:
        return POINT_KINDS[kind][1]
    lengths = _strings(ds.attrs.get("POINT:UNITS")) or _strings(ds["points"].attrs.get("units"))
    return lengths[0] if lengths else ""


def _channel_units(ds: xr.Dataset, label: str) -> str:
    if "units" in ds.coords and "channel" in ds["units"].dims:
        return str(ds["units"].sel(channel=label).values).strip()
    return ""


def _new_axes(ax: Any) -> Any:
    if ax is not None:
        return ax
    return _pyplot().subplots()[1]


def _series(ds: xr.Dataset, name: str, axes: Sequence[str]) -> list[tuple[str, np.ndarray, np.ndarray, str]]:
    """(legend label, time, values, units) for a point (one per axis) or a channel."""
    if "point" in ds.coords and name in ds["point"].values:
        coords = ds["points"].sel(point=name)
        time = np.asarray(ds["time"].values, np.float64)
        units = point_units(ds, name)
        return [(f"{name} {a}", time, np.asarray(coords.sel(axis=a).values), units) for a in axes]
    if "channel" in ds.coords and name in ds["channel"].values:
        flat = flat_analogs(ds).sel(channel=name)
        return [(name, np.asarray(flat["sample_time"].values), np.asarray(flat.values), _channel_units(ds, name))]
    raise KeyError(f"{name!r} is neither a point nor a channel of this Dataset")


def _event_style(label: str, context: str) -> tuple[str, str]:
    colour = SIDE_COLOURS.get(context.strip().lower(), OTHER_SIDE)
    return colour, LABEL_STYLES.get(label.strip().lower(), OTHER_LABEL)


def draw_events(ax: Any, ds: xr.Dataset) -> None:
    """The Dataset's events inside the Axes' time range as vertical lines, one legend entry
    per side and label.

    Parameters
    ----------
    ax
        A matplotlib Axes whose x axis is time in seconds on the ``time`` clock.
    ds
        The trial whose events are drawn.
    """
    table = event_table(ds)
    low, high = ax.get_xlim()
    shown: set[tuple[str, str]] = set()
    for row in table.itertuples():
        if not low <= row.time <= high:
            continue
        colour, style = _event_style(row.label, row.context)
        key = (row.context, row.label)
        name = f"{row.context} {row.label}".strip() or "event"
        ax.axvline(row.time, color=colour, linestyle=style, linewidth=1, label=None if key in shown else name)
        shown.add(key)
    ax.set_xlim(low, high)


def curves(
    ds: xr.Dataset,
    names: str | Sequence[str],
    *,
    axes: str | Sequence[str] = ("x", "y", "z"),
    events: bool = True,
    ax: Any = None,
) -> Any:
    """Markers' coordinates or analog channels against time, with the events.

    Parameters
    ----------
    ds
        The trial.
    names
        Point or channel labels (one or several; all in the same units).
    axes
        The coordinates drawn for points (``"z"``, or ``("x", "y", "z")``, the default).
    events
        Draw the events as vertical lines.
    ax
        The matplotlib Axes to draw into; a new figure when None.

    Returns
    -------
    matplotlib.axes.Axes
        The Axes drawn into.

    Raises
    ------
    KeyError
        A name that is neither a point nor a channel.
    ValueError
        Names in different units.
    ImportError
        matplotlib is not installed (the ``plot`` extra).
    """
    names = [names] if isinstance(names, str) else list(names)
    axes = [axes] if isinstance(axes, str) else list(axes)
    series = [s for name in names for s in _series(ds, name, axes)]
    units = sorted({s[3] for s in series})
    if len(units) > 1:
        raise ValueError(f"{names} are in different units ({', '.join(units)}): plot them on separate axes")
    ax = _new_axes(ax)
    for label, time, values, _ in series:
        ax.plot(time, values, label=label, linewidth=1.2)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{', '.join(names)} ({units[0]})" if units and units[0] else ", ".join(names))
    timed = [s for s in series if len(s[1])]  # a trial of 0 frames draws empty curves
    if timed:
        ax.set_xlim(min(float(s[1][0]) for s in timed), max(float(s[1][-1]) for s in timed))
    if events:
        draw_events(ax, ds)
    ax.legend(fontsize="small")
    return ax


def cycles(
    ds: xr.Dataset,
    name: str,
    *,
    axis: str = "z",
    samples: int = 101,
    ax: Any = None,
) -> Any:
    """One variable over every gait cycle on 0-100 %, mean ± SD (shaded) per side.

    Parameters
    ----------
    ds
        The trial, with foot strike events of at least one side (two per side make a cycle).
    name
        A point or channel label.
    axis
        The coordinate of a point that is drawn (ignored for a channel).
    samples
        Points of the normalised cycle (101: every 1 %).
    ax
        The matplotlib Axes to draw into; a new figure when None.

    Returns
    -------
    matplotlib.axes.Axes
        The Axes drawn into.

    Raises
    ------
    KeyError
        ``name`` is neither a point nor a channel, or the events make no cycle.
    ImportError
        matplotlib is not installed (the ``plot`` extra).
    """
    if "point" in ds.coords and name in ds["point"].values:
        variable, selection, units = "points", {"point": name, "axis": axis}, point_units(ds, name)
        title = f"{name} {axis}"
    elif "channel" in ds.coords and name in ds["channel"].values:
        variable, selection, units = "analogs", {"channel": name}, _channel_units(ds, name)
        title = name
    else:
        raise KeyError(f"{name!r} is neither a point nor a channel of this Dataset")
    one = ds.drop_vars([v for v in ds.data_vars if v != variable]).sel({k: [v] for k, v in selection.items()})
    stacked = stacked_cycles(one, samples=samples)
    values = stacked[variable].squeeze([k for k in selection if k in stacked[variable].dims], drop=True)
    percent = np.asarray(stacked["percent"].values)
    ax = _new_axes(ax)
    for side in dict.fromkeys(str(c) for c in stacked["cycle_context"].values):
        chosen = values.isel(cycle=np.flatnonzero(stacked["cycle_context"].values == side))
        mean = np.asarray(chosen.mean("cycle").values)
        sd = np.asarray(chosen.std("cycle").values) if chosen.sizes["cycle"] > 1 else np.zeros_like(mean)
        colour = SIDE_COLOURS.get(side.strip().lower(), OTHER_SIDE)
        n = chosen.sizes["cycle"]
        ax.plot(percent, mean, color=colour, label=f"{side or 'no side'} (n = {n})", linewidth=1.5)
        ax.fill_between(percent, mean - sd, mean + sd, color=colour, alpha=0.25, linewidth=0)
    ax.set_xlim(0, 100)
    ax.set_xlabel("gait cycle (%)")
    ax.set_ylabel(f"{title} ({units})" if units else title)
    ax.legend(fontsize="small", title="mean ± SD")
    return ax


def forces(ds: xr.Dataset, *, events: bool = True, threshold: float | None = None) -> Any:
    """Each force plate's Fx, Fy, Fz in lab axes (N) against time, one Axes per plate.

    Parameters
    ----------
    ds
        The trial, with a FORCE_PLATFORM group (:func:`c3dxr.analysis.forceplate.forces`).
    events
        Draw the events as vertical lines.
    threshold
        Passed to :func:`c3dxr.analysis.forceplate.forces` (its default when None); it only
        changes the centre of pressure, which is not drawn.

    Returns
    -------
    numpy.ndarray
        The Axes, one per plate, in a new figure.

    Raises
    ------
    ValueError
        The Dataset has no supported force plate.
    ImportError
        matplotlib is not installed (the ``plot`` extra).
    """
    plates = plate_forces(ds) if threshold is None else plate_forces(ds, threshold=threshold)
    n = plates.sizes["platform"]
    if n == 0:
        raise ValueError("the Dataset has no supported force plate (FORCE_PLATFORM types 1-4)")
    plt = _pyplot()
    fig, axes = plt.subplots(n, 1, sharex=True, squeeze=False, figsize=(6.4, 1.2 + 2.4 * n))
    n_sub = plates.sizes["subsample"]
    time = (np.asarray(ds["time"].values, np.float64)[:, None] + np.arange(n_sub) / analog_rate(ds)).reshape(-1)
    force = plates["force"].transpose("frame", "subsample", "platform", "axis").values.reshape(time.size, n, 3)
    for p, (ax, number) in enumerate(zip(axes[:, 0], plates["platform"].values, strict=True)):
        for a, axis in enumerate("xyz"):
            ax.plot(time, force[:, p, a], label=f"F{axis}", linewidth=1.2)
        ax.set_ylabel(f"plate {int(number)} force (N)")
        ax.set_xlim(float(time[0]), float(time[-1]))
        if events:
            draw_events(ax, ds)
        ax.legend(fontsize="small", loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return axes[:, 0]
