"""Fixtures of the surface tests (helpers live in tests/support, never imported from here)."""

from __future__ import annotations

import pytest
import xarray as xr

from tests.support.walking import walking_trial


@pytest.fixture(scope="session")
def walking(tmp_path_factory: pytest.TempPathFactory) -> xr.Dataset:
    """The synthetic walking trial of tests/support/walking.py, written and read back once for
    the plotting and viewer tests; they do not change it."""
    return walking_trial(tmp_path_factory.mktemp("walking"))
