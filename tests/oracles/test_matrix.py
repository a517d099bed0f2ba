"""The writer x reader matrix (docs/internals.md §6), in h5netcdf's style: files c3dxr writes,
read by py-c3d and ezc3d; files py-c3d and ezc3d write, read by c3dxr.

c3dxr writes, the peers read:
- every corpus file, rewritten by :func:`c3dxr.to_c3d` in its own format, and the files of
  :data:`CONVERTED` (every processor x storage of the corpus, the main vendors, > 255 labels,
  analog-only) converted to Intel float and to Intel integer;
- edited Datasets (:data:`EDITS`: frames sliced, a point or a channel dropped, a point
  blanked) and Datasets built from scratch.
Expected values are the peers' own: each peer must read a rewrite to what it read from the
source (Vicon's W = 65535.0 points taken as invalid where test_corpus_peers says so), an edit
to the edit applied to what it read from the source, a new Dataset to the arrays it was built
from.  Where a rewrite changes what a peer reads, :data:`REWRITES` says why and what it reads
instead: c3dxr's decoding of the source, where the rewrite removes what made the peer fail on
or misread the source (that decoding is checked against the other peer by test_corpus_peers);
py-c3d's reading of the source, for ezc3d on MIPS files converted to Intel; or an error.  Each
entry must still be needed.

The peers write, c3dxr reads: py-c3d's ``Writer`` and ezc3d, given arrays (:data:`PYC3D_WRITES`,
:data:`EZC3D_WRITES`: several rates, both storages, first frames, residuals and camera masks,
with and without analog scaling), and ezc3d's own rewrite of every corpus file it reads and
writes.  c3dxr must read the values the writer was given, and read its own rewrite of the file
back identical.  ezc3d writes a residual word's bytes the other way round, as it reads them
(docs/format.md §6.2; see :func:`swapped`).

Tolerance: RTOL of test_corpus_peers (two float32 roundings); an integer conversion adds half
of its quantisation steps, |POINT:SCALE| for points and residuals and |SCALE x GEN_SCALE| per
channel (docs/format.md §9.9, §9.10), as py-c3d reads them from the converted file.

ezc3d reads and writes corpus files only in the memory-limited workers of tests/support/peers.py, all in
one batch (the module fixture); it writes the files built from clean arrays in this process.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

pytest.importorskip("c3d")
pytest.importorskip("ezc3d")

import c3d  # noqa: E402
import ezc3d  # noqa: E402

import c3dxr  # noqa: E402
from tests.support.corpus import corpus_params, corpus_path, corpus_rows  # noqa: E402
from tests.support.peers import Decoded, run_ezc3d  # noqa: E402

from .test_corpus_peers import (  # noqa: E402
    EZC3D,
    OUTCOMES,
    PEERS,
    PYC3D,
    RTOL,
    compare,
    decode_c3dxr,
    pyc3d_result,
    without_missing_as_65535,
)

STORAGES = ("float", "integer")
INT16_FIT = 32000  # the |stored| aimed at for a chosen scale (docs/format.md §6.2): bounds a conversion's steps


# -- comparing two readings -------------------------------------------------------------------


@dataclass(frozen=True)
class Slack:
    """Absolute slack on top of RTOL: half the quantisation steps of an integer conversion."""

    points: float = 0.0  # also for residuals, stored in the same steps
    analogs: np.ndarray | float = 0.0  # per channel


EXACT = Slack()


def _close(actual: np.ndarray, expected: np.ndarray, slack: np.ndarray | float) -> bool:
    return bool(np.allclose(actual, expected, rtol=RTOL, atol=slack, equal_nan=True))


def differences(actual: Decoded, expected: Decoded, slack: Slack = EXACT, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """Aspects (those of test_corpus_peers) on which two readings in the same layout differ."""
    out: dict[str, str] = {}
    if not np.array_equal(actual.frames, expected.frames):
        out["frames"] = (
            f"{len(actual.frames)} frames from {actual.frames[:1]} vs {len(expected.frames)} from {expected.frames[:1]}"
        )
    rates = [("point", actual.point_rate, expected.point_rate)]
    if expected.analogs.shape[-1]:
        rates.append(("analog", actual.analog_rate, expected.analog_rate))
    bad = [f"{kind} {a:g} Hz vs {b:g} Hz" for kind, a, b in rates if not np.isclose(a, b, rtol=RTOL, atol=0.0)]
    if bad:
        out["rates"] = ", ".join(bad)
    for aspect in ("point_labels", "channel_labels"):
        a, b = (list(map(str, getattr(d, aspect))) for d in (actual, expected))
        if a != b:
            out[aspect] = f"{a[:4]}… ({len(a)}) vs {b[:4]}… ({len(b)})"
    if actual.points.shape != expected.points.shape:
        out["points"] = f"shape {actual.points.shape} vs {expected.points.shape}"
    else:
        invalid = np.isnan(actual.points).any(axis=-1)
        if not np.array_equal(invalid, np.isnan(expected.points).any(axis=-1)):
            out["points"] = f"NaN pattern differs at {(invalid != np.isnan(expected.points).any(axis=-1)).sum()} points"
        elif not _close(actual.points, expected.points, slack.points):
            out["points"] = f"coordinates differ by up to {np.nanmax(np.abs(actual.points - expected.points)):g}"
        if not _close(actual.residuals, expected.residuals, slack.points):
            out["residuals"] = "residuals differ"
        if not np.array_equal(actual.camera_masks, expected.camera_masks):
            out["camera_masks"] = f"{(actual.camera_masks != expected.camera_masks).sum()} masks differ"
    if actual.analogs.shape != expected.analogs.shape and actual.analogs.size + expected.analogs.size:
        out["analogs"] = f"shape {actual.analogs.shape} vs {expected.analogs.shape}"
    elif actual.analogs.size and not _close(actual.analogs, expected.analogs, slack.analogs):
        out["analogs"] = f"differ by up to {np.abs(actual.analogs - expected.analogs).max():g}"
    return {aspect: why for aspect, why in out.items() if aspect not in skip}


def swapped(d: Decoded, scale: float, *, writing: bool = False) -> Decoded:
    """``d`` with the two bytes of each residual word exchanged, as ezc3d handles them
    (docs/format.md §6.2): the residual becomes the camera byte x |scale|, the camera mask the residual byte.
    Reading, ezc3d keeps that byte's low 7 bits; writing, it stores the byte as the high one,
    where 128 or more sets the word's sign bit: a reader takes the point for invalid."""
    scale = abs(scale)
    valid = ~np.isnan(d.points).any(axis=-1)
    residual_bytes = np.rint(np.where(valid, d.residuals, 0.0) / scale).astype(np.int64)
    if writing:
        valid &= residual_bytes < 128
    else:
        residual_bytes &= 0x7F
    return replace(
        d,
        points=np.where(valid[..., None], d.points, np.nan),
        residuals=np.where(valid, d.camera_masks * scale, np.nan),
        camera_masks=np.where(valid, residual_bytes, 0).astype(np.uint8),
    )


