"""ezc3d's force-platform module (``ezc3d.c3d(path, extract_forceplat_data=True)``) as an oracle.

ezc3d can crash or allocate more than 10 GiB on malformed files (see ``peers.py``), so each file
is read by a child process of its own (this module run as a script) under an address-space
limit and a timeout.  The child saves, as ``.npz``: ezc3d's analogs (channel, sample) and, per
plate, ``force``, ``moment``, ``center_of_pressure`` and ``Tz`` (plate, 3, sample), ``origin``
(plate, 3) and ``corners`` (plate, 3, 4) as ezc3d reports them; or the text of its error.
"""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MEMORY_LIMIT = 3 * 2**30  # bytes of address space for a child
QUANTITIES = ("force", "moment", "center_of_pressure", "Tz")


@dataclass
class PeerPlatforms:
    """One file's force platforms as ezc3d computes them (lab frame, its units)."""

    analogs: np.ndarray  # (channel, sample) float64: the analog data it computed from
    force: np.ndarray  # (plate, 3, sample)
    moment: np.ndarray
    center_of_pressure: np.ndarray
    Tz: np.ndarray
    origin: np.ndarray  # (plate, 3) as ezc3d uses it (after its sign convention)
    corners: np.ndarray  # (plate, 3, 4)

    @classmethod
    def load(cls, path: Path) -> PeerPlatforms:
        with np.load(path) as z:
            return cls(**{k: z[k] for k in z.files})


def run_ezc3d_platforms(
    paths: list[Path], out: Path, *, workers: int = 2, timeout: float = 60.0
) -> dict[Path, PeerPlatforms | str]:
    """ezc3d's platforms of each file (a child process per file), or the error that stopped it."""
    out.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(workers) as pool:
        results = pool.map(lambda job: _run_one(job[1], out / str(job[0]), timeout), enumerate(paths))
        return dict(zip(paths, results, strict=True))


def _run_one(path: Path, stem: Path, timeout: float) -> PeerPlatforms | str:
    npz, err = stem.with_suffix(".npz"), stem.with_suffix(".err")
    try:
        proc = subprocess.run(
            [sys.executable, __file__, str(path), str(stem)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return f"ezc3d child gave no result within {timeout:g} s"
    if npz.exists():
        return PeerPlatforms.load(npz)
    if err.exists():
        return err.read_text()
    return f"ezc3d child died on this file (exit code {proc.returncode})"


def _child(path: str, stem: Path) -> None:
    import resource

    import ezc3d

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    try:
        c = ezc3d.c3d(path, extract_forceplat_data=True)
        plates = c["data"]["platform"]
        n = np.asarray(c["data"]["analogs"]).shape[-1]
        arrays = {
            name: np.array([p[name] for p in plates], np.float64).reshape(len(plates), 3, -1) for name in QUANTITIES
        }
        arrays["analogs"] = np.asarray(c["data"]["analogs"], np.float64)[0] if n else np.zeros((0, 0))
        arrays["origin"] = np.array([p["origin"] for p in plates], np.float64).reshape(len(plates), 3)
        arrays["corners"] = np.array([p["corners"] for p in plates], np.float64).reshape(len(plates), 3, 4)
        np.savez(stem.with_suffix(".partial.npz"), **arrays)
        stem.with_suffix(".partial.npz").rename(stem.with_suffix(".npz"))
    except Exception as exc:  # any failure is the peer's answer for this file
        stem.with_suffix(".err").write_text(f"{type(exc).__name__}: {exc}")


if __name__ == "__main__":
    _child(sys.argv[1], Path(sys.argv[2]))
