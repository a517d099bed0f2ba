"""Butterworth filters on the Dataset's series: zero lag, the two-pass cutoff correction, NaN-aware.

Layer: analysis; imports numpy, xarray, the errors module, :mod:`.gap` (runs of samples),
:mod:`.resample` (the rates) and :mod:`.optional` (scipy.signal, the ``analysis`` extra,
imported when a filter is designed).

A series is filtered along time: points along ``frame`` at POINT:RATE, analogs over the flat
series (``frame`` then ``subsample``, the order of the samples in time) at ANALOG:RATE.

- **Design**: ``scipy.signal.butter`` in second-order sections.  ``order`` is the order of one
  pass; zero lag (the default) runs the filter forward and backward (``sosfiltfilt``), which
  squares its gain and doubles its order.
- **Cutoff correction**: two passes put the cutoff's gain at 1/2 instead of 1/√2, so
  biomechanics texts (Winter, *Biomechanics and Motor Control of Human Movement*; Robertson
  and Dowling, "Design and responses of Butterworth and critically damped digital filters",
  J. Electromyogr. Kinesiol. 2003) design each pass at a corrected cutoff whose two-pass gain at the requested cutoff is 1/√2.
  With ``C = (2^(1/passes) - 1)^(1/(2·order))`` and the prewarped ``w = tan(π·f/rate)``: a
  low-pass is designed at ``w / C``, a high-pass at ``w · C``, and a band-pass keeps the centre
  ``w_low · w_high`` and widens the band ``w_high - w_low`` by ``1 / C`` (for scipy's
  band-pass transform this puts both edges exactly at 1/√2).  ``correct=False`` designs at the
  requested cutoff, as scipy, pyomeca and kineticstoolkit do.
- **NaN**: each run of finite samples (a segment) is filtered on its own, with odd padding of
  scipy's default length (``3 · (2 · sections + 1)`` less the sections' trailing zeros) cut to
  ``length - 1`` for a segment shorter than that; the gaps stay NaN.  A segment shorter than
  ``min_length`` (default: scipy's padding + 1, the shortest series ``sosfiltfilt`` takes
  with its own padding) cannot be filtered meaningfully: it becomes NaN and is reported under
  the ``errors=`` policy.  A series without NaN is filtered exactly as ``sosfiltfilt`` does.
- **One pass** (``zero_lag=False``): ``sosfilt`` started from the steady state of each
  segment's first sample (``sosfilt_zi``), so a trajectory far from 0 has no start transient.

Values are computed in float64 and returned in the input's precision (float32 stays float32).
Each step is described in the variable's ``processing`` attribute (:func:`with_step`).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from typing import Any, Literal

import numpy as np
import xarray as xr

from ..error import ErrorPolicy, check_policy, report
from .gap import runs
from .optional import scipy_module
from .resample import analog_rate, point_rate

BType = Literal["lowpass", "highpass", "bandpass"]
BTYPES: tuple[str, ...] = ("lowpass", "highpass", "bandpass")
Cutoff = float | tuple[float, float]

#: How many short segments a report names before it counts the rest.
NAMED = 5
#: The attribute that lists the processing steps applied to a variable.
PROCESSING = "processing"


# -- design ---------------------------------------------------------------------------------


def corrected_cutoff(cutoff: Cutoff, rate: float, *, order: int, btype: BType = "lowpass", passes: int = 2) -> Cutoff:
    """The cutoff to design one pass at so that ``passes`` passes have gain 1/√2 at ``cutoff``.

    Parameters
    ----------
    cutoff : float or (float, float)
        The requested cutoff in Hz; (low, high) for a band-pass.
    rate : float
        The sampling rate in Hz.
    order : int
        The order of one pass.
    btype : {"lowpass", "highpass", "bandpass"}
        The filter type.
    passes : int
        How many times the filter is applied (2 for zero lag; 1 needs no correction).

    Returns
    -------
    float or (float, float)
        The corrected cutoff in Hz, below ``rate / 2``.

    Raises
    ------
    ValueError
        A cutoff outside (0, rate / 2), a band whose low edge is not below its high edge, an
        unknown ``btype``, or ``order`` or ``passes`` below 1.
    """
    edges = _check_design(cutoff, rate, order, btype)
    if passes < 1:
        raise ValueError(f"passes must be 1 or more, not {passes}")
    c = (2.0 ** (1.0 / passes) - 1.0) ** (1.0 / (2.0 * order))
    w = np.tan(
        np.pi * np.atleast_1d(np.asarray(edges, dtype=np.float64)) / rate
    )  # prewarped, as scipy's bilinear transform does
    if btype == "lowpass":
        warped = w / c
    elif btype == "highpass":
        warped = w * c
    else:  # centre w_low * w_high kept, band (w_high - w_low) / C: |Ω| = C at both requested edges
        band, centre = (w[1] - w[0]) / c, w[0] * w[1]
        low = (-band + np.sqrt(band * band + 4.0 * centre)) / 2.0
        warped = np.array([low, low + band])
    designed = rate / np.pi * np.arctan(warped)
    return (float(designed[0]), float(designed[1])) if btype == "bandpass" else float(designed[0])


def design(
    cutoff: Cutoff,
    rate: float,
    *,
    btype: BType = "lowpass",
    order: int = 2,
    zero_lag: bool = True,
    correct: bool = True,
) -> np.ndarray:
    """The second-order sections of a Butterworth filter (``scipy.signal.butter``).

    Parameters
    ----------
    cutoff : float or (float, float)
        The cutoff in Hz; (low, high) for a band-pass.
    rate : float
        The sampling rate in Hz.
    btype : {"lowpass", "highpass", "bandpass"}
        The filter type.
    order : int
        The order of one pass (a band-pass of order n has 2n poles, as in scipy).
    zero_lag : bool
        The filter will run forward and backward (two passes), not forward only.
    correct : bool
        Design at :func:`corrected_cutoff` for the number of passes.

    Returns
    -------
    numpy.ndarray
        (sections, 6) second-order sections for ``scipy.signal.sosfiltfilt`` / ``sosfilt``.

    Raises
    ------
    ValueError
        As :func:`corrected_cutoff`.
    ImportError
        scipy is not installed (the ``analysis`` extra).
    """
    edges = _check_design(cutoff, rate, order, btype)
    if correct:
        edges = corrected_cutoff(cutoff, rate, order=order, btype=btype, passes=2 if zero_lag else 1)
    signal = scipy_module("signal")
    return np.asarray(signal.butter(order, edges, btype=btype, output="sos", fs=rate))


def default_padlen(sos: np.ndarray) -> int:
    """scipy's default padding for ``sosfiltfilt`` with these sections (its documented rule).

    Parameters
    ----------
    sos : numpy.ndarray
        (sections, 6) second-order sections.

    Returns
    -------
    int
        ``3 · (2 · sections + 1 - min(zeros of b2, zeros of a2))`` samples.
    """
    sections = sos.shape[0]
    trailing_zeros = min(int(np.sum(sos[:, 2] == 0)), int(np.sum(sos[:, 5] == 0)))
    return 3 * (2 * sections + 1 - trailing_zeros)


def _check_design(cutoff: Cutoff, rate: float, order: int, btype: str) -> Cutoff:
    if btype not in BTYPES:
        raise ValueError(f"btype must be one of {BTYPES}, not {btype!r}")
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"the sampling rate must be positive, not {rate}")
    if int(order) != order or order < 1:
        raise ValueError(f"order must be a whole number of 1 or more, not {order}")
    edges = np.atleast_1d(np.asarray(cutoff, dtype=np.float64))
    if edges.size != (2 if btype == "bandpass" else 1):
        need = "(low, high) in Hz" if btype == "bandpass" else "one frequency in Hz"
        raise ValueError(f"a {btype} cutoff is {need}, not {cutoff!r}")
    if not np.all((edges > 0) & (edges < rate / 2)):
        raise ValueError(f"cutoff {cutoff!r} Hz must lie between 0 and {rate / 2} Hz (half the sampling rate)")
    if btype == "bandpass":
        if not edges[0] < edges[1]:
            raise ValueError(f"the band {cutoff!r} Hz must have its low edge below its high edge")
        return (float(edges[0]), float(edges[1]))
    return float(edges[0])


# -- filtering numpy series -------------------------------------------------------------------


def filter_series(
    values: np.ndarray,
    sos: np.ndarray,
    *,
    zero_lag: bool = True,
    min_length: int | None = None,
) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """Filter every series of ``values`` along its last axis, each finite segment on its own.

    Parameters
    ----------
    values : numpy.ndarray
        (..., sample) series; NaN marks a missing sample.
    sos : numpy.ndarray
        Second-order sections (:func:`design`).
    zero_lag : bool
        Forward and backward (``sosfiltfilt``), or forward only (``sosfilt``).
    min_length : int, optional
        The shortest segment filtered (at least 2); shorter ones become NaN.  Default: the
        default padding + 1.

    Returns
    -------
    filtered : numpy.ndarray
        float64, the shape of ``values``.
    short : list of (int, int, int)
        The segments left NaN for being short: (series in the flattened leading axes, first
        sample, one past the last).

    Raises
    ------
    ValueError
        ``min_length`` below 2, or ``values`` a scalar.
    ImportError
        scipy is not installed (the ``analysis`` extra).
    """
    signal = scipy_module("signal")
    x = np.asarray(values, dtype=np.float64)
    padlen = default_padlen(sos)
    shortest = padlen + 1 if min_length is None else int(min_length)
    if shortest < 2:
        raise ValueError(f"min_length must be 2 or more, not {min_length}")
    short: list[tuple[int, int, int]] = []
    if x.ndim == 0:
        raise ValueError("filter_series needs series along a last axis, not a scalar")
    if x.size == 0:  # no samples or no series: nothing to filter
        return x.copy(), short
    shape, n = x.shape, x.shape[-1]
    flat = x.reshape(-1, n)
    out = np.full(flat.shape, np.nan)

    def run(block: np.ndarray) -> np.ndarray:  # (series, samples), all finite, length >= shortest
        length = block.shape[-1]
        if zero_lag:
            return signal.sosfiltfilt(sos, block, axis=-1, padtype="odd", padlen=min(padlen, length - 1))
        zi = signal.sosfilt_zi(sos)[:, None, :] * block[None, :, :1]  # (sections, series, 2)
        return signal.sosfilt(sos, block, axis=-1, zi=zi)[0]

    finite = np.isfinite(flat)
    whole = finite.all(axis=1)
    if whole.any():
        if n >= shortest:
            out[whole] = run(flat[whole])
        else:
            short.extend((int(i), 0, n) for i in np.flatnonzero(whole))
    broken = np.flatnonzero(~whole)
    if broken.size:
        # series sharing a pattern of gaps (the axes of a point) are filtered together
        patterns, which = np.unique(finite[broken], axis=0, return_inverse=True)
        which = np.asarray(which).reshape(-1)
        for k, pattern in enumerate(patterns):
            rows = broken[which == k]
            _, starts, stops = runs(pattern[None, :])
            for start, stop in zip(starts.tolist(), stops.tolist(), strict=True):
                if stop - start >= shortest:
                    out[rows, start:stop] = run(flat[rows, start:stop])
                else:
                    short.extend((int(r), start, stop) for r in rows)
    short.sort()
    return out.reshape(shape), short


# -- DataArrays and Datasets ------------------------------------------------------------------


def series_dims(da: xr.DataArray, dim: str | None = None) -> tuple[str, ...]:
    """The dimensions a DataArray's series run along: ``(dim,)`` when given, else
    ``("frame", "subsample")`` for analog data, ``("frame",)`` or ``("sample",)``.

    Raises
    ------
    ValueError
        ``dim`` is not a dimension of ``da``, or ``da`` has none of frame, sample.
    """
    if dim is not None:
        if dim not in da.dims:
            raise ValueError(f"{da.name or 'the DataArray'} has no dimension {dim!r} (it has {list(da.dims)})")
        return (dim,)
    if "frame" in da.dims and "subsample" in da.dims:
        return ("frame", "subsample")
    for name in ("frame", "sample"):
        if name in da.dims:
            return (name,)
    raise ValueError(f"{da.name or 'the DataArray'} has none of frame, sample: pass dim= (it has {list(da.dims)})")


def along_series(
    da: xr.DataArray,
    func: Callable[[np.ndarray], np.ndarray],
    dims: Sequence[str],
) -> xr.DataArray:
    """Apply ``func`` to the series of ``da`` running along ``dims`` (in time order, flattened
    into one axis), numpy or dask alike; coordinates, attributes and dimension order kept.

    Parameters
    ----------
    da : xarray.DataArray
        The data; a dask-backed one stays lazy (one chunk along ``dims``, any along the others).
    func : callable
        ``func(values)`` takes (..., samples) float64 and returns float64 of the same shape.
    dims : sequence of str
        The series' dimensions, slowest first (``("frame", "subsample")`` for analog data).

    Returns
    -------
    xarray.DataArray
        The result in the input's floating precision (float32 stays float32).
    """
    dims = list(dims)
    dtype = np.result_type(da.dtype, np.float32)
    sizes = [da.sizes[d] for d in dims]

    def flat(values: np.ndarray) -> np.ndarray:
        lead = values.shape[: values.ndim - len(dims)]
        series = np.asarray(values, dtype=np.float64).reshape(*lead, int(np.prod(sizes, dtype=np.int64)))
        return np.asarray(func(series)).reshape(values.shape).astype(dtype, copy=False)

    if da.chunks is not None:
        da = da.chunk(dict.fromkeys(dims, -1))
    out = xr.apply_ufunc(
        flat,
        da,
        input_core_dims=[dims],
        output_core_dims=[dims],
        dask="parallelized",
        output_dtypes=[dtype],
        keep_attrs=True,
    )
    return out.transpose(*da.dims)


def butterworth(
    da: xr.DataArray,
    cutoff: Cutoff,
    *,
    btype: BType = "lowpass",
    rate: float | None = None,
    dim: str | None = None,
    order: int = 2,
    zero_lag: bool = True,
    correct: bool = True,
    min_length: int | None = None,
    errors: ErrorPolicy = "warn",
) -> xr.DataArray:
    """A Butterworth filter along the time of one DataArray (see the module docstring).

    Parameters
    ----------
    da : xarray.DataArray
        Points (frame, …), analog data (frame, subsample, …; filtered over the flat series) or
        any series along ``dim``; numpy or dask.
    cutoff : float or (float, float)
        The cutoff in Hz; (low, high) for a band-pass.
    btype : {"lowpass", "highpass", "bandpass"}
        The filter type.
    rate : float, optional
        The sampling rate of the series in Hz.  Default: from the ``time`` coordinate along
        ``frame`` (× subsamples for analog data) or ``sample_time`` along ``sample``.
    dim : str, optional
        The dimension to filter along, for a DataArray without frame or sample.
    order : int
        The order of one pass.
    zero_lag : bool
        Forward and backward (default) or forward only.
    correct : bool
        The two-pass cutoff correction (:func:`corrected_cutoff`); ignored for one pass.
    min_length : int, optional
        The shortest segment filtered (default: scipy's padding + 1); shorter ones become NaN.
    errors : {"raise", "warn", "ignore"}
        For segments too short to filter: raise :class:`c3dxr.C3DError`, warn with a
        :class:`c3dxr.C3DWarning` naming them (default), or neither.  With dask the report is
        made when the values are computed.

    Returns
    -------
    xarray.DataArray
        The filtered data, same dimensions, coordinates and precision; the ``processing``
        attribute gains a description of the filter (:func:`with_step`).

    Raises
    ------
    ValueError
        A cutoff outside (0, rate / 2), an unknown ``btype``, a rate that cannot be found.
    c3dxr.C3DError
        Short segments under ``errors="raise"``.
    ImportError
        scipy is not installed (``pip install "c3dxr[analysis]"``).
    """
    errors = check_policy(errors)
    dims = series_dims(da, dim)
    fs = _rate(da, dims) if rate is None else float(rate)
    sos = design(cutoff, fs, btype=btype, order=order, zero_lag=zero_lag, correct=correct)
    labels = None if da.chunks is not None else _series_labels(da, dims)
    name = str(da.name) if da.name is not None else "the series"

    def apply(series: np.ndarray) -> np.ndarray:
        filtered, short = filter_series(series, sos, zero_lag=zero_lag, min_length=min_length)
        if short:
            report(errors, _short_message(name, short, labels, series.shape[-1], min_length, sos))
        return filtered

    out = along_series(da, apply, dims)
    out.attrs = with_step(da.attrs, describe(cutoff, fs, btype=btype, order=order, zero_lag=zero_lag, correct=correct))
    return out


def describe(cutoff: Cutoff, rate: float, *, btype: str, order: int, zero_lag: bool, correct: bool) -> str:
    """A filter in words, for the ``processing`` attribute.

    Parameters
    ----------
    cutoff, rate, btype, order, zero_lag, correct
        As :func:`design`.

    Returns
    -------
    str
        E.g. ``"Butterworth lowpass 6.0 Hz (two-pass cutoff correction), order 2, forward and
        backward, at 100 Hz"``.
    """
    passes = "forward and backward" if zero_lag else "forward"
    corrected = " (two-pass cutoff correction)" if correct and zero_lag else ""
    return f"Butterworth {btype} {cutoff!r} Hz{corrected}, order {order}, {passes}, at {rate:g} Hz"


def with_step(attrs: Mapping[str, Any], step: str) -> dict[str, Any]:
    """``attrs`` with ``step`` appended to the ``processing`` attribute.

    Parameters
    ----------
    attrs : mapping
        A variable's attributes.
    step : str
        What was done.

    Returns
    -------
    dict
        A copy of ``attrs``; ``processing`` holds the steps joined by "; " (a string, so that
        netCDF keeps it).
    """
    done = attrs.get(PROCESSING)
    return {**attrs, PROCESSING: f"{done}; {step}" if done else step}


def filter_dataset(
    ds: xr.Dataset,
    cutoff: Cutoff,
    *,
    btype: BType = "lowpass",
    variable: str = "points",
    channels: str | Sequence[str] | None = None,
    order: int = 2,
    zero_lag: bool = True,
    correct: bool = True,
    min_length: int | None = None,
    errors: ErrorPolicy = "warn",
) -> xr.Dataset:
    """:func:`butterworth` on one variable of a Dataset, at the rate the Dataset gives it.

    Parameters
    ----------
    ds : xarray.Dataset
        A Dataset of the data-model shape, one trial or an ``open_trials`` stack.
    cutoff : float or (float, float)
        The cutoff in Hz; (low, high) for a band-pass.
    btype : {"lowpass", "highpass", "bandpass"}
        The filter type.
    variable : str
        ``"points"`` (at POINT:RATE along frame), ``"analogs"`` (at ANALOG:RATE over the flat
        series) or another variable along frame.
    channels : str or sequence of str, optional
        The analog channels to filter, by label (default: all); the others are kept as they are.
    order, zero_lag, correct, min_length, errors
        As :func:`butterworth`.

    Returns
    -------
    xarray.Dataset
        A copy with ``variable`` filtered.

    Raises
    ------
    KeyError
        An unknown variable or channel.
    ValueError, c3dxr.C3DError, ImportError
        As :func:`butterworth`.
    """
    if variable not in ds:
        raise KeyError(f"no variable {variable!r} in the Dataset")
    da = ds[variable]
    fs = analog_rate(ds) if "subsample" in da.dims else point_rate(ds)
    options: dict[str, Any] = dict(
        btype=btype, rate=fs, order=order, zero_lag=zero_lag, correct=correct, min_length=min_length, errors=errors
    )
    if channels is None:
        return ds.assign({variable: butterworth(da, cutoff, **options)})
    selected = select_channels(da, channels)
    filtered = butterworth(da.sel(channel=selected), cutoff, **options)
    step = describe(cutoff, fs, btype=btype, order=order, zero_lag=zero_lag, correct=correct)
    return ds.assign({variable: replace_channels(da, filtered, step)})


def select_channels(da: xr.DataArray, channels: str | Sequence[str]) -> list[Hashable]:
    """The channel labels asked for, checked against ``da``'s ``channel`` coordinate.

    Parameters
    ----------
    da : xarray.DataArray
        Analog data with a ``channel`` dimension.
    channels : str or sequence of str
        One label or several.

    Returns
    -------
    list
        The labels, in the order asked for.

    Raises
    ------
    KeyError
        A label that is not a channel, or ``da`` has no ``channel`` dimension.
    """
    if "channel" not in da.dims:
        raise KeyError(f"{da.name} has no channel dimension to select {channels!r} from")
    wanted: list[Hashable] = [channels] if isinstance(channels, str) else list(channels)
    known = set(da["channel"].values.tolist())
    unknown = [c for c in wanted if c not in known]
    if unknown:
        raise KeyError(f"no analog channel {unknown!r}; the channels are {sorted(known)}")
    return wanted


def replace_channels(da: xr.DataArray, part: xr.DataArray, step: str) -> xr.DataArray:
    """``da`` with the channels of ``part`` replaced by its values (lazy for dask).

    Parameters
    ----------
    da : xarray.DataArray
        Analog data with a ``channel`` dimension.
    part : xarray.DataArray
        Some of its channels, processed.
    step : str
        What was done to them, added with their labels to ``processing`` (:func:`with_step`).

    Returns
    -------
    xarray.DataArray
        ``da``'s dimensions and coordinates, ``part``'s values in its channels; ``da`` itself
        when ``part`` has no channel.
    """
    labels = part["channel"].values.tolist()
    if not labels:
        return da
    chosen = da["channel"].isin(labels)
    merged = xr.where(chosen, part.reindex(channel=da["channel"]), da)
    merged.attrs = with_step(da.attrs, f"{step} on {', '.join(map(str, labels))}")
    return merged.transpose(*da.dims).astype(np.result_type(da.dtype, part.dtype), copy=False)


def _rate(da: xr.DataArray, dims: Sequence[str]) -> float:
    """The sampling rate of the series from its time coordinate."""
    name = "sample_time" if dims[0] == "sample" else "time"
    if name in da.coords and dims[0] in da[name].dims and da.sizes[dims[0]] >= 2:
        times = np.asarray(da[name].transpose(..., dims[0]).values, dtype=np.float64).reshape(-1, da.sizes[dims[0]])
        steps = np.diff(times, axis=-1)
        step = float(np.nanmedian(steps)) if np.isfinite(steps).any() else np.nan
        if step > 0:
            return float(np.prod([da.sizes[d] for d in dims[1:]], dtype=np.int64)) / step
    raise ValueError(f"the sampling rate of {da.name or 'the DataArray'} is unknown: pass rate= (Hz)")


def _series_labels(da: xr.DataArray, dims: Sequence[str]) -> list[str]:
    """A label per series in the order :func:`along_series` flattens them (the other dims, C order)."""
    others = [d for d in da.dims if d not in dims]
    if not others:
        return [""]
    index = [np.asarray(da[d].values) if d in da.coords else np.arange(da.sizes[d], dtype=np.int64) for d in others]
    grid = np.meshgrid(*index, indexing="ij")
    return [" ".join(str(g.flat[k]) for g in grid) for k in range(grid[0].size)]


def _short_message(
    name: str,
    short: list[tuple[int, int, int]],
    labels: list[str] | None,
    n_samples: int,
    min_length: int | None,
    sos: np.ndarray,
) -> str:
    shortest = default_padlen(sos) + 1 if min_length is None else min_length
    named = [
        f"{labels[row] if labels else f'series {row}'} samples {start}-{stop - 1}" for row, start, stop in short[:NAMED]
    ]
    more = f" and {len(short) - NAMED} more" if len(short) > NAMED else ""
    return (
        f"{name}: {len(short)} segment(s) shorter than {shortest} samples (of {n_samples}) cannot be filtered "
        f"and were set to NaN: {', '.join(named)}{more} (min_length= sets the shortest filtered)"
    )