def requantised(expected: Decoded, peer: str, scale: float) -> tuple[Decoded, tuple[str, ...]]:
    """What a peer reads of ``expected`` from a file whose POINT:SCALE became ``scale``, and the
    aspects it no longer pins down.  Residual bytes are recomputed in the new steps (at most 255
    of them): py-c3d's residuals round to the new step; ezc3d's come from the camera byte, which
    is kept, and its camera masks from the new residual byte, which its reading cannot predict."""
    old, new = abs(expected.point_scale), abs(scale)
    if np.float32(old) == np.float32(new):
        return expected, ()
    if peer == PYC3D:
        return replace(expected, residuals=np.minimum(expected.residuals, 255 * new)), ()
    return replace(expected, residuals=expected.residuals / old * new), ("camera_masks",)


def c3dxr_reading(path: Path) -> Decoded:
    """c3dxr's reading of a file, in the peers' layout."""
    mine = decode_c3dxr(path)
    ds = mine.ds

    def labels(dim: str) -> np.ndarray:
        return ds[f"{dim}_label"].values if f"{dim}_label" in ds.coords else ds[dim].values

    return Decoded(
        frames=ds["frame"].values.astype(np.int64),
        points=ds["points"].values.astype(np.float64),
        residuals=ds["residuals"].values.astype(np.float64),
        camera_masks=ds["camera_masks"].values,
        analogs=ds["analogs"].values.astype(np.float64),
        point_labels=labels("point"),
        channel_labels=labels("channel"),
        point_rate=mine.point_rate,
        analog_rate=mine.analog_rate,
        point_scale=float(ds.attrs.get("POINT:SCALE", np.nan)),
    )


