"""benchmarks/run.py still runs: a smoke run at tiny sizes (its figures are not checked)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "run.py"

pytest.importorskip("ezc3d", reason="the benchmark compares against ezc3d")
pytest.importorskip("c3d", reason="the benchmark compares against py-c3d")


def test_benchmark_smoke_run(tmp_path: Path) -> None:
    out = tmp_path / "out"
    work = tmp_path / "work"
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--smoke", "--repeats", "1", "--out", str(out), "--work", str(work)],
        capture_output=True,
        text=True,
        timeout=600,  # a few seconds alone; minutes on a loaded machine (120 s timed out at load 9)
    )
    assert result.returncode == 0, result.stderr[-4000:]
    for heading in ("measure", "median", "ratio", "peak memory", "summary ratio"):
        assert heading in result.stdout, result.stdout
    for row in (
        "c3dxr open+load",
        "ezc3d",
        "py-c3d",
        "raw fromfile",
        "raw tofile",
        "c3dxr to_c3d",
        "c3dxr open+load 1%",
    ):
        assert row in result.stdout, row
    report = json.loads((out / "benchmark.json").read_text())
    assert report["smoke"] and report["summary"]
    assert list(work.glob("*.c3d")) == [], "the generated files are removed after the run"


def test_remote_benchmark_smoke_run(tmp_path: Path) -> None:
    """benchmarks/remote.py runs (HTTP, and S3 where moto and s3fs are installed); its figures
    are printed, not checked, but a whole load fetches at least the bytes it needs."""
    pytest.importorskip("fsspec")
    pytest.importorskip("aiohttp")
    result = subprocess.run(
        [sys.executable, str(SCRIPT.with_name("remote.py")), "--smoke", "--repeats", "1", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert "fetched/needed" in result.stdout and "time / local" in result.stdout
    report = json.loads((tmp_path / "remote.json").read_text())
    assert report["http"]["full"]["fetched"] >= report["needed"]["full"]


def test_scale_benchmark_smoke_run(tmp_path: Path) -> None:
    """benchmarks/scale.py runs at its smoke sizes: every rewrite equals its source and the
    frame count past 65535 reads back exact (the script exits 1 otherwise); the files are removed."""
    work = tmp_path / "work"
    result = subprocess.run(
        [sys.executable, str(SCRIPT.with_name("scale.py")), "--smoke", "--out", str(tmp_path), "--work", str(work)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    for row in ("generate with C3DWriter", "rewrite lazy", "rewrite dask", "frames written, read back"):
        assert row in result.stdout, row
    report = json.loads((tmp_path / "scale.json").read_text())
    assert report["rewrite_lazy"]["equal"] and report["rewrite_dask"]["equal"] and report["long"]["equal"]
    assert list(work.glob("*.c3d")) == []


def test_virtual_benchmark_smoke_run(tmp_path: Path) -> None:
    """benchmarks/virtual.py runs: open and 1% read of a virtual store (kerchunk references,
    Icechunk where installed) against open_dataset; its figures are printed, not checked."""
    pytest.importorskip("zarr", minversion="3")
    pytest.importorskip("numcodecs")
    result = subprocess.run(
        [sys.executable, str(SCRIPT.with_name("virtual.py")), "--smoke", "--repeats", "1", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert "/ open_dataset" in result.stdout and "kerchunk 8 MiB" in result.stdout, result.stdout
    report = json.loads((tmp_path / "virtual.json").read_text())
    assert report["smoke"] and set(report["routes"]["open_dataset"]) == {"open", "1%", "full"}


def test_study_benchmark_smoke_run(tmp_path: Path) -> None:
    """benchmarks/study.py runs (a few trials, a 70 000-frame file, LocalClusters of 1 and 2
    workers); its times are printed, not checked, but the byte counts follow from the layout."""
    pytest.importorskip("distributed")
    result = subprocess.run(
        [sys.executable, str(SCRIPT.with_name("study.py")), "--smoke", "--repeats", "1", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    for row in ("stack eager", "stack lazy", "lazy, 2 workers", "outer", "before"):
        assert row in result.stdout, row
    report = json.loads((tmp_path / "study.json").read_text())
    outer = report["outer"]
    assert outer["outer"]["bytes_read"] == 3 * outer["frame_bytes"]  # three frames, however long the file
    assert outer["before"]["bytes_read"] == report["sizes"]["long_frames"] * outer["frame_bytes"]
    assert report["study"]["shape"]["frame_chunks"] == 1  # padded to the longest trial: one chunk
