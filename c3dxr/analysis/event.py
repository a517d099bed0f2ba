"""Events: their table, the data between or around them, gait cycles, time-normalised cycles.

Events live in the Dataset along the ``event`` dimension (``event_time`` in seconds on the
``time`` clock, ``event_label``, ``event_context``).  An event at time ``t`` falls on frame
``round(t × POINT:RATE) + 1`` in the file's absolute frame numbers (Nexus / BTK convention,
docs/format.md §7.5; rounding half up as BTK's ``floor(t · rate + 1.5)``), i.e. on the frame
whose ``time`` is nearest ``t``.

An event argument (``start``, ``end``, ``at``) is either a time in seconds or an event label:
``"Foot Strike"`` with ``context="Left"`` is the first left foot strike (``occurrence`` picks a
later one), and an ``end`` label is the first such event after ``start``.  Labels and contexts
match whatever their case, spaces, ``_`` or ``-`` (:func:`spelling`: "foot strike" and
"FootStrike" are "Foot Strike"); an event with a blank label whose context is a code LHS,
RHS, LTO or RTO (Motion Analysis Cortex), or with that code as its label and a blank context
(Qualisys), is a left / right foot strike / foot off.

Rounding: a time exactly between two frames goes to the later one (half up, BTK's
``floor(t · rate + 1.5)`` and Nexus's frame of an event), and times are taken as stored: an
EVENT:TIMES float32 a hair below the half rounds down.

Analysis layer; imports numpy, pandas, xarray, :mod:`.resample` and :mod:`c3dxr.error`.
"""

from __future__ import annotations

import warnings
from typing import Any, overload

import numpy as np
import pandas as pd
import xarray as xr

from ..error import user_stack_level
from .resample import flat_analogs, frame_origin, interpolate_dim, point_rate

STRIKE, OFF = "Foot Strike", "Foot Off"
EventRef = float | str


# Cortex-style files leave the label blank and put the event in the context: code -> (label, side)
CONTEXT_CODES = {"LHS": (STRIKE, "Left"), "RHS": (STRIKE, "Right"), "LTO": (OFF, "Left"), "RTO": (OFF, "Right")}


def spelling(text: str) -> str:
    """The form labels and contexts are matched in: case, spaces, ``_`` and ``-`` ignored.

    Parameters
    ----------
    text
        A label or context.

    Returns
    -------
    str
        ``"footstrike"`` for "Foot Strike", "foot strike", "FootStrike" and "FOOT_STRIKE".
    """
    return "".join(c for c in str(text).casefold() if c not in " _-")


def _matching(values: pd.Series, wanted: str) -> pd.Series:
    return values.map(spelling) == spelling(wanted)


def _strings(ds: xr.Dataset, name: str, n: int) -> np.ndarray:
    if name in ds.coords:
        return np.array([str(s).strip() for s in ds[name].values], dtype=object)
    return np.full(n, "", dtype=object)


def time_to_frame(ds: xr.Dataset, times: Any) -> np.ndarray:
    """Frame numbers of times, in the file's frame numbering.

    ``floor(t × POINT:RATE + 0.5) + origin``, the origin being 1 in files that count frames from
    1 (see :func:`c3dxr.analysis.resample.frame_origin`): the frame whose ``time`` is nearest ``t``.

    Parameters
    ----------
    ds
        The Dataset whose rate and frame numbering apply.
    times
        Times in seconds on the ``time`` clock: a number or an array.

    Returns
    -------
    numpy.ndarray
        The frame numbers (int64), of the shape of ``times``.

    Raises
    ------
    ValueError
        When the Dataset says no point rate (see :func:`c3dxr.analysis.resample.point_rate`).
    """
    t = np.asarray(times, dtype=np.float64)
    return (np.floor(t * point_rate(ds) + 0.5) + frame_origin(ds)).astype(np.int64)