def without_padding(d: Decoded, frames: int) -> Decoded:
    """``d`` less its last ``frames`` frames, which must be zero bytes read as frames."""
    if not frames:
        return d
    tail = slice(len(d.frames) - frames, None)
    assert not np.any(d.points[tail]) and not np.any(d.residuals[tail]) and not np.any(d.analogs[tail])
    keep = slice(0, len(d.frames) - frames)
    return replace(
        d,
        frames=d.frames[keep],
        points=d.points[keep],
        residuals=d.residuals[keep],
        camera_masks=d.camera_masks[keep],
        analogs=d.analogs[keep],
    )


# -- what the peers read of c3dxr's rewrites --------------------------------------------------

SAME = "the peer's reading of the source"
MINE = "c3dxr's reading of the source"
OTHER = "py-c3d's reading of the source"


@dataclass(frozen=True)
class Expect:
    """What a peer reads of c3dxr's rewrite of a corpus file, and why."""

    why: str
    oracle: str = SAME  # SAME, MINE or OTHER
    fails: str = ""  # text of the peer's error on the rewrite, instead of an oracle
    padding_frames: int = 0  # frames the peer reads from the zero padding of the last block


DEFAULT = Expect("reads the rewrite as it read the source")
CLEAN_OFFSETS = Expect(
    "c3dxr wrote the parameter records with offsets that match their contents (docs/format.md §5.3): "
    "the peer reads the rewrite, as c3dxr read the source",
    MINE,
)
FULL_SECTION = "c3dxr writes the parameter section's true block count (byte 3), so py-c3d reads every record"

REWRITES: dict[str, dict[str, Expect]] = {
    "btk/others/badParameterOffset.c3d": {PYC3D: CLEAN_OFFSETS, EZC3D: CLEAN_OFFSETS},
    "btk/others/mocap36.c3d": {PYC3D: CLEAN_OFFSETS, EZC3D: CLEAN_OFFSETS},
    "c3d.org/sample06/MACsample.c3d": {
        PYC3D: Expect("header scale = POINT:SCALE in the rewrite (docs/format.md §9.2): py-c3d no longer asserts", MINE)
    },
    "c3d.org/sample13/Dance.c3d": {
        PYC3D: Expect(
            FULL_SECTION + ", the ANALOG group included, and then fails on its ANALOG:OFFSET stored as "
            "float (Phoenix), as ezc3d fails on the source and the rewrite; c3dxr keeps a parameter's type.",
            fails="cannot reshape array",
        )
    },
    "c3d.org/sample13/golfswing1.c3d": {
        PYC3D: Expect(FULL_SECTION + ", the ANALOG group (GEN_SCALE = -1, labels) included, as c3dxr does", MINE)
    },
    "c3d.org/sample15/FP1.C3D": {
        PYC3D: Expect(FULL_SECTION + ", ANALOG:USED included, and no longer asserts on the analog count", MINE)
    },
    "c3d.org/sample18/bad_parameter_section.c3d": {
        PYC3D: Expect("the rewrite holds the 39 records c3dxr kept, well formed: py-c3d reads it as c3dxr does", MINE),
        EZC3D: Expect(
            "ezc3d crashes (SIGSEGV) on channels without ANALOG:OFFSET (the source has none, only an "
            "OFFSETS; with an OFFSET added it reads the rewrite). docs/format.md §9.4 asks writers for OFFSET, but "
            "c3dxr's rewrite of a file adds no parameter the file lacked (encode.py, _Encoder.wants).",
            fails="ezc3d worker died",
        ),
    },
    "c3d.org/sample24/MotionMonitorC3D.c3d": {
        PYC3D: Expect("header word 3 = ANALOG:USED x samples per frame in the rewrite: py-c3d no longer asserts", MINE)
    },
    "c3d.org/sample27/kyowadengyo.c3d": {
        peer: Expect("the rewrite has POINT:USED = 11, the points the file holds (see OUTCOMES)", MINE)
        for peer in PEERS
    },
    "c3d.org/sample30/admarche2.c3d": {
        PYC3D: Expect("c3dxr writes W as the integer word it stands for, which py-c3d reads as valid", MINE)
    },
    "kineticstoolkit/walkingOptiTrack.c3d": {
        PYC3D: Expect(
            "frames 0-3360: py-c3d counts POINT:FRAMES - first + 1 = 3362 frames (docs/format.md §6.6) and reads up to "
            "the end of the file, which the source ends after 3361 frames and the rewrite pads to a block",
            padding_frames=1,
        )
    },
}

