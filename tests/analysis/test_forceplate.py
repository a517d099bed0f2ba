"""Force platforms (c3dxr.analysis.forceplate): known answers on synthetic plates, and ezc3d on the corpus.

Synthetic: a point force applied at a known point of the surface of a plate of each type 1-4
(one Dataset holding all four, signals derived from the wrench by hand, CHANNEL shuffled, a
baseline offset, a flipped ORIGIN) must come back as that force, that point as the centre of
pressure, and moments (P - centre) x F + T n and P x F + T n.

Corpus: every file whose FORCE_PLATFORM declares plates is computed by c3dxr and by ezc3d's
force-platform module (``tests/support/forceplate_peer.py``, a child process per file), both without
baseline removal and without a threshold (ezc3d has neither).  Two comparisons per file:
- c3dxr on its own analogs against ezc3d (``RTOL``), and
- c3dxr's formulas on ezc3d's analogs against ezc3d (``RTOL_SAME_INPUT``): the arithmetic alone,
  so a decoding difference (test_corpus_peers) cannot hide a formula difference or pass for one.
A file not in :data:`OUTCOMES` must agree on both; an entry says why it does not and how far
it agrees, and is checked to still be needed.

Conventions of ezc3d 1.7.2 (``src/modules/ForcePlatforms.cpp``) translated for every file:
- type 1: its moment is ``F x COP - Tz``, the negative of the moment about the centre that it
  reports for types 2-4 (``COP x F + T``); compared negated.
- its ``Tz`` is the vector ``R (Mc - COP x F)``: along the plate normal, except where a Kistler
  FPCOPPOLY moved the COP, which leaves an in-plane part that is no couple about the normal;
  compared is its component along the plate normal (c3dxr's ``free_moment``).

Tolerances.  c3dxr's analogs are float32 (relative rounding 6e-8, one or two roundings) where
ezc3d decodes in float64; the outputs are sums of up to eight signals times lever arms or
CAL_MATRIX entries that partly cancel, and the COP divides by the normal force.  The worst
case over the agreeing files is 8e-8 of the plate's peak force, 2.3e-7 of its peak moment
(also the scale of the free moment) and 4.4e-7 of its half diagonal for the COP; RTOL = 1e-5 of
those scales leaves a 20x margin and is two orders below the smallest real difference in
OUTCOMES (1e-3 of the half diagonal: testStatic's COP).  On ezc3d's own analogs both sides
compute in float64 from the same numbers (worst 2.5e-14): RTOL_SAME_INPUT = 1e-10.  The COP and
the free moment are compared where the normal force exceeds 5 % of its peak and 10 N (below,
both are a ratio of noise, and NaN by default).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr.analysis import forceplate
from tests.support.corpus import CORPUS, corpus_params, corpus_path, corpus_rows
from tests.support.forceplate_peer import PeerPlatforms, run_ezc3d_platforms

RTOL = 1e-5
RTOL_SAME_INPUT = 1e-10
LOADED = 0.05  # COP and free moment are compared where the normal force exceeds this fraction of its
# peak and the default threshold (10 N)

# -- synthetic plates -----------------------------------------------------------------------

HALF = np.array([200.0, 300.0])  # plate half sizes along plate x, y (mm)
ORIGINS = {  # ORIGIN as used, and as stored (the flip of oz > 0 exercised for type 2 and 3)
    1: (np.zeros(3), np.zeros(3)),
    2: (np.array([1.5, -2.0, -40.0]), np.array([-1.5, 2.0, 40.0])),
    3: (np.array([120.0, 200.0, -50.0]), np.array([120.0, 200.0, 50.0])),
    4: (np.array([0.5, 0.8, -35.0]), np.array([0.5, 0.8, -35.0])),
}


def rotation(tilt: float) -> np.ndarray:
    """Plate axes in the lab (columns): plate x along lab y, plate y along lab x, z down; then
    tilted by ``tilt`` degrees about the lab axis (1, 1, 0)."""
    floor = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    k = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    t = np.radians(tilt)
    skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    tilt_matrix = np.eye(3) + np.sin(t) * skew + (1 - np.cos(t)) * skew @ skew
    return tilt_matrix @ floor


@dataclass
class Synthetic:
    ds: xr.Dataset
    force: np.ndarray  # (frame, subsample, plate, 3) lab
    cop: np.ndarray  # NaN where unloaded
    moment: np.ndarray  # about the surface centre
    moment_lab_origin: np.ndarray
    free_moment: np.ndarray  # NaN where unloaded


def loads(n_frames: int, n_sub: int, plate: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: the point of application (plate x, y), the force (plate axes) and Tz; frames
    1-2 unloaded, the last sample of frame 3 at 5 N (below the default threshold)."""
    s = np.arange(n_frames * n_sub, dtype=np.float64) + plate
    point = np.stack([HALF[0] * 0.8 * np.sin(0.7 * s), HALF[1] * 0.8 * np.cos(0.3 * s)], axis=-1)
    force = np.stack([40 * np.sin(s), -60 * np.cos(1.3 * s), 700 + 100 * np.sin(0.5 * s)], axis=-1)
    tz = 3000.0 * np.sin(0.9 * s)
    loaded = np.ones(n_frames * n_sub)
    loaded[: 2 * n_sub] = 0
    loaded[3 * n_sub - 1] = 5 / force[3 * n_sub - 1, 2]
    return point, force * loaded[:, None], tz * loaded


