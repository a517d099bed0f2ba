"""Model layer: the versioned ``c3d_parameters`` layout, read and written by c3dxr._model.layout.

A file made by the test helper (with a FORCE_PLATFORM group whose CORNERS has dims (3, 4, 1))
is opened; its layout carries ``version`` 2, and a layout without the key (as c3dxr wrote it
before the key existed) writes the same bytes and reshapes parameters the same way.  Version 1
held an array of strings as a list, and a str there was one string.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._model.layout import LAYOUT_ATTR, LAYOUT_VERSION, load_layout
from tests.support.synthetic import c3d_bytes

CORNERS = np.arange(12, dtype=np.float32)  # 4 corners x (x, y, z) of one plate, Fortran order


@pytest.fixture
def trial(tmp_path: Path) -> xr.Dataset:
    points = np.arange(5 * 2 * 3, dtype=np.float64).reshape(5, 2, 3)
    path = tmp_path / "t.c3d"
    path.write_bytes(c3d_bytes(points, extra={"FORCE_PLATFORM:CORNERS": CORNERS.reshape((3, 4, 1), order="F")}))
    return c3dxr.open_dataset(path).load()


def test_a_read_layout_carries_the_version(trial: xr.Dataset) -> None:
    layout = json.loads(trial.attrs[LAYOUT_ATTR])
    assert layout["version"] == LAYOUT_VERSION == 2
    assert [r["group"] for r in layout["records"] if "group" in r][:2] == ["POINT", "ANALOG"]


def test_a_layout_without_the_version_still_reads(trial: xr.Dataset, tmp_path: Path) -> None:
    old = json.loads(trial.attrs[LAYOUT_ATTR])
    del old["version"]
    before = trial.copy()
    before.attrs[LAYOUT_ATTR] = json.dumps({"section": old["section"], "records": old["records"]})
    assert load_layout(before.attrs)["version"] == 1
    c3dxr.to_c3d(trial, tmp_path / "new.c3d")
    c3dxr.to_c3d(before, tmp_path / "old.c3d")
    assert (tmp_path / "old.c3d").read_bytes() == (tmp_path / "new.c3d").read_bytes()
    # the accessor reads the dims through the same module: CORNERS (3, 4, 1), x of corner 2 = 3
    corners = before.c3d.parameter("FORCE_PLATFORM:CORNERS")
    assert corners.shape == (3, 4, 1) and corners[0, 1, 0] == 3.0


@pytest.mark.parametrize("version", [3, 0, "1"])
def test_an_unknown_version_is_refused(trial: xr.Dataset, tmp_path: Path, version: object) -> None:
    layout = json.loads(trial.attrs[LAYOUT_ATTR])
    layout["version"] = version
    edited = trial.assign_attrs({LAYOUT_ATTR: json.dumps(layout)})
    with pytest.raises(c3dxr.C3DError, match=f"layout version {version!r}"):
        c3dxr.to_c3d(edited, tmp_path / "x.c3d")
    assert not (tmp_path / "x.c3d").exists()


@pytest.mark.parametrize("raw", ["{not json", "[1, 2]", '{"records": []}'])
def test_a_layout_that_is_not_one_is_refused(raw: str) -> None:
    with pytest.raises(c3dxr.C3DError, match=LAYOUT_ATTR):
        load_layout({LAYOUT_ATTR: raw})


def test_a_version_1_layout_keeps_its_strings(tmp_path: Path) -> None:
    """Version 1 (before arrays of strings became lines): a list writes its strings, and the
    str of a one-string array is that one string, newline and all; version 2 splits it."""
    extra = {"EVENT_CONTEXT:LABELS": ["Left", "Right"], "MANUFACTURER:NOTES": ["two\nlines"]}
    path = tmp_path / "s.c3d"
    path.write_bytes(c3d_bytes(np.zeros((3, 1, 3)), extra=extra))
    ds = c3dxr.open_dataset(path)
    assert ds.attrs["EVENT_CONTEXT:LABELS"] == "Left\nRight" and ds.attrs["MANUFACTURER:NOTES"] == ["two\nlines"]
    layout = json.loads(ds.attrs[LAYOUT_ATTR])
    del layout["version"]
    old = ds.assign_attrs(
        {
            LAYOUT_ATTR: json.dumps(layout),
            "EVENT_CONTEXT:LABELS": ["Left", "Right"],  # as version 1 held it
            "MANUFACTURER:NOTES": "two\nlines",  # version 1: one string of dims (len, 1)
        }
    )
    c3dxr.to_c3d(old, tmp_path / "old.c3d")
    c3dxr.to_c3d(ds, tmp_path / "new.c3d")
    assert (tmp_path / "old.c3d").read_bytes() == (tmp_path / "new.c3d").read_bytes() == path.read_bytes()
