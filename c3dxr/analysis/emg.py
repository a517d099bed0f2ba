"""EMG processing on analog channels chosen by label: rectify, envelope, moving RMS, normalise.

Layer: analysis; imports numpy, xarray, the errors module, :mod:`.filter` (the Butterworth
filters and the flat-series helpers) and :mod:`.resample` (the analog rate).

Each step takes a Dataset and returns a copy whose chosen channels of ``analogs`` are replaced
(the other channels kept as they are), so the steps chain, and works over the flat analog
series (``frame`` then ``subsample``) at ANALOG:RATE, one trial or an ``open_trials`` stack,
numpy or dask.  The usual chain, :func:`envelope`: band-pass (removing the offset and the
motion artefact below the low edge), full-wave rectification, then a low-pass that leaves the
envelope; :func:`normalize` then divides by a reference (the channel's maximum in this trial or
in a separate maximum voluntary contraction trial processed the same way).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import xarray as xr

from ..error import C3DError, ErrorPolicy
from .filter import along_series, filter_dataset, replace_channels, select_channels, series_dims
from .resample import analog_rate

VARIABLE = "analogs"


def _channels(ds: xr.Dataset, channels: str | Sequence[str]) -> tuple[xr.DataArray, list]:
    if VARIABLE not in ds:
        raise KeyError(f"no variable {VARIABLE!r} in the Dataset")
    da = ds[VARIABLE]
    return da, select_channels(da, channels)


def rectify(ds: xr.Dataset, channels: str | Sequence[str]) -> xr.Dataset:
    """Full-wave rectification: the absolute value of the chosen channels.

    Parameters
    ----------
    ds : xarray.Dataset
        A Dataset with ``analogs``.
    channels : str or sequence of str
        The EMG channels, by label.

    Returns
    -------
    xarray.Dataset
        A copy with those channels rectified.

    Raises
    ------
    KeyError
        An unknown channel, or no ``analogs``.
    """
    da, chosen = _channels(ds, channels)
    return ds.assign({VARIABLE: replace_channels(da, abs(da.sel(channel=chosen)), "rectified")})


def envelope(
    ds: xr.Dataset,
    channels: str | Sequence[str],
    *,
    band: tuple[float, float] | None = (20.0, 450.0),
    cutoff: float = 6.0,
    order: int = 2,
    correct: bool = True,
    min_length: int | None = None,
    errors: ErrorPolicy = "warn",
) -> xr.Dataset:
    """The linear envelope: band-pass, rectify, low-pass (each zero lag, see :mod:`.filter`).

    Parameters
    ----------
    ds : xarray.Dataset
        A Dataset with ``analogs``.
    channels : str or sequence of str
        The EMG channels, by label.
    band : (float, float) or None
        The band-pass edges in Hz (default 20-450 Hz, needing ANALOG:RATE above 900 Hz); None
        for a signal that was band-passed already.
    cutoff : float
        The low-pass cutoff of the envelope in Hz.
    order, correct, min_length, errors
        As :func:`c3dxr.analysis.filter.butterworth`, for both filters.

    Returns
    -------
    xarray.Dataset
        A copy with the envelopes in place of those channels (in their units).

    Raises
    ------
    KeyError
        An unknown channel.
    ValueError
        A band or cutoff outside (0, ANALOG:RATE / 2).
    ImportError
        scipy is not installed (``pip install "c3dxr[analysis]"``).
    """
    options = dict(
        variable=VARIABLE, channels=channels, order=order, correct=correct, min_length=min_length, errors=errors
    )
    if band is not None:
        ds = filter_dataset(ds, band, btype="bandpass", **options)  # type: ignore[arg-type]
    ds = rectify(ds, channels)
    return filter_dataset(ds, cutoff, btype="lowpass", **options)  # type: ignore[arg-type]


def window_samples(window: float, rate: float) -> int:
    """The odd number of samples of a centred window of ``window`` seconds at ``rate`` Hz.

    Parameters
    ----------
    window : float
        The window in seconds.
    rate : float
        The sampling rate in Hz.

    Returns
    -------
    int
        The nearest whole number of samples, rounded up to odd; at least 1.

    Raises
    ------
    ValueError
        A window that is not a positive number of seconds.
    """
    if not (np.isfinite(window) and window > 0):
        raise ValueError(f"the window must be a positive number of seconds, not {window!r}")
    n = max(1, int(np.floor(window * rate + 0.5)))
    return n + 1 - n % 2


def moving_rms_values(values: np.ndarray, n: int) -> np.ndarray:
    """The root mean square over a centred window of ``n`` (odd) samples along the last axis.

    Parameters
    ----------
    values : numpy.ndarray
        (..., sample) series; NaN marks a missing sample.
    n : int
        The window's length in samples (odd: ``n // 2`` each side of the sample).

    Returns
    -------
    numpy.ndarray
        float64, the shape of ``values``.  Near the ends the window holds only the samples
        that exist (the mean over fewer); a window holding a NaN gives NaN, so gaps stay gaps
        (and grow by half a window on each side).
    """
    x = np.asarray(values, dtype=np.float64)
    length, half = x.shape[-1], n // 2
    gone = np.isnan(x)
    zero = np.zeros((*x.shape[:-1], 1))
    squares = np.concatenate([zero, np.cumsum(np.where(gone, 0.0, x * x), axis=-1)], axis=-1)
    holes = np.concatenate([zero, np.cumsum(gone, axis=-1, dtype=np.float64)], axis=-1)
    at = np.arange(length)
    lo, hi = np.clip(at - half, 0, length), np.clip(at + half + 1, 0, length)
    total = np.clip(squares[..., hi] - squares[..., lo], 0.0, None)  # cumulative sums can dip below 0 by rounding
    out = np.sqrt(total / (hi - lo))
    return np.where(holes[..., hi] - holes[..., lo] > 0, np.nan, out)


def moving_rms(ds: xr.Dataset, channels: str | Sequence[str], *, window: float = 0.05) -> xr.Dataset:
    """The root mean square of the chosen channels in a centred moving window.

    Parameters
    ----------
    ds : xarray.Dataset
        A Dataset with ``analogs``.
    channels : str or sequence of str
        The EMG channels, by label.
    window : float
        The window in seconds (rounded to an odd number of samples, :func:`window_samples`).

    Returns
    -------
    xarray.Dataset
        A copy with the moving RMS in place of those channels (see :func:`moving_rms_values`
        for the ends and the gaps).

    Raises
    ------
    KeyError
        An unknown channel.
    ValueError
        A window that is not a positive number of seconds.
    """
    da, chosen = _channels(ds, channels)
    n = window_samples(window, analog_rate(ds))
    part = da.sel(channel=chosen)
    rms = along_series(part, lambda x: moving_rms_values(x, n), series_dims(part))
    step = f"moving RMS over {n} samples ({n / analog_rate(ds):g} s)"
    return ds.assign({VARIABLE: replace_channels(da, rms, step)})


def normalize(
    ds: xr.Dataset,
    channels: str | Sequence[str],
    *,
    reference: xr.Dataset | float | Mapping[str, float] | None = None,
    scale: float = 100.0,
) -> xr.Dataset:
    """The chosen channels divided by a reference, times ``scale`` (100: percent).

    Parameters
    ----------
    ds : xarray.Dataset
        A Dataset with ``analogs`` (usually envelopes, :func:`envelope`).
    channels : str or sequence of str
        The EMG channels, by label.
    reference : xarray.Dataset, float, mapping or None
        None: each channel's maximum in ``ds`` (per trial for an ``open_trials`` stack); a
        Dataset (a maximum voluntary contraction trial, processed the same way): each channel's
        maximum there, over all its trials; a number, or a mapping channel → number.
    scale : float
        The value of the reference in the result (100 gives percent, units ``"%"``; other
        scales give units ``"1/<scale>"`` of the reference).

    Returns
    -------
    xarray.Dataset
        A copy with those channels normalised and their ``units`` coordinate entries set.

    Raises
    ------
    KeyError
        An unknown channel, or one missing from the reference.
    c3dxr.C3DError
        A reference that is 0, negative or NaN for a channel.
    """
    da, chosen = _channels(ds, channels)
    part = da.sel(channel=chosen)
    over = [d for d in series_dims(part)]
    if reference is None:
        ref = part.max(over)
    elif isinstance(reference, xr.Dataset):
        other, _ = _channels(reference, chosen)
        ref = other.sel(channel=chosen).max([d for d in other.dims if d != "channel"])
    elif isinstance(reference, Mapping):
        missing = [c for c in chosen if c not in reference]
        if missing:
            raise KeyError(f"the reference has no value for channel(s) {missing}")
        ref = xr.DataArray([float(reference[c]) for c in chosen], dims="channel", coords={"channel": chosen})
    else:
        ref = xr.DataArray(np.full(len(chosen), float(reference)), dims="channel", coords={"channel": chosen})
    ref = ref.compute()
    bad = ~(np.isfinite(ref.values) & (ref.values > 0))
    if bad.any():
        where = np.asarray(ref["channel"].broadcast_like(ref).values)[bad].tolist()
        raise C3DError(f"the reference of channel(s) {sorted(set(where))} is 0, negative or NaN: cannot normalise")
    normalised = part / ref * scale
    step = f"normalised to {_describe(reference)} ({scale:g})"
    out = ds.assign({VARIABLE: replace_channels(da, normalised, step)})
    if "units" in ds.coords and ds["units"].dims == ("channel",):
        units = np.asarray(ds["units"].values, dtype=object)
        units[np.isin(ds["channel"].values, chosen)] = "%" if scale == 100 else f"1/{scale:g}"
        out = out.assign_coords(units=("channel", units.astype(str), ds["units"].attrs))
    return out


def _describe(reference: object) -> str:
    if reference is None:
        return "the maximum of each channel in this trial"
    if isinstance(reference, xr.Dataset):
        source = reference.encoding.get("source")
        return (
            f"the maximum of each channel in the reference trial {source}" if source else "the reference trial's maxima"
        )
    return f"given values {reference!r}"
