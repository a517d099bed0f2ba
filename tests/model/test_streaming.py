"""Model: to_c3d of lazy and dask-backed Datasets, read and encoded a run of frames at a time.

The streaming path must write the very bytes the eager path writes (the eager path is the one
the corpus and peer tests check against the file format and ezc3d / py-c3d); its integer scales
come from ranges taken in one pass, equal to numpy's reductions over the whole arrays; and its
peak memory, measured in a child process, stays far below the size of the file it rewrites.
"""

from __future__ import annotations

import io
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.corpus import corpus_params, corpus_path, corpus_rows, open_corpus

ROOT = Path(__file__).resolve().parents[2]

# one file of each processor x storage combination (MANIFEST columns), plus the longest corpus files
SAMPLES = [
    "anybody/ADL_Gait/2014001_C1_01.c3d",  # Intel float, events, force plates
    "c3d.org/sample01/Eb015pi.c3d",  # Intel integer
    "btk/others/Analysis.c3d",  # DEC float
    "btk/others/Gait.c3d",  # DEC integer
    "c3d.org/sample01/Eb015sr.c3d",  # MIPS float
    "c3d.org/sample01/Eb015si.c3d",  # MIPS integer
    "c3d.org/sample22/BKINtechnologies.c3d",  # 5065 frames, 20 channels
    "ezc3d/Kistler.c3d",  # integer, analogs only
]
ROWS = [row for row in corpus_rows() if row["file"] in SAMPLES]


@pytest.mark.parametrize("row", corpus_params(ROWS))
def test_lazy_and_dask_rewrites_equal_the_eager_rewrite(row: dict[str, str], tmp_path: Path) -> None:
    eager = open_corpus(row).load()
    c3dxr.to_c3d(eager, tmp_path / "eager.c3d")
    c3dxr.to_c3d(open_corpus(row), tmp_path / "lazy.c3d")
    c3dxr.to_c3d(open_corpus(row, chunks={}), tmp_path / "dask.c3d")
    expected = (tmp_path / "eager.c3d").read_bytes()
    assert (tmp_path / "lazy.c3d").read_bytes() == expected
    assert (tmp_path / "dask.c3d").read_bytes() == expected


def _scratch(frames: int, *, chunk: int, seed: int = 0) -> tuple[xr.Dataset, dict[str, np.ndarray]]:
    """A from-scratch Dataset of dask arrays (chunks of ``chunk`` frames), and its numpy values."""
    da = pytest.importorskip("dask.array")
    rng = np.random.default_rng(seed)
    values = {
        "points": rng.uniform(-1500, 2500, (frames, 5, 3)).astype(np.float32),
        "analogs": (rng.standard_normal((frames, 4, 3)) * [[1.0, 50.0, 0.01]]).astype(np.float32),
    }
    values["points"][rng.random((frames, 5)) < 0.05] = np.nan
    dims = {"points": ("frame", "point", "axis"), "analogs": ("frame", "subsample", "channel")}
    ds = xr.Dataset(
        {name: (dims[name], da.from_array(array, chunks=(chunk, -1, -1))) for name, array in values.items()},
        coords={"frame": np.arange(1, frames + 1), "point": list("ABCDE"), "channel": ["F", "G", "H"]},
        attrs={"POINT:RATE": 100.0},
    )
    return ds, values


def test_dask_integer_scales_come_from_one_pass_of_ranges(tmp_path: Path) -> None:
    """Integer storage of a Dataset without scales: POINT:SCALE = max |coordinate| / 32000 and
    each channel's SCALE = max |sample| / 32000 (docs/format.md §9.3), from all frames (the
    largest values sit in a late chunk), the same file as the eager write."""
    ds, values = _scratch(30_000, chunk=7_000)
    values["points"][29_000, 2, 1] = 9000.0  # the largest coordinate, in the last chunk
    ds["points"] = ds["points"].copy(data=pytest.importorskip("dask.array").from_array(values["points"], chunks=7_000))
    c3dxr.to_c3d(ds, tmp_path / "dask.c3d", storage="integer")
    c3dxr.to_c3d(ds.load(), tmp_path / "eager.c3d", storage="integer")
    assert (tmp_path / "dask.c3d").read_bytes() == (tmp_path / "eager.c3d").read_bytes()
    back = c3dxr.open_dataset(tmp_path / "dask.c3d")
    assert float(back.attrs["POINT:SCALE"]) == pytest.approx(9000.0 / 32000, rel=1e-6)
    largest = np.nanmax(np.abs(values["analogs"]), axis=(0, 1))
    np.testing.assert_allclose(back["channel_scale"].values, largest / 32000, rtol=1e-6)
    step = float(back.attrs["POINT:SCALE"])
    np.testing.assert_allclose(back.points.values, values["points"], atol=step / 2 + 1e-3)