def events(ds: xr.Dataset) -> pd.DataFrame:
    """The events as a table sorted by time.

    Parameters
    ----------
    ds
        A Dataset with an ``event`` dimension (``event_time``, ``event_label``,
        ``event_context``); one without gives an empty table.

    Returns
    -------
    pandas.DataFrame
        Columns ``label``, ``context``, ``time`` (s), ``frame`` (the absolute frame number, see
        :func:`time_to_frame`) and ``in_data`` (whether that frame is one of the Dataset's),
        indexed by the position along ``event``.

    Raises
    ------
    ValueError
        When the Dataset has events but says no point rate.
    """
    n = ds.sizes.get("event", 0)
    time = np.asarray(ds["event_time"].values, dtype=np.float64) if "event_time" in ds.coords else np.zeros(n)
    frame = time_to_frame(ds, time) if n else np.zeros(0, dtype=np.int64)
    frames = np.asarray(ds["frame"].values) if "frame" in ds.coords else np.zeros(0, dtype=np.int64)
    labels, contexts = _strings(ds, "event_label", n), _strings(ds, "event_context", n)
    for i in range(n):  # a code beside a blank label or context: the label and side it stands for
        context_code, label_code = str(contexts[i]).strip().upper(), str(labels[i]).strip().upper()
        if not str(labels[i]).strip() and context_code in CONTEXT_CODES:
            labels[i], contexts[i] = CONTEXT_CODES[context_code]
        elif not str(contexts[i]).strip() and label_code in CONTEXT_CODES:
            labels[i], contexts[i] = CONTEXT_CODES[label_code]
    table = pd.DataFrame(
        {
            "label": labels,
            "context": contexts,
            "time": time,
            "frame": frame,
            "in_data": np.isin(frame, frames),
        },
        index=pd.RangeIndex(n, name="event"),
    )
    return table.sort_values("time", kind="stable")


def _event_time(ds: xr.Dataset, ref: EventRef, context: str | None, occurrence: int, after: float | None) -> float:
    if not isinstance(ref, str):
        return float(ref)
    table = events(ds)
    chosen = table[_matching(table["label"], ref)]
    if context is not None:
        chosen = chosen[_matching(chosen["context"], context)]
    if after is not None:
        chosen = chosen[chosen["time"] > after]
    if len(chosen) <= occurrence:
        where = f" in context {context!r}" if context is not None else ""
        later = f" after {after} s" if after is not None else ""
        raise KeyError(
            f"no event {ref!r}{where}{later} (occurrence {occurrence}); events: {sorted(set(table['label']))}"
        )
    return float(chosen["time"].iloc[occurrence])


def between(
    ds: xr.Dataset, start: EventRef, end: EventRef, *, context: str | None = None, occurrence: int = 0
) -> xr.Dataset:
    """The frames from the frame of ``start`` to the frame of ``end``, both included.

    A cycle from strike to strike includes both strike frames.  The ``event`` dimension is kept
    whole, as a slice along ``frame`` keeps it.

    Parameters
    ----------
    ds
        The Dataset to cut.
    start
        A time in seconds, or an event label (the ``occurrence``-th such event of ``context``).
    end
        A time in seconds, or an event label: the first such event of ``context`` after ``start``.
    context
        The context (side) of labelled events, e.g. ``"Left"``; any context when None.
    occurrence
        Which event labelled ``start`` to start from, 0 for the first.

    Returns
    -------
    xarray.Dataset
        ``ds`` restricted to those frames.

    Raises
    ------
    KeyError
        When no event matches a label (the message lists the labels there are).
    ValueError
        When ``end`` lies before ``start``.
    """
    t0 = _event_time(ds, start, context, occurrence, None)
    t1 = _event_time(ds, end, context, 0, t0)
    if t1 < t0:
        raise ValueError(f"end ({t1} s) lies before start ({t0} s)")
    f0, f1 = time_to_frame(ds, [t0, t1])
    return ds.sel(frame=slice(int(f0), int(f1)))


def around(
    ds: xr.Dataset,
    at: EventRef,
    *,
    before: float = 0.0,
    after: float = 0.0,
    context: str | None = None,
    occurrence: int = 0,
) -> xr.Dataset:
    """The frames from ``before`` seconds before an event to ``after`` seconds after it.

    Parameters
    ----------
    ds
        The Dataset to cut.
    at
        A time in seconds, or an event label (the ``occurrence``-th such event of ``context``).
    before, after
        Seconds to keep on either side of the event.
    context, occurrence
        Which labelled event: as for :func:`between`.

    Returns
    -------
    xarray.Dataset
        ``ds`` from ``t - before`` to ``t + after``, ``t`` being the event's time.

    Raises
    ------
    KeyError
        When no event matches the label.
    """
    t = _event_time(ds, at, context, occurrence, None)
    f0, f1 = time_to_frame(ds, [t - before, t + after])
    return ds.sel(frame=slice(int(f0), int(f1)))


