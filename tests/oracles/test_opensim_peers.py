"""OpenSim's own readers and writers (the ``opensim`` package: TRCFileAdapter, STOFileAdapter,
TimeSeriesTable, Storage, ExternalForce) and kineticstoolkit's TRC writer as oracles for
c3dxr.opensim, over the corpus files with markers (TRC) and with force plates (MOT).

The expected values are the Dataset's own (``points``, ``ds.c3d.platforms()``) put through the
"z-up" change written out here by hand: OpenSim X = lab x, Y = lab z, Z = -lab y, and
millimetres / 1000 = metres.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import c3dxr
from tests.support.corpus import corpus_params, corpus_path, corpus_rows, open_corpus

opensim = pytest.importorskip("opensim", reason="the opensim wheel is not available for this Python / platform")
opensim.Logger.removeFileSink()  # no opensim.log in the working folder
opensim.Logger.setLevelString("error")  # nor its [info] lines on the console

MARKER_ROWS = [r for r in corpus_rows() if int(r["n_points"]) > 0]
PLATE_ROWS = [r for r in corpus_rows() if "force plates=" in r["notes"] and int(r["n_analog_channels"]) > 0]
TO_METRES = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


def z_up(vectors: np.ndarray) -> np.ndarray:
    """Lab (x, y, z) -> OpenSim (x, z, -y), by hand."""
    return np.stack([vectors[..., 0], vectors[..., 2], -vectors[..., 1]], axis=-1)


def _loaded(row: dict[str, str]):
    """The file's Dataset; one without POINT:UNITS is said to be in mm here (the writers refuse
    to guess a unit: a user sets it the same way), so its values are checked too."""
    try:
        ds = open_corpus(row).load()
    except c3dxr.C3DError as error:  # the corpus's malformed files
        pytest.skip(f"c3dxr refuses the file: {error}")
    if "POINT:UNITS" not in ds.attrs and not ds.points.attrs.get("units"):
        ds = ds.assign_attrs({"POINT:UNITS": "mm"})
        ds["points"].attrs["units"] = "mm"
    return ds


def _markers(ds):
    if "point_type" in ds.coords:
        ds = ds.isel(point=np.flatnonzero(ds["point_type"].values == "marker"))
    if ds.sizes["point"] == 0 or ds.sizes["frame"] == 0:
        pytest.skip("no markers or no frames")
    units = str(ds.points.attrs.get("units", "")).strip()
    if units not in TO_METRES:
        pytest.skip(f"POINT:UNITS {units!r} is not a length unit")
    return ds, TO_METRES[units]


def _numpy(table) -> np.ndarray:
    """A table of doubles as a numpy copy.  The table and its matrix are held in names while
    they are copied: a temporary one is freed under numpy's view of it (a segmentation fault)."""
    matrix = table.getMatrix()
    return np.array(matrix.to_numpy(), copy=True)


@pytest.mark.parametrize("row", corpus_params(MARKER_ROWS))
def test_opensim_reads_every_trc(row, tmp_path):
    ds, to_m = _markers(_loaded(row))
    path = tmp_path / "markers.trc"
    ds.c3d.to_trc(path, rotation="z-up", units="m")
    table = opensim.TimeSeriesTableVec3(str(path))
    assert list(table.getColumnLabels()) == [str(p) for p in ds.point.values]
    np.testing.assert_allclose(np.array(table.getIndependentColumn()), ds.time.values, rtol=0, atol=0)
    got = _numpy(table.flatten()).reshape(ds.sizes["frame"], ds.sizes["point"], 3)
    expected = z_up(ds.points.values.astype(np.float64)) * to_m
    # %.9g keeps a float32 to its precision: 9 significant digits, relative 5e-9
    np.testing.assert_allclose(got, expected, rtol=1e-8, atol=0, equal_nan=True)
    assert table.getTableMetaDataAsString("Units") == "m"
    assert float(table.getTableMetaDataAsString("DataRate")) == pytest.approx(c3dxr.resample.point_rate(ds))


def _plates(ds):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        try:
            plates = ds.c3d.platforms()
        except c3dxr.C3DError as error:
            pytest.skip(f"its plates cannot be used: {error}")
    if plates.sizes["platform"] == 0:
        pytest.skip("no supported plate")
    if str(plates.centre_of_pressure.attrs["units"]) not in TO_METRES:
        pytest.skip("POINT:UNITS is not a length unit")
    return plates


