"""c3dxr.analysis.filter: the Butterworth filters, against their design's known answers and
scipy.signal run by hand; NaN segments, short series, trial stacks and dask."""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import c3dxr
from c3dxr.analysis import filter as filt

signal = pytest.importorskip("scipy.signal")

RATE = 100.0


def _amplitude(x: np.ndarray, rate: float, freq: float) -> float:
    """The amplitude of ``freq`` in ``x`` (a whole number of periods), by a DFT at that frequency."""
    t = np.arange(x.size) / rate
    return float(2 * np.abs(np.mean(x * np.exp(-2j * np.pi * freq * t))))


def _sine(freq: float, n: int = 4000, rate: float = RATE) -> np.ndarray:
    return np.sin(2 * np.pi * freq * np.arange(n) / rate)


def _trial(points: np.ndarray, analogs: np.ndarray | None = None, *, rate: float = RATE) -> xr.Dataset:
    """A Dataset of the data-model shape from (frame, point, 3) points and (frame, sub, channel) analogs."""
    n = points.shape[0]
    if analogs is None:
        analogs = np.zeros((n, 1, 0), np.float32)
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points.astype(np.float32)),
            "analogs": (("frame", "subsample", "channel"), analogs.astype(np.float32)),
        },
        coords={
            "frame": np.arange(1, n + 1),
            "time": ("frame", np.arange(n) / rate),
            "point": [f"M{k}" for k in range(points.shape[1])],
            "axis": ["x", "y", "z"],
            "channel": [f"A{k}" for k in range(analogs.shape[2])],
        },
        attrs={"POINT:RATE": rate, "ANALOG:RATE": rate * analogs.shape[1]},
    )


# -- the design's known answers -------------------------------------------------------------


@pytest.mark.parametrize(
    ("btype", "cutoff"),
    [("lowpass", 6.0), ("highpass", 6.0), ("bandpass", (5.0, 20.0)), ("lowpass", 40.0)],
)
@pytest.mark.parametrize("order", [1, 2, 4])
def test_gain_at_the_cutoff(btype: str, cutoff: object, order: int) -> None:
    """A sine at the cutoff comes out of the two passes with gain 1/√2 (-3 dB) when the cutoff is
    corrected, and 1/2 (two passes of a design whose single-pass gain is 1/√2) when it is not;
    one pass, uncorrected, has 1/√2 (the Butterworth definition).  The amplitude is read by a
    DFT away from the ends (the padding's transient), over 20 whole periods of 5, 6, 20, 40 Hz."""
    for fc in np.atleast_1d(cutoff):
        x = _sine(float(fc))[None, :]
        inner = slice(1000, 3000)
        corrected, _ = filt.filter_series(x, filt.design(cutoff, RATE, btype=btype, order=order))  # type: ignore[arg-type]
        assert _amplitude(corrected[0, inner], RATE, fc) == pytest.approx(1 / np.sqrt(2), abs=2e-4)
        plain = filt.design(cutoff, RATE, btype=btype, order=order, correct=False)  # type: ignore[arg-type]
        twice, _ = filt.filter_series(x, plain)
        assert _amplitude(twice[0, inner], RATE, fc) == pytest.approx(0.5, abs=2e-4)
        once, _ = filt.filter_series(x, plain, zero_lag=False)
        assert _amplitude(once[0, inner], RATE, fc) == pytest.approx(1 / np.sqrt(2), abs=2e-4)


def test_corrected_cutoff_by_the_textbook() -> None:
    """Winter's correction for a 2nd-order filter passed twice: C = (√2 - 1)^(1/4) = 0.802; a
    6 Hz low-pass at 100 Hz is designed at (rate/π)·atan(tan(π·6/100)/C) = 7.43 Hz.  One pass
    needs none.  The frequency response of the corrected design (sosfreqz) squared, as two
    passes apply it, is exactly 1/2 in power at the cutoff."""
    c = (np.sqrt(2) - 1) ** 0.25
    assert c == pytest.approx(0.8022, abs=1e-4)
    expected = RATE / np.pi * np.arctan(np.tan(np.pi * 6 / RATE) / c)
    assert filt.corrected_cutoff(6.0, RATE, order=2) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(7.43, abs=0.01)
    assert filt.corrected_cutoff(6.0, RATE, order=2, passes=1) == pytest.approx(6.0, rel=1e-12)
    for btype, cutoff in [("lowpass", 6.0), ("highpass", 1.0), ("bandpass", (20.0, 45.0))]:
        sos = filt.design(cutoff, RATE, btype=btype, order=3)  # type: ignore[arg-type]
        for fc in np.atleast_1d(cutoff):
            _, h = signal.sosfreqz(sos, worN=[fc], fs=RATE)
            assert np.abs(h[0]) ** 4 == pytest.approx(0.5, rel=1e-9)


