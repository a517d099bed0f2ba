"""Surfaces: the ``ds.c3d`` methods show their real options (no ``**kwargs``), the same ones
as the functions they call, so that Jupyter and the API page list them and they cannot drift."""

from __future__ import annotations

import inspect

import pytest

from c3dxr.accessor import C3DAccessor
from c3dxr.analysis import emg, event, fill, forceplate, gap, resample, table
from c3dxr.api import to_c3d
from c3dxr.opensim import sto, trc
from c3dxr.view import plot, viewer

METHODS = {
    "to_c3d": to_c3d,
    "analogs_at_point_rate": resample.analogs_at_point_rate,
    "points_at_analog_rate": resample.points_at_analog_rate,
    "flat_analogs": resample.flat_analogs,
    "to_dataframe": table.to_dataframe,
    "events": event.events,
    "between": event.between,
    "around": event.around,
    "gait_cycles": event.gait_cycles,
    "normalize": event.normalize,
    "cycles": event.cycles,
    "gaps": gap.gaps,
    "valid_fraction": gap.valid_fraction,
    "platforms": forceplate.forces,
    "fill_gaps": fill.fill_gaps,
    "emg_rectify": emg.rectify,
    "emg_envelope": emg.envelope,
    "emg_rms": emg.moving_rms,
    "emg_normalize": emg.normalize,
    "plot": plot.curves,
    "plot_cycles": plot.cycles,
    "plot_forces": plot.forces,
    "view": viewer.view,
    "to_trc": trc.to_trc,
    "to_mot": sto.to_mot,
}
PUBLIC = sorted(name for name, _ in inspect.getmembers(C3DAccessor, inspect.isfunction) if not name.startswith("_"))


def _options(function: object, skip: int) -> list[tuple[str, object, object]]:
    parameters = list(inspect.signature(function).parameters.values())[skip:]  # type: ignore[arg-type]
    return [(p.name, p.kind, p.default) for p in parameters]


@pytest.mark.parametrize("name", sorted(METHODS))
def test_method_has_the_options_of_its_function(name: str) -> None:
    method = getattr(C3DAccessor, name)
    assert _options(method, 1) == _options(METHODS[name], 1)  # less self, less the Dataset


def test_no_public_method_takes_arbitrary_keywords() -> None:
    for name, method in inspect.getmembers(C3DAccessor, inspect.isfunction):
        if not name.startswith("_"):
            kinds = {p.kind for p in inspect.signature(method).parameters.values()}
            assert inspect.Parameter.VAR_KEYWORD not in kinds, name


@pytest.mark.parametrize("name", PUBLIC)
def test_method_docstring_has_numpy_sections(name: str) -> None:
    doc = getattr(C3DAccessor, name).__doc__ or ""
    assert "Returns\n" in doc or "Raises\n" in doc, name
    assert "Parameters\n" in doc or not _options(getattr(C3DAccessor, name), 1), name