def gait_cycles(ds: xr.Dataset, *, context: str | None = None, strike: str = STRIKE, off: str = OFF) -> pd.DataFrame:
    """Gait cycles: each ``strike`` event to the next ``strike`` of the same context (side).

    Parameters
    ----------
    ds
        A Dataset with events.
    context
        Only the cycles of this context (e.g. ``"Left"``); every context when None.
    strike, off
        The labels of foot strikes and foot offs, ``"Foot Strike"`` and ``"Foot Off"`` by default
        (Vicon's spelling; other systems write "Heel Strike", "Toe Off", ...), matched as
        :func:`spelling` says.

    Returns
    -------
    pandas.DataFrame
        Columns ``context``, ``cycle`` (0, 1, ... within the context), ``start_time``,
        ``end_time``, ``start_frame``, ``end_frame``, ``off_time`` (the first ``off`` event of the
        same context inside the cycle, NaN if none) and ``stance`` (its place in the cycle,
        0-100 %), sorted by start time.  Empty, with a ``UserWarning`` saying what events there
        are, when no context has two strikes.

    Raises
    ------
    ValueError
        When the Dataset has events but says no point rate.
    """
    table = events(ds)
    if context is not None:
        table = table[_matching(table["context"], context)]
    table = table.assign(side=table["context"].map(spelling))
    strikes = table[_matching(table["label"], strike)]
    offs = table[_matching(table["label"], off)]
    columns = ["context", "cycle", "start_time", "end_time", "start_frame", "end_frame", "off_time", "stance"]
    pieces = []
    for side, group in strikes.groupby("side", sort=False):
        t = group["time"].to_numpy()
        if t.size < 2:
            continue
        start, end = t[:-1], t[1:]
        side_off = np.sort(offs.loc[offs["side"] == side, "time"].to_numpy())
        k = np.searchsorted(side_off, start, side="right")  # first foot off after each strike
        candidate = side_off[np.minimum(k, max(side_off.size - 1, 0))] if side_off.size else np.full(start.size, np.nan)
        off_time = np.where((k < side_off.size) & (candidate < end), candidate, np.nan)
        pieces.append(
            pd.DataFrame(
                {
                    "context": group["context"].iloc[0],
                    "cycle": np.arange(start.size),
                    "start_time": start,
                    "end_time": end,
                    "start_frame": time_to_frame(ds, start),
                    "end_frame": time_to_frame(ds, end),
                    "off_time": off_time,
                    "stance": 100.0 * (off_time - start) / (end - start),
                }
            )
        )
    if not pieces:
        warnings.warn(f"no gait cycle: {_found(table, strike, context)}", UserWarning, stacklevel=user_stack_level())
        return pd.DataFrame({c: pd.Series(dtype=float if "time" in c or c == "stance" else object) for c in columns})
    return pd.concat(pieces, ignore_index=True).sort_values("start_time", kind="stable").reset_index(drop=True)


def _found(table: pd.DataFrame, strike: str, context: str | None) -> str:
    """Why no cycle was found, with the labels and contexts the events do have."""
    where = f" in context {context!r}" if context is not None else ""
    return (
        f"fewer than two {strike!r} events per context{where}; the events have labels "
        f"{sorted(set(table['label']))} and contexts {sorted(set(table['context']))}"
    )