def signals(kind: int, point: np.ndarray, force: np.ndarray, tz: np.ndarray, cal: np.ndarray) -> np.ndarray:
    """The plate's channels (sample, signal) for a force at ``point`` on the surface plus Tz."""
    r = np.concatenate([point, np.zeros((len(point), 1))], axis=1)
    centre_moment = np.cross(r, force) + tz[:, None] * np.array([0.0, 0.0, 1.0])
    o = ORIGINS[kind][0]
    if kind == 1:
        cop = np.where((force[:, 2] != 0)[:, None], point, 37.0)  # unloaded: junk positions
        return np.concatenate([force, cop, tz[:, None]], axis=1)
    if kind == 3:  # the 8 signals (least norm) giving F and the moment about the sensor plane
        a, b, az0 = o
        kistler = np.array(
            [
                [1, 1, 0, 0, 0, 0, 0, 0],  # Fx = fx12 + fx34
                [0, 0, 1, 1, 0, 0, 0, 0],  # Fy = fy14 + fy23
                [0, 0, 0, 0, 1, 1, 1, 1],  # Fz = fz1 + fz2 + fz3 + fz4
                [0, 0, 0, 0, b, b, -b, -b],  # Mx = b (fz1 + fz2 - fz3 - fz4)
                [0, 0, 0, 0, -a, a, a, -a],  # My = a (-fz1 + fz2 + fz3 - fz4)
                [-b, b, a, -a, 0, 0, 0, 0],  # Mz = b (fx34 - fx12) + a (fy14 - fy23)
            ]
        )
        sensor_plane = centre_moment - np.cross(force, [0.0, 0.0, az0])
        return np.concatenate([force, sensor_plane], axis=1) @ np.linalg.pinv(kistler).T
    six = np.concatenate([force, centre_moment - np.cross(force, o)], axis=1)
    return six @ np.linalg.inv(cal).T if kind == 4 else six


def synthetic(kinds: tuple[int, ...] = (1, 2, 3, 4), tilt: float = 0.0, n_frames: int = 6, n_sub: int = 3) -> Synthetic:
    """A Dataset with one plate of each kind side by side, and the answers."""
    rot = rotation(tilt)
    rng = np.random.default_rng(5)
    cal = np.eye(6) * [2.9, 2.9, 11.5, 1500, 1500, 750] + rng.normal(0, 0.02, (6, 6))
    columns, corners, expected = [], [], {k: [] for k in ("force", "cop", "moment", "moment_lab_origin", "free_moment")}
    n = n_frames * n_sub
    for p, kind in enumerate(kinds):
        centre = np.array([700.0 * p, 400.0, 10.0 * p])
        corner_xy = HALF * np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]])
        corners.append(centre + np.concatenate([corner_xy, np.zeros((4, 1))], axis=1) @ rot.T)
        point, force, tz = loads(n_frames, n_sub, p)
        columns.append(signals(kind, point, force, tz, cal))
        at = centre + np.concatenate([point, np.zeros((n, 1))], axis=1) @ rot.T
        lab_force, free = force @ rot.T, tz[:, None] * rot[:, 2]
        unloaded = (np.abs(force[:, 2]) < forceplate.DEFAULT_THRESHOLD)[:, None]
        expected["force"].append(lab_force)
        expected["cop"].append(np.where(unloaded, np.nan, at))
        expected["moment"].append(np.cross(at - centre, lab_force) + free)
        expected["moment_lab_origin"].append(np.cross(at, lab_force) + free)
        expected["free_moment"].append(np.where(unloaded, np.nan, free))
    ds = _dataset(kinds, columns, np.stack(corners), cal, n_frames, n_sub)
    shaped = {k: np.stack(v, axis=1).reshape(n_frames, n_sub, len(kinds), 3) for k, v in expected.items()}
    return Synthetic(ds, **shaped)


