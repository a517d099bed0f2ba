"""c3dxr.analysis.emg: rectification, envelope, moving RMS and normalisation, by hand with numpy
and scipy, on synthetic EMG with known answers and on a real trial's EMG channels."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr.analysis import emg

signal = pytest.importorskip("scipy.signal")

POINT_RATE, SUB = 100.0, 20
ANALOG_RATE = POINT_RATE * SUB


def _trial(analogs: np.ndarray, labels: list[str]) -> xr.Dataset:
    """(frame, subsample, channel) analogs at 100 Hz × 20 as a Dataset, units V."""
    n = analogs.shape[0]
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), np.zeros((n, 0, 3), np.float32)),
            "analogs": (("frame", "subsample", "channel"), analogs.astype(np.float32)),
        },
        coords={
            "frame": np.arange(1, n + 1),
            "time": ("frame", np.arange(n) / POINT_RATE),
            "channel": labels,
            "units": ("channel", ["V"] * len(labels)),
            "axis": ["x", "y", "z"],
        },
        attrs={"POINT:RATE": POINT_RATE, "ANALOG:RATE": ANALOG_RATE},
    )


def _bursts(n_frames: int = 400, seed: int = 0) -> np.ndarray:
    """(frame, subsample, 2): noise bursts (a 1 Hz half-sine envelope of 1 mV) and a force-like
    channel, at 2000 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames * SUB) / ANALOG_RATE
    burst = 1e-3 * np.abs(np.sin(np.pi * t)) * rng.normal(size=t.size)
    force = 700 * np.clip(np.sin(2 * np.pi * t), 0, None)
    return np.stack([burst, force], -1).reshape(n_frames, SUB, 2)


def test_rectify_and_the_other_channels() -> None:
    ds = _trial(_bursts(), ["EMG", "Fz"])
    out = ds.c3d.emg_rectify("EMG")
    np.testing.assert_array_equal(out.analogs.sel(channel="EMG").values, np.abs(ds.analogs.sel(channel="EMG").values))
    np.testing.assert_array_equal(out.analogs.sel(channel="Fz").values, ds.analogs.sel(channel="Fz").values)
    with pytest.raises(KeyError, match="no analog channel"):
        ds.c3d.emg_rectify(["EMG1"])


def test_envelope_is_the_scipy_chain_by_hand() -> None:
    """Band-pass 20-450 Hz, rectify, low-pass 6 Hz, each sosfiltfilt of scipy's butter over the
    flat 2000 Hz series (correct=False: scipy's own cutoffs); the envelope of a burst whose
    amplitude follows |sin(πt)| follows it too (correlation > 0.95)."""
    ds = _trial(_bursts(), ["EMG", "Fz"])
    out = ds.c3d.emg_envelope("EMG", correct=False)
    flat = ds.analogs.sel(channel="EMG").values.astype(np.float64).reshape(-1)
    band = signal.sosfiltfilt(signal.butter(2, (20.0, 450.0), "bandpass", output="sos", fs=ANALOG_RATE), flat)
    by_hand = signal.sosfiltfilt(signal.butter(2, 6.0, output="sos", fs=ANALOG_RATE), np.abs(band))
    np.testing.assert_allclose(out.analogs.sel(channel="EMG").values.reshape(-1), by_hand, rtol=1e-5, atol=1e-10)
    np.testing.assert_array_equal(out.analogs.sel(channel="Fz").values, ds.analogs.sel(channel="Fz").values)
    t = np.arange(flat.size) / ANALOG_RATE
    assert np.corrcoef(by_hand, np.abs(np.sin(np.pi * t)))[0, 1] > 0.95
    no_band = ds.c3d.emg_envelope("EMG", band=None, correct=False)
    expected = signal.sosfiltfilt(signal.butter(2, 6.0, output="sos", fs=ANALOG_RATE), np.abs(flat))
    np.testing.assert_allclose(no_band.analogs.sel(channel="EMG").values.reshape(-1), expected, rtol=1e-5, atol=1e-10)
    with pytest.raises(ValueError, match="between 0 and 50.0 Hz"):
        slow = _trial(np.zeros((10, 1, 1)), ["EMG"]).assign_attrs({"ANALOG:RATE": POINT_RATE})
        slow.c3d.emg_envelope("EMG")  # 100 Hz cannot hold 20-450 Hz