@pytest.mark.parametrize("row", corpus_params(PLATE_ROWS))
def test_opensim_reads_every_mot(row, tmp_path):
    ds = _loaded(row)
    plates = _plates(ds)
    to_m = TO_METRES[str(plates.centre_of_pressure.attrs["units"])]
    path = tmp_path / "grf.mot"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        ds.c3d.to_mot(path, rotation="z-up", units="m")
    table = opensim.TimeSeriesTable(str(path))
    got = _numpy(table)
    labels = list(table.getColumnLabels())
    n = ds.sizes["frame"] * ds.sizes["subsample"]
    assert got.shape == (n, 9 * plates.sizes["platform"])
    for number in plates.platform.values:
        p = {
            k: v.sel(platform=number).transpose("frame", "subsample", "axis").values.reshape(n, 3)
            for k, v in plates.items()
        }
        cop = p["centre_of_pressure"]
        loaded = ~np.isnan(cop).any(axis=1)  # no centre of pressure: OpenSim gets no load (zeros)
        expected = np.concatenate(
            [
                z_up(p["force"]),
                z_up(cop) * to_m,
                z_up(p["free_moment"]) * to_m,
            ],
            axis=1,
        )
        expected[~loaded] = 0.0
        columns = [labels.index(f"{number}_{c}") for c in c3dxr.opensim.sto.GRF_COLUMNS]
        # written in shortest round-trip form: what OpenSim reads is the float64 itself
        np.testing.assert_allclose(got[:, columns], expected, rtol=1e-15, atol=1e-300)


