"""The filters, fills and EMG steps against pyomeca and kineticstoolkit on real trials.

Where the definitions match, the numbers agree to float32 precision (c3dxr keeps the file's
float32; the peers compute and return float64).  Where they differ, the test shows the
difference and says why:

- pyomeca filters with ``scipy.signal.filtfilt`` on (b, a) coefficients, c3dxr with
  ``sosfiltfilt`` on second-order sections: the same filter, rounding differently (far below
  float32).  pyomeca has no cutoff correction (c3dxr's ``correct=False``) and no NaN handling:
  one NaN makes ``filtfilt`` return NaN for the whole series.
- kineticstoolkit's ``filters.butter`` is ``sosfiltfilt`` of the same design; over NaN it first
  fills every gap linearly, filters the whole series, then puts the NaN back, where c3dxr filters
  each segment on its own: the two agree away from the gaps and differ next to them.
- kineticstoolkit's ``fill_missing_samples`` interpolates with ``interp1d`` (linear, or the
  not-a-knot cubic spline ``make_interp_spline`` builds, the spline ``CubicSpline`` builds) and
  extrapolates at the edges: c3dxr's ``fill_gaps(edges=True)``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

from tests.support.corpus import corpus_path, corpus_rows, open_corpus

pytest.importorskip("scipy.signal")

GAIT = "anybody/ADL_Gait/2014001_C1_01.c3d"  # 52 markers without gaps, 2 plates, 8 EMG; 100 / 1500 Hz
GAPS = "ezc3d/BTS.c3d"  # 22 markers with gaps, 6 plates, 8 EMG; 100 / 1000 Hz


def _row(name: str) -> dict[str, str]:
    row = next((r for r in corpus_rows() if r["file"] == name), None)
    if row is None:
        pytest.skip(f"corpus file {name} not found")
    return row


def _open(name: str) -> xr.Dataset:
    return open_corpus(_row(name)).load()


# -- pyomeca ----------------------------------------------------------------------------------


def test_pyomeca_low_pass_of_markers_and_forces() -> None:
    """pyomeca's low_pass (order 2) of the markers (6 Hz) and forces (20 Hz), read by pyomeca
    itself (through ezc3d), against c3dxr's lowpass without the cutoff correction."""
    pyomeca = pytest.importorskip("pyomeca")
    ds = _open(GAIT)
    path = str(corpus_path(_row(GAIT)))
    markers = pyomeca.Markers.from_c3d(path).meca.low_pass(order=2, cutoff=6.0)
    ours = ds.c3d.lowpass(6.0, correct=False).points
    theirs = markers.sel(axis=["x", "y", "z"]).transpose("time", "channel", "axis").values
    assert list(markers.channel.values) == list(ds.point.values)
    np.testing.assert_allclose(ours.values, theirs, rtol=0, atol=1e-3)  # float32 of ~1000 mm: 6e-5 steps
    forces = ["Fx1", "Fy1", "Fz1", "Fx2", "Fy2", "Fz2"]
    analogs = pyomeca.Analogs.from_c3d(path, usecols=forces).meca.low_pass(order=2, cutoff=20.0)
    ours_f = ds.c3d.lowpass(20.0, variable="analogs", channels=forces, correct=False).analogs.sel(channel=forces)
    np.testing.assert_allclose(ours_f.values.reshape(-1, 6), analogs.transpose("time", "channel").values, atol=1e-3)


