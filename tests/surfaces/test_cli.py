"""The c3dxr command line: info, params, convert, validate, in-process through main() and once
as a real ``python -m c3dxr``; on generated files always, on every corpus file when present."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import c3dxr
from c3dxr import cli
from c3dxr._records.reader import C3DFile
from c3dxr.cli import main
from tests.support.corpus import corpus_params, corpus_path, corpus_rows

HAS_PYARROW = importlib.util.find_spec("pyarrow") is not None


def run(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of main(argv); never a traceback on stderr."""
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return status, out, err


def one_line_error(err: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("c3dxr: error: "), err


# -- generated files ---------------------------------------------------------------------------


def trial() -> xr.Dataset:
    """A 50-frame trial at 100 Hz: three markers (one with a gap) and two channels at 1000 Hz."""
    rng = np.random.default_rng(6)
    points = rng.normal(500, 100, (50, 3, 3)).astype(np.float32)
    points[10:15, 2] = np.nan
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points),
            "analogs": (("frame", "subsample", "channel"), rng.normal(0, 1, (50, 10, 2)).astype(np.float32)),
        },
        coords={"point": ["LASI", "RASI", "SACR"], "axis": ["x", "y", "z"], "channel": ["Fz", "EMG1"]},
        attrs={"POINT:RATE": np.float32(100.0)},
    )


@pytest.fixture
def c3d(tmp_path: Path) -> Path:
    path = tmp_path / "trial.c3d"
    c3dxr.to_c3d(trial(), path)
    return path


@pytest.fixture
def repaired(tmp_path: Path, c3d: Path) -> Path:
    """The trial behind 512 zero bytes: a Vicon quirk c3dxr repairs with a C3DWarning."""
    path = tmp_path / "padded.c3d"
    path.write_bytes(bytes(512) + c3d.read_bytes())
    return path


def malformed_files(folder: Path, c3d: Path) -> list[Path]:
    """An empty file, a file that is not C3D, and one with an impossible processor byte."""
    raw = bytearray(c3d.read_bytes())
    raw[512 + 3] = 99
    files = {"empty.c3d": b"", "noise.c3d": b"\x01\x02" * 600, "processor.c3d": bytes(raw)}
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return [folder / name for name in files]


def test_help_and_version(capsys: pytest.CaptureFixture[str]) -> None:
    for command in ([], ["info"], ["params"], ["convert"], ["validate"]):
        status, out, _ = run(capsys, *command, "--help")
        assert status == 0 and out.startswith("usage: c3dxr")
    assert run(capsys, "--version")[:2] == (0, f"c3dxr {c3dxr.__version__}\n")
    status, out, err = run(capsys, "frobnicate")
    assert status == 2 and not out and "invalid choice" in err


