"""Helpers of the virtual-store tests: the comparison every store must pass."""

from __future__ import annotations

import numpy as np
import xarray as xr


def assert_same_as_open_dataset(store: xr.Dataset, direct: xr.Dataset) -> None:
    """The Dataset of a virtual store holds what ``c3dxr.open_dataset`` gives: the same
    variables (data variables and coordinates apart), dims, dtypes, values bit for bit (NaN
    where the file marks a point invalid), variable and Dataset attributes (as plain JSON
    types in the store: numpy arrays as lists, so compared by value)."""
    store, direct = store.load(), direct.load()
    assert set(store.data_vars) == set(direct.data_vars)
    assert set(store.coords) == set(direct.coords)
    for name, variable in direct.variables.items():
        ours = store.variables[name]
        assert ours.dims == variable.dims, name
        assert ours.dtype == variable.dtype, (name, ours.dtype, variable.dtype)
        # bit for bit: the bytes of the values (NaN payloads included), not a float comparison
        assert np.ascontiguousarray(ours.values).tobytes() == np.ascontiguousarray(variable.values).tobytes(), name
    xr.testing.assert_identical(store, direct)  # attributes too (arrays equal to their lists)
