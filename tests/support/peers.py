"""The peer readers (py-c3d and ezc3d) as test oracles, decoded into c3dxr's Dataset layout.

Each decoder returns a :class:`Decoded` of plain numpy arrays: ``points`` (frame, point, 3)
NaN where invalid, ``residuals`` and ``camera_masks`` (frame, point), ``analogs``
(frame, subsample, channel) in physical units, the labels, frame numbers and rates, all as
the peer reports them.  Nothing is corrected here; the known bugs of each peer are handled by
the tests that compare.

ezc3d allocates more than 10 GiB on some malformed files and can crash the interpreter, so it
only runs in child processes (this module run as a script) with an address-space limit and a
timeout: :func:`run_ezc3d` decodes many files in a few workers and restarts a worker past a
file that killed it, and can have ezc3d write its own copy of each file it read.  Results
travel as ``.npz`` files.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

MEMORY_LIMIT = 3 * 2**30  # bytes of address space for an ezc3d worker


@dataclass
class Decoded:
    """One file as a peer decodes it, in c3dxr's layout (numbers as the peer gives them)."""

    frames: np.ndarray  # (frame,) int64: frame numbers
    points: np.ndarray  # (frame, point, 3) float64, NaN where invalid
    residuals: np.ndarray  # (frame, point) float64, NaN where invalid
    camera_masks: np.ndarray  # (frame, point) uint8, 0 where invalid
    analogs: np.ndarray  # (frame, subsample, channel) float64
    point_labels: np.ndarray  # (n,) str, trailing blanks and NULs removed; n may differ from point
    channel_labels: np.ndarray  # (n,) str, likewise
    point_rate: float
    analog_rate: float
    point_scale: float  # POINT:SCALE as the peer reads it

    def save(self, path: Path) -> None:
        np.savez(path, **{k: np.asarray(v) for k, v in asdict(self).items()})

    @classmethod
    def load(cls, path: Path) -> Decoded:
        with np.load(path) as z:
            values = {k: z[k] for k in z.files}
        for name in ("point_rate", "analog_rate", "point_scale"):
            values[name] = float(values[name])
        return cls(**values)


def _clean(labels: Iterable[object]) -> np.ndarray:
    """Labels with trailing blanks and every NUL removed (what c3dxr and ezc3d both do)."""
    return np.array([str(s).replace("\x00", "").rstrip() for s in labels], dtype=str)


# -- py-c3d ---------------------------------------------------------------------------------


def decode_pyc3d(path: str | os.PathLike[str]) -> Decoded:
    """Decode with py-c3d's ``Reader.read_frames`` (points (n, 5): x y z residual cameras)."""
    import c3d

    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(handle)
        frames, points, analogs = [], [], []
        n_channels, n_sub = reader.analog_used, reader.analog_per_frame
        for number, frame_points, frame_analog in reader.read_frames(copy=True):
            frames.append(number)
            points.append(frame_points)
            # analog is (channel, subsample), or an empty array when there are no channels
            analogs.append(np.asarray(frame_analog, np.float64).reshape(n_channels, n_sub).T)
        n_points = reader.point_used
        point_labels, channel_labels = (_pyc3d_strings(reader, name) for name in ("POINT:LABELS", "ANALOG:LABELS"))
        point_rate, analog_rate, scale = reader.point_rate, reader.analog_rate, reader.point_scale
    raw = np.stack(points) if points else np.zeros((0, n_points, 5), np.float32)
    invalid = raw[..., 3] < 0  # py-c3d's mark: residual -1 (W < 0 or a non-finite value)
    xyz = np.where(invalid[..., None], np.nan, raw[..., :3].astype(np.float64))
    return Decoded(
        frames=np.asarray(frames, np.int64),
        points=xyz,
        residuals=np.where(invalid, np.nan, raw[..., 3].astype(np.float64)),
        camera_masks=np.where(invalid, 0, raw[..., 4]).astype(np.uint8),
        analogs=np.stack(analogs) if analogs else np.zeros((0, n_sub, n_channels)),
        point_labels=point_labels,
        channel_labels=channel_labels,
        point_rate=float(point_rate),
        analog_rate=float(analog_rate),
        point_scale=float(scale),
    )


def _pyc3d_strings(reader: object, name: str) -> np.ndarray:
    param = reader.get(name)  # type: ignore[attr-defined]
    return _clean(np.ravel(param.string_array)) if param is not None else _clean([])


# -- ezc3d ----------------------------------------------------------------------------------


def _labels(group: dict) -> np.ndarray:
    """LABELS, LABELS2, … of an ezc3d parameter group, concatenated."""
    out: list[str] = []
    name, k = "LABELS", 2
    while name in group:
        out += list(group[name]["value"])
        name, k = f"LABELS{k}", k + 1
    return _clean(out)


def decode_ezc3d(path: str | os.PathLike[str]) -> Decoded:
    """Decode with ezc3d (run it only in a worker: see :func:`run_ezc3d`).

    ezc3d reads the residual/camera word's two bytes the other way round (docs/format.md §6.2):
    its ``residuals`` are the camera byte x |POINT:SCALE| and its ``camera_masks`` the low 7
    bits of the residual byte.  They are returned as ezc3d gives them.
    """
    import ezc3d

    return _decode_ezc3d_object(ezc3d.c3d(str(path)))