def test_python_dash_m(c3d: Path) -> None:
    """A real process: --help works, and a missing file is one line on stderr, status 1."""
    done = subprocess.run([sys.executable, "-m", "c3dxr", "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "convert" in done.stdout and not done.stderr
    done = subprocess.run(
        [sys.executable, "-m", "c3dxr", "info", str(c3d), str(c3d.with_name("missing.c3d"))],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1 and "LASI" in done.stdout
    assert done.stderr.strip() == f"c3dxr: error: {c3d.with_name('missing.c3d')}: no such file"


def test_info(capsys: pytest.CaptureFixture[str], c3d: Path) -> None:
    status, out, err = run(capsys, "info", c3d)
    assert status == 0 and not err
    assert "frames:           50 (1..50)" in out and "point rate:       100 Hz" in out
    assert "analog rate:      1000 Hz, 10 subsamples per frame" in out
    assert "points:           3 (LASI, RASI, SACR)" in out and "channels:         2 (Fz, EMG1)" in out
    status, out, _ = run(capsys, "info", "--json", c3d, c3d)
    (summary, again) = json.loads(out)
    assert status == 0 and summary == again
    assert summary["processor"] == "intel" and summary["storage"] == "float"
    assert summary["frames"] == {"count": 50, "first": 1, "last": 50}
    assert summary["points"] == ["LASI", "RASI", "SACR"] and summary["channels"] == ["Fz", "EMG1"]
    assert (summary["point_rate"], summary["analog_rate"], summary["subsamples"]) == (100, 1000, 10)
    assert summary["repairs"] == [] and summary["events"] == {} and summary["force_platforms"] == []


def test_info_lists_repairs(capsys: pytest.CaptureFixture[str], repaired: Path) -> None:
    status, out, err = run(capsys, "info", "--json", repaired)
    assert status == 0 and not err
    assert json.loads(out)[0]["repairs"] == ["512 zero bytes precede the header; skipped them"]


def test_params(capsys: pytest.CaptureFixture[str], c3d: Path) -> None:
    status, out, err = run(capsys, "params", c3d)
    assert status == 0 and not err
    lines = out.splitlines()
    assert lines[0].split() == ["GROUP", "NAME", "TYPE", "DIMS", "VALUE", "LOCK", "DESCRIPTION"]
    assert any(line.split()[:5] == ["POINT", "RATE", "float32", "scalar", "100"] for line in lines)
    assert any(line.split()[:4] == ["POINT", "LABELS", "char", "4x3"] and "LASI, RASI, SACR" in line for line in lines)
    groups = [line.split()[0] for line in lines[1:] if line.split()[1] == "group"]
    assert groups[:2] == ["POINT", "ANALOG"]  # file order
    status, out, _ = run(capsys, "params", "--group", "analog", c3d)
    assert status == 0 and {line.split()[0] for line in out.splitlines()[1:]} == {"ANALOG"}
    status, out, err = run(capsys, "params", "-g", "NOPE", c3d)
    assert status == 1 and not out
    one_line_error(err)


def test_validate(capsys: pytest.CaptureFixture[str], c3d: Path, repaired: Path) -> None:
    status, out, err = run(capsys, "validate", c3d, repaired)
    assert status == 0 and not err
    assert out.splitlines() == [
        f"{c3d}: OK",
        f"{repaired}: REPAIRED (1)",
        "  - 512 zero bytes precede the header; skipped them",
    ]
    assert run(capsys, "validate", "--strict", c3d)[0] == 0
    assert run(capsys, "validate", "--strict", c3d, repaired)[0] == 1


def test_malformed_files(capsys: pytest.CaptureFixture[str], tmp_path: Path, c3d: Path) -> None:
    """Each subcommand: a clear one-line message naming the file, status 1, no traceback."""
    for bad in [*malformed_files(tmp_path, c3d), tmp_path / "missing.c3d"]:
        for command in (["info"], ["info", "--json"], ["params"], ["convert", "-o", tmp_path / "out.nc"]):
            status, _, err = run(capsys, *command, bad)
            assert status == 1, (command, bad)
            one_line_error(err)
            assert str(bad) in err
        status, out, err = run(capsys, "validate", bad)
        assert status == 1 and not err and out.startswith(f"{bad}: MALFORMED: ")
    assert not (tmp_path / "out.nc").exists()
    status, out, err = run(capsys, "validate", c3d, *malformed_files(tmp_path, c3d))
    assert status == 1 and out.count("MALFORMED") == 3 and f"{c3d}: OK" in out


def test_convert_netcdf_zarr_c3d(capsys: pytest.CaptureFixture[str], tmp_path: Path, c3d: Path) -> None:
    source = c3dxr.open_dataset(c3d).load()
    assert run(capsys, "convert", c3d, "-o", tmp_path / "t.nc")[0] == 0
    with xr.open_dataset(tmp_path / "t.nc") as back:
        xr.testing.assert_identical(back.load(), source)
    assert run(capsys, "convert", c3d, "-o", tmp_path / "t.zarr")[0] == 0
    with xr.open_zarr(tmp_path / "t.zarr") as back:
        xr.testing.assert_equal(back.load(), source)
    status, _, err = run(
        capsys, "convert", c3d, "-o", tmp_path / "t2.c3d", "--processor", "dec", "--storage", "integer"
    )
    assert status == 0 and not err
    back = c3dxr.open_dataset(tmp_path / "t2.c3d")
    assert (back.attrs["c3d_processor"], back.attrs["c3d_storage"]) == ("dec", "integer")
    np.testing.assert_allclose(back.points.values, source.points.values, atol=0.05)
    status, _, err = run(capsys, "convert", c3d, "-o", tmp_path / "t.csv", "--processor", "dec")
    assert status == 2
    one_line_error(err)


def test_convert_csv(capsys: pytest.CaptureFixture[str], tmp_path: Path, c3d: Path) -> None:
    source = c3dxr.open_dataset(c3d).load()
    assert run(capsys, "convert", c3d, "-o", tmp_path / "t.csv")[0] == 0
    points = pd.read_csv(tmp_path / "t.csv", index_col=[0, 1])  # frame, time
    assert list(points.columns[:3]) == ["LASI:x", "LASI:y", "LASI:z"]  # as in parquet
    np.testing.assert_allclose(points.to_numpy(), source.points.values.reshape(50, 9), rtol=1e-6)
    analogs = pd.read_csv(tmp_path / "t_analogs.csv", index_col=[0, 1, 2])  # frame, subsample, time
    assert list(analogs.columns) == ["Fz", "EMG1"] and len(analogs) == 500
    np.testing.assert_allclose(analogs.index.get_level_values("time")[:2], [0.0, 0.001])
    # and back, from the plain read
    back = c3dxr.table.from_dataframe(pd.read_csv(tmp_path / "t.csv"))
    np.testing.assert_allclose(back.points.values, source.points.values, rtol=1e-6)


def test_convert_parquet(capsys: pytest.CaptureFixture[str], tmp_path: Path, c3d: Path) -> None:
    status, _, err = run(capsys, "convert", c3d, "-o", tmp_path / "t.parquet")
    if not HAS_PYARROW:
        assert status == 1 and "pyarrow" in err and not (tmp_path / "t.parquet").exists()
        one_line_error(err)
        return
    assert status == 0
    points = pd.read_parquet(tmp_path / "t.parquet")
    assert list(points.columns[:2]) == ["LASI:x", "LASI:y"] and len(points) == 50
    assert len(pd.read_parquet(tmp_path / "t_analogs.parquet")) == 500


def test_convert_never_overwrites_unasked(capsys: pytest.CaptureFixture[str], tmp_path: Path, c3d: Path) -> None:
    for name in ("t.nc", "t.c3d", "t.csv", "t_analogs.csv"):
        target = tmp_path / name
        target.write_text("keep me")
        status, _, err = run(capsys, "convert", c3d, "-o", tmp_path / name.replace("_analogs", ""))
        assert status == 1 and "--overwrite" in err and target.read_text() == "keep me"
        one_line_error(err)
        assert run(capsys, "convert", c3d, "-o", tmp_path / name.replace("_analogs", ""), "--overwrite")[0] == 0
        assert target.stat().st_size > 100


def test_convert_mistakes(capsys: pytest.CaptureFixture[str], tmp_path: Path, c3d: Path, repaired: Path) -> None:
    for argv in (
        [c3d, "-o", tmp_path / "t.xyz"],  # unknown format
        [c3d, repaired, "-o", tmp_path / "many"],  # a folder of outputs needs --format
        [c3d, c3d, "-o", tmp_path / "many", "-f", "nc"],  # both would be many/trial.nc
    ):
        status, out, err = run(capsys, "convert", *argv)
        assert status in (1, 2) and not out
        one_line_error(err)
    assert not list(tmp_path.glob("t.*")) and not (tmp_path / "many").exists()


def test_convert_many_to_a_folder(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, c3d: Path, repaired: Path
) -> None:
    status, out, err = run(capsys, "convert", c3d, repaired, "-o", tmp_path / "many", "-f", "c3d")
    assert status == 0 and not out
    progress = [line for line in err.splitlines() if line.startswith("[")]
    mib = [f"{p.stat().st_size / 2**20:.0f} MiB" for p in (c3d, repaired)]
    assert progress == [
        f"[1/2] {c3d} ({mib[0]}) -> {tmp_path / 'many' / 'trial.c3d'}",
        f"[2/2] {repaired} ({mib[1]}) -> {tmp_path / 'many' / 'padded.c3d'}",
    ]
    assert "c3dxr: repaired: " in err  # the padded file's repair is reported
    for name in ("trial.c3d", "padded.c3d"):
        xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "many" / name), c3dxr.open_dataset(c3d))


# -- the corpus --------------------------------------------------------------------------------


@pytest.mark.parametrize("row", corpus_params())
def test_corpus_info_params_validate(capsys: pytest.CaptureFixture[str], row: dict[str, str]) -> None:
    path = corpus_path(row)
    status, out, _ = run(capsys, "info", "--json", path)
    (summary,) = json.loads(out)
    ds = c3dxr.open_dataset(path, errors="ignore")
    assert status == 0
    assert summary["frames"]["count"] == ds.sizes["frame"]
    assert summary["points"] == list(ds.point.values) and summary["channels"] == list(ds.channel.values)
    assert summary["processor"] == {"84": "intel", "85": "dec", "86": "mips"}[row["processor_type"]]
    status, out, _ = run(capsys, "info", path)
    assert status == 0 and out.startswith(f"{path}:")
    assert f"repairs:          {len(summary['repairs'])}" in out
    status, out, _ = run(capsys, "params", path)
    with C3DFile.open(path, errors="ignore") as records:
        assert status == 0 and len(out.splitlines()) == 1 + len(records.parameters.records)
    status, out, _ = run(capsys, "validate", path)
    assert status == 0 and out.startswith(f"{path}: {'REPAIRED' if summary['repairs'] else 'OK'}")
    assert run(capsys, "validate", "--strict", path)[0] == (1 if summary["repairs"] else 0)


@pytest.mark.parametrize("row", corpus_params())
def test_corpus_convert(capsys: pytest.CaptureFixture[str], tmp_path: Path, row: dict[str, str]) -> None:
    """Every corpus file: netCDF reads back identical after load; C3D reads back identical."""
    path = corpus_path(row)
    source = c3dxr.open_dataset(path, errors="ignore").load()
    status, _, err = run(capsys, "convert", path, "-o", tmp_path / "out.nc")
    assert status == 0 and "error" not in err
    with xr.open_dataset(tmp_path / "out.nc", engine="h5netcdf") as back:
        xr.testing.assert_identical(back.load(), source)
    assert run(capsys, "convert", path, "-o", tmp_path / "out.c3d")[0] == 0
    xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "out.c3d", errors="ignore").load(), source)


def test_convert_reports_progress_for_a_large_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, c3d: Path
) -> None:
    monkeypatch.setattr(cli, "LARGE_FILE", 1)  # every file counts as large
    status, _, err = run(capsys, "convert", c3d, "-o", tmp_path / "t.nc")
    assert status == 0
    lines = [line for line in err.splitlines() if line.startswith("[1/1]")]
    assert len(lines) == 2 and lines[0].endswith(f"-> {tmp_path / 't.nc'}") and "done in" in lines[1]


def test_info_lists_header_events(capsys: pytest.CaptureFixture[str]) -> None:
    """c3d.org sample01 has three header events, RIC, RHS and RTO (as py-c3d reads them)."""
    rows = [r for r in corpus_rows() if r["file"] == "c3d.org/sample01/Eb015pi.c3d"]
    if not rows:
        pytest.skip("corpus not available")
    status, out, _ = run(capsys, "info", "--json", corpus_path(rows[0]))
    assert status == 0 and json.loads(out)[0]["header_events"] == ["RIC", "RHS", "RTO"]
    status, out, _ = run(capsys, "info", corpus_path(rows[0]))
    assert "header events:    3 (RIC, RHS, RTO)" in out
