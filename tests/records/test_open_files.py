"""Local sources hold at most OPEN_FILES descriptors between them and close what they hold when
collected: opening more trials than the system's descriptor limit (256 by default on macOS,
1024 on Linux) lazily, without closing them, must not run out of descriptors.  A source let go
opens its path again at its next read, and refuses it if it is no longer the same file."""

from __future__ import annotations

import gc
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import c3dxr
from c3dxr._records import source
from tests.support.synthetic import c3d_bytes

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts descriptors in /proc/self/fd")
LIMIT = 8  # a small OPEN_FILES for the test: the rule is the same at 128


def _descriptors() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.fixture()
def files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> list[Path]:
    monkeypatch.setattr(source, "OPEN_FILES", LIMIT)
    paths = []
    for k in range(3 * LIMIT):
        path = tmp_path / f"t{k}.c3d"
        path.write_bytes(c3d_bytes(np.full((4, 1, 3), float(k))))  # every coordinate of trial k is k
        paths.append(path)
    return paths


def test_many_lazy_trials_hold_at_most_the_limit(files: list[Path]) -> None:
    gc.collect()
    before = _descriptors()
    trials = [c3dxr.open_dataset(path) for path in files]  # lazy, never closed
    values = [float(ds.points.values[0, 0, 0]) for ds in trials]
    assert values == [float(k) for k in range(len(files))]
    assert _descriptors() - before <= LIMIT
    # the first trials were let go: read again, their paths are opened again and checked
    assert float(trials[0].points.values[-1, 0, 2]) == 0.0
    assert _descriptors() - before <= LIMIT


def test_a_file_replaced_after_it_was_let_go_is_refused(files: list[Path]) -> None:
    first = c3dxr.open_dataset(files[0])
    others = [c3dxr.open_dataset(path) for path in files[1:]]
    for k, ds in enumerate(others, 1):  # each read pushes the first trial further back, until it is let go
        assert float(ds.points.values[0, 0, 0]) == float(k)
    replacement = files[0].with_suffix(".new")
    replacement.write_bytes(c3d_bytes(np.full((4, 1, 3), 99.0)))
    os.replace(replacement, files[0])
    with pytest.raises(c3dxr.C3DError, match="changed since it was opened"):
        first.points.load()


def test_collected_sources_close_their_descriptors(files: list[Path]) -> None:
    gc.collect()
    before = _descriptors()
    held = [source.LocalFile(path) for path in files[:LIMIT]]
    assert _descriptors() - before == LIMIT
    del held
    gc.collect()
    assert _descriptors() == before
