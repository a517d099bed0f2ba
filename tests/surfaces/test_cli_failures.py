"""The command line on hostile input: one ``c3dxr: error:`` line and a non-zero exit, whatever fails."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import c3dxr.cli
from c3dxr.cli import main
from tests.support.synthetic import c3d_bytes, patch_header

XYZ = np.random.default_rng(8).uniform(-10, 10, (6, 2, 3))


def _file(tmp_path: Path, **extra: object) -> Path:
    path = tmp_path / "in.c3d"
    path.write_bytes(c3d_bytes(XYZ, analogs=np.zeros((6, 2, 1)), extra=extra))
    return path


def _error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("c3dxr: error:")]


def test_char_point_rate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _file(tmp_path, **{"POINT:RATE": "100"})  # the header's 100 Hz is used
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "point rate:       100 Hz" in out and "analog rate:      200 Hz" in out


def test_csv_with_no_rate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "norate.c3d"
    data = c3d_bytes(XYZ, analogs=np.zeros((6, 2, 1)), extra={"POINT:RATE": None, "ANALOG:RATE": None})
    path.write_bytes(patch_header(data, frame_rate=0.0))
    status = main(["convert", str(path), "-o", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert status == 0 or (status == 1 and len(_error_lines(err)) == 1)


def test_unexpected_failure_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _file(tmp_path)

    def broken(*args: object, **kwargs: object) -> None:
        raise TypeError("a bug\nover two lines")

    monkeypatch.setattr(c3dxr.cli, "open_dataset", broken)
    for argv in (["info", str(path)], ["convert", str(path), "-o", str(tmp_path / "o.nc")]):
        assert main(argv) == 1
        lines = _error_lines(capsys.readouterr().err)
        assert lines == [f"c3dxr: error: {path}: TypeError: a bug over two lines (unexpected: please report it)"]
    assert main(["validate", str(path)]) == 1
    assert "MALFORMED: TypeError: a bug over two lines" in capsys.readouterr().out