def _decode_ezc3d_object(c: object) -> Decoded:
    data, header, parameters = c["data"], c["header"], c["parameters"]
    xyz = np.asarray(data["points"], np.float64)[:3].transpose(2, 1, 0)
    n_frames, n_points = xyz.shape[:2]
    meta = data["meta_points"]
    residuals = np.asarray(meta["residuals"], np.float64)[0].T.reshape(n_frames, n_points)
    bits = np.asarray(meta["camera_masks"], bool)  # (camera, point, frame)
    masks = np.zeros((n_frames, n_points), np.uint8)
    for k in range(bits.shape[0] if bits.size else 0):
        masks |= bits[k].T.astype(np.uint8) << k
    invalid = np.isnan(xyz).any(axis=-1)
    analog = np.asarray(data["analogs"], np.float64)[0]  # (channel, sample)
    n_channels = analog.shape[0]
    n_sub = analog.shape[1] // n_frames if n_frames else 0
    analogs = analog.reshape(n_channels, n_frames, n_sub).transpose(1, 2, 0)
    first = int(header["points"]["first_frame"]) + 1  # ezc3d counts frames from 0
    scale = parameters["POINT"]["SCALE"]["value"] if "SCALE" in parameters["POINT"] else [np.nan]
    return Decoded(
        frames=np.arange(first, first + n_frames, dtype=np.int64),
        points=xyz,
        residuals=np.where(invalid, np.nan, residuals),
        camera_masks=np.where(invalid, 0, masks).astype(np.uint8),
        analogs=analogs,
        point_labels=_labels(parameters["POINT"]),
        channel_labels=_labels(parameters.get("ANALOG", {})),
        point_rate=float(header["points"]["frame_rate"]),
        analog_rate=float(header["analogs"]["frame_rate"]),
        point_scale=float(np.ravel(scale)[0]),
    )


def run_ezc3d(
    paths: list[Path],
    out: Path,
    *,
    workers: int = 2,
    timeout: float = 120.0,
    copies: Mapping[Path, Path] | None = None,
) -> dict[Path, Decoded | str]:
    """Decode ``paths`` with ezc3d in ``workers`` child processes; a result or an error per file.

    Each worker decodes its share in order, writing ``<i>.npz`` or ``<i>.err`` into ``out``
    before it moves on.  A worker that dies (a crash, the memory limit) or outlives ``timeout``
    seconds without finishing a file is killed; the file it was on is reported as the error,
    and the rest of its share goes to a new worker.

    ``copies`` (source -> target) are further jobs: ezc3d reads the source, decodes it and
    writes what it read to the target with its own writer (``c3d.write``); the result under
    the target's path is that decoding (the values ezc3d wrote), or the error of either step.
    """
    out.mkdir(parents=True, exist_ok=True)
    targets = {i: (source, target) for i, (source, target) in enumerate((copies or {}).items(), start=len(paths))}
    jobs = {i: path for i, path in enumerate(paths)} | {i: target for i, (_, target) in targets.items()}
    spec = {i: [str(path), ""] for i, path in enumerate(paths)} | {i: [str(s), str(t)] for i, (s, t) in targets.items()}
    pending = [list(range(w, len(jobs), workers)) for w in range(workers)]
    errors: dict[int, str] = {}
    while any(pending):
        running = [(share, _start_worker(share, spec, out)) for share in pending if share]
        pending = []
        for share, proc in running:
            remaining, killed = _wait(proc, share, out, timeout)
            if remaining:
                why = f"no result within {timeout:g} s" if killed else f"exit code {proc.returncode}"
                errors[remaining[0]] = f"ezc3d worker died on this file ({why})"
                pending.append(remaining[1:])
    results: dict[Path, Decoded | str] = {}
    for i, path in jobs.items():
        if (out / f"{i}.npz").exists():
            results[path] = Decoded.load(out / f"{i}.npz")
        elif (out / f"{i}.err").exists():
            results[path] = (out / f"{i}.err").read_text()
        else:
            results[path] = errors.get(i, "ezc3d worker produced nothing")
    return results


def _start_worker(share: list[int], spec: dict[int, list[str]], out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, __file__, str(out), json.dumps([[i, *spec[i]] for i in share])],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _done(i: int, out: Path) -> bool:
    return (out / f"{i}.npz").exists() or (out / f"{i}.err").exists()


def _wait(proc: subprocess.Popen, share: list[int], out: Path, timeout: float) -> tuple[list[int], bool]:
    """Wait for a worker; the jobs of its share it did not finish, and whether it was killed."""
    progress, deadline = 0, time.monotonic() + timeout
    while proc.poll() is None:
        done = sum(_done(i, out) for i in share)
        if done > progress:
            progress, deadline = done, time.monotonic() + timeout
        elif time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            return [i for i in share if not _done(i, out)], True
        time.sleep(0.02)
    return [i for i in share if not _done(i, out)], False


def _worker(out: Path, spec: str) -> None:
    import resource

    import ezc3d

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    for i, path, target in json.loads(spec):
        partial = out / f"{i}.partial.npz"  # renamed when complete: the parent polls for results
        try:
            c = ezc3d.c3d(path)
            _decode_ezc3d_object(c).save(partial)
            if target:
                c.write(target)
            os.replace(partial, out / f"{i}.npz")
        except Exception as exc:  # any failure is the peer's answer for this file
            partial.write_text(f"{type(exc).__name__}: {exc}")
            os.replace(partial, out / f"{i}.err")


if __name__ == "__main__":
    _worker(Path(sys.argv[1]), sys.argv[2])
