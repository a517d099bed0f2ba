"""Point labels with subject prefixes (Vicon's SUBJECTS:USES_PREFIXES / LABEL_PREFIXES).

The files are generated with ``c3d_bytes`` and the SUBJECTS group as Nexus writes it: labels
``A22:LANK``, LABEL_PREFIXES ``A22:``, NAMES ``A22``.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.synthetic import c3d_bytes


def subjects_file(tmp_path, labels: list[str], names: list[str]):
    rng = np.random.default_rng(len(labels))
    points = rng.normal(size=(6, len(labels), 3))
    extra = {
        "SUBJECTS:USES_PREFIXES": 1,
        "SUBJECTS:USED": len(names),
        "SUBJECTS:NAMES": names,
        "SUBJECTS:LABEL_PREFIXES": [f"{n}:" for n in names],
    }
    path = tmp_path / "subjects.c3d"
    path.write_bytes(c3d_bytes(points, point_labels=labels, extra=extra))
    return path, points


def stored_labels(path) -> list[str]:
    with C3DFile.open(path, errors="raise") as c3d:
        return c3d.strings("POINT", "LABELS")


def test_one_subject_is_selected_by_the_bare_label(tmp_path) -> None:
    labels = ["A22:LANK", "A22:RANK", "A22:LKNE"]
    path, points = subjects_file(tmp_path, labels, ["A22"])
    ds = c3dxr.open_dataset(path, errors="raise")
    assert ds["point"].values.tolist() == ["LANK", "RANK", "LKNE"]
    assert ds["point_subject"].values.tolist() == ["A22"] * 3
    np.testing.assert_allclose(ds["points"].sel(point="LANK").values, points[:, 0], rtol=1e-6)
    c3dxr.to_c3d(ds.sel(point=["RANK", "LANK"]), tmp_path / "again.c3d")
    assert stored_labels(tmp_path / "again.c3d") == ["A22:RANK", "A22:LANK"]  # written as they were
    new = ds.isel(point=[0]).assign_coords(point=["NEW"], point_label=("point", [""]))
    added = xr.concat([ds, new], "point", data_vars="minimal", coords="minimal", compat="override")
    c3dxr.to_c3d(added, tmp_path / "added.c3d")  # a point added by hand: the others keep their prefix
    assert stored_labels(tmp_path / "added.c3d") == [*labels, "NEW"]
    c3dxr.to_c3d(ds, tmp_path / "whole.c3d")
    xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "whole.c3d", errors="raise").load(), ds.load())


def test_several_subjects_are_selected_by_subject(tmp_path) -> None:
    labels = ["A22:LANK", "A22:RANK", "B7:LANK", "B7:RANK"]
    path, points = subjects_file(tmp_path, labels, ["A22", "B7"])
    ds = c3dxr.open_dataset(path, errors="raise")
    assert ds["point"].values.tolist() == labels  # bare labels would repeat: the index keeps them whole
    assert ds["point_name"].values.tolist() == ["LANK", "RANK", "LANK", "RANK"]
    b7 = ds.c3d.subject("B7")
    assert b7["point"].values.tolist() == ["LANK", "RANK"]
    np.testing.assert_allclose(b7["points"].sel(point="LANK").values, points[:, 2], rtol=1e-6)
    c3dxr.to_c3d(b7, tmp_path / "b7.c3d")
    assert stored_labels(tmp_path / "b7.c3d") == ["B7:LANK", "B7:RANK"]
    with pytest.raises(KeyError, match=r"no subject 'C1'; the subjects are \['A22', 'B7'\]"):
        ds.c3d.subject("C1")


def test_several_subjects_by_xarray_indexes_on_the_coordinates(tmp_path) -> None:
    """Plain xarray: an index on point_name (and point_subject) selects a bare label of every
    subject, or of one; what it selected writes back with its stored labels."""
    labels = ["A22:LANK", "A22:RANK", "B7:LANK", "B7:RANK"]
    path, points = subjects_file(tmp_path, labels, ["A22", "B7"])
    ds = c3dxr.open_dataset(path, errors="raise").set_xindex("point_name").set_xindex("point_subject")
    both = ds.sel(point_name="LANK")
    assert both["point"].values.tolist() == ["A22:LANK", "B7:LANK"]
    lank = ds.sel(point_subject="A22").sel(point_name="LANK")  # one subject's LANK
    np.testing.assert_allclose(lank["points"].values.reshape(6, 3), points[:, 0], rtol=1e-6)
    c3dxr.to_c3d(both, tmp_path / "lank.c3d")
    assert stored_labels(tmp_path / "lank.c3d") == ["A22:LANK", "B7:LANK"]
    back = c3dxr.open_dataset(tmp_path / "lank.c3d", errors="raise")
    assert back["point_subject"].values.tolist() == ["A22", "B7"]