MIPS_TO_INTEL = Expect("ezc3d cannot read MIPS; it reads the Intel conversion as py-c3d read the source", OTHER)
CONVERTED: dict[str, dict[str, Expect]] = {
    "c3d.org/sample01/Eb015pi.c3d": {},  # Intel integer
    "c3d.org/sample01/Eb015vr.c3d": {},  # DEC float
    "c3d.org/sample01/Eb015si.c3d": {EZC3D: MIPS_TO_INTEL},
    "c3d.org/sample01/Eb015sr.c3d": {EZC3D: MIPS_TO_INTEL},
    "c3d.org/sample04/sub_labels.c3d": {},  # DEC integer, events
    "btk/others/Gait.c3d": {},  # DEC integer, Motion Analysis
    "nimblephysics/cmu_dribble_shoot_basketball.c3d": {},  # DEC integer, no analog
    "ezc3d/Vicon.c3d": {},  # integer storage needs a coarser point scale
    "ezc3d/Qualisys.c3d": {},
    "ezc3d/BTS.c3d": {},  # coarser point scale with residuals
    "c3d.org/sample00/Motion Analysis Corporation/Sample_Jump2.c3d": {},
    "opensim/jogging.c3d": {},  # 277 points
    "kineticstoolkit/many_analogs.c3d": {},  # 922 channels, no ANALOG:SCALE
    "ezc3d/Kistler.c3d": {},  # analog only
}


@dataclass(frozen=True)
class Edit:
    """An edit of a corpus Dataset, and the same edit of a peer's reading of the file."""

    name: str
    file: str
    frames: slice = field(default_factory=lambda: slice(None))
    drop_point: int | None = None
    drop_channel: int | None = None
    blank: tuple[int, slice] | None = None  # (point, frames) set to NaN, after the other edits

    def dataset(self, ds: xr.Dataset) -> xr.Dataset:
        ds = ds.isel(frame=self.frames)
        if self.drop_point is not None:
            ds = ds.drop_isel(point=[self.drop_point])
        if self.drop_channel is not None:
            ds = ds.drop_isel(channel=[self.drop_channel])
        if self.blank is not None:
            hidden = np.zeros((ds.sizes["frame"], ds.sizes["point"]), bool)
            hidden[self.blank[1], self.blank[0]] = True
            ds = ds.assign(points=ds["points"].where(~xr.DataArray(hidden, dims=("frame", "point"))))
        return ds

    def decoded(self, d: Decoded) -> Decoded:
        d = used_labels(d)
        points = _kept(len(d.point_labels), self.drop_point)
        channels = _kept(len(d.channel_labels), self.drop_channel)
        d = replace(
            d,
            frames=d.frames[self.frames],
            points=d.points[self.frames][:, points],
            residuals=d.residuals[self.frames][:, points],
            camera_masks=d.camera_masks[self.frames][:, points],
            analogs=d.analogs[self.frames][..., channels],
            point_labels=d.point_labels[points],
            channel_labels=d.channel_labels[channels],
        )
        if self.blank is not None:
            point, frames = self.blank
            d.points[frames, point], d.residuals[frames, point], d.camera_masks[frames, point] = np.nan, np.nan, 0
        return d


def used_labels(d: Decoded) -> Decoded:
    """``d`` with only the labels of its points and channels: a file may store more (c3dxr
    keeps them while the labels it writes are those stored, and drops them otherwise)."""
    return replace(
        d, point_labels=d.point_labels[: d.points.shape[1]], channel_labels=d.channel_labels[: d.analogs.shape[2]]
    )


def _kept(n: int, dropped: int | None) -> np.ndarray:
    return np.array([i for i in range(n) if i != dropped], dtype=np.int64)


EDITS = [
    Edit("frames", "c3d.org/sample01/Eb015pi.c3d", frames=slice(100, 300)),
    Edit("point", "c3d.org/sample01/Eb015pi.c3d", drop_point=3),
    Edit("channel", "ezc3d/Vicon.c3d", drop_channel=5),
    Edit("blank", "ezc3d/Vicon.c3d", blank=(2, slice(10, 50))),
    Edit("all", "ezc3d/Qualisys.c3d", frames=slice(17, 200), drop_point=0, drop_channel=68, blank=(10, slice(0, 40))),
]


# -- arrays for writers -----------------------------------------------------------------------


