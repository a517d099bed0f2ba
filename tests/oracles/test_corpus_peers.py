"""Corpus oracle: every real file as c3dxr decodes it, against py-c3d and ezc3d (docs/internals.md §6).

For each file of ``MANIFEST.tsv`` the Dataset of :func:`c3dxr.open_dataset` is compared with
each peer (``tests/support/peers.py``) on eight aspects: frame count and numbers, rates, point and
channel labels, points (xyz and NaN pattern), residuals, camera masks and analogs.

A file not in :data:`OUTCOMES` must be read by both peers and agree with both.  A file in it
must agree with the peers its entry names, on the aspects it does not skip; any other peer
must fail (with the error text given) or disagree, so that an entry cannot outlive its
reason.  Every file a peer reads agrees with at least one peer; a file no peer reads must
decode or raise :class:`c3dxr.C3DError`.

Known peer bugs handled for every file (docs/format.md):
- ezc3d reads the residual word's bytes the other way round (docs/format.md §6.2): its ``residuals`` are the
  camera byte x |POINT:SCALE| and its camera masks the low 7 bits of the residual byte, so
  those are what c3dxr's masks and residual bytes are compared with.
- ezc3d reports a 0-based first frame and maps a stored first frame of 0 to 0 as well
  (docs/format.md §3 notes), so a file counting from 0 comes back from it as counting from 1.
- py-c3d returns only POINT:LABELS / ANALOG:LABELS, not LABELS2…: at most 255 labels.
Peer bugs specific to some files (ANALOG:FORMAT, MIPS, duplicate names, …) are in OUTCOMES.

Tolerance: c3dxr computes in float32 (scale x stored value, (stored - OFFSET) x factor, each
rounded once) where the peers compute in float64, so results differ by at most about two
float32 roundings, 2.4e-7 relative; RTOL = 1e-6 with no absolute term (a zero is exact on both
sides).  Rates are float32 parameters on both sides: the same tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

pytest.importorskip("c3d")
pytest.importorskip("ezc3d")

import c3dxr  # noqa: E402
from c3dxr._records.reader import C3DFile  # noqa: E402
from tests.support.corpus import corpus_params, corpus_path, corpus_rows  # noqa: E402
from tests.support.peers import Decoded, decode_pyc3d, run_ezc3d  # noqa: E402

PYC3D, EZC3D = "py-c3d", "ezc3d"
PEERS = (PYC3D, EZC3D)
ASPECTS = ("frames", "rates", "point_labels", "channel_labels", "points", "residuals", "camera_masks", "analogs")
RTOL = 1e-6
PYC3D_LABELS = 255  # py-c3d reads LABELS only


@dataclass(frozen=True)
class Patch:
    """Bytes to change in a temporary copy of a file before the peers read it."""

    offset: int
    old: bytes
    new: bytes


@dataclass(frozen=True)
class Outcome:
    """How c3dxr relates to the peers on a file where it does not simply agree with both."""

    why: str
    agrees: tuple[str, ...] = ()  # peers c3dxr matches
    skip: dict[str, tuple[str, ...]] = field(default_factory=dict)  # peer -> aspects not compared
    fails: dict[str, str] = field(default_factory=dict)  # peer -> text of its error
    # Vicon Workstation writes a missing point as W = 65535.0 at (0, 0, 0): the int16 word -1
    # stored unsigned (docs/format.md §6.3: W is the int16 of §6.2), so c3dxr reads it as invalid.  Both
    # peers cast W to a 32-bit integer and report such a point as valid with residual byte 255
    # and cameras 127 (ezc3d: camera byte 255 and residual bits 127, the same after its swap);
    # with this flag those points are taken as invalid on the peer's side before comparing.
    missing_as_65535: bool = False
    repair: Patch | None = None  # the peers in `agrees` read a copy with this change


MIPS = "MIPS processor type not supported"
NO_ANALOG_RATE = (
    "no ANALOG:RATE: ezc3d takes 0 analog samples per frame (docs/internals.md §6: mishandles files "
    "without ANALOG:RATE) and so reads every frame {short} bytes short; header word 10 says 1 "
    "sample per frame (the fallback of docs/format.md §7.2), and the file size is exactly {frames} frames of "
    "{points} points x 16 + {channels} channels x 4 bytes from block {block}. Agrees with py-c3d, which "
    "uses word 10."
)
SHORT_PARAMETER_SECTION = (
    "byte 2 of the parameter section declares 3 blocks (2-4) but its records run on into block {last}; "
    "py-c3d stops at the declared size (docs/format.md §5.3)"
)
W65535 = "{n} points with W = 65535.0, all at (0, 0, 0): invalid (see Outcome.missing_as_65535)"

OUTCOMES: dict[str, Outcome] = {
    "anybody/MoCapModel-Runner/Runner.c3d": Outcome(
        "Vicon Workstation: " + W65535.format(n=294) + "; otherwise agrees with both.",
        agrees=(PYC3D, EZC3D),
        missing_as_65535=True,
    ),
    "btk/PiG/PiG_Calibration-FlatFoot-Full.c3d": Outcome(
        "py-c3d fails: two groups named PROCESSING (ids 10 and 11) hold the same parameters and py-c3d "
        "rejects the second BODYMASS; agrees with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "Parameter already exists with key BODYMASS"},
    ),
    "btk/PiG/PiG_Calibration-FlatFoot-One.c3d": Outcome(
        "py-c3d fails: two PROCESSING groups, duplicate BODYMASS (as PiG_Calibration-FlatFoot-Full); "
        "agrees with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "Parameter already exists with key BODYMASS"},
    ),
    "btk/others/561xxa01_anonym.C3D": Outcome(
        NO_ANALOG_RATE.format(short=72, frames=361, points=34, channels=18, block=6),
        agrees=(PYC3D,),
    ),
    "btk/others/Analysis.c3d": Outcome(
        "ANALOG:OFFSET is -32768 (int16 0x8000) on all 16 channels with ANALOG:FORMAT = SIGNED, so the "
        "offset is signed (docs/format.md §6.4); ezc3d subtracts |OFFSET| (AnalogsInfo.cpp) and gets 0 where "
        "the format gives 65536. Agrees with py-c3d. (Every stored sample is 32768.0, so the writer "
        "may have meant an unsigned offset; the file says SIGNED.)",
        agrees=(PYC3D,),
    ),
    "btk/others/badParameterOffset.c3d": Outcome(
        "Neither peer reads it: the offset fields of 7 parameter records (POINT:LABELS first) "
        "disagree with their contents; ezc3d refuses the formatting, py-c3d runs off its record. "
        "c3dxr follows the offsets (docs/format.md §5.3), with a warning for each.",
        fails={EZC3D: "The format is not standard", PYC3D: "unpack requires a buffer"},
    ),
    "btk/others/mocap36.c3d": Outcome(
        "Neither peer reads it: POINT:LABELS lacks its description-length byte, so its offset "
        "field is 13 bytes short of its contents (BTK's malformed sample); c3dxr follows the offset.",
        fails={EZC3D: "The format is not standard", PYC3D: "unpack requires a buffer"},
    ),
    "c3d.org/sample01/Eb015si.c3d": Outcome(
        "MIPS: ezc3d cannot read it; agrees with py-c3d.", agrees=(PYC3D,), fails={EZC3D: MIPS}
    ),
    "c3d.org/sample01/Eb015sr.c3d": Outcome(
        "MIPS: ezc3d cannot read it; agrees with py-c3d.", agrees=(PYC3D,), fails={EZC3D: MIPS}
    ),
    "c3d.org/sample06/MACsample.c3d": Outcome(
        "Neither peer reads it: MIPS (ezc3d), and header scale 0.0551 differs from POINT:SCALE "
        "0.0215 (py-c3d asserts). c3dxr uses POINT:SCALE, the master record (docs/format.md §6.6), warns, "
        "and pads the empty ANALOG:OFFSET with 0.",
        fails={EZC3D: MIPS, PYC3D: "inconsistent scale factor"},
    ),
    "c3d.org/sample07/16bitanalog.c3d": Outcome(
        "No valid point: " + W65535.format(n=6399) + " (the c3d.org read-me: 'does not contain any "
        "valid 3D data points'). ANALOG:OFFSET is -32768 on channels 33-39 and the file has no "
        "ANALOG:FORMAT, so offsets are signed (c3d.org 'Notes for programmers - integer analog "
        "data', item 3); ezc3d subtracts |OFFSET| there. Agrees with py-c3d. (The samples near "
        "32768 suggest an unsigned offset was meant; the read-me only says 'note the values'.)",
        agrees=(PYC3D,),
        missing_as_65535=True,
    ),
    "c3d.org/sample13/Dance.c3d": Outcome(
        "ezc3d fails on ANALOG:OFFSET stored as float (Phoenix). "
        + SHORT_PARAMETER_SECTION.format(last=7)
        + " after POINT:LABELS, so it never sees the ANALOG group: no channel labels, and samples "
        "without ANALOG:GEN_SCALE = -1 (its analogs are c3dxr's negated). Agrees with py-c3d on "
        "everything else; the same writer's golfswing1.c3d confirms the GEN_SCALE sign with ezc3d.",
        agrees=(PYC3D,),
        skip={PYC3D: ("channel_labels", "analogs")},
        fails={EZC3D: "OFFSET parameter is not an INT"},
    ),
    "c3d.org/sample13/golfswing1.c3d": Outcome(
        SHORT_PARAMETER_SECTION.format(last=10)
        + " after POINT:LABELS and misses the ANALOG group (GEN_SCALE = -1, labels), as in "
        "Dance.c3d. Agrees with ezc3d.",
        agrees=(EZC3D,),
    ),
    "c3d.org/sample15/FP1.C3D": Outcome(
        "py-c3d fails: " + SHORT_PARAMETER_SECTION.format(last=5) + " before ANALOG:USED, falls "
        "back to header word 3 (120) for the channel count and asserts 120 != 120 x 10. Agrees "
        "with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "inconsistent analog count"},
    ),
    "c3d.org/sample18/bad_parameter_section.c3d": Outcome(
        "Neither peer reads it: corrupt parameter section (offset -1, a garbage group name); "
        "ezc3d exhausts the worker's memory limit (std::bad_alloc; unbounded it takes 12 GiB), "
        "py-c3d reads a negative length. c3dxr keeps the 39 records before the record that runs "
        "out of the section, with a warning.",
        fails={EZC3D: "bad_alloc", PYC3D: "read length must be non-negative"},
    ),
    "c3d.org/sample20/phasespace_sample.c3d": Outcome(
        "The parameter section holds no group at all: ezc3d then reads 0 points and 0 frames "
        "(docs/internals.md §6: mishandles files without parameters). c3dxr falls back to the header "
        "(40 points, frames 1-701, 30 Hz), which the file size fits exactly; agrees with py-c3d.",
        agrees=(PYC3D,),
    ),
    "c3d.org/sample22/BKINtechnologies.c3d": Outcome(
        "ezc3d exhausts the worker's memory limit (std::bad_alloc; unbounded it takes 12 GiB); agrees with py-c3d.",
        agrees=(PYC3D,),
        fails={EZC3D: "bad_alloc"},
    ),
    "c3d.org/sample24/MotionMonitorC3D.c3d": Outcome(
        "py-c3d asserts: header word 3 says 16 analog samples per frame for 16 channels x 7 "
        "samples; c3dxr uses the parameters (docs/format.md §6.6) and warns. Agrees with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "inconsistent analog count"},
    ),
    **{
        f"c3d.org/sample26/{name}.c3d": Outcome(
            W65535.format(n=n) + "; otherwise agrees with both.", agrees=PEERS, missing_as_65535=True
        )
        for name, n in (
            ("Capture0002", 818),
            ("Capture0003", 242),
            ("Capture0004", 60),
            ("Walking_Hybrid_1_1", 3902),
            ("Walking_Hybrid_1_2", 2048),
            ("Walking_Hybrid_1_5", 4075),
            ("Walking_Hybrid_2", 3567),
        )
    },
    "c3d.org/sample27/kyowadengyo.c3d": Outcome(
        "POINT:USED is 12, but header word 2, POINT:LABELS (11 labels) and the file size agree on "
        "11 points: POINT:FRAMES = 152 = header frames 33-184, and 152 frames x (11 x 8 + 24 x 2) "
        "bytes fit the data section with 320 bytes to spare, where 12 points would leave 145 frames. c3dxr uses 11 and "
        "warns; py-c3d asserts on the mismatch, ezc3d uses 12 and reads 145 misaligned frames. "
        "Both agree with c3dxr on a copy with POINT:USED set to 11.",
        agrees=PEERS,
        fails={PYC3D: "inconsistent point count"},
        repair=Patch(566, b"\x0c\x00", b"\x0b\x00"),  # the value of POINT:USED (DEC: little-endian)
    ),
    "c3d.org/sample28/dynamic.C3D": Outcome(
        NO_ANALOG_RATE.format(short=24, frames=296, points=34, channels=6, block=6), agrees=(PYC3D,)
    ),
    "c3d.org/sample28/type1.C3D": Outcome(
        NO_ANALOG_RATE.format(short=24, frames=296, points=28, channels=6, block=8), agrees=(PYC3D,)
    ),
    "c3d.org/sample30/admarche2.c3d": Outcome(
        "2649 points store W as the bytes 00 7F 00 7F (float 1.7e38: the integer word 0x7F00 "
        "twice, not a float) with real trajectories; the other 54 have W = -1.0 at (0, 0, 0). "
        "c3dxr and ezc3d read a positive W as valid; py-c3d's int32 cast of 1.7e38 overflows to "
        "a negative number and drops them. Agrees with ezc3d.",
        agrees=(EZC3D,),
    ),
    "c3d.org/sample33/bigparlove.c3d": Outcome(
        "py-c3d fails: two groups named PROCESSING, duplicate MARKERDIAMETER; agrees with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "Parameter already exists with key MARKERDIAMETER"},
    ),
    "c3d.org/sample34/Basketball.c3d": Outcome(
        "py-c3d fails: ANALOG:OFFSET is a scalar (0 dimensions) and its reader wants an array; agrees with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "OFFSET: cannot get value"},
    ),
    "c3d.org/sample37/ART-Human_2persons_integer.c3d": Outcome(
        "py-c3d fails: TRIAL:ACTUAL_START_FIELD has dimensions (1, 2) and py-c3d's int() of its "
        "first row fails; agrees with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "only 0-dimensional arrays"},
    ),
    "ezc3d/C3DRotationExample.c3d": Outcome(
        "py-c3d fails: TRIAL:ACTUAL_START_FIELD has dimensions (2, 1) (as in ART-Human); agrees "
        "with ezc3d. (No points or analogs; the ROTATION section is not compared.)",
        agrees=(EZC3D,),
        fails={PYC3D: "only 0-dimensional arrays"},
    ),
    "ezc3d/Kistler.c3d": Outcome(
        "No POINT group (analog only): ezc3d creates POINT:RATE = 0 and reports both rates as 0; "
        "c3dxr takes 60 Hz from header words 11-12 and ANALOG:RATE = 600 Hz (docs/format.md §8). Agrees with "
        "py-c3d, and with ezc3d on everything but the rates.",
        agrees=PEERS,
        skip={EZC3D: ("rates",)},
    ),
    "humon/GaitExtractToolbox16/testStatic.c3d": Outcome(
        "Vicon Workstation: " + W65535.format(n=349) + ". ANALOG:FORMAT = UNSIGNED, so OFFSET is "
        "uint16 (docs/format.md §6.4); ezc3d ignores FORMAT and subtracts |int16 OFFSET| (32762 for 32774). "
        "Agrees with py-c3d.",
        agrees=(PYC3D,),
        missing_as_65535=True,
    ),
    "nimblephysics/JA1Gait35.c3d": Outcome(
        "Vicon Workstation: " + W65535.format(n=1) + "; otherwise agrees with both.",
        agrees=PEERS,
        missing_as_65535=True,
    ),
    "nimblephysics/P04_MarkerCrash/1.5mps_05.c3d": Outcome(
        "py-c3d fails: six parameters named USED belong to group id 13, which has no group record; "
        "py-c3d gathers orphans in one unnamed group and rejects the repeats. Agrees with ezc3d.",
        agrees=(EZC3D,),
        fails={PYC3D: "Parameter already exists with key USED"},
    ),
}


# -- decoding -------------------------------------------------------------------------------


@dataclass
class Mine:
    """c3dxr's reading of a file: the Dataset, and the rates the records layer resolved."""

    ds: xr.Dataset
    point_rate: float
    analog_rate: float