def test_external_force_finds_the_columns(tmp_path):
    """OpenSim's ExternalForce (what an ExternalLoads file sets up) reads plate 1's force, point
    and torque from the MOT by the identifiers of OpenSim's examples."""
    row = next((r for r in PLATE_ROWS if r["file"] == "opensim/sideCutting.c3d"), None)
    if row is None:
        pytest.skip("corpus not found")
    ds = _loaded(row)
    path = tmp_path / "grf.mot"
    ds.c3d.to_mot(path, rotation="z-up", feet={2: "r"})
    table = c3dxr.open_mot(path)
    model = opensim.Model()  # an ExternalForce reads its columns when it joins a model
    foot = opensim.Body("calcn_r", 1.0, opensim.Vec3(0), opensim.Inertia(1))
    model.addBody(foot)
    model.addJoint(opensim.FreeJoint("free", model.getGround(), foot))
    storage = opensim.Storage(str(path))
    force = opensim.ExternalForce(
        storage, "r_ground_force_v", "r_ground_force_p", "r_ground_torque_", "calcn_r", "ground", "ground"
    )
    force.setName("grf_r")
    model.addForce(force)
    model.initSystem()
    stance = np.flatnonzero(table["r_ground_force_vy"].values > 100)
    assert stance.size > 100  # the cut lands on plate 2
    for i in stance[:: stance.size // 10]:
        t = float(table.time[i])
        for kind, get in (("force_v", force.getForceAtTime), ("force_p", force.getPointAtTime)):
            vec = get(t)
            got = [vec.get(k) for k in range(3)]
            np.testing.assert_allclose(got, [table[f"r_ground_{kind}{a}"].values[i] for a in "xyz"], rtol=1e-12)
        vec = force.getTorqueAtTime(t)
        np.testing.assert_allclose(
            [vec.get(k) for k in range(3)], [table[f"r_ground_torque_{a}"].values[i] for a in "xyz"], rtol=1e-12
        )


def test_external_loads_file_applies_the_forces(tmp_path):
    """OpenSim loads the ExternalLoads XML c3dxr writes, finds its data file and applies each
    foot's force, point and torque as the MOT holds them."""
    row = next((r for r in PLATE_ROWS if r["file"] == "opensim/doubleLegLanding.c3d"), None)
    if row is None:
        pytest.skip("corpus not found")
    ds = _loaded(row)
    mot, xml = tmp_path / "grf.mot", tmp_path / "loads.xml"
    ds.c3d.to_mot(mot, rotation="z-up", feet={1: "r", 2: "l"})
    c3dxr.opensim.to_external_loads(xml, mot, bodies={"r": "calcn_r", "l": "calcn_l"})
    table = c3dxr.open_mot(mot)
    loads = opensim.ExternalLoads(str(xml), True)
    model = opensim.Model()
    for side in "rl":
        foot = opensim.Body(f"calcn_{side}", 1.0, opensim.Vec3(0), opensim.Inertia(1))
        model.addBody(foot)
        model.addJoint(opensim.FreeJoint(f"free_{side}", model.getGround(), foot))
    model.addModelComponent(loads)
    model.initSystem()
    assert loads.getSize() == 2
    landing = np.flatnonzero((table["r_ground_force_vy"].values > 100) & (table["l_ground_force_vy"].values > 100))
    assert landing.size > 100  # both feet land, one on each plate
    for k, side in enumerate("rl"):
        force = opensim.ExternalForce.safeDownCast(loads.get(k))
        assert force.getAppliedToBodyName() == f"calcn_{side}"
        for i in landing[:: landing.size // 8]:
            t = float(table.time[i])
            for kind, get in (("force_v", force.getForceAtTime), ("force_p", force.getPointAtTime)):
                vec = get(t)
                expected = [table[f"{side}_ground_{kind}{a}"].values[i] for a in "xyz"]
                np.testing.assert_allclose([vec.get(j) for j in range(3)], expected, rtol=1e-12)


OPENSIM_FILES = [r for r in MARKER_ROWS if r["file"].startswith("opensim/")]


@pytest.mark.parametrize("row", corpus_params(OPENSIM_FILES))
def test_open_trc_reads_what_opensim_writes(row, tmp_path):
    """A TRC written by OpenSim's TRCFileAdapter (its own formatting, ``nan`` for gaps) reads
    back to the values OpenSim was given."""
    ds, to_m = _markers(_loaded(row))
    values = ds.points.values.astype(np.float64)
    table = opensim.TimeSeriesTableVec3()
    table.setColumnLabels([str(p) for p in ds.point.values])
    for f, t in enumerate(ds.time.values):
        vectors = opensim.RowVectorVec3(ds.sizes["point"])
        for j in range(ds.sizes["point"]):
            vectors[j] = opensim.Vec3(*values[f, j])
        table.appendRow(float(t), vectors)
    table.addTableMetaDataString("DataRate", str(float(ds.attrs["POINT:RATE"])))
    table.addTableMetaDataString("Units", str(ds.points.attrs["units"]))
    path = tmp_path / "opensim.trc"
    opensim.TRCFileAdapter().write(table, str(path))
    back = c3dxr.open_trc(path)
    # OpenSim writes 15 significant digits (not always the float64's shortest form)
    np.testing.assert_allclose(back.points.values, values, rtol=1e-14, atol=0, equal_nan=True)
    np.testing.assert_allclose(back.time.values, ds.time.values, rtol=1e-14, atol=1e-300)
    assert list(back.point.values) == list(ds.point.values)


def test_open_sto_reads_what_opensim_writes(tmp_path):
    """STOFileAdapter's tables of doubles and of Vec3, read to the values OpenSim was given."""
    rng = np.random.default_rng(13)
    times = np.arange(50) / 100.0
    values = rng.normal(size=(50, 3)) * 30
    values[7, 1] = np.nan
    table = opensim.TimeSeriesTable()
    table.setColumnLabels(["hip_flexion_r", "knee_angle_r", "pelvis_tx"])
    for t, row in zip(times, values, strict=True):
        table.appendRow(float(t), opensim.RowVector(row.tolist()))
    table.addTableMetaDataString("inDegrees", "yes")
    opensim.STOFileAdapter().write(table, str(tmp_path / "ik.mot"))
    ik = c3dxr.open_mot(tmp_path / "ik.mot")
    assert ik.attrs["inDegrees"] == "yes"
    np.testing.assert_allclose(ik.time.values, times, rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(
        np.column_stack([ik[k].values for k in ik.data_vars]), values, rtol=1e-14, equal_nan=True
    )

    vec = opensim.TimeSeriesTableVec3()
    vec.setColumnLabels(["a", "b"])
    for t, row in zip(times, values, strict=True):
        vectors = opensim.RowVectorVec3(2)
        vectors[0] = opensim.Vec3(*row)
        vectors[1] = opensim.Vec3(*(-row))
        vec.appendRow(float(t), vectors)
    opensim.STOFileAdapterVec3.write(vec, str(tmp_path / "vec.sto"))
    v = c3dxr.open_sto(tmp_path / "vec.sto")
    np.testing.assert_allclose(v["a"].values, values, rtol=1e-14, equal_nan=True)
    np.testing.assert_allclose(v["b"].values, -values, rtol=1e-14, equal_nan=True)


KTK_FILES = [r for r in MARKER_ROWS if r["file"].startswith(("kineticstoolkit/", "opensim/sideCutting"))]


@pytest.mark.parametrize("row", corpus_params(KTK_FILES))
def test_open_trc_reads_what_kineticstoolkit_writes(row, tmp_path):
    """kineticstoolkit reads the C3D itself (through ezc3d) and writes a TRC in metres with 5
    decimals and a DataRate of frames / step: open_trc repairs the rate (with a warning) and
    gives kineticstoolkit's marker values to their 5 decimals."""
    ktk = pytest.importorskip("kineticstoolkit")
    ds, to_m = _markers(_loaded(row))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # its note that mm became m
        markers = ktk.read_c3d(str(corpus_path(row)), convert_point_unit=True)["Points"]
    path = tmp_path / "ktk.trc"
    ktk.kinematics.write_trc_file(markers, str(path))
    with pytest.warns(c3dxr.C3DWarning, match="DataRate"):
        back = c3dxr.open_trc(path)
    assert back.attrs["POINT:RATE"] == pytest.approx(c3dxr.resample.point_rate(ds), rel=1e-3)
    labels = list(markers.data)
    got = back.points.values
    expected = np.stack([markers.data[k][:, :3] for k in labels], axis=1)
    np.testing.assert_allclose(got, expected, rtol=0, atol=5.01e-6, equal_nan=True)  # %.5f: half a step
    # and they are c3dxr's own values of the file, in metres
    np.testing.assert_allclose(
        got, ds.points.sel(point=labels).values * to_m, rtol=0, atol=5.01e-6 + 5e-7, equal_nan=True
    )  # and the float32 step at 2 m: ezc3d's metres are float32