@dataclass(frozen=True)
class Recording:
    """Arrays to give a writer: multiples of the steps, so that every storage holds them exactly
    (powers of two, since py-c3d truncates where it stores integers)."""

    rate: float
    n_sub: int
    n_channels: int
    first_frame: int = 1
    step: float = 0.5  # |POINT:SCALE|
    scaled: bool = True  # per-channel SCALE and OFFSET; else none (1 and 0)
    residual_units: int = 128  # residual bytes drawn from 1 .. this - 1
    n_frames: int = 30
    n_points: int = 4

    @property
    def channel_scale(self) -> np.ndarray:
        return np.array([0.125, 2.0, 0.5, 4.0])[: self.n_channels] if self.scaled else np.ones(self.n_channels)

    @property
    def channel_offset(self) -> np.ndarray:
        # not negative: ezc3d subtracts |OFFSET| (docs/format.md §6.4), which test_corpus_peers covers
        return np.array([0, 10, 2048, 5])[: self.n_channels] if self.scaled else np.zeros(self.n_channels, int)

    def truth(self) -> Decoded:
        rng = np.random.default_rng(round(self.rate * 100) + self.n_sub)
        shape = (self.n_frames, self.n_points)
        valid = rng.random(shape) > 0.1
        stored = rng.integers(-20000, 20000, (self.n_frames, self.n_sub, self.n_channels))
        return Decoded(
            frames=np.arange(self.first_frame, self.first_frame + self.n_frames),
            points=np.where(valid[..., None], rng.integers(-20000, 20000, (*shape, 3)) * self.step, np.nan),
            residuals=np.where(valid, rng.integers(1, self.residual_units, shape) * self.step, np.nan),
            camera_masks=np.where(valid, rng.integers(0, 128, shape), 0).astype(np.uint8),
            analogs=(stored - self.channel_offset) * self.channel_scale,
            point_labels=np.array([f"MARKER_{i}" for i in range(self.n_points)]),
            channel_labels=np.array([f"Ch{i}" for i in range(self.n_channels)], dtype=str),
            point_rate=float(np.float32(self.rate)),
            analog_rate=float(np.float32(self.rate)) * self.n_sub,
            point_scale=self.step,
        )


SCRATCH = Recording(rate=250.0, n_sub=4, n_channels=3, step=0.25, residual_units=256, n_frames=40, n_points=5)


def scratch_dataset(storage: str) -> xr.Dataset:
    """A Dataset built from scratch of :data:`SCRATCH`'s arrays: points, residuals, camera masks,
    analogs with their scaling, labels, a rate and a scale."""
    rec, truth = SCRATCH, SCRATCH.truth()
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), truth.points.astype(np.float32)),
            "residuals": (("frame", "point"), truth.residuals.astype(np.float32)),
            "camera_masks": (("frame", "point"), truth.camera_masks),
            "analogs": (("frame", "subsample", "channel"), truth.analogs.astype(np.float32)),
        },
        coords={
            "point": truth.point_labels,
            "channel": truth.channel_labels,
            "channel_scale": ("channel", rec.channel_scale),
            "channel_offset": ("channel", rec.channel_offset),
        },
        attrs={"POINT:RATE": rec.rate, "POINT:SCALE": rec.step if storage == "integer" else -rec.step},
    )


def pyc3d_file(rec: Recording, storage: str) -> bytes:
    """The recording as py-c3d's ``Writer`` writes it (Intel; frames of (points (n, 5): x y z
    residual cameras, residual -1 where invalid), (analog (channel, sample)))."""
    truth = rec.truth()
    writer = c3d.Writer(
        point_rate=rec.rate, analog_rate=truth.analog_rate, point_scale=rec.step if storage == "integer" else -rec.step
    )
    writer.set_point_labels(list(truth.point_labels))
    if rec.n_channels:
        writer.set_analog_labels(list(truth.channel_labels))
    if rec.scaled:
        writer.set_analog_scales(rec.channel_scale)
        writer.set_analog_offsets(rec.channel_offset)
    writer.set_start_frame(rec.first_frame)
    valid = ~np.isnan(truth.points).any(axis=-1)
    words = np.concatenate(
        [np.nan_to_num(truth.points), np.where(valid, truth.residuals, -1.0)[..., None], truth.camera_masks[..., None]],
        axis=-1,
    )
    writer.add_frames([(words[i], truth.analogs[i].T) for i in range(rec.n_frames)])
    handle = io.BytesIO()
    writer.write(handle)
    return handle.getvalue()