def decode_c3dxr(path: Path) -> Mine:
    ds = c3dxr.open_dataset(path, errors="ignore")
    with C3DFile.open(path, errors="ignore") as f:
        return Mine(ds, f.data.point_rate, f.data.analog_rate)


def repaired_copy(path: Path, patch: Patch, out: Path) -> Path:
    data = bytearray(path.read_bytes())
    assert data[patch.offset : patch.offset + len(patch.old)] == patch.old, f"{path}: the bytes to repair moved"
    data[patch.offset : patch.offset + len(patch.old)] = patch.new
    out.write_bytes(bytes(data))
    return out


@dataclass
class EzRuns:
    """ezc3d's readings: of each corpus file, and of the repaired copies by manifest name."""

    original: dict[Path, Decoded | str]
    repaired: dict[str, Decoded | str]
    copies: dict[str, Path]  # manifest name -> repaired copy (for py-c3d)


@pytest.fixture(scope="session")
def ezc3d_runs(tmp_path_factory: pytest.TempPathFactory) -> EzRuns:
    """Every ezc3d decode of the session, in two worker processes."""
    paths = [corpus_path(row) for row in corpus_rows()]
    names = {row["file"] for row in corpus_rows()}
    out = tmp_path_factory.mktemp("repaired")
    copies = {
        name: repaired_copy(corpus_path({"file": name}), outcome.repair, out / f"{i}.c3d")
        for i, (name, outcome) in enumerate(OUTCOMES.items())
        if outcome.repair is not None and name in names
    }
    results = run_ezc3d(paths + list(copies.values()), tmp_path_factory.mktemp("ezc3d"), workers=2, timeout=60.0)
    return EzRuns(
        original={p: results[p] for p in paths},
        repaired={name: results[copy] for name, copy in copies.items()},
        copies=copies,
    )