def _dataset(
    kinds: tuple[int, ...], columns: list[np.ndarray], corners: np.ndarray, cal: np.ndarray, n_frames: int, n_sub: int
) -> xr.Dataset:
    """Channels: an EMG channel first, then each plate's signals in reverse order, each with a
    baseline offset (type 1's COP signals excepted); ZERO = [1, 2], the unloaded frames."""
    rows = max(forceplate.SIGNALS[k] for k in kinds)
    channel_table = np.zeros((rows, len(kinds)), np.int64)
    data = [np.zeros(n_frames * n_sub)]
    for p, (kind, block) in enumerate(zip(kinds, columns, strict=True)):
        offsets = np.array([0.0 if (kind == 1 and i in (3, 4)) else 0.25 * (i + 1) for i in range(block.shape[1])])
        first = len(data)
        data += list((block + offsets)[:, ::-1].T)
        channel_table[: block.shape[1], p] = np.arange(first + block.shape[1], first, -1)
    analogs = np.stack(data, axis=-1).reshape(n_frames, n_sub, -1)
    labels = ["EMG"] + [f"S{i}" for i in range(1, analogs.shape[-1])]
    return xr.Dataset(
        {"analogs": (("frame", "subsample", "channel"), analogs)},
        coords={"frame": np.arange(1, n_frames + 1), "subsample": np.arange(n_sub), "channel": labels},
        attrs={
            "POINT:RATE": np.float32(100),
            "POINT:UNITS": "mm",
            "ANALOG:RATE": np.float32(100 * n_sub),
            "FORCE_PLATFORM:USED": np.int16(len(kinds)),
            "FORCE_PLATFORM:TYPE": np.array(kinds, np.int16),
            "FORCE_PLATFORM:ZERO": np.array([1, 2], np.int16),
            "FORCE_PLATFORM:CORNERS": corners.ravel().astype(np.float64),  # (plate, corner, axis) C = (3, 4, n) F
            "FORCE_PLATFORM:ORIGIN": np.concatenate([ORIGINS[k][1] for k in kinds]),
            "FORCE_PLATFORM:CHANNEL": channel_table.ravel(order="F").astype(np.int16),
            "FORCE_PLATFORM:CAL_MATRIX": np.concatenate([cal.ravel(order="F")] * len(kinds)),
        },
    )


def assert_matches(result: xr.Dataset, expected: Synthetic, rtol: float = 1e-9) -> None:
    scale = {"force": 1e3, "cop": 1e3, "moment": 1e6, "moment_lab_origin": 1e6, "free_moment": 1e4}
    names = {"cop": "centre_of_pressure"}
    for key, size in scale.items():
        got = result[names.get(key, key)].values
        want = getattr(expected, key)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want), err_msg=key)
        np.testing.assert_allclose(got, want, rtol=0, atol=rtol * size, equal_nan=True, err_msg=key)


@pytest.mark.parametrize("tilt", [0.0, 12.0])
def test_point_force_on_each_type(tilt: float) -> None:
    expected = synthetic(tilt=tilt)
    result = forceplate.forces(expected.ds)
    assert result["platform"].values.tolist() == [1, 2, 3, 4]
    assert result["type"].values.tolist() == [1, 2, 3, 4]
    assert result["force"].dims == ("frame", "subsample", "platform", "axis")
    assert_matches(result, expected)
    np.testing.assert_allclose(result["origin"].values, np.stack([ORIGINS[k][0] for k in (1, 2, 3, 4)]))
    assert result["moment"].attrs["units"] == "Nmm" and result["centre_of_pressure"].attrs["units"] == "mm"


