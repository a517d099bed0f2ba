"""c3dxr.opensim on its own: the TRC and MOT/STO text written for hand-made Datasets (expected
text and values worked out in the comments), the C3D -> TRC -> C3D round trip, bad input naming
the line, the rotations, and the command line's convert -f trc / -f mot and TRC input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr.accessor import C3DAccessor
from c3dxr.cli import main
from c3dxr.opensim import rotation_matrix
from tests.support.corpus import corpus_params, corpus_rows, open_corpus

# Files with gaps, a Y-up lab, integer storage and model outputs (angles) among the points.
ROUND_TRIP = {
    "opensim/sideCutting.c3d",
    "anybody/AddOnKnee/GaitNormal_1.c3d",
    "c3d.org/sample01/Eb015pi.c3d",
    "btk/others/Gait.c3d",
}


def markers(n_frames: int = 3) -> xr.Dataset:
    """Two markers and one angle at 100 Hz from frame 11; B missing in frame 12."""
    points = np.zeros((n_frames, 3, 3), np.float32)
    points[:, 0] = [1000.0, 250.0, 900.0]  # A, mm: OpenSim (z-up, m) X=1, Y=0.9, Z=-0.25
    points[:, 1] = [-20.5, 0.0, 3.0]
    points[:, 2] = [10.0, 20.0, 30.0]  # an angle, degrees
    points[1, 1] = np.nan
    return xr.Dataset(
        {"points": (("frame", "point", "axis"), points, {"units": "mm"})},
        coords={
            "frame": np.arange(11, 11 + n_frames),
            "time": ("frame", np.arange(10, 10 + n_frames) / 100.0),
            "point": ["A", "B", "LKneeAngles"],
            "axis": ["x", "y", "z"],
            "point_type": ("point", ["marker", "marker", "angle"]),
        },
        attrs={"POINT:RATE": 100.0},
    )


def test_trc_text(tmp_path):
    path = tmp_path / "m.trc"
    markers().c3d.to_trc(path, rotation="z-up")
    lines = path.read_text().split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\tm.trc"
    assert lines[1].split("\t") == [
        "DataRate",
        "CameraRate",
        "NumFrames",
        "NumMarkers",
        "Units",
        "OrigDataRate",
        "OrigDataStartFrame",
        "OrigNumFrames",
    ]
    assert lines[2].split("\t") == ["100", "100", "3", "2", "m", "100", "11", "3"]  # the angle is left out
    assert lines[3] == "Frame#\tTime\tA\t\t\tB\t\t"
    assert lines[4] == "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\t"
    assert lines[5] == ""
    # A (1000, 250, 900) mm -> (x, z, -y) / 1000; B (-20.5, 0, 3) -> (-0.0205, 0.003, -0); B is a gap in frame 12
    assert lines[6].split("\t") == ["11", "0.1", "1", "0.9", "-0.25", "-0.0205", "0.003", "0", ""]
    assert lines[7].split("\t") == ["12", "0.11", "1", "0.9", "-0.25", "", "", "", ""]


def test_trc_options(tmp_path):
    ds = markers()
    ds.c3d.to_trc(tmp_path / "a.trc", rotation="y-up", units="mm", points=["LKneeAngles"], gaps="nan")
    back = c3dxr.open_trc(tmp_path / "a.trc")
    assert list(back.point.values) == ["LKneeAngles"] and back.attrs["POINT:UNITS"] == "mm"
    np.testing.assert_array_equal(back.points.values[:, 0], ds.points.values[:, 2])
    ds.c3d.to_trc(tmp_path / "b.trc", rotation="z-up", gaps="nan")
    assert "\tnan\tnan\tnan\t" in (tmp_path / "b.trc").read_text()
    with pytest.raises(FileExistsError):
        ds.c3d.to_trc(tmp_path / "b.trc", rotation="z-up")
    with pytest.raises(c3dxr.C3DError, match="no point"):
        ds.c3d.to_trc(tmp_path / "c.trc", rotation="z-up", points=["nope"])
    with pytest.raises(c3dxr.C3DError, match="point_type 'marker'"):
        ds.isel(point=[2]).c3d.to_trc(tmp_path / "e.trc", rotation="z-up")
    with pytest.raises(c3dxr.C3DError, match="length unit"):
        ds.assign(points=ds.points.assign_attrs(units="deg")).c3d.to_trc(tmp_path / "d.trc", rotation="z-up")


def test_rotations():
    # "z-up": OpenSim X = lab x, Y = lab z, Z = -lab y; "z-up-y-forward": X = lab y, Y = lab z, Z = lab x
    np.testing.assert_array_equal(rotation_matrix("z-up") @ [1, 2, 3], [1, 3, -2])
    np.testing.assert_array_equal(rotation_matrix("z-up-y-forward") @ [1, 2, 3], [2, 3, 1])
    np.testing.assert_array_equal(rotation_matrix("y-up") @ [1, 2, 3], [1, 2, 3])
    turn = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90 degrees about z
    np.testing.assert_array_equal(rotation_matrix(turn), turn)
    for bad in ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], [[2, 0, 0], [0, 1, 0], [0, 0, 1]], np.eye(2), "x-up"):
        with pytest.raises(c3dxr.C3DError):
            rotation_matrix(bad)


def test_matrix_rotation_round_trip(tmp_path):
    ds = markers()
    angle = np.radians(30)
    turn = [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    ds.c3d.to_trc(tmp_path / "r.trc", rotation=turn, units="mm")
    raw = c3dxr.open_trc(tmp_path / "r.trc")
    # A = (1000, 250, 900) turned 30 degrees about z: x = 1000 cos - 250 sin, y = 1000 sin + 250 cos
    a = [1000 * np.cos(angle) - 250 * np.sin(angle), 1000 * np.sin(angle) + 250 * np.cos(angle), 900]
    np.testing.assert_allclose(raw.points.sel(point="A").values[0], a, rtol=1e-8)
    back = c3dxr.open_trc(tmp_path / "r.trc", rotation=turn)
    np.testing.assert_allclose(
        back.points.values, ds.points.values[:, :2], rtol=1e-7, atol=1e-6
    )  # 9 digits of ~1000 mm


@pytest.mark.parametrize("row", corpus_params([r for r in corpus_rows() if r["file"] in ROUND_TRIP]))
def test_c3d_trc_c3d_keeps_every_marker_sample(row, tmp_path):
    ds = open_corpus(row).load()
    marker = ds.isel(point=np.flatnonzero(ds.point_type.values == "marker"))
    ds.c3d.to_trc(tmp_path / "t.trc", rotation="z-up", units="m")
    trc = c3dxr.open_trc(tmp_path / "t.trc", rotation="z-up", units=ds.points.attrs["units"])
    trc.c3d.to_c3d(tmp_path / "t.c3d")
    back = c3dxr.open_dataset(tmp_path / "t.c3d").load()
    assert list(back.point.values) == list(marker.point.values)
    np.testing.assert_array_equal(back.frame.values, marker.frame.values)
    np.testing.assert_array_equal(back.points.values, marker.points.values)  # float32 for float32: every bit
    assert back.attrs["POINT:RATE"] == pytest.approx(float(ds.attrs["POINT:RATE"]))


TRC = (
    "PathFileType\t4\t(X/Y/Z)\tx.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
    "100\t100\t2\t2\tmm\t100\t1\t2\n"
    "Frame#\tTime\tA\t\t\tB\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "1\t0\t1\t2\t3\t4\t5\t6\n"
    "2\t0.01\t1\t2\t3\t\t\t\n"
)


def test_open_trc_reads_the_table(tmp_path):
    (tmp_path / "x.trc").write_text(TRC)
    ds = c3dxr.open_trc(tmp_path / "x.trc")
    np.testing.assert_array_equal(ds.points.values, [[[1, 2, 3], [4, 5, 6]], [[1, 2, 3], [np.nan] * 3]])
    np.testing.assert_array_equal(ds.residuals.values, [[0, 0], [0, np.nan]])
    assert list(ds.frame.values) == [1, 2] and ds.attrs["POINT:RATE"] == 100 and ds.attrs["POINT:UNITS"] == "mm"
    assert ds.sizes["channel"] == 0 and ds.analogs.dims == ("frame", "subsample", "channel")
    m = c3dxr.open_trc(tmp_path / "x.trc", units="m")
    np.testing.assert_allclose(m.points.values[0, 1], [0.004, 0.005, 0.006])
    (tmp_path / "u.trc").write_text(TRC.replace("\tmm\t", "\tfeet\t"))
    assert c3dxr.open_trc(tmp_path / "u.trc").attrs["POINT:UNITS"] == "feet"  # kept as the file says
    with pytest.raises(c3dxr.C3DError, match="line 3: Units 'feet'"):
        c3dxr.open_trc(tmp_path / "u.trc", units="m")


@pytest.mark.parametrize(
    ("old", "new", "line"),
    [
        ("100\t100\t2\t2\tmm", "100\t100\t3\t2\tmm", "line 3"),  # NumFrames says 3, two rows
        ("100\t100\t2\t2\tmm", "100\t100\t2\t3\tmm", "line 4"),  # NumMarkers 3, two labels
        ("Frame#\tTime\tA", "Frame#\tTime\tC\t\t\tA", "line 4"),  # a third label: NumMarkers says 2
        ("2\t0.01\t1\t2\t3\t\t\t\n", "2\t0.01\t1\t2\t3\n", "line 8"),  # a ragged row
        ("1\t0\t1\t2\t3\t4\t5\t6\n", "1\t0\t1\t2\t3\t4\t5\t6\t7\n", "line 7"),  # a cell too many
        ("\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n", "\t\tX1\tY1\tZ1\tX2\tY2\n", "line 5"),  # a missing column
        ("1\t0\t1\t2\t3\t4", "1\t0\t1\tabc\t3\t4", "line 7"),  # not a number
        ("1\t0\t1\t2\t3\t4\t5\t6\n2\t0.01", "1\t0.01\t1\t2\t3\t4\t5\t6\n2\t0.01", "line 8"),  # time stands still
        ("100\t100\t2\t2\tmm\t100\t1\t2", "100\t100\t2\t2\tmm\t100\t1", "line 3"),  # a header value missing
        ("PathFileType", "Something", "line 1"),
    ],
)
def test_bad_trc_names_the_line(tmp_path, old, new, line):
    assert old in TRC
    (tmp_path / "bad.trc").write_text(TRC.replace(old, new))
    with pytest.raises(c3dxr.C3DError, match=line):
        c3dxr.open_trc(tmp_path / "bad.trc")


def test_trc_rate_disagreeing_with_time_is_a_quirk(tmp_path):
    (tmp_path / "r.trc").write_text(TRC.replace("100\t100\t2", "250\t100\t2"))
    with pytest.warns(c3dxr.C3DWarning, match="DataRate"):
        ds = c3dxr.open_trc(tmp_path / "r.trc")
    assert ds.attrs["POINT:RATE"] == pytest.approx(100.0)  # one step of 0.01 s
    with pytest.raises(c3dxr.C3DError, match="DataRate"):
        c3dxr.open_trc(tmp_path / "r.trc", errors="raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c3dxr.open_trc(tmp_path / "r.trc", errors="ignore")


# -- MOT / STO --------------------------------------------------------------------------------


def plate_trial(*fz: np.ndarray) -> xr.Dataset:
    """Type-2 plates whose axes are the lab's (plate 1's corners (600,400), (0,400), (0,0),
    (600,0) mm: x = c1 - c2 = +x, z = x cross (c1 - c4) = +z; plate 2 the same 1000 mm further
    along x), at 100 Hz with 2 subsamples, only Fz (one (frame, subsample) array per plate)."""
    n, k = fz[0].shape[0], len(fz)
    analogs = np.zeros((n, 2, 6 * k), np.float32)
    corners = np.array([600, 400, 0, 0, 400, 0, 0, 0, 0, 600, 0, 0], np.float32)
    for i, f in enumerate(fz):
        analogs[:, :, 6 * i + 2] = f
    return xr.Dataset(
        {"analogs": (("frame", "subsample", "channel"), analogs)},
        coords={
            "frame": np.arange(1, n + 1),
            "time": ("frame", np.arange(n) / 100.0),
            "channel": [f"{c}{i}" for i in range(1, k + 1) for c in "ABCDEF"],
        },
        attrs={
            "POINT:RATE": 100.0,
            "POINT:UNITS": "mm",
            "FORCE_PLATFORM:USED": np.int16(k),
            "FORCE_PLATFORM:TYPE": np.full(k, 2, np.int16),
            "FORCE_PLATFORM:CORNERS": np.concatenate([corners + np.tile([1000 * i, 0, 0], 4) for i in range(k)]),
            "FORCE_PLATFORM:ORIGIN": np.tile(np.array([0, 0, -40], np.float32), k),
            "FORCE_PLATFORM:CHANNEL": np.arange(1, 6 * k + 1, dtype=np.int16),
        },
    )


def test_grf_columns(tmp_path):
    fz = np.array([[0.0, 5.0], [100.0, 300.0], [800.0, 800.0]])
    path = tmp_path / "grf.mot"
    plate_trial(fz).c3d.to_mot(path, rotation="z-up")
    lines = path.read_text().split("\n")
    assert lines[:6] == ["grf.mot", "version=1", "nRows=6", "nColumns=10", "inDegrees=no", "endheader"]
    g = c3dxr.open_mot(path)
    assert list(g.data_vars) == [f"1_{c}" for c in c3dxr.opensim.sto.GRF_COLUMNS]
    # samples at t = frame time + subsample / 200 Hz
    np.testing.assert_allclose(g.time.values, [0, 0.005, 0.01, 0.015, 0.02, 0.025])
    # only Fz, no moment about the transducer below the centre: the COP is the centre (300, 200, 0)
    # mm -> OpenSim (0.3, 0, -0.2) m, the force (0, 0, Fz) -> (0, Fz, 0), no free moment; the
    # first two samples are below the 10 N threshold: all zeros
    loaded = np.array([0, 0, 1, 1, 1, 1], bool)
    np.testing.assert_array_equal(g["1_ground_force_vy"].values, np.where(loaded, fz.ravel(), 0))
    np.testing.assert_allclose(g["1_ground_force_px"].values, np.where(loaded, 0.3, 0))
    np.testing.assert_allclose(g["1_ground_force_pz"].values, np.where(loaded, -0.2, 0))
    for column in ("vx", "vz", "py"):
        np.testing.assert_array_equal(g[f"1_ground_force_{column}"].values, 0)
    for axis in "xyz":
        np.testing.assert_allclose(g[f"1_ground_torque_{axis}"].values, 0, atol=1e-9)
    assert g["1_ground_force_vy"].attrs == {} and g.attrs["nRows"] == "6"


def test_without_a_time_coordinate(tmp_path):
    # frame 1 at 0 s, POINT:RATE 100 Hz: frame 11 at 0.1 s; the plate's samples every 5 ms
    markers().drop_vars("time").c3d.to_trc(tmp_path / "t.trc", rotation="z-up")
    np.testing.assert_allclose(c3dxr.open_trc(tmp_path / "t.trc").time.values, [0.1, 0.11, 0.12])
    table = c3dxr.opensim.grf_table(plate_trial(np.full((2, 2), 500.0)).drop_vars("time"), rotation="z-up")
    np.testing.assert_allclose(table.time.values, [0, 0.005, 0.01, 0.015])


def test_grf_per_foot_and_resampled(tmp_path):
    fz = np.array([[500.0, 600.0], [700.0, 800.0], [900.0, 1000.0], [1100.0, 1200.0]])  # samples at 0, 5, 10 … ms
    ds = plate_trial(fz)
    table = c3dxr.opensim.grf_table(ds, rotation="z-up", feet={1: "r"}, rate=100.0, units="mm", baseline=False)
    assert list(table.data_vars)[:3] == ["r_ground_force_vx", "r_ground_force_vy", "r_ground_force_vz"]
    np.testing.assert_allclose(table.time.values, [0, 0.01, 0.02, 0.03])  # 0 .. 0.035 s at 100 Hz
    np.testing.assert_allclose(table["r_ground_force_vy"].values, fz[:, 0])  # the samples at the frame times
    np.testing.assert_allclose(table["r_ground_force_px"].values, 300.0)  # mm now
    at_400 = c3dxr.opensim.grf_table(ds, rotation="z-up", rate=400.0, baseline=False)
    # 0, 2.5, 5, 7.5 … ms: every other sample halfway between two, linearly
    np.testing.assert_allclose(at_400["1_ground_force_vy"].values[:4], [500, 550, 600, 650])
    assert table["r_ground_torque_y"].attrs["units"] == "Nmm"
    with pytest.raises(c3dxr.C3DError, match="plates"):
        c3dxr.opensim.grf_table(ds, rotation="z-up", feet={2: "l"})
    with pytest.raises(c3dxr.C3DError, match="no supported force plate"):
        c3dxr.opensim.grf_table(ds.assign_attrs({"FORCE_PLATFORM:USED": np.int16(0)}), rotation="z-up")
    assert C3DAccessor.to_sto is C3DAccessor.to_mot  # one writer, both names


def test_one_foot_over_two_plates():
    first, second = np.zeros((4, 2)), np.zeros((4, 2))
    first[:2], second[2:] = 700.0, 900.0  # the foot is on plate 1, then on plate 2
    table = c3dxr.opensim.grf_table(plate_trial(first, second), rotation="z-up", feet={1: "r", 2: "r"}, baseline=False)
    np.testing.assert_allclose(table["r_ground_force_vy"].values, [700] * 4 + [900] * 4)
    # the centre of plate 1 is x = 300 mm, of plate 2 x = 1300 mm
    np.testing.assert_allclose(table["r_ground_force_px"].values, [0.3] * 4 + [1.3] * 4)
    second[1] = 900.0  # now both at once in frame 2
    with pytest.raises(c3dxr.C3DError, match=r"plates \[1, 2\] of foot 'r' are loaded together at 0.0100 s"):
        c3dxr.opensim.grf_table(plate_trial(first, second), rotation="z-up", feet={1: "r", 2: "r"}, baseline=False)


def test_sto_round_trip_and_classic_layout(tmp_path):
    table = xr.Dataset(
        {"knee_angle_r": ("time", [1.5, -2.25, np.nan]), "pelvis_tx": ("time", [0.1, 0.2, 0.3])},
        coords={"time": [0.0, 0.01, 0.02]},
        attrs={"inDegrees": "yes"},
    )
    c3dxr.opensim.to_sto(table, tmp_path / "ik.mot")
    back = c3dxr.open_sto(tmp_path / "ik.mot")
    xr.testing.assert_equal(back[["knee_angle_r", "pelvis_tx"]].drop_attrs(), table.drop_attrs())
    assert back.attrs["inDegrees"] == "yes"
    # OpenSim 3's layout: name, description lines, columns separated by tabs or spaces
    (tmp_path / "old.mot").write_text(
        "Coordinates\nversion=1\nnRows=2\nnColumns=3\nUnits are S.I. units\ninDegrees=yes\nendheader\n"
        "time\thip_flexion_r\tknee_angle_r\n 0.000 10.5 -3.0\n 0.010\t 11.0\t-3.5\n"
    )
    old = c3dxr.open_mot(tmp_path / "old.mot")
    assert old.attrs["name"] == "Coordinates" and old.attrs["description"] == "Units are S.I. units"
    np.testing.assert_array_equal(old["knee_angle_r"].values, [-3.0, -3.5])
    c3dxr.opensim.to_sto(old, tmp_path / "again.mot")
    xr.testing.assert_identical(c3dxr.open_mot(tmp_path / "again.mot").drop_encoding(), old.drop_encoding())
    # lined up with a trial: on its frames' times
    trial = xr.Dataset(coords={"frame": [1, 2, 3], "time": ("frame", [0.0, 0.005, 0.01])})
    np.testing.assert_allclose(old.interp(time=trial.time)["hip_flexion_r"].values, [10.5, 10.75, 11.0])


STO = "x\nversion=1\nnRows=2\nnColumns=3\nendheader\ntime\ta\tb\n0\t1\t2\n0.01\t3\t4\n"


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("endheader\n", "", "endheader"),
        ("time\ta\tb", "t\ta\tb", "line 6"),
        ("0.01\t3\t4", "0.01\t3", "line 8"),
        ("nRows=2", "nRows=3", "line 3"),
        ("nColumns=3", "nColumns=4", "line 4"),
        ("time\ta\tb", "time\ta\ta", "line 6"),
        ("0\t1\t2", "0\tx\t2", "line 7"),
    ],
)
def test_bad_sto_names_the_line(tmp_path, old, new, match):
    (tmp_path / "bad.sto").write_text(STO.replace(old, new))
    with pytest.raises(c3dxr.C3DError, match=match):
        c3dxr.open_sto(tmp_path / "bad.sto")


# -- the command line -------------------------------------------------------------------------


def test_convert_to_and_from_opensim(tmp_path, capsys):
    ds = plate_trial(np.full((3, 2), 500.0)).assign(points=markers().points.drop_vars(["frame", "time"]))
    ds = ds.assign_coords(point_type=("point", ["marker", "marker", "angle"]))
    c3dxr.to_c3d(ds, tmp_path / "trial.c3d")
    assert main(["convert", str(tmp_path / "trial.c3d"), "-o", str(tmp_path / "t.trc"), "--rotation", "z-up"]) == 0
    assert main(["convert", str(tmp_path / "trial.c3d"), "-o", str(tmp_path / "t.mot"), "--rotation", "z-up"]) == 0
    assert "1_ground_force_vy" in c3dxr.open_mot(tmp_path / "t.mot")
    feet = ["--feet", "1=r", "--rate", "100", "--units", "mm"]
    assert (
        main(["convert", str(tmp_path / "trial.c3d"), "-o", str(tmp_path / "f.mot"), "--rotation", "z-up", *feet]) == 0
    )
    per_foot = c3dxr.open_mot(tmp_path / "f.mot")
    assert per_foot.sizes["time"] == 3 and float(per_foot["r_ground_force_px"][0]) == pytest.approx(300.0)  # mm
    args = ["convert", str(tmp_path / "t.trc"), "-f", "c3d", "-o", str(tmp_path / "back.c3d")]
    assert main([*args, "--rotation", "z-up", "--units", "mm"]) == 0
    back = c3dxr.open_dataset(tmp_path / "back.c3d")
    np.testing.assert_array_equal(back.points.values, ds.points.values[:, :2])
    capsys.readouterr()
    assert main(["convert", str(tmp_path / "trial.c3d"), "-o", str(tmp_path / "u.trc")]) == 2
    assert "--rotation" in capsys.readouterr().err
    assert (
        main(
            [
                "convert",
                str(tmp_path / "trial.c3d"),
                "-o",
                str(tmp_path / "u.trc"),
                "--rotation",
                "z-up",
                "--rate",
                "50",
            ]
        )
        == 2
    )


# -- the xarray engines -----------------------------------------------------------------------


def test_xarray_engines(tmp_path):
    (tmp_path / "x.trc").write_text(TRC)
    (tmp_path / "y.txt").write_text(TRC)  # found by its first word, whatever the suffix
    (tmp_path / "s.sto").write_text(STO)
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "x.trc"), c3dxr.open_trc(tmp_path / "x.trc"))
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "y.txt", engine="trc"), c3dxr.open_trc(tmp_path / "y.txt"))
    lab = xr.open_dataset(tmp_path / "x.trc", engine="trc", rotation="z-up", units="m")
    xr.testing.assert_identical(lab, c3dxr.open_trc(tmp_path / "x.trc", rotation="z-up", units="m"))
    assert "trc" in xr.backends.list_engines()
    assert xr.backends.list_engines()["trc"].guess_can_open(tmp_path / "y.txt")
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "s.sto"), c3dxr.open_sto(tmp_path / "s.sto"))
    dropped = xr.open_dataset(tmp_path / "s.sto", drop_variables=["a"])
    assert list(dropped.data_vars) == ["b"]


def test_trc_frames_that_skip_are_a_quirk(tmp_path):
    (tmp_path / "f.trc").write_text(TRC.replace("2\t0.01\t1", "5\t0.01\t1"))
    with pytest.warns(c3dxr.C3DWarning, match="renumbered"):
        ds = c3dxr.open_trc(tmp_path / "f.trc")
    assert list(ds.frame.values) == [1, 2]
    with pytest.raises(c3dxr.C3DError, match="Frame#"):
        c3dxr.open_trc(tmp_path / "f.trc", errors="raise")


def test_external_loads_xml(tmp_path):
    import xml.etree.ElementTree as ET

    first, second = np.full((3, 2), 700.0), np.full((3, 2), 800.0)
    (tmp_path / "forces").mkdir()
    mot = tmp_path / "forces" / "grf.mot"
    plate_trial(first, second).c3d.to_mot(mot, rotation="z-up", feet={1: "r", 2: "l"})
    xml = tmp_path / "loads.xml"
    c3dxr.opensim.to_external_loads(xml, mot, bodies={"r": "calcn_r", "l": "calcn_l"})
    root = ET.parse(xml).getroot()
    assert root.tag == "OpenSimDocument" and root.get("Version") == "40000"
    loads = root.find("ExternalLoads")
    assert loads.findtext("datafile") == "forces/grf.mot"  # relative to the XML's folder
    forces = loads.findall("objects/ExternalForce")
    assert [f.findtext("applied_to_body") for f in forces] == ["calcn_r", "calcn_l"]
    assert [f.findtext("force_identifier") for f in forces] == ["r_ground_force_v", "l_ground_force_v"]
    assert [f.findtext("point_identifier") for f in forces] == ["r_ground_force_p", "l_ground_force_p"]
    assert [f.findtext("torque_identifier") for f in forces] == ["r_ground_torque_", "l_ground_torque_"]
    assert {f.findtext("force_expressed_in_body") for f in forces} == {"ground"}
    with pytest.raises(c3dxr.C3DError, match="prefix '1'"):
        c3dxr.opensim.to_external_loads(tmp_path / "other.xml", mot, bodies={"1": "calcn_r"})
    with pytest.raises(FileExistsError):
        c3dxr.opensim.to_external_loads(xml, mot, bodies={"r": "calcn_r"})


@pytest.mark.parametrize("frames", [0, 1])
def test_trc_of_no_frame_and_of_one(tmp_path, frames):
    markers().isel(frame=slice(0, frames)).c3d.to_trc(tmp_path / "s.trc", rotation="y-up", units="mm")
    back = c3dxr.open_trc(tmp_path / "s.trc")
    assert back.sizes["frame"] == frames and list(back.point.values) == ["A", "B"]
    assert back.attrs["POINT:RATE"] == 100.0  # the header's: one frame has no step to measure
    np.testing.assert_array_equal(back.points.values, markers().points.values[:frames, :2])