def pyc3d_result(path: Path) -> Decoded | str:
    try:
        return decode_pyc3d(path)
    except Exception as exc:  # any failure is py-c3d's answer for this file
        return f"{type(exc).__name__}: {exc}"


# -- comparison -----------------------------------------------------------------------------


def _close(mine: np.ndarray, theirs: np.ndarray) -> bool:
    return bool(np.allclose(np.asarray(mine, np.float64), theirs, rtol=RTOL, atol=0.0, equal_nan=True))


def _labels(mine: np.ndarray, theirs: np.ndarray, truncated: int | None) -> str | None:
    """Labels agree on the entries the peer has; c3dxr pads missing labels with ''."""
    a, b = [str(s) for s in mine], [str(s) for s in theirs]
    n = min(len(a), len(b))
    if a[:n] != b[:n]:
        i = next(i for i in range(n) if a[i] != b[i])
        return f"label {i}: {a[i]!r} vs {b[i]!r}"
    if len(b) < len(a) and len(b) != truncated and any(a[len(b) :]):
        return f"{len(a)} labels vs the peer's {len(b)}"
    return None


def without_missing_as_65535(peer: Decoded) -> Decoded:
    """The peer's decoding with W = 0xFFFF points (residual byte 255, cameras 127, at 0) invalid."""
    scale = abs(peer.point_scale)
    missing = (
        np.isclose(peer.residuals, 255 * scale, rtol=RTOL)
        & (peer.camera_masks == 127)
        & (peer.points == 0).all(axis=-1)
    )
    return replace(
        peer,
        points=np.where(missing[..., None], np.nan, peer.points),
        residuals=np.where(missing, np.nan, peer.residuals),
        camera_masks=np.where(missing, 0, peer.camera_masks).astype(np.uint8),
    )