def test_pyomeca_emg_chain() -> None:
    """pyomeca's EMG chain band_pass (20-450 Hz) → abs → low_pass (6 Hz) → normalize (to each
    channel's maximum, in percent) against emg_envelope(correct=False) → emg_normalize.
    pyomeca's documented chain also centres the signal after the band-pass; that step is left
    out of both, since c3dxr's envelope has none (the band-pass already removes the offset)."""
    pyomeca = pytest.importorskip("pyomeca")
    ds = _open(GAIT)
    muscles = [c for c in ds.channel.values.tolist() if c.startswith("R_")]
    raw = pyomeca.Analogs.from_c3d(str(corpus_path(_row(GAIT))), usecols=muscles)
    theirs = (
        raw.meca.band_pass(order=2, cutoff=[20.0, 450.0]).meca.abs().meca.low_pass(order=2, cutoff=6.0).meca.normalize()
    )
    ours = ds.c3d.emg_envelope(muscles, correct=False).c3d.emg_normalize(muscles).analogs.sel(channel=muscles)
    np.testing.assert_allclose(ours.values.reshape(-1, 8), theirs.transpose("time", "channel").values, atol=1e-4)


def test_pyomeca_over_a_gap_is_all_nan() -> None:
    """With NaN in a marker, pyomeca's filtfilt returns NaN for the whole trajectory; c3dxr only
    in the gaps and in the segments too short to filter.  (Every marker of this trial has a
    gap; the values where pyomeca has them are compared on the trial without gaps above.)"""
    pyomeca = pytest.importorskip("pyomeca")
    ds = _open(GAPS)
    markers = pyomeca.Markers.from_c3d(str(corpus_path(_row(GAPS))))
    theirs = markers.meca.low_pass(order=2, cutoff=6.0).sel(axis=["x", "y", "z"]).transpose("time", "channel", "axis")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # c3dxr's report of the short segments
        ours = ds.c3d.lowpass(6.0, correct=False).points
    assert ds.points.isnull().any(["frame", "axis"]).values.all()
    assert np.isnan(theirs.values).all()
    present = np.isfinite(ds.points.values).sum()
    assert np.isfinite(ours.values).sum() > 0.95 * present  # all but the short segments
    np.testing.assert_array_equal(np.isnan(ours.values) >= ds.points.isnull().values, True)  # gaps stay gaps


# -- kineticstoolkit --------------------------------------------------------------------------


def _ktk():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pytest.importorskip("kineticstoolkit")


def _timeseries(ktk, ds: xr.Dataset):  # noqa: ANN001, ANN202 (kineticstoolkit is optional)
    """The markers as a kineticstoolkit TimeSeries, one (frame, 3) entry per marker, float64."""
    points = ds.points.values.astype(np.float64)
    data = {str(label): points[:, k] for k, label in enumerate(ds.point.values)}
    return ktk.TimeSeries(time=np.arange(ds.sizes["frame"]) / float(ds.attrs["POINT:RATE"]), data=data)


def _stack(ds: xr.Dataset, ts) -> np.ndarray:  # noqa: ANN001
    return np.stack([ts.data[str(label)] for label in ds.point.values], axis=1)


def test_kineticstoolkit_butter_without_gaps() -> None:
    """kineticstoolkit's filters.butter (sosfiltfilt of scipy's butter, no correction) equals
    c3dxr's lowpass(correct=False) on a trial without gaps."""
    ktk = _ktk()
    ds = _open(GAIT)
    theirs = _stack(ds, ktk.filters.butter(_timeseries(ktk, ds), 6.0, order=2, btype="lowpass"))
    ours = ds.c3d.lowpass(6.0, correct=False).points.values
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-3)