def test_bad_designs() -> None:
    with pytest.raises(ValueError, match="between 0 and 50.0 Hz"):
        filt.design(60.0, RATE)
    with pytest.raises(ValueError, match="low edge below"):
        filt.design((20.0, 10.0), RATE, btype="bandpass")
    with pytest.raises(ValueError, match="bandpass cutoff is"):
        filt.design(6.0, RATE, btype="bandpass")
    with pytest.raises(ValueError, match="btype must be"):
        filt.design(6.0, RATE, btype="notch")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="order must be"):
        filt.design(6.0, RATE, order=0)


# -- against scipy by hand ------------------------------------------------------------------


def test_a_series_without_gaps_is_sosfiltfilt() -> None:
    """Without NaN each series is exactly scipy's sosfiltfilt (its default odd padding) of
    scipy's butter at the corrected cutoff; one pass is sosfilt from the first sample's steady
    state (sosfilt_zi scaled by it)."""
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=(3, 500)), axis=1) + 1000.0
    fc = RATE / np.pi * np.arctan(np.tan(np.pi * 6 / RATE) / (np.sqrt(2) - 1) ** 0.25)  # Winter, as above
    sos = signal.butter(2, fc, output="sos", fs=RATE)
    y, short = filt.filter_series(x, filt.design(6.0, RATE))
    assert short == []
    np.testing.assert_allclose(y, signal.sosfiltfilt(sos, x, axis=-1), rtol=0, atol=1e-9)
    plain = signal.butter(2, 6.0, output="sos", fs=RATE)
    y1, _ = filt.filter_series(x, filt.design(6.0, RATE, zero_lag=False, correct=False), zero_lag=False)
    by_hand = np.stack([signal.sosfilt(plain, row, zi=signal.sosfilt_zi(plain) * row[0])[0] for row in x])
    np.testing.assert_allclose(y1, by_hand, rtol=0, atol=1e-9)


def test_each_segment_on_its_own() -> None:
    """Gaps stay NaN; each finite segment is sosfiltfilt of that segment alone (padding cut to
    length - 1 for one shorter than scipy's 9); a segment below min_length is NaN and reported."""
    sos = filt.design(6.0, RATE)
    x = _sine(2.0, 300) * 100 + 500
    x[100:110] = np.nan  # segments 0-99, 110-114 (5 samples, short), 118-299
    x[115:118] = np.nan
    series = np.stack([x, x + 1, np.roll(x, 7)])  # the first two share a pattern of gaps
    y, short = filt.filter_series(series, sos)
    np.testing.assert_array_equal(np.isnan(y), np.isnan(series) | _short_mask(series, 10))
    for row in range(3):
        finite = np.isfinite(series[row])
        edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            if stop - start >= 10:
                expected = signal.sosfiltfilt(sos, series[row, start:stop])
                np.testing.assert_allclose(y[row, start:stop], expected, atol=1e-9)
    assert short == [(0, 110, 115), (1, 110, 115), (2, 117, 122)]
    # a lower min_length filters the 5-sample segment with padding 4 (odd reflection)
    y5, short5 = filt.filter_series(series[:1], sos, min_length=5)
    assert short5 == []
    np.testing.assert_allclose(y5[0, 110:115], signal.sosfiltfilt(sos, x[110:115], padlen=4), atol=1e-9)
    with pytest.raises(ValueError, match="min_length must be 2"):
        filt.filter_series(series, sos, min_length=1)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    gaps=st.lists(st.tuples(st.integers(0, 119), st.integers(1, 15)), max_size=6),
    min_length=st.integers(2, 12),
)
def test_any_pattern_of_gaps(gaps: list[tuple[int, int]], min_length: int) -> None:
    """For any gaps: NaN exactly where the input is NaN or a segment is shorter than
    min_length, and every other segment is sosfiltfilt of that segment alone (its padding cut
    to the segment's length - 1)."""
    sos = filt.design(6.0, RATE)
    x = _sine(1.5, 120) * 50 + 200
    for start, length in gaps:
        x[start : start + length] = np.nan
    y, short = filt.filter_series(x[None, :], sos, min_length=min_length)
    np.testing.assert_array_equal(np.isnan(y[0]), np.isnan(x) | _short_mask(x[None, :], min_length)[0])
    finite = np.isfinite(x)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= min_length:
            expected = signal.sosfiltfilt(sos, x[start:stop], padlen=min(9, stop - start - 1))
            np.testing.assert_allclose(y[0, start:stop], expected, atol=1e-9)
        else:
            assert (0, start, stop) in short


