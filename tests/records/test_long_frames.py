"""Records: frame counts past 2^24, where the float32 POINT:LONG_FRAMES stops being exact.

float32 holds every whole number up to 2^24 = 16 777 216 and only even ones above it, so a
LONG_FRAMES of 16 777 217 frames reads 16 777 216.  The reader takes the TRIAL fields' exact
count (two 16-bit words each, docs/format.md §7.1.1) when LONG_FRAMES is their float32
rounding, and without TRIAL fields the frames the data section holds when they lie within
LONG_FRAMES' rounding.  The files have 0 points and 1 integer channel: 2 bytes a frame.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.synthetic import c3d_bytes

FRAMES = (1 << 24) + 1


@pytest.fixture(scope="module")
def samples() -> np.ndarray:
    """Sample k is k mod 30001 - 15000: every frame's stored word is known by arithmetic."""
    return ((np.arange(FRAMES) % 30001) - 15000).astype(np.float64).reshape(FRAMES, 1, 1)


def _file(samples: np.ndarray, **extra: object) -> bytes:
    return c3d_bytes(np.zeros((len(samples), 0, 3)), analogs=samples, storage="int", extra=extra or None)


def _check(data: bytes, samples: np.ndarray) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)  # no disagreement to report
        c3d = C3DFile(data)
    assert np.float32(c3d.real("POINT", "LONG_FRAMES")) == np.float32(1 << 24)  # the float32 cannot say more
    assert c3d.data.frame_count == FRAMES
    last = c3d.raw_frames(FRAMES - 2)["analogs"][:, 0, 0]
    np.testing.assert_array_equal(last, samples[-2:, 0, 0])


def test_trial_fields_give_the_exact_count(samples: np.ndarray) -> None:
    data = _file(samples)
    with C3DFile(data) as c3d:
        end = c3d.parameter("TRIAL", "ACTUAL_END_FIELD").numbers()[:2].astype(np.int16).view(np.uint16)
    assert int(end[0]) + 65536 * int(end[1]) == FRAMES  # [low, high] = [1, 256]
    _check(data, samples)


def test_without_trial_fields_the_data_length_decides(samples: np.ndarray) -> None:
    """LONG_FRAMES 16 777 216 stands for 16 777 215..16 777 217 (float32 steps of 2 there); the
    data section holds 16 777 217 whole frames before the zero padding of its last block (the
    last sample, 16 777 216 mod 30001 - 15000 = -8343, is not zero)."""
    _check(_file(samples, **{"TRIAL:ACTUAL_START_FIELD": None, "TRIAL:ACTUAL_END_FIELD": None}), samples)


def test_trial_fields_that_disagree_are_reported(samples: np.ndarray) -> None:
    """TRIAL fields for 16 777 300 frames are not what LONG_FRAMES rounds: LONG_FRAMES is used,
    with a warning, as before (and the data hold only 16 777 217 frames anyway)."""
    end = np.array([16_777_300 & 0xFFFF, 16_777_300 >> 16])
    data = _file(samples, **{"TRIAL:ACTUAL_END_FIELD": end.astype(np.int16)})
    with pytest.warns(c3dxr.C3DWarning, match="LONG_FRAMES says"):
        c3d = C3DFile(data)
    assert c3d.data.frame_count == 1 << 24