def test_kineticstoolkit_butter_of_forces_and_emg() -> None:
    """filters.butter over the flat 1500 Hz analog series: the forces low-passed at 20 Hz and
    the EMG band-passed at 20-450 Hz (order 2, no correction) equal c3dxr's lowpass / bandpass."""
    ktk = _ktk()
    ds = _open(GAIT)
    forces = ["Fx1", "Fy1", "Fz1", "Fx2", "Fy2", "Fz2"]
    muscles = [c for c in ds.channel.values.tolist() if c.startswith("R_")]
    flat = ds.c3d.flat_analogs()
    ts = ktk.TimeSeries(time=np.arange(flat.sizes["sample"]) / float(ds.attrs["ANALOG:RATE"]))
    ts.data["forces"] = flat.sel(channel=forces).values.astype(np.float64)
    ts.data["emg"] = flat.sel(channel=muscles).values.astype(np.float64)
    low = ktk.filters.butter(ts.get_subset("forces"), 20.0, order=2, btype="lowpass")
    band = ktk.filters.butter(ts.get_subset("emg"), (20.0, 450.0), order=2, btype="bandpass")
    ours = ds.c3d.lowpass(20.0, variable="analogs", channels=forces, correct=False)
    ours = ours.c3d.bandpass((20.0, 450.0), channels=muscles, correct=False).c3d.flat_analogs()
    np.testing.assert_allclose(
        ours.sel(channel=forces).values, low.data["forces"], atol=1e-3
    )  # N: up to 670, float32 steps of 6e-5
    np.testing.assert_allclose(
        ours.sel(channel=muscles).values, band.data["emg"], atol=1e-9
    )  # V: up to 1e-3, float32 steps of 1e-10


def _distance_to_gap(gone: np.ndarray) -> np.ndarray:
    """(frame, point): frames to the nearest missing frame of the point (inf without one)."""
    n = gone.shape[0]
    frames = np.arange(n)[:, None]
    out = np.full(gone.shape, np.inf)
    for p in range(gone.shape[1]):
        missing = np.flatnonzero(gone[:, p])
        if missing.size:
            out[:, p] = np.abs(frames[:, 0, None] - missing[None, :]).min(axis=1)
    return out


def test_kineticstoolkit_butter_with_gaps() -> None:
    """Over gaps: kineticstoolkit fills them linearly, filters, and puts the NaN back; c3dxr
    filters each segment alone.  Both are NaN in the gaps; 30 frames or more from a gap (where
    the 6 Hz filter's response to what differs, the padding or the interpolated gap, has died
    away) the two agree to 0.02 mm (0.008 mm measured); within 2 frames of a gap they differ by
    up to 21 mm on this trial (measured), the interpolated line through the gap pulling
    kineticstoolkit's values towards it."""
    ktk = _ktk()
    ds = _open(GAPS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kineticstoolkit's "NaNs found", c3dxr's short segments
        theirs = _stack(ds, ktk.filters.butter(_timeseries(ktk, ds), 6.0, order=2, btype="lowpass"))
        ours = ds.c3d.lowpass(6.0, correct=False).points.values
    gone = ds.points.isnull().any("axis").values
    assert np.isnan(theirs[gone]).all() and np.isnan(ours[gone]).all()
    far = (_distance_to_gap(gone) >= 30) & ~gone
    assert far.sum() > 5000  # of 14850 marker-frames
    np.testing.assert_allclose(ours[far], theirs[far], atol=0.02)
    near = (_distance_to_gap(gone) <= 2) & ~gone & np.isfinite(ours).all(-1)
    assert np.abs(ours[near] - theirs[near]).max() > 5.0


@pytest.mark.parametrize("method", ["linear", "cubic"])
def test_kineticstoolkit_fill_missing_samples(method: str) -> None:
    """fill_missing_samples(max_missing_samples=10) against fill_gaps(max_gap=10, edges=True):
    the same samples filled (gaps of up to 10 frames, the edges too, extrapolated), with the
    same values."""
    ktk = _ktk()
    ds = _open(GAPS)
    filled = _timeseries(ktk, ds).fill_missing_samples(10, method=method)
    theirs = _stack(ds, filled)
    out = ds.c3d.fill_gaps(method=method, max_gap=10, edges=True)  # type: ignore[arg-type]
    ours = out.points.values
    gone = ds.points.isnull().any("axis").values
    assert out.points_filled.values.sum() > 20  # the trial has gaps of up to 10 frames to fill
    np.testing.assert_array_equal(np.isnan(ours).any(-1), np.isnan(theirs).any(-1))
    np.testing.assert_array_equal(out.points_filled.values, gone & np.isfinite(theirs).all(-1))
    both = np.isfinite(theirs)
    np.testing.assert_allclose(ours[both], theirs[both], rtol=0, atol=1e-3)