def _short_mask(series: np.ndarray, shortest: int) -> np.ndarray:
    """True in the finite segments shorter than ``shortest``, by a loop (the slow way)."""
    out = np.zeros(series.shape, bool)
    for row in range(series.shape[0]):
        k = 0
        while k < series.shape[1]:
            if np.isfinite(series[row, k]):
                end = k
                while end < series.shape[1] and np.isfinite(series[row, end]):
                    end += 1
                out[row, k:end] = end - k < shortest
                k = end
            else:
                k += 1
    return out


def test_degenerate_series() -> None:
    """All NaN: all NaN, nothing reported (no segment); one frame: NaN, reported; no series or
    no samples: an empty result of the same shape."""
    sos = filt.design(6.0, RATE)
    y, short = filt.filter_series(np.full((2, 50), np.nan), sos)
    assert np.isnan(y).all() and short == []
    y, short = filt.filter_series(np.ones((2, 1)), sos)
    assert np.isnan(y).all() and short == [(0, 0, 1), (1, 0, 1)]
    for shape in [(0, 50), (3, 0), (0,)]:
        y, short = filt.filter_series(np.ones(shape), sos)
        assert y.shape == shape and short == []


# -- DataArrays and Datasets ----------------------------------------------------------------


def test_dataset_points_and_chosen_channels() -> None:
    """Points along frame at POINT:RATE; analogs over the flat series at ANALOG:RATE (frame then
    subsample: sosfiltfilt of the reshaped series by hand), only the chosen channels changed."""
    rng = np.random.default_rng(2)
    points = np.cumsum(rng.normal(size=(200, 2, 3)), axis=0) + 100
    analogs = rng.normal(size=(200, 10, 3))
    ds = _trial(points, analogs)
    out = ds.c3d.lowpass(6.0)
    sos = filt.design(6.0, RATE)
    by_hand = signal.sosfiltfilt(sos, ds.points.values.astype(np.float64), axis=0)
    np.testing.assert_allclose(out.points.values, by_hand, atol=1e-4)  # float32 of values ~100
    assert out.points.dtype == np.float32
    assert (
        out.points.attrs["processing"]
        == "Butterworth lowpass 6.0 Hz (two-pass cutoff correction), order 2, forward and backward, at 100 Hz"
    )
    xr.testing.assert_identical(out.analogs, ds.analogs)
    hp = ds.c3d.highpass(30.0, variable="analogs", channels=["A0", "A2"])
    flat = ds.analogs.values.astype(np.float64).reshape(2000, 3)
    expected = signal.sosfiltfilt(filt.design(30.0, 1000.0, btype="highpass"), flat, axis=0).reshape(200, 10, 3)
    np.testing.assert_allclose(hp.analogs.sel(channel=["A0", "A2"]).values, expected[..., [0, 2]], atol=1e-6)
    np.testing.assert_array_equal(hp.analogs.sel(channel="A1").values, ds.analogs.sel(channel="A1").values)
    assert hp.analogs.attrs["processing"].endswith("forward and backward, at 1000 Hz on A0, A2")
    bp = ds.c3d.bandpass((20.0, 200.0), channels="A1")
    expected = signal.sosfiltfilt(filt.design((20.0, 200.0), 1000.0, btype="bandpass"), flat[:, 1])
    np.testing.assert_allclose(bp.analogs.sel(channel="A1").values.reshape(-1), expected, atol=1e-6)
    with pytest.raises(KeyError, match="no analog channel"):
        ds.c3d.lowpass(6.0, variable="analogs", channels=["EMG"])