def ezc3d_file(rec: Recording, path: Path) -> None:
    """The recording as ezc3d writes it (float storage; it also writes header scale -1 whatever
    POINT:SCALE says, which c3dxr reports and resolves for POINT:SCALE)."""
    truth = rec.truth()
    c = ezc3d.c3d()
    point, analog = c["parameters"]["POINT"], c["parameters"]["ANALOG"]
    point["RATE"]["value"] = [rec.rate]
    point["SCALE"]["value"] = np.array([-rec.step])
    point["LABELS"]["value"] = list(truth.point_labels)
    analog["RATE"]["value"] = [truth.analog_rate]
    analog["LABELS"]["value"] = list(truth.channel_labels)
    c["header"]["points"]["first_frame"] = rec.first_frame - 1  # ezc3d counts from 0
    n_points, n_frames = rec.n_points, rec.n_frames
    bits = (truth.camera_masks.T[None] >> np.arange(7)[:, None, None]) & 1
    c["data"]["points"] = np.concatenate([truth.points.transpose(2, 1, 0), np.ones((1, n_points, n_frames))])
    c["data"]["meta_points"] = {"residuals": np.nan_to_num(truth.residuals).T[None], "camera_masks": bits.astype(bool)}
    c["data"]["analogs"] = truth.analogs.transpose(2, 0, 1).reshape(1, rec.n_channels, n_frames * rec.n_sub)
    c.write(str(path))


PYC3D_WRITES = {
    "float-100Hz": (Recording(rate=100.0, n_sub=10, n_channels=3), "float"),
    "integer-120Hz-from-20": (Recording(rate=120.0, n_sub=4, n_channels=2, first_frame=20), "integer"),
    "float-59.94Hz-one-channel": (Recording(rate=59.94, n_sub=1, n_channels=1, step=0.25), "float"),
    "integer-1000Hz-no-analog": (Recording(rate=1000.0, n_sub=1, n_channels=0), "integer"),
    "float-200Hz-no-analog-scaling": (Recording(rate=200.0, n_sub=2, n_channels=2, scaled=False), "float"),
}
EZC3D_WRITES = {
    "100Hz-scale-1": Recording(rate=100.0, n_sub=2, n_channels=2, step=1.0, scaled=False),
    "148Hz-from-20-residuals-past-127": Recording(
        rate=148.0, n_sub=3, n_channels=1, first_frame=20, scaled=False, residual_units=256
    ),
    "60Hz-no-analog": Recording(rate=60.0, n_sub=1, n_channels=0, scaled=False),
}


# -- the module's files and ezc3d's readings ---------------------------------------------------


def conversion(name: str, storage: str) -> str:
    return f"{name} as intel {storage}"


@dataclass
class Matrix:
    """Every file c3dxr wrote for the module, and every reading ezc3d made."""

    written: dict[str, Path | str]  # case -> c3dxr's file, or why c3dxr could not write it
    ezc3d: dict[Path, Decoded | str]  # ezc3d's reading of each source, written file and copy
    copies: dict[str, Path]  # corpus file -> ezc3d's rewrite of it (read back under its path)


def _open(path: Path) -> xr.Dataset:
    return c3dxr.open_dataset(path, errors="ignore")


def _edited(edit: Edit, path: Path) -> xr.Dataset:
    return edit.dataset(_open(path))


@pytest.fixture(scope="module")
def matrix(tmp_path_factory: pytest.TempPathFactory) -> Matrix:
    out = tmp_path_factory.mktemp("matrix")
    sources = {row["file"]: corpus_path(row) for row in corpus_rows()}
    written: dict[str, Path | str] = {}

    def write(case: str, make: Callable[[], xr.Dataset], **options: str) -> None:
        path = out / f"{len(written)}.c3d"
        try:
            c3dxr.to_c3d(make(), path, **options)
            written[case] = path
        except Exception as exc:  # reported by the case's test
            written[case] = f"{type(exc).__name__}: {exc}"

    for name, path in sources.items():
        write(name, partial(_open, path))
        for storage in STORAGES if name in CONVERTED else ():
            write(conversion(name, storage), partial(_open, path), processor="intel", storage=storage)
    for edit in EDITS:
        if edit.file in sources:
            write(edit.name, partial(_edited, edit, sources[edit.file]))
    for storage in STORAGES:
        write(f"scratch {storage}", partial(scratch_dataset, storage))
    copies = {name: out / f"ezc3d-{i}.c3d" for i, name in enumerate(sources)}
    files = [p for p in written.values() if isinstance(p, Path)]
    readings = run_ezc3d(
        [*sources.values(), *files], out / "ezc3d", timeout=60.0, copies={sources[n]: p for n, p in copies.items()}
    )
    return Matrix(written, readings, copies)


