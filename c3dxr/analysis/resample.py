"""Resampling between the point rate and the analog rate.

A Dataset of the shape of docs/data-model.md stores analog data as (frame, subsample, channel): the
samples of one 3D frame side by side.  This module moves between that layout and the others an
analysis needs:

- :func:`analogs_at_point_rate`: one value per frame and channel, by any reducer over the
  subsamples (mean, first sample, median, a numpy function), optionally after an anti-alias
  low-pass filter (a windowed-sinc FIR written in numpy: scipy is not needed);
- :func:`flat_analogs` / :func:`frame_analogs`: the analog data as one time series along a
  ``sample`` dimension with its own ``sample_time`` coordinate, and back;
- :func:`points_at_analog_rate`: points linearly interpolated onto the analog sample times
  (NaN where a neighbouring frame is NaN: gaps are not filled);
- :func:`interpolate`: the linear interpolation itself, on plain arrays, NaN-aware.

Sample numbers follow the frame numbers: frame ``f``, subsample ``s`` is sample
``(f - 1) · n + s + 1`` with ``n`` subsamples per frame, and its time is
``time + s / ANALOG:RATE`` on the clock of the ``time`` coordinate (and of EVENT:TIMES).

Analysis layer; imports numpy and xarray.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np
import xarray as xr

from .._model.layout import HEADER_ATTR

#: Fraction of a sample step within which a requested time counts as the sample's own time
#: (event times are stored as float32, a few microseconds off the frame they mark).
SNAP = 1e-3

Reducer = str | Callable[..., Any]


# -- rates ------------------------------------------------------------------------------------


def _positive(value: Any) -> float | None:
    """A rate given as one positive finite number (not text, not an array), else None."""
    array = np.asarray(value)
    if array.ndim or array.dtype.kind not in "iuf" or not np.isfinite(array) or array <= 0:
        return None
    return float(array)


def point_rate(ds: xr.Dataset) -> float:
    """POINT:RATE in Hz.

    Parameters
    ----------
    ds
        The Dataset.

    Returns
    -------
    float
        The ``POINT:RATE`` attribute when it is a positive number, else the header's frame rate
        (a file without POINT:RATE keeps it in ``c3d_header``: exactly the stored float), else
        1 / the median step of the ``time`` coordinate.

    Raises
    ------
    ValueError
        When none gives a rate.
    """
    for stored in (ds.attrs.get("POINT:RATE"), _header_fields(ds).get("frame_rate")):
        rate = _positive(stored)
        if rate is not None:
            return rate
    if "time" in ds.coords and ds["time"].ndim == 1 and ds["time"].size >= 2:
        step = float(np.median(np.diff(np.asarray(ds["time"].values, dtype=np.float64))))
        if step > 0:
            return 1.0 / step
    raise ValueError("the point rate is unknown: set ds.attrs['POINT:RATE'] or a time coordinate along frame")


def analog_rate(ds: xr.Dataset) -> float:
    """The rate the analog samples are on, in Hz: POINT:RATE × subsamples per frame.

    ANALOG:RATE is that rate as stored (float32) and is returned when it agrees with it (to
    1e-3 of itself, the reader's tolerance).  A file whose ANALOG:RATE / POINT:RATE is not a
    whole number lays its samples out by header word 10: the samples are then on
    POINT:RATE × word 10, whatever ANALOG:RATE says (the attribute is kept as stored).

    Parameters
    ----------
    ds
        The Dataset whose attributes and ``subsample`` dimension say the rate.

    Returns
    -------
    float
        Samples per second of each analog channel.

    Raises
    ------
    ValueError
        When the point rate is unknown (see :func:`point_rate`).
    """
    rate = point_rate(ds)
    on_data = rate * ds.sizes.get("subsample", 1)
    stored = _positive(ds.attrs.get("ANALOG:RATE"))
    if stored is not None and abs(stored - on_data) <= 1e-3 * stored:
        return stored
    return on_data


def _header_fields(ds: xr.Dataset) -> dict[str, Any]:
    raw = ds.attrs.get(HEADER_ATTR)
    try:
        fields = json.loads(raw) if isinstance(raw, str) else {}
    except ValueError:
        return {}
    return fields if isinstance(fields, dict) else {}


def frame_origin(ds: xr.Dataset) -> int:
    """The frame whose time is 0: ``frame = round(time × POINT:RATE) + origin``.

    Files count frames from 1 (docs/format.md §7.5); a Dataset whose ``time`` and ``frame``
    coordinates say otherwise gives its own origin.

    Parameters
    ----------
    ds
        The Dataset.

    Returns
    -------
    int
        The origin: 1 when the Dataset has no frames, no ``time`` or no known rate.
    """
    if "frame" in ds.coords and ds.sizes.get("frame", 0) and "time" in ds.coords and ds["time"].ndim == 1:
        t0 = float(ds["time"].values[0])
        try:
            rate = point_rate(ds)
        except ValueError:
            return 1
        if np.isfinite(t0):
            return int(ds["frame"].values[0]) - int(np.floor(t0 * rate + 0.5))
    return 1


def frame_times(ds: xr.Dataset) -> np.ndarray:
    """The time of each frame in seconds.

    Parameters
    ----------
    ds
        A Dataset along ``frame``.

    Returns
    -------
    numpy.ndarray
        float64 seconds: the ``time`` coordinate, or for a Dataset without one
        ``(frame - origin) / POINT:RATE`` with the origin of :func:`frame_origin`, as the reader
        computes it.

    Raises
    ------
    ValueError
        Without ``time``, when the Dataset has no usable POINT:RATE (:func:`point_rate`).
    """
    if "time" in ds.coords:
        return np.asarray(ds["time"].values, dtype=np.float64)
    frames = np.asarray(ds["frame"].values, dtype=np.float64)
    return (frames - frame_origin(ds)) / point_rate(ds)


# -- interpolation ----------------------------------------------------------------------------


def interpolate(values: np.ndarray, times: np.ndarray, new_times: np.ndarray, *, axis: int = 0) -> np.ndarray:
    """Linear interpolation of ``values`` sampled at increasing ``times`` onto ``new_times``.

    Vectorised over every axis but ``axis``.  A new time between two samples is NaN when either of
    them is NaN, so gaps stay gaps, except that one within :data:`SNAP` of a step from a valid
    sample takes that sample's value; one outside ``[times[0], times[-1]]`` (by more than SNAP) is
    NaN: no extrapolation.

    Parameters
    ----------
    values
        The samples, ``len(times)`` along ``axis``.
    times
        Their times, increasing.
    new_times
        The times to interpolate at.
    axis
        The axis of ``values`` that ``times`` runs along.

    Returns
    -------
    numpy.ndarray
        float64, ``len(new_times)`` along ``axis``, the other axes as in ``values``.

    Raises
    ------
    ValueError
        When ``values`` and ``times`` differ in length along ``axis``.
    """
    values = np.moveaxis(np.asarray(values), axis, 0)
    times = np.asarray(times, dtype=np.float64)
    new = np.asarray(new_times, dtype=np.float64)
    n = times.size
    if values.shape[0] != n:
        raise ValueError(f"{values.shape[0]} values along the axis but {n} times")
    shape = (new.size, *values.shape[1:])
    flat = values.reshape(n, int(np.prod(values.shape[1:], dtype=np.int64))).astype(np.float64)
    out = np.full((new.size, flat.shape[1]), np.nan)
    if n == 0 or new.size == 0:
        return np.moveaxis(out.reshape(shape), 0, axis)
    if n == 1:
        out[new == times[0]] = flat[0]
        return np.moveaxis(out.reshape(shape), 0, axis)
    first_step, last_step = times[1] - times[0], times[-1] - times[-2]
    new = np.where((new < times[0]) & (times[0] - new <= SNAP * first_step), times[0], new)
    new = np.where((new > times[-1]) & (new - times[-1] <= SNAP * last_step), times[-1], new)
    inside = (new >= times[0]) & (new <= times[-1])
    i = np.clip(np.searchsorted(times, new, side="right") - 1, 0, n - 2)
    w = ((new - times[i]) / (times[i + 1] - times[i]))[:, None]
    lo, hi = flat[i], flat[i + 1]
    with np.errstate(invalid="ignore"):
        result = lo + w * (hi - lo)
    result = np.where(w == 0, lo, np.where(w == 1, hi, result))
    # within SNAP of a valid sample whose neighbour is missing: the sample's own value
    result = np.where(np.isnan(result) & (w <= SNAP), lo, result)
    result = np.where(np.isnan(result) & (w >= 1 - SNAP), hi, result)
    out[inside] = result[inside]
    return np.moveaxis(out.reshape(shape), 0, axis)


def interpolate_dim(da: xr.DataArray, dim: str, times: np.ndarray, new_times: np.ndarray, new_dim: str) -> xr.DataArray:
    """:func:`interpolate` on a DataArray: ``dim``, sampled at ``times``, becomes ``new_dim``.

    Parameters
    ----------
    da
        The DataArray.
    dim
        Its dimension to interpolate along.
    times
        The times of ``dim``'s entries.
    new_times
        The times to interpolate at.
    new_dim
        The name of the new dimension, of length ``len(new_times)``.

    Returns
    -------
    xarray.DataArray
        ``new_dim`` first; the coordinates along ``dim`` dropped, the others kept.

    Raises
    ------
    ValueError
        As :func:`interpolate`.
    """
    rest = [d for d in da.dims if d != dim]
    values = interpolate(da.transpose(dim, *rest).values, times, new_times)
    coords = {name: c for name, c in da.coords.items() if dim not in c.dims}
    return xr.DataArray(values, dims=(new_dim, *rest), coords=coords, name=da.name, attrs=da.attrs)


# -- analog data: frames <-> one flat series --------------------------------------------------


def flat_analogs(ds: xr.Dataset, variable: str = "analogs") -> xr.DataArray:
    """The analog data as one series: (frame, subsample, ...) to (sample, ...).

    Coordinates along ``sample``: ``sample`` (sample numbers, see the module docstring),
    ``sample_time`` (``time + subsample / ANALOG:RATE``, seconds), ``frame`` and ``subsample``
    (which :func:`frame_analogs` uses to go back).  The DataArray's attributes gain
    ``ANALOG:RATE`` and ``POINT:RATE``.

    Parameters
    ----------
    ds
        The Dataset.
    variable
        A variable along ``frame`` (``subsample`` optional, as one subsample when missing).

    Returns
    -------
    xarray.DataArray
        (sample, the variable's other dimensions).

    Raises
    ------
    KeyError
        When ``ds`` has no ``variable``.
    ValueError
        When the rates are unknown (see :func:`point_rate`).
    """
    da = ds[variable]
    n_frames, n_sub = ds.sizes.get("frame", 0), ds.sizes.get("subsample", 1)
    rest = [d for d in da.dims if d not in ("frame", "subsample")]
    if "subsample" not in da.dims:
        da = da.expand_dims("subsample", axis=1)
    values = da.transpose("frame", "subsample", *rest).values.reshape(n_frames * n_sub, *(da.sizes[d] for d in rest))
    rate = analog_rate(ds)
    frames = np.asarray(ds["frame"].values, dtype=np.int64) if "frame" in ds.coords else np.arange(1, n_frames + 1)
    time = np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.coords else (frames - 1) / point_rate(ds)
    sub = np.arange(n_sub, dtype=np.int64)
    coords: dict[str, Any] = {str(name): c for name, c in da.coords.items() if not set(c.dims) & {"frame", "subsample"}}
    coords.update(
        sample=("sample", ((frames[:, None] - 1) * n_sub + sub[None, :] + 1).reshape(-1)),
        sample_time=(
            "sample",
            (time[:, None] + sub[None, :] / rate).reshape(-1),
            {"units": "s", "long_name": "time of the analog sample on the EVENT:TIMES clock"},
        ),
        frame=("sample", np.repeat(frames, n_sub)),
        subsample=("sample", np.tile(sub, n_frames)),
    )
    attrs = {**da.attrs, "ANALOG:RATE": rate, "POINT:RATE": point_rate(ds)}
    return xr.DataArray(values, dims=("sample", *rest), coords=coords, name=da.name, attrs=attrs)


def frame_analogs(flat: xr.DataArray, *, rate: float | None = None) -> xr.DataArray:
    """Back from (sample, ...) to (frame, subsample, ...).

    Uses the ``frame`` and ``subsample`` coordinates along ``sample``, as :func:`flat_analogs`
    makes them.  Frames between the first and the last that no sample covers are NaN.  ``time`` is
    the ``sample_time`` of each frame's first subsample (less ``subsample / rate`` when that
    subsample is missing).

    Parameters
    ----------
    flat
        A DataArray along ``sample`` with ``frame`` and ``subsample`` coordinates.
    rate
        The analog rate for ``time`` where a frame's first subsample is missing; by default the
        DataArray's ``ANALOG:RATE`` attribute.

    Returns
    -------
    xarray.DataArray
        (frame, subsample, the other dimensions).

    Raises
    ------
    ValueError
        When ``frame`` or ``subsample`` is not a coordinate along ``sample``.
    """
    for name in ("frame", "subsample"):
        if name not in flat.coords or flat[name].dims != ("sample",):
            raise ValueError(f"frame_analogs needs a {name!r} coordinate along 'sample' (see flat_analogs)")
    rest = [d for d in flat.dims if d != "sample"]
    frames = np.asarray(flat["frame"].values, dtype=np.int64)
    subs = np.asarray(flat["subsample"].values, dtype=np.int64)
    first = int(frames.min()) if frames.size else 1
    n_frames = int(frames.max()) - first + 1 if frames.size else 0
    n_sub = int(subs.max()) + 1 if subs.size else 1
    values = flat.transpose("sample", *rest).values
    fill = np.nan if np.issubdtype(values.dtype, np.floating) else 0
    out = np.full((n_frames, n_sub, *values.shape[1:]), fill, dtype=values.dtype)
    out[frames - first, subs] = values
    coords: dict[str, Any] = {str(name): c for name, c in flat.coords.items() if "sample" not in c.dims}
    frame_numbers = np.arange(first, first + n_frames, dtype=np.int64)
    coords.update(frame=("frame", frame_numbers), subsample=("subsample", np.arange(n_sub, dtype=np.int64)))
    if "sample_time" in flat.coords:
        rate = rate or float(flat.attrs.get("ANALOG:RATE", 0.0))
        sample_time = np.asarray(flat["sample_time"].values, dtype=np.float64)
        time = np.full(n_frames, np.nan)
        if rate:
            time[frames - first] = sample_time - subs / rate
        zero = subs == 0
        time[frames[zero] - first] = sample_time[zero]  # exact where the first subsample exists
        coords["time"] = ("frame", time, {"units": "s", "long_name": "time of the frame on the EVENT:TIMES clock"})
    attrs = {k: v for k, v in flat.attrs.items() if k not in ("ANALOG:RATE", "POINT:RATE")}
    return xr.DataArray(out, dims=("frame", "subsample", *rest), coords=coords, name=flat.name, attrs=attrs)


# -- analog data at the point rate ------------------------------------------------------------


def lowpass_kernel(cutoff: float, rate: float, taps: int) -> np.ndarray:
    """A linear-phase low-pass FIR filter: a Blackman-windowed sinc.

    Its -6 dB point is at ``cutoff`` Hz and its gain at 0 Hz is 1.  Blackman: about 74 dB of
    stop-band attenuation, a transition about 5.5 · rate / taps wide.

    Parameters
    ----------
    cutoff
        Hz, between 0 and ``rate / 2``.
    rate
        The sampling rate of the data, Hz.
    taps
        The number of coefficients, odd.

    Returns
    -------
    numpy.ndarray
        The ``taps`` coefficients, summing to 1.

    Raises
    ------
    ValueError
        When ``taps`` is even or below 1, or ``cutoff`` is outside (0, rate / 2).
    """
    if taps < 1 or taps % 2 == 0:
        raise ValueError(f"taps must be odd and positive, not {taps}")
    if not 0 < cutoff < rate / 2:
        raise ValueError(f"cutoff must lie between 0 and {rate / 2} Hz (half the sampling rate), not {cutoff}")
    k = np.arange(taps) - (taps - 1) / 2
    kernel = np.sinc(2 * cutoff / rate * k) * np.blackman(taps) if taps > 1 else np.ones(1)
    return kernel / kernel.sum()


def lowpass(values: np.ndarray, kernel: np.ndarray, *, axis: int = 0) -> np.ndarray:
    """Zero-phase filtering of ``values`` along ``axis`` with a symmetric FIR ``kernel``.

    FFT convolution, vectorised over the other axes.  The ends are extended by odd reflection (as
    scipy's ``filtfilt`` pads), so a constant or a ramp longer than half the kernel passes
    unchanged; within half a kernel of either end other signals are only approximately filtered.
    An output sample whose window holds a NaN is NaN; other samples are unaffected by it.

    Parameters
    ----------
    values
        The signal(s).
    kernel
        A symmetric FIR kernel of odd length (:func:`lowpass_kernel`).
    axis
        The time axis of ``values``.

    Returns
    -------
    numpy.ndarray
        float64, of the shape of ``values``.
    """
    x = np.moveaxis(np.asarray(values, dtype=np.float64), axis, 0)
    n, half = x.shape[0], kernel.size // 2
    if n == 0 or half == 0:
        return np.moveaxis(x.copy(), 0, axis)
    missing = np.isnan(x)
    x = np.where(missing, 0.0, x)
    # odd reflection about the end samples, repeated when the signal is shorter than the pad
    index = np.arange(-half, n + half)
    period = 2 * (n - 1) if n > 1 else 1
    folded = np.abs(np.mod(index, period)) if n > 1 else np.zeros_like(index)
    folded = np.where(folded > n - 1, period - folded, folded)
    padded = x[folded]
    if n > 1:
        below, above = index < 0, index > n - 1
        padded[below] = 2 * x[0] - padded[below]
        padded[above] = 2 * x[-1] - padded[above]
    size = padded.shape[0] + kernel.size - 1
    fft_size = 1 << int(np.ceil(np.log2(size)))
    spectrum = (
        np.fft.rfft(padded, fft_size, axis=0) * np.fft.rfft(kernel, fft_size)[(slice(None),) + (None,) * (x.ndim - 1)]
    )
    full = np.fft.irfft(spectrum, fft_size, axis=0)
    out = full[2 * half : 2 * half + n]
    if missing.any():
        # a NaN within the window of an output sample (reflected copies count as well)
        counts = np.cumsum(np.concatenate([np.zeros((1, *x.shape[1:])), missing[folded]]), axis=0)
        window = counts[2 * half + 1 :] - counts[:n]
        out = np.where(window[:n] > 0, np.nan, out)
    return np.moveaxis(out, 0, axis)


REDUCERS = ("mean", "first", "last", "median", "min", "max", "sum", "std", "var", "prod")


def _reduce(da: xr.DataArray, how: Reducer) -> xr.DataArray:
    if callable(how):
        return da.reduce(how, dim="subsample", keep_attrs=True)
    if how not in REDUCERS:
        raise ValueError(f"how must be one of {REDUCERS} or a function f(array, axis=...), not {how!r}")
    if how in ("first", "last"):
        return da.isel(subsample=0 if how == "first" else -1, drop=True)
    return getattr(da, how)(dim="subsample", keep_attrs=True)


def analogs_at_point_rate(
    ds: xr.Dataset,
    how: Reducer = "mean",
    *,
    antialias: bool = False,
    cutoff: float | None = None,
    taps: int | None = None,
    variable: str = "analogs",
) -> xr.DataArray:
    """The analog data at the point rate: (frame, subsample, channel) to (frame, channel).

    With ``antialias=True`` the analog series is first low-pass filtered (:func:`lowpass`, zero
    phase) so that nothing above the point rate's Nyquist frequency folds back when decimating.
    With one subsample per frame there is nothing to decimate and no filter is applied.

    Parameters
    ----------
    ds
        The Dataset.
    how
        How each frame's subsamples become one value: ``"mean"`` (NaN samples skipped; the value
        is centred ``(n - 1) / 2`` subsamples after the frame's time), ``"first"`` (the sample
        taken at the frame's time: plain decimation), ``"last"``, ``"median"``, ``"min"``,
        ``"max"``, ``"sum"``, ``"std"``, ``"var"``, ``"prod"``, or a function
        ``f(array, axis=...)`` such as ``numpy.nanmax``.
    antialias
        Low-pass filter first.
    cutoff
        The filter's -6 dB point in Hz; 0.4 × POINT:RATE by default.
    taps
        The filter's length (odd); by default the one giving a transition band of
        0.2 × POINT:RATE, so that the stop band starts at half the point rate.
    variable
        The variable with a ``subsample`` dimension.

    Returns
    -------
    xarray.DataArray
        The variable without its ``subsample`` dimension.

    Raises
    ------
    ValueError
        When the variable has no ``subsample`` dimension, ``how`` is not a reducer, or the filter's
        ``cutoff`` / ``taps`` are invalid (see :func:`lowpass_kernel`).
    """
    da = ds[variable]
    if "subsample" not in da.dims:
        raise ValueError(f"{variable} has no subsample dimension")
    n_sub = da.sizes["subsample"]
    if antialias and n_sub > 1 and da.sizes.get("frame", 0):
        fs, fp = analog_rate(ds), point_rate(ds)
        cutoff = 0.4 * fp if cutoff is None else float(cutoff)
        if taps is None:
            taps = int(np.ceil(5.5 * fs / (0.2 * fp)))
            taps += 1 - taps % 2
        ordered = da.transpose("frame", "subsample", ...)
        series = ordered.values.reshape(ordered.shape[0] * n_sub, *ordered.shape[2:])  # one flat series
        filtered = lowpass(series, lowpass_kernel(cutoff, fs, taps), axis=0).reshape(ordered.shape)
        da = ordered.copy(data=filtered.astype(np.result_type(da.dtype, np.float32))).transpose(*da.dims)
    return _reduce(da, how)


# -- points at the analog rate ----------------------------------------------------------------


def points_at_analog_rate(ds: xr.Dataset, *, variable: str = "points", flat: bool = True) -> xr.DataArray:
    """Points linearly interpolated onto the analog sample times.

    Subsample 0 is the frame itself; a sample between two frames is NaN when either frame is
    (gaps stay gaps), and the samples after the last frame are NaN (no extrapolation).

    Parameters
    ----------
    ds
        The Dataset.
    variable
        The variable along ``frame`` to interpolate.
    flat
        True: (sample, point, axis) with the coordinates of :func:`flat_analogs`, lining up with
        the flat analog series sample for sample; False: (frame, subsample, point, axis).

    Returns
    -------
    xarray.DataArray
        The interpolated variable (float32 for float32 points).

    Raises
    ------
    ValueError
        When the rates are unknown (see :func:`point_rate`).
    """
    da = ds[variable]
    n_frames, n_sub = ds.sizes.get("frame", 0), ds.sizes.get("subsample", 1)
    rest = [d for d in da.dims if d != "frame"]
    rate = analog_rate(ds)
    frames = np.asarray(ds["frame"].values, dtype=np.int64)
    time = np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.coords else (frames - 1) / point_rate(ds)
    sub = np.arange(n_sub, dtype=np.int64)
    sample_time = (time[:, None] + sub[None, :] / rate).reshape(-1)
    values = interpolate(da.transpose("frame", *rest).values, time, sample_time)
    if np.issubdtype(da.dtype, np.floating):
        values = values.astype(np.result_type(da.dtype, np.float32))
    coords: dict[str, Any] = {str(name): c for name, c in da.coords.items() if "frame" not in c.dims}
    coords.update(
        sample=("sample", ((frames[:, None] - 1) * n_sub + sub[None, :] + 1).reshape(-1)),
        sample_time=(
            "sample",
            sample_time,
            {"units": "s", "long_name": "time of the analog sample on the EVENT:TIMES clock"},
        ),
        frame=("sample", np.repeat(frames, n_sub)),
        subsample=("sample", np.tile(sub, n_frames)),
    )
    attrs = {**da.attrs, "ANALOG:RATE": rate, "POINT:RATE": point_rate(ds)}
    out = xr.DataArray(values, dims=("sample", *rest), coords=coords, name=da.name, attrs=attrs)
    return out if flat else frame_analogs(out).transpose("frame", "subsample", *rest)