def test_short_segments_under_each_policy() -> None:
    points = np.ones((100, 2, 3))
    points[3:, 1] = np.nan  # M1 exists for 3 frames only
    ds = _trial(points)
    with pytest.warns(
        c3dxr.C3DWarning,
        match=r"points: 3 segment\(s\) shorter than 10 samples .* M1 x samples 0-2, M1 y samples 0-2, M1 z",
    ):
        out = ds.c3d.lowpass(6.0)
    assert np.isnan(out.points.sel(point="M1")).all()
    np.testing.assert_allclose(out.points.sel(point="M0"), 1.0, atol=1e-6)  # a constant passes unchanged
    with pytest.raises(c3dxr.C3DError, match="shorter than 10 samples"):
        ds.c3d.lowpass(6.0, errors="raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds.c3d.lowpass(6.0, errors="ignore")


def test_a_dataarray_takes_its_rate_from_time() -> None:
    """A DataArray alone: the rate from its time coordinate (frame) or sample_time (the flat
    analog series); one without either needs rate=."""
    ds = _trial(np.cumsum(np.ones((300, 1, 3)), axis=0), np.random.default_rng(3).normal(size=(300, 4, 1)))
    assert filt._rate(ds.points, ("frame",)) == pytest.approx(RATE)
    by_time = filt.butterworth(ds.points, 6.0)
    xr.testing.assert_allclose(by_time, filt.butterworth(ds.points, 6.0, rate=RATE))
    flat = ds.c3d.flat_analogs()  # (sample, channel) with sample_time: 400 Hz
    from_flat = filt.butterworth(flat, 50.0).values
    np.testing.assert_array_equal(from_flat, filt.butterworth(ds.analogs, 50.0).values.reshape(1200, 1))
    np.testing.assert_array_equal(from_flat, filt.butterworth(ds.analogs, 50.0, rate=400.0).values.reshape(1200, 1))
    bare = xr.DataArray(np.zeros(50), dims="t")
    with pytest.raises(ValueError, match="none of frame, sample"):
        filt.butterworth(bare, 6.0)
    with pytest.raises(ValueError, match="sampling rate of the DataArray is unknown"):
        filt.butterworth(bare, 6.0, dim="t")
    assert filt.butterworth(bare, 6.0, dim="t", rate=RATE).shape == (50,)


def test_trial_stacks_and_dask_give_the_numpy_result() -> None:
    """An open_trials-like stack (trial, frame, …), the shorter trial padded with NaN at its
    end, filters each trial as filtering it alone does; dask chunks give the same values, lazily."""
    pytest.importorskip("dask")
    rng = np.random.default_rng(4)
    a = _trial(np.cumsum(rng.normal(size=(120, 2, 3)), axis=0), rng.normal(size=(120, 5, 2)))
    b = _trial(np.cumsum(rng.normal(size=(90, 2, 3)), axis=0), rng.normal(size=(90, 5, 2)))
    stack = xr.concat([a, b.reindex(frame=a.frame)], dim="trial")
    out = stack.c3d.lowpass(6.0).c3d.bandpass((10.0, 200.0), channels="A1")
    for k, alone in enumerate([a, b]):
        expected = alone.c3d.lowpass(6.0).c3d.bandpass((10.0, 200.0), channels="A1")
        got = out.isel(trial=k).sel(frame=alone.frame)
        np.testing.assert_allclose(got.points.values, expected.points.values, atol=1e-4)
        np.testing.assert_allclose(got.analogs.values, expected.analogs.values, atol=1e-6)
    lazy = stack.chunk({"trial": 1, "frame": 40}).c3d.lowpass(6.0).c3d.bandpass((10.0, 200.0), channels="A1")
    assert lazy.points.chunks is not None and lazy.analogs.chunks is not None
    np.testing.assert_array_equal(lazy.points.values, out.points.values)
    np.testing.assert_array_equal(lazy.analogs.values, out.analogs.values)


def test_zero_channels_and_one_frame() -> None:
    ds = _trial(np.ones((1, 1, 3)))  # one frame, no analog channel
    out = ds.c3d.lowpass(6.0, variable="analogs")
    assert out.analogs.shape == (1, 1, 0)
    with pytest.warns(c3dxr.C3DWarning, match="shorter than 10 samples"):
        assert np.isnan(ds.c3d.lowpass(6.0).points).all()


def test_without_scipy_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "scipy.signal", None)  # import scipy.signal now fails
    with pytest.raises(ImportError, match=r'pip install "c3dxr\[analysis\]"'):
        _trial(np.ones((50, 1, 3))).c3d.lowpass(6.0)


# -- a real trial -----------------------------------------------------------------------------


def test_corpus_markers_and_forces(gait_trial: xr.Dataset) -> None:
    """A gait trial: the markers at 6 Hz and the forces at 20 Hz are sosfiltfilt by hand; the
    filter takes out the noise above the cutoff (the high-passed residue is small) and keeps
    the motion (the 1 Hz gait pattern is not changed by more than 1 %)."""
    ds = gait_trial
    out = ds.c3d.lowpass(6.0)
    sos = filt.design(6.0, float(ds.attrs["POINT:RATE"]))
    np.testing.assert_allclose(
        out.points.values, signal.sosfiltfilt(sos, ds.points.values.astype(np.float64), axis=0), atol=1e-3
    )
    forces = ["Fx1", "Fy1", "Fz1", "Fx2", "Fy2", "Fz2"]
    fz = ds.c3d.lowpass(20.0, variable="analogs", channels=forces).analogs
    flat = ds.analogs.sel(channel=forces).values.astype(np.float64).reshape(-1, len(forces))
    expected = signal.sosfiltfilt(filt.design(20.0, float(ds.attrs["ANALOG:RATE"])), flat, axis=0)
    np.testing.assert_allclose(fz.sel(channel=forces).values.reshape(-1, len(forces)), expected, atol=1e-3)
    others = [c for c in ds.channel.values if c not in forces]
    np.testing.assert_array_equal(fz.sel(channel=others).values, ds.analogs.sel(channel=others).values)