def compare(mine: Mine, peer: Decoded, name: str) -> dict[str, str]:
    """Aspects on which c3dxr and the peer disagree, with what differs."""
    ds = mine.ds
    out: dict[str, str] = {}
    frames = ds["frame"].values
    if name == EZC3D and len(frames) and frames[0] == 0:
        frames = frames + 1  # ezc3d cannot tell a file counting from 0 from one counting from 1
    if peer.frames.shape != frames.shape:
        out["frames"] = f"{len(frames)} frames vs {len(peer.frames)}"
    elif not np.array_equal(frames, peer.frames):
        out["frames"] = f"frames from {frames[0]} vs from {peer.frames[0]}"

    rates = [(mine.point_rate, peer.point_rate, "point")]
    if ds.sizes["channel"]:
        rates.append((mine.analog_rate, peer.analog_rate, "analog"))
    bad_rates = [f"{kind} {a:g} Hz vs {b:g} Hz" for a, b, kind in rates if not np.isclose(a, b, rtol=RTOL, atol=0.0)]
    if bad_rates:
        out["rates"] = ", ".join(bad_rates)

    for aspect, coord in (("point_labels", "point"), ("channel_labels", "channel")):
        labels = ds[f"{coord}_label"].values if f"{coord}_label" in ds.coords else ds[coord].values
        theirs = peer.point_labels if coord == "point" else peer.channel_labels
        problem = _labels(labels, theirs, PYC3D_LABELS if name == PYC3D else None)
        if problem:
            out[aspect] = problem

    points = ds["points"].values
    if points.shape != peer.points.shape:
        for aspect in ("points", "residuals", "camera_masks"):
            out[aspect] = f"shape {points.shape} vs {peer.points.shape}"
    else:
        invalid = np.isnan(points).any(axis=-1)
        if not np.array_equal(invalid, np.isnan(peer.points).any(axis=-1)):
            out["points"] = f"NaN pattern differs at {(invalid != np.isnan(peer.points).any(axis=-1)).sum()} points"
        elif not _close(points, peer.points):
            out["points"] = "coordinates differ"
        out.update(_compare_residual_words(ds, peer, name, ~invalid))

    analogs = ds["analogs"].values
    if analogs.shape != peer.analogs.shape and analogs.size + peer.analogs.size:
        out["analogs"] = f"shape {analogs.shape} vs {peer.analogs.shape}"
    elif analogs.size and not _close(analogs, peer.analogs):
        out["analogs"] = f"{(~np.isclose(analogs, peer.analogs, rtol=RTOL, atol=0.0)).sum()} samples differ"
    return out


