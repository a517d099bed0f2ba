"""Recomputed parameters keep their stored type and dimensions on write.

The encoder recomputes the parameters that describe the data (counts, pointers, rates, scales,
frame ranges, events) from the Dataset.  A file that stores them as BYTE or FLOAT rather than
the usual INT (writers differ) must come back with the same types: a BYTE POINT:DATA_START
stays BYTE, so ``c3d_parameters`` (which records each type) round-trips identical.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.header import BLOCK
from c3dxr._records.parameter import BYTE, FLOAT, INT, NUMBER_DTYPES, encode_parameters
from c3dxr._records.reader import C3DFile
from tests.support.synthetic import c3d_bytes

# every numeric parameter the encoder recomputes, as c3d_bytes writes them (plus events)
RECOMPUTED = [
    "POINT:USED",
    "POINT:DATA_START",
    "POINT:FRAMES",
    "ANALOG:USED",
    "ANALOG:OFFSET",
    "TRIAL:ACTUAL_START_FIELD",
    "TRIAL:ACTUAL_END_FIELD",
    "EVENT:USED",
    "EVENT:ICON_IDS",
    "EVENT:GENERIC_FLAGS",
]
FLOATS = ["POINT:SCALE", "POINT:RATE", "ANALOG:RATE", "ANALOG:SCALE", "ANALOG:GEN_SCALE", "EVENT:TIMES"]


def retyped(data: bytes, type_: int) -> bytes:
    """The file with the RECOMPUTED parameters stored as ``type_``: the parameter section is
    re-encoded in place (no larger than it was, so the data and DATA_START stay where they are)."""
    c3d = C3DFile(data, errors="raise")
    section = c3d.parameters
    for key in RECOMPUTED:
        p = section.get(*key.split(":"))
        p.type, p.value = type_, p.value.astype(NUMBER_DTYPES[type_])
    blocks = c3d.data.data_offset // BLOCK - 1  # blocks before the data, less the header
    encoded = encode_parameters(section, c3d.processor)
    assert len(encoded) <= blocks * BLOCK
    return data[:BLOCK] + encoded + bytes(blocks * BLOCK - len(encoded)) + data[(blocks + 1) * BLOCK :]


def stored_types(path) -> dict[str, tuple[int, tuple[int, ...]]]:
    with C3DFile.open(path, errors="raise") as c3d:
        return {
            f"{g.name}:{p.name}": (p.type, p.dims)
            for g in c3d.parameters.groups()
            for p in c3d.parameters.parameters()
            if p.group_id == g.id
        }


@pytest.mark.parametrize("type_", [BYTE, FLOAT], ids=["byte", "float"])
def test_recomputed_parameters_keep_their_stored_type(tmp_path, type_) -> None:
    rng = np.random.default_rng(11)
    extra = {
        "EVENT:USED": 2,
        "EVENT:TIMES": np.array([[0.0, 0.05], [0.0, 0.12]], np.float32).T,
        "EVENT:LABELS": ["Foot Strike", "Foot Off"],
        "EVENT:CONTEXTS": ["Left", "Left"],
        "EVENT:ICON_IDS": np.array([1, 2]),
        "EVENT:GENERIC_FLAGS": np.array([0, 0]),
    }
    data = c3d_bytes(
        rng.normal(size=(20, 3, 3)), analogs=rng.normal(size=(20, 2, 2)), analog_offset=[3, -2], extra=extra
    )
    source = tmp_path / "typed.c3d"
    source.write_bytes(retyped(data, type_))
    before = stored_types(source)
    assert all(before[key][0] == type_ for key in RECOMPUTED)  # the doctored file is what it should be

    ds = c3dxr.open_dataset(source, errors="raise")
    c3dxr.to_c3d(ds, tmp_path / "again.c3d")
    after = stored_types(tmp_path / "again.c3d")
    assert after == before  # every parameter's type and dimensions, FLOATS included
    xr.testing.assert_identical(c3dxr.open_dataset(tmp_path / "again.c3d", errors="raise").load(), ds.load())


def test_a_byte_count_too_small_for_the_new_value_becomes_int(tmp_path) -> None:
    """A BYTE POINT:USED of 20 points given 300 points: 300 does not fit a byte, so INT; the
    BYTE DATA_START still fits and stays BYTE."""
    events = {"EVENT:USED": 0, "EVENT:TIMES": np.zeros((2, 0), np.float32)}
    events.update({"EVENT:ICON_IDS": np.zeros(0, np.int64), "EVENT:GENERIC_FLAGS": np.zeros(0, np.int64)})
    source = tmp_path / "small.c3d"
    source.write_bytes(retyped(c3d_bytes(np.zeros((5, 20, 3)), extra=events), BYTE))
    ds = c3dxr.open_dataset(source, errors="raise")
    copies = [ds.assign_coords(point=[f"Q{i}" for i in range(20 * k, 20 * k + 20)]) for k in range(15)]
    wide = xr.concat(copies, "point", data_vars="minimal", coords="minimal", compat="override")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c3dxr.to_c3d(wide, tmp_path / "wide.c3d")
    types = stored_types(tmp_path / "wide.c3d")
    assert types["POINT:USED"][0] == INT and types["POINT:DATA_START"][0] == BYTE
    assert c3dxr.open_dataset(tmp_path / "wide.c3d", errors="raise").sizes["point"] == 300