def test_moving_rms_by_a_loop() -> None:
    """The centred window by a Python loop (the window cut at the ends, NaN when it holds a
    NaN); the RMS of a sine over whole periods is amplitude / √2."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=(2, 61))
    x[1, 30] = np.nan
    n = 7
    got = emg.moving_rms_values(x, n)
    for row in range(2):
        for k in range(61):
            window = x[row, max(0, k - 3) : k + 4]
            assert got[row, k] == pytest.approx(np.sqrt(np.mean(window**2)), nan_ok=True, rel=1e-12)
    assert np.isnan(got[1, 27:34]).all() and np.isfinite(got[1, :27]).all()
    assert emg.window_samples(0.05, 2000.0) == 101 and emg.window_samples(0.01, 100.0) == 1
    assert emg.window_samples(0.02, 100.0) == 3  # 2 samples, rounded up to odd
    with pytest.raises(ValueError, match="positive number of seconds"):
        emg.window_samples(0.0, 100.0)
    t = np.arange(400 * SUB) / ANALOG_RATE
    sine = 2e-3 * np.sin(2 * np.pi * 50 * t).reshape(400, SUB, 1)  # 50 Hz: 0.1 s windows hold 5 periods
    rms = _trial(sine, ["EMG"]).c3d.emg_rms("EMG", window=0.1).analogs.values.reshape(-1)
    # 201 samples: 5 periods (a sum of squares of 100 A²) and one sample more, whose square is
    # 0 to A²: the mean square is A²/2 · (200 to 202) / 201
    ratio = rms[200:-200] / (2e-3 / np.sqrt(2))
    assert ratio.min() >= np.sqrt(200 / 201) - 1e-6 and ratio.max() <= np.sqrt(202 / 201) + 1e-6


def test_normalize_to_the_trial_a_reference_and_numbers() -> None:
    """To the trial's own maximum (the peak becomes 100 %), to a separate MVC trial's maximum,
    to given numbers; units become %; a zero reference is refused."""
    ds = _trial(np.abs(_bursts()), ["EMG", "Fz"])
    out = ds.c3d.emg_normalize("EMG")
    values = ds.analogs.sel(channel="EMG").values.astype(np.float64)
    np.testing.assert_allclose(out.analogs.sel(channel="EMG").values, values / values.max() * 100, rtol=1e-6)
    assert out.units.values.tolist() == ["%", "V"]
    mvc = _trial(np.abs(_bursts(seed=5)) * 3, ["EMG", "Fz"])
    to_mvc = ds.c3d.emg_normalize("EMG", reference=mvc)
    peak = float(mvc.analogs.sel(channel="EMG").max())
    np.testing.assert_allclose(to_mvc.analogs.sel(channel="EMG").values, values / peak * 100, rtol=1e-6)
    given = ds.c3d.emg_normalize(["EMG"], reference={"EMG": 2e-3}, scale=1.0)
    np.testing.assert_allclose(given.analogs.sel(channel="EMG").values, values / 2e-3, rtol=1e-6)
    assert given.units.values.tolist() == ["1/1", "V"]
    with pytest.raises(c3dxr.C3DError, match=r"reference of channel\(s\) \['EMG'\] is 0"):
        ds.c3d.emg_normalize("EMG", reference=0.0)
    with pytest.raises(KeyError, match="no value for channel"):
        ds.c3d.emg_normalize("EMG", reference={"Fz": 1.0})


def test_trial_stacks_and_dask() -> None:
    """A stack normalises each trial to its own maximum; envelopes of a stack equal each trial's
    alone (the shorter one NaN-padded at its end); dask gives the same values."""
    pytest.importorskip("dask")
    a, b = _trial(_bursts(200, 1), ["EMG", "Fz"]), _trial(_bursts(150, 2), ["EMG", "Fz"])
    stack = xr.concat([a, b.reindex(frame=a.frame)], dim="trial")
    env = stack.c3d.emg_envelope("EMG").c3d.emg_normalize("EMG")
    for k, alone in enumerate([a, b]):
        expected = alone.c3d.emg_envelope("EMG").c3d.emg_normalize("EMG")
        got = env.isel(trial=k).sel(frame=alone.frame)
        np.testing.assert_allclose(got.analogs.values, expected.analogs.values, rtol=1e-5, atol=1e-9)
    lazy = stack.chunk({"trial": 1}).c3d.emg_envelope("EMG").c3d.emg_rms("EMG").c3d.emg_normalize("EMG")
    assert lazy.analogs.chunks is not None
    eager = env.c3d.emg_rms("EMG").c3d.emg_normalize("EMG")
    np.testing.assert_allclose(lazy.analogs.values, eager.analogs.values, rtol=1e-6)


def test_corpus_emg_envelopes(gait_trial: xr.Dataset) -> None:
    """Eight EMG channels of a real gait trial (1500 Hz): the envelopes are the scipy chain by
    hand at the corrected cutoffs (Winter's C for order 2 and two passes), non-negative up to
    the low-pass's undershoot, and normalised peaks are 100 %."""
    ds = gait_trial
    muscles = [c for c in ds.channel.values.tolist() if c.startswith("R_")]
    assert len(muscles) == 8
    out = ds.c3d.emg_envelope(muscles).c3d.emg_normalize(muscles)
    fs = float(ds.attrs["ANALOG:RATE"])
    c = (np.sqrt(2) - 1) ** 0.25
    w_lo, w_hi = np.tan(np.pi * 20 / fs), np.tan(np.pi * 450 / fs)  # the band's edges, prewarped
    width, centre = (w_hi - w_lo) / c, w_lo * w_hi
    lo = (-width + np.sqrt(width**2 + 4 * centre)) / 2
    edges = fs / np.pi * np.arctan([lo, lo + width])
    low = fs / np.pi * np.arctan(np.tan(np.pi * 6 / fs) / c)
    flat = ds.analogs.sel(channel=muscles).values.astype(np.float64).reshape(-1, 8)
    band = signal.sosfiltfilt(signal.butter(2, edges, "bandpass", output="sos", fs=fs), flat, axis=0)
    env = signal.sosfiltfilt(signal.butter(2, low, output="sos", fs=fs), np.abs(band), axis=0)
    expected = env / env.max(axis=0) * 100
    np.testing.assert_allclose(out.analogs.sel(channel=muscles).values.reshape(-1, 8), expected, rtol=1e-4, atol=1e-4)
    assert out.analogs.sel(channel=muscles).max().item() == pytest.approx(100, rel=1e-6)


def test_degenerate_input() -> None:
    """No channel, no channel chosen, an all-NaN channel, a trial shorter than the filters need:
    a defined result or a clear error."""
    empty = _trial(np.zeros((10, SUB, 0)), [])
    assert empty.c3d.emg_envelope([]).analogs.shape == (10, SUB, 0)
    assert empty.c3d.emg_rms([]).analogs.shape == (10, SUB, 0)
    assert empty.c3d.emg_normalize([]).analogs.shape == (10, SUB, 0)
    ds = _trial(_bursts(50), ["EMG", "Fz"])
    xr.testing.assert_identical(ds.c3d.emg_envelope([]), ds)
    lost = _trial(np.full((50, SUB, 1), np.nan), ["EMG"])
    assert np.isnan(lost.c3d.emg_envelope("EMG").analogs).all()  # no segment: nothing to report
    assert np.isnan(lost.c3d.emg_rms("EMG").analogs).all()
    with pytest.raises(c3dxr.C3DError, match="is 0, negative or NaN"):
        lost.c3d.emg_normalize("EMG")
    short = _trial(_bursts(50)[:1, :10, :1], ["EMG"])  # 10 samples: fewer than the band-pass's 16
    with pytest.warns(c3dxr.C3DWarning, match="shorter than 16 samples"):
        assert np.isnan(short.c3d.emg_envelope("EMG").analogs).all()