@pytest.mark.filterwarnings("ignore:The specified chunks separate")
@pytest.mark.parametrize("row", corpus_params([row for row in ROWS if row["storage"] == "int"]))
def test_dask_rewrite_keeps_the_source_scales_where_they_hold(row: dict[str, str], tmp_path: Path) -> None:
    """A dask-backed integer file rewritten keeps its stored words (data section compared word
    for word with the source's): POINT:SCALE and the channel scales still hold its values, so
    none are refitted."""
    c3dxr.to_c3d(open_corpus(row, chunks={"frame": 50}), tmp_path / "out.c3d")
    with (
        C3DFile.open(corpus_path(row), errors="ignore") as source,
        C3DFile.open(tmp_path / "out.c3d", errors="ignore") as out,
    ):
        np.testing.assert_array_equal(out.raw_frames(), source.raw_frames())


def test_a_bad_value_in_a_late_piece_leaves_nothing(tmp_path: Path) -> None:
    """A camera mask the file cannot hold, in the last chunk of a dask Dataset: C3DError, and
    neither the target nor a temporary file is left; a BytesIO is cut back to where it was."""
    da = pytest.importorskip("dask.array")
    ds, _ = _scratch(40_000, chunk=10_000)
    masks = np.zeros((40_000, 5), np.uint8)
    masks[39_999, 0] = 200
    ds["camera_masks"] = (("frame", "point"), da.from_array(masks, chunks=10_000))
    with pytest.raises(c3dxr.C3DError, match="camera_masks"):
        c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    assert list(tmp_path.iterdir()) == []
    buffer = io.BytesIO(b"kept")
    buffer.seek(0, io.SEEK_END)
    with pytest.raises(c3dxr.C3DError, match="camera_masks"):
        c3dxr.to_c3d(ds, buffer)
    assert buffer.getvalue() == b"kept"


def test_streamed_to_a_file_object_equals_the_path(tmp_path: Path) -> None:
    ds, _ = _scratch(20_000, chunk=3_000)
    c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    with open(tmp_path / "stream.c3d", "wb") as f:
        c3dxr.to_c3d(ds, f)
    assert (tmp_path / "stream.c3d").read_bytes() == (tmp_path / "out.c3d").read_bytes()


# -- memory -------------------------------------------------------------------------------

CHILD = """
import sys, c3dxr

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024

path, target, how = sys.argv[1:4]
ds = c3dxr.open_dataset(path, chunks={} if how == "dask" else None)
before = status("VmRSS")
c3dxr.to_c3d(ds, target)
print(status("VmHWM") - before)
"""


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 192 MB float recording (150 000 frames of 60 points and 8 channels x 10 samples),
    written by C3DWriter 10 000 frames at a time."""
    path = tmp_path_factory.mktemp("long") / "long.c3d"
    rng = np.random.default_rng(5)
    labels = [f"M{i:02d}" for i in range(60)]
    with c3dxr.C3DWriter(path, point_labels=labels, channel_labels=list("ABCDEFGH"), rate=200.0, subsamples=10) as out:
        for _ in range(15):
            out.append_arrays(
                points=rng.uniform(-2000, 2000, (10_000, 60, 3)).astype(np.float32),
                residuals=np.full((10_000, 60), 0.5, np.float32),
                analogs=rng.standard_normal((10_000, 10, 8)).astype(np.float32),
            )
    return path


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="peak memory is read from /proc (Linux)")
@pytest.mark.parametrize("how", ["lazy", "dask"])
def test_streaming_rewrite_memory_is_bounded(long_recording: Path, tmp_path: Path, how: str) -> None:
    """The rewrite equals its source byte for byte, and the peak memory it adds (VmHWM after,
    less VmRSS before, in a child process) is under 96 MB for a 192 MB file: two pieces of
    4 MB and their values, the decode blocks (8 MB), the point words kept for the other point
    variables (up to 32 MB), not the file.  (About 55 MB measured, the same for a 384 MB file.)"""
    if how == "dask":
        pytest.importorskip("dask")
    target = tmp_path / "out.c3d"
    child = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(CHILD), str(long_recording), str(target), how],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert child.returncode == 0, child.stderr[-3000:]
    added = int(child.stdout.split()[-1])
    size = long_recording.stat().st_size
    assert size > 190e6
    assert added < 96 << 20, f"{how} rewrite of {size / 1e6:.0f} MB added {added / 1e6:.0f} MB"
    assert target.read_bytes() == long_recording.read_bytes()