def written_file(matrix: Matrix, case: str) -> Path:
    if case not in matrix.written:
        pytest.skip("corpus not found")
    path = matrix.written[case]
    assert isinstance(path, Path), f"c3dxr could not write it: {path}"
    return path


def readings(path: Path, matrix: Matrix) -> dict[str, Decoded | str]:
    return {PYC3D: pyc3d_result(path), EZC3D: matrix.ezc3d[path]}


def steps(path: Path) -> tuple[float, np.ndarray]:
    """|POINT:SCALE| and |SCALE x GEN_SCALE| of each channel, as py-c3d reads them."""
    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(handle)
        gen_scale, scales, _ = reader.get_analog_transform_parameters()
        return abs(float(reader.point_scale)), np.abs(scales * gen_scale)


def conversion_slack(source: Path, converted: Path) -> Slack:
    """Half the steps of an integer conversion, checked to be those of the source or, where the
    values do not fit 16 bits in those, the largest value / 32000 (so the slack is no wider)."""
    (old_step, old_factors), (step, factors) = steps(source), steps(converted)
    values = pyc3d_result(source)
    assert isinstance(values, Decoded), values
    largest_point = np.nanmax(np.abs(values.points), initial=0.0)
    largest = np.abs(values.analogs).max(axis=(0, 1), initial=0.0)
    assert step <= max(old_step, largest_point / INT16_FIT) * (1 + RTOL), step
    assert np.all(factors <= np.maximum(old_factors, largest / INT16_FIT) * (1 + RTOL)), factors
    return Slack(points=step / 2, analogs=factors / 2)


# -- c3dxr writes, the peers read -------------------------------------------------------------


def check_rewrite(name: str, path: Path, matrix: Matrix, expects: dict[str, Expect], slack: Slack = EXACT) -> None:
    """Each peer reads c3dxr's rewrite ``path`` of corpus file ``name`` as ``expects`` says."""
    source = corpus_path({"file": name})
    before, after = readings(source, matrix), readings(path, matrix)
    for peer in PEERS:
        expect, theirs = expects.get(peer, DEFAULT), after[peer]
        if expect.fails:
            assert isinstance(theirs, str) and expect.fails in theirs, f"{peer} reads the rewrite otherwise: {theirs}"
            assert before[peer] != theirs, f"{peer} fails on the source alike: the entry is not needed"
            continue
        if expect.oracle == MINE:
            assert not isinstance(theirs, str), f"{peer} fails on the rewrite: {theirs}"
            assert isinstance(before[peer], str) or differences(theirs, before[peer]), (
                f"{peer}: the entry is not needed"
            )
            assert not compare(decode_c3dxr(source), theirs, peer), f"{peer} disagrees with c3dxr"
            continue
        expected = before[PYC3D if expect.oracle == OTHER else peer]
        if isinstance(expected, str):
            assert theirs == expected, f"{peer} failed on the source ({expected}), on the rewrite: {theirs}"
            continue
        assert not isinstance(theirs, str), f"{peer} reads the source but fails on the rewrite: {theirs}"
        if OUTCOMES.get(name) and OUTCOMES[name].missing_as_65535:
            expected = without_missing_as_65535(expected)
        if expect.oracle == OTHER and peer == EZC3D:
            expected = swapped(expected, expected.point_scale)
        expected, skip = requantised(expected, peer, theirs.point_scale)
        differing = differences(without_padding(theirs, expect.padding_frames), expected, slack, skip)
        assert not differing, f"{peer} reads the rewrite otherwise than {expect.oracle}: {differing}"


@pytest.mark.parametrize("row", corpus_params())
def test_rewrite_is_read_by_peers(row: dict[str, str], matrix: Matrix) -> None:
    name = row["file"]
    check_rewrite(name, written_file(matrix, name), matrix, REWRITES.get(name, {}))


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("name", CONVERTED)
def test_conversion_is_read_by_peers(name: str, storage: str, matrix: Matrix) -> None:
    path = written_file(matrix, conversion(name, storage))
    slack = conversion_slack(corpus_path({"file": name}), path) if storage == "integer" else EXACT
    check_rewrite(name, path, matrix, {**REWRITES.get(name, {}), **CONVERTED[name]}, slack)