def test_accessor_and_a_written_file(tmp_path: Path) -> None:
    expected = synthetic(tilt=12.0)
    assert_matches(expected.ds.c3d.platforms(), expected)
    ds = expected.ds.assign(analogs=expected.ds["analogs"].astype(np.float32))
    c3dxr.to_c3d(ds, tmp_path / "plates.c3d")
    back = c3dxr.open_dataset(tmp_path / "plates.c3d")
    assert_matches(back.c3d.platforms(), expected, rtol=2e-4)  # float32 signals of up to 1e6


def test_baseline_and_threshold() -> None:
    expected = synthetic()
    raw = forceplate.forces(expected.ds, baseline=False)
    offset = raw["force"] - expected.force
    assert float(abs(offset).max()) > 0.1  # the offsets are there without the baseline
    np.testing.assert_allclose(offset.std(("frame", "subsample")), 0, atol=1e-9)  # and constant
    every = forceplate.forces(expected.ds, threshold=0.0)
    cop = every["centre_of_pressure"].values
    assert np.isnan(cop[:2]).all() and np.isfinite(cop[2:]).all()  # only the zero-force frames
    assert np.isnan(expected.cop[2, -1]).all() and np.isfinite(cop[2, -1]).all()  # 5 N: shown at 0


@pytest.mark.parametrize(
    ("zero", "frames"), [([0, 0], None), ([1, 0], None), ([0, 2], (1, 2)), ([2, 3], (2, 3)), ([5, 40], (5, 6))]
)
def test_zero_ranges(zero: list[int], frames: tuple[int, int] | None) -> None:
    ds = synthetic().ds
    ds.attrs["FORCE_PLATFORM:ZERO"] = np.array(zero, np.int16)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert forceplate.baseline_frames(ds) == frames
    assert bool(caught) == (zero[1] > ds.sizes["frame"])  # a range past the data is reported
    result = forceplate.forces(ds, errors="ignore")
    assert result.attrs["baseline_frames"].tolist() == (list(frames) if frames else [])


def test_kistler_cop_correction_in_millimetres() -> None:
    """FPCOPPOLY: ax -= (P3x ax^3 + P6x ax) with ax in mm, whatever POINT:UNITS is."""
    poly = np.zeros(12)
    poly[2], poly[5], poly[11] = 1e-6, 0.01, -0.02  # P3x (mm^-2), P6x, P6y
    expected = synthetic(kinds=(3,))
    plain = forceplate.forces(expected.ds)["centre_of_pressure"].sel(platform=1).values
    centre = expected.ds.c3d.platforms()["centre"].sel(platform=1).values
    rot = rotation(0.0)
    x, y = ((plain - centre) @ rot)[..., 0], ((plain - centre) @ rot)[..., 1]
    for units, mm in (("mm", 1.0), ("m", 1000.0)):
        ds = expected.ds.copy()
        ds.attrs |= {"FORCE_PLATFORM:FPCOPPOLY": poly, "POINT:UNITS": units}
        ds.attrs["FORCE_PLATFORM:CORNERS"] = ds.attrs["FORCE_PLATFORM:CORNERS"] / mm
        ds.attrs["FORCE_PLATFORM:ORIGIN"] = ds.attrs["FORCE_PLATFORM:ORIGIN"] / mm
        corrected = forceplate.forces(ds)["centre_of_pressure"].sel(platform=1).values * mm
        plate_xy = (corrected - centre) @ rot
        np.testing.assert_allclose(plate_xy[..., 0], x - (1e-6 * x**3 + 0.01 * x), rtol=1e-9)
        np.testing.assert_allclose(plate_xy[..., 1], y + 0.02 * y, rtol=1e-9)
        assert np.allclose(
            forceplate.forces(ds, cop_correction=False)["centre_of_pressure"].values * mm,
            plain[:, :, None],
            equal_nan=True,
        )


def test_unsupported_types_are_left_out() -> None:
    ds = synthetic().ds
    ds.attrs["FORCE_PLATFORM:TYPE"] = np.array([1, 5, 3, 21], np.int16)
    with pytest.warns(c3dxr.C3DWarning) as caught:
        result = forceplate.forces(ds)
    assert [str(w.message).split(";")[0] for w in caught] == [
        "FORCE_PLATFORM:TYPE of plate 2 is 5",
        "FORCE_PLATFORM:TYPE of plate 4 is 21",
    ]
    assert result["platform"].values.tolist() == [1, 3]  # the plates keep their numbers
    with pytest.raises(c3dxr.C3DError, match="only types 1-4"):
        forceplate.forces(ds, errors="raise")


