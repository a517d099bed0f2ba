"""Fixtures of the analysis tests (helpers live in tests/support, never imported from here)."""

from __future__ import annotations

import pytest
import xarray as xr

from tests.support.corpus import corpus_rows, open_corpus

GAIT = "anybody/ADL_Gait/2014001_C1_01.c3d"  # 52 markers without a gap, 2 plates, 8 EMG; 100 / 1500 Hz


@pytest.fixture(scope="session")
def gait_trial() -> xr.Dataset:
    """A real gait trial of the corpus, loaded; the test skips where the corpus lacks it.

    Callers that change it take a copy first (the fixture is shared by the whole session)."""
    row = next((r for r in corpus_rows() if r["file"] == GAIT), None)
    if row is None:
        pytest.skip(f"corpus file {GAIT} not found")
    return open_corpus(row).load()
