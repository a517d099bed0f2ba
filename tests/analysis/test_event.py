"""c3dxr.event: the event table, data between and around events, gait cycles and
time-normalised cycles; against py-c3d's EVENT parameters and numpy by hand on the corpus, and
on a synthetic trial whose events sit at known times."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import c3dxr
from c3dxr import event
from tests.support.corpus import corpus_params, corpus_path, corpus_rows

RATE = 100.0
FIRST, N_FRAMES, SUB = 101, 300, 5  # frames 101..400: times 1.00 .. 3.99 s
EVENTS = [  # (label, context, time)
    ("Foot Strike", "Left", 1.20),
    ("Foot Off", "Right", 1.30),  # before the first right strike: in no cycle
    ("Foot Strike", "Right", 1.75),
    ("Foot Off", "Left", 1.85),
    ("Foot Strike", "Left", 2.30),
    ("Foot Off", "Right", 2.40),
    ("Foot Strike", "Right", 2.85),
    ("Foot Off", "Left", 2.95),
    ("Event", "General", 3.00),
    ("Foot Strike", "Left", 3.40),
    ("Foot Strike", "Right", 4.50),  # after the last frame
]


def _trial() -> xr.Dataset:
    """Frames 101–400 at 100 Hz; markers M0 and M1 with x = 5 t (mm), y a 1 Hz sine, z = 900,
    M1 missing in frames 231–235; one analog channel 7 t at 500 Hz; the events above (listed
    out of order)."""
    frames = np.arange(FIRST, FIRST + N_FRAMES)
    t = (frames - 1) / RATE
    marker = np.stack([5 * t, 100 * np.sin(2 * np.pi * t), np.full_like(t, 900.0)], axis=-1)
    points = np.stack([marker, marker], axis=1)
    points[(frames >= 231) & (frames <= 235), 1] = np.nan
    sample_t = t[:, None] + np.arange(SUB)[None, :] / (RATE * SUB)
    order = np.random.default_rng(4).permutation(len(EVENTS))
    labels, contexts, times = zip(*[EVENTS[i] for i in order], strict=True)
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points.astype(np.float32), {"units": "mm"}),
            "analogs": (("frame", "subsample", "channel"), (7 * sample_t)[..., None].astype(np.float32)),
        },
        coords={
            "frame": frames,
            "point": ["M0", "M1"],
            "axis": ["x", "y", "z"],
            "channel": ["ramp"],
            "event_time": ("event", np.array(times)),
            "event_label": ("event", list(labels)),
            "event_context": ("event", list(contexts)),
        },
        attrs={"POINT:RATE": np.float32(RATE)},
    )


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> xr.Dataset:
    """The synthetic trial written with to_c3d and read back (events as float32 TIMES)."""
    path = tmp_path_factory.mktemp("event") / "walk.c3d"
    c3dxr.to_c3d(_trial(), path)
    return c3dxr.open_dataset(path).load()


def _f32(t: float) -> float:
    return float(np.float32(t))


def test_event_table(trial: xr.Dataset) -> None:
    table = event.events(trial)
    assert list(table.columns) == ["label", "context", "time", "frame", "in_data"]
    expected = sorted(EVENTS, key=lambda e: e[2])
    assert list(table["label"]) == [e[0] for e in expected]
    assert list(table["context"]) == [e[1] for e in expected]
    np.testing.assert_allclose(table["time"], [e[2] for e in expected], atol=1e-6)
    np.testing.assert_array_equal(table["frame"], [round(e[2] * RATE) + 1 for e in expected])
    assert list(table["in_data"]) == [True] * 10 + [False]
    # the index is the position along the event dimension
    np.testing.assert_array_equal(trial.event_time.values[table.index], table["time"])
    pd.testing.assert_frame_equal(trial.c3d.events(), table)


def test_frame_rule_rounds_half_up() -> None:
    ds = xr.Dataset(
        coords={"frame": np.arange(1, 11), "time": ("frame", np.arange(10) / RATE)}, attrs={"POINT:RATE": RATE}
    )
    np.testing.assert_array_equal(event.time_to_frame(ds, [0.0, 0.004, 0.005, 0.015, 0.0949]), [1, 1, 2, 3, 10])


def test_gait_cycles(trial: xr.Dataset) -> None:
    cycles = event.gait_cycles(trial)
    assert list(cycles.columns) == [
        "context",
        "cycle",
        "start_time",
        "end_time",
        "start_frame",
        "end_frame",
        "off_time",
        "stance",
    ]
    expected = [  # (context, cycle, start, end, foot off)
        ("Left", 0, 1.20, 2.30, 1.85),
        ("Right", 0, 1.75, 2.85, 2.40),
        ("Left", 1, 2.30, 3.40, 2.95),
        ("Right", 1, 2.85, 4.50, np.nan),
    ]
    assert list(cycles["context"]) == [e[0] for e in expected]
    assert list(cycles["cycle"]) == [e[1] for e in expected]
    np.testing.assert_allclose(cycles["start_time"], [_f32(e[2]) for e in expected])
    np.testing.assert_allclose(cycles["end_time"], [_f32(e[3]) for e in expected])
    np.testing.assert_array_equal(cycles["start_frame"], [round(e[2] * RATE) + 1 for e in expected])
    np.testing.assert_array_equal(cycles["end_frame"], [round(e[3] * RATE) + 1 for e in expected])
    np.testing.assert_allclose(cycles["off_time"], [_f32(e[4]) if e[4] == e[4] else np.nan for e in expected])
    stance = [100 * (_f32(e[4]) - _f32(e[2])) / (_f32(e[3]) - _f32(e[2])) for e in expected[:3]]
    np.testing.assert_allclose(cycles["stance"][:3], stance)
    assert np.isnan(cycles["stance"][3])
    left = event.gait_cycles(trial, context="Left")
    assert list(left["context"]) == ["Left", "Left"]
    assert event.gait_cycles(trial, context="General").empty


def test_between_frames_by_hand(trial: xr.Dataset) -> None:
    """Strike to next strike of the same side, both strike frames included; times and labels."""
    cut = trial.c3d.between("Foot Strike", "Foot Strike", context="Left")
    np.testing.assert_array_equal(cut.frame, np.arange(121, 232))  # the frames of 1.20 s and 2.30 s
    np.testing.assert_array_equal(cut.points.values, trial.points.values[121 - FIRST : 232 - FIRST])
    assert cut.sizes["event"] == trial.sizes["event"]
    second = event.between(trial, "Foot Strike", "Foot Strike", context="Left", occurrence=1)
    np.testing.assert_array_equal(second.frame[[0, -1]], [231, 341])
    to_off = event.between(trial, "Foot Strike", "Foot Off", context="Left")
    np.testing.assert_array_equal(to_off.frame[[0, -1]], [121, 186])
    by_time = event.between(trial, 1.5, 1.6)
    np.testing.assert_array_equal(by_time.frame[[0, -1]], [151, 161])
    around = trial.c3d.around("Event", before=0.1, after=0.25)
    np.testing.assert_array_equal(around.frame[[0, -1]], [291, 326])
    np.testing.assert_array_equal(around.analogs.values, trial.analogs.values[291 - FIRST : 327 - FIRST])
    with pytest.raises(KeyError, match="no event 'Heel Strike'"):
        event.between(trial, "Heel Strike", "Foot Off")
    with pytest.raises(KeyError, match="occurrence 6"):
        event.around(trial, "Foot Strike", occurrence=6)  # six foot strikes: 0..5


def test_normalize_known_signals(trial: xr.Dataset) -> None:
    """x = 5 t normalises to 5 (t0 + (t1 − t0) p / 100) exactly; the sine against np.interp;
    the analog ramp 7 t on its own sample times; M1 NaN only where its gap is bracketed."""
    t0, t1 = _f32(1.20), _f32(2.30)
    out = event.normalize(trial, "Foot Strike", "Foot Strike", context="Left", samples=51)
    assert out.points.dims == ("percent", "point", "axis") and out.sizes["percent"] == 51
    np.testing.assert_allclose(out.percent, np.linspace(0, 100, 51))
    new_t = t0 + (t1 - t0) * np.linspace(0, 100, 51) / 100
    np.testing.assert_allclose(out.time, new_t)
    np.testing.assert_allclose(out.points.sel(point="M0", axis="x"), 5 * new_t, rtol=1e-6)
    frame_t = trial.time.values
    y = trial.points.sel(point="M0", axis="y").values.astype(np.float64)
    np.testing.assert_allclose(out.points.sel(point="M0", axis="y"), np.interp(new_t, frame_t, y), atol=1e-4)
    np.testing.assert_allclose(out.analogs.sel(channel="ramp"), 7 * new_t, rtol=1e-6)
    z = out.points.sel(point="M1", axis="z").values
    gap = (new_t > (230 - 1) / RATE + 1e-5) & (new_t < (236 - 1) / RATE - 1e-5)  # between frames 230 and 236
    assert gap.sum() == 1 and gap[-1]  # the cycle ends on frame 231, where M1 is missing
    assert np.isnan(z[gap]).all() and (z[~gap] == 900).all()
    assert not np.isnan(out.points.sel(point="M0").values).any()
    assert "camera_masks" not in out  # integer variables are left out
    # a DataArray in, a DataArray out; across the gap of M1 (frames 231–235, 2.30–2.34 s)
    da = event.normalize(trial.points, 2.2, 2.45, samples=26)
    assert isinstance(da, xr.DataArray) and da.dims == ("percent", "point", "axis")
    new_t = np.linspace(2.2, 2.45, 26)
    np.testing.assert_allclose(da.sel(point="M0", axis="x"), 5 * new_t, rtol=1e-6)
    m1 = da.sel(point="M1", axis="x").values
    gap = (new_t > 2.29 + 1e-9) & (new_t < 2.35 - 1e-9)
    assert gap.sum() == 5 and np.isnan(m1[gap]).all()
    np.testing.assert_allclose(m1[~gap], 5 * new_t[~gap], rtol=1e-6)


def test_cycles_stacked(trial: xr.Dataset) -> None:
    out = trial.c3d.cycles(samples=101)
    assert out.points.dims == ("cycle", "percent", "point", "axis")
    assert list(out.cycle_context.values) == ["Left", "Right", "Left", "Right"]
    table = event.gait_cycles(trial)
    for k, row in enumerate(table.itertuples()):
        new_t = row.start_time + (row.end_time - row.start_time) * np.linspace(0, 1, 101)
        x = out.points.isel(cycle=k).sel(point="M0", axis="x").values
        inside = new_t <= trial.time.values[-1]
        np.testing.assert_allclose(x[inside], 5 * new_t[inside], rtol=1e-6)
        assert np.isnan(x[~inside]).all()  # the last right cycle ends after the data
    np.testing.assert_allclose(out.stance[:3], table["stance"][:3])
    left = event.cycles(trial, context="Left", samples=11)
    assert left.sizes["cycle"] == 2 and left.sizes["percent"] == 11


# -- the corpus ----------------------------------------------------------------------------

EVENT_ROWS = [r for r in corpus_rows() if "EVENT:USED=" in r["notes"] and r["pyc3d_ok"] == "ok"]


def _open(row: dict[str, str]) -> xr.Dataset:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", c3dxr.C3DWarning)
            return c3dxr.open_dataset(corpus_path(row))
    except c3dxr.C3DError as error:
        pytest.skip(f"not readable: {error}")


def _pyc3d_events(path: Path) -> tuple[pd.DataFrame, float]:
    """label, context, time of every event, from py-c3d's EVENT parameters, with frame numbers
    by hand: floor(t × POINT:RATE + 0.5) + 1 (docs/format.md §7.5)."""
    import c3d

    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(handle)
        count = int(reader.get("EVENT:USED").int16_value)
        pairs = reader.get("EVENT:TIMES").float_array.reshape(-1, 2)[:count]  # (event, [minutes, seconds])
        strings = {}
        for name in ("LABELS", "CONTEXTS"):
            param = reader.get(f"EVENT:{name}")
            strings[name] = [str(s).strip() for s in np.ravel(param.string_array)][:count] if param else [""] * count
        rate = float(reader.point_rate)
    time = pairs[:, 0].astype(np.float64) * 60 + pairs[:, 1].astype(np.float64)
    # the codes of docs/analysis.md: Left / Right Heel Strike and Toe Off, written as a blank
    # label's context (Cortex) or as a label without context (Qualisys)
    codes = {"LHS": ("Foot Strike", "Left"), "RHS": ("Foot Strike", "Right")}
    codes |= {"LTO": ("Foot Off", "Left"), "RTO": ("Foot Off", "Right")}
    for i, (label, context) in enumerate(zip(strings["LABELS"], strings["CONTEXTS"], strict=True)):
        if not label and context.upper() in codes:
            strings["LABELS"][i], strings["CONTEXTS"][i] = codes[context.upper()]
        elif not context and label.upper() in codes:
            strings["LABELS"][i], strings["CONTEXTS"][i] = codes[label.upper()]
    table = pd.DataFrame({"label": strings["LABELS"], "context": strings["CONTEXTS"], "time": time})
    table["frame"] = np.floor(time * rate + 0.5).astype(np.int64) + 1
    return table, rate


@pytest.mark.parametrize("row", corpus_params(EVENT_ROWS))
def test_corpus_events_against_pyc3d(row: dict[str, str]) -> None:
    ds = _open(row)
    ours = event.events(ds)
    theirs, _ = _pyc3d_events(corpus_path(row))
    assert len(ours) == len(theirs)
    ours = ours.sort_index()
    assert list(ours["label"]) == list(theirs["label"])
    assert list(ours["context"]) == list(theirs["context"])
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(ours["frame"], theirs["frame"])
    frames = ds.frame.values
    np.testing.assert_array_equal(ours["in_data"], (theirs["frame"] >= frames[0]) & (theirs["frame"] <= frames[-1]))


GAIT_ROWS = [r for r in EVENT_ROWS if int(r["n_frames"] or 0) > 1 and int(r["n_points"] or 0) > 0]


@pytest.mark.parametrize("row", corpus_params(GAIT_ROWS))
def test_corpus_gait_cycles_by_hand(row: dict[str, str]) -> None:
    """Cycles from py-c3d's events by hand (sorted strikes of each context, pairwise); each
    cycle's frames and points by slicing the arrays; the normalised cycle against np.interp."""
    ds = _open(row).load()
    theirs, _ = _pyc3d_events(corpus_path(row))
    expected = []
    for context in dict.fromkeys(theirs["context"]):
        strikes = np.sort(
            theirs.loc[(theirs["label"] == "Foot Strike") & (theirs["context"] == context), "time"].to_numpy()
        )
        expected += [(context, k, a, b) for k, (a, b) in enumerate(zip(strikes[:-1], strikes[1:], strict=True))]
    expected.sort(key=lambda e: e[2])
    cycles = event.gait_cycles(ds)
    if not expected:
        assert cycles.empty
        pytest.skip("no two foot strikes of one side")
    assert list(zip(cycles["context"], cycles["cycle"], strict=True)) == [(e[0], e[1]) for e in expected]
    np.testing.assert_allclose(cycles["start_time"], [e[2] for e in expected], atol=1e-9)
    np.testing.assert_allclose(cycles["end_time"], [e[3] for e in expected], atol=1e-9)
    frames, t = ds.frame.values, ds.time.values
    values = ds.points.values.reshape(len(frames), -1).astype(np.float64)
    for row_ in cycles.itertuples():
        f0, f1 = (int(np.floor(x * float(ds.attrs["POINT:RATE"]) + 0.5)) + 1 for x in (row_.start_time, row_.end_time))
        cut = event.between(ds, row_.start_time, row_.end_time)
        keep = (frames >= f0) & (frames <= f1)
        np.testing.assert_array_equal(cut.frame, frames[keep])
        np.testing.assert_array_equal(cut.points.values, ds.points.values[keep])
        norm = event.normalize(ds, row_.start_time, row_.end_time, samples=101)
        new_t = row_.start_time + (row_.end_time - row_.start_time) * np.linspace(0, 1, 101)
        got = norm.points.values.reshape(101, -1)
        for k in range(0, values.shape[1], max(1, values.shape[1] // 30)):
            column = values[:, k]
            gone = np.isnan(column)
            by_hand = np.interp(new_t, t, np.where(gone, 0.0, column))
            by_hand[(np.interp(new_t, t, gone.astype(float)) > 1e-3) | (new_t < t[0]) | (new_t > t[-1])] = np.nan
            np.testing.assert_allclose(got[:, k], by_hand, rtol=1e-5, atol=1e-2, err_msg=f"column {k}")