def test_missing_cal_matrix_is_identity() -> None:
    expected = synthetic(kinds=(4, 2))
    ds = expected.ds.copy()
    ds.attrs["FORCE_PLATFORM:CAL_MATRIX"] = np.zeros(0)
    with pytest.warns(c3dxr.C3DWarning, match="identity used"):
        result = forceplate.forces(ds)
    raw = expected.ds["analogs"].values[..., expected.ds.attrs["FORCE_PLATFORM:CHANNEL"][:3] - 1]
    raw = raw - raw[:2].mean(axis=(0, 1))  # the baseline over ZERO = [1, 2]
    np.testing.assert_allclose(
        result["force"].sel(platform=1).values, raw @ rotation(0.0).T, atol=1e-9
    )  # signals as they are
    np.testing.assert_allclose(result["force"].sel(platform=2).values, expected.force[:, :, 1], atol=1e-9)


def test_parameters_that_cannot_be_used() -> None:
    ds = synthetic().ds
    bad = ds.copy()
    bad.attrs["FORCE_PLATFORM:CHANNEL"] = np.where(
        ds.attrs["FORCE_PLATFORM:CHANNEL"] == 2, 99, ds.attrs["FORCE_PLATFORM:CHANNEL"]
    )
    with pytest.raises(c3dxr.C3DError, match="names channels \\[99\\]"):
        forceplate.forces(bad, errors="raise")
    with pytest.warns(c3dxr.C3DWarning, match="names channels \\[99\\].*plate 1 left out"):
        others = forceplate.forces(bad)  # one bad plate loses only itself
    assert 1 not in others["platform"].values and others.sizes["platform"] == ds.c3d.platforms().sizes["platform"] - 1
    short = ds.copy()
    short.attrs["FORCE_PLATFORM:CORNERS"] = ds.attrs["FORCE_PLATFORM:CORNERS"][:40]
    with pytest.raises(c3dxr.C3DError, match="CORNERS holds 40 values"):
        forceplate.forces(short)
    none = ds.copy()
    none.attrs = {k: v for k, v in ds.attrs.items() if not k.startswith("FORCE_PLATFORM")}
    assert forceplate.forces(none).sizes["platform"] == 0
    with pytest.raises(c3dxr.C3DError, match="analogs"):
        forceplate.forces(ds.drop_vars("analogs"))


# -- corpus against ezc3d -------------------------------------------------------------------

# MANIFEST's notes name the plates of a file ('force plates=N'); it leaves out this one's.
UNNOTED = ("c3d.org/sample15/FP1.C3D",)


def plate_rows() -> list[dict[str, str]]:
    return [r for r in corpus_rows() if "force plates=" in r["notes"] or r["file"] in UNNOTED]


@dataclass(frozen=True)
class Outcome:
    """How c3dxr relates to ezc3d's platforms on a file where they do not simply agree."""

    why: str
    fails: str = ""  # ezc3d's error: it computes nothing
    samples: bool = False  # ezc3d gives another number of samples (its analog decoding)
    analogs: bool = False  # ezc3d decodes the analogs otherwise; agrees on its own analogs
    origin: bool = False  # ezc3d's type-3 ORIGIN convention; agrees given ezc3d's origin
    twin: str = ""  # the same trial in another file, which ezc3d reads: c3dxr here agrees with it


MIPS = "MIPS processor type not supported"
NO_RATE = (
    "ezc3d reads no analog sample (no ANALOG:RATE: it takes 0 samples per frame; "
    "test_corpus_peers NO_ANALOG_RATE), so its platforms have 0 samples against c3dxr's {n}."
)
TYPE3_ORIGIN = (
    "Type-3 ORIGIN stored as (a, b, +az0) = {o}. ezc3d negates the whole vector when oz > 0 (as "
    "for types 2 and 4), so it uses sensors at (-a, -b): Mx, My, Mz and the COP come out mirrored "
    "about the plate centre. a and b are sensor offsets (Kistler: positive values, sensor 1 at "
    "(+a, +b)); c3dxr keeps them and only makes az0 negative, and its COP follows the feet "
    "(test_type3_origin_convention). Agrees with ezc3d when given ezc3d's origin."
)

