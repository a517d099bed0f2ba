"""c3dxr.resample: analog data at the point rate, points at the analog rate, the flat analog
series; each against numpy by hand, on synthetic signals with known answers and on the corpus."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr import resample
from tests.support.corpus import corpus_params, corpus_path, corpus_rows

POINT_RATE, SUBSAMPLES = 100.0, 10
ANALOG_RATE = POINT_RATE * SUBSAMPLES


def _trial(analogs: np.ndarray, points: np.ndarray | None = None, *, first: int = 1) -> xr.Dataset:
    """A Dataset of the docs/data-model.md shape from (frame, subsample, channel) analogs and (frame, point, 3) points."""
    n_frames = analogs.shape[0]
    if points is None:
        points = np.zeros((n_frames, 1, 3), np.float32)
    frames = np.arange(first, first + n_frames)
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points.astype(np.float32), {"units": "mm"}),
            "analogs": (("frame", "subsample", "channel"), analogs.astype(np.float32)),
        },
        coords={
            "frame": frames,
            "time": (
                "frame",
                (frames - 1) / POINT_RATE,
                {"units": "s", "long_name": "time of the frame on the EVENT:TIMES clock"},
            ),
            "point": [f"M{k}" for k in range(points.shape[1])],
            "axis": ["x", "y", "z"],
            "subsample": np.arange(analogs.shape[1]),
            "channel": [f"A{k}" for k in range(analogs.shape[2])],
        },
        attrs={"POINT:RATE": np.float32(POINT_RATE), "ANALOG:RATE": np.float32(analogs.shape[1] * POINT_RATE)},
    )


def _sample_times(n_frames: int, first: int = 1) -> np.ndarray:
    """(frame, subsample) analog sample times, by hand."""
    return (
        (np.arange(first, first + n_frames)[:, None] - 1) + np.arange(SUBSAMPLES)[None, :] / SUBSAMPLES
    ) / POINT_RATE


def _sines(n_frames: int, *freqs: float) -> np.ndarray:
    t = _sample_times(n_frames)
    return np.stack([np.sin(2 * np.pi * f * t) for f in freqs], axis=-1)


def _amplitude(signal: np.ndarray, rate: float, freq: float) -> float:
    """Amplitude of ``freq`` in ``signal`` (a whole number of periods), by a DFT at that frequency."""
    t = np.arange(signal.size) / rate
    return float(2 * np.abs(np.mean(signal * np.exp(-2j * np.pi * freq * t))))


# -- analog data at the point rate ----------------------------------------------------------


def test_first_sample_and_mean_of_a_sine() -> None:
    """A 3 Hz sine: the first subsample is the sine at the frame times; the mean over 10
    subsamples has the closed form sin(ωt + ω(M−1)/2fs) · sin(Mω/2fs) / (M sin(ω/2fs))."""
    ds = _trial(_sines(200, 3.0))
    t = ds.time.values
    w, m, fs = 2 * np.pi * 3.0, SUBSAMPLES, ANALOG_RATE
    first = resample.analogs_at_point_rate(ds, "first")
    assert first.dims == ("frame", "channel") and first.dtype == np.float32
    np.testing.assert_allclose(first.sel(channel="A0"), np.sin(w * t), atol=1e-6)
    mean = resample.analogs_at_point_rate(ds)  # "mean" is the default
    expected = np.sin(w * t + w * (m - 1) / (2 * fs)) * np.sin(m * w / (2 * fs)) / (m * np.sin(w / (2 * fs)))
    np.testing.assert_allclose(mean.sel(channel="A0"), expected, atol=1e-6)
    np.testing.assert_array_equal(mean.frame, ds.frame)
    np.testing.assert_array_equal(mean.time, ds.time)


@pytest.mark.parametrize("how", ["mean", "first", "last", "median", "min", "max", "sum", "std", np.nanmax, np.ptp])
def test_every_reducer_against_numpy(how: object) -> None:
    rng = np.random.default_rng(0)
    ds = _trial(rng.normal(size=(30, SUBSAMPLES, 3)))
    values = ds.analogs.values.astype(np.float64)
    by_hand = {
        "mean": values.mean(1),
        "first": values[:, 0],
        "last": values[:, -1],
        "median": np.median(values, 1),
        "min": values.min(1),
        "max": values.max(1),
        "sum": values.sum(1),
        "std": values.std(1),
    }
    expected = by_hand[how] if isinstance(how, str) else how(values, axis=1)  # type: ignore[operator]
    result = resample.analogs_at_point_rate(ds, how)  # type: ignore[arg-type]
    assert result.dims == ("frame", "channel")
    np.testing.assert_allclose(result.values, expected, rtol=1e-5, atol=1e-5)


def test_unknown_reducer() -> None:
    with pytest.raises(ValueError, match="how must be one of"):
        resample.analogs_at_point_rate(_trial(np.zeros((3, SUBSAMPLES, 1))), "mode")


def test_antialias_removes_the_alias() -> None:
    """3 Hz + 230 Hz at 1000 Hz, decimated to 100 Hz: without filtering, 230 Hz folds onto
    30 Hz at full amplitude; the anti-alias filter leaves the 3 Hz sine and no 30 Hz."""
    n_frames = 400  # 4 s: whole periods of 3 Hz and 30 Hz
    ds = _trial(_sines(n_frames, 3.0) + _sines(n_frames, 230.0))
    t = ds.time.values
    plain = resample.analogs_at_point_rate(ds, "first").sel(channel="A0").values.astype(np.float64)
    assert _amplitude(plain, POINT_RATE, 30.0) == pytest.approx(1.0, abs=1e-3)
    filtered = resample.analogs_at_point_rate(ds, "first", antialias=True).sel(channel="A0").values.astype(np.float64)
    assert _amplitude(filtered, POINT_RATE, 30.0) < 1e-3
    assert _amplitude(filtered, POINT_RATE, 3.0) == pytest.approx(1.0, abs=1e-3)
    # within half a kernel (138 samples, 14 frames) of the ends, the padding by odd reflection
    # cannot continue the 230 Hz component: the ends are close, the interior exact
    edge = slice(14, -14)
    np.testing.assert_allclose(filtered[edge], np.sin(2 * np.pi * 3.0 * t[edge]), atol=2e-3)
    np.testing.assert_allclose(filtered, np.sin(2 * np.pi * 3.0 * t), atol=0.1)
    # "mean" after filtering: the filtered sine averaged over the subsamples (closed form above)
    mean = resample.analogs_at_point_rate(ds, antialias=True).sel(channel="A0").values
    w, m, fs = 2 * np.pi * 3.0, SUBSAMPLES, ANALOG_RATE
    expected = np.sin(w * t + w * (m - 1) / (2 * fs)) * np.sin(m * w / (2 * fs)) / (m * np.sin(w / (2 * fs)))
    np.testing.assert_allclose(mean[edge], expected[edge], atol=2e-3)


def test_lowpass_kernel_and_filter_by_hand() -> None:
    """The kernel: unit DC gain, linear phase (symmetric), -6 dB at the cutoff, >= 70 dB down in
    the stop band; the filter: a direct convolution by hand in the interior, constants and ramps
    through unchanged (odd reflection at the ends), a NaN only spoiling its own window."""
    taps, rate, cutoff = 275, 1000.0, 40.0
    kernel = resample.lowpass_kernel(cutoff, rate, taps)
    assert kernel.sum() == pytest.approx(1.0) and np.allclose(kernel, kernel[::-1])
    response = np.abs(np.fft.rfft(kernel, 1 << 16))
    freqs = np.fft.rfftfreq(1 << 16, 1 / rate)
    assert response[np.argmin(np.abs(freqs - cutoff))] == pytest.approx(0.5, abs=0.01)
    assert response[freqs >= cutoff + 5.5 * rate / taps / 2].max() < 10 ** (-70 / 20)
    rng = np.random.default_rng(1)
    x = rng.normal(size=(2000, 3))
    y = resample.lowpass(x, kernel)
    half = taps // 2
    direct = np.stack([np.convolve(x[:, k], kernel, mode="valid") for k in range(3)], axis=-1)
    np.testing.assert_allclose(y[half:-half], direct, atol=1e-10)
    ramp = np.stack([np.full(500, 3.0), np.linspace(-1, 4, 500)], axis=-1)
    np.testing.assert_allclose(resample.lowpass(ramp, kernel), ramp, atol=1e-9)
    x[1000, 1] = np.nan
    y = resample.lowpass(x, kernel)
    assert np.isnan(y[1000 - half : 1000 + half + 1, 1]).all()
    assert not np.isnan(np.delete(y[:, 1], np.s_[1000 - half : 1000 + half + 1])).any()
    assert not np.isnan(y[:, [0, 2]]).any()
    with pytest.raises(ValueError, match="odd"):
        resample.lowpass_kernel(cutoff, rate, 10)
    with pytest.raises(ValueError, match="cutoff"):
        resample.lowpass_kernel(600.0, rate, 11)


# -- the flat analog series ----------------------------------------------------------------


def test_flat_analogs_by_hand_and_back() -> None:
    rng = np.random.default_rng(2)
    ds = _trial(rng.normal(size=(25, SUBSAMPLES, 2)), first=41)
    flat = resample.flat_analogs(ds)
    assert flat.dims == ("sample", "channel") and flat.sizes["sample"] == 25 * SUBSAMPLES
    np.testing.assert_array_equal(flat.values, ds.analogs.values.reshape(-1, 2))
    frames, subs = np.meshgrid(ds.frame.values, np.arange(SUBSAMPLES), indexing="ij")
    np.testing.assert_array_equal(flat.frame, frames.ravel())
    np.testing.assert_array_equal(flat.subsample, subs.ravel())
    np.testing.assert_array_equal(flat.sample, ((frames - 1) * SUBSAMPLES + subs + 1).ravel())
    np.testing.assert_allclose(flat.sample_time, _sample_times(25, 41).ravel(), rtol=0, atol=1e-12)
    assert flat.attrs["ANALOG:RATE"] == ANALOG_RATE
    xr.testing.assert_identical(resample.frame_analogs(flat), ds.analogs)
    # missing samples come back NaN, the frame's time from its other samples
    partial = resample.frame_analogs(flat.drop_isel(sample=[0, 1, 57]))
    assert np.isnan(partial.values[0, :2]).all() and np.isnan(partial.values[5, 7]).all()
    np.testing.assert_allclose(partial.time, ds.time, atol=1e-12)


def test_flat_analogs_through_a_c3d_file(tmp_path: Path) -> None:
    ds = _trial(_sines(50, 3.0, 40.0), first=101)
    c3dxr.to_c3d(ds, tmp_path / "sine.c3d")
    read = c3dxr.open_dataset(tmp_path / "sine.c3d")
    flat = read.c3d.flat_analogs()
    np.testing.assert_allclose(flat.sample_time, _sample_times(50, 101).ravel(), atol=1e-9)
    np.testing.assert_allclose(flat.sel(channel="A1"), np.sin(2 * np.pi * 40.0 * flat.sample_time), atol=1e-6)


# -- points at the analog rate -------------------------------------------------------------


def test_points_at_analog_rate_known_motion_and_gaps() -> None:
    """x = 10 t (linear: interpolation is exact), y a 2 Hz sine (against np.interp), z with a
    gap at frames 20–24: the samples touching a missing frame are NaN, the others are not."""
    n = 60
    t = np.arange(n) / POINT_RATE
    points = np.stack([10 * t, 50 * np.sin(2 * np.pi * 2 * t), np.full(n, 900.0)], axis=-1)[:, None, :]
    points[19:24, 0, 2] = np.nan  # frames 20..24 (first frame 1)
    ds = _trial(np.zeros((n, SUBSAMPLES, 1)), points)
    up = resample.points_at_analog_rate(ds)
    assert up.dims == ("sample", "point", "axis") and up.sizes["sample"] == n * SUBSAMPLES
    st = up.sample_time.values
    inside = st <= t[-1]  # after the last frame: no extrapolation
    assert np.isnan(up.values[~inside]).all()
    np.testing.assert_allclose(up.sel(point="M0", axis="x").values[inside], 10 * st[inside], atol=1e-4)
    y = ds.points.values[:, 0, 1].astype(np.float64)
    np.testing.assert_allclose(up.sel(point="M0", axis="y").values[inside], np.interp(st[inside], t, y), atol=1e-4)
    z = up.sel(point="M0", axis="z").values
    frame_of = up.frame.values
    sub = up.subsample.values
    gap = ((frame_of >= 20) & (frame_of <= 24)) | ((frame_of == 19) & (sub > 0))
    assert np.isnan(z[gap]).all()
    assert not np.isnan(z[~gap & inside]).any()
    assert z[(frame_of == 25) & (sub == 0)] == 900.0  # the first frame after the gap is itself
    # lines up with the flat analog series; the (frame, subsample) layout holds the same values
    flat = resample.flat_analogs(ds)
    np.testing.assert_array_equal(up.sample, flat.sample)
    np.testing.assert_array_equal(up.sample_time, flat.sample_time)
    framed = resample.points_at_analog_rate(ds, flat=False)
    assert framed.dims == ("frame", "subsample", "point", "axis")
    np.testing.assert_array_equal(framed.values.reshape(up.shape), up.values)


def test_interpolate_snaps_to_a_sample_near_a_gap() -> None:
    """A time a few microseconds off a frame (float32 event times) takes that frame's value even
    when the neighbouring frame is missing; outside the samples is NaN."""
    times = np.arange(5) / 100.0
    values = np.array([0.0, 1.0, np.nan, 3.0, 4.0])
    new = np.array([0.01 + 2e-7, 0.015, 0.03 - 2e-7, 0.035, -0.001, 0.0401, 0.04 + 1e-8])
    out = resample.interpolate(values, times, new)
    np.testing.assert_allclose(out, [1.0, np.nan, 3.0, 3.5, np.nan, np.nan, 4.0], rtol=1e-15)


# -- the corpus ----------------------------------------------------------------------------


def _open(row: dict[str, str]) -> xr.Dataset:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", c3dxr.C3DWarning)
            return c3dxr.open_dataset(corpus_path(row)).load()
    except c3dxr.C3DError as error:
        pytest.skip(f"not readable: {error}")


ANALOG_ROWS = [r for r in corpus_rows() if int(r["n_analog_channels"] or 0) > 0 and int(r["n_frames"] or 0) > 0]
POINT_ROWS = [r for r in corpus_rows() if int(r["n_points"] or 0) > 0 and int(r["n_analog_channels"] or 0) > 0]


@pytest.mark.parametrize("row", corpus_params(ANALOG_ROWS))
def test_corpus_analogs_at_point_rate(row: dict[str, str]) -> None:
    """Mean and first subsample against numpy on the stored samples; the flat series against a
    reshape and sample times by hand; the round trip back to frames identical."""
    ds = _open(row)
    raw = ds.analogs.values.astype(np.float64)  # (frame, subsample, channel)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN frames
        np.testing.assert_allclose(
            resample.analogs_at_point_rate(ds).values, np.nanmean(raw, axis=1), rtol=1e-5, atol=1e-5
        )
    np.testing.assert_array_equal(resample.analogs_at_point_rate(ds, "first").values, ds.analogs.values[:, 0])
    flat = resample.flat_analogs(ds)
    np.testing.assert_array_equal(flat.values, ds.analogs.values.reshape(-1, ds.sizes["channel"]))
    n_sub = ds.sizes["subsample"]
    rate = float(ds.attrs.get("ANALOG:RATE") or 0) or resample.point_rate(ds) * n_sub
    by_hand = (ds.time.values[:, None] + np.arange(n_sub)[None, :] / rate).ravel()
    np.testing.assert_allclose(flat.sample_time.values, by_hand, rtol=0, atol=1e-9)
    xr.testing.assert_identical(resample.frame_analogs(flat), ds.analogs)
    if n_sub > 1 and ds.sizes["frame"] > 1:
        filtered = resample.analogs_at_point_rate(ds, "first", antialias=True)
        assert filtered.shape == (ds.sizes["frame"], ds.sizes["channel"])
        # a channel without NaN stays finite
        clean = ~np.isnan(raw).any(axis=(0, 1))
        assert np.isfinite(filtered.values[:, clean]).all()


@pytest.mark.parametrize("row", corpus_params(POINT_ROWS))
def test_corpus_points_at_analog_rate(row: dict[str, str]) -> None:
    """Against np.interp per coordinate on the frame times, with NaN wherever a bracketing frame
    is missing (np.interp of the missing-frame indicator above 0)."""
    ds = _open(row)
    if ds.sizes["frame"] < 2:
        pytest.skip("one frame")
    up = resample.points_at_analog_rate(ds)
    t, st = ds.time.values, up.sample_time.values
    values = ds.points.values.reshape(ds.sizes["frame"], -1).astype(np.float64)
    got = up.values.reshape(up.sizes["sample"], -1)
    columns = range(values.shape[1]) if values.shape[1] <= 60 else range(0, values.shape[1], values.shape[1] // 60)
    inside = st <= t[-1]
    for k in columns:
        column = values[:, k]
        gone = np.isnan(column)
        expected = np.interp(st, t, np.where(gone, 0.0, column))
        expected[(np.interp(st, t, gone.astype(float)) > 0) | ~inside] = np.nan
        np.testing.assert_allclose(got[:, k], expected, rtol=1e-6, atol=1e-3, err_msg=f"column {k}")


@pytest.mark.parametrize(
    ("cutoff", "rate", "taps"), [(40.0, 1000.0, 275), (0.4 * 60, 1080.0, 495), (10.0, 100.0, 1), (5.0, 200.0, 31)]
)
def test_lowpass_kernel_is_scipys_windowed_sinc(cutoff: float, rate: float, taps: int) -> None:
    """The anti-alias kernel, written in numpy so that resampling needs no scipy, is scipy's
    own design: firwin with a Blackman window (a windowed sinc scaled to unit gain at 0 Hz),
    for the taps and cutoffs analogs_at_point_rate chooses (275 at 1000 / 100 Hz, 495 at
    1080 / 60 Hz) and others."""
    signal = pytest.importorskip("scipy.signal")
    expected = signal.firwin(taps, cutoff, window="blackman", fs=rate)
    np.testing.assert_allclose(resample.lowpass_kernel(cutoff, rate, taps), expected, rtol=0, atol=1e-15)


def test_antialias_works_without_scipy() -> None:
    """Resampling needs no scipy: in a fresh interpreter where importing scipy fails, the
    anti-alias filter still runs (and the filters of c3dxr.analysis.filter name the extra)."""
    import subprocess
    import sys

    code = """
import sys
class NoScipy:
    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ImportError("scipy is blocked")
sys.meta_path.insert(0, NoScipy())
import numpy as np, xarray as xr
import c3dxr
ds = xr.Dataset({"analogs": (("frame", "subsample", "channel"), np.ones((50, 10, 1), np.float32))},
                attrs={"POINT:RATE": 100.0, "ANALOG:RATE": 1000.0})
out = ds.c3d.analogs_at_point_rate(antialias=True)
assert np.allclose(out.values, 1.0), out.values
try:
    ds.c3d.lowpass(20.0, variable="analogs")
except ImportError as exc:
    assert 'pip install "c3dxr[analysis]"' in str(exc), exc
else:
    raise AssertionError("the filter ran without scipy")
assert not any(m == "scipy" or m.startswith("scipy.") for m in sys.modules)
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
