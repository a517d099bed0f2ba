"""Event labels as files spell them, Cortex contexts, the no-cycle message, half-frame rounding.

The files are generated with ``c3d_bytes``: 100 Hz, 200 frames from frame 1, with EVENT
parameters written as the tools in question write them.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import c3dxr
from tests.support.synthetic import c3d_bytes


def trial(tmp_path, labels: list[str], contexts: list[str], times: list[float]):
    seconds = np.asarray(times, np.float32)
    extra = {
        "EVENT:USED": len(times),
        "EVENT:TIMES": np.stack([np.zeros_like(seconds), seconds]),
        "EVENT:LABELS": labels,
        "EVENT:CONTEXTS": contexts,
    }
    path = tmp_path / "events.c3d"
    path.write_bytes(c3d_bytes(np.zeros((200, 1, 3)), extra=extra))
    return c3dxr.open_dataset(path, errors="raise")


STRIKES = [0.1, 0.5, 0.3, 0.7, 0.9, 1.1]


@pytest.mark.parametrize("spelling", ["Foot Strike", "foot strike", "FootStrike", "FOOT_STRIKE"])
def test_labels_match_whatever_the_spelling(tmp_path, spelling) -> None:
    ds = trial(tmp_path, [spelling] * 6, ["Left", "Left", "right", "Right", "LEFT", "Right"], STRIKES)
    cycles = ds.c3d.gait_cycles()
    # left strikes at 0.1, 0.5, 0.9 and right ones at 0.3, 0.7, 1.1 (contexts in any case): two cycles each
    assert sorted(zip(cycles["start_time"].round(3), cycles["end_time"].round(3), strict=True)) == [
        (0.1, 0.5),
        (0.3, 0.7),
        (0.5, 0.9),
        (0.7, 1.1),
    ]
    part = ds.c3d.between("Foot Strike", "foot strike", context="left")
    assert part["frame"].values[[0, -1]].tolist() == [11, 51]  # 0.1 s and 0.5 s at 100 Hz, from frame 1
    assert ds.c3d.cycles(context="Left").sizes["cycle"] == 2


def test_cortex_contexts_give_cycles(tmp_path) -> None:
    """Blank labels, LHS / RHS / LTO / RTO in EVENT:CONTEXTS (Motion Analysis Cortex)."""
    codes = ["LHS", "RHS", "LTO", "LHS", "RTO", "RHS"]
    ds = trial(tmp_path, [""] * 6, codes, [0.1, 0.3, 0.25, 0.5, 0.45, 0.7])
    table = ds.c3d.events()
    assert table["label"].tolist() == [
        "Foot Strike",
        "Foot Off",
        "Foot Strike",
        "Foot Off",
        "Foot Strike",
        "Foot Strike",
    ]
    cycles = ds.c3d.gait_cycles()
    assert cycles[["context", "start_time", "end_time"]].round(3).values.tolist() == [
        ["Left", 0.1, 0.5],
        ["Right", 0.3, 0.7],
    ]
    np.testing.assert_allclose(cycles["stance"], [100 * 0.15 / 0.4, 100 * 0.15 / 0.4], rtol=1e-5)


def test_codes_as_labels_give_cycles(tmp_path) -> None:
    """The codes in EVENT:LABELS with blank contexts, as Qualisys writes them (lower case too)."""
    ds = trial(tmp_path, ["LHS", "rhs", "LTO", "LHS", "RHS"], [""] * 5, [0.1, 0.3, 0.25, 0.5, 0.7])
    assert ds.c3d.events()[["label", "context"]].values.tolist() == [
        ["Foot Strike", "Left"],
        ["Foot Off", "Left"],
        ["Foot Strike", "Right"],
        ["Foot Strike", "Left"],
        ["Foot Strike", "Right"],
    ]
    cycles = ds.c3d.gait_cycles()
    assert cycles[["context", "start_time", "end_time"]].round(3).values.tolist() == [
        ["Left", 0.1, 0.5],
        ["Right", 0.3, 0.7],
    ]
    np.testing.assert_allclose(cycles["stance"].iloc[0], 100 * 0.15 / 0.4, rtol=1e-5)  # off at 0.25 s


def test_no_cycle_says_what_the_file_has(tmp_path) -> None:
    ds = trial(tmp_path, ["Heel Contact", "Toe Off"], ["Left", "Left"], [0.1, 0.3])
    with pytest.warns(UserWarning, match=r"labels \['Heel Contact', 'Toe Off'\] and contexts \['Left'\]"):
        assert ds.c3d.gait_cycles().empty
    with pytest.raises(KeyError, match=r"Heel Contact"):
        ds.c3d.cycles()


def test_an_event_exactly_between_two_frames_goes_to_the_later(tmp_path) -> None:
    """0.125 s and 0.375 s (exact in float32) at 100 Hz lie half-way between frames 13/14 and
    38/39 (frame f at (f - 1) / 100 s): BTK's floor(t x rate + 1.5) and Nexus give 14 and 39."""
    ds = trial(tmp_path, ["Foot Strike", "Foot Off"], ["Left", "Left"], [0.125, 0.375])
    expected = [int(np.floor(t * 100 + 1.5)) for t in (0.125, 0.375)]
    assert expected == [14, 39]
    assert ds.c3d.events()["frame"].tolist() == expected
    assert ds.c3d.between("Foot Strike", "Foot Off")["frame"].values[[0, -1]].tolist() == expected


