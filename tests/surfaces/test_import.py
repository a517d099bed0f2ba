"""Surfaces: what importing c3dxr loads.

xarray imports every installed engine's entry point when it guesses an engine, so
``import c3dxr.backend`` must stay light: the modules it loads are checked by name in a fresh
interpreter (``sys.modules``), not timed.  The other public names load on first use (PEP 562).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# What the backend needs: the package (errors, the ds.c3d accessor and the parameter layout it
# reads), the backend module.  Not the record layer, the decoder or the analysis modules.
LIGHT = {"c3dxr", "c3dxr.error", "c3dxr.accessor", "c3dxr._model", "c3dxr._model.layout", "c3dxr.backend"}


def _new_modules(statement: str) -> list[str]:
    """Modules that ``statement`` adds to sys.modules after ``import xarray``, in a child interpreter."""
    code = (
        "import json, sys, xarray\n"
        "before = set(sys.modules)\n"
        f"{statement}\n"
        "print(json.dumps(sorted(set(sys.modules) - before)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_backend_import_loads_only_the_light_modules() -> None:
    assert set(_new_modules("import c3dxr.backend")) == LIGHT


def test_engine_discovery_loads_only_the_light_modules() -> None:
    """What xr.open_dataset does before it picks an engine: load every backend's entry point."""
    loaded = _new_modules("import xarray.backends.plugins as p; assert 'c3d' in p.list_engines()")
    assert {m for m in loaded if m.split(".")[0] == "c3dxr"} == LIGHT


@pytest.mark.parametrize(
    ("name", "module"),
    [
        ("open_dataset", "c3dxr.api"),
        ("platform", "c3dxr.analysis.forceplate"),  # the module's old name, kept as an alias
    ],
)
def test_public_names_load_their_module_on_first_use(name: str, module: str) -> None:
    loaded = _new_modules(f"import c3dxr; c3dxr.{name}")
    assert module in loaded
    if name == "open_dataset":  # opening files needs neither the analysis modules nor dask
        assert not [m for m in loaded if m.startswith(("c3dxr.analysis", "dask"))]


def test_an_unknown_name_is_an_attribute_error() -> None:
    import c3dxr

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        c3dxr.nope  # noqa: B018


def test_the_analysis_modules_old_paths_still_import() -> None:
    """c3dxr.resample, table, event, gap and platform moved into c3dxr.analysis (platform as
    forceplate); code that imports them by the old paths gets the same module objects."""
    loaded = _new_modules(
        "import c3dxr.platform, c3dxr.analysis.forceplate as f\n"
        "from c3dxr.resample import analogs_at_point_rate\n"
        "import c3dxr.table, c3dxr.event, c3dxr.gap, c3dxr.analysis\n"
        "assert c3dxr.platform is f and c3dxr.analysis.resample.analogs_at_point_rate is analogs_at_point_rate\n"
        "assert c3dxr.table is c3dxr.analysis.table and c3dxr.gap is c3dxr.analysis.gap"
    )
    assert "c3dxr.platform" in loaded and "c3dxr.analysis.forceplate" in loaded


def test_no_module_in_the_package_folder_shadows_the_standard_library() -> None:
    """Run from inside c3dxr/ (the folder comes first on sys.path), numpy and platform import."""
    code = "import numpy, platform, sysconfig; assert platform.__file__.startswith(sysconfig.get_paths()['stdlib'])"
    subprocess.run([sys.executable, "-c", code], cwd=ROOT / "c3dxr", check=True)