def _compare_residual_words(ds: xr.Dataset, peer: Decoded, name: str, valid: np.ndarray) -> dict[str, str]:
    residuals = ds["residuals"].values
    masks = ds["camera_masks"].values
    out: dict[str, str] = {}
    if name == PYC3D:
        if not _close(residuals, peer.residuals):
            out["residuals"] = "residuals differ"
        if not np.array_equal(masks, peer.camera_masks):
            out["camera_masks"] = f"{(masks != peer.camera_masks).sum()} masks differ"
        return out
    # ezc3d's swap (docs/format.md §6.2): its residual is the camera byte x |scale|, its mask the low
    # 7 bits of the residual byte.
    scale = abs(peer.point_scale)
    if not valid.any():
        return out
    residual_bytes = np.rint(residuals[valid] / scale).astype(np.int64)
    if not np.array_equal(residual_bytes & 0x7F, peer.camera_masks[valid]):
        out["residuals"] = "residual bytes differ from ezc3d's camera bits"
    if not _close(masks[valid] * np.float64(scale), peer.residuals[valid]):
        out["camera_masks"] = "camera masks differ from ezc3d's residuals"
    return out


# -- tests ----------------------------------------------------------------------------------


@pytest.mark.parametrize("row", corpus_params())
def test_file_agrees_with_peers(row: dict[str, str], ezc3d_runs: EzRuns) -> None:
    path = corpus_path(row)
    results = {PYC3D: pyc3d_result(path), EZC3D: ezc3d_runs.original[path]}
    outcome = OUTCOMES.get(row["file"], Outcome("agrees with both peers", agrees=PEERS))
    for peer, result in results.items():
        if peer in outcome.fails:
            assert isinstance(result, str), f"{peer} now reads the file: update OUTCOMES"
            assert outcome.fails[peer] in result, f"{peer} fails otherwise than OUTCOMES says: {result}"
        else:
            assert not isinstance(result, str), f"{peer} fails, and OUTCOMES does not say so: {result}"

    if not outcome.agrees:  # no peer reads it
        try:
            decode_c3dxr(path)
        except c3dxr.C3DError:
            pass
        return

    mine = decode_c3dxr(path)
    if outcome.repair is not None:
        for peer, result in results.items():
            assert isinstance(result, str) or compare(mine, result, peer), f"{peer} agrees without the repair"
        results = {PYC3D: pyc3d_result(ezc3d_runs.copies[row["file"]]), EZC3D: ezc3d_runs.repaired[row["file"]]}

    for peer, result in results.items():
        if peer not in outcome.agrees and isinstance(result, str):
            continue  # its failure was checked above
        assert not isinstance(result, str), f"{peer} fails on the repaired copy: {result}"
        if outcome.missing_as_65535:
            result = without_missing_as_65535(result)
        differences = compare(mine, result, peer)
        for aspect in outcome.skip.get(peer, ()):
            differences.pop(aspect, None)
        if peer in outcome.agrees:
            assert not differences, f"c3dxr and {peer} disagree: {differences}"
        else:
            assert differences, f"c3dxr agrees with {peer}: update OUTCOMES"


def test_outcomes_name_corpus_files_peers_and_aspects() -> None:
    rows = corpus_rows()
    if not rows:
        pytest.skip("corpus not found")
    files = {row["file"] for row in rows}
    assert set(OUTCOMES) <= files, f"OUTCOMES names files not in the corpus: {set(OUTCOMES) - files}"
    for name, outcome in OUTCOMES.items():
        named = set(outcome.agrees) | set(outcome.fails) | set(outcome.skip)
        assert named <= set(PEERS), name
        assert all(set(aspects) <= set(ASPECTS) for aspects in outcome.skip.values()), name
        assert set(outcome.skip) <= set(outcome.agrees), f"{name}: skip only applies to agreeing peers"
        assert outcome.agrees or set(outcome.fails) == set(PEERS), f"{name}: a readable file must agree with a peer"