@pytest.mark.parametrize("edit", EDITS, ids=lambda e: e.name)
def test_edit_is_read_by_peers(edit: Edit, matrix: Matrix) -> None:
    path = written_file(matrix, edit.name)
    before, after = readings(corpus_path({"file": edit.file}), matrix), readings(path, matrix)
    for peer in PEERS:
        assert not isinstance(before[peer], str) and not isinstance(after[peer], str), (before[peer], after[peer])
        differing = differences(used_labels(after[peer]), edit.decoded(before[peer]))
        assert not differing, f"{peer} reads the edited file otherwise: {differing}"


@pytest.mark.parametrize("storage", STORAGES)
def test_from_scratch_is_read_by_peers(storage: str, matrix: Matrix) -> None:
    truth = SCRATCH.truth()
    path = written_file(matrix, f"scratch {storage}")
    theirs = readings(path, matrix)
    for peer, expected in ((PYC3D, truth), (EZC3D, swapped(truth, truth.point_scale))):
        assert not isinstance(theirs[peer], str), theirs[peer]
        differing = differences(theirs[peer], expected)
        assert not differing, f"{peer} reads the new file otherwise: {differing}"


# -- the peers write, c3dxr reads -------------------------------------------------------------


def check_read_and_rewritten(path: Path, expected: Decoded, tmp_path: Path, skip: tuple[str, ...] = ()) -> None:
    """c3dxr reads the peer's file to ``expected``, and its own rewrite of it back identical."""
    differing = differences(c3dxr_reading(path), expected, skip=skip)
    assert not differing, f"c3dxr reads the file otherwise: {differing}"
    ds = _open(path)
    c3dxr.to_c3d(ds, tmp_path / "rewrite.c3d")
    xr.testing.assert_identical(_open(tmp_path / "rewrite.c3d"), ds)


@pytest.mark.parametrize(("rec", "storage"), PYC3D_WRITES.values(), ids=PYC3D_WRITES)
def test_pyc3d_writer_is_read_by_c3dxr(rec: Recording, storage: str, tmp_path: Path) -> None:
    path = tmp_path / "pyc3d.c3d"
    path.write_bytes(pyc3d_file(rec, storage))
    if rec.scaled or not rec.n_channels:
        c3dxr.open_dataset(path, errors="raise")  # a clean file: nothing to repair
    else:  # py-c3d writes SCALE and OFFSET with 0 entries (docs/format.md §9.4): 1 and 0 by §7.2
        with pytest.warns(c3dxr.C3DWarning, match="ANALOG:SCALE has 0 entries"):
            c3dxr.open_dataset(path)
    check_read_and_rewritten(path, rec.truth(), tmp_path)


@pytest.mark.parametrize("rec", EZC3D_WRITES.values(), ids=EZC3D_WRITES)
def test_ezc3d_writer_is_read_by_c3dxr(rec: Recording, tmp_path: Path) -> None:
    path = tmp_path / "ezc3d.c3d"
    ezc3d_file(rec, path)
    check_read_and_rewritten(path, swapped(rec.truth(), rec.step, writing=True), tmp_path)


@pytest.mark.parametrize("row", corpus_params())
def test_ezc3d_rewrite_is_read_by_c3dxr(row: dict[str, str], matrix: Matrix, tmp_path: Path) -> None:
    """ezc3d's rewrite of a corpus file holds what ezc3d read from it, bytes swapped again
    (aspects ezc3d misreports for the file, see OUTCOMES, aside: it writes the parameters)."""
    copy = matrix.copies[row["file"]]
    given = matrix.ezc3d[copy]
    if isinstance(given, str):
        pytest.skip(f"ezc3d cannot read the file or write what it read: {given}")
    outcome = OUTCOMES.get(row["file"])
    skip = outcome.skip.get(EZC3D, ()) if outcome else ()
    check_read_and_rewritten(copy, swapped(given, given.point_scale, writing=True), tmp_path, skip)


def test_expectations_name_corpus_files_and_peers() -> None:
    rows = corpus_rows()
    if not rows:
        pytest.skip("corpus not found")
    files = {row["file"] for row in rows}
    named = set(REWRITES) | set(CONVERTED) | {edit.file for edit in EDITS}
    assert named <= files, f"not in the corpus: {named - files}"
    for table in (REWRITES, CONVERTED):
        for name, expects in table.items():
            assert set(expects) <= set(PEERS), name
            assert all(e.oracle in (SAME, MINE, OTHER) for e in expects.values()), name
            assert all(e.oracle != OTHER or peer == EZC3D for peer, e in expects.items()), f"{name}: OTHER is py-c3d's"