OUTCOMES: dict[str, Outcome] = {
    "btk/others/561xxa01_anonym.C3D": Outcome(NO_RATE.format(n="361 x 1"), samples=True),
    "c3d.org/sample28/dynamic.C3D": Outcome(NO_RATE.format(n="296 x 1"), samples=True),
    "c3d.org/sample28/type1.C3D": Outcome(NO_RATE.format(n="296 x 1"), samples=True),
    "c3d.org/sample01/Eb015si.c3d": Outcome(
        "MIPS: ezc3d cannot read it; c3dxr's plates agree with ezc3d's on the Intel integer copy.",
        fails=MIPS,
        twin="c3d.org/sample01/Eb015pi.c3d",
    ),
    "c3d.org/sample01/Eb015sr.c3d": Outcome(
        "MIPS: ezc3d cannot read it; c3dxr's plates agree with ezc3d's on the Intel float copy.",
        fails=MIPS,
        twin="c3d.org/sample01/Eb015pr.c3d",
    ),
    "c3d.org/sample18/bad_parameter_section.c3d": Outcome(
        "Corrupt parameter section: ezc3d exhausts the child's memory limit (test_corpus_peers); "
        "c3dxr computes the two type-2 plates from the parameters it keeps.",
        fails="bad_alloc",
    ),
    "cgm2-uploader/WithNewPafFields/Static - CGM2 1.c3d": Outcome(
        "Both plates are TYPE 5 (Visual3D's 8-channel AMTI variant): ezc3d refuses the file, "
        "c3dxr leaves both plates out with a C3DWarning.",
        fails="Type 5 is not supported",
    ),
    "humon/GaitExtractToolbox16/testStatic.c3d": Outcome(
        "ANALOG:FORMAT = UNSIGNED: ezc3d decodes the plate channels with |int16 OFFSET| "
        "(test_corpus_peers); agrees on ezc3d's analogs.",
        analogs=True,
    ),
    "c3d.org/sample27/kyowadengyo.c3d": Outcome(
        "ezc3d takes POINT:USED = 12 for the 11 points the file holds and reads 145 misaligned "
        "frames (test_corpus_peers), and " + TYPE3_ORIGIN.format(o="(270, 360, 32.5)") + " (on ezc3d's analogs)",
        samples=True,
        origin=True,
    ),
    **{
        f"c3d.org/sample26/{name}.c3d": Outcome(TYPE3_ORIGIN.format(o="(120, 200, 48)"), origin=True)
        for name in (
            "Capture0002",
            "Capture0003",
            "Capture0004",
            "Walking_Hybrid_1_1",
            "Walking_Hybrid_1_2",
            "Walking_Hybrid_1_5",
            "Walking_Hybrid_2",
        )
    },
}


@pytest.fixture(scope="module")
def ezc3d_platforms(tmp_path_factory: pytest.TempPathFactory) -> dict[Path, PeerPlatforms | str]:
    pytest.importorskip("ezc3d")
    paths = [corpus_path(row) for row in plate_rows()]
    return run_ezc3d_platforms(paths, tmp_path_factory.mktemp("ezc3d-platforms"), workers=2, timeout=60.0)


def mine(ds: xr.Dataset) -> xr.Dataset:
    """c3dxr with ezc3d's settings: no baseline, no threshold."""
    return forceplate.forces(ds, threshold=0.0, baseline=False, errors="ignore")


def on_peer_analogs(ds: xr.Dataset, peer: PeerPlatforms) -> xr.Dataset:
    """The Dataset's parameters with ezc3d's analog samples, one subsample per frame."""
    analogs = peer.analogs.T[:, None, :]
    return xr.Dataset({"analogs": (("frame", "subsample", "channel"), analogs)}, attrs=ds.attrs)


def with_peer_origin(ds: xr.Dataset, peer: PeerPlatforms) -> xr.Dataset:
    out = ds.copy()
    out.attrs["FORCE_PLATFORM:ORIGIN"] = peer.origin.ravel()
    return out


def _flat(result: xr.Dataset, name: str) -> np.ndarray:
    """A variable as ezc3d lays it out: (plate, 3, sample)."""
    v = result[name].values
    return v.reshape(-1, v.shape[2], 3).transpose(1, 2, 0)


