"""c3dxr.analysis.fill: gaps cut out of known trajectories and filled, within stated errors;
the mask, the residuals and what to_c3d writes; trial stacks, dask and degenerate input."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import c3dxr

interpolate = pytest.importorskip("scipy.interpolate")

RATE = 100.0


def _trial(points: np.ndarray, *, residual: float = 1.5) -> xr.Dataset:
    """(frame, point, 3) points as a Dataset with residuals (NaN where missing) and camera masks."""
    n, p = points.shape[:2]
    gone = np.isnan(points).any(-1)
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points.astype(np.float32), {"units": "mm"}),
            "residuals": (("frame", "point"), np.where(gone, np.nan, residual).astype(np.float32)),
            "camera_masks": (("frame", "point"), np.where(gone, 0, 0b101).astype(np.uint8)),
            "analogs": (("frame", "subsample", "channel"), np.zeros((n, 1, 0), np.float32)),
        },
        coords={
            "frame": np.arange(1, n + 1),
            "time": ("frame", np.arange(n) / RATE),
            "point": [f"M{k}" for k in range(p)],
            "axis": ["x", "y", "z"],
        },
        attrs={"POINT:RATE": RATE, "POINT:SCALE": np.float32(-0.1)},
    )


def _smooth(n: int = 300) -> np.ndarray:
    """(frame, 1, 3): 100 mm sines at 1 Hz (and 0.5 Hz) about (500, 200, 900) mm."""
    t = np.arange(n) / RATE
    xyz = np.stack(
        [500 + 100 * np.sin(2 * np.pi * t), 200 + 100 * np.cos(2 * np.pi * t), 900 + 100 * np.sin(np.pi * t)], -1
    )
    return xyz[:, None, :]


def test_linear_and_cubic_within_their_error_bounds() -> None:
    """A 10-frame gap (frames 101-110) in 100 mm, 1 Hz sines.  Linear: the line between frames
    100 and 111 (np.interp by hand), off the truth by at most max|f''| · h² / 8 =
    100·(2π)²·0.11² / 8 = 5.97 mm.  Cubic: scipy's not-a-knot CubicSpline through the valid
    frames by hand; the cubic spline's error bound 5/384 · max|f''''| · h⁴ with h = 0.11 s gives
    5/384 · 100·(2π)⁴ · 0.11⁴ = 0.30 mm."""
    truth = _smooth()
    cut = truth.copy()
    cut[100:110] = np.nan
    ds = _trial(cut)
    linear = ds.c3d.fill_gaps(method="linear")
    frames = np.arange(300)
    valid = np.isfinite(cut[:, 0, 0])
    by_hand = np.stack([np.interp(frames, frames[valid], cut[valid, 0, k]) for k in range(3)], -1)
    np.testing.assert_allclose(linear.points.values[:, 0], by_hand, atol=1e-4)
    bound = 100 * (2 * np.pi) ** 2 * 0.11**2 / 8
    assert np.abs(linear.points.values[:, 0] - truth[:, 0]).max() <= bound
    cubic = ds.c3d.fill_gaps(method="cubic")
    spline = interpolate.CubicSpline(frames[valid], cut[valid, 0], axis=0)
    np.testing.assert_allclose(cubic.points.values[100:110, 0], spline(frames[100:110]), atol=1e-4)
    assert np.abs(cubic.points.values[:, 0] - truth[:, 0]).max() <= 5 / 384 * 100 * (2 * np.pi) ** 4 * 0.11**4
    for out in (linear, cubic):
        np.testing.assert_array_equal(out.points_filled.values[:, 0], ~valid)
        np.testing.assert_array_equal(out.points.values[valid], ds.points.values[valid])  # measured frames untouched


def test_max_gap_and_edges() -> None:
    """Gaps longer than max_gap stay; gaps at the first or last frame stay unless edges=True,
    which extrapolates (the line through the two nearest frames)."""
    cut = _smooth(200)
    cut[:3] = np.nan  # an edge gap of 3
    cut[50:55] = np.nan  # 5 frames
    cut[100:120] = np.nan  # 20 frames
    cut[-2:] = np.nan  # an edge gap of 2
    ds = _trial(cut)
    out = ds.c3d.fill_gaps(max_gap=10)
    filled = out.points_filled.values[:, 0]
    assert filled[50:55].all() and filled.sum() == 5
    assert np.isnan(out.points.values[100:120]).all() and np.isnan(out.points.values[:3]).all()
    every = ds.c3d.fill_gaps(max_gap=None, edges=True)
    assert every.points_filled.values.sum() == 30 and not np.isnan(every.points.values).any()
    x = cut[3:5, 0, 0].astype(np.float32).astype(np.float64)  # frames 3 and 4, as stored
    np.testing.assert_allclose(every.points.values[:3, 0, 0], x[0] - (x[1] - x[0]) * np.arange(3, 0, -1), atol=1e-3)
    assert ds.c3d.fill_gaps(max_gap=0).points_filled.values.sum() == 0
    with pytest.raises(ValueError, match="max_gap must be"):
        ds.c3d.fill_gaps(max_gap=-1)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    gaps=st.lists(st.tuples(st.integers(0, 79), st.integers(1, 12)), max_size=5),
    max_gap=st.integers(0, 12),
)
def test_linear_fill_of_any_gaps(gaps: list[tuple[int, int]], max_gap: int) -> None:
    """For any gaps: exactly the interior runs of at most max_gap missing frames are filled,
    with np.interp's values; the measured frames and the other gaps are left as they were."""
    x = _smooth(80)
    for start, length in gaps:
        x[start : start + length] = np.nan
    out = _trial(x).c3d.fill_gaps(max_gap=max_gap)
    gone = np.isnan(x[:, 0, 0])
    expected_mask = np.zeros(80, bool)
    k = 0
    while k < 80:  # the runs of missing frames, by a loop
        if gone[k]:
            end = k
            while end < 80 and gone[end]:
                end += 1
            expected_mask[k:end] = 0 < k and end < 80 and end - k <= max_gap
            k = end
        else:
            k += 1
    np.testing.assert_array_equal(out.points_filled.values[:, 0], expected_mask)
    stored = x.astype(np.float32).astype(np.float64)[:, 0]
    frames = np.arange(80)
    for axis in range(3):
        values = out.points.values[:, 0, axis]
        if expected_mask.any():
            by_hand = np.interp(frames[expected_mask], frames[~gone], stored[~gone, axis])
            np.testing.assert_allclose(values[expected_mask], by_hand, atol=1e-3)
        np.testing.assert_array_equal(np.isnan(values), gone & ~expected_mask)
        np.testing.assert_array_equal(values[~gone], x[~gone, 0, axis].astype(np.float32))


def test_pattern_fill_follows_the_donor() -> None:
    """A target moving as the donor plus an offset that drifts linearly is recovered exactly
    (the fill blends the offsets before and after the gap linearly); the donor's own gap in
    the target's gap leaves it unfilled and is reported."""
    donor = _smooth()[:, 0]
    drift = np.array([30.0, -20.0, 5.0]) + np.arange(300)[:, None] * np.array([0.05, 0.0, -0.02])
    target = donor + drift
    points = np.stack([donor, target], axis=1)
    points[140:160, 1] = np.nan
    ds = _trial(points)
    out = ds.c3d.fill_gaps(method="pattern", donor="M0", points="M1", max_gap=30)
    np.testing.assert_allclose(out.points.values[140:160, 1], target[140:160], atol=1e-3)  # float32 of ~1000 mm
    assert out.points_filled.values[:, 1].sum() == 20 and not out.points_filled.values[:, 0].any()
    points[150, 0] = np.nan
    with pytest.warns(
        c3dxr.C3DWarning, match=r"1 gap\(s\) not filled \(pattern\): M1 frames 140-159 .* donor is missing"
    ):
        left = _trial(points).c3d.fill_gaps(method="pattern", donor={"M1": "M0"}, max_gap=30)
    assert np.isnan(left.points.values[140:160, 1]).all()
    with pytest.raises(c3dxr.C3DError, match="not filled"):
        _trial(points).c3d.fill_gaps(method="pattern", donor="M0", max_gap=30, errors="raise")
    with pytest.raises(ValueError, match="needs donor="):
        ds.c3d.fill_gaps(method="pattern")
    with pytest.raises(KeyError, match="no point 'XX' \\(donor\\)"):
        ds.c3d.fill_gaps(method="pattern", donor="XX")


def _rigid_cluster(n: int = 300, noise: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Four markers of a rigid body turning about two axes and translating; (frame, 4, 3)
    positions with Gaussian noise of ``noise`` mm, and the noiseless truth."""
    body = np.array([[0.0, 0.0, 0.0], [120.0, 0.0, 0.0], [0.0, 80.0, 0.0], [40.0, 30.0, 60.0]])
    t = np.arange(n) / RATE
    a, b = 0.8 * np.sin(2 * np.pi * 0.5 * t), 0.4 * t
    rz = np.stack([np.cos(a), -np.sin(a), 0 * a, np.sin(a), np.cos(a), 0 * a, 0 * a, 0 * a, 1 + 0 * a], -1).reshape(
        n, 3, 3
    )
    rx = np.stack([1 + 0 * b, 0 * b, 0 * b, 0 * b, np.cos(b), -np.sin(b), 0 * b, np.sin(b), np.cos(b)], -1).reshape(
        n, 3, 3
    )
    origin = np.stack([1000 * t, 300 + 50 * np.sin(2 * np.pi * t), 900 + 0 * t], -1)
    truth = np.einsum("kij,kjl,ml->kmi", rz, rx, body) + origin[:, None, :]
    rng = np.random.default_rng(seed)
    return truth + rng.normal(scale=noise, size=truth.shape), truth


def test_rigid_body_fill_is_exact_for_a_rigid_cluster() -> None:
    """A marker of a rigid cluster removed for 40 frames while the body turns by up to 46°: the
    fill from the other three is exact (to float32 of positions ~3000 mm) without noise; with
    0.1 mm of noise on every marker it is within 0.5 mm (the least-squares pose from three
    noisy markers carries the noise of each, a few times 0.1 mm at the marker's lever arm)."""
    measured, truth = _rigid_cluster()
    cut = measured.copy()
    cut[100:140, 3] = np.nan
    out = _trial(cut).c3d.fill_gaps(method="rigid", cluster=["M0", "M1", "M2", "M3"], max_gap=40)
    np.testing.assert_allclose(out.points.values[100:140, 3], truth[100:140, 3], atol=2e-3)
    noisy, truth = _rigid_cluster(noise=0.1, seed=1)
    cut = noisy.copy()
    cut[100:140, 3] = np.nan
    out = _trial(cut).c3d.fill_gaps(method="rigid", cluster=["M0", "M1", "M2", "M3"], max_gap=40)
    assert np.abs(out.points.values[100:140, 3] - truth[100:140, 3]).max() < 0.5
    assert out.points_filled.values.sum() == 40
    # an edge gap uses the one reference it has
    cut = measured.copy()
    cut[:20, 0] = np.nan
    edge = _trial(cut).c3d.fill_gaps(method="rigid", cluster=["M0", "M1", "M2", "M3"], edges=True, max_gap=20)
    np.testing.assert_allclose(edge.points.values[:20, 0], truth[:20, 0], atol=2e-3)
    # two of the others missing too: fewer than three markers, reported
    cut[5:10, 1:3] = np.nan
    with pytest.warns(c3dxr.C3DWarning, match="1 cluster markers present throughout"):
        _trial(cut).c3d.fill_gaps(method="rigid", cluster=["M0", "M1", "M2", "M3"], points="M0", edges=True, max_gap=20)
    with pytest.raises(ValueError, match="cluster of 4 or more"):
        _trial(cut).c3d.fill_gaps(method="rigid", cluster=["M0", "M1", "M2"])


def test_what_to_c3d_writes_for_filled_samples(tmp_path: Path) -> None:
    """Filled samples get residual 0 and camera mask 0 (the measured ones keep theirs); to_c3d
    writes them as valid points with residual byte 0, which the format reserves for computed
    points, so the file read back tells them apart: residual 0 filled, > 0 measured, NaN missing."""
    cut = _smooth()
    cut[100:110] = np.nan
    cut[200:250] = np.nan  # too long: stays missing
    out = _trial(cut).c3d.fill_gaps()
    assert (out.residuals.values[100:110] == 0).all() and (out.camera_masks.values[100:110] == 0).all()
    assert (out.residuals.values[:100] == np.float32(1.5)).all() and (out.camera_masks.values[:100] == 5).all()
    out.c3d.to_c3d(tmp_path / "filled.c3d")
    back = c3dxr.open_dataset(tmp_path / "filled.c3d")
    residual = back.residuals.values[:, 0]
    np.testing.assert_array_equal(residual == 0, out.points_filled.values[:, 0])
    assert np.isnan(residual[200:250]).all() and (residual[:100] > 0).all()
    np.testing.assert_allclose(back.points.values[100:110], out.points.values[100:110], atol=1e-4)
    # a second fill keeps the first's marks
    again = out.c3d.fill_gaps(max_gap=None)
    assert again.points_filled.values[:, 0].sum() == 60


def test_corpus_gaps_cut_and_filled(gait_trial: xr.Dataset) -> None:
    """Gaps of 10 frames cut out of a real gait trial's pelvis markers and filled by each method:
    the errors against the recorded positions, as measured on this trial (the pelvis moves
    ~1.3 m/s forward and ~30 mm up and down; its four markers are rigid up to skin motion)."""
    ds = gait_trial
    pelvis = ["L_IAS", "L_IPS", "R_IPS", "R_IAS"]
    cut = ds.copy(deep=True)
    cut["points"].loc[{"point": "R_IAS"}] = cut.points.sel(point="R_IAS").where((cut.frame < 150) | (cut.frame > 159))
    truth = ds.points.sel(point="R_IAS", frame=slice(150, 159)).values
    errors = {}
    for method, options in [
        ("linear", {}),
        ("cubic", {}),
        ("pattern", {"donor": "L_IAS", "points": "R_IAS"}),
        ("rigid", {"cluster": pelvis}),
    ]:
        out = cut.c3d.fill_gaps(method=method, **options)  # type: ignore[arg-type]
        got = out.points.sel(point="R_IAS", frame=slice(150, 159)).values
        errors[method] = float(np.abs(got - truth).max())
    # measured: linear 0.77 mm, cubic 0.26 mm, pattern 0.58 mm, rigid 1.04 mm (the distance
    # between the two ASIS markers varies from 240.4 to 245.2 mm over the trial: skin motion,
    # which a rigid-body fill cannot follow); the bounds leave about half as much again
    assert errors["linear"] < 1.2 and errors["cubic"] < 0.4 and errors["pattern"] < 0.9 and errors["rigid"] < 1.6


def test_trial_stacks_and_dask() -> None:
    """Each trial of a stack is filled on its own (the shorter trial's NaN tail is an edge gap,
    left alone); dask-backed points give the same values."""
    pytest.importorskip("dask")
    a, b = _smooth(120), _smooth(90) + 10
    a[40:45] = np.nan
    b[60:63] = np.nan
    stack = xr.concat([_trial(a), _trial(b).reindex(frame=np.arange(1, 121))], dim="trial")
    out = stack.c3d.fill_gaps(method="cubic")
    for k, alone in enumerate([_trial(a), _trial(b)]):
        expected = alone.c3d.fill_gaps(method="cubic")
        np.testing.assert_array_equal(out.points.isel(trial=k).sel(frame=alone.frame).values, expected.points.values)
    assert out.points_filled.dims == ("trial", "frame", "point") and out.points_filled.values.sum() == 8
    assert np.isnan(out.points.isel(trial=1).values[90:]).all()
    lazy = stack.chunk({"trial": 1}).c3d.fill_gaps(method="cubic")
    assert lazy.points.chunks is not None
    np.testing.assert_array_equal(lazy.points.values, out.points.values)
    np.testing.assert_array_equal(lazy.points_filled.values, out.points_filled.values)


def test_degenerate_input() -> None:
    """All-NaN point, too few frames for a spline, a single frame, no points: a defined result."""
    points = _smooth(20)
    points = np.concatenate([points, np.full_like(points, np.nan), points], axis=1)
    points[5:8, 2] = np.nan
    points[[0, 1, 2, 4, 6, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19], 0] = np.nan  # M0: frames 3, 5, 7 only
    with pytest.warns(c3dxr.C3DWarning, match="M0: fewer than 4 valid frames"):
        out = _trial(points).c3d.fill_gaps(method="cubic")
    assert np.isnan(out.points.values[:, 1]).all()  # all NaN: an edge gap of every frame
    assert out.points_filled.values[5:8, 2].all()
    one = _trial(_smooth(1)).c3d.fill_gaps()
    assert one.points.shape == (1, 1, 3) and not one.points_filled.values.any()
    none = _trial(np.zeros((10, 0, 3))).c3d.fill_gaps()
    assert none.points_filled.shape == (10, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _trial(points).c3d.fill_gaps(method="cubic", errors="ignore")
    with pytest.raises(ValueError, match="method must be one of"):
        _trial(points).c3d.fill_gaps(method="spline")  # type: ignore[arg-type]
    with pytest.raises(KeyError, match="no point 'X'"):
        _trial(points).c3d.fill_gaps(points=["X"])
