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
    engines = {"c3dxr.opensim", "c3dxr.opensim.backend"}  # the trc and sto engines, as light
    assert {m for m in loaded if m.split(".")[0] == "c3dxr"} == LIGHT | engines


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


# -- the import rules of docs/internals.md §3, read from the source (every import statement,
# also those inside functions) --------------------------------------------------------------

PACKAGE = ROOT / "c3dxr"
FORBIDDEN = {  # layer folder -> module prefixes its modules must not import
    "_records": (
        "xarray",
        "pandas",
        "dask",
        "c3dxr._model",
        "c3dxr.analysis",
        "c3dxr.api",
        "c3dxr.backend",
        "c3dxr.accessor",
        "c3dxr.trial",
        "c3dxr.cli",
    ),
    "_model": ("c3dxr.analysis", "c3dxr.api", "c3dxr.backend", "c3dxr.accessor", "c3dxr.trial", "c3dxr.cli"),
    "virtual": ("c3dxr.analysis", "c3dxr.accessor", "c3dxr.backend", "c3dxr.trial", "c3dxr.cli", "c3dxr.view"),
    "analysis": (  # c3dxr._model.layout (the Dataset's JSON attributes, stdlib only) is allowed
        "c3dxr._records",
        "c3dxr._model.attributes",
        "c3dxr._model.decode",
        "c3dxr._model.encode",
        "c3dxr._model.lazy",
        "c3dxr.api",
        "c3dxr.backend",
        "c3dxr.accessor",
        "c3dxr.trial",
        "c3dxr.cli",
    ),
}


def _imports(path: Path) -> list[str]:
    """The absolute names of the modules a file imports."""
    import ast

    parts = path.relative_to(ROOT).with_suffix("").parts
    package = ".".join(parts[:-1])  # what a relative import of level 1 starts from
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
            target = node.module or ""
            if node.level:
                target = f"{base}.{target}" if target else base
            names += [target] if node.module else [f"{target}.{alias.name}" for alias in node.names]
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_point_down(layer: str) -> None:
    files = sorted((PACKAGE / layer).glob("*.py"))
    assert files
    wrong = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in files
        for name in _imports(path)
        if name.startswith(FORBIDDEN[layer])
    ]
    assert not wrong


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_module_docstring_names_its_layer(path: Path) -> None:
    import ast

    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    assert "layer" in doc.lower(), f"{path.relative_to(ROOT)}: the docstring says no layer"