def test_normalising_emg_averages_before_resampling(tmp_path) -> None:
    """1000 Hz noise with a 2 Hz envelope (EMG-like), one 1 s cycle onto 101 points: ``"mean"``
    gives each point the mean of the signal over its 10 ms step, which a dense np.interp grid
    computes independently; picking samples (``"interpolate"``) keeps the noise."""
    rng = np.random.default_rng(5)
    n_frames, n_sub = 200, 10  # 100 Hz frames, 1000 Hz analogs
    t = (np.arange(n_frames * n_sub) / 1000.0).reshape(n_frames, n_sub)
    signal = 3 * np.sin(2 * np.pi * 2 * t) + rng.normal(size=t.shape)
    seconds = np.array([0.2, 1.2], np.float32)
    extra = {"EVENT:USED": 2, "EVENT:TIMES": np.stack([np.zeros(2, np.float32), seconds]), "EVENT:LABELS": ["A", "B"]}
    path = tmp_path / "emg.c3d"
    path.write_bytes(c3d_bytes(np.zeros((n_frames, 1, 3)), analogs=signal[..., None], extra=extra))
    ds = c3dxr.open_dataset(path, errors="raise")
    averaged = ds.c3d.normalize("A", "B")["analogs"].values[:, 0]
    picked = ds.c3d.normalize("A", "B", analog="interpolate")["analogs"].values[:, 0]

    stored = ds["analogs"].values.reshape(-1).astype(np.float64)
    samples_t = ds.c3d.flat_analogs()["sample_time"].values
    t0, t1 = float(seconds[0]), float(seconds[1])
    centres = t0 + (t1 - t0) * np.linspace(0, 1, 101)
    width = (t1 - t0) / 100
    dense = [np.interp(np.linspace(c - width / 2, c + width / 2, 20001), samples_t, stored).mean() for c in centres]
    np.testing.assert_allclose(averaged, dense, atol=2e-3)
    envelope = 3 * np.sin(2 * np.pi * 2 * centres)
    assert np.std(averaged - envelope) < 0.45 < 0.8 < np.std(picked - envelope)  # noise / sqrt(10) vs noise
    with pytest.raises(ValueError, match="analog must be"):
        ds.c3d.normalize("A", "B", analog="median")


def test_a_point_type_carries_its_units(tmp_path) -> None:
    """Vicon's POINT:ANGLES with POINT:ANGLE_UNITS 'deg': the angles say deg, the markers mm."""
    extra = {"POINT:ANGLES": ["LKneeAngles"], "POINT:ANGLE_UNITS": "deg"}
    path = tmp_path / "angles.c3d"
    path.write_bytes(c3d_bytes(np.ones((4, 2, 3)), point_labels=["LANK", "LKneeAngles"], extra=extra))
    ds = c3dxr.open_dataset(path, errors="raise")
    angles = ds.c3d.point_type("angle")
    assert angles["point"].values.tolist() == ["LKneeAngles"] and angles.attrs["units"] == "deg"
    assert ds.c3d.point_type("marker").attrs["units"] == "mm"
    # mm and deg in one variable: no units attribute claims either for all of it; any selection
    # carries each point's units in point_units
    assert "units" not in ds["points"].attrs and "units" not in ds["residuals"].attrs
    assert ds["points"].sel(point="LKneeAngles")["point_units"].item() == "deg"
    assert ds["points"].sel(point=["LKneeAngles", "LANK"])["point_units"].values.tolist() == ["deg", "mm"]
    c3dxr.to_c3d(ds, tmp_path / "again.c3d")  # POINT:UNITS, ANGLE_UNITS and ANGLES as they were
    xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "again.c3d", errors="raise"), ds)
    only_markers = tmp_path / "markers.c3d"
    only_markers.write_bytes(c3d_bytes(np.ones((4, 2, 3)), point_labels=["LANK", "RANK"]))
    assert c3dxr.open_dataset(only_markers)["points"].attrs["units"] == "mm"  # one unit: the attribute
    with pytest.raises(KeyError, match=r"no point of type 'force'; the types here are \['angle', 'marker'\]"):
        ds.c3d.point_type("force")


def test_a_plot_of_one_angle_says_deg(tmp_path) -> None:
    """xarray's plot of one point puts its scalar coordinates in the title, point_units first."""
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    extra = {"POINT:ANGLES": ["LKneeAngles"], "POINT:ANGLE_UNITS": "deg"}
    path = tmp_path / "angles.c3d"
    path.write_bytes(c3d_bytes(np.ones((4, 2, 3)), point_labels=["LANK", "LKneeAngles"], extra=extra))
    ds = c3dxr.open_dataset(path, errors="raise")
    axes = ds["points"].sel(point="LKneeAngles").plot.line(x="time")[0].axes
    assert axes.get_title().startswith("point = LKneeAngles, point_units = deg")
    assert "mm" not in axes.get_ylabel()
    one_type = ds.c3d.point_type("angle").isel(point=0)
    assert one_type.plot.line(x="time")[0].axes.get_ylabel() == "points [deg]"
    matplotlib.pyplot.close("all")