def peer_in_our_conventions(result: xr.Dataset, peer: PeerPlatforms) -> dict[str, np.ndarray]:
    """ezc3d's quantities for c3dxr's plates, with the module docstring's translations."""
    index = result["platform"].values - 1
    moment = np.where((result["type"].values == 1)[:, None, None], -peer.moment[index], peer.moment[index])
    normal = result["rotation"].values[:, :, 2]  # (plate, 3)
    tz = normal[:, :, None] * np.einsum("pas,pa->ps", peer.Tz[index], normal)[:, None, :]
    return {
        "force": peer.force[index],
        "moment": moment,
        "centre_of_pressure": peer.center_of_pressure[index],
        "free_moment": tz,
    }


def disagreements(result: xr.Dataset, peer: PeerPlatforms, rtol: float) -> dict[str, str]:
    """Quantities on which c3dxr's result and ezc3d's differ beyond ``rtol``, with how much."""
    theirs = peer_in_our_conventions(result, peer)
    if theirs["force"].shape != _flat(result, "force").shape:
        return {"samples": f"{_flat(result, 'force').shape} vs {theirs['force'].shape}"}
    force = _flat(result, "force")
    normal = np.abs(np.einsum("pas,pa->ps", force, result["rotation"].values[:, :, 2]))
    loaded = normal > np.maximum(LOADED * normal.max(axis=1, keepdims=True), forceplate.DEFAULT_THRESHOLD)
    half_diagonal = np.linalg.norm(result["corners"].values - result["centre"].values[:, None], axis=-1).max(axis=1)
    peak = {name: np.nanmax(np.linalg.norm(theirs[name], axis=1), axis=1) for name in ("force", "moment")}
    scale = {
        "force": peak["force"],
        "moment": peak["moment"],
        "free_moment": peak["moment"],
        "centre_of_pressure": half_diagonal,
    }
    out = {}
    for name, values in theirs.items():
        error = np.linalg.norm(_flat(result, name) - values, axis=1)  # (plate, sample)
        if name in ("centre_of_pressure", "free_moment"):
            error = np.where(loaded, error, 0.0)
        worst = np.nanmax(error / np.where(scale[name] > 0, scale[name], 1.0)[:, None], initial=0.0)
        if not worst <= rtol:  # NaN counts as a disagreement
            out[name] = f"{worst:.2g} of the scale"
    return out


@pytest.mark.parametrize("row", corpus_params(plate_rows()))
def test_file_agrees_with_ezc3d(row: dict[str, str], ezc3d_platforms: dict[Path, PeerPlatforms | str]) -> None:
    path = corpus_path(row)
    peer = ezc3d_platforms[path]
    outcome = OUTCOMES.get(row["file"], Outcome("agrees"))
    ds = c3dxr.open_dataset(path, errors="ignore")
    result = mine(ds)
    used = int(np.ravel(ds.attrs["FORCE_PLATFORM:USED"])[0])
    kinds = np.ravel(ds.attrs["FORCE_PLATFORM:TYPE"])[:used].tolist()
    assert result["type"].values.tolist() == [k for k in kinds if k in forceplate.SIGNALS]  # others left out
    if outcome.fails:
        assert isinstance(peer, str), "ezc3d now computes the file: update OUTCOMES"
        assert outcome.fails in peer, f"ezc3d fails otherwise than OUTCOMES says: {peer}"
        if outcome.twin:
            twin = ezc3d_platforms[corpus_path({"file": outcome.twin})]
            assert not isinstance(twin, str) and not disagreements(result, twin, RTOL)
        return
    assert not isinstance(peer, str), f"ezc3d fails, and OUTCOMES does not say so: {peer}"

    own = disagreements(result, peer, RTOL)
    if outcome.samples or outcome.analogs or outcome.origin:
        assert own, "c3dxr agrees with ezc3d: update OUTCOMES"
    else:
        assert not own, f"c3dxr and ezc3d disagree: {own}"
    if outcome.samples:
        assert "samples" in own, f"ezc3d gives as many samples as c3dxr: {own}"
    if peer.analogs.size == 0:
        return  # nothing more to compare (ezc3d has no analog sample)
    same_input = on_peer_analogs(ds, peer)
    if outcome.origin:
        assert disagreements(mine(same_input), peer, RTOL_SAME_INPUT), "agrees without ezc3d's origin"
        same_input = with_peer_origin(same_input, peer)
        if not outcome.samples:
            assert not disagreements(mine(with_peer_origin(ds, peer)), peer, RTOL), "differs beyond the origin"
    assert not disagreements(mine(same_input), peer, RTOL_SAME_INPUT), "c3dxr's formulas differ from ezc3d's"