@overload
def normalize(
    obj: xr.Dataset,
    start: EventRef,
    end: EventRef,
    *,
    samples: int = ...,
    context: str | None = ...,
    analog: str = ...,
) -> xr.Dataset: ...
@overload
def normalize(
    obj: xr.DataArray,
    start: EventRef,
    end: EventRef,
    *,
    samples: int = ...,
    context: str | None = ...,
    analog: str = ...,
) -> xr.DataArray: ...
def normalize(
    obj: xr.Dataset | xr.DataArray,
    start: EventRef,
    end: EventRef,
    *,
    samples: int = 101,
    context: str | None = None,
    analog: str = "mean",
) -> xr.Dataset | xr.DataArray:
    """The data from ``start`` to ``end`` time-normalised to 0-100 % on ``samples`` points.

    Each point variable along ``frame`` is linearly interpolated on ``time`` onto the times
    ``start + (end - start) · percent / 100``; the result has a ``percent`` dimension in place of
    ``frame`` (and ``subsample``), and a ``time`` coordinate along it.  Values between a valid and
    a missing frame are NaN (:func:`c3dxr.analysis.resample.interpolate`).  Integer variables
    (camera masks) are left out.

    Analog data (with a ``subsample`` dimension, on its ``sample_time`` at the analog rate: 1000 Hz
    EMG onto 101 points, say) are brought to the output points as ``analog`` says: ``"mean"``
    averages the signal over each output step, the mean of its linear interpolant over
    ``time ± step / 2`` (within the data), a low-pass (box filter) that keeps the signal's
    envelope where picking samples would alias it to noise; a linear signal comes out exactly.
    A window holding a missing sample is NaN.  ``"interpolate"`` interpolates linearly at the
    output times, as for points.

    Parameters
    ----------
    obj
        A Dataset, or one of its DataArrays (times only: event labels need a Dataset's events).
    start, end
        Times in seconds, or event labels (``end``: the first such event after ``start``).
    samples
        Points from 0 to 100 %, at least 2.
    context
        The context of labelled events; any when None.
    analog
        ``"mean"`` or ``"interpolate"``: how analog data reach the output points (above).

    Returns
    -------
    xarray.Dataset or xarray.DataArray
        Of the kind of ``obj``, along ``percent``.

    Raises
    ------
    ValueError
        When ``samples`` is below 2, or ``analog`` is neither "mean" nor "interpolate".
    KeyError
        When no event matches a label.
    """
    if samples < 2:
        raise ValueError(f"samples must be at least 2, not {samples}")
    if analog not in ("mean", "interpolate"):
        raise ValueError(f"analog must be 'mean' or 'interpolate', not {analog!r}")
    ds = obj if isinstance(obj, xr.Dataset) else obj.to_dataset(name=obj.name or "value", promote_attrs=True)
    t0 = _event_time(ds, start, context, 0, None)
    t1 = _event_time(ds, end, context, 0, t0)
    percent = np.linspace(0.0, 100.0, samples)
    new_times = t0 + (t1 - t0) * percent / 100.0
    time = np.asarray(ds["time"].values, dtype=np.float64)
    out: dict[str, xr.DataArray] = {}
    for name, da in ds.data_vars.items():
        if "frame" not in da.dims or not np.issubdtype(da.dtype, np.floating):
            if "frame" not in da.dims:
                out[str(name)] = da
            continue
        if "subsample" in da.dims:
            flat = flat_analogs(ds, str(name))
            if analog == "mean":
                values = window_means(flat, flat["sample_time"].values, new_times, (t1 - t0) / (samples - 1))
            else:
                values = interpolate_dim(flat, "sample", flat["sample_time"].values, new_times, "percent")
            values.attrs = da.attrs
        else:
            values = interpolate_dim(da, "frame", time, new_times, "percent")
        out[str(name)] = values.astype(np.result_type(da.dtype, np.float32))
    coords = {
        "percent": ("percent", percent, {"units": "%", "long_name": "time from start to end"}),
        "time": ("percent", new_times, {"units": "s"}),
    }
    result = xr.Dataset(out, attrs=ds.attrs).assign_coords(coords)
    result = result.assign_coords({n: c for n, c in ds.coords.items() if not {"frame", "subsample"} & set(c.dims)})
    if isinstance(obj, xr.DataArray):
        return result[obj.name or "value"]
    return result