def test_every_file_with_plates_is_checked() -> None:
    rows = corpus_rows()
    if not rows:
        pytest.skip(f"corpus not found at {CORPUS}")
    checked = {r["file"] for r in plate_rows()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        declared = set()
        for row in rows:
            try:
                ds = c3dxr.open_dataset(corpus_path(row), errors="ignore")
            except c3dxr.C3DError:
                continue
            if int(np.ravel(ds.attrs.get("FORCE_PLATFORM:USED", 0))[0]) > 0:
                declared.add(row["file"])
    assert declared == checked
    assert set(OUTCOMES) <= checked


# -- corpus: properties without a peer ------------------------------------------------------


@pytest.mark.parametrize("row", corpus_params(plate_rows()))
def test_baseline_zeroes_the_zero_frames(row: dict[str, str]) -> None:
    """With a ZERO range, the force (and for types 2-4 the moment, linear in the signals) has
    zero mean over those frames; without one, baseline=True changes nothing."""
    ds = c3dxr.open_dataset(corpus_path(row), errors="ignore")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = forceplate.forces(ds, threshold=0.0)
        first_last = forceplate.baseline_frames(ds)
    if first_last is None:
        for name, values in mine(ds).data_vars.items():
            np.testing.assert_array_equal(result[name].values, values.values)
        return
    window = result.isel(frame=slice(first_last[0] - 1, first_last[1])).mean(("frame", "subsample"))
    peak = abs(mine(ds)).max(("frame", "subsample", "axis"))
    linear = result["type"] != 1
    # a plate loaded over the ZERO frames (StandingReference: someone on plate 2 from the first
    # frame) keeps its signals: the baseline would remove the body weight
    loaded = ~result["baselined"]
    assert (abs(window["force"]).max("axis") >= forceplate.LOADED_FORCE).where(loaded, True).all()
    raw = forceplate.forces(ds, threshold=0.0, baseline=False)
    np.testing.assert_array_equal(result["force"].where(loaded).values, raw["force"].where(loaded).values)
    window = window.where(~loaded, 0.0)
    assert (abs(window["force"]).max("axis") <= 1e-9 * peak["force"] + 1e-12).all()
    assert (abs(window["moment"]).max("axis") <= 1e-9 * peak["moment"] + 1e-12).where(linear, True).all()


TYPE3_FILES = [
    "c3d.org/sample26/Walking_Hybrid_1_1.c3d",
    "c3d.org/sample26/Capture0002.c3d",
    "c3d.org/sample27/kyowadengyo.c3d",
]


@pytest.mark.parametrize("name", TYPE3_FILES)
def test_type3_origin_convention(name: str) -> None:
    """Where a type-3 ORIGIN has oz > 0, keeping a and b puts the COP under the feet: the median
    distance in the floor plane from the COP (at > 100 N) to the nearest marker is < 65 mm; with
    a and b negated as ezc3d does it is at least twice that."""
    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"corpus not found at {CORPUS}")
    ds = c3dxr.open_dataset(path, errors="ignore")
    flipped = ds.copy()
    origin = ds.c3d.parameter("FORCE_PLATFORM:ORIGIN").copy()
    flipped.attrs["FORCE_PLATFORM:ORIGIN"] = np.where(origin[2] > 0, -origin, origin).ravel(order="F")
    kept, mirrored = (_cop_to_markers(variant) for variant in (ds, flipped))
    assert (kept < 65).all() and (mirrored >= 2 * kept).all(), (kept, mirrored)


def _cop_to_markers(ds: xr.Dataset) -> np.ndarray:
    """Per plate: the median over loaded frames of the floor-plane distance from the COP to the
    nearest marker."""
    markers = ds["points"].values  # (frame, point, axis)
    result = forceplate.forces(ds, threshold=100.0, baseline=False).mean("subsample")
    out = []
    for p in result["platform"].values:
        cop = result["centre_of_pressure"].sel(platform=p).values
        loaded = np.isfinite(cop[:, 0])
        floor = np.argsort(np.abs(result["rotation"].sel(platform=p).values[:, 2]))[:2]  # lab axes in the plate plane
        gaps = np.linalg.norm(markers[loaded][:, :, floor] - cop[loaded][:, None, floor], axis=-1)
        out.append(np.nanmedian(np.nanmin(gaps, axis=1)))
    return np.array(out)