def window_means(flat: xr.DataArray, times: np.ndarray, centres: np.ndarray, width: float) -> xr.DataArray:
    """Box averages of a sampled signal: the low-pass of :func:`normalize` (``analog="mean"``).

    Parameters
    ----------
    flat
        (sample, …) values, as :func:`c3dxr.analysis.resample.flat_analogs` gives them.
    times
        The samples' times, increasing.
    centres
        The output times.
    width
        The window: ``centre ± width / 2``, clipped to the data.

    Returns
    -------
    xarray.DataArray
        (percent, …) the mean of the linear interpolant of ``flat`` over each window (exact for
        a linear signal); NaN where the window holds a missing sample or its centre lies
        outside the data.
    """
    rest = [d for d in flat.dims if d != "sample"]
    values = flat.transpose("sample", *rest).values.astype(np.float64)
    t = np.asarray(times, np.float64)
    shape = values.shape[1:]
    values = values.reshape(len(t), int(np.prod(shape, dtype=np.int64)))
    out = np.full((len(centres), values.shape[1]), np.nan)
    if len(t) >= 2:
        missing = np.isnan(values)
        v = np.where(missing, 0.0, values)
        step = np.diff(t)[:, None]
        area = np.concatenate([np.zeros((1, v.shape[1])), np.cumsum((v[1:] + v[:-1]) / 2 * step, axis=0)])
        bad = np.concatenate([[0], np.cumsum(missing.any(axis=1)[:-1] | missing.any(axis=1)[1:])])

        def integral(at: np.ndarray) -> np.ndarray:
            i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
            dt = (at - t[i])[:, None]
            slope = (v[i + 1] - v[i]) / (t[i + 1] - t[i])[:, None]
            return area[i] + v[i] * dt + slope * dt**2 / 2

        low = np.clip(centres - width / 2, t[0], t[-1])
        high = np.clip(centres + width / 2, t[0], t[-1])
        span = high - low
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = (integral(high) - integral(low)) / span[:, None]
        i_low = np.clip(np.searchsorted(t, low, side="right") - 1, 0, len(t) - 2)
        i_high = np.clip(np.searchsorted(t, high, side="left") - 1, 0, len(t) - 2)
        clean = bad[i_high + 1] - bad[i_low] == 0  # no segment in the window touches a missing sample
        inside = (centres >= t[0]) & (centres <= t[-1]) & (span > 0)
        out = np.where((clean & inside)[:, None], mean, np.nan)
    coords = {name: c for name, c in flat.coords.items() if "sample" not in c.dims}
    return xr.DataArray(out.reshape(len(centres), *shape), dims=("percent", *rest), coords=coords, name=flat.name)


def cycles(
    ds: xr.Dataset,
    *,
    context: str | None = None,
    samples: int = 101,
    strike: str = STRIKE,
    off: str = OFF,
    analog: str = "mean",
) -> xr.Dataset:
    """Every gait cycle time-normalised and stacked along a ``cycle`` dimension.

    The cycles of :func:`gait_cycles`, each through :func:`normalize`; coordinates
    ``cycle_context``, ``cycle_start_time``, ``cycle_end_time`` and ``stance`` (%) describe them.
    Cycles reaching beyond the data are NaN there.

    Parameters
    ----------
    ds
        A Dataset with events.
    context
        Only the cycles of this context; every context when None.
    samples
        Points from 0 to 100 % per cycle.
    strike, off
        The labels of foot strikes and foot offs (see :func:`gait_cycles`).
    analog
        As for :func:`normalize` (``"mean"``: averaged over each output step).

    Returns
    -------
    xarray.Dataset
        Dimensions ``cycle`` and ``percent`` in place of ``frame`` (and ``subsample``).

    Raises
    ------
    KeyError
        When there is no cycle: fewer than two ``strike`` events in every context (the message
        says what events there are).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # said by the error below
        table = gait_cycles(ds, context=context, strike=strike, off=off)
    if table.empty:
        chosen = events(ds)
        if context is not None:
            chosen = chosen[_matching(chosen["context"], context)]
        raise KeyError(f"no gait cycle: {_found(chosen, strike, context)}")
    pieces = [
        normalize(ds, float(row.start_time), float(row.end_time), samples=samples, analog=analog)
        for row in table.itertuples()
    ]
    stacked = xr.concat(pieces, dim="cycle", data_vars="all", coords="different", compat="equals", join="exact")
    return stacked.assign_coords(
        cycle=("cycle", np.arange(len(table))),
        cycle_context=("cycle", table["context"].to_numpy(dtype=str)),
        cycle_start_time=("cycle", table["start_time"].to_numpy(), {"units": "s"}),
        cycle_end_time=("cycle", table["end_time"].to_numpy(), {"units": "s"}),
        stance=("cycle", table["stance"].to_numpy(), {"units": "%"}),
    )
